"""3-vectors and 3x3 matrices as plain float tuples, for the control loop's hot path.

A control step runs hundreds of times a second on small computers; numpy's per-call overhead
on 3-element arrays (about 1 us each) would cost more than the arithmetic. These helpers work
on tuples of floats:

- ``Vec3``: ``(x, y, z)``
- ``Mat3``: nine floats, **row-major**: ``(m00, m01, m02, m10, m11, m12, m20, m21, m22)``

``as_array`` / ``from_array`` convert to and from numpy for tests, logging and tools.
"""

from __future__ import annotations

import math

import numpy as np

Vec3 = tuple[float, float, float]
Mat3 = tuple[float, float, float, float, float, float, float, float, float]

IDENTITY: Mat3 = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
ZERO3: Vec3 = (0.0, 0.0, 0.0)
E3: Vec3 = (0.0, 0.0, 1.0)


def add(a: Vec3, b: Vec3) -> Vec3:
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


def sub(a: Vec3, b: Vec3) -> Vec3:
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def scale(s: float, a: Vec3) -> Vec3:
    return (s * a[0], s * a[1], s * a[2])


def dot(a: Vec3, b: Vec3) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def cross(a: Vec3, b: Vec3) -> Vec3:
    a0, a1, a2 = a
    b0, b1, b2 = b
    return (a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0)


def norm(a: Vec3) -> float:
    return math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])


def mat_vec(m: Mat3, v: Vec3) -> Vec3:
    """``M v``."""
    v0, v1, v2 = v
    return (
        m[0] * v0 + m[1] * v1 + m[2] * v2,
        m[3] * v0 + m[4] * v1 + m[5] * v2,
        m[6] * v0 + m[7] * v1 + m[8] * v2,
    )


def mat_t_vec(m: Mat3, v: Vec3) -> Vec3:
    """``M^T v``."""
    v0, v1, v2 = v
    return (
        m[0] * v0 + m[3] * v1 + m[6] * v2,
        m[1] * v0 + m[4] * v1 + m[7] * v2,
        m[2] * v0 + m[5] * v1 + m[8] * v2,
    )


def mat_mul(a: Mat3, b: Mat3) -> Mat3:
    """``A B``."""
    a0, a1, a2, a3, a4, a5, a6, a7, a8 = a
    b0, b1, b2, b3, b4, b5, b6, b7, b8 = b
    return (
        a0 * b0 + a1 * b3 + a2 * b6, a0 * b1 + a1 * b4 + a2 * b7, a0 * b2 + a1 * b5 + a2 * b8,
        a3 * b0 + a4 * b3 + a5 * b6, a3 * b1 + a4 * b4 + a5 * b7, a3 * b2 + a4 * b5 + a5 * b8,
        a6 * b0 + a7 * b3 + a8 * b6, a6 * b1 + a7 * b4 + a8 * b7, a6 * b2 + a7 * b5 + a8 * b8,
    )


def mat_t_mul(a: Mat3, b: Mat3) -> Mat3:
    """``A^T B`` without forming the transpose."""
    a0, a1, a2, a3, a4, a5, a6, a7, a8 = a
    b0, b1, b2, b3, b4, b5, b6, b7, b8 = b
    return (
        a0 * b0 + a3 * b3 + a6 * b6, a0 * b1 + a3 * b4 + a6 * b7, a0 * b2 + a3 * b5 + a6 * b8,
        a1 * b0 + a4 * b3 + a7 * b6, a1 * b1 + a4 * b4 + a7 * b7, a1 * b2 + a4 * b5 + a7 * b8,
        a2 * b0 + a5 * b3 + a8 * b6, a2 * b1 + a5 * b4 + a8 * b7, a2 * b2 + a5 * b5 + a8 * b8,
    )


def transpose(m: Mat3) -> Mat3:
    return (m[0], m[3], m[6], m[1], m[4], m[7], m[2], m[5], m[8])


def trace(m: Mat3) -> float:
    return m[0] + m[4] + m[8]


def column(m: Mat3, j: int) -> Vec3:
    return (m[j], m[3 + j], m[6 + j])


def from_columns(c0: Vec3, c1: Vec3, c2: Vec3) -> Mat3:
    return (c0[0], c1[0], c2[0], c0[1], c1[1], c2[1], c0[2], c1[2], c2[2])


def diag_vec(d: Vec3, v: Vec3) -> Vec3:
    """``diag(d) v``."""
    return (d[0] * v[0], d[1] * v[1], d[2] * v[2])


def as_array(m) -> np.ndarray:
    """A ``Mat3`` (9 floats) as a (3, 3) array, or a ``Vec3`` as a (3,) array."""
    a = np.asarray(m, dtype=float)
    return a.reshape(3, 3) if a.size == 9 else a


def from_array(a) -> tuple[float, ...]:
    """A (3, 3) array as a row-major ``Mat3`` tuple, or a (3,) array as a ``Vec3``."""
    return tuple(float(x) for x in np.asarray(a, dtype=float).ravel())
