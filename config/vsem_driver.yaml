# ROS 2 parameters of vsem_driver_node (docs/safety.md, docs/vsem_protocol.md).
#   vsem_driver_node --ros-args --params-file config/vsem_driver.yaml
# Floats must be written with a decimal point (ROS parameter types are strict).
# The bus below is the simulated VSeM's loopback bus (scripts/start_graph.sh --sim sets its port);
# for the real device scripts/start_graph.sh passes config/vsem_driver_device.yaml (socketcan
# can0) after this file. autostart: true configures and activates once the device is heard; with
# false the driver waits for the lifecycle services and ~/set_enabled.
vsem_driver_node:
  ros__parameters:
    can_interface: remote                   # socketcan | remote (loopback server) | virtual
    can_channel: ws://127.0.0.1:54701/      # can0 for socketcan; URL of can_loopback_server
    protocol_file: ''                       # '' = built-in protocol (= config/vsem_protocol.yaml)
    autostart: true                         # configure at start, activate once the device is heard
    autostart_timeout: 5.0                  # s, how long autostart waits for the device
    tick_rate: 200.0                        # Hz, watchdog / timeout checks; period <= timeouts / 4
    # Who may command torque (docs/security.md): any other publisher of /ankle/torque_command
    # -> FAULT_UNAUTHORISED, safe state; with a key file, unsigned / forged / replayed / stale
    # commands are rejected (never sent). Make a key: python -m vsem_driver.command_auth --new-key PATH
    allowed_command_publishers: [msk_node]  # node names (or /namespace/node)
    command_publisher_grace: 0.5            # s, wait for the name of a just-discovered publisher (its commands are held)
    command_key_file: ''                    # '' = commands not authenticated; else a 0600 key file (same as msk_node's)
    command_max_age: 1.0                    # s, with a key: largest |now - header.stamp| accepted
    publish_command_latency: false         # true: ~/command_latency, s from EMG stamp to torque frame sent
    # Timeouts are sized for Python processes on a shared, loaded computer, where a process can
    # stall for 50-100 ms (a 2-core machine running the whole graph); on a dedicated host they
    # can be halved.
    safety:
      max_torque: 120.0                     # N*m, saturation of the torque sent (+-)
      command_limit: 400.0                  # N*m, |command| above: rejected + FAULT_INVALID_COMMAND
      max_torque_rate: 2000.0               # N*m/s, rate limit of the torque sent
      command_timeout: 0.2                  # s, watchdog (no fresh command while enabled)
      min_ankle_angle: -0.52                # rad (-30 deg, plantarflexion), range of motion
      max_ankle_angle: 0.35                 # rad (+20 deg, dorsiflexion), range of motion
      device_heartbeat_timeout: 0.2         # s, no device heartbeat -> FAULT_HEARTBEAT
      state_timeout: 0.1                    # s, no device state frame -> FAULT_STALE_STATE
      motor_enable_timeout: 0.5             # s, motor reported off this long after enable -> FAULT_MOTOR_OFF
