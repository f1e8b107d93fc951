# Gains for the Lee 2010 vehicle (configs/vehicles/lee2010.yaml: m = 4.34 kg,
# J = diag(0.0820, 0.0845, 0.1377) kg m^2). The paper's position loop is normalised by mass,
# so its gains carry over from the F450; the attitude gains are scaled with the inertia
# (J_xx 0.082 / 0.029) to keep the same bandwidth. The Lee baseline uses Lee et al.'s own
# gains (k_x = 16 m, k_v = 5.6 m, k_R = 8.81, k_Omega = 2.54).
description: default (tuned) constants on the Lee 2010 vehicle
paper:
  position: {k_alpha: 4.5, alpha_x: 1.5, alpha_f: 3.0}
  reference_filters: {gamma1_s: 0.006, gamma2_s: 0.006, gamma21_s: 0.006, h2_m_s2: 3.0, eps0: 0.1}
  attitude_filter: {gamma3_s: 0.006, gamma4_s: 0.006}
  attitude: {k_R_N_m: 36.9, k_Omega_N_m_s: 2.21}
lee:
  k_x_N_per_m: 69.44
  k_v_N_s_per_m: 24.30
  k_R_N_m: 8.81
  k_Omega_N_m_s: 2.54
