"""Desired attitude R_c (eq. Rc), the auxiliary SO(3) filter (eqs. att3-att4), the moment
law (eq. att8) and its body-rate form for autopilots that close only their rate loop.

The auxiliary filter, corrected (docs/paper-notes.md, "eq. (att4)"). The printed eq. (att4) reads
``Omega_d' = -(1/g4) e_Odc + e_R(R_d, R_c) + (1/g3) E(R_d, R_c) Omega_d``. Derivation of the
form that makes V4 of eq. (Aux1) decrease, with ``e_Rdc = e_R(R_d, R_c)``,
``E = E(R_d, R_c)`` and ``e_Odc = Omega_d + e_Rdc / g3``::

    V4   = Psi(R_d, R_c) + 1/2 |e_Odc|^2                                        eq. (Aux1)
    Psi' = e_Rdc . (Omega_d - R_d^T R_c Omega_c)                                 eq. (A4)
    e_Rdc' = E (Omega_d - R_d^T R_c Omega_c)                                     eq. (A5)
    V4'  = e_Rdc . Omega_d + e_Odc . (Omega_d' + E Omega_d / g3)  + (Omega_c terms)
         = -|e_Rdc|^2 / g3 + e_Rdc . e_Odc + e_Odc . (Omega_d' + E Omega_d / g3) + ...

using Omega_d = e_Odc - e_Rdc / g3. Choosing

    Omega_d' = -e_Odc / g4 - e_Rdc - E Omega_d / g3                     (att4, corrected)

cancels both cross terms and leaves
``V4' = -|e_Rdc|^2 / g3 - |e_Odc|^2 / g4 - e_Rdc . R_d^T R_c Omega_c
- e_Odc . E R_d^T R_c Omega_c / g3``, which is (Aux2) with the sign fix of docs/paper-notes.md,
"eq. (Aux2)"; with R_c
constant V4 never increases. Both the e_R and the E terms change sign from the print.

Integration: the filter is stepped on the group, ``R_d <- R_d exp(h Omega_d)`` (att3), after
``Omega_d <- Omega_d + h Omega_d'`` (semi-implicit Euler), so R_d stays a rotation to
round-off; R_c is interpolated along the geodesic over the step (first-order hold).
Linearised, theta'' + c theta' + k theta = 0 with c = 1/g4 + 1/(2 g3) and
k = 1/2 + 1/(2 g3 g4); a step h is taken only with h c <= 0.7 and h sqrt(k) <= 0.7, sub-stepping
otherwise (the discrete map is stable for h c < 2 and h^2 k < 4 - 2 h c).
"""

from __future__ import annotations

import math

from companion.control import so3
from companion.control.linalg3 import IDENTITY, Mat3, Vec3, cross, mat_t_mul

HEADING_SINGULAR_SIN = 0.02  # |x_Bd x z_Bc| below this: heading held (about 1.1 degrees)
HEADING_TURN_RATE_RAD_S = 2.0 * math.pi  # fastest turn of R_c about z_Bc (see desired_attitude)
SUBSTEP_LIMIT = 0.7  # h c and h sqrt(k) of the linearised filter, per sub-step
MAX_SUBSTEPS = 16  # a control period needing more is refused at construction
# the attitude feedback of the body-rate form asks at most this much rotation rate (PX4's
# default MC_ROLLRATE_MAX, 220 deg/s), so the autopilot's rate loop is never asked more than
# it flies by default; scaling the feedback down keeps Psi decreasing (body_rate_setpoint)
MAX_RATE_FEEDBACK_RAD_S = math.radians(220.0)


class TimeStepError(ValueError):
    """A filter's constants cannot be integrated stably at the requested time step."""


def desired_attitude(f_d: Vec3, yaw_rad: float, previous: Mat3 | None,
                     max_turn_rad: float = math.inf) -> tuple[Mat3, bool]:
    """R_c of eq. (Rc) from the virtual control f_d (N, NED) and the heading psi_d (rad).

    Returns (R_c, heading_held). Behaviour at the footnote's singularity (x_Bd parallel to
    z_Bc, where the heading is undefined), given the previous R_c:

    - when |x_Bd x z_Bc| < HEADING_SINGULAR_SIN the previous R_c's x axis replaces x_Bd (the
      heading is held); that axis lies in the plane of x_Bd and the previous z_Bc, so R_c is
      continuous where the hold begins;
    - passing through the singularity reverses the heading's projection on the plane normal to
      z_Bc, so the frame of eq. (Rc) turns by up to 180 degrees about z_Bc. R_c turns about
      z_Bc by at most ``max_turn_rad`` per call (the caller passes a rate times the step), so
      it stays continuous and reacquires the heading at a bounded rate. Away from the
      singularity the limit never binds for any reasonable heading rate.

    If f_d vanishes (which Lemma 1's gain condition excludes) the previous thrust axis is kept.
    """
    # written out (the cross products of linalg3.cross, the same operations): this runs at
    # every control step
    fx, fy, fz = f_d
    n = math.sqrt(fx * fx + fy * fy + fz * fz)
    if n > 1e-9:
        z0, z1, z2 = fx / n, fy / n, fz / n
    elif previous is not None:
        z0, z1, z2 = previous[2], previous[5], previous[8]
    else:
        z0, z1, z2 = 0.0, 0.0, 1.0
    hx, hy = math.cos(yaw_rad), math.sin(yaw_rad)
    c0, c1, c2 = hy * z2 - 0.0 * z1, 0.0 * z0 - hx * z2, hx * z1 - hy * z0  # x_Bd x z_Bc
    s = math.sqrt(c0 * c0 + c1 * c1 + c2 * c2)
    held = s < HEADING_SINGULAR_SIN
    if previous is not None:
        # the frame continuing the previous one: y from the previous x axis
        px, py, pz = previous[0], previous[3], previous[6]
        q0, q1, q2 = py * z2 - pz * z1, pz * z0 - px * z2, px * z1 - py * z0
        sp = math.sqrt(q0 * q0 + q1 * q1 + q2 * q2)
        if sp > 1e-9:
            u0, u1, u2 = -q0 / sp, -q1 / sp, -q2 / sp  # y_cont
            if held:
                c0, c1, c2, s = q0, q1, q2, sp
            else:
                y0, y1, y2 = -c0 / s, -c1 / s, -c2 / s
                cos_t = u0 * y0 + u1 * y1 + u2 * y2
                v0, v1, v2 = z1 * u2 - z2 * u1, z2 * u0 - z0 * u2, z0 * u1 - z1 * u0  # z x y_cont
                sin_t = v0 * y0 + v1 * y1 + v2 * y2
                if math.atan2(sin_t, cos_t) ** 2 > max_turn_rad * max_turn_rad:
                    turn = math.copysign(max_turn_rad, sin_t)
                    ct, st = math.cos(turn), math.sin(turn)
                    y = (ct * u0 + st * v0, ct * u1 + st * v1, ct * u2 + st * v2)
                    x = cross(y, (z0, z1, z2))
                    return (x[0], y[0], z0, x[1], y[1], z1, x[2], y[2], z2), True
    if s < 1e-9:  # no usable heading and no usable previous frame: any axis normal to z
        c0, c1, c2 = cross((0.0, 1.0, 0.0) if abs(z1) < 0.9 else (1.0, 0.0, 0.0), (z0, z1, z2))
        s = math.sqrt(c0 * c0 + c1 * c1 + c2 * c2)
    y0, y1, y2 = -c0 / s, -c1 / s, -c2 / s  # y_Bc = -(x_Bd x z_Bc) / |x_Bd x z_Bc|
    x0, x1, x2 = y1 * z2 - y2 * z1, y2 * z0 - y0 * z2, y0 * z1 - y1 * z0  # x_Bc = y_Bc x z_Bc
    return (x0, y0, z0, x1, y1, z1, x2, y2, z2), held


class AttitudeReferenceFilter:
    """R_d, Omega_d following R_c: eqs. (att3) and (att4) with the corrected signs."""

    def __init__(self, gamma3_s: float, gamma4_s: float):
        if not (gamma3_s > 0.0 and gamma4_s > 0.0):
            raise ValueError(f"gamma3 and gamma4 must be > 0 s, got {gamma3_s}, {gamma4_s}")
        self.gamma3_s, self.gamma4_s = gamma3_s, gamma4_s
        self._inv_g3, self._inv_g4 = 1.0 / gamma3_s, 1.0 / gamma4_s
        damping = self._inv_g4 + 0.5 * self._inv_g3
        stiffness = 0.5 + 0.5 * self._inv_g3 * self._inv_g4
        self.max_substep_s = SUBSTEP_LIMIT / max(damping, math.sqrt(stiffness))
        self.R_d: Mat3 = IDENTITY
        self.omega_d: Vec3 = (0.0, 0.0, 0.0)
        self.initialised = False

    def substeps_for(self, dt_s: float) -> int:
        return max(1, math.ceil(dt_s / self.max_substep_s - 1e-9))

    def check_time_step(self, dt_s: float) -> None:
        """Refuse constants that a control period ``dt_s`` cannot integrate (item 7)."""
        n = self.substeps_for(dt_s)
        if n > MAX_SUBSTEPS:
            shortest = dt_s * SUBSTEP_LIMIT / MAX_SUBSTEPS
            raise TimeStepError(
                f"attitude filter gamma3 = {self.gamma3_s:g} s, gamma4 = {self.gamma4_s:g} s "
                f"needs {n} sub-steps per control period of {dt_s * 1e3:g} ms (at most "
                f"{MAX_SUBSTEPS}); raise gamma3/gamma4 (1/g4 + 1/(2 g3) and "
                f"sqrt(1/(2 g3 g4)) must stay below {1.0 / shortest:.0f} 1/s) or the control "
                "rate")

    def reset(self, r_c: Mat3) -> None:
        """Start at rest on R_c: R_d(0) = R_c(0), Omega_d(0) = 0 (so e_Rdc(0) = 0)."""
        self.R_d = r_c
        self.omega_d = (0.0, 0.0, 0.0)
        self.initialised = True

    def acceleration(self, r_d: Mat3, omega_d: Vec3, r_c: Mat3) -> tuple[Vec3, Vec3]:
        """Omega_d' by eq. (att4), corrected; also returns e_R(R_d, R_c)."""
        return filter_acceleration(r_d, omega_d, r_c, self._inv_g3, self._inv_g4)

    def advance(self, dt_s: float, r_c_from: Mat3, r_c_to: Mat3) -> None:
        """Integrate over ``dt_s`` while R_c moves from ``r_c_from`` to ``r_c_to``.

        R_c is interpolated along the geodesic between the two (a first-order hold on SO(3),
        as for the reference filters: both ends are known when the step is taken), evaluated
        at the start of each sub-step, where the semi-implicit Euler step takes its
        derivative (evaluating it later in the step acts as a lead and tracks worse: on the
        figure-8 at 250 Hz, 13 cm at the end of the step against 5 cm at its start).
        """
        n = self.substeps_for(dt_s)
        # R_c(s) = R_c0 exp(s w_c), s in [0, 1]; only sub-steps after the first need it
        w_c = so3.log(mat_t_mul(r_c_from, r_c_to)) if n > 1 else None
        self.R_d, self.omega_d = filter_steps(n, dt_s / n, self.R_d, self.omega_d, r_c_from,
                                              w_c, self._inv_g3, self._inv_g4)


def filter_acceleration(r_d: Mat3, omega_d: Vec3, r_c: Mat3, inv_g3: float,
                        inv_g4: float) -> tuple[Vec3, Vec3]:
    """Omega_d' by eq. (att4), corrected, with ``inv_g3 = 1/gamma3`` and ``inv_g4 = 1/gamma4``
    (1/s); also returns e_R(R_d, R_c). (A module function of floats, so that a compiled build
    can type its locals: ``attitude.pxd``.)"""
    e_r, ew = so3.attitude_error_and_E_times(r_d, r_c, omega_d)  # e_Rdc and E Omega_d
    wx, wy, wz = omega_d
    ex, ey, ez = e_r
    return (
        -inv_g4 * (wx + inv_g3 * ex) - ex - inv_g3 * ew[0],
        -inv_g4 * (wy + inv_g3 * ey) - ey - inv_g3 * ew[1],
        -inv_g4 * (wz + inv_g3 * ez) - ez - inv_g3 * ew[2],
    ), e_r


def filter_steps(n: int, h: float, r_d: Mat3, omega_d: Vec3, r_c_from: Mat3,
                 w_c: Vec3 | None, inv_g3: float, inv_g4: float) -> tuple[Mat3, Vec3]:
    """``n`` semi-implicit Euler sub-steps of ``h`` s of the filter (eqs. att3, att4) from
    ``(R_d, Omega_d)``, with R_c at sub-step i at ``R_c0 exp((i / n) w_c)`` (``w_c`` None for
    one sub-step); returns the new ``(R_d, Omega_d)``."""
    wx, wy, wz = omega_d
    r_c = r_c_from
    for i in range(n):
        if i:
            s = i / n  # the Euler step takes its derivative at the sub-step start
            r_c = so3.mul_exp(r_c_from, (s * w_c[0], s * w_c[1], s * w_c[2]))
        (ax, ay, az), _ = filter_acceleration(r_d, (wx, wy, wz), r_c, inv_g3, inv_g4)
        wx, wy, wz = wx + h * ax, wy + h * ay, wz + h * az
        r_d = so3.mul_exp(r_d, (h * wx, h * wy, h * wz))  # eq. (att3) on the group
    return r_d, (wx, wy, wz)


def moment_law(r: Mat3, omega: Vec3, r_d: Mat3, omega_d: Vec3, omega_d_dot: Vec3,
               inertia: Mat3, k_r: float, k_omega: float) -> tuple[Vec3, Vec3, Vec3]:
    """Moment in N m (body FRD), eq. (att8); also returns e_R(R, R_d) and e_Omega.

    ``M = -k_R e_R - k_Omega e_Omega + Omega x J Omega - J (hat(Omega) R^T R_d Omega_d
    - R^T R_d Omega_d')`` with e_R, e_Omega of eqs. (A2), (A3).
    """
    # written out (linalg3's mat_vec and cross, the same operations): this runs at every
    # control step. P = R^T R_d, shared by e_R (whose Q = R_d^T R is P^T) and e_Omega
    p0, p1, p2, p3, p4, p5, p6, p7, p8 = mat_t_mul(r, r_d)
    k = 0.5 / math.sqrt(max(1.0 + p0 + p4 + p8, 1e-12))
    e_r = (k * (p5 - p7), k * (p6 - p2), k * (p1 - p3))  # eq. (A2)
    o0, o1, o2 = omega
    d0, d1, d2 = omega_d
    w0 = p0 * d0 + p1 * d1 + p2 * d2  # R^T R_d Omega_d
    w1 = p3 * d0 + p4 * d1 + p5 * d2
    w2 = p6 * d0 + p7 * d1 + p8 * d2
    e_w = (o0 - w0, o1 - w1, o2 - w2)  # eq. (A3)
    d0, d1, d2 = omega_d_dot
    u0 = p0 * d0 + p1 * d1 + p2 * d2  # R^T R_d Omega_d'
    u1 = p3 * d0 + p4 * d1 + p5 * d2
    u2 = p6 * d0 + p7 * d1 + p8 * d2
    j0, j1, j2, j3, j4, j5, j6, j7, j8 = inertia
    h0 = j0 * o0 + j1 * o1 + j2 * o2  # J Omega
    h1 = j3 * o0 + j4 * o1 + j5 * o2
    h2 = j6 * o0 + j7 * o1 + j8 * o2
    g0, g1, g2 = o1 * h2 - o2 * h1, o2 * h0 - o0 * h2, o0 * h1 - o1 * h0  # Omega x J Omega
    v0 = o1 * w2 - o2 * w1 - u0  # hat(Omega) R^T R_d Omega_d - R^T R_d Omega_d'
    v1 = o2 * w0 - o0 * w2 - u1
    v2 = o0 * w1 - o1 * w0 - u2
    moment = (
        -k_r * e_r[0] - k_omega * e_w[0] + g0 - (j0 * v0 + j1 * v1 + j2 * v2),
        -k_r * e_r[1] - k_omega * e_w[1] + g1 - (j3 * v0 + j4 * v1 + j5 * v2),
        -k_r * e_r[2] - k_omega * e_w[2] + g2 - (j6 * v0 + j7 * v1 + j8 * v2),
    )
    return moment, e_r, e_w


def body_rate_setpoint(omega: Vec3, e_omega: Vec3, e_r: Vec3, k_att_per_s: float,
                       k_yaw_per_s: float,
                       max_feedback_rad_s: float = MAX_RATE_FEEDBACK_RAD_S) -> Vec3:
    """Body rates (rad/s, FRD) for an autopilot that closes only its rate loop: the reduced
    form of eq. (att8) (docs/paper-notes.md, "Body-rate output").

    ``Omega_sp = R^T R_d Omega_d - K e_R``, ``K = diag(k, k, k_yaw)`` with ``k = k_R /
    k_Omega``: where the rate loop holds ``Omega = Omega_sp``, the moment law's ``-k_R e_R -
    k_Omega e_Omega`` is zero on roll and pitch, and ``Psi' = e_R . e_Omega = -e_R^T K e_R``
    along the attitude error (eqs. A2-A4): the full law's slow mode (its fast mode, ``k_Omega
    / J``, becomes the autopilot's rate loop). The yaw gain is separate because an
    autopilot's yaw rate loop is far slower than its roll and pitch loops (the yaw moment is
    rotor drag); any positive K keeps Psi decreasing. ``R^T R_d Omega_d`` is ``omega -
    e_omega`` (eq. A3). The feedback part is scaled down to at most ``max_feedback_rad_s``;
    Psi' stays ``<= 0``.
    """
    fx, fy, fz = k_att_per_s * e_r[0], k_att_per_s * e_r[1], k_yaw_per_s * e_r[2]
    size = math.sqrt(fx * fx + fy * fy + fz * fz)
    if size > max_feedback_rad_s:
        s = max_feedback_rad_s / size
        fx, fy, fz = s * fx, s * fy, s * fz
    return (omega[0] - e_omega[0] - fx, omega[1] - e_omega[1] - fy,
            omega[2] - e_omega[2] - fz)
