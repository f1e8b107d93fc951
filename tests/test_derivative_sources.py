"""Reference derivative sources of the baselines: exact, finite differences, Kalman filter."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.polynomial import Polynomial
from scipy.linalg import expm

from companion.control.derivative_sources import (
    ExactDerivatives,
    FiniteDifferenceDerivatives,
    KalmanDerivatives,
    chain_process_noise,
    chain_transition,
    unwrap_angle,
)
from companion.control.types import ReferenceDerivatives, ReferenceSample


def _sample(t: float, pos, yaw: float = 0.0) -> ReferenceSample:
    return ReferenceSample(t, tuple(float(p) for p in pos), float(yaw), True)


def _poly(coeffs_per_axis, t: float, order: int = 0) -> np.ndarray:
    """Per axis, the ``order``-th derivative at ``t`` of ``sum_k c_k t^k``."""
    return np.array([Polynomial(c).deriv(order)(t) for c in coeffs_per_axis])


CUBIC = [(1.0, 0.5, -0.3, 0.2), (-2.0, 1.5, 0.4, -0.1), (-1.5, -0.2, 0.1, 0.05)]
QUADRATIC = [c[:3] + (0.0,) for c in CUBIC]


# ------------------------------------------------------------------------------------- exact

def test_exact_uses_the_control_time_not_the_sample_time():
    seen = []

    def fn(t):
        seen.append(t)
        return ReferenceDerivatives((t, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0,) * 3, (0.0,) * 3,
                                    (0.0,) * 3, 0.0, 0.0, 0.0)

    src = ExactDerivatives(fn)
    d = src.estimate(2.5, _sample(2.0, (2.0, 0.0, 0.0)))
    assert seen == [2.5] and d.pos_ned_m == (2.5, 0.0, 0.0)
    src.reset()
    assert src.label == "exact"


# ------------------------------------------------------------------------ finite differences

def test_fd_warm_up_gives_zero_for_missing_derivatives():
    fd = FiniteDifferenceDerivatives()
    dt = 0.02
    outs = [fd.estimate(k * dt, _sample(k * dt, _poly(CUBIC, k * dt))) for k in range(5)]
    assert outs[0].vel_ned_m_s == (0.0, 0.0, 0.0) and outs[0].pos_ned_m == tuple(
        _poly(CUBIC, 0.0))
    assert outs[1].vel_ned_m_s != (0.0, 0.0, 0.0) and outs[1].acc_ned_m_s2 == (0.0, 0.0, 0.0)
    assert outs[2].acc_ned_m_s2 != (0.0, 0.0, 0.0) and outs[2].jerk_ned_m_s3 == (0.0, 0.0, 0.0)
    assert outs[3].jerk_ned_m_s3 != (0.0, 0.0, 0.0) and outs[3].snap_ned_m_s4 == (0.0, 0.0, 0.0)
    assert outs[0].yaw_rate_rad_s == 0.0 and outs[1].yaw_acc_rad_s2 == 0.0


def test_fd_is_exact_on_polynomials_at_a_regular_rate():
    fd = FiniteDifferenceDerivatives()
    dt = 0.02
    for k in range(60):
        t = k * dt
        d = fd.estimate(t, _sample(t, _poly(QUADRATIC, t)))
        if k >= 2:
            # backward difference of a quadratic: exact velocity at the interval's midpoint
            np.testing.assert_allclose(d.vel_ned_m_s, _poly(QUADRATIC, t - dt / 2, 1),
                                       rtol=0, atol=1e-11)
            np.testing.assert_allclose(d.acc_ned_m_s2, _poly(QUADRATIC, t, 2), atol=1e-8)
    fd = FiniteDifferenceDerivatives()
    for k in range(60):
        t = k * dt
        d = fd.estimate(t, _sample(t, _poly(CUBIC, t)))
        if k >= 4:
            np.testing.assert_allclose(d.acc_ned_m_s2, _poly(CUBIC, t - dt, 2), atol=1e-8)
            np.testing.assert_allclose(d.jerk_ned_m_s3, _poly(CUBIC, t, 3), atol=1e-5)
            np.testing.assert_allclose(d.snap_ned_m_s4, (0.0, 0.0, 0.0), atol=1e-2)


def test_fd_second_difference_exact_under_jittered_sampling():
    rng = np.random.default_rng(7)
    times = np.cumsum(rng.uniform(0.01, 0.03, 40))
    fd = FiniteDifferenceDerivatives()
    for t in times:
        d = fd.estimate(float(t), _sample(float(t), _poly(QUADRATIC, float(t))))
    np.testing.assert_allclose(d.vel_ned_m_s, _poly(QUADRATIC, 0.5 * (times[-1] + times[-2]), 1),
                               atol=1e-10)
    np.testing.assert_allclose(d.acc_ned_m_s2, _poly(QUADRATIC, 0.0, 2), atol=1e-7)


def test_fd_holds_between_samples_and_ignores_repeats():
    fd = FiniteDifferenceDerivatives()
    s0, s1 = _sample(0.0, (0, 0, 0)), _sample(0.1, (1, 0, 0))
    fd.estimate(0.0, s0)
    d1 = fd.estimate(0.1, s1)
    assert d1.vel_ned_m_s == pytest.approx((10.0, 0.0, 0.0))
    # the same sample again (is_new set or not) and an older one: nothing changes
    for t_ctrl, s in ((0.104, s1), (0.108, ReferenceSample(0.1, (1.0, 0, 0), 0.0, False)),
                      (0.112, s0)):
        assert fd.estimate(t_ctrl, s) is d1


def test_fd_lpf_lag_is_the_exact_first_order_response():
    tau, dt, v1, v2, k0 = 0.1, 0.02, 1.0, 3.0, 20
    alpha = math.exp(-dt / tau)
    lpf, raw = FiniteDifferenceDerivatives(tau), FiniteDifferenceDerivatives(None)
    assert (lpf.label, raw.label) == ("fd-lpf", "fd")
    x = 0.0
    for k in range(60):
        if k > 0:
            x += (v1 if k <= k0 else v2) * dt  # velocity steps from v1 to v2 after sample k0
        s = _sample(k * dt, (x, 0.0, 0.0))
        d, d_raw = lpf.estimate(k * dt, s), raw.estimate(k * dt, s)
        if 1 <= k <= k0:
            assert d.vel_ned_m_s[0] == pytest.approx(v1, abs=1e-12)  # started on its input
        elif k > k0:
            assert d_raw.vel_ned_m_s[0] == pytest.approx(v2, abs=1e-9)  # no lag, jumps
            # y_k - v2 = (v1 - v2) alpha^(k - k0): the filter lags by about tau
            assert d.vel_ned_m_s[0] - v2 == pytest.approx((v1 - v2) * alpha ** (k - k0),
                                                          abs=1e-9)


def test_fd_lpf_reduces_noise():
    rng = np.random.default_rng(3)
    dt, n = 0.02, 500
    lpf, raw = FiniteDifferenceDerivatives(0.1), FiniteDifferenceDerivatives()
    v_lpf, v_raw = [], []
    for k in range(n):
        s = _sample(k * dt, 0.01 * rng.standard_normal(3))
        v_lpf.append(lpf.estimate(k * dt, s).vel_ned_m_s)
        v_raw.append(raw.estimate(k * dt, s).vel_ned_m_s)
    assert np.std(v_lpf[50:]) < 0.3 * np.std(v_raw[50:])


def test_fd_rejects_a_bad_time_constant():
    for tau in (0.0, -1.0, math.inf, math.nan):
        with pytest.raises(ValueError):
            FiniteDifferenceDerivatives(tau)


@pytest.mark.parametrize("direction", [1.0, -1.0])
def test_heading_unwrapped_across_pi(direction):
    w, dt = 1.5 * direction, 0.02
    fd, kf = FiniteDifferenceDerivatives(), KalmanDerivatives()
    start = direction * (math.pi - 0.4)
    for k in range(200):  # 4 s: crosses +-pi about once
        t = k * dt
        yaw = math.remainder(start + w * t, 2 * math.pi)  # as a source reports it
        d_fd, d_kf = fd.estimate(t, _sample(t, (0, 0, 0), yaw)), kf.estimate(t, _sample(
            t, (0, 0, 0), yaw))
        if k >= 1:
            assert d_fd.yaw_rate_rad_s == pytest.approx(w, abs=1e-9)
            assert d_fd.yaw_rad == pytest.approx(start + w * t, abs=1e-9)
        if k >= 2:
            assert abs(d_fd.yaw_acc_rad_s2) < 1e-6
    assert d_kf.yaw_rate_rad_s == pytest.approx(w, abs=1e-3)
    assert d_kf.yaw_rad == pytest.approx(start + w * t, abs=1e-3)
    assert unwrap_angle(-math.pi + 0.1, math.pi - 0.1) == pytest.approx(math.pi + 0.1)


# ------------------------------------------------------------------------------ Kalman filter

@pytest.mark.parametrize("n", [3, 4])
def test_chain_model_matches_van_loan(n):
    q, dt = 2.7, 0.037
    a = np.diag(np.ones(n - 1), 1)
    b = np.zeros((n, 1))
    b[-1, 0] = 1.0
    # Van Loan: expm([[-A, B q B^T], [0, A^T]] dt) holds F^-1 Q and F^T
    big = np.block([[-a, q * b @ b.T], [np.zeros((n, n)), a.T]]) * dt
    e = expm(big)
    f = e[n:, n:].T
    qd = f @ e[:n, n:]
    np.testing.assert_allclose(chain_transition(n, dt), f, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(chain_process_noise(n, q, dt), qd, rtol=1e-9, atol=1e-18)
    if n == 4:
        qc = np.array(chain_process_noise(4, 1.0, 1.0))
        assert qc[0, 0] == pytest.approx(1 / 252) and qc[1, 2] == pytest.approx(1 / 8)


def test_kf_initialises_on_the_first_sample():
    kf = KalmanDerivatives(measurement_sigma_m=0.01, initial_derivative_sigmas=(10.0, 20.0, 30.0))
    assert not kf.initialised
    with pytest.raises(RuntimeError):
        kf.predict(0.0)
    d = kf.estimate(1.0, _sample(1.0, (1, 2, 3), 0.5))
    assert kf.initialised and kf.last_update_t_s == 1.0
    assert d.pos_ned_m == (1.0, 2.0, 3.0) and d.vel_ned_m_s == (0.0, 0.0, 0.0)
    assert d.yaw_rad == 0.5 and d.snap_ned_m_s4 == (0.0, 0.0, 0.0)
    assert kf.sigmas() == pytest.approx((0.01, 10.0, 20.0, 30.0))
    for bad in ({"snap_psd": 0.0}, {"measurement_sigma_m": -1.0}, {"yaw_sigma_rad": math.nan}):
        with pytest.raises(ValueError):
            KalmanDerivatives(**bad)


def test_kf_converges_on_a_noise_free_cubic():
    kf = KalmanDerivatives(snap_psd=1.0, measurement_sigma_m=0.001)
    dt = 0.02
    for k in range(501):
        t = k * dt
        kf.update(_sample(t, _poly(CUBIC, t)))
    t_ctrl = t + 0.013  # predicted between samples: exact for a cubic
    d = kf.predict(t_ctrl)
    for order, field, tol in ((0, d.pos_ned_m, 1e-9), (1, d.vel_ned_m_s, 1e-8),
                              (2, d.acc_ned_m_s2, 1e-7), (3, d.jerk_ned_m_s3, 1e-6)):
        np.testing.assert_allclose(field, _poly(CUBIC, t_ctrl, order), atol=tol)
    np.testing.assert_allclose(kf.velocity_ned_m_s(t_ctrl), d.vel_ned_m_s, atol=1e-15)
    np.testing.assert_allclose(kf.acceleration_ned_m_s2(t_ctrl), d.acc_ned_m_s2, atol=1e-15)


def test_kf_velocity_error_under_noise_far_below_fd():
    rng = np.random.default_rng(2024)
    dt, sigma, w = 0.02, 0.01, 2 * math.pi / 6
    kf, fd = KalmanDerivatives(snap_psd=1.0, measurement_sigma_m=sigma), \
        FiniteDifferenceDerivatives()
    err_kf, err_fd = [], []
    for k in range(1000):
        t = k * dt
        truth_v = np.array([-w * math.sin(w * t), w * math.cos(w * t), 0.0])
        s = _sample(t, np.array([math.cos(w * t), math.sin(w * t), -1.5])
                    + sigma * rng.standard_normal(3))
        if t > 3.0:
            err_kf.append(np.linalg.norm(np.array(kf.estimate(t, s).vel_ned_m_s) - truth_v))
            err_fd.append(np.linalg.norm(np.array(fd.estimate(t, s).vel_ned_m_s) - truth_v))
        else:
            kf.estimate(t, s), fd.estimate(t, s)
    rms_kf, rms_fd = (float(np.sqrt(np.mean(np.square(e)))) for e in (err_kf, err_fd))
    assert rms_kf < 0.1 and rms_kf < 0.1 * rms_fd


def test_kf_predicts_only_forward_and_stores_no_prediction():
    kf = KalmanDerivatives()
    for k in range(10):
        kf.update(_sample(0.1 * k, (0.3 * k, -0.1 * k * k, 0.0), 0.2 * k))
    at_update = kf.predict(kf.last_update_t_s)
    assert kf.predict(0.5) == at_update  # a control time before the last sample: no rewind
    assert kf.estimate(0.55, _sample(0.4, (9.0, 9.0, 9.0))) == at_update  # older: ignored
    later = kf.predict(1.0)
    tau = 1.0 - 0.9
    expected = [p + tau * (v + tau * (a / 2 + tau * j / 6)) for p, v, a, j in zip(
        at_update.pos_ned_m, at_update.vel_ned_m_s, at_update.acc_ned_m_s2,
        at_update.jerk_ned_m_s3, strict=True)]
    np.testing.assert_allclose(later.pos_ned_m, expected, atol=1e-12)
    assert kf.predict(kf.last_update_t_s) == at_update  # the prediction left no trace


@settings(max_examples=25, deadline=None)
@given(st.lists(st.tuples(st.floats(0.005, 0.05), st.floats(0.0, 0.03),
                          st.floats(-5.0, 5.0), st.floats(-3.0, 3.0)),
                min_size=2, max_size=12))
def test_kf_estimate_depends_only_on_samples_given_so_far(steps):
    """Control steps with samples that lag behind: queries in between change nothing, and each
    estimate equals a fresh filter's that saw only the samples given up to then."""
    kf = KalmanDerivatives()
    seen: list[ReferenceSample] = []
    t_sample = 0.0
    for gap, lag, x, yaw in steps:
        t_sample += gap
        s = _sample(t_sample, (x, 2 * x, -x), yaw)
        seen.append(s)
        t_ctrl = t_sample + lag
        d = kf.estimate(t_ctrl, s)
        kf.estimate(t_ctrl + 0.5 * gap, s)  # extra queries between samples
        replay = KalmanDerivatives()
        for old in seen:
            replay.update(old)
        assert replay.predict(t_ctrl) == d


def test_kf_reset_restarts():
    kf = KalmanDerivatives()
    for k in range(5):
        kf.estimate(0.1 * k, _sample(0.1 * k, (k, 0, 0)))
    kf.reset()
    assert not kf.initialised
    d = kf.estimate(0.0, _sample(0.0, (5, 5, 5)))
    assert d.pos_ned_m == (5.0, 5.0, 5.0) and d.vel_ned_m_s == (0.0, 0.0, 0.0)
