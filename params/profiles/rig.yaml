# Plant profile 'rig': the test rig of Guo et al. 2015, Section 5, as a simulated plant.
# An overlay of params/edob_hydraulics.yaml (edob-sim --profile rig): only what differs from
# Section 4's ideal plant. The controllers keep the nominal model (Table 1 values of the
# defaults); the true plant differs from it (mismatch.*). Small-signal valve (100 Hz); the
# large-signal case (50 Hz) is rig_large_signal.yaml.

plant_sim:
  ros__parameters:
    valve_dynamics:
      enabled: true                   # Section 5: Rexroth 4WRPH10C3B100L, bandwidth above
                                      # 80 Hz with a 10 % control signal
      natural_frequency: 628.3185307179587   # 2 pi 100 Hz: assumed, within Section
                                      # 5's "above 80 Hz" at small signal
      damping_ratio: 0.7              # assumed: a usual 2nd-order servo-valve fit
    sensors:
      quantisation: true              # Section 5: "16 bit A/D and 16 bit D/A converters"
      adc_bits: 16                    # Section 5; position over the 700 mm stroke (cylinder.stroke)
      pressure_full_scale: 3.5e7      # assumed: 350 bar transducers (Ps = 250 bar, Table 1)
      noise: true
      position_noise_std: 5.0e-6      # assumed: 5 um, a few LSB of the 700 mm / 2^16 = 11 um A/D
      pressure_noise_std: 2.0e4       # assumed: 20 kPa, 0.06 % of the 350 bar full scale
      velocity_from_difference: true  # Section 5: velocity by backward difference of x1
      supply_pressure_transducer: true   # Section 5: "supply pressure Ps [was] directly
                                      # measured by transducers" (same A/D and noise)
    valve:
      dac_quantisation: true          # Section 5: 16-bit D/A of the valve voltage
      dac_bits: 16                    # over +-10 V, two's complement (docs/BENCH_PROTOCOL.md)
    computation_delay_samples: 1      # assumed: the 1 ms controller (Section 5)
                                      # computes u_k during sample k, outputs it at k+1
    mismatch:
      bulk_modulus_factor: 0.7        # assumed: true beta_e 30 % below Table 1's (entrained
                                      # air, hose compliance)
      flow_gain_factor: 0.9           # assumed: true kq kx 10 % below Table 1's
      leakage_coefficient: 2.5e-13    # assumed: true Ct above Table 1's 0 (0.15 l/min at
                                      # 10 MPa across the piston), unknown to the controllers

/**:
  ros__parameters:
    supply_pressure_measured: true    # Section 5: "supply pressure Ps [was] directly measured
                                      # by transducers": the controllers' model uses it
