# Target: a smooth random path for a non-cooperative target. Each axis is a sum of
# components_per_axis sinusoids with random amplitudes, periods and phases, scaled by
# construction so that |acceleration| <= max_acc_m_s2 for all t and the path stays within
# max_excursion_m of the centre (vertical_fraction of both, vertically). Heading is a slow
# sinusoid of amplitude heading_amplitude_rad. Local NED (m), heading in rad.
type: target
seed: 0                            # random seed (integer >= 0); load_trajectory(seed=...) overrides it
max_acc_m_s2: 3.0                  # bound on |acceleration|, m/s^2 (> 0)
max_excursion_m: 3.0               # bound on |x - cx| and |y - cy|, m (> 0)
components_per_axis: 3             # sinusoids per axis (1 to 16)
min_period_s: 4.0                  # shortest period of a component, s (> 0)
max_period_s: 12.0                 # longest period of a component, s (>= min_period_s)
vertical_fraction: 0.2             # vertical budget (acceleration, excursion) / horizontal, [0, 1]
center_ned_m: [0.0, 0.0, -1.5]     # centre of the motion, NED m
heading_amplitude_rad: 0.5         # amplitude of the heading sinusoid, rad (>= 0)
heading_period_s: 12.0             # period of the heading sinusoid, s (> 0)
