# The README's robustness table: one flight per scenario and controller, the figure-8 on an
# F450 with drag 0.3 N/(m/s) (so "calm" still has the drag of the vehicle's own motion):
# calm, a steady wind of 2 and 5 m/s, a 2 m/s wind gusting at 1.5 m/s (1 sigma per axis,
# 2 s time constant), the true vehicle 20 % lighter or heavier than its file, and rotor
# speeds lagging 60 ms. The paper's controller, the disturbance-observer extension and the
# Lee baselines (lee-exact: the exact reference derivatives, whose feed-forward has no drag).
#
#   companion campaign configs/campaigns/robustness-table.yaml --report README.md
name: robustness-table
description: fixed scenarios (wind, gusts, mass, motor lag) x the paper, the extension, Lee
vehicle: f450
references: [figure8]
sim:
  duration_s: 30
  drag: 0.3
  seed: 1
sweep:
  "wind_speed_m_s, gust_m_s, mass_scale, motor_lag_ms":
    - [0.0, 0.0, 1.0, 0.0]
    - [2.0, 0.0, 1.0, 0.0]
    - [5.0, 0.0, 1.0, 0.0]
    - [2.0, 1.5, 1.0, 0.0]
    - [0.0, 0.0, 0.8, 0.0]
    - [0.0, 0.0, 1.2, 0.0]
    - [0.0, 0.0, 1.0, 60.0]
controllers:
  - {label: paper, controller: paper, gains: default}
  - {label: paper + observer, controller: paper, gains: disturbance-observer}
  - {label: lee-kf, controller: lee-kf, gains: default}
  - {label: lee-exact, controller: lee-exact, gains: default}
report:
  - table: robustness
    metric: rms_position_error_m
    pick: value
    scale: 100
    digits: 2
    unit: cm
    rows:
      - {field: wind_speed_m_s, unit: m/s, header: wind}
      - {field: gust_m_s, unit: m/s, header: gust}
      - {field: mass_scale, header: mass / file}
      - {field: motor_lag_ms, unit: ms, header: motor lag}
    columns: gains
