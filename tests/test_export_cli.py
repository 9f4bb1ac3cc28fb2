"""``zsp export``: one file per drone in each format, atomic replacement, exit codes and one-line errors."""

from __future__ import annotations

import copy
import json
import os

import pytest

from _mission_fixtures import SCENARIO
from zsp.cli import main
from missions.build import route_to_mission
from missions.wpl import FENCE_SUFFIX, read_wpl_fence
from missions.items import Command, Flavour
from missions.qgc_plan import read_qgc_plan
from missions.wpl import read_wpl


@pytest.fixture
def scenario_file(tmp_path):
    path = tmp_path / "grid.json"
    path.write_text(json.dumps(SCENARIO))
    return path


def expected_missions(scenario_path, spec, **kwargs):
    """What the export should contain, computed directly with the planner and the builder."""
    from planner import plan
    from zsp.scenario import load_scenario

    scenario = load_scenario(scenario_path)
    comes_back = kwargs.get("end", scenario.mission.end) == "rtl"
    return {p.drone.id: route_to_mission(scenario.network, p.route(spec), flavour=scenario.vehicle(p.drone).flavour,
                                         settings=scenario.mission, drone=p.drone,
                                         back=p.back if comes_back else None, **kwargs)
            for p in plan(scenario.airspace, returns=comes_back)}


@pytest.mark.parametrize("spec", ["dijkstra", "pareto", "pareto:1", "crisp"])
def test_plan_files_hold_each_drones_mission(scenario_file, tmp_path, spec, capsys):
    out = tmp_path / "out"
    assert main(["export", str(scenario_file), "--format", "plan", "--route", spec, "--out", str(out)]) == 0
    expected = expected_missions(scenario_file, "pareto:1" if spec == "pareto" else spec)
    assert sorted(p.name for p in out.iterdir() if not p.name.startswith(".")) == ["ap-2.plan", "px4-1.plan"]
    for drone_id, mission in expected.items():
        assert read_qgc_plan(out / f"{drone_id}.plan") == mission
    assert "px4-1" in capsys.readouterr().out


def test_wpl_and_geojson_files(scenario_file, tmp_path):
    out = tmp_path / "out"
    assert main(["export", str(scenario_file), "--format", "wpl", "--out", str(out), "--end", "rtl"]) == 0
    assert main(["export", str(scenario_file), "--format", "geojson", "--out", str(out)]) == 0
    expected = expected_missions(scenario_file, "dijkstra", end="rtl")
    for drone_id, mission in expected.items():
        back = read_wpl(out / f"{drone_id}.waypoints", flavour=mission.flavour)
        assert back.items == mission.items and back.home == mission.home
        # A planned way back, landing at the origin (issue 11: returns are planned).
        assert back.items[-1].command == Command.NAV_LAND
        assert (back.items[-1].lat, back.items[-1].lon) == pytest.approx((back.home.lat, back.home.lon), abs=1e-7)
        document = json.loads((out / f"{drone_id}.geojson").read_text())
        kinds = [feature["properties"]["feature"] for feature in document["features"]]
        assert kinds == ["route", "corridor"]
        assert document["features"][0]["properties"]["route_kind"] == "dijkstra"
    assert read_wpl(out / "ap-2.waypoints").flavour is Flavour.ARDUPILOT


def test_wpl_for_a_px4_drone_warns_about_mavsdk(scenario_file, tmp_path, capsys):
    assert main(["export", str(scenario_file), "--format", "wpl", "--out", str(tmp_path / "o")]) == 0
    warnings = [line for line in capsys.readouterr().err.splitlines() if "warning" in line and "failsafe" not in line]
    assert len(warnings) == 1 and "drone 'px4-1'" in warnings[0] and "prefer --format plan" in warnings[0]


def test_fence_altitude_margin_reaches_the_file(scenario_file, tmp_path):
    out = tmp_path / "out"
    assert main(["export", str(scenario_file), "--out", str(out), "--fence-altitude-margin", "20"]) == 0
    expected = expected_missions(scenario_file, "dijkstra", fence_altitude_margin_m=20.0)
    for drone_id, mission in expected.items():
        assert read_qgc_plan(out / f"{drone_id}.plan").fence_altitude == mission.fence_altitude
        assert mission.fence_altitude[0] == 80.0 and mission.fence_altitude[1] in (120.0, 170.0)


def test_existing_files_are_replaced_whole_and_no_temporary_file_is_left(scenario_file, tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "px4-1.plan").write_text("old")
    os.chmod(out / "px4-1.plan", 0o640)
    assert main(["export", str(scenario_file), "--out", str(out)]) == 0
    assert read_qgc_plan(out / "px4-1.plan").name == "px4-1"
    assert os.stat(out / "px4-1.plan").st_mode & 0o777 == 0o640
    assert sorted(p.name for p in out.iterdir() if not p.name.startswith(".")) == ["ap-2.plan", "px4-1.plan"]


def test_a_failed_write_keeps_the_old_file(scenario_file, tmp_path, monkeypatch, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "px4-1.plan").write_text("old")

    def no_room(*args, **kwargs):
        raise OSError(28, "No space left on device", str(out / "px4-1.plan"))

    monkeypatch.setattr(os, "replace", no_room)
    assert main(["export", str(scenario_file), "--out", str(out)]) == 2
    assert (out / "px4-1.plan").read_text() == "old"
    assert [p.name for p in out.iterdir() if not p.name.startswith(".")] == ["px4-1.plan"]
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"zsp export: error: {out / 'px4-1.plan'}: No space left on device"]


def test_drones_without_the_route_are_reported_and_the_others_written(tmp_path, capsys):
    scenario = copy.deepcopy(SCENARIO)
    scenario["drones"].append({"id": "stuck", "system_id": 3, "origin": "n1", "destination": "n1", "layer": "low"})
    path = tmp_path / "s.json"
    path.write_text(json.dumps(scenario))
    out = tmp_path / "out"
    assert main(["export", str(path), "--out", str(out)]) == 1
    assert sorted(p.name for p in out.iterdir() if not p.name.startswith(".")) == ["ap-2.plan", "px4-1.plan"]
    assert "drone 'stuck'" in capsys.readouterr().err
    assert main(["export", str(path), "--route", "pareto:50", "--out", str(out)]) == 1


@pytest.mark.parametrize("argv, message", [
    (["--route", "pareto:0"], "argument --route: expected dijkstra, crisp, pareto or pareto:K"),
    (["--route", "fastest"], "argument --route"),
    (["--route", "pareto:\u00b2"], "argument --route: expected dijkstra, crisp, pareto or pareto:K"),
    (["--format", "kml"], "argument --format: invalid choice"),
    (["--fence-altitude-margin", "-1"], "argument --fence-altitude-margin"),
])
def test_bad_arguments_exit_2_with_one_line(scenario_file, tmp_path, argv, message, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["export", str(scenario_file), "--out", str(tmp_path / "o"), *argv])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]


@pytest.mark.parametrize("argv, refused", [
    (["--route", "crisp", "--format", "intents"], "--route crisp: not with intents"),
    (["--route", "pareto:6", "--deconflict"], "--route pareto:6: not with --deconflict"),
])
def test_a_route_option_a_4d_export_cannot_use_is_refused_not_ignored(scenario_file, tmp_path, argv, refused, capsys):
    assert main(["export", str(scenario_file), "--out", str(tmp_path / "o"), *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and refused in err[0] and not (tmp_path / "o").exists()


def test_bad_scenarios_exit_2_with_one_line(tmp_path, capsys):
    path = tmp_path / "broken.json"
    path.write_text("{")
    assert main(["export", str(path), "--out", str(tmp_path / "o")]) == 2
    scenario = copy.deepcopy(SCENARIO)
    scenario["mission"]["corridor_half_width_m"] = -3
    (tmp_path / "neg.json").write_text(json.dumps(scenario))
    assert main(["export", str(tmp_path / "neg.json"), "--out", str(tmp_path / "o")]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 2 and all(line.startswith("zsp export: error: ") for line in lines)
    assert "broken.json" in lines[0] and "corridor_half_width_m" in lines[1]


@pytest.mark.parametrize("drone_id", ["a/b", "..", "", "c\\d", "../evil", "x" * 300])
def test_drone_ids_that_are_not_file_names_are_refused_before_any_file(tmp_path, capsys, drone_id):
    scenario = copy.deepcopy(SCENARIO)
    scenario["drones"][1]["id"] = drone_id
    (tmp_path / "s.json").write_text(json.dumps(scenario))
    assert main(["export", str(tmp_path / "s.json"), "--out", str(tmp_path / "o")]) == 2
    assert "drones[1].id" in capsys.readouterr().err and not (tmp_path / "o").exists()


def test_an_export_is_one_set_and_removes_only_what_an_earlier_run_wrote(scenario_file, tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.plan").write_text("mine")  # a file no export wrote is never touched
    assert main(["export", str(scenario_file), "--out", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir() if not p.name.startswith(".")) == ["ap-2.plan", "notes.plan",
                                                                                   "px4-1.plan"]
    manifest = json.loads((out / f".zsp-export-{scenario_file.stem}.plan.json").read_text())
    assert sorted(manifest["files"]) == ["ap-2.plan", "px4-1.plan"]
    # ap-2 now fails (its destination is closed): its old file goes, the other stays current.
    broken = json.loads(scenario_file.read_text())
    broken["closed"] = {"nodes": [broken["drones"][1]["destination"]]}
    scenario_file.write_text(json.dumps(broken))
    assert main(["export", str(scenario_file), "--out", str(out)]) == 1
    assert sorted(p.name for p in out.iterdir() if not p.name.startswith(".")) == ["notes.plan", "px4-1.plan"]
    assert (out / "notes.plan").read_text() == "mine"
    # --drone answers for its drones' files only: the other drones' stay, and stay listed ...
    scenario_file.write_text(json.dumps({**broken, "closed": {}}))
    assert main(["export", str(scenario_file), "--out", str(out)]) == 0
    before = (out / "px4-1.plan").read_bytes()
    assert main(["export", str(scenario_file), "--out", str(out), "--drone", "ap-2"]) == 0
    assert (out / "px4-1.plan").read_bytes() == before and (out / "ap-2.plan").exists()
    manifest = json.loads((out / f".zsp-export-{scenario_file.stem}.plan.json").read_text())
    assert sorted(manifest["files"]) == ["ap-2.plan", "px4-1.plan"]
    assert manifest["owners"] == {"ap-2.plan": "ap-2", "px4-1.plan": "px4-1"}
    # ... and a selected drone that now fails loses its file, the others keep theirs
    scenario_file.write_text(json.dumps(broken))
    assert main(["export", str(scenario_file), "--out", str(out), "--drone", "ap-2"]) == 1
    assert sorted(p.name for p in out.iterdir() if not p.name.startswith(".")) == ["notes.plan", "px4-1.plan"]
    assert not [p for p in out.iterdir() if p.name.startswith(".zsp-staging")]
    # Another format is another set: the .plan files stay.
    assert main(["export", str(scenario_file), "--out", str(out), "--format", "geojson", "--drone", "px4-1"]) == 0
    assert (out / "px4-1.plan").exists() and (out / "px4-1.geojson").exists()


def test_wpl_export_writes_the_fence_beside_in_a_file_pymavlink_reads(scenario_file, tmp_path, monkeypatch):
    from pymavlink import mavutil, mavwp

    monkeypatch.setenv("MAVLINK20", "1")
    mavutil.set_dialect("common")

    out = tmp_path / "out"
    assert main(["export", str(scenario_file), "--format", "wpl", "--out", str(out)]) == 0
    expected = expected_missions(scenario_file, "dijkstra")
    for drone_id, mission in expected.items():
        path = out / f"{drone_id}{FENCE_SUFFIX}"
        assert read_wpl_fence(path) == mission.fence
        # The loader of MAVProxy's `fence load` (pymavlink, MAVLink 2) reads the same vertices.
        loader = mavwp.MissionItemProtocol_Fence()
        loader.load(str(path))
        vertices = [(round(w.x * 1e7), round(w.y * 1e7), w.command, w.param1) for w in loader.wpoints]
        assert vertices == [(item.x, item.y, int(item.command), item.param1) for item in mission.fence]


def test_drone_option_selects_and_names_unknown_drones(scenario_file, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["export", str(scenario_file), "--out", str(out), "--drone", "ap-2"]) == 0
    assert sorted(p.name for p in out.iterdir() if not p.name.startswith(".")) == ["ap-2.plan"]
    assert main(["export", str(scenario_file), "--out", str(tmp_path / "o2"), "--drone", "nope"]) == 2
    assert "--drone: no drone 'nope'" in capsys.readouterr().err and not (tmp_path / "o2").exists()
    assert main(["plan", str(scenario_file), "--drone", "px4-1", "--json"]) == 0
    assert [d["id"] for d in json.loads(capsys.readouterr().out)["drones"]] == ["px4-1"]
