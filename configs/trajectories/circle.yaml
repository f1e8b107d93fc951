# Circle: x = cx + r cos(w t), y = cy + r sin(w t), z = cz, heading psi = w t,
# with w = 2 pi / period_s: it turns from north toward east (clockwise seen from above).
# Local NED (m).
type: circle
radius_m: 1.0                      # radius r, m (> 0)
period_s: 6.0                      # time of one lap, s (> 0)
center_ned_m: [0.0, 0.0, -1.5]     # centre (cx, cy, cz), NED m
