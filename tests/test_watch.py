"""gateway.watch, sans-IO: a Watch fed a planned drone's messages on the driver's clock, its snapshot and
report read against what was fed (positions, modes by pymavlink's names, UTC = driver clock + offset),
its response started at the first fall out of conformance, and the FleetWatch's snapshots: once a second
and at once when a watch ends; and zsp fly's watch planned on the mission as uploaded."""

from __future__ import annotations

import dataclasses
import math
from types import SimpleNamespace

import pytest
from pymavlink import mavutil

from _live import START, planned_fleet
from gateway.dialect import mavlink
from gateway.fleet import DroneReport, Target
from gateway.errors import GatewayInputError
from gateway.messages import (Address, CommandAck, CommandLong, ExtendedSysState, GlobalPositionInt, Heartbeat,
                              MissionCount, MissionCurrent, MissionItemInt, MissionItemReached, MissionRequestInt,
                              MissionWritePartialList, SysStatus)
from gateway.rehover import RehoverResult
from gateway.response import Policy
from gateway.watch import FleetWatch, Watch
from missions.items import Command, Flavour
from missions.start import shifted
from zsp.deconfliction import deconflict_scenario, departure_times, planned_holds
from zsp.flying import watch_flights
from zsp.jobs import mission_builder

VEHICLE = Address(1, 1)
#: The driver's clock reads 1000 s a minute before drone a's departure.
T0 = 1000.0
ARMED = mavlink.MAV_MODE_FLAG_SAFETY_ARMED | mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
AUTO, LOITER = 3, 5


@pytest.fixture(scope="module")
def plan():
    return planned_fleet()[1]["a"]


def heartbeat(mode: int, armed: bool = True) -> Heartbeat:
    return Heartbeat(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
                     base_mode=ARMED if armed else mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, custom_mode=mode)


def position(plan, now: float, north_m: float = 0.0, alt_m: float = 20.0, vx: int = 300, vy: int = -400):
    """Over home (``north_m`` north of it) at ``alt_m``, as GLOBAL_POSITION_INT encodes it."""
    lat = plan.home[0] + north_m / 111_320.0
    return GlobalPositionInt(int(now * 1000), round(lat * 1e7), round(plan.home[1] * 1e7), 0, int(alt_m * 1000),
                             vx, vy, 0)


def watched(plan, fleet=None, policy=Policy.HOLD) -> tuple[Watch, float, list]:
    offset = plan.departure_s - 60.0 - T0
    moves: list = []
    watch = Watch(plan, VEHICLE, Flavour.ARDUPILOT, policy, utc_offset_s=offset, fleet=fleet,
                  on_transition=lambda drone, move: moves.append((drone, move)))
    watch.start(T0)
    return watch, offset, moves


def test_its_snapshot_shows_what_the_vehicle_said(plan):
    watch, offset, _ = watched(plan)
    departure = plan.departure_s - offset
    watch.receive(VEHICLE, heartbeat(AUTO), departure + 0.1)
    watch.receive(VEHICLE, SysStatus(12_300, 850, 97), departure + 0.2)
    watch.receive(VEHICLE, position(plan, departure + 0.3), departure + 0.3)
    shown = watch.snapshot(departure + 0.5)
    assert shown == {
        "drone": "a", "system_id": 1, "state": "conforming",
        "position": {"lat": pytest.approx(plan.home[0], abs=1e-7), "lon": pytest.approx(plan.home[1], abs=1e-7),
                     "alt_m": 20.0, "ground_speed_m_s": 5.0, "age_s": 0.2},
        "leg": 0, "lateness_s": None, "battery_pct": 97, "mode": AUTO, "mode_name": mavutil.mode_mapping_acm[AUTO],
        "armed": True, "excursion": None, "response": None}


def test_the_first_fall_out_of_conformance_starts_the_policy_and_the_report_dates_it_in_utc(plan):
    watch, offset, moves = watched(plan, policy=Policy.HOLD)
    departure = plan.departure_s - offset
    watch.receive(VEHICLE, heartbeat(AUTO), departure)
    out, now = [], departure
    while now < departure + 15.0:                                    # 200 m north of home: outside its volumes
        now = round(now + 0.2, 6)
        out += watch.receive(VEHICLE, position(plan, now, north_m=200.0), now)
    [command] = [m for m in out if isinstance(m, CommandLong)]
    assert command.command == mavlink.MAV_CMD_DO_SET_MODE and command.param2 == LOITER
    [(_, activated), (_, fell)] = moves
    assert (activated.new.value, fell.new.value) == ("conforming", "nonconforming")
    shown = watch.snapshot(now)
    assert shown["state"] == "nonconforming" and shown["excursion"].startswith("outside its volumes")
    assert shown["response"] == "commanded, not yet confirmed"
    watch.receive(VEHICLE, heartbeat(LOITER), now + 0.1)
    watch.receive(VEHICLE, position(plan, now + 0.2, north_m=200.0, vx=0, vy=0), now + 0.2)
    report = watch.report(now + 0.3)
    response = report["response"]
    assert (response["policy"], response["result"], response["mode"]) == ("hold", "confirmed by its mode and position",
                                                                         LOITER)
    assert response["commanded_utc"] == pytest.approx(fell.t, abs=0.21)       # answered within a sample
    assert response["mode_utc"] == pytest.approx(now + 0.1 + offset, abs=1e-3)
    assert response["settled_utc"] == pytest.approx(now + 0.2 + offset, abs=1e-3)
    [excursion] = report["excursions"]
    assert excursion["rule"] == "volume" and excursion["open"]
    assert excursion["start_utc"] == pytest.approx(departure + 0.2 + offset, abs=1e-3)
    assert excursion["length_s"] == pytest.approx(report["out_s"])
    assert [(t["from"], t["to"]) for t in report["transitions"]] == [("planned", "conforming"),
                                                                    ("conforming", "nonconforming")]
    flown = report["seconds"]["conforming"] + report["seconds"]["nonconforming"]
    assert report["conforming_share"] == pytest.approx(report["seconds"]["conforming"] / flown, abs=1e-4)
    assert report["seconds"]["planned"] == pytest.approx(60.0, abs=1e-3)


def test_it_ends_when_the_flight_has_landed_and_disarmed(plan):
    watch, offset, _ = watched(plan)
    departure = plan.departure_s - offset
    watch.receive(VEHICLE, heartbeat(AUTO), departure + 0.1)
    watch.receive(VEHICLE, ExtendedSysState(0, mavlink.MAV_LANDED_STATE_IN_AIR), departure + 0.2)
    watch.receive(VEHICLE, MissionItemReached(plan.legs[0].seq), departure + 0.3)
    watch.receive(VEHICLE, ExtendedSysState(0, mavlink.MAV_LANDED_STATE_ON_GROUND), departure + 0.4)
    assert not watch.done
    watch.receive(VEHICLE, heartbeat(AUTO, armed=False), departure + 0.5)
    assert watch.done and watch.next_deadline() is None
    report = watch.report(departure + 1.0)
    assert report["state"] == "ended" and report["legs"][0]["reached_utc"] == pytest.approx(departure + 0.3 + offset)


def test_the_fleet_publishes_once_a_second_and_when_a_watch_ends(plan):
    fleet, seen = FleetWatch(), []
    fleet.subscribe(seen.append)
    watch, offset, _ = watched(plan, fleet=fleet)
    assert [s["t"] for s in seen] == [T0] and seen[0]["utc"] == pytest.approx(T0 + offset)
    departure = plan.departure_s - offset
    for k in range(1, 30):                                          # 5 Hz for 6 s: one a second
        watch.on_timeout(T0 + 0.2 * k)
    assert [math.floor(s["t"]) for s in seen] == [1000, 1001, 1002, 1003, 1004, 1005]
    watch.receive(VEHICLE, heartbeat(AUTO), departure + 0.1)
    watch.receive(VEHICLE, heartbeat(AUTO, armed=False), departure + 0.2)     # disarmed: ends within the second
    last = seen[-1]
    assert last["t"] == departure + 0.2 and last["done"] and last["vehicles"][0]["state"] == "ended"
    assert not any(s["done"] for s in seen[:-1])
    assert fleet.snapshot(departure + 0.3)["utc"] == pytest.approx(departure + 0.3 + offset)
    assert FleetWatch().snapshot(5.0) == {"t": 5.0, "utc": None, "done": True, "vehicles": []}


def mission_of_a(flavour: Flavour = Flavour.ARDUPILOT):
    """``(scenario, plans, placements, mission)``: :func:`planned_fleet` and drone a's ``flavour`` mission as built."""
    scenario, plans = planned_fleet(flavour)
    result, _ = deconflict_scenario(scenario)
    placements = {p.request.id: p for p in result.placed}
    drone = next(d for d in scenario.drones if d.id == "a")
    departures, _ = departure_times(result, START, {"a": flavour})
    mission = mission_builder(scenario, drone, placements["a"].chosen.route, departure=departures["a"],
                              holds_s=planned_holds(result).get("a"))(flavour)
    return scenario, plans, placements, mission


def test_the_flight_is_watched_against_the_mission_as_uploaded():
    """An ArduPilot start written on a vehicle clock 0.3 s off holds its departure with one more NAV_DELAY
    (missions.start.shifted): the watch's legs end at that mission's items, which its reports name."""
    scenario, plans, placements, built = mission_of_a()
    uploaded = shifted(built, 0.3)
    takeoff = {m: next(i.seq for i in m.items if i.command == Command.NAV_TAKEOFF) for m in (built, uploaded)}
    assert takeoff[uploaded] == takeoff[built] + 1
    # the takeoff leg ends at the waypoint straight above the origin after NAV_TAKEOFF (missions.plan4d)
    above = {m: next(i.seq for i in m.items if i.seq > takeoff[m] and i.command == Command.NAV_WAYPOINT)
             for m in (built, uploaded)}
    report = DroneReport("a", "udpout:127.0.0.1:9", 1, mission=uploaded)
    then = watch_flights(scenario, START, placements, FleetWatch(), policy=Policy.ALERT, rate_hz=5.0)
    info = SimpleNamespace(address=VEHICLE, flavour=Flavour.ARDUPILOT, autopilot=None)
    (watch,) = then(Target("a", report.url, 1, built), info, report, 0.0)
    assert watch.plan.legs[0].seq == above[uploaded] and plans["a"].legs[0].seq == above[built]
    assert [leg.seq for leg in watch.plan.legs] == [seq + 1 for seq in (leg.seq for leg in plans["a"].legs)]


def test_a_re_plan_posted_as_the_flight_falls_out_judges_the_very_next_message(plan):
    """zsp.replanning posts the re-plan from the transition callback; the driver may hand the watch more
    messages (those read with the one that made it fall out) before its next turn. The first is judged
    against the re-plan: back in the volumes is back in the re-plan's, dated at that message."""
    offset = plan.departure_s - 60.0 - T0
    moves: list = []

    def replanned(_drone, move):
        moves.append(move)
        if move.new.value == "nonconforming":
            watch.follow(plan, "re-planned")

    watch = Watch(plan, VEHICLE, Flavour.ARDUPILOT, Policy.ALERT, utc_offset_s=offset, on_transition=replanned)
    watch.start(T0)
    departure = plan.departure_s - offset
    watch.receive(VEHICLE, heartbeat(AUTO), departure)
    now = departure
    while moves[-1].new.value != "nonconforming":                     # 200 m north of home: outside its volumes
        now = round(now + 0.2, 6)
        watch.receive(VEHICLE, position(plan, now, north_m=200.0), now)
    watch.receive(VEHICLE, position(plan, now + 0.01), now + 0.01)    # back over home, no turn in between
    assert [m.new.value for m in moves] == ["conforming", "nonconforming", "conforming"]
    assert moves[-1].cause == "back in the volumes and windows of its re-plan"
    [change] = watch.conformance.plans
    assert change.t == pytest.approx(moves[-1].t) == pytest.approx(now + 0.01 + offset)
    assert watch.next_deadline() != -math.inf                         # nothing left posted


def test_a_conforming_flight_told_to_respond_gets_the_policy_and_the_report_says_why(plan):
    """A re-plan found it would meet a drone that fell out (zsp.replanning): its watch commands the policy
    at its next turn though it conforms, and confirms it as for a fall out."""
    watch, offset, moves = watched(plan, policy=Policy.HOLD)
    departure = plan.departure_s - offset
    watch.receive(VEHICLE, heartbeat(AUTO), departure)
    watch.receive(VEHICLE, position(plan, departure + 0.2), departure + 0.2)
    watch.respond("re-plan after b: it would meet it")
    assert watch.next_deadline() == -math.inf                        # at its next turn
    [command] = [m for m in watch.on_timeout(departure + 0.3)
                 if isinstance(m, CommandLong) and m.command == mavlink.MAV_CMD_DO_SET_MODE]
    assert command.param2 == LOITER
    assert [move.new.value for _, move in moves] == ["conforming"]       # it still conforms
    watch.receive(VEHICLE, heartbeat(LOITER), departure + 0.4)
    watch.receive(VEHICLE, position(plan, departure + 0.5, vx=0, vy=0), departure + 0.5)
    response = watch.report(departure + 0.6)["response"]
    assert (response["result"], response["cause"]) == ("confirmed by its mode and position",
                                                       "re-plan after b: it would meet it")
    watch.respond("again")                                            # one response per flight
    assert not [m for m in watch.on_timeout(departure + 0.7)
                if isinstance(m, CommandLong) and m.command == mavlink.MAV_CMD_DO_SET_MODE]


def test_a_stop_waits_for_its_start_then_disarms_a_vehicle_on_the_ground_and_ends_the_watch(plan):
    watch, offset, _ = watched(plan)
    departure = plan.departure_s - offset
    watch.receive(VEHICLE, heartbeat(AUTO), departure + 0.1)
    watch.receive(VEHICLE, ExtendedSysState(0, mavlink.MAV_LANDED_STATE_ON_GROUND), departure + 0.2)
    watch.receive(VEHICLE, position(plan, departure + 0.3, alt_m=0.1, vx=0, vy=0), departure + 0.3)
    watch.stop("re-plan after x: it would meet it")
    assert watch.on_ground and watch.next_deadline() != -math.inf    # beside its start: not yet the watch's
    watch.alone()
    assert watch.next_deadline() == -math.inf
    [command] = watch.on_timeout(departure + 0.4)
    assert (command.command, command.param1, command.param2) == (mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0.0, 0.0)
    watch.receive(VEHICLE, heartbeat(AUTO, armed=False), departure + 0.5)
    assert watch.stopped_on_ground and watch.done
    response = watch.report(departure + 0.6)["response"]
    assert response["on_ground"] and response["cause"] == "re-plan after x: it would meet it"
    assert response["message"] == "stopped on the ground: disarmed" and response["mode"] is None


def test_a_stop_the_vehicle_refuses_in_the_air_becomes_the_policy_s_response(plan):
    """Judged on the ground by the re-plan, it lifted off before the disarm: the firmware refuses it, the policy's
    response follows and whoever asked for the stop is told when (UTC), to reserve what it now flies."""
    watch, offset, _ = watched(plan)
    departure = plan.departure_s - offset
    watch.receive(VEHICLE, heartbeat(AUTO), departure + 0.1)
    told = []
    watch.stop("re-plan after x: it would meet it", on_left=told.append)
    watch.alone()
    [disarm] = watch.on_timeout(departure + 0.2)
    assert disarm.command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM
    out = watch.receive(VEHICLE, CommandAck(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, mavlink.MAV_RESULT_FAILED,
                                            target_system=255, target_component=190), departure + 0.3)
    [hold] = [m for m in out if isinstance(m, CommandLong)]
    assert hold.command == mavlink.MAV_CMD_DO_SET_MODE and hold.param2 == LOITER
    assert not watch.done and watch.response.outcome.on_ground is False
    assert watch.response_cause.startswith("re-plan after x: it would meet it; not stopped on the ground: "
                                           "the disarm refused")
    assert told == [pytest.approx(departure + 0.3 + offset)]


def test_a_stop_carried_out_once_it_has_left_the_ground_is_the_policy_s_response_at_once(plan):
    watch, offset, _ = watched(plan)
    departure = plan.departure_s - offset
    watch.receive(VEHICLE, heartbeat(AUTO), departure + 0.1)
    watch.receive(VEHICLE, ExtendedSysState(0, mavlink.MAV_LANDED_STATE_IN_AIR), departure + 0.2)
    told = []
    watch.stop("re-plan after x: it would meet it", on_left=told.append)
    watch.alone()
    [hold] = [m for m in watch.on_timeout(departure + 0.3) if isinstance(m, CommandLong)]
    assert hold.command == mavlink.MAV_CMD_DO_SET_MODE and hold.param2 == LOITER
    assert watch.response_cause == "re-plan after x: it would meet it; not stopped on the ground: it has left it"
    assert told == [pytest.approx(departure + 0.3 + offset)]


def test_new_hovers_not_written_give_the_response_and_the_report_says_why():
    """zsp.replanning gives an ArduPilot flight new hovers (Watch.rehover): its watch sends the partial write of the
    waypoint to change once the vehicle said which item is current; a vehicle that never answers it makes the write
    time out (gateway.rehover), and the watch then carries out the policy, the cause saying why; a generic
    vehicle's watch takes no new hovers."""
    _, plans, _, mission = mission_of_a()
    plan = plans["a"]
    offset = plan.departure_s - 60.0 - T0
    watch = Watch(plan, VEHICLE, Flavour.ARDUPILOT, Policy.HOLD, utc_offset_s=offset, mission=mission)
    assert not Watch(plan, VEHICLE, Flavour.GENERIC, Policy.HOLD, utc_offset_s=offset, mission=mission).can_rehover
    watch.start(T0)
    departure = plan.departure_s - offset
    leg = next(w.leg for w in plan.legs[1:-1] if mission.items[w.seq].command == Command.NAV_WAYPOINT)
    hovers = [0.0] * len(plan.legs)
    hovers[leg] = 9.0
    watch.receive(VEHICLE, heartbeat(AUTO), departure)
    watch.receive(VEHICLE, MissionCurrent(plan.legs[0].seq), departure + 0.1)
    watch.rehover(hovers, plan, "re-plan after b: new hovers clear of it")
    assert not watch.can_rehover and watch.next_deadline() == -math.inf
    with pytest.raises(GatewayInputError, match="no new hovers"):
        watch.rehover(hovers, plan, "again")
    sent, now = watch.on_timeout(departure + 0.2), departure + 0.2
    seq = plan.legs[leg].seq
    assert MissionWritePartialList(1, 1, seq, seq, 0) in sent
    while not any(isinstance(m, CommandLong) and m.command == mavlink.MAV_CMD_DO_SET_MODE for m in sent):
        assert now < departure + 20.0
        watch.receive(VEHICLE, position(plan, now), now)
        now = max(now + 0.1, watch.next_deadline())
        sent = watch.on_timeout(now)
    [outcome] = watch.rehovers
    assert outcome.result is RehoverResult.FAILED and 9.0 <= now - departure <= 10.0   # 1 + 5 sends, 1.5 s apart
    cause = watch.report(now)["response"]["cause"]
    assert cause.startswith("re-plan after b: new hovers clear of it; its new hovers were not written: a: ")
    assert "MISSION_WRITE_PARTIAL_LIST" in cause


def test_a_px4_s_new_hovers_go_as_its_whole_mission_with_no_item_current():
    """PX4 has no partial write: its watch uploads the whole mission (gateway.rehover), every item's ``current`` 0
    (PX4 would fly a flagged item next, ``MissionBase::updateMavlinkMission``), the new hold in its waypoint."""
    _, plans, _, mission = mission_of_a(Flavour.PX4)
    plan = plans["a"]
    offset = plan.departure_s - 60.0 - T0
    watch = Watch(plan, VEHICLE, Flavour.PX4, Policy.HOLD, utc_offset_s=offset, mission=mission)
    assert watch.can_rehover
    watch.start(T0)
    departure = plan.departure_s - offset
    leg = next(w.leg for w in plan.legs[2:-1] if mission.items[w.seq].command == Command.NAV_WAYPOINT)
    hovers = [0.0] * len(plan.legs)
    hovers[leg] = 9.0
    n = len(mission.items)
    watch.receive(VEHICLE, MissionCurrent(plan.legs[1].seq, total=n), departure + 0.1)
    watch.rehover(hovers, plan, "re-plan after b: new hovers clear of it")
    assert MissionCount(1, 1, n, 0, 0) in watch.on_timeout(departure + 0.2)
    items = {}
    for seq in range(n):
        [sent] = [m for m in watch.receive(VEHICLE, MissionRequestInt(255, 190, seq), departure + 0.3 + seq / 100)
                  if isinstance(m, MissionItemInt)]
        items[seq] = sent.item
    assert not any(i.current for i in items.values())
    assert items[plan.legs[leg].seq].param1 == 9.0
    assert all(items[s] == dataclasses.replace(mission.items[s], current=0) for s in items if s != plan.legs[leg].seq)
