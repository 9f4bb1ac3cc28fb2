"""Fuzzy Dijkstra against brute force, the golden case, and the documented tie-break."""

from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.sparse import csgraph, csr_matrix

from planner.search.arrays import TIE_RTOL, _tie_broken_tree, dijkstra, path_indices, shortest_path_tree
from planner.search.dijkstra import fuzzy_dijkstra_path, fuzzy_dijkstra_routes
from planner.errors import NoPathError, RoutingError
from planner.fuzzy import Triangular
from zsp.scenario import load_scenario

from _planner_oracles import corner_sum, endpoints, simple_paths, small_scenarios

GOLDEN = str(Path(__file__).parent / "data" / "golden.json")


def _line(arcs, closed=None, layers=("low",)):
    """A scenario dict over nodes 0..9 with the given ``(from, to, [m, a, b])`` arcs."""
    return {
        "name": "t", "layers": [{"name": n, "altitude_m": 30 + 30 * i} for i, n in enumerate(layers)],
        "network": {"nodes": [{"id": i, "lat": 52 + i / 1000, "lon": 21} for i in range(10)],
                    "arcs": [{"from": u, "to": v, "cost": c} for u, v, c in arcs]},
        "closed": closed or {}, "drones": [],
    }


def test_golden_case():
    network = load_scenario(GOLDEN).network
    route = fuzzy_dijkstra_path(network, ("low", 1), ("low", 5))
    assert [g for _, g in route.nodes] == [1, 3, 4, 5]
    assert route.cost.components == (8, 13, 29)
    assert round(route.gmir, 4) == 14.8333
    assert route.kind == "dijkstra" and route.possibility is None and route.rank is None


def _oracle_key(network, path):
    """Brute-force order: GMIR (exact, x6 in integers), then fewest arcs, then node-index sequence."""
    a1, a2, a3, a4 = corner_sum(network, path)
    order = {node: i for i, node in enumerate(network.graph.nodes)}
    return (round(a1 + 2 * a2 + 2 * a3 + a4), len(path), [order[n] for n in path])


@settings(max_examples=150, deadline=None)
@given(st.one_of(small_scenarios(trapezoids=True), small_scenarios(unit=True)))
def test_matches_brute_force_with_tie_break(data):
    network, source, target = endpoints(data)
    paths = simple_paths(network, source, target)
    if not paths:
        with pytest.raises(NoPathError):
            fuzzy_dijkstra_path(network, source, target)
        return
    best = min(paths, key=lambda p: _oracle_key(network, p))
    route = fuzzy_dijkstra_path(network, source, target)
    assert route.nodes == best
    assert route.cost.corners == corner_sum(network, best)


def test_tie_break_fewest_arcs_then_smallest_indices():
    one = [1, 0, 0]
    square = _line([(0, 1, one), (1, 3, one), (0, 2, one), (2, 3, one), (0, 4, [0.5, 0, 0]),
                    (4, 5, [0.5, 0, 0]), (5, 3, one), (0, 3, [3, 1, 1])])
    network = load_scenario(square).network
    # 0-1-3, 0-2-3 and 0-4-5-3 all have GMIR 2 (the direct arc 3): fewest arcs, then 1 < 2
    assert [g for _, g in fuzzy_dijkstra_path(network, ("low", 0), ("low", 3)).nodes] == [0, 1, 3]
    direct = load_scenario(_line([(0, 1, one), (1, 3, one), (0, 3, [2, 0, 0])])).network
    assert [g for _, g in fuzzy_dijkstra_path(direct, ("low", 0), ("low", 3)).nodes] == [0, 3]


def test_tie_break_compares_whole_prefixes():
    """Two equal paths 0-2-3-5 and 0-1-4-5: the second node decides, not the last one."""
    one = [1, 0, 0]
    network = load_scenario(_line([(0, 2, one), (2, 3, one), (3, 5, one),
                                   (0, 1, one), (1, 4, one), (4, 5, one)])).network
    assert [g for _, g in fuzzy_dijkstra_path(network, ("low", 0), ("low", 5)).nodes] == [0, 1, 4, 5]


def test_one_search_answers_many_targets_and_reports_unreachable():
    network = load_scenario(GOLDEN).network
    routes = fuzzy_dijkstra_routes(network, ("low", 1), [("low", 5), ("low", 4), ("low", 1)])
    assert [g for _, g in routes[("low", 4)].nodes] == [1, 3, 4]
    assert routes[("low", 1)].nodes == (("low", 1),) and routes[("low", 1)].cost == Triangular(0)
    isolated = load_scenario(_line([(0, 1, [1, 0, 0])])).network
    assert fuzzy_dijkstra_routes(isolated, ("low", 0), [("low", 2)]) == {("low", 2): None}


def test_closed_arcs_and_nodes_are_never_used():
    arcs = [(0, 1, [1, 0, 0]), (1, 2, [1, 0, 0]), (0, 3, [2, 0, 0]), (3, 2, [2, 0, 0]), (0, 2, [9, 0, 0])]
    by_arc = load_scenario(_line(arcs, {"arcs": [{"from": 1, "to": 2}]})).network
    assert [g for _, g in fuzzy_dijkstra_path(by_arc, ("low", 0), ("low", 2)).nodes] == [0, 3, 2]
    by_node = load_scenario(_line(arcs, {"nodes": [1, 3]})).network
    assert [g for _, g in fuzzy_dijkstra_path(by_node, ("low", 0), ("low", 2)).nodes] == [0, 2]
    with pytest.raises(RoutingError, match=r"node \('low', 1\) is closed"):
        fuzzy_dijkstra_path(by_node, ("low", 1), ("low", 2))


def test_weight_function_can_hide_arcs():
    network = load_scenario(GOLDEN).network
    no_three = lambda u, v, d: None if ("low", 3) in (u, v) else d["cost"]  # noqa: E731
    route = fuzzy_dijkstra_path(network, ("low", 1), ("low", 5), weight=no_three)
    assert [g for _, g in route.nodes] == [1, 4, 5]
    with pytest.raises(RoutingError, match=r"the weight must be a fuzzy number or None, got 3.5"):
        fuzzy_dijkstra_path(network, ("low", 1), ("low", 5), weight=lambda u, v, d: 3.5)


def test_errors_name_the_node():
    network = load_scenario(GOLDEN).network
    with pytest.raises(RoutingError, match=r"node \('low', 9\) not in network"):
        fuzzy_dijkstra_path(network, ("low", 1), ("low", 9))
    with pytest.raises(NoPathError, match=r"no open path from \('low', 0\) to \('low', 2\)"):
        fuzzy_dijkstra_path(load_scenario(_line([(0, 1, [1, 0, 0])])).network, ("low", 0), ("low", 2))


def test_multi_layer_route_uses_connectors():
    data = _line([(0, 1, [10, 1, 1]), (1, 2, [10, 1, 1])], layers=("low", "high"))
    data["network"]["arcs"] = [{"from": 0, "to": 1, "cost": [10, 1, 1], "layer": "low"},
                               {"from": 1, "to": 2, "cost": [10, 1, 1], "layer": "high"},
                               {"from": 1, "to": 2, "cost": [50, 1, 1], "layer": "low"}]
    data["connectors"] = [{"node": 1, "from_layer": "low", "to_layer": "high", "cost": [3, 1, 1]},
                          {"node": 2, "from_layer": "low", "to_layer": "high", "cost": [3, 1, 1]}]
    network = load_scenario(data).network
    route = fuzzy_dijkstra_path(network, ("low", 0), ("low", 2))
    assert route.nodes == (("low", 0), ("low", 1), ("high", 1), ("high", 2), ("low", 2))
    assert route.cost == Triangular(26, 4, 4)


@settings(max_examples=60, deadline=None)
@given(st.integers(2, 300), st.integers(0, 2**32 - 1), st.sampled_from(["integers", "floats"]))
def test_kernel_distances_are_scipys_to_the_bit(n, seed, kind):
    """The heap Dijkstra against scipy's on random sparse graphs (ties, zeros, unreachable nodes)."""
    rng = np.random.default_rng(seed)
    pairs = np.unique(rng.integers(0, n, size=(3 * n, 2)), axis=0)
    tails, heads = pairs[:, 0], pairs[:, 1]
    weights = rng.integers(0, 4, tails.size).astype(float) if kind == "integers" else rng.random(tails.size) * 10
    indptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(np.bincount(tails, minlength=n), out=indptr[1:])
    matrix = csr_matrix((weights, heads, indptr), shape=(n, n))
    for source in {0, int(rng.integers(n))}:
        expected = csgraph.dijkstra(matrix, indices=source)
        assert np.array_equal(dijkstra(indptr, heads, weights, source, np.zeros(0, np.int64), 1.0, 0.0, 0.0)[0], expected)


@settings(max_examples=80, deadline=None)
@given(st.integers(2, 200), st.integers(0, 2**32 - 1), st.integers(1, 4))
def test_a_search_stopped_at_its_targets_keeps_their_tie_broken_paths(n, seed, count):
    """The early stop (every target settled, then the slack of the tolerance) against the whole tree,
    on integer weights with many ties and zero arcs."""
    rng = np.random.default_rng(seed)
    pairs = np.unique(rng.integers(0, n, size=(3 * n, 2)), axis=0)
    tails, heads = pairs[:, 0].astype(np.int32), pairs[:, 1].astype(np.int32)
    weights = rng.integers(0, 3, tails.size).astype(float)
    arrays, prepared = _csr(n, tails, heads, weights)
    targets = rng.integers(0, n, count).tolist()
    whole_dist, whole = shortest_path_tree(arrays, weights, prepared, 0)
    dist, pred = shortest_path_tree(arrays, weights, prepared, 0, targets=targets)
    for t in targets:
        assert dist[t] == whole_dist[t]
        expected = path_indices(whole, 0, t)
        got = path_indices(pred, 0, t)
        assert (got is None and expected is None) or np.array_equal(got, expected)


@settings(max_examples=80, deadline=None)
@given(st.integers(2, 200), st.integers(0, 2**32 - 1), st.sampled_from(["integers", "floats", "near ties"]))
def test_dijkstras_own_tree_is_taken_only_when_it_is_the_tie_broken_one(n, seed, kind):
    """Whether or not the kernel saw a tie, its tree is the breadth-first tree over the tight arcs."""
    rng = np.random.default_rng(seed)
    pairs = np.unique(rng.integers(0, n, size=(3 * n, 2)), axis=0)
    tails, heads = pairs[:, 0].astype(np.int32), pairs[:, 1].astype(np.int32)
    weights = {"integers": lambda: rng.integers(0, 3, tails.size).astype(float),
               "floats": lambda: rng.random(tails.size),
               "near ties": lambda: 1.0 + rng.integers(0, 2, tails.size) * 1e-12}[kind]()
    arrays, prepared = _csr(n, tails, heads, weights)
    dist, pred = shortest_path_tree(arrays, weights, prepared, 0)
    assert np.array_equal(pred, _tie_broken_tree(arrays.indptr, heads, weights, dist, 0, TIE_RTOL))


def test_a_zero_arc_into_a_node_settled_before_is_a_tie():
    """Node 1 is settled (through 5) before 6, whose zero arc 6 -> 1 is tight too; 1's tie-broken
    predecessor is then decided by the breadth-first pass (a case hypothesis found)."""
    pairs = [(0, 3), (0, 4), (0, 5), (1, 0), (1, 3), (2, 0), (2, 4), (2, 6), (4, 1), (4, 2), (4, 5), (4, 6),
             (4, 7), (5, 0), (5, 1), (5, 6), (5, 7), (6, 1), (6, 5)]
    weights = np.array([0, 1, 0, 1, 1, 0, 1, 1, 1, 1, 0, 0, 1, 0, 0, 1, 0, 0, 1], dtype=float)
    tails, heads = (np.array(column, np.int32) for column in zip(*pairs))
    arrays, prepared = _csr(8, tails, heads, weights)
    dist, pred = shortest_path_tree(arrays, weights, prepared, 0)
    assert np.array_equal(pred, _tie_broken_tree(arrays.indptr, heads, weights, dist, 0, TIE_RTOL))


def test_a_search_stops_beyond_its_targets():
    arrays, prepared = _csr(4, np.array([0, 1, 2], np.int32), np.array([1, 2, 3], np.int32), np.ones(3))
    dist, pred = shortest_path_tree(arrays, np.ones(3), prepared, 0, targets=[1])
    assert dist.tolist() == [0.0, 1.0, np.inf, np.inf] and pred.tolist() == [-9999, 0, -9999, -9999]


def _csr(n, tails, heads, weights):
    """Arrays-like CSR arcs (sorted by tail, then head) and their prepared matrix."""
    indptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(np.bincount(tails, minlength=n), out=indptr[1:])
    return SimpleNamespace(n=n, indptr=indptr, heads=heads), csr_matrix((weights, heads, indptr), shape=(n, n))


def test_work_arrays_kept_between_searches_start_clean():
    """The kernels keep their work arrays per thread: a search after others, on a larger network
    or with other targets, gives the tree it gives in a thread of its own."""
    line, line_csr = _csr(4, np.array([0, 1, 2], np.int32), np.array([1, 2, 3], np.int32), np.ones(3))
    rng = np.random.default_rng(7)
    pairs = np.unique(rng.integers(0, 300, size=(900, 2)), axis=0)
    tails, heads = pairs[:, 0].astype(np.int32), pairs[:, 1].astype(np.int32)
    weights = rng.integers(0, 3, tails.size).astype(float)
    larger, larger_csr = _csr(300, tails, heads, weights)
    searches = [lambda: shortest_path_tree(larger, weights, larger_csr, 0),
                lambda: shortest_path_tree(line, np.ones(3), line_csr, 0, targets=[1]),
                lambda: shortest_path_tree(line, np.ones(3), line_csr, 0, targets=[3])]
    for search in searches:
        with ThreadPoolExecutor(1) as fresh:
            alone = fresh.submit(search).result()
        after_others = search()
        assert all(np.array_equal(got, want) for got, want in zip(after_others, alone))
    assert searches[2]()[0].tolist() == [0.0, 1.0, 2.0, 3.0]
    assert searches[1]()[0].tolist() == [0.0, 1.0, np.inf, np.inf]
