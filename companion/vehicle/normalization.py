"""Normalized actuator controls and the SITL's multicopter mixer (PX4-like saturation handling).

Normalization (:class:`ActuatorScales`, shared with the companion's allocation)
--------------------------------------------------------------------------------
Let ``A`` be the vehicle's allocation matrix (n x 4, ``T = A [f, Mx, My, Mz]``) and ``Tmax_i``
the rotor limits. Each rotor's normalized output is ``m_i = T_i / Tmax_i`` in [0, 1]. The
normalized controls are ``u = (roll, pitch, yaw, thrust)`` with roll, pitch, yaw in [-1, 1] and
thrust in [0, 1], and the mixer is linear, ``m = S u``, with the columns of ``S``:

- thrust: ``S_t,i = A[i,0] F_max / Tmax_i`` with ``F_max = min_i Tmax_i / A[i,0]``, the
  collective thrust (N) at which the first rotor saturates: ``u_t = 1 <-> f = F_max``, and
  ``max_i S_t,i = 1``;
- roll and pitch: ``A[:,1] / Tmax`` and ``A[:,2] / Tmax``, both divided by one common factor
  ``k_rp`` (1/(N m)) chosen so that the largest ``|S|`` over these two columns is 1:
  ``k_rp = max_i max(|A[i,1]|, |A[i,2]|) / Tmax_i``;
- yaw: ``A[:,3] / Tmax`` divided by ``k_y = max_i |A[i,3]| / Tmax_i`` (largest ``|S_yaw|`` is 1).

Hence, with nothing saturated, ``u = (k_rp Mx, k_rp My, k_y Mz, f / F_max)`` exactly, and
``T_i = Tmax_i (S u)_i = (A [f, M])_i``: the mixer is the exact inverse of the normalization.
A full roll or pitch command (``|u| = 1``) swings the most-loaded rotor over its whole range.

Hover. By this normalization the vehicle hovers at ``u_file = m g / F_max``
(:func:`file_hover_thrust`; the f450: 0.433). SET_ATTITUDE_TARGET's thrust uses the same map,
``u = f / F_max``, times the hover-thrust estimate's correction ``u_h / u_file``
(:mod:`companion.vehicle.hover_thrust`, docs/design.md, "Hover thrust estimate"): exactly
this map while the estimate equals ``u_file``.
"""

from __future__ import annotations

from dataclasses import dataclass

from companion.control.linalg3 import Vec3
from companion.vehicle.model import VehicleModel

Controls = tuple[float, float, float, float]


@dataclass(frozen=True)
class ActuatorScales:
    """The normalization of the module docstring. ``mixer_rows[i] = (S_r, S_p, S_y, S_t)`` of
    rotor ``i``; ``max_thrusts_N[i] = Tmax_i``."""

    max_collective_thrust_N: float  # F_max (N): u_t = 1
    roll_pitch_scale_per_Nm: float  # k_rp (1/(N m)): u_roll = k_rp Mx, u_pitch = k_rp My
    yaw_scale_per_Nm: float  # k_y (1/(N m)): u_yaw = k_y Mz
    mixer_rows: tuple[Controls, ...]
    max_thrusts_N: tuple[float, ...]

    def normalize(self, thrust_N: float, moment_Nm: Vec3) -> Controls:
        """``(roll, pitch, yaw, thrust)`` for ``(f, M)``; linear, not clipped."""
        k, ky = self.roll_pitch_scale_per_Nm, self.yaw_scale_per_Nm
        return (k * moment_Nm[0], k * moment_Nm[1], ky * moment_Nm[2],
                thrust_N / self.max_collective_thrust_N)

    def denormalize(self, roll: float, pitch: float, yaw: float,
                    thrust: float) -> tuple[float, Vec3]:
        """``(f (N), M (N m))`` for normalized controls; inverse of :meth:`normalize`."""
        k, ky = self.roll_pitch_scale_per_Nm, self.yaw_scale_per_Nm
        return thrust * self.max_collective_thrust_N, (roll / k, pitch / k, yaw / ky)


def file_hover_thrust(vehicle: VehicleModel, scales: ActuatorScales | None = None) -> float:
    """``u_file = m g / F_max``: the normalized collective that hovers by the vehicle file
    (``scales``: the file's :func:`actuator_scales`, computed when not given)."""
    scales = scales or actuator_scales(vehicle)
    return vehicle.weight_N / scales.max_collective_thrust_N


def actuator_scales(vehicle: VehicleModel) -> ActuatorScales:
    """The normalization shared by the SITL mixer and the companion's allocation."""
    a = [tuple(float(v) for v in row) for row in vehicle.allocation_matrix]
    tops = tuple(float(r.max_thrust_N) for r in vehicle.rotors)
    if not all(row[0] > 0.0 for row in a):
        raise ValueError(f"{vehicle.name}: every rotor must carry a share of the collective "
                         "thrust (allocation column 0 > 0) for the mixer's collective shift")
    f_max = min(top / row[0] for row, top in zip(a, tops, strict=True))
    k_rp = max(max(abs(row[1]), abs(row[2])) / top for row, top in zip(a, tops, strict=True))
    k_y = max(abs(row[3]) / top for row, top in zip(a, tops, strict=True))
    if not (k_rp > 0.0 and k_y > 0.0):
        raise ValueError(f"{vehicle.name}: the rotors give no roll/pitch or yaw authority")
    rows = tuple(
        (row[1] / (top * k_rp), row[2] / (top * k_rp), row[3] / (top * k_y),
         row[0] * f_max / top)
        for row, top in zip(a, tops, strict=True)
    )
    return ActuatorScales(f_max, k_rp, k_y, rows, tops)
