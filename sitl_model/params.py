"""Parameters of the emulated autopilots, served over the MAVLink PARAM protocol.

Each profile has its own set, named and typed as the real autopilot names them, with the
ranges the emulation honours. Integers go on the wire as PX4 sends them (the int32's bytes in
the float field) or as ArduPilot does (the value as a float).

Hover thrust (PX4 ``MPC_THR_HOVER``, range 0.1-0.8, PX4's default 0.5; ArduCopter
``MOT_THST_HOVER``, range 0.2-0.8, its default 0.35): the SITL reports the value its own
vehicle file implies, ``m g / F_max`` (:func:`param_store`'s ``hover_thrust``; f450: 0.433),
clamped to the range. That is the hover its own position controller feeds forward (Hold,
takeoff, landing), as PX4's feeds MPC_THR_HOVER forward, and the value a tuned vehicle
carries (ArduCopter learns it with MOT_HOVER_LEARN = 2; the SITL does not learn it: it stays
what the file says, or what ``--params`` sets). ``--mass-scale`` is then a change the
autopilot does not know of, as a payload added since it was tuned, for the companion's
hover-thrust estimate to find. The autopilots' defaults would be a value the SITL's own
controllers do not fly; the true (mass-scaled) value would hide the mismatch.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from companion.config.files import ConfigError, load_yaml_mapping
from companion.link.param_encoding import from_wire, to_wire

REAL32 = 9  # MAV_PARAM_TYPE_REAL32
INT32 = 6  # MAV_PARAM_TYPE_INT32


@dataclass(frozen=True)
class ParamSpec:
    name: str
    default: float
    kind: int  # REAL32 or INT32
    minimum: float
    maximum: float
    description: str


def _f(name, default, lo, hi, what):
    return ParamSpec(name, default, REAL32, lo, hi, what)


# PX4 multicopter attitude and rate control, v1.13-v1.16 defaults (the same in all four):
# src/modules/mc_att_control/mc_att_control_params.c, src/modules/mc_rate_control/
# mc_rate_control_params.c, src/modules/sensors/vehicle_angular_velocity/imu_gyro_parameters.c
# (docs/conformance.md, "Flight control" says which were read in which tree)
PX4_FLIGHT_PARAMS = (
    _f("MC_ROLL_P", 6.5, 0.0, 12.0, "roll angle P (1/s)"),
    _f("MC_PITCH_P", 6.5, 0.0, 12.0, "pitch angle P (1/s)"),
    _f("MC_YAW_P", 2.8, 0.0, 5.0, "yaw angle P (1/s)"),
    _f("MC_YAW_WEIGHT", 0.4, 0.0, 1.0, "yaw weight of the attitude error (reduced attitude)"),
    _f("MC_ROLLRATE_MAX", 220.0, 0.0, 1800.0, "roll rate limit (deg/s)"),
    _f("MC_PITCHRATE_MAX", 220.0, 0.0, 1800.0, "pitch rate limit (deg/s)"),
    _f("MC_YAWRATE_MAX", 200.0, 0.0, 1800.0, "yaw rate limit (deg/s)"),
    _f("MC_ROLLRATE_P", 0.15, 0.01, 0.5, "roll rate P (normalized torque per rad/s)"),
    _f("MC_ROLLRATE_I", 0.2, 0.0, 10.0, "roll rate I"),
    _f("MC_RR_INT_LIM", 0.3, 0.0, 1.0, "roll rate integrator limit (normalized torque)"),
    _f("MC_ROLLRATE_D", 0.003, 0.0, 0.01, "roll rate D"),
    _f("MC_ROLLRATE_FF", 0.0, 0.0, 1.0, "roll rate feed-forward"),
    _f("MC_ROLLRATE_K", 1.0, 0.01, 5.0, "roll rate controller gain (scales P, I, D)"),
    _f("MC_PITCHRATE_P", 0.15, 0.01, 0.6, "pitch rate P (normalized torque per rad/s)"),
    _f("MC_PITCHRATE_I", 0.2, 0.0, 10.0, "pitch rate I"),
    _f("MC_PR_INT_LIM", 0.3, 0.0, 1.0, "pitch rate integrator limit (normalized torque)"),
    _f("MC_PITCHRATE_D", 0.003, 0.0, 0.01, "pitch rate D"),
    _f("MC_PITCHRATE_FF", 0.0, 0.0, 1.0, "pitch rate feed-forward"),
    _f("MC_PITCHRATE_K", 1.0, 0.01, 5.0, "pitch rate controller gain (scales P, I, D)"),
    _f("MC_YAWRATE_P", 0.2, 0.0, 0.6, "yaw rate P (normalized torque per rad/s)"),
    _f("MC_YAWRATE_I", 0.1, 0.0, 10.0, "yaw rate I"),
    _f("MC_YR_INT_LIM", 0.3, 0.0, 1.0, "yaw rate integrator limit (normalized torque)"),
    _f("MC_YAWRATE_D", 0.0, 0.0, 0.01, "yaw rate D"),
    _f("MC_YAWRATE_FF", 0.0, 0.0, 1.0, "yaw rate feed-forward"),
    _f("MC_YAWRATE_K", 1.0, 0.01, 5.0, "yaw rate controller gain (scales P, I, D)"),
    _f("IMU_GYRO_CUTOFF", 40.0, 0.0, 1000.0, "gyro low-pass for the controllers (Hz, 0 off)"),
    _f("IMU_DGYRO_CUTOFF", 20.0, 0.0, 1000.0, "D-term (angular acceleration) low-pass (Hz)"),
)

# ArduCopter AC_AttitudeControl / AC_AttitudeControl_Multi defaults (4.3-4.6):
# libraries/AC_AttitudeControl/AC_AttitudeControl.cpp (var_info), AC_AttitudeControl_Multi.h
ARDUCOPTER_FLIGHT_PARAMS = (
    _f("ATC_ANG_RLL_P", 4.5, 0.0, 12.0, "roll angle P (1/s)"),
    _f("ATC_ANG_PIT_P", 4.5, 0.0, 12.0, "pitch angle P (1/s)"),
    _f("ATC_ANG_YAW_P", 4.5, 0.0, 12.0, "yaw angle P (1/s)"),
    _f("ATC_INPUT_TC", 0.15, 0.0, 1.0, "attitude input time constant (s)"),
    _f("ATC_ACCEL_R_MAX", 110000.0, 0.0, 180000.0, "roll acceleration limit (cdeg/s/s, 0 off)"),
    _f("ATC_ACCEL_P_MAX", 110000.0, 0.0, 180000.0, "pitch acceleration limit (cdeg/s/s)"),
    _f("ATC_ACCEL_Y_MAX", 27000.0, 0.0, 72000.0, "yaw acceleration limit (cdeg/s/s)"),
    _f("ATC_RATE_R_MAX", 0.0, 0.0, 1080.0, "roll rate limit (deg/s, 0 off)"),
    _f("ATC_RATE_P_MAX", 0.0, 0.0, 1080.0, "pitch rate limit (deg/s, 0 off)"),
    _f("ATC_RATE_Y_MAX", 0.0, 0.0, 1080.0, "yaw rate limit (deg/s, 0 off)"),
    ParamSpec("ATC_RATE_FF_ENAB", 1, INT32, 0, 1, "rate feed-forward and input shaping on"),
    _f("INS_GYRO_FILTER", 20.0, 0.0, 256.0, "gyro low-pass for the rate loop (Hz, 0 off)"),
    *(spec for axis, (p, i, d, flt_t, flt_e, flt_d) in (
        ("RLL", (0.135, 0.135, 0.0036, 20.0, 0.0, 20.0)),
        ("PIT", (0.135, 0.135, 0.0036, 20.0, 0.0, 20.0)),
        ("YAW", (0.18, 0.018, 0.0, 20.0, 2.5, 0.0)))
      for spec in (
        _f(f"ATC_RAT_{axis}_P", p, 0.0, 2.0, f"{axis} rate P (motor input per rad/s)"),
        _f(f"ATC_RAT_{axis}_I", i, 0.0, 2.0, f"{axis} rate I"),
        _f(f"ATC_RAT_{axis}_D", d, 0.0, 0.1, f"{axis} rate D"),
        _f(f"ATC_RAT_{axis}_FF", 0.0, 0.0, 0.5, f"{axis} rate feed-forward"),
        _f(f"ATC_RAT_{axis}_IMAX", 0.5, 0.0, 1.0, f"{axis} rate integrator limit"),
        _f(f"ATC_RAT_{axis}_FLTT", flt_t, 0.0, 100.0, f"{axis} rate target filter (Hz)"),
        _f(f"ATC_RAT_{axis}_FLTE", flt_e, 0.0, 100.0, f"{axis} rate error filter (Hz)"),
        _f(f"ATC_RAT_{axis}_FLTD", flt_d, 0.0, 100.0, f"{axis} rate D-term filter (Hz)"))),
    _f("WPNAV_SPEED_UP", 250.0, 10.0, 1000.0,
       "climb speed (cm/s): SET_ATTITUDE_TARGET thrust above 0.5 as a climb rate"),
    _f("WPNAV_SPEED_DN", 150.0, 10.0, 500.0,
       "descent speed (cm/s): SET_ATTITUDE_TARGET thrust below 0.5 as a descent rate"),
)

PX4_PARAMS = (
    ParamSpec("COM_OF_LOSS_T", 1.0, REAL32, 0.0, 60.0,
              "offboard setpoints lost for this long (s): failsafe"),
    ParamSpec("COM_OBL_RC_ACT", 5, INT32, 0, 5,
              "offboard-loss action: 4 land, 5 hold (0-3 behave as hold here)"),
    ParamSpec("MIS_TAKEOFF_ALT", 2.5, REAL32, 0.5, 100.0, "takeoff altitude above home (m)"),
    ParamSpec("COM_DISARM_LAND", 2.0, REAL32, -1.0, 20.0,
              "disarm this long after landing (s); negative: never"),
    ParamSpec("COM_DISARM_PRFLT", 10.0, REAL32, -1.0, 20.0,
              "disarm this long after arming without taking off (s); negative: never"),
    ParamSpec("MPC_LAND_SPEED", 0.7, REAL32, 0.2, 3.0, "landing descent speed (m/s)"),
    ParamSpec("MPC_TKO_SPEED", 1.5, REAL32, 0.2, 5.0, "takeoff climb speed (m/s)"),
    ParamSpec("MAV_SYS_ID", 1, INT32, 1, 254, "system id (read only here)"),
    *PX4_FLIGHT_PARAMS,
)

ARDUPILOT_PARAMS = (
    ParamSpec("GUID_OPTIONS", 0, INT32, 0, 4095,
              "guided options; bit 3 (8): SET_ATTITUDE_TARGET thrust is thrust, not climb rate"),
    ParamSpec("GUID_TIMEOUT", 3.0, REAL32, 0.1, 5.0,
              "attitude targets older than this (s): hold level with zero climb"),
    ParamSpec("PILOT_TKOFF_ALT", 250.0, REAL32, 0.0, 1000.0, "takeoff altitude (cm)"),
    ParamSpec("LAND_SPEED", 50.0, REAL32, 30.0, 200.0, "final landing speed (cm/s)"),
    ParamSpec("DISARM_DELAY", 10, INT32, 0, 127, "disarm this long after landing (s)"),
    ParamSpec("PILOT_SPEED_UP", 250.0, REAL32, 50.0, 500.0,
              "maximum climb rate (cm/s): the climb-rate range of guided attitude thrust"),
    ParamSpec("SYSID_THISMAV", 1, INT32, 1, 255, "system id (read only here)"),
    *ARDUCOPTER_FLIGHT_PARAMS,
)


class ParamStore:
    """Named, typed, range-checked parameters of one profile."""

    def __init__(self, specs, int_bytewise: bool):
        self.specs = {s.name: s for s in specs}
        self.order = [s.name for s in specs]
        self.values = {s.name: float(s.default) for s in specs}
        self.int_bytewise = int_bytewise
        self.revision = 0  # counts changes: controllers reload their gains when it moves

    def __getitem__(self, name: str) -> float:
        return self.values[name]

    def set(self, name: str, value: float) -> str | None:
        """Set a parameter; returns None, or why it was refused."""
        spec = self.specs.get(name)
        if spec is None:
            return f"unknown parameter {name}"
        if not math.isfinite(value) or not spec.minimum <= value <= spec.maximum:
            return f"{name} = {value} outside [{spec.minimum:g}, {spec.maximum:g}]"
        self.values[name] = float(round(value)) if spec.kind == INT32 else float(value)
        self.revision += 1
        return None

    def wire_value(self, name: str) -> float:
        """The float that goes in PARAM_VALUE.param_value for this parameter."""
        return to_wire(self.values[name], self.specs[name].kind, self.int_bytewise)

    def from_wire(self, name: str, wire: float, kind: int) -> float:
        return from_wire(wire, kind, self.int_bytewise)

    def load_file(self, path: str | Path) -> None:
        """Overrides from a YAML file of ``NAME: value``; errors name the file and field."""
        data = load_yaml_mapping(Path(path))
        for name, value in data.items():
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ConfigError(str(path), str(name), f"expected a number, got {value!r}")
            why = self.set(str(name), float(value))
            if why:
                known = ", ".join(self.order)
                raise ConfigError(str(path), str(name), f"{why} (parameters: {known})")


PX4_HOVER = ("MPC_THR_HOVER", 0.5, 0.1, 0.8)  # name, the autopilot's default, range
ARDUCOPTER_HOVER = ("MOT_THST_HOVER", 0.35, 0.2, 0.8)


def hover_spec(profile: str, hover_thrust: float | None = None) -> ParamSpec:
    """The profile's hover-thrust parameter (module docstring), default ``hover_thrust``
    clamped to its range (None: the autopilot's own default)."""
    name, default, lo, hi = PX4_HOVER if profile == "px4" else ARDUCOPTER_HOVER
    value = default if hover_thrust is None else min(max(float(hover_thrust), lo), hi)
    return ParamSpec(name, value, REAL32, lo, hi,
                     "hover thrust (normalized collective): the vehicle file's m g / F_max")


def param_store(profile: str, hover_thrust: float | None = None) -> ParamStore:
    """The profile's parameters; ``hover_thrust``: the vehicle file's ``m g / F_max``, the
    hover parameter's value (None: the autopilot's default)."""
    hover = hover_spec(profile, hover_thrust)
    if profile == "px4":
        return ParamStore((*PX4_PARAMS, hover), int_bytewise=True)
    return ParamStore((*ARDUPILOT_PARAMS, hover), int_bytewise=False)
