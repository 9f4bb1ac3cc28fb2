"""New hovers for a flight in the air, on the flying simulated fleet (zsp.replanning, gateway.rehover): a slow
drone falls out, the follower already in the air would meet it where their streets cross, and is given a hover at
the node before the crossing. On ArduPilot its watch writes the new hold into the waypoint ahead
(MISSION_WRITE_PARTIAL_LIST); on PX4, which has no partial write, it uploads the whole mission again with no item
current (PX4 flies on from its own current item, ``MissionBase::updateMavlinkMission``). It reads the hold back,
and the vehicle holds it there; the follower then flies its new plan conforming, never within the separation
minima of the slow one.

ArduPilot, on a 4 x 5 grid (440 m between nodes, one layer at 60 m): ``a`` (system 1) flies row 2 west to east at
70 % of its commanded speeds; ``b`` (system 2) flies column 3 north to south from 80 s, crossing row 2 at 2-3
behind ``a``; it may hover at 1-3, and is given the hover while it climbs. PX4, on a 5 x 5 grid: ``a`` flies row 3,
``b`` column 3 from 70 s, crossing at 3-3; it may hover at 2-3, and is given the hover on its first airway leg (a PX4
restarts its current item on a new mission: one taking off is refused, gateway.rehover). Over loopback UDP at a
speed-up of 20 (tests/_watched.py). What the vehicles said is read from the tlogs with pymavlink.
"""

from __future__ import annotations

import math

import pytest

from _watched import fly_watched
from missions.items import Command
from planner.airspace.geo import LocalProjection
from planner.deconflict.replan import Action
from sitl_stubs.faults import NO_FAULTS, Direction, DropRule, FaultScript

DRONES = [{"id": "a", "system_id": 1, "origin": "2-0", "destination": "2-4"},
          {"id": "b", "system_id": 2, "origin": "0-3", "destination": "3-3", "departure_s": 80}]
HOVER_NODE = "1-3"
#: PX4: one row more, so that b flies an airway leg before the node it may hover at.
PX4_DRONES = [{"id": "a", "system_id": 1, "origin": "3-0", "destination": "3-4"},
              {"id": "b", "system_id": 2, "origin": "0-3", "destination": "4-3", "departure_s": 70}]
PX4_HOVER_NODE = "2-3"
#: m above home: off the ground; m/s: at rest.
AIRBORNE_M, RESTING_M_S = 0.5, 0.3


def _fly(flavour: str, link_faults: FaultScript = NO_FAULTS, drones=DRONES, grid=(4, 5), hover_node=HOVER_NODE):
    return fly_watched({1: FaultScript(speed_factor=0.7)}, drones=[{**d, "flavour": flavour} for d in drones],
                       replan=True, until_s=600.0, flavour=flavour, grid=grid, hover_nodes=[hover_node],
                       max_hover_s=200, max_delay_s=0, link_faults=link_faults)


@pytest.fixture(scope="module")
def flown():
    return _fly("ardupilot")


@pytest.fixture(scope="module")
def flown_px4():
    return _fly("px4", drones=PX4_DRONES, grid=(5, 5), hover_node=PX4_HOVER_NODE)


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


def _given_a_longer_hover(flown, hover_node):
    """The re-plan after a fell out gave b, its departure and route kept, a hover at ``hover_node`` more than
    10 s longer than planned, clearing the plan; b was off the ground by then. Returns that re-plan."""
    replan, leg, hover = _held(flown)
    start = flown.replanning.start.timestamp()
    assert replan.late == "a" and replan["b"].action is Action.HELD and replan.clear
    old = flown.first_plan["b"]
    assert replan["b"].placement.departure_s == old.departure_s and replan["b"].placement.chosen is old.chosen
    assert hover > (old.hovers[leg] if old.hovers else 0.0) + 10.0
    assert old.chosen.route.nodes[leg][1] == hover_node
    assert _airborne(flown, "b")[0][0] < start + replan.now_s
    return replan


def _read_back_and_held(flown, after: float, *, from_radius: bool = False):
    """The item b sent back after ``after`` (UTC) holds the new time, its watch took the write as done, and b held
    it: at rest above the hover node for the new time, then on. ``from_radius``: the hold counts from entering
    the waypoint's acceptance radius (its ``param2``; PX4's ``MissionBlock::is_mission_item_reached_or_completed``
    starts ``time_inside`` there, while the vehicle still brakes), else from coming to rest there."""
    _, leg, hover = _held(flown)
    seq = flown.plans["b"].legs[leg].seq
    read = [m for t, m in flown.messages("b", "MISSION_ITEM_INT") if t > after and m.get_srcSystem() == 2
            and m.seq == seq]
    assert read and read[-1].command == Command.NAV_WAYPOINT and read[-1].param1 == hover
    assert flown.replanning.fleet.watches["b"].rehovers[-1].ok
    node = next(n for n in flown.replanning.placements["b"].chosen.legs[leg].track[-1:])
    projection = LocalProjection(*node)
    off = [(t, math.hypot(*projection.to_xy([(lat, lon)])[0]), speed) for t, lat, lon, _, speed in _airborne(flown, "b")]
    resting = [t for t, metres, speed in off if speed < RESTING_M_S and metres < 2.0]
    held_from = next(t for t, metres, _ in off if metres <= read[-1].param2) if from_radius else min(resting)
    assert resting and max(resting) - held_from >= hover - 2.0


def test_the_follower_in_the_air_is_given_a_longer_hover_before_the_crossing(flown):
    replan = _given_a_longer_hover(flown, HOVER_NODE)
    start = flown.replanning.start.timestamp()
    up = next(t for t, m in flown.messages("b", "GLOBAL_POSITION_INT") if m.relative_alt / 1000 >= 55.0)
    assert up > start + replan.now_s                                        # b was climbing when it came


def test_the_new_hold_was_written_read_back_and_the_vehicle_holds_it(flown):
    replan, leg, _ = _held(flown)
    start = flown.replanning.start.timestamp()
    seq = flown.plans["b"].legs[leg].seq
    writes = [(t, m) for t, m in flown.messages("b", "MISSION_WRITE_PARTIAL_LIST") if m.target_system == 2]
    assert writes and all(t > start + replan.now_s for t, _ in writes)
    assert writes[0][1].start_index == seq                                   # only the waypoint to change
    _read_back_and_held(flown, writes[0][0])


def _conforming_and_apart(flown):
    """b flies its new plan conforming (every item it reached within its new windows) and never within the
    separation minima of a."""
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


def test_the_follower_flies_its_new_plan_conforming_and_never_near_the_slow_one(flown):
    _conforming_and_apart(flown)


def _px4_upload(flown):
    """``(t, MISSION_COUNT)`` of the whole mission sent to b after the re-plan, and every item sent to it then."""
    replan, _, _ = _held(flown)
    after = flown.replanning.start.timestamp() + replan.now_s
    [(t, count)] = [(t, m) for t, m in flown.messages("b", "MISSION_COUNT") if m.target_system == 2 and t > after]
    sent = [m for u, m in flown.messages("b", "MISSION_ITEM_INT") if m.target_system == 2 and u > t]
    return t, count, sent


def test_a_px4_follower_on_its_first_airway_leg_is_given_a_longer_hover_before_the_crossing(flown_px4):
    replan = _given_a_longer_hover(flown_px4, PX4_HOVER_NODE)
    _, leg, _ = _held(flown_px4)
    start, legs = flown_px4.replanning.start.timestamp(), flown_px4.plans["b"].legs
    current = [m.seq for t, m in flown_px4.messages("b", "MISSION_CURRENT") if t < start + replan.now_s]
    assert legs[0].seq < current[-1] < legs[leg].seq                  # past its takeoff leg, before the hover


def test_a_px4_is_sent_its_whole_mission_with_no_item_current_reads_it_back_and_holds_it(flown_px4):
    """No partial write: the whole mission (MISSION_COUNT of all its items, as the watch holds it), every item sent
    with ``current`` 0 (PX4 would fly a flagged one next), the same as before but for the new hold."""
    t, count, sent = _px4_upload(flown_px4)
    _, leg, hover = _held(flown_px4)
    mission = flown_px4.replanning.fleet.watches["b"].mission
    assert count.count == len(mission.items) and not flown_px4.messages("b", "MISSION_WRITE_PARTIAL_LIST")
    assert {m.seq for m in sent} == set(range(count.count)) and not any(m.current for m in sent)
    seq = flown_px4.plans["b"].legs[leg].seq
    assert {m.seq: m.param1 for m in sent if m.command == Command.NAV_WAYPOINT}[seq] == hover
    assert mission.items[seq].param1 == hover
    _read_back_and_held(flown_px4, t, from_radius=True)


def test_a_px4_given_its_mission_in_flight_flies_on_from_its_current_item(flown_px4):
    """Its MISSION_CURRENT never goes back (to an earlier waypoint, or the takeoff) and it never lands nor climbs
    away from its layer until its landing: it flew on from the item it was flying."""
    seqs = [m.seq for _, m in flown_px4.messages("b", "MISSION_CURRENT")]
    assert seqs == sorted(seqs) and len(set(seqs)) > 3
    t, _, _ = _px4_upload(flown_px4)
    heights = [m.relative_alt / 1000 for u, m in flown_px4.messages("b", "GLOBAL_POSITION_INT") if u > t]
    landing = next(k for k, h in enumerate(heights) if h < 59.0)
    assert all(abs(h - 60.0) < 1.0 for h in heights[:landing]) and heights[landing:] == sorted(heights[landing:],
                                                                                             reverse=True)


def test_a_px4_follower_flies_its_new_plan_conforming_and_never_near_the_slow_one(flown_px4):
    _conforming_and_apart(flown_px4)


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
