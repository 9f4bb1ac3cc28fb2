"""sitl_stubs.position on a real socket: each flavour tells its home and position as its firmware does
(ArduPilot only when asked, or once when its home is set; PX4 streamed, and a request refused without a fix)."""

from __future__ import annotations

import math

import pytest

from gateway.dialect import mavlink
from gateway.messages import CommandAck, CommandLong, GlobalPositionInt, HomePosition
from missions.items import Home
from sitl_stubs.errors import SimInputError
from sitl_stubs.faults import FaultScript, FaultScriptError
from sitl_stubs.peer import Peer

HOME = Home(21.874521, -102.2766933, 1880.0)
OTHER = Home(21.8724123, -102.2750457, 1881.0)
REQUEST = mavlink.MAV_CMD_REQUEST_MESSAGE
HOME_ID, POSITION_ID = mavlink.MAVLINK_MSG_ID_HOME_POSITION, mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT
AT_HOME = HomePosition(218745210, -1022766933, 1_880_000)


def _ask(link, msg_id, system=1):
    link.send(CommandLong(system, 1, REQUEST, 0, float(msg_id)))
    return link.expect(CommandAck, source_system=system).result


def test_an_ardupilot_tells_its_home_and_position_when_asked_and_nothing_unasked(sitl_peer, ground):
    link = ground(sitl_peer("ardupilot", home=HOME))
    link.send(CommandLong(1, 1, mavlink.MAV_CMD_DO_SET_MISSION_CURRENT, 0, 0.0))   # heard: it answers us now
    link.quiet(HomePosition, GlobalPositionInt, window=0.5)
    assert _ask(link, HOME_ID) == mavlink.MAV_RESULT_ACCEPTED and link.expect(HomePosition) == AT_HOME
    assert _ask(link, POSITION_ID) == mavlink.MAV_RESULT_ACCEPTED
    position = link.expect(GlobalPositionInt)
    assert (position.lat, position.lon, position.alt) == (218745210, -1022766933, 1_880_000)


def test_an_ardupilot_without_a_fix_accepts_and_sends_no_home_then_announces_it_once(sitl_peer, ground):
    link = ground(sitl_peer("ardupilot", home=HOME, faults=FaultScript(no_fix_s=1.0)))
    assert _ask(link, HOME_ID) == mavlink.MAV_RESULT_ACCEPTED
    assert _ask(link, POSITION_ID) == mavlink.MAV_RESULT_ACCEPTED
    zeros = link.expect(GlobalPositionInt)                   # its last location: none yet
    assert (zeros.lat, zeros.lon) == (0, 0)
    assert link.recv(HomePosition, timeout=0.3) is None
    assert link.expect(HomePosition, timeout=2.0) == AT_HOME  # AP_AHRS::set_home sends it unasked
    link.quiet(HomePosition, window=0.6)                      # once


def test_a_px4_streams_both_and_denies_a_request_without_a_fix(sitl_peer, ground):
    link = ground(sitl_peer("px4", home=HOME, faults=FaultScript(no_fix_s=1.0)))
    assert _ask(link, HOME_ID) == mavlink.MAV_RESULT_DENIED
    assert _ask(link, POSITION_ID) == mavlink.MAV_RESULT_DENIED
    assert link.expect(HomePosition, timeout=3.0) == AT_HOME     # streamed once it has its fix
    first = link.expect(GlobalPositionInt)
    second = link.expect(GlobalPositionInt)
    assert 150 <= second.time_boot_ms - first.time_boot_ms <= 350    # 5 Hz
    assert _ask(link, HOME_ID) == mavlink.MAV_RESULT_ACCEPTED


def test_a_vehicle_that_never_gets_a_fix_never_tells_a_home(sitl_peer, ground):
    link = ground(sitl_peer("px4", home=HOME, faults=FaultScript(no_fix_s=math.inf)))
    assert _ask(link, HOME_ID) == mavlink.MAV_RESULT_DENIED
    link.quiet(HomePosition, GlobalPositionInt, window=2.2)      # past the 0.5 Hz home stream's period


def test_each_vehicle_behind_one_port_stands_at_its_own_home(sitl_peer, ground):
    link = ground(sitl_peer("ardupilot", system_id=[1, 2], home={1: HOME, 2: OTHER}))
    for system, home in ((1, HOME), (2, OTHER)):
        assert _ask(link, HOME_ID, system) == mavlink.MAV_RESULT_ACCEPTED
        told = link.expect(HomePosition, source_system=system)
        assert (told.latitude, told.longitude) == (round(home.lat * 1e7), round(home.lon * 1e7))


@pytest.mark.parametrize(("home", "message"), [({1: HOME}, "no Home for system 2"), ("here", "is not a Home")])
def test_homes_that_do_not_place_every_vehicle_are_refused(home, message):
    with pytest.raises(SimInputError, match=message):
        Peer("px4", system_id=[1, 2], home=home)


@pytest.mark.parametrize("value", [-1.0, math.nan, True])
def test_a_bad_no_fix_time_is_refused(value):
    with pytest.raises(FaultScriptError, match="no_fix_s"):
        FaultScript(no_fix_s=value)
