# The simulator profile of vsem_driver_node: the simulated VSeM on the loopback CAN bus of
# can_loopback_server, on this shared 2-core development machine (docs/safety.md, "Profiles").
# scripts/start_graph.sh --sim, closed_loop, the tests and the benchmarks read it. It has every
# parameter of config/device/vsem_driver.yaml; the ones that differ, and why
# (test/test_profiles.py checks that this list is exactly the difference):
#   can_interface: the simulator's loopback bus (no CAN hardware here)
#   can_channel: the loopback server's URL (start_graph.sh --sim sets its port)
#   autostart: the demo and the tests arm as soon as the simulated device is heard
#   safety.command_timeout: a Python process on a loaded 2-core machine stalls for 50-100 ms
#   safety.device_heartbeat_timeout: as command_timeout
#   safety.state_timeout: as command_timeout
#   safety.motor_enable_timeout: the frame reader lags the loopback bus by tens of ms
# Floats need a decimal point.
#   vsem_driver_node --ros-args --params-file config/sim/vsem_driver.yaml
vsem_driver_node:
  ros__parameters:
    can_interface: remote                   # socketcan | remote (loopback server) | virtual
    can_channel: ws://127.0.0.1:54701/      # URL of can_loopback_server
    protocol_file: ''                       # '' = built-in protocol (= config/vsem_protocol.yaml)
    autostart: true                         # configure, activate and arm once the device is heard
    autostart_timeout: 5.0                  # s, how long autostart waits for the device
    tick_rate: 200.0                        # Hz, watchdog / timeout checks; period <= timeouts / 4
    allowed_command_publishers: [msk_node]  # docs/security.md
    command_publisher_grace: 0.5            # s
    command_key_file: ''                    # '' = commands not authenticated (docs/security.md)
    command_max_age: 1.0                    # s
    publish_command_latency: false
    safety:
      max_torque: 120.0                     # N*m, saturation of the torque sent (+-)
      command_limit: 400.0                  # N*m, |command| above: rejected + FAULT_INVALID_COMMAND
      max_torque_rate: 2000.0               # N*m/s
      command_timeout: 0.2                  # s, watchdog
      min_ankle_angle: -0.52                # rad (-30 deg, plantarflexion)
      max_ankle_angle: 0.35                 # rad (+20 deg, dorsiflexion)
      device_heartbeat_timeout: 0.2         # s
      state_timeout: 0.1                    # s
      motor_enable_timeout: 0.5             # s
      soft_limit_margin: 0.07               # rad, the envelope near each end (docs/safety.md)
      soft_limit_reserve: 0.02              # rad
      soft_limit_taper: 0.05                # rad
      soft_limit_hold_torque: 25.0          # N*m
      soft_limit_hysteresis: 0.1            # rad
      soft_limit_min_speed: 1.0             # rad/s
      soft_limit_stop_time: 0.08            # s
      soft_limit_lookahead: 0.03            # s
      soft_limit_damping: 3.0               # N*m*s/rad
      soft_limit_release_rate: 100.0        # N*m/s
      ride_through_count: 2                 # stalls ridden through within the window
      ride_through_window: 10.0             # s
      ride_through_max_stall: 1.0           # s
      resume_command_age: 0.1               # s
