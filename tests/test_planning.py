"""plan(): every drone planned, one search per origin, route specs, and per-drone errors."""

import json
from pathlib import Path

import pytest

import planner.search.trees
from planner import plan
from planner.errors import RoutingError
from planner.planning import algorithm_of
from zsp.scenario import load_scenario

GOLDEN = Path(__file__).parent / "data" / "golden.json"


def _scenario(drones):
    data = json.loads(GOLDEN.read_text())
    data["drones"] = [{"id": f"d{i}", "system_id": i + 1, "origin": o, "destination": d}
                      for i, (o, d) in enumerate(drones)]
    return load_scenario(data)


def test_route_specs():
    (drone_plan,) = plan(load_scenario(GOLDEN))
    assert drone_plan.route("dijkstra") is drone_plan.dijkstra and drone_plan.route("crisp") is drone_plan.crisp
    assert drone_plan.route("pareto") is drone_plan.pareto[0] and drone_plan.route("pareto:3").rank == 3
    assert [g for _, g in drone_plan.route("pareto:4").nodes] == [1, 3, 5]
    for spec, message in (("pareto:5", "there are 4 Pareto routes"), ("pareto:x", "must be an integer"),
                          ("astar", "unknown route 'astar'"), ("crisp:2", "unknown route 'crisp:2'")):
        with pytest.raises(RoutingError, match=message):
            drone_plan.route(spec)


def test_a_failed_drone_has_no_routes():
    failed, planned = plan(_scenario([(1, 99), (2, 4)]))
    assert failed.error == "destination node 99 not in network"
    assert (failed.dijkstra, failed.pareto, failed.crisp) == (None, (), None)
    with pytest.raises(RoutingError, match="drone 'd0': destination node 99 not in network"):
        failed.route("dijkstra")
    assert planned.error is None and planned.route("dijkstra").nodes[-1] == ("low", 4)


def test_one_search_per_origin_and_one_pareto_search_per_pair(monkeypatch):
    calls = []
    real = planner.search.trees.shortest_path_tree
    monkeypatch.setattr(planner.search.trees, "shortest_path_tree",
                        lambda arrays, weights, matrix, source, **kw: calls.append((source, kw["method"]))
                        or real(arrays, weights, matrix, source, **kw))
    plans = plan(_scenario([(1, 5), (1, 4), (2, 5), (1, 5)]))
    assert sorted(calls) == sorted([(0, "dijkstra"), (1, "dijkstra"), (0, "bellman_ford"), (1, "bellman_ford")])
    assert plans[0].pareto is plans[3].pareto
    assert [p.drone.id for p in plans] == ["d0", "d1", "d2", "d3"]


def test_chosen_algorithms_only():
    (drone_plan,) = plan(load_scenario(GOLDEN), algorithms=["crisp"])
    assert drone_plan.dijkstra is None and drone_plan.pareto == () and drone_plan.crisp.crisp_cost == 13
    with pytest.raises(RoutingError, match="unknown algorithm 'astar'"):
        plan(load_scenario(GOLDEN), algorithms=["astar"])


@pytest.mark.parametrize("spec", ["dijkstra", "crisp", "pareto", "pareto:3"])
def test_planning_only_the_algorithm_of_a_route_spec_gives_the_same_route(spec):
    (full,) = plan(load_scenario(GOLDEN))
    (only,) = plan(load_scenario(GOLDEN), algorithms=[algorithm_of(spec)])
    assert only.route(spec) == full.route(spec)
    assert [name for name in ("dijkstra", "crisp") if getattr(only, name) is not None] == (
        [algorithm_of(spec)] if algorithm_of(spec) != "pareto" else [])
