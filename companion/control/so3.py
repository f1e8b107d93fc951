"""SO(3) tools: hat/vee, exp/log, the paper's Appendix A error functions, quaternions.

The one home of these functions in the project; the controller, the baselines, the physics
and the tools all call them. Rotations are ``Mat3`` tuples (row-major, see ``linalg3``); ``R``
maps body FRD vectors to local NED (docs/design.md, "Frames").

Appendix A of the paper, for a current attitude ``R2`` and a desired one ``R1``
(we write ``Q = R1^T R2`` and ``theta`` its rotation angle):

- eq. (A1) ``Psi(R2, R1) = 2 - sqrt(1 + tr Q)``                 (= 2 - 2|cos(theta/2)|)
- eq. (A2) ``e_R(R2, R1) = (Q - Q^T)^vee / (2 sqrt(1 + tr Q))``  (|e_R| = sin(theta/2))
- eq. (A3) ``e_Omega(R2, W2, R1, W1) = W2 - R2^T R1 W1``
- eq. (A7) ``E(R2, R1) = (tr(Q) I - Q^T + 2 e_R e_R^T) / (2 sqrt(1 + tr Q))``

At theta = 180 degrees (tr Q = -1, the one point Theorem 1 excludes with Psi < 2) e_R and E are
0/0. The denominator is floored at ``sqrt(_TRACE_FLOOR)`` so nothing divides by zero: e_R tends
to its true value sin(theta/2) up to a fraction of a degree from 180, and is zero exactly there
(the antisymmetric part vanishes), which the controllers handle as the unstable equilibrium it
is (any perturbation leaves it).
"""

from __future__ import annotations

import math

from companion.control.linalg3 import IDENTITY, Mat3, Vec3, mat_t_mul, mat_t_vec, mat_vec, sub

_TRACE_FLOOR = 1e-12  # floor on 1 + tr(Q) in e_R and E (see the module docstring)


def hat(w: Vec3) -> Mat3:
    """The skew-symmetric matrix of ``w``: ``hat(w) v = w x v``."""
    x, y, z = w
    return (0.0, -z, y, z, 0.0, -x, -y, x, 0.0)


def vee(s: Mat3) -> Vec3:
    """Inverse of :func:`hat` (of the antisymmetric part of ``s``)."""
    return (0.5 * (s[7] - s[5]), 0.5 * (s[2] - s[6]), 0.5 * (s[3] - s[1]))


def _rodrigues(t2: float) -> tuple[float, float]:
    """``(sin(t) / t, (1 - cos t) / t^2)`` for ``t^2 = t2``; a Taylor series to O(t^4) near 0."""
    if t2 < 1e-8:
        return 1.0 - t2 / 6.0, 0.5 - t2 / 24.0
    t = math.sqrt(t2)
    return math.sin(t) / t, (1.0 - math.cos(t)) / t2


def exp(w: Vec3) -> Mat3:
    """Rotation matrix of the rotation vector ``w`` (rad), Rodrigues' formula."""
    x, y, z = w
    a, b = _rodrigues(x * x + y * y + z * z)
    bxy, bxz, byz = b * x * y, b * x * z, b * y * z
    return (
        1.0 - b * (y * y + z * z), bxy - a * z, bxz + a * y,
        bxy + a * z, 1.0 - b * (x * x + z * z), byz - a * x,
        bxz - a * y, byz + a * x, 1.0 - b * (x * x + y * y),
    )


def mul_exp(r: Mat3, w: Vec3) -> Mat3:
    """``r exp(w)``: :func:`exp` and ``linalg3.mat_mul`` in one, with the same operations in
    the same order (the same floats), without the intermediate matrix (the attitude filter
    steps ``R_d`` on the group with it at every control step)."""
    x, y, z = w
    a, b = _rodrigues(x * x + y * y + z * z)
    bxy, bxz, byz = b * x * y, b * x * z, b * y * z
    e0, e1, e2 = 1.0 - b * (y * y + z * z), bxy - a * z, bxz + a * y
    e3, e4, e5 = bxy + a * z, 1.0 - b * (x * x + z * z), byz - a * x
    e6, e7, e8 = bxz - a * y, byz + a * x, 1.0 - b * (x * x + y * y)
    r0, r1, r2, r3, r4, r5, r6, r7, r8 = r
    return (
        r0 * e0 + r1 * e3 + r2 * e6, r0 * e1 + r1 * e4 + r2 * e7, r0 * e2 + r1 * e5 + r2 * e8,
        r3 * e0 + r4 * e3 + r5 * e6, r3 * e1 + r4 * e4 + r5 * e7, r3 * e2 + r4 * e5 + r5 * e8,
        r6 * e0 + r7 * e3 + r8 * e6, r6 * e1 + r7 * e4 + r8 * e7, r6 * e2 + r7 * e5 + r8 * e8,
    )


def log(r: Mat3) -> Vec3:
    """Rotation vector (rad, angle in [0, pi]) of the rotation ``r``; robust near pi."""
    w, x, y, z = rotation_to_quaternion(r)  # w >= 0
    s = math.sqrt(x * x + y * y + z * z)  # sin(theta / 2)
    if s < 1e-12:
        k = 2.0 / w  # theta / s -> 2 / cos(theta / 2) as theta -> 0
    else:
        k = 2.0 * math.atan2(s, w) / s
    return (k * x, k * y, k * z)


def rotation_angle(r1: Mat3, r2: Mat3) -> float:
    """Geodesic angle (rad, in [0, pi]) between two rotations."""
    a0, a1, a2, a3, a4, a5, a6, a7, a8 = r1
    b0, b1, b2, b3, b4, b5, b6, b7, b8 = r2
    # the trace of R1^T R2: the diagonal of linalg3.mat_t_mul, the same operations
    c = 0.5 * ((a0 * b0 + a3 * b3 + a6 * b6) + (a1 * b1 + a4 * b4 + a7 * b7)
               + (a2 * b2 + a5 * b5 + a8 * b8) - 1.0)
    return math.acos(max(-1.0, min(1.0, c)))


def psi(r2: Mat3, r1: Mat3) -> float:
    """Configuration error, eq. (A1): ``Psi(R2, R1) = 2 - sqrt(1 + tr(R1^T R2))``."""
    q = mat_t_mul(r1, r2)
    return 2.0 - math.sqrt(max(1.0 + q[0] + q[4] + q[8], 0.0))


def attitude_error(r2: Mat3, r1: Mat3) -> Vec3:
    """Attitude error vector, eq. (A2): ``e_R(R2, R1)``, with |e_R| = sin(theta / 2)."""
    q = mat_t_mul(r1, r2)
    k = 0.5 / math.sqrt(max(1.0 + q[0] + q[4] + q[8], _TRACE_FLOOR))
    return (k * (q[7] - q[5]), k * (q[2] - q[6]), k * (q[3] - q[1]))


def attitude_error_and_E(r2: Mat3, r1: Mat3) -> tuple[Vec3, Mat3, float]:
    """``e_R(R2, R1)`` (A2), ``E(R2, R1)`` (A7) and ``Psi(R2, R1)`` (A1), sharing the work."""
    q = mat_t_mul(r1, r2)
    tr = q[0] + q[4] + q[8]
    s = math.sqrt(max(1.0 + tr, _TRACE_FLOOR))
    k = 0.5 / s
    ex, ey, ez = k * (q[7] - q[5]), k * (q[2] - q[6]), k * (q[3] - q[1])
    # eq. (A7): E = (tr(R2^T R1) I - R2^T R1 + 2 e_R e_R^T) / (2 sqrt(1 + tr)), R2^T R1 = Q^T
    e_mat = (
        k * (tr - q[0] + 2.0 * ex * ex), k * (-q[3] + 2.0 * ex * ey), k * (-q[6] + 2.0 * ex * ez),
        k * (-q[1] + 2.0 * ey * ex), k * (tr - q[4] + 2.0 * ey * ey), k * (-q[7] + 2.0 * ey * ez),
        k * (-q[2] + 2.0 * ez * ex), k * (-q[5] + 2.0 * ez * ey), k * (tr - q[8] + 2.0 * ez * ez),
    )
    return (ex, ey, ez), e_mat, 2.0 - math.sqrt(max(1.0 + tr, 0.0))


def attitude_error_and_E_times(r2: Mat3, r1: Mat3, w: Vec3) -> tuple[Vec3, Vec3]:
    """``(e_R(R2, R1), E(R2, R1) w)``: :func:`attitude_error_and_E` followed by
    ``linalg3.mat_vec(E, w)``, the same operations in the same order (the same floats),
    without building E (the attitude filter needs only its product with Omega_d)."""
    q0, q1, q2, q3, q4, q5, q6, q7, q8 = mat_t_mul(r1, r2)  # Q = R1^T R2
    tr = q0 + q4 + q8
    k = 0.5 / math.sqrt(max(1.0 + tr, _TRACE_FLOOR))
    ex, ey, ez = k * (q7 - q5), k * (q2 - q6), k * (q3 - q1)
    wx, wy, wz = w
    return (ex, ey, ez), (
        k * (tr - q0 + 2.0 * ex * ex) * wx + k * (-q3 + 2.0 * ex * ey) * wy
        + k * (-q6 + 2.0 * ex * ez) * wz,
        k * (-q1 + 2.0 * ey * ex) * wx + k * (tr - q4 + 2.0 * ey * ey) * wy
        + k * (-q7 + 2.0 * ey * ez) * wz,
        k * (-q2 + 2.0 * ez * ex) * wx + k * (-q5 + 2.0 * ez * ey) * wy
        + k * (tr - q8 + 2.0 * ez * ez) * wz,
    )


def E_matrix(r2: Mat3, r1: Mat3) -> Mat3:  # noqa: N802 - the paper's name
    """``E(R2, R1)`` of eq. (A7): ``d/dt e_R = E e_Omega`` (eq. A5), ``|E| <= 1/2``."""
    return attitude_error_and_E(r2, r1)[1]


def angular_velocity_error(r2: Mat3, omega2: Vec3, r1: Mat3, omega1: Vec3) -> Vec3:
    """Angular velocity error, eq. (A3): ``e_Omega = Omega2 - R2^T R1 Omega1`` (rad/s)."""
    return sub(omega2, mat_t_vec(r2, mat_vec(r1, omega1)))


def quaternion_to_rotation(q) -> Mat3:
    """Rotation matrix of a quaternion ``[w, x, y, z]`` (MAVLink order, Hamilton, body->NED).

    The quaternion is normalised first; a zero or non-finite quaternion raises ValueError.
    """
    w, x, y, z = (float(c) for c in q)
    n2 = w * w + x * x + y * y + z * z
    if not (n2 > 1e-12 and math.isfinite(n2)):
        raise ValueError(f"quaternion {tuple(q)} has no direction (norm^2 = {n2})")
    s = 2.0 / n2
    wx, wy, wz = s * w * x, s * w * y, s * w * z
    xx, xy, xz = s * x * x, s * x * y, s * x * z
    yy, yz, zz = s * y * y, s * y * z, s * z * z
    return (
        1.0 - (yy + zz), xy - wz, xz + wy,
        xy + wz, 1.0 - (xx + zz), yz - wx,
        xz - wy, yz + wx, 1.0 - (xx + yy),
    )


def rotation_to_quaternion(r: Mat3) -> tuple[float, float, float, float]:
    """Unit quaternion ``[w, x, y, z]`` with ``w >= 0`` of a rotation matrix (Shepperd)."""
    m00, m01, m02, m10, m11, m12, m20, m21, m22 = r
    tr = m00 + m11 + m22
    if tr > 0.0:
        s = 2.0 * math.sqrt(1.0 + tr)
        w, x, y, z = 0.25 * s, (m21 - m12) / s, (m02 - m20) / s, (m10 - m01) / s
    elif m00 > m11 and m00 > m22:
        s = 2.0 * math.sqrt(max(1.0 + m00 - m11 - m22, 1e-300))
        w, x, y, z = (m21 - m12) / s, 0.25 * s, (m01 + m10) / s, (m02 + m20) / s
    elif m11 > m22:
        s = 2.0 * math.sqrt(max(1.0 + m11 - m00 - m22, 1e-300))
        w, x, y, z = (m02 - m20) / s, (m01 + m10) / s, 0.25 * s, (m12 + m21) / s
    else:
        s = 2.0 * math.sqrt(max(1.0 + m22 - m00 - m11, 1e-300))
        w, x, y, z = (m10 - m01) / s, (m02 + m20) / s, (m12 + m21) / s, 0.25 * s
    if w < 0.0:
        w, x, y, z = -w, -x, -y, -z
    n = math.sqrt(w * w + x * x + y * y + z * z)
    return (w / n, x / n, y / n, z / n)


def euler_to_rotation(roll: float, pitch: float, yaw: float) -> Mat3:
    """``R = Rz(yaw) Ry(pitch) Rx(roll)`` (aerospace ZYX, rad), body FRD -> NED."""
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    return (
        cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr,
        sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr,
        -sp, cp * sr, cp * cr,
    )


def rotation_to_euler(r: Mat3) -> tuple[float, float, float]:
    """(roll, pitch, yaw) in rad of a rotation matrix, ZYX convention."""
    pitch = -math.asin(max(-1.0, min(1.0, r[6])))
    return math.atan2(r[7], r[8]), pitch, math.atan2(r[3], r[0])


def orthonormality_error(r: Mat3) -> float:
    """``max |R^T R - I|`` entrywise: how far ``r`` is from a rotation."""
    p = mat_t_mul(r, r)
    return max(abs(p[i] - IDENTITY[i]) for i in range(9))
