"""``zsp plan`` through ``zsp.cli.main``: tables, the exact JSON, exit codes and every bad input."""

import copy
import json
from pathlib import Path

import numpy as np
import pytest

from planner import plan
from planner.flight.aircraft import IRIS_PLUS
from planner.airspace.legs import route_legs
from planner.flight.flown import mission_times
from planner.flight.model import route_flight
from zsp.cli import main
from zsp.console import flight_cells
from zsp.commands.plan import _path_text
from zsp.scenario import load_scenario

GOLDEN = str(Path(__file__).parent / "data" / "golden.json")


def _golden():
    with open(GOLDEN, encoding="utf-8") as file:
        return json.load(file)


def _run(capsys, *argv):
    code = main(["plan", *argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_json_output_is_exactly_the_documented_document(capsys):
    code, out, err = _run(capsys, GOLDEN, "--json")
    assert code == 0 and err == ""
    route = lambda ids: [["low", i] for i in ids]  # noqa: E731
    scenario = load_scenario(GOLDEN)
    network, times = scenario.network, mission_times(scenario.network, IRIS_PLUS, scenario.airspace.flight)

    def flight(ids, cost):
        # At constant speed: 30 m up at 2.5 m/s (12 s), the cost's metres at 10 m/s, 20 m down at 1.5 and
        # 10 m at 0.5 m/s; the plan's times are the autopilot's (planner.flight.flown), the same spreads.
        m, alpha, beta = cost
        nodes = [("low", i) for i in ids]
        constant = route_flight(network, nodes, IRIS_PLUS)
        assert constant.duration_s.as_list() == pytest.approx([12 + m / 10 + 20 / 1.5 + 10 / 0.5, alpha / 10, beta / 10])
        expected = route_flight(network, nodes, IRIS_PLUS, times=times)
        legs = route_legs(network, nodes)
        extra = times.energy_shifts(legs, times.shifts(legs)).sum(axis=0)     # the longer flight's energy
        assert expected.energy_wh.corners == pytest.approx(tuple(np.add(constant.energy_wh.corners, extra)))
        assert (extra > 0).all()
        return {"duration_s": pytest.approx(expected.duration_s.as_list()),
                "energy_wh": pytest.approx(expected.energy_wh.as_list()),
                "energy_possibility": 1.0, "energy_necessity": 1.0, "battery_ok": True}

    assert json.loads(out) == {"drones": [{
        "id": "d1", "origin": 1, "destination": 5, "error": None,
        "aircraft": "iris-plus", "battery_wh": pytest.approx(56.61), "usable_wh": pytest.approx(56.61 * 0.8),
        "dijkstra": {"nodes": route([1, 3, 4, 5]), "cost": [13.0, 5.0, 16.0], "gmir": pytest.approx(89 / 6),
                     **flight([1, 3, 4, 5], [13.0, 5.0, 16.0])},
        "pareto": [
            {"nodes": route([1, 3, 4, 5]), "cost": [13.0, 5.0, 16.0], "gmir": pytest.approx(89 / 6), "possibility": 1.0,
             **flight([1, 3, 4, 5], [13.0, 5.0, 16.0])},
            {"nodes": route([1, 4, 5]), "cost": [13.0, 8.0, 22.0], "gmir": pytest.approx(92 / 6), "possibility": 1.0,
             **flight([1, 4, 5], [13.0, 8.0, 22.0])},
            {"nodes": route([1, 2, 5]), "cost": [19.0, 13.0, 13.0], "gmir": 19.0,
             "possibility": pytest.approx(23 / 29), **flight([1, 2, 5], [19.0, 13.0, 13.0])},
            {"nodes": route([1, 3, 5]), "cost": [22.0, 4.0, 5.0], "gmir": pytest.approx(133 / 6),
             "possibility": pytest.approx(0.55), **flight([1, 3, 5], [22.0, 4.0, 5.0])},
        ],
        "pareto_complete": True, "pareto_stopped_by": None, "pareto_limit": None,
        "crisp": {"nodes": route([1, 4, 5]), "cost": 13.0, **flight([1, 4, 5], [13.0, 8.0, 22.0])},
    }]}


def test_table_output(capsys):
    code, out, _ = _run(capsys, GOLDEN)
    assert code == 0
    assert "drone d1 (system 1): 1 → 5 on low" in out
    scenario = load_scenario(GOLDEN)
    flown = route_flight(scenario.network, [("low", i) for i in (1, 3, 4, 5)], IRIS_PLUS,
                         times=mission_times(scenario.network, IRIS_PLUS, scenario.airspace.flight))
    eta = flight_cells(flown)[0]
    assert flown.duration_s.m > 60.0            # the golden streets are longer than their costs say
    for row in ("dijkstra", "pareto #1", "pareto #4", "crisp (modal 13)", "1 → 3 → 4 → 5", "(8, 13, 29)",
                "14.83", "0.7931", "0.5500", "iris-plus (45.3 Wh usable)", "ETA", eta,
                "Nec(E ≤ C)"):
        assert row in out


def test_one_algorithm(capsys):
    code, out, _ = _run(capsys, GOLDEN, "--algorithm", "dijkstra", "--json")
    drone = json.loads(out)["drones"][0]
    assert code == 0 and drone["pareto"] == [] and drone["crisp"] is None and drone["dijkstra"]["gmir"] > 0
    code, out, _ = _run(capsys, GOLDEN, "--algorithm", "pareto", "--json")
    drone = json.loads(out)["drones"][0]
    assert drone["dijkstra"] is None and len(drone["pareto"]) == 4


def _write(tmp_path, data) -> str:
    path = tmp_path / "scenario.json"
    path.write_text(data if isinstance(data, str) else json.dumps(data))
    return str(path)


def test_a_drone_that_cannot_be_planned_is_reported_and_the_others_planned(tmp_path, capsys):
    data = _golden()
    data["drones"] = [
        {"id": "lost", "system_id": 2, "origin": 1, "destination": 42},
        {"id": "ok", "system_id": 3, "origin": 2, "destination": 4},
        {"id": "closed", "system_id": 4, "origin": 3, "destination": 5},
        {"id": "stuck", "system_id": 5, "origin": 5, "destination": 1},
    ]
    data["closed"] = {"nodes": [3], "arcs": [{"from": 5, "to": 4}, {"from": 5, "to": 2}]}
    code, out, _ = _run(capsys, _write(tmp_path, data), "--json")
    drones = {d["id"]: d for d in json.loads(out)["drones"]}
    assert code == 1
    assert drones["lost"]["error"] == "destination node 42 not in network"
    assert drones["closed"]["error"] == "origin node 3 is closed on layer 'low'"
    assert drones["stuck"]["error"] == "destination 1 unreachable from origin 5 on layer 'low'"
    assert drones["lost"]["dijkstra"] is None and drones["lost"]["pareto"] == [] and drones["lost"]["crisp"] is None
    assert drones["ok"]["error"] is None and drones["ok"]["dijkstra"]["nodes"] == [["low", 2], ["low", 1], ["low", 4]]
    code, out, _ = _run(capsys, _write(tmp_path, data))
    assert code == 1 and "destination node 42 not in network" in out


def test_all_paths_cap_note(tmp_path, capsys):
    data = _golden()
    data["network"]["arcs"] = [{"from": a, "to": b, "cost": [1, 0, 0]} for a, b in ((1, 2), (1, 3), (2, 5), (3, 5))]
    code, out, err = _run(capsys, _write(tmp_path, data), "--json", "--all-paths", "--max-paths", "1")
    assert code == 0 and len(json.loads(out)["drones"][0]["pareto"]) == 1
    assert err == ("zsp plan: note: drone 'd1': stopped at 1 paths with non-dominated costs; "
                   "more exist (raise max_paths to see them)\n")


def _append(path, value):
    """A mutation of the golden scenario: append ``value`` to the list at ``path``."""
    def mutate(data):
        for key in path:
            data = data[key]
        data.append(value)
    return mutate


def _both(*mutations):
    def mutate(data):
        for mutation in mutations:
            mutation(data)
    return mutate


HIGH = _append(["layers"], {"name": "high", "altitude_m": 60})


def _set(path, value):
    """A mutation of the golden scenario: set (or with ``...`` delete) the item at ``path``."""
    def mutate(data):
        *parents, last = path
        for key in parents:
            data = data[key]
        if value is ...:
            del data[last]
        else:
            data[last] = value
    return mutate


BAD = [
    ("top level not an object", lambda d: [], "(top level): expected an object, got []"),
    ("missing name", _set(["name"], ...), "name: missing field"),
    ("name type", _set(["name"], 5), "name: expected a non-empty string, got 5"),
    ("unknown field", _set(["drone"], []), "drone: unknown field; allowed are"),
    ("no layers", _set(["layers"], []), "layers: at least one layer is needed"),
    ("layers type", _set(["layers"], {"name": "low"}), 'layers: expected an array, got {"name": "low"}'),
    ("altitude type", _set(["layers", 0, "altitude_m"], "high"), 'layers[0].altitude_m: expected a number, got "high"'),
    ("altitude negative", _set(["layers", 0, "altitude_m"], -5), "layers[0].altitude_m: must be within (0, 9000] m, got -5.0"),
    ("duplicate layer", _append(["layers"], {"name": "low", "altitude_m": 60}), "layers[1].name: duplicate layer name 'low'"),
    ("latitude", _set(["network", "nodes", 1, "lat"], 95), "network.nodes[1].lat: latitude must be in [-90, 90], got 95.0"),
    ("longitude", _set(["network", "nodes", 1, "lon"], "east"), 'network.nodes[1].lon: expected a number, got "east"'),
    ("node id type", _set(["network", "nodes", 0, "id"], True), "network.nodes[0].id: expected a node id (integer or string), got true"),
    ("duplicate node", _set(["network", "nodes", 1, "id"], 1), "network.nodes[1].id: duplicate node id 1"),
    ("missing nodes", _set(["network", "nodes"], ...), "network.nodes: missing field"),
    ("arc unknown node", _set(["network", "arcs", 0, "from"], 99), "network.arcs[0].from: node 99 not in network"),
    ("arc self loop", _set(["network", "arcs", 0, "to"], 1), "network.arcs[0]: an arc needs two different nodes, got 1 twice"),
    ("cost length", _set(["network", "arcs", 0, "cost"], [1, 2]), "network.arcs[0].cost: a cost is [m, alpha, beta] or [m1, m2, alpha, beta], got [1, 2]"),
    ("cost type", _set(["network", "arcs", 0, "cost"], "ten"), 'network.arcs[0].cost: a cost is [m, alpha, beta] or [m1, m2, alpha, beta], got "ten"'),
    ("cost spread", _set(["network", "arcs", 0, "cost"], [5, -1, 2]), "network.arcs[0].cost: alpha must be >= 0, got -1.0 in [5, -1, 2]"),
    ("negative lower bound", _set(["network", "arcs", 0, "cost"], [5, 6, 1]), "network.arcs[0].cost: negative lower bound -1.0 (m - alpha < 0) in [5, 6, 1]"),
    ("trapezoid order", _set(["network", "arcs", 0, "cost"], [5, 4, 1, 1]), "network.arcs[0].cost: need m1 <= m2, got m1=5.0 > m2=4.0 in [5, 4, 1, 1]"),
    ("arc length", _set(["network", "arcs", 0, "length_m"], 0), "network.arcs[0].length_m: must be within (0, 1e+06] m, got 0.0"),
    ("arc layer", _set(["network", "arcs", 0, "layer"], "mid"), "network.arcs[0].layer: unknown layer 'mid'; layers are ['low']"),
    ("arc bidirectional", _set(["network", "arcs", 0, "bidirectional"], "yes"), 'network.arcs[0].bidirectional: expected a bool, got "yes"'),
    ("arc unknown field", _set(["network", "arcs", 0, "weight"], 3), "network.arcs[0].weight: unknown field"),
    ("duplicate arc", _set(["network", "arcs", 1], {"from": 2, "to": 1, "cost": [1, 0, 0]}), "network.arcs[1]: arc 2->1 already defined by network.arcs[0]"),
    ("connector node", _set(["connectors"], [{"node": 9, "from_layer": "low", "to_layer": "low", "cost": [1, 0, 0]}]), "connectors[0].node: node 9 not in network"),
    ("connector layer", _set(["connectors"], [{"node": 1, "from_layer": "sky", "to_layer": "low", "cost": [1, 0, 0]}]), "connectors[0].from_layer: unknown layer 'sky'"),
    ("connector same layer", _set(["connectors"], [{"node": 1, "from_layer": "low", "to_layer": "low", "cost": [1, 0, 0]}]), "connectors[0].to_layer: a connector joins two different layers, got 'low' twice"),
    ("connector cost", _both(HIGH, _set(["connectors"], [{"node": 1, "from_layer": "low", "to_layer": "high"}])), "connectors[0].cost: missing field"),
    ("closed node", _set(["closed"], {"nodes": ["x"]}), "closed.nodes[0]: node 'x' not in network"),
    ("closed arc", _set(["closed"], {"arcs": [{"from": 1, "to": 77}]}), "closed.arcs[0].to: node 77 not in network"),
    ("closed layer", _set(["closed"], {"nodes": [{"id": 1, "layer": "up"}]}), "closed.nodes[0].layer: unknown layer 'up'"),
    ("closed type", _set(["closed"], [1]), "closed: expected an object, got [1]"),
    ("uncertainty model", _set(["uncertainty"], {"model": "gauss"}), "uncertainty.model: unknown model 'gauss'; models are ['random', 'proportional']"),
    ("uncertainty range", _set(["uncertainty"], {"model": "random", "alpha": [0.5, 0.1]}), "uncertainty.alpha: expected [low, high] with 0 <= low <= high, got [0.5, 0.1]"),
    ("uncertainty alpha", _set(["uncertainty"], {"model": "proportional", "alpha": 1.5}), "uncertainty.alpha: alpha above 1 gives negative lower bounds, got 1.5"),
    ("uncertainty seed", _set(["uncertainty"], {"model": "random", "seed": 1.5}), "uncertainty.seed: expected an integer, got 1.5"),
    ("negative seed", _set(["uncertainty"], {"model": "random", "seed": -1}), "uncertainty.seed: a seed is an integer from 0 to 2**63 - 1, got -1"),
    ("missing drones", _set(["drones"], ...), "drones: missing field"),
    ("inline no-fly", _set(["no_fly"], {"type": "FeatureCollection", "features": [{"type": "Feature"}]}),
     "no_fly: <inline GeoJSON>: features[0]: expected a Feature with a geometry"),
    ("system id", _set(["drones", 0, "system_id"], 300), "drones[0].system_id: a MAVLink system id is 1..255, got 300"),
    ("drone layer", _set(["drones", 0, "layer"], "mid"), "drones[0].layer: unknown layer 'mid'; layers are ['low']"),
    ("drone flavour", _set(["drones", 0, "flavour"], "dji"), "drones[0].flavour: unknown flavour 'dji'; flavours are ['ardupilot', 'px4', 'generic']"),
    ("drone origin type", _set(["drones", 0, "origin"], [1]), "drones[0].origin: expected a node id (integer or string), got [1]"),
    ("duplicate drone", _append(["drones"], {"id": "d1", "system_id": 2, "origin": 1, "destination": 2}), "drones[1].id: duplicate drone id 'd1'"),
    ("duplicate system id", _append(["drones"], {"id": "d2", "system_id": 1, "origin": 1, "destination": 2}), "drones[1].system_id: system id 1 already used by drone 'd1'"),
    ("mission end", _set(["mission"], {"end": "hover"}), "mission.end: expected one of ['land', 'rtl'], got 'hover'"),
    ("mission speed", _set(["mission"], {"cruise_speed_m_s": -1}), "mission.cruise_speed_m_s: must be within (0, 50] m/s, got -1.0"),
    ("mission field", _set(["mission"], {"speed": 3}), "mission.speed: unknown field"),
]


@pytest.mark.parametrize("mutate, message", [b[1:] for b in BAD], ids=[b[0] for b in BAD])
def test_bad_scenario_exits_2_with_one_line_naming_field_and_value(tmp_path, capsys, mutate, message):
    data = copy.deepcopy(_golden())
    result = mutate(data)
    path = _write(tmp_path, data if result is None else result)
    code, out, err = _run(capsys, path)
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and err.startswith(f"zsp plan: error: {path}: ")
    assert message in err


@pytest.mark.parametrize("text, message", [
    ('{"name": "x",\n "layers": [1,]}', ":2:15: invalid JSON: Expecting value"),
    (b"\xff\xfe{}", "not UTF-8 text"),
])
def test_unreadable_scenario_file(tmp_path, capsys, text, message):
    path = tmp_path / "scenario.json"
    path.write_bytes(text.encode() if isinstance(text, str) else text)
    code, _, err = _run(capsys, str(path))
    assert code == 2 and err.count("\n") == 1 and message in err


def test_missing_file_and_unknown_bundled_name(tmp_path, capsys):
    code, _, err = _run(capsys, str(tmp_path / "absent.json"))
    assert code == 2 and err == f"zsp plan: error: {tmp_path / 'absent.json'}: No such file or directory\n"
    code, _, err = _run(capsys, "no-such-scenario")
    assert code == 2 and err.startswith("zsp plan: error: no-such-scenario: no such scenario file")


def test_max_paths_alone_cuts_the_minimal_set_and_the_json_says_so(capsys):
    code, out, err = _run(capsys, GOLDEN, "--json", "--max-paths", "2")
    drone = json.loads(out)["drones"][0]
    assert code == 0 and len(drone["pareto"]) == 2
    assert (drone["pareto_complete"], drone["pareto_stopped_by"], drone["pareto_limit"]) == (False, "max_paths", 2)
    assert "stopped at 2 paths" in err
    code, out, _ = _run(capsys, GOLDEN, "--json", "--max-paths", "4")
    assert json.loads(out)["drones"][0]["pareto_complete"] is True


def test_a_budget_that_stops_a_search_is_flagged_in_the_table_and_the_json(capsys):
    code, out, err = _run(capsys, GOLDEN, "--json", "--label-budget", "3")
    drone = json.loads(out)["drones"][0]
    assert code == 0 and (drone["pareto_complete"], drone["pareto_stopped_by"], drone["pareto_limit"]) == (
        False, "label_budget", 3)
    assert len(drone["pareto"]) < 4 and "label budget (3 labels)" in err
    code, out, _ = _run(capsys, GOLDEN, "--label-budget", "3")
    assert "Pareto set incomplete: stopped at its label budget (3 labels)" in " ".join(out.split())


def test_workers_plan_the_same_json(capsys):
    _, serial, _ = _run(capsys, "simulation-2", "--json")
    code, pooled, err = _run(capsys, "simulation-2", "--json", "--workers", "2")
    assert code == 0 and pooled == serial
    assert err.startswith("zsp plan: peak memory per process: ") and err.count(" MB") >= 2


def test_bad_arguments_exit_2(capsys):
    for argv in (["plan", GOLDEN, "--algorithm", "astar"], ["plan", GOLDEN, "--max-paths", "0"],
                 ["plan", GOLDEN, "--label-budget", "0"], ["plan", GOLDEN, "--time-budget", "0"],
                 ["plan", GOLDEN, "--workers", "0"], ["plan", GOLDEN, "--workers", "2", "--dask", "tcp://x:1"]):
        with pytest.raises(SystemExit) as info:
            main(argv)
        assert info.value.code == 2
        assert capsys.readouterr().err.count("\n") == 1


def test_table_paths_show_layers_and_elide_long_runs(tmp_path, capsys):
    data = {
        "name": "chain", "layers": [{"name": "low", "altitude_m": 30}, {"name": "high", "altitude_m": 60}],
        "network": {"nodes": [{"id": i, "lat": 52 + i / 1000, "lon": 21} for i in range(12)],
                    "arcs": [{"from": i, "to": i + 1, "cost": [10, 1, 1], "layer": "high"} for i in range(11)]},
        "connectors": [{"node": 0, "from_layer": "low", "to_layer": "high", "cost": [5, 1, 1]},
                       {"node": 11, "from_layer": "low", "to_layer": "high", "cost": [5, 1, 1]}],
        "drones": [{"id": "d", "system_id": 1, "origin": 0, "destination": 11}],
    }
    (drone_plan,) = plan(load_scenario(data), algorithms=["dijkstra"])
    assert _path_text(drone_plan.dijkstra, True) == "low: 0 ⇅ high: 0 → 1 → … 8 more … → 10 → 11 ⇅ low: 11"
    code, out, _ = _run(capsys, _write(tmp_path, data), "--algorithm", "dijkstra")
    assert code == 0 and "8 more" in out and "⇅" in out


@pytest.mark.parametrize("address", ["", "nonsense", "tcp://scheduler", "tcp://10.0.0.5:0"])
def test_a_dask_address_without_host_and_port_is_refused_by_the_parser(capsys, address):
    with pytest.raises(SystemExit) as stop:
        main(["plan", "simulation-1", "--dask", address])
    err = capsys.readouterr().err
    assert stop.value.code == 2 and len(err.strip().splitlines()) == 1
    assert f"expected a Dask scheduler address [SCHEME://]HOST:PORT, e.g. tcp://10.0.0.5:8786, got {address!r}" in err
