"""A flight's reference: a smooth takeoff to the trajectory's start, then the trajectory,
anchored where the vehicle is (or, with ``anchor=False``, flown where it is).

The trajectory is moved so that its start lies above the vehicle's position (its altitude
kept, or set by ``takeoff_altitude_m``); a quintic blend (zero velocity and acceleration at
both ends) carries the reference from the vehicle's pose there in ``takeoff_s``. Exact
derivatives are known, for measuring errors; the controller still only gets samples.
"""

from __future__ import annotations

import math

from ..control.linalg3 import Vec3
from ..control.types import ReferenceDerivatives


def _quintic(tau: float) -> tuple[float, float, float, float, float]:
    """s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5 and its four derivatives in tau."""
    t2, t3 = tau * tau, tau * tau * tau
    return (10 * t3 - 15 * t3 * tau + 6 * t3 * t2, 30 * t2 - 60 * t3 + 30 * t2 * t2,
            60 * tau - 180 * t2 + 120 * t3, 60 - 360 * tau + 360 * t2, -360 + 720 * tau)


class TakeoffThenTrajectory:
    """Implements the Trajectory protocol of ``companion.reference``."""

    def __init__(self, trajectory, vehicle_pos_ned_m: Vec3, vehicle_yaw_rad: float,
                 takeoff_s: float, takeoff_altitude_m: float | None = None,
                 anchor: bool = True):
        if not takeoff_s > 0:
            raise ValueError(f"takeoff time must be positive, got {takeoff_s}")
        self.trajectory = trajectory
        self.name = f"takeoff+{trajectory.name}"
        (sx, sy, sz), s_yaw = trajectory.start_pose()
        x0, y0, z0 = vehicle_pos_ned_m
        target_z = z0 - takeoff_altitude_m if takeoff_altitude_m is not None else sz
        if anchor:  # the trajectory's start moved above the vehicle
            self.offset = (x0 - sx, y0 - sy, target_z - sz)
        else:  # flown where it is: the takeoff goes to its start
            self.offset = (0.0, 0.0, 0.0)
        self.start = (x0, y0, z0)
        self.target = (sx + self.offset[0], sy + self.offset[1], sz + self.offset[2])
        # the nearest equivalent of the trajectory's start heading to the vehicle's heading
        self.yaw0 = vehicle_yaw_rad
        self.yaw1 = vehicle_yaw_rad + math.remainder(s_yaw - vehicle_yaw_rad, 2 * math.pi)
        self.yaw_offset = self.yaw1 - s_yaw
        self.takeoff_s = takeoff_s

    def start_pose(self) -> tuple[Vec3, float]:
        return self.start, self.yaw0

    def pose(self, t_s: float) -> tuple[Vec3, float]:
        if t_s < self.takeoff_s:
            s = _quintic(max(t_s, 0.0) / self.takeoff_s)[0]
            p0, p1 = self.start, self.target
            return ((p0[0] + s * (p1[0] - p0[0]), p0[1] + s * (p1[1] - p0[1]),
                     p0[2] + s * (p1[2] - p0[2])), self.yaw0 + s * (self.yaw1 - self.yaw0))
        (x, y, z), yaw = self.trajectory.pose(t_s - self.takeoff_s)
        o = self.offset
        return (x + o[0], y + o[1], z + o[2]), yaw + self.yaw_offset

    def derivatives(self, t_s: float) -> ReferenceDerivatives:
        if t_s < self.takeoff_s:
            T = self.takeoff_s  # noqa: N806
            s = _quintic(max(t_s, 0.0) / T)
            d = [c / T**k for k, c in enumerate(s)]
            p0, p1 = self.start, self.target
            dp = tuple(b - a for a, b in zip(p0, p1, strict=True))
            pos = tuple(a + d[0] * e for a, e in zip(p0, dp, strict=True))
            vec = [tuple(d[k] * e for e in dp) for k in range(1, 5)]
            dyaw = self.yaw1 - self.yaw0
            return ReferenceDerivatives(pos, vec[0], vec[1], vec[2], vec[3],
                                        self.yaw0 + d[0] * dyaw, d[1] * dyaw, d[2] * dyaw)
        r = self.trajectory.derivatives(t_s - self.takeoff_s)
        o = self.offset
        return ReferenceDerivatives(
            (r.pos_ned_m[0] + o[0], r.pos_ned_m[1] + o[1], r.pos_ned_m[2] + o[2]),
            r.vel_ned_m_s, r.acc_ned_m_s2, r.jerk_ned_m_s3, r.snap_ned_m_s4,
            r.yaw_rad + self.yaw_offset, r.yaw_rate_rad_s, r.yaw_acc_rad_s2)
