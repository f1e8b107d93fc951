# EXTENSION beyond the paper, for a target seen at about 30 Hz with +-20 % jitter and 2 mm of
# position noise (F450): a constant-jerk Kalman filter on the samples replaces the paper's
# derivative filters and feeds the same projection filter (so thrust stays positive and
# bounded), the position loop uses the measured velocity, and the position stiffness is a
# parameter (2 here, the paper's value, which the sweep of scripts/noisy_references.py found
# best once the Kalman filter was in). The Lee baseline's Kalman filter is set alike.
description: extended controller (Kalman estimator) for noisy (2 mm), low-rate (30 Hz) targets
paper:
  position: {k_alpha: 4.0, alpha_x: 1.5, alpha_f: 3.0, stiffness_s2: 2.0, feedback: velocity}
  reference_filters: {gamma21_s: 0.04, h2_m_s2: 3.0, eps0: 0.1}
  attitude_filter: {gamma3_s: 0.01, gamma4_s: 0.01}
  attitude: {k_R_N_m: 13.05, k_Omega_N_m_s: 0.783}
  estimator: {type: kalman, snap_psd: 100.0, measurement_sigma_m: 0.002}
lee:
  kalman_snap_psd: 100.0
  kalman_measurement_sigma_m: 0.002
