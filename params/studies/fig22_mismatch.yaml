# The Fig. 22 comparison (EDOBNC, ARC, OBCC; solenoid on, slow sinusoid) under a mismatch
# between the true load and what the controllers start from: the plant's true extension
# damping b1 and hysteresis force H are varied on a 3 x 3 grid, while the observer
# (observer.initial_b1 = 3.54e6) and ARC (arc.initial_estimate.b1) keep their defaults.
#
# Only the load can be mismatched this way: the load parameters belong to the plant alone.
# The hydraulic parameters (bulk modulus, leakage, supply pressure, areas) are read by the
# plant and by the controllers' nominal model alike, so varying them changes both; a
# controller-nominal vs plant-true mismatch is the mismatch.* parameters'
# (fig22_robustness.yaml). Size: 27 runs of 40 s simulated: about 10 s on 2 cores here
# (load average 4.6).
#   edob-sim sweep params/studies/fig22_mismatch.yaml --out out/studies/fig22_mismatch
name: fig22_mismatch
description: >-
  EDOBNC, ARC and OBCC (Fig. 22 scenario) with the true load's extension damping and
  hysteresis force off their nominal values.
base:
  duration: 40.0                      # [s] four cycles of the slow reference, as Figs. 6-11
  set:
    load.solenoid_on: true
    trajectory.kind: slow
controllers: [edobnc, arc, obcc]
vary:
  grid:
    load.solenoid_on_values.damping_extend: [3.54e6, 7.08e6, 1.416e7]  # [N s^2/m^2] dflt 7.08e6
    load.solenoid_on_values.hysteresis_force: [1500.0, 3000.0, 6000.0]  # [N] default 3000
metrics: [rms_error_m, max_abs_error_m, last_cycle_max_abs_error_m, valve_saturated_fraction]
best:
  minimise: max_abs_error_m
  subject_to:
    valve_saturated_fraction: {max: 0.01}
