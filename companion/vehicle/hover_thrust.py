"""Online estimate of the hover thrust: the normalized collective command that holds the
vehicle in hover (docs/design.md, "Hover thrust estimate").

Why. SET_ATTITUDE_TARGET's ``thrust`` (0..1) is a fraction of the thrust the autopilot can
give. The companion turns the controller's thrust ``f`` (N) into it with the vehicle file's
map ``u = f / F_max`` (:mod:`companion.vehicle.normalization`), so hover is at
``u_file = m g / F_max``. Battery sag, the motor and propeller curve, the payload and the
air change the thrust one ``u`` really gives, in flight. This estimator learns ``u_h``, the
``u`` that really hovers, and the map becomes ``u = f / (m g) * u_h``: a multiplicative
correction ``u_h / u_file`` of the file's map, exactly the file's map while ``u_h = u_file``.

Model. Thrust is linear in ``u`` (PX4 and ArduCopter linearize the motor curve when told it:
THR_MDL_FAC, MOT_THST_EXPO; the SITL's mixer does; where it is not linear, the map is still
exact at hover and a secant about it), so the specific force along
``-z_B`` is ``g u / u_h`` and, with ``c = cos(tilt) = R_body_to_ned[2][2]`` and NED
(down positive) acceleration ``a_z``,

    a_z = g - g (u / u_h) c        <=>        y = g - a_z = theta * phi,  phi = g u c,

with ``theta = 1 / u_h``. In ``theta`` the measurement is linear, so a one-state Kalman
filter on ``theta`` is exact (no linearization about a wrong start, unlike a filter on
``u_h`` itself).

Measurement. The companion gets the autopilot's NED velocity (LOCAL_POSITION_NED), not its
acceleration. Both sides of ``y = theta phi`` pass through the same low-pass ``F`` (two
first-order stages of ``filter_time_constant_s``), which keeps the equation true for a
constant ``theta``; ``F[a_z]`` is taken from the velocity without differencing it
(``v1' = (v - v1) / tau`` gives ``(v - v1) / tau = F1[v']``). The command reaches the rotors
through their lag, so ``phi`` is built from the command passed through a first-order lag of
``thrust_lag_s`` (the vehicle file's motor time constant), and the command that acts over a
step is the one sent at its start. Filtered samples are correlated over about ``tau``, so the
filter fuses one every ``update_period_s``, not every control step: its behaviour does not
depend on the control rate.

Kalman filter on ``theta``: random walk ``drift_per_sqrt_s`` (relative 1-sigma per sqrt(s):
slow change such as battery sag), start uncertainty ``initial_uncertainty`` (relative
1-sigma), measurement 1-sigma ``accel_noise_m_s2`` (grown with the vertical speed beyond
2 m/s, where drag and the rotors' own inflow bias the model).

Gates (no fusion; ``gate_counts`` says which): not airborne (the caller's word: landed,
taking off, in ground effect), tilt beyond ``max_tilt_rad``, a saturating command (outside
``[min_command, max_command]`` or said saturated by the caller), a gap of more than
``max_gap_s`` between samples (the filters restart), and ``settle_s`` of clean samples after
any of these (the filters' memory still holds the gated data). Innovations beyond
``gate_sigma`` standard deviations are rejected (a bump, a landing, a gust), and so is what
follows for ``outlier_hold_s``, while the filters still remember the outlier; rejected without
a break for ``recover_after_s`` means the hover value itself moved (a payload dropped), or
the start was further off than its uncertainty said: the uncertainty is raised to the offset
the innovation shows (at least the start's), so the filter can follow.

Bounds. ``u_h`` stays in ``[max(0.1, start / max_ratio), min(0.9, start * max_ratio)]``;
an estimate that would leave them is held at the bound and counted (``bound_hits``):
the vehicle or its file is far from what either says, and the caller warns.

Pure: no MAVLink, no clock but the ``t_s`` it is given.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from companion.control.constants import GRAVITY_M_S2

HOVER_MIN, HOVER_MAX = 0.1, 0.9  # hard bounds on any hover value (normalized)

GATE_GROUND = "not airborne"
GATE_TILT = "tilt"
GATE_SATURATED = "saturated"
GATE_GAP = "gap"
GATE_SETTLING = "settling"
GATES = (GATE_GROUND, GATE_TILT, GATE_SATURATED, GATE_GAP, GATE_SETTLING)


@dataclass(frozen=True)
class HoverThrustSettings:
    """Tuning of :class:`HoverThrustEstimator` (module docstring); units in the names."""

    filter_time_constant_s: float = 0.1
    thrust_lag_s: float = 0.03
    update_period_s: float = 0.1
    settle_s: float = 1.0
    accel_noise_m_s2: float = 0.5
    drift_per_sqrt_s: float = 0.005
    initial_uncertainty: float = 0.15
    gate_sigma: float = 3.0
    recover_after_s: float = 2.0
    outlier_hold_s: float = 0.5
    max_tilt_rad: float = math.radians(45.0)
    min_command: float = 0.05
    max_command: float = 0.95
    max_gap_s: float = 0.1
    max_ratio: float = 1.5
    fast_climb_m_s: float = 2.0

    def __post_init__(self):
        for name in ("filter_time_constant_s", "update_period_s", "accel_noise_m_s2",
                     "initial_uncertainty", "gate_sigma", "recover_after_s", "max_gap_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"hover thrust estimator: {name} must be > 0, got {value!r}")
        for name in ("thrust_lag_s", "settle_s", "drift_per_sqrt_s", "fast_climb_m_s",
                     "outlier_hold_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"hover thrust estimator: {name} must be >= 0, got {value!r}")
        if not 0.0 < self.max_tilt_rad < math.pi / 2:
            raise ValueError(f"hover thrust estimator: max_tilt_rad must be in (0, pi/2), got "
                             f"{self.max_tilt_rad!r}")
        if not 0.0 <= self.min_command < self.max_command <= 1.0:
            raise ValueError("hover thrust estimator: need 0 <= min_command < max_command <= 1,"
                             f" got {self.min_command!r}, {self.max_command!r}")
        if not (math.isfinite(self.max_ratio) and self.max_ratio > 1.0):
            raise ValueError(f"hover thrust estimator: max_ratio must be > 1, got "
                             f"{self.max_ratio!r}")


def _alpha(dt_s: float, tau_s: float) -> float:
    """Exact step of a first-order lag ``x' = (input - x) / tau`` over ``dt`` (input held)."""
    return 1.0 if tau_s <= 0.0 else -math.expm1(-dt_s / tau_s)


class HoverThrustEstimator:
    """The hover thrust ``u_h`` (normalized, 0..1) from commands and measured velocity."""

    def __init__(self, start_hover: float, settings: HoverThrustSettings | None = None):
        s = self.settings = settings or HoverThrustSettings()
        if not (math.isfinite(start_hover) and HOVER_MIN <= start_hover <= HOVER_MAX):
            raise ValueError(f"hover thrust start value must be in [{HOVER_MIN:g}, "
                             f"{HOVER_MAX:g}] (normalized), got {start_hover!r}")
        self.start_hover = float(start_hover)
        self.lower = max(HOVER_MIN, start_hover / s.max_ratio)
        self.upper = min(HOVER_MAX, start_hover * s.max_ratio)
        self._theta = 1.0 / start_hover
        self._var0 = (s.initial_uncertainty * self._theta) ** 2
        self._var = self._var0
        self.steps = 0  # update() calls with a new sample
        self.updates = 0  # measurements fused
        self.rejected = 0  # measurements refused by the innovation gate
        self.held = 0  # measurements passed over just after one was refused
        self.recoveries = 0  # uncertainty reset after a sustained rejection
        self.bound_hits = 0  # times the estimate reached a bound (from inside)
        self.at_bound = False
        self.gate_counts = dict.fromkeys(GATES, 0)
        self.min_hover = self.max_hover = self.start_hover
        self.last_innovation_m_s2 = math.nan
        self._t: float | None = None
        self._u_prev = 0.0
        self._clean_since: float | None = None
        self._next_fusion_t = -math.inf
        self._rejecting_since: float | None = None
        self._hold_until = -math.inf
        self._lag = self._phi1 = self._phi2 = 0.0
        self._v1 = self._a2 = 0.0

    # --- what it gives ----------------------------------------------------------------------

    @property
    def hover_norm(self) -> float:
        """The estimated hover thrust ``u_h`` (normalized)."""
        return 1.0 / self._theta

    @property
    def hover_std(self) -> float:
        """1-sigma of ``u_h`` (normalized), from the filter's variance of ``1 / u_h``."""
        return math.sqrt(self._var) / (self._theta * self._theta)

    @property
    def gated_steps(self) -> int:
        return sum(self.gate_counts.values())

    def scale(self, reference_hover: float) -> float:
        """``u_h / reference_hover``: the factor on a thrust map whose hover is
        ``reference_hover`` (exactly 1.0 while the estimate equals it)."""
        return self.hover_norm / reference_hover

    def thrust_to_normalized(self, thrust_N: float, weight_N: float) -> float:
        """``u = f / (m g) * u_h`` for thrust ``f`` (N) and weight ``m g`` (N), not clipped."""
        return thrust_N / weight_N * self.hover_norm

    # --- learning ---------------------------------------------------------------------------

    def update(self, t_s: float, u_norm: float, cos_tilt: float, vel_down_m_s: float,
               airborne: bool = True, saturated: bool = False) -> str | None:
        """Take one sample: the normalized collective ``u_norm`` sent at ``t_s`` (it acts
        from now to the next sample), the tilt cosine ``R_body_to_ned[2][2]`` and the NED
        vertical velocity (m/s, down positive) measured at ``t_s``. Returns why the sample
        was not used for learning (one of :data:`GATES`, or ``"rejected"``), or None.

        A sample whose time does not increase is ignored (returns ``"repeat"``)."""
        s = self.settings
        if not all(math.isfinite(x) for x in (t_s, u_norm, cos_tilt, vel_down_m_s)):
            raise ValueError(f"hover thrust estimator: non-finite input at t = {t_s!r}: "
                             f"u = {u_norm!r}, cos tilt = {cos_tilt!r}, v_down = "
                             f"{vel_down_m_s!r}")
        if self._t is not None and t_s <= self._t:
            return "repeat"
        self.steps += 1
        gap = self._t is None or t_s - self._t > s.max_gap_s
        if gap:
            self._restart_filters(u_norm, cos_tilt, vel_down_m_s)
            dt = 0.0
        else:
            dt = t_s - self._t
            self._filter(dt, cos_tilt, vel_down_m_s)
            if self._var < self._var0:  # the random walk, never beyond the start's doubt
                self._var = min(self._var + (s.drift_per_sqrt_s * self._theta) ** 2 * dt,
                                self._var0)
        self._t = t_s
        self._u_prev = u_norm
        why = None
        if gap:
            why = GATE_GAP
        elif not airborne:
            why = GATE_GROUND
        elif cos_tilt < math.cos(s.max_tilt_rad):
            why = GATE_TILT
        elif saturated or not s.min_command <= u_norm <= s.max_command:
            why = GATE_SATURATED
        if why is not None:
            self._clean_since = None
            self.gate_counts[why] += 1
            return why
        if self._clean_since is None:
            self._clean_since = t_s
        if t_s - self._clean_since < s.settle_s:
            self.gate_counts[GATE_SETTLING] += 1
            return GATE_SETTLING
        if t_s < self._next_fusion_t - 1e-6:  # (a microsecond's slack for float times)
            return None
        # on a fixed grid of update_period_s, restarted after a pause
        late = t_s - self._next_fusion_t >= s.update_period_s
        self._next_fusion_t = (t_s if late else self._next_fusion_t) + s.update_period_s
        return self._fuse(t_s, vel_down_m_s)

    def _restart_filters(self, u: float, c: float, v: float) -> None:
        """Filters at rest at the current values (no acceleration)."""
        self._lag = u
        self._phi1 = self._phi2 = GRAVITY_M_S2 * u * c
        self._v1 = v
        self._a2 = 0.0

    def _filter(self, dt: float, c: float, v: float) -> None:
        s = self.settings
        self._lag += _alpha(dt, s.thrust_lag_s) * (self._u_prev - self._lag)
        a = _alpha(dt, s.filter_time_constant_s)
        phi = GRAVITY_M_S2 * self._lag * c
        self._phi1 += a * (phi - self._phi1)
        self._phi2 += a * (self._phi1 - self._phi2)
        self._v1 += a * (v - self._v1)
        a1 = (v - self._v1) / s.filter_time_constant_s  # F1 of dv/dt, down positive
        self._a2 += a * (a1 - self._a2)

    def _fuse(self, t_s: float, vel_down_m_s: float) -> str | None:
        s = self.settings
        y = GRAVITY_M_S2 - self._a2  # filtered specific force along -z_B, times c
        h = self._phi2
        noise = s.accel_noise_m_s2 * (1.0 + max(0.0, abs(vel_down_m_s) - s.fast_climb_m_s))
        innovation = y - h * self._theta
        s_var = h * h * self._var + noise * noise
        self.last_innovation_m_s2 = innovation
        if innovation * innovation > s.gate_sigma ** 2 * s_var:
            self.rejected += 1
            self._hold_until = t_s + s.outlier_hold_s
            if self._rejecting_since is None:
                self._rejecting_since = t_s
            elif t_s - self._rejecting_since >= s.recover_after_s:
                # the hover value moved (or was never near the start): as uncertain as the
                # offset the innovation shows, so the next measurements pass and move it
                self._var = max(self._var0, (innovation / h) ** 2)
                self._rejecting_since = None
                self.recoveries += 1
            return "rejected"
        self._rejecting_since = None
        if t_s < self._hold_until:  # the filters still remember the outlier
            self.held += 1
            return "rejected"
        gain = self._var * h / s_var
        theta = self._theta + gain * innovation
        self._var *= 1.0 - gain * h
        lo, hi = 1.0 / self.upper, 1.0 / self.lower
        bounded = min(max(theta, lo), hi)
        if bounded != theta:
            if not self.at_bound:
                self.bound_hits += 1
            self.at_bound = True
        else:
            self.at_bound = False
        self._theta = bounded
        self.updates += 1
        hover = self.hover_norm
        self.min_hover = min(self.min_hover, hover)
        self.max_hover = max(self.max_hover, hover)
        return None


__all__ = ["GATES", "HOVER_MAX", "HOVER_MIN", "HoverThrustEstimator", "HoverThrustSettings"]
