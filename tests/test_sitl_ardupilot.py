"""The SITL vehicle's ArduPilot (ArduCopter) profile over real UDP sockets."""

from __future__ import annotations

import math
import time

import pytest
from sitl_harness import RunningSitl, mav

GUIDED, LOITER, LAND, GUIDED_NOGPS = 4, 5, 9, 20


@pytest.fixture
def sitl():
    with RunningSitl("ardupilot", speed=4.0) as running:
        yield running


def _set_mode(c, number):
    c.mav.set_mode_send(1, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, number)
    return c.recv("COMMAND_ACK", condition=lambda m: m.command == mav.MAV_CMD_DO_SET_MODE)


def _attitude(c, seconds, q, thrust, rate_hz=50.0):
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        c.mav.set_attitude_target_send(0, 1, 1, 0b0000_0111, q, 0, 0, 0, thrust)
        time.sleep(1.0 / rate_hz)
        c.drain()


def test_heartbeat_and_version(sitl):
    hb = sitl.client.recv("HEARTBEAT")
    assert hb.autopilot == mav.MAV_AUTOPILOT_ARDUPILOTMEGA and hb.custom_mode == LOITER
    sitl.client.command(mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    word = sitl.client.recv("AUTOPILOT_VERSION").flight_sw_version
    assert (word >> 24, (word >> 16) & 0xFF) == (4, 5)


def test_guided_takeoff_and_land(sitl):
    c = sitl.client
    assert _set_mode(c, GUIDED).result == mav.MAV_RESULT_ACCEPTED
    assert c.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == mav.MAV_RESULT_ACCEPTED
    assert c.command(mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 2.0).result == 0
    c.recv("LOCAL_POSITION_NED", timeout=8, condition=lambda m: m.z < -1.9)
    assert _set_mode(c, LAND).result == mav.MAV_RESULT_ACCEPTED
    c.recv("EXTENDED_SYS_STATE", timeout=10,
           condition=lambda m: m.landed_state == mav.MAV_LANDED_STATE_ON_GROUND)


def test_actuator_targets_are_ignored_with_one_message(sitl):
    c = sitl.client
    for _ in range(20):
        c.mav.set_actuator_control_target_send(0, 0, 1, 1, [0, 0, 0, 0.9, 0, 0, 0, 0])
        time.sleep(0.01)
    text = c.recv("STATUSTEXT", condition=lambda m: "SET_ACTUATOR_CONTROL_TARGET" in m.text)
    assert "ignored" in text.text
    assert not c.collect("STATUSTEXT", 0.3) or all(
        "SET_ACTUATOR" not in m.text for m in c.collect("STATUSTEXT", 0.3))
    assert sitl.sim.physics.on_ground


def _guided_airborne(c):
    assert _set_mode(c, GUIDED).result == mav.MAV_RESULT_ACCEPTED
    assert c.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == mav.MAV_RESULT_ACCEPTED
    assert c.command(mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 2.0).result == 0
    c.recv("LOCAL_POSITION_NED", timeout=8, condition=lambda m: m.z < -1.9)


def test_attitude_thrust_is_a_climb_rate_unless_guid_options_bit3(sitl):
    c = sitl.client
    _guided_airborne(c)
    _attitude(c, 0.5, [1, 0, 0, 0], 0.5)  # climb-rate meaning: 0.5 holds altitude
    z0 = c.fresh("LOCAL_POSITION_NED").z
    _attitude(c, 0.5, [1, 0, 0, 0], 0.5)
    assert abs(c.fresh("LOCAL_POSITION_NED").z - z0) < 0.15
    _attitude(c, 0.5, [1, 0, 0, 0], 0.8)  # climb
    assert c.fresh("LOCAL_POSITION_NED").vz < -0.5
    c.mav.param_set_send(1, 1, b"GUID_OPTIONS", 8, mav.MAV_PARAM_TYPE_INT32)
    echo = c.recv("PARAM_VALUE", condition=lambda m: m.param_id == "GUID_OPTIONS")
    assert echo.param_value == 8.0  # ArduPilot sends integers as floats
    _attitude(c, 0.1, [1, 0, 0, 0], 0.2)  # thrust meaning: 0.2 is far below hover: descends
    assert c.fresh("LOCAL_POSITION_NED").vz > 0.3


def test_guid_timeout_levels_the_vehicle(sitl):
    c = sitl.client
    _guided_airborne(c)
    roll = math.radians(15)
    _attitude(c, 0.3, [math.cos(roll / 2), math.sin(roll / 2), 0, 0], 0.5)
    assert c.fresh("ATTITUDE").roll > math.radians(10)
    time.sleep(1.2)  # 4.8 s of vehicle time > GUID_TIMEOUT = 3 s
    att = c.fresh("ATTITUDE")
    assert abs(att.roll) < math.radians(2)


def test_guided_nogps_is_a_mode_too(sitl):
    c = sitl.client
    assert _set_mode(c, GUIDED_NOGPS).result == mav.MAV_RESULT_ACCEPTED
    c.recv("HEARTBEAT", condition=lambda m: m.custom_mode == GUIDED_NOGPS)
    assert _set_mode(c, 99).result == mav.MAV_RESULT_DENIED  # not an ArduCopter mode here
