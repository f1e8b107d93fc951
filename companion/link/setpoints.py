"""The setpoints the companion sends: actuator (SET_ACTUATOR_CONTROL_TARGET), attitude
(SET_ATTITUDE_TARGET with R_d, Omega_d and thrust) or body rates (SET_ATTITUDE_TARGET with the
attitude ignored: the attitude law's rates and thrust), each stamped with the vehicle time of
the state it answers, so the autopilot can drop one that arrives after a newer one. Thrust is
always given: recent PX4 ignores attitude and rate setpoints without it."""

from __future__ import annotations

from companion.control import so3
from companion.control.types import Command
from companion.link.mavlink2 import mav
from companion.link.output import Output
from companion.vehicle.allocation import ActuatorAllocation
from companion.vehicle.model import VehicleModel


class SetpointSender:
    def __init__(self, link, vehicle: VehicleModel, target_system: int):
        self.link = link
        self.allocation = ActuatorAllocation(vehicle)
        self.hover_thrust = self.allocation.thrust_to_normalized(vehicle.weight_N)
        # SET_ATTITUDE_TARGET's thrust map, f (N) -> [0, 1]; the flight installs its
        # hover-thrust scale here (companion/flight/thrust_scale.py)
        self.thrust_to_normalized = self.allocation.thrust_to_normalized
        self.target_system = target_system

    def hold(self, output: Output, t_s: float, R_body_to_ned, airborne: bool) -> None:  # noqa: N803
        """A setpoint that holds the current state, so the switch makes no jump: no thrust
        on the ground; in the air, hover thrust at the current attitude."""
        thrust = self.hover_thrust if airborne else 0.0
        if output is Output.ACTUATOR:
            self.actuator(t_s, (0.0, 0.0, 0.0, thrust))
        elif output is Output.RATES:
            self.rates(t_s, (0.0, 0.0, 0.0), thrust)
        else:
            self.attitude(t_s, so3.rotation_to_quaternion(R_body_to_ned), (0.0, 0.0, 0.0),
                          thrust)

    def command(self, output: Output, t_s: float, cmd: Command) -> None:
        """The controller's command: moments and thrust mixed to normalised actuator
        controls; R_d, Omega_d and the normalised thrust (never below 0); or the attitude
        law's body rates and the normalised thrust."""
        if output is Output.ACTUATOR:
            self.actuator(t_s, self.allocation.to_controls(cmd.thrust_N, cmd.moment_frd_Nm))
        elif output is Output.RATES:
            self.rates(t_s, cmd.body_rates_frd_rad_s,
                       self.thrust_to_normalized(max(cmd.thrust_N, 0.0)))
        else:
            self.attitude(t_s, so3.rotation_to_quaternion(cmd.R_d), cmd.omega_d_frd_rad_s,
                          self.thrust_to_normalized(max(cmd.thrust_N, 0.0)))

    def actuator(self, t_s: float, controls) -> None:
        self.link.send(self.link.mav.set_actuator_control_target_encode(
            int(t_s * 1e6), 0, self.target_system, 1, [*controls, 0.0, 0.0, 0.0, 0.0]))

    def attitude(self, t_s: float, q, rates, thrust: float) -> None:
        self.link.send(self.link.mav.set_attitude_target_encode(
            int(t_s * 1e3) & 0xFFFFFFFF, self.target_system, 1, 0, list(q), rates[0],
            rates[1], rates[2], thrust))

    def rates(self, t_s: float, rates, thrust: float) -> None:
        """Body rates (rad/s, FRD) and normalised thrust; the quaternion is ignored (sent as
        the identity, a valid rotation for autopilots that check it anyway)."""
        self.link.send(self.link.mav.set_attitude_target_encode(
            int(t_s * 1e3) & 0xFFFFFFFF, self.target_system, 1,
            mav.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE, [1.0, 0.0, 0.0, 0.0], rates[0],
            rates[1], rates[2], thrust))
