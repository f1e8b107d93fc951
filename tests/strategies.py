"""Hypothesis strategies shared by the tests: rotations, vectors, angles."""

from __future__ import annotations

import math

from hypothesis import strategies as st

from companion.control import so3

finite = st.floats(min_value=-10.0, max_value=10.0, allow_nan=False, allow_infinity=False)
vectors = st.tuples(finite, finite, finite)


@st.composite
def unit_vectors(draw):
    v = draw(vectors)
    n = math.sqrt(sum(c * c for c in v))
    if n < 1e-3:
        return (0.0, 0.0, 1.0)
    return tuple(c / n for c in v)


@st.composite
def rotations(draw, max_angle: float = math.pi):
    axis = draw(unit_vectors())
    angle = draw(st.floats(min_value=0.0, max_value=max_angle))
    return so3.exp(tuple(angle * a for a in axis))
