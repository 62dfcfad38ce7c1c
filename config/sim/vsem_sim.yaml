# ROS 2 parameters of vsem_sim_node, the simulated VSeM (docs/simulator.md).
#   vsem_sim_node --ros-args --params-file config/vsem_sim.yaml
# Floats must be written with a decimal point (ROS parameter types are strict).
vsem_sim_node:
  ros__parameters:
    can_interface: remote                   # the loopback server of can_loopback_server
    can_channel: ws://127.0.0.1:54701/
    protocol_file: ''                       # '' = built-in protocol (= config/vsem_protocol.yaml)
    seed: 0                                 # loadcell noise seed
    initial_angle: 0.0                      # rad, clinical
    host_heartbeat_timeout: 0.2             # s, motor off without host heartbeat
    # Human coupling tau_ext = -s*tau_intact + K_h*(theta_intact - theta) + B_h*(w_intact - w),
    # from /intact/joint_states; all 0 = off (seated open-loop task). Run-time settable.
    human_coupling_stiffness: 0.0           # K_h, N*m/rad, [0, 2000]
    human_coupling_damping: 0.0             # B_h, N*m*s/rad, [0, 200]
    human_load_scale: 0.0                   # s, [0, 2]; 1 = the intact torque loads the prosthesis
    inject_fault: ''                        # silence | corrupt | fault_bits:<n> | motor_off | clear (run-time)
    model:                                  # assumed generic powered ankle (docs/simulator.md)
      joint_inertia: 0.012                  # kg*m^2, foot + ankle output
      joint_damping: 0.5                    # N*m*s/rad
      joint_stiffness: 40.0                 # N*m/rad, passive return toward 0 rad
      motor_inertia: 0.05                   # kg*m^2, reflected to the joint
      motor_damping: 2.0                    # N*m*s/rad, reflected
      series_stiffness: 600.0               # N*m/rad, series elastic element
      series_damping: 1.0                   # N*m*s/rad
      end_stop_min: -0.6                    # rad (-34 deg)
      end_stop_max: 0.4                     # rad (+23 deg)
      end_stop_stiffness: 3000.0            # N*m/rad
      end_stop_damping: 5.0                 # N*m*s/rad, while penetrating
      torque_bandwidth: 30.0                # Hz, first-order torque loop
      transport_delay: 0.002                # s
      max_motor_torque: 150.0               # N*m, actuator peak torque
      encoder_counts: 16384                 # counts/rev (14 bit)
      loadcell_noise: 0.2                   # N*m, standard deviation
      torque_constant: 5.0                  # N*m/A at the joint
      step: 0.0005                          # s, integration step
