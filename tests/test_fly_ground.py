"""A committed flight still on the ground is stopped there by a re-plan (zsp.replanning, gateway.retime), on
the flying simulated fleet: it never takes off, is not flown into the policy's mode, its mission is cleared
and its report says why; the drone that fell out keeps its own response.

Drone ``a`` (system 1) flies 0-0 to 0-2 at 80 % of its commanded speeds under the policy ``hold``; ``b``
(system 2) flies 0-2 to 0-0, planned to take off once ``a`` has landed. Re-planned with a commit time longer
than the whole plan, every flight is committed from the start: at ``a``'s fall out ``b`` is committed and on
the ground, and ``a``'s hold, reserved for ever where it is, meets ``b``'s route. What the vehicles did is read
from the tlogs with pymavlink (tests/_watched.py).
"""

from __future__ import annotations

import pytest

from _watched import fly_watched
from gateway.dialect import mavlink
from gateway.fleet import Verdict
from gateway.recovery import Holding
from missions.items import MissionType
from planner.deconflict.replan import Action
from sitl_stubs.faults import FaultScript

DRONES = [{"id": "a", "system_id": 1, "origin": "0-0", "destination": "0-2", "flavour": "ardupilot"},
          {"id": "b", "system_id": 2, "origin": "0-2", "destination": "0-0", "flavour": "ardupilot"}]
#: m above home: off the ground.
AIRBORNE_M = 0.5
#: ArduCopter's LOITER (ArduCopter/mode.h), what ``hold`` flies.
LOITER = 5


@pytest.fixture(scope="module")
def flown():
    return fly_watched({1: FaultScript(speed_factor=0.8)}, drones=DRONES, response="hold", replan=True,
                       until_s=150.0, commit_s=1000.0)


def test_the_committed_flight_on_the_ground_is_stopped_not_given_the_response(flown):
    moved = [r for r in flown.replanning.replans if r["b"].action is not Action.KEPT]
    assert moved, [(r.now_s, r["b"].action) for r in flown.replanning.replans]
    first = moved[0]
    assert first.late == "a" and first["b"].action is Action.STOPPED and first["b"].future.footprint is None
    assert first["b"].placement.departure_s <= first.now_s + 1000.0            # committed
    assert first.clear                                                          # it holds nothing: no pair left


def test_it_never_took_off_nor_was_flown_into_loiter_and_its_mission_is_cleared(flown):
    start = flown.replanning.start.timestamp()
    first = next(r for r in flown.replanning.replans if r["b"].action is not Action.KEPT)
    report = next(r for r in flown.reports if r.drone == "b")
    assert report.result is Verdict.CANCELLED
    assert "re-plan after a: it would meet it" in report.error and "its mission was cleared" in report.error
    assert report.holds[MissionType.MISSION] is Holding.NONE
    # the vehicle's own word, from the tlog: never off the ground, never in LOITER, never asked for it
    b = [m for _, m in flown.tlogs["b"] if m.get_srcSystem() == 2]
    assert not [m for m in b if m.get_type() == "GLOBAL_POSITION_INT" and m.relative_alt / 1000 > AIRBORNE_M]
    assert not [m for m in b if m.get_type() == "HEARTBEAT" and m.custom_mode == LOITER]
    assert not [m for _, m in flown.messages("b", "COMMAND_LONG")
                if m.target_system == 2 and m.command == mavlink.MAV_CMD_DO_SET_MODE]
    assert not [m for m in b if m.get_type() == "HEARTBEAT" and m.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED]
    (cleared, _), *_ = flown.messages("b", "MISSION_CLEAR_ALL")
    assert cleared > start + first.now_s
    assert any(t > cleared and m.get_srcSystem() == 2 and m.type == 0 for t, m in flown.messages("b", "MISSION_ACK"))
    assert flown.modes[2] != LOITER


def test_the_drone_that_fell_out_keeps_its_own_response(flown):
    a = flown.drone("a")
    assert a["response"]["policy"] == "hold" and a["response"]["on_ground"] is False
    assert a["response"]["result"] in ("confirmed by its mode", "confirmed by its mode and position")
    assert flown.modes[1] == LOITER
