"""A minimal offboard client of the SITL, for lockstep benchmarks and tests.

It answers each ATTITUDE_QUATERNION with one SET_ACTUATOR_CONTROL_TARGET computed by the
SITL's own position and attitude controllers (a "simple controller of its own", not the
paper's), so the vehicle's lockstep clock advances one tick per answer. The flight: stream
zero setpoints for a second, switch to OFFBOARD, arm, climb to ``hover_alt_m``, hover, then
fly a circle.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

from companion.control import so3  # noqa: E402
from companion.control.types import VehicleState  # noqa: E402
from companion.link.mavlink2 import mav, mavutil  # noqa: E402
from sitl_model.flight_control import AttitudeRateController, PositionController, PositionSetpoint  # noqa: E402,E501
from sitl_model.mixer import actuator_scales  # noqa: E402


@dataclass
class FlightPlan:
    hover_alt_m: float = 1.5
    hover_s: float = 8.0
    circle_s: float = 20.0
    radius_m: float = 1.0
    period_s: float = 6.0

    def setpoint(self, t_s: float) -> PositionSetpoint:
        z = -self.hover_alt_m
        if t_s < self.hover_s:
            return PositionSetpoint((0.0, 0.0, z), (0.0, 0.0, 0.0), 0.0, max_up_m_s=1.5)
        w = 2.0 * math.pi / self.period_s
        s = t_s - self.hover_s
        r = self.radius_m * min(1.0, s / 2.0)  # spiral out over 2 s
        return PositionSetpoint((r * math.sin(w * s), r * (1.0 - math.cos(w * s)), z),
                                (r * w * math.cos(w * s), r * w * math.sin(w * s), 0.0), 0.0)


@dataclass
class FlightRecord:
    times_s: list = field(default_factory=list)
    positions: list = field(default_factory=list)
    wall_s: float = 0.0
    sim_s: float = 0.0
    answers: int = 0
    # per answer: from its attitude sample's arrival (decoded) to its send call (the client's
    # own work; the send itself, and a vehicle it wakes, are not in it)
    answer_s: list = field(default_factory=list)


class LockstepClient:
    def __init__(self, url: str, vehicle, rate_hz: float = 250.0,
                 position_rate_hz: float = 50.0):
        self.conn = mavutil.mavlink_connection(url, source_system=255, source_component=191,
                                               dialect="common")
        self.vehicle = vehicle
        scales = actuator_scales(vehicle)
        self.position_ctrl = PositionController(vehicle, scales)
        self.attitude_ctrl = AttitudeRateController(vehicle, scales)
        self.rate_hz = rate_hz
        self.position_rate_hz = position_rate_hz
        self.pos = (0.0, 0.0, 0.0)
        self.vel = (0.0, 0.0, 0.0)

    def _recv(self, kind: str, timeout: float = 10.0, condition=None):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            msg = self.conn.recv_match(blocking=True, timeout=0.05)
            if msg is None:
                continue
            if msg.get_type() == "LOCAL_POSITION_NED":
                self.pos, self.vel = (msg.x, msg.y, msg.z), (msg.vx, msg.vy, msg.vz)
            if msg.get_type() == kind and (condition is None or condition(msg)):
                return msg
        raise TimeoutError(f"no {kind} from the vehicle within {timeout} s")

    def _command(self, command: int, *params) -> int:
        p = list(params) + [0.0] * (7 - len(params))
        self.conn.mav.command_long_send(1, 1, command, 0, *p)
        return self._recv("COMMAND_ACK", condition=lambda m: m.command == command).result

    def _send(self, controls) -> None:
        self.conn.mav.set_actuator_control_target_send(0, 0, 1, 1, [*controls, 0, 0, 0, 0])

    def fly(self, plan: FlightPlan) -> FlightRecord:
        self._recv("HEARTBEAT")
        interval = 1e6 / self.rate_hz
        # attitude at the control rate, position at its own rate, nothing this client ignores
        # but the heartbeat (each message is a datagram the client reads and decodes: the
        # lockstep benchmark, sitl_model/bench.py, measures the cycle, not the streams)
        ignored = (mav.MAVLINK_MSG_ID_ATTITUDE, mav.MAVLINK_MSG_ID_ODOMETRY,
                   mav.MAVLINK_MSG_ID_HIGHRES_IMU, mav.MAVLINK_MSG_ID_ATTITUDE_TARGET,
                   mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, mav.MAVLINK_MSG_ID_GPS_RAW_INT,
                   mav.MAVLINK_MSG_ID_SYS_STATUS, mav.MAVLINK_MSG_ID_EXTENDED_SYS_STATE,
                   mav.MAVLINK_MSG_ID_BATTERY_STATUS, mav.MAVLINK_MSG_ID_HOME_POSITION)
        for msg_id, us in ((mav.MAVLINK_MSG_ID_ATTITUDE_QUATERNION, interval),
                           (mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED, 1e6 / self.position_rate_hz),
                           *((msg_id, -1) for msg_id in ignored)):
            if self._command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, us) != 0:
                raise RuntimeError(f"vehicle refused the interval of message {msg_id}")
        t0 = None
        while True:  # warm-up: zero setpoints for a second of vehicle time
            att = self._recv("ATTITUDE_QUATERNION")
            self._send((0.0, 0.0, 0.0, 0.0))
            t = att.time_boot_ms / 1000.0
            t0 = t if t0 is None else t0
            if t - t0 > 1.2:
                break
        for command, params in ((mav.MAV_CMD_DO_SET_MODE, (1, 6)),
                                (mav.MAV_CMD_COMPONENT_ARM_DISARM, (1,))):
            self.conn.mav.command_long_send(1, 1, command, 0, *params,
                                            *[0.0] * (7 - len(params)))
            while True:  # keep answering the attitude stream until the ack comes
                msg = self.conn.recv_match(blocking=True, timeout=1.0)
                if msg is None:
                    raise TimeoutError("vehicle stopped streaming")
                kind = msg.get_type()
                if kind == "ATTITUDE_QUATERNION":
                    self._send((0.0, 0.0, 0.0, 0.0))
                elif kind == "COMMAND_ACK" and msg.command == command:
                    if msg.result != mav.MAV_RESULT_ACCEPTED:
                        raise RuntimeError(f"vehicle refused command {command}")
                    break
        record = FlightRecord()
        duration = plan.hover_s + plan.circle_s
        clock = time.perf_counter
        wall0 = clock()
        t_start, t_prev = None, None
        conn = self.conn
        while True:
            # recv_msg and select directly: recv_match's timeout and type bookkeeping is work
            # this loop does not need, at every message
            msg = conn.recv_msg()
            if msg is None:
                if not conn.select(1.0):
                    raise TimeoutError("vehicle stopped streaming")
                continue
            arrived = clock()
            kind = msg.get_type()
            if kind == "LOCAL_POSITION_NED":
                self.pos, self.vel = (msg.x, msg.y, msg.z), (msg.vx, msg.vy, msg.vz)
                continue
            if kind != "ATTITUDE_QUATERNION":
                continue
            t = msg.time_boot_ms / 1000.0
            t_start = t if t_start is None else t_start
            dt = 1.0 / self.rate_hz if t_prev is None or t <= t_prev else t - t_prev
            t_prev = t
            r = so3.quaternion_to_rotation((msg.q1, msg.q2, msg.q3, msg.q4))
            state = VehicleState(t, self.pos, self.vel, r,
                                 (msg.rollspeed, msg.pitchspeed, msg.yawspeed))
            q_sp, thrust = self.position_ctrl.update(dt, state, plan.setpoint(t - t_start))
            controls = self.attitude_ctrl.update(dt, state, q_sp, thrust)
            record.answer_s.append(clock() - arrived)
            self._send(controls)
            record.answers += 1
            record.times_s.append(t - t_start)
            record.positions.append(self.pos)
            if t - t_start >= duration:
                break
        record.wall_s = clock() - wall0
        record.sim_s = t_prev - t_start
        return record

    def close(self) -> None:
        self.conn.close()
