# Robustness of EDOBNC, ARC and OBCC to the plant (solenoid on, slow sinusoid): a Monte Carlo
# over the effective bulk modulus, the internal leakage, the supply pressure and the load's
# damping. Every controller meets the same 30 draws (seed 2015).
#
# The bulk modulus, leakage and supply pressure are read by the plant and by the
# controllers' nominal model alike, so each draw changes both (a plant that differs from
# what the controller assumes is the mismatch.* parameters', fig22_robustness.yaml). The load
# damping (b1, b2) belongs to the plant only, so it is a true mismatch against the
# controllers' initial estimates.
# Size: 90 runs of 40 s simulated: about 10 s on 2 cores here (load average 4.6).
#   edob-sim sweep params/studies/monte_carlo_plant.yaml --out out/studies/monte_carlo
name: monte_carlo_plant
description: >-
  EDOBNC, ARC and OBCC under random bulk modulus, leakage, supply pressure and load damping.
base:
  duration: 40.0                      # [s] four cycles of the slow reference, as Figs. 6-11
  set:
    load.solenoid_on: true
    trajectory.kind: slow
controllers: [edobnc, arc, obcc]
vary:
  monte_carlo:
    seed: 2015
    samples: 30
    parameters:
      hydraulics.bulk_modulus:        # [Pa] Table 1: 1e9 (entrained air lowers it)
        {distribution: uniform, low: 6.0e8, high: 1.4e9}
      cylinder.leakage_coefficient:   # [m^3/(s Pa)] default 0; 1e-12 leaks 0.6 L/min at 10 MPa
        {distribution: log_uniform, low: 1.0e-14, high: 1.0e-12}
      hydraulics.supply_pressure:     # [Pa] Table 1: 25 MPa, a pump's regulation about it
        {distribution: normal, mean: 2.5e7, std: 1.0e6, low: 2.2e7, high: 2.8e7}
      load.solenoid_on_values.damping_extend:    # [N s^2/m^2] default 7.08e6
        {distribution: normal, mean: 7.08e6, std: 1.0e6, low: 3.0e6}
      load.solenoid_on_values.damping_retract:   # [N s^2/m^2] default 4.90e6
        {distribution: normal, mean: 4.90e6, std: 0.7e6, low: 2.0e6}
metrics: [rms_error_m, max_abs_error_m, valve_saturated_fraction, min_pressure_pa]
best:
  minimise: rms_error_m
  subject_to:
    valve_saturated_fraction: {max: 0.01}
