# The device profile of vsem_driver_node: the real VSeM on its CAN bus, with a person wearing it
# (docs/safety.md, "Profiles"). scripts/start_graph.sh without --sim reads this file and no other
# driver file: every parameter the driver reads is here. Floats need a decimal point.
#   vsem_driver_node --ros-args --params-file config/device/vsem_driver.yaml
# The driver configures, activates, and then waits DISARMED: the motor is enabled only by an
# operator's arm (~/set_enabled, the console's a + y), once start_graph.sh reports the graph up.
vsem_driver_node:
  ros__parameters:
    can_interface: socketcan                # python-can interface of the device's bus
    can_channel: can0
    protocol_file: ''                       # '' = built-in protocol (= config/vsem_protocol.yaml)
    autostart: false                        # never arms itself: the operator arms
    autostart_timeout: 5.0                  # s (read only with autostart: true)
    tick_rate: 200.0                        # Hz, watchdog / timeout checks; period <= timeouts / 4
    allowed_command_publishers: [msk_node]  # docs/security.md
    command_publisher_grace: 0.5            # s
    command_key_file: ''                    # '' = commands not authenticated (docs/security.md)
    command_max_age: 1.0                    # s
    publish_command_latency: false
    # Timeouts for a dedicated prosthesis computer with the control nodes under SCHED_FIFO
    # (start_graph.sh --realtime): each value and its reason in docs/safety.md, "Timeouts".
    safety:
      max_torque: 120.0                     # N*m, saturation of the torque sent (+-)
      command_limit: 400.0                  # N*m, |command| above: rejected + FAULT_INVALID_COMMAND
      max_torque_rate: 2000.0               # N*m/s
      command_timeout: 0.1                  # s, watchdog: 10 command periods (100 Hz)
      min_ankle_angle: -0.52                # rad (-30 deg, plantarflexion)
      max_ankle_angle: 0.35                 # rad (+20 deg, dorsiflexion)
      device_heartbeat_timeout: 0.1         # s, 10 heartbeat periods (100 Hz)
      state_timeout: 0.05                   # s, 25 state frame periods (500 Hz)
      motor_enable_timeout: 0.25            # s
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
