"""The SITL autopilot's controllers in closed loop on MultirotorPhysics.

Physics at 1 kHz, controllers at 250 Hz, mixer -> set_rotor_commands, the vehicles' 30 ms
motor lag on: attitude step, rate feed-forward, position hold, move, take-off and landing.
"""

from __future__ import annotations

import dataclasses
import math

import pytest

from companion.control import so3
from companion.control.types import VehicleState
from companion.vehicle import load_vehicle
from sitl_model.flight_control import (
    AttitudeRateController,
    PositionController,
    PositionSetpoint,
    hold,
    land,
    takeoff,
)
from sitl_model.mixer import Mixer
from sitl_model.physics import MultirotorPhysics, RigidBodyState

NAMES = ["f450", "lee2010"]
DT = 0.004  # 250 Hz


class Rig:
    """Physics + mixer + the two controllers, stepped at the controller rate."""

    def __init__(self, name: str, mass_factor: float = 1.0, pos=(0.0, 0.0, 0.0)):
        self.vehicle = load_vehicle(name)
        flown = dataclasses.replace(self.vehicle, mass_kg=self.vehicle.mass_kg * mass_factor)
        self.sim = MultirotorPhysics(flown, physics_rate_hz=1000.0, initial_state=RigidBodyState(
            pos_ned_m=pos, rotor_thrusts_N=self.vehicle.hover_thrust_per_rotor_N))
        self.mixer = Mixer(self.vehicle)
        self.att = AttitudeRateController(self.vehicle, self.mixer.scales)
        self.pos = PositionController(self.vehicle, self.mixer.scales)

    def attitude_step(self, q_sp, thrust, **kw) -> VehicleState:
        controls = self.att.update(DT, self.sim.vehicle_state(), q_sp, thrust, **kw)
        thrusts, sat = self.mixer.mix(*controls)
        self.att.set_mixer_saturation(sat)
        self.sim.set_rotor_commands(thrusts)
        self.sim.advance(DT)
        return self.sim.vehicle_state()

    def position_step(self, setpoint: PositionSetpoint) -> VehicleState:
        q_sp, thrust = self.pos.update(DT, self.sim.vehicle_state(), setpoint)
        return self.attitude_step(q_sp, thrust)

    def fly(self, setpoint: PositionSetpoint, seconds: float) -> list[VehicleState]:
        return [self.position_step(setpoint) for _ in range(round(seconds / DT))]


def _roll_deg(s: VehicleState) -> float:
    return math.degrees(so3.rotation_to_euler(s.R_body_to_ned)[0])


@pytest.mark.parametrize("name", NAMES)
def test_30_degree_roll_step_settles_fast_without_much_overshoot(name):
    rig = Rig(name)
    q_sp = so3.rotation_to_quaternion(so3.euler_to_rotation(math.radians(30.0), 0.0, 0.0))
    states = [rig.attitude_step(q_sp, rig.pos.hover_thrust) for _ in range(250)]
    roll = [_roll_deg(s) for s in states]
    assert max(roll) < 30.0 * 1.2
    assert roll[int(0.1 / DT)] > 5.0  # it moves at once
    settled = roll[int(0.5 / DT):]
    assert all(abs(r - 30.0) < 1.5 for r in settled), min(settled)
    pitch_yaw = [so3.rotation_to_euler(s.R_body_to_ned)[1:] for s in states]
    assert max(abs(math.degrees(c)) for py in pitch_yaw for c in py) < 0.5


@pytest.mark.parametrize("name, rate", [("f450", 1.0), ("lee2010", 0.3)])
def test_rate_feed_forward_tracks_a_constant_yaw_rate(name, rate):
    """Attitude ignored: the body rates alone are the setpoint (the weak yaw of lee2010 needs
    over a second to spin up: its mixer gives yaw up first). The collective is held, with no
    altitude loop: while yaw saturates, the rotor pairs' speeds swap and their lag dips the
    total thrust (thrust goes as speed squared), so the vehicle starts to sink; once the rate
    is reached the thrust is the commanded one again and the sink rate stays constant."""
    rig = Rig(name)
    states = [rig.attitude_step((1.0, 0.0, 0.0, 0.0), rig.pos.hover_thrust,
                                body_rate_ff=(0.0, 0.0, rate), ignore_attitude=True)
              for _ in range(round(2.0 / DT))]
    for s in states[round(1.5 / DT):]:
        assert s.omega_frd_rad_s[2] == pytest.approx(rate, rel=0.02)
        assert abs(s.omega_frd_rad_s[0]) < 1e-3 and abs(s.omega_frd_rad_s[1]) < 1e-3
    late = [s.vel_ned_m_s[2] for s in states[round(1.5 / DT):]]
    assert 0.0 < late[0] < 0.5 and max(late) - min(late) < 0.01  # no acceleration left


def test_turning_attitude_setpoint_with_rate_feed_forward_is_tracked():
    rig = Rig("f450")
    rate = 0.8
    for k in range(round(3.0 / DT)):
        t = rig.sim.time_s
        q_sp = so3.rotation_to_quaternion(so3.euler_to_rotation(0.0, 0.0, rate * t))
        s = rig.attitude_step(q_sp, rig.pos.hover_thrust, body_rate_ff=(0.0, 0.0, rate))
        if k > round(2.0 / DT):
            yaw = so3.rotation_to_euler(s.R_body_to_ned)[2]
            err = (yaw - rate * s.t_s + math.pi) % (2.0 * math.pi) - math.pi
            assert abs(err) < math.radians(0.5)
            assert s.omega_frd_rad_s[2] == pytest.approx(rate, abs=0.02)


def test_ignore_rates_drops_the_feed_forward():
    rig = Rig("f450")
    for _ in range(round(0.5 / DT)):
        s = rig.attitude_step((1.0, 0.0, 0.0, 0.0), rig.pos.hover_thrust,
                              body_rate_ff=(0.0, 0.0, 1.0), ignore_rates=True)
    assert max(abs(c) for c in s.omega_frd_rad_s) < 1e-9
    assert rig.att.rate_setpoint_rad_s == pytest.approx((0.0, 0.0, 0.0), abs=1e-12)


@pytest.mark.parametrize("name", NAMES)
def test_position_hold(name):
    rig = Rig(name, pos=(1.0, -2.0, -3.0))
    states = rig.fly(hold((1.0, -2.0, -3.0), 0.0), 2.0)
    assert all(math.dist(s.pos_ned_m, (1.0, -2.0, -3.0)) < 1e-6 for s in states)
    # a vehicle 5 % heavier than the controller's model: the integrators take it back
    rig = Rig(name, mass_factor=1.05, pos=(1.0, -2.0, -3.0))
    states = rig.fly(hold((1.0, -2.0, -3.0), 0.0), 7.0)
    assert max(math.dist(s.pos_ned_m, (1.0, -2.0, -3.0)) for s in states) < 0.1
    assert all(math.dist(s.pos_ned_m, (1.0, -2.0, -3.0)) < 0.01 for s in states[-250:])


@pytest.mark.parametrize("name", NAMES)
def test_moves_two_metres_north_and_settles(name):
    rig = Rig(name)
    states = rig.fly(hold((2.0, 0.0, 0.0), 0.0), 4.0)
    north = [s.pos_ned_m[0] for s in states]
    assert max(north) < 2.0 * 1.05
    assert all(abs(x - 2.0) < 0.03 for x in north[round(3.0 / DT):])
    assert max(abs(s.pos_ned_m[2]) for s in states) < 0.05  # altitude held through the move
    assert max(abs(s.pos_ned_m[1]) for s in states) < 1e-5
    tilt = max(math.degrees(so3.rotation_angle(s.R_body_to_ned, so3.IDENTITY)) for s in states)
    assert tilt <= 35.0 + 1.0


@pytest.mark.parametrize("name", NAMES)
def test_takeoff_then_land(name):
    rig = Rig(name)
    climb = rig.fly(takeoff(1.5), 3.0)
    assert min(s.vel_ned_m_s[2] for s in climb) > -1.5 * 1.1  # climb rate limit (+ lag)
    assert climb[-1].pos_ned_m[2] == pytest.approx(-1.5, abs=0.02)
    assert max(-s.pos_ned_m[2] for s in climb) < 1.5 * 1.02  # no overshoot above the target
    sp = land((0.0, 0.0))
    descent = []
    while rig.sim.pos_ned_m[2] < -0.05 and len(descent) < round(5.0 / DT):
        descent.append(rig.position_step(sp))
    assert rig.sim.pos_ned_m[2] >= -0.05  # reached the ground (there is none: we stop here)
    steady = [s.vel_ned_m_s[2] for s in descent[round(0.8 / DT):]]
    assert all(v == pytest.approx(0.7, rel=0.02) for v in steady)
    assert math.hypot(*rig.sim.pos_ned_m[:2]) < 1e-6


def test_position_setpoint_helpers():
    sp = takeoff(2.0, (1.0, 2.0), 0.5)
    assert sp.pos_ned_m == (1.0, 2.0, -2.0) and sp.max_up_m_s == 1.5 and sp.yaw_rad == 0.5
    sp = land((1.0, 2.0))
    assert sp.pos_ned_m == (1.0, 2.0, None) and sp.vel_ned_m_s == (0.0, 0.0, 0.7)
    assert hold((1, 2, 3), 0.1) == PositionSetpoint((1.0, 2.0, 3.0), (0.0, 0.0, 0.0), 0.1)


def test_velocity_acceleration_and_tilt_limits():
    v = load_vehicle("f450")
    s = VehicleState(0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), so3.IDENTITY, (0.0, 0.0, 0.0))

    def fly(sp, steps=1):
        pc = PositionController(v)
        for _ in range(steps):
            pc.update(DT, s, sp)
        return pc

    pc = fly(hold((100.0, 100.0, -100.0)))
    vel = pc.velocity_demand_m_s
    assert math.hypot(vel[0], vel[1]) == pytest.approx(5.0) and vel[2] == -3.0
    # the tracked setpoint is slewed at 3 m/s^2 horizontally, 4 up, 3 down
    vel = pc.velocity_setpoint_m_s
    assert math.hypot(vel[0], vel[1]) == pytest.approx(3.0 * DT) and vel[2] == -4.0 * DT
    assert pc.acceleration_setpoint_m_s2[2] < -4.0 + 1e-9
    vel = fly(hold((100.0, 100.0, -100.0)), round(2.0 / DT)).velocity_setpoint_m_s
    assert math.hypot(vel[0], vel[1]) == pytest.approx(5.0) and vel[2] == pytest.approx(-3.0)
    assert fly(hold((0.0, 0.0, 100.0))).velocity_demand_m_s[2] == 1.5
    assert fly(takeoff(100.0)).velocity_demand_m_s[2] == -1.5
    assert fly(PositionSetpoint(None, (1.0, 0.0, 0.2)), 100).velocity_setpoint_m_s == (
        pytest.approx((1.0, 0.0, 0.2)))
    pc = fly(hold((1000.0, 0.0, 0.0)), round(2.0 / DT))  # tilt limited
    q, u = pc.update(DT, s, hold((1000.0, 0.0, 0.0)))
    tilt = so3.rotation_angle(so3.quaternion_to_rotation(q), so3.IDENTITY)
    assert tilt == pytest.approx(math.radians(35.0), rel=1e-9)
    assert u == pytest.approx(pc.hover_thrust / math.cos(tilt), rel=1e-9)
    with pytest.raises(ValueError):
        pc.update(DT, s, hold((math.nan, 0.0, 0.0)))
    with pytest.raises(ValueError):
        pc.update(0.0, s, hold((0.0, 0.0, 0.0)))
