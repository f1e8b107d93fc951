"""The autopilot parameters the companion depends on: read before every flight, and set only
with ``companion run --configure-autopilot`` (never by default), each shown old -> new and
read back.

What is checked (docs/real-vehicle.md, "Autopilot parameters"):

- ArduCopter ``GUID_OPTIONS`` bit 3 (8): SET_ATTITUDE_TARGET thrust is thrust, not a climb
  rate. Required for attitude and rates output: without it the companion refuses.
- PX4 ``COM_OF_LOSS_T`` at most 0.5 s and ArduCopter ``GUID_TIMEOUT`` at most 0.5 s: how long
  the autopilot flies a stale setpoint before its failsafe. Recommended: a longer value is
  reported, and set by ``--configure-autopilot``.

Parameters that need a reboot or change the link itself (``MAV_1_CONFIG``, ``SERIAL2_*``) or
the pilot's RC (``COM_RC_IN_MODE``) are never set here: a mistake there loses the vehicle.

Integer parameters travel as PX4 sends them (the int32's bytes in the float field) or as
ArduPilot does (the value as a float).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import dataclass

from companion.flight.types import FlightRefused
from companion.link.autopilot_modes import AutopilotKind
from companion.link.output import Output
from companion.link.param_encoding import from_wire, to_wire

log = logging.getLogger(__name__)

PARAM_TRIES = 3
PARAM_TIMEOUT_S = 1.0
STALE_SETPOINT_LIMIT_S = 0.5


@dataclass(frozen=True)
class ParamNeed:
    name: str
    kind: AutopilotKind
    wanted: str  # what the companion needs, for messages
    ok: Callable[[float], bool]
    fix: Callable[[float], float]  # the value --configure-autopilot sets, from the old one
    required: bool  # refuse without it (else: report it)
    why: str


def _stale_setpoint_time(name: str, kind: AutopilotKind, why: str) -> ParamNeed:
    """A recommended limit on how long the autopilot flies a stale setpoint (s)."""
    limit = STALE_SETPOINT_LIMIT_S
    return ParamNeed(name, kind, f"at most {limit:g} s", lambda v: v <= limit + 1e-6,
                     lambda v: limit, False, why)


NEEDS = (
    ParamNeed("GUID_OPTIONS", AutopilotKind.ARDUPILOT, "bit 3 (8) set",
              lambda v: int(v) & 8 != 0, lambda v: float(int(v) | 8), True,
              "SET_ATTITUDE_TARGET thrust would mean climb rate"),
    _stale_setpoint_time("GUID_TIMEOUT", AutopilotKind.ARDUPILOT,
                         "GUIDED flies a stale attitude target that long before levelling"),
    _stale_setpoint_time("COM_OF_LOSS_T", AutopilotKind.PX4,
                         "OFFBOARD flies a stale setpoint that long before its failsafe"),
)


def needs_for(kind: AutopilotKind, output: Output) -> list[ParamNeed]:
    """The parameters checked for this autopilot and output (GUID_OPTIONS matters for the
    SET_ATTITUDE_TARGET outputs only)."""
    out = [n for n in NEEDS if n.kind is kind]
    if output is Output.ACTUATOR:
        out = [n for n in out if n.name != "GUID_OPTIONS"]
    return out


def decode_param(kind: AutopilotKind, msg) -> float:
    """PARAM_VALUE's value as a number: PX4 sends integers bytewise."""
    return from_wire(msg.param_value, msg.param_type, kind is AutopilotKind.PX4)


def encode_param(kind: AutopilotKind, value: float, param_type: int) -> float:
    return to_wire(value, param_type, kind is AutopilotKind.PX4)


def _exchange(flight, name: str, encode, tries: int = PARAM_TRIES,
              timeout_s: float = PARAM_TIMEOUT_S):
    """Send ``encode()`` (a PARAM_REQUEST_READ or PARAM_SET of ``name``) until the
    autopilot's PARAM_VALUE for it arrives (``tries`` of ``timeout_s``); returns it, or
    None."""
    key = ("param", name)
    for _ in range(tries):
        flight._pending_acks.pop(key, None)
        flight.link.send(encode())
        if flight._pump(timeout_s, lambda: key in flight._pending_acks):
            return flight._pending_acks.pop(key)
    return None


def read_param(flight, name: str, tries: int = PARAM_TRIES,
               timeout_s: float = PARAM_TIMEOUT_S):
    """The autopilot's PARAM_VALUE for ``name`` (retried), or None."""
    return _exchange(flight, name, lambda: flight.link.mav.param_request_read_encode(
        flight.options.target_system, flight.link.autopilot[1], name.encode(), -1),
        tries, timeout_s)


def write_param(flight, name: str, value: float, param_type: int):
    """PARAM_SET; the autopilot answers with the value now in force (retried), or None."""
    wire = encode_param(flight.ap.kind, value, param_type)
    return _exchange(flight, name, lambda: flight.link.mav.param_set_encode(
        flight.options.target_system, flight.link.autopilot[1], name.encode(), wire,
        param_type))


def _sitl_fix(need: ParamNeed, value: float) -> str:
    return (f"for the built-in SITL, a --params FILE with '{need.name}: {value:g}' "
            f"(sitl-vehicle --autopilot {need.kind.value} --params FILE)")


def check_parameters(flight, configure: bool) -> None:
    """Read each needed parameter; set it when ``configure`` (old -> new, read back);
    otherwise refuse for a required one, naming the fix, and report a recommended one."""
    kind = flight.ap.kind
    for need in needs_for(kind, flight.output):
        msg = read_param(flight, need.name)
        if msg is None:
            if need.required:
                raise FlightRefused(f"could not read {need.name} from {kind.value} after "
                                    f"{PARAM_TRIES} requests: check the link's loss")
            flight._say(f"parameter {need.name}: no answer, not checked")
            continue
        old = decode_param(kind, msg)
        if not math.isfinite(old):
            raise FlightRefused(f"{kind.value} sent {need.name} = {old}: not a number; check "
                                "the autopilot's parameters")
        if need.ok(old):
            flight._say(f"parameter {need.name} = {old:g}: {need.wanted}, as needed")
            continue
        new = need.fix(old)
        if not configure:
            advice = (f"{need.name} is {old:g}, the companion needs {need.wanted} ({need.why})"
                      f": set {need.name} to {new:g} in the ground station (or let the "
                      f"companion do it: --configure-autopilot); {_sitl_fix(need, new)}")
            if need.required:
                raise FlightRefused(advice)
            _tell(flight, f"parameter warning: {advice}")
            continue
        answer = write_param(flight, need.name, new, msg.param_type)
        back = decode_param(kind, answer) if answer is not None else None
        if back is None or not need.ok(back):
            raise FlightRefused(f"--configure-autopilot: {need.name} {old:g} -> {new:g} was "
                                f"not taken (read back {back if back is not None else 'nothing'}"
                                f"): set it in the ground station; {_sitl_fix(need, new)}")
        _tell(flight, f"--configure-autopilot: {need.name} {old:g} -> {new:g} (read back "
                      f"{back:g})")


def _tell(flight, text: str) -> None:
    """An event of the flight that the user sees at once (stderr), refused flight or not."""
    flight._say(text)
    log.warning("companion: %s", text)
