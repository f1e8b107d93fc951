"""Flight modes of the emulated autopilots and their MAVLink encodings.

PX4 packs its mode in HEARTBEAT.custom_mode as ``main << 16 | sub << 24``; ArduCopter puts its
mode number there. Internally both profiles use :class:`FlightMode`.
"""

from __future__ import annotations

import enum


class Profile(enum.Enum):
    PX4 = "px4"
    ARDUPILOT = "ardupilot"


class FlightMode(enum.Enum):
    HOLD = "hold"  # PX4 AUTO.LOITER (Hold); ArduCopter LOITER
    POSCTL = "posctl"  # PX4 POSCTL; holds position with no sticks
    TAKEOFF = "takeoff"  # PX4 AUTO.TAKEOFF; ArduCopter: takeoff inside GUIDED
    LAND = "land"  # PX4 AUTO.LAND; ArduCopter LAND
    OFFBOARD = "offboard"  # PX4 OFFBOARD
    GUIDED = "guided"  # ArduCopter GUIDED (4)
    GUIDED_NOGPS = "guided_nogps"  # ArduCopter GUIDED_NOGPS (20)


# PX4 main modes and AUTO sub modes (px4_custom_mode.h)
PX4_MAIN_POSCTL, PX4_MAIN_AUTO, PX4_MAIN_OFFBOARD = 3, 4, 6
PX4_SUB_TAKEOFF, PX4_SUB_LOITER, PX4_SUB_LAND = 2, 3, 6

_PX4_ENCODING = {
    FlightMode.POSCTL: (PX4_MAIN_POSCTL, 0),
    FlightMode.HOLD: (PX4_MAIN_AUTO, PX4_SUB_LOITER),
    FlightMode.TAKEOFF: (PX4_MAIN_AUTO, PX4_SUB_TAKEOFF),
    FlightMode.LAND: (PX4_MAIN_AUTO, PX4_SUB_LAND),
    FlightMode.OFFBOARD: (PX4_MAIN_OFFBOARD, 0),
}

# ArduCopter mode numbers
COPTER_GUIDED, COPTER_LOITER, COPTER_LAND, COPTER_GUIDED_NOGPS = 4, 5, 9, 20
_COPTER_ENCODING = {
    FlightMode.GUIDED: COPTER_GUIDED,
    FlightMode.TAKEOFF: COPTER_GUIDED,  # ArduCopter takes off inside GUIDED
    FlightMode.HOLD: COPTER_LOITER,
    FlightMode.LAND: COPTER_LAND,
    FlightMode.GUIDED_NOGPS: COPTER_GUIDED_NOGPS,
}


def custom_mode(profile: Profile, mode: FlightMode) -> int:
    """HEARTBEAT.custom_mode of ``mode``."""
    if profile is Profile.PX4:
        main, sub = _PX4_ENCODING[mode]
        return (main << 16) | (sub << 24)
    return _COPTER_ENCODING[mode]


def decode_mode(profile: Profile, main_or_number: int, sub: int = 0) -> FlightMode | None:
    """The mode a DO_SET_MODE / SET_MODE asks for, or None if this emulation lacks it."""
    if profile is Profile.PX4:
        for mode, (m, s) in _PX4_ENCODING.items():
            if m == main_or_number and (s == sub or (s == 0 and m != PX4_MAIN_AUTO)):
                return mode
        return None
    for mode, number in _COPTER_ENCODING.items():
        if number == main_or_number and mode is not FlightMode.TAKEOFF:
            return mode
    return None


def decode_px4_custom_mode(value: int) -> tuple[int, int]:
    """(main, sub) from a PX4 custom_mode word."""
    return (value >> 16) & 0xFF, (value >> 24) & 0xFF


def mode_name(profile: Profile, mode: FlightMode) -> str:
    if profile is Profile.PX4:
        return {FlightMode.HOLD: "Hold", FlightMode.POSCTL: "Position",
                FlightMode.TAKEOFF: "Takeoff", FlightMode.LAND: "Land",
                FlightMode.OFFBOARD: "Offboard"}[mode]
    return {FlightMode.GUIDED: "GUIDED", FlightMode.TAKEOFF: "GUIDED (takeoff)",
            FlightMode.HOLD: "LOITER", FlightMode.LAND: "LAND",
            FlightMode.GUIDED_NOGPS: "GUIDED_NOGPS"}[mode]


def modes_of(profile: Profile) -> tuple[FlightMode, ...]:
    if profile is Profile.PX4:
        return tuple(_PX4_ENCODING)
    return tuple(m for m in _COPTER_ENCODING if m is not FlightMode.TAKEOFF)
