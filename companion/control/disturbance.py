"""Extension beyond the paper: an estimate of the unmodelled acceleration (wind, drag, a wrong
mass or thrust scale), fed through the paper's projection filter.

The paper's model is ``m v' = m g e3 - f R e3`` (eq. dyn2 without ``F``). The vehicle flies

    v' = g e3 - (f / m) R e3 + d                                        (ext-d1)

with ``m`` the vehicle file's mass and ``d`` (m/s^2, NED) everything else: drag in wind, a
payload, the true mass or thrust scale differing from the file (those enter as a part of
``d`` proportional to the thrust). This module estimates ``d`` with a first-order observer
from quantities the autopilot provides, the measured velocity and attitude, and the thrust the
controller itself commanded:

    d_meas = (v_k - v_{k-1}) / dt - g e3 + (f_{k-1} / m) z_mid          (ext-d2)
    d_hat  += (1 - exp(-L dt)) (d_meas - d_hat)                          (ext-d3)

``z_mid`` is the body z axis halfway through the step (the mean of the two ends, the thrust
direction over the step), ``f_{k-1}`` the thrust held over the step, clipped to what the
rotors can give. (ext-d3) is the exact discretisation of ``d_hat' = L (d - d_hat)`` for a
``d_meas`` held over the step; in continuous time the error ``e_d = d - d_hat`` obeys
``e_d' = -L e_d + d'``, so

    |e_d(t)| <= exp(-L t) |e_d(0)| + sup |d'| / L                        (ext-d4)

(exponential convergence for a constant ``d``; a lag of ``d' / L`` for a changing one). The
finite difference in (ext-d2) is noisy, but (ext-d3) low-passes it: a white velocity noise of
``sigma`` gives ``d_hat`` a noise of about ``L sigma``.

How it enters (``PaperController``): the projection filter (eq. pos11), whose input is the
reference acceleration estimate, gets ``a_d_est - d_hat`` instead, so ``g1`` estimates the
acceleration the thrust must give beyond gravity, ``x_d'' - d``. The projection keeps
``|g1| <= h2 sqrt(1 + eps0)`` whatever ``d_hat`` does, so Lemma 1's thrust bounds hold
unchanged (``|f_d| >= m (g - h2 sqrt(1 + eps0) - k_x - k_alpha) > 0``, and the paper's thrust
law ``|f_d| sqrt((1 + cos) / 2)`` is positive short of exactly 180 degrees): the estimate
shares the projection's budget with the reference's acceleration and can never make the
thrust negative or unbounded. docs/paper-notes.md, "Extension: disturbance estimate", says
why it goes through the projection rather than beside it.

Anti-windup: ``|d_hat|`` is kept within ``bound_m_s2``; and while the loop is saturated (the
commanded thrust at the rotors' limit, or ``g1`` in the projection's band, where the paper's
projection itself starts to give up the update) only updates that do not grow ``|d_hat|`` are
taken, so an estimate the thrust cannot act on does not keep growing and need not unwind
afterwards.

On the ground the estimate is held (``update(..., held=True)``, the controller's
``set_airborne(False)``): a vehicle resting on the ground with less than its weight in thrust
would read the ground's support as an upward push.

Hand-over: a vehicle the companion takes over is (nearly) holding still, tilted into whatever
pushes it: ``f R e3 = m (g e3 + d)`` gives the horizontal ``d = g (R e3)_h / (R e3)_z``.
:meth:`DisturbanceObserver.start` sets ``d_hat`` so (the vertical part stays 0: the
autopilot's thrust is not known), so the commanded attitude starts at the vehicle's own
instead of levelling it with a jump.
"""

from __future__ import annotations

import math

from companion.control.constants import GRAVITY_M_S2
from companion.control.linalg3 import Mat3, Vec3

MIN_START_TILT_COS = 0.5  # beyond 60 degrees of tilt the hover reading is not trusted


class DisturbanceObserver:
    """(ext-d2)-(ext-d3) with the anti-windup and the hand-over start of the module docstring.

    Parameters
    ----------
    mass_kg : the vehicle file's mass (the controller's).
    bandwidth_per_s : L, the observer's bandwidth (1/s).
    bound_m_s2 : largest |d_hat| kept (m/s^2).
    max_thrust_N : the rotors' total thrust limit (N), or None (unknown: no clipping, and
        saturation is judged from the projection only).
    """

    def __init__(self, mass_kg: float, bandwidth_per_s: float, bound_m_s2: float,
                 max_thrust_N: float | None = None):  # noqa: N803
        for name, value in (("mass_kg", mass_kg), ("bandwidth_per_s", bandwidth_per_s),
                            ("bound_m_s2", bound_m_s2)):
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
        if max_thrust_N is not None and not max_thrust_N > 0.0:
            raise ValueError(f"max_thrust_N must be > 0, got {max_thrust_N!r}")
        self._inv_mass = 1.0 / mass_kg
        self.bandwidth_per_s = bandwidth_per_s
        self.bound_m_s2 = bound_m_s2
        self.max_thrust_N = max_thrust_N
        self._last_dt = -1.0
        self._gain = 0.0
        self.reset()

    def reset(self) -> None:
        self.d_hat: Vec3 = (0.0, 0.0, 0.0)
        self._v_prev: Vec3 | None = None
        self._z_prev: Vec3 | None = None
        self.freeze_count = 0  # steps whose growing update anti-windup refused
        self.held_count = 0  # steps held on the ground
        self.max_norm_m_s2 = 0.0

    def start(self, R_body_to_ned: Mat3) -> Vec3:  # noqa: N803
        """The hand-over estimate from the vehicle's tilt (module docstring)."""
        r = R_body_to_ned
        zx, zy, zz = r[2], r[5], r[8]
        if zz >= MIN_START_TILT_COS:
            self.d_hat = self._bounded(GRAVITY_M_S2 * zx / zz, GRAVITY_M_S2 * zy / zz, 0.0)
        else:
            self.d_hat = (0.0, 0.0, 0.0)
        self.max_norm_m_s2 = math.sqrt(sum(c * c for c in self.d_hat))
        return self.d_hat

    def update(self, dt_s: float, vel_ned_m_s: Vec3, R_body_to_ned: Mat3,  # noqa: N803
               thrust_held_N: float, saturated: bool, held: bool = False) -> Vec3:
        """Advance by ``dt_s`` (s) to the new measured velocity (m/s, NED) and attitude, the
        thrust (N) having been ``thrust_held_N`` over the step; ``saturated``: the loop was
        saturated over the step (anti-windup); ``held``: keep the estimate (the vehicle is on
        the ground, where the ground's support would read as a push). Returns d_hat (m/s^2,
        NED)."""
        r = R_body_to_ned
        z = (r[2], r[5], r[8])
        v0, z0 = self._v_prev, self._z_prev
        self._v_prev, self._z_prev = vel_ned_m_s, z
        if held:
            self.held_count += 1
            return self.d_hat
        if v0 is None or not dt_s > 0.0:
            return self.d_hat
        f = max(thrust_held_N, 0.0)
        if self.max_thrust_N is not None and f >= self.max_thrust_N:
            f = self.max_thrust_N
            saturated = True
        s = 0.5 * f * self._inv_mass  # mean of the two ends' z axes: (z0 + z) / 2
        inv_dt = 1.0 / dt_s
        v = vel_ned_m_s
        meas = ((v[0] - v0[0]) * inv_dt + s * (z0[0] + z[0]),  # eq. (ext-d2)
                (v[1] - v0[1]) * inv_dt + s * (z0[1] + z[1]),
                (v[2] - v0[2]) * inv_dt - GRAVITY_M_S2 + s * (z0[2] + z[2]))
        if dt_s != self._last_dt:
            self._gain = -math.expm1(-self.bandwidth_per_s * dt_s)
            self._last_dt = dt_s
        k, d = self._gain, self.d_hat
        new = self._bounded(d[0] + k * (meas[0] - d[0]),  # eq. (ext-d3)
                            d[1] + k * (meas[1] - d[1]),
                            d[2] + k * (meas[2] - d[2]))
        if saturated and (new[0] * new[0] + new[1] * new[1] + new[2] * new[2]
                          > d[0] * d[0] + d[1] * d[1] + d[2] * d[2]):
            self.freeze_count += 1  # anti-windup: no growth while saturated
            return d
        self.d_hat = new
        n = math.sqrt(new[0] * new[0] + new[1] * new[1] + new[2] * new[2])
        if n > self.max_norm_m_s2:
            self.max_norm_m_s2 = n
        return new

    def _bounded(self, x: float, y: float, z: float) -> Vec3:
        n = math.sqrt(x * x + y * y + z * z)
        if n > self.bound_m_s2:
            s = self.bound_m_s2 / n
            return (x * s, y * s, z * s)
        return (x, y, z)
