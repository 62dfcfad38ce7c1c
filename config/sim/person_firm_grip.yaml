# A second simulated person for the tests that load the actuator to max_torque in place: a stiff
# grip of the leg on the prosthesis (K_h 2000 N*m/rad holds 120 N*m within 0.06 rad of the intact
# angle), so the loadcell reaches the saturation without the ankle moving into the envelope of
# the range of motion. Passed after config/sim/person.yaml (the person of the demo, the tests
# and the benchmark), it changes only the coupling's stiffness and damping.
vsem_sim_node:
  ros__parameters:
    human_coupling_stiffness: 2000.0        # K_h, N*m/rad
    human_coupling_damping: 20.0            # B_h, N*m*s/rad
