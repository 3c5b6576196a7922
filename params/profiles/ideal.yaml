# Plant profile 'ideal': the simulation of Guo et al. 2015, Section 4.
# An overlay of params/edob_hydraulics.yaml (edob-sim --profile ideal): its defaults already
# are Section 4's plant (ideal valve, exact measurement, no delay, the nominal model exact),
# so this profile states only that, for the record; it changes nothing.

plant_sim:
  ros__parameters:
    valve_dynamics:
      enabled: false                  # Section 4: the valve is a static gain (eq. 6)
    sensors:
      quantisation: false             # Section 4: exact states
      noise: false
      velocity_from_difference: false
    computation_delay_samples: 0      # Section 4: u_k acts over sample k
