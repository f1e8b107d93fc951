"""What the realism options of ``sitl-vehicle`` and ``companion sim`` build, once:
:func:`build_realism`, a :class:`Realism`, from the models of :mod:`sitl_model.realism`
(companion sim reaches it through ``companion/tools/simulator.py``). The options themselves
are defined and read in :mod:`companion.config.arguments` (``add_realism_arguments``,
``realism_options``), so the companion's command line never loads the simulator.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from companion.config.files import ConfigError
from companion.control.linalg3 import ZERO3, Vec3
from companion.vehicle import VehicleModel
from sitl_model.realism import (
    LatencyLine,
    SensorModel,
    WindModel,
    parse_sensor_noise,
    parse_wind,
    perturbed_vehicle,
)

# --- the realism options of sitl-vehicle and companion sim ----------------------------------

MAX_LATENCY_MS = 1000.0
MAX_MOTOR_LAG_MS = 500.0
WIND_SEED_STREAM = 2  # wind gusts draw from default_rng([seed, 2])
SENSOR_SEED_STREAM = 1  # sensor noise from default_rng([seed, 1])
# (companion sim's reference noise and jitter keep default_rng(seed): three separate streams)


@dataclasses.dataclass(frozen=True)
class Realism:
    """What one flight's realism options built (:func:`build_realism`). The models keep state
    (the gust, the noise streams): build one per flight.

    vehicle : the vehicle file's model, what the controller (companion) is built from.
    body : the vehicle the physics flies (``vehicle`` itself unless a scale, --drag or
        --motor-lag-ms changed it).
    wind : the wind model, or None (no wind).
    sensor : the model of the published state, or None (the true state is published).
    latency_ms : transport latency of the state (vehicle time, ms; ``latency_s`` in s).
    motor_lag_ms : the flown rotors' speed-lag time constant when --motor-lag-ms set it (the
        lag is then on), else None (each command's own --motor-lag default).
    wind_ned_m_s, gust_m_s, mass_scale, inertia_scale, sensor_noise : as asked (the noise as
        :func:`parse_sensor_noise` reads it, None for none), for a summary.
    """

    vehicle: VehicleModel
    body: VehicleModel
    wind: WindModel | None
    sensor: SensorModel | None
    latency_ms: float = 0.0
    wind_ned_m_s: Vec3 = ZERO3
    gust_m_s: float = 0.0
    mass_scale: float = 1.0
    inertia_scale: float = 1.0
    sensor_noise: dict[str, float] | None = None
    motor_lag_ms: float | None = None

    @property
    def latency_s(self) -> float:
        return self.latency_ms / 1000.0

    @property
    def true_vehicle(self) -> VehicleModel | None:
        """The flown vehicle when it differs from the file's, else None (SitlVehicle's)."""
        return None if self.body is self.vehicle else self.body

    @property
    def physics_wind(self) -> Vec3 | WindModel:
        """The physics' ``wind_ned_m_s``: the model when it gusts, its mean otherwise (the same
        wind, with no call per physics step)."""
        if self.wind is None:
            return ZERO3
        return self.wind if self.gust_m_s > 0.0 else self.wind.mean_ned_m_s

    def latency_line(self) -> LatencyLine | None:
        """A new delay line of ``latency_s``, or None when there is no latency."""
        return LatencyLine(self.latency_s) if self.latency_s > 0.0 else None

    def summary(self) -> dict[str, Any]:
        """What was flown, by the options' names and units (enough to fly it again)."""
        return {"wind_ned_m_s": list(self.wind_ned_m_s), "gust_m_s": self.gust_m_s,
                "drag_N_per_m_s": self.body.drag_coefficient_N_per_m_s,
                "mass_scale": self.mass_scale, "inertia_scale": self.inertia_scale,
                "motor_lag_ms": self.motor_lag_ms, "latency_ms": self.latency_ms,
                "sensor_noise": dict(self.sensor_noise) if self.sensor_noise else None}


def _positive_scale(flag: str, value: float) -> float:
    v = float(value)
    if not (math.isfinite(v) and v > 0.0):
        raise ValueError(f"{flag} must be a finite number > 0, got {value}")
    return v


def build_realism(
    vehicle: VehicleModel,
    *,
    wind: str | None = None,
    drag: float | None = None,
    mass_scale: float = 1.0,
    inertia_scale: float = 1.0,
    motor_lag_ms: float | None = None,
    latency_ms: float = 0.0,
    sensor_noise: str | None = None,
    seed: int = 0,
) -> Realism:
    """The realism of one flight of ``vehicle`` (the file's) from the options' values (the
    command-line texts for ``wind``, ``N,E,D[,GUST]`` m/s, and ``sensor_noise``,
    ``POS,VEL,ATT,GYRO``). Checks every value and raises ValueError naming the option and its
    range (also for a scaled vehicle the vehicle's own checks refuse, e.g. one too heavy to
    hover).

    The flown body has its mass and inertia scaled (:func:`perturbed_vehicle`) and ``drag``
    (N/(m/s)) replacing the file's drag coefficient; wind acts through that drag, so wind with
    none is refused; ``motor_lag_ms`` replaces the file's motor time constant. Gusts draw
    from ``default_rng([seed, 2])``, sensor noise from ``default_rng([seed, 1])``: adding
    one never changes the other's draws.
    """
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"--seed must be an integer >= 0, got {seed!r}")
    lat = float(latency_ms)
    if not 0.0 <= lat <= MAX_LATENCY_MS:
        raise ValueError(f"--latency-ms must be in [0, {MAX_LATENCY_MS:g}], got {latency_ms}")
    mass_scale = _positive_scale("--mass-scale", mass_scale)
    inertia_scale = _positive_scale("--inertia-scale", inertia_scale)
    if drag is not None and not (math.isfinite(drag) and drag >= 0.0):
        raise ValueError(f"--drag must be a finite number >= 0 N/(m/s), got {drag}")
    if motor_lag_ms is not None:
        motor_lag_ms = float(motor_lag_ms)
        if not 0.0 <= motor_lag_ms <= MAX_MOTOR_LAG_MS:
            raise ValueError(f"--motor-lag-ms must be in [0, {MAX_MOTOR_LAG_MS:g}] ms, "
                             f"got {motor_lag_ms:g}")
    wind_kw = parse_wind(wind) if wind else None
    noise_kw = parse_sensor_noise(sensor_noise) if sensor_noise else None
    body = vehicle
    if mass_scale != 1.0 or inertia_scale != 1.0:
        try:
            body = perturbed_vehicle(vehicle, mass_scale, inertia_scale)
        except ConfigError as exc:  # e.g. too heavy to hover: name the options that did it
            raise ValueError(f"--mass-scale {mass_scale:g} --inertia-scale {inertia_scale:g}: "
                             f"the flown {vehicle.name} would be refused: {exc}") from None
    if drag is not None:
        body = dataclasses.replace(body, drag_coefficient_N_per_m_s=float(drag))
    if motor_lag_ms is not None:
        body = dataclasses.replace(body, motor_time_constant_s=motor_lag_ms / 1000.0)
    if wind_kw is not None and body.drag_coefficient_N_per_m_s == 0.0:
        raise ValueError(f"--wind acts through drag, and {vehicle.name} has "
                         "drag_coefficient_N_per_m_s 0 (the paper's model): add --drag, e.g. "
                         "--drag 0.3, or use a vehicle file with drag")
    wind_model = None
    if wind_kw is not None:
        wind_model = WindModel(np.random.default_rng([seed, WIND_SEED_STREAM]), **wind_kw)
    sensor = None
    if noise_kw is not None:
        sensor = SensorModel(np.random.default_rng([seed, SENSOR_SEED_STREAM]), **noise_kw)
    return Realism(
        vehicle=vehicle, body=body, wind=wind_model, sensor=sensor, latency_ms=lat,
        wind_ned_m_s=wind_kw["mean_ned_m_s"] if wind_kw else ZERO3,
        gust_m_s=wind_kw["gust_m_s"] if wind_kw else 0.0,
        mass_scale=mass_scale, inertia_scale=inertia_scale, sensor_noise=noise_kw,
        motor_lag_ms=motor_lag_ms)
