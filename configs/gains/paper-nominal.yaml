# The paper's nominal constants as an independent study of the paper used them (PAPER_NOTES,
# "Figures from the study"), F450. At 250 Hz: 5.1 cm RMS on the figure-8, 2.4 cm on the circle.
description: the paper's nominal constants (all five gammas 0.01 s), F450
paper:
  position: {k_alpha: 4.0, alpha_x: 0.5, alpha_f: 3.0}
  reference_filters: {gamma1_s: 0.01, gamma2_s: 0.01, gamma21_s: 0.01, h2_m_s2: 3.0, eps0: 0.1}
  attitude_filter: {gamma3_s: 0.01, gamma4_s: 0.01}
  attitude: {k_R_N_m: 13.05, k_Omega_N_m_s: 0.783}
