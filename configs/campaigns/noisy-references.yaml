# Noisy, low-rate references (docs/noisy-references.md): the paper's controller against
# lee-kf and the extension. A target seen at 30 Hz with +-20 % jitter in its sample interval
# and white position noise of 2 or 10 mm per axis; F450, 250 Hz control, 30 s, errors against
# the true path for t >= 5 s. Each method flies its grid of constants in every scenario; the
# report keeps each method's best run per scenario (runs that diverged left out).
#
#   companion campaign configs/campaigns/noisy-references.yaml --report docs/noisy-references.md
#
# Every run flies seed 1: the same noise for every method, and (companion sim's seed is also
# the target trajectory's) the random target of seed 1.
name: noisy-references
description: noisy, low-rate references; paper vs extension vs lee-kf, best constants each
vehicle: f450
references: [circle, target]
sim:
  duration_s: 30
  reference_rate_hz: 30
  reference_jitter: 0.2
  seed: 1
sweep:
  reference_noise_m: [0.002, 0.01]
controllers:
  - label: lee-kf
    controller: lee-kf
    gains: default
    grid:
      lee.kalman.snap_psd: [1.0, 5.0, 20.0, 100.0]
      lee.kalman.measurement_sigma_m: [0.002, 0.01]
  - label: paper
    controller: paper
    gains: default
    grid:
      "paper.gamma1_s, paper.gamma2_s, paper.gamma21_s": [0.02, 0.05, 0.1]
      "paper.gamma3_s, paper.gamma4_s": [0.02, 0.05]
  - label: lee-kf (gains tuned)
    # the baseline with its position gains swept too (k_x 6.25 to 36, k_v 2 to 4.5 per kg):
    # stiffer and far less damped than the shipped 2.5 rad/s, damping 0.9
    controller: lee-kf
    gains: default
    set:
      lee.kalman.measurement_sigma_m: $reference_noise_m
    grid:
      lee.k_x_N_per_m: [9.375, 24.0, 37.5, 54.0]
      lee.k_v_N_s_per_m: [3.0, 5.25, 6.75]
      lee.kalman.snap_psd: [20.0, 100.0]
  - label: extension
    controller: paper
    gains: default
    set:
      paper.estimator: kalman                           # the Kalman estimator (extension)
      paper.feedback: velocity                          # measured velocity in the position loop
      paper.alpha_x: 1.99                               # (Gain2): < 2
      paper.alpha_f: 4.0                                # (Gain4): > alpha_x
      paper.h2_m_s2: 2.5                                # the target's peak: 2.57 m/s^2
      paper.gamma21_s: 0.05
      paper.gamma3_s: 0.01
      paper.gamma4_s: 0.01
      paper.kalman.snap_psd: 100.0
      paper.kalman.measurement_sigma_m: $reference_noise_m   # the scenario's own noise
    grid:
      # k_alpha = 0.99 (g - h2 sqrt(1 + eps0) - stiffness): just inside Lemma 1
      "paper.stiffness_s2, paper.k_alpha": [[1.0, 6.12], [2.0, 5.13]]
      paper.saturation_length_m: [0.4, 0.5, 0.7, 1.0]   # tanh(e_x / l); 1: the paper's
report:
  - table: best-per-method
    metric: rms_position_error_m
    pick: best
    positive_thrust: true     # a best run with thrust <= 0 is shown with the best with thrust > 0
    scale: 100
    digits: 2
    unit: cm
    rows:
      - {field: reference}
      - {field: reference_noise_m, scale: 1000, unit: mm}
    row_header: scenario
    columns: gains
    headers: {paper: paper (tuned)}
    ratio: [extension, lee-kf]
