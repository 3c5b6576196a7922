# Defaults of every edob_hydraulics node, in the ROS 2 params-file format.
# This file is the single source of defaults: the nodes declare their parameters from it, and
# the offline simulator (edob-sim) reads the same file. Descriptions, units, ranges and
# read-only flags live in schema.yaml beside it. SI units throughout (REP-103).
# Pass it to a node with:  --ros-args --params-file <share>/edob_hydraulics/params/edob_hydraulics.yaml
#
# Paper values: Guo et al., Mechatronics 27 (2015), Table 1 (rig) and Table 2 (controller).
# Values the paper leaves open are the documented choices of docs/MODEL.md.

/**:
  ros__parameters:
    sample_time: 0.001                # 1 ms control and measurement sampling (Section 5)
    supply_pressure_measured: false   # controllers' model: Ps nominal; true: the measured Ps
    clock_mode: lockstep              # lockstep (deterministic, sim time) or realtime
    executor: events                  # events (EventsExecutor) or single_threaded (README, Runtime)
    realtime_priority: 0              # > 0: SCHED_FIFO for plant and controller (README, Runtime)
    cylinder:
      mass: 200.0                     # Table 1
      piston_area: 5.027e-3           # A1, Table 1 (80 mm bore)
      annulus_area: 2.564e-3          # A2, Table 1 (56 mm rod)
      stroke: 0.7                     # 700 mm cylinder
      dead_volume_piston: 2.0e-4      # V01, docs/MODEL.md section 1 (not in the paper)
      dead_volume_rod: 2.0e-3         # V02 > A2 * stroke, docs/MODEL.md section 1
      leakage_coefficient: 0.0        # Ct, Table 1
    hydraulics:
      supply_pressure: 2.5e7          # Ps, Table 1
      tank_pressure: 1.0e5            # Pt, docs/MODEL.md section 1 (Assumption 1 needs Pt > 0)
      bulk_modulus: 1.0e9             # beta_e, Table 1
    valve:
      flow_gain_piston: 8.91e-8       # kq1 * kx, Table 1
      flow_gain_rod: 8.91e-8          # kq2 * kx, Table 1
      max_command: 10.0               # +-10 V valve input (4WRPH10)
    lyapunov:
      k2: 10.0                        # k2 of eqs. 24-29, used by observer (eq. 26) and controller
    trajectory:
      kind: slow                      # slow | fast | point_to_point | csv | multisine
      offset: 0.175                   # xd = offset + amplitude sin(w t + phase), Fig. 6
      amplitude: 0.125
      phase: 4.71238898038469         # 1.5 pi
      slow_angular_frequency: 0.6283185307179586   # 0.2 pi rad/s (Fig. 6)
      fast_angular_frequency: 0.9738937226128359   # 0.31 pi rad/s (Fig. 21)
      start_position: 0.05            # point-to-point move
      goal_position: 0.5
      move_start_time: 0.5
      move_duration: 2.0
      csv_file: ''                    # csv: columns time, position[, velocity, acceleration, jerk]
      multisine_speed: 0.022          # multisine (excitation for identify): [m/s] per component
      multisine_lowest_frequency: 0.15   # [Hz]
      multisine_highest_frequency: 3.1   # [Hz], log-spaced components between
      multisine_components: 6
      multisine_fade: 1.0             # [s] raised-cosine fade-in from rest at offset
      stroke_margin: 0.01             # a reference beyond [10 mm, stroke - 10 mm] is refused
      blend_time: 2.0                 # [s] restart from the measured position, blend into the reference
    topics:
      measurement: /cylinder/measurement
      joint_states: /cylinder/joint_states
      chamber_pressures: /cylinder/chamber_pressures   # offline tools: older bags only
      valve_command: /valve_controller/commands
      reference: /reference
      estimates: /edob_observer/estimates
      controller_state: /controller/state
      sliding_variable: /controller/sliding_variable
      load_force: /plant_sim/load_force
      bridge_safety: /hardware_bridge/safety   # hardware_bridge: per-sample trips and applied command
    input_limits:                     # refused inputs: dropped and counted (out_of_range)
      max_speed: 2.0                  # |x2| [m/s]; full valve opening gives about 0.6 m/s
      max_sliding_variable: 1000.0    # |s| [m/s]; k e over the whole stroke is about 220 m/s
    state_timeout_samples: 50         # controllers, realtime: no command for 50 ms -> zero command
    sample_window: 1000               # a counter jump beyond this (1 s) is dropped unless confirmed
    estimate_age: 3                   # realtime: estimates up to 3 samples old serve a command
    joint_name: rod
    valve_names: [servo_valve]
    verdict:
      deadline_miss_bound: 0.05       # edob-run, bench: a loop with more than 5 % deadline misses is not valid

plant_sim:
  ros__parameters:
    integration_step: 1.0e-4          # largest RK4 step: 10 per 1 ms sample, below the friction band's time scale
    initial_position: 0.05            # at rest, docs/MODEL.md pressure balance
    run_duration: 0.0                 # simulated seconds before the plant stops; 0 = run until stopped
    lockstep_resend_period: 0.5       # lockstep: resend the state if no command came for this long
    start_subscribers: 1              # start once this many nodes subscribe to the measurement
    start_delay: 1.0                  # then wait this long for the rest of discovery
    load:
      solenoid_on: true               # shock absorber solenoid valve switched on (Figs. 9-11)
      hysteresis_model: bouc_wen      # none | bouc_wen | maxwell (docs/MODEL_CHOICES.md)
      hysteresis_length: 0.002        # Bouc-Wen travel constant delta
      hysteresis_retract_factor: 1.0  # delta retracting / extending (1: symmetric, Section 4)
      maxwell_time_constant: 0.01     # first-order lag of the Maxwell variant
      coulomb_friction: 2500.0        # Section 4: 2500 sgn(x2) N
      friction_velocity_band: 0.001   # tanh smoothing band of the Coulomb friction
      solenoid_off_values:
        damping_extend: 3.54e6        # b1, least squares (Table 2 initial estimate)
        damping_retract: 2.45e6       # b2
        hysteresis_force: 1500.0
      solenoid_on_values:
        damping_extend: 7.08e6        # "almost twofold" (Section 4)
        damping_retract: 4.90e6
        hysteresis_force: 3000.0
    valve_dynamics:
      enabled: false                  # 2nd-order servo valve (rig: > 80 Hz bandwidth)
      natural_frequency: 628.3185307179587   # 100 Hz
      damping_ratio: 0.7
    sensors:
      quantisation: false             # 16-bit A/D of the rig (Section 5)
      adc_bits: 16
      pressure_full_scale: 3.5e7      # 350 bar transducers
      noise: false
      position_noise_std: 5.0e-6
      pressure_noise_std: 2.0e4
      velocity_from_difference: false # rig: backward difference of the position (Section 5)
      noise_seed: 1
      supply_pressure_transducer: false   # rig: Ps measured by a transducer (noise, A/D as P1, P2)
    valve:
      dac_quantisation: false         # rig: valve voltage through a 16-bit D/A (Section 5)
      dac_bits: 16                    # two's complement over +-max_command, 0 V = 0 counts
    computation_delay_samples: 0      # rig: 1, the command of sample k acts over sample k+1
    mismatch:                         # true plant = nominal model (Table 1) changed by these
      bulk_modulus_factor: 1.0        # true beta_e / hydraulics.bulk_modulus
      flow_gain_factor: 1.0           # true kq kx / valve.flow_gain_* (both chambers)
      leakage_coefficient: 0.0        # [m^3/(s Pa)] true Ct - cylinder.leakage_coefficient
      supply_pressure_factor: 1.0     # true Ps / hydraulics.supply_pressure
    command_timeout_samples: 5        # realtime: no fresh command for 5 samples -> valve to 0 V

bag_recorder:
  ros__parameters:
    bag:
      output: ''                      # bag directory; '' = bags/edob_<date>_<time>
      storage: mcap                   # mcap (the Jazzy default) or sqlite3
      custom_data: ['recorder=edob_hydraulics/bag_recorder']   # key=value, into metadata.yaml
      record_clock: false             # also record /clock
      record_joint_states: false      # also record the JointState (for the standard tools)
      drain_period: 0.005             # write what has come every 5 ms (no callback per message)
      flush_period: 1.0               # end what is written every second: a SIGKILL loses at most about that

edob_observer:
  ros__parameters:
    observer:
      w1: 5000.0                      # Table 2
      k11: 4.0e10                     # Table 2; 0 gives the DOB
      k12: 1.25e11                    # Table 2; 0 gives the DOB
      k13: 6.0e6                      # Table 2; k11 = k12 = k13 = 0 gives no observer (NC)
      disturbance_min: -3.5e4         # dmin of eq. 15: Assumption 2 for every configuration
      disturbance_max: 3.5e4          # dmax of eq. 15 (docs/MODEL_CHOICES.md)
      damping_min: 0.0                # projection of b1^, b2^: no negative damping
      damping_max: 1.0e8              # far above any damping of docs/MODEL.md section 2
      initial_b1: 3.54e6              # Table 2
      initial_b2: 2.45e6              # Table 2
      initial_d: 0.0
      # dmin, dmax per configuration (Assumption 2 of each design model, docs/MODEL_CHOICES.md):
      # 1.25 x the d a designer expects, rounded up to 2.5 kN, from Table 2's b^(0), the
      # Section 4 load (2500 N friction, damping "almost twofold" with the solenoid on, Fig. 5's
      # hysteresis, 3 kN) and the Fig. 6 reference (peak speed 0.0785 m/s).
      bounds: common                  # common: disturbance_min/max above set dmin, dmax
                                      # for every configuration; per_configuration: the
                                      # edob / dob pair below does (reproduce's headline)
      edob:
        disturbance_min: -7.5e3       # b^ adapts: d = friction + hysteresis, 5.5 kN
        disturbance_max: 7.5e3
      dob:
        disturbance_min: -3.5e4       # b^ = b^(0): d adds (b - b^(0)) x2^2, 21.8 kN + 5.5 kN
        disturbance_max: 3.5e4

cascade_controller:
  ros__parameters:
    controller:
      k: 320.0                        # Table 2, eq. 19
      c1: 380.0                       # Table 2, eq. 21
      c2: 10.0                        # Table 2, eq. 21
      c3: 160.0                       # Table 2, eq. 29
      k31: 1.0                        # Table 2, eq. 29
      eps: 0.05                       # Table 2, Remark 2 boundary layer
      acceleration_source: desired    # x2' inside a3' (docs/MODEL.md section 4): desired | observer
      f3_floor: 1.0e6                 # guard of u = ub / f3 near pressure saturation (Remark 3)
      a3_rate_terms: eq29             # estimate rates in a3' (docs/MODEL_CHOICES.md): eq29 | slow_estimates

pi_controller:
  ros__parameters:
    pi:
      kp: 600.0                       # eq. 35
      ki: 30.0                        # eq. 35
      kv: 12.0                        # eq. 35

arc_controller:
  ros__parameters:
    # Adaptive robust control, Yao et al. 2000 as reconstructed in docs/baselines_research.md
    # (core/laws/arc.py). Tuned on the slow trajectory, solenoid on, 1 ms, 40 s (edob-sim defaults):
    # - research-note start (k1 40, k2 2e4, k3 400, w3 1e-6, Gamma_b 1e12, x2' from the model):
    #   limit cycle at the valve limit, 42 mm max error. Robust terms off, adaptation off and
    #   exact parameters without friction/hysteresis: 4.6 um, so the law itself is right;
    # - kappa3: h3 ~ |da/dx2| h2 / m is ~1e8 N/s, so kappa3 < 1e14 makes the step-2 robust
    #   term chatter (1e13: 0.47 mm, 25 % saturated); 1e14 is the smallest clean value;
    # - x2' = model acceleration (F_L - psi theta^) / m in alpha2c': the F_L feed-through
    #   (da/dx2 / m ~ 5e3 1/s at peak speed) makes the 1 ms loop chatter at the valve limit
    #   (best 0.40 mm max, 0.05 mm RMS, 3-20 % saturated); x2' = xd'' (desired compensation,
    #   as the cascade's default): no saturation;
    # - w3: 1e-6 lets the step-2 share of the adaptation drive b^ into its bounds (3.7 mm);
    #   1e-8 is best (1e-7: 0.8 mm, 3e-9: 0.035 mm but u peaks at 6.4 V);
    # - Gamma_b 1e12 chatters, 1e11 and 3e10 alike; k1 100/200/300, k2 3e4/1e5: k1 200, k2 3e4.
    # Result: max 0.033 mm (first cycle), RMS 0.0025 mm, last cycle 0.013 / 0.0010 mm,
    # |u| <= 2.0 V, no saturation; estimates b1 6.4e6, b2 4.1e6, Af 4.2e3 N, dn -3.5e3 N.
    arc:
      k1: 200.0                       # z2 = e' + k1 e: position error time constant 1 / k1
      k2: 3.0e4                       # linear feedback of z2 in alpha2
      k3: 200.0                       # linear feedback of z3 in the force loop
      step2_weight: 1.0e-8            # w3 of V = m z2^2 / 2 + w3 z3^2 / 2
      kappa2: 1.0e6                   # smoothing of the step-1 robust term (eps2 = 0.2785 kappa2)
      kappa3: 1.0e14                  # smoothing of the step-2 robust term (eps3 = 0.2785 kappa3)
      uncertainty_force: 5000.0       # delta1: bound of the unmodelled load (hysteresis, friction shape)
      uncertainty_force_rate: 0.0     # delta2: bound of the unmodelled force rate
      friction_velocity: 0.005        # vs of the smooth sign tanh(x2 / vs) in the friction regressor
      acceleration_source: desired    # x2' in the computable part of alpha2': model | desired
      flow_gain_floor: 5.0e3          # guard of u = F_L'd / g near pressure saturation
      adaptation_gain:
        b1: 1.0e11
        b2: 1.0e11
        friction: 5.0e6
        disturbance: 1.0e7
      lower_bound:
        b1: 1.0e6
        b2: 0.7e6
        friction: 0.0
        disturbance: -5000.0
      upper_bound:
        b1: 1.0e7
        b2: 7.0e6
        friction: 5000.0
        disturbance: 5000.0
      initial_estimate:
        b1: 3.54e6                    # Table 2, as the EDOB
        b2: 2.45e6                    # Table 2, as the EDOB
        friction: 0.0                 # unknown, as the EDOB's d
        disturbance: 0.0

obcc_controller:
  ros__parameters:
    # Observer-based cascade control, Pi & Wang 2010 as reconstructed in
    # docs/baselines_research.md (core/laws/obcc.py). Tuned on the same run as the ARC, with the
    # outer loop critically damped (kp = wn^2, kd = 2 wn) and the same effort as the ARC:
    # - research-note start (wn 30, wq 100, kf 300): max 5.98 mm, RMS 2.9 mm (the observer
    #   lag of the ~4e4 N damper force through the weak outer-loop stiffness m kp);
    # - grid wn 100/200/300/450, wq 300/500/800, kf 300/600/1000: the error falls with each
    #   (wn 100, wq 300, kf 300: 0.36 mm; wn 300, wq 800, kf 1000: 0.029 mm) until the 1 ms
    #   loop chatters at wn 450, wq 800, kf 1000 (7.8 % saturated);
    # - chosen about 1.5x inside that edge: wn 300, wq 500 (wq Ts = 0.5 for the Euler
    #   filter), kf 600: max 0.052 mm, RMS 0.0088 mm, last cycle the same, |u| <= 2.0 V.
    obcc:
      kp: 9.0e4                       # outer loop: F_d = m (xd'' + kd e' + kp e) + D^, wn 300
      kd: 600.0                       # 2 wn: critically damped
      kf: 600.0                       # inner force loop rate
      filter_bandwidth: 500.0         # wq of the binomial Q-filter of the disturbance observer
      initial_disturbance: 0.0        # D^(0)
      flow_gain_floor: 5.0e3          # guard of u = F_L'd / g near pressure saturation

# hardware_bridge: section owned by the bridge
hardware_bridge:
  ros__parameters:
    bridge:
      transport: udp                  # UDP datagrams, bench protocol v1 (docs/BENCH_PROTOCOL.md)
      target_address: 127.0.0.1       # the rig's target (here: bench_emulator on this machine)
      target_port: 47210              # the target listens for command packets here
      local_address: 127.0.0.1        # a rig on a LAN: 0.0.0.0 or this host's address there
      local_port: 47211               # the target sends its measurement packets here
      configure_timeout: 1.0          # configure fails without a valid v1 measurement within 1 s
      device_timeout: 0.1             # 100 samples without a packet: target reported silent
      autostart: false                # on a rig a person configures and activates
      start_subscribers: 1            # autostart: once this many nodes subscribe to the measurement
      start_delay: 1.0                # then wait this long for the rest of discovery
      run_duration: 0.0               # [s] of the run (from activate) before going safe and exiting; 0 = until stopped
      restart_confirm: 3              # 3 packets continuing behind the newest: a target restart
      velocity_time_constant: 0.0     # plain backward difference of the position (Section 5)
    scales:                           # SI = offset + range * (counts - lowest) / (2^bits - 1)
      adc_bits: 16                    # 16-bit A/D (Section 5)
      adc_signed: false               # unipolar counts 0 .. 65535
      position:
        offset: 0.0                   # the transducer spans the 0.7 m stroke: 10.7 um per count
        range: 0.7
      piston_pressure:
        offset: 0.0                   # 350 bar transducers: 534 Pa per count
        range: 3.5e7
      rod_pressure:
        offset: 0.0
        range: 3.5e7
      supply_pressure:
        offset: 0.0
        range: 3.5e7
    # The supervisor's defaults do not bind in the paper's scenarios (edob-sim, 40 s each: rod
    # in 0.050-0.501 m, pressures below 24.9 MPa, |du/dt| at most 3.3 V/s slow, 1.1e3 V/s fast,
    # 2.7e3 V/s point-to-point), so a bench run behaves as a plant_sim run; each acts before
    # the target's own limit (bench_emulator: 10 mm, 280 bar, 10 ms watchdog).
    supervisor:
      stroke_margin: 0.015            # soft limits 15 mm inside the end stops (target: 10 mm)
      approach_margin: 0.02           # no command outwards within 15-35 mm of an end (start: 50 mm)
      pressure_max: 2.7e7             # 270 bar: above Ps (250 bar) and its noise, below the target's 280
      slew_rate: 1.0e4                # V/s: 10 V per 1 ms sample, only a full reversal is ramped
      command_timeout_samples: 5      # as plant_sim: 5 ms without a command -> 0 V (target: 10 ms)
    valve:
      safe_command: 0.0               # [V] the valve's null: sent with enable 0 whenever the valve
                                      # must not follow (0 V holds the rod only without null bias)

# bench_emulator: section owned by the emulator, read by the bench_emulator process
# Not a ROS node: the bench_emulator process (edob_hydraulics/bench/emulator.py) reads it; the
# physics comes from plant_sim's section above, so the bench plays the same plant.
bench_emulator:
  ros__parameters:
    emulator:
      watchdog_time: 0.01             # 10 samples: rides out a non-realtime host's jitter; the rod
                                      # moves at most ~6 mm at full opening (~0.6 m/s) meanwhile
      stroke_margin_low: 0.01         # stroke limits 10 mm inside the end stops: more than the
      stroke_margin_high: 0.01        # watchdog's worst-case travel
      pressure_max: 2.8e7             # 280 bar: above Ps (250 bar) and its noise, below full scale
      valve_dynamics: true            # rig-like 2nd-order valve (100 Hz, zeta 0.7 of plant_sim)
      adc_bits: 16                    # 16-bit A/D of position and pressures (Section 5)
      dac_bits: 16                    # 16-bit D/A of the valve voltage, +-10 V (Section 5)
      position_min: 0.0               # position A/D spans the stroke: 10.7 um per count
      position_max: 0.7
      pressure_full_scale: 3.5e7      # 350 bar transducers: 534 Pa per count
      noise_seed: 1
      noise_std:
        position: 5.0e-6              # half a count of the position A/D
        piston_pressure: 2.0e4        # 0.2 bar
        rod_pressure: 2.0e4
        supply_pressure: 2.0e4
