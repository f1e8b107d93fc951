"""In-process closed-loop simulation: one controller, the physics, a sampled reference.

This is ``companion sim``: the same controller objects the companion flies over MAVLink,
driven here by the SITL's physics in-process, with no link in between. Errors are measured
against the true, noise-free reference (:mod:`companion.records.tracking`).

The SITL's realism (wind, drag, mass and inertia mismatch, sensor noise, latency) is built by
the SITL's own function (``build_realism``, through :mod:`companion.tools.simulator`), with the
SITL's meaning: the controller is built from the vehicle file, the physics flies the true
vehicle; the controller sees the measured state as it was ``latency`` ago (the initial one
until the first arrives) and samples the reference at that state's time, as ``companion run``
does; the metrics and the control log hold the true state.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from companion.config.gains import GainSet
from companion.control.attitude import TimeStepError
from companion.control.controller import ControllerKind, build_controller
from companion.control.linalg3 import Vec3
from companion.control.thrust import ThrustLaw
from companion.records.control_log import ControlLogWriter
from companion.records.tracking import TrackingMetrics
from companion.reference import Trajectory
from companion.reference.sources import reference_source
from companion.tools.simulator import build_realism, physics_on_reference
from companion.vehicle.allocation import ActuatorAllocation
from companion.vehicle.model import VehicleModel

DIVERGED_ERROR_M = 20.0  # a position error beyond this ends the run as diverged


@dataclass
class SimConfig:
    controller: ControllerKind = ControllerKind.PAPER
    thrust_law: ThrustLaw | None = None  # None: the controller's own (gains file / lee)
    duration_s: float = 30.0
    control_rate_hz: float = 250.0
    physics_rate_hz: float = 1000.0
    reference_rate_hz: float | None = None  # None: a new sample every control step
    reference_noise_m: float = 0.0
    reference_jitter: float = 0.0
    motor_lag: bool = False  # the vehicle file's motor_time_constant_s (motor_lag_ms: its own)
    initial_attitude_error_deg: float = 0.0  # a roll about the body x axis
    initial_position_offset_m: Vec3 = (0.0, 0.0, 0.0)
    seed: int = 0  # reference noise and jitter: default_rng(seed); gusts, sensor noise: theirs
    log_path: Path | None = None
    # the SITL's realism options (sitl-vehicle's --wind ... --sensor-noise, the same values)
    wind: str | None = None  # "N,E,D[,GUST]", m/s
    drag: float | None = None  # N/(m/s), None: the vehicle file's
    mass_scale: float = 1.0  # true / file
    inertia_scale: float = 1.0
    motor_lag_ms: float | None = None  # rotor-speed lag time constant; set: the lag is on
    latency_ms: float = 0.0  # of the state the controller sees
    sensor_noise: str | None = None  # "POS,VEL,ATT,GYRO", 1 sigma


@dataclass
class SimResult:
    metrics: dict
    times_s: np.ndarray = field(repr=False)
    pos_error_m: np.ndarray = field(repr=False)
    att_error_deg: np.ndarray = field(repr=False)
    thrust_cmd_N: np.ndarray = field(repr=False)


class _Observer:
    """What the controller sees of the true state: the sensor model's measurement, delayed by
    the latency line (the first measurement until the first delayed one arrives)."""

    def __init__(self, sensor, line):
        self._sensor = sensor
        self._line = line
        self._held = None

    def __call__(self, state):
        seen = state if self._sensor is None else self._sensor.measure(state)
        line = self._line
        if line is None:
            return seen
        line.push(state.t_s, seen)
        ready = line.pop_ready(state.t_s)
        if ready:
            self._held = ready[-1]
        elif self._held is None:
            self._held = seen
        return self._held


def run_simulation(vehicle: VehicleModel, gains: GainSet, trajectory: Trajectory,
                   config: SimConfig) -> SimResult:
    if not config.control_rate_hz > 0 or not config.duration_s > 0:
        raise ValueError("control rate and duration must be positive")
    realism = build_realism(vehicle, wind=config.wind, drag=config.drag,
                            mass_scale=config.mass_scale, inertia_scale=config.inertia_scale,
                            motor_lag_ms=config.motor_lag_ms, latency_ms=config.latency_ms,
                            sensor_noise=config.sensor_noise, seed=config.seed)
    motor_lag = config.motor_lag or config.motor_lag_ms is not None
    dt = 1.0 / config.control_rate_hz
    controller = build_controller(config.controller, vehicle.mass_kg, vehicle.inertia_kg_m2,
                                  gains, dt, config.thrust_law, trajectory.derivatives,
                                  max_thrust_N=vehicle.max_total_thrust_N)
    rng = np.random.default_rng(config.seed)
    # a replayed log keeps its own timing and noise; a built-in is sampled as configured
    reference = reference_source(trajectory, config.reference_rate_hz,
                                 noise_m=config.reference_noise_m,
                                 jitter_fraction=config.reference_jitter, rng=rng)
    physics = physics_on_reference(realism.body, trajectory, config.physics_rate_hz,
                                   motor_lag, config.initial_attitude_error_deg,
                                   config.initial_position_offset_m, realism.physics_wind)
    line = realism.latency_line()
    observe = None  # no realism asked: the loop does nothing more
    if realism.sensor is not None or line is not None:
        observe = _Observer(realism.sensor, line)
    metrics = TrackingMetrics(ActuatorAllocation(vehicle), dt, keep_series=True)
    steps = int(round(config.duration_s * config.control_rate_hz))
    diverged = False
    reason = ""
    log = ControlLogWriter(config.log_path, vehicle=vehicle) if config.log_path else None
    wall_start = time.perf_counter()
    try:
        for _ in range(steps):
            state = physics.vehicle_state()  # the truth: metrics, divergence, log
            t = state.t_s
            seen = state if observe is None else observe(state)
            sample = reference.sample(seen.t_s)
            try:
                cmd = controller.step(seen, sample)
            except (TimeStepError, ValueError, ZeroDivisionError, OverflowError) as exc:
                diverged, reason = True, f"controller failed at t = {t:.3f} s: {exc}"
                break
            truth = trajectory.derivatives(t)
            e, a = metrics.add(t, state, cmd, truth)
            if log is not None:
                log.write(state, sample, cmd, controller.diagnostics, truth, e, a)
            if not (e < DIVERGED_ERROR_M and math.isfinite(cmd.thrust_N)
                    and all(map(math.isfinite, cmd.moment_frd_Nm))):
                diverged, reason = True, f"diverged at t = {t:.3f} s (position error {e:.3g} m)"
                break
            physics.set_wrench(cmd.thrust_N, cmd.moment_frd_Nm)
            physics.advance(dt)
    finally:
        if log is not None:
            log.close()
    wall = time.perf_counter() - wall_start
    figures = metrics.summary()
    summary = {**controller.description, **figures,
               "diverged": diverged or figures["left_error_bound"], "wall_time_s": wall}
    if reason:
        summary["failure"] = reason
    summary.update(controller.guard_counts)
    summary.update(controller.estimates)
    summary.update(realism.summary(), motor_lag=motor_lag, seed=config.seed)
    times, pos_err, att_err, thrust = metrics.arrays()
    return SimResult(summary, times, pos_err, att_err, thrust)
