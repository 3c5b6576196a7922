# Gain tuning of the ARC and OBCC baselines on the paper's Fig. 22 scenario (solenoid on,
# slow sinusoid): each on a 3 x 3 grid of its own gains, so REPORT.md has a heatmap per
# controller and metric, and names the gains with the lowest RMS tracking error whose valve
# is saturated in at most 1 % of the samples.
#
# ARC: arc.k1 (slope of z2 = e' + k1 e) x arc.k2 (linear feedback of z2); OBCC: obcc.kp x
# obcc.kd of the outer loop (kp = wn^2, kd = 2 wn: the defaults are wn = 300 rad/s).
# Size: 18 runs of 40 s simulated: about 10 s on 2 cores here (load average 4.6), most
# of it the workers' start.
#   edob-sim sweep params/studies/arc_obcc_gain_tuning.yaml --out out/studies/gain_tuning
name: arc_obcc_gain_tuning
description: >-
  ARC and OBCC gains on the solenoid-on slow scenario (Fig. 22): lowest RMS error with the
  valve saturated at most 1 % of the time.
base:
  duration: 40.0                      # [s] four cycles of the slow reference, as Figs. 6-11
  set:
    load.solenoid_on: true
    trajectory.kind: slow
controllers:
  arc:
    grid:
      arc.k1: [100.0, 200.0, 400.0]   # [1/s] default 200
      arc.k2: [1.0e4, 3.0e4, 1.0e5]   # [N s/m] default 3e4
  obcc:
    grid:
      obcc.kp: [2.25e4, 9.0e4, 3.6e5] # [1/s^2] wn = 150, 300, 600 rad/s; default 9e4
      obcc.kd: [300.0, 600.0, 1200.0] # [1/s] 2 wn of the same; default 600
metrics: [rms_error_m, max_abs_error_m, valve_saturated_fraction, max_abs_valve_command_v]
best:
  minimise: rms_error_m
  subject_to:
    valve_saturated_fraction: {max: 0.01}
