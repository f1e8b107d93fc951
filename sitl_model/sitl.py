"""The SITL vehicle: physics, autopilot emulation, telemetry and links in one loop.

The loop runs in ticks of ``1 / loop_rate_hz`` of simulated time. Each tick: publish what is
due, (lockstep) wait for the companion's answer, apply incoming messages, run the autopilot,
advance the physics.

Clocks:
- ``lockstep``: after each publication of the lockstep message (ATTITUDE_QUATERNION by default)
  the physics waits for the next setpoint, up to ``lockstep_timeout_s`` of wall time, then
  holds the last command. A closed-loop flight so runs as fast as both processes allow and is
  the same for a given seed. With no setpoint stream alive it is paced like ``realtime``, so
  ground stations and the connection phase behave normally.
- ``realtime``: paced by the wall clock, ``speed`` times faster.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mav

from companion.control import so3
from companion.control.text_enum import TextEnum
from companion.link.autopilot_modes import AutopilotKind, FlightMode, custom_mode
from sitl_model.autopilot import Autopilot
from sitl_model.ground import GroundedPhysics
from sitl_model.links import LinkSet
from sitl_model.mavlink_handler import MavlinkHandler
from sitl_model.physics import RigidBodyState
from sitl_model.realism import LatencyLine
from sitl_model.status_flags import copter_base_mode, px4_base_mode, sys_status_bits, system_status
from sitl_model.telemetry import (
    HOME_ALT_AMSL_M,
    HOME_LAT_DEG,
    HOME_LON_DEG,
    Battery,
    Schedule,
    global_messages,
    state_messages,
    time_boot_ms,
)
from sitl_model.versions import DEFAULT_VERSIONS

log = logging.getLogger(__name__)

ULOG_RATE_HZ = 50.0  # vehicle_local_position / vehicle_attitude in the recorded ULog
_STATE_IDS = frozenset((mav.MAVLINK_MSG_ID_ATTITUDE, mav.MAVLINK_MSG_ID_ATTITUDE_QUATERNION,
                        mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED, mav.MAVLINK_MSG_ID_ODOMETRY,
                        mav.MAVLINK_MSG_ID_HIGHRES_IMU, mav.MAVLINK_MSG_ID_ATTITUDE_TARGET,
                        mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, mav.MAVLINK_MSG_ID_GPS_RAW_INT))
_GLOBAL_IDS = frozenset((mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, mav.MAVLINK_MSG_ID_GPS_RAW_INT))


class Clock(TextEnum):
    """How the SITL's vehicle time advances (module docstring)."""

    REALTIME = "realtime"  # paced by the wall clock, ``speed`` times faster
    LOCKSTEP = "lockstep"  # one tick per setpoint received


@dataclass
class SitlConfig:
    profile: AutopilotKind = AutopilotKind.PX4
    clock: Clock = Clock.REALTIME
    speed: float = 1.0
    loop_rate_hz: float = 500.0
    physics_rate_hz: float = 1000.0
    lockstep_timeout_s: float = 0.1
    lockstep_message: int = mav.MAVLINK_MSG_ID_ATTITUDE_QUATERNION
    sensor_model: object | None = None  # realism.SensorModel
    latency_s: float = 0.0  # transport latency of everything the vehicle sends
    wind: object | None = None  # callable t -> wind NED
    motor_lag: bool = True
    system_id: int = 1
    ulog_path: object | None = None  # record the flight as a PX4-like ULog (50 Hz)
    autopilot_version: tuple[int, int, int] | None = None  # None: the profile's default
    rate_bandwidth_scale: float = 1.0  # the emulated rate loop's gains scaled (0.5: halved)
    actuator_delay_s: float = 0.0  # motor commands reach the motors this late (vehicle time)
    check_setpoint_stamps: bool = False  # SITL-only: refuse stamps out of order or far ahead


class SitlVehicle:
    def __init__(self, vehicle, links: LinkSet, config: SitlConfig, true_vehicle=None):
        self.vehicle = vehicle
        self.config = config
        self.links = links
        self.tick_s = 1.0 / config.loop_rate_hz
        body = true_vehicle or vehicle  # the physics may differ from the file on purpose
        self.physics = GroundedPhysics(
            body, physics_rate_hz=config.physics_rate_hz, motor_lag=config.motor_lag,
            wind_ned_m_s=config.wind or (0.0, 0.0, 0.0),
            initial_state=RigidBodyState(pos_ned_m=(0.0, 0.0, 0.0)))
        self.autopilot = Autopilot(
            config.profile, vehicle, self.physics,
            config.autopilot_version or DEFAULT_VERSIONS[config.profile],
            rate_bandwidth_scale=config.rate_bandwidth_scale,
            actuator_delay_s=config.actuator_delay_s)
        from pymavlink.dialects.v20.common import MAVLink

        self.enc = MAVLink(None, srcSystem=config.system_id, srcComponent=1)
        self.handler = MavlinkHandler(self.autopilot, self.enc, system_id=config.system_id,
                                      check_setpoint_stamps=config.check_setpoint_stamps)
        self.handler.on_set_interval = self._set_interval
        self.handler.on_get_interval = self._get_interval
        self.handler.gcs.on_stream_rate = self._set_stream_rate
        self.handler.on_request_message = self._request_message
        self.handler.on_setup_signing = self._setup_signing
        self._reported_unsigned: set[tuple[int, int]] = set()
        self.schedules = {id(link): Schedule(self.tick_s) for link in links.links}
        self.battery = Battery()
        self.tick = 0
        self.stopped = False
        self.messages_in = 0
        self.lockstep_timeouts = 0
        self.handler_errors = 0
        self._peer_silent = False
        self.last_handler_error = ""
        self._published_state = None
        self._text_id = 0
        self._ulog_samples: list = []  # (t, pos, yaw) recorded for the ULog
        self._ulog_every = max(1, round(config.loop_rate_hz / ULOG_RATE_HZ))
        self._delayed = LatencyLine(config.latency_s) if config.latency_s > 0 else None

    @property
    def t_s(self) -> float:
        return self.tick * self.tick_s

    # --- telemetry --------------------------------------------------------------------------

    def _set_interval(self, link, msg_id: int, interval_us: float) -> bool:
        return self.schedules[id(link)].set_interval(msg_id, interval_us, self.tick)

    def _get_interval(self, link, msg_id: int) -> int:
        return self.schedules[id(link)].interval_us(msg_id)

    def _set_stream_rate(self, link, msg_id: int, rate_hz: float) -> None:
        """REQUEST_DATA_STREAM (ArduPilot profile): one message of a stream group."""
        self.schedules[id(link)].set_rate(msg_id, rate_hz, self.tick)

    def _request_message(self, msg_id: int):
        return self.build(msg_id)

    def build(self, msg_id: int):
        t, ap, p = self.t_s, self.autopilot, self.physics
        if msg_id == mav.MAVLINK_MSG_ID_HEARTBEAT:
            return self.heartbeat()
        if msg_id == mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            return self.handler.autopilot_version()
        if msg_id == mav.MAVLINK_MSG_ID_SYS_STATUS:
            present, enabled, health = sys_status_bits(ap.profile, ap.version, self.armable())
            return self.enc.sys_status_encode(present, enabled, health, 200,
                                              int(self.battery.voltage_V * 1000),
                                              int(self.battery.current_A * 100),
                                              int(self.battery.remaining * 100), 0, 0, 0, 0, 0, 0)
        if msg_id == mav.MAVLINK_MSG_ID_EXTENDED_SYS_STATE:
            return self.enc.extended_sys_state_encode(mav.MAV_VTOL_STATE_MC, self.landed_state())
        if msg_id == mav.MAVLINK_MSG_ID_BATTERY_STATUS:
            b = self.battery
            cell_mv = int(b.voltage_V / b.cells * 1000)
            return self.enc.battery_status_encode(
                0, mav.MAV_BATTERY_FUNCTION_ALL, mav.MAV_BATTERY_TYPE_LIPO, 2500,
                [cell_mv] * b.cells + [65535] * (10 - b.cells), int(b.current_A * 100),
                int(b.used_mAh), -1, int(b.remaining * 100))
        if msg_id == mav.MAVLINK_MSG_ID_HOME_POSITION:
            return self.enc.home_position_encode(
                int(round(HOME_LAT_DEG * 1e7)), int(round(HOME_LON_DEG * 1e7)),
                int(round(HOME_ALT_AMSL_M * 1000)), 0.0, 0.0, p.ground_z_ned_m,
                [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, int(t * 1e6))
        state = self._published_state or self._measure()
        if msg_id in _GLOBAL_IDS:  # home is at the local origin's north/east, on the ground
            return global_messages(self.enc, msg_id, t, state, p.ground_z_ned_m)
        # the accelerometer only for the message that carries it (it costs a wrench)
        imu = ((p.specific_force_frd_m_s2(), state.omega_frd_rad_s)
               if msg_id == mav.MAVLINK_MSG_ID_HIGHRES_IMU else None)
        return state_messages(self.enc, msg_id, t, state, imu, ap.last_attitude_target)

    def _measure(self):
        state = self.physics.vehicle_state()
        model = self.config.sensor_model
        return model.measure(state) if model is not None else state

    def heartbeat(self):
        """HEARTBEAT with base_mode and system_status as the profile's autopilot builds them
        (status_flags.py)."""
        ap, p = self.autopilot, self.physics
        if ap.profile is AutopilotKind.PX4:
            base = px4_base_mode(ap.mode, ap.armed, ap.setpoint)
        else:
            base = copter_base_mode(ap.mode, ap.armed, not p.on_ground, ap.setpoint)
        status = system_status(ap.profile, ap.armed, p.on_ground,
                               bool(p.crashed or ap.failsafe_reason))
        mav_type = mav.MAV_TYPE_QUADROTOR if self.vehicle.rotor_count == 4 else \
            mav.MAV_TYPE_HEXAROTOR
        autopilot = mav.MAV_AUTOPILOT_PX4 if ap.profile is AutopilotKind.PX4 else \
            mav.MAV_AUTOPILOT_ARDUPILOTMEGA
        return self.enc.heartbeat_encode(mav_type, autopilot, base,
                                         custom_mode(ap.profile, ap.mode), status)

    def armable(self) -> bool:
        """Arming would be allowed now (SYS_STATUS MAV_SYS_STATUS_PREARM_CHECK health): the
        checks of Autopilot.arm without force: no crash, landed, and for PX4 in OFFBOARD a
        live setpoint stream."""
        ap, p = self.autopilot, self.physics
        if p.crashed or not p.on_ground:
            return False
        return not (ap.profile is AutopilotKind.PX4 and ap.mode is FlightMode.OFFBOARD
                    and not ap.streaming(self.t_s))

    def landed_state(self) -> int:
        ap, p = self.autopilot, self.physics
        if p.on_ground:
            return mav.MAV_LANDED_STATE_ON_GROUND
        if ap.mode is FlightMode.TAKEOFF:
            return mav.MAV_LANDED_STATE_TAKEOFF
        if ap.mode is FlightMode.LAND:
            return mav.MAV_LANDED_STATE_LANDING
        return mav.MAV_LANDED_STATE_IN_AIR

    def _publish(self) -> bool:
        """Send what is due on every link; True if the lockstep message went out (with
        ``latency_s``: was delivered this tick, so lockstep waits for the answer to a state
        the companion has, and the whole latency is loop delay)."""
        lockstep_sent = False
        self._published_state = None
        lockstep_id = self.config.lockstep_message
        for link in self.links.links:
            due = self.schedules[id(link)].due(self.tick)
            if lockstep_id in due:  # the lockstep message last: the state it answers is complete
                due.remove(lockstep_id)
                due.append(lockstep_id)
            for msg_id in due:
                if msg_id in _STATE_IDS and self._published_state is None:
                    self._published_state = self._measure()
                msg = self.build(msg_id)
                if msg is not None:
                    self._send(link, msg)
                    lockstep_sent |= msg_id == lockstep_id and self._delayed is None
        for severity, text in self.autopilot.events:
            log.info("%s", text)
            for msg in self._statustext(severity, text):
                for link in self.links.links:
                    self._send(link, msg)
        self.autopilot.events.clear()
        if self._delayed is not None:
            for link, msg in self._delayed.pop_ready(self.t_s):
                link.send(msg)
                lockstep_sent |= msg.get_msgId() == lockstep_id
        return lockstep_sent

    def _statustext(self, severity: int, text: str) -> list:
        """STATUSTEXT, split in 50-byte chunks (MAVLink 2 id / chunk_seq) when longer."""
        data = text.encode("utf-8", "replace")
        if len(data) <= 50:
            return [self.enc.statustext_encode(severity, data)]
        self._text_id = self._text_id % 65535 + 1
        chunks = [data[i:i + 50] for i in range(0, len(data), 50)]
        return [self.enc.statustext_encode(severity, chunk, self._text_id, seq)
                for seq, chunk in enumerate(chunks)]

    def _send(self, link, msg) -> None:
        if self._delayed is None:
            link.send(msg)
        else:  # transport latency, in vehicle time
            self._delayed.push(self.t_s, (link, msg))

    # --- the loop ---------------------------------------------------------------------------

    def _report_unsigned(self) -> None:
        """Once per source: its frames are refused for a missing or wrong signature."""
        for link in self.links.links:
            for source in link.unsigned_sources - self._reported_unsigned:
                self._reported_unsigned.add(source)
                self.autopilot.say(f"Signing: ignoring unsigned or badly signed frames from "
                                   f"system {source[0]} component {source[1]}", 4)

    def _setup_signing(self, key: bytes, timestamp: int) -> None:
        if not any(key):
            # ArduPilot (GCS_Signing.cpp, load_signing_key) turns signing off for an all-zero
            # key with a zero timestamp; any all-zero key does it here: a key everyone knows
            # would be signing in name only
            for link in self.links.links:
                link.disable_signing()
            self.autopilot.say("Signing off (SETUP_SIGNING with an all-zero key): unsigned "
                               "frames are accepted from now on", 4)
            return
        for link in self.links.links:
            link.setup_signing(key, timestamp or None)
        self.autopilot.say("Signing set up: unsigned frames are refused from now on", 4)

    def _receive(self) -> bool:
        """Apply every waiting message; True if a setpoint was among them."""
        got_setpoint = False
        for link, msg in self.links.receive():
            self.messages_in += 1
            try:
                replies = self.handler.handle(link, msg, self.t_s)
            except (ValueError, TypeError, AttributeError, IndexError, OverflowError) as exc:
                # a message the handler cannot digest must never stop the vehicle
                self.handler_errors += 1
                self.last_handler_error = f"{msg.get_type()}: {exc!r}"
                log.warning("message %s refused: %s", msg.get_type(), exc)
                continue
            got_setpoint |= self.handler.is_setpoint(msg)
            for reply in replies:
                self._send(link, reply)
        for link in self.links.links:
            if link.unsigned_sources:
                self._report_unsigned()
                break
        return got_setpoint

    def step(self) -> None:
        """One tick of simulated time (publication, lockstep wait, messages, control, physics)."""
        lockstep_sent = self._publish()
        got = self._receive()
        if got:
            self._peer_silent = False
        if (self.config.clock is Clock.LOCKSTEP and lockstep_sent and not got
                and not self._peer_silent and self.autopilot.streaming(self.t_s)):
            deadline = time.perf_counter() + self.config.lockstep_timeout_s
            while not got and not self.stopped:
                remaining = deadline - time.perf_counter()
                if remaining <= 0.0:
                    # the peer stopped answering: run on (paced) until it streams again, so
                    # its silence plays out in vehicle time and the failsafes act
                    self.lockstep_timeouts += 1
                    self._peer_silent = True
                    break
                if self.links.wait(min(remaining, 0.05)):  # short slices: stop() is prompt
                    got = self._receive()
        dt = self.tick_s
        if self.config.ulog_path is not None and self.tick % self._ulog_every == 0:
            p = self.physics
            self._ulog_samples.append((self.t_s, p.pos_ned_m,
                                       so3.rotation_to_euler(p.R_body_to_ned)[2]))
        self.autopilot.update(self.t_s, dt)
        self.physics.advance(dt)
        self.battery.update(dt, self.physics.rotor_wrench()[0])
        self.tick += 1

    def run(self, duration_s: float = math.inf) -> None:
        """Run until ``stop()`` or for ``duration_s`` of simulated time."""
        cfg = self.config
        wall0, tick0 = time.perf_counter(), self.tick
        end_tick = math.inf if math.isinf(duration_s) else self.tick + round(
            duration_s / self.tick_s)
        while not self.stopped and self.tick < end_tick:
            paced = (cfg.clock is Clock.REALTIME or self._peer_silent
                     or not self.autopilot.streaming(self.t_s))
            if paced:
                target = wall0 + (self.tick - tick0) * self.tick_s / cfg.speed
                delay = target - time.perf_counter()
                if delay < -0.5:  # fell far behind (after a lockstep phase): re-anchor
                    wall0, tick0 = time.perf_counter(), self.tick
                while delay > 0.0:  # apply messages as they come while waiting
                    if self.links.wait(delay):
                        self._receive()
                    delay = target - time.perf_counter()
            else:
                wall0, tick0 = time.perf_counter(), self.tick
            self.step()

    def stop(self) -> None:
        self.stopped = True

    def write_ulog(self) -> str | None:
        """Write the recorded flight (vehicle_local_position and vehicle_attitude at 50 Hz,
        as PX4 logs them) to ``config.ulog_path``; returns the path, or None."""
        if self.config.ulog_path is None or len(self._ulog_samples) < 2:
            return None
        import numpy as np

        from companion.records.ulog_writer import write_test_ulog

        t = np.array([s[0] for s in self._ulog_samples])
        pos = np.array([s[1] for s in self._ulog_samples])
        yaw = np.array([s[2] for s in self._ulog_samples])
        return str(write_test_ulog(self.config.ulog_path, t, pos, yaw))

    def attitude_euler_deg(self) -> tuple[float, float, float]:
        return tuple(math.degrees(a) for a in so3.rotation_to_euler(self.physics.R_body_to_ned))


__all__ = ["SitlConfig", "SitlVehicle", "time_boot_ms"]
