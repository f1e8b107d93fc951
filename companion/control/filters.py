"""The paper's estimators of the reference's derivatives: eqs. (pos6)-(pos12).

Only samples of x_d reach the controller. Filter block 1 (eqs. pos6, pos8) turns them into
``g_xd``, a filtered estimate of x_d'; block 2 (eqs. pos9, pos10) turns that into ``g_vd``, an
estimate of x_d''; the projection filter (eqs. pos11, pos12) smooths ``g_vd`` into ``g1`` with
``|g1|`` bounded, which keeps the thrust bounded and positive (Lemma 1).

State per axis: ``s = (x_fd, g_fd, g1)`` with input ``u = x_d``::

    x_fd' = (x_d - x_fd) / gamma1                     eq. (pos6)
    g_xd  = (x_d - x_fd) / gamma1                     eq. (pos8)
    g_fd' = (g_xd - g_fd) / gamma2                    eq. (pos9)
    g_vd  = (g_xd - g_fd) / gamma2                    eq. (pos10)
    g1'   = (g_vd - g1) / gamma21                     eq. (pos11), projection inactive

The paper starts x_fd(0) = 0 and carries the term exp(-t/gamma1) x_d(0) in (pos8); starting
x_fd(0) = x_d(0) instead drops that term and gives the same g_xd for all t (the two x_fd
differ by exactly that decaying exponential). Likewise for (pos10), where g_xd(0) = 0.

Discretisation: exact for an input that is linear over each step (first-order hold, FOH),
for any step length. The step from t_{k-1} to t_k is taken when the sample of t_k is known,
so the ramp between the two samples needs no look-ahead. A zero-order hold (the input held
at the old sample over the step) would be exact for a staircase input, but a differentiating
filter fed a staircase sees a train of jumps: read right after each jump, a ramp x_d = v t
gives g_xd = v (1 + dt / (2 gamma1)) and g_vd far worse (measured on the 1 m, 6 s circle at
250 Hz with all gammas 0.01 s: |g_vd| about 24 m/s^2 against a true 1.1 m/s^2, and 0.46 m of
tracking error). With FOH a ramp gives g_xd = v exactly. When the reference is sampled slower
than the control rate the controller still sees a staircase, and the filters then respond to
each new sample's jump as the continuous filters would to a ramp over one control period.

The projection (pos11) only acts on g1, which feeds nothing back, so x_fd and g_fd stay exact
and the projection is applied to g1's exact unprojected increment, then clamped (next class).
"""

from __future__ import annotations

import math

from companion.control.discretize import FirstOrderHold
from companion.control.linalg3 import Vec3


class ProjectionFilter:
    """The bounded estimate ``g1`` of x_d'', eqs. (pos11)-(pos12).

    ``f(g1) = (|g1|^2 - h2^2) / (eps0 h2^2)`` is positive outside the ball of radius h2 and
    reaches 1 at ``|g1| = h2 sqrt(1 + eps0)``. Inside the band the projection removes the
    outward part of the update in proportion to f, so the continuous filter never leaves
    ``|g1| <= h2 sqrt(1 + eps0)`` (docs/paper-notes.md, "Lemma 1": the bound is this, not h2).

    A discrete step can still jump over the band (a reference step makes g_vd ~ step /
    (gamma1 gamma2), docs/paper-notes.md,
    "eq. (pos11): discrete projection"), so after the projected update ``|g1|`` is clamped to
    that same bound; ``clamp_count`` counts how often the clamp acted.
    """

    def __init__(self, h2_m_s2: float, eps0: float):
        if not (h2_m_s2 > 0.0 and eps0 > 0.0):
            raise ValueError(f"projection needs h2 > 0 and eps0 > 0, got {h2_m_s2}, {eps0}")
        self.h2_m_s2 = h2_m_s2
        self.eps0 = eps0
        self.bound_m_s2 = h2_m_s2 * math.sqrt(1.0 + eps0)  # Lemma 1's real bound on |g1|
        self._inv_band = 1.0 / (eps0 * h2_m_s2 * h2_m_s2)
        self._h2_sq = h2_m_s2 * h2_m_s2
        self.g1: Vec3 = (0.0, 0.0, 0.0)  # eq. (pos11): g1(0) = 0
        self.clamp_count = 0

    def reset(self) -> None:
        self.g1 = (0.0, 0.0, 0.0)
        self.clamp_count = 0

    @property
    def in_band(self) -> bool:
        """g1 lies beyond h2, where (pos11) starts to give up outward updates."""
        gx, gy, gz = self.g1
        return gx * gx + gy * gy + gz * gz > self._h2_sq

    def start_at(self, g1: Vec3) -> Vec3:
        """Put g1 at ``g1`` clamped to the bound (a start, e.g. on the hand-over estimate)."""
        gx, gy, gz = g1
        n = math.sqrt(gx * gx + gy * gy + gz * gz)
        s = self.bound_m_s2 / n if n > self.bound_m_s2 else 1.0
        self.g1 = (gx * s, gy * s, gz * s)
        return self.g1

    def apply_increment(self, dx: float, dy: float, dz: float) -> Vec3:
        """Advance g1 by the unprojected increment ``d = integral of phi dt`` (eq. pos11)."""
        gx, gy, gz = self.g1
        g_sq = gx * gx + gy * gy + gz * gz
        f = (g_sq - self._h2_sq) * self._inv_band  # eq. (pos12)
        outward = gx * dx + gy * dy + gz * dz  # phi . grad f, up to a positive factor
        if f > 0.0 and outward > 0.0:
            # eq. (pos11): remove f times the component of the update along grad f ~ g1
            k = f * outward / g_sq
            dx, dy, dz = dx - k * gx, dy - k * gy, dz - k * gz
        gx, gy, gz = gx + dx, gy + dy, gz + dz
        g_norm = math.sqrt(gx * gx + gy * gy + gz * gz)
        if g_norm > self.bound_m_s2:
            # discrete safeguard (docs/paper-notes.md, "eq. (pos11)"): the set the
            # continuous projection keeps
            s = self.bound_m_s2 / g_norm
            gx, gy, gz = gx * s, gy * s, gz * s
            self.clamp_count += 1
        self.g1 = (gx, gy, gz)
        return self.g1


class PaperDerivativeFilters:
    """Filter blocks 1 and 2 and the projection filter: x_d samples -> g_xd, g_vd, g1.

    Parameters are the paper's time constants in seconds and the projection's h2 (m/s^2,
    the assumed bound on |x_d''|) and eps0 (dimensionless tolerance).
    """

    def __init__(self, gamma1_s: float, gamma2_s: float, gamma21_s: float,
                 h2_m_s2: float, eps0: float):
        for name, value in (("gamma1", gamma1_s), ("gamma2", gamma2_s), ("gamma21", gamma21_s)):
            if not value > 0.0:
                raise ValueError(f"{name} must be > 0 s, got {value}")
        self.gamma1_s, self.gamma2_s, self.gamma21_s = gamma1_s, gamma2_s, gamma21_s
        l1, l2, l3 = 1.0 / gamma1_s, 1.0 / gamma2_s, 1.0 / gamma21_s
        self._l1, self._l2 = l1, l2
        self._hold = FirstOrderHold(
            [[-l1, 0.0, 0.0],
             [-l1 * l2, -l2, 0.0],
             [-l1 * l2 * l3, -l2 * l3, -l3]],
            [l1, l1 * l2, l1 * l2 * l3])
        self.projection = ProjectionFilter(h2_m_s2, eps0)
        self.reset()

    def reset(self) -> None:
        self._u: Vec3 | None = None
        self._x_fd = [0.0, 0.0, 0.0]
        self._g_fd = [0.0, 0.0, 0.0]
        self.g_xd: Vec3 = (0.0, 0.0, 0.0)  # estimate of x_d' (m/s), eq. (pos8)
        self.g_vd: Vec3 = (0.0, 0.0, 0.0)  # unbounded estimate of x_d'' (m/s^2), eq. (pos10)
        self.projection.reset()

    def start_moving(self, x_d: Vec3, vel_ned_m_s: Vec3) -> None:
        """Put both filter blocks and the projection in the steady state of a reference
        moving at constant ``vel_ned_m_s`` through ``x_d`` (a ramp): ``g_xd = v``,
        ``g_vd = g1 = 0``.

        Not in the paper, whose filters start at rest (x_fd(0) = 0): a reference already
        moving when control starts is a ramp switched on at t = 0 for them, and their
        acceleration estimate answers it with a spike of about v / gamma2 (here clamped at
        the projection's bound) that tilts R_c within one step. The controller calls this
        with the velocity of its first two samples (docs/paper-notes.md, "eqs. (pos6)-(pos10):
        initial conditions").
        """
        self._u = x_d
        self._x_fd = [x_d[i] - self.gamma1_s * vel_ned_m_s[i] for i in range(3)]
        self._g_fd = list(vel_ned_m_s)
        self.g_xd = tuple(vel_ned_m_s)
        self.g_vd = (0.0, 0.0, 0.0)
        self.projection.g1 = (0.0, 0.0, 0.0)

    @property
    def g1(self) -> Vec3:
        """Bounded estimate of x_d'' (m/s^2), eq. (pos11)."""
        return self.projection.g1

    def update(self, dt_s: float, x_d: Vec3, offset: Vec3 | None = None) -> Vec3:
        """Advance by ``dt_s`` with the input ramping from the previous sample to ``x_d``;
        ``offset`` (m/s^2, held over the step) is added to the projection filter's input
        (the extension's ``-d_hat``: ``g1' = (g_vd + offset - g1) / gamma21``).

        Returns g1. The first call initialises the filters at rest on ``x_d``.
        """
        x_fd, g_fd = self._x_fd, self._g_fd
        u0 = self._u
        if u0 is None:
            x_fd[0], x_fd[1], x_fd[2] = x_d
        elif dt_s > 0.0:
            (p11, _, _), (p21, p22, _), (p31, p32, p33) = (phi := self._hold.step(dt_s))[0]
            _, (b1, b2, b3), (c1, c2, c3) = phi
            g1 = self.projection.g1
            d = [0.0, 0.0, 0.0]
            for i in range(3):
                a, b, u, du = x_fd[i], g_fd[i], u0[i], x_d[i] - u0[i]
                x_fd[i] = p11 * a + b1 * u + c1 * du
                g_fd[i] = p21 * a + p22 * b + b2 * u + c2 * du
                d[i] = p31 * a + p32 * b + (p33 - 1.0) * g1[i] + b3 * u + c3 * du
            if offset is not None:  # a held input of the g1 stage: exact (1 - p33) share
                for i in range(3):
                    d[i] += (1.0 - p33) * offset[i]
            self.projection.apply_increment(d[0], d[1], d[2])
        self._u = x_d
        l1, l2 = self._l1, self._l2
        gx = ((x_d[0] - x_fd[0]) * l1, (x_d[1] - x_fd[1]) * l1, (x_d[2] - x_fd[2]) * l1)
        self.g_xd = gx
        self.g_vd = ((gx[0] - g_fd[0]) * l2, (gx[1] - g_fd[1]) * l2, (gx[2] - g_fd[2]) * l2)
        return self.projection.g1
