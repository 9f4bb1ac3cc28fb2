"""``zsp demand``, ``zsp plan --deconflict`` and the 4-D exports through ``zsp.cli.main``."""

from __future__ import annotations

import json

import pytest

from _conflict_counter import count_conflicts
from _deconflict_fixtures import counter_flights, grid_data
from _intent_counter import intent_boxes, intersecting_pairs, vertex_counts
from planner.deconflict.scenario import parse_deconfliction
from planner.errors import ScenarioError
from planner.scenario import load_scenario as load_airspace
from zsp.cli import main


def _grid(rows=3, cols=3, drones=(), deconfliction=None):
    data = grid_data(rows, cols, spacing_deg=0.004, beta=0.2, elevation_m=1880, drones=drones)
    if deconfliction is not None:
        data["deconfliction"] = deconfliction
    return data


def _write(tmp_path, data, name="s.json"):
    path = tmp_path / name
    path.write_text(json.dumps(data))
    return str(path)


def test_demand_then_deconflicted_plan_has_no_conflicts(tmp_path, capsys):
    base = _write(tmp_path, _grid(4, 4, deconfliction={"start_time": "2026-12-16T17:00:00Z",
                                                          "separation": {"horizontal_m": 40, "vertical_m": 25}}))
    out = tmp_path / "demand.json"
    assert main(["demand", base, "--flights", "12", "--window", "2", "--seed", "3", "--min-distance", "500",
                 "--out", str(out)]) == 0
    data = json.loads(out.read_text())
    assert len(data["drones"]) == 12 and all(len(d["departure_s"]) == 2 for d in data["drones"])
    capsys.readouterr()
    code = main(["plan", str(out), "--deconflict", "--json"])
    document = json.loads(capsys.readouterr().out)
    summary = document["summary"]
    assert code == (1 if summary["refused"] else 0)
    assert summary["conflicts_after"]["total"] == 0 and summary["conflicts_before"]["total"] > 0
    placed = [d for d in document["drones"] if "error" not in d]
    assert len(placed) == summary["placed"] > 0
    for drone in placed:
        window = next(d["departure_s"] for d in data["drones"] if d["id"] == drone["id"])
        assert window[0] <= drone["departure_s"] <= window[1]
        assert drone["legs"][0]["entry_s"][0] == pytest.approx(drone["departure_s"])


def test_exports_need_a_start_time_and_write_intents_and_bluesky(tmp_path, capsys):
    drones = [{"id": "a", "system_id": 1, "origin": "0-0", "destination": "0-2"},
              {"id": "b", "system_id": 2, "origin": "0-2", "destination": "0-0"}]
    path = _write(tmp_path, _grid(drones=drones))
    assert main(["export", path, "--format", "intents", "--out", str(tmp_path / "i")]) == 2
    assert "start_time" in capsys.readouterr().err
    for text, says in (("yesterday", "not an RFC 3339 time"), ("2026-12-16T17:00:00", "needs a time zone (e.g. Z)")):
        assert main(["export", path, "--format", "intents", "--start", text, "--out", str(tmp_path / "i")]) == 2
        assert f"--start: {says}, got {text!r}" in capsys.readouterr().err
    for fmt in ("intents", "bluesky"):
        for extra in ([], ["--deconflict"]):
            assert main(["export", path, "--format", fmt, *extra, "--start", "2026-12-16T17:00:00Z",
                         "--out", str(tmp_path / f"{fmt}{len(extra)}")]) == 0
    assert sorted(p.name for p in (tmp_path / "intents1").iterdir()) == ["a.intent.json", "b.intent.json"]
    alone = json.loads((tmp_path / "intents0" / "b.intent.json").read_text())
    placed = json.loads((tmp_path / "intents1" / "b.intent.json").read_text())
    # Head-on with a on the direct street: deconflicted, b waits or takes another street or layer.
    assert alone["time_start"]["value"] <= placed["time_start"]["value"] and alone["details"] != placed["details"]
    assert (tmp_path / "bluesky1" / "fleet.scn").read_text().count(">CRE ") == 2
    assert main(["export", path, "--format", "intents", "--deconflict", "--drone", "b", "--start",
                 "2026-12-16T17:00:00Z", "--out", str(tmp_path / "b")]) == 0
    only_b = json.loads((tmp_path / "b" / "b.intent.json").read_text())       # still deconflicted against a
    assert [p.name for p in (tmp_path / "b").iterdir()] == ["b.intent.json"]
    assert (only_b["time_start"], only_b["details"]) == (placed["time_start"], placed["details"])
    assert main(["export", path, "--format", "plan", "--deconflict", "--out", str(tmp_path / "p")]) == 0
    assert sorted(p.name for p in (tmp_path / "p").iterdir() if not p.name.startswith(".")) == ["a.plan", "b.plan"]


def test_an_intent_over_f3548s_vertex_limit_is_written_with_its_volumes_joined(tmp_path, capsys):
    """At a 10 m minimum a street is cut every 4.9 m: a 3.7 km flight's slices are over 10,000 vertices (on
    the old export it was refused: exit 1). Its volumes are joined within the limit, meeting no other
    drone's (tests/_intent_counter.py), and the table says the largest intent's count."""
    drones = [{"id": "long", "system_id": 1, "origin": "0-0", "destination": "0-9"},
              {"id": "short", "system_id": 2, "origin": "0-9", "destination": "0-7"}]
    path = _write(tmp_path, _grid(1, 10, drones=drones, deconfliction={
        "start_time": "2026-12-16T17:00:00Z", "separation": {"horizontal_m": 10, "vertical_m": 25}}))
    capsys.readouterr()
    assert main(["export", path, "--format", "intents", "--deconflict", "--out", str(tmp_path / "i")]) == 0
    intents = {p.name.removesuffix(".intent.json"): json.loads(p.read_text()) for p in (tmp_path / "i").iterdir()}
    counts = vertex_counts(intents)
    assert set(intents) == {"long", "short"} and 9_000 < counts["long"] <= 10_000
    assert intersecting_pairs(intent_boxes(intents)) == set()
    assert f"{counts['long']:,} of 10,000" in capsys.readouterr().out


@pytest.mark.parametrize("section, drone, message", [
    ({"conflict_possibility": 2}, {}, "deconfliction.conflict_possibility"),
    ({"separation": {"horizontal_m": -1}}, {}, "deconfliction.separation.horizontal_m"),
    ({"hover_nodes": ["nowhere"]}, {}, "deconfliction.hover_nodes[0]"),
    ({"start_time": "yesterday"}, {}, "deconfliction.start_time"),
    ({"aircraft": "m210"}, {}, "deconfliction.aircraft: the leg times use each drone's own aircraft"),
    ({}, {"priority": "vip"}, "drones[0].priority"),
    ({}, {"departure_s": [5, 1]}, "drones[0].departure_s"),
    ({"start_tolerance_s": 0.1}, {}, "deconfliction.start_tolerance_s: must be within [0.2, 1] s, got 0.1"),
    ({"start_tolerance_s": "1"}, {}, "deconfliction.start_tolerance_s"),
    ({"start_tolerance_s": 1.0, "resync": {"spread_s": 0.8}},
     {}, "deconfliction.resync.spread_s: must exceed the 1 s a sync leaves the times wide"),
])
def test_bad_deconfliction_fields_are_named(section, drone, message):
    data = _grid(drones=[{"id": "a", "origin": "0-0", "destination": "0-2", **drone}], deconfliction=section)
    airspace = load_airspace(data, other_fields={"": {"deconfliction"}, "drones": {"departure_s", "priority"}})
    with pytest.raises(ScenarioError, match=message.replace("[", r"\[").replace("]", r"\]")):
        parse_deconfliction(data, "s.json", airspace)


def test_a_bad_field_through_the_cli_is_exit_2(tmp_path, capsys):
    path = _write(tmp_path, _grid(drones=[{"id": "a", "system_id": 1, "origin": "0-0", "destination": "0-2"}],
                                  deconfliction={"conflict_possibility": -0.5}))
    assert main(["plan", path, "--deconflict"]) == 2
    assert "conflict_possibility" in capsys.readouterr().err


def test_the_counter_agrees_with_the_cli_plan(tmp_path, capsys):
    from planner.deconflict import Separation
    from zsp.deconfliction import deconflict_scenario
    from zsp.scenario import load_scenario

    drones = [{"id": f"d{i}", "system_id": i + 1, "origin": o, "destination": d, "departure_s": t}
              for i, (o, d, t) in enumerate([("0-0", "2-2", 0), ("2-2", "0-0", 3), ("0-2", "2-0", 1), ("2-0", "0-2", 2)])]
    scenario = load_scenario(_grid(drones=drones))
    result, _ = deconflict_scenario(scenario)
    sep = Separation()
    assert count_conflicts(counter_flights(result), sep.horizontal_m, sep.vertical_m, 0.1)["total"] == 0


def test_plot_deconflict_draws_time_space_diagrams_and_delays(tmp_path, capsys):
    drones = [{"id": f"d{i}", "system_id": i + 1, "origin": o, "destination": d}
              for i, (o, d) in enumerate([("0-0", "0-2"), ("0-2", "0-0"), ("0-0", "2-2")])]
    path = _write(tmp_path, _grid(drones=drones))
    assert main(["plot", path, "--deconflict", "--out", str(tmp_path / "pics")]) == 0
    written = capsys.readouterr().out.split()
    assert [p.rsplit("/", 1)[-1] for p in written][-1] == "delays.png"
    assert any("time-space-1.png" in p for p in written)
    for p in written:
        assert open(p, "rb").read(8) == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("tolerance", [None, 1.0])
def test_each_drone_is_timed_and_searched_as_its_own_aircraft_its_takeoff_as_late_as_the_start_tolerance(tolerance):
    from planner.flight.flown import mission_times
    from planner.flight.model import leg_flights
    from zsp.deconfliction import START_TOLERANCE_S, deconflict_scenario, later_takeoff, start_timing
    from zsp.scenario import load_scenario

    drones = [{"id": "iris", "system_id": 1, "origin": "0-0", "destination": "2-2"},
              {"id": "heavy", "system_id": 2, "origin": "0-0", "destination": "2-2", "aircraft": "m210"}]
    given = {} if tolerance is None else {"start_tolerance_s": tolerance}
    scenario = load_scenario(_grid(drones=drones, deconfliction=given))
    tolerance = START_TOLERANCE_S if tolerance is None else tolerance
    timing = start_timing(scenario)                         # the gateway starts no later than the plan holds
    assert timing.late_s == timing.clock_tolerance_s == tolerance
    result, _ = deconflict_scenario(scenario)
    by_id = {p.request.id: p for p in result.placements}
    for drone in scenario.drones:
        placement = by_id[drone.id]
        assert placement.request.aircraft == drone.aircraft
        for candidate in placement.request.candidates:
            aircraft = scenario.aircraft_of(drone)
            constant = leg_flights(candidate.legs, aircraft, scenario.winds)[0]
            expected = mission_times(scenario.network, aircraft, scenario.airspace.flight).shifted(candidate.legs, constant)
            assert candidate.durations == tuple(later_takeoff(expected, tolerance))
    assert by_id["iris"].request.candidates[0].durations != by_id["heavy"].request.candidates[0].durations


def test_a_demand_beyond_the_system_ids_is_a_planning_scenario(tmp_path, capsys):
    base = _write(tmp_path, _grid(4, 4, deconfliction={}))
    out = tmp_path / "big.json"
    assert main(["demand", base, "--flights", "300", "--window", "30", "--seed", "2", "--min-distance", "500",
                 "--out", str(out)]) == 0
    assert "planning only" in capsys.readouterr().out
    drones = json.loads(out.read_text())["drones"]
    assert len(drones) == 300 and not any("system_id" in d for d in drones)
    small = tmp_path / "small.json"
    assert main(["demand", base, "--flights", "255", "--window", "30", "--seed", "2", "--min-distance", "500",
                 "--out", str(small)]) == 0
    assert [d["system_id"] for d in json.loads(small.read_text())["drones"]] == list(range(1, 256))
    capsys.readouterr()
    assert main(["upload", str(out), "--drone", drones[0]["id"], "--link",
                 f"{drones[0]['id']}=udpout:127.0.0.1:9"]) == 2
    error = capsys.readouterr().err
    assert drones[0]["id"] in error and "no system_id" in error


def test_a_start_given_in_another_zone_is_the_same_instant_in_utc():
    from datetime import datetime, timedelta, timezone

    from zsp.deconfliction import plan_start
    start = plan_start(None, "2026-12-16T18:00:00+02:00")       # the text alone: no scenario read
    assert start == datetime(2026, 12, 16, 16, 0, tzinfo=timezone.utc) and start.utcoffset() == timedelta(0)


def test_demand_keeps_every_file_of_the_scenario_and_refuses_to_overwrite_it(tmp_path, capsys):
    """Elevations relative to the scenario's folder stay found from the demand's; --out is not the input."""
    data = _grid(4, 4, deconfliction={})
    data["network"]["elevations"] = "ground/elevations.json"
    (tmp_path / "ground").mkdir()
    (tmp_path / "ground" / "elevations.json").write_text(json.dumps({n["id"]: 1880.0 for n in data["network"]["nodes"]}))
    base = _write(tmp_path, data)
    (tmp_path / "out").mkdir()
    out = tmp_path / "out" / "demand.json"
    assert main(["demand", base, "--flights", "6", "--window", "2", "--min-distance", "300", "--layer", "high",
                 "--out", str(out)]) == 0
    said = " ".join(capsys.readouterr().out.split())
    assert "6 flights over 2 min on layer 'high', each the default aircraft 'iris-plus' without link or flavour" in said
    written = json.loads(out.read_text())
    assert written["network"]["elevations"] == "../ground/elevations.json"
    assert {d["layer"] for d in written["drones"]} == {"high"}
    before = (tmp_path / "s.json").read_text()
    assert main(["demand", base, "--flights", "6", "--window", "2", "--out", base]) == 2
    assert "is the scenario the demand is drawn from" in capsys.readouterr().err
    assert (tmp_path / "s.json").read_text() == before
    assert main(["demand", base, "--flights", "6", "--window", "2", "--layer", "mid", "--out", str(tmp_path / "x.json")]) == 2
    assert "mid" in capsys.readouterr().err and not (tmp_path / "x.json").exists()
    assert main(["demand", base, "--flights", "6", "--window", "2", "--min-distance", "90000",
                 "--out", str(tmp_path / "x.json")]) == 2
    assert "m apart); lower --min-distance" in capsys.readouterr().err and not (tmp_path / "x.json").exists()
    assert [p.name for p in (tmp_path / "out").iterdir()] == ["demand.json"]       # nothing staged is left


def test_an_unknown_deconfliction_field_lists_only_the_allowed_ones(tmp_path):
    data = _grid(drones=[{"id": "a", "origin": "0-0", "destination": "0-2"}], deconfliction={"colour": 1})
    airspace = load_airspace(data, other_fields={"": {"deconfliction"}, "drones": {"departure_s", "priority"}})
    with pytest.raises(ScenarioError, match="deconfliction.colour: unknown field") as refused:
        parse_deconfliction(data, "s.json", airspace)
    assert "aircraft" not in str(refused.value)


def test_a_demand_into_a_missing_folder_names_the_file(tmp_path, capsys):
    base = _write(tmp_path, _grid(4, 4, deconfliction={}))
    out = tmp_path / "nowhere" / "demand.json"
    assert main(["demand", base, "--flights", "3", "--window", "1", "--out", str(out)]) == 2
    assert capsys.readouterr().err == f"zsp demand: error: {out}: its folder {out.parent} does not exist\n"
