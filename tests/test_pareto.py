"""Exact Pareto routes: golden case, brute force, possibility degrees, caps and refusals."""

from pathlib import Path

import networkx as nx
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.sparse import csgraph, csr_matrix

from planner.errors import NoPathError, RoutingError
from planner.fuzzy import Trapezoidal, Triangular
from planner.airspace.network import AirwayNetwork, Layer
from planner.search.pareto import lower_bounds, pareto_routes
from zsp.scenario import load_scenario

from _planner_oracles import bench_module, corner_sum, endpoints, non_dominated, numeric_possibility, simple_paths, small_scenarios

GOLDEN = str(Path(__file__).parent / "data" / "golden.json")


def test_golden_case_exactly():
    """Ma, Hu & Zhou 2022, example 1: four non-dominated paths, degrees 1, 1, 0.7931, 0.55."""
    network = load_scenario(GOLDEN).network
    found = pareto_routes(network, ("low", 1), ("low", 5))
    assert found.complete and found.message is None
    got = [([g for _, g in r.nodes], r.cost.components, round(r.possibility, 4), r.rank) for r in found.routes]
    assert got == [
        ([1, 3, 4, 5], (8, 13, 29), 1.0, 1),
        ([1, 4, 5], (5, 13, 35), 1.0, 2),
        ([1, 2, 5], (6, 19, 32), 0.7931, 3),
        ([1, 3, 5], (18, 22, 27), 0.55, 4),
    ]
    assert all(r.kind == "pareto" for r in found.routes)


@settings(max_examples=150, deadline=None)
@given(small_scenarios(trapezoids=True))
def test_minimal_complete_set_matches_brute_force(data):
    network, source, target = endpoints(data)
    paths = simple_paths(network, source, target)
    if not paths:
        with pytest.raises(NoPathError):
            pareto_routes(network, source, target)
        return
    expected = non_dominated([corner_sum(network, p) for p in paths])
    routes = pareto_routes(network, source, target).routes
    got = [corner_sum(network, r.nodes) for r in routes]
    assert sorted(got) == sorted(expected)                       # one path per distinct cost
    assert all(r.nodes in paths and r.cost.corners == corner_sum(network, r.nodes) for r in routes)
    degrees = {r.cost: r.possibility for r in routes}
    for r in routes:
        others = [o.cost for o in routes if o.cost != r.cost]
        assert r.possibility == pytest.approx(min((numeric_possibility(r.cost, c) for c in others), default=1.0),
                                              abs=2e-3)
    keys = [(-degrees[r.cost], r.gmir) for r in routes]
    assert keys == sorted(keys) and [r.rank for r in routes] == list(range(1, len(routes) + 1))


@settings(max_examples=100, deadline=None)
@given(st.one_of(small_scenarios(max_nodes=8), small_scenarios(max_nodes=8, unit=True)))
def test_all_paths_returns_every_path_with_a_non_dominated_cost(data):
    network, source, target = endpoints(data)
    paths = simple_paths(network, source, target)
    if not paths:
        return
    front = non_dominated([corner_sum(network, p) for p in paths])
    expected = {p for p in paths if corner_sum(network, p) in front}
    found = pareto_routes(network, source, target, all_paths=True)
    assert found.complete
    assert sorted(r.nodes for r in found.routes) == sorted(expected)


def _diamonds(count: int) -> AirwayNetwork:
    """``count`` diamonds in a row: 2**count equal-cost paths from node 0 to node 2*count."""
    graph = nx.DiGraph()
    for i in range(2 * count + 1):
        graph.add_node(("low", i), lat=52.0, lon=21.0 + i / 1000, layer="low", ground_id=i, closed=False)
    for k in range(count):
        a, b = 2 * k, 2 * k + 2
        for mid in (f"u{k}", f"d{k}"):
            graph.add_node(("low", mid), lat=52.001, lon=21.0, layer="low", ground_id=mid, closed=False)
            for u, v in ((a, mid), (mid, b)):
                graph.add_edge(("low", u), ("low", v), cost=Triangular(5, 1, 1), kind="airway", closed=False,
                               geometry=((52.0, 21.0), (52.0, 21.0)))
    return AirwayNetwork(graph, [Layer("low", 30.0)])


def test_all_paths_cap_is_reported():
    network = _diamonds(4)                                      # 16 equal-cost paths
    assert len(pareto_routes(network, ("low", 0), ("low", 8)).routes) == 1
    assert len(pareto_routes(network, ("low", 0), ("low", 8), all_paths=True).routes) == 16
    capped = pareto_routes(network, ("low", 0), ("low", 8), all_paths=True, max_paths=5)
    assert len(capped.routes) == 5 and not capped.complete
    assert capped.message == "stopped at 5 paths with non-dominated costs; more exist (raise max_paths to see them)"
    assert pareto_routes(network, ("low", 0), ("low", 8), all_paths=True, max_paths=16).complete


def _two_arcs(first, second) -> AirwayNetwork:
    graph = nx.DiGraph()
    for i in range(3):
        graph.add_node(("low", i), lat=52.0, lon=21.0, layer="low", ground_id=i, closed=False)
    for u, cost in ((0, first), (1, second)):
        graph.add_edge(("low", u), ("low", u + 1), cost=cost, kind="airway", closed=False,
                       geometry=((52.0, 21.0), (52.0, 21.0)))
    return AirwayNetwork(graph, [Layer("low", 30.0)])


def test_negative_lower_bound_is_refused():
    network = _two_arcs(Triangular(5, 1, 1), Triangular(5, 6, 1))
    with pytest.raises(RoutingError, match=r"arc \('low', 1\)->\('low', 2\) has a negative lower bound -1.0"):
        pareto_routes(network, ("low", 0), ("low", 2))


def test_zero_cost_arc_refused_for_all_paths_only():
    network = _two_arcs(Triangular(5, 1, 1), Triangular(0))
    assert len(pareto_routes(network, ("low", 0), ("low", 2)).routes) == 1
    with pytest.raises(RoutingError, match="costs nothing"):
        pareto_routes(network, ("low", 0), ("low", 2), all_paths=True)


def test_trapezoid_costs_use_four_corners():
    graph = _two_arcs(Trapezoidal(2, 6, 1, 1), Triangular(1)).graph
    graph.add_edge(("low", 0), ("low", 2), cost=Trapezoidal(4, 5, 1, 1), kind="airway", closed=False,
                   geometry=((52.0, 21.0), (52.0, 21.0)))
    network = AirwayNetwork(graph, [Layer("low", 30.0)])
    # (2, 3, 7, 8) vs (3, 4, 5, 6): incomparable on four corners, so both stay
    costs = sorted(r.cost.corners for r in pareto_routes(network, ("low", 0), ("low", 2)).routes)
    assert costs == [(2, 3, 7, 8), (3, 4, 5, 6)]


def test_matches_the_label_correcting_baseline_on_a_layered_grid():
    network = bench_module("planner").grid_network(k=8, seed=3)
    sizes = []
    for source, target in [(("L1", 0), ("L1", 63)), (("L1", 7), ("L1", 58)), (("L1", 20), ("L1", 21))]:
        ours = sorted(r.cost.components for r in pareto_routes(network, source, target).routes)
        reference = sorted(bench_module("label_correcting").label_correcting_costs(network, source, target))
        assert len(ours) == len(reference)
        assert np.allclose(ours, reference, rtol=1e-12, atol=0)
        sizes.append(len(ours))
    assert max(sizes) > 1


def test_module_examples(monkeypatch):
    import doctest

    import planner.search.dijkstra
    import planner.fuzzy
    import planner.search.pareto

    monkeypatch.chdir(Path(__file__).parent.parent)      # the Pareto example reads tests/data/golden.json
    for module in (planner.fuzzy, planner.search.dijkstra, planner.search.pareto):
        failed, attempted = doctest.testmod(module)
        assert attempted > 0 and failed == 0, module.__name__


@settings(max_examples=150, deadline=None)
@given(st.one_of(small_scenarios(unit=True), small_scenarios(few=True), small_scenarios(max_nodes=12, few=True)))
def test_minimal_complete_set_with_ties_and_many_equal_costs(data):
    """Equal costs and costs tied on some components: still one path per distinct non-dominated cost."""
    network, source, target = endpoints(data)
    paths = simple_paths(network, source, target)
    if not paths:
        return
    expected = non_dominated([corner_sum(network, p) for p in paths])
    found = pareto_routes(network, source, target)
    assert found.complete and found.stopped_by is None
    assert sorted(corner_sum(network, r.nodes) for r in found.routes) == sorted(expected)
    assert all(r.nodes in paths for r in found.routes)


def test_max_paths_cuts_the_minimal_complete_set_and_says_so():
    network = load_scenario(GOLDEN).network
    full = pareto_routes(network, ("low", 1), ("low", 5))
    cut = pareto_routes(network, ("low", 1), ("low", 5), max_paths=2)
    assert not cut.complete and cut.stopped_by == "max_paths" and cut.limit == 2 and len(cut.routes) == 2
    assert cut.message == "stopped at 2 paths with non-dominated costs; more exist (raise max_paths to see them)"
    lexicographic = sorted(r.cost.components for r in full.routes)[:2]       # the search's order
    assert sorted(r.cost.components for r in cut.routes) == lexicographic
    assert pareto_routes(network, ("low", 1), ("low", 5), max_paths=4).complete


def test_a_label_budget_returns_non_dominated_routes_marked_incomplete():
    network = bench_module("planner").grid_network(k=12, seed=5)
    source, target = ("L1", 0), ("L1", 143)
    full = pareto_routes(network, source, target, label_budget=None, time_budget=None)
    assert full.complete and len(full.routes) > 5 and full.labels > 200
    cut = pareto_routes(network, source, target, label_budget=full.labels // 2, time_budget=None)
    assert cut.stopped_by == "label_budget" and cut.limit == full.labels // 2 and cut.labels == full.labels // 2
    assert 0 < len(cut.routes) < len(full.routes)
    assert {r.cost for r in cut.routes} <= {r.cost for r in full.routes}      # every route found is final
    assert "stopped at its label budget" in cut.message


def test_a_time_budget_stops_the_search():
    network = bench_module("planner").grid_network(k=30, seed=30)
    found = pareto_routes(network, ("L1", 0), ("L1", 899), label_budget=None, time_budget=1e-9)
    assert found.stopped_by == "time_budget" and found.limit == 1e-9 and not found.complete
    assert found.labels < 5000                                             # it stopped at the first look


def test_budgets_are_checked():
    network = load_scenario(GOLDEN).network
    for keywords, message in (({"label_budget": 0}, "label_budget must be >= 1"),
                              ({"max_paths": 0}, "max_paths must be >= 1"),
                              ({"time_budget": 0}, "time_budget must be > 0")):
        with pytest.raises(RoutingError, match=message):
            pareto_routes(network, ("low", 1), ("low", 5), **keywords)


@settings(max_examples=50, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 20), st.integers(0, 10), st.integers(0, 10)), min_size=1, max_size=12))
def test_possibility_degrees_are_the_matrix_row_minima(triples):
    from planner.fuzzy import possibility_matrix
    from planner.search.pareto import _possibility_degrees

    numbers = list(dict.fromkeys(Triangular(m + a, a, b) for m, a, b in triples))
    matrix = possibility_matrix(numbers)
    np.fill_diagonal(matrix, np.inf)
    expected = np.minimum(matrix.min(axis=1), 1.0)
    corners = np.array([x.corners for x in numbers], dtype=float)
    assert _possibility_degrees(corners).tolist() == expected.tolist()


@settings(max_examples=60, deadline=None)
@given(st.integers(2, 150), st.integers(0, 2**32 - 1), st.integers(1, 3))
def test_truncated_lower_bounds_are_admissible_and_consistent(n, seed, count):
    """The bounds a search uses (exact as far as its farthest source, then the key the reverse
    Dijkstra stopped at) never exceed the true distance and never drop by more than an arc's cost."""
    rng = np.random.default_rng(seed)
    pairs = np.unique(rng.integers(0, n, size=(3 * n, 2)), axis=0)
    order = np.lexsort((pairs[:, 0], pairs[:, 1]))               # reversed arcs: rows are heads
    tails, heads = pairs[order, 0], pairs[order, 1]
    costs = rng.random((tails.size, 3)) * 10
    indptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(np.bincount(heads, minlength=n), out=indptr[1:])
    reverse = tuple(csr_matrix((costs[:, j], tails, indptr), shape=(n, n)) for j in range(3))
    target, sources = int(rng.integers(n)), rng.integers(0, n, count).tolist()
    bounds = lower_bounds(reverse, target, sources)
    exact = np.column_stack([csgraph.dijkstra(m, indices=target) for m in reverse])
    assert np.all(bounds <= exact)
    assert np.all(bounds[tails] <= costs + bounds[heads] + 1e-9)
    reached = [s for s in sources if np.isfinite(exact[s, 0])]
    assert np.array_equal(bounds[reached], exact[reached])
