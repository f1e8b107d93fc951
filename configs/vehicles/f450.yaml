# F450-class quadrotor: 450 mm frame, about 10-inch props, 4S battery; X layout, PX4 motor order.
#
# Units are SI. Frames (docs/design.md, "Frames"): body FRD (x forward, y right, z down); rotor thrust
# acts along -z_B. The mixing matrix Gamma (sitl_model/vehicle.py) is built from the rotors.
#
# Spin and yaw sign: a positive yaw moment M_z (FRD) turns the nose right, i.e. clockwise seen
# from above. A propeller spinning counter-clockwise seen from above (spin: ccw) pushes the
# airframe clockwise, so it gives M_z = +torque_coefficient_m * thrust; a cw rotor gives
# M_z = -torque_coefficient_m * thrust.

name: f450
mass_kg: 1.5                          # kg, ready to fly with battery
inertia_kg_m2: [0.029, 0.029, 0.055]  # kg m^2: principal moments Jxx, Jyy, Jzz (diagonal J)

# Normalized motor command u in [0, 1] -> thrust = max_thrust_N * ((1 - k) u + k u^2), the
# PX4 THR_MDL_FAC model. k = 0 (PX4's default) is linear, k = 1 pure u^2 (thrust ~ rpm^2 with
# rpm linear in u). Real ESC + fixed-pitch prop sets fall in between; 0.3 is our assumed value
# for this class, not a measurement: measure yours on a thrust stand and set THR_MDL_FAC to it.
thrust_curve_factor: 0.3
motor_time_constant_s: 0.03           # s, first-order lag of rotor speed (thrust goes as speed squared)
drag_coefficient_N_per_m_s: 0.0       # N per m/s of air-relative velocity; 0 = the paper's model

# PX4 quad X (geometry "quad_x"): 1 front-right ccw, 2 rear-left ccw, 3 front-left cw,
# 4 rear-right cw. Arms 0.225 m at 45 degrees: x, y = +-0.225 cos(45 deg) = +-0.159099 m; the
# rotor plane is put through the centre of mass (z does not enter Gamma for untilted rotors).
# max_thrust_N: N per rotor (4 x 8.5 N = 34 N, thrust-to-weight 2.3).
# torque_coefficient_m: yaw moment per newton of thrust, N m / N = m.
rotors:
  - position_frd_m: [0.159099025767, 0.159099025767, 0.0]    # 1 front right
    spin: ccw
    max_thrust_N: 8.5
    torque_coefficient_m: 0.016
  - position_frd_m: [-0.159099025767, -0.159099025767, 0.0]  # 2 rear left
    spin: ccw
    max_thrust_N: 8.5
    torque_coefficient_m: 0.016
  - position_frd_m: [0.159099025767, -0.159099025767, 0.0]   # 3 front left
    spin: cw
    max_thrust_N: 8.5
    torque_coefficient_m: 0.016
  - position_frd_m: [-0.159099025767, 0.159099025767, 0.0]   # 4 rear right
    spin: cw
    max_thrust_N: 8.5
    torque_coefficient_m: 0.016
