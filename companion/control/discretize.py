"""Exact discretisation of small linear filters, cached by time step.

The reference filters are linear and time-invariant; stepping them with matrix exponentials
is exact for any time step, so they stay right on the irregular steps of a jittery link. The
matrix exponential is computed in plain floats (scaling and squaring of a Taylor series; for
the small, well-conditioned matrices here it is accurate to round-off) and cached per step
length rounded to 10 ps (``STEP_RESOLUTION_DIGITS``), the step it is exact for. Vehicle timestamps
come in whole milliseconds or microseconds, so a link repeats a few step lengths; but their
differences as floats do not repeat (12.345 - 12.343 is 0.0019999999999988916, and the
artefact changes with the absolute time), so a cache keyed by the raw difference missed all
flight long, and a miss costs about 0.35 ms (5x5 exponential of the paper's filter chain, one
core of this machine): at 500 Hz a sixth of the period. Rounded to 10 ps they hit: the
artefact is a few float ulps of the absolute time, below 4 ps for flights shorter than
10^4 s, and the rounding moves a step by at most 5 ps.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from operator import mul

Matrix = list[list[float]]
STEP_RESOLUTION_DIGITS = 11  # steps are cached and discretised rounded to 10 ps


def _matmul(a: Matrix, b: Matrix) -> Matrix:
    cols = list(zip(*b, strict=True))
    return [[sum(map(mul, row, col)) for col in cols] for row in a]


def expm(a: Matrix, dt: float) -> Matrix:
    """``exp(A dt)`` for a small square matrix given as nested lists."""
    n = len(a)
    m = [[a[i][j] * dt for j in range(n)] for i in range(n)]
    norm = max(sum(abs(x) for x in row) for row in m)
    squarings = max(0, math.ceil(math.log2(norm / 0.25))) if norm > 0.25 else 0
    s = 0.5**squarings
    m = [[x * s for x in row] for row in m]
    # Taylor series to order 14: with |M| <= 1/4 the remainder is below 1e-22
    result = [[1.0 if i == j else 0.0 for j in range(n)] for i in range(n)]
    term = [row[:] for row in result]
    for k in range(1, 15):
        term = _matmul(term, m)
        inv_k = 1.0 / k
        term = [[x * inv_k for x in row] for row in term]
        result = [[result[i][j] + term[i][j] for j in range(n)] for i in range(n)]
    for _ in range(squarings):
        result = _matmul(result, result)
    return result


class FirstOrderHold:
    """Exact steps of ``s' = A s + B u`` for an input ``u`` linear over each step.

    ``step(dt)`` returns ``(Phi, G0, G1)`` with
    ``s(t + dt) = Phi s(t) + G0 u(t) + G1 (u(t + dt) - u(t))``, from the exponential of the
    augmented matrix ``[[A, B, 0], [0, 0, 1/dt], [0, 0, 0]] dt`` (one scalar input), for
    ``dt`` rounded to 10 ps (module docstring), cached per rounded ``dt``.
    """

    def __init__(self, a: Matrix, b: list[float], cache_size: int = 64):
        self._a = [list(map(float, row)) for row in a]
        self._b = [float(x) for x in b]
        self._cache: OrderedDict[float, tuple] = OrderedDict()
        self._cache_size = cache_size

    def step(self, dt: float) -> tuple:
        dt = round(dt, STEP_RESOLUTION_DIGITS)
        cached = self._cache.get(dt)
        if cached is not None:
            return cached
        n = len(self._a)
        m = [row + [self._b[i], 0.0] for i, row in enumerate(self._a)]
        m.append([0.0] * n + [0.0, 1.0 / dt])
        m.append([0.0] * (n + 2))
        e = expm(m, dt)
        phi = tuple(tuple(e[i][:n]) for i in range(n))
        g0 = tuple(e[i][n] for i in range(n))
        g1 = tuple(e[i][n + 1] for i in range(n))
        self._cache[dt] = (phi, g0, g1)
        if len(self._cache) > self._cache_size:
            self._cache.popitem(last=False)
        return phi, g0, g1
