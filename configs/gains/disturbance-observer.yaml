# EXTENSION beyond the paper: the default gains (configs/gains/default.yaml) plus a
# disturbance observer (companion/control/disturbance.py): it estimates the acceleration the
# paper's model leaves out (drag in wind, a payload, a mass or thrust scale unlike the vehicle
# file's) from the measured velocity and attitude and the commanded thrust, and subtracts it
# from the input of the paper's projection filter (eq. pos11), so |g1| and with it Lemma 1's
# thrust bounds stay the paper's. Measured (companion sim, F450, t >= 5 s): hover in a steady
# 2.2 m/s wind (--wind 2,1,0 --drag 0.3) 0.00 cm RMS against 8.2 cm without; figure-8 in that
# wind 2.9 cm against 9.4 cm; hover 20 % heavier than the file (--mass-scale 1.2) 0.02 cm
# against 37.7 cm; the clean figure-8 unchanged at 2.0 cm.
# Bandwidth 2/s: the estimate's noise is about bandwidth x velocity noise (0.05 m/s white
# velocity noise: 2.9 cm on the figure-8 at 2/s, 7.7 cm at 5/s); a faster one follows the
# drag changing along a fast path better (figure-8 in wind: 2.3 cm at 5/s).
description: paper controller with the disturbance observer extension (wind, drag, mass error)
paper:
  position:
    k_alpha: 4.5        # 1/s; Lemma 1 needs k_alpha < g - h2 sqrt(1+eps0) - 2 = 4.66
    alpha_x: 1.5        # 1/s; (Gain2) needs alpha_x < 2
    alpha_f: 3.0        # 1/s; (Gain4) needs alpha_f > alpha_x
    stiffness_s2: 2.0   # 1/s^2; the paper's fixed 2 of eq. (pos5) (other values: extension)
    feedback: output    # output: velocity-free (paper); velocity: uses measured velocity
  reference_filters:
    gamma1_s: 0.006      # eq. (pos6)
    gamma2_s: 0.006      # eq. (pos9)
    gamma21_s: 0.006     # eq. (pos12)
    h2_m_s2: 3.0        # assumed bound on |x_d''|, m/s^2
    eps0: 0.1           # projection tolerance; |g1| <= h2 sqrt(1 + eps0)
  attitude_filter:
    gamma3_s: 0.006     # eq. (att4)
    gamma4_s: 0.006
  attitude:
    k_R_N_m: 13.05      # e_R ~ theta / 2 here: about 15 rad/s on roll and pitch
    k_Omega_N_m_s: 0.783
    # --output rates: yaw feedback gain, 1/s (roll and pitch use k_R / k_Omega = 16.7 1/s).
    # Low because a yaw rate loop is slow: ArduCopter's defaults on this vehicle answer in
    # about 1 s, and its own integrated attitude target adds a second loop on top
    rate_yaw_gain_per_s: 0.5
  estimator:
    type: paper         # paper: eqs. (pos6)-(pos10); kalman: extension
  disturbance:
    bandwidth_per_s: 2.0  # L of eq. (ext-d3), 1/s; 0 = off (the paper)
    bound_m_s2: 3.0       # largest |d_hat| kept (anti-windup), m/s^2
  thrust_law: paper
lee:
  # Lee, Leok, McClamroch 2010 baselines on the same vehicle: position 2.5 rad/s, attitude
  # 18 rad/s, damping 0.9 (see companion/control/lee.py)
  k_x_N_per_m: 9.375
  k_v_N_s_per_m: 6.75
  k_R_N_m: 9.396
  k_Omega_N_m_s: 0.9396
