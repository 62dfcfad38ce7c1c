# Fitted by `fit` (emg-ankle, eq. 13): method de-p5, seed 0
# trials: ceinms-rt-subject06-walk36 [0:36.57 s]
# fixed: none
# training error 125.668 N^2 m^2, RMSE 11.21 N m, R^2 0.8530; on a bound: dorsiflexor.max_isometric_force, dorsiflexor.optimal_fibre_length, theta_ref, theta_max, dorsiflexor.shape_factor, plantarflexor.shape_factor
/**:
  ros__parameters:
    emg:
      highpass_cutoff: 40.0  # [5, 200] Hz: cut-off of the Butterworth high-pass of the raw EMG (II.B)
      highpass_order: 4  # [1, 8]: order of the Butterworth high-pass (II.B)
      envelope_window: 0.1  # [0.005, 1] s: length of the causal moving average of the rectified EMG (II.B)
      mvc_dorsiflexor: 1.0  # [1e-09, 100] V: MVC envelope value of the tibialis anterior channel (1 for envelopes)
      mvc_plantarflexor: 1.0  # [1e-09, 100] V: MVC envelope value of the medial gastrocnemius channel (1 for envelopes)
    activation:
      alpha: 0.9486  # [0, 2]: alpha of eq. 1
      beta1: -0.056  # [-2, 2]: beta_1 of eq. 1
      beta2: 0.000627  # [-1, 1]: beta_2 of eq. 1
    geometry: paper  # one of paper, consistent: eq. 4 as printed (paper) or with the dorsiflexor lengthening in plantarflexion (consistent); docs/model.md
    theta_ref: 2.269  # [1.2217, 2.269] rad: theta_ref of the plantarflexor = theta_max of the dorsiflexor (eq. 4), model angle, Table I (70-130 deg)
    theta_max: 1.2217  # [1.2217, 2.269] rad: theta_max of the plantarflexor = theta_ref of the dorsiflexor (eqs. 3-4), model angle, Table I (70-130 deg)
    dorsiflexor:
      max_isometric_force: 4000.0  # [500, 4000] N: F_max of the dorsiflexor (eq. 8), Table I
      optimal_fibre_length: 0.145  # [0.02, 0.145] m: l_o of the dorsiflexor (eqs. 4, 6, 9, 11), Table I
      max_moment_arm: 0.010376123028016722  # [0.01, 0.065] m: r_max of the dorsiflexor (eq. 3), Table I
      pennation_at_optimal: 0.08726646259971647  # [0, 0.523599] rad: phi_ref of the dorsiflexor (eqs. 4, 6); tibialis anterior, Delp 1990
      tendon_slack_length: 0.223  # [0, 0.6] m: l_slack of the dorsiflexor (eq. 4, rigid tendon); tibialis anterior, Delp 1990
      shape_factor: -2.999997  # (-3, 0): A of the dorsiflexor, non-linear shape factor (eq. 2), -3 < A < 0
      delay: 0.045562896018519976  # [0, 0.2] s: electromechanical delay d of the dorsiflexor (eq. 1)
    plantarflexor:
      max_isometric_force: 4539.716748107228  # [500, 6000] N: F_max of the plantarflexor (eq. 8), Table I
      optimal_fibre_length: 0.05875993752274618  # [0.02, 0.06] m: l_o of the plantarflexor (eqs. 4, 6, 9, 11), Table I
      max_moment_arm: 0.019271024953507257  # [0.01, 0.065] m: r_max of the plantarflexor (eq. 3), Table I
      pennation_at_optimal: 0.29670597283903605  # [0, 0.523599] rad: phi_ref of the plantarflexor (eqs. 4, 6); medial gastrocnemius, Delp 1990
      tendon_slack_length: 0.408  # [0, 0.6] m: l_slack of the plantarflexor (eq. 4, rigid tendon); medial gastrocnemius, Delp 1990
      shape_factor: -2.999997  # (-3, 0): A of the plantarflexor, non-linear shape factor (eq. 2), -3 < A < 0
      delay: 0.1534721299342393  # [0, 0.2] s: electromechanical delay d of the plantarflexor (eq. 1)
    contraction:
      width: 0.56  # [0.1, 2]: w of the force-length curve (eq. 9)
      max_velocity: 10.0  # [1, 30] l_o/s: v_max of eq. 10 in optimal fibre lengths per second
      shape_k: 5.0  # [0.1, 20]: K of the force-velocity curve (eq. 10)
      force_n: 1.5  # [1, 3]: N, eccentric force enhancement of eq. 10
      passive_strain: 0.56  # [0.1, 2]: eps_pe, reference strain of the parallel element (eq. 11)
