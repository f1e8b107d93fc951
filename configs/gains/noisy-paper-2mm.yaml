# The paper's controller (no extension) tuned for a target seen at about 30 Hz with +-20 %
# jitter and 2 mm of position noise (F450). Found by the noisy-references campaign: the
# derivative filters amplify noise by about 1 / (gamma1 gamma2), so they need much longer time
# constants than on clean samples (docs/paper-notes.md, "Noisy samples"); the nominal 0.01 s diverges here.
description: paper's controller for noisy (2 mm), low-rate (30 Hz) targets
paper:
  position: {k_alpha: 4.5, alpha_x: 1.5, alpha_f: 3.0}
  reference_filters: {gamma1_s: 0.05, gamma2_s: 0.05, gamma21_s: 0.05, h2_m_s2: 3.0, eps0: 0.1}
  attitude_filter: {gamma3_s: 0.05, gamma4_s: 0.05}
  attitude: {k_R_N_m: 13.05, k_Omega_N_m_s: 0.783}
lee:
  kalman_snap_psd: 20.0
  kalman_measurement_sigma_m: 0.002
