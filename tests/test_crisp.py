"""The crisp baseline: modal values with Bellman–Ford, against networkx."""

from pathlib import Path

import networkx as nx
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planner.search.arrays import ArcsByHead, bellman_ford
from planner.search.crisp import crisp_path, crisp_routes
from planner.search.dijkstra import fuzzy_dijkstra_path
from planner.errors import NoPathError, RoutingError
from planner.fuzzy import Trapezoidal, Triangular
from planner.airspace.network import AirwayNetwork, Layer
from zsp.scenario import load_scenario

from _planner_oracles import endpoints, open_graph, small_scenarios


def test_golden_case_crisp_route():
    network = load_scenario(Path(__file__).parent / "data" / "golden.json").network
    route = crisp_path(network, ("low", 1), ("low", 5))
    # 1-3-4-5 and 1-4-5 both have modal sum 13: the tie-break takes the fewer arcs
    assert [g for _, g in route.nodes] == [1, 4, 5]
    assert route.crisp_cost == 13 and route.cost == Triangular(13, 8, 22) and route.kind == "crisp"


@settings(max_examples=150, deadline=None)
@given(st.one_of(small_scenarios(trapezoids=True), small_scenarios(unit=True)))
def test_matches_networkx_bellman_ford(data):
    network, source, target = endpoints(data)
    usable = open_graph(network)
    modal = lambda u, v, d: d["cost"].modal  # noqa: E731
    try:
        expected = nx.bellman_ford_path_length(usable, source, target, weight=modal)
    except (nx.NetworkXNoPath, nx.NodeNotFound):
        assert crisp_routes(network, source, [target]) == {target: None}
        with pytest.raises(NoPathError):
            crisp_path(network, source, target)
        return
    route = crisp_path(network, source, target)
    assert route.crisp_cost == pytest.approx(expected)
    assert sum(network.graph.edges[a]["cost"].modal for a in route.arcs) == pytest.approx(expected)
    if all(d["cost"] == Triangular(1) for _, _, d in network.graph.edges(data=True)):
        assert route.nodes == fuzzy_dijkstra_path(network, source, target).nodes   # the same tie-break


def test_trapezoid_modal_value_is_the_middle_of_the_core():
    graph = nx.DiGraph()
    for i in range(3):
        graph.add_node(("low", i), lat=52.0, lon=21.0, layer="low", ground_id=i, closed=False)
    arcs = {(0, 2): Trapezoidal(2, 10, 0, 0), (0, 1): Triangular(3), (1, 2): Triangular(3.5)}
    for (u, v), cost in arcs.items():
        graph.add_edge(("low", u), ("low", v), cost=cost, kind="airway", closed=False,
                       geometry=((52.0, 21.0), (52.0, 21.0)))
    route = crisp_path(AirwayNetwork(graph, [Layer("low", 30.0)]), ("low", 0), ("low", 2))  # 6 < 3 + 3.5
    assert route.nodes == (("low", 0), ("low", 2)) and route.crisp_cost == 6


def test_bellman_ford_stops_early_and_detects_negative_cycles():
    # arcs by head: 0->1 (2), 1->2 (3), 2->1 (-4): the 1-2 cycle is negative
    arcs = ArcsByHead(tails=np.array([0, 2, 1]), weights=np.array([2.0, -4.0, 3.0]), heads=np.array([1, 2]),
                      starts=np.array([0, 2]))
    with pytest.raises(RoutingError, match="negative cycle"):
        bellman_ford(arcs, 3, 0)
    fine = ArcsByHead(tails=np.array([0, 1]), weights=np.array([2.0, 3.0]), heads=np.array([1, 2]),
                      starts=np.array([0, 1]))
    assert bellman_ford(fine, 4, 0).tolist() == [0.0, 2.0, 5.0, np.inf]
