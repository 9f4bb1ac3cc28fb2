"""Re-planning on the flying simulated fleet (zsp.replanning): a slow drone falls out, the flight that would
take off under its landing, not yet left, is re-timed; its new mission reaches the vehicle, it leaves at the
new time and flies its new plan conforming, never within the separation minima of the slow one.

Drone ``a`` (system 1) flies 0-0 to 0-2 at 80 % of its commanded speeds; ``b`` (system 2) flies 0-2 to 0-0 and
is planned to take off at 0-2 once ``a`` has landed there. Both ArduPilot, or both PX4, over loopback UDP at a
speed-up of 20 (tests/_watched.py). What the vehicles did is read from the tlogs with pymavlink.
"""

from __future__ import annotations

import math
from datetime import datetime, timezone

import pytest

from _watched import fly_watched
from gateway.fleet import Verdict
from gateway.recovery import Holding
from missions.items import Flavour, MissionType
from planner.airspace.geo import LocalProjection
from planner.deconflict.replan import Action
from sitl_stubs.faults import FaultScript
from zsp.replanning import COMMIT_S

DRONES = [{"id": "a", "system_id": 1, "origin": "0-0", "destination": "0-2"},
          {"id": "b", "system_id": 2, "origin": "0-2", "destination": "0-0"}]
#: m above home: off the ground.
AIRBORNE_M = 0.5


@pytest.fixture(scope="module", params=["ardupilot", "px4"])
def flown(request):
    drones = [{**d, "flavour": request.param} for d in DRONES]
    return fly_watched({1: FaultScript(speed_factor=0.8)}, drones=drones, replan=True, until_s=700.0,
                       flavour=request.param)


def _airborne(flown, drone):
    """``(UTC, lat, lon, metres above home)`` of every position the drone sent while off the ground."""
    return [(t, m.lat / 1e7, m.lon / 1e7, m.relative_alt / 1000) for t, m in flown.messages(drone, "GLOBAL_POSITION_INT")
            if m.relative_alt / 1000 > AIRBORNE_M]


def test_the_flight_not_yet_left_is_re_timed_after_the_slow_one(flown):
    """Every re-plan is a's; the first that moves b (an earlier one, a's first fall out on its takeoff,
    may find nothing to move yet) re-times it, later, on its own route."""
    replans = flown.replanning.replans
    assert replans and all(r.late == "a" and r["a"].action is Action.PREDICTED for r in replans)
    first = next(r for r in replans if r["b"].action is not Action.KEPT)
    b, old = first["b"], flown.first_plan["b"]
    assert b.action is Action.RETIMED and b.placement.departure_s > old.departure_s
    assert old.departure_s > first.now_s + COMMIT_S                 # it had not left, nor begun to arm
    assert b.placement.chosen is old.chosen and first.clear


def test_the_new_departure_reached_the_vehicle_and_it_left_then(flown):
    start = flown.replanning.start.timestamp()
    new = flown.replanning.placements["b"].departure_s
    report = next(r for r in flown.reports if r.drone == "b")
    assert report.start.departure_utc == pytest.approx(start + new, abs=1e-3)
    assert any(note.startswith("re-timed to") for note in report.notes)
    delays = [m for _, m in flown.messages("b", "MISSION_ITEM_INT") if m.get_srcSystem() == 2 and m.command == 93]
    if report.flavour is Flavour.ARDUPILOT:
        # the vehicle's own word: the NAV_DELAY items it last sent (the read-back of the new mission) ...
        until, fraction = delays[-2:]
        assert until.param1 == -1 and 0 < fraction.param1 < 1
        held = until.param2 * 3600 + until.param3 * 60 + until.param4 + fraction.param1
        # on the vehicle's clock: the departure plus the offset written for (the latest its clock may be, as
        # measured: milliseconds here, and the margin), which the arming moment's reading does not exceed
        assert report.start.clock.offset_s + report.start.clock.uncertainty_s <= report.start.clock_offset_s
        when = datetime.fromtimestamp(start + new + report.start.clock_offset_s, timezone.utc)
        assert held == pytest.approx(when.hour * 3600 + when.minute * 60 + when.second + when.microsecond / 1e6,
                                     abs=0.01)
    else:
        assert not delays                                          # a PX4 is started by the ground, at the time
    # ... and when it climbed
    takeoff = _airborne(flown, "b")[0][0]
    assert start + new <= takeoff <= start + new + 5.0
    assert takeoff > start + flown.first_plan["b"].departure_s + 5.0


def test_without_the_re_plan_b_would_have_left_under_a_landing_drone(flown):
    start = flown.replanning.start.timestamp()
    a_down = _airborne(flown, "a")[-1][0]
    assert a_down > start + flown.first_plan["b"].departure_s


def test_b_flies_its_new_plan_conforming_and_never_near_a(flown):
    report = flown.drone("b")
    assert [t["to"] for t in report["transitions"]] == ["conforming", "ended"], report["transitions"]
    assert flown.plans["b"].departure_s == pytest.approx(
        flown.replanning.start.timestamp() + flown.replanning.placements["b"].departure_s)
    a, b = _airborne(flown, "a"), _airborne(flown, "b")
    projection = LocalProjection(a[0][1], a[0][2])
    for t, lat, lon, up in b:
        near = [s for s in a if abs(s[0] - t) <= 0.2]
        for _, lat_a, lon_a, up_a in near:
            (xa, ya), (xb, yb) = projection.to_xy([(lat_a, lon_a), (lat, lon)])
            assert math.hypot(xa - xb, ya - yb) >= 50.0 or abs(up - up_a) >= 30.0
    assert b[0][0] > a[-1][0]                                      # b climbs at 0-2 once a is down there


def test_the_slow_drone_re_plans_once_and_flies_its_re_plan_conforming(flown):
    """Its watch follows the re-plan's prediction (its remaining legs at the pace flown): still 80 % slow, a
    falls out once, is re-planned once, and conforms to the new plan from then on to its landing, each leg's
    end reached (the vehicle's MISSION_ITEM_REACHED, read from the tlog) inside the new windows."""
    [replan] = flown.replanning.replans
    a = flown.drone("a")
    assert [t["to"] for t in a["transitions"]] == ["conforming", "nonconforming", "conforming", "ended"]
    assert a["transitions"][2]["cause"] == "back in the volumes and windows of its re-plan"
    [change] = a["plans"]
    assert change["t_utc"] == pytest.approx(a["transitions"][2]["t_utc"], abs=1e-3)
    start, plan, future = flown.replanning.start.timestamp(), flown.plans["a"], replan["a"].future
    first = len(plan.legs) - len(future.legs)
    assert first >= 1 and [w.leg for w in plan.legs] == list(range(len(plan.legs)))
    for window, (low, high) in zip(plan.legs[first:], future.footprint.exit):
        assert window.exit == pytest.approx((start + future.departure_s + low, start + future.departure_s + high))
    reached = {}
    for t, m in flown.messages("a", "MISSION_ITEM_REACHED"):
        reached.setdefault(m.seq, t)
    checked = [w for w in plan.legs[first:] if w.seq in reached]
    assert checked and all(w.exit[0] <= reached[w.seq] <= w.exit[1] for w in checked), \
        [(w.exit, reached[w.seq]) for w in checked]


def test_a_flight_with_no_departure_left_in_its_window_stays_on_the_ground_its_mission_cleared():
    """The same flight, allowed to leave at most 200 s after its request (it was placed at about 191 s): the
    slow drone's landing leaves it no departure in time, so it is kept on the ground and its mission cleared
    (the vehicle holds none: it cannot leave at another time)."""
    drones = [{**d, "flavour": "ardupilot"} for d in DRONES]
    flown = fly_watched({1: FaultScript(speed_factor=0.8)}, drones=drones, replan=True, until_s=400.0,
                        max_delay_s=200)
    moved = [r for r in flown.replanning.replans if r["b"].action is not Action.KEPT]
    assert moved, ([(r.now_s, r["b"].action) for r in flown.replanning.replans], flown.drone("a")["transitions"])
    first = moved[0]
    assert first["b"].action is Action.RESPONSE and first["b"].response == "stay"
    report = next(r for r in flown.reports if r.drone == "b")
    assert report.result is Verdict.CANCELLED and report.start is None
    assert report.holds[MissionType.MISSION] is Holding.NONE
    (cleared, _), *_ = flown.messages("b", "MISSION_CLEAR_ALL")
    assert cleared > flown.replanning.start.timestamp() + first.now_s
    assert any(t > cleared and m.get_srcSystem() == 2 and m.type == 0 for t, m in flown.messages("b", "MISSION_ACK"))
    assert not _airborne(flown, "b") and flown.drone("a")["state"] == "ended"
