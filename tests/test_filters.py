"""The derivative filters (pos6)-(pos10) and the projection filter (pos11)-(pos12)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from companion.control.discretize import expm
from companion.control.filters import PaperDerivativeFilters, ProjectionFilter


def _paper_literal_rk4(times, inputs, g1_, g2_, g21_, substeps=1600):
    """The printed equations, literally, integrated finely with the input linear between
    samples (the first-order hold the filters are exact for).

    x_fd(0) = 0 and the exp(-t/gamma) terms of (pos8) and (pos10), as the paper writes them.
    """
    x0 = inputs[0]
    x_fd, g_fd, g1 = np.zeros(3), np.zeros(3), np.zeros(3)
    out = [(np.zeros(3), np.zeros(3), np.zeros(3))]

    def g_xd_of(t, x_fd, u):
        return (u - x_fd - math.exp(-t / g1_) * x0) / g1_  # eq. (pos8)

    def rhs(t, s, ramp):
        u = ramp(t)
        x_fd, g_fd, g1 = s
        g_xd = g_xd_of(t, x_fd, u)
        g_vd = (g_xd - g_fd - math.exp(-t / g2_) * 0.0) / g2_  # eq. (pos10), g_xd(0) = 0
        return np.array([(u - x_fd) / g1_, (g_xd - g_fd) / g2_, (g_vd - g1) / g21_])

    s = np.array([x_fd, g_fd, g1])
    for k in range(1, len(times)):
        t0, t1 = times[k - 1], times[k]
        u0, u1 = inputs[k - 1], inputs[k]

        def u(t, t0=t0, t1=t1, u0=u0, u1=u1):
            return u0 + (t - t0) / (t1 - t0) * (u1 - u0)

        h = (t1 - t0) / substeps
        t = t0
        for _ in range(substeps):
            k1 = rhs(t, s, u)
            k2 = rhs(t + h / 2, s + h / 2 * k1, u)
            k3 = rhs(t + h / 2, s + h / 2 * k2, u)
            k4 = rhs(t + h, s + h * k3, u)
            s = s + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            t += h
        u_new = inputs[k]
        g_xd = g_xd_of(t1, s[0], u_new)
        out.append((g_xd, (g_xd - s[1]) / g2_, s[2].copy()))
    return out


@pytest.mark.parametrize("gammas", [(0.01, 0.01, 0.01), (0.02, 0.05, 0.03), (0.05, 0.0499, 0.01)])
def test_discretisation_is_exact_on_irregular_steps(gammas):
    rng = np.random.default_rng(3)
    times = np.concatenate([[0.0], np.cumsum(rng.uniform(0.001, 0.02, size=25))])
    inputs = [np.array([math.sin(2 * t), 0.3 * t, -1.5 + 0.1 * math.cos(5 * t)]) for t in times]
    filters = PaperDerivativeFilters(*gammas, h2_m_s2=1e6, eps0=0.1)  # projection inactive
    ref = _paper_literal_rk4(times, inputs, *gammas)
    prev_t = 0.0
    for t, u, (g_xd, g_vd, g1) in zip(times, inputs, ref, strict=True):
        filters.update(t - prev_t, tuple(u))
        prev_t = t
        # exact for each step rounded to 10 ps (companion/control/discretize.py): a step of
        # 1 ms is off by up to 5e-9 of itself, the ramp it integrates alike
        assert np.allclose(filters.g_xd, g_xd, atol=1e-8, rtol=1e-8)
        assert np.allclose(filters.g_vd, g_vd, atol=1e-7, rtol=1e-7)  # RK4 reference error
        assert np.allclose(filters.g1, g1, atol=1e-7, rtol=1e-7)  # conditioning of (x_fd, g_fd, g1)


def test_expm_matches_scipy():
    from scipy.linalg import expm as scipy_expm

    a = [[-100.0, 0.0, 0.0], [-1e4, -100.0, 0.0], [0.0, 50.0, -50.0]]
    for dt in (1e-4, 0.004, 0.1, 2.0):
        assert np.allclose(expm(a, dt), scipy_expm(np.array(a) * dt), rtol=1e-12, atol=1e-14)


def test_lemma8_filter_error_bounds_on_a_circle():
    """Lemma 8: |x_d' - g_xd| <= sqrt(|e(0)|^2 exp(-t/g1) + g1^2 h2^2), and likewise for
    e_xdd = x_d'' - g_xd' with h3; checked on a finely sampled circle.

    The bounds are for a continuous input; holding each sample for dt adds at most
    h1 dt / gamma1 to e_gx and h1 dt / gamma1^2 to e_xdd, which the tolerances include."""
    r, w, g1_ = 1.0, 2 * math.pi / 6, 0.05
    h2, h3 = r * w**2, r * w**3
    f = PaperDerivativeFilters(g1_, 0.02, 0.02, h2_m_s2=3.0, eps0=0.1)
    dt = 5e-5
    h1 = r * w
    e0 = r * w  # |x_d'(0) - g_xd(0)| with g_xd(0) = 0
    e0_dd = None
    for k in range(int(2.0 / dt)):
        t = k * dt
        x_d = (r * math.cos(w * t), r * math.sin(w * t), -1.5)
        f.update(dt if k else 0.0, x_d)
        v = (-r * w * math.sin(w * t), r * w * math.cos(w * t), 0.0)
        a = (-r * w * w * math.cos(w * t), -r * w * w * math.sin(w * t), 0.0)
        e = np.subtract(v, f.g_xd)
        bound = math.sqrt(e0**2 * math.exp(-t / g1_) + g1_**2 * h2**2)
        assert np.linalg.norm(e) <= bound + h1 * dt / g1_
        g_xd_dot = e / g1_  # eq. (pos7): g_xd' = (x_d' - g_xd) / gamma1
        e_dd = np.linalg.norm(np.subtract(a, g_xd_dot))
        if e0_dd is None:
            e0_dd = e_dd
        bound_dd = math.sqrt(e0_dd**2 * math.exp(-t / g1_) + g1_**2 * h3**2)
        assert e_dd <= bound_dd + h1 * dt / g1_**2
    # after the transient, g1 estimates x_d'' to within the filter lag
    assert np.linalg.norm(np.subtract(f.g1, a)) < 0.2 * h2


@settings(max_examples=60, deadline=None)
@given(st.floats(0.1, 5.0), st.floats(0.01, 1.0), st.floats(0.001, 0.05),
       st.lists(st.floats(-5.0, 5.0), min_size=30, max_size=30))
def test_projection_keeps_g1_within_its_bound_at_every_step(h2, eps0, dt, pattern):
    """Steps, noise and jumps of any size: |g1| <= h2 sqrt(1 + eps0) after every step."""
    f = PaperDerivativeFilters(0.01, 0.01, 0.01, h2_m_s2=h2, eps0=eps0)
    bound = h2 * math.sqrt(1 + eps0)
    for k, p in enumerate(pattern * 3):
        f.update(dt if k else 0.0, (p, -0.5 * p, 0.1 * p))
        assert math.sqrt(sum(c * c for c in f.g1)) <= bound * (1 + 1e-12)


def test_projection_band_behaviour():
    """Inside the ball it is a plain first-order filter; in the band it removes the outward
    part of the update in proportion to f(g1); inward updates are never touched."""
    p = ProjectionFilter(h2_m_s2=1.0, eps0=0.2)
    assert p.apply_increment(0.5, 0.0, 0.0) == (0.5, 0.0, 0.0)
    p.g1 = (1.05, 0.0, 0.0)  # f = (1.1025 - 1) / 0.2 = 0.5125
    g = p.apply_increment(0.01, 0.02, 0.0)
    assert g[0] == pytest.approx(1.05 + 0.01 * (1 - 0.5125))
    assert g[1] == pytest.approx(0.02)
    g = p.apply_increment(-0.03, 0.0, 0.0)
    assert g[0] == pytest.approx(1.05 + 0.01 * (1 - 0.5125) - 0.03)
    p.g1 = (0.0, 0.0, 0.0)
    # a single huge step (docs/paper-notes.md, "eq. (pos11): discrete projection") is clamped
    p.apply_increment(100.0, 0.0, 0.0)
    assert p.g1[0] == pytest.approx(math.sqrt(1.2)) and p.clamp_count == 1


def test_a_reference_step_does_not_produce_huge_estimates():
    f = PaperDerivativeFilters(0.01, 0.01, 0.01, h2_m_s2=3.0, eps0=0.1)
    peak = 0.0
    for k in range(500):
        x = (0.0 if k < 250 else 1.0, 0.0, -1.5)
        f.update(0.004 if k else 0.0, x)
        peak = max(peak, math.sqrt(sum(c * c for c in f.g1)))
    assert peak <= 3.0 * math.sqrt(1.1) + 1e-12
    assert np.linalg.norm(f.g_vd) < 1e-3  # settled after the step


@settings(max_examples=40, deadline=None)
@given(st.tuples(*[st.floats(-3.0, 3.0)] * 3), st.tuples(*[st.floats(-20.0, 20.0)] * 3),
       st.lists(st.floats(0.001, 0.05), min_size=1, max_size=30),
       st.sampled_from([0.006, 0.01, 0.05]))
def test_start_moving_is_the_steady_state_of_a_ramp(v, p0, steps, gamma):
    """docs/paper-notes.md, "eqs. (pos6)-(pos10): initial conditions": started moving on a
    ramp, the exact (first-order hold) filters stay on it: g_xd = v, g_vd = g1 = 0 at every
    step, whatever the step lengths."""
    f = PaperDerivativeFilters(gamma, gamma, gamma, 3.0, 0.1)
    f.update(0.0, p0)
    f.start_moving(p0, v)
    t = 0.0
    for dt in steps:
        t += dt
        g1 = f.update(dt, tuple(p + vi * t for p, vi in zip(p0, v, strict=True)))
        np.testing.assert_allclose(f.g_xd, v, atol=1e-9 * (1 + max(map(abs, v))) / gamma)
        # round-off of the filter itself grows as |x_d| / (gamma1 gamma2): 1e-4 m/s^2 is far
        # below any acceleration the loop acts on
        assert max(map(abs, f.g_vd)) < 1e-4 and max(map(abs, g1)) < 1e-4
