# The remark after Theorem 2 (docs/filter-constant-sweep.md): smaller filter constants, a
# smaller ultimate bound? All five gammas set equal and swept on the circle (F450, default
# gains otherwise), at two control rates and with and without 1 mm of reference noise; 15 s,
# RMS position error for t >= 5 s.
#
#   companion campaign configs/campaigns/filter-constant-sweep.yaml --report docs/filter-constant-sweep.md
name: filter-constant-sweep
description: all five filter constants equal, swept, at 250 Hz and 1 kHz, clean and noisy
vehicle: f450
references: [circle]
sim:
  duration_s: 15
  seed: 1
sweep:
  "control_rate_hz, physics_rate_hz": [[250, 1000], [1000, 4000]]
  reference_noise_m: [0.0, 0.001]
controllers:
  - label: paper
    controller: paper
    gains: default
    grid:
      "paper.gamma1_s, paper.gamma2_s, paper.gamma21_s, paper.gamma3_s, paper.gamma4_s":
        [0.04, 0.02, 0.01, 0.006, 0.004, 0.003, 0.002, 0.001]
report:
  - table: gamma-sweep
    metric: rms_position_error_m
    pick: value               # one run per cell: inf when it diverged, refused when it raised
    scale: 100
    digits: 2
    rows:
      - {field: control_rate_hz, header: control rate, unit: Hz}
      - {field: reference_noise_m, header: noise, scale: 1000, unit: mm}
    columns: gains.paper.gamma1_s
