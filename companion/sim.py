"""In-process closed-loop simulation: one controller, the physics, a sampled reference.

This is ``companion sim``: the same controller objects the companion flies over MAVLink,
driven here by the SITL's physics in-process, with no link in between. Errors are always
measured against the true, noise-free reference.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from .control import so3
from .control.attitude import TimeStepError
from .control.lee import LeeController, make_derivative_source
from .control.linalg3 import Vec3, mat_mul
from .control.paper_controller import PaperController
from .control.thrust import ThrustLaw
from .control.types import ReferenceSample
from .control_log import ControlLogWriter
from .gains_file import GainSet
from .reference import Trajectory
from .reference.sources import reference_source

CONTROLLERS = ("paper", "lee-exact", "lee-fd", "lee-fd-lpf", "lee-kf")
_LEE_SOURCES = {"lee-exact": "exact", "lee-fd": "fd", "lee-fd-lpf": "fd-lpf", "lee-kf": "kf"}
SETTLE_TIME_S = 5.0  # rms/max "after the transient" metrics use t >= this
DIVERGED_ERROR_M = 20.0  # a position error beyond this ends the run as diverged


@dataclass
class SimConfig:
    controller: str = "paper"
    thrust_law: ThrustLaw | None = None  # None: the controller's own (gains file / lee)
    duration_s: float = 30.0
    control_rate_hz: float = 250.0
    physics_rate_hz: float = 1000.0
    reference_rate_hz: float | None = None  # None: a new sample every control step
    reference_noise_m: float = 0.0
    reference_jitter: float = 0.0
    motor_lag: bool = False
    initial_attitude_error_deg: float = 0.0  # a roll about the body x axis
    initial_position_offset_m: Vec3 = (0.0, 0.0, 0.0)
    seed: int = 0
    log_path: Path | None = None


@dataclass
class SimResult:
    metrics: dict
    times_s: np.ndarray = field(repr=False)
    pos_error_m: np.ndarray = field(repr=False)
    att_error_deg: np.ndarray = field(repr=False)
    thrust_cmd_N: np.ndarray = field(repr=False)


def build_controller(name: str, vehicle, gains: GainSet, trajectory: Trajectory,
                     thrust_law: ThrustLaw | None, control_period_s: float):
    """The controller ``name`` (one of CONTROLLERS) for ``vehicle`` with ``gains``."""
    if name == "paper":
        paper = gains.paper
        if thrust_law is not None and thrust_law is not paper.thrust_law:
            paper = replace(paper, thrust_law=thrust_law)
        return PaperController(vehicle.mass_kg, vehicle.inertia_kg_m2, paper, control_period_s)
    if name in _LEE_SOURCES:
        source = make_derivative_source(_LEE_SOURCES[name], gains.lee, trajectory.derivatives)
        return LeeController(vehicle.mass_kg, vehicle.inertia_kg_m2, gains.lee, source,
                             thrust_law or ThrustLaw.LEE, name=name)
    raise ValueError(f"unknown controller {name!r} (one of {', '.join(CONTROLLERS)})")


def run_simulation(vehicle, gains: GainSet, trajectory: Trajectory, config: SimConfig
                   ) -> SimResult:
    from sitl_model.physics import MultirotorPhysics, RigidBodyState

    if not config.control_rate_hz > 0 or not config.duration_s > 0:
        raise ValueError("control rate and duration must be positive")
    dt = 1.0 / config.control_rate_hz
    controller = build_controller(config.controller, vehicle, gains, trajectory,
                                  config.thrust_law, dt)
    rng = np.random.default_rng(config.seed)
    # a replayed log keeps its own timing and noise; a built-in is sampled as configured
    reference = reference_source(trajectory, config.reference_rate_hz,
                                 noise_m=config.reference_noise_m,
                                 jitter_fraction=config.reference_jitter, rng=rng)

    # The vehicle starts on the reference, moving with it (as tracking studies start), level
    # but for the requested attitude error, at hover thrust.
    start_pos, start_yaw = trajectory.start_pose()
    start_vel = trajectory.derivatives(0.0).vel_ned_m_s
    r0 = mat_mul(so3.euler_to_rotation(0.0, 0.0, start_yaw),
                 so3.exp((math.radians(config.initial_attitude_error_deg), 0.0, 0.0)))
    offset = config.initial_position_offset_m
    physics = MultirotorPhysics(
        vehicle, physics_rate_hz=config.physics_rate_hz, motor_lag=config.motor_lag,
        initial_state=RigidBodyState(
            pos_ned_m=(start_pos[0] + offset[0], start_pos[1] + offset[1],
                       start_pos[2] + offset[2]),
            vel_ned_m_s=start_vel,
            R_body_to_ned=r0,
            rotor_thrusts_N=vehicle.hover_thrust_per_rotor_N))

    steps = int(round(config.duration_s * config.control_rate_hz))
    times = np.empty(steps)
    pos_err = np.empty(steps)
    att_err = np.empty(steps)
    thrust = np.empty(steps)
    max_ortho = 0.0
    diverged = False
    reason = ""
    log = ControlLogWriter(config.log_path) if config.log_path else None
    wall_start = time.perf_counter()
    n = 0  # rows filled
    try:
        for k in range(steps):
            state = physics.vehicle_state()
            t = state.t_s
            sample: ReferenceSample = reference.sample(t)
            try:
                cmd = controller.step(state, sample)
            except (TimeStepError, ValueError, ZeroDivisionError, OverflowError) as exc:
                diverged, reason = True, f"controller failed at t = {t:.3f} s: {exc}"
                break
            truth = trajectory.derivatives(t)
            tp = truth.pos_ned_m
            x = state.pos_ned_m
            e = math.sqrt((x[0] - tp[0]) ** 2 + (x[1] - tp[1]) ** 2 + (x[2] - tp[2]) ** 2)
            a = math.degrees(so3.rotation_angle(state.R_body_to_ned, cmd.R_d))
            times[k], pos_err[k], att_err[k], thrust[k] = t, e, a, cmd.thrust_N
            n = k + 1
            if k % 25 == 0:
                max_ortho = max(max_ortho, so3.orthonormality_error(cmd.R_d))
            if log is not None:
                log.write(state, sample, cmd, controller.diagnostics, truth, e, a)
            if not (e < DIVERGED_ERROR_M and math.isfinite(cmd.thrust_N)
                    and all(math.isfinite(c) for c in cmd.moment_frd_Nm)):
                diverged, reason = True, f"diverged at t = {t:.3f} s (position error {e:.3g} m)"
                break
            physics.set_wrench(cmd.thrust_N, cmd.moment_frd_Nm)
            physics.advance(dt)
    finally:
        if log is not None:
            log.close()
    wall = time.perf_counter() - wall_start
    times, pos_err, att_err, thrust = times[:n], pos_err[:n], att_err[:n], thrust[:n]
    late = times >= SETTLE_TIME_S
    description = getattr(controller, "description", {"controller": controller.name})
    metrics = {
        **description,
        "controller": controller.name,
        "rms_position_error_m": _rms(pos_err[late]),
        "max_position_error_m": float(pos_err[late].max()) if late.any() else math.nan,
        "rms_position_error_all_m": _rms(pos_err),
        "rms_attitude_error_deg": _rms(att_err),
        "min_thrust_cmd_N": float(thrust.min()) if n else math.nan,
        "max_thrust_cmd_N": float(thrust.max()) if n else math.nan,
        "max_rd_orthonormality_error": max_ortho,
        "diverged": diverged,
        "control_steps": int(n),
        "sim_time_s": float(n * dt),
        "wall_time_s": wall,
    }
    if reason:
        metrics["failure"] = reason
    metrics.update(getattr(controller, "guard_counts", {}))
    return SimResult(metrics, times, pos_err, att_err, thrust)


def _rms(values: np.ndarray) -> float:
    return float(np.sqrt(np.mean(values**2))) if values.size else math.nan
