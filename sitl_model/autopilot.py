"""The emulated autopilot: arming, modes, offboard/guided setpoints, failsafes, and which
controller flies the vehicle in each mode. No MAVLink encoding here (``mavlink_handler``
translates messages, ``setpoint_messages`` decodes setpoints); every refusal returns the
reason a user reads. docs/conformance.md, "Flight control" lists each behaviour with its source.

PX4 profile (``self.version``: v1.13 to v1.16 semantics, see ``sitl_model.versions``):
- OFFBOARD is available while the newest offboard setpoint is at most COM_OF_LOSS_T old, so
  one setpoint is enough to enter it (v1.13 ``Commander::offboard_control_update``, whose
  hysteresis delays only the loss; v1.14+ ``OffboardChecks::checkAndReport``). Arming in
  OFFBOARD needs the same. Setpoints missing for COM_OF_LOSS_T: failsafe to COM_OBL_RC_ACT
  (4 Land, else Hold).
- In OFFBOARD: SET_ACTUATOR_CONTROL_TARGET group 0 goes to the mixer on v1.13 only (v1.14
  has no handler: ignored); SET_ATTITUDE_TARGET flies PX4's attitude and rate loops
  (:class:`~sitl_model.attitude_control.Px4InnerLoop`), or with ATTITUDE_IGNORE the rate loop
  alone on the body rates; SET_POSITION_TARGET_LOCAL_NED the SITL's position controller.
ArduPilot profile (ArduCopter):
- GUIDED and GUIDED_NOGPS take SET_ATTITUDE_TARGET (only in those modes): a quaternion flies
  ``input_quaternion``, ATTITUDE_IGNORE the body rates (``input_rate_bf_roll_pitch_yaw``),
  both through ArduCopter's attitude and rate loops
  (:class:`~sitl_model.attitude_control.ArduCopterInnerLoop`). Thrust is thrust with
  GUID_OPTIONS bit 3, else a climb rate (0.5 holds, above climbs to WPNAV_SPEED_UP, below
  descends to WPNAV_SPEED_DN). Older than GUID_TIMEOUT: level at the current heading, zero
  climb. A malformed target (THROTTLE_IGNORE, a non-unit quaternion, some rates ignored)
  stops the vehicle where it is, as ``ModeGuided::init`` does. SET_ACTUATOR_CONTROL_TARGET is
  ignored, with one STATUSTEXT saying so.
Both: HOLD/LOITER, TAKEOFF and LAND are flown by the SITL's own position controller
(:mod:`sitl_model.flight_control`) on top of the profile's attitude and rate loops. Motor
commands pass a delay line of ``actuator_delay_s`` (vehicle time) before the motors.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

from companion.control import so3
from companion.link.autopilot_modes import AutopilotKind, FlightMode, flight_mode_name, modes_of
from sitl_model.attitude_control import ArduCopterInnerLoop, Px4InnerLoop
from sitl_model.flight_control import PositionController, PositionSetpoint
from sitl_model.mixer import NO_SATURATION, Mixer, MotorDelayLine, actuator_scales
from sitl_model.params import param_store
from sitl_model.versions import px4_has_actuator_setpoints

log = logging.getLogger(__name__)

STREAM_GAP_S = 0.5  # lockstep: a setpoint stream is alive while setpoints are this fresh
OFFBOARD_KINDS = ("actuator", "attitude", "rates", "position")
IDLE_THRUST = 0.05  # normalized collective of armed motors on the ground
GUIDED_CLIMB_GAIN = 2.0  # 1/s: collective per m/s of climb-rate error (ArduPilot climb mode)


@dataclass
class Setpoint:
    """One decoded setpoint. ``kind``: "actuator" (PX4 v1.13), "attitude" (PX4: ``q`` and
    ``yaw_rate_ff`` about the world z axis; ArduPilot: ``q``, or None for body rates, with
    ``rates`` = ang_vel_body), "rates" (PX4 vehicle_rates_setpoint: ``rates``, an ignored
    axis None until the autopilot latches it to the measured rate), "position"."""

    kind: str
    t_s: float
    controls: tuple = ()  # actuator: (roll, pitch, yaw, thrust)
    q: tuple | None = (1.0, 0.0, 0.0, 0.0)  # quaternion wxyz, body FRD -> NED
    rates: tuple = (0.0, 0.0, 0.0)  # rad/s, body FRD
    thrust: float = 0.0  # normalized collective (ArduPilot: when use_thrust)
    yaw_rate_ff: float | None = None  # PX4 attitude: yaw_sp_move_rate (rad/s)
    use_thrust: bool = True  # ArduPilot: thrust is thrust (GUID_OPTIONS bit 3)
    climb_rate_m_s: float = 0.0  # ArduPilot, not use_thrust: climb rate (up positive)
    position: PositionSetpoint | None = None


class Autopilot:
    """State machine of one emulated autopilot flying ``physics`` (a GroundedPhysics)."""

    def __init__(self, profile: AutopilotKind, vehicle, physics, version: tuple[int, int, int],
                 rate_bandwidth_scale: float = 1.0, actuator_delay_s: float = 0.0):
        self.profile = profile
        self.rate_bandwidth_scale = rate_bandwidth_scale
        self.actuator_delay_s = actuator_delay_s
        self.vehicle = vehicle
        self.physics = physics
        self.version = version
        self.scales = actuator_scales(vehicle)
        self.params = param_store(profile.value, hover_thrust=vehicle.weight_N
                                  / self.scales.max_collective_thrust_N)
        self.mixer = Mixer(vehicle)
        if profile is AutopilotKind.PX4:
            self.inner = Px4InnerLoop(self.scales, self.params, version, rate_bandwidth_scale)
        else:
            self.inner = ArduCopterInnerLoop(self.scales, self.params, rate_bandwidth_scale)
        self.delay_line = MotorDelayLine(actuator_delay_s)
        self._saturation = NO_SATURATION
        self.ignored_setpoints = 0  # setpoints the emulated version has no use for
        self.position_ctrl = PositionController(vehicle, self.scales)
        self.hover_thrust = vehicle.weight_N / self.scales.max_collective_thrust_N
        self.armed = False
        self.mode = FlightMode.HOLD  # PX4 Hold / ArduCopter LOITER: needs no RC
        self.setpoint: Setpoint | None = None
        self.hold_target: tuple | None = None
        self.takeoff_alt_m = 2.5
        self.landed_since_t: float | None = None
        self.flown_since_armed = False  # PX4 disarms a vehicle that never took off later
        self.events: list[tuple[int, str]] = []  # (severity, text) for STATUSTEXT
        self.actuator_warned = False
        self.failsafe_reason: str | None = None
        self.crash_reported = False
        self.last_attitude_target = ((1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.0)

    # --- events --------------------------------------------------------------------------

    def say(self, text: str, severity: int = 6) -> None:
        """Queue a STATUSTEXT (severity: 6 info, 4 warning, 2 critical)."""
        self.events.append((severity, text))

    @property
    def mode_label(self) -> str:
        return flight_mode_name(self.profile, self.mode)

    def _set_mode(self, mode: FlightMode, t: float, why: str = "") -> None:
        leaving_takeoff = self.mode is FlightMode.TAKEOFF
        if mode is not self.mode:
            self.mode = mode
            self.say(f"Mode {self.mode_label}{': ' + why if why else ''}", 6 if not why else 4)
        if leaving_takeoff and mode in (FlightMode.HOLD, FlightMode.GUIDED) \
                and self.hold_target is not None:
            return  # hold the takeoff altitude itself, not where the climb was called done
        x = self.physics.pos_ned_m
        yaw = so3.rotation_to_euler(self.physics.R_body_to_ned)[2]
        self.hold_target = (x, yaw)
        if mode is FlightMode.TAKEOFF:
            self.hold_target = ((x[0], x[1], self.physics.ground_z_ned_m - self.takeoff_alt_m),
                                yaw)
        self._reset_controllers()

    def _reset_controllers(self) -> None:
        """No integrator or setpoint history carries over into a new mode or flight."""
        self.inner.reset()
        self.position_ctrl.reset()

    # --- commands --------------------------------------------------------------------------

    def arm(self, arm: bool, force: bool, t: float) -> str | None:
        """Arm or disarm; returns None, or why it was refused."""
        p = self.physics
        if arm:
            if self.armed:
                return None
            if p.crashed:
                return "Arming denied: crash detected, restart the vehicle"
            if not p.on_ground and not force:
                return "Arming denied: vehicle not landed"
            if self.profile is AutopilotKind.PX4 and self.mode is FlightMode.OFFBOARD \
                    and not self._offboard_available(t):
                return ("Arming denied: no offboard setpoints in the last "
                        f"COM_OF_LOSS_T = {self.params['COM_OF_LOSS_T']:g} s")
            self.armed = True
            self.landed_since_t = t
            self.flown_since_armed = False
            self._reset_controllers()
            self.say("Armed")
            return None
        if not self.armed:
            return None
        if not p.on_ground and not force:
            return "Disarming denied: vehicle in air (force-disarm with param2 = 21196)"
        self.armed = False
        self.say("Disarmed" + (" (forced)" if force else ""))
        return None

    def request_mode(self, mode: FlightMode | None, t: float) -> str | None:
        if mode is None or mode not in modes_of(self.profile):
            return f"Mode not supported by this {self.profile.value} emulation"
        if mode is FlightMode.OFFBOARD and not self._offboard_available(t):
            return ("Switching to Offboard rejected: no offboard setpoint in the last "
                    f"COM_OF_LOSS_T = {self.params['COM_OF_LOSS_T']:g} s (send one first)")
        self.failsafe_reason = None
        self._set_mode(mode, t)
        return None

    def takeoff(self, altitude_m: float, t: float) -> str | None:
        if not self.armed:
            return "Takeoff denied: arm first"
        if not self.physics.on_ground:
            return "Takeoff denied: already flying"
        if self.profile is AutopilotKind.ARDUPILOT and self.mode is not FlightMode.GUIDED:
            return "Takeoff denied: switch to GUIDED first"
        default = (self.params["MIS_TAKEOFF_ALT"] if self.profile is AutopilotKind.PX4
                   else self.params["PILOT_TKOFF_ALT"] / 100.0)
        self.takeoff_alt_m = altitude_m if math.isfinite(altitude_m) and altitude_m > 0 \
            else default
        self._set_mode(FlightMode.TAKEOFF, t)
        return None

    def land(self, t: float) -> str | None:
        self._set_mode(FlightMode.LAND, t)
        return None

    def accept_setpoint(self, sp: Setpoint) -> None:
        if sp.kind == "actuator" and self.profile is AutopilotKind.ARDUPILOT:
            if not self.actuator_warned:
                self.say("SET_ACTUATOR_CONTROL_TARGET ignored: ArduPilot does not support it; "
                         "use SET_ATTITUDE_TARGET in GUIDED", 4)
                self.actuator_warned = True
            return
        if sp.kind == "actuator" and not px4_has_actuator_setpoints(self.version):
            # PX4 v1.14+ has no handler for it (PR 20837): dropped like any unknown message
            self.ignore_setpoint("SET_ACTUATOR_CONTROL_TARGET: no handler in PX4 "
                                 f"{'.'.join(map(str, self.version))}")
            return
        if sp.kind == "rates" and None in sp.rates:  # mc_rate_control: NaN -> current rate
            w = self.physics.omega_frd_rad_s
            sp.rates = tuple(w[i] if r is None else r for i, r in enumerate(sp.rates))
        self.setpoint = sp

    def ignore_setpoint(self, why: str) -> None:
        """A setpoint the emulated autopilot drops silently (counted; logged once)."""
        self.ignored_setpoints += 1
        if self.ignored_setpoints == 1:
            log.info("setpoint ignored, as the emulated autopilot does: %s", why)

    def guided_stop(self, t: float, why: str) -> None:
        """ArduCopter ``ModeGuided::init(true)`` on a target it cannot use: stop and hold
        where the vehicle is (velocity control, zero velocity)."""
        self.setpoint = None
        self.hold_target = (self.physics.pos_ned_m,
                            so3.rotation_to_euler(self.physics.R_body_to_ned)[2])
        self.ignore_setpoint(why)

    def _stream_active(self, t: float) -> bool:
        sp = self.setpoint
        return sp is not None and t - sp.t_s <= STREAM_GAP_S

    def _offboard_available(self, t: float) -> bool:
        """PX4: an offboard setpoint at most COM_OF_LOSS_T old (module docstring)."""
        sp = self.setpoint
        return sp is not None and sp.kind in OFFBOARD_KINDS \
            and t - sp.t_s <= self.params["COM_OF_LOSS_T"]

    def streaming(self, t: float) -> bool:
        """A setpoint stream is alive (lockstep waits for it)."""
        return self._stream_active(t)

    # --- the control step ------------------------------------------------------------------

    def update(self, t: float, dt: float) -> None:
        """Supervise (failsafes, landing, crash) and command the motors for the next dt."""
        p = self.physics
        if p.crashed and not self.crash_reported:
            self.crash_reported = True
            self.armed = False
            self.say(f"Crash detected: {p.crash_report}", 2)
        self._supervise(t)
        if not self.armed:
            p.set_rotor_commands(self.delay_line.push(t, (0.0,) * self.vehicle.rotor_count))
            return
        controls = self._controls(t, dt)
        thrusts, self._saturation = self.mixer.mix(*controls)
        self.inner.set_mixer_saturation(self._saturation)
        p.set_rotor_commands(self.delay_line.push(t, thrusts))

    def _supervise(self, t: float) -> None:
        sp, p = self.setpoint, self.physics
        if self.mode is FlightMode.OFFBOARD:
            loss_t = self.params["COM_OF_LOSS_T"]
            if sp is None or t - sp.t_s > loss_t:
                action = FlightMode.LAND if self.params["COM_OBL_RC_ACT"] == 4 \
                    else FlightMode.HOLD
                self.failsafe_reason = f"offboard setpoints lost for {loss_t:g} s"
                self._set_mode(action, t, f"failsafe, {self.failsafe_reason}")
        if self.mode is FlightMode.TAKEOFF and self.hold_target is not None:
            if abs(p.pos_ned_m[2] - self.hold_target[0][2]) < 0.1:
                self._set_mode(FlightMode.HOLD if self.profile is AutopilotKind.PX4
                               else FlightMode.GUIDED, t)
        if self.armed and p.on_ground and self.mode in (FlightMode.LAND, FlightMode.HOLD,
                                                        FlightMode.POSCTL):
            if self.landed_since_t is None:
                self.landed_since_t = t
            if self.profile is AutopilotKind.PX4:  # armed on the ground, never flown: pre-flight
                delay = self.params["COM_DISARM_LAND" if self.flown_since_armed
                                    else "COM_DISARM_PRFLT"]
            else:
                delay = self.params["DISARM_DELAY"]
            if self.mode is FlightMode.LAND:  # landing completes with a disarm, as both do
                delay = 0.5 if self.profile is AutopilotKind.ARDUPILOT else max(delay, 0.5)
            if delay >= 0 and t - self.landed_since_t >= delay:
                self.armed = False
                self.say("Landed: disarmed")
        elif not p.on_ground:
            self.landed_since_t = None
            self.flown_since_armed = True

    def _controls(self, t: float, dt: float) -> tuple[float, float, float, float]:
        p = self.physics
        state = p.vehicle_state()
        mode, sp = self.mode, self.setpoint
        if p.on_ground and mode in (FlightMode.HOLD, FlightMode.POSCTL, FlightMode.LAND):
            return (0.0, 0.0, 0.0, IDLE_THRUST)
        if mode is FlightMode.OFFBOARD and sp is not None:
            if sp.kind == "actuator":
                self.last_attitude_target = (so3.rotation_to_quaternion(p.R_body_to_ned),
                                             (0.0, 0.0, 0.0), sp.controls[3])
                return sp.controls
            if sp.kind == "attitude":
                self.last_attitude_target = (sp.q, (0.0, 0.0, sp.yaw_rate_ff or 0.0),
                                             sp.thrust)
                return self._inner(dt, state, sp.thrust, q_sp=sp.q, yawspeed_ff=sp.yaw_rate_ff)
            if sp.kind == "rates":
                self.last_attitude_target = (so3.rotation_to_quaternion(p.R_body_to_ned),
                                             sp.rates, sp.thrust)
                return self._inner(dt, state, sp.thrust, rate_sp=sp.rates)
            if sp.kind == "position" and sp.position is not None:
                return self._fly_position(dt, state, sp.position)
        if mode in (FlightMode.GUIDED, FlightMode.GUIDED_NOGPS):
            return self._fly_guided(t, dt, state)
        return self._fly_position(dt, state, self._mode_setpoint())

    def _inner(self, dt, state, thrust, **target):
        """The profile's attitude and rate loops (sitl_model.attitude_control)."""
        q = so3.rotation_to_quaternion(state.R_body_to_ned)
        return self.inner.update(dt, q, state.omega_frd_rad_s, thrust,
                                 landed=self.physics.on_ground, **target)

    def _mode_setpoint(self) -> PositionSetpoint:
        target, yaw = self.hold_target or (self.physics.pos_ned_m, 0.0)
        if self.mode is FlightMode.LAND:
            speed = (self.params["MPC_LAND_SPEED"] if self.profile is AutopilotKind.PX4
                     else self.params["LAND_SPEED"] / 100.0)
            return PositionSetpoint((target[0], target[1], None), (0.0, 0.0, speed), yaw)
        if self.mode is FlightMode.TAKEOFF:
            climb = self.params["MPC_TKO_SPEED"] if self.profile is AutopilotKind.PX4 else 1.5
            return PositionSetpoint(target, (0.0, 0.0, 0.0), yaw, max_up_m_s=climb)
        return PositionSetpoint(target, (0.0, 0.0, 0.0), yaw)

    def _fly_position(self, dt, state, setpoint: PositionSetpoint):
        q, thrust = self.position_ctrl.update(dt, state, setpoint)
        self.last_attitude_target = (q, (0.0, 0.0, 0.0), thrust)
        return self._inner(dt, state, thrust, q_sp=q)

    def _fly_guided(self, t: float, dt: float, state):
        """ArduCopter ModeGuided angle control (mode_guided.cpp, angle_control_run)."""
        sp = self.setpoint
        if sp is None or sp.kind != "attitude":
            return self._fly_position(dt, state, self._mode_setpoint())
        if t - sp.t_s <= self.params["GUID_TIMEOUT"]:
            q, rates, use_thrust = sp.q, sp.rates, sp.use_thrust
            value = sp.thrust if use_thrust else sp.climb_rate_m_s
        else:  # GUID_TIMEOUT: level at the attitude target's heading, no rates, zero climb
            target = getattr(self.inner, "target", None)
            r = so3.quaternion_to_rotation(target) if target else state.R_body_to_ned
            yaw = so3.rotation_to_euler(r)[2]
            q = so3.rotation_to_quaternion(so3.euler_to_rotation(0.0, 0.0, yaw))
            rates, use_thrust, value = (0.0, 0.0, 0.0), False, 0.0
        if use_thrust:
            thrust = min(max(value, 0.0), 1.0)
        else:  # the SITL's simple climb-rate loop stands in for AC_PosControl's z axis
            climb = -state.vel_ned_m_s[2]
            tilt_cos = max(state.R_body_to_ned[8], 0.3)
            thrust = (self.hover_thrust + GUIDED_CLIMB_GAIN * (value - climb)
                      * self.hover_thrust / 9.80665) / tilt_cos
            thrust = min(max(thrust, 0.0), 1.0)
        q_tlm = q if q is not None else (getattr(self.inner, "target", None)
                                          or so3.rotation_to_quaternion(state.R_body_to_ned))
        self.last_attitude_target = (q_tlm, rates, thrust)
        return self._inner(dt, state, thrust, q_sp=q, ang_vel_body=rates)
