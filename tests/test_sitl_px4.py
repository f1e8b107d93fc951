"""The SITL vehicle's PX4 profile over real UDP sockets, with pymavlink as the client."""

from __future__ import annotations

import math
import struct
import time

import pytest
from sitl_harness import RunningSitl, mav, px4_mode

HOLD = px4_mode(4, 3)
OFFBOARD = px4_mode(6)
LAND = px4_mode(4, 6)
TAKEOFF = px4_mode(4, 2)


@pytest.fixture
def sitl():
    with RunningSitl("px4", speed=4.0) as running:
        yield running


def _stream_actuators(client, thrust: float, seconds: float, rate_hz: float = 50.0):
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        client.mav.set_actuator_control_target_send(0, 0, 1, 1, [0, 0, 0, thrust, 0, 0, 0, 0])
        time.sleep(1.0 / rate_hz)
        client.drain()


def test_starts_on_the_ground_disarmed_in_hold(sitl):
    hb = sitl.client.recv("HEARTBEAT", condition=lambda m: m.get_srcSystem() == 1)
    assert hb.autopilot == mav.MAV_AUTOPILOT_PX4 and hb.type == mav.MAV_TYPE_QUADROTOR
    assert hb.custom_mode == HOLD
    assert not hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED
    ext = sitl.client.fresh("EXTENDED_SYS_STATE")
    assert ext.landed_state == mav.MAV_LANDED_STATE_ON_GROUND
    pos = sitl.client.recv("LOCAL_POSITION_NED")
    assert abs(pos.z) < 1e-9
    sitl.client.command(mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    version = sitl.client.recv("AUTOPILOT_VERSION")
    word = version.flight_sw_version
    assert (word >> 24, (word >> 16) & 0xFF, (word >> 8) & 0xFF) == (1, 13, 3)


def test_arming_and_its_checks(sitl):
    c = sitl.client
    ack = c.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert ack.result == mav.MAV_RESULT_ACCEPTED
    c.recv("HEARTBEAT", condition=lambda m: m.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED)
    ack = c.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 0)
    assert ack.result == mav.MAV_RESULT_ACCEPTED


def test_offboard_entry_rule_and_loss_failsafe(sitl):
    c = sitl.client
    ack = c.command(mav.MAV_CMD_DO_SET_MODE, 1, 6)
    assert ack.result == mav.MAV_RESULT_DENIED  # nothing streamed yet
    c.recv("STATUSTEXT", condition=lambda m: "Offboard rejected" in m.text)
    _stream_actuators(c, 0.0, 0.6)  # 2.4 s of vehicle time at 4x
    c.mav.set_actuator_control_target_send(0, 0, 1, 1, [0, 0, 0, 0, 0, 0, 0, 0])
    ack = c.command(mav.MAV_CMD_DO_SET_MODE, 1, 6)
    assert ack.result == mav.MAV_RESULT_ACCEPTED
    c.recv("HEARTBEAT", condition=lambda m: m.custom_mode == OFFBOARD)
    # stop streaming: COM_OF_LOSS_T (1 s) later it fails safe to Hold and says so
    c.recv("STATUSTEXT", timeout=3, condition=lambda m: "failsafe" in m.text)
    c.recv("HEARTBEAT", condition=lambda m: m.custom_mode == HOLD)


def test_actuator_targets_fly_through_the_mixer(sitl):
    c = sitl.client
    _stream_actuators(c, 0.0, 0.4)
    c.mav.set_actuator_control_target_send(0, 0, 1, 1, [0] * 8)
    assert c.command(mav.MAV_CMD_DO_SET_MODE, 1, 6).result == mav.MAV_RESULT_ACCEPTED
    assert c.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == mav.MAV_RESULT_ACCEPTED
    _stream_actuators(c, 0.6, 0.5)  # above hover thrust (about 0.43 on the F450)
    pos = c.fresh("LOCAL_POSITION_NED")
    assert pos.z < -0.3 and pos.vz < 0  # climbing (NED: up is negative)
    att = c.fresh("ATTITUDE")
    assert abs(att.roll) < 0.05 and abs(att.pitch) < 0.05
    ext = c.fresh("EXTENDED_SYS_STATE")
    assert ext.landed_state == mav.MAV_LANDED_STATE_IN_AIR


def test_attitude_targets_fly_through_the_attitude_controller(sitl):
    c = sitl.client
    roll = math.radians(10)
    q = [math.cos(roll / 2), math.sin(roll / 2), 0.0, 0.0]

    def stream(seconds, q, thrust):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            c.mav.set_attitude_target_send(0, 1, 1, 0b0000_0111, q, 0, 0, 0, thrust)
            time.sleep(0.02)
            c.drain()

    stream(0.4, [1, 0, 0, 0], 0.0)
    assert c.command(mav.MAV_CMD_DO_SET_MODE, 1, 6).result == mav.MAV_RESULT_ACCEPTED
    assert c.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == mav.MAV_RESULT_ACCEPTED
    stream(0.5, [1, 0, 0, 0], 0.6)
    stream(0.3, q, 0.55)
    att = c.fresh("ATTITUDE")
    assert abs(att.roll - roll) < math.radians(2)
    target = c.fresh("ATTITUDE_TARGET")
    assert abs(target.q[1] - q[1]) < 1e-6 and target.thrust == pytest.approx(0.55)


def test_takeoff_hold_and_land_with_its_own_controller(sitl):
    c = sitl.client
    assert c.command(mav.MAV_CMD_NAV_TAKEOFF).result == mav.MAV_RESULT_DENIED  # not armed
    assert c.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == mav.MAV_RESULT_ACCEPTED
    assert c.command(mav.MAV_CMD_NAV_TAKEOFF).result == mav.MAV_RESULT_ACCEPTED
    c.recv("HEARTBEAT", condition=lambda m: m.custom_mode == TAKEOFF)
    c.recv("HEARTBEAT", timeout=8, condition=lambda m: m.custom_mode == HOLD)
    pos = c.fresh("LOCAL_POSITION_NED")
    assert pos.z == pytest.approx(-2.5, abs=0.15)  # MIS_TAKEOFF_ALT
    ack = c.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 0)
    assert ack.result == mav.MAV_RESULT_DENIED  # in the air
    assert c.command(mav.MAV_CMD_NAV_LAND).result == mav.MAV_RESULT_ACCEPTED
    c.recv("EXTENDED_SYS_STATE", timeout=8,
           condition=lambda m: m.landed_state == mav.MAV_LANDED_STATE_ON_GROUND)
    c.recv("HEARTBEAT", timeout=5,
           condition=lambda m: not m.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED)
    assert sitl.sim.physics.pos_ned_m[2] <= 1e-9 and not sitl.sim.physics.crashed


def test_message_interval_and_request(sitl):
    c = sitl.client
    ack = c.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, mav.MAVLINK_MSG_ID_ATTITUDE_QUATERNION,
                    10000)  # 100 Hz of vehicle time
    assert ack.result == mav.MAV_RESULT_ACCEPTED
    msgs = c.collect("ATTITUDE_QUATERNION", 0.5)  # 2 s of vehicle time at 4x
    stamps = [m.time_boot_ms for m in msgs]
    span = (stamps[-1] - stamps[0]) / 1000.0
    assert (len(stamps) - 1) / span == pytest.approx(100.0, rel=0.05)
    ack = c.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, mav.MAVLINK_MSG_ID_ATTITUDE, -1)
    assert ack.result == mav.MAV_RESULT_ACCEPTED
    time.sleep(0.1)
    c.collect("ATTITUDE", 0.05)
    assert not c.collect("ATTITUDE", 0.3)
    ack = c.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, 9999, 1000)
    assert ack.result == mav.MAV_RESULT_DENIED


def test_parameters(sitl):
    c = sitl.client
    c.mav.param_request_list_send(1, 1)
    values = {m.param_id: m for m in c.collect("PARAM_VALUE", 0.3)}
    assert {"COM_OF_LOSS_T", "COM_OBL_RC_ACT", "MIS_TAKEOFF_ALT"} <= set(values)
    c.mav.param_set_send(1, 1, b"COM_OF_LOSS_T", 2.5, mav.MAV_PARAM_TYPE_REAL32)
    echo = c.recv("PARAM_VALUE", condition=lambda m: m.param_id == "COM_OF_LOSS_T")
    assert echo.param_value == pytest.approx(2.5)
    c.mav.param_set_send(1, 1, b"COM_OF_LOSS_T", 500.0, mav.MAV_PARAM_TYPE_REAL32)
    echo = c.recv("PARAM_VALUE", condition=lambda m: m.param_id == "COM_OF_LOSS_T")
    assert echo.param_value == pytest.approx(2.5)  # refused, the old value answers
    c.recv("STATUSTEXT", condition=lambda m: "refused" in m.text)


def test_timesync_and_ping(sitl):
    c = sitl.client
    c.mav.timesync_send(0, 123456789)
    sync = c.recv("TIMESYNC", condition=lambda m: m.ts1 == 123456789)
    assert sync.tc1 > 0
    c.mav.ping_send(42, 7, 0, 0)
    pong = c.recv("PING", condition=lambda m: m.seq == 7)
    assert pong.target_system == 255


def test_several_links_share_one_vehicle():
    with RunningSitl("px4", speed=4.0, n_links=2) as sitl:
        gcs, companion = sitl.clients
        gcs.recv("HEARTBEAT")
        assert companion.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == 0
        gcs.recv("HEARTBEAT", condition=lambda m: m.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED)


def test_offboard_loss_can_land_instead_of_hold(sitl):
    c = sitl.client
    c.mav.param_set_send(1, 1, b"COM_OBL_RC_ACT", struct.unpack("<f", struct.pack("<i", 4))[0],
                         mav.MAV_PARAM_TYPE_INT32)  # PX4 sends integers bytewise
    c.recv("PARAM_VALUE", condition=lambda m: m.param_id == "COM_OBL_RC_ACT")
    assert sitl.sim.autopilot.params["COM_OBL_RC_ACT"] == 4
    _stream_actuators(c, 0.0, 0.4)
    c.mav.set_actuator_control_target_send(0, 0, 1, 1, [0] * 8)
    assert c.command(mav.MAV_CMD_DO_SET_MODE, 1, 6).result == mav.MAV_RESULT_ACCEPTED
    c.recv("HEARTBEAT", timeout=3, condition=lambda m: m.custom_mode == LAND)


def test_armed_on_the_ground_it_disarms_after_com_disarm_prflt(sitl):
    """PX4 disarms a vehicle armed and never flown after COM_DISARM_PRFLT (10 s), not after
    COM_DISARM_LAND (2 s, for a landing): a companion slowed by a lossy link has the time."""
    c = sitl.client
    assert c.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == mav.MAV_RESULT_ACCEPTED
    t_armed = sitl.sim.t_s
    while sitl.sim.t_s - t_armed < 4.0:  # twice COM_DISARM_LAND
        hb = c.recv("HEARTBEAT", condition=lambda m: m.get_srcSystem() == 1)
        assert hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED, sitl.sim.t_s - t_armed
    c.recv("HEARTBEAT", timeout=5,
           condition=lambda m: not m.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED)
    assert 9.5 <= sitl.sim.t_s - t_armed <= 11.5
