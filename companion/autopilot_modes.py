"""PX4 and ArduCopter flight modes as HEARTBEAT.custom_mode carries them: names for people,
and the one mode each autopilot takes external setpoints in. Pure."""

from __future__ import annotations

PX4_OFFBOARD = 6  # main mode
PX4_AUTO, PX4_LOITER, PX4_LAND = 4, 3, 6  # main mode AUTO, its sub-modes
COPTER_GUIDED, COPTER_LOITER, COPTER_LAND = 4, 5, 9

_PX4_MAIN = {1: "Manual", 2: "Altitude", 3: "Position", 5: "Acro", 6: "Offboard",
             7: "Stabilized"}
_PX4_AUTO = {1: "Ready", 2: "Takeoff", 3: "Hold", 4: "Mission", 5: "Return", 6: "Land"}
_COPTER = {0: "STABILIZE", 2: "ALT_HOLD", 4: "GUIDED", 5: "LOITER", 6: "RTL", 9: "LAND",
           20: "GUIDED_NOGPS"}


def px4_custom_mode(main: int, sub: int = 0) -> int:
    return (main << 16) | (sub << 24)


def mode_name(kind: str, custom_mode: int) -> str:
    """'Hold', 'Offboard', 'GUIDED', ... for an autopilot kind ('px4' or 'ardupilot')."""
    if kind == "px4":
        main, sub = (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF
        if main == PX4_AUTO:
            return _PX4_AUTO.get(sub, f"Auto {sub}")
        return _PX4_MAIN.get(main, f"mode {main}")
    return _COPTER.get(custom_mode, f"mode {custom_mode}")


def control_mode_name(kind: str) -> str:
    """The mode in which the autopilot flies external setpoints."""
    return "OFFBOARD" if kind == "px4" else "GUIDED"


def in_control_mode(kind: str, custom_mode: int) -> bool:
    if kind == "px4":
        return (custom_mode >> 16) & 0xFF == PX4_OFFBOARD
    return custom_mode == COPTER_GUIDED
