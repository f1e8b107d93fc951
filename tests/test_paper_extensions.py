"""The paper controller's extensions for wind, mass error and noisy targets: the disturbance
observer (companion/control/disturbance.py: the bound it keeps, its convergence (ext-d4),
anti-windup, the hand-over start, the goals it was built for) and the saturation length."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from strategies import rotations, vectors

from companion.cli.main import main as companion_main
from companion.config.files import ConfigError
from companion.config.gains import load_gains
from companion.control import linalg3 as la
from companion.control.constants import GRAVITY_M_S2
from companion.control.controller import build_controller
from companion.control.disturbance import DisturbanceObserver
from companion.control.types import ReferenceSample, VehicleState
from companion.reference import load_trajectory
from companion.tools.sim import SimConfig, run_simulation
from companion.tools.simulator import physics_on_reference
from companion.vehicle import load_vehicle

F450 = load_vehicle("f450")
PAPER = load_gains("default")
OBSERVER = load_gains("disturbance-observer")
DT = 1.0 / 250.0
IDENTITY = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)


def _lemma1(g):
    """Lemma 1 for the F450 and paper gains ``g``: the projection's bound on |g1| (m/s^2) and
    the bounds on |f_d| (N), m (g - bound - k_x - k_alpha) > 0 and
    m (g + bound + sqrt(3) (k_x + k_alpha))."""
    bound = g.h2_m_s2 * math.sqrt(1.0 + g.eps0)
    m = F450.mass_kg
    lower = m * (GRAVITY_M_S2 - bound - g.stiffness_s2 - g.k_alpha)
    assert lower > 0.0
    return bound, lower, m * (GRAVITY_M_S2 + bound + math.sqrt(3) * (g.stiffness_s2 + g.k_alpha))


def _tilt_about_x(angle_rad: float):
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return (1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c)


def test_the_shipped_file_is_the_default_gains_plus_the_observer():
    assert OBSERVER.paper == replace(PAPER.paper, disturbance_bandwidth_per_s=2.0,
                                     disturbance_bound_m_s2=3.0)
    c = build_controller("paper", F450.mass_kg, F450.inertia_kg_m2, OBSERVER, DT)
    assert c.name == "paper-ext" and c.description["disturbance_observer_per_s"] == 2.0
    assert build_controller("paper", F450.mass_kg, F450.inertia_kg_m2, PAPER, DT).name == "paper"


@settings(max_examples=150, deadline=None)
@given(st.lists(st.tuples(vectors, rotations(), st.floats(0.0, 40.0)), min_size=2,
                max_size=30),
       vectors)
def test_thrust_stays_within_lemma1_for_any_disturbance_reading(readings, x_d):
    """Whatever the observer reads (velocities of up to 400 m/s jumping every step, any attitude,
    any held thrust: estimates far beyond the bound), |g1| stays within h2 sqrt(1 + eps0), so
    the paper thrust law keeps Lemma 1's bounds: positive for every attitude error short of
    180 degrees and at most m (g + h2 sqrt(1+eps0) + sqrt(3) (k_x + k_alpha))."""
    g = OBSERVER.paper
    c = build_controller("paper", F450.mass_kg, F450.inertia_kg_m2, OBSERVER, DT)
    bound, lower, upper = _lemma1(g)
    for k, (vel, rot, speed) in enumerate(readings):
        vel = tuple(speed * c for c in vel)  # up to 400 m/s: any reading at all
        state = VehicleState(k * DT, (0.0, 0.0, 0.0), vel, rot, (0.0, 0.0, 0.0))
        cmd = c.step(state, ReferenceSample(k * DT, x_d, 0.0, k == 0))
        assert la.norm(c.projection.g1) <= bound * (1 + 1e-12)
        assert la.norm(c.disturbance.d_hat) <= g.disturbance_bound_m_s2 * (1 + 1e-12)
        cos_c = c.diagnostics.thrust_axis_cos
        f_d = la.norm(c.diagnostics.f_d_N)
        assert lower - 1e-9 <= f_d <= upper + 1e-9
        assert cmd.thrust_N >= lower * math.sqrt(max(0.5 * (1 + cos_c), 0.0)) - 1e-9
        assert cmd.thrust_N <= upper + 1e-9


def test_observer_error_decays_as_ext_d4_under_a_constant_force():
    """(ext-d4) with a constant external force F (so d = F / m is constant): the error
    |d - d_hat| falls at least as fast as exp(-L t) (plus a small lag of the closed loop's
    motion), and d_hat converges to F / m."""
    trajectory = load_trajectory("hover")
    physics = physics_on_reference(F450, trajectory)
    force = (0.9, -0.6, 0.45)  # N, NED
    physics.set_external_wrench(force)
    d_true = tuple(f / F450.mass_kg for f in force)
    c = build_controller("paper", F450.mass_kg, F450.inertia_kg_m2, OBSERVER, DT,
                         max_thrust_N=F450.max_total_thrust_N)
    L = OBSERVER.paper.disturbance_bandwidth_per_s
    e0 = la.norm(d_true)
    errors = {}
    for k in range(int(6.0 / DT)):
        state = physics.vehicle_state()
        cmd = c.step(state, ReferenceSample(state.t_s, trajectory.start_pose()[0], 0.0, k == 0))
        errors[k] = la.norm(la.sub(d_true, c.disturbance.d_hat))
        physics.set_wrench(cmd.thrust_N, cmd.moment_frd_Nm)
        physics.advance(DT)
    for t in (0.5, 1.0, 2.0, 3.0):
        assert errors[int(t / DT)] <= math.exp(-L * t) * e0 * 1.05 + 1e-3
    assert errors[int(6.0 / DT) - 1] < 1e-4


def test_anti_windup_no_growth_while_saturated_and_the_bound_holds():
    obs = DisturbanceObserver(1.5, 2.0, 1.0, max_thrust_N=34.0)
    obs.update(DT, (0.0, 0.0, 0.0), IDENTITY, 14.7, False)
    # a steady push far beyond the bound: the estimate stops at the bound
    v = (0.0, 0.0, 0.0)
    for _ in range(2000):
        v = (v[0] + 5.0 * DT, 0.0, 0.0)
        obs.update(DT, v, IDENTITY, 1.5 * GRAVITY_M_S2, False)
    assert la.norm(obs.d_hat) == pytest.approx(1.0, rel=1e-12)
    # while saturated the estimate may shrink but never grow
    small = DisturbanceObserver(1.5, 2.0, 3.0)
    small.update(DT, (0.0, 0.0, 0.0), IDENTITY, 14.7, False)
    v = (0.0, 0.0, 0.0)
    for k in range(500):
        v = (v[0] + 1.0 * DT, 0.0, 0.0)
        before = la.norm(small.d_hat)
        small.update(DT, v, IDENTITY, 1.5 * GRAVITY_M_S2, saturated=k >= 100)
        if k >= 100:
            assert la.norm(small.d_hat) <= before
    assert small.freeze_count == 400
    # a thrust at the rotors' limit counts as saturation even when the caller says not
    capped = DisturbanceObserver(1.5, 2.0, 3.0, max_thrust_N=20.0)
    capped.update(DT, (0.0, 0.0, 0.0), IDENTITY, 20.0, False)
    capped.update(DT, (0.0, 0.0, -0.1), IDENTITY, 25.0, False)
    assert capped.d_hat == (0.0, 0.0, 0.0) and capped.freeze_count == 1


def test_hand_over_of_a_vehicle_holding_into_the_wind_does_not_jump():
    """A vehicle hovering still in a steady wind is tilted into it. Taking over with the
    observer, the first commanded thrust axis is the vehicle's own (no jump); without it the
    paper's controller commands level, a jump by the whole tilt."""
    tilt = math.atan2(0.6, GRAVITY_M_S2)  # a 0.6 m/s^2 push along +y, met by a roll
    r = _tilt_about_x(tilt)
    state = VehicleState(0.0, (0.0, 0.0, -1.5), (0.0, 0.0, 0.0), r, (0.0, 0.0, 0.0))
    sample = ReferenceSample(0.0, (0.0, 0.0, -1.5), 0.0, True)
    for gains, expected_deg in ((OBSERVER, 0.0), (PAPER, math.degrees(tilt))):
        c = build_controller("paper", F450.mass_kg, F450.inertia_kg_m2, gains, DT)
        c.step(state, sample)
        cos_c = c.diagnostics.thrust_axis_cos
        assert math.degrees(math.acos(min(cos_c, 1.0))) == pytest.approx(expected_deg, abs=1e-6)
    # a vehicle tilted beyond 60 degrees is not read as holding: no estimate from it
    obs = DisturbanceObserver(1.5, 2.0, 3.0)
    assert obs.start(_tilt_about_x(math.radians(70))) == (0.0, 0.0, 0.0)
    # a reset forgets the estimate (the next hand-over starts from its own tilt)
    c = build_controller("paper", F450.mass_kg, F450.inertia_kg_m2, OBSERVER, DT)
    c.step(state, sample)
    assert la.norm(c.disturbance.d_hat) > 0.5
    c.reset()
    assert c.disturbance.d_hat == (0.0, 0.0, 0.0)


@pytest.mark.parametrize("estimator", ["paper", "kalman"])
def test_steady_wind_goal_under_1_cm_with_positive_thrust(estimator):
    """Steady 2.2 m/s wind, drag 0.3, F450 hover: under 1 cm RMS after 5 s (the paper's
    controller alone sits about 8 cm off), commanded thrust positive throughout; with either
    estimator of the reference."""
    gains = OBSERVER
    if estimator == "kalman":
        gains = load_gains("noisy-extended-2mm")
        gains = replace(gains, paper=replace(gains.paper, disturbance_bandwidth_per_s=2.0))
    config = SimConfig(duration_s=12.0, wind="2,1,0", drag=0.3)
    with_obs = run_simulation(F450, gains, load_trajectory("hover"), config)
    assert with_obs.metrics["rms_position_error_m"] < 0.01
    assert with_obs.thrust_cmd_N.min() > 0.0
    d = with_obs.metrics["disturbance_estimate_m_s2"]
    assert d == pytest.approx([0.3 * 2 / 1.5, 0.3 * 1 / 1.5, 0.0], abs=1e-3)  # c w / m
    if estimator == "paper":
        without = run_simulation(F450, PAPER, load_trajectory("hover"), config)
        assert without.metrics["rms_position_error_m"] > 0.05


def test_mass_goal_no_steady_altitude_error():
    """True mass 20 % above the file: no steady altitude error after 5 s (the paper's
    controller alone sags about 38 cm)."""
    config = SimConfig(duration_s=8.0, mass_scale=1.2)
    r = run_simulation(F450, OBSERVER, load_trajectory("hover"), config)
    late = r.times_s >= 5.0
    assert r.pos_error_m[late].max() < 0.005
    assert r.metrics["disturbance_estimate_m_s2"][2] == pytest.approx(0.2 * GRAVITY_M_S2,
                                                                      rel=1e-3)
    sag = run_simulation(F450, PAPER, load_trajectory("hover"), config)
    assert sag.pos_error_m[sag.times_s >= 5.0].min() > 0.3


def test_the_clean_figure8_and_the_170_degree_recovery_are_unchanged():
    """With no disturbance the observer reads ~0, and the paper's figures stay: the clean
    figure-8 at 2.0 cm and the recovery from 170 degrees and 3 m within 0.1 m by 5 s with
    positive thrust."""
    fig8 = SimConfig(duration_s=14.0)
    base = run_simulation(F450, PAPER, load_trajectory("figure8"), fig8).metrics
    ext = run_simulation(F450, OBSERVER, load_trajectory("figure8"), fig8).metrics
    assert ext["rms_position_error_m"] <= base["rms_position_error_m"] * 1.01
    assert ext["disturbance_max_m_s2"] < 0.01
    recovery = SimConfig(duration_s=6.0, initial_attitude_error_deg=170,
                         initial_position_offset_m=(3.0, 0.0, 0.0))
    r = run_simulation(F450, OBSERVER, load_trajectory("hover"), recovery)
    assert not r.metrics["diverged"] and r.thrust_cmd_N.min() > 0.0
    assert r.pos_error_m[r.times_s >= 5.0].max() < 0.1


def test_gains_file_disturbance_section_is_checked(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("paper:\n  disturbance: {bandwidth_per_s: -1}\n")
    with pytest.raises(ConfigError, match="bandwidth_per_s"):
        load_gains(bad)
    bad.write_text("paper:\n  disturbance: {bandwith_per_s: 2}\n")
    with pytest.raises(ConfigError, match="bandwith_per_s"):
        load_gains(bad)


def test_sim_json_reports_the_estimate(capsys):
    import json

    code = companion_main(["sim", "--gains", "disturbance-observer", "--reference", "hover",
                           "--wind", "2,0,0", "--drag", "0.3", "--duration", "6", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert code == 0
    assert out["controller"] == "paper-ext" and out["disturbance_observer_per_s"] == 2.0
    assert out["disturbance_estimate_m_s2"][0] == pytest.approx(0.4, abs=5e-3)
    assert out["disturbance_freeze_count"] == 0


# --- the saturation-length extension of the position loop ----------------------------------

@settings(max_examples=100, deadline=None)
@given(st.lists(vectors, min_size=2, max_size=20), st.sampled_from([0.3, 0.5, 1.0, 2.0]),
       rotations())
def test_saturation_length_keeps_lemma1(errors_m, length_m, attitude):
    """tanh(e_x / l) is still within (-1, 1), so Lemma 1's bounds on f_d hold for any l and
    any errors (up to 10 m, jumping every step), in both feedback forms' gains as shipped."""
    gains = load_gains("noisy-extended-2mm")
    gains = replace(gains, paper=replace(gains.paper, saturation_length_m=length_m))
    g = gains.paper
    c = build_controller("paper", F450.mass_kg, F450.inertia_kg_m2, gains, DT)
    bound, lower, upper = _lemma1(g)
    for k, e in enumerate(errors_m):
        state = VehicleState(k * DT, e, (0.0, 0.0, 0.0), attitude, (0.0, 0.0, 0.0))
        c.step(state, ReferenceSample(k * DT, (0.0, 0.0, 0.0), 0.0, True))
        f_d = c.diagnostics.f_d_N
        assert lower - 1e-9 <= la.norm(f_d) <= upper + 1e-9
        assert f_d[2] >= lower - 1e-9


def test_saturation_length_one_is_the_paper():
    """l = 1 m is the paper's tanh(e_x): the same commands to the last bit."""
    explicit = replace(PAPER, paper=replace(PAPER.paper, saturation_length_m=1.0))
    config = SimConfig(duration_s=3.0, initial_position_offset_m=(0.4, -0.2, 0.1))
    a = run_simulation(F450, PAPER, load_trajectory("circle"), config)
    b = run_simulation(F450, explicit, load_trajectory("circle"), config)
    assert (a.pos_error_m == b.pos_error_m).all() and (a.thrust_cmd_N == b.thrust_cmd_N).all()
    assert b.metrics["controller"] == "paper"
    shorter = replace(PAPER, paper=replace(PAPER.paper, saturation_length_m=0.5))
    c = build_controller("paper", F450.mass_kg, F450.inertia_kg_m2, shorter, DT)
    assert c.name == "paper-ext" and c.description["position_saturation_length_m"] == 0.5


# --- on the ground, and over MAVLink ---------------------------------------------------------

def test_the_estimate_is_held_on_the_ground():
    """A vehicle resting on the ground with less than its weight in thrust: the ground's
    support would read as an upward push. With set_airborne(False) the estimate holds (and a
    hand-over on the ground does not read the tilt); in the air it learns again."""
    c = build_controller("paper", F450.mass_kg, F450.inertia_kg_m2, OBSERVER, DT)
    c.set_airborne(False)
    tilted = _tilt_about_x(0.05)  # a sloped pad
    for k in range(500):
        state = VehicleState(k * DT, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), tilted, (0.0, 0.0, 0.0))
        c.step(state, ReferenceSample(k * DT, (0.0, 0.0, 0.5), 0.0, k == 0))  # below ground
    assert c.disturbance.d_hat == (0.0, 0.0, 0.0)
    assert c.guard_counts["disturbance_held_count"] == 500
    c.set_airborne(True)
    for k in range(500, 1000):
        state = VehicleState(k * DT, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), tilted, (0.0, 0.0, 0.0))
        c.step(state, ReferenceSample(k * DT, (0.0, 0.0, 0.5), 0.0, False))
    assert la.norm(c.disturbance.d_hat) > 0.5  # the same reading, now taken as a push
    c.reset()
    assert c.guard_counts["disturbance_held_count"] == 0


def test_over_mavlink_the_observer_holds_the_sitl_in_wind(tmp_path):
    """companion run with the observer gains against sitl-vehicle in a steady wind (lockstep,
    rates output, take-off from the ground): the estimate is held on the ground, learns c w / m
    in the air, and the hover is held to a millimetre; the default gains sit ~8 cm off."""
    from flight_harness import companion, finish, start_sitl, stop
    from sitl_harness import free_udp_port

    flights = {}
    for gains in ("disturbance-observer", "default"):
        port = free_udp_port()
        sitl = start_sitl("--autopilot-version", "1.15.4", "--wind", "2,1,0", "--drag", "0.3",
                          ports=[port])
        proc = companion("--connect", f"udpin:127.0.0.1:{port}", "--arm", "--land-at-end",
                         "--output", "rates", "--reference", "hover", "--duration", "10",
                         "--gains", gains, tmp_path=tmp_path / gains)
        flights[gains] = (sitl, proc)
    results = {}
    try:
        for gains, (_sitl, proc) in flights.items():
            results[gains] = finish(proc, timeout=120)
    finally:
        for sitl, proc in flights.values():
            if proc.poll() is None:
                proc.kill()
            stop(sitl)
    for gains, (code, summary, err) in results.items():
        assert code == 0, (gains, err)
        assert summary["end_reason"] == "reference ended"
    observed = results["disturbance-observer"][1]
    assert observed["controller"] == "paper-ext"
    assert observed["disturbance_held_count"] > 0  # the take-off from the ground
    assert observed["disturbance_estimate_m_s2"] == pytest.approx([0.4, 0.2, 0.0], abs=0.01)
    assert observed["rms_position_error_m"] < 0.001
    assert results["default"][1]["rms_position_error_m"] > 0.05
