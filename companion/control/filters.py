"""The paper's estimators of the reference's derivatives: eqs. (pos6)-(pos12).

Only samples of x_d reach the controller. Filter block 1 (eqs. pos6, pos8) turns them into
``g_xd``, a filtered estimate of x_d'; block 2 (eqs. pos9, pos10) turns that into ``g_vd``, an
estimate of x_d''; the projection filter (eqs. pos11, pos12) smooths ``g_vd`` into ``g1`` with
``|g1|`` bounded, which keeps the thrust bounded and positive (Lemma 1).

State-space form used here (per axis, with the input ``u = x_d`` held between samples)::

    y1 = g_xd = (x_d - x_fd) / gamma1            eq. (pos8)
    y2 = g_vd = (g_xd - g_fd) / gamma2           eq. (pos10)
    y3 = g1                                      eq. (pos11), projection inactive

    y1' = -y1 / gamma1
    y2' = -y2 / gamma2 - y1 / (gamma1 gamma2)
    y3' = (y2 - y3) / gamma21

The paper starts x_fd(0) = 0 and carries the term exp(-t/gamma1) x_d(0) in (pos8); starting
x_fd(0) = x_d(0) instead drops that term and gives the same g_xd for all t (the two x_fd
differ by exactly that decaying exponential). Likewise for (pos10), where g_xd(0) = 0.

Between samples the input is constant and ``y(t + dt) = exp(A dt) y(t)`` exactly, for any dt.
A new sample changes ``u`` by ``du`` while x_fd and g_fd are continuous, so y1 jumps by
``du / gamma1`` and y2 by ``du / (gamma1 gamma2)``: that jump is the whole of the noise
amplification of these filters (about 1 / (gamma1 gamma2), PAPER_NOTES 11).

The projection (pos11) only acts on y3, which feeds nothing back, so y1 and y2 stay exact and
the projection is applied to y3's exact unprojected increment, then clamped (next class).
"""

from __future__ import annotations

import math

from .discretize import CachedTransition
from .linalg3 import Vec3


class ProjectionFilter:
    """The bounded estimate ``g1`` of x_d'', eqs. (pos11)-(pos12).

    ``f(g1) = (|g1|^2 - h2^2) / (eps0 h2^2)`` is positive outside the ball of radius h2 and
    reaches 1 at ``|g1| = h2 sqrt(1 + eps0)``. Inside the band the projection removes the
    outward part of the update in proportion to f, so the continuous filter never leaves
    ``|g1| <= h2 sqrt(1 + eps0)`` (PAPER_NOTES 4: the bound is this, not h2).

    A discrete step can still jump over the band (a reference step makes g_vd ~ step /
    (gamma1 gamma2), PAPER_NOTES 9), so after the projected update ``|g1|`` is clamped to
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
            # discrete safeguard (PAPER_NOTES 9): the set the continuous projection keeps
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
        self._jump1 = l1  # y1 jump per unit change of x_d
        self._jump2 = l1 * l2  # y2 jump per unit change of x_d
        self._transition = CachedTransition([
            [-l1, 0.0, 0.0],
            [-l1 * l2, -l2, 0.0],
            [0.0, l3, -l3],
        ])
        self.projection = ProjectionFilter(h2_m_s2, eps0)
        self._u: Vec3 | None = None
        self._y1 = [0.0, 0.0, 0.0]
        self._y2 = [0.0, 0.0, 0.0]

    def reset(self) -> None:
        self._u = None
        self._y1 = [0.0, 0.0, 0.0]
        self._y2 = [0.0, 0.0, 0.0]
        self.projection.reset()

    @property
    def g_xd(self) -> Vec3:
        """Estimate of x_d' (m/s), eq. (pos8)."""
        return (self._y1[0], self._y1[1], self._y1[2])

    @property
    def g_vd(self) -> Vec3:
        """Unbounded estimate of x_d'' (m/s^2), eq. (pos10)."""
        return (self._y2[0], self._y2[1], self._y2[2])

    @property
    def g1(self) -> Vec3:
        """Bounded estimate of x_d'' (m/s^2), eq. (pos11)."""
        return self.projection.g1

    def update(self, dt_s: float, x_d: Vec3) -> Vec3:
        """Advance by ``dt_s`` with the previous sample held, then take sample ``x_d``.

        Returns g1. The first call initialises the filters at rest on ``x_d``.
        """
        y1, y2 = self._y1, self._y2
        if self._u is None:
            self._u = x_d
            return self.projection.g1
        if dt_s > 0.0:
            phi = self._transition(dt_s)
            (p11, _, _), (p21, p22, _), (p31, p32, p33) = phi
            g1 = self.projection.g1
            d = [0.0, 0.0, 0.0]
            for i in range(3):
                a, b = y1[i], y2[i]
                d[i] = p31 * a + p32 * b + (p33 - 1.0) * g1[i]  # unprojected y3 increment
                y1[i] = p11 * a
                y2[i] = p21 * a + p22 * b
            self.projection.apply_increment(d[0], d[1], d[2])
        u = self._u
        if x_d is not u:
            j1, j2 = self._jump1, self._jump2
            for i in range(3):
                du = x_d[i] - u[i]
                y1[i] += j1 * du
                y2[i] += j2 * du
            self._u = x_d
        return self.projection.g1
