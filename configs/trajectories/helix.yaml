# Helix: the circle plus a steady climb: x = cx + r cos(w t), y = cy + r sin(w t),
# z = cz - climb_rate_m_s t (z is down, so climbing makes z decrease), heading psi = w t,
# with w = 2 pi / period_s. Local NED (m).
type: helix
radius_m: 1.0                      # radius r, m (> 0)
period_s: 6.0                      # time of one turn, s (> 0)
center_ned_m: [0.0, 0.0, -1.5]     # centre at t = 0 (cx, cy, cz), NED m
climb_rate_m_s: 0.1                # upward speed, m/s (negative descends)
