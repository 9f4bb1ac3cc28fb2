"""gateway.home: the vehicle's home and position read before an upload and judged against its mission's
takeoff point, sans-IO on a fake clock. Positions are placed with pyproj's forward geodesic (an oracle
apart from the inverse one the check measures with)."""

from __future__ import annotations

import math

import pytest
from hypothesis import assume, given, strategies as st
from pyproj import Geod

from gateway.dialect import mavlink
from gateway.errors import GatewayInputError
from gateway.home import POSITION_ASKS, HomeCheck, HomeReading, HomeResult, ReadHome, judge
from gateway.messages import Address, CommandAck, CommandLong, GlobalPositionInt, HomePosition
from missions.items import Home

VEHICLE = Address(7, 1)
GROUND = (255, 190)
TAKEOFF = Home(21.874521, -102.2766933, 0.0)
CHECK = HomeCheck(limit_m=5.0, wait_s=4.0, reply_s=0.5)
HOME_ID, POSITION_ID = mavlink.MAVLINK_MSG_ID_HOME_POSITION, mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT
REQUEST = mavlink.MAV_CMD_REQUEST_MESSAGE
WGS84 = Geod(ellps="WGS84")


def _away(metres: float, azimuth: float = 0.0, origin: Home = TAKEOFF) -> tuple[int, int]:
    """Degrees × 1e7 of the point ``metres`` from ``origin`` towards ``azimuth``."""
    lon, lat, _ = WGS84.fwd(origin.lon, origin.lat, azimuth, metres)
    return round(lat * 1e7), round(lon * 1e7)


def _home(metres: float = 0.0, azimuth: float = 0.0) -> HomePosition:
    return HomePosition(*_away(metres, azimuth), 1_880_000)


def _position(metres: float = 0.0, azimuth: float = 0.0) -> GlobalPositionInt:
    return GlobalPositionInt(1000, *_away(metres, azimuth), 1_880_000, 0)


def _ack(result: int) -> CommandAck:
    return CommandAck(REQUEST, result, 0, 0, *GROUND)


def _requests(out) -> list[int]:
    """The message ids asked for in what the machine sent (every one a REQUEST_MESSAGE to the vehicle)."""
    assert all(isinstance(m, CommandLong) and m.command == REQUEST and (m.target_system, m.target_component)
               == VEHICLE for m in out), out
    return [int(m.param1) for m in out]


def _machine(check: HomeCheck = CHECK) -> ReadHome:
    return ReadHome(TAKEOFF, vehicle=VEHICLE, own=GROUND, check=check, drone="d1")


def _run_to_end(machine: ReadHome, answer=None) -> list[int]:
    """Fire every timeout until the machine ends; ``answer(msg_id)`` is what the vehicle acks each request
    with (None: nothing). Returns every message id asked for, in order."""
    asked = []
    while not machine.done:
        now = machine.next_deadline()
        for msg_id in _requests(machine.on_timeout(now)):
            asked.append(msg_id)
            if answer is not None:
                assert machine.receive(VEHICLE, _ack(answer(msg_id)), now) == []
    return asked


def test_it_asks_for_the_home_as_the_firmware_expects_and_again_every_reply_s():
    machine = _machine()
    [request] = machine.start(100.0)
    assert (request.command, request.param1, request.confirmation) == (REQUEST, HOME_ID, 0)
    assert machine.next_deadline() == 100.5
    assert machine.on_timeout(100.4) == []                        # not yet
    [again] = machine.on_timeout(100.55)
    assert (again.param1, again.confirmation) == (HOME_ID, 1)     # a resend counts its confirmation up
    assert machine.next_deadline() == pytest.approx(101.05)


@pytest.mark.parametrize(("answer", "said"), [
    (mavlink.MAV_RESULT_ACCEPTED, "accepted, none sent"),       # ArduPilot without a home: accepted, nothing sent
    (mavlink.MAV_RESULT_DENIED, "denied"),                      # PX4 without a home
    (None, "no answer"),
])
def test_no_home_within_the_wait_is_refused_saying_how_the_requests_were_answered(answer, said):
    machine = _machine()
    machine.start(0.0)
    if answer is not None:
        machine.receive(VEHICLE, _ack(answer), 0.01)
    asked = _run_to_end(machine, None if answer is None else (lambda _: answer))
    sends = 1 + len(asked)
    assert set(asked) == {HOME_ID} and sends == math.ceil(CHECK.wait_s / CHECK.reply_s)
    outcome = machine.outcome
    assert outcome.result is HomeResult.NO_HOME and not outcome.result.ok and outcome.offset_m is None
    assert f"(HOME_POSITION asked {sends} times: {said})" in outcome.message
    assert outcome.message.startswith("d1: no home position from the vehicle in 4 s")
    assert outcome.message.endswith("; not uploaded")
    assert machine.next_deadline() is None and machine.on_timeout(10.0) == []


def test_a_home_then_a_position_at_the_takeoff_point_passes():
    machine = _machine()
    machine.start(0.0)
    assert _requests(machine.receive(VEHICLE, _home(1.2, 90.0), 0.1)) == [POSITION_ID]   # then where it stands
    assert machine.receive(VEHICLE, _position(2.5, 180.0), 0.15) == [] and machine.done
    outcome = machine.outcome
    assert outcome.result is HomeResult.AT_TAKEOFF and outcome.result.ok
    assert outcome.home_m == pytest.approx(1.2, abs=0.01) and outcome.position_m == pytest.approx(2.5, abs=0.01)
    assert outcome.offset_m == outcome.position_m
    assert outcome.message == "at its takeoff point: position 2.5 m, home 1.2 m from it (limit 5 m)"
    assert machine.reading == HomeReading(((_home(1.2, 90.0).latitude / 1e7, _home(1.2, 90.0).longitude / 1e7)),
                                          (_position(2.5, 180.0).lat / 1e7, _position(2.5, 180.0).lon / 1e7), "")


def test_a_vehicle_a_kilometre_away_is_refused_naming_both_distances_and_the_limit():
    machine = _machine()
    machine.start(0.0)
    machine.receive(VEHICLE, _home(1000.0, 30.0), 0.1)
    machine.receive(VEHICLE, _position(1000.0, 30.0), 0.2)
    outcome = machine.outcome
    assert outcome.result is HomeResult.TOO_FAR and outcome.offset_m == pytest.approx(1000.0, abs=0.01)
    assert outcome.message == ("d1: not at its takeoff point 21.8745210, -102.2766933: position 1000.0 m, home "
                               "1000.0 m from it, more than the 5 m allowed; not uploaded")


def test_a_vehicle_carried_away_after_its_fix_is_refused_on_its_position():
    """ArduCopter keeps the home of its first fix until it arms, then takes off where it stands."""
    machine = _machine()
    machine.start(0.0)
    machine.receive(VEHICLE, _home(0.0), 0.1)
    machine.receive(VEHICLE, _position(800.0, 270.0), 0.2)
    assert machine.outcome.result is HomeResult.TOO_FAR
    assert "position 800.0 m, home 0.0 m from it" in machine.outcome.message


def test_a_home_off_while_the_position_is_right_is_refused_too():
    """A locked ArduPilot home (or an RTL mission's end) elsewhere: the return would fly there."""
    machine = _machine()
    machine.start(0.0)
    machine.receive(VEHICLE, _home(50.0, 0.0), 0.1)
    machine.receive(VEHICLE, _position(0.5), 0.2)
    assert machine.outcome.result is HomeResult.TOO_FAR and machine.outcome.offset_m == pytest.approx(50.0, abs=0.01)


def test_a_position_heard_before_the_home_does_not_count():
    """ArduPilot sends GLOBAL_POSITION_INT with zeros before its first position: only one after the home counts."""
    machine = _machine()
    machine.start(0.0)
    assert machine.receive(VEHICLE, GlobalPositionInt(10, 0, 0, 0, 0), 0.05) == [] and not machine.done
    machine.receive(VEHICLE, _home(), 0.1)
    machine.receive(VEHICLE, _position(0.3), 0.2)
    assert machine.outcome.result is HomeResult.AT_TAKEOFF
    assert machine.outcome.position_m == pytest.approx(0.3, abs=0.01)


def test_a_home_that_comes_late_is_waited_for_within_the_bound():
    machine = _machine()
    machine.start(0.0)
    for now in (0.5, 1.0, 1.5):
        assert _requests(machine.on_timeout(now)) == [HOME_ID]
    assert _requests(machine.receive(VEHICLE, _home(), 1.7)) == [POSITION_ID]   # its fix came: sent unasked
    machine.receive(VEHICLE, _position(), 1.8)
    assert machine.outcome.result is HomeResult.AT_TAKEOFF


def test_a_vehicle_that_tells_no_position_is_judged_on_its_home_alone_and_says_so():
    machine = _machine()
    machine.start(0.0)
    machine.receive(VEHICLE, _home(0.4), 0.1)                   # asks for the position once
    asked = _run_to_end(machine)
    assert asked == [POSITION_ID] * (POSITION_ASKS - 1)
    outcome = machine.outcome
    assert outcome.result is HomeResult.AT_TAKEOFF and outcome.position_m is None
    assert outcome.message == (f"at its takeoff point: home 0.4 m from it (limit 5 m); its position was not told "
                               f"(GLOBAL_POSITION_INT asked {POSITION_ASKS} times: no answer)")


def test_a_request_the_vehicle_does_not_support_is_not_sent_again_but_a_home_sent_unasked_still_counts():
    machine = _machine()
    machine.start(0.0)
    machine.receive(VEHICLE, _ack(mavlink.MAV_RESULT_UNSUPPORTED), 0.05)
    for now in (0.5, 1.0, 2.0):
        assert machine.on_timeout(now) == []                     # not asked again
    assert _requests(machine.receive(VEHICLE, _home(), 2.2)) == [POSITION_ID]
    machine.receive(VEHICLE, _position(), 2.3)
    assert machine.outcome.result is HomeResult.AT_TAKEOFF


def test_only_the_vehicles_own_component_counts():
    machine = _machine()
    machine.start(0.0)
    for source in (Address(8, 1), Address(7, 191)):             # another vehicle; a companion computer
        assert machine.receive(source, _home(1000.0), 0.1) == [] and not machine.done
    machine.receive(VEHICLE, _home(), 0.2)
    machine.receive(Address(7, 191), _position(1000.0), 0.3)
    assert not machine.done
    machine.receive(VEHICLE, _position(), 0.4)
    assert machine.outcome.result is HomeResult.AT_TAKEOFF


@given(distance=st.floats(0.0, 60.0), limit=st.floats(0.5, 30.0), azimuth=st.floats(-180.0, 180.0),
       lat=st.floats(-80.0, 80.0), lon=st.floats(-179.0, 179.0))
def test_the_limit_is_a_horizontal_distance_anywhere_on_earth(distance, limit, azimuth, lat, lon):
    takeoff = Home(lat, lon, 1000.0)
    lon2, lat2, _ = WGS84.fwd(lon, lat, azimuth, distance)
    reading = HomeReading(home=(lat, lon), position=(lat2, lon2))
    assume(abs(distance - limit) > 1e-3)                          # too close to the limit to tell by the oracle
    outcome = judge("d", reading, takeoff, HomeCheck(limit_m=limit))
    assert outcome.position_m == pytest.approx(distance, abs=1e-4) and outcome.home_m == pytest.approx(0.0, abs=1e-6)
    assert (outcome.result is HomeResult.TOO_FAR) is (distance > limit)


@pytest.mark.parametrize("field", ["limit_m", "wait_s", "reply_s"])
@pytest.mark.parametrize("value", [0, -1.0, math.inf, math.nan, True, "5"])
def test_a_check_with_a_bad_number_is_refused_by_name(field, value):
    with pytest.raises(GatewayInputError, match=f"home check {field}: must be a positive number"):
        HomeCheck(**{field: value})
