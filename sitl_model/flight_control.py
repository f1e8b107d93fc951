"""The SITL autopilot's own controllers: PX4-like attitude/rate cascade and position control.

Pure plain-float code; the caller gives ``dt`` (the vehicle's clock, docs/design.md, "Time").
Frames: NED,
body FRD, ``R`` body -> NED, thrust along -z_B; quaternions ``[w, x, y, z]`` body -> NED.

Attitude and rates (:class:`AttitudeRateController`)
    attitude error -> rate setpoint (P, 1/s) [+ body-rate feed-forward] -> rate limits ->
    rate PID giving a desired angular acceleration ``alpha`` (P 1/s, I 1/s^2, D dimensionless,
    derivative on the measured rate, low-pass filtered) -> ``M = J alpha + Omega x J Omega``
    -> normalized controls through :class:`~sitl_model.mixer.ActuatorScales`.
    The attitude error is that of the quaternion ``q_e = q^-1 q_sp`` (``w >= 0``: the short
    way), ``rate_sp = P * 2 q_e.xyz``. With ``yaw_weight`` the yaw part of the setpoint is first
    reduced to ``w = P_yaw / mean(P_roll, P_pitch)`` of itself (PX4 style): the thrust axis is
    brought to its setpoint by the shortest tilt, and only that fraction of the remaining
    rotation about it is asked, so the slow yaw axis does not distort the tilt response.
    Anti-windup: the integral stops growing on an axis whose output is clipped (here or, via
    :meth:`AttitudeRateController.set_mixer_saturation`, in the mixer) in the direction of its
    error, and is bounded to ``integrator_limit`` of normalized torque (PX4 ``MC_RR_INT_LIM``).

Position (:class:`PositionController`)
    position error -> velocity demand (+ the setpoint's velocity feed-forward): ``K d`` near
    the target, ``sqrt(2 a d - (a/K)^2)`` farther (so braking never asks more than ``a``, a
    fraction ``brake_fraction`` of the acceleration limit), limited (horizontal norm, up,
    down) -> slewed at the acceleration limits, its slope fed forward as acceleration: the
    velocity loop then tracks without lag, so transients (a step, a take-off, the start of a
    landing) do not wind up its integral -> velocity PID (P 1/s, I 1/s^2, D dimensionless)
    -> acceleration -> thrust axis ``normalize(-a_x, -a_y, g)`` tilt-limited, collective
    ``u = m (g - a_z) / (z_B . e3) / F_max`` (the vertical acceleration is kept) ->
    attitude setpoint with the heading setpoint. No trajectory generator beyond this.

The emulated autopilot (:mod:`sitl_model.autopilot`) flies :class:`PositionController` on top
of the autopilots' own attitude and rate loops (:mod:`sitl_model.attitude_control`);
:class:`AttitudeRateController` is the SITL's generic cascade, used by the lockstep client and
the controller tests.

Default gains were tuned on both vehicle files (tests/test_flight_control.py), with the
vehicle's 30 ms motor lag, physics at 1 kHz and these controllers at 250 Hz.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from companion.control import linalg3 as la
from companion.control import so3
from companion.control.constants import GRAVITY_M_S2
from companion.control.linalg3 import ZERO3, Vec3
from companion.control.types import VehicleState
from companion.vehicle import VehicleModel
from sitl_model.mixer import ActuatorScales, MixerSaturation, actuator_scales

Controls = tuple[float, float, float, float]
Quat = tuple[float, float, float, float]
_DEG = math.pi / 180.0


def _clip(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else hi if x > hi else x


def _lowpass_alpha(dt: float, cutoff_hz: float) -> float:
    """Blend factor of a first-order low-pass for one step of ``dt`` (1 = no filtering)."""
    if cutoff_hz <= 0.0:
        return 1.0
    return 1.0 - math.exp(-2.0 * math.pi * cutoff_hz * dt)


def _sqrt_p(d: float, k: float, a: float) -> float:
    """Speed (>= 0) toward a target ``d >= 0`` away: ``k d``, or ``sqrt(2 a d - (a/k)^2)``
    beyond ``d = a / k^2`` (continuous in value and slope; braking asks at most ``a``)."""
    if d <= a / (k * k):
        return k * d
    return math.sqrt(2.0 * a * d - (a / k) ** 2)


def _check_dt(dt: float) -> float:
    if not (math.isfinite(dt) and dt > 0.0):
        raise ValueError(f"dt must be > 0 s, got {dt!r}")
    return float(dt)


class AttitudeRateController:
    """PX4-like attitude -> rate -> torque cascade (module docstring). Gains are per axis
    ``(roll, pitch, yaw)``."""

    def __init__(
        self,
        vehicle: VehicleModel,
        scales: ActuatorScales | None = None,
        *,
        attitude_p: Vec3 = (6.5, 6.5, 2.8),
        rate_p: Vec3 = (20.0, 20.0, 12.0),
        rate_i: Vec3 = (40.0, 40.0, 20.0),
        rate_d: Vec3 = (0.05, 0.05, 0.0),
        max_rates_rad_s: Vec3 = (220.0 * _DEG, 220.0 * _DEG, 200.0 * _DEG),
        integrator_limit: Vec3 = (0.3, 0.3, 0.3),
        d_cutoff_hz: float = 40.0,
        yaw_weight: bool = True,
    ):
        self.vehicle = vehicle
        self.scales = scales or actuator_scales(vehicle)
        self.attitude_p, self.rate_p = tuple(attitude_p), tuple(rate_p)
        self.rate_i, self.rate_d = tuple(rate_i), tuple(rate_d)
        self.max_rates_rad_s = tuple(max_rates_rad_s)
        self.d_cutoff_hz = float(d_cutoff_hz)
        kp_mean = 0.5 * (self.attitude_p[0] + self.attitude_p[1])
        self.yaw_weight = _clip(self.attitude_p[2] / kp_mean, 0.0, 1.0) if yaw_weight else 1.0
        self._j = vehicle.inertia_kg_m2
        k_rp, k_y = self.scales.roll_pitch_scale_per_Nm, self.scales.yaw_scale_per_Nm
        self._k = (k_rp, k_rp, k_y)
        # integrator bound: normalized torque -> angular acceleration about each axis
        jd = (self._j[0], self._j[4], self._j[8])
        self._i_max = tuple(lim / (k * j) for lim, k, j in zip(integrator_limit, self._k, jd,
                                                                strict=True))
        self.reset()

    def reset(self) -> None:
        """Forget the integral, the derivative filter and the saturation feedback."""
        self._integral = [0.0, 0.0, 0.0]
        self._prev_omega: Vec3 | None = None
        self._d_filt = [0.0, 0.0, 0.0]
        self._mixer_limited = [False, False, False]
        self._last_out = [0.0, 0.0, 0.0]
        self.rate_setpoint_rad_s: Vec3 = ZERO3

    def set_mixer_saturation(self, saturation: MixerSaturation) -> None:
        """The mixer's report for the last controls: an axis it reduced stops integrating
        in the direction of its last command (anti-windup)."""
        rp = saturation.roll_pitch_reduced
        self._mixer_limited = [rp, rp, saturation.yaw_reduced]

    def attitude_rate_setpoint(self, r: la.Mat3, r_sp: la.Mat3) -> Vec3:
        """``P * 2 q_e.xyz`` for attitude ``r`` and setpoint ``r_sp`` (yaw-weighted)."""
        if self.yaw_weight < 1.0:
            r_sp = self._yaw_weighted(r, r_sp)
        _, x, y, z = so3.rotation_to_quaternion(la.mat_t_mul(r, r_sp))  # w >= 0
        kr, kp, ky = self.attitude_p
        return (2.0 * kr * x, 2.0 * kp * y, 2.0 * ky * z)

    def _yaw_weighted(self, r: la.Mat3, r_sp: la.Mat3) -> la.Mat3:
        z, zd = (r[2], r[5], r[8]), (r_sp[2], r_sp[5], r_sp[8])
        c = la.dot(z, zd)
        if c < -0.999:  # thrust axes nearly opposite: no unique shortest tilt, use the full one
            return r_sp
        axis = la.cross(z, zd)
        s = la.norm(axis)
        r_red = r if s < 1e-12 else la.mat_mul(so3.exp(la.scale(math.atan2(s, c) / s, axis)), r)
        q = la.mat_t_mul(r_red, r_sp)  # a rotation about body z
        yaw_err = math.atan2(q[3], q[0])
        return la.mat_mul(r_red, so3.euler_to_rotation(0.0, 0.0, self.yaw_weight * yaw_err))

    def update(
        self,
        dt: float,
        state: VehicleState,
        q_sp: Quat,
        thrust_normalized: float,
        body_rate_ff: Vec3 | None = None,
        ignore_rates: bool = False,
        ignore_attitude: bool = False,
    ) -> Controls:
        """Normalized ``(roll, pitch, yaw, thrust)`` for one control step.

        SET_ATTITUDE_TARGET type_mask semantics: ``ignore_attitude`` -> the rate setpoint is
        ``body_rate_ff`` alone (zero if absent or ``ignore_rates``); ``ignore_rates`` -> no
        feed-forward. With an attitude, ``body_rate_ff`` is ``Omega_d`` in the setpoint's body
        frame and is fed forward as ``R^T R_sp Omega_d``.
        """
        dt = _check_dt(dt)
        if not math.isfinite(thrust_normalized):
            raise ValueError(f"thrust setpoint is not finite: {thrust_normalized!r}")
        r, w = state.R_body_to_ned, state.omega_frd_rad_s
        ff = None if (ignore_rates or body_rate_ff is None) else tuple(body_rate_ff)
        if ignore_attitude:
            rate_sp = ff if ff is not None else ZERO3
        else:
            r_sp = so3.quaternion_to_rotation(q_sp)
            rate_sp = self.attitude_rate_setpoint(r, r_sp)
            if ff is not None:
                rate_sp = la.add(rate_sp, la.mat_t_vec(r, la.mat_vec(r_sp, ff)))
        (l0, l1, l2), (v0, v1, v2) = self.max_rates_rad_s, rate_sp
        rate_sp = (_clip(v0, -l0, l0), _clip(v1, -l1, l1), _clip(v2, -l2, l2))
        isfinite = math.isfinite
        if not (isfinite(rate_sp[0]) and isfinite(rate_sp[1]) and isfinite(rate_sp[2])):
            raise ValueError(f"rate setpoint is not finite: {rate_sp!r}")
        self.rate_setpoint_rad_s = rate_sp
        return (*self._rate_control(dt, rate_sp, w), _clip(thrust_normalized, 0.0, 1.0))

    def _rate_control(self, dt: float, rate_sp: Vec3, w: Vec3) -> Vec3:
        prev = self._prev_omega if self._prev_omega is not None else w
        self._prev_omega = w
        a = _lowpass_alpha(dt, self.d_cutoff_hz)
        acc = [0.0, 0.0, 0.0]
        errs = [0.0, 0.0, 0.0]
        for i in range(3):
            e = rate_sp[i] - w[i]
            errs[i] = e
            self._d_filt[i] += a * ((w[i] - prev[i]) / dt - self._d_filt[i])
            acc[i] = self.rate_p[i] * e + self._integral[i] - self.rate_d[i] * self._d_filt[i]
        jw = la.mat_vec(self._j, w)
        gyro = la.cross(w, jw)
        m = la.add(la.mat_vec(self._j, (acc[0], acc[1], acc[2])), gyro)
        out = [0.0, 0.0, 0.0]
        for i in range(3):
            u = self._k[i] * m[i]
            uc = _clip(u, -1.0, 1.0)
            out[i] = uc
            e = errs[i]
            # anti-windup: no integration further into a limit (ours or the mixer's)
            pushing_limit = (uc != u and e * u > 0.0) or (
                self._mixer_limited[i] and e * self._last_out[i] > 0.0)
            if not pushing_limit:
                lim = self._i_max[i]
                self._integral[i] = _clip(self._integral[i] + self.rate_i[i] * e * dt, -lim, lim)
        self._last_out = out
        return out[0], out[1], out[2]


@dataclass(frozen=True, slots=True)
class PositionSetpoint:
    """Position (NED, m) and/or velocity (NED, m/s) setpoint with a heading (rad).

    ``pos_ned_m`` None (or one component None) means that axis is velocity-controlled only.
    ``vel_ned_m_s`` is a feed-forward added to the position loop's output (the setpoint itself
    on velocity-only axes). ``max_up_m_s`` / ``max_down_m_s`` override the controller's
    vertical speed limits (e.g. the take-off climb rate).
    """

    pos_ned_m: tuple[float | None, float | None, float | None] | None
    vel_ned_m_s: Vec3 = ZERO3
    yaw_rad: float = 0.0
    max_up_m_s: float | None = None
    max_down_m_s: float | None = None


TAKEOFF_CLIMB_RATE_M_S = 1.5
LANDING_DESCENT_RATE_M_S = 0.7


def hold(pos_ned_m: Vec3, yaw_rad: float = 0.0) -> PositionSetpoint:
    """Hold a position and heading."""
    return PositionSetpoint(tuple(float(c) for c in pos_ned_m), ZERO3, float(yaw_rad))


def takeoff(target_alt_m: float, xy_ned_m: tuple[float, float] = (0.0, 0.0),
            yaw_rad: float = 0.0, climb_rate_m_s: float = TAKEOFF_CLIMB_RATE_M_S
            ) -> PositionSetpoint:
    """Climb at up to ``climb_rate_m_s`` to ``target_alt_m`` above the origin (z = -alt),
    holding ``xy``; the position loop slows the climb as the target nears."""
    return PositionSetpoint((float(xy_ned_m[0]), float(xy_ned_m[1]), -float(target_alt_m)),
                            ZERO3, float(yaw_rad), max_up_m_s=float(climb_rate_m_s))


def land(xy_ned_m: tuple[float, float], yaw_rad: float = 0.0,
         descent_rate_m_s: float = LANDING_DESCENT_RATE_M_S) -> PositionSetpoint:
    """Descend at ``descent_rate_m_s`` (velocity-only vertical axis), holding ``xy``."""
    return PositionSetpoint((float(xy_ned_m[0]), float(xy_ned_m[1]), None),
                            (0.0, 0.0, float(descent_rate_m_s)), float(yaw_rad))


class PositionController:
    """PX4-like position -> velocity -> acceleration -> (attitude, thrust) (module docstring).
    Gains are per axis ``(north, east, down)`` (one horizontal position gain: north = east);
    accelerations in m/s^2, speeds in m/s. ``slew_velocity=False``: the plain cascade."""

    def __init__(
        self,
        vehicle: VehicleModel,
        scales: ActuatorScales | None = None,
        *,
        pos_p: Vec3 = (2.0, 2.0, 3.0),
        vel_p: Vec3 = (4.0, 4.0, 5.0),
        vel_i: Vec3 = (1.0, 1.0, 4.0),
        vel_d: Vec3 = (0.0, 0.0, 0.0),
        max_tilt_rad: float = 35.0 * _DEG,
        max_speed_xy_m_s: float = 5.0,
        max_speed_up_m_s: float = 3.0,
        max_speed_down_m_s: float = 1.5,
        slew_velocity: bool = True,
        max_acc_xy: float = 3.0,
        max_acc_up: float = 4.0,
        max_acc_down: float = 3.0,
        brake_fraction: float = 0.5,
        thrust_min: float = 0.05,
        thrust_max: float = 0.95,
        integrator_limit_m_s2: Vec3 = (3.0, 3.0, 5.0),
        d_cutoff_hz: float = 10.0,
    ):
        self.vehicle = vehicle
        self.scales = scales or actuator_scales(vehicle)
        if pos_p[0] != pos_p[1]:
            raise ValueError(f"pos_p: the horizontal gains must be equal, got {pos_p!r}")
        self.pos_p, self.vel_p = tuple(pos_p), tuple(vel_p)
        self.vel_i, self.vel_d = tuple(vel_i), tuple(vel_d)
        self.max_tilt_rad = float(max_tilt_rad)
        self.max_speed_xy_m_s, self.max_speed_up_m_s = max_speed_xy_m_s, max_speed_up_m_s
        self.max_speed_down_m_s, self.slew_velocity = max_speed_down_m_s, slew_velocity
        self.max_acc_xy, self.max_acc_up, self.max_acc_down = max_acc_xy, max_acc_up, max_acc_down
        self.brake_fraction = brake_fraction
        self.thrust_min, self.thrust_max = thrust_min, thrust_max
        self.integrator_limit_m_s2 = tuple(integrator_limit_m_s2)
        self.d_cutoff_hz = float(d_cutoff_hz)
        # normalized thrust per unit specific force: u = f / F_max = (m / F_max) * (f / m)
        self._u_per_m_s2 = vehicle.mass_kg / self.scales.max_collective_thrust_N
        self.hover_thrust = GRAVITY_M_S2 * self._u_per_m_s2
        self.reset()

    def reset(self) -> None:
        """Forget the velocity setpoint (it restarts from the vehicle's velocity), the
        velocity integral and the derivative filter."""
        self._integral = [0.0, 0.0, 0.0]
        self._prev_vel: Vec3 | None = None
        self._acc_filt = [0.0, 0.0, 0.0]
        self._v_sp: list[float] | None = None
        self.velocity_demand_m_s: Vec3 = ZERO3  # position loop + feed-forward, limited
        self.velocity_setpoint_m_s: Vec3 = ZERO3  # the demand slewed: what is tracked
        self.acceleration_setpoint_m_s2: Vec3 = ZERO3

    def _limit_speed(self, vel: list[float], sp: PositionSetpoint) -> list[float]:
        """Horizontal norm, up and down limits, in place."""
        h = math.hypot(vel[0], vel[1])
        if h > self.max_speed_xy_m_s:
            k = self.max_speed_xy_m_s / h
            vel[0] *= k
            vel[1] *= k
        up = self.max_speed_up_m_s if sp.max_up_m_s is None else sp.max_up_m_s
        down = self.max_speed_down_m_s if sp.max_down_m_s is None else sp.max_down_m_s
        vel[2] = _clip(vel[2], -up, down)
        return vel

    def _position_p(self, x: Vec3, targets, vel: list[float]) -> None:
        """Add the position loop's velocity to ``vel`` in place (:func:`_sqrt_p`; horizontal:
        on the error's norm, direction kept; vertical: with the limit that brakes)."""
        ex = 0.0 if targets[0] is None else targets[0] - x[0]
        ey = 0.0 if targets[1] is None else targets[1] - x[1]
        d = math.hypot(ex, ey)
        if d > 0.0:
            k = _sqrt_p(d, self.pos_p[0], self.brake_fraction * self.max_acc_xy) / d
            vel[0] += k * ex
            vel[1] += k * ey
        if targets[2] is not None:
            ez = targets[2] - x[2]
            brake = self.max_acc_down if ez < 0.0 else self.max_acc_up
            vel[2] += math.copysign(_sqrt_p(abs(ez), self.pos_p[2], self.brake_fraction * brake),
                                    ez)

    def _slew(self, dt: float, vel: list[float]) -> list[float]:
        """Move the velocity setpoint toward ``vel`` at the acceleration limits (horizontal
        norm, up, down); returns that slope (m/s^2), the acceleration feed-forward."""
        v = self._v_sp
        if v is None or not self.slew_velocity:
            self._v_sp = list(vel)
            return [0.0, 0.0, 0.0]
        dv = [vel[0] - v[0], vel[1] - v[1], vel[2] - v[2]]
        h, h_max = math.hypot(dv[0], dv[1]), self.max_acc_xy * dt
        if h > h_max:
            dv[0] *= h_max / h
            dv[1] *= h_max / h
        dv[2] = _clip(dv[2], -self.max_acc_up * dt, self.max_acc_down * dt)
        for i in range(3):
            v[i] += dv[i]
        return [c / dt for c in dv]

    def update(self, dt: float, state: VehicleState, setpoint: PositionSetpoint
               ) -> tuple[Quat, float]:
        """``(q_sp [w, x, y, z], normalized thrust)`` for one control step."""
        dt = _check_dt(dt)
        targets = setpoint.pos_ned_m or (None, None, None)
        isfinite = math.isfinite  # written out, not generators: this runs every tick
        (t0, t1, t2), (v0, v1, v2) = targets, setpoint.vel_ned_m_s
        if not ((t0 is None or isfinite(t0)) and (t1 is None or isfinite(t1))
                and (t2 is None or isfinite(t2)) and isfinite(v0) and isfinite(v1)
                and isfinite(v2) and isfinite(setpoint.yaw_rad)):
            raise ValueError(f"position setpoint is not finite: {setpoint!r}")
        x, v = state.pos_ned_m, state.vel_ned_m_s
        vel_sp = [float(c) for c in setpoint.vel_ned_m_s]
        self._position_p(x, targets, vel_sp)
        if self._v_sp is None:
            self._v_sp = list(v)  # start from the vehicle's velocity
        self.velocity_demand_m_s = tuple(self._limit_speed(vel_sp, setpoint))
        acc = self._slew(dt, vel_sp)
        vel_sp = list(self._v_sp)
        prev = self._prev_vel if self._prev_vel is not None else v
        self._prev_vel = v
        a = _lowpass_alpha(dt, self.d_cutoff_hz)
        err = la.sub(vel_sp, v)
        for i in range(3):
            self._acc_filt[i] += a * ((v[i] - prev[i]) / dt - self._acc_filt[i])
            acc[i] += (self.vel_p[i] * err[i] + self._integral[i]
                       - self.vel_d[i] * self._acc_filt[i])
        z_b, tilt_limited = self._thrust_axis(acc[0], acc[1])
        # collective keeping the vertical acceleration: f z_B.e3 = m (g - a_z)
        u = self._u_per_m_s2 * (GRAVITY_M_S2 - acc[2]) / z_b[2]
        u_c = _clip(u, self.thrust_min, self.thrust_max)
        # anti-windup: vertical stops at a thrust limit, horizontal at the tilt limit
        # (err_z < 0 asks for more upward acceleration, i.e. more thrust)
        if not ((u > self.thrust_max and err[2] < 0.0) or (u < self.thrust_min and err[2] > 0.0)):
            self._integrate(2, err[2], dt)
        if not (tilt_limited and err[0] * acc[0] + err[1] * acc[1] > 0.0):
            self._integrate(0, err[0], dt)
            self._integrate(1, err[1], dt)
        self.velocity_setpoint_m_s = (vel_sp[0], vel_sp[1], vel_sp[2])
        self.acceleration_setpoint_m_s2 = (acc[0], acc[1], acc[2])
        r_sp = self._attitude(z_b, setpoint.yaw_rad)
        return so3.rotation_to_quaternion(r_sp), u_c

    def _integrate(self, i: int, e: float, dt: float) -> None:
        lim = self.integrator_limit_m_s2[i]
        self._integral[i] = _clip(self._integral[i] + self.vel_i[i] * e * dt, -lim, lim)

    def _thrust_axis(self, ax: float, ay: float) -> tuple[Vec3, bool]:
        """Body z axis (NED) for a horizontal acceleration: ``normalize(-ax, -ay, g)``,
        its tilt limited to ``max_tilt_rad`` (direction kept)."""
        h = math.hypot(ax, ay)
        tilt = math.atan2(h, GRAVITY_M_S2)
        limited = tilt > self.max_tilt_rad
        if h < 1e-12:
            return (0.0, 0.0, 1.0), False
        tilt = min(tilt, self.max_tilt_rad)
        s = math.sin(tilt) / h
        return (-ax * s, -ay * s, math.cos(tilt)), limited

    @staticmethod
    def _attitude(z_b: Vec3, yaw: float) -> la.Mat3:
        """``R = [x_B y_B z_B]`` with ``z_B`` given and ``x_B`` as close to heading ``yaw``."""
        x_c = (math.cos(yaw), math.sin(yaw), 0.0)
        y_b = la.cross(z_b, x_c)
        y_b = la.scale(1.0 / la.norm(y_b), y_b)
        x_b = la.cross(y_b, z_b)
        return la.from_columns(x_b, y_b, z_b)
