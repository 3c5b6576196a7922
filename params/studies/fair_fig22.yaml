# A fair Fig. 22 comparison by search (study/search.py): EDOBNC and OBCC each tuned by the
# same seeded optuna search, with the same budget and no hand-picked start (no trial is
# enqueued: neither controller starts from its Table 2 or tuned gains), over its loop gains
# and its observer (EDOBNC: w1, k13) or Q-filter (OBCC: filter_bandwidth) bandwidth.
# Objective: the least last-cycle RMS error, with the valve saturated in at most 1 % of the
# samples and at most 0.5 V of valve command above 50 Hz (metrics.CHATTER_FREQUENCY): no
# chatter. Ranges: about 1/8 to 4 times each default, on a log scale.
#
# An example: short runs (20 s, two cycles of the slow reference, where rig_tuning.yaml
# and the paper run 100 s) and a small budget (32 trials per controller, in generations
# of 8), so that it ends in a few minutes; a tuning to rely on runs longer and more trials.
# It needs optuna (pip install .[tuning]):
#   edob-sim sweep params/studies/fair_fig22.yaml --out out/studies/fair_fig22
name: fair_fig22
description: >-
  EDOBNC and OBCC tuned by the same seeded TPE search (32 trials each, 20 s runs, an
  example): loop gains and observer or Q-filter bandwidth; least last-cycle RMS error with
  at most 1 % saturation and at most 0.5 V of valve command above 50 Hz.
base:
  duration: 20.0                      # [s] two cycles of the slow reference: an example
  set:
    load.solenoid_on: true
    trajectory.kind: slow
controllers: [edobnc, obcc]
metrics: [last_cycle_rms_error_m, last_cycle_max_abs_error_m, rms_error_m, max_abs_error_m,
          valve_saturated_fraction, valve_command_hf_rms_v]
search:
  sampler: tpe
  seed: 22
  trials: 32                          # per controller: the same budget for both
  generation: 8                       # trials asked, run as one batch, then told
  objective: last_cycle_rms_error_m
  constraints:
    valve_saturated_fraction: {max: 0.01}
    valve_command_hf_rms_v: {max: 0.5}
  parameters:
    edobnc:
      controller.k: {low: 40.0, high: 1280.0, log: true}        # [1/s] Table 2: 320
      controller.c1: {low: 47.5, high: 1520.0, log: true}       # [1/s] Table 2: 380
      controller.c3: {low: 20.0, high: 640.0, log: true}        # [1/s] Table 2: 160
      observer.w1: {low: 625.0, high: 2.0e4, log: true}         # [N s/m] Table 2: 5000
      observer.k13: {low: 7.5e5, high: 2.4e7, log: true}        # [1] Table 2: 6e6
    obcc:
      obcc.kp: {low: 1.125e4, high: 3.6e5, log: true}           # [1/s^2] default 9e4
      obcc.kd: {low: 75.0, high: 2400.0, log: true}             # [1/s] default 600
      obcc.kf: {low: 75.0, high: 2400.0, log: true}             # [1/s] default 600
      obcc.filter_bandwidth: {low: 62.5, high: 2000.0, log: true}   # [rad/s] default 500
