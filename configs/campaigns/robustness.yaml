# Robustness: the figure-8 flown through wind with gusts, a vehicle heavier or lighter and
# with more or less inertia than its file says, lagging motors and a late state. Each draw is
# flown by every controller below (the same wind, vehicle and delays for all).
#
#   companion campaign configs/campaigns/robustness.yaml
#
# Adding a controller or gains file is one line under controllers:.
name: robustness
description: wind to 5 m/s with gusts, mass and inertia +-20 %, motor lag 0-60 ms, latency 0-20 ms
vehicle: f450
seed: 2024
runs: 100
references: [figure8]
sim:
  duration_s: 30
  drag: 0.3                     # N/(m/s): the wind acts through drag (the f450 file has none)
dispersions:
  wind_speed_m_s: {uniform: [0.0, 5.0]}
  wind_direction_deg: {uniform: [0.0, 360.0]}    # toward, clockwise from north
  gust_m_s: {uniform: [0.0, 1.5]}               # 1 sigma per axis, 2 s time constant
  mass_scale: {uniform: [0.8, 1.2]}
  inertia_scale: {uniform: [0.8, 1.2]}
  motor_lag_ms: {uniform: [0.0, 60.0]}
  latency_ms: {uniform: [0.0, 20.0]}
controllers:
  - {label: paper, controller: paper, gains: default}
  - {label: paper + observer, controller: paper, gains: disturbance-observer}   # the extension
  - {label: lee-kf, controller: lee-kf, gains: default}
  - {label: lee-exact, controller: lee-exact, gains: default}
