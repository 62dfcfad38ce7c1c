# The simulated person standing on the prosthesis (docs/simulator.md, docs/closed_loop.md): the
# one person of the demo, the tests and the benchmark. The human coupling of the weight-bearing
# tasks, tau_ext = -s*tau_intact + K_h*(theta_intact - theta) + B_h*(w_intact - w), from
# /intact/joint_states. `scripts/start_graph.sh --sim` passes this file after
# config/sim/vsem_sim.yaml (not with --free-foot), and `closed_loop` uses it for its
# weight-bearing trials. Why these values: docs/closed_loop.md, "The human-coupling assumption".
# A test that needs another person names it in a file of its own here (person_firm_grip.yaml).
vsem_sim_node:
  ros__parameters:
    human_coupling_stiffness: 300.0         # K_h, N*m/rad
    human_coupling_damping: 5.0             # B_h, N*m*s/rad
    human_load_scale: 1.0                   # s: the intact torque loads the prosthesis
