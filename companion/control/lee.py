"""Baseline: the geometric tracking controller of Lee, Leok and McClamroch (2010).

"Geometric tracking control of a quadrotor UAV on SE(3)", CDC 2010, written here from its
equations in the project's frames (NED world, FRD body, ``e3`` down: the paper's own
convention, ``m x'' = m g e3 - f R e3``). Unlike the paper's controller it needs the reference
derivatives up to snap and the heading rates; it gets them from a derivative source
(``derivative_sources``), which names the baseline: ``lee-exact``, ``lee-fd``, ``lee-fd-lpf``,
``lee-kf``.

Per step, with ``(x_d, v_d, a_d, j_d, s_d, psi, psi', psi'')`` from the source:

- ``e_x = x - x_d``, ``e_v = v - v_d``, ``A = -k_x e_x - k_v e_v - m g e3 + m a_d``; the
  desired force is ``f_d = -A`` (``(0, 0, m g)`` in hover), ``b3c = -A / |A|``.
- thrust by the selected law (``thrust.py``): ``lee`` ``f = -A . R e3``, ``paper``, ``kar``.
- ``A' = -k_x e_v - k_v e_a + m j_d`` with the vehicle's acceleration under the thrust
  commanded now: ``e_a = g e3 - (f/m) R e3 - a_d``.
- ``A'' = -k_x e_a - k_v e_j + m s_d``, ``e_j = -(f'/m) R e3 - (f/m) R hat(Omega) e3 - j_d``.
  Choice: ``f'`` is not neglected; it is the exact derivative of the ``lee`` law,
  ``f' = -(A' . R e3 + A . R hat(Omega) e3)``, used for every law (the three laws and their
  derivatives agree when z_B = b3c, where tracking happens).
- ``b1d = (cos psi, sin psi, 0)``, ``b2c = b3c x b1d / |b3c x b1d|``, ``b1c = b2c x b3c``,
  ``R_c = [b1c b2c b3c]``, differentiated twice analytically (:func:`unit_vector_derivatives`);
  ``Omega_c = vee(R_c^T R_c')``, ``Omega_c' = vee(R_c^T R_c'' - hat(Omega_c)^2)``. Where
  ``|b3c x b1d| < 1e-6`` the previous ``b1c`` stands in for ``b1d`` (held: zero derivatives).
- ``e_R = vee(R_c^T R - R^T R_c) / 2``, ``e_Omega = Omega - R^T R_c Omega_c``,
  ``M = -k_R e_R - k_Omega e_Omega + Omega x J Omega
  - J (hat(Omega) R^T R_c Omega_c - R^T R_c Omega_c')``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

from companion.control.attitude import body_rate_setpoint
from companion.control.constants import GRAVITY_M_S2
from companion.control.derivative_sources import (
    DerivativeSource,
    ExactDerivatives,
    FiniteDifferenceDerivatives,
    KalmanDerivatives,
)
from companion.control.gains import KalmanSettings
from companion.control.linalg3 import (
    Mat3,
    Vec3,
    cross,
    dot,
    from_columns,
    mat_t_mul,
    mat_vec,
    norm,
    scale,
    sub,
)
from companion.control.thrust import ThrustLaw, thrust_axis_cosine, thrust_magnitude
from companion.control.types import (
    Command,
    Diagnostics,
    ReferenceDerivatives,
    ReferenceSample,
    VehicleState,
)

_SINGULAR_B1 = 1e-6  # |b3c x b1d| below this: keep the previous b1c
_MIN_FORCE_N = 1e-9  # |A| below this: b3c undefined, hold the previous one

# Default gains, for the 1.5 kg quad with J = diag(0.029, 0.029, 0.055) kg m^2. Linearised
# about hover, the position error obeys m e'' = -k_x e - k_v e' and a roll/pitch error
# J_xx theta'' = -k_R theta - k_Omega theta' (Lee's e_R ~ theta for small angles), so
# k_x = m w_x^2, k_v = 2 zeta m w_x, k_R = J_xx w_R^2, k_Omega = 2 zeta J_xx w_R with
# w_x = 2.5 rad/s, w_R = 18 rad/s (7x separation) and zeta = 0.9. Yaw then has
# w = 13 rad/s, zeta = 0.65. (Lee et al. used k_x = 16 m, k_v = 5.6 m: w_x = 4, zeta = 0.7.)
_MASS, _J_XX, _ZETA, _W_X, _W_R = 1.5, 0.029, 0.9, 2.5, 18.0


@dataclass(frozen=True)
class LeeGains:
    k_x_N_per_m: float = _MASS * _W_X**2  # = 9.375  # noqa: N815
    k_v_N_s_per_m: float = 2.0 * _ZETA * _MASS * _W_X  # = 6.75  # noqa: N815
    k_R_N_m: float = _J_XX * _W_R**2  # = 9.396  # noqa: N815
    k_Omega_N_m_s: float = 2.0 * _ZETA * _J_XX * _W_R  # = 0.9396  # noqa: N815
    # derivative sources (only the selected one uses its fields)
    fd_lpf_time_constant_s: float = 0.05  # fd-lpf: per difference; << 1/w_x = 0.4 s
    # rates output: the yaw gain of the attitude feedback, 1/s (companion.control.attitude.
    # body_rate_setpoint; roll and pitch use k_R / k_Omega)
    rate_yaw_gain_per_s: float = 0.5
    kalman: KalmanSettings = field(default_factory=KalmanSettings)  # kf


DERIVATIVE_SOURCE_KINDS = ("exact", "fd", "fd-lpf", "kf")


def make_derivative_source(
    kind: str, gains: LeeGains,
    derivatives_fn: Callable[[float], ReferenceDerivatives] | None = None,
) -> DerivativeSource:
    """The derivative source ``kind`` (one of DERIVATIVE_SOURCE_KINDS) with the gains' settings;
    ``exact`` needs the trajectory's ``derivatives_fn``."""
    if kind == "exact":
        if derivatives_fn is None:
            raise ValueError("the 'exact' derivative source needs the trajectory's derivatives")
        return ExactDerivatives(derivatives_fn)
    if kind == "fd":
        return FiniteDifferenceDerivatives(None)
    if kind == "fd-lpf":
        return FiniteDifferenceDerivatives(gains.fd_lpf_time_constant_s)
    if kind == "kf":
        return KalmanDerivatives.from_settings(gains.kalman)
    raise ValueError(f"unknown derivative source {kind!r} (one of {DERIVATIVE_SOURCE_KINDS})")


def unit_vector_derivatives(u: Vec3, du: Vec3, ddu: Vec3) -> tuple[Vec3, Vec3, Vec3]:
    """``n = u/|u|`` and its first two time derivatives from those of ``u`` (u != 0).

    With ``r = |u|``: ``n r = u`` gives ``n' = (u' - n r') / r``, ``r' = n . u'``, and
    ``n'' = (u'' - 2 n' r' - n r'') / r``, ``r'' = n' . u' + n . u''``.
    """
    # written out (linalg3's norm, scale, dot, sub, add: the same operations in their order)
    u0, u1, u2 = u
    d0, d1, d2 = du
    e0, e1, e2 = ddu
    k = 1.0 / math.sqrt(u0 * u0 + u1 * u1 + u2 * u2)  # 1 / r
    n0, n1, n2 = k * u0, k * u1, k * u2
    r1 = n0 * d0 + n1 * d1 + n2 * d2
    m0, m1, m2 = k * (d0 - r1 * n0), k * (d1 - r1 * n1), k * (d2 - r1 * n2)  # n'
    r2 = (m0 * d0 + m1 * d1 + m2 * d2) + (n0 * e0 + n1 * e1 + n2 * e2)
    t = 2.0 * r1
    return ((n0, n1, n2), (m0, m1, m2),
            (k * (e0 - (t * m0 + r2 * n0)), k * (e1 - (t * m1 + r2 * n1)),
             k * (e2 - (t * m2 + r2 * n2))))


def _cross_derivatives(a: Vec3, da: Vec3, dda: Vec3, b: Vec3, db: Vec3,
                       ddb: Vec3) -> tuple[Vec3, Vec3, Vec3]:
    """``c = a x b`` and its first two time derivatives, ``c' = a' x b + a x b'`` and
    ``c'' = a'' x b + 2 a' x b' + a x b''``, written out (linalg3's cross, add and scale:
    the same operations in their order)."""
    a0, a1, a2 = a
    p0, p1, p2 = da
    q0, q1, q2 = dda
    b0, b1, b2 = b
    s0, s1, s2 = db
    t0, t1, t2 = ddb
    return ((a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0),
            ((p1 * b2 - p2 * b1) + (a1 * s2 - a2 * s1),
             (p2 * b0 - p0 * b2) + (a2 * s0 - a0 * s2),
             (p0 * b1 - p1 * b0) + (a0 * s1 - a1 * s0)),
            (((q1 * b2 - q2 * b1) + 2.0 * (p1 * s2 - p2 * s1)) + (a1 * t2 - a2 * t1),
             ((q2 * b0 - q0 * b2) + 2.0 * (p2 * s0 - p0 * s2)) + (a2 * t0 - a0 * t2),
             ((q0 * b1 - q1 * b0) + 2.0 * (p0 * s1 - p1 * s0)) + (a0 * t1 - a1 * t0)))


def _vee_rt(c0: Vec3, c1: Vec3, c2: Vec3, x0: Vec3, x1: Vec3, x2: Vec3) -> Vec3:
    """``vee(R^T X)`` for ``R`` and ``X`` given by their columns: only the six entries of
    ``linalg3.mat_t_mul`` that vee reads (entry (i, j) is ``c_i . x_j``, in its order)."""
    s1 = c0[0] * x1[0] + c0[1] * x1[1] + c0[2] * x1[2]
    s2 = c0[0] * x2[0] + c0[1] * x2[1] + c0[2] * x2[2]
    s3 = c1[0] * x0[0] + c1[1] * x0[1] + c1[2] * x0[2]
    s5 = c1[0] * x2[0] + c1[1] * x2[1] + c1[2] * x2[2]
    s6 = c2[0] * x0[0] + c2[1] * x0[1] + c2[2] * x0[2]
    s7 = c2[0] * x1[0] + c2[1] * x1[1] + c2[2] * x1[2]
    return (0.5 * (s7 - s5), 0.5 * (s2 - s6), 0.5 * (s3 - s1))


class LeeController:
    """Lee-Leok-McClamroch geometric tracking controller on a derivative source.

    ``step(state, reference) -> Command``; ``diagnostics`` is refreshed each step with the
    reference derivatives used (``v_d_est``, ``a_d_est``, as every controller names them), and the
    reference derivatives used and the tracking errors.
    """

    def __init__(self, mass_kg: float, inertia: Mat3, gains: LeeGains,
                 source: DerivativeSource, thrust_law: ThrustLaw = ThrustLaw.LEE,
                 name: str | None = None):
        if not (mass_kg > 0.0 and math.isfinite(mass_kg)):
            raise ValueError(f"mass_kg must be positive, got {mass_kg}")
        self.mass_kg = float(mass_kg)
        self.inertia: Mat3 = tuple(float(v) for v in inertia)  # type: ignore[assignment]
        self.gains = gains
        self.source = source
        self.thrust_law = thrust_law
        if name is None:
            suffix = "" if thrust_law is ThrustLaw.LEE else f"-{thrust_law.value}-thrust"
            name = f"lee-{source.label}{suffix}"
        self.name = name
        self.diagnostics: Diagnostics | None = None
        self.reset()

    @property
    def description(self) -> dict[str, str | float]:
        return {"controller": self.name, "derivative_source": self.source.label,
                "thrust_law": self.thrust_law.value}

    @property
    def guard_counts(self) -> dict[str, int]:
        """Steps where b3c was parallel to b1d and the previous b1c stood in."""
        return {"b1c_held_count": self.b1c_held_count}

    @property
    def estimates(self) -> dict:
        """Nothing estimated online beyond the reference's derivatives."""
        return {}

    def set_airborne(self, airborne: bool) -> None:
        """Nothing here depends on it (the Controller protocol's hook)."""

    def reset(self) -> None:
        self.source.reset()
        self._b1c_prev: Vec3 = (1.0, 0.0, 0.0)
        self._b3c_prev: Vec3 = (0.0, 0.0, 1.0)
        self.b1c_held_count = 0
        self.diagnostics = None

    def step(self, state: VehicleState, reference: ReferenceSample) -> Command:
        g = self.gains
        m = self.mass_kg
        kx, kv = g.k_x_N_per_m, g.k_v_N_s_per_m
        d = self.source.estimate(state.t_s, reference)
        R = state.R_body_to_ned
        W = state.omega_frd_rad_s
        a_d, j_d, s_d = d.acc_ned_m_s2, d.jerk_ned_m_s3, d.snap_ned_m_s4

        # translational errors and A (f_d = -A), eqs. of Lee et al. section III
        e_x = sub(state.pos_ned_m, d.pos_ned_m)
        e_v = sub(state.vel_ned_m_s, d.vel_ned_m_s)
        A = (-kx * e_x[0] - kv * e_v[0] + m * a_d[0],
             -kx * e_x[1] - kv * e_v[1] + m * a_d[1],
             -kx * e_x[2] - kv * e_v[2] - m * GRAVITY_M_S2 + m * a_d[2])
        z_b = (R[2], R[5], R[8])  # R e3
        z_b_dot = mat_vec(R, (W[1], -W[0], 0.0))  # R hat(Omega) e3
        a_norm = norm(A)

        # first derivative of A: the vehicle's acceleration under the thrust commanded now
        b3c_now = scale(-1.0 / a_norm, A) if a_norm > _MIN_FORCE_N else self._b3c_prev
        cos_axis = thrust_axis_cosine(b3c_now, R)
        f = thrust_magnitude(self.thrust_law, a_norm, cos_axis)
        k_f = f / m
        e_a = (-k_f * z_b[0] - a_d[0], -k_f * z_b[1] - a_d[1],
               GRAVITY_M_S2 - k_f * z_b[2] - a_d[2])
        dA = (-kx * e_v[0] - kv * e_a[0] + m * j_d[0],
              -kx * e_v[1] - kv * e_a[1] + m * j_d[1],
              -kx * e_v[2] - kv * e_a[2] + m * j_d[2])
        # second derivative: f' of the lee law (module docstring), jerk of the vehicle
        k_df = -(dot(dA, z_b) + dot(A, z_b_dot)) / m
        e_j = (-k_df * z_b[0] - k_f * z_b_dot[0] - j_d[0],
               -k_df * z_b[1] - k_f * z_b_dot[1] - j_d[1],
               -k_df * z_b[2] - k_f * z_b_dot[2] - j_d[2])
        ddA = (-kx * e_a[0] - kv * e_j[0] + m * s_d[0],
               -kx * e_a[1] - kv * e_j[1] + m * s_d[1],
               -kx * e_a[2] - kv * e_j[2] + m * s_d[2])

        # desired thrust axis b3c = -A/|A| and its derivatives
        if a_norm > _MIN_FORCE_N:
            b3, db3, ddb3 = unit_vector_derivatives(scale(-1.0, A), scale(-1.0, dA),
                                                    scale(-1.0, ddA))
        else:
            b3, db3, ddb3 = self._b3c_prev, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)

        # heading direction b1d and its derivatives (or the previous b1c, held)
        cpsi, spsi = math.cos(d.yaw_rad), math.sin(d.yaw_rad)
        r1, r2 = d.yaw_rate_rad_s, d.yaw_acc_rad_s2
        b1d = (cpsi, spsi, 0.0)
        db1d = (-r1 * spsi, r1 * cpsi, 0.0)
        ddb1d = (-r2 * spsi - r1 * r1 * cpsi, r2 * cpsi - r1 * r1 * spsi, 0.0)
        singular = norm(cross(b3, b1d)) < _SINGULAR_B1
        if singular:
            b1d, db1d, ddb1d = self._fallback_b1(b3), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
        c, dc, ddc = _cross_derivatives(b3, db3, ddb3, b1d, db1d, ddb1d)
        b2, db2, ddb2 = unit_vector_derivatives(c, dc, ddc)
        b1, db1, ddb1 = _cross_derivatives(b2, db2, ddb2, b3, db3, ddb3)

        R_c = from_columns(b1, b2, b3)
        W_c = _vee_rt(b1, b2, b3, db1, db2, db3)  # vee(R_c^T R_c')
        # hat(Omega_c)^2 is symmetric, and vee keeps only the antisymmetric part
        dW_c = _vee_rt(b1, b2, b3, ddb1, ddb2, ddb3)  # vee(R_c^T R_c'')
        self._b1c_prev, self._b3c_prev = b1, b3

        # attitude errors and moment
        e_R = _vee_rt(b1, b2, b3, (R[0], R[3], R[6]), (R[1], R[4], R[7]),
                      (R[2], R[5], R[8]))  # = vee(R_c^T R - R^T R_c) / 2
        RtRc = mat_t_mul(R, R_c)
        W_c_body = mat_vec(RtRc, W_c)
        dW_c_body = mat_vec(RtRc, dW_c)
        e_W = sub(W, W_c_body)
        J = self.inertia
        gyro = cross(W, mat_vec(J, W))
        feedforward = mat_vec(J, sub(cross(W, W_c_body), dW_c_body))
        kR, kW = g.k_R_N_m, g.k_Omega_N_m_s
        M = (-kR * e_R[0] - kW * e_W[0] + gyro[0] - feedforward[0],
             -kR * e_R[1] - kW * e_W[1] + gyro[1] - feedforward[1],
             -kR * e_R[2] - kW * e_W[2] + gyro[2] - feedforward[2])

        self.b1c_held_count += singular
        self.diagnostics = Diagnostics(e_x, e_R, e_W, d.vel_ned_m_s, a_d, (-A[0], -A[1], -A[2]),
                                       R_c, cos_axis, {"b1c_held": 1.0 if singular else 0.0})
        rates = body_rate_setpoint(W, e_W, e_R, kR / kW, g.rate_yaw_gain_per_s)  # rate form
        return Command(state.t_s, f, M, R_c, W_c, (-A[0], -A[1], -A[2]), rates)

    def _fallback_b1(self, b3: Vec3) -> Vec3:
        """The previous b1c, or, if it too is parallel to b3c, the basis axis least so."""
        if norm(cross(b3, self._b1c_prev)) >= _SINGULAR_B1:
            return self._b1c_prev
        return (1.0, 0.0, 0.0) if abs(b3[0]) < abs(b3[1]) else (0.0, 1.0, 0.0)

