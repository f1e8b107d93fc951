# Step: hover at start_ned_m, then at step_time_s the reference jumps by step_ned_m (a true
# discontinuity; the new value holds from that instant on). Derivatives are zero away from
# the jump. Local NED (m), heading in rad from north toward east.
type: step
start_ned_m: [0.0, 0.0, -1.5]      # point held before the step, NED m
step_ned_m: [1.0, 0.0, 0.0]        # jump added at step_time_s, NED m (here 1 m north)
step_time_s: 1.0                   # time of the jump, s (>= 0)
yaw_rad: 0.0                       # heading before the step, rad
yaw_step_rad: 0.0                  # jump in heading at step_time_s, rad
