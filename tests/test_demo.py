"""``zsp demo`` end to end: real streets, one sitl_stubs peer per drone, real loopback UDP.

What the demo reports verified is checked against what each peer really stored, field by field,
and against the mission files it wrote, read back by pymavlink's own WPL loader.
"""

from __future__ import annotations

import json
import urllib.request

import pytest
from pymavlink import mavutil, mavwp

from datetime import datetime

from _conflict_counter import count_conflicts
from _deconflict_fixtures import counter_flights
from gateway.start import StartTiming
from gateway.verify import compare
from missions.items import Command
from missions.start import departure_instant, held_departure, ms_of_day, shifted
from zsp.deconfliction import deconflict_scenario
from planner.airspace.geo import LocalProjection
from zsp import demo, demo_fly
from zsp.live import serve_fleet
from zsp.cli import main
from zsp.commands.download import mission_from_vehicle
from missions.items import Flavour, MissionType
from missions.qgc_plan import read_qgc_plan
from planner.planning import plan
from zsp.options import DEMO_FLIGHTS, DEMO_SPEEDUP
from zsp.scenario import load_scenario
from sitl_stubs.faults import Direction, Fate
from sitl_stubs.fleet import Fleet

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


@pytest.fixture
def fleets(monkeypatch):
    """Every Fleet the demo starts, kept for the assertions (its peers keep their plans when stopped)."""
    started = []

    class RecordedFleet(Fleet):
        def start(self):
            started.append(self)
            return super().start()

    monkeypatch.setattr(demo, "Fleet", RecordedFleet)
    return started


def assert_stored_equals(stored, sent, *, flavour):
    """The peer holds what was sent, as its firmware keeps it (gateway.verify.compare by flavour)."""
    mismatch = compare(sent, stored, flavour=flavour)
    assert mismatch is None, str(mismatch)


def _read_back(fleet, drone):
    peer = fleet.peer_for(drone["system_id"])
    return peer.stored(MissionType.MISSION), peer.stored(MissionType.FENCE)


@pytest.fixture
def served(monkeypatch):
    """The live map of the demo's flights, fetched as soon as it is served: (its URL, HTTP status, page)."""
    seen = []

    def serve_and_fetch(*args, **kwargs):
        live = serve_fleet(*args, **kwargs)
        with urllib.request.urlopen(live.url, timeout=5) as page:
            seen.append((live.url, page.status, page.read()))
        return live

    monkeypatch.setattr(demo_fly, "serve_fleet", serve_and_fetch)
    return seen


def test_demo_plans_uploads_and_every_verified_mission_is_what_the_peer_stored(fleets, served, tmp_path, capsys):
    assert main(["demo", "--out", str(tmp_path)]) == 0          # what `make demo` runs
    captured = capsys.readouterr()
    out = captured.out
    report = json.loads((tmp_path / "upload.json").read_text())
    drones = report["drones"]
    scenario = load_scenario("simulation-2")
    assert [d["drone"] for d in drones] == [d.id for d in scenario.drones] and len(drones) == 15
    assert all(d["verified"] for d in drones)
    assert {d["flavour"] for d in drones} == {"ardupilot", "px4"}
    assert "15 of 15 missions verified" in out and all(d["drone"] in out for d in drones)

    for drone, drone_plan in zip(drones, plan(scenario)):
        route = drone_plan.dijkstra
        twin = next(r for r in drone_plan.pareto if r.nodes == route.nodes)
        assert drone["cost"] == pytest.approx(route.cost.components) and drone["gmir"] == pytest.approx(route.gmir)
        assert drone["possibility"] == twin.possibility
        assert drone["alternatives"] == len(drone_plan.pareto) - 1
    (fleet,) = fleets
    assert not any(peer.running for peer in fleet.peers)
    assert_deconfliction_part(tmp_path, fleet, out, flights=DEMO_FLIGHTS)
    assert_flown_part(tmp_path, out, captured.err, served)
    origins = {d.id: scenario.network.graph.nodes[(d.layer, d.origin)] for d in scenario.drones}
    for drone in drones:
        flavour = Flavour(drone["flavour"])
        assert fleet.peer_for(drone["system_id"]).behaviour.flavour is flavour
        # each simulated vehicle stood at its drone's origin, and the upload's home check measured it there
        home = fleet.peer_for(drone["system_id"]).vehicle(drone["system_id"]).home
        origin = origins[drone["drone"]]
        assert (home.lat, home.lon) == pytest.approx((origin["lat"], origin["lon"]), abs=1e-7)
        assert drone["home_offset_m"] == 0.0
        mission = read_qgc_plan(tmp_path / "missions" / f"{drone['drone']}.plan", flavour=flavour)
        stored, fence = _read_back(fleet, drone)
        assert drone["items"] == len(mission.items) == len(stored)
        assert_stored_equals(stored, mission.items, flavour=flavour)
        assert_stored_equals(fence, mission.fence, flavour=flavour)
        # pymavlink's own reader of the WPL file sees the same commands and positions.
        loader = mavwp.MAVWPLoader()
        loader.load(str(tmp_path / "missions" / f"{drone['drone']}.waypoints"))
        wpl = [loader.wp(i) for i in range(loader.count())]
        real_stored = stored[1:] if flavour.home_is_item0 else stored
        assert [w.command for w in wpl[1:]] == [s.command for s in real_stored]
        for w, s in zip(wpl[1:], real_stored):
            if s.is_global and s.x:
                assert (w.x, w.y) == pytest.approx((s.lat, s.lon), abs=1.5e-7)
                assert w.z == pytest.approx(s.z, abs=1e-3)


def assert_deconfliction_part(out_dir, fleet, out, *, flights):
    """The demand was deconflicted (0 conflicts by the independent counter, some before), its
    missions verified and stored as the peers hold them, each waiting for its departure as its
    flavour does, and the pictures written."""
    folder = out_dir / "deconfliction"
    report = json.loads((folder / "upload.json").read_text())
    summary, rows = report["summary"], report["flights"]
    assert summary["flights"] == flights and summary["conflicts_before"]["total"] > 0
    assert summary["conflicts_after"]["total"] == 0
    assert 0 <= summary["start_late_max_s"] < 0.001 < summary["start_tolerance_s"]   # ArduPilot: to the ms
    assert len(rows) == summary["placed"] and all(row["verified"] for row in rows)
    assert all(row["home_offset_m"] == 0.0 for row in rows)                  # each stood at its origin
    assert f"conflicts {summary['conflicts_before']['total']:,} → 0" in out
    scenario = load_scenario(folder / "scenario.json")               # as `zsp demand` wrote it
    result, _ = deconflict_scenario(scenario)
    sep = result.settings.separation
    assert count_conflicts(counter_flights(result), sep.horizontal_m, sep.vertical_m,
                           result.settings.conflict_possibility)["total"] == 0
    assert [p.request.id for p in result.placed] == [row["flight"] for row in rows]
    for row in rows:
        flavour = Flavour(row["flavour"])
        peer = fleet.peer_for(row["system_id"])
        mission = read_qgc_plan(folder / "missions" / f"{row['flight']}.plan", flavour=flavour)
        stored = peer.stored(MissionType.MISSION)
        if flavour is Flavour.ARDUPILOT:       # written for the peer's clock as the gateway measured it
            on_board = held_departure(mission_from_vehicle({MissionType.MISSION: stored}, flavour))
            shift_s = ((on_board.departure_ms - held_departure(mission).departure_ms + 43_200_000) % 86_400_000
                       - 43_200_000) / 1000
            # written for the latest the clock may be (gateway.start.planned_offset): the margin on top of a
            # simulated clock a few ms off ours and its measurement's uncertainty
            assert abs(shift_s - StartTiming().clock_margin_s) < 0.05, shift_s
            assert_stored_equals(stored, shifted(mission, shift_s).items if shift_s else mission.items, flavour=flavour)
        else:
            assert_stored_equals(stored, mission.items, flavour=flavour)
        held = held_departure(mission)
        departure = datetime.fromisoformat(row["departure"])
        if flavour is Flavour.ARDUPILOT:
            assert held.departure_ms == ms_of_day(departure_instant(departure))
        else:
            assert held is None and all(item.command != Command.NAV_DELAY for item in mission.items)
    names = sorted(p.name for p in (folder / "pictures").iterdir() if not p.name.startswith("."))
    assert names == ["delays.png", "time-space-1.png", "time-space-2.png", "time-space-3.png"]
    assert all((folder / "pictures" / name).read_bytes()[:8] == PNG_SIGNATURE for name in names)


def assert_flown_part(out_dir, out, err, served):
    """The deconflicted flights leaving in the plan's first minutes were flown and watched, ArduPilot's and PX4's
    (each vehicle set to its aircraft's rates by the upload): every one landed and disarmed, none fell out of conformance, each tlog (read by pymavlink) ends on the ground at its
    flight's destination; the live map was served on 127.0.0.1 while they flew, and closed after."""
    folder = out_dir / "deconfliction"
    scenario = load_scenario(folder / "scenario.json")
    result, _ = deconflict_scenario(scenario)
    early = [p for p in result.placed if p.departure_s <= demo_fly.WINDOW_S]
    assert {scenario.vehicle(p.request.id).flavour for p in early} == {Flavour.ARDUPILOT, Flavour.PX4}
    report = json.loads((folder / "flown" / "conformance.json").read_text())
    assert report["speedup"] == DEMO_SPEEDUP and report["policy"] == scenario.monitor.response.value
    assert sorted(d["drone"] for d in report["drones"]) == sorted(p.request.id for p in early) and early
    for drone in report["drones"]:
        assert drone["state"] == "ended", drone
        assert [t["to"] for t in drone["transitions"]] == ["conforming", "ended"], drone["transitions"]
        assert drone["response"] is None and drone["conforming_share"] == 1.0
        flight = next(d for d in scenario.drones if d.id == drone["drone"])
        goal = scenario.network.graph.nodes[(flight.layer, flight.destination)]
        log = mavutil.mavlink_connection(str(folder / "flown" / f"{drone['drone']}.tlog"))
        positions, reached = [], 0
        while (msg := log.recv_match(type=["GLOBAL_POSITION_INT", "MISSION_ITEM_REACHED"])) is not None:
            if msg.get_type() == "MISSION_ITEM_REACHED":
                reached += 1
            elif msg.get_srcSystem() == drone["system_id"]:
                positions.append(msg)
        last = positions[-1]
        assert reached > 0 and last.relative_alt < 500                     # mm: on the ground
        assert LocalProjection(goal["lat"], goal["lon"]).to_xy([(last.lat / 1e7, last.lon / 1e7)])[0] == \
            pytest.approx((0.0, 0.0), abs=3.0)                               # at its destination
    [(url, status, page)] = served
    assert url.startswith("http://127.0.0.1:") and status == 200 and b"<html" in page.lower()
    assert f"live map: {url}" in err
    with pytest.raises(OSError):
        urllib.request.urlopen(url, timeout=2)                             # closed once they had landed
    assert "conformance" in out and f"{len(early)} deconflicted flights flown" in out
    assert f"{len(early)} of {len(early)} flown conforming" in out


def test_demo_writes_the_plan_json_of_zsp_plan_and_the_pictures(fleets, tmp_path, capsys):
    assert main(["demo", "--drones", "3", "--demand", "0", "--out", str(tmp_path)]) == 0
    capsys.readouterr()
    assert main(["plan", "simulation-2", "--json"]) in (0, 1)
    whole = json.loads(capsys.readouterr().out)
    assert json.loads((tmp_path / "plan.json").read_text()) == {"drones": whole["drones"][:3]}
    uploaded = json.loads((tmp_path / "upload.json").read_text())["drones"]
    for row, planned in zip(uploaded, whole["drones"][:3]):          # the upload report carries the flight
        assert row["aircraft"] == planned["aircraft"] == "iris-plus"
        assert row["duration_s"] == planned["dijkstra"]["duration_s"] and row["energy_wh"] == planned["dijkstra"]["energy_wh"]
        assert row["energy_necessity"] == planned["dijkstra"]["energy_necessity"] and row["battery_ok"] is True
    names = sorted(p.name for p in (tmp_path / "pictures").iterdir() if not p.name.startswith("."))
    assert names == ["airways.png", "energy.png", "profile-drone-001.png", "profile-drone-002.png",
                     "profile-drone-003.png", "uncertainty.png"]
    for name in names:
        assert (tmp_path / "pictures" / name).read_bytes()[:8] == PNG_SIGNATURE
    assert sorted(p.name for p in (tmp_path / "missions").iterdir() if not p.name.startswith(".")) == sorted(
        f"drone-00{i}{suffix}" for i in (1, 2, 3) for suffix in (".plan", ".waypoints", ".geojson"))


def test_demo_with_loss_still_verifies_and_the_links_really_lost_messages(fleets, tmp_path, capsys):
    code = main(["demo", "--drones", "4", "--demand", "0", "--loss", "0.05", "--out", str(tmp_path)])
    drones = json.loads((tmp_path / "upload.json").read_text())["drones"]
    assert code == 0, [(d["drone"], d["error"]) for d in drones]
    (fleet,) = fleets
    lost = sum(entry.fate is Fate.LOST for peer in fleet.peers for direction in Direction
               for entry in peer.fault_log(direction))
    assert lost > 0
    for drone in drones:
        flavour = Flavour(drone["flavour"])
        mission = read_qgc_plan(tmp_path / "missions" / f"{drone['drone']}.plan", flavour=flavour)
        stored, _ = _read_back(fleet, drone)
        assert_stored_equals(stored, mission.items, flavour=flavour)


def test_demo_leaves_out_stale_files_of_an_earlier_run(fleets, tmp_path, capsys):
    (tmp_path / "missions").mkdir()
    (tmp_path / "missions" / "old-drone.plan").write_text("{}")  # not ours: never touched
    (tmp_path / "missions" / "notes.txt").write_text("mine")
    assert main(["demo", "--drones", "2", "--demand", "0", "--out", str(tmp_path)]) == 0
    assert "profile-drone-002.png" in {p.name for p in (tmp_path / "pictures").iterdir()}
    assert main(["demo", "--drones", "1", "--demand", "0", "--out", str(tmp_path)]) == 0
    assert sorted(p.name for p in (tmp_path / "missions").iterdir() if not p.name.startswith(".")) == [
        "drone-001.geojson", "drone-001.plan", "drone-001.waypoints", "notes.txt", "old-drone.plan"]
    assert "profile-drone-002.png" not in {p.name for p in (tmp_path / "pictures").iterdir()}


def test_demo_exits_1_when_a_drone_cannot_be_planned_and_still_flies_the_others(fleets, tmp_path, capsys):
    scenario = {
        "name": "three nodes",
        "layers": [{"name": "low", "altitude_m": 50}],
        "network": {"nodes": [{"id": "a", "lat": 21.870, "lon": -102.290}, {"id": "b", "lat": 21.871, "lon": -102.289},
                              {"id": "c", "lat": 21.872, "lon": -102.291}],
                    "arcs": [{"from": "a", "to": "b", "length_m": 150, "bidirectional": True}]},
        "drones": [{"id": "ok", "system_id": 5, "origin": "a", "destination": "b"},
                   {"id": "stranded", "system_id": 6, "origin": "a", "destination": "c"}],
    }
    path = tmp_path / "three.json"
    path.write_text(json.dumps(scenario))
    assert main(["demo", "--scenario", str(path), "--demand", "0", "--out", str(tmp_path / "out")]) == 1
    drones = {d["drone"]: d for d in json.loads((tmp_path / "out" / "upload.json").read_text())["drones"]}
    assert drones["ok"]["verified"] is True
    assert drones["stranded"]["verified"] is False and "unreachable" in drones["stranded"]["error"]
    (fleet,) = fleets
    assert fleet.system_ids == (5,)
    assert "1 of 2 missions verified" in capsys.readouterr().out


@pytest.mark.parametrize("arguments, message", [
    (["--loss", "1.5"], "--loss: expected a probability 0 <= P < 1, got '1.5'"),
    (["--loss", "lots"], "--loss: expected a probability 0 <= P < 1, got 'lots'"),
    (["--drones", "0"], "--drones: expected a positive integer, got '0'"),
    (["--drones", "99"], "--drones: 99 asked, but scenario 'simulation-2' has 15 drones"),
    (["--demand", "-1"], "--demand: expected a non-negative integer, got '-1'"),
    (["--speedup", "0.5"], "--speedup: expected a speed-up from 1 to 1000, got '0.5'"),
    (["--demand", "241"], "--demand: 241 flights beside the scenario's drones need system ids above 255"),
    (["--scenario", "atlantis"], "atlantis"),
])
def test_demo_bad_input_exits_2_with_one_line(fleets, tmp_path, capsys, arguments, message):
    try:
        code = main(["demo", *arguments, "--out", str(tmp_path)])
    except SystemExit as exc:  # argparse refuses the value itself
        code = exc.code
    assert code == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and message in lines[0] and "Traceback" not in captured.err
    assert not fleets and not (tmp_path / "upload.json").exists()


def test_demo_refuses_an_unusable_out_before_planning(fleets, tmp_path, capsys, monkeypatch):
    taken = tmp_path / "a-file"
    taken.write_text("")
    monkeypatch.setattr(demo, "plan", lambda *a, **k: pytest.fail("planned before checking --out"))
    assert main(["demo", "--drones", "1", "--out", str(taken / "out")]) == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert str(taken) in line and "Not a directory" in line and not fleets


def test_demo_bad_scenario_file_exits_2_naming_the_file(fleets, tmp_path, capsys):
    path = tmp_path / "broken.json"
    path.write_text('{"name": "x", "layers": [')
    assert main(["demo", "--scenario", str(path), "--out", str(tmp_path)]) == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert str(path) in line and "invalid JSON" in line


def test_demo_help_explains_itself_with_an_example(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["demo", "--help"])
    assert exc.value.code == 0
    text = capsys.readouterr().out
    for word in ("--scenario", "--loss", "--drones", "--demand", "--speedup", "--no-map", "--out", "Example: zsp demo"):
        assert word in text



def test_demo_a_route_that_cannot_become_a_mission_fails_only_that_drone(fleets, tmp_path, capsys, monkeypatch):
    from missions.errors import RouteError
    from zsp import jobs

    real = jobs.route_to_mission

    def refuse_drone_2(network, route, *, drone, **options):
        if drone.id == "drone-002":
            raise RouteError("route: arc ('low', 1) -> ('low', 2) is closed")
        return real(network, route, drone=drone, **options)

    monkeypatch.setattr(jobs, "route_to_mission", refuse_drone_2)
    assert main(["demo", "--drones", "3", "--demand", "0", "--out", str(tmp_path)]) == 1
    drones = {d["drone"]: d for d in json.loads((tmp_path / "upload.json").read_text())["drones"]}
    assert drones["drone-002"]["verified"] is False and "is closed" in drones["drone-002"]["error"]
    assert drones["drone-001"]["verified"] and drones["drone-003"]["verified"]
    (fleet,) = fleets
    assert fleet.system_ids == (1, 3)
    assert not (tmp_path / "missions" / "drone-002.plan").exists()


def test_demo_exits_1_with_one_line_when_a_simulated_autopilot_fails(tmp_path, capsys, monkeypatch):
    from sitl_stubs.errors import PeerError

    class FailingFleet(Fleet):
        def stop(self):
            super().stop()
            raise PeerError("peer: pump thread failed: boom")

    monkeypatch.setattr(demo, "Fleet", FailingFleet)
    assert main(["demo", "--drones", "1", "--demand", "0", "--out", str(tmp_path)]) == 1
    captured = capsys.readouterr()
    assert "1 of 1 missions verified" in captured.out
    assert captured.err.strip().splitlines()[-1] == (
        "zsp demo: error: a simulated autopilot failed: peer: pump thread failed: boom")
    assert "Traceback" not in captured.err
