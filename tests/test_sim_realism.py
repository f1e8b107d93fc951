"""companion sim flies the SITL's realism (wind through drag, mass and inertia mismatch, sensor
noise, latency) built by the SITL's own function, from the same options with the same checks:
the controller keeps the vehicle file's model, the physics flies the true vehicle, the
controller sees the measured, delayed state, and the metrics stay against the truth."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

import companion.tools.sim as sim_module
from companion.cli.main import main as companion_main
from companion.cli.parser import build_parser as companion_parser
from companion.config.arguments import realism_options
from companion.config.gains import load_gains
from companion.control.controller import build_controller
from companion.control.types import ReferenceSample, VehicleState
from companion.reference import load_trajectory
from companion.tools.sim import SimConfig, run_simulation
from companion.tools.simulator import build_realism
from companion.vehicle import load_vehicle
from sitl_model.cli import _build as sitl_build
from sitl_model.cli import build_parser as sitl_parser
from sitl_model.cli import main as sitl_main

F450 = load_vehicle("f450")
GAINS = load_gains("default")
DT = 1.0 / 250.0
IDENTITY = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
REALISM_FLAGS = ("--wind", "--drag", "--mass-scale", "--inertia-scale", "--latency-ms",
                 "--sensor-noise")


class _Recording:
    """A controller that records what it is given and what it answers."""

    def __init__(self, inner, steps: list):
        self._inner = inner
        self._steps = steps

    def step(self, state, sample):
        cmd = self._inner.step(state, sample)
        self._steps.append((state, sample, cmd))
        return cmd

    def __getattr__(self, name):
        return getattr(self._inner, name)


def fly(monkeypatch, reference: str = "hover", **options):
    """One run_simulation with the controller's inputs, the true states and the vehicles the
    controller and the physics were built from recorded."""
    seen, truth, built = [], [], {}
    make_controller, make_physics = sim_module.build_controller, sim_module.physics_on_reference

    def controller(kind, mass_kg, inertia, *rest, **options):
        built["controller"] = (mass_kg, inertia)
        return _Recording(make_controller(kind, mass_kg, inertia, *rest, **options), seen)

    def physics(vehicle, *rest):
        built["body"] = vehicle
        p = make_physics(vehicle, *rest)
        read = p.vehicle_state

        def vehicle_state():
            state = read()
            truth.append(state)
            return state

        p.vehicle_state = vehicle_state
        return p

    monkeypatch.setattr(sim_module, "build_controller", controller)
    monkeypatch.setattr(sim_module, "physics_on_reference", physics)
    trajectory = load_trajectory(reference)
    result = run_simulation(F450, GAINS, trajectory, SimConfig(**options))
    return result, seen, truth, built, trajectory


def _static_thrust_vector(offset_m: tuple[float, float, float], seconds: float = 8.0):
    """The paper controller's f_d (N, NED) for a vehicle held still and level at
    ``offset_m`` from a hover reference at the origin, once its filters have settled."""
    c = build_controller("paper", F450.mass_kg, F450.inertia_kg_m2, GAINS, DT)
    for k in range(int(seconds / DT)):
        t = k * DT
        cmd = c.step(VehicleState(t, offset_m, (0.0, 0.0, 0.0), IDENTITY, (0.0, 0.0, 0.0)),
                     ReferenceSample(t, (0.0, 0.0, 0.0), 0.0, k == 0))
    return cmd.thrust_vector_ned_N


# --- one definition, one builder ------------------------------------------------------------

def test_both_commands_define_the_realism_options_alike():
    def actions(parser):
        return {a.option_strings[0]: a for a in parser._actions
                if a.option_strings and a.option_strings[0] in REALISM_FLAGS}

    sitl = actions(sitl_parser())
    sim_parser = companion_parser()._subparsers._group_actions[0].choices["sim"]
    sim = actions(sim_parser)
    assert sorted(sitl) == sorted(sim) == sorted(REALISM_FLAGS)
    for flag in REALISM_FLAGS:
        a, b = sitl[flag], sim[flag]
        assert (a.dest, a.default, a.type, a.metavar, a.help) == \
            (b.dest, b.default, b.type, b.metavar, b.help), flag


def test_the_same_options_build_the_same_wind_in_the_sitl_and_the_sim():
    argv = ["--wind", "2,-1,0.5,0.7", "--drag", "0.3", "--mass-scale", "1.1", "--seed", "4"]
    sitl_args = sitl_parser().parse_args([*argv, "--listen", "udpout:127.0.0.1:9"])
    sim_args = companion_parser().parse_args(["sim", *argv])
    assert realism_options(sitl_args) == realism_options(sim_args)
    config = SimConfig(seed=sim_args.seed, **realism_options(sim_args))
    sim_side = build_realism(F450, seed=config.seed, wind=config.wind, drag=config.drag,
                             mass_scale=config.mass_scale, inertia_scale=config.inertia_scale,
                             latency_ms=config.latency_ms, sensor_noise=config.sensor_noise)
    vehicle_sim = sitl_build(sitl_args)  # what sitl-vehicle flies
    try:
        wind = vehicle_sim.config.wind
        assert (wind.mean_ned_m_s, wind.gust_m_s, wind.gust_time_constant_s) == \
            (sim_side.wind.mean_ned_m_s, sim_side.wind.gust_m_s,
             sim_side.wind.gust_time_constant_s) == ((2.0, -1.0, 0.5), (0.7,) * 3, 2.0)
        body = vehicle_sim.physics.vehicle
        assert body == sim_side.body and body.drag_coefficient_N_per_m_s == 0.3
        assert body.mass_kg == pytest.approx(1.1 * F450.mass_kg)
        assert vehicle_sim.vehicle == F450  # its autopilot keeps the file's model
        times = [k * 1e-3 for k in range(200)]  # the same seed: the same gusts
        assert [wind(t) for t in times] == [sim_side.wind(t) for t in times]
    finally:
        vehicle_sim.links.close()


# --- what each option does in the sim -------------------------------------------------------

def test_steady_wind_pushes_the_vehicle_off_by_drag_times_wind(monkeypatch):
    result, _, truth, built, trajectory = fly(monkeypatch, duration_s=10.0, wind="2,-1,0",
                                              drag=0.3)
    assert built["body"].drag_coefficient_N_per_m_s == 0.3 and F450.drag_coefficient_N_per_m_s == 0
    end = truth[-1]
    x_d = trajectory.derivatives(end.t_s).pos_ned_m
    offset = [end.pos_ned_m[i] - x_d[i] for i in range(3)]
    assert offset[0] > 0.02 and offset[1] < -0.01 and abs(offset[2]) < 1e-3  # downwind
    # at rest the drag force c * wind = (0.6, -0.3, 0) N must be the controller's horizontal
    # f_d: its static stiffness (N/m, from the controller alone) predicts the offset
    probe = 0.05
    stiffness = _static_thrust_vector((probe, 0.0, 0.0))[0] / probe
    assert offset[0] == pytest.approx(0.6 / stiffness, rel=0.03)
    assert offset[1] == pytest.approx(-0.3 / stiffness, rel=0.03)
    m = result.metrics
    assert (m["wind_ned_m_s"], m["gust_m_s"], m["drag_N_per_m_s"]) == ([2.0, -1.0, 0.0], 0.0, 0.3)
    assert not m["diverged"]


def test_a_heavier_true_vehicle_sags_the_paper_controller_and_thrust_carries_it(monkeypatch):
    result, _, truth, built, trajectory = fly(monkeypatch, duration_s=10.0, mass_scale=1.2,
                                              inertia_scale=1.5)
    assert built["controller"] == (F450.mass_kg, F450.inertia_kg_m2)  # the file's
    body = built["body"]
    assert body.mass_kg == pytest.approx(1.2 * F450.mass_kg)
    assert body.inertia_kg_m2 == pytest.approx(tuple(1.5 * j for j in F450.inertia_kg_m2))
    end = truth[-1]
    sag = end.pos_ned_m[2] - trajectory.derivatives(end.t_s).pos_ned_m[2]
    assert sag > 0.05  # below the reference (NED down): no integral action
    m = result.metrics
    assert m["min_thrust_cmd_N"] > 0.0
    assert result.thrust_cmd_N[-1] == pytest.approx(body.weight_N, rel=0.01)
    assert (m["mass_scale"], m["inertia_scale"]) == (1.2, 1.5) and not m["diverged"]


def test_sensor_noise_reaches_the_controller_but_not_the_metrics(monkeypatch):
    noise = "0.002,0.004,0.001,0.002"
    clean, clean_seen, _, _, _ = fly(monkeypatch, "figure8", duration_s=3.0)
    noisy, seen, truth, _, trajectory = fly(monkeypatch, "figure8", duration_s=3.0,
                                            sensor_noise=noise)
    assert len(seen) == len(truth) == noisy.metrics["control_steps"]
    dx = np.array([[s.pos_ned_m[i] - t.pos_ned_m[i] for i in range(3)]
                   for (s, _, _), t in zip(seen, truth, strict=True)])
    assert dx.std() == pytest.approx(0.002, rel=0.1) and abs(dx.mean()) < 3e-4
    assert [c.thrust_N for _, _, c in seen] != [c.thrust_N for _, _, c in clean_seen]
    # the errors are the true position's against the true reference
    true_err = [math.dist(t.pos_ned_m, trajectory.derivatives(t.t_s).pos_ned_m) for t in truth]
    assert noisy.pos_error_m.tolist() == pytest.approx(true_err, abs=1e-12)
    assert noisy.metrics["sensor_noise"] == {"position_noise_m": 0.002,
                                             "velocity_noise_m_s": 0.004,
                                             "attitude_noise_rad": 0.001,
                                             "gyro_noise_rad_s": 0.002}
    assert clean.metrics["sensor_noise"] is None


@pytest.mark.parametrize("latency_ms, delay_steps", [(20.0, 5), (10.0, 3)])
def test_latency_delays_the_state_the_controller_sees(monkeypatch, latency_ms, delay_steps):
    """A state sent at t arrives once t + latency has passed: at the first control step at or
    after it (10 ms at 250 Hz: 3 steps); the first state is held until then, and the reference
    is sampled at the seen state's time, as companion run samples it."""
    result, seen, truth, _, _ = fly(monkeypatch, "figure8", duration_s=1.0,
                                    latency_ms=latency_ms)
    assert len(seen) == len(truth) == 250
    for k, (state, sample, _) in enumerate(seen):
        sent = truth[max(k - delay_steps, 0)]
        assert state is sent  # no sensor noise: the true state, late
        assert sample.t_s == state.t_s
    assert seen[-1][0].t_s == pytest.approx(truth[-1].t_s - delay_steps * DT)
    assert result.metrics["latency_ms"] == latency_ms


def test_no_realism_flies_the_true_state_at_once(monkeypatch):
    result, seen, truth, built, _ = fly(monkeypatch, "figure8", duration_s=1.0)
    assert all(s is t for (s, _, _), t in zip(seen, truth, strict=True))
    assert built["body"] is F450
    m = result.metrics
    assert {k: m[k] for k in ("wind_ned_m_s", "gust_m_s", "drag_N_per_m_s", "mass_scale",
                              "inertia_scale", "latency_ms", "sensor_noise", "motor_lag",
                              "seed")} == {
        "wind_ned_m_s": [0.0, 0.0, 0.0], "gust_m_s": 0.0, "drag_N_per_m_s": 0.0,
        "mass_scale": 1.0, "inertia_scale": 1.0, "latency_ms": 0.0, "sensor_noise": None,
        "motor_lag": False, "seed": 0}


def test_a_seed_replays_a_run_and_each_randomness_has_its_own_stream(monkeypatch):
    base = dict(duration_s=2.0, reference_rate_hz=50.0, reference_noise_m=0.002,
                reference_jitter=0.2)
    real = dict(wind="1,0,0,0.8", drag=0.3, sensor_noise="0,0.01,0,0.005")

    def run(seed, **extra):
        r, seen, _, _, _ = fly(monkeypatch, "figure8", seed=seed, **base, **extra)
        return r, [s.pos_ned_m for _, s, _ in seen]

    a, samples_a = run(3, **real)
    b, samples_b = run(3, **real)
    c, _ = run(4, **real)
    assert a.pos_error_m.tolist() == b.pos_error_m.tolist() and samples_a == samples_b
    assert a.pos_error_m.tolist() != c.pos_error_m.tolist()
    plain, samples_plain = run(3)
    assert samples_plain == samples_a  # gusts and sensor noise leave the reference draws alone
    assert plain.pos_error_m.tolist() != a.pos_error_m.tolist()


# --- refusals -------------------------------------------------------------------------------

@pytest.mark.parametrize("argv, says", [
    (["--wind", "2,0,0"], "--wind acts through drag, and f450 has drag_coefficient_N_per_m_s 0"),
    (["--wind", "1,2", "--drag", "0.3"], "--wind '1,2': expected 3 or 4 comma-separated"),
    (["--wind", "1,2,3,-1", "--drag", "0.3"], "gust -1 m/s must be >= 0"),
    (["--drag", "-1"], "--drag must be a finite number >= 0 N/(m/s), got -1.0"),
    (["--mass-scale", "0"], "--mass-scale must be a finite number > 0, got 0.0"),
    (["--inertia-scale", "inf"], "--inertia-scale must be a finite number > 0, got inf"),
    (["--mass-scale", "5"], "--mass-scale 5 --inertia-scale 1: the flown f450 would be refused"),
    (["--latency-ms", "1500"], "--latency-ms must be in [0, 1000], got 1500.0"),
    (["--latency-ms", "nan"], "--latency-ms must be in [0, 1000], got nan"),
    (["--sensor-noise", "0.1,0.1,0.1"], "--sensor-noise '0.1,0.1,0.1': expected 4"),
    (["--sensor-noise", "0,0,-1,0"], "attitude_noise_rad = -1 must be >= 0"),
    (["--seed", "-1"], "--seed must be an integer >= 0, got -1"),
])
def test_bad_realism_is_refused_alike_by_both_commands(capsys, argv, says):
    assert companion_main(["sim", *argv]) == 2
    sim_err = capsys.readouterr().err
    assert sim_err.startswith("companion sim: error: ") and says in sim_err
    assert sim_err.count("\n") == 1
    assert sitl_main([*argv, "--listen", "udpout:127.0.0.1:9"]) == 2
    sitl_err = capsys.readouterr().err
    assert sitl_err.removeprefix("sitl-vehicle: error: ") == \
        sim_err.removeprefix("companion sim: error: ")


def test_bad_realism_through_the_command_line_is_one_line_and_exit_2():
    for argv, says in ((["--latency-ms", "-5"], "--latency-ms must be in [0, 1000]"),
                       (["--drag", "fast"], "argument --drag: invalid float value: 'fast'")):
        proc = subprocess.run([sys.executable, "-m", "companion.cli.main", "sim", *argv],
                              capture_output=True, text=True, timeout=60)
        assert proc.returncode == 2 and says in proc.stderr, proc.stderr
        assert "Traceback" not in proc.stderr and proc.stdout == ""


def test_a_yaw_saturated_heading_step_sinks_with_lagging_rotor_speeds(tmp_path):
    """A 3 rad heading step saturates yaw: the controller swaps the rotor pairs at a constant
    commanded total. A lag on thrust would keep the total (0.00 cm off); a lag on rotor
    speed, as real motors have, dips it mid-swap and the vehicle sinks (rotorpy's vehicle,
    flown by the same controller, about 10 cm)."""
    path = tmp_path / "yaw-step.yaml"
    path.write_text("type: step\nstart_ned_m: [0.0, 0.0, -1.5]\nstep_ned_m: [0.0, 0.0, 0.0]\n"
                    "step_time_s: 1.0\nyaw_rad: 0.0\nyaw_step_rad: 3.0\n")
    trajectory = load_trajectory(str(path))
    ideal = run_simulation(F450, GAINS, trajectory, SimConfig(duration_s=4.0))
    lagged = run_simulation(F450, GAINS, trajectory, SimConfig(duration_s=4.0,
                                                               motor_lag_ms=30.0))
    assert ideal.metrics["saturated_steps"] > 100 and ideal.pos_error_m.max() < 1e-3
    assert 0.03 < lagged.pos_error_m.max() < 0.2
    assert lagged.metrics["motor_lag"] is True and lagged.metrics["motor_lag_ms"] == 30.0
