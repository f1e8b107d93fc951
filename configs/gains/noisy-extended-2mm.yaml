# EXTENSION beyond the paper, for a target seen at about 30 Hz with +-20 % jitter and 2 mm of
# position noise (F450), picked by the noisy-references campaign (docs/noisy-references.md):
# circle 0.73 cm, target 1.18 cm (lee-kf 1.15 and 2.27 cm), commanded thrust positive throughout.
# - a constant-jerk Kalman filter on the samples replaces the paper's derivative filters and
#   feeds the same projection filter (so |g1| <= h2 sqrt(1 + eps0): thrust positive, bounded);
# - the position loop uses the measured velocity;
# - stiffness k_x 1 (below the paper's 2: the budget goes to k_alpha), and k_alpha close under Lemma 1's cap
#   g - h2 sqrt(1 + eps0) - k_x (margin about 0.06 m/s^2: |f_d| >= 0.1 N in the worst case);
# - h2 2.5 m/s^2 (|g1| <= 2.62) covers the built-in target's peak acceleration (2.57 m/s^2 at
#   seed 1, the campaign's);
# - saturation length 0.7 m: tanh(e_x / 0.7) for the paper's tanh(e_x), the small-error
#   stiffness scaled by 1 / 0.7 while Lemma 1's bounds stay (docs/paper-notes.md, "eq. (pos5):
#   saturation length"). 0.4 is best on the smooth circle and target (0.66, 0.89 cm) but worse
#   on a 10 Hz takeoff-hover-landing log (1.6 cm against 1.0 at 0.7): 0.7 is the robust pick;
# - alpha_x 1.99 (Gain2 needs < 2), alpha_f 4 (Gain4 needs > alpha_x).
# The Lee baseline's Kalman filter is set alike.
description: extended controller (Kalman estimator) for noisy (2 mm), low-rate (30 Hz) targets
paper:
  position: {k_alpha: 6.12, alpha_x: 1.99, alpha_f: 4.0, stiffness_s2: 1.0, saturation_length_m: 0.7,
             feedback: velocity}
  reference_filters: {gamma21_s: 0.05, h2_m_s2: 2.5, eps0: 0.1}
  attitude_filter: {gamma3_s: 0.01, gamma4_s: 0.01}
  attitude: {k_R_N_m: 13.05, k_Omega_N_m_s: 0.783}
  estimator: {type: kalman, snap_psd: 100.0, measurement_sigma_m: 0.002}
lee:
  kalman_snap_psd: 100.0
  kalman_measurement_sigma_m: 0.002
