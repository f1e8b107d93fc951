"""Appendix A of the paper and the SO(3) tools, checked as properties over random rotations."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation
from strategies import rotations, unit_vectors, vectors

from companion.control import linalg3 as la
from companion.control import so3


@given(vectors, vectors)
def test_hat_is_cross_product_and_vee_inverts_it(w, v):
    assert np.allclose(la.mat_vec(so3.hat(w), v), np.cross(w, v), atol=1e-12)
    assert np.allclose(so3.vee(so3.hat(w)), w, atol=0)


@given(vectors)
def test_exp_matches_scipy_and_log_inverts_it(w):
    r = so3.exp(w)
    assert np.allclose(la.as_array(r), Rotation.from_rotvec(w).as_matrix(), atol=1e-12)
    assert so3.orthonormality_error(r) < 1e-14
    back = so3.exp(so3.log(r))
    assert np.allclose(la.as_array(back), la.as_array(r), atol=1e-12)
    angle = np.linalg.norm(w) % (2 * math.pi)
    expected = min(angle, 2 * math.pi - angle)
    assert abs(np.linalg.norm(so3.log(r)) - expected) < 1e-8


def test_log_near_pi_and_zero():
    for angle in (math.pi, math.pi - 1e-9, 1e-10, 0.0):
        w = (0.0, angle, 0.0)
        assert np.allclose(so3.log(so3.exp(w)), w, atol=1e-8)


@given(rotations())
def test_quaternion_round_trip_in_mavlink_order(r):
    q = so3.rotation_to_quaternion(r)
    assert q[0] >= 0 and abs(sum(c * c for c in q) - 1) < 1e-14
    assert np.allclose(la.as_array(so3.quaternion_to_rotation(q)), la.as_array(r), atol=1e-12)
    # scipy stores [x, y, z, w]: an independent check of the [w, x, y, z] order
    qs = Rotation.from_matrix(la.as_array(r)).as_quat()
    assert np.allclose(np.abs(np.dot(q, [qs[3], qs[0], qs[1], qs[2]])), 1.0, atol=1e-12)


def test_quaternion_yaw_is_body_to_ned():
    yaw = 0.3
    r = so3.quaternion_to_rotation([math.cos(yaw / 2), 0, 0, math.sin(yaw / 2)])
    assert np.allclose(la.column(r, 0), (math.cos(yaw), math.sin(yaw), 0.0))  # nose
    assert np.allclose(so3.rotation_to_euler(r), (0.0, 0.0, yaw))
    with pytest.raises(ValueError, match="no direction"):
        so3.quaternion_to_rotation([0, 0, 0, 0])
    with pytest.raises(ValueError):
        so3.quaternion_to_rotation([float("nan"), 0, 0, 1])


@given(st.floats(-3, 3), st.floats(-1.5, 1.5), st.floats(-3, 3))
def test_euler_round_trip(roll, pitch, yaw):
    r = so3.euler_to_rotation(roll, pitch, yaw)
    assert np.allclose(la.as_array(r),
                       Rotation.from_euler("ZYX", [yaw, pitch, roll]).as_matrix(), atol=1e-12)
    assert np.allclose(so3.rotation_to_euler(r), (roll, pitch, yaw), atol=1e-9)


@given(rotations(), unit_vectors(), st.floats(0.0, math.pi - 1e-3))
def test_error_norm_is_sin_half_angle_and_psi_bounds(r1, axis, theta):
    r2 = la.mat_mul(r1, so3.exp(tuple(theta * a for a in axis)))  # R1^T R2 = exp(theta axis)
    e = so3.attitude_error(r2, r1)
    assert abs(la.norm(e) - math.sin(theta / 2)) < 1e-7
    p = so3.psi(r2, r1)
    n2 = la.dot(e, e)
    assert n2 - 1e-12 <= p <= 2 * n2 + 1e-12  # |e_R|^2 <= Psi <= 2 |e_R|^2
    assert abs(so3.angular_velocity_error(r2, (0, 0, 0), r1, (0, 0, 0))[0]) == 0


@settings(max_examples=200)
@given(rotations(max_angle=math.pi - 0.05), rotations(), vectors, vectors)
def test_time_derivatives_of_psi_and_e_r(relative, r1, w2, w1):
    """dPsi/dt = e_R . e_Omega (A4) and de_R/dt = E e_Omega (A5), by central differences."""
    r2 = la.mat_mul(r1, relative)
    h = 1e-6

    def at(t):
        a = la.mat_mul(r2, so3.exp(tuple(t * c for c in w2)))  # R2' = R2 hat(W2)
        b = la.mat_mul(r1, so3.exp(tuple(t * c for c in w1)))
        return a, b

    (a_p, b_p), (a_m, b_m) = at(h), at(-h)
    e_w = so3.angular_velocity_error(r2, w2, r1, w1)
    e_r, e_mat, psi = so3.attitude_error_and_E(r2, r1)
    dpsi = (so3.psi(a_p, b_p) - so3.psi(a_m, b_m)) / (2 * h)
    de_r = (np.subtract(so3.attitude_error(a_p, b_p), so3.attitude_error(a_m, b_m))) / (2 * h)
    scale = 1 + np.linalg.norm(e_w)
    assert abs(dpsi - la.dot(e_r, e_w)) < 1e-5 * scale
    assert np.allclose(de_r, la.mat_vec(e_mat, e_w), atol=1e-4 * scale)
    assert abs(psi - so3.psi(r2, r1)) < 1e-14


@settings(max_examples=300)
@given(rotations(max_angle=math.pi - 1e-3), rotations())
def test_E_has_norm_at_most_one_half(relative, r1):  # noqa: N802
    r2 = la.mat_mul(r1, relative)
    assert np.linalg.norm(la.as_array(so3.E_matrix(r2, r1)), 2) <= 0.5 + 1e-9


def test_error_at_exactly_180_degrees_is_finite():
    r2 = so3.exp((math.pi, 0.0, 0.0))
    e = so3.attitude_error(r2, la.IDENTITY)
    assert all(math.isfinite(c) for c in e)
    assert so3.psi(r2, la.IDENTITY) == pytest.approx(2.0)
    # a hair short of 180 degrees the error is already its true value sin(theta / 2) ~ 1
    near = so3.exp((math.pi - 1e-4, 0.0, 0.0))
    assert la.norm(so3.attitude_error(near, la.IDENTITY)) == pytest.approx(1.0, abs=1e-6)
