"""Offline evaluation as in the paper's section II.H: segmentation into repetitions, R² and NRMSE
on repetition-averaged curves (Table II), figures in the style of Fig. 2."""
