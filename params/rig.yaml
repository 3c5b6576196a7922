# A rig's starting point: load it after the package defaults, then your own file.
#
#   ros2 run edob_hydraulics hardware_bridge --ros-args \
#     --params-file <share>/params/edob_hydraulics.yaml --params-file <share>/params/rig.yaml \
#     --params-file my_rig.yaml
#
# or edob-run --plant bench --params params/rig.yaml. Every node runs on the wall clock; the
# processes on the command's path ask for SCHED_FIFO (one WARN line says how to allow it
# where the OS refuses: an rtprio limit in /etc/security/limits.conf). Precedence (rcl): a
# node's own section of a params file beats a plain -p name:=value, so set the ports as
# -p hardware_bridge:bridge.target_port:=47210 or in your own file's hardware_bridge section.
# Your rig's addresses, ports, scales and supervisor limits go in my_rig.yaml: the values
# below are this package's bench_emulator's, not a rig's.
/**:
  ros__parameters:
    clock_mode: realtime              # a rig cannot run lockstep (the bridge refuses it)
    realtime_priority: 20             # SCHED_FIFO 20 for the bridge and the controller

hardware_bridge:
  ros__parameters:
    bridge:
      target_address: 127.0.0.1       # your target's address
      target_port: 47210              # where your target listens for command packets
      local_address: 127.0.0.1        # on a LAN: 0.0.0.0 or this host's address there
      local_port: 47211               # where your target sends its measurement packets
      configure_timeout: 1.0          # configure fails without a valid v1 measurement within 1 s
      autostart: false                # a person configures and activates a rig
    supervisor:
      stroke_margin: 0.015            # soft limits 15 mm inside the end stops
      approach_margin: 0.02           # no command outwards within 15-35 mm of an end
      pressure_max: 2.7e7             # 270 bar: above Ps and its noise, below the target's limit
      slew_rate: 1.0e4                # V/s
      command_timeout_samples: 5      # 5 ms without a fresh command -> 0 V
