"""The bundled scenarios: names, sizes, reachable drones, regeneration, ``zsp scenarios``, by-name planning."""

from __future__ import annotations

import importlib.util
import json
import math
from pathlib import Path

import networkx as nx
import pytest

from zsp.cli import main
from planner.catalog import scenario_names, scenario_path
from zsp.commands import scenarios as scenarios_command
from zsp.commands.scenarios import counted_sizes, scenario_size, scenario_sizes
from planner import catalog
from planner.errors import ScenarioError
from planner.planning import plan
from zsp.scenario import load_scenario

SCRIPT = Path(__file__).parent.parent / "scripts" / "make_scenarios.py"

# name: (layers, nodes, airway arcs, connector arcs, drones per layer)
SIZES = {
    "simulation-1": (1, 70, 127, 0, {"airway": 10}),
    "simulation-2": (2, 140, 254, 70, {"low": 10, "high": 5}),
    "city": (3, 3 * 677, 3 * 1401, 4 * 170, {"low": 34, "mid": 33, "high": 33}),
}


def _make_scenarios_module():
    spec = importlib.util.spec_from_file_location("make_scenarios", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_names_and_paths():
    assert scenario_names() == ("city", "simulation-1", "simulation-2")
    assert scenario_path("simulation-2").name == "simulation-2.json"
    with pytest.raises(ScenarioError, match="nosuch: no such scenario file or bundled scenario; "
                                            "bundled are city, simulation-1, simulation-2"):
        scenario_path("nosuch")


@pytest.mark.parametrize("name", sorted(SIZES))
def test_sizes_and_every_drone_reachable(name):
    layers, nodes, airway, connectors, per_layer = SIZES[name]
    size = scenario_size(name)
    assert (size.layers, size.nodes, size.airway_arcs, size.connector_arcs, size.drones) == (
        layers, nodes, airway, connectors, sum(per_layer.values()))
    scenario = load_scenario(name)
    graph = scenario.network.graph
    open_graph = graph.edge_subgraph((u, v) for u, v, closed in graph.edges(data="closed") if not closed)
    assert {layer: sum(d.layer == layer for d in scenario.drones) for layer in per_layer} == per_layer
    for drone in scenario.drones:
        assert nx.has_path(open_graph, (drone.layer, drone.origin), (drone.layer, drone.destination)), drone.id


def test_simulation_2_closes_its_no_fly_area_and_plans_every_drone():
    scenario = load_scenario("simulation-2")
    graph = scenario.network.graph
    closed = {(u, v) for u, v, c in graph.edges(data="closed") if c}
    closed_on = {layer: {(u[1], v[1]) for u, v in closed if u[0] == v[0] == layer} for layer in ("low", "high")}
    # The no-fly square closes both layers; the low-altitude restriction (ceiling 150 m) only the low one.
    assert [area.ceiling_m for area in scenario.no_fly] == [math.inf, 150.0]
    # 12 with connectors chosen by id (issue 11: costs and connectors do not depend on file order).
    assert closed_on["high"] < closed_on["low"] and len(closed) == scenario_size("simulation-2").closed_arcs == 12
    plans = plan(scenario)
    assert [p.error for p in plans] == [None] * 15
    for p in plans:
        assert not closed & set(zip(p.dijkstra.nodes, p.dijkstra.nodes[1:]))
    # Low-layer drones whose street is restricted climb to the high airway and come back down.
    climbing = [p for p in plans if p.drone.layer == "low" and any(n[0] == "high" for n in p.dijkstra.nodes)]
    assert climbing and all(p.dijkstra.nodes[0][0] == p.dijkstra.nodes[-1][0] == "low" for p in climbing)


def test_bundled_files_are_what_the_script_writes():
    module = _make_scenarios_module()
    for name, (template, per_layer, seed) in module.TEMPLATES.items():
        bundled = json.loads(scenario_path(name).read_text(encoding="utf-8"))
        assert bundled == {**template, "drones": module.drones_for(template, per_layer, seed)}, name


def test_recorded_sizes_are_current_and_what_loading_counts():
    recorded = catalog.recorded_sizes()
    assert recorded is not None, "planner/data changed: run python scripts/make_scenarios.py to record the sizes"
    assert scenario_sizes() == counted_sizes()
    assert [s["name"] for s in recorded] == list(scenario_names())


def test_stale_sizes_are_counted_again(monkeypatch):
    monkeypatch.setattr(catalog, "data_fingerprint", lambda: "changed since")
    assert catalog.recorded_sizes() is None
    counted = []
    monkeypatch.setattr(scenarios_command, "counted_sizes", lambda: counted.append(1) or ["counted"])
    assert scenario_sizes() == ["counted"] and counted == [1]


def test_zsp_scenarios_lists_sizes(capsys):
    assert main(["scenarios", "--json"]) == 0
    listed = json.loads(capsys.readouterr().out)
    assert [entry["name"] for entry in listed] == ["city", "simulation-1", "simulation-2"]
    assert listed[1] == {**listed[1], "layers": 1, "nodes": 70, "airway_arcs": 127, "drones": 10}
    assert main(["scenarios"]) == 0
    text = capsys.readouterr().out
    assert "simulation-2" in text and "OpenStreetMap" in text


def test_zsp_plan_by_name(capsys):
    assert main(["plan", "simulation-1", "--json"]) == 0
    assert len(json.loads(capsys.readouterr().out)["drones"]) == 10
    assert main(["plan", "simulation-9"]) == 2
    assert "simulation-9: no such scenario file or bundled scenario" in capsys.readouterr().err
