# Descriptor of every parameter in edob_hydraulics.yaml: type, unit, valid range, whether a
# change at run time is unsafe (read_only), which nodes declare it, and what it means.
# Nodes turn each entry into an rcl_interfaces/ParameterDescriptor; the offline simulator
# validates parameter files and --set overrides against the same entries.
#
# section: where the parameter lives in the params file: 'shared' (the /** section) or the
# section of the one node that declares it.
# used_by (shared parameters): the nodes that declare it, by name or by a group of the
# controller table (core/laws/table.py): 'controllers' (every controller node),
# 'model_controllers' (those whose law carries the nominal model), 'observed_controllers'
# (those that run with edob_observer).
# type: double | integer | bool | string | string_array
# range: [min, max], inclusive.

sample_time:
  {type: double, unit: s, range: [1.0e-4, 1.0e-2], read_only: true, section: shared,
   used_by: [plant_sim, edob_observer, controllers, hardware_bridge],
   description: Sampling period of measurement, observer and control (ZOH on the valve command)}
supply_pressure_measured:
  {type: bool, read_only: true, section: shared, used_by: [model_controllers],
   description: 'The controllers'' nominal model takes Ps from the measurement (measurement[4], a transducer in Section 5) where it is finite and above the tank pressure; false: hydraulics.supply_pressure'}
executor:
  {type: string, choices: [events, single_threaded], read_only: true, section: shared,
   used_by: [plant_sim, edob_observer, controllers, bag_recorder, hardware_bridge],
   description: 'events: rclpy.experimental.EventsExecutor, spun with a timeout (cheapest here); single_threaded: SingleThreadedExecutor'}
realtime_priority:
  {type: integer, unit: '1', range: [0, 99], read_only: true, section: shared,
   used_by: [plant_sim, edob_observer, controllers, bag_recorder, hardware_bridge],
   description: 'Above 0: SCHED_FIFO at this priority for the plant and the controller (every thread), niceness 10 for the others; needs root or CAP_SYS_NICE. 0 leaves scheduling alone'}
clock_mode:
  {type: string, choices: [lockstep, realtime], read_only: true, section: shared,
   used_by: [plant_sim, edob_observer, controllers, hardware_bridge],
   description: 'lockstep: plant waits for each command and publishes /clock; realtime: 1 kHz wall clock'}
verdict.deadline_miss_bound:
  {type: double, unit: '1', range: [0.0, 1.0], read_only: true, section: shared, used_by: [],
   description: 'edob-run on a plant with a far end (the bench): the loop is valid only with deadline misses (armed samples whose measurement the target saw unanswered before its next sample) in at most this fraction of the armed samples, no target watchdog trip while armed, and the emulator itself late in at most 0.1 % of them'}

cylinder.mass:
  {type: double, unit: kg, range: [1.0, 1.0e5], read_only: true, section: shared,
   used_by: [plant_sim, edob_observer, model_controllers], description: Moving mass m (Table 1)}
cylinder.piston_area:
  {type: double, unit: m^2, range: [1.0e-5, 1.0], read_only: true, section: shared,
   used_by: [plant_sim, edob_observer, model_controllers, hardware_bridge], description: Piston-side area A1 (Table 1)}
cylinder.annulus_area:
  {type: double, unit: m^2, range: [1.0e-5, 1.0], read_only: true, section: shared,
   used_by: [plant_sim, edob_observer, model_controllers, hardware_bridge], description: Rod-side annulus area A2 (Table 1)}
cylinder.stroke:
  {type: double, unit: m, range: [0.01, 10.0], read_only: true, section: shared,
   used_by: [plant_sim, controllers, hardware_bridge], description: Stroke; end stops at 0 and stroke}
cylinder.dead_volume_piston:
  {type: double, unit: m^3, range: [1.0e-7, 1.0], read_only: true, section: shared,
   used_by: [plant_sim, model_controllers], description: Piston-side volume V01 at x = 0 (eq. 2)}
cylinder.dead_volume_rod:
  {type: double, unit: m^3, range: [1.0e-7, 1.0], read_only: true, section: shared,
   used_by: [plant_sim, model_controllers],
   description: Rod-side volume V02 at x = 0 (eq. 2); must exceed annulus_area * stroke}
cylinder.leakage_coefficient:
  {type: double, unit: m^3/(s Pa), range: [0.0, 1.0e-9], read_only: true, section: shared,
   used_by: [plant_sim, model_controllers], description: Internal leakage Ct (eq. 2)}

hydraulics.supply_pressure:
  {type: double, unit: Pa, range: [1.0e5, 1.0e8], read_only: true, section: shared,
   used_by: [plant_sim, edob_observer, controllers],
   description: 'Supply pressure Ps (Table 1); a measured pressure outside [0, 2 Ps] is refused'}
hydraulics.tank_pressure:
  {type: double, unit: Pa, range: [0.0, 1.0e7], read_only: true, section: shared,
   used_by: [plant_sim, model_controllers], description: Tank pressure Pt (Assumption 1)}
hydraulics.bulk_modulus:
  {type: double, unit: Pa, range: [1.0e7, 1.0e10], read_only: true, section: shared,
   used_by: [plant_sim, model_controllers], description: Effective bulk modulus beta_e (Table 1)}

valve.flow_gain_piston:
  {type: double, unit: m^3/(s V sqrt(Pa)), range: [1.0e-12, 1.0e-4], read_only: true,
   section: shared, used_by: [plant_sim, model_controllers], description: kq1 kx of eq. 6}
valve.flow_gain_rod:
  {type: double, unit: m^3/(s V sqrt(Pa)), range: [1.0e-12, 1.0e-4], read_only: true,
   section: shared, used_by: [plant_sim, model_controllers], description: kq2 kx of eq. 6}
valve.max_command:
  {type: double, unit: V, range: [0.1, 100.0], read_only: true, section: shared,
   used_by: [plant_sim, controllers, hardware_bridge],
   description: Valve input saturation |u| <= max_command}

lyapunov.k2:
  {type: double, unit: '1', range: [1.0e-6, 1.0e6], read_only: false, section: shared,
   used_by: [edob_observer, cascade_controller],
   description: 'k2 of eqs. 24-29: weights s in the corrector terms (eq. 26) and in u (eq. 29); set it on both nodes'}

trajectory.kind:
  {type: string, choices: [slow, fast, point_to_point, csv, multisine], read_only: false,
   section: shared, used_by: [controllers],
   description: 'Reference: slow (Fig. 6), fast (Fig. 21) sinusoid, point_to_point move, csv file, or multisine (an excitation for edob-sim identify)'}
trajectory.offset:
  {type: double, unit: m, range: [0.0, 10.0], read_only: false, section: shared,
   used_by: [controllers], description: Sinusoid centre position}
trajectory.amplitude:
  {type: double, unit: m, range: [0.0, 5.0], read_only: false, section: shared,
   used_by: [controllers], description: Sinusoid amplitude}
trajectory.phase:
  {type: double, unit: rad, range: [-7.0, 7.0], read_only: false, section: shared,
   used_by: [controllers], description: Sinusoid phase at t = 0}
trajectory.slow_angular_frequency:
  {type: double, unit: rad/s, range: [0.0, 100.0], read_only: false, section: shared,
   used_by: [controllers], description: Angular frequency of the slow sinusoid}
trajectory.fast_angular_frequency:
  {type: double, unit: rad/s, range: [0.0, 100.0], read_only: false, section: shared,
   used_by: [controllers], description: Angular frequency of the fast sinusoid}
trajectory.start_position:
  {type: double, unit: m, range: [0.0, 10.0], read_only: false, section: shared,
   used_by: [controllers], description: Point-to-point start position}
trajectory.goal_position:
  {type: double, unit: m, range: [0.0, 10.0], read_only: false, section: shared,
   used_by: [controllers], description: Point-to-point goal position}
trajectory.move_start_time:
  {type: double, unit: s, range: [0.0, 1.0e6], read_only: false, section: shared,
   used_by: [controllers], description: Time the point-to-point move starts}
trajectory.move_duration:
  {type: double, unit: s, range: [0.01, 1.0e6], read_only: false, section: shared,
   used_by: [controllers],
   description: Duration of the point-to-point move (7th-order polynomial, zero jerk at both ends)}
trajectory.stroke_margin:
  {type: double, unit: m, range: [0.0, 1.0], read_only: false, section: shared,
   used_by: [controllers],
   description: 'A reference must keep this far from each end stop (0 and cylinder.stroke), all along'}
trajectory.blend_time:
  {type: double, unit: s, range: [0.0, 60.0], read_only: false, section: shared,
   used_by: [controllers],
   description: 'After a hold (first activate away from the reference, e-stop reset, re-arm, trip cleared) the reference blends from the measured position into the trajectory over this time (0: at once)'}
trajectory.multisine_speed:
  {type: double, unit: m/s, range: [0.0, 1.0], read_only: false, section: shared,
   used_by: [controllers],
   description: 'multisine: velocity amplitude of each component (its position amplitude speed / (2 pi f)); centred on trajectory.offset'}
trajectory.multisine_lowest_frequency:
  {type: double, unit: Hz, range: [0.01, 50.0], read_only: false, section: shared,
   used_by: [controllers], description: 'multisine: the lowest component'}
trajectory.multisine_highest_frequency:
  {type: double, unit: Hz, range: [0.01, 50.0], read_only: false, section: shared,
   used_by: [controllers], description: 'multisine: the highest component (log-spaced between)'}
trajectory.multisine_components:
  {type: integer, unit: '1', range: [1, 32], read_only: false, section: shared,
   used_by: [controllers], description: 'multisine: how many components (Schroeder phases)'}
trajectory.multisine_fade:
  {type: double, unit: s, range: [0.0, 60.0], read_only: false, section: shared,
   used_by: [controllers],
   description: 'multisine: raised-cosine fade-in from rest at trajectory.offset'}
trajectory.csv_file:
  {type: string, read_only: false, section: shared, used_by: [controllers],
   description: 'CSV with header time,position[,velocity,acceleration,jerk] (SI units)'}

topics.measurement:
  {type: string, read_only: true, section: shared, used_by: [plant_sim, edob_observer, controllers, bag_recorder, hardware_bridge],
   description: 'Float64MultiArray of one whole measurement sample: x1, x2, P1, P2, Ps (the loop reads this topic)'}
topics.joint_states:
  {type: string, read_only: true, section: shared, used_by: [plant_sim, bag_recorder, hardware_bridge],
   description: 'sensor_msgs/JointState of the rod (position, velocity, driving force), for the standard tools'}
topics.chamber_pressures:
  {type: string, read_only: true, section: shared, used_by: [],
   description: 'Float64MultiArray of P1, P2 in bags recorded before the one-message measurement (offline tools)'}
topics.valve_command:
  {type: string, read_only: true, section: shared, used_by: [plant_sim, controllers, bag_recorder, hardware_bridge],
   description: Float64MultiArray valve command, one entry per valve (forward_command_controller)}
topics.reference:
  {type: string, read_only: true, section: shared, used_by: [controllers, bag_recorder],
   description: Float64MultiArray reference xd and its derivatives}
topics.estimates:
  {type: string, read_only: true, section: shared, used_by: [edob_observer, observed_controllers, bag_recorder],
   description: Float64MultiArray observer estimates}
topics.controller_state:
  {type: string, read_only: true, section: shared, used_by: [controllers, bag_recorder],
   description: 'Float64MultiArray controller internals, per law (cascade: u, e, s, a3, z3); for logging'}
topics.sliding_variable:
  {type: string, read_only: true, section: shared, used_by: [edob_observer, observed_controllers, bag_recorder],
   description: 'Float64MultiArray sliding variable s of eq. 19 per sample, for the observer (eq. 26)'}
topics.load_force:
  {type: string, read_only: true, section: shared, used_by: [plant_sim, bag_recorder],
   description: Float64MultiArray simulated true load force (simulation only, ground truth)}
joint_name:
  {type: string, read_only: true, section: shared, used_by: [plant_sim, hardware_bridge],
   description: Joint name of the rod in JointState}
valve_names:
  {type: string_array, read_only: true, section: shared, used_by: [plant_sim, controllers, hardware_bridge],
   description: Valve names, one command entry each}

integration_step:
  {type: double, unit: s, range: [1.0e-6, 5.0e-4], read_only: true, section: plant_sim,
   description: 'Largest RK4 step of the plant: a sample is integrated in ceil(sample_time / integration_step) equal steps, so any sample time stays stable'}
initial_position:
  {type: double, unit: m, range: [0.0, 10.0], read_only: true, section: plant_sim,
   description: Initial rod position, at rest with the zero-load pressure balance}
run_duration:
  {type: double, unit: s, range: [0.0, 1.0e7], read_only: true, section: plant_sim,
   description: Simulated time after which plant_sim stops and exits; 0 runs until stopped}
lockstep_resend_period:
  {type: double, unit: s, range: [0.01, 60.0], read_only: true, section: plant_sim,
   description: 'Lockstep: wall time after which an unanswered state is published again'}
start_subscribers:
  {type: integer, unit: '1', range: [0, 100], read_only: true, section: plant_sim,
   description: 'Subscribers of the measurement to wait for before sample 0 (both clock modes)'}
start_delay:
  {type: double, unit: s, range: [0.0, 60.0], read_only: true, section: plant_sim,
   description: 'Wall time between enough subscribers and sample 0, so that the other pairs
     of nodes (e.g. observer to controller) have matched too'}
load.solenoid_on:
  {type: bool, read_only: false, section: plant_sim,
   description: Shock absorber solenoid valve on (doubled damping, larger hysteresis)}
load.hysteresis_model:
  {type: string, choices: [none, bouc_wen, maxwell], read_only: true, section: plant_sim,
   description: 'Damper hysteresis: none, rate-independent Bouc-Wen, or Maxwell lag'}
load.hysteresis_length:
  {type: double, unit: m, range: [1.0e-5, 1.0], read_only: false, section: plant_sim,
   description: Bouc-Wen travel constant delta (rod travel to saturate the hysteresis)}
load.hysteresis_retract_factor:
  {type: double, unit: '1', range: [0.01, 100.0], read_only: false, section: plant_sim,
   description: 'Bouc-Wen travel in retraction over that in extension (1: symmetric, as
     Section 4; asymmetric hysteresis as in Duym 2000)'}
load.maxwell_time_constant:
  {type: double, unit: s, range: [1.0e-4, 10.0], read_only: false, section: plant_sim,
   description: Time constant of the Maxwell variant (damper force lag)}
load.coulomb_friction:
  {type: double, unit: N, range: [0.0, 1.0e5], read_only: false, section: plant_sim,
   description: Coulomb friction force (Section 4)}
load.friction_velocity_band:
  {type: double, unit: m/s, range: [1.0e-5, 1.0], read_only: true, section: plant_sim,
   description: tanh smoothing band of the Coulomb friction}
load.solenoid_off_values.damping_extend:
  {type: double, unit: N s^2/m^2, range: [0.0, 1.0e9], read_only: false, section: plant_sim,
   description: True b1 with the solenoid off}
load.solenoid_off_values.damping_retract:
  {type: double, unit: N s^2/m^2, range: [0.0, 1.0e9], read_only: false, section: plant_sim,
   description: True b2 with the solenoid off}
load.solenoid_off_values.hysteresis_force:
  {type: double, unit: N, range: [0.0, 1.0e5], read_only: false, section: plant_sim,
   description: Hysteresis force amplitude H with the solenoid off}
load.solenoid_on_values.damping_extend:
  {type: double, unit: N s^2/m^2, range: [0.0, 1.0e9], read_only: false, section: plant_sim,
   description: True b1 with the solenoid on}
load.solenoid_on_values.damping_retract:
  {type: double, unit: N s^2/m^2, range: [0.0, 1.0e9], read_only: false, section: plant_sim,
   description: True b2 with the solenoid on}
load.solenoid_on_values.hysteresis_force:
  {type: double, unit: N, range: [0.0, 1.0e5], read_only: false, section: plant_sim,
   description: Hysteresis force amplitude H with the solenoid on}
valve_dynamics.enabled:
  {type: bool, read_only: true, section: plant_sim, description: Second-order servo valve dynamics}
valve_dynamics.natural_frequency:
  {type: double, unit: rad/s, range: [10.0, 1.0e4], read_only: true, section: plant_sim,
   description: Valve natural frequency}
valve_dynamics.damping_ratio:
  {type: double, unit: '1', range: [0.05, 5.0], read_only: true, section: plant_sim,
   description: Valve damping ratio}
sensors.quantisation:
  {type: bool, read_only: true, section: plant_sim, description: Quantise position and pressures (A/D)}
sensors.adc_bits:
  {type: integer, unit: bit, range: [4, 32], read_only: true, section: plant_sim,
   description: A/D resolution over the stroke and the pressure full scale}
sensors.pressure_full_scale:
  {type: double, unit: Pa, range: [1.0e5, 1.0e9], read_only: true, section: plant_sim,
   description: Pressure transducer full scale}
sensors.noise:
  {type: bool, read_only: true, section: plant_sim, description: Add Gaussian measurement noise}
sensors.position_noise_std:
  {type: double, unit: m, range: [0.0, 1.0e-2], read_only: true, section: plant_sim,
   description: Position noise standard deviation}
sensors.pressure_noise_std:
  {type: double, unit: Pa, range: [0.0, 1.0e7], read_only: true, section: plant_sim,
   description: Pressure noise standard deviation}
sensors.velocity_from_difference:
  {type: bool, read_only: true, section: plant_sim,
   description: Measured velocity by backward difference of the measured position (Section 5)}
sensors.noise_seed:
  {type: integer, unit: '1', range: [0, 2147483647], read_only: true, section: plant_sim,
   description: Seed of the measurement noise generator}
sensors.supply_pressure_transducer:
  {type: bool, read_only: true, section: plant_sim,
   description: 'Ps (measurement[4]) is a transducer reading with the noise and the A/D of P1 and P2 (sensors.noise, sensors.quantisation); false: the exact hydraulics.supply_pressure'}
valve.dac_quantisation:
  {type: bool, read_only: true, section: plant_sim,
   description: 'The valve voltage passes a two''s-complement D/A of valve.dac_bits over +-valve.max_command (0 V = 0 counts, docs/BENCH_PROTOCOL.md); applied in plant.step'}
valve.dac_bits:
  {type: integer, unit: bit, range: [4, 32], read_only: true, section: plant_sim,
   description: 'D/A resolution: one LSB = max_command / 2^(bits - 1)'}
computation_delay_samples:
  {type: integer, unit: samples, range: [0, 1], read_only: true, section: plant_sim,
   description: '1: the command computed from sample k acts over sample k+1 (the rig''s one-sample computation delay, plant.hold_command); 0: over sample k, as in Section 4'}
mismatch.bulk_modulus_factor:
  {type: double, unit: '1', range: [0.1, 10.0], read_only: true, section: plant_sim,
   description: 'True plant bulk modulus = this x hydraulics.bulk_modulus (the nominal model the controllers carry)'}
mismatch.flow_gain_factor:
  {type: double, unit: '1', range: [0.1, 10.0], read_only: true, section: plant_sim,
   description: 'True plant flow gains = this x valve.flow_gain_piston and valve.flow_gain_rod (nominal)'}
mismatch.supply_pressure_factor:
  {type: double, unit: '1', range: [0.1, 2.0], read_only: true, section: plant_sim,
   description: 'True supply pressure = this x hydraulics.supply_pressure (nominal): what a transducer on Ps reads, and what the controllers follow with supply_pressure_measured'}
mismatch.leakage_coefficient:
  {type: double, unit: m^3/(s Pa), range: [0.0, 1.0e-9], read_only: true, section: plant_sim,
   description: 'True plant internal leakage Ct = cylinder.leakage_coefficient (nominal) + this'}
command_timeout_samples:
  {type: integer, unit: samples, range: [2, 1000], read_only: true, section: plant_sim,
   description: 'Realtime: no fresh valve command for this many sample times sends the valve to 0 V and says so'}

bag.output:
  {type: string, read_only: true, section: bag_recorder,
   description: "Bag directory to create; empty: bags/edob_<date>_<time>"}
bag.storage:
  {type: string, choices: [mcap, sqlite3], read_only: true, section: bag_recorder,
   description: rosbag2 storage plugin}
bag.custom_data:
  {type: string_array, read_only: true, section: bag_recorder,
   description: 'key=value entries written to the custom_data of metadata.yaml (run labels)'}
bag.record_clock:
  {type: bool, read_only: true, section: bag_recorder, description: Also record /clock}
bag.drain_period:
  {type: double, unit: s, range: [0.001, 1.0], read_only: true, section: bag_recorder,
   description: 'How often the recorder takes what its subscriptions received and writes it'}
bag.flush_period:
  {type: double, unit: s, range: [0.01, 60.0], read_only: true, section: bag_recorder,
   description: 'At least this often the recorder ends what it wrote (mcap: closes the chunk and flushes the file; sqlite3: commits): a SIGKILL loses at most about this much'}
bag.record_joint_states:
  {type: bool, read_only: true, section: bag_recorder,
   description: 'Also record the JointState (the measurement topic holds all it says; the plant builds it only for a subscriber)'}

observer.w1:
  {type: double, unit: N s/m, range: [0.0, 1.0e8], read_only: false, section: edob_observer,
   description: Velocity-estimate feedback gain w1 (eq. 12)}
observer.k11:
  {type: double, unit: '1', range: [0.0, 1.0e14], read_only: false, section: edob_observer,
   description: Adaptation gain of b1 (eq. 14); 0 with k12 = 0 gives the DOB}
observer.k12:
  {type: double, unit: '1', range: [0.0, 1.0e14], read_only: false, section: edob_observer,
   description: Adaptation gain of b2 (eq. 14)}
observer.k13:
  {type: double, unit: '1', range: [0.0, 1.0e12], read_only: false, section: edob_observer,
   description: Disturbance observer gain k13 (eq. 14); all three 0 gives no observer (NC)}
observer.disturbance_min:
  {type: double, unit: N, range: [-1.0e6, 0.0], read_only: false, section: edob_observer,
   description: dmin of the projection (eq. 15)}
observer.disturbance_max:
  {type: double, unit: N, range: [0.0, 1.0e6], read_only: false, section: edob_observer,
   description: dmax of the projection (eq. 15)}
observer.bounds:
  {type: string, choices: [per_configuration, common], read_only: true, section: edob_observer,
   description: 'which dmin, dmax of eq. 15 the observer runs with: its configuration''s pair (observer.edob.*, observer.dob.*) or the common observer.disturbance_min/max'}
observer.edob.disturbance_min:
  {type: double, unit: N, range: [-1.0e6, 0.0], read_only: false, section: edob_observer,
   description: 'dmin of eq. 15 in the EDOB configuration (EDOBNC): Assumption 2 with b^ adapting (docs/MODEL_CHOICES.md)'}
observer.edob.disturbance_max:
  {type: double, unit: N, range: [0.0, 1.0e6], read_only: false, section: edob_observer,
   description: 'dmax of eq. 15 in the EDOB configuration (EDOBNC)'}
observer.dob.disturbance_min:
  {type: double, unit: N, range: [-1.0e6, 0.0], read_only: false, section: edob_observer,
   description: 'dmin of eq. 15 in the DOB configuration (DOBNC): Assumption 2 with b^ fixed at b^(0) (docs/MODEL_CHOICES.md)'}
observer.dob.disturbance_max:
  {type: double, unit: N, range: [0.0, 1.0e6], read_only: false, section: edob_observer,
   description: 'dmax of eq. 15 in the DOB configuration (DOBNC)'}
observer.damping_min:
  {type: double, unit: N s^2/m^2, range: [0.0, 1.0e12], read_only: false, section: edob_observer,
   description: 'Lower bound of the projection of b1^ and b2^ (as eq. 15 does for d^): no negative damping'}
observer.damping_max:
  {type: double, unit: N s^2/m^2, range: [1.0, 1.0e12], read_only: false, section: edob_observer,
   description: 'Upper bound of the projection of b1^ and b2^; an estimate that sits at a bound is reported'}
observer.initial_b1:
  {type: double, unit: N s^2/m^2, range: [0.0, 1.0e9], read_only: true, section: edob_observer,
   description: Initial estimate of b1 (Table 2)}
observer.initial_b2:
  {type: double, unit: N s^2/m^2, range: [0.0, 1.0e9], read_only: true, section: edob_observer,
   description: Initial estimate of b2 (Table 2)}
observer.initial_d:
  {type: double, unit: N, range: [-1.0e6, 1.0e6], read_only: true, section: edob_observer,
   description: Initial estimate of d}

controller.k:
  {type: double, unit: 1/s, range: [0.0, 1.0e5], read_only: false, section: cascade_controller,
   description: Sliding surface slope k (eq. 19)}
controller.c1:
  {type: double, unit: 1/s, range: [0.0, 1.0e5], read_only: false, section: cascade_controller,
   description: Sliding-mode linear gain c1 (eq. 21)}
controller.c2:
  {type: double, unit: m/s^2, range: [0.0, 1.0e5], read_only: false, section: cascade_controller,
   description: Switching gain c2 (eqs. 21-22)}
controller.c3:
  {type: double, unit: 1/s, range: [0.0, 1.0e5], read_only: false, section: cascade_controller,
   description: Pressure loop gain c3 (eq. 29)}
controller.k31:
  {type: double, unit: '1', range: [0.0, 1.0e6], read_only: false, section: cascade_controller,
   description: Coupling gain k31 (eq. 29)}
controller.eps:
  {type: double, unit: m/s, range: [1.0e-6, 10.0], read_only: false, section: cascade_controller,
   description: Boundary layer of tanh(s/eps) (Remark 2)}
controller.acceleration_source:
  {type: string, choices: [desired, observer], read_only: false, section: cascade_controller,
   description: 'Acceleration used in a3 dot: desired (xd ddot, default) or observer model (unstable with solenoid on)'}
controller.f3_floor:
  {type: double, unit: Pa/(s V), range: [1.0, 1.0e12], read_only: false, section: cascade_controller,
   description: Lower bound of f3 in u = ub / f3 (Remark 3), near pressure saturation}
controller.a3_rate_terms:
  {type: string, choices: [eq29, slow_estimates], read_only: true, section: cascade_controller,
   description: 'Estimate rates in a3 dot: eq29 (b1^, b2^, d^ rates as backward differences, as eq. 29) or slow_estimates (left out: the earlier form, without them)'}
estimate_age:
  {type: integer, unit: samples, range: [0, 100], read_only: true, section: shared,
   used_by: [observed_controllers],
   description: 'Realtime: a command is computed as soon as its measurement is in, with the newest observer estimates at most this many samples older (0: its own only); lockstep always waits for its own'}
sample_window:
  {type: integer, unit: samples, range: [1, 1000000], read_only: true, section: shared,
   used_by: [edob_observer, controllers],
   description: 'Largest forward jump of the sample counter taken without confirmation; a larger one is dropped and counted'}
input_limits.max_speed:
  {type: double, unit: m/s, range: [1.0e-3, 100.0], read_only: true, section: shared,
   used_by: [edob_observer, controllers],
   description: 'A measurement with |x2| above this is refused (dropped and counted as out_of_range)'}
input_limits.max_sliding_variable:
  {type: double, unit: m/s, range: [1.0e-3, 1.0e6], read_only: true, section: shared,
   used_by: [edob_observer],
   description: 'A sliding variable (eq. 19) with |s| above this is refused (dropped and counted as out_of_range)'}
state_timeout_samples:
  {type: integer, unit: samples, range: [2, 100], read_only: false, section: shared,
   used_by: [controllers],
   description: 'Realtime: no command for this many sample times (wall clock; no state, or no estimates) makes the controller publish a zero valve command, from a thread of its own'}

pi.kp:
  {type: double, unit: V/m, range: [0.0, 1.0e6], read_only: false, section: pi_controller,
   description: Proportional gain (eq. 35)}
pi.ki:
  {type: double, unit: V/(m s), range: [0.0, 1.0e6], read_only: false, section: pi_controller,
   description: Integral gain (eq. 35)}
pi.kv:
  {type: double, unit: V s/m, range: [0.0, 1.0e6], read_only: false, section: pi_controller,
   description: Velocity feed-forward gain (eq. 35)}

arc.k1:
  {type: double, unit: 1/s, range: [0.0, 1.0e5], read_only: false, section: arc_controller,
   description: 'Slope of z2 = e dot + k1 e (Yao 2000 ARC, reconstruction A6)'}
arc.k2:
  {type: double, unit: N s/m, range: [0.0, 1.0e9], read_only: false, section: arc_controller,
   description: Linear feedback of z2 in the virtual control alpha2 (A8)}
arc.k3:
  {type: double, unit: 1/s, range: [0.0, 1.0e5], read_only: false, section: arc_controller,
   description: Linear feedback of the force error z3 in the valve law (A11)}
arc.step2_weight:
  {type: double, unit: m/N, range: [1.0e-15, 1.0], read_only: false, section: arc_controller,
   description: 'Weight w3 of z3 in V and in the adaptation function (A5, A11)'}
arc.kappa2:
  {type: double, unit: N m/s, range: [1.0e-3, 1.0e15], read_only: false, section: arc_controller,
   description: 'Smoothing of the step-1 robust term h2 tanh(h2 z2 / kappa2) (eps2 = 0.2785 kappa2)'}
arc.kappa3:
  {type: double, unit: N^2/s, range: [1.0e-3, 1.0e20], read_only: false, section: arc_controller,
   description: 'Smoothing of the step-2 robust term h3 tanh(h3 z3 / kappa3) (eps3 = 0.2785 kappa3)'}
arc.uncertainty_force:
  {type: double, unit: N, range: [0.0, 1.0e6], read_only: false, section: arc_controller,
   description: 'delta1: bound of the load not in the adapted model (hysteresis, friction shape)'}
arc.uncertainty_force_rate:
  {type: double, unit: N/s, range: [0.0, 1.0e9], read_only: false, section: arc_controller,
   description: 'delta2: bound of the unmodelled actuator force rate (step-2 robust term)'}
arc.friction_velocity:
  {type: double, unit: m/s, range: [1.0e-5, 1.0], read_only: false, section: arc_controller,
   description: Width vs of the smooth sign tanh(x2 / vs) in the friction regressor}
arc.acceleration_source:
  {type: string, choices: [model, desired], read_only: false, section: arc_controller,
   description: 'x2 dot in the computable part of alpha2 dot: model (F_L - psi theta^) / m or desired xd ddot'}
arc.flow_gain_floor:
  {type: double, unit: N/(s V), range: [1.0, 1.0e12], read_only: false, section: arc_controller,
   description: Lower bound of the force gain g in u = F_L'd / g, near pressure saturation}
arc.adaptation_gain.b1:
  {type: double, unit: N s^4/m^5, range: [0.0, 1.0e16], read_only: false, section: arc_controller,
   description: Adaptation rate of the extension damping b1 (Gamma of A4)}
arc.adaptation_gain.b2:
  {type: double, unit: N s^4/m^5, range: [0.0, 1.0e16], read_only: false, section: arc_controller,
   description: Adaptation rate of the retraction damping b2 (Gamma of A4)}
arc.adaptation_gain.friction:
  {type: double, unit: N/m, range: [0.0, 1.0e12], read_only: false, section: arc_controller,
   description: Adaptation rate of the Coulomb level Af (Gamma of A4)}
arc.adaptation_gain.disturbance:
  {type: double, unit: N/m, range: [0.0, 1.0e12], read_only: false, section: arc_controller,
   description: Adaptation rate of the constant disturbance dn (Gamma of A4)}
arc.lower_bound.b1:
  {type: double, unit: N s^2/m^2, range: [0.0, 1.0e9], read_only: true, section: arc_controller,
   description: theta_min of b1 (projection)}
arc.lower_bound.b2:
  {type: double, unit: N s^2/m^2, range: [0.0, 1.0e9], read_only: true, section: arc_controller,
   description: theta_min of b2 (projection)}
arc.lower_bound.friction:
  {type: double, unit: N, range: [0.0, 1.0e6], read_only: true, section: arc_controller,
   description: theta_min of the Coulomb level Af (projection)}
arc.lower_bound.disturbance:
  {type: double, unit: N, range: [-1.0e6, 1.0e6], read_only: true, section: arc_controller,
   description: theta_min of the constant disturbance dn (projection)}
arc.upper_bound.b1:
  {type: double, unit: N s^2/m^2, range: [0.0, 1.0e9], read_only: true, section: arc_controller,
   description: theta_max of b1 (projection)}
arc.upper_bound.b2:
  {type: double, unit: N s^2/m^2, range: [0.0, 1.0e9], read_only: true, section: arc_controller,
   description: theta_max of b2 (projection)}
arc.upper_bound.friction:
  {type: double, unit: N, range: [0.0, 1.0e6], read_only: true, section: arc_controller,
   description: theta_max of the Coulomb level Af (projection)}
arc.upper_bound.disturbance:
  {type: double, unit: N, range: [-1.0e6, 1.0e6], read_only: true, section: arc_controller,
   description: theta_max of the constant disturbance dn (projection)}
arc.initial_estimate.b1:
  {type: double, unit: N s^2/m^2, range: [0.0, 1.0e9], read_only: true, section: arc_controller,
   description: Initial estimate of b1 (clamped into its bounds)}
arc.initial_estimate.b2:
  {type: double, unit: N s^2/m^2, range: [0.0, 1.0e9], read_only: true, section: arc_controller,
   description: Initial estimate of b2 (clamped into its bounds)}
arc.initial_estimate.friction:
  {type: double, unit: N, range: [0.0, 1.0e6], read_only: true, section: arc_controller,
   description: Initial estimate of the Coulomb level Af (clamped into its bounds)}
arc.initial_estimate.disturbance:
  {type: double, unit: N, range: [-1.0e6, 1.0e6], read_only: true, section: arc_controller,
   description: Initial estimate of the constant disturbance dn (clamped into its bounds)}

obcc.kp:
  {type: double, unit: 1/s^2, range: [0.0, 1.0e8], read_only: false, section: obcc_controller,
   description: 'Outer-loop position gain kp (Pi & Wang 2010 OBCC, reconstruction O3)'}
obcc.kd:
  {type: double, unit: 1/s, range: [0.0, 1.0e5], read_only: false, section: obcc_controller,
   description: Outer-loop velocity gain kd (O3)}
obcc.kf:
  {type: double, unit: 1/s, range: [0.0, 1.0e5], read_only: false, section: obcc_controller,
   description: Inner force-loop rate kf (O4)}
obcc.filter_bandwidth:
  {type: double, unit: rad/s, range: [1.0, 1.0e4], read_only: false, section: obcc_controller,
   description: 'Bandwidth wq of the disturbance observer Q-filter wq^2 / (s + wq)^2 (O2b)'}
obcc.initial_disturbance:
  {type: double, unit: N, range: [-1.0e6, 1.0e6], read_only: true, section: obcc_controller,
   description: Initial estimate of the lumped disturbance D}
obcc.flow_gain_floor:
  {type: double, unit: N/(s V), range: [1.0, 1.0e12], read_only: false, section: obcc_controller,
   description: Lower bound of the force gain g in u = F_L'd / g, near pressure saturation}

# hardware_bridge: the lifecycle node between the loop and a rig's realtime target
bridge.transport:
  {type: string, choices: [udp], read_only: true, section: hardware_bridge,
   description: 'How packets reach the rig''s realtime target (bench protocol v1, docs/BENCH_PROTOCOL.md); udp: one datagram per packet. A CAN or EtherCAT transport would be another choice'}
bridge.target_address:
  {type: string, read_only: true, section: hardware_bridge,
   description: 'Host of the target: command packets go there, and only datagrams from this host are taken (others are counted as foreign)'}
bridge.target_port:
  {type: integer, unit: '1', range: [1, 65535], read_only: true, section: hardware_bridge,
   description: UDP port of the target the command packets go to}
bridge.local_address:
  {type: string, read_only: true, section: hardware_bridge,
   description: 'Address the bridge binds to receive the measurement packets (0.0.0.0: every interface)'}
bridge.local_port:
  {type: integer, unit: '1', range: [0, 65535], read_only: true, section: hardware_bridge,
   description: 'UDP port the bridge receives the measurement packets on (0: one the system chooses, for tests)'}
bridge.configure_timeout:
  {type: double, unit: s, range: [0.01, 60.0], read_only: true, section: hardware_bridge,
   description: 'configure fails unless a valid measurement packet of protocol version 1 comes within this long'}
bridge.device_timeout:
  {type: double, unit: s, range: [0.002, 60.0], read_only: true, section: hardware_bridge,
   description: 'No measurement packet for this long is reported as a silent target (WARN); no commands go out meanwhile, the target''s own watchdog holds the valve'}
bridge.autostart:
  {type: bool, read_only: true, section: hardware_bridge,
   description: 'Configure and activate at start (edob-run with the bench emulator); false: a person does it with ros2 lifecycle set'}
bridge.start_subscribers:
  {type: integer, unit: '1', range: [0, 100], read_only: true, section: hardware_bridge,
   description: 'bridge.autostart: configure and activate once this many nodes subscribe to the measurement'}
bridge.start_delay:
  {type: double, unit: s, range: [0.0, 60.0], read_only: true, section: hardware_bridge,
   description: 'bridge.autostart: then wait this long for the rest of discovery'}
bridge.run_duration:
  {type: double, unit: s, range: [0.0, 1.0e6], read_only: true, section: hardware_bridge,
   description: 'Time of the run from activate after which the bridge sends the safe value and exits 0 (edob-run); 0 runs until stopped'}
bridge.restart_confirm:
  {type: integer, unit: packets, range: [2, 1000], read_only: true, section: hardware_bridge,
   description: 'Consecutive packets behind the newest sequence that make a target restart (re-sync); fewer are replays, dropped and counted'}
bridge.velocity_time_constant:
  {type: double, unit: s, range: [0.0, 1.0], read_only: true, section: hardware_bridge,
   description: 'First-order low-pass on the backward-difference velocity; 0: the plain backward difference (Section 5)'}
scales.adc_bits:
  {type: integer, unit: bit, range: [8, 31], read_only: true, section: hardware_bridge,
   description: 'Resolution of the target''s A/D channels (position, P1, P2, Ps)'}
scales.adc_signed:
  {type: bool, read_only: true, section: hardware_bridge,
   description: 'Counts are two''s complement (-2^(bits-1) .. 2^(bits-1) - 1); false: unipolar 0 .. 2^bits - 1'}
scales.position.offset:
  {type: double, unit: m, range: [-10.0, 10.0], read_only: true, section: hardware_bridge,
   description: Rod position at the lowest count of the position channel}
scales.position.range:
  {type: double, unit: m, range: [1.0e-3, 20.0], read_only: true, section: hardware_bridge,
   description: Rod travel over the whole count range of the position channel}
scales.piston_pressure.offset:
  {type: double, unit: Pa, range: [-1.0e8, 1.0e8], read_only: true, section: hardware_bridge,
   description: P1 at the lowest count of its channel}
scales.piston_pressure.range:
  {type: double, unit: Pa, range: [1.0e5, 1.0e9], read_only: true, section: hardware_bridge,
   description: P1 over the whole count range of its channel}
scales.rod_pressure.offset:
  {type: double, unit: Pa, range: [-1.0e8, 1.0e8], read_only: true, section: hardware_bridge,
   description: P2 at the lowest count of its channel}
scales.rod_pressure.range:
  {type: double, unit: Pa, range: [1.0e5, 1.0e9], read_only: true, section: hardware_bridge,
   description: P2 over the whole count range of its channel}
scales.supply_pressure.offset:
  {type: double, unit: Pa, range: [-1.0e8, 1.0e8], read_only: true, section: hardware_bridge,
   description: Ps at the lowest count of its channel}
scales.supply_pressure.range:
  {type: double, unit: Pa, range: [1.0e5, 1.0e9], read_only: true, section: hardware_bridge,
   description: Ps over the whole count range of its channel (published as measured)}
supervisor.stroke_margin:
  {type: double, unit: m, range: [0.0, 1.0], read_only: true, section: hardware_bridge,
   description: 'Soft stroke limits this far inside each end stop (0 and cylinder.stroke): beyond one the valve is held at 0 V (stroke_limit, ERROR)'}
supervisor.approach_margin:
  {type: double, unit: m, range: [0.0, 1.0], read_only: true, section: hardware_bridge,
   description: 'Within this distance inside a soft limit a command driving further out is refused (0 V; stroke_approach, WARN); one driving back passes'}
supervisor.pressure_max:
  {type: double, unit: Pa, range: [1.0e5, 1.0e9], read_only: true, section: hardware_bridge,
   description: 'P1, P2 or Ps above this holds the valve at 0 V (pressure_limit, ERROR)'}
valve.safe_command:
  {type: double, unit: V, range: [-10.0, 10.0], read_only: true, section: hardware_bridge,
   description: 'The safe value: the valve command that centres the spool (its null). The bridge sends it, with enable 0, whenever the valve must not follow the controller (inactive, e-stop, trips, timeouts). 0 V holds the rod only on a valve without null bias: set the null measured on the rig. Within +-valve.max_command'}
supervisor.slew_rate:
  {type: double, unit: V/s, range: [1.0, 1.0e9], read_only: true, section: hardware_bridge,
   description: 'Fastest change of the valve command; faster ones are ramped (slew_limit, WARN). Going to 0 V is never ramped'}
supervisor.command_timeout_samples:
  {type: integer, unit: samples, range: [2, 1000], read_only: true, section: hardware_bridge,
   description: 'Active: no fresh valve command for this many of the target''s samples holds the valve at 0 V (command_timeout, WARN)'}
topics.bridge_safety:
  {type: string, read_only: true, section: shared,
   used_by: [hardware_bridge, bag_recorder, controllers],
   description: 'Float64MultiArray per sample of the hardware bridge: applied and requested command, enable, trip mask, target status, packets lost (for the recording)'}

# bench_emulator: the rig's realtime target played by a plain process (no ROS)
# Not a ROS node: read by the bench_emulator process through core.config. The physics is that
# of plant_sim's section (cylinder, load, valve_dynamics.natural_frequency and damping_ratio,
# integration_step, initial_position); these are the target's own converters, transducer
# noise and safety controller. docs/BENCH_PROTOCOL.md.
emulator.watchdog_time:
  {type: double, unit: s, range: [0.002, 1.0], read_only: true, section: bench_emulator,
   description: 'No valid command packet for this long sends the valve to 0 V and latches watchdog_tripped until the bridge re-arms (enable 0, then 1)'}
emulator.stroke_margin_low:
  {type: double, unit: m, range: [0.0, 1.0], read_only: true, section: bench_emulator,
   description: 'Stroke limit at this distance from the retracted end stop (x = 0): below it only a voltage that extends (>= 0 V) reaches the valve'}
emulator.stroke_margin_high:
  {type: double, unit: m, range: [0.0, 1.0], read_only: true, section: bench_emulator,
   description: 'Stroke limit at this distance from the extended end stop (x = stroke): beyond it only a voltage that retracts (<= 0 V) reaches the valve'}
emulator.pressure_max:
  {type: double, unit: Pa, range: [1.0e5, 1.0e9], read_only: true, section: bench_emulator,
   description: 'A measured P1, P2 or Ps above this sends the valve to 0 V and latches pressure_limit until the bridge re-arms'}
emulator.valve_dynamics:
  {type: bool, read_only: true, section: bench_emulator,
   description: 'Second-order servo valve of valve_dynamics.natural_frequency and damping_ratio (plant_sim section), whatever valve_dynamics.enabled says'}
emulator.adc_bits:
  {type: integer, unit: bit, range: [8, 24], read_only: true, section: bench_emulator,
   description: 'Resolution of the unipolar A/D of position and pressures (counts 0 .. 2^bits - 1)'}
emulator.dac_bits:
  {type: integer, unit: bit, range: [8, 24], read_only: true, section: bench_emulator,
   description: 'Resolution of the bipolar valve D/A over +-10 V (two''s complement, 0 counts = 0 V)'}
emulator.position_min:
  {type: double, unit: m, range: [-10.0, 10.0], read_only: true, section: bench_emulator,
   description: Rod position at 0 counts of the position A/D}
emulator.position_max:
  {type: double, unit: m, range: [-10.0, 10.0], read_only: true, section: bench_emulator,
   description: Rod position at full scale (2^adc_bits - 1 counts) of the position A/D}
emulator.pressure_full_scale:
  {type: double, unit: Pa, range: [1.0e5, 1.0e9], read_only: true, section: bench_emulator,
   description: 'Pressure at full scale of the P1, P2 and Ps A/D channels (0 Pa at 0 counts)'}
emulator.noise_std.position:
  {type: double, unit: m, range: [0.0, 1.0e-2], read_only: true, section: bench_emulator,
   description: Gaussian noise standard deviation of the position transducer (0 none)}
emulator.noise_std.piston_pressure:
  {type: double, unit: Pa, range: [0.0, 1.0e7], read_only: true, section: bench_emulator,
   description: Gaussian noise standard deviation of the P1 transducer (0 none)}
emulator.noise_std.rod_pressure:
  {type: double, unit: Pa, range: [0.0, 1.0e7], read_only: true, section: bench_emulator,
   description: Gaussian noise standard deviation of the P2 transducer (0 none)}
emulator.noise_std.supply_pressure:
  {type: double, unit: Pa, range: [0.0, 1.0e7], read_only: true, section: bench_emulator,
   description: Gaussian noise standard deviation of the Ps transducer (0 none)}
emulator.noise_seed:
  {type: integer, unit: '1', range: [0, 2147483647], read_only: true, section: bench_emulator,
   description: Seed of the emulator's transducer noise}
