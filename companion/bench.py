"""Benchmarks behind ``companion bench control`` (figures, not tests)."""

from __future__ import annotations

import statistics
import time


def bench_control(steps: int = 5000, sim_duration_s: float = 30.0) -> dict:
    """Median time of one control step of each controller, flying figure8 closed loop on the
    F450 at 250 Hz, and the real-time factor of ``companion sim`` on figure8
    (``sim_duration_s`` long)."""
    from sitl_model.physics import MultirotorPhysics, RigidBodyState
    from sitl_model.vehicle import load_vehicle

    from .gains_file import load_gains
    from .reference import SampledReference, load_trajectory
    from .sim import CONTROLLERS, SimConfig, build_controller, run_simulation

    vehicle = load_vehicle("f450")
    gains = load_gains("default")
    trajectory = load_trajectory("figure8")
    figures: dict[str, float] = {}
    dt = 1.0 / 250.0
    for name in CONTROLLERS:
        controller = build_controller(name, vehicle, gains, trajectory, None, dt)
        reference = SampledReference(trajectory, None, start_time_s=0.0)
        pos, _ = trajectory.start_pose()
        physics = MultirotorPhysics(vehicle, motor_lag=False, initial_state=RigidBodyState(
            pos_ned_m=pos, vel_ned_m_s=trajectory.derivatives(0.0).vel_ned_m_s,
            rotor_thrusts_N=vehicle.hover_thrust_per_rotor_N))
        times = []
        clock = time.perf_counter
        for _ in range(steps):
            state = physics.vehicle_state()
            sample = reference.sample(state.t_s)
            t0 = clock()
            cmd = controller.step(state, sample)
            times.append(clock() - t0)
            physics.set_wrench(cmd.thrust_N, cmd.moment_frd_Nm)
            physics.advance(dt)
        key = name.replace("-", "_")
        figures[f"{key}_step_us_median"] = statistics.median(times) * 1e6
        figures[f"{key}_step_us_p99"] = sorted(times)[int(0.99 * len(times))] * 1e6
    result = run_simulation(vehicle, gains, trajectory, SimConfig(duration_s=sim_duration_s))
    figures["sim_realtime_factor"] = result.metrics["sim_time_s"] / result.metrics["wall_time_s"]
    return figures
