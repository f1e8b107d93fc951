"""Rigid-body physics: exact solutions, invariants, convergence order, motors and saturation."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from companion.control import linalg3 as la
from companion.control import so3
from companion.control.constants import GRAVITY_M_S2 as G
from companion.vehicle import Spin, load_vehicle
from sitl_model.physics import MultirotorPhysics, RigidBodyState, rigid_body_derivatives

VEHICLES = Path(__file__).resolve().parents[1] / "configs" / "vehicles"
F450 = load_vehicle(VEHICLES / "f450.yaml")
# An asymmetric inertia whose principal axes are not the body axes
_Q = so3.exp((0.3, -0.7, 0.5))
J_FULL = la.mat_mul(la.mat_mul(_Q, (0.02, 0, 0, 0, 0.035, 0, 0, 0, 0.05)), la.transpose(_Q))
TUMBLER = dataclasses.replace(F450, name="tumbler", inertia_kg_m2=J_FULL)


def test_hover_holds_still_for_two_seconds():
    hover = F450.hover_thrust_per_rotor_N
    assert sum(hover) == pytest.approx(F450.mass_kg * G, rel=1e-15)
    sim = MultirotorPhysics(F450, initial_state=RigidBodyState(rotor_thrusts_N=hover))
    sim.set_rotor_commands(hover)
    assert sim.advance(2.0) == 2000
    assert la.norm(sim.pos_ned_m) < 1e-9
    assert la.norm(sim.omega_frd_rad_s) < 1e-12
    np.testing.assert_allclose(sim.specific_force_frd_m_s2(), (0.0, 0.0, -G), atol=1e-12)


def test_free_fall_accelerates_at_g():
    sim = MultirotorPhysics(F450)
    for _ in range(8):
        sim.advance(0.125)
    t = sim.time_s
    assert t == 1.0
    x, y, z = sim.pos_ned_m
    assert (x, y) == (0.0, 0.0)
    assert z == pytest.approx(0.5 * G * t * t, abs=1e-9)
    assert sim.vel_ned_m_s[2] == pytest.approx(G * t, abs=1e-9)
    assert la.norm(sim.specific_force_frd_m_s2()) == 0.0  # an accelerometer in free fall reads 0


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_torque_about_a_principal_axis_gives_omega_dot_j_inv_m(axis):
    moment = tuple(0.05 if i == axis else 0.0 for i in range(3))
    sim = MultirotorPhysics(F450, motor_lag=False)
    f, m = sim.set_wrench(F450.weight_N, moment)
    np.testing.assert_allclose(m, moment, atol=1e-15)
    sim.advance(0.1)
    expected = la.scale(0.1, la.mat_vec(F450.inertia_inv, m))
    np.testing.assert_allclose(sim.omega_frd_rad_s, expected, rtol=1e-12, atol=1e-15)


def test_generic_torque_step_from_rest():
    # Omega(t) = a t - (1/3) J^-1 (a x J a) t^3 + O(t^5), a = J^-1 M (gyroscopic term from rest)
    sim = MultirotorPhysics(TUMBLER, motor_lag=False)
    _, m = sim.set_wrench(F450.weight_N, (0.05, -0.03, 0.02))
    t = 0.05
    sim.advance(t)
    a = la.mat_vec(TUMBLER.inertia_inv, m)
    gyro = la.mat_vec(TUMBLER.inertia_inv, la.cross(a, la.mat_vec(J_FULL, a)))
    linear = la.scale(t, a)
    expected = la.sub(linear, la.scale(t**3 / 3.0, gyro))
    assert la.norm(la.sub(sim.omega_frd_rad_s, linear)) < 0.01 * la.norm(linear)
    assert la.norm(la.sub(sim.omega_frd_rad_s, expected)) < 1e-4 * la.norm(linear)


def test_pure_yaw_moment_changes_only_yaw():
    sim = MultirotorPhysics(F450, motor_lag=False)
    sim.set_wrench(F450.weight_N, (0.0, 0.0, 0.05))
    sim.advance(1.0)
    roll, pitch, yaw = so3.rotation_to_euler(sim.R_body_to_ned)
    assert abs(roll) < 1e-12 and abs(pitch) < 1e-12
    assert abs(sim.R_body_to_ned[6]) < 1e-12  # x_B stays horizontal
    assert yaw == pytest.approx(0.5 * 0.05 / 0.055, rel=1e-12)  # psi = M t^2 / (2 J_zz)


def _momentum_and_energy(sim, inertia):
    w = sim.omega_frd_rad_s
    jw = la.mat_vec(inertia, w)
    return la.mat_vec(sim.R_body_to_ned, jw), 0.5 * la.dot(w, jw)


def _torque_free_errors(rate_hz: float, seconds: float = 10.0) -> tuple[float, float]:
    """Worst relative drift of world angular momentum and of kinetic energy, torque-free."""
    start = RigidBodyState(omega_frd_rad_s=(2.0, -1.5, 3.0))
    sim = MultirotorPhysics(TUMBLER, physics_rate_hz=rate_hz, initial_state=start)
    l0, e0 = _momentum_and_energy(sim, J_FULL)
    worst_l = worst_e = 0.0
    for _ in range(int(seconds * 100)):
        sim.advance(0.01)
        l, e = _momentum_and_energy(sim, J_FULL)
        worst_l = max(worst_l, la.norm(la.sub(l, l0)) / la.norm(l0))
        worst_e = max(worst_e, abs(e - e0) / e0)
    return worst_l, worst_e


def test_torque_free_body_conserves_momentum_and_energy_second_order():
    # observed: momentum ~3e-14 (round-off: each sub-step is an exact rotation),
    # energy 1.46e-7 at 1 kHz and 3.65e-8 at 2 kHz
    l1, e1 = _torque_free_errors(1000.0)
    l2, e2 = _torque_free_errors(2000.0)
    assert l1 < 1e-12 and l2 < 1e-12
    assert e1 < 3e-7
    assert 3.5 < e1 / e2 < 4.5


def test_rotation_stays_orthonormal_while_tumbling():
    start = RigidBodyState(omega_frd_rad_s=(7.0, -4.0, 9.0))
    sim = MultirotorPhysics(TUMBLER, initial_state=start)
    assert sim.advance(100.0) == 100_000
    assert so3.orthonormality_error(sim.R_body_to_ned) < 1e-12


def test_matches_the_derivatives_to_second_order():
    """Against a tight reference solution of rigid_body_derivatives: thrust, moment, drag,
    wind and a non-diagonal J all at once; the error falls 4x per halved step."""
    vehicle = dataclasses.replace(TUMBLER, drag_coefficient_N_per_m_s=0.4)
    wind = (3.0, -2.0, 0.5)
    start = RigidBodyState(
        vel_ned_m_s=(1.0, 0.5, -0.2),
        R_body_to_ned=so3.exp((0.2, 0.1, -0.4)),
        omega_frd_rad_s=(1.0, -0.5, 2.0),
    )

    def simulate(rate_hz):
        sim = MultirotorPhysics(
            vehicle, physics_rate_hz=rate_hz, motor_lag=False, wind_ned_m_s=wind,
            initial_state=start,
        )
        wrench = sim.set_wrench(18.0, (0.02, -0.01, 0.03))
        sim.advance(1.0)
        s = sim.state
        return wrench, np.concatenate(
            [s.pos_ned_m, s.vel_ned_m_s, s.R_body_to_ned, s.omega_frd_rad_s]
        )

    (f, m), y1 = simulate(1000.0)
    _, y2 = simulate(2000.0)

    def rhs(_t, y):
        v, r, w = tuple(y[3:6]), tuple(y[6:15]), tuple(y[15:18])
        drag = la.scale(-vehicle.drag_coefficient_N_per_m_s, la.sub(v, wind))
        parts = rigid_body_derivatives(
            vehicle.mass_kg, J_FULL, vehicle.inertia_inv, v, r, w, f, m, drag
        )
        return np.concatenate(parts)

    y0 = np.concatenate(
        [start.pos_ned_m, start.vel_ned_m_s, start.R_body_to_ned, start.omega_frd_rad_s]
    )
    ref = solve_ivp(rhs, (0.0, 1.0), y0, method="DOP853", rtol=1e-12, atol=1e-12).y[:, -1]
    e1, e2 = np.max(np.abs(y1 - ref)), np.max(np.abs(y2 - ref))
    assert e1 < 5e-6  # observed 2.5e-6 (velocity)
    assert 3.5 < e1 / e2 < 4.5


def test_ccw_rotor_gives_positive_yaw_acceleration():
    ccw = next(i for i, r in enumerate(F450.rotors) if r.spin is Spin.CCW)
    thrusts = list(F450.hover_thrust_per_rotor_N)
    thrusts[ccw] += 0.5
    sim = MultirotorPhysics(F450, motor_lag=False)
    sim.set_rotor_commands(thrusts)
    sim.advance(0.05)
    expected_rate = 0.5 * F450.rotors[ccw].torque_coefficient_m / 0.055 * 0.05
    assert sim.omega_frd_rad_s[2] == pytest.approx(expected_rate, rel=1e-2)
    assert sim.omega_frd_rad_s[2] > 0.0  # nose right: clockwise seen from above


def test_motor_speed_reaches_63_percent_after_one_time_constant():
    """The lag acts on rotor speed, thrust goes as its square: from rest, after one time
    constant the speed is at 1 - 1/e of its command and the thrust at (1 - 1/e)^2."""
    tau = F450.motor_time_constant_s
    sim = MultirotorPhysics(F450)
    sim.set_rotor_commands((8.0,) * 4)
    assert sim.rotor_thrusts_N == (0.0,) * 4  # the thrust does not jump
    sim.advance(tau)
    for thrust in sim.rotor_thrusts_N:
        assert thrust == pytest.approx(8.0 * (1.0 - math.exp(-1.0)) ** 2, rel=1e-12)
    # irregular steps follow the same exact exponential
    for dt in (0.0007, 0.0031, 0.0002):
        sim.step(dt)
    assert sim.rotor_thrusts_N[0] == pytest.approx(
        8.0 * (1.0 - math.exp(-(tau + 0.004) / tau)) ** 2, rel=1e-12
    )
    assert sim.rotor_commands_N == (8.0,) * 4


def test_speed_lag_from_a_running_rotor_follows_sqrt_thrust():
    """Between two nonzero commands the speed (sqrt of thrust / max) moves exponentially."""
    tau = F450.motor_time_constant_s
    top = F450.rotors[0].max_thrust_N
    sim = MultirotorPhysics(F450, motor_lag=False)
    sim.set_rotor_commands((2.0,) * 4)
    lagged = MultirotorPhysics(F450, initial_state=sim.state)
    lagged.set_rotor_commands((6.0,) * 4)
    lagged.advance(0.5 * tau)
    s0, s1 = math.sqrt(2.0 / top), math.sqrt(6.0 / top)
    s_half = s1 + (s0 - s1) * math.exp(-0.5)
    assert lagged.rotor_thrusts_N[0] == pytest.approx(top * s_half ** 2, rel=1e-12)
    assert lagged.rotor_wrench()[0] == pytest.approx(4 * top * s_half ** 2, rel=1e-12)


def test_rotor_pair_swap_dips_total_thrust_with_speed_lag():
    """Yaw-saturated swap of two rotor pairs at constant commanded total: a thrust lag would
    keep the total; a speed lag dips it mid-swap (mean of s^2 against square of mean)."""
    hi, lo = 7.0, 1.0
    steady = MultirotorPhysics(F450, motor_lag=False)
    steady.set_rotor_commands((hi, hi, lo, lo))
    sim = MultirotorPhysics(F450, initial_state=steady.state)
    sim.set_rotor_commands((lo, lo, hi, hi))
    totals = []
    for _ in range(150):  # 0.3 s, 10 time constants
        sim.advance(0.002)
        totals.append(sim.rotor_wrench()[0])
    assert min(totals) < 0.9 * 2 * (hi + lo)  # it sinks through the swap
    assert totals[-1] == pytest.approx(2 * (hi + lo), rel=1e-3)  # and recovers


def test_without_motor_lag_thrust_equals_command():
    sim = MultirotorPhysics(F450, motor_lag=False)
    sim.set_rotor_commands((1.0, 2.0, 3.0, 4.0))
    assert sim.rotor_thrusts_N == (1.0, 2.0, 3.0, 4.0)
    assert sim.rotor_wrench()[0] == pytest.approx(10.0, rel=1e-15)


def test_wrench_beyond_the_rotors_gives_up_yaw_then_roll_pitch():
    sim = MultirotorPhysics(F450, motor_lag=False)
    f, m = sim.set_wrench(100.0, (0.0, 0.0, 0.0))
    assert sim.rotor_commands_N == (8.5,) * 4
    assert f == pytest.approx(34.0) and la.norm(m) < 1e-15
    # a yaw moment beyond reach at hover thrust: thrust and roll/pitch are kept, yaw is
    # reduced to what fits
    f, m = sim.set_wrench(F450.weight_N, (0.02, -0.01, 1.0))
    cmd = sim.rotor_commands_N
    assert all(0.0 <= c <= 8.5 for c in cmd)
    assert (f, m) == F450.wrench_from_thrusts(cmd)
    assert f == pytest.approx(F450.weight_N, rel=1e-12)
    assert m[0] == pytest.approx(0.02, abs=1e-12) and m[1] == pytest.approx(-0.01, abs=1e-12)
    assert 0.0 < m[2] < 1.0
    np.testing.assert_allclose(sim.rotor_wrench()[1], m, atol=1e-15)
    # roll beyond reach: thrust kept, roll scaled down to fit, no yaw invented
    f, m = sim.set_wrench(F450.weight_N, (5.0, 0.0, 0.0))
    assert f == pytest.approx(F450.weight_N, rel=1e-12)
    assert 0.0 < m[0] < 5.0 and abs(m[1]) < 1e-12 and abs(m[2]) < 1e-12
    # unsaturated it is the exact inverse of the mixing matrix
    wrench = (F450.weight_N, (0.01, 0.02, 0.003))
    assert np.allclose(F450.rotor_thrusts_prioritized(*wrench), F450.rotor_thrusts_for(*wrench),
                       rtol=0, atol=1e-15)
    sim.set_rotor_commands((-3.0, 9.0, 4.0, 4.0))
    assert sim.rotor_commands_N == (0.0, 8.5, 4.0, 4.0)
    with pytest.raises(ValueError, match="expected 4"):
        sim.set_rotor_commands((1.0, 1.0, 1.0))
    with pytest.raises(ValueError, match="not finite"):
        sim.set_rotor_commands((1.0, math.nan, 1.0, 1.0))


def test_advance_carries_the_remainder():
    rng = np.random.default_rng(7)
    durations = rng.uniform(0.0, 0.0173, 300)
    durations *= 2.0 / durations.sum()
    sim = MultirotorPhysics(F450)
    steps = sum(sim.advance(float(d)) for d in durations)
    assert steps == 2000
    assert sim.time_s == pytest.approx(2.0, abs=1e-12)
    assert sim.advance(0.0005) == 0 and sim.advance(0.0005) == 1


def test_state_round_trip_and_checks():
    start = RigidBodyState(
        pos_ned_m=(1.0, 2.0, -3.0),
        vel_ned_m_s=(0.1, 0.2, 0.3),
        R_body_to_ned=so3.exp((0.4, -0.2, 1.0)),
        omega_frd_rad_s=(0.3, -0.2, 0.1),
        rotor_thrusts_N=(1.0, 2.0, 3.0, 4.0),
    )
    sim = MultirotorPhysics(TUMBLER, initial_state=start)
    s = sim.state
    assert (s.pos_ned_m, s.vel_ned_m_s, s.rotor_thrusts_N) == (
        start.pos_ned_m, start.vel_ned_m_s, start.rotor_thrusts_N,
    )
    np.testing.assert_allclose(s.R_body_to_ned, start.R_body_to_ned, atol=1e-15)
    np.testing.assert_allclose(s.omega_frd_rad_s, start.omega_frd_rad_s, atol=1e-15)
    assert sim.vehicle_state().t_s == 0.0
    with pytest.raises(ValueError, match="not a rotation"):
        sim.set_state(RigidBodyState(R_body_to_ned=(2.0, 0, 0, 0, 1.0, 0, 0, 0, 1.0)))
    with pytest.raises(ValueError):
        MultirotorPhysics(F450, physics_rate_hz=0.0)


def test_drag_and_external_force_settle_at_the_wind():
    vehicle = dataclasses.replace(F450, drag_coefficient_N_per_m_s=0.5)
    sim = MultirotorPhysics(vehicle, motor_lag=False, wind_ned_m_s=lambda t: (2.0, -1.0, 0.0))
    sim.set_wrench(vehicle.weight_N, (0.0, 0.0, 0.0))
    sim.advance(60.0)  # time constant m / c = 3 s
    np.testing.assert_allclose(sim.vel_ned_m_s, (2.0, -1.0, 0.0), atol=1e-6)
    sim.set_external_wrench(force_ned_N=(0.0, 0.5, 0.0))
    sim.advance(60.0)
    np.testing.assert_allclose(sim.vel_ned_m_s, (2.0, 0.0, 0.0), atol=1e-6)
