# Tuning of the Fig. 22 controllers on the simulated rig: EDOBNC, ARC and
# OBCC with the same effort, the same procedure and the same objective.
#
# Plant: params/profiles/rig.yaml (Section 5: 100 Hz valve, 16-bit A/D and D/A, backward-
# difference velocity, noise, a one-sample delay, the nominal-model mismatch). Scenario:
# solenoid on, slow sinusoid, 100 s (10 cycles, as edob-sim reproduce's rig_on_slow case).
# Effort: each controller's three loop gains, each at 1/16, 1/8, ..., 4 times its default
# (seven octave steps): 343 runs per controller, the same for all three. (A first grid of
# 1/8 .. 2 put the best OBCC and EDOBNC gains on its edges, so both ends were widened.)
# Objective: the least last-cycle RMS error with the valve saturated in at most 1 % of the
# samples and no chatter: the valve command's RMS above 50 Hz (metrics.CHATTER_FREQUENCY)
# at most 0.5 V, 5 % of the +-10 V range (the paper's gains give 0.23 V here).
# tools/tune_rig.py runs it and saves the result (params/tuned/rig.yaml,
# docs/tuning/rig/); about 3 minutes on 2 cores.
#   edob-sim sweep params/studies/rig_tuning.yaml --out out/studies/rig_tuning
name: rig_tuning
description: >-
  EDOBNC, ARC and OBCC tuned on the simulated rig (solenoid on, slow sinusoid, 100 s) with
  the same effort: three loop gains each at 1/16 to 4 times the default; least last-cycle
  RMS error with at most 1 % saturation and at most 0.5 V of valve command above 50 Hz.
base:
  duration: 100.0                     # [s] ten cycles of the slow reference
  params_file: ../profiles/rig.yaml
  set:
    load.solenoid_on: true
    trajectory.kind: slow
controllers:
  edobnc:
    grid:
      controller.k: [20.0, 40.0, 80.0, 160.0, 320.0, 640.0, 1280.0]     # [1/s] Table 2: 320
      controller.c1: [23.75, 47.5, 95.0, 190.0, 380.0, 760.0, 1520.0]  # [1/s] Table 2: 380
      controller.c3: [10.0, 20.0, 40.0, 80.0, 160.0, 320.0, 640.0]      # [1/s] Table 2: 160
  arc:
    grid:
      arc.k1: [12.5, 25.0, 50.0, 100.0, 200.0, 400.0, 800.0]            # [1/s] default 200
      arc.k2: [1875.0, 3750.0, 7500.0, 1.5e4, 3.0e4, 6.0e4, 1.2e5]  # [N s/m] default 3e4
      arc.k3: [12.5, 25.0, 50.0, 100.0, 200.0, 400.0, 800.0]            # [1/s] default 200
  obcc:
    grid:
      obcc.kp: [5625.0, 1.125e4, 2.25e4, 4.5e4, 9.0e4, 1.8e5, 3.6e5]  # [1/s^2] dflt 9e4: wn 300
      obcc.kd: [37.5, 75.0, 150.0, 300.0, 600.0, 1200.0, 2400.0]        # [1/s] default 600
      obcc.kf: [37.5, 75.0, 150.0, 300.0, 600.0, 1200.0, 2400.0]        # [1/s] default 600
metrics: [last_cycle_rms_error_m, last_cycle_max_abs_error_m, rms_error_m, max_abs_error_m,
          valve_saturated_fraction, valve_command_hf_rms_v]
best:
  minimise: last_cycle_rms_error_m
  subject_to:
    valve_saturated_fraction: {max: 0.01}
    valve_command_hf_rms_v: {max: 0.5}
