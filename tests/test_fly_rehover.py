"""New hovers for a flight in the air, on the flying simulated fleet (zsp.replanning, gateway.rehover): a slow
drone falls out, the follower already climbing would meet it where their streets cross, and is given a hover at
the node before the crossing. On ArduPilot its watch writes the new hold into the waypoint ahead
(MISSION_WRITE_PARTIAL_LIST), reads it back, and the vehicle holds it there; the follower then flies its new plan
conforming, never within the separation minima of the slow one. A PX4 has no partial write: its follower is
given the response (here ``alert``: it flies on, the pair reported) and nothing is written.

On a 4 x 5 grid (440 m between nodes, one layer at 60 m): ``a`` (system 1) flies row 2 west to east at 70 % of
its commanded speeds; ``b`` (system 2) flies column 3 north to south from 80 s, crossing row 2 at 2-3 behind
``a``; it may hover at 1-3. Over loopback UDP at a speed-up of 20 (tests/_watched.py). What the vehicles said
is read from the tlogs with pymavlink.
"""

from __future__ import annotations

import math

import pytest

from _watched import fly_watched
from missions.items import Command
from planner.airspace.geo import LocalProjection
from planner.deconflict.replan import Action
from sitl_stubs.faults import NO_FAULTS, Direction, DropRule, FaultScript
from zsp.replanning import COMMIT_S

DRONES = [{"id": "a", "system_id": 1, "origin": "2-0", "destination": "2-4"},
          {"id": "b", "system_id": 2, "origin": "0-3", "destination": "3-3", "departure_s": 80}]
HOVER_NODE = "1-3"
#: m above home: off the ground; m/s: at rest.
AIRBORNE_M, RESTING_M_S = 0.5, 0.3


def _fly(flavour: str, link_faults: FaultScript = NO_FAULTS):
    return fly_watched({1: FaultScript(speed_factor=0.7)}, drones=[{**d, "flavour": flavour} for d in DRONES],
                       replan=True, until_s=500.0, flavour=flavour, grid=(4, 5), hover_nodes=[HOVER_NODE],
                       max_hover_s=200, max_delay_s=0, link_faults=link_faults)


@pytest.fixture(scope="module")
def flown():
    return _fly("ardupilot")


def _airborne(flown, drone):
    """``(UTC, lat, lon, metres above home, ground speed)`` of every position the drone sent while off the ground."""
    return [(t, m.lat / 1e7, m.lon / 1e7, m.relative_alt / 1000, math.hypot(m.vx, m.vy) / 100)
            for t, m in flown.messages(drone, "GLOBAL_POSITION_INT") if m.relative_alt / 1000 > AIRBORNE_M]


def _held(flown):
    """The re-plan that gave b new hovers, and b's new hover (s) and the leg it follows."""
    replan = next(r for r in flown.replanning.replans if r["b"].action is not Action.KEPT)
    hovers = replan["b"].placement.hovers
    [(leg, hover)] = [(k, h) for k, h in enumerate(hovers) if h]
    return replan, leg, hover


def test_the_follower_in_the_air_is_given_a_longer_hover_before_the_crossing(flown):
    replan, leg, hover = _held(flown)
    start = flown.replanning.start.timestamp()
    assert replan.late == "a" and replan["b"].action is Action.HELD and replan.clear
    old = flown.first_plan["b"]
    assert replan["b"].placement.departure_s == old.departure_s and replan["b"].placement.chosen is old.chosen
    assert hover > (old.hovers[leg] if old.hovers else 0.0) + 10.0
    assert old.chosen.route.nodes[leg][1] == HOVER_NODE
    assert _airborne(flown, "b")[0][0] < start + replan.now_s               # b was climbing when it came


def test_the_new_hold_was_written_read_back_and_the_vehicle_holds_it(flown):
    replan, leg, hover = _held(flown)
    start = flown.replanning.start.timestamp()
    seq = flown.plans["b"].legs[leg].seq
    writes = [(t, m) for t, m in flown.messages("b", "MISSION_WRITE_PARTIAL_LIST") if m.target_system == 2]
    assert writes and all(t > start + replan.now_s for t, _ in writes)
    assert writes[0][1].start_index == seq                                   # only the waypoint to change
    # the vehicle's own word: the item it sent back after the write holds the new time
    read = [m for t, m in flown.messages("b", "MISSION_ITEM_INT") if t > writes[0][0] and m.get_srcSystem() == 2
            and m.seq == seq]
    assert read and read[-1].command == Command.NAV_WAYPOINT and read[-1].param1 == hover
    assert flown.replanning.fleet.watches["b"].rehovers[-1].ok
    # and held it: at rest above the hover node for the new time, then on
    node = next(n for n in flown.replanning.placements["b"].chosen.legs[leg].track[-1:])
    projection = LocalProjection(*node)
    resting = [t for t, lat, lon, _, speed in _airborne(flown, "b")
               if speed < RESTING_M_S and math.hypot(*projection.to_xy([(lat, lon)])[0]) < 2.0]
    assert resting and max(resting) - min(resting) >= hover - 2.0


def test_the_follower_flies_its_new_plan_conforming_and_never_near_the_slow_one(flown):
    b = flown.drone("b")
    assert [t["to"] for t in b["transitions"]] == ["conforming", "ended"], b["transitions"]
    [change] = b["plans"]
    assert change["cause"] == "re-plan after a: new hovers clear of it: new hovers written"
    plan, start = flown.plans["b"], flown.replanning.start.timestamp()
    future = _held(flown)[0]["b"].future
    for window, (low, high) in zip(plan.legs, future.footprint.exit):      # drawn from the new placement
        hover = future.hovers[window.leg] if future.hovers else 0.0
        assert window.exit == pytest.approx((start + future.departure_s + low + hover,
                                             start + future.departure_s + high + hover))
    reached = {}
    for t, m in flown.messages("b", "MISSION_ITEM_REACHED"):
        reached.setdefault(m.seq, t)
    checked = [w for w in plan.legs if w.seq in reached]
    assert len(checked) >= 3 and all(w.exit[0] <= reached[w.seq] <= w.exit[1] for w in checked), \
        [(w.exit, reached[w.seq]) for w in checked]
    a, ours = _airborne(flown, "a"), _airborne(flown, "b")
    projection = LocalProjection(a[0][1], a[0][2])
    for t, lat, lon, up, _ in ours:
        for _, lat_a, lon_a, up_a, _ in (s for s in a if abs(s[0] - t) <= 0.2):
            (xa, ya), (xb, yb) = projection.to_xy([(lat_a, lon_a), (lat, lon)])
            assert math.hypot(xa - xb, ya - yb) >= 50.0 or abs(up - up_a) >= 30.0


def test_a_px4_follower_is_given_the_response_and_nothing_is_written():
    """PX4 has no partial write (mavlink_mission.cpp ``handle_message`` has no case for it): its watch cannot take
    new hovers, so the re-plan gives the committed follower the response (``alert``: it flies on, the pair still
    meeting reported), and no MISSION_WRITE_PARTIAL_LIST goes to it."""
    flown = _fly("px4")
    committed = [r for r in flown.replanning.replans if r["b"].action is not Action.KEPT
                 and r["b"].placement.departure_s <= r.now_s + COMMIT_S]
    assert committed and all(r["b"].action is Action.UNRESOLVED and "a" in r["b"].conflicts_with for r in committed)
    assert not flown.messages("b", "MISSION_WRITE_PARTIAL_LIST")
    assert flown.replanning.fleet.watches["b"].rehovers == []


def test_a_follower_whose_new_hold_cannot_be_written_gets_the_response_and_the_fleet_is_re_planned_with_it():
    """Every MISSION_WRITE_PARTIAL_LIST lost on the way to the vehicles: b's new hold is never written, so its
    watch gives it the response (``alert``: it flies on, as it was) and the fleet is re-planned at once with b
    as the flight that fell out, reserved as it now flies, the pair still meeting reported."""
    lost = FaultScript(drops=(DropRule("MISSION_WRITE_PARTIAL_LIST", Direction.INBOUND, count=1000),))
    flown = _fly("ardupilot", link_faults=lost)
    replans = flown.replanning.replans
    first = next(r for r in replans if r["b"].action is not Action.KEPT)
    assert first.late == "a" and first["b"].action is Action.HELD
    [outcome] = flown.replanning.fleet.watches["b"].rehovers
    assert not outcome.ok
    after = replans[replans.index(first) + 1]
    assert after.late == "b" and after["b"].action is Action.PREDICTED and after["b"].response == "alert"
    assert "a" in after["b"].conflicts_with or "b" in after["a"].conflicts_with
    b = flown.drone("b")
    assert b["response"]["cause"].startswith("re-plan after a: new hovers clear of it; its new hovers were not "
                                             "written"), b["response"]
