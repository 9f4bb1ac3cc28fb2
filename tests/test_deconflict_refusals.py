"""``--deconflict`` as a newcomer meets it: every bad time refused by name, every refusal with its cause.

A 3 x 4 grid of our own (two layers) where the high layer's wind reaches the aircraft's top speed,
every arc is closed, the battery is too small or a time is absurdly far: each ends in exit 2 with
one line naming the field, or in refusals that say why, never a traceback or a numpy warning.
"""

from __future__ import annotations

import json
import warnings

import pytest

from _deconflict_fixtures import grid_data
from zsp.cli import main

ROWS, COLS = 3, 4


def grid(**changes) -> dict:
    """Two layers over a street grid, connectors at every node, three drones (``changes``: top-level fields)."""
    drones = [{"id": "a", "system_id": 1, "origin": "0-0", "destination": "2-3", "layer": "low"},
              {"id": "b", "system_id": 2, "origin": "2-0", "destination": "0-3", "layer": "low", "departure_s": 10},
              {"id": "c", "system_id": 3, "origin": "1-0", "destination": "1-3", "layer": "high"}]
    return {**grid_data(ROWS, COLS, layers=(("low", 60), ("high", 120)), spacing_deg=0.003,
                           connector_m=60, beta=0.2, drones=drones),
            "deconfliction": {"start_time": "2026-12-24T10:00:00Z"}, **changes}


def run(tmp_path, data: dict, command: str, *argv: str) -> int:
    """``zsp COMMAND s.json ARGV`` on ``data`` written to ``tmp_path/s.json``; a warning is an error."""
    path = tmp_path / "s.json"
    path.write_text(json.dumps(data))
    with warnings.catch_warnings():
        warnings.simplefilter("error")                      # a numpy RuntimeWarning must not leak
        return main([command, str(path), *argv])


def test_a_storm_on_another_layer_refuses_only_the_flights_that_need_it(tmp_path, capsys):
    data = grid()
    data["layers"][1]["wind"] = {"speed_m_s": [21, 1, 2]}           # the IRIS+ tops out at 20 m/s
    code = run(tmp_path, data, "plan", "--deconflict")
    out, err = capsys.readouterr()
    assert code == 1                                                  # c is refused, a and b are placed
    assert "drone 'c' refused: aircraft 'iris-plus' cannot fly layer 'high': wind up to 23 m/s" in err
    assert "'a' refused" not in err and "'b' refused" not in err
    assert "nan" not in err and "Traceback" not in err
    assert main(["plan", str(tmp_path / "s.json"), "--deconflict", "--json"]) == 1
    drones = {d["id"]: d for d in json.loads(capsys.readouterr().out)["drones"]}
    assert "departure_s" in drones["a"] and "departure_s" in drones["b"] and "cannot fly" in drones["c"]["error"]


def test_every_arc_closed_refuses_every_flight_with_its_cause(tmp_path, capsys):
    everything = {"type": "FeatureCollection", "features": [{"type": "Feature", "properties": {"name": "all of it"},
                  "geometry": {"type": "Polygon", "coordinates": [[[-102.3, 21.87], [-102.27, 21.87], [-102.27, 21.9],
                                                                   [-102.3, 21.9], [-102.3, 21.87]]]}}]}
    (tmp_path / "closed.geojson").write_text(json.dumps(everything))
    code = run(tmp_path, grid(no_fly="closed.geojson"), "plan", "--deconflict")
    out, err = capsys.readouterr()
    assert code == 1
    assert [line.split("'")[1] for line in err.splitlines() if "refused" in line] == ["a", "b", "c"]
    assert all("no-fly volume 'all of it'" in line for line in err.splitlines() if "refused" in line)
    assert "delay: none, no flight placed" in out and "route efficiency" not in out


def test_a_battery_too_small_is_the_refusals_cause(tmp_path, capsys):
    data = grid(aircraft={"small": {"base": "iris-plus", "battery_wh": 0.5}}, flight={"default_aircraft": "small"})
    code = run(tmp_path, data, "plan", "--deconflict")
    err = capsys.readouterr().err
    assert code == 1
    refusals = [line for line in err.splitlines() if "refused" in line]
    assert len(refusals) == 3 and all("no route is within its battery" in line for line in refusals)


FAR = [
    ({"start_time": "9999-12-31T23:00:00Z"}, {},
     "s.json: deconfliction.start_time: a plan's time 0 is a time in the years 2000 to 2099 UTC"),
    ({"start_time": "1999-12-31T23:59:59Z"}, {}, "deconfliction.start_time: a plan's time 0"),
    ({}, {"departure_s": [0, 1e12]}, "drones[0].departure_s: a departure and its latest (1e+12 s) are within "
                                     "30 days of the plan's time 0"),
    ({"max_delay_s": 1e12}, {}, "deconfliction.max_delay_s: must be within [0, 2.592e+06] s"),
    ({"max_hover_s": 1e12}, {}, "deconfliction.max_hover_s: must be within"),
]


@pytest.mark.parametrize("section, drone, message", FAR)
def test_far_times_in_the_scenario_are_refused_by_name(tmp_path, capsys, section, drone, message):
    data = grid()
    data["deconfliction"].update(section)
    data["drones"][0].update(drone)
    assert run(tmp_path, data, "plan", "--deconflict") == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1, err


@pytest.mark.parametrize("section, drone, start, message", [
    *((section, drone, None, message) for section, drone, message in FAR),
    ({}, {}, "9999-12-31T23:59:59Z", "--start: a plan's time 0 is a time in the years 2000 to 2099"),
    ({}, {}, "0001-01-01T00:00:00+01:00", "--start: a plan's time 0"),
])
def test_an_export_with_a_far_time_writes_nothing(tmp_path, capsys, section, drone, start, message):
    data = grid()
    data["deconfliction"].update(section)
    data["drones"][0].update(drone)
    out = tmp_path / "out"
    code = run(tmp_path, data, "export", "--deconflict", "--format", "intents", "--out", str(out),
               *(("--start", start) if start else ()))
    err = capsys.readouterr().err
    assert code == 2 and message in err and len(err.strip().splitlines()) == 1, err
    assert not out.exists()


def test_planning_options_plan_the_candidates_and_the_others_are_refused(tmp_path, capsys, monkeypatch):
    import zsp.deconfliction as deconfliction

    seen = []
    real = deconfliction.plan_batch
    monkeypatch.setattr(deconfliction, "plan_batch", lambda *a, **options: seen.append(options) or real(*a, **options))
    assert run(tmp_path, grid(), "plan", "--deconflict", "--json", "--workers", "2", "--objective", "energy",
               "--max-paths", "3", "--time-budget", "2") == 0
    capsys.readouterr()
    assert seen == [dict(algorithms=("dijkstra", "pareto"), all_paths=False, max_paths=3, label_budget=3_000_000,
                         time_budget=2.0, objective="energy", workers=2, dask=None)]
    assert run(tmp_path, grid(), "plan", "--deconflict", "--algorithm", "crisp") == 2
    assert "--algorithm crisp with --deconflict" in capsys.readouterr().err
    assert run(tmp_path, grid(), "plan", "--strategy", "ground-delay") == 2
    assert capsys.readouterr().err == "zsp plan: error: --strategy needs --deconflict\n"


@pytest.mark.parametrize("argv, searched, below, expansions", [
    ((), True, None, 5000),                                   # auto, a fleet: every flight, 5,000 states
    (("--graph-search", "urgent"), True, 2, 5000),
    (("--graph-search", "off"), False, None, None),
    (("--graph-expansions", "40"), True, None, 40),
])
def test_the_whole_graph_search_is_a_stated_option(tmp_path, capsys, monkeypatch, argv, searched, below, expansions):
    import zsp.deconfliction as deconfliction

    seen = {}
    real = deconfliction.deconflict

    def spy(*args, **options):
        seen.update(options)
        return real(*args, **options)

    monkeypatch.setattr(deconfliction, "deconflict", spy)
    assert run(tmp_path, grid(), "plan", "--deconflict", *argv) == 0
    graphs = seen["graph"]
    assert (graphs is not None) is searched and seen["graph_below"] == below
    if searched:
        assert {g.max_expansions for g in graphs.values()} == {expansions}
    assert run(tmp_path, grid(), "plan", "--graph-search", "off") == 2
    assert "--graph-search needs --deconflict" in capsys.readouterr().err


WAY_BACK = [
    ({"mission": {"end": "rtl"}}, [], "s.json: mission.end: 'rtl'"),
    ({}, ["--end", "rtl"], "--end rtl"),
]


@pytest.mark.parametrize("command", ["export", "upload", "fly"])
@pytest.mark.parametrize("changes, end, given", WAY_BACK)
def test_a_deconflicted_mission_that_would_come_back_is_refused(tmp_path, capsys, command, changes, end, given):
    """The plan reserves each flight from its origin to its destination only: a way back (the planned one
    or the autopilot's RTL straight home) would fly through airspace reserved for others, unwatched."""
    options = {"export": ["--deconflict", "--out", str(tmp_path / "out")],
               "upload": ["--deconflict", *(f"--link={d}=udpout:127.0.0.1:9" for d in "abc")],
               "fly": ["--out", str(tmp_path / "out"), *(f"--link={d}=udpout:127.0.0.1:9" for d in "abc")]}[command]
    code = run(tmp_path, grid(**changes), command, *options, *end)
    err = capsys.readouterr().err
    assert code == 2
    assert err.startswith(f"zsp {command}: error: ") and given in err and "--end land" in err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())


def test_end_land_overrides_a_scenario_that_comes_back_for_the_deconflicted_missions(tmp_path, capsys):
    out = tmp_path / "out"
    code = run(tmp_path, grid(mission={"end": "rtl"}), "export", "--deconflict", "--end", "land", "--format", "wpl",
               "--out", str(out))
    assert code == 0
    for drone in "abc":
        rows = [line.split("\t") for line in (out / f"{drone}.waypoints").read_text().splitlines()[1:]]
        assert rows[-1][3] == "21"                                    # MAV_CMD_NAV_LAND, at the destination
