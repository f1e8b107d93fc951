# Figure eight: x = cx + A_n sin(w t), y = cy + A_e sin(2 w t), z = cz, heading psi = w t,
# with w = 2 pi / period_s. Local NED (m).
type: figure8
amplitude_north_m: 2.0             # A_n, half the north-south extent, m (> 0)
amplitude_east_m: 1.0              # A_e, half the east-west extent, m (> 0)
period_s: 8.0                      # time of one full eight, s (> 0)
center_ned_m: [0.0, 0.0, -1.5]     # centre (cx, cy, cz), NED m
