# Model parameters for the bundled synthetic subject (docs/synthetic_subject.md): the values of
# config/msk_params.yaml (Table I) with the subject's MVC calibrated from bags/mvc_calibration
# (model.emg.mvc_from_recording, as `closed_loop` does). `scripts/start_graph.sh --sim` uses
# this file when no --params is given and the acquisition node runs (its default source is the
# synthetic subject, config/graph.yaml): with MVC 1.0 V the raw EMG (mV) would give activations
# near zero, and the model's passive torque alone would push the free ankle to its limit.
# Parameters of the EMG-driven musculoskeletal model (Shah, Fleming, Nalam, Huang), read by the
# nodes (as ROS parameters) and by the offline tools (predict, fit, evaluate). Schema, ranges and
# validation: src/emg_ankle_control/emg_ankle_control/model/parameters.py; every parameter is
# described in docs/model.md. SI units: rad, m, N, s. Angles theta_* are the paper's model angle
# theta = pi/2 - clinical ankle angle (shank-foot angle; 90 deg = foot perpendicular).
# Only the model's parameters belong in the '/**' section (unknown names are refused); settings
# of one node go in a section of that node's name.
/**:
  ros__parameters:
    emg:                           # section II.B (applies to raw EMG only)
      highpass_cutoff: 40.0        # Hz, Butterworth high-pass
      highpass_order: 4            # 4th order
      envelope_window: 0.1         # s, causal moving average (100 ms)
      # MVC envelope values, V. 1.0 = no scaling, right for inputs that are already normalised
      # envelopes; raw-EMG users MUST calibrate (activation_node/calibrate_mvc service, or
      # model.emg.mvc_from_recording) and write the values here.
      mvc_dorsiflexor: 0.0004351   # V, tibialis anterior of the synthetic subject
      mvc_plantarflexor: 0.0003211 # V, medial gastrocnemius of the synthetic subject
    activation:                    # eq. 1 (Lloyd & Besier 2003 form), paper values
      alpha: 0.9486
      beta1: -0.056
      beta2: 0.000627
    geometry: paper                # eq. 4 as printed; 'consistent' = TA lengthens in plantarflexion
    theta_ref: 1.2217304763960306  # rad = 70 deg (Table I: plantarflexor theta_ref = dorsiflexor theta_max)
    theta_max: 1.9547687622336491  # rad = 112 deg (Table I: plantarflexor theta_max = dorsiflexor theta_ref)
    dorsiflexor:                   # tibialis anterior
      max_isometric_force: 1800.0  # N, Table I (range 500-4000)
      optimal_fibre_length: 0.065  # m, Table I (range 0.02-0.145)
      max_moment_arm: 0.0449       # m, Table I (range 0.01-0.065)
      pennation_at_optimal: 0.08726646259971647  # rad = 5 deg, TA, Delp et al. 1990
      tendon_slack_length: 0.223   # m, TA, Delp et al. 1990 (cancels out of l_ce: rigid tendon)
      shape_factor: -1.0           # A of eq. 2, -3 < A < 0 (not in the paper; to be fitted)
      delay: 0.04                  # s, d of eq. 1, 0-0.2 (not in the paper; to be fitted)
    plantarflexor:                 # medial gastrocnemius
      max_isometric_force: 4800.0  # N, Table I (range 500-6000)
      optimal_fibre_length: 0.0402 # m, Table I (range 0.02-0.06)
      max_moment_arm: 0.0375       # m, Table I (range 0.01-0.065)
      pennation_at_optimal: 0.29670597283903605  # rad = 17 deg, medial gastrocnemius, Delp et al. 1990
      tendon_slack_length: 0.408   # m, medial gastrocnemius, Delp et al. 1990
      shape_factor: -1.0           # A of eq. 2, -3 < A < 0
      delay: 0.04                  # s, d of eq. 1
    contraction:                   # eqs. 9-11, paper values (Geyer & Herr 2010)
      width: 0.56                  # w of eq. 9
      max_velocity: 10.0           # v_max of eq. 10, optimal fibre lengths per second
      shape_k: 5.0                 # K of eq. 10
      force_n: 1.5                 # N of eq. 10
      passive_strain: 0.56         # eps_pe of eq. 11
