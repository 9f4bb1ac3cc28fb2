"""Deconflicted missions start at their time: planned, built, uploaded over loopback UDP to simulated
ArduPilot and PX4 autopilots, verified, then started by the gateway; each vehicle leaves at its
departure (the ArduPilot on its own NAV_DELAY, the PX4 on the gateway's MISSION_START). The plan's
start is set a few seconds ahead, so the test waits seconds, not the plan's minutes."""

from __future__ import annotations

import json
import math
import time
from datetime import datetime, timedelta, timezone

from _conflict_counter import count_conflicts
from _deconflict_fixtures import counter_flights
from gateway.fleet import Target, upload_fleet
from gateway.start import StartResult, StartTiming
from missions.items import Command, Flavour
from sitl_stubs.fleet import Fleet
from sitl_stubs.peer import Peer
from zsp.cli import main
from zsp.deconfliction import deconflict_scenario, departure_times
from zsp.jobs import DroneRoute, build_missions
from zsp.scenario import load_scenario

#: How far ahead of now the plan's time 0 is: room for the uploads before the first departure.
LEAD_S = 6.0


def _grid(drones, **extra):
    nodes = [{"id": f"{r}-{c}", "lat": 21.88 + r * 0.004, "lon": -102.29 + c * 0.004} for r in range(3) for c in range(3)]
    arcs = [{"from": f"{r}-{c}", "to": f"{r}-{c + 1}", "bidirectional": True} for r in range(3) for c in range(2)]
    arcs += [{"from": f"{r}-{c}", "to": f"{r + 1}-{c}", "bidirectional": True} for r in range(2) for c in range(3)]
    return {"name": "grid", "layers": [{"name": "low", "altitude_m": 100}, {"name": "high", "altitude_m": 175}],
            "network": {"nodes": nodes, "arcs": arcs},
            "connectors": [{"node": n["id"], "from_layer": "low", "to_layer": "high", "cost": [75, 0, 0]} for n in nodes],
            "uncertainty": {"model": "proportional", "alpha": 0.1, "beta": 0.2}, "drones": drones, **extra}


#: Two drones on parallel streets, leaving between whole seconds, and one head-on with the first.
DRONES = [{"id": "ap", "system_id": 1, "origin": "0-0", "destination": "0-2", "flavour": "ardupilot", "departure_s": 0.25},
          {"id": "px", "system_id": 2, "origin": "2-2", "destination": "2-0", "flavour": "px4", "departure_s": 1.5},
          {"id": "late", "system_id": 3, "origin": "0-2", "destination": "0-0", "flavour": "px4", "departure_s": 0.5}]


def _scenario():
    return load_scenario(_grid(DRONES, deconfliction={"start_time": "2026-12-16T17:00:00Z"}))


def test_uploaded_deconflicted_missions_leave_at_their_departures():
    scenario = _scenario()
    result, _ = deconflict_scenario(scenario)
    assert len(result.placed) == 3
    placed = {p.request.id: p for p in result.placed}
    assert placed["late"].delay_s > 0 or placed["late"].candidate != 0   # head-on with "ap": deconflicted
    # The plan's time 0 on a whole second a few seconds from now: the two drones leaving first are flown.
    start = datetime.fromtimestamp(math.ceil(time.time() + LEAD_S), timezone.utc)
    flavours = {d.id: scenario.vehicle(d).flavour for d in scenario.drones}
    departures, late = departure_times(result, start, flavours)
    sep = result.settings.separation
    assert count_conflicts(counter_flights(result), sep.horizontal_m, sep.vertical_m,
                           result.settings.conflict_possibility)["total"] == 0 and late == 0.0
    flown = ["ap", "px"]
    assert placed["ap"].departure_s == 0.25 and placed["px"].departure_s == 1.5   # between whole seconds
    routes = [DroneRoute(_plan(scenario, i), placed[i].chosen.route, None) for i in flown]
    built = {m.drone.id: m.mission for m in build_missions(scenario, routes, departures=departures)}
    assert [i.command for i in built["ap"].real_items[:3]] == [Command.NAV_DELAY, Command.NAV_DELAY, Command.NAV_TAKEOFF]
    assert all(i.command != Command.NAV_DELAY for i in built["px"].items)
    peers = [Peer("ardupilot", system_id=1), Peer("px4", system_id=2)]
    with Fleet(peers) as fleet:
        targets = [Target(i, peer.url, peer.system_ids[0], built[i], departure=departures[i])
                   for i, peer in zip(flown, fleet.peers)]
        reports = upload_fleet(targets, start_timing=StartTiming(arm_lead_s=2.0))
        left = {i: peer.launch().departure for i, peer in zip(flown, fleet.peers)}
    for report in reports:
        assert report.ok and report.verified, report.error
        assert report.start.result is StartResult.STARTED and 0 <= report.start.late_s < 0.5
    # ArduPilot leaves on its own clock (its NAV_DELAY items); PX4 when MISSION_START arrives.
    assert 0 <= left["ap"].utc - departures["ap"].timestamp() < 0.3
    assert 0 <= left["px"].utc - departures["px"].timestamp() < 0.3
    assert reports[0].start.departed_utc < reports[1].start.departed_utc


def _plan(scenario, drone_id):
    from planner.planning import DronePlan
    drone = next(d for d in scenario.drones if d.id == drone_id)
    return DronePlan(drone, None)


def test_an_ardupilot_mission_that_does_not_wait_for_the_departure_is_not_uploaded():
    scenario = _scenario()
    result, _ = deconflict_scenario(scenario)
    placed = {p.request.id: p for p in result.placed}
    [built] = build_missions(scenario, [DroneRoute(_plan(scenario, "ap"), placed["ap"].chosen.route, None)])
    departure = datetime.now(timezone.utc) + timedelta(seconds=30)
    with Peer("ardupilot", system_id=1) as peer:
        [report] = upload_fleet([Target("ap", peer.url, 1, built.mission, departure=departure)])
        assert peer.history() == [] and not peer.launch().armed
    assert not report.ok and report.result.value == "mission does not wait for its departure"
    assert "no first NAV_DELAY" in report.error and Flavour.ARDUPILOT.value == "ardupilot"


def _scenario_file(tmp_path, peers):
    path = tmp_path / "grid.json"
    path.write_text(json.dumps(_grid([{**d, "link": peer.url} for d, peer in zip(DRONES, peers)])))
    return str(path)


def test_zsp_upload_deconflict_start_missions_starts_each_at_its_departure(tmp_path, capsys):
    with Fleet([Peer("ardupilot", system_id=1), Peer("px4", system_id=2)]) as fleet:
        path = _scenario_file(tmp_path, fleet.peers)
        start = datetime.fromtimestamp(math.ceil(time.time() + LEAD_S + 2), timezone.utc)   # planning first
        code = main(["upload", path, "--deconflict", "--start", start.isoformat(), "--start-missions"])
        out = capsys.readouterr().out
        left = [peer.launch().departure for peer in fleet.peers]
        stored = fleet.peers[0].stored()
    assert code == 0, out
    assert "departures" in out and out.count("started") >= 2
    assert 0 <= left[0].utc - (start.timestamp() + 0.25) < 0.3 and 0 <= left[1].utc - (start.timestamp() + 1.5) < 0.3
    assert [i.command for i in stored[1:4]] == [Command.NAV_DELAY, Command.NAV_DELAY, Command.NAV_TAKEOFF]


def test_zsp_upload_refuses_a_departure_already_past_before_sending_anything(tmp_path, capsys):
    with Fleet([Peer("ardupilot", system_id=1), Peer("px4", system_id=2)]) as fleet:
        path = _scenario_file(tmp_path, fleet.peers)
        assert main(["upload", path, "--deconflict", "--start", "2026-01-01T00:00:00Z"]) == 2
        assert all(peer.history() == [] for peer in fleet.peers)
    assert "the departure is past" in capsys.readouterr().err
    assert main(["upload", path, "--start-missions"]) == 2
    assert "need --deconflict" in capsys.readouterr().err
