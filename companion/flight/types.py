"""The flight's vocabulary: its options, phases, how it ended, what it knows of the autopilot,
and the refusal it raises. Pure."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

from companion.control.text_enum import TextEnum
from companion.flight.watchdogs import WatchdogLimits
from companion.link.autopilot_modes import AutopilotKind
from companion.link.output import Output


class Phase(TextEnum):
    """Where the flight sequence is (companion/flight/sequence.py)."""

    CONNECT = "connect"  # heartbeat, version, output choice, streams
    STREAM = "stream"  # holding setpoints streamed, link measured
    ARM = "arm"  # arming (only with --arm)
    MODE = "mode"  # asking for OFFBOARD / GUIDED
    CONTROL = "control"  # the controller flies
    HANDBACK = "handback"  # control given back


class End(TextEnum):
    """How a flight ended; ``companion run``'s exit status follows it."""

    COMPLETED = "completed"  # the reference ran to its end (exit 0)
    REFUSED = "refused"  # a check before control said no (exit 3)
    TAKEN_OVER = "taken over"  # the pilot or a ground station changed mode or disarmed (4)
    WATCHDOG = "watchdog"  # a watchdog stopped it (4)
    LINK = "link"  # the link or the state stream failed (4)
    INTERRUPTED = "interrupted"  # SIGINT or SIGTERM (130)
    ERROR = "error"  # an unexpected error in the companion (5)

    @property
    def exit_status(self) -> int:
        return {End.COMPLETED: 0, End.REFUSED: 3, End.INTERRUPTED: 130,
                End.ERROR: 5}.get(self, 4)


class FlightTiming(Protocol):
    """A hook for ``companion bench link``: called once per control step with the attitude
    message that triggered it and ``time.perf_counter()`` before and after the step."""

    def control_cycle(self, msg, started_s: float, ended_s: float) -> None: ...


class FlightRefused(RuntimeError):
    """The sequence stopped: the message says what was refused and what to check."""


@dataclass
class FlightOptions:
    output: Output = Output.AUTO
    duration_s: float = 30.0  # of tracking, after the takeoff
    takeoff_s: float = 4.0
    takeoff_altitude_m: float | None = None
    arm: bool = False
    configure_autopilot: bool = False  # set the parameters the companion needs (explicit)
    land_at_end: bool = False
    rate_hz: float = 250.0
    target_system: int = 1
    limits: WatchdogLimits = field(default_factory=WatchdogLimits)
    anchor_to_vehicle: bool = True  # replays: move the log's start above the vehicle
    match_heading: bool = False  # replays: turn the log onto the vehicle's heading
    # attitude and rates output: SET_ATTITUDE_TARGET thrust through the hover-thrust estimate
    # (companion/flight/thrust_scale.py); False: the vehicle file's map, estimate observed
    hover_thrust_estimate: bool = True


@dataclass
class AutopilotInfo:
    kind: AutopilotKind = AutopilotKind.UNKNOWN
    version: tuple[int, int, int] = (0, 0, 0)
    armed: bool = False
    custom_mode: int = 0
    landed_state: int = 0  # MAV_LANDED_STATE; 0 until EXTENDED_SYS_STATE arrives
    last_heartbeat_wall: float = 0.0
