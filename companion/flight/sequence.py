"""The companion's flight: connect, check, arm if asked, take control, track, hand back.

Sequence (every refusal stops it with what was refused and what to check;
:mod:`companion.flight.startup` holds the steps before control):
connect -> lock onto the autopilot's HEARTBEAT (system, component and, on UDP, its address)
-> identify PX4 / ArduPilot and its version -> choose the output -> ask for the state
streams -> wait for a valid, fresh state -> stream setpoints that hold the current state ->
arm only if asked -> OFFBOARD (PX4) or GUIDED (ArduPilot) -> take off smoothly to the
reference's start -> track -> hand control back.

The pilot's word stands: once the autopilot leaves OFFBOARD / GUIDED, or disarms, by anything
the companion did not cause, the companion sends no further setpoint (from the heartbeat that
shows it on) and never commands a mode or an arming state again. Every other exit, including
SIGINT, SIGTERM, a watchdog and any exception, goes through :meth:`Flight._hand_back`: a
vehicle the companion armed that is still on the ground is disarmed; one in the air is put in
Hold / LOITER (or Land with ``land_at_end``), and only while the companion is still the one in
control.

The control loop runs on each new attitude sample; its clock is the vehicle's.
"""

from __future__ import annotations

import logging
import math
import time
from collections import deque

from companion.control.controller import Controller
from companion.control.types import ReferenceSample
from companion.flight import handback, startup
from companion.flight.control_step import control_step, hold_step
from companion.flight.status import LoopMonitor
from companion.flight.stream_health import StreamHealth, limits_for
from companion.flight.thrust_scale import ThrustScale
from companion.flight.types import (
    AutopilotInfo,
    End,
    FlightOptions,
    FlightRefused,
    FlightTiming,
    Phase,
)
from companion.link import autopilot_modes as modes
from companion.link.autopilot_modes import AutopilotKind, FlightMode
from companion.link.connection import CompanionLink
from companion.link.mavlink2 import mav
from companion.link.quality import RoundTrip, check_round_trip
from companion.link.setpoints import SetpointSender
from companion.link.state_ingest import StateTracker

log = logging.getLogger(__name__)

TIMESYNC_PERIOD_S = 0.05  # the link's round trip is measured at 20 Hz throughout
# a lossy link drops commands and acks alike: 8 tries of 1 s (at 60 % loss each way one
# command in about 60 fails)
COMMAND_TRIES, COMMAND_TIMEOUT_S = 8, 8.0
_AIRBORNE = (mav.MAV_LANDED_STATE_IN_AIR, mav.MAV_LANDED_STATE_TAKEOFF,
             mav.MAV_LANDED_STATE_LANDING)
_AUTOPILOTS = {mav.MAV_AUTOPILOT_PX4: AutopilotKind.PX4,
               mav.MAV_AUTOPILOT_ARDUPILOTMEGA: AutopilotKind.ARDUPILOT}


class Flight:
    def __init__(self, link: CompanionLink, vehicle, controller: Controller, reference_factory,
                 options: FlightOptions, on_step=None, on_status=None,
                 timing: FlightTiming | None = None):
        self.link = link
        self.controller = controller
        self.reference_factory = reference_factory  # (pos, yaw) -> (plan, ReferenceSource)
        self.options = options
        self.on_step = on_step  # callback(state, sample, cmd, truth, t_ref): logs, metrics
        self.on_status = on_status  # callback(one-line status), about once a second
        self.timing = timing
        self.setpoints = SetpointSender(link, vehicle, options.target_system)
        self.thrust_scale = ThrustScale(vehicle, options.hover_thrust_estimate)
        self.tracker = StateTracker()
        self.ap = AutopilotInfo()
        self.output = options.output
        self.phase = Phase.CONNECT
        self.stop_reason: str | None = None
        self.end: End | None = None
        self.interrupts = 0  # SIGINT / SIGTERM received (set by the caller's handler)
        self.plan = self.reference = None
        self.t_control_start: float | None = None
        self.steps = 0
        self.events: list[str] = []
        self.skipped_samples = 0
        self.last_error_m = math.nan
        self._start_error_m: float | None = None
        self.round_trip = RoundTrip()
        self.round_trip_stats: dict = {}  # in control, filled at the hand-back
        self.arm_sent = False  # the companion asked the autopilot to arm
        self.in_control = False  # the autopilot flies the companion's setpoints
        self.taken_over_mode: str | None = None  # the mode the pilot / GCS switched to
        self.final_mode = "-"
        self.hold_point = None  # (pos, yaw) flown while the hand-back mode is asked for
        self.asked_mode: FlightMode | None = None  # the hand-back mode the companion asked for
        self._interrupts_at_handback = 0
        self._last_sample: ReferenceSample | None = None
        health = limits_for(options.output, options.rate_hz)
        self.attitude_health = StreamHealth("attitude", options.rate_hz, health)
        self.position_health = StreamHealth("position", options.rate_hz, health)
        self._pending_acks: dict = {}
        self.autopilot_warnings: deque[str] = deque(maxlen=3)  # its latest STATUSTEXT warnings
        self._foreign_reported = 0
        self._start_mode: int | None = None
        self.monitor = LoopMonitor()  # the one-line status and the loop-rate warning
        self._last_timesync_wall = 0.0
        self._previous_step_t: float | None = None
        self._round_trips_before_control = 0

    @property
    def interrupted(self) -> bool:
        return self.interrupts > 0

    @interrupted.setter
    def interrupted(self, value: bool) -> None:
        self.interrupts = self.interrupts + 1 if value else 0

    # --- messages ---------------------------------------------------------------------------

    def _say(self, text: str) -> None:
        log.info("%s", text)
        self.events.append(text)

    def _stop(self, end: End, reason: str) -> None:
        """End control (the first reason stands)."""
        if self.stop_reason is None:
            self.stop_reason, self.end = reason, end

    def _pump(self, timeout_s: float, until=None) -> bool:
        """Process messages (answering each attitude sample) until ``until()`` or timeout."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if self.interrupted and self.phase is not Phase.HANDBACK:
                raise KeyboardInterrupt  # the hand-back itself runs on
            self.link.heartbeat_if_due()
            self._timesync_if_due()
            self.monitor.status_if_due(self)
            batch = self.link.receive(min(0.05, max(deadline - time.monotonic(), 0.0)))
            # control runs on the newest attitude sample only: older ones in the same batch
            # are stale by the time they are read; they still update the state, and count
            attitude = [i for i, m in enumerate(batch) if m.get_type() == "ATTITUDE_QUATERNION"]
            newest = attitude[-1] if attitude else -1
            self.skipped_samples += max(len(attitude) - 1, 0)
            for i, msg in enumerate(batch):
                self._dispatch(msg, control=i == newest)
            self._check_sources()
            if until is not None and until():
                return True
            if self.phase is Phase.CONTROL and not self.stop_reason:
                self._check_streams()
            if self.stop_reason and self.phase is Phase.CONTROL:
                return False
        return until is None

    def _dispatch(self, msg, control: bool = True) -> None:
        kind = msg.get_type()
        if msg.get_srcSystem() != self.options.target_system:
            return
        if self.link.autopilot is None:  # nothing but a heartbeat before the lock
            if kind == "HEARTBEAT" and msg.autopilot in _AUTOPILOTS:
                self.link.lock_autopilot(msg)
                self._say(f"locked onto the autopilot: system {msg.get_srcSystem()}, component "
                          f"{msg.get_srcComponent()}"
                          + (f", address {msg._link_addr[0]}:{msg._link_addr[1]}"
                             if getattr(msg, "_link_addr", None) else ""))
                self._heartbeat(msg)
            return
        if kind == "HEARTBEAT":
            self._heartbeat(msg)
        elif kind == "ATTITUDE_QUATERNION":
            if msg.time_boot_ms / 1000.0 + 1.0 < (self.tracker.att_t_s or 0.0):
                self._vehicle_restarted()
            elif self.tracker.attitude_quaternion(msg):
                self.attitude_health.arrived(time.monotonic())
                if control:
                    self._on_attitude(msg)
        elif kind == "LOCAL_POSITION_NED":
            if self.tracker.local_position(msg):
                self.position_health.arrived(time.monotonic())
        elif kind == "EXTENDED_SYS_STATE":
            self.ap.landed_state = msg.landed_state
        elif kind == "AUTOPILOT_VERSION":
            w = msg.flight_sw_version
            self.ap.version = (w >> 24 & 0xFF, w >> 16 & 0xFF, w >> 8 & 0xFF)
        elif kind == "COMMAND_ACK":
            self._pending_acks[msg.command] = msg
        elif kind == "PARAM_VALUE":
            self._pending_acks[("param", msg.param_id)] = msg
        elif kind == "TIMESYNC":
            if msg.tc1 != 0 and self.round_trip.reply(msg.ts1, time.monotonic_ns()) and \
                    self.phase is Phase.CONTROL and not self.stop_reason:
                why = check_round_trip(self.round_trip, self.output,
                                       self.options.limits.max_round_trip_s(self.output),
                                       before_control=False)
                if why:
                    self._stop(End.LINK, f"watchdog: {why}")
        elif kind == "STATUSTEXT":
            log.info("autopilot: %s", msg.text)
            if msg.severity <= mav.MAV_SEVERITY_WARNING:  # a refusal's reason, for its message
                self.autopilot_warnings.append(msg.text)

    def _heartbeat(self, msg) -> None:
        ap = self.ap
        ap.kind = _AUTOPILOTS.get(msg.autopilot, ap.kind)
        armed_before = ap.armed
        ap.armed = bool(msg.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED)
        mode_before, ap.custom_mode = ap.custom_mode, msg.custom_mode
        ap.last_heartbeat_wall = time.monotonic()
        if self._start_mode is None:
            self._start_mode = msg.custom_mode
        if self.taken_over_mode is not None:
            return
        if self.phase is Phase.HANDBACK:
            # while holding for the hand-back mode, a mode the companion did not ask for is
            # the pilot's: stop at once
            asked = self.asked_mode
            if (self.hold_point is not None and not modes.in_control_mode(ap.kind, msg.custom_mode)
                    and (asked is None or not modes.in_mode(ap.kind, msg.custom_mode, asked))):
                self._taken_over(f"the autopilot left {modes.control_mode_name(ap.kind)} for "
                                 f"{self._mode_label()} during the hand-back (the pilot or a "
                                 "ground station)")
            return
        in_mode = modes.in_control_mode(ap.kind, ap.custom_mode)
        if self.in_control and not in_mode:
            self._taken_over(f"the autopilot left {modes.control_mode_name(ap.kind)} for "
                             f"{self._mode_label()} (the pilot or a ground station)")
        elif self.in_control and armed_before and not ap.armed:
            self._taken_over("the vehicle disarmed (the pilot, a kill switch or an autopilot "
                             "failsafe)")
        elif not self.in_control and self.phase in (Phase.STREAM, Phase.ARM) and (
                ap.custom_mode != self._start_mode or (armed_before and not ap.armed)):
            # someone else changed the mode or disarmed while the companion prepared
            what = (f"the mode changed to {self._mode_label()}" if mode_before != ap.custom_mode
                    else "the vehicle disarmed")
            self._taken_over(f"{what} before the companion took control (the pilot or a "
                             "ground station)")

    def _taken_over(self, what: str) -> None:
        """The pilot's word stands: no setpoint, mode or arming command from here on."""
        self.taken_over_mode = self._mode_label()
        self.in_control = False
        self.hold_point = None
        self._stop(End.TAKEN_OVER, f"{what}: the companion commands nothing more")
        self._say(self.stop_reason)

    def _check_sources(self) -> None:
        """A second source claiming the autopilot's id: before arming refuse, in flight hand
        back. Reported once (again when it grows tenfold)."""
        claims = self.link.foreign_claims
        if claims <= self._foreign_reported:
            return
        first = self._foreign_reported == 0
        if first or claims >= 10 * self._foreign_reported:
            self._say(f"frames claiming to be the autopilot from a second source, ignored: "
                      f"{self.link.describe_foreign()}")
        self._foreign_reported = claims
        if not first:
            return
        why = (f"a second source claims to be the autopilot (system "
               f"{self.options.target_system}): {self.link.describe_foreign()}; check the "
               "network for another vehicle or simulator with this system id, or an attacker, "
               "and sign the link (docs/real-vehicle.md, \"Threat model\")")
        if self.phase is Phase.CONTROL:
            self._stop(End.LINK, f"watchdog: {why}")
        elif not self.arm_sent and not self.ap.armed and self.phase is not Phase.HANDBACK:
            raise FlightRefused(why)

    def _check_streams(self) -> None:
        """Watchdogs that must act even when no attitude sample comes to run the loop."""
        now = time.monotonic()
        limits = self.options.limits
        silent = now - self.link.last_autopilot_frame_wall
        if silent > limits.link_loss_s:
            self._stop(End.LINK, f"link lost: nothing from the autopilot for {silent:.1f} s; "
                                 "its offboard-loss failsafe takes over")
            return
        for health in (self.attitude_health, self.position_health):
            why = health.check(now)
            if why:
                counters = self.tracker.counters
                detail = f"; refused: {counters.summary()}" if counters.rejected else ""
                self._stop(End.LINK, f"the state stream failed: {why}{detail}")
                return

    def _vehicle_restarted(self) -> None:
        self.tracker.reset_clock()
        if self.phase is Phase.CONTROL:
            self._stop(End.LINK, "the vehicle's clock went back: the autopilot restarted")

    def _timesync_if_due(self) -> None:
        now = time.monotonic()
        if (self.link.autopilot is None
                or now - self._last_timesync_wall < TIMESYNC_PERIOD_S):
            return
        self._last_timesync_wall = now
        self.link.send(self.link.mav.timesync_encode(
            0, self.round_trip.request(time.monotonic_ns())))

    # --- commands ---------------------------------------------------------------------------

    def _mode_label(self) -> str:
        return modes.mode_name(self.ap.kind, self.ap.custom_mode)

    def _in_control_mode(self) -> bool:
        return modes.in_control_mode(self.ap.kind, self.ap.custom_mode)

    def _command(self, command: int, *params, timeout_s: float = COMMAND_TIMEOUT_S,
                 tries: int = COMMAND_TRIES) -> int:
        """COMMAND_LONG with retries (confirmation counting up, as the command protocol has
        it); returns the ack's result. Never after the pilot took over."""
        if self.taken_over_mode is not None:
            raise FlightRefused(self.stop_reason)
        p = list(params) + [0.0] * (7 - len(params))
        for confirmation in range(tries):
            self._pending_acks.pop(command, None)
            self.link.send(self.link.mav.command_long_encode(
                self.options.target_system, self.link.autopilot[1], command, confirmation, *p))
            if self._pump(timeout_s / tries, lambda: command in self._pending_acks
                          or self.taken_over_mode is not None):
                if self.taken_over_mode is not None:
                    raise FlightRefused(self.stop_reason)
                return self._pending_acks.pop(command).result
        from companion.flight.diagnose import no_ack

        raise FlightRefused(no_ack(self.link, command, timeout_s, tries))

    def _set_mode(self, mode: FlightMode) -> int:
        """MAV_CMD_DO_SET_MODE to ``mode`` in the autopilot's own encoding."""
        return self._command(mav.MAV_CMD_DO_SET_MODE, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                             *modes.set_mode_params(self.ap.kind, mode))

    # --- setpoints --------------------------------------------------------------------------

    def _on_attitude(self, msg) -> None:
        if not self.tracker.has_state or self.taken_over_mode is not None:
            return
        if self.phase is Phase.CONTROL and not self.stop_reason:
            if self.timing is None:
                control_step(self)
            else:
                started = time.perf_counter()
                control_step(self)
                self.timing.control_cycle(msg, started, time.perf_counter())
        elif self.phase in (Phase.STREAM, Phase.ARM, Phase.MODE):
            self.setpoints.hold(self.output, self.tracker.att_t_s, self.tracker.R_body_to_ned,
                                self.ap.landed_state in _AIRBORNE)
        elif self.phase is Phase.HANDBACK and self.hold_point is not None:
            hold_step(self)

    # --- the sequence -----------------------------------------------------------------------

    def run(self) -> str:
        """Fly; returns why the flight ended. Raises FlightRefused when a step is refused
        (after the hand-back), and re-raises any other exception after the hand-back."""
        try:
            startup.connect(self)
            startup.take_control(self)
            self.phase = Phase.CONTROL
            self._round_trips_before_control = len(self.round_trip.history_s)
            now = time.monotonic()
            self.attitude_health.restart(now)
            self.position_health.restart(now)
            self._say(f"tracking with {self.controller.name} ({self.output} output)")
            self._pump(math.inf, lambda: self.stop_reason is not None)
        except KeyboardInterrupt:
            self._stop(End.INTERRUPTED, "interrupted (SIGINT or SIGTERM)")
        except FlightRefused as exc:
            self._stop(End.REFUSED, f"refused: {exc}")
            self._hand_back()
            raise
        except BaseException as exc:
            self._stop(End.ERROR, f"error: {exc!r}")
            self._hand_back()
            raise
        self._hand_back()
        return self.stop_reason

    def _hand_back(self) -> None:
        """Stop commanding; give the vehicle back (module docstring). Never raises."""
        if self.phase is Phase.CONTROL:  # the link as the controller had it
            self.round_trip_stats = self.round_trip.stats_ms(self._round_trips_before_control)
        self.phase = Phase.HANDBACK
        self._say(f"handing control back: {self.stop_reason}")
        self._interrupts_at_handback = self.interrupts
        if self.in_control and self._last_sample is not None:
            # whatever ended control, the autopilot must never fly a stale setpoint while the
            # hand-back mode is retried: hold under control whenever the state is fresh
            self.hold_point = (self._last_sample.pos_ned_m, self._last_sample.yaw_rad)
        try:
            handback.give_back(self)
        except BaseException as exc:  # the hand-back must end, whatever happens in it
            self._say(f"hand-back could not be confirmed ({exc!r}); the autopilot's "
                      "offboard-loss failsafe takes over when setpoints stop")
        self.final_mode = self._mode_label() + (" (armed)" if self.ap.armed else " (disarmed)")
