# The quadrotor of Lee, Leok and McClamroch, "Geometric tracking control of a quadrotor UAV on
# SE(3)", CDC 2010 (its simulation section): m = 4.34 kg, J = diag(0.0820, 0.0845, 0.1377),
# d = 0.315 m, c_tf = 8.004e-4 m, "+" layout.
#
# Units are SI. Frames (docs/design.md, "Frames"): body FRD (x forward, y right, z down); rotor thrust
# acts along -z_B.
#
# Rotor order and spins are the paper's: rotor 1 on +x (front), 2 on +y (right), 3 on -x (rear),
# 4 on -y (left); rotors 1 and 3 turn clockwise, 2 and 4 counter-clockwise (seen from above).
# With this project's sign rule (a ccw rotor gives M_z = +c_tf T, a cw rotor -c_tf T; positive
# M_z turns the nose right) Gamma is exactly the paper's
#   [f, M1, M2, M3] = [[1, 1, 1, 1], [0, -d, 0, d], [d, 0, -d, 0], [-c_tf, c_tf, -c_tf, c_tf]] T.

name: lee2010
mass_kg: 4.34                              # kg
inertia_kg_m2: [0.0820, 0.0845, 0.1377]    # kg m^2: principal moments Jxx, Jyy, Jzz (diagonal J)

# The paper's inputs are rotor thrusts, so the motor command maps linearly to thrust:
# thrust = max_thrust_N * ((1 - k) u + k u^2) with k = 0.
thrust_curve_factor: 0.0
motor_time_constant_s: 0.03                # s, first-order rotor-speed lag (the paper has none)
drag_coefficient_N_per_m_s: 0.0            # N per m/s; the paper's model has no drag

# max_thrust_N: N per rotor (4 x 25 N = 100 N, thrust-to-weight 2.35); not given in the paper.
# torque_coefficient_m: c_tf, yaw moment per newton of thrust (m).
rotors:
  - position_frd_m: [0.315, 0.0, 0.0]      # 1 front
    spin: cw
    max_thrust_N: 25.0
    torque_coefficient_m: 8.004e-4
  - position_frd_m: [0.0, 0.315, 0.0]      # 2 right
    spin: ccw
    max_thrust_N: 25.0
    torque_coefficient_m: 8.004e-4
  - position_frd_m: [-0.315, 0.0, 0.0]     # 3 rear
    spin: cw
    max_thrust_N: 25.0
    torque_coefficient_m: 8.004e-4
  - position_frd_m: [0.0, -0.315, 0.0]     # 4 left
    spin: ccw
    max_thrust_N: 25.0
    torque_coefficient_m: 8.004e-4
