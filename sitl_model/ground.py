"""Ground contact for the SITL: a flat ground plane, landing, resting, take-off and crashes.

The ground is the horizontal plane ``z = ground_z_ned_m`` (NED, z **down**): the vehicle is
above it while ``z < ground_z_ned_m`` and never goes below it (``z > ground_z_ned_m``).

Contact model (simple and deterministic, not a compliant contact):

- **Rest.** On the ground the vehicle sits still, exactly: ``z = ground``, ``v = 0``, roll and
  pitch level (yaw kept), ``Omega = 0``, for as long as the net vertical force with the vehicle
  at rest (gravity, the rotors' thrust ``f`` along ``-z_B``, the external force and the drag of
  a vertical wind) points down or is zero, i.e. while the rotors' lift does not exceed the weight.
  Horizontal forces are held by static friction and moments by the landing gear: both are
  ignored. The accelerometer of a resting vehicle reads ``R^T (-g e3)`` (support force).
- **Take-off.** As soon as the lift exceeds the weight the vehicle leaves its rest pose and
  flies normally (the parent integrator).
- **Touchdown.** When a flying vehicle reaches the plane it is put back on it and its vertical
  velocity is removed. If its lift is below its weight it comes to rest at once (the rest model
  above: horizontal velocity gone, attitude level). If the rotors still hold it up (a skimming
  touch) it keeps flying, with its horizontal velocity damped by ground friction
  (``exp(-h / 0.05 s)`` per contact step).
- **Crash.** Touching down faster than ``crash_speed_m_s`` downward, tilted more than
  ``crash_tilt_deg``, or upside down (body z axis pointing up) is a crash: ``crashed`` becomes
  True, ``crash_report`` says why, and the vehicle lies still where and as it hit, whatever the
  motors do, until :meth:`GroundedPhysics.reset_crash` (which rights it) or ``set_state``.

Speed: far from the ground (more than 0.5 m above it, and unable to reach it within the batch
even at a conservative bound on the downward acceleration) a whole batch of steps goes to the
parent's fast integrator in one call; near or on the ground the batch is integrated step by step
and contact is resolved after each step. A resting vehicle whose lift stays below its weight for
the whole batch (the motor lag is monotone) is also advanced in one call, then put back at rest.
"""

from __future__ import annotations

import logging
import math

from companion.control.constants import GRAVITY_M_S2
from companion.control.linalg3 import ZERO3, Vec3
from companion.control.linalg3 import mat_mul as _mat_mul
from companion.control.so3 import euler_to_rotation
from companion.vehicle import VehicleModel
from sitl_model.physics import MultirotorPhysics, RigidBodyState

logger = logging.getLogger(__name__)

NEAR_GROUND_M = 0.5  # closer than this, integrate step by step
FRICTION_TIME_CONSTANT_S = 0.05  # horizontal velocity decay while skimming the ground
_CONTACT_TOL_M = 1e-9  # a state this close to the plane is on it
_BOUND_SAFETY = 1.5  # margin on the downward acceleration bound of the batch test


class GroundedPhysics(MultirotorPhysics):
    """:class:`MultirotorPhysics` over a flat ground plane (module docstring for the model).

    Parameters (besides those of :class:`MultirotorPhysics`)
    ----------
    ground_z_ned_m : NED z of the ground plane (m); the vehicle stays at ``z <= ground_z_ned_m``.
    crash_speed_m_s : touching down faster than this downward (m/s) is a crash.
    crash_tilt_deg : touching down tilted more than this (deg, body z axis from the vertical) is
        a crash; touching down upside down (tilt above 90 deg) always is.

    ``initial_state`` defaults to at rest on the ground below the origin.
    """

    def __init__(
        self,
        vehicle: VehicleModel,
        *,
        ground_z_ned_m: float = 0.0,
        crash_speed_m_s: float = 3.0,
        crash_tilt_deg: float = 60.0,
        initial_state: RigidBodyState | None = None,
        **kwargs,
    ):
        if not math.isfinite(ground_z_ned_m):
            raise ValueError(f"ground_z_ned_m must be finite, got {ground_z_ned_m!r}")
        if not (math.isfinite(crash_speed_m_s) and crash_speed_m_s > 0.0):
            raise ValueError(f"crash_speed_m_s must be > 0, got {crash_speed_m_s!r}")
        if not (math.isfinite(crash_tilt_deg) and 0.0 < crash_tilt_deg <= 180.0):
            raise ValueError(f"crash_tilt_deg must be in (0, 180], got {crash_tilt_deg!r}")
        self._ground = float(ground_z_ned_m)
        self.crash_speed_m_s = float(crash_speed_m_s)
        self.crash_tilt_deg = float(crash_tilt_deg)
        self._on_ground = False
        self._crashed = False
        self._crash_report: str | None = None
        self._touchdown_speed: float | None = None
        self._rest_x: Vec3 = (0.0, 0.0, self._ground)
        self._rest_rp = None
        if initial_state is None:
            initial_state = RigidBodyState(pos_ned_m=(0.0, 0.0, self._ground))
        super().__init__(vehicle, initial_state=initial_state, **kwargs)
        self._thrust_bound = vehicle.max_total_thrust_N * self._inv_mass

    # --- public state ---------------------------------------------------------------------

    @property
    def ground_z_ned_m(self) -> float:
        """NED z of the ground plane (m)."""
        return self._ground

    @property
    def on_ground(self) -> bool:
        """Landed: at rest on the ground (also after a crash)."""
        return self._on_ground

    @property
    def crashed(self) -> bool:
        return self._crashed

    @property
    def crash_report(self) -> str | None:
        """Why and when the vehicle crashed, or None."""
        return self._crash_report

    @property
    def touchdown_speed_m_s(self) -> float | None:
        """Downward speed (m/s) at the last touchdown, None before any."""
        return self._touchdown_speed

    def set_state(self, state: RigidBodyState) -> None:
        """As :meth:`MultirotorPhysics.set_state`, and clears a crash. A state on the plane
        (not moving up) is at rest there, levelled; a state below the plane raises ValueError."""
        z = float(state.pos_ned_m[2])
        if z > self._ground + _CONTACT_TOL_M:
            raise ValueError(
                f"state is {z - self._ground:g} m below the ground (z = {z:g} m > ground_z_ned_m"
                f" = {self._ground:g} m; NED z points down)"
            )
        super().set_state(state)
        self._crashed = False
        self._crash_report = None
        self._on_ground = False
        if z >= self._ground - _CONTACT_TOL_M and state.vel_ned_m_s[2] >= 0.0:
            self._come_to_rest()

    def reset_crash(self) -> None:
        """Clear a crash: the vehicle is put upright at rest where it lies (yaw kept)."""
        if not self._crashed:
            return
        self._crashed = False
        self._crash_report = None
        self._come_to_rest()

    def acceleration_ned_m_s2(self) -> Vec3:
        """As the parent's; zero while resting on the ground."""
        return ZERO3 if self._on_ground else super().acceleration_ned_m_s2()

    # --- integration ----------------------------------------------------------------------

    def _integrate(self, n: int, h: float) -> None:
        step = super()._integrate
        while n > 0:
            if self._crashed:
                step(n, h)  # time, motors and wind move on; the body does not
                self._pin()
                return
            if self._on_ground:
                if self._rests_through(n, h):
                    step(n, h)
                    self._pin()
                    return
                if self._rest_accel_z(self._thrust_now(), 1.0) >= 0.0:
                    step(1, h)
                    self._pin()
                else:  # lift-off from the rest pose
                    self._on_ground = False
                    step(1, h)
                    self._resolve_contact(h)
                n -= 1
                continue
            m = max(self._clear_steps(n, h), 1)
            step(m, h)
            n -= m
            self._resolve_contact(h)

    def _thrust_now(self) -> float:
        return self._total_thrust(self._decay)

    def _cos_tilt(self) -> float:
        """NED z component of the body z axis: 1 level, < 0 upside down."""
        r = self._rp
        q0, q1, q2 = self._thrust_dir_p
        return r[6] * q0 + r[7] * q1 + r[8] * q2

    def _rest_accel_z(self, thrust_N: float, cos_tilt: float) -> float:
        """Vertical acceleration (m/s^2, down) of the vehicle held still on the ground."""
        return (GRAVITY_M_S2 + self._ext_acc[2] - thrust_N * self._inv_mass * cos_tilt
                + self._drag_k * self._wind[2])

    def _rests_through(self, n: int, h: float) -> bool:
        """The lift stays at most the weight for all ``n`` steps (so rest holds throughout)."""
        if self._wind_fn is not None and self._drag_k != 0.0:
            return False  # the wind's vertical drag may change within the batch
        if self._rest_accel_z(self._thrust_now(), 1.0) < 0.0:
            return False
        lag = self._decay_per_step if h == self.dt_s else self._decay_factor(h)
        f_top = self._max_total_thrust(self._decay * lag**n, self._decay)
        return self._rest_accel_z(f_top, 1.0) >= 0.0

    def _clear_steps(self, n: int, h: float) -> int:
        """How many of ``n`` steps surely cannot reach the ground (0 when near it)."""
        d = self._ground - self._x[2]
        if d <= NEAR_GROUND_M:
            return 0
        vz = self._v[2]
        a = _BOUND_SAFETY * (
            GRAVITY_M_S2 + abs(self._ext_acc[2]) + self._thrust_bound
            + self._drag_k * (abs(vz) + abs(self._wind[2]))
        )
        u = max(vz, 0.0)
        t = n * h
        if u * t + 0.5 * a * t * t < d:
            return n
        t_max = 2.0 * d / (u + math.sqrt(u * u + 2.0 * a * d))  # root of u t + a t^2 / 2 = d
        return min(n, int(t_max / h))

    def _resolve_contact(self, h: float) -> None:
        x0, x1, z = self._x
        if z < self._ground:
            return
        v0, v1, v2 = self._v
        self._touchdown_speed = max(v2, 0.0)
        cos_t = self._cos_tilt()
        tilt_deg = math.degrees(math.acos(min(max(cos_t, -1.0), 1.0)))
        reasons = []
        if v2 > self.crash_speed_m_s:
            reasons.append("too fast")
        if tilt_deg > self.crash_tilt_deg:
            reasons.append("too tilted")
        if cos_t < 0.0:
            reasons.append("upside down")
        if reasons:
            self._crash(reasons, v2, tilt_deg)
        elif self._rest_accel_z(self._thrust_now(), cos_t) >= 0.0:
            self._come_to_rest()
        else:  # skimming: the rotors hold it up; friction on the horizontal velocity
            damp = math.exp(-h / FRICTION_TIME_CONSTANT_S)
            self._x = (x0, x1, self._ground)
            self._v = (v0 * damp, v1 * damp, min(v2, 0.0))

    def _crash(self, reasons: list[str], speed: float, tilt_deg: float) -> None:
        x0, x1, _ = self._x
        self._crash_report = (
            f"crash at t = {self._t:.3f} s ({', '.join(reasons)}): downward speed "
            f"{speed:.2f} m/s (limit {self.crash_speed_m_s:.2f}), tilt {tilt_deg:.1f} deg "
            f"(limit {self.crash_tilt_deg:.1f}), at N {x0:.2f} m, E {x1:.2f} m"
        )
        logger.warning("SITL vehicle %s", self._crash_report)
        self._crashed = True
        self._on_ground = True
        self._rest_x = (x0, x1, self._ground)
        self._rest_rp = self._rp  # lies as it hit
        self._pin()

    def _come_to_rest(self) -> None:
        x0, x1, _ = self._x
        r = self.R_body_to_ned
        yaw = math.atan2(r[3], r[0])
        level = euler_to_rotation(0.0, 0.0, yaw)
        self._rest_rp = level if self._q_is_identity else _mat_mul(level, self._q)
        self._rest_x = (x0, x1, self._ground)
        self._on_ground = True
        self._pin()

    def _pin(self) -> None:
        """Hold the body in its rest pose (motors, time and wind are the parent's)."""
        self._x = self._rest_x
        self._v = ZERO3
        self._rp = self._rest_rp
        self._pi = ZERO3
