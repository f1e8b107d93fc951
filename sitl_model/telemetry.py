"""Telemetry of the SITL vehicle: message builders and per-link publication schedules.

Every message is stamped with the vehicle's own clock (time_boot_ms / time_usec from the
simulated time). Default rates follow PX4's onboard link (src/modules/mavlink/mavlink_main.cpp,
streams_mode_onboard); MAV_CMD_SET_MESSAGE_INTERVAL changes them per link (interval -1 stops a
message, 0 restores its default), and MAV_CMD_REQUEST_MESSAGE sends one at once.

Global position (GLOBAL_POSITION_INT, GPS_RAW_INT) is home plus the local NED position on a
flat earth: north and east metres become latitude and longitude through the WGS-84 equatorial
radius at the home latitude (an error below 1 mm within 1 km of home), height above home
becomes altitude above mean sea level. The simulated GPS always has a 3D fix.
"""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import common as mav

from companion.control import so3

DEFAULT_RATES_HZ = {
    mav.MAVLINK_MSG_ID_HEARTBEAT: 1.0,
    mav.MAVLINK_MSG_ID_SYS_STATUS: 1.0,
    mav.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 1.0,
    mav.MAVLINK_MSG_ID_BATTERY_STATUS: 1.0,
    mav.MAVLINK_MSG_ID_ATTITUDE: 50.0,
    mav.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: 50.0,
    mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 30.0,
    mav.MAVLINK_MSG_ID_ODOMETRY: 30.0,
    mav.MAVLINK_MSG_ID_HIGHRES_IMU: 50.0,
    mav.MAVLINK_MSG_ID_ATTITUDE_TARGET: 10.0,
    mav.MAVLINK_MSG_ID_HOME_POSITION: 0.5,
    mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 50.0,  # PX4 onboard link
    # PX4's onboard link sends each GPS sample ("unlimited"); its GPS drivers and SITL GPS give
    # 5 to 10 Hz; 5 Hz is also PX4's normal-link rate
    mav.MAVLINK_MSG_ID_GPS_RAW_INT: 5.0,
}
STREAMABLE = frozenset(DEFAULT_RATES_HZ)

HOME_LAT_DEG, HOME_LON_DEG, HOME_ALT_AMSL_M = 47.3977418, 8.5455939, 488.0
EARTH_RADIUS_M = 6378137.0  # WGS-84 equatorial radius
# the simulated GPS receiver: a good 3D fix
GPS_SATELLITES = 12
GPS_HDOP, GPS_VDOP = 0.8, 1.2
GPS_H_ACC_M, GPS_V_ACC_M, GPS_VEL_ACC_M_S = 0.5, 0.8, 0.2
UNKNOWN_CDEG = 65535  # UINT16_MAX: heading / course not known


class Schedule:
    """When each message is due on one link, in ticks of the vehicle loop."""

    def __init__(self, tick_s: float):
        self.tick_s = tick_s
        self.period_ticks: dict[int, int] = {}
        self.next_tick: dict[int, int] = {}
        for msg_id, rate in DEFAULT_RATES_HZ.items():
            self.set_rate(msg_id, rate, 0)

    def set_rate(self, msg_id: int, rate_hz: float, now_tick: int) -> None:
        if rate_hz <= 0.0:
            self.period_ticks.pop(msg_id, None)
            self.next_tick.pop(msg_id, None)
            return
        period = max(1, round(1.0 / (rate_hz * self.tick_s)))
        self.period_ticks[msg_id] = period
        # phase-locked to the vehicle clock (ticks that are multiples of the period), so a
        # flight does not depend on when, in wall time, the request arrived
        self.next_tick[msg_id] = -(-now_tick // period) * period

    def set_interval(self, msg_id: int, interval_us: float, now_tick: int) -> bool:
        """MAV_CMD_SET_MESSAGE_INTERVAL semantics; False if the message is not streamable."""
        if msg_id not in STREAMABLE or not math.isfinite(interval_us):
            return False
        if interval_us < 0:
            self.set_rate(msg_id, 0.0, now_tick)
        elif interval_us == 0:
            self.set_rate(msg_id, DEFAULT_RATES_HZ[msg_id], now_tick)
        else:
            self.set_rate(msg_id, 1e6 / interval_us, now_tick)
        return True

    def interval_us(self, msg_id: int) -> int:
        period = self.period_ticks.get(msg_id)
        return -1 if period is None else int(round(period * self.tick_s * 1e6))

    def due(self, tick: int) -> list[int]:
        out = []
        for msg_id, nxt in self.next_tick.items():
            if tick >= nxt:
                out.append(msg_id)
                self.next_tick[msg_id] = tick + self.period_ticks[msg_id]
        return out


def time_boot_ms(t_s: float) -> int:
    return int(t_s * 1000.0) & 0xFFFFFFFF


def state_messages(enc, msg_id: int, t_s: float, state, imu, attitude_target):
    """The message ``msg_id`` for vehicle ``state`` (a VehicleState) at time ``t_s``.

    ``imu``: (specific force FRD m/s^2, gyro rad/s), needed for HIGHRES_IMU only (None will
    do for the others); ``attitude_target``: (q, rates, thrust).
    Returns None for ids this module does not build.
    """
    r = state.R_body_to_ned
    if msg_id == mav.MAVLINK_MSG_ID_ATTITUDE_QUATERNION:
        q = so3.rotation_to_quaternion(r)
        w = state.omega_frd_rad_s
        return enc.attitude_quaternion_encode(time_boot_ms(t_s), q[0], q[1], q[2], q[3],
                                              w[0], w[1], w[2])
    if msg_id == mav.MAVLINK_MSG_ID_ATTITUDE:
        roll, pitch, yaw = so3.rotation_to_euler(r)
        w = state.omega_frd_rad_s
        return enc.attitude_encode(time_boot_ms(t_s), roll, pitch, yaw, w[0], w[1], w[2])
    if msg_id == mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED:
        x, v = state.pos_ned_m, state.vel_ned_m_s
        return enc.local_position_ned_encode(time_boot_ms(t_s), x[0], x[1], x[2],
                                             v[0], v[1], v[2])
    if msg_id == mav.MAVLINK_MSG_ID_ODOMETRY:
        x = state.pos_ned_m
        q = so3.rotation_to_quaternion(r)
        v_body = _ned_to_body(r, state.vel_ned_m_s)  # ODOMETRY velocity in child frame FRD
        w = state.omega_frd_rad_s
        nan21 = [math.nan] * 21
        return enc.odometry_encode(
            int(t_s * 1e6), mav.MAV_FRAME_LOCAL_NED, mav.MAV_FRAME_BODY_FRD,
            x[0], x[1], x[2], list(q), v_body[0], v_body[1], v_body[2], w[0], w[1], w[2],
            nan21, nan21, 0, mav.MAV_ESTIMATOR_TYPE_VIO, 100)
    if msg_id == mav.MAVLINK_MSG_ID_HIGHRES_IMU:
        (ax, ay, az), (gx, gy, gz) = imu
        return enc.highres_imu_encode(int(t_s * 1e6), ax, ay, az, gx, gy, gz,
                                      0.2, 0.0, 0.4, 1013.25, 0.0, -state.pos_ned_m[2], 20.0,
                                      0b1_1111_1111_1111)
    if msg_id == mav.MAVLINK_MSG_ID_ATTITUDE_TARGET:
        q, rates, thrust = attitude_target
        return enc.attitude_target_encode(time_boot_ms(t_s), 0, list(q), rates[0], rates[1],
                                          rates[2], thrust)
    return None


def global_position(pos_ned_m, home_z_ned_m: float) -> tuple[int, int, int, int]:
    """(lat 1e-7 deg, lon 1e-7 deg, alt AMSL mm, height above home mm) of a local NED
    position, home at the local origin's north/east and at NED z ``home_z_ned_m``."""
    north, east, down = pos_ned_m
    lat0 = math.radians(HOME_LAT_DEG)
    lat_deg = HOME_LAT_DEG + math.degrees(north / EARTH_RADIUS_M)
    lon_deg = HOME_LON_DEG + math.degrees(east / (EARTH_RADIUS_M * math.cos(lat0)))
    above_home_m = home_z_ned_m - down
    return (int(round(lat_deg * 1e7)), int(round(lon_deg * 1e7)),
            int(round((HOME_ALT_AMSL_M + above_home_m) * 1000.0)),
            int(round(above_home_m * 1000.0)))


def heading_cdeg(yaw_rad: float) -> int:
    """A heading in centidegrees, 0..35999."""
    return int(round(math.degrees(yaw_rad) * 100.0)) % 36000


def _cm_s(v_m_s: float) -> int:
    return max(-32768, min(32767, int(round(v_m_s * 100.0))))


def global_messages(enc, msg_id: int, t_s: float, state, home_z_ned_m: float):
    """GLOBAL_POSITION_INT or GPS_RAW_INT for vehicle ``state``; None for other ids."""
    lat, lon, alt_mm, rel_mm = global_position(state.pos_ned_m, home_z_ned_m)
    vn, ve, vd = state.vel_ned_m_s
    if msg_id == mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT:
        yaw = so3.rotation_to_euler(state.R_body_to_ned)[2]
        return enc.global_position_int_encode(time_boot_ms(t_s), lat, lon, alt_mm, rel_mm,
                                              _cm_s(vn), _cm_s(ve), _cm_s(vd),
                                              heading_cdeg(yaw))
    if msg_id == mav.MAVLINK_MSG_ID_GPS_RAW_INT:
        ground_m_s = math.hypot(vn, ve)
        # course over ground is undefined standing still
        cog = heading_cdeg(math.atan2(ve, vn)) if ground_m_s > 0.1 else UNKNOWN_CDEG
        return enc.gps_raw_int_encode(
            int(t_s * 1e6), mav.GPS_FIX_TYPE_3D_FIX, lat, lon, alt_mm,
            int(GPS_HDOP * 100), int(GPS_VDOP * 100), min(65534, int(round(ground_m_s * 100))),
            cog, GPS_SATELLITES, alt_mm, int(GPS_H_ACC_M * 1000), int(GPS_V_ACC_M * 1000),
            int(GPS_VEL_ACC_M_S * 1000), 0, 0)
    return None


def _ned_to_body(r, v):
    return (r[0] * v[0] + r[3] * v[1] + r[6] * v[2],
            r[1] * v[0] + r[4] * v[1] + r[7] * v[2],
            r[2] * v[0] + r[5] * v[1] + r[8] * v[2])


class Battery:
    """A simple discharge model: a 4S pack, current from the electrical power of thrust."""

    def __init__(self, capacity_mAh: float = 5000.0, cells: int = 4):  # noqa: N803
        self.capacity_mAh = capacity_mAh
        self.cells = cells
        self.used_mAh = 0.0
        self.current_A = 0.0

    def update(self, dt_s: float, total_thrust_N: float) -> None:
        # hover draws about 10 A per kg of thrust-equivalent at 4S: a rough, smooth model
        self.current_A = 0.5 + 1.0 * max(total_thrust_N, 0.0)
        self.used_mAh += self.current_A * dt_s / 3.6

    @property
    def remaining(self) -> float:
        return max(0.0, 1.0 - self.used_mAh / self.capacity_mAh)

    @property
    def voltage_V(self) -> float:  # noqa: N802
        return self.cells * (3.5 + 0.7 * self.remaining) - 0.01 * self.current_A
