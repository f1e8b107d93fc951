"""The hover-thrust estimate (companion/vehicle/hover_thrust.py) on a synthetic vertical
flight: a vehicle whose thrust is linear in the command, behind a motor lag, tilting, flown
by a vertical PD loop through the estimate as the companion flies it; and the flight's
thrust map (companion/flight/thrust_scale.py): today's map to the last bit at the start."""

from __future__ import annotations

import math
import random

import pytest

from companion.control.constants import GRAVITY_M_S2 as G
from companion.flight.thrust_scale import ThrustScale, choose_start
from companion.link.autopilot_modes import AutopilotKind
from companion.vehicle import ActuatorAllocation, load_vehicle
from companion.vehicle.hover_thrust import (
    GATE_GROUND,
    GATE_SATURATED,
    GATE_TILT,
    HoverThrustEstimator,
    HoverThrustSettings,
)
from companion.vehicle.normalization import file_hover_thrust

F450 = load_vehicle("f450")
FILE_HOVER = file_hover_thrust(F450)  # 0.433


def fly(true_hover, start=FILE_HOVER, duration_s=20.0, dt_s=0.004, vel_noise_m_s=0.0,
        lag_s=0.03, settings=None, airborne=lambda t: True, tilt_rad=lambda t: 0.3 *
        math.sin(0.3 * t), velocity_spike=lambda t: 0.0, command=lambda t, u: u,
        seed=1):
    """Fly ``duration_s`` with the true hover ``true_hover(t)``; returns the estimator and the
    samples ``(t, estimate, true hover, height error m)``."""
    rnd = random.Random(seed)
    est = HoverThrustEstimator(start, settings)
    v = z = t = 0.0
    thrust = est.hover_norm  # the rotors' normalized thrust, behind their lag
    out = []
    while t < duration_s:
        c = math.cos(tilt_rad(t))
        z_ref = 0.5 * math.sin(0.4 * t)
        a_cmd = -4.0 * (z - z_ref) - 3.0 * v  # NED, down positive
        u = command(t, (G - a_cmd) / c / G * est.hover_norm)
        u_sent = min(max(u, 0.0), 1.0)
        est.update(t, u_sent, c, v + rnd.gauss(0.0, vel_noise_m_s) + velocity_spike(t),
                   airborne=airborne(t), saturated=u_sent != u)
        thrust += -math.expm1(-dt_s / lag_s) * (u_sent - thrust)
        a = G - G * thrust / true_hover(t) * c
        v += a * dt_s
        z += v * dt_s
        t += dt_s
        out.append((t, est.hover_norm, true_hover(t), z - z_ref))
    return est, out


def _at(samples, t_s):
    return next(s for s in samples if s[0] >= t_s)


@pytest.mark.parametrize("truth", [0.52, 0.35, FILE_HOVER])
def test_converges_to_the_true_hover_from_the_files_value(truth):
    est, out = fly(lambda t: truth, duration_s=10.0)
    assert est.updates > 50 and est.rejected == 0
    assert abs(_at(out, 3.0)[1] / truth - 1.0) < 0.01  # 1 s settle, then a few updates
    assert abs(est.hover_norm / truth - 1.0) < 0.002
    assert est.lower <= est.min_hover <= est.max_hover <= est.upper


def test_noisy_velocity_still_converges_within_a_percent():
    est, out = fly(lambda t: 0.52, duration_s=20.0, vel_noise_m_s=0.05)
    late = [h for t, h, _, _ in out if t > 5.0]
    assert max(abs(h / 0.52 - 1.0) for h in late) < 0.01


def test_the_control_rate_does_not_change_what_it_learns():
    """Fused once per update period, not once per sample: 100 Hz and 500 Hz agree."""
    a, _ = fly(lambda t: 0.5, duration_s=8.0, dt_s=0.01)
    b, _ = fly(lambda t: 0.5, duration_s=8.0, dt_s=0.002)
    assert abs(a.hover_norm - b.hover_norm) < 0.002
    assert abs(a.updates - b.updates) <= 2


def test_follows_a_slow_drift_such_as_battery_sag():
    """The hover thrust climbs 10 % a minute (a sagging battery): followed within 1 %."""
    def truth(t):
        return 0.45 * (1.0 + 0.1 * t / 60.0)
    est, out = fly(truth, start=0.45, duration_s=60.0)
    late = [(h, true) for t, h, true, _ in out if t > 10.0]
    assert max(abs(h / true - 1.0) for h, true in late) < 0.01
    assert est.hover_norm > 0.49


def test_a_step_in_the_hover_thrust_is_followed():
    """A payload dropped at 10 s (0.52 -> 0.40): the estimate gets there within 5 s."""
    est, out = fly(lambda t: 0.52 if t < 10.0 else 0.40, duration_s=20.0)
    assert abs(_at(out, 9.9)[1] / 0.52 - 1.0) < 0.005
    assert abs(_at(out, 15.0)[1] / 0.40 - 1.0) < 0.01


def test_outliers_are_rejected():
    """A velocity glitch of 1 m/s for 0.2 s every 2 s (a bump, an estimator reset): the
    innovation gate refuses it and what follows while the filters remember it; the estimate
    stays within half a percent. Single-sample spikes the filters alone absorb."""
    def glitch(t):
        return 1.0 if t > 3.0 and (t % 2.0) < 0.2 else 0.0
    est, out = fly(lambda t: 0.5, duration_s=20.0, velocity_spike=glitch)
    assert est.rejected > 0 and est.held > 0 and est.recoveries == 0
    late = [h for t, h, _, _ in out if t > 5.0]
    assert max(abs(h / 0.5 - 1.0) for h in late) < 0.005

    def spike(t):
        return 1.0 if t > 3.0 and (t % 2.0) < 0.004 else 0.0
    est, out = fly(lambda t: 0.5, duration_s=20.0, velocity_spike=spike)
    late = [h for t, h, _, _ in out if t > 5.0]
    assert max(abs(h / 0.5 - 1.0) for h in late) < 0.003


def test_the_estimate_stays_in_its_bounds_and_says_so():
    """A vehicle that needs 0.8 to hover, started at 0.4: held at 1.5 x 0.4 = 0.6."""
    est, _ = fly(lambda t: 0.8, start=0.4, duration_s=10.0)
    assert (est.lower, est.upper) == (pytest.approx(0.4 / 1.5), pytest.approx(0.6))
    assert est.hover_norm == pytest.approx(0.6) and est.at_bound and est.bound_hits == 1
    est, _ = fly(lambda t: 0.2, start=0.5, duration_s=10.0)  # and below
    assert est.hover_norm == pytest.approx(0.5 / 1.5) and est.at_bound
    high = HoverThrustEstimator(0.7)
    assert high.upper == 0.9  # the hard bound wins over the ratio


def test_nothing_is_learnt_on_the_ground_tilted_or_saturated():
    """Each gate, held for a whole flight of a vehicle far from its start value, leaves
    the estimate at its start with no update, and counts why."""
    cases = [
        ({"airborne": lambda t: False}, GATE_GROUND),
        ({"tilt_rad": lambda t: math.radians(50.0)}, GATE_TILT),
        ({"command": lambda t, u: 1.2}, GATE_SATURATED),  # the command clipped at 1
    ]
    for kwargs, gate in cases:
        est, _ = fly(lambda t: 0.52, duration_s=5.0, **kwargs)
        assert est.updates == 0 and est.hover_norm == FILE_HOVER, gate
        assert est.gate_counts[gate] >= est.steps - 1, (gate, est.gate_counts)


def test_after_a_gate_it_waits_for_the_filters_to_settle():
    """On the ground for 3 s, then flying: the first update comes only after settle_s."""
    est, out = fly(lambda t: 0.52, duration_s=6.0, airborne=lambda t: t >= 3.0)
    assert _at(out, 3.9)[1] == FILE_HOVER  # settling (1 s)
    assert est.gate_counts["settling"] == pytest.approx(250, abs=2)
    assert abs(est.hover_norm / 0.52 - 1.0) < 0.01


def test_bad_inputs_and_settings_are_refused_with_their_names():
    with pytest.raises(ValueError, match=r"start value must be in \[0.1, 0.9\]"):
        HoverThrustEstimator(0.05)
    with pytest.raises(ValueError, match="max_ratio must be > 1"):
        HoverThrustSettings(max_ratio=1.0)
    with pytest.raises(ValueError, match="filter_time_constant_s must be > 0"):
        HoverThrustSettings(filter_time_constant_s=0.0)
    est = HoverThrustEstimator(0.4)
    with pytest.raises(ValueError, match="non-finite input"):
        est.update(0.0, math.nan, 1.0, 0.0)
    assert est.update(0.0, 0.4, 1.0, 0.0) == "gap"  # the first sample starts the filters
    assert est.update(0.0, 0.4, 1.0, 0.0) == "repeat" and est.steps == 1


def test_the_flights_map_is_todays_map_at_the_files_value():
    """Started at the file's value the thrust map is ``f / F_max`` to the last bit; at
    an estimate u_h it is ``f / (m g) * u_h``."""
    scale = ThrustScale(F450)
    allocation = ActuatorAllocation(F450)
    rnd = random.Random(3)
    for f in [0.0, F450.weight_N, 33.9, 34.0, 50.0] + [rnd.uniform(0, 40) for _ in range(200)]:
        assert scale.to_normalized(f) == allocation.thrust_to_normalized(f)
    scale.correction = 0.52 / scale.file_hover
    assert scale.to_normalized(F450.weight_N) == pytest.approx(0.52, rel=1e-12)
    assert scale.to_normalized(100.0) == 1.0 and scale.last_u_raw > 1.0
    est = HoverThrustEstimator(0.52)
    assert est.thrust_to_normalized(0.5 * F450.weight_N, F450.weight_N) == pytest.approx(0.26)
    assert est.scale(0.52) == 1.0


def test_the_start_value_comes_from_the_autopilots_parameter_when_it_is_sane():
    px4, ap = AutopilotKind.PX4, AutopilotKind.ARDUPILOT
    start, source, note = choose_start(px4, FILE_HOVER, "f450", 0.45)
    assert (start, source, note) == (0.45, "MPC_THR_HOVER (px4)", None)
    start, source, note = choose_start(ap, FILE_HOVER, "f450", None)
    assert start == FILE_HOVER and "MOT_THST_HOVER not reported" in source
    assert "did not report MOT_THST_HOVER" in note
    start, source, note = choose_start(px4, FILE_HOVER, "f450", 0.95)
    assert start == FILE_HOVER and "refused" in source and "outside [0.1, 0.9]" in note
    start, _, note = choose_start(px4, FILE_HOVER, "f450", 0.5)  # PX4's default
    assert start == 0.5 and "default: perhaps never set" in note
    start, _, note = choose_start(ap, FILE_HOVER, "f450", 0.6)
    assert start == 0.6 and "+39 % from the vehicle file's 0.433" in note
    start, source, note = choose_start(AutopilotKind.UNKNOWN, FILE_HOVER, "f450", None)
    assert start == FILE_HOVER and note is None
