"""Vehicle model: mass, inertia, rotors, the mixing matrix ``Gamma`` of eq. (dyn5), thrust curve.

A vehicle file (``configs/vehicles/<name>.yaml``) is read by
:func:`companion.vehicle.files.load_vehicle` into a frozen
:class:`VehicleModel`. Units are SI; rotor positions are in body FRD (docs/design.md, "Frames").

Mixing matrix. The paper writes ``[f, M] = Gamma omega_T`` with ``omega_T`` the squared rotor
speeds. Here ``Gamma`` maps **rotor thrusts** (N) to ``[f (N), M_x, M_y, M_z (N m)]``; the two
forms differ only by the constant thrust coefficient ``k_f`` (``T_i = k_f omega_i^2``). A rotor at
``r = (x, y, z)`` pushing with ``T`` along ``-z_B`` contributes ``r x (0, 0, -T) = (-y T, x T, 0)``,
so its column is ``[1, -y, x, s c]``.

Yaw sign ``s`` (FRD, z down). A positive yaw moment ``M_z`` turns the nose right (clockwise seen
from above). A propeller spinning counter-clockwise seen from above is held back by the air with
a clockwise torque, which its motor passes on to the airframe: a ``ccw`` rotor gives
``M_z = +c T`` and a ``cw`` rotor ``M_z = -c T``, with ``c = torque_coefficient_m``.

Thrust curve (PX4 ``THR_MDL_FAC`` style): a normalized motor command ``u`` in [0, 1] gives
``T = max_thrust_N * ((1 - k) u + k u^2)`` with ``k = thrust_curve_factor`` in [0, 1].
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import Enum
from functools import cached_property

import numpy as np

from companion.config.files import ConfigError
from companion.control.constants import GRAVITY_M_S2
from companion.control.linalg3 import IDENTITY, Mat3, Vec3

_SYMMETRY_TOL = 1e-9  # relative asymmetry allowed in the inertia matrix


class Spin(str, Enum):
    """Rotor spin direction, seen from above (looking down the body z axis)."""

    CW = "cw"
    CCW = "ccw"

    @property
    def yaw_sign(self) -> float:
        """Sign of the reaction yaw moment per unit thrust: +1 for ``ccw``, -1 for ``cw``."""
        return 1.0 if self is Spin.CCW else -1.0


@dataclass(frozen=True)
class Rotor:
    """One rotor: position in body FRD (m), spin, maximum thrust (N), yaw moment per newton (m)."""

    position_frd_m: Vec3
    spin: Spin
    max_thrust_N: float
    torque_coefficient_m: float

    @property
    def mixing_column(self) -> tuple[float, float, float, float]:
        """This rotor's column of ``Gamma``: ``(f, M_x, M_y, M_z)`` per newton of thrust."""
        x, y, _ = self.position_frd_m
        return (1.0, -y, x, self.spin.yaw_sign * self.torque_coefficient_m)


def thrust_fraction(u: float, curve_factor: float) -> float:
    """``(1 - k) u + k u^2``: thrust / max thrust for a motor command ``u`` (clipped to [0, 1])."""
    u = min(max(u, 0.0), 1.0)
    return (1.0 - curve_factor) * u + curve_factor * u * u


def command_for_thrust_fraction(fraction: float, curve_factor: float) -> float:
    """Inverse of :func:`thrust_fraction`: the command ``u`` in [0, 1] for a thrust fraction.

    Solves ``k u^2 + (1 - k) u - t = 0`` in the cancellation-free form
    ``u = 2 t / ((1 - k) + sqrt((1 - k)^2 + 4 k t))``, valid for every ``k`` in [0, 1].
    """
    t = min(max(fraction, 0.0), 1.0)
    if t == 0.0:
        return 0.0
    a = 1.0 - curve_factor
    return 2.0 * t / (a + math.sqrt(a * a + 4.0 * curve_factor * t))


@dataclass(frozen=True)
class VehicleModel:
    """A multirotor: rigid body plus rotors. Validated on construction (raises ConfigError).

    ``inertia_kg_m2`` is the body FRD inertia about the centre of mass, a row-major ``Mat3``.
    ``source`` (the file it came from) only labels error messages.
    """

    name: str
    mass_kg: float
    inertia_kg_m2: Mat3
    rotors: tuple[Rotor, ...]
    thrust_curve_factor: float = 0.0
    motor_time_constant_s: float = 0.0
    drag_coefficient_N_per_m_s: float = 0.0
    source: str = field(default="<VehicleModel>", compare=False)

    def __post_init__(self) -> None:
        self._validate()

    # --- derived quantities (computed once) ---------------------------------------------------

    @cached_property
    def principal_inertia(self) -> tuple[Vec3, Mat3]:
        """``(moments, Q)``: ``J = Q diag(moments) Q^T``, ``Q`` a rotation whose columns are the
        principal axes in body FRD. A diagonal ``J`` gives ``Q = I`` exactly."""
        j = self.inertia_kg_m2
        if j[1] == j[2] == j[3] == j[5] == j[6] == j[7] == 0.0:
            return (j[0], j[4], j[8]), IDENTITY
        moments, axes = np.linalg.eigh(np.asarray(j, dtype=float).reshape(3, 3))
        if np.linalg.det(axes) < 0.0:
            axes[:, 2] = -axes[:, 2]
        return tuple(float(v) for v in moments), tuple(float(v) for v in axes.ravel())

    @cached_property
    def inertia_inv(self) -> Mat3:
        """``J^-1`` (row-major ``Mat3``, 1/(kg m^2))."""
        inv = np.linalg.inv(np.reshape(self.inertia_kg_m2, (3, 3)))
        return tuple(float(v) for v in inv.ravel())

    @cached_property
    def _mixing_columns(self) -> tuple[tuple[float, float, float, float], ...]:
        return tuple(r.mixing_column for r in self.rotors)

    @cached_property
    def mixing_matrix(self) -> np.ndarray:
        """``Gamma`` (4 x n, read-only): rotor thrusts (N) -> ``[f (N), M_x, M_y, M_z (N m)]``."""
        gamma = np.array(self._mixing_columns, dtype=float).T
        gamma.flags.writeable = False
        return gamma

    @cached_property
    def allocation_matrix(self) -> np.ndarray:
        """Right inverse of ``Gamma`` (n x 4, read-only): the exact inverse for four rotors, the
        minimum-norm (Moore-Penrose) inverse for more."""
        gamma = self.mixing_matrix
        alloc = np.linalg.inv(gamma) if gamma.shape[1] == 4 else np.linalg.pinv(gamma)
        alloc.flags.writeable = False
        return alloc

    @cached_property
    def _allocation_rows(self) -> tuple[tuple[float, float, float, float], ...]:
        return tuple(tuple(float(v) for v in row) for row in self.allocation_matrix)

    @property
    def rotor_count(self) -> int:
        return len(self.rotors)

    @property
    def weight_N(self) -> float:
        """``m g`` (N)."""
        return self.mass_kg * GRAVITY_M_S2

    @property
    def max_total_thrust_N(self) -> float:
        """Sum of the rotors' maximum thrusts (N)."""
        return sum(r.max_thrust_N for r in self.rotors)

    @property
    def hover_thrust_per_rotor_N(self) -> tuple[float, ...]:
        """Rotor thrusts (N) for ``f = m g``, ``M = 0`` (all equal on a symmetric vehicle)."""
        return self.rotor_thrusts_for(self.weight_N, (0.0, 0.0, 0.0))

    # --- mixing and allocation ----------------------------------------------------------------

    def rotor_thrusts_for(self, thrust_N: float, moment_Nm: Vec3) -> tuple[float, ...]:
        """Rotor thrusts (N) giving total thrust ``f`` and body moment ``M``; not saturated."""
        mx, my, mz = moment_Nm
        # a list comprehension: a generator here costs twice as much (this runs every step)
        return tuple([
            a0 * thrust_N + a1 * mx + a2 * my + a3 * mz for a0, a1, a2, a3 in self._allocation_rows
        ])

    def rotor_thrusts_prioritized(self, thrust_N: float, moment_Nm: Vec3) -> tuple[float, ...]:
        """Rotor thrusts (N) for ``(f, M)`` within ``[0, max_thrust_N]``, giving up the least
        important part first, as a multicopter mixer does (docs/design.md, "Normalization and
        saturation"):

        1. the total thrust is clipped to what all rotors can give together;
        2. roll and pitch are scaled down together, keeping their direction, until they fit
           on top of that thrust;
        3. yaw gets what room is left (scaled down, not clipped rotor by rotor), since it is
           the weakest and least urgent axis.

        Unsaturated, this is exactly :meth:`rotor_thrusts_for`.
        """
        mx, my, mz = moment_Nm
        rows = self._allocation_rows
        tops = self._max_thrusts
        plain = self.rotor_thrusts_for(thrust_N, moment_Nm)
        for t, top in zip(plain, tops, strict=True):
            if not 0.0 <= t <= top:
                break
        else:
            return plain  # the common case: nothing saturates
        f = min(max(thrust_N, 0.0), self.max_total_thrust_N)
        base = [a0 * f for a0, _, _, _ in rows]
        # the pure thrust share can exceed a rotor's limit on an asymmetric vehicle
        s0 = min((top / b for b, top in zip(base, tops, strict=True) if b > top), default=1.0)
        if s0 < 1.0:
            base = [b * s0 for b in base]
        rp = [a1 * mx + a2 * my for _, a1, a2, _ in rows]
        s_rp = _largest_fit(base, rp, tops)
        mid = [b + s_rp * d for b, d in zip(base, rp, strict=True)]
        yaw = [a3 * mz for _, _, _, a3 in rows]
        s_y = _largest_fit(mid, yaw, tops)
        return tuple(min(max(m + s_y * d, 0.0), top)
                     for m, d, top in zip(mid, yaw, tops, strict=True))

    @cached_property
    def _max_thrusts(self) -> tuple[float, ...]:
        return tuple(r.max_thrust_N for r in self.rotors)

    def wrench_from_thrusts(self, thrusts_N) -> tuple[float, Vec3]:
        """``Gamma T``: ``(f (N), M (N m, body FRD))`` produced by rotor thrusts ``T``."""
        columns = self._mixing_columns
        if len(columns) == 4:
            # a quad, written out: the sums of the loop below in its order (the same floats),
            # at less than half its cost (the simulator calls this several times a step)
            (a0, a1, a2, a3), (b0, b1, b2, b3), (c0, c1, c2, c3), (d0, d1, d2, d3) = columns
            t0, t1, t2, t3 = thrusts_N  # ValueError for another count, as zip(strict=True)
            return (0.0 + a0 * t0 + b0 * t1 + c0 * t2 + d0 * t3,
                    (0.0 + a1 * t0 + b1 * t1 + c1 * t2 + d1 * t3,
                     0.0 + a2 * t0 + b2 * t1 + c2 * t2 + d2 * t3,
                     0.0 + a3 * t0 + b3 * t1 + c3 * t2 + d3 * t3))
        f = mx = my = mz = 0.0
        for (c0, c1, c2, c3), t in zip(columns, thrusts_N, strict=True):
            f += c0 * t
            mx += c1 * t
            my += c2 * t
            mz += c3 * t
        return f, (mx, my, mz)

    # --- thrust curve -------------------------------------------------------------------------

    def motor_command_to_thrust(self, u: float, rotor: int = 0) -> float:
        """Thrust (N) of rotor ``rotor`` for normalized motor command ``u`` in [0, 1]."""
        return self.rotors[rotor].max_thrust_N * thrust_fraction(u, self.thrust_curve_factor)

    def thrust_to_motor_command(self, thrust_N: float, rotor: int = 0) -> float:
        """Normalized motor command in [0, 1] giving ``thrust_N`` on rotor ``rotor`` (clipped)."""
        r = self.rotors[rotor]
        return command_for_thrust_fraction(thrust_N / r.max_thrust_N, self.thrust_curve_factor)

    # --- validation ---------------------------------------------------------------------------

    def _fail(self, field_name: str, message: str) -> ConfigError:
        return ConfigError(self.source, field_name, message)

    def _validate(self) -> None:
        if not (math.isfinite(self.mass_kg) and self.mass_kg > 0.0):
            raise self._fail("mass_kg", f"expected > 0 in kg, got {self.mass_kg:g}")
        self._validate_inertia()
        for key, value, top in (
            ("thrust_curve_factor", self.thrust_curve_factor, 1.0),
            ("motor_time_constant_s", self.motor_time_constant_s, math.inf),
            ("drag_coefficient_N_per_m_s", self.drag_coefficient_N_per_m_s, math.inf),
        ):
            if not (math.isfinite(value) and 0.0 <= value <= top):
                bound = "in [0, 1]" if top == 1.0 else ">= 0"
                raise self._fail(key, f"expected {bound}, got {value:g}")
        if len(self.rotors) < 4:
            raise self._fail("rotors", f"expected at least 4 rotors, got {len(self.rotors)}")
        for i, r in enumerate(self.rotors):
            where = f"rotors[{i}]"
            if not isinstance(r.spin, Spin):
                raise self._fail(f"{where}.spin", f"expected cw or ccw, got {r.spin!r}")
            if len(r.position_frd_m) != 3 or not all(map(math.isfinite, r.position_frd_m)):
                raise self._fail(f"{where}.position_frd_m", "expected 3 finite numbers in m")
            if not (math.isfinite(r.max_thrust_N) and r.max_thrust_N > 0.0):
                raise self._fail(
                    f"{where}.max_thrust_N", f"expected > 0 in N, got {r.max_thrust_N:g}"
                )
            if not (math.isfinite(r.torque_coefficient_m) and r.torque_coefficient_m >= 0.0):
                raise self._fail(
                    f"{where}.torque_coefficient_m",
                    f"expected >= 0 in m, got {r.torque_coefficient_m:g}",
                )
        rank = int(np.linalg.matrix_rank(self.mixing_matrix))
        if rank < 4:
            raise self._fail(
                "rotors",
                f"the rotors cannot produce every thrust and moment (rank of Gamma is {rank} < 4): "
                "check positions, spins and torque coefficients",
            )
        if self.max_total_thrust_N <= self.weight_N:
            raise self._fail(
                "rotors",
                f"total max thrust {self.max_total_thrust_N:g} N does not exceed the weight "
                f"{self.weight_N:g} N (mass_kg = {self.mass_kg:g}): the vehicle cannot hover",
            )
        for i, (t, r) in enumerate(zip(self.hover_thrust_per_rotor_N, self.rotors, strict=True)):
            if not (0.0 <= t <= r.max_thrust_N):
                raise self._fail(
                    f"rotors[{i}].max_thrust_N",
                    f"hover needs {t:g} N from this rotor, outside [0, {r.max_thrust_N:g}] N",
                )

    def _validate_inertia(self) -> None:
        j = self.inertia_kg_m2
        if len(j) != 9 or not all(map(math.isfinite, j)):
            raise self._fail("inertia_kg_m2", "expected 9 finite numbers (a 3x3 matrix in kg m^2)")
        a = np.asarray(j, dtype=float).reshape(3, 3)
        scale = float(np.max(np.abs(a)))
        if float(np.max(np.abs(a - a.T))) > _SYMMETRY_TOL * scale:
            raise self._fail("inertia_kg_m2", f"not symmetric: {a.tolist()}")
        moments = np.linalg.eigvalsh(a)
        if not moments[0] > 0.0:
            raise self._fail(
                "inertia_kg_m2", f"not positive definite (eigenvalues {moments.tolist()} kg m^2)"
            )
        # A rigid body's principal moments obey J1 + J2 >= J3 (triangle inequality).
        if moments[0] + moments[1] < moments[2] * (1.0 - _SYMMETRY_TOL):
            raise self._fail(
                "inertia_kg_m2",
                f"principal moments {moments.tolist()} break J1 + J2 >= J3: no rigid body has them",
            )


def _largest_fit(base: list[float], delta: list[float], tops: tuple[float, ...]) -> float:
    """Largest ``s`` in [0, 1] with ``0 <= base_i + s delta_i <= top_i`` for every rotor."""
    s = 1.0
    for b, d, top in zip(base, delta, tops, strict=True):
        if d > 0.0 and b + d > top:
            s = min(s, max(top - b, 0.0) / d)
        elif d < 0.0 and b + d < 0.0:
            s = min(s, max(b, 0.0) / -d)
    return s
