"""Analytic built-in reference trajectories, in local NED (m) with a heading (rad).

Every built-in but ``step`` is a sum of sinusoids plus a linear term per channel (north, east,
down, heading), so its derivatives are exact and cheap: the n-th derivative of
``a sin(w t + p)`` is ``a w^n sin(w t + p + n pi/2)``.

- ``pose(t)`` is what a reference source samples (position and heading only); it is called at
  every control step and uses plain floats and ``math``.
- ``derivatives(t)`` gives the exact derivatives up to snap (position) and yaw acceleration
  (heading). They exist for the ideal baseline controller and for measuring tracking errors
  against the true path; they never reach the paper's controller (docs/design.md, "Data flow").

Heading ``psi`` is yaw from north toward east; on circles it grows without bound (``w t``).
Parameters of the built-ins live in ``configs/trajectories/<name>.yaml``; see
:func:`load_trajectory`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol, runtime_checkable

import numpy as np

from companion.config.files import Fields, builtin_names, load_yaml_mapping, resolve_config_path
from companion.control.linalg3 import Vec3
from companion.control.types import ReferenceDerivatives

DEFAULT_CENTER_NED_M: Vec3 = (0.0, 0.0, -1.5)  # 1.5 m above the NED origin (z is down)


@runtime_checkable
class Trajectory(Protocol):
    """A reference path known in closed form."""

    name: str

    def derivatives(self, t_s: float) -> ReferenceDerivatives:
        """Exact position derivatives up to snap and heading up to yaw acceleration."""
        ...

    def pose(self, t_s: float) -> tuple[Vec3, float]:
        """Position (NED, m) and heading (rad) at ``t_s``; cheap, plain floats."""
        ...

    def start_pose(self) -> tuple[Vec3, float]:
        """``pose(0.0)``: where the vehicle should be when the trajectory starts."""
        ...


@dataclass(frozen=True, slots=True)
class Harmonic:
    """One term ``amplitude * sin(omega_rad_s * t + phase_rad)``."""

    amplitude: float
    omega_rad_s: float
    phase_rad: float = 0.0


@dataclass(frozen=True, slots=True)
class Channel:
    """A scalar signal ``offset + rate * t + sum(harmonics)`` (units of the channel)."""

    offset: float = 0.0
    rate: float = 0.0
    harmonics: tuple[Harmonic, ...] = ()

    def value(self, t_s: float) -> float:
        v = self.offset + self.rate * t_s
        for h in self.harmonics:
            v += h.amplitude * math.sin(h.omega_rad_s * t_s + h.phase_rad)
        return v

    def derivatives(self, t_s: float, order: int) -> list[float]:
        """``[value, d/dt, ..., d^order/dt^order]`` at ``t_s`` (``order >= 1``)."""
        out = [self.offset + self.rate * t_s, self.rate] + [0.0] * (order - 1)
        for h in self.harmonics:
            theta = h.omega_rad_s * t_s + h.phase_rad
            s = math.sin(theta)
            c = math.cos(theta)
            cycle = (s, c, -s, -c)
            coeff = h.amplitude
            for n in range(order + 1):
                out[n] += coeff * cycle[n % 4]
                coeff *= h.omega_rad_s
        return out

    def derivatives_to_snap(self, t_s: float) -> tuple[float, float, float, float, float]:
        """:meth:`derivatives` of order 4 (value to snap) written out: the same operations in
        the same order (the same floats), for the position channels at every control step."""
        d0, d1, d2, d3, d4 = self.offset + self.rate * t_s, self.rate, 0.0, 0.0, 0.0
        sin, cos = math.sin, math.cos
        for h in self.harmonics:
            w = h.omega_rad_s
            theta = w * t_s + h.phase_rad
            s = sin(theta)
            c = cos(theta)
            coeff = h.amplitude
            d0 += coeff * s
            coeff *= w
            d1 += coeff * c
            coeff *= w
            d2 += coeff * -s
            coeff *= w
            d3 += coeff * -c
            coeff *= w
            d4 += coeff * s
        return d0, d1, d2, d3, d4

    def derivatives_to_acceleration(self, t_s: float) -> tuple[float, float, float]:
        """:meth:`derivatives` of order 2 written out (the same floats), for the heading."""
        d0, d1, d2 = self.offset + self.rate * t_s, self.rate, 0.0
        sin, cos = math.sin, math.cos
        for h in self.harmonics:
            w = h.omega_rad_s
            theta = w * t_s + h.phase_rad
            s = sin(theta)
            coeff = h.amplitude
            d0 += coeff * s
            coeff *= w
            d1 += coeff * cos(theta)
            coeff *= w
            d2 += coeff * -s
        return d0, d1, d2

    def second_derivative_bound(self) -> float:
        """An upper bound on ``|d^2/dt^2|`` over all t: ``sum |a_i| w_i^2``."""
        return sum(abs(h.amplitude) * h.omega_rad_s**2 for h in self.harmonics)


@dataclass(frozen=True, slots=True)
class SinusoidTrajectory:
    """A path whose north, east, down and heading channels are each a :class:`Channel`."""

    name: str
    north: Channel
    east: Channel
    down: Channel
    yaw: Channel

    def pose(self, t_s: float) -> tuple[Vec3, float]:
        return (
            (self.north.value(t_s), self.east.value(t_s), self.down.value(t_s)),
            self.yaw.value(t_s),
        )

    def start_pose(self) -> tuple[Vec3, float]:
        return self.pose(0.0)

    def derivatives(self, t_s: float) -> ReferenceDerivatives:
        x0, x1, x2, x3, x4 = self.north.derivatives_to_snap(t_s)
        y0, y1, y2, y3, y4 = self.east.derivatives_to_snap(t_s)
        z0, z1, z2, z3, z4 = self.down.derivatives_to_snap(t_s)
        psi0, psi1, psi2 = self.yaw.derivatives_to_acceleration(t_s)
        # positional arguments: cheaper than keywords in the frozen dataclass's __init__
        return ReferenceDerivatives((x0, y0, z0), (x1, y1, z1), (x2, y2, z2), (x3, y3, z3),
                                    (x4, y4, z4), psi0, psi1, psi2)

    def acc_bound_m_s2(self) -> float:
        """An upper bound on ``|acceleration|`` (m/s^2) valid for every t."""
        return math.sqrt(
            self.north.second_derivative_bound() ** 2
            + self.east.second_derivative_bound() ** 2
            + self.down.second_derivative_bound() ** 2
        )


@dataclass(frozen=True, slots=True)
class StepTrajectory:
    """Hold ``start_ned_m``; from ``step_time_s`` on, hold ``start_ned_m + step_ned_m``.

    A true discontinuity: ``pose`` jumps at ``step_time_s`` (the new value holds from that
    instant on). The derivatives are zero everywhere; at the jump itself they are an impulse
    that no finite value represents, and zero is reported there too.
    """

    name: str
    start_ned_m: Vec3
    step_ned_m: Vec3
    step_time_s: float
    yaw_rad: float = 0.0
    yaw_step_rad: float = 0.0

    def pose(self, t_s: float) -> tuple[Vec3, float]:
        if t_s < self.step_time_s:
            return self.start_ned_m, self.yaw_rad
        s, d = self.start_ned_m, self.step_ned_m
        return (s[0] + d[0], s[1] + d[1], s[2] + d[2]), self.yaw_rad + self.yaw_step_rad

    def start_pose(self) -> tuple[Vec3, float]:
        return self.pose(0.0)

    def derivatives(self, t_s: float) -> ReferenceDerivatives:
        pos, yaw = self.pose(t_s)
        zero = (0.0, 0.0, 0.0)
        return ReferenceDerivatives(pos, zero, zero, zero, zero, yaw, 0.0, 0.0)


# --- built-in constructors -------------------------------------------------------------------


def _vec3(v: Sequence[float]) -> Vec3:
    x, y, z = v
    return (float(x), float(y), float(z))


def _positive(name: str, value: float) -> float:
    if not (math.isfinite(value) and value > 0.0):
        raise ValueError(f"{name} must be a positive finite number, got {value!r}")
    return float(value)


def hover_trajectory(position_ned_m: Sequence[float] = DEFAULT_CENTER_NED_M, yaw_rad: float = 0.0,
                     name: str = "hover") -> SinusoidTrajectory:
    """A fixed point and heading."""
    x, y, z = _vec3(position_ned_m)
    return SinusoidTrajectory(name, Channel(x), Channel(y), Channel(z), Channel(float(yaw_rad)))


def step_trajectory(start_ned_m: Sequence[float] = DEFAULT_CENTER_NED_M,
                    step_ned_m: Sequence[float] = (1.0, 0.0, 0.0), step_time_s: float = 1.0,
                    yaw_rad: float = 0.0, yaw_step_rad: float = 0.0,
                    name: str = "step") -> StepTrajectory:
    """Hover at ``start_ned_m``, then jump by ``step_ned_m`` at ``step_time_s``."""
    return StepTrajectory(name, _vec3(start_ned_m), _vec3(step_ned_m), float(step_time_s),
                          float(yaw_rad), float(yaw_step_rad))


def circle_trajectory(radius_m: float = 1.0, period_s: float = 6.0,
                      center_ned_m: Sequence[float] = DEFAULT_CENTER_NED_M,
                      climb_rate_m_s: float = 0.0, name: str = "circle") -> SinusoidTrajectory:
    """``x = r cos(w t)``, ``y = r sin(w t)`` about the centre, ``psi = w t``, ``w = 2 pi / T``.

    ``climb_rate_m_s`` > 0 climbs (z decreases at that rate): a helix.
    """
    r = _positive("radius_m", radius_m)
    w = 2.0 * math.pi / _positive("period_s", period_s)
    cx, cy, cz = _vec3(center_ned_m)
    return SinusoidTrajectory(
        name,
        north=Channel(cx, 0.0, (Harmonic(r, w, 0.5 * math.pi),)),  # r sin(wt + pi/2) = r cos(wt)
        east=Channel(cy, 0.0, (Harmonic(r, w, 0.0),)),
        down=Channel(cz, 0.0 - float(climb_rate_m_s)),
        yaw=Channel(0.0, w),
    )


def helix_trajectory(radius_m: float = 1.0, period_s: float = 6.0,
                     center_ned_m: Sequence[float] = DEFAULT_CENTER_NED_M,
                     climb_rate_m_s: float = 0.1, name: str = "helix") -> SinusoidTrajectory:
    """The circle, climbing at ``climb_rate_m_s`` (upward positive); ``psi = w t``."""
    return circle_trajectory(radius_m, period_s, center_ned_m, climb_rate_m_s, name)


def figure8_trajectory(amplitude_north_m: float = 2.0, amplitude_east_m: float = 1.0,
                       period_s: float = 8.0,
                       center_ned_m: Sequence[float] = DEFAULT_CENTER_NED_M,
                       name: str = "figure8") -> SinusoidTrajectory:
    """``x = A_n sin(w t)``, ``y = A_e sin(2 w t)`` about the centre, ``psi = w t``."""
    an = _positive("amplitude_north_m", amplitude_north_m)
    ae = _positive("amplitude_east_m", amplitude_east_m)
    w = 2.0 * math.pi / _positive("period_s", period_s)
    cx, cy, cz = _vec3(center_ned_m)
    return SinusoidTrajectory(
        name,
        north=Channel(cx, 0.0, (Harmonic(an, w),)),
        east=Channel(cy, 0.0, (Harmonic(ae, 2.0 * w),)),
        down=Channel(cz),
        yaw=Channel(0.0, w),
    )


def random_target_trajectory(
    rng: np.random.Generator | int,
    *,
    max_acc_m_s2: float = 3.0,
    max_excursion_m: float = 3.0,
    components_per_axis: int = 3,
    min_period_s: float = 4.0,
    max_period_s: float = 12.0,
    vertical_fraction: float = 0.2,
    center_ned_m: Sequence[float] = DEFAULT_CENTER_NED_M,
    heading_amplitude_rad: float = 0.5,
    heading_period_s: float = 12.0,
    name: str = "target",
) -> SinusoidTrajectory:
    """A smooth random path for a non-cooperative target, ``|acc| <= max_acc_m_s2`` for all t.

    Each axis is ``components_per_axis`` sinusoids with random relative amplitudes, periods
    uniform in ``[min_period_s, max_period_s]`` and phases. The guarantee is by construction:
    an axis's acceleration is at most ``B = sum a_i w_i^2``, so each horizontal axis is scaled
    to ``B <= max_acc / sqrt(2 + f^2)`` and the vertical one to ``f`` times that
    (``f = vertical_fraction``), giving ``|acc| <= sqrt(Bx^2 + By^2 + Bz^2) <= max_acc``. The
    scale is further reduced if needed so that ``sum a_i <= max_excursion_m`` horizontally
    (``f * max_excursion_m`` vertically): the path stays in a box about ``center_ned_m``.

    Heading is a slow sinusoid ``heading_amplitude_rad sin(2 pi t / heading_period_s + p)``:
    smooth and defined even when the target stops.

    ``rng`` is a ``numpy.random.Generator`` or a seed; the draws use it alone.
    """
    if not isinstance(rng, np.random.Generator):
        rng = np.random.default_rng(rng)
    max_acc = _positive("max_acc_m_s2", max_acc_m_s2)
    max_exc = _positive("max_excursion_m", max_excursion_m)
    t_lo = _positive("min_period_s", min_period_s)
    t_hi = _positive("max_period_s", max_period_s)
    if t_lo > t_hi:
        raise ValueError(f"min_period_s ({t_lo}) must not exceed max_period_s ({t_hi})")
    if components_per_axis < 1:
        raise ValueError(f"components_per_axis must be >= 1, got {components_per_axis}")
    if not 0.0 <= vertical_fraction <= 1.0:
        raise ValueError(f"vertical_fraction must be in [0, 1], got {vertical_fraction}")
    w_lo, w_hi = 2.0 * math.pi / t_hi, 2.0 * math.pi / t_lo
    f = float(vertical_fraction)
    acc_h = max_acc / math.sqrt(2.0 + f * f)

    def axis(offset: float, acc_budget: float, pos_budget: float) -> Channel:
        omegas = rng.uniform(w_lo, w_hi, components_per_axis)
        weights = rng.uniform(0.2, 1.0, components_per_axis)
        phases = rng.uniform(0.0, 2.0 * math.pi, components_per_axis)
        if acc_budget <= 0.0 or pos_budget <= 0.0:
            return Channel(offset)
        scale = min(acc_budget / float(np.sum(weights * omegas**2)),
                    pos_budget / float(np.sum(weights)))
        return Channel(offset, 0.0, tuple(
            Harmonic(float(a) * scale, float(w), float(p))
            for a, w, p in zip(weights, omegas, phases, strict=True)
        ))

    cx, cy, cz = _vec3(center_ned_m)
    north = axis(cx, acc_h, max_exc)
    east = axis(cy, acc_h, max_exc)
    down = axis(cz, f * acc_h, f * max_exc)
    heading_phase = float(rng.uniform(0.0, 2.0 * math.pi))
    w_psi = 2.0 * math.pi / _positive("heading_period_s", heading_period_s)
    harmonics = (Harmonic(float(heading_amplitude_rad), w_psi, heading_phase),)
    yaw = Channel(0.0, 0.0, harmonics if heading_amplitude_rad != 0.0 else ())
    return SinusoidTrajectory(name, north, east, down, yaw)


# --- configuration files ---------------------------------------------------------------------


def _center(fields: Fields, key: str = "center_ned_m") -> Vec3:
    return _vec3(fields.vector(key, 3, list(DEFAULT_CENTER_NED_M), unit="m"))


def _build_hover(fields: Fields, name: str, seed: int | None) -> Trajectory:
    return hover_trajectory(_center(fields, "position_ned_m"),
                            fields.number("yaw_rad", 0.0, unit="rad"), name)


def _build_step(fields: Fields, name: str, seed: int | None) -> Trajectory:
    return step_trajectory(
        _center(fields, "start_ned_m"),
        fields.vector("step_ned_m", 3, [1.0, 0.0, 0.0], unit="m"),
        fields.number("step_time_s", 1.0, minimum=0.0, unit="s"),
        fields.number("yaw_rad", 0.0, unit="rad"),
        fields.number("yaw_step_rad", 0.0, unit="rad"),
        name,
    )


def _circle_fields(fields: Fields) -> tuple[float, float, Vec3]:
    return (
        fields.number("radius_m", 1.0, minimum=0.0, exclusive_minimum=True, unit="m"),
        fields.number("period_s", 6.0, minimum=0.0, exclusive_minimum=True, unit="s"),
        _center(fields),
    )


def _build_circle(fields: Fields, name: str, seed: int | None) -> Trajectory:
    return circle_trajectory(*_circle_fields(fields), name=name)


def _build_helix(fields: Fields, name: str, seed: int | None) -> Trajectory:
    radius, period, center = _circle_fields(fields)
    climb = fields.number("climb_rate_m_s", 0.1, unit="m/s")
    return helix_trajectory(radius, period, center, climb, name)


def _build_figure8(fields: Fields, name: str, seed: int | None) -> Trajectory:
    return figure8_trajectory(
        fields.number("amplitude_north_m", 2.0, minimum=0.0, exclusive_minimum=True, unit="m"),
        fields.number("amplitude_east_m", 1.0, minimum=0.0, exclusive_minimum=True, unit="m"),
        fields.number("period_s", 8.0, minimum=0.0, exclusive_minimum=True, unit="s"),
        _center(fields),
        name,
    )


def _build_target(fields: Fields, name: str, seed: int | None) -> Trajectory:
    file_seed = fields.integer("seed", 0, minimum=0)

    def pos(key: str, default: float, unit: str) -> float:
        return fields.number(key, default, minimum=0.0, exclusive_minimum=True, unit=unit)

    min_period = pos("min_period_s", 4.0, "s")
    max_period = pos("max_period_s", 12.0, "s")
    if min_period > max_period:
        raise fields.error("min_period_s", f"must not exceed max_period_s ({max_period:g} s)")
    return random_target_trajectory(
        np.random.default_rng(file_seed if seed is None else seed),
        max_acc_m_s2=pos("max_acc_m_s2", 3.0, "m/s^2"),
        max_excursion_m=pos("max_excursion_m", 3.0, "m"),
        components_per_axis=fields.integer("components_per_axis", 3, minimum=1, maximum=16),
        min_period_s=min_period,
        max_period_s=max_period,
        vertical_fraction=fields.number("vertical_fraction", 0.2, minimum=0.0, maximum=1.0),
        center_ned_m=_center(fields),
        heading_amplitude_rad=fields.number("heading_amplitude_rad", 0.5, minimum=0.0,
                                            unit="rad"),
        heading_period_s=pos("heading_period_s", 12.0, "s"),
        name=name,
    )


_BUILDERS: dict[str, Callable[[Fields, str, int | None], Trajectory]] = {
    "hover": _build_hover,
    "step": _build_step,
    "circle": _build_circle,
    "figure8": _build_figure8,
    "helix": _build_helix,
    "target": _build_target,
}


def trajectory_types() -> list[str]:
    """The values the ``type:`` field of a trajectory file accepts."""
    return sorted(_BUILDERS)


def builtin_trajectory_names() -> list[str]:
    """Names of the shipped trajectory files (``configs/trajectories/*.yaml``)."""
    return builtin_names("trajectories")


def load_trajectory(name_or_path: str | Path, seed: int | None = None) -> Trajectory:
    """A trajectory from a built-in name (``circle``) or a YAML file path.

    The file's ``type:`` picks the kind; its other fields are that kind's parameters, checked
    for type and range; unknown fields are refused. Errors are
    :class:`~companion.config.files.ConfigError` naming the file and field. ``seed``, when given,
    overrides the file's ``seed`` for random kinds (``target``) and is ignored by the others.
    The trajectory is named after the file's stem.
    """
    path = resolve_config_path("trajectories", str(name_or_path))
    fields = Fields(str(path), load_yaml_mapping(path))
    kind = fields.choice("type", trajectory_types())
    trajectory = _BUILDERS[kind](fields, path.stem, seed)
    fields.finish()
    return trajectory
