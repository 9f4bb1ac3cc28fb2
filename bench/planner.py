"""Planner benchmark: GMIR Dijkstra vs bare scipy and networkx; exact Pareto vs the paper's baseline.

Run serially (``python bench/planner.py``); the last line of output is one JSON object.

1. GMIR Dijkstra, one-to-all, on a 3-layer city-like grid of ``--dijkstra-k`` squared intersections
   per layer (default 317: 301,467 nodes, about 1.2M arcs): the planner's kernel (scipy search plus
   the deterministic tie-break check) against a bare ``scipy.sparse.csgraph.dijkstra`` call on the
   same CSR weights and against ``networkx.single_source_dijkstra`` on a float-weighted DiGraph.
2. Exact Pareto sets on 3-layer k x k grids (streets both ways, m ~ U(80, 150) m per street segment
   shared by both directions and all layers, alpha = m U(0, 0.3) and beta = m U(0, 0.6) per directed
   arc and layer, connectors (30, 5, 10) at intersections whose two grid indices are both even),
   20 origin-destination pairs on layer 1 with fixed seeds. k = 30: ours against the plain
   label-correcting algorithm (bench/label_correcting.py) on the first ``--baseline-pairs`` pairs
   (default all), with identical cost sets required; k = 58 and k = 100 (30,000 nodes, one run per
   pair): times (wall and CPU), set sizes and how many sets are complete under the default budgets.
   ``--pareto-k`` gives the three rows other grid sides (each row reports its ``k``).
3. Peak memory (the process's maximum resident set, reached on the Dijkstra grid).
"""

from __future__ import annotations

import argparse
import json
import math
import resource
import statistics
import sys
import time
from pathlib import Path

import networkx as nx
import numpy as np
from scipy.sparse import csgraph

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from bench.label_correcting import label_correcting_costs  # noqa: E402
from planner.search.arrays import arc_arrays, shortest_path_tree  # noqa: E402
from planner.search.dijkstra import fuzzy_dijkstra_routes  # noqa: E402
from planner.fuzzy import Triangular  # noqa: E402
from planner.airspace.network import Connector, Layer, RandomSpreads, build_airway_network  # noqa: E402
from planner.search.pareto import pareto_routes  # noqa: E402

LAYERS = (Layer("L1", 30.0), Layer("L2", 60.0), Layer("L3", 90.0))
PARETO_REPEATS = 3
CONNECTOR_COST = Triangular(30, 5, 10)


def grid_network(k: int, seed: int = 0):
    """The benchmark's 3-layer k x k street grid (ground ids ``row * k + col``)."""
    rng = np.random.default_rng(seed)
    ground = nx.DiGraph()
    for row in range(k):
        for col in range(k):
            ground.add_node(row * k + col, lat=52.2 + row * 0.0009, lon=21.0 + col * 0.0015)
    segments = [(r * k + c, r * k + c + 1) for r in range(k) for c in range(k - 1)]
    segments += [(r * k + c, (r + 1) * k + c) for r in range(k - 1) for c in range(k)]
    lengths = rng.uniform(80.0, 150.0, size=len(segments)).tolist()
    for (u, v), length in zip(segments, lengths):
        for a, b in ((u, v), (v, u)):
            ends = ((ground.nodes[a]["lat"], ground.nodes[a]["lon"]), (ground.nodes[b]["lat"], ground.nodes[b]["lon"]))
            ground.add_edge(a, b, length_m=length, geometry=ends)
    connectors = [Connector(r * k + c, low.name, high.name, CONNECTOR_COST)
                  for r in range(0, k, 2) for c in range(0, k, 2) for low, high in zip(LAYERS, LAYERS[1:])]
    return build_airway_network(ground, LAYERS, connectors=connectors,
                                uncertainty=RandomSpreads(seed=seed + 1, alpha=(0.0, 0.3), beta=(0.0, 0.6)))


def _seconds(function) -> float:
    start = time.perf_counter()
    function()
    return time.perf_counter() - start


def _best_interleaved(repeats: int, *functions) -> list[float]:
    """The best time of each function over ``repeats`` rounds, run in turn (so load hits all alike)."""
    best = [math.inf] * len(functions)
    for _ in range(repeats):
        for i, function in enumerate(functions):
            best[i] = min(best[i], _seconds(function))
    return best


def bench_dijkstra(k: int, repeats: int) -> dict:
    start = time.perf_counter()
    network = grid_network(k, seed=11)
    build_s = time.perf_counter() - start
    start = time.perf_counter()
    arrays = arc_arrays(network)
    weights = arrays.gmir()
    matrix = arrays.matrix(weights)
    arrays_s = time.perf_counter() - start
    source = arrays.index[("L1", (k // 2) * k + k // 2)]
    ours, scipy_s = _best_interleaved(
        repeats,
        lambda: shortest_path_tree(arrays, weights, matrix, source),
        lambda: csgraph.dijkstra(matrix, indices=source, return_predecessors=True),
    )
    targets = [arrays.nodes[i] for i in np.random.default_rng(12).integers(0, arrays.n, size=20).tolist()]
    api_s = _seconds(lambda: fuzzy_dijkstra_routes(network, arrays.nodes[source], targets))
    light = nx.DiGraph()
    light.add_weighted_edges_from(zip(arrays.tails.tolist(), arrays.heads.tolist(), weights.tolist()))
    networkx_s = _seconds(lambda: nx.single_source_dijkstra(light, source))
    dist_ours, _ = shortest_path_tree(arrays, weights, matrix, source)
    dist_nx, _ = nx.single_source_dijkstra(light, source)
    assert np.allclose([dist_ours[i] for i in dist_nx], list(dist_nx.values()), rtol=1e-12)
    return {
        "k": k, "nodes": arrays.n, "arcs": int(arrays.tails.size),
        "build_network_s": round(build_s, 2), "build_arrays_s": round(arrays_s, 2),
        "ours_s": round(ours, 4), "bare_scipy_s": round(scipy_s, 4), "networkx_s": round(networkx_s, 3),
        "ratio_to_scipy": round(ours / scipy_s, 3), "speedup_vs_networkx": round(networkx_s / ours, 1),
        "api_routes_to_20_targets_s": round(api_s, 4),
        "timing": f"ours and bare scipy: best of {repeats}, interleaved; networkx and the API: one run",
    }


def _pairs(network, k: int, count: int, seed: int) -> list[tuple]:
    rng = np.random.default_rng(seed)
    pairs = []
    while len(pairs) < count:
        a, b = rng.integers(0, k * k, size=2).tolist()
        if a != b:
            pairs.append((("L1", a), ("L1", b)))
    return pairs


def _timed_pareto(network, source, target, repeats: int = PARETO_REPEATS):
    """The best time of ``repeats`` runs and the routes found."""
    found = []
    best = min(_seconds(lambda: found.append(pareto_routes(network, source, target).routes)) for _ in range(repeats))
    return best, found[-1]


def bench_pareto_vs_baseline(k: int, pairs: int, baseline_pairs: int) -> dict:
    network = grid_network(k, seed=30)
    od = _pairs(network, k, pairs, seed=31)
    pareto_routes(network, *od[0])                      # build the cached arrays once, outside the timing
    ours, sizes, ours_on_baseline, baseline, identical = [], [], [], [], True
    for i, (source, target) in enumerate(od):
        seconds, routes = _timed_pareto(network, source, target)
        ours.append(seconds)
        sizes.append(len(routes))
        if i < baseline_pairs:
            reference = []
            baseline.append(_seconds(lambda: reference.extend(label_correcting_costs(network, source, target))))
            ours_on_baseline.append(seconds)
            got = sorted(tuple(r.cost.components) for r in routes)
            identical &= len(got) == len(reference) and np.allclose(got, sorted(reference), rtol=1e-12, atol=0)
    return {
        "k": k, "nodes": network.graph.number_of_nodes(), "arcs": network.graph.number_of_edges(), "pairs": pairs,
        "ours_median_s": round(statistics.median(ours), 4), "ours_max_s": round(max(ours), 4),
        "set_size_median": statistics.median(sizes), "set_size_max": max(sizes),
        "baseline_pairs": min(baseline_pairs, pairs),
        "baseline": "plain FIFO label-correcting (Hernandes et al. 2007), one-to-all, pure Python",
        "timing": f"ours: best of {PARETO_REPEATS} runs per pair, arrays built before; baseline: one run per pair",
        "baseline_median_s": round(statistics.median(baseline), 3), "baseline_max_s": round(max(baseline), 3),
        "ours_median_on_baseline_pairs_s": round(statistics.median(ours_on_baseline), 4),
        "speedup_median": round(statistics.median(b / o for b, o in zip(baseline, ours_on_baseline)), 1),
        "speedup_total": round(sum(baseline) / sum(ours_on_baseline), 1),
        "identical_sets": bool(identical),
    }


def bench_pareto_large(k: int, pairs: int, seed: int, repeats: int = PARETO_REPEATS) -> dict:
    """Times (best of ``repeats``, wall and CPU) and set sizes with the default budgets, and how many
    sets came out complete."""
    network = grid_network(k, seed=seed)
    od = _pairs(network, k, pairs, seed=seed + 1)
    pareto_routes(network, *od[0])
    times, cpu, sizes, complete = [], [], [], 0
    for source, target in od:
        best = best_cpu = math.inf
        for _ in range(repeats):
            wall, used = time.perf_counter(), time.process_time()
            found = pareto_routes(network, source, target)
            best, best_cpu = min(best, time.perf_counter() - wall), min(best_cpu, time.process_time() - used)
        times.append(best)
        cpu.append(best_cpu)
        sizes.append(len(found.routes))
        complete += found.complete
    return {
        "k": k, "nodes": network.graph.number_of_nodes(), "arcs": network.graph.number_of_edges(), "pairs": pairs,
        "median_s": round(statistics.median(times), 4), "max_s": round(max(times), 4),
        "median_cpu_s": round(statistics.median(cpu), 4), "max_cpu_s": round(max(cpu), 4),
        "set_size_median": statistics.median(sizes), "set_size_max": max(sizes), "complete": complete,
        "timing": f"best of {repeats} per pair, arrays built before, default budgets",
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dijkstra-k", type=int, default=317, help="intersections per grid side (default 317)")
    parser.add_argument("--repeats", type=int, default=5, help="best-of repeats for the Dijkstra timings")
    parser.add_argument("--pairs", type=int, default=20, help="origin-destination pairs per Pareto grid")
    parser.add_argument("--baseline-pairs", type=int, default=20,
                        help="how many of the k=30 pairs the baseline also solves (default: all 20)")
    parser.add_argument("--pareto-k", type=int, nargs=3, default=[30, 58, 100], metavar=("K30", "K58", "K100"),
                        help="grid sides of the rows pareto_k30, pareto_k58 and pareto_k100 (default 30 58 100; "
                             "each row reports its k)")
    rows = {"pareto_k30": lambda: bench_pareto_vs_baseline(args.pareto_k[0], args.pairs, args.baseline_pairs),
            "pareto_k58": lambda: bench_pareto_large(args.pareto_k[1], args.pairs, seed=58),
            "pareto_k100": lambda: bench_pareto_large(args.pareto_k[2], args.pairs, seed=100, repeats=1),
            "dijkstra": lambda: bench_dijkstra(args.dijkstra_k, args.repeats)}
    parser.add_argument("--rows", nargs="+", choices=list(rows), default=list(rows), help="which rows (default: all)")
    args = parser.parse_args(argv)
    for name in ("dijkstra_k", "repeats", "pairs", "baseline_pairs"):
        if getattr(args, name) < 1:
            parser.error(f"--{name.replace('_', '-')} must be at least 1, got {getattr(args, name)}")
    if min(args.pareto_k) < 2:
        parser.error(f"--pareto-k must be at least 2 (a grid with two intersections), got {min(args.pareto_k)}")
    report = {"benchmark": "planner"}
    for name in args.rows:
        report[name] = rows[name]()
        print(f"{name}: {json.dumps(report[name])}", flush=True)
    report["peak_rss_mb"] = round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1)
    print(json.dumps(report))
    return 0


if __name__ == "__main__":
    sys.exit(main())
