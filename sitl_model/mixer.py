"""The SITL's multicopter mixer: normalized controls -> rotor thrusts, PX4-like saturation.

The normalization it inverts (``u = (k_rp Mx, k_rp My, k_y Mz, f / F_max)``, mixer rows
``S``) is :mod:`companion.vehicle.normalization`, shared with the companion's allocation.

The mixer (:class:`Mixer`) and what saturation gives up first (docs/design.md, "Normalization and
saturation")
-----------------------------------------------------------------------------------------
Inputs are clipped to their ranges (a non-finite input raises ValueError). If ``m = S u`` lies
in [0, 1] for every rotor it is used as is. Otherwise, in this order:

(a) **yaw first**: if roll, pitch and thrust fit without yaw, yaw is scaled toward 0 (the
    largest fraction that fits; thrust, roll and pitch are kept exactly). If they do not fit,
    yaw is set aside and only gets what room is left after (b) and (c).
(b) **collective shift**: roll and pitch don't fit on top of the thrust; the collective
    ``u_t`` is shifted (up when a rotor goes below 0, down when one goes above 1) by the
    smallest amount that makes them fit, within the headroom the other side leaves. The shift
    is along the thrust column, so it changes ``f`` only, never the moments.
(c) **roll and pitch scaled**: if no shift makes them fit (the spread of their rotor shares
    exceeds the range), roll and pitch are scaled down together, keeping their direction, to
    the largest fraction that fits, and the collective is shifted to make it fit. Then yaw
    (set aside in (a)) is added back, scaled to whatever room is left, without further shift.
(d) a final clip to [0, 1] (round-off only).

So the priorities are: roll/pitch (direction always kept) > collective thrust > yaw. Unlike
PX4's airmode, yaw never borrows thrust. The shift in (b) may leave ``u_t`` outside [0, 1]
only as far as the rotors allow (e.g. a full roll at zero thrust lifts the collective).

Thrust curve: the mixer outputs thrust fractions, ``T_i = Tmax_i m_i``; the ESC linearizes the
motor (PX4 ``THR_MDL_FAC``): ``u_esc_i = vehicle.thrust_to_motor_command(T_i, i)``, reported by
:meth:`Mixer.mix_full` and :meth:`Mixer.motor_commands` for telemetry.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import NamedTuple

from companion.vehicle.model import VehicleModel
from companion.vehicle.normalization import ActuatorScales, actuator_scales


@dataclass(frozen=True, slots=True)
class MixerSaturation:
    """What one :meth:`Mixer.mix` call gave up.

    ``yaw_scale`` / ``roll_pitch_scale``: fraction of the (clipped) yaw / roll-pitch command
    kept; ``thrust_shift``: change of the normalized collective (u_t units, + up);
    ``inputs_clipped``: some input was outside its range; ``outputs_clipped``: the final clip
    changed an output by more than round-off.
    """

    yaw_scale: float = 1.0
    roll_pitch_scale: float = 1.0
    thrust_shift: float = 0.0
    inputs_clipped: bool = False
    outputs_clipped: bool = False

    @property
    def yaw_reduced(self) -> bool:
        return self.yaw_scale < 1.0

    @property
    def roll_pitch_reduced(self) -> bool:
        return self.roll_pitch_scale < 1.0

    @property
    def collective_shifted(self) -> bool:
        return self.thrust_shift != 0.0

    @property
    def saturated(self) -> bool:
        """Any axis reduced or any output clipped (clipped inputs alone do not count)."""
        return (self.yaw_reduced or self.roll_pitch_reduced or self.collective_shifted
                or self.outputs_clipped)


NO_SATURATION = MixerSaturation()


class MixerOutput(NamedTuple):
    """Everything one mix gives: rotor outputs ``m_i`` in [0, 1], thrusts ``T_i`` (N),
    ESC commands ``u_esc_i`` in [0, 1] (thrust curve applied) and the saturation report."""

    outputs: tuple[float, ...]
    rotor_thrusts_N: tuple[float, ...]
    motor_commands: tuple[float, ...]
    saturation: MixerSaturation


def _clip(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else hi if x > hi else x


def _largest_fit(base: list[float], delta: list[float]) -> float:
    """Largest ``s`` in [0, 1] with ``0 <= base_i + s delta_i <= 1`` for every rotor
    (``base`` assumed in [0, 1])."""
    s = 1.0
    for b, d in zip(base, delta, strict=True):
        if d > 0.0 and b + d > 1.0:
            s = min(s, max(1.0 - b, 0.0) / d)
        elif d < 0.0 and b + d < 0.0:
            s = min(s, max(b, 0.0) / -d)
    return s


class Mixer:
    """The SITL's multicopter mixer: normalized controls -> rotor thrusts (module docstring)."""

    _EPS = 1e-12

    def __init__(self, vehicle: VehicleModel, scales: ActuatorScales | None = None):
        self.vehicle = vehicle
        self.scales = scales or actuator_scales(vehicle)
        rows = self.scales.mixer_rows
        self._sr = tuple(r[0] for r in rows)
        self._sp = tuple(r[1] for r in rows)
        self._sy = tuple(r[2] for r in rows)
        self._st = tuple(r[3] for r in rows)
        self._tops = self.scales.max_thrusts_N

    def mix(self, roll: float, pitch: float, yaw: float,
            thrust: float) -> tuple[tuple[float, ...], MixerSaturation]:
        """``(rotor thrusts (N), saturation)`` for normalized controls."""
        outputs, sat = self.mix_normalized(roll, pitch, yaw, thrust)
        # list comprehensions, not generators, in the per-tick path: half the cost
        return tuple([m * top for m, top in zip(outputs, self._tops, strict=True)]), sat

    def mix_full(self, roll: float, pitch: float, yaw: float, thrust: float) -> MixerOutput:
        """:meth:`mix` plus the normalized outputs and the ESC (motor) commands."""
        outputs, sat = self.mix_normalized(roll, pitch, yaw, thrust)
        thrusts = tuple(m * top for m, top in zip(outputs, self._tops, strict=True))
        return MixerOutput(outputs, thrusts, self.motor_commands(thrusts), sat)

    def motor_commands(self, rotor_thrusts_N) -> tuple[float, ...]:
        """ESC commands in [0, 1] for rotor thrusts (N): the thrust curve inverted."""
        cmd = self.vehicle.thrust_to_motor_command
        return tuple(cmd(t, i) for i, t in enumerate(rotor_thrusts_N))

    def mix_normalized(self, roll: float, pitch: float, yaw: float,
                       thrust: float) -> tuple[tuple[float, ...], MixerSaturation]:
        """``(m_i in [0, 1], saturation)``: the algorithm of the module docstring."""
        raw = (roll, pitch, yaw, thrust)
        isfinite = math.isfinite
        if not (isfinite(roll) and isfinite(pitch) and isfinite(yaw) and isfinite(thrust)):
            raise ValueError(f"mixer input is not finite: {raw!r}")
        r, p, y = _clip(roll, -1.0, 1.0), _clip(pitch, -1.0, 1.0), _clip(yaw, -1.0, 1.0)
        t = _clip(thrust, 0.0, 1.0)
        inputs_clipped = (r, p, y, t) != raw
        st = self._st
        rp = [r * a + p * b for a, b in zip(self._sr, self._sp, strict=True)]
        yw = [y * c for c in self._sy]
        mid = [t * c + d for c, d in zip(st, rp, strict=True)]
        out = [m + e for m, e in zip(mid, yw, strict=True)]
        eps = self._EPS
        if min(out) >= -eps and max(out) <= 1.0 + eps:  # fits (to round-off)
            sat = MixerSaturation(inputs_clipped=True) if inputs_clipped else NO_SATURATION
            return tuple([_clip(m, 0.0, 1.0) for m in out]), sat
        s_rp, shift = 1.0, 0.0
        if min(mid) < -eps or max(mid) > 1.0 + eps:
            # (b), (c): per-rotor roll/pitch share in units of the collective column
            q = [d / c for d, c in zip(rp, st, strict=True)]
            q_min = min(q)
            for qi, c in zip(q, st, strict=True):
                span = c * (qi - q_min)
                if span * s_rp > 1.0:
                    s_rp = 1.0 / span
            if s_rp < 1.0:
                rp = [s_rp * d for d in rp]
            base = [t * c + d for c, d in zip(st, rp, strict=True)]
            lo = max(-b / c for b, c in zip(base, st, strict=True))  # shift needed upward
            hi = min((1.0 - b) / c for b, c in zip(base, st, strict=True))  # room to go down
            shift = lo if lo > 0.0 else (hi if hi < 0.0 else 0.0)
            mid = [b + shift * c for b, c in zip(base, st, strict=True)]
            mid = [_clip(m, 0.0, 1.0) for m in mid]  # round-off only
        else:
            mid = [_clip(m, 0.0, 1.0) for m in mid]
        # (a): yaw takes the room left
        s_y = _largest_fit(mid, yw)
        out = [m + s_y * e for m, e in zip(mid, yw, strict=True)]
        clipped = [_clip(m, 0.0, 1.0) for m in out]
        outputs_clipped = any(abs(a - b) > self._EPS for a, b in zip(out, clipped, strict=True))
        sat = MixerSaturation(
            yaw_scale=s_y if y != 0.0 else 1.0,
            roll_pitch_scale=s_rp,
            thrust_shift=shift,
            inputs_clipped=inputs_clipped,
            outputs_clipped=outputs_clipped,
        )
        return tuple(clipped), sat


def px4_torque_scales(scales: ActuatorScales, control_allocation: bool) -> tuple[float, ...]:
    """``k`` with ``u_mixer = k u_px4`` for PX4's normalized roll, pitch, yaw torque.

    PX4 normalizes its mixing matrix columns: roll and pitch share one scale, the norm of the
    larger column divided by ``sqrt(n / 2)``; yaw is divided by its largest entry. v1.13's
    generated mixers count every rotor in ``n`` (``Tools/px_generate_mixers.py``,
    ``normalize_mix_px4``); v1.14's control allocation counts the rotors with a nonzero entry
    (``ControlAllocationPseudoInverse::normalizeControlAllocationMatrix``). On a quad X both
    give 1/sqrt(2): a full PX4 roll command moves the rotors by 0.707 of their range.
    """
    rows = scales.mixer_rows
    norms, counts = [], []
    for c in range(2):
        col = [r[c] for r in rows]
        norms.append(math.sqrt(sum(v * v for v in col)))
        counts.append(sum(1 for v in col if abs(v) > 1e-3) if control_allocation else len(col))
    rp = max(norms[c] / math.sqrt(counts[c] / 2.0) for c in range(2) if counts[c] > 0)
    yaw = max(abs(r[2]) for r in rows)
    return 1.0 / rp, 1.0 / rp, 1.0 / yaw


def arducopter_torque_scales(scales: ActuatorScales) -> tuple[float, ...]:
    """``k`` with ``u_mixer = k u_ap`` for ArduCopter's roll, pitch, yaw motor inputs:
    ``AP_MotorsMatrix::normalise_rpy_factors`` scales each factor column so that its largest
    entry is 0.5 (roll, pitch and yaw separately)."""
    rows = scales.mixer_rows
    return tuple(0.5 / max(abs(r[c]) for r in rows) for c in range(3))


class MotorDelayLine:
    """A pure delay of the motor commands by ``delay_s`` of vehicle time (the SITL's
    ``--actuator-delay-ms``): :meth:`push` a command at ``t``, get back the newest command
    pushed at or before ``t - delay_s`` (the first one until then)."""

    def __init__(self, delay_s: float):
        if not (math.isfinite(delay_s) and delay_s >= 0.0):
            raise ValueError(f"actuator delay must be >= 0 s, got {delay_s!r}")
        self.delay_s = float(delay_s)
        self._queue: deque = deque()

    def push(self, t_s: float, command: tuple[float, ...]) -> tuple[float, ...]:
        if self.delay_s == 0.0:
            return command
        q = self._queue
        q.append((t_s, command))
        due = t_s - self.delay_s + 1e-9
        while len(q) > 1 and q[1][0] <= due:
            q.popleft()
        if q[0][0] <= due:
            return q[0][1]
        return tuple(0.0 for _ in command)  # nothing old enough yet: motors not yet commanded
