"""A committed flight in the air that would meet one that fell out is given the response by the re-plan
(zsp.replanning, gateway.watch.Watch.respond), on the flying simulated fleet: under the policy ``hold`` it is
switched to LOITER and holds where it is, its report says why, and a drone elsewhere is not disturbed.

Drone ``a`` (system 1) flies 0-0 to 0-2 and is pushed 80 m off its street 90 s after its takeoff (out of its
volumes: it falls out, and holds as its own response); ``b`` (system 2) follows it on the same streets, in
the air by then, and would meet ``a``'s hold; ``c`` (system 3) flies the parallel street 880 m away. All
ArduPilot, over loopback UDP at a speed-up of 20 (tests/_watched.py). What the vehicles did is read from the
tlogs with pymavlink.
"""

from __future__ import annotations

import math

import pytest

from _watched import fly_watched
from gateway.dialect import mavlink
from gateway.response import HOLD_SPEED_M_S, SENDS
from planner.airspace.geo import LocalProjection
from planner.deconflict.replan import Action
from sitl_stubs.faults import FaultScript, Push

DRONES = [{"id": "a", "system_id": 1, "origin": "0-0", "destination": "0-2", "flavour": "ardupilot"},
          {"id": "b", "system_id": 2, "origin": "0-0", "destination": "0-2", "flavour": "ardupilot"},
          {"id": "c", "system_id": 3, "origin": "2-0", "destination": "2-2", "flavour": "ardupilot"}]
#: m above home: off the ground.
AIRBORNE_M = 0.5
#: ArduCopter's LOITER (ArduCopter/mode.h), what ``hold`` flies.
LOITER = 5
#: m: how far apart the positions of a vehicle holding in LOITER may be (its position controller's wander).
HELD_M = 2.0


@pytest.fixture(scope="module")
def flown():
    return fly_watched({1: FaultScript(push=Push(90.0, 80.0, 0.0))}, drones=DRONES, response="hold", replan=True,
                       until_s=200.0)


def _first_moving_b(flown):
    return next(r for r in flown.replanning.replans if r["b"].action is not Action.KEPT)


def _positions(flown, drone, system):
    return [(t, m) for t, m in flown.messages(drone, "GLOBAL_POSITION_INT") if m.get_srcSystem() == system]


def test_the_committed_flight_in_the_air_is_given_the_response_reserved_as_it_holds(flown):
    replan = _first_moving_b(flown)
    b = replan["b"]
    assert replan.late == "a" and b.action is Action.RESPONSE and b.response == "hold"
    assert b.future.footprint is not None and b.placement.departure_s < replan.now_s      # committed: it had left
    at = flown.replanning.start.timestamp() + replan.now_s
    assert any(t < at and m.relative_alt / 1000 > AIRBORNE_M for t, m in _positions(flown, "b", 2))   # in the air


def test_it_was_switched_to_loiter_confirmed_from_its_mode_and_it_held_its_position(flown):
    at = flown.replanning.start.timestamp() + _first_moving_b(flown).now_s
    response = flown.drone("b")["response"]
    assert response["cause"] == "re-plan after a: it would meet it" and response["on_ground"] is False
    assert response["policy"] == "hold" and response["result"] == "confirmed by its mode and position"
    # one command: a send and, when its ack came later than reply_s (a loaded machine: the MAVLink command
    # protocol's retry, gateway.response), the same again, confirmation counting up, until the first ack
    told = [(t, m) for t, m in flown.messages("b", "COMMAND_LONG")
            if m.target_system == 2 and m.command == mavlink.MAV_CMD_DO_SET_MODE and t >= at]
    acked = next(t for t, m in flown.messages("b", "COMMAND_ACK") if m.get_srcSystem() == 2 and t >= at
                 and m.command == mavlink.MAV_CMD_DO_SET_MODE and m.result == mavlink.MAV_RESULT_ACCEPTED)
    assert [m.confirmation for _, m in told] == list(range(len(told))) and 1 <= len(told) <= SENDS
    assert all(m.param2 == LOITER for _, m in told) and all(t <= acked for t, _ in told)
    loiter = [t for t, m in flown.messages("b", "HEARTBEAT") if m.get_srcSystem() == 2 and m.custom_mode == LOITER]
    assert loiter and loiter[0] >= at and flown.modes[2] == LOITER
    # the vehicle's own positions once the response settled: still, in the air, in one place
    held = [m for t, m in _positions(flown, "b", 2) if t >= response["settled_utc"]]
    assert len(held) > 10
    assert all(m.relative_alt / 1000 > AIRBORNE_M and math.hypot(m.vx, m.vy) / 100 < HOLD_SPEED_M_S for m in held)
    projection = LocalProjection(held[0].lat / 1e7, held[0].lon / 1e7)
    xy = projection.to_xy([(m.lat / 1e7, m.lon / 1e7) for m in held])
    assert max(math.dist(p, q) for p in xy for q in xy) < HELD_M


def test_the_drone_that_fell_out_holds_as_its_own_response_and_the_one_elsewhere_is_undisturbed(flown):
    a = flown.drone("a")["response"]
    assert a["policy"] == "hold" and a["cause"].startswith("outside its volumes") and flown.modes[1] == LOITER
    assert all(r["c"].action is Action.KEPT and not r["c"].conflicts_with for r in flown.replanning.replans)
    c = flown.drone("c")
    assert c["response"] is None and c["state"] == "ended"
    assert not [m for _, m in flown.messages("c", "HEARTBEAT") if m.get_srcSystem() == 3 and m.custom_mode == LOITER]
    assert not [m for _, m in flown.messages("c", "COMMAND_LONG")
                if m.target_system == 3 and m.command == mavlink.MAV_CMD_DO_SET_MODE]
    assert _positions(flown, "c", 3)[-1][1].relative_alt / 1000 < AIRBORNE_M              # it landed
