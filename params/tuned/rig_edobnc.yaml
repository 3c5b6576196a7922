# EDOBNC tuned on the simulated rig by the same procedure as ARC and OBCC.
#
# Written by tools/tune_rig.py from the study rig_tuning (100 s per run):
# do not edit by hand, run the tool again.
# Criterion: lowest last_cycle_rms_error_m with valve_saturated_fraction <= 0.01 and valve_command_hf_rms_v <= 0.5.
#
# EDOBNC: searched controller.k x 7, controller.c1 x 7, controller.c3 x 7.
# EDOBNC: best run f3b651e79a5c68ddb260 (SI units):
#   last_cycle_rms_error_m: 2.971e-05
#   last_cycle_max_abs_error_m: 0.000139
#   rms_error_m: 3.143e-05
#   max_abs_error_m: 0.0001539
#   valve_saturated_fraction: 0
#   valve_command_hf_rms_v: 0.2888
# EDOBNC: at the edge of its grid: controller.k.

cascade_controller:
  ros__parameters:
    controller:
      k: 1280.0
      c1: 190.0
      c3: 160.0
