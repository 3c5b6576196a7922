# ARC and OBCC tuned on the simulated rig (params/profiles/rig.yaml), Fig. 22.
#
# Written by tools/tune_rig.py from the study rig_tuning (100 s per run):
# do not edit by hand, run the tool again.
# Criterion: lowest last_cycle_rms_error_m with valve_saturated_fraction <= 0.01 and valve_command_hf_rms_v <= 0.5.
#
# ARC: searched arc.k1 x 7, arc.k2 x 7, arc.k3 x 7.
# ARC: no run meets the criterion; its defaults are kept.
#
# OBCC: searched obcc.kp x 7, obcc.kd x 7, obcc.kf x 7.
# OBCC: best run d5fc762ac886eede628b (SI units):
#   last_cycle_rms_error_m: 1.295e-05
#   last_cycle_max_abs_error_m: 4.506e-05
#   rms_error_m: 1.286e-05
#   max_abs_error_m: 6.28e-05
#   valve_saturated_fraction: 0
#   valve_command_hf_rms_v: 0.4733

obcc_controller:
  ros__parameters:
    obcc:
      kp: 180000.0
      kd: 75.0
      kf: 600.0
