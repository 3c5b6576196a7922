# The Fig. 22 comparison under the plant's imperfections: EDOBNC (the
# paper's gains), ARC and OBCC (the gains tuned on the rig, params/tuned/rig.yaml) on the
# solenoid-on slow scenario, 100 s, for each 2 x 2 x 2 combination of the nominal-model
# mismatches of the rig: the true bulk modulus 30 % below the controllers' (factor 0.7), the
# true flow gain 10 % below (0.9), and leakage across the piston that the controllers do
# not know (2.5e-13 m^3/(s Pa)). edob-sim reproduce runs it once per plant profile (ideal,
# rig, rig_large_signal: the profile is applied first, the grid last) and writes the
# robustness section of its REPORT.md; by hand:
#   edob-sim sweep params/studies/fig22_robustness.yaml --profile rig --out out/studies/robust
# Size: 24 runs of 100 s per profile, a few seconds on one core.
name: fig22_robustness
description: >-
  EDOBNC (paper gains), ARC and OBCC (tuned on the rig), solenoid on, slow sinusoid, with
  and without each nominal-model mismatch of the rig: bulk modulus, flow gain, leakage.
base:
  duration: 100.0                     # [s] ten cycles of the slow reference, as rig_on_slow
  params_file: ../tuned/rig.yaml      # ARC's and OBCC's gains tuned on the rig
  set:
    load.solenoid_on: true
    trajectory.kind: slow
controllers: [edobnc, arc, obcc]
vary:
  grid:
    mismatch.bulk_modulus_factor: [1.0, 0.7]        # true beta_e / nominal; rig: 0.7
    mismatch.flow_gain_factor: [1.0, 0.9]           # true kq kx / nominal; rig: 0.9
    mismatch.leakage_coefficient: [0.0, 2.5e-13]    # [m^3/(s Pa)] true Ct; rig: 2.5e-13
metrics: [last_cycle_rms_error_m, last_cycle_max_abs_error_m, rms_error_m, max_abs_error_m,
          valve_saturated_fraction, valve_command_hf_rms_v]
best:
  minimise: last_cycle_rms_error_m
  subject_to:
    valve_saturated_fraction: {max: 0.01}
