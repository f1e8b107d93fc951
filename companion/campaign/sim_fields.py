"""The simulation settings a campaign may fix, sweep or disperse: the fields of
:class:`companion.tools.sim.SimConfig`, each with its type, its valid range and the
``companion sim`` option that sets it (so every run replays as one ``companion sim`` command),
and the composed fields (wind speed and direction, offset and sensor-noise components) that
build one SimConfig field from several numbers.

Units are those of the names: m, m/s, deg, ms, Hz, s; scales are dimensionless.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

from companion.config.files import ConfigError, show_value

THRUST_LAWS = ("paper", "lee", "kar")


@dataclass(frozen=True)
class SimField:
    """One SimConfig field: ``kind`` float, int, bool, str, vec3 or choice; ``low``/``high``
    its range (``low_open``: low itself excluded); ``nullable``: null means "not set" (the
    SimConfig default); ``option``: the companion sim option."""

    name: str
    kind: str
    option: str
    low: float = -math.inf
    high: float = math.inf
    low_open: bool = False
    nullable: bool = False
    unit: str = ""
    choices: tuple[str, ...] = ()

    def range_text(self) -> str:
        low = "(" if self.low_open else "["
        return f"{low}{self.low:g}, {self.high:g}]" + (f" {self.unit}" if self.unit else "")


def _f(name, option, low, high, unit="", low_open=False, nullable=False) -> SimField:
    return SimField(name, "float", option, low, high, low_open, nullable, unit)


# companion sim's options for SimConfig's fields (controller and log_path are not settings)
FIELDS: dict[str, SimField] = {f.name: f for f in (
    _f("duration_s", "--duration", 0.0, 3600.0, "s", low_open=True),
    _f("control_rate_hz", "--control-rate", 0.0, 10000.0, "Hz", low_open=True),
    _f("physics_rate_hz", "--physics-rate", 0.0, 100000.0, "Hz", low_open=True),
    _f("reference_rate_hz", "--reference-rate", 0.0, 10000.0, "Hz", low_open=True,
       nullable=True),
    _f("reference_noise_m", "--reference-noise-m", 0.0, 10.0, "m"),
    _f("reference_jitter", "--reference-jitter", 0.0, 0.9),
    SimField("motor_lag", "bool", "--motor-lag"),
    _f("motor_lag_ms", "--motor-lag-ms", 0.0, 500.0, "ms", nullable=True),
    _f("initial_attitude_error_deg", "--initial-attitude-error-deg", -180.0, 180.0, "deg"),
    SimField("initial_position_offset_m", "vec3", "--initial-position-offset", -1000.0,
             1000.0, unit="m"),
    SimField("wind", "str", "--wind", nullable=True),
    _f("drag", "--drag", 0.0, 100.0, "N/(m/s)", nullable=True),
    _f("mass_scale", "--mass-scale", 0.0, 10.0, low_open=True),
    _f("inertia_scale", "--inertia-scale", 0.0, 10.0, low_open=True),
    _f("latency_ms", "--latency-ms", 0.0, 1000.0, "ms"),
    SimField("sensor_noise", "str", "--sensor-noise", nullable=True),
    SimField("thrust_law", "choice", "--thrust-law", nullable=True, choices=THRUST_LAWS),
    SimField("seed", "int", "--seed", 0.0, 2.0**32 - 1),
)}

# composed fields: each builds one SimConfig field from several numbers (missing parts 0)
COMPOSED: dict[str, tuple[str, SimField]] = {
    f.name: (target, f) for target, f in (
        ("wind", _f("wind_speed_m_s", "", 0.0, 50.0, "m/s")),
        # the direction the wind blows toward, clockwise from north (0: the air moves north)
        ("wind", _f("wind_direction_deg", "", -360.0, 360.0, "deg")),
        ("wind", _f("wind_down_m_s", "", -20.0, 20.0, "m/s")),
        ("wind", _f("gust_m_s", "", 0.0, 50.0, "m/s")),
        ("initial_position_offset_m", _f("initial_offset_north_m", "", -1000.0, 1000.0, "m")),
        ("initial_position_offset_m", _f("initial_offset_east_m", "", -1000.0, 1000.0, "m")),
        ("initial_position_offset_m", _f("initial_offset_down_m", "", -1000.0, 1000.0, "m")),
        ("sensor_noise", _f("sensor_noise_position_m", "", 0.0, 10.0, "m")),
        ("sensor_noise", _f("sensor_noise_velocity_m_s", "", 0.0, 10.0, "m/s")),
        ("sensor_noise", _f("sensor_noise_attitude_rad", "", 0.0, 1.0, "rad")),
        ("sensor_noise", _f("sensor_noise_gyro_rad_s", "", 0.0, 10.0, "rad/s")),
    )}


def field_of(source: str, key: str, name: str) -> SimField:
    """The field ``name`` (a SimConfig field or a composed one), or an error naming the
    campaign file, the key and the fields there are."""
    if name in FIELDS:
        return FIELDS[name]
    if name in COMPOSED:
        return COMPOSED[name][1]
    known = ", ".join([*FIELDS, *COMPOSED])
    raise ConfigError(source, key, f"unknown simulation field {name!r} (known: {known})")


def check_value(source: str, key: str, f: SimField, value: Any) -> Any:
    """``value`` for field ``f``, normalized (floats as float, vectors as tuples), or a
    ConfigError naming the file, the key, the value and what was expected."""
    def bad(expected: str) -> ConfigError:
        return ConfigError(source, key, f"{f.name}: expected {expected}, got "
                           f"{show_value(value)}")

    if value is None:
        if f.nullable:
            return None
        raise bad("a value (null is not allowed here)")
    if f.kind == "bool":
        if not isinstance(value, bool):
            raise bad("true or false")
        return value
    if f.kind == "int":
        if isinstance(value, bool) or not isinstance(value, int) or not \
                f.low <= value <= f.high:
            raise bad(f"an integer in {f.range_text()}")
        return int(value)
    if f.kind == "choice":
        if value not in f.choices:
            raise bad(f"one of {', '.join(f.choices)}")
        return value
    if f.kind == "str":
        if not isinstance(value, str):
            raise bad("a string")
        _check_numbers_text(source, key, f, value)
        return value
    if f.kind == "vec3":
        if not isinstance(value, list | tuple) or len(value) != 3:
            raise bad(f"a list [N, E, D] of three numbers in {f.range_text()}")
        return tuple(_number_in(source, key, f, v) for v in value)
    return _number_in(source, key, f, value)


def _number_in(source: str, key: str, f: SimField, value) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or \
            not math.isfinite(float(value)):
        raise ConfigError(source, key, f"{f.name}: expected a number in {f.range_text()}, "
                          f"got {show_value(value)}")
    x = float(value)
    if x < f.low or x > f.high or (f.low_open and x == f.low):
        raise ConfigError(source, key, f"{f.name}: {x:g} is out of range: expected a value in "
                          f"{f.range_text()}")
    return x


def _check_numbers_text(source: str, key: str, f: SimField, text: str) -> None:
    """wind "N,E,D[,GUST]" (gust >= 0) and sensor_noise "POS,VEL,ATT,GYRO" (each >= 0)."""
    counts, form = ((3, 4), "N,E,D[,GUST] in m/s") if f.name == "wind" else \
        ((4,), "POS,VEL,ATT,GYRO standard deviations")
    try:
        parts = [float(p) for p in text.split(",")]
    except ValueError:
        parts = []
    if len(parts) not in counts or not all(math.isfinite(p) for p in parts):
        raise ConfigError(source, key, f"{f.name}: expected {form}, got {show_value(text)}")
    signed = parts[3:] if f.name == "wind" else parts
    if any(p < 0 for p in signed):
        raise ConfigError(source, key, f"{f.name}: {show_value(text)}: "
                          f"{'the gust' if f.name == 'wind' else 'each sigma'} must be >= 0")


def check_distribution(source: str, key: str, f: SimField, dist) -> None:
    """Every value ``dist`` can draw fits field ``f`` (a normal without clip: all but a
    NORMAL_TAIL_ALLOWED share, the rest clipped to the range when drawn)."""
    from companion.campaign.distributions import NORMAL_TAIL_ALLOWED, Choice, Normal

    if isinstance(dist, Choice):
        for value in dist.values:
            check_value(source, key, f, value)
        return
    if f.kind != "float":
        raise ConfigError(source, key, f"{f.name} takes {f.kind} values: disperse it with "
                          "{choice: [...]}, not " + dist.describe())
    low, high = dist.support()
    if isinstance(dist, Normal) and dist.clip is None:
        tail = dist.tail_beyond(f.low, f.high)
        if tail > NORMAL_TAIL_ALLOWED:
            raise ConfigError(source, key, f"{f.name}: {dist.describe()} draws outside "
                              f"{f.range_text()} with probability {tail:.2g}: add clip: "
                              "[LO, HI] within that range")
        return
    for end in (low, high):
        _number_in(source, key, f, end)


def clip_to_range(f: SimField, value):
    """A drawn number kept within its field's range (only a normal's rare tail needs it)."""
    if f.kind != "float" or not isinstance(value, float):
        return value
    return min(max(value, f.low), f.high)


def compose(values: dict[str, Any]) -> dict[str, Any]:
    """SimConfig keyword values from a run's field values: the composed fields become the
    field they build (``wind`` as "N,E,D,GUST" with an exact decimal round trip, or no wind
    for a calm draw), the rest pass."""
    out = {k: v for k, v in values.items() if k not in COMPOSED}
    parts = {k: v for k, v in values.items() if k in COMPOSED}
    if any(COMPOSED[k][0] == "wind" for k in parts):
        speed = parts.get("wind_speed_m_s", 0.0)
        toward = math.radians(parts.get("wind_direction_deg", 0.0))
        north, east = speed * math.cos(toward), speed * math.sin(toward)
        down, gust = parts.get("wind_down_m_s", 0.0), parts.get("gust_m_s", 0.0)
        if speed or down or gust:  # a calm draw is no wind (and needs no drag)
            out["wind"] = ",".join(repr(float(v)) for v in (north, east, down, gust))
    if any(COMPOSED[k][0] == "initial_position_offset_m" for k in parts):
        out["initial_position_offset_m"] = tuple(
            float(parts.get(f"initial_offset_{axis}_m", 0.0)) for axis in ("north", "east",
                                                                           "down"))
    if any(COMPOSED[k][0] == "sensor_noise" for k in parts):
        names = ("sensor_noise_position_m", "sensor_noise_velocity_m_s",
                 "sensor_noise_attitude_rad", "sensor_noise_gyro_rad_s")
        out["sensor_noise"] = ",".join(repr(float(parts.get(n, 0.0))) for n in names)
    return out


def check_conflicts(source: str, names: list[str]) -> None:
    """A composed field and the field it builds cannot both be given."""
    for name in names:
        if name in COMPOSED and COMPOSED[name][0] in names:
            raise ConfigError(source, name, f"{name} builds {COMPOSED[name][0]}, which is "
                              "given too: give one or the other")
    if len(set(names)) != len(names):
        twice = sorted({n for n in names if names.count(n) > 1})[0]
        raise ConfigError(source, twice, "given twice (under sim:, sweep: or dispersions:): "
                          "a field is fixed, swept or dispersed, once")


def sim_config(values: dict[str, Any], controller: str):
    """The SimConfig of one run: ``values`` (composed SimConfig fields) over its defaults."""
    from companion.control.controller import ControllerKind
    from companion.control.thrust import ThrustLaw
    from companion.tools.sim import SimConfig

    kwargs = dict(values)
    if kwargs.get("thrust_law") is not None:
        kwargs["thrust_law"] = ThrustLaw(kwargs["thrust_law"])
    return SimConfig(controller=ControllerKind(controller), **kwargs)


def _text(value) -> str:
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, tuple):
        return ",".join(repr(float(v)) for v in value)
    return str(value)


def replay_options(config) -> list[str]:
    """The companion sim options that set ``config``'s fields: each one that differs from
    SimConfig's default, and always --duration and --seed (``--opt=value`` for a value that
    starts with a minus sign)."""
    from companion.tools.sim import SimConfig

    default = SimConfig()
    argv: list[str] = []
    for f in FIELDS.values():
        value = getattr(config, f.name)
        if f.name not in ("duration_s", "seed") and value == getattr(default, f.name):
            continue
        if f.kind == "bool":
            if value:
                argv.append(f.option)
            continue
        text = _text(value.value if hasattr(value, "value") else value)
        argv += [f"{f.option}={text}"] if text.startswith("-") else [f.option, text]
    return argv


def settable_fields() -> list[str]:
    """SimConfig's fields a campaign can set (every one but controller and log_path)."""
    from companion.tools.sim import SimConfig

    return [f.name for f in dataclasses.fields(SimConfig) if f.name not in ("controller",
                                                                            "log_path")]
