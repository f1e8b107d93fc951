"""The companion's actuator allocation: ``(f, M)`` -> normalized actuator controls.

For SET_ACTUATOR_CONTROL_TARGET (docs/design.md, "Messages"): ``controls[0..2]`` = normalized
roll, pitch, yaw torque in [-1, 1], ``controls[3]`` = normalized thrust in [0, 1]. The
normalization is :class:`companion.vehicle.normalization.ActuatorScales` for the companion's
own vehicle file:

    roll = k_rp Mx,  pitch = k_rp My,  yaw = k_y Mz,  thrust = f / F_max

the exact inverse of the autopilot's mixer (the SITL's ``sitl_model.mixer.Mixer``) for the
same vehicle file when nothing saturates. Here each control is only clipped to its range and
the clip reported; how a saturating command is shared out among the rotors is the autopilot
mixer's business (docs/design.md, "Normalization and saturation").

For SET_ATTITUDE_TARGET the thrust model is the same: ``u = f / F_max``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

from companion.control.linalg3 import Vec3
from companion.vehicle.model import VehicleModel
from companion.vehicle.normalization import ActuatorScales, Controls, actuator_scales


@dataclass(frozen=True, slots=True)
class ClippedAxes:
    """Which normalized controls were clipped to their range (and in which direction the
    request went beyond it: +1 above, -1 below, 0 not clipped)."""

    roll: int = 0
    pitch: int = 0
    yaw: int = 0
    thrust: int = 0

    @property
    def any(self) -> bool:
        return bool(self.roll or self.pitch or self.yaw or self.thrust)


NOT_CLIPPED = ClippedAxes()


class Allocation(NamedTuple):
    """``controls`` = ``(roll, pitch, yaw, thrust)`` after clipping; ``clipped`` says which."""

    controls: Controls
    clipped: ClippedAxes


def _clip(x: float, lo: float, hi: float) -> tuple[float, int]:
    if x > hi:
        return hi, 1
    if x < lo:
        return lo, -1
    return x, 0


class ActuatorAllocation:
    """``(f, M)`` <-> normalized controls for one vehicle file (module docstring)."""

    def __init__(self, vehicle: VehicleModel, scales: ActuatorScales | None = None):
        self.vehicle = vehicle
        self.scales = scales or actuator_scales(vehicle)
        self._f_max = self.scales.max_collective_thrust_N
        self._k_rp = self.scales.roll_pitch_scale_per_Nm
        self._k_y = self.scales.yaw_scale_per_Nm

    @property
    def max_collective_thrust_N(self) -> float:
        """``F_max`` (N): the thrust of ``u = 1``."""
        return self._f_max

    def allocate(self, thrust_N: float, moment_Nm: Vec3) -> Allocation:
        """Normalized controls for ``(f, M)``, each clipped to its range, with the clip flags.

        Raises ValueError for a non-finite input (never returns NaN).
        """
        mx, my, mz = moment_Nm
        if not (math.isfinite(thrust_N) and math.isfinite(mx) and math.isfinite(my)
                and math.isfinite(mz)):
            raise ValueError(f"allocation input is not finite: f = {thrust_N!r}, "
                             f"M = {tuple(moment_Nm)!r}")
        k = self._k_rp
        r, cr = _clip(k * mx, -1.0, 1.0)
        p, cp = _clip(k * my, -1.0, 1.0)
        y, cy = _clip(self._k_y * mz, -1.0, 1.0)
        t, ct = _clip(thrust_N / self._f_max, 0.0, 1.0)
        clipped = ClippedAxes(cr, cp, cy, ct) if (cr or cp or cy or ct) else NOT_CLIPPED
        return Allocation((r, p, y, t), clipped)

    def clips(self, thrust_N: float, moment_Nm: Vec3) -> bool:
        """Whether :meth:`allocate` would clip any control (``allocate(...).clipped.any``),
        without building the result; the inputs must be finite (not checked here)."""
        mx, my, mz = moment_Nm
        k = self._k_rp
        r, p, y = k * mx, k * my, self._k_y * mz
        t = thrust_N / self._f_max
        return (r > 1.0 or r < -1.0 or p > 1.0 or p < -1.0 or y > 1.0 or y < -1.0
                or t > 1.0 or t < 0.0)

    def to_controls(self, thrust_N: float, moment_Nm: Vec3) -> Controls:
        """``(roll, pitch, yaw, thrust)`` for ``(f, M)``: :meth:`allocate` without the flags."""
        return self.allocate(thrust_N, moment_Nm).controls

    def to_wrench(self, roll: float, pitch: float, yaw: float,
                  thrust: float) -> tuple[float, Vec3]:
        """``(f, M)`` the controls stand for (unsaturated mixer): inverse of :meth:`to_controls`."""
        return self.scales.denormalize(roll, pitch, yaw, thrust)

    def thrust_to_normalized(self, thrust_N: float) -> float:
        """Normalized thrust in [0, 1] for ``f`` (N), SET_ATTITUDE_TARGET: ``u = f / F_max``."""
        if not math.isfinite(thrust_N):
            raise ValueError(f"thrust is not finite: {thrust_N!r}")
        return _clip(thrust_N / self._f_max, 0.0, 1.0)[0]

    def normalized_to_thrust(self, u: float) -> float:
        """Thrust (N) for a normalized thrust ``u`` (clipped to [0, 1]): ``f = u F_max``."""
        if not math.isfinite(u):
            raise ValueError(f"normalized thrust is not finite: {u!r}")
        return _clip(u, 0.0, 1.0)[0] * self._f_max
