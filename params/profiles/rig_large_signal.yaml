# Plant profile 'rig_large_signal': the rig of rig.yaml with the large-signal valve.
# rig.yaml's values (repeated: a profile is one overlay) with the servo valve's bandwidth at
# 50 Hz, the case of large command amplitudes (a servo valve's bandwidth falls with the
# signal amplitude; assumed, as rig.yaml).

plant_sim:
  ros__parameters:
    valve_dynamics:
      enabled: true
      natural_frequency: 314.1592653589793   # 2 pi 50 Hz: large-signal bandwidth, assumed
      damping_ratio: 0.7              # assumed, as rig.yaml
    sensors:
      quantisation: true              # Section 5: 16-bit A/D
      adc_bits: 16
      pressure_full_scale: 3.5e7      # assumed: 350 bar transducers
      noise: true
      position_noise_std: 5.0e-6      # assumed, as rig.yaml
      pressure_noise_std: 2.0e4       # assumed, as rig.yaml
      velocity_from_difference: true  # Section 5
      supply_pressure_transducer: true   # Section 5: Ps measured
    valve:
      dac_quantisation: true          # Section 5: 16-bit D/A
      dac_bits: 16
    computation_delay_samples: 1      # assumed, as rig.yaml
    mismatch:
      bulk_modulus_factor: 0.7        # assumed, as rig.yaml
      flow_gain_factor: 0.9           # assumed, as rig.yaml
      leakage_coefficient: 2.5e-13    # assumed, as rig.yaml

/**:
  ros__parameters:
    supply_pressure_measured: true    # Section 5: "supply pressure Ps [was] directly measured
                                      # by transducers": the controllers' model uses it
