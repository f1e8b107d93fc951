"""The vehicle's state as the companion learns it from MAVLink, checked before use.

Converts units at the link boundary (ms and us to s) and refuses, counts and logs what must
never reach the controller: non-finite values, a quaternion that is not a rotation, positions
beyond any flight (1e4 m), timestamps that jump back, and samples that contradict their own
stream (a second line behind the source lock, docs/real-vehicle.md, "Threat model"):

- an attitude that turned, since the previous sample, by more than its own body rates say
  (the rotation R_prev^T R against the mean rate times dt, within 0.05 rad plus half the
  change of rate times dt);
- a position that moved by more than its own velocity says (within 0.1 m plus half the
  change of velocity times dt).

Both checks skip a pair further apart than 0.5 s. Pure: takes decoded messages.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field

from companion.control import so3
from companion.control.linalg3 import mat_t_mul
from companion.control.types import VehicleState

log = logging.getLogger(__name__)

MAX_ABS_POSITION_M = 1e4
MAX_ABS_VELOCITY_M_S = 100.0
MAX_ABS_RATE_RAD_S = 50.0
ATTITUDE_TOLERANCE_RAD = 0.05
POSITION_TOLERANCE_M = 0.1
MAX_PLAUSIBILITY_GAP_S = 0.5
MAX_JUDGED_TURN_RAD = 2.5  # a pair that turned more is not judged (log ambiguity at pi)


@dataclass
class IngestCounters:
    """Accepted samples, and refused ones by kind (``rejected``), with the first refusal's
    full text of each kind (``first``)."""

    accepted: int = 0
    rejected: dict[str, int] = field(default_factory=dict)
    first: dict[str, str] = field(default_factory=dict)

    def reject(self, why: str, kind: str | None = None) -> None:
        kind = kind or why
        n = self.rejected.get(kind, 0) + 1
        self.rejected[kind] = n
        self.first.setdefault(kind, why)
        if n in (1, 10, 100, 1000):
            log.warning("state message rejected (%d so far): %s", n, why)

    def summary(self) -> str:
        """One line: each kind with its count, and the first refusal where it says more."""
        return ", ".join(f"{k} x{n}" + (f" (first: {self.first[k]})" if self.first[k] != k
                                        else "") for k, n in self.rejected.items())


class StateTracker:
    """Latest attitude and position samples, each with the vehicle time it was taken at."""

    def __init__(self):
        self.counters = IngestCounters()
        self.att_t_s: float | None = None
        self.R_body_to_ned = None  # noqa: N815
        self.omega_frd_rad_s = (0.0, 0.0, 0.0)
        self.pos_t_s: float | None = None
        self.pos_ned_m = (0.0, 0.0, 0.0)
        self.vel_ned_m_s = (0.0, 0.0, 0.0)

    def attitude_quaternion(self, msg) -> bool:
        """Take an ATTITUDE_QUATERNION; True if it is a new, valid sample."""
        t = msg.time_boot_ms / 1000.0
        # the checks written out, not as generators: this runs for every sample
        q = q0, q1, q2, q3 = (msg.q1, msg.q2, msg.q3, msg.q4)
        w = w0, w1, w2 = (msg.rollspeed, msg.pitchspeed, msg.yawspeed)
        isfinite = math.isfinite
        if not (isfinite(q0) and isfinite(q1) and isfinite(q2) and isfinite(q3)
                and isfinite(w0) and isfinite(w1) and isfinite(w2)):
            self.counters.reject("non-finite attitude")
            return False
        norm = math.sqrt(sum((q0 * q0, q1 * q1, q2 * q2, q3 * q3)))
        if not 0.9 < norm < 1.1:
            self.counters.reject(f"attitude quaternion norm {norm:.3g}")
            return False
        if abs(w0) > MAX_ABS_RATE_RAD_S or abs(w1) > MAX_ABS_RATE_RAD_S \
                or abs(w2) > MAX_ABS_RATE_RAD_S:
            self.counters.reject("body rate beyond 50 rad/s")
            return False
        if self.att_t_s is not None and t <= self.att_t_s:
            self.counters.reject("attitude time not increasing")
            return False
        r = so3.quaternion_to_rotation(q)
        if self.R_body_to_ned is not None and t - self.att_t_s <= MAX_PLAUSIBILITY_GAP_S:
            why = _attitude_implausible(self.R_body_to_ned, self.omega_frd_rad_s, r, w,
                                        t - self.att_t_s)
            if why:
                self.counters.reject(why, "attitude against its own body rates")
                return False
        self.att_t_s = t
        self.R_body_to_ned = r
        self.omega_frd_rad_s = w
        self.counters.accepted += 1
        return True

    def local_position(self, msg) -> bool:
        """Take a LOCAL_POSITION_NED; True if it is a new, valid sample."""
        t = msg.time_boot_ms / 1000.0
        x = x0, x1, x2 = (msg.x, msg.y, msg.z)
        v = v0, v1, v2 = (msg.vx, msg.vy, msg.vz)
        isfinite = math.isfinite
        if not (isfinite(x0) and isfinite(x1) and isfinite(x2)
                and isfinite(v0) and isfinite(v1) and isfinite(v2)):
            self.counters.reject("non-finite position")
            return False
        if max(abs(x0), abs(x1), abs(x2)) > MAX_ABS_POSITION_M or \
                max(abs(v0), abs(v1), abs(v2)) > MAX_ABS_VELOCITY_M_S:
            self.counters.reject("position or velocity out of any flight's range")
            return False
        if self.pos_t_s is not None and t < self.pos_t_s:
            self.counters.reject("position time went back")
            return False
        if self.pos_t_s is not None and t - self.pos_t_s <= MAX_PLAUSIBILITY_GAP_S:
            why = _position_implausible(self.pos_ned_m, self.vel_ned_m_s, x, v, t - self.pos_t_s)
            if why:
                self.counters.reject(why, "position against its own velocity")
                return False
        self.pos_t_s = t
        self.pos_ned_m, self.vel_ned_m_s = x, v
        self.counters.accepted += 1
        return True

    def reset_clock(self) -> None:
        """The vehicle restarted (its clock went back): forget the samples."""
        self.att_t_s = self.pos_t_s = None
        self.R_body_to_ned = None

    @property
    def implausible(self) -> int:
        """Samples refused because they contradicted their own stream."""
        return sum(n for why, n in self.counters.rejected.items() if "against its own" in why)

    @property
    def has_state(self) -> bool:
        return self.att_t_s is not None and self.pos_t_s is not None

    def state(self) -> VehicleState:
        """The state at the newest attitude sample's time.

        The position sample is moved to that time with its own velocity,
        x(t_att) = x(t_pos) + v(t_pos) (t_att - t_pos): attitude and position come in separate
        messages, and a link that delays or reorders them (or a position stream slower than
        the attitude stream) would otherwise hand the controller a position that is stale by a
        varying 0 to 20 ms: at 1 m/s a centimetre-scale jump the filters differentiate into
        moment spikes. The stale-position watchdog bounds the stretch (200 ms by default).
        """
        x, v = self.pos_ned_m, self.vel_ned_m_s
        dt = self.att_t_s - self.pos_t_s
        if dt:
            x = (x[0] + v[0] * dt, x[1] + v[1] * dt, x[2] + v[2] * dt)
        return VehicleState(self.att_t_s, x, v, self.R_body_to_ned, self.omega_frd_rad_s)


def _attitude_implausible(r0, w0, r1, w1, dt: float) -> str | None:
    mean = ((w0[0] + w1[0]) * 0.5 * dt, (w0[1] + w1[1]) * 0.5 * dt, (w0[2] + w1[2]) * 0.5 * dt)
    if math.hypot(*mean) > MAX_JUDGED_TURN_RAD:
        return None  # near half a turn the rotation's log is ambiguous: not judged
    turned = so3.log(mat_t_mul(r0, r1))  # body axes, rad
    err = math.dist(turned, mean)
    tol = ATTITUDE_TOLERANCE_RAD + 0.5 * math.dist(w0, w1) * dt
    if err <= tol:
        return None
    return (f"attitude turned {math.degrees(math.hypot(*turned)):.1f} deg in "
            f"{1e3 * dt:.0f} ms against its own body rates (implausible)")


def _position_implausible(x0, v0, x1, v1, dt: float) -> str | None:
    moved = (x1[0] - x0[0], x1[1] - x0[1], x1[2] - x0[2])
    mean = ((v0[0] + v1[0]) * 0.5 * dt, (v0[1] + v1[1]) * 0.5 * dt, (v0[2] + v1[2]) * 0.5 * dt)
    err = math.dist(moved, mean)
    if err <= POSITION_TOLERANCE_M + 0.5 * math.dist(v0, v1) * dt:
        return None
    return (f"position moved {math.hypot(*moved):.2f} m in {1e3 * dt:.0f} ms against its own "
            "velocity (implausible)")
