"""The companion's flight: connect, check, arm if asked, take control, track, hand back.

Sequence (every refusal stops it with what was refused and what to check):
connect -> autopilot HEARTBEAT, identify PX4 / ArduPilot and its version (AUTOPILOT_VERSION)
-> choose the output -> ask for the state streams (SET_MESSAGE_INTERVAL, each ack checked)
-> wait for a valid, fresh state -> stream setpoints that hold the current state -> arm only
if asked -> OFFBOARD (PX4) or GUIDED (ArduPilot) -> take off smoothly to the reference's start
-> track -> at the end, on a watchdog, Ctrl-C or SIGTERM: hand control back (Hold or Land;
LOITER or LAND) -> follow the landing if asked.

The control loop runs on each new attitude sample and uses the position sample as it last
arrived; its clock is the vehicle's. Every exit path goes through ``_hand_back``.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field

from pymavlink.dialects.v20 import common as mav

from .allocation import ActuatorAllocation
from .control import so3
from .control.types import ReferenceSample
from .mavlink_link import CompanionLink
from .state_ingest import StateTracker
from .watchdogs import WatchdogLimits, check_command, check_state

log = logging.getLogger(__name__)

PX4_OFFBOARD = 6
PX4_AUTO, PX4_LOITER, PX4_LAND = 4, 3, 6
COPTER_GUIDED, COPTER_LOITER, COPTER_LAND = 4, 5, 9
SAFE_STREAM_S = 1.2  # setpoints streamed before asking for OFFBOARD (PX4 wants > 1 s)
STATE_STREAM_TIMEOUT_S = 0.5  # wall time without an attitude sample while in control


class FlightRefused(RuntimeError):
    """The sequence stopped: the message says what was refused and what to check."""


@dataclass
class FlightOptions:
    output: str = "auto"  # actuator | attitude | auto
    duration_s: float = 30.0  # of tracking, after the takeoff
    takeoff_s: float = 4.0
    takeoff_altitude_m: float | None = None
    arm: bool = False
    land_at_end: bool = False
    rate_hz: float = 250.0
    target_system: int = 1
    limits: WatchdogLimits = field(default_factory=WatchdogLimits)
    anchor_to_vehicle: bool = True  # replays: move the log's start above the vehicle
    match_heading: bool = False  # replays: turn the log onto the vehicle's heading


@dataclass
class AutopilotInfo:
    kind: str = "unknown"  # px4 | ardupilot
    version: tuple[int, int, int] = (0, 0, 0)
    armed: bool = False
    custom_mode: int = 0
    landed_state: int = 0
    last_heartbeat_wall: float = 0.0


class Flight:
    def __init__(self, link: CompanionLink, vehicle, controller, reference_factory, options,
                 on_step=None, on_status=None):
        self.link = link
        self.vehicle = vehicle
        self.controller = controller
        self.reference_factory = reference_factory  # (pos, yaw) -> (plan, SampledReference)
        self.options = options
        self.on_step = on_step  # callback(state, sample, cmd, truth) for logs and metrics
        self.allocation = ActuatorAllocation(vehicle)
        self.tracker = StateTracker()
        self.ap = AutopilotInfo()
        self.output = options.output
        self.phase = "connect"
        self.stop_reason: str | None = None
        self.interrupted = False
        self.plan = None
        self.reference = None
        self.t_control_start: float | None = None
        self.steps = 0
        self.events: list[str] = []
        self._pending_acks: dict[int, object] = {}
        self._last_attitude_wall = time.monotonic()
        self.skipped_samples = 0
        self.on_status = on_status  # callback(one-line status), about once a second
        self._last_status, self._status_steps = time.monotonic(), 0
        self.last_error_m = float("nan")

    # --- message pump ---------------------------------------------------------------------

    def _say(self, text: str) -> None:
        log.info("%s", text)
        self.events.append(text)

    def _status_if_due(self) -> None:
        now = time.monotonic()
        if self.on_status is None or now - self._last_status < 1.0:
            return
        steps = self.steps - self._status_steps
        rate = steps / (now - self._last_status)
        self._last_status, self._status_steps = now, self.steps
        mode = self._mode_label()
        self.on_status(f"{self.phase:8} {mode:20} {'armed' if self.ap.armed else 'disarmed':8}"
                       f" error {self.last_error_m:6.3f} m  loop {rate:5.0f} Hz")

    def _pump(self, timeout_s: float, until=None) -> bool:
        """Process messages (answering each attitude sample) until ``until()`` or timeout."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if self.interrupted and self.phase != "handback":  # the hand-back itself runs on
                raise KeyboardInterrupt
            self.link.heartbeat_if_due()
            self._status_if_due()
            batch = self.link.receive(min(0.05, max(deadline - time.monotonic(), 0.0)))
            # control runs on the newest attitude sample only: older ones in the same batch
            # are stale by the time they are read (a busy computer); they still update the
            # state, and are counted
            attitude = [i for i, m in enumerate(batch) if m.get_type() == "ATTITUDE_QUATERNION"]
            newest = attitude[-1] if attitude else -1
            self.skipped_samples += max(len(attitude) - 1, 0)
            for i, msg in enumerate(batch):
                self._dispatch(msg, control=i == newest)
            if until is not None and until():
                return True
            if self.phase == "control" and not self.stop_reason:
                self._check_streams()
            if self.stop_reason and self.phase == "control":
                return False
        return until is None

    def _dispatch(self, msg, control: bool = True) -> None:
        kind = msg.get_type()
        if msg.get_srcSystem() != self.options.target_system:
            return
        if kind == "HEARTBEAT" and msg.get_srcComponent() == 1:
            self._heartbeat(msg)
        elif kind == "ATTITUDE_QUATERNION":
            if msg.time_boot_ms / 1000.0 + 1.0 < (self.tracker.att_t_s or 0.0):
                self._vehicle_restarted()
            elif self.tracker.attitude_quaternion(msg):
                self._last_attitude_wall = time.monotonic()
                if control:
                    self._on_attitude()
        elif kind == "LOCAL_POSITION_NED":
            self.tracker.local_position(msg)
        elif kind == "EXTENDED_SYS_STATE":
            self.ap.landed_state = msg.landed_state
        elif kind == "AUTOPILOT_VERSION":
            w = msg.flight_sw_version
            self.ap.version = (w >> 24 & 0xFF, w >> 16 & 0xFF, w >> 8 & 0xFF)
        elif kind == "COMMAND_ACK":
            self._pending_acks[msg.command] = msg
        elif kind == "PARAM_VALUE":
            self._pending_acks[("param", msg.param_id)] = msg
        elif kind == "STATUSTEXT":
            log.info("autopilot: %s", msg.text)

    def _heartbeat(self, msg) -> None:
        ap = self.ap
        ap.kind = {mav.MAV_AUTOPILOT_PX4: "px4",
                   mav.MAV_AUTOPILOT_ARDUPILOTMEGA: "ardupilot"}.get(msg.autopilot, ap.kind)
        ap.armed = bool(msg.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED)
        ap.custom_mode = msg.custom_mode
        ap.last_heartbeat_wall = time.monotonic()
        if self.phase == "control" and not self._in_control_mode() and not self.stop_reason:
            self.stop_reason = (f"the autopilot left {self._control_mode_name()} (someone "
                                "took over): stopped commanding")

    def _check_streams(self) -> None:
        """Watchdogs that must act even when no attitude sample comes to run the loop."""
        now = time.monotonic()
        limits = self.options.limits
        if now - self.ap.last_heartbeat_wall > limits.link_loss_s:
            self.stop_reason = (f"link lost: no autopilot heartbeat for {limits.link_loss_s:g} s"
                                "; the autopilot's offboard-loss failsafe takes over")
        elif now - self._last_attitude_wall > STATE_STREAM_TIMEOUT_S:
            rejected = self.tracker.counters.rejected
            why = "; rejected: " + ", ".join(f"{k} x{v}" for k, v in rejected.items()) \
                if rejected else ""
            self.stop_reason = (f"the state stream stopped: no valid attitude sample for "
                                f"{STATE_STREAM_TIMEOUT_S:g} s{why}")

    def _vehicle_restarted(self) -> None:
        self.tracker.reset_clock()
        if self.phase == "control" and not self.stop_reason:
            self.stop_reason = "the vehicle's clock went back: the autopilot restarted"

    # --- modes ------------------------------------------------------------------------------

    def _control_mode_name(self) -> str:
        return "OFFBOARD" if self.ap.kind == "px4" else "GUIDED"

    def _mode_label(self) -> str:
        c = self.ap.custom_mode
        if self.ap.kind == "px4":
            main, sub = (c >> 16) & 0xFF, (c >> 24) & 0xFF
            names = {3: "Position", 6: "Offboard", 2: "Altitude", 1: "Manual", 7: "Stabilized"}
            auto = {2: "Takeoff", 3: "Hold", 4: "Mission", 5: "Return", 6: "Land"}
            return auto.get(sub, f"Auto {sub}") if main == 4 else names.get(main, f"mode {main}")
        return {4: "GUIDED", 5: "LOITER", 9: "LAND", 20: "GUIDED_NOGPS", 0: "STABILIZE",
                2: "ALT_HOLD", 6: "RTL"}.get(c, f"mode {c}")

    def _in_control_mode(self) -> bool:
        if self.ap.kind == "px4":
            return (self.ap.custom_mode >> 16) & 0xFF == PX4_OFFBOARD
        return self.ap.custom_mode == COPTER_GUIDED

    def _command(self, command: int, *params, timeout_s: float = 3.0, tries: int = 3) -> int:
        """COMMAND_LONG with retries (confirmation counting up, as the command protocol
        has it: a lossy serial link can drop a frame); returns the ack's result."""
        p = list(params) + [0.0] * (7 - len(params))
        for confirmation in range(tries):
            self._pending_acks.pop(command, None)
            self.link.send(self.link.mav.command_long_encode(
                self.options.target_system, 1, command, confirmation, *p))
            if self._pump(timeout_s / tries, lambda: command in self._pending_acks):
                return self._pending_acks.pop(command).result
        raise FlightRefused(f"no COMMAND_ACK for command {command} within {timeout_s:g} s "
                            f"({tries} tries): check the link and that the autopilot is running")

    def _set_mode(self, px4: tuple[int, int], copter: int) -> int:
        if self.ap.kind == "px4":
            return self._command(mav.MAV_CMD_DO_SET_MODE, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                                 *px4)
        return self._command(mav.MAV_CMD_DO_SET_MODE, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                             copter)

    # --- setpoints --------------------------------------------------------------------------

    def _on_attitude(self) -> None:
        if not self.tracker.has_state:
            return
        if self.phase == "control" and not self.stop_reason:
            self._control_step()
        elif self.phase in ("stream", "arm", "mode"):
            self._send_hold()

    def _send_hold(self) -> None:
        """A setpoint that holds the current state, so the switch makes no jump: no thrust on
        the ground; in the air, hover thrust at the current attitude."""
        st = self.tracker
        airborne = self.ap.landed_state in (mav.MAV_LANDED_STATE_IN_AIR,
                                            mav.MAV_LANDED_STATE_TAKEOFF,
                                            mav.MAV_LANDED_STATE_LANDING)
        thrust = self.allocation.thrust_to_normalized(self.vehicle.weight_N) if airborne else 0.0
        if self.output == "actuator":
            self._send_actuator((0.0, 0.0, 0.0, thrust))
        else:
            q = so3.rotation_to_quaternion(st.R_body_to_ned)
            self._send_attitude(q, (0.0, 0.0, 0.0), thrust)

    def _send_actuator(self, controls) -> None:
        self.link.send(self.link.mav.set_actuator_control_target_encode(
            int(self.tracker.att_t_s * 1e6), 0, self.options.target_system, 1,
            [*controls, 0.0, 0.0, 0.0, 0.0]))

    def _send_attitude(self, q, rates, thrust: float) -> None:
        self.link.send(self.link.mav.set_attitude_target_encode(
            int(self.tracker.att_t_s * 1e3) & 0xFFFFFFFF, self.options.target_system, 1, 0,
            list(q), rates[0], rates[1], rates[2], thrust))

    def _control_step(self) -> None:
        state = self.tracker.state()
        t_ref = state.t_s - self.t_control_start
        why = check_state(self.options.limits, state, self.tracker.pos_t_s,
                          max(state.t_s, self.tracker.pos_t_s))
        if why:
            self.stop_reason = f"watchdog: {why}"
            return
        if t_ref > self.plan.takeoff_s + self.options.duration_s:
            self.stop_reason = "reference ended"
            return
        ended = getattr(self.plan.trajectory, "ended", None)
        if ended is not None and ended(t_ref - self.plan.takeoff_s):
            self.stop_reason = f"reference ended ({self.plan.trajectory.end_reason})"
            return
        sample = self.reference.sample(t_ref)
        # the reference runs on plan time; the controller's clock is the vehicle's
        sample = ReferenceSample(sample.t_s + self.t_control_start, sample.pos_ned_m,
                                 sample.yaw_rad, sample.is_new)
        try:
            cmd = self.controller.step(state, sample)
        except ValueError as exc:
            self.stop_reason = f"controller refused the step: {exc}"
            return
        why = check_command(cmd)
        if why:
            self.stop_reason = f"watchdog: {why}"
            return
        if self.output == "actuator":
            self._send_actuator(self.allocation.to_controls(cmd.thrust_N, cmd.moment_frd_Nm))
        else:
            q = so3.rotation_to_quaternion(cmd.R_d)
            self._send_attitude(q, cmd.omega_d_frd_rad_s,
                                self.allocation.thrust_to_normalized(max(cmd.thrust_N, 0.0)))
        self.steps += 1
        truth = self.plan.derivatives(t_ref)
        x, tp = state.pos_ned_m, truth.pos_ned_m
        self.last_error_m = math.sqrt((x[0] - tp[0]) ** 2 + (x[1] - tp[1]) ** 2
                                      + (x[2] - tp[2]) ** 2)
        if self.on_step is not None:
            self.on_step(state, sample, cmd, truth, t_ref)

    # --- the sequence -----------------------------------------------------------------------

    def run(self) -> str:
        """Fly; returns why the flight ended. Raises FlightRefused when a step is refused."""
        try:
            self._connect()
            self._take_control()
            self.phase = "control"
            self._say(f"tracking with {self.controller.name} ({self.output} output)")
            self._pump(math.inf, lambda: self.stop_reason is not None)
        except KeyboardInterrupt:
            self.stop_reason = "interrupted (Ctrl-C or SIGTERM)"
        except FlightRefused as exc:
            self.stop_reason = f"refused: {exc}"
            self._hand_back()
            raise
        self._hand_back()
        return self.stop_reason

    def _connect(self) -> None:
        o = self.options
        if not self._pump(10.0, lambda: self.ap.kind != "unknown"):
            signing = (" and that the autopilot signs with the same key (signing is required)"
                       if getattr(self.link, "require_signing", False) else "")
            raise FlightRefused(f"no autopilot HEARTBEAT from system {o.target_system} on "
                                f"{self.link.url} within 10 s: check the URL, baud rate and "
                                f"--target-system{signing}")
        self._command(mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
        self._pump(1.0, lambda: self.ap.version != (0, 0, 0))
        self._say(f"autopilot: {self.ap.kind} {'.'.join(map(str, self.ap.version))}")
        self._choose_output()
        interval = 1e6 / o.rate_hz
        for msg_id, us in ((mav.MAVLINK_MSG_ID_ATTITUDE_QUATERNION, interval),
                           (mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED, interval),
                           (mav.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, 200000)):
            if self._command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, us) != 0:
                raise FlightRefused(f"the autopilot refused message {msg_id} at "
                                    f"{1e6 / us:g} Hz: check its MAVLink stream settings")
        if not self._pump(3.0, lambda: self.tracker.has_state):
            raise FlightRefused("no valid attitude and position from the autopilot within 3 s:"
                                " check its estimator (local position) and the streams")

    def _choose_output(self) -> None:
        ap = self.ap
        if self.output == "auto":
            if ap.kind == "px4" and ap.version < (1, 14, 0):
                self.output = "actuator"
            else:
                self.output = "attitude"
        if ap.kind == "ardupilot":
            if self.output == "actuator":
                raise FlightRefused("ArduPilot ignores SET_ACTUATOR_CONTROL_TARGET: use "
                                    "--output attitude")
            self.link.send(self.link.mav.param_request_read_encode(
                self.options.target_system, 1, b"GUID_OPTIONS", -1))
            key = ("param", "GUID_OPTIONS")
            if not self._pump(3.0, lambda: key in self._pending_acks):
                raise FlightRefused("could not read GUID_OPTIONS from ArduPilot: check the link")
            if not int(self._pending_acks.pop(key).param_value) & 8:
                raise FlightRefused("ArduPilot's GUID_OPTIONS bit 3 (8) is not set, so attitude"
                                    " thrust would mean climb rate: set GUID_OPTIONS to 8")
        if ap.kind == "px4" and self.output == "actuator" and ap.version >= (1, 14, 0):
            raise FlightRefused(f"PX4 {'.'.join(map(str, ap.version))} no longer accepts "
                                "SET_ACTUATOR_CONTROL_TARGET: use --output attitude")

    def _take_control(self) -> None:
        o = self.options
        self.phase = "stream"
        t0 = self.tracker.att_t_s
        self._pump(10.0, lambda: self.tracker.att_t_s - t0 >= SAFE_STREAM_S)
        if not self.ap.armed:
            if not o.arm:
                raise FlightRefused("the vehicle is disarmed: pass --arm to let the companion "
                                    "arm it, or arm it from the ground station first")
            self.phase = "arm"
            result = self._command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)
            if result != mav.MAV_RESULT_ACCEPTED:
                raise FlightRefused(f"arming refused (result {result}): check the autopilot's "
                                    "pre-arm messages (landed, estimator, mode)")
        self.phase = "mode"
        result = self._set_mode((PX4_OFFBOARD, 0), COPTER_GUIDED)
        if result != mav.MAV_RESULT_ACCEPTED or not self._pump(2.0, self._in_control_mode):
            raise FlightRefused(f"{self._control_mode_name()} refused (result {result}): check "
                                "that setpoints reach the autopilot and its offboard settings")
        st = self.tracker.state()
        yaw = so3.rotation_to_euler(st.R_body_to_ned)[2]
        self.plan, self.reference = self.reference_factory(st.pos_ned_m, yaw)
        self.t_control_start = st.t_s
        self._last_attitude_wall = time.monotonic()

    def _hand_back(self) -> None:
        """Stop commanding; ask the autopilot to hold (or land); follow the landing if asked."""
        self.phase = "handback"
        self._say(f"handing control back: {self.stop_reason}")
        if self.ap.kind == "unknown" or not self.ap.armed:
            return
        land = self.options.land_at_end
        try:
            result = self._set_mode((PX4_AUTO, PX4_LAND if land else PX4_LOITER),
                                    COPTER_LAND if land else COPTER_LOITER)
            self._say(f"autopilot mode {'Land' if land else 'Hold'}: "
                      f"{'accepted' if result == 0 else f'refused ({result})'}")
            if land and result == 0:
                self._pump(60.0, lambda: not self.ap.armed)
                self._say("landed and disarmed" if not self.ap.armed else
                          "landing not finished within 60 s: the autopilot keeps control")
        except (FlightRefused, OSError) as exc:
            self._say(f"hand-back could not be confirmed ({exc}); the autopilot's "
                      "offboard-loss failsafe takes over when setpoints stop")
