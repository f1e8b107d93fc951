"""The takeoff blend of a flight's reference (companion/reference/flight_plan.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from companion.reference.flight_plan import TakeoffThenTrajectory, septic, septic_coefficients
from companion.reference.pose_log import PoseLog
from companion.reference.replay import ReplayOptions, ReplayTrajectory
from companion.reference.trajectories import load_trajectory

T_TAKEOFF = 4.0


def _vectors(d):
    return (d.pos_ned_m, d.vel_ned_m_s, d.acc_ned_m_s2, d.jerk_ned_m_s3)


@pytest.mark.parametrize("name", ["circle", "figure8", "helix", "hover", "target"])
def test_takeoff_ends_on_the_trajectorys_motion(name):
    """Position, velocity, acceleration and jerk are continuous at the hand-over to the
    trajectory, and the takeoff starts at rest at the vehicle: no step for the filters."""
    traj = load_trajectory(name, seed=3)
    plan = TakeoffThenTrajectory(traj, (0.5, -0.3, 0.0), 0.2, T_TAKEOFF)
    before, after = plan.derivatives(T_TAKEOFF - 1e-9), plan.derivatives(T_TAKEOFF)
    for a, b in zip(_vectors(before), _vectors(after), strict=True):
        np.testing.assert_allclose(a, b, atol=1e-6)
    assert before.yaw_rad == pytest.approx(after.yaw_rad, abs=1e-6)
    assert before.yaw_rate_rad_s == pytest.approx(after.yaw_rate_rad_s, abs=1e-6)
    start = plan.derivatives(0.0)
    np.testing.assert_allclose(start.pos_ned_m, (0.5, -0.3, 0.0), atol=1e-12)
    for v in _vectors(start)[1:]:
        np.testing.assert_allclose(v, 0.0, atol=1e-12)
    assert plan.pose(0.0) == (plan.start, plan.yaw0)


def test_takeoff_derivatives_match_finite_differences():
    plan = TakeoffThenTrajectory(load_trajectory("figure8"), (0.0, 0.0, 0.0), 0.0, T_TAKEOFF)
    h = 1e-4
    for t in np.linspace(0.3, T_TAKEOFF - 0.3, 7):
        d = plan.derivatives(t)
        p = [np.array(plan.pose(t + k * h)[0]) for k in (-1, 0, 1)]
        np.testing.assert_allclose(d.pos_ned_m, p[1], atol=1e-12)
        np.testing.assert_allclose(d.vel_ned_m_s, (p[2] - p[0]) / (2 * h), atol=1e-6)
        np.testing.assert_allclose(d.acc_ned_m_s2, (p[2] - 2 * p[1] + p[0]) / h**2, atol=1e-3)
        dn = [np.array(plan.derivatives(t + k * h).jerk_ned_m_s3) for k in (-1, 1)]
        np.testing.assert_allclose(d.snap_ned_m_s4, (dn[1] - dn[0]) / (2 * h), atol=1e-5)


@given(st.lists(st.floats(-10, 10), min_size=4, max_size=4), st.floats(0.0, 1.0))
@settings(max_examples=200, deadline=None)
def test_septic_end_conditions(end, tau):
    c = septic_coefficients(tuple(end))
    at0, at1 = septic(c, 0.0), septic(c, 1.0)
    assert at0[:4] == (0.0, 0.0, 0.0, 0.0)
    np.testing.assert_allclose(at1[:4], end, atol=1e-9)
    h = 1e-6
    if h < tau < 1 - h:  # each returned derivative is the derivative of the one before
        for k in range(4):
            fd = (septic(c, tau + h)[k] - septic(c, tau - h)[k]) / (2 * h)
            assert fd == pytest.approx(septic(c, tau)[k + 1], abs=1e-4)


def test_hover_takeoff_is_vertical_and_at_rest_when_it_ends():
    plan = TakeoffThenTrajectory(load_trajectory("hover"), (1.0, 2.0, 0.0), 0.0, T_TAKEOFF,
                                 takeoff_altitude_m=3.0)
    for t in np.linspace(0.0, T_TAKEOFF, 41):
        (x, y, z), _ = plan.pose(t)
        assert (x, y) == pytest.approx((1.0, 2.0), abs=1e-12)
        assert -3.0 - 1e-9 <= z <= 1e-12  # monotone climb, no overshoot
    end = plan.derivatives(T_TAKEOFF)
    np.testing.assert_allclose(end.vel_ned_m_s, 0.0, atol=1e-12)


def test_replayed_log_start_velocity_is_a_fit_not_one_noisy_pair():
    """A walk at 1 m/s north logged at 30 Hz with 1 cm noise: the takeoff ends near 1 m/s."""
    rng = np.random.default_rng(0)
    t = np.arange(0.0, 5.0, 1 / 30)
    pos = np.column_stack([t, np.zeros_like(t), np.full_like(t, -2.0)])
    pos += rng.normal(0.0, 0.01, pos.shape)
    log = PoseLog("synthetic walk", t, pos, np.zeros_like(t))
    replay = ReplayTrajectory(log, ReplayOptions())
    v = replay.start_motion().vel_ned_m_s
    assert v[0] == pytest.approx(1.0, abs=0.1) and abs(v[1]) < 0.1
    plan = TakeoffThenTrajectory(replay, (0.0, 0.0, 0.0), 0.0, T_TAKEOFF)
    assert plan.derivatives(T_TAKEOFF - 1e-9).vel_ned_m_s == pytest.approx(v, abs=1e-6)
    assert math.isfinite(plan.pose(2.0)[0][0])
