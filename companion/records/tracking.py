"""Tracking metrics: one definition for ``companion sim``, ``companion run`` and the demo.

Errors are measured against the true, noise-free reference. Time ``t`` is tracking time: 0 at
the start of the reference proper, negative during a takeoff blend (``companion run``), so the
same figures mean the same thing in the simulator and on a vehicle:

- ``rms_position_error_m``, ``max_position_error_m``: over ``t >= settle_time_s`` (5 s: after
  the transient); ``null`` (NaN) for a flight shorter than that;
- ``rms_position_error_all_m``, ``rms_attitude_error_deg``: over all of ``t >= 0``;
- ``min_thrust_cmd_N`` / ``max_thrust_cmd_N``: the commanded thrust before saturation;
- ``saturated_steps``: steps whose command the actuator allocation had to clip (a moment
  beyond the vehicle's roll, pitch or yaw authority, or a thrust outside [0, F_max]);
  ``peak_moment_fraction``: the largest |M_i| asked, as a fraction of the vehicle's authority
  on that axis (above 1: more than the vehicle has), with ``peak_moment_t_s``;
- ``error_bound_m``, ``left_error_bound``: the error's start (t = 0) plus 1 m, and whether the
  error ever went beyond it; the summaries' ``diverged`` is true whenever it did;
- ``control_steps``, ``sim_time_s`` (the vehicle time the steps cover).
"""

from __future__ import annotations

import math

import numpy as np

from companion.control import so3
from companion.control.types import Command, ReferenceDerivatives, VehicleState
from companion.vehicle.allocation import ActuatorAllocation

SETTLE_TIME_S = 5.0  # rms/max "after the transient" use t >= this
ERROR_BOUND_MARGIN_M = 1.0  # diverged: the error grew this far beyond where it started
_ORTHO_EVERY = 25  # R_d's orthonormality is sampled every this many steps


class TrackingMetrics:
    """Accumulates one flight's errors step by step; :meth:`summary` gives the figures.

    The summary comes from O(1) state (running sums of squares, extremes and counts). With
    ``keep_series`` (the default, for the in-process sim's
    :class:`~companion.tools.sim.SimResult`) every step's time, errors and thrust are also
    kept, for :meth:`arrays`: 4 floats a step, ~8 MB per 30 minutes at 250 Hz. A flight passes
    ``keep_series=False``: its memory then stays flat however long it flies. The summary is
    the same either way.
    """

    def __init__(self, allocation: ActuatorAllocation, control_period_s: float,
                 keep_series: bool = True):
        self.allocation = allocation
        self.control_period_s = control_period_s
        self.keep_series = keep_series
        scales = allocation.scales
        self._authority = (1.0 / scales.roll_pitch_scale_per_Nm,
                           1.0 / scales.roll_pitch_scale_per_Nm, 1.0 / scales.yaw_scale_per_Nm)
        self._t: list[float] | None = [] if keep_series else None
        self._pos: list[float] | None = [] if keep_series else None
        self._att: list[float] | None = [] if keep_series else None
        self._thrust: list[float] | None = [] if keep_series else None
        self.steps = 0
        self.first_t_s = math.nan
        self.last_t_s = math.nan
        self._pos_late = _SquareSum()  # position error, t >= SETTLE_TIME_S
        self._pos_all = _SquareSum()  # position error, t >= 0
        self._att_all = _SquareSum()  # attitude error, t >= 0
        self._pos_late_max = _Extreme(max)
        self._pos_all_max = _Extreme(max)
        self.start_error_m = math.nan
        self._thrust_min = _Extreme(min)
        self._thrust_max = _Extreme(max)
        self.max_ortho = 0.0
        self.saturated_steps = 0
        self.peak_moment_fraction = 0.0
        self.peak_moment_t_s = math.nan

    def add(self, t_s: float, state: VehicleState, cmd: Command,
            truth: ReferenceDerivatives) -> tuple[float, float]:
        """Record one step at tracking time ``t_s``; returns (position error m, attitude
        error deg)."""
        x, tp = state.pos_ned_m, truth.pos_ned_m
        e = math.sqrt((x[0] - tp[0]) ** 2 + (x[1] - tp[1]) ** 2 + (x[2] - tp[2]) ** 2)
        a = math.degrees(so3.rotation_angle(state.R_body_to_ned, cmd.R_d))
        thrust = cmd.thrust_N
        self.add_errors(t_s, e, a, thrust)
        if self.steps % _ORTHO_EVERY == 1:
            self.max_ortho = max(self.max_ortho, so3.orthonormality_error(cmd.R_d))
        m = cmd.moment_frd_Nm
        m0, m1, m2 = m
        isfinite = math.isfinite
        if isfinite(m0) and isfinite(m1) and isfinite(m2) and isfinite(thrust):
            if self.allocation.clips(thrust, m):
                self.saturated_steps += 1
            a0, a1, a2 = self._authority
            peak = max(abs(m0) / a0, abs(m1) / a1, abs(m2) / a2)
            if peak > self.peak_moment_fraction:
                self.peak_moment_fraction, self.peak_moment_t_s = peak, t_s
        return e, a

    def add_errors(self, t_s: float, pos_error_m: float, att_error_deg: float,
                   thrust_cmd_N: float) -> None:
        """The error and thrust part of :meth:`add` (what the RMS, maximum and thrust figures
        and the step count and time span come from)."""
        if self.steps == 0:
            self.first_t_s = t_s
        self.last_t_s = t_s
        self.steps += 1
        if t_s >= 0.0:
            if math.isnan(self.start_error_m):
                self.start_error_m = pos_error_m
            self._pos_all_max.add(pos_error_m)
            self._pos_all.add(pos_error_m)
            self._att_all.add(att_error_deg)
            if t_s >= SETTLE_TIME_S:
                self._pos_late.add(pos_error_m)
                self._pos_late_max.add(pos_error_m)
        self._thrust_min.add(thrust_cmd_N)
        self._thrust_max.add(thrust_cmd_N)
        if self._t is not None:
            self._t.append(t_s)
            self._pos.append(pos_error_m)
            self._att.append(att_error_deg)
            self._thrust.append(thrust_cmd_N)

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(t, position error, attitude error, thrust) as arrays; only with
        ``keep_series=True`` (raises RuntimeError otherwise)."""
        if self._t is None:
            raise RuntimeError("TrackingMetrics(keep_series=False) keeps no per-step series: "
                               "build it with keep_series=True to call arrays()")
        return (np.array(self._t), np.array(self._pos), np.array(self._att),
                np.array(self._thrust))

    def summary(self) -> dict:
        steps = self.steps
        return {
            "rms_position_error_m": self._pos_late.rms(),
            "max_position_error_m": self._pos_late_max.value(),
            "settle_time_s": SETTLE_TIME_S,
            "rms_position_error_all_m": self._pos_all.rms(),
            "rms_attitude_error_deg": self._att_all.rms(),
            # diverged: the position error left the stated bound (its start plus 1 m)
            "error_bound_m": self.start_error_m + ERROR_BOUND_MARGIN_M,
            "left_error_bound": bool(self._pos_all_max.value()
                                     > self.start_error_m + ERROR_BOUND_MARGIN_M),
            "min_thrust_cmd_N": self._thrust_min.value(),
            "max_thrust_cmd_N": self._thrust_max.value(),
            "saturated_steps": self.saturated_steps,
            "peak_moment_fraction": self.peak_moment_fraction,
            "peak_moment_t_s": self.peak_moment_t_s,
            "max_rd_orthonormality_error": self.max_ortho,
            "control_steps": steps,
            "sim_time_s": (float(self.last_t_s - self.first_t_s + self.control_period_s)
                           if steps else 0.0),
        }


class _SquareSum:
    """A running sum of squares, compensated (Neumaier) so its RMS matches numpy's pairwise
    mean of the whole series to float round-off however many steps; a NaN among the values
    makes it NaN and an overflow inf, as numpy's."""

    __slots__ = ("n", "_sum", "_comp")

    def __init__(self):
        self.n = 0
        self._sum = 0.0
        self._comp = 0.0

    def add(self, value: float) -> None:
        square = value * value
        total = self._sum + square
        if abs(self._sum) >= abs(square):
            self._comp += (self._sum - total) + square
        else:
            self._comp += (square - total) + self._sum
        self._sum = total
        self.n += 1

    def rms(self) -> float:
        if not self.n:
            return math.nan
        total = self._sum + self._comp if math.isfinite(self._sum) else self._sum
        return math.sqrt(total / self.n)


class _Extreme:
    """The running min or max of a series as numpy's ``min`` / ``max`` give it: NaN for no
    value, and NaN when any value is NaN."""

    __slots__ = ("_larger", "_value", "_nan")

    def __init__(self, pick):
        if pick is not max and pick is not min:
            raise ValueError(f"_Extreme keeps a max or a min, not {pick!r}")
        self._larger = pick is max
        self._value: float | None = None
        self._nan = False

    def add(self, value: float) -> None:
        # a comparison, as max() / min() make it: an equal value keeps the one kept
        current = self._value
        if value != value:
            self._nan = True
        elif current is None or (value > current if self._larger else value < current):
            self._value = value

    def value(self) -> float:
        if self._nan or self._value is None:
            return math.nan
        return float(self._value)
