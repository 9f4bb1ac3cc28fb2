"""City-scale benchmark: the DIMACS Delaware road graph as three airway layers (147k nodes).

Run serially (``python bench/scale.py``); the last line of output is one JSON object.

The network: ``DE.gr`` of the 9th DIMACS challenge (49,109 intersections, 121,024 arcs; read from
``../shared/data/dimacs/DE.gr`` beside the repository unless ``--dimacs`` says otherwise) copied
onto three layers as bench/planner.py's grids are: the arc weights as metres, alpha = m U(0, 0.3)
and beta = m U(0, 0.6) per directed arc and layer, connectors (30, 5, 10) both ways between
adjacent layers at every fourth intersection. The file has no coordinates, so every node sits at
(0, 0): the planners never read positions.

1. Pareto sets for 20 origin-destination pairs on layer L1 with the default budgets: times, set
   sizes and how many sets each limit cut (an honest flag for every pair).
2. One GMIR Dijkstra tree per distinct origin: wall and CPU time per tree (``--trees`` origins, default 20).
3. A batch of ``--drones`` drones (default 10,000) from ``--origins`` shared origins (default 500,
   the vertiports they fly from; destinations and layers drawn at random), GMIR Dijkstra only:
   one worker, ``--workers`` forked workers, and a Dask ``LocalCluster`` of as many worker
   processes, then the next batch on that cluster (its workers hold the network by then); the
   plans must be identical drone by drone. ``--rounds`` rounds of these four, one after another
   (a new cluster each round), and their medians: this machine's speed drifts by 15 % and more
   between minutes, so runs compared must be interleaved. Peak memory per process of the first round.
   ``machine_ceiling`` is the speedup of a pure-Python CPU-bound loop on as many forked processes,
   measured in the same run: what the machine gives at best. ``routed`` counts drones with a
   route, ``within_battery`` those the default aircraft can also fly (most state-wide trips are
   far beyond a multirotor's battery: those get their routes and an error).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from collections import Counter
from pathlib import Path

import networkx as nx
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from planner.search.trees import GMIR, prepared_values, shortest_routes  # noqa: E402
from planner.fuzzy import Triangular  # noqa: E402
from planner.airspace.network import Connector, Layer, RandomSpreads, build_airway_network  # noqa: E402
from planner.search.pareto import pareto_routes  # noqa: E402
from planner.planning import plan_batch  # noqa: E402
from planner.scenario import Drone, Scenario  # noqa: E402

LAYERS = (Layer("L1", 30.0), Layer("L2", 60.0), Layer("L3", 90.0))
CONNECTOR_COST = Triangular(30, 5, 10)
DIMACS = Path(__file__).resolve().parent.parent.parent / "shared" / "data" / "dimacs" / "DE.gr"


def read_dimacs(path: Path) -> nx.DiGraph:
    """The ground network of a DIMACS ``.gr`` file: nodes 1..n at (0, 0), arcs with ``length_m``."""
    ground = nx.DiGraph()
    arcs = []
    with open(path, encoding="ascii") as file:
        for line in file:
            if line.startswith("p "):
                ground.add_nodes_from(range(1, int(line.split()[2]) + 1), lat=0.0, lon=0.0)
            elif line.startswith("a "):
                _, u, v, w = line.split()
                arcs.append((int(u), int(v), float(w)))
    ends = ((0.0, 0.0), (0.0, 0.0))
    ground.add_edges_from((u, v, {"length_m": w, "geometry": ends}) for u, v, w in arcs)
    return ground


def delaware(path: Path, seed: int = 1):
    ground = read_dimacs(path)
    connectors = [Connector(node, low.name, high.name, CONNECTOR_COST)
                  for node in ground.nodes if node % 4 == 0 for low, high in zip(LAYERS, LAYERS[1:])]
    return ground, build_airway_network(ground, LAYERS, connectors=connectors,
                                        uncertainty=RandomSpreads(seed=seed, alpha=(0.0, 0.3), beta=(0.0, 0.6)))


def _timed(function):
    wall, cpu = time.perf_counter(), time.process_time()
    result = function()
    return result, time.perf_counter() - wall, time.process_time() - cpu


def bench_pareto(network, grounds: list, pairs: int, seed: int) -> dict:
    rng = np.random.default_rng(seed)
    od = [(("L1", int(a)), ("L1", int(b))) for a, b in rng.choice(grounds, size=(pairs, 2)) if a != b]
    pareto_routes(network, *od[0], label_budget=10)                      # arrays built outside the timing
    times, cpu, sizes, stops = [], [], [], Counter()
    for source, target in od:
        found, wall, used = _timed(lambda: pareto_routes(network, source, target))
        times.append(wall)
        cpu.append(used)
        sizes.append(len(found.routes))
        stops[found.stopped_by or "complete"] += 1
        print(f"  pareto {source[1]} -> {target[1]}: {wall:.3f} s, {len(found.routes)} routes, "
              f"{found.labels} labels, {found.stopped_by or 'complete'}", flush=True)
    return {
        "pairs": len(od), "median_s": round(statistics.median(times), 3), "max_s": round(max(times), 3),
        "median_cpu_s": round(statistics.median(cpu), 3), "max_cpu_s": round(max(cpu), 3),
        "set_size_median": statistics.median(sizes), "set_size_max": max(sizes), "set_sizes": sizes,
        "outcomes": dict(stops), "budgets": "defaults (planner.search.pareto.DEFAULT_LABEL_BUDGET, DEFAULT_TIME_BUDGET)",
    }


def bench_trees(network, grounds: list, count: int, seed: int) -> dict:
    rng = np.random.default_rng(seed)
    origins = rng.choice(grounds, size=count, replace=False).tolist()
    shortest_routes(network, ("L1", origins[0]), [("L1", origins[1])], "cost", GMIR)
    wall, cpu = [], []
    for a, b in zip(origins, origins[1:] + origins[:1]):
        _, w, c = _timed(lambda: shortest_routes(network, ("L1", a), [("L1", b)], "cost", GMIR))
        wall.append(w)
        cpu.append(c)
    return {"trees": count, "median_ms": round(1000 * statistics.median(wall), 1),
            "median_cpu_ms": round(1000 * statistics.median(cpu), 1)}


def bench_batch(network, grounds: list, drones: int, origins: int, workers: int, seed: int, rounds: int,
                ceiling_loop: int = 10_000_000) -> dict:
    rng = np.random.default_rng(seed)
    hubs = rng.choice(grounds, size=origins, replace=False).tolist()
    layers = [layer.name for layer in LAYERS]
    flights = tuple(Drone(f"d{i}", hubs[int(rng.integers(origins))], int(rng.choice(grounds)),
                          layers[int(rng.integers(len(layers)))]) for i in range(drones))
    scenario = Scenario("delaware x3", network, flights, "DE.gr")
    prepared_values(network, "cost", GMIR)                      # arrays built before every run
    ceiling = machine_ceiling(workers, ceiling_loop)            # before the runs: Dask's teardown lingers
    times: dict[str, list[float]] = {"one_worker_s": [], "pool_s": [], "dask_s": [], "dask_next_batch_s": []}
    identical = {"pool_identical": True, "dask_identical": True}
    memory = {}
    reference = None
    for round_ in range(1, rounds + 1):
        batches = _batch_round(scenario, workers, times)
        reference = reference or batches["one_worker"].plans
        identical["pool_identical"] &= batches["pool"].plans == reference
        identical["dask_identical"] &= batches["dask"].plans == reference and batches["dask_next"].plans == reference
        memory = memory or {name: _rounded(batches[name].peak_rss_mb) for name in ("one_worker", "pool", "dask")}
        print(f"  round {round_}: " + ", ".join(f"{name} {values[-1]:.1f}" for name, values in times.items()), flush=True)
    ratios = {"speedup": [one / pool for one, pool in zip(times["one_worker_s"], times["pool_s"])],
              "dask_to_pool": [d / pool for d, pool in zip(times["dask_s"], times["pool_s"])],
              "dask_next_batch_to_pool": [d / pool for d, pool in zip(times["dask_next_batch_s"], times["pool_s"])]}
    return {
        "drones": drones, "origins": origins, "routed": sum(p.dijkstra is not None for p in reference),
        "within_battery": sum(p.error is None for p in reference), "workers": workers, "rounds": rounds,
        **{name: round(statistics.median(values), 1) for name, values in times.items()},
        **{name: round(statistics.median(values), 2) for name, values in ratios.items()},
        "machine_ceiling": ceiling,
        "per_round": {**{name: [round(v, 1) for v in values] for name, values in times.items()},
                      **{name: [round(v, 2) for v in values] for name, values in ratios.items()}},
        **identical,
        "peak_rss_mb": memory,
        "timing": "medians over the rounds (each: one worker, the pool, a new LocalCluster's first batch and "
                  "its next, one after another, so that the machine's drift falls on all of them); ratios "
                  "per round, then their median; arrays built before every run; on Dask the network "
                  "(without its graph) is scattered to the workers inside the timing of the first batch, "
                  "the next batch on the same client reuses it",
    }


def _batch_round(scenario, workers: int, times: dict) -> dict:
    """One worker, ``workers`` forked ones, then a new Dask ``LocalCluster``'s first and next batch."""
    import dask
    from distributed import Client, LocalCluster

    options = {"algorithms": ["dijkstra"]}
    batches = {}
    batches["one_worker"], one_s, _ = _timed(lambda: plan_batch(scenario, **options))
    batches["pool"], pool_s, _ = _timed(lambda: plan_batch(scenario, workers=workers, **options))
    # Dask's workers sample their threads' stacks every 10 ms for the dashboard's profile, which
    # cost these CPU-bound chunks a fifth of their time: off, as on a cluster set up for such work.
    with dask.config.set({"distributed.worker.profile.enabled": False}), \
            LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        with Client(cluster) as client:
            client.run(lambda: None)
            batches["dask"], dask_s, _ = _timed(lambda: plan_batch(scenario, dask=client, **options))
            batches["dask_next"], next_s, _ = _timed(lambda: plan_batch(scenario, dask=client, **options))
    for name, seconds in zip(times, (one_s, pool_s, dask_s, next_s)):
        times[name].append(seconds)
    return batches


def _spin(loop: int) -> int:
    total = 0
    for i in range(loop):
        total += i * i
    return total


def machine_ceiling(workers: int, loop: int = 10_000_000) -> float:
    """How much faster ``workers`` forked processes run the same pure-Python CPU-bound loop (``loop``
    iterations per job) than one: the best speedup the machine gives right now (shared or throttled
    cores give less than ``workers``)."""
    import multiprocessing

    jobs = [loop] * (2 * workers)
    _, one, _ = _timed(lambda: [_spin(job) for job in jobs])
    with multiprocessing.get_context("fork").Pool(workers) as pool:
        _, many, _ = _timed(lambda: pool.map(_spin, jobs))
    return round(one / many, 2)


def _rounded(memory: dict) -> dict:
    return {name: round(mb) for name, mb in memory.items()}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dimacs", type=Path, default=DIMACS, help="the DIMACS .gr file (default: Delaware)")
    parser.add_argument("--pairs", type=int, default=20, help="Pareto origin-destination pairs")
    parser.add_argument("--drones", type=int, default=10_000)
    parser.add_argument("--origins", type=int, default=500, help="distinct origins of the batch's drones")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--rounds", type=int, default=3, help="rounds of the batch part, interleaved (default 3)")
    parser.add_argument("--trees", type=int, default=20, help="GMIR Dijkstra trees, one per distinct origin (default 20)")
    parser.add_argument("--ceiling-loop", type=int, default=10_000_000,
                        help="iterations per job of machine_ceiling's pure-Python loop (default 10,000,000)")
    parts = ("pareto_delaware", "dijkstra_trees", "batch_delaware")
    parser.add_argument("--parts", nargs="+", choices=parts, default=list(parts), help="which parts (default: all)")
    args = parser.parse_args(argv)
    for name in ("pairs", "drones", "origins", "workers", "rounds", "ceiling_loop"):
        if getattr(args, name) < 1:
            parser.error(f"--{name.replace('_', '-')} must be at least 1, got {getattr(args, name)}")
    if args.trees < 2:
        parser.error(f"--trees must be at least 2 (each tree routes to the next origin), got {args.trees}")
    if not args.dimacs.is_file():
        parser.error(f"no DIMACS graph at {args.dimacs} (give one with --dimacs)")
    (ground, network), build_s, _ = _timed(lambda: delaware(args.dimacs))
    grounds = sorted(ground.nodes)
    for name, part in (("origins", "batch_delaware"), ("trees", "dijkstra_trees")):
        if part in args.parts and getattr(args, name) > len(grounds):
            parser.error(f"--{name} must be at most the graph's {len(grounds)} intersections, got {getattr(args, name)}")
    report = {"benchmark": "scale", "network": {"file": args.dimacs.name, "nodes": network.graph.number_of_nodes(),
                                                "arcs": network.graph.number_of_edges(), "build_s": round(build_s, 1)}}
    print(f"network: {json.dumps(report['network'])}", flush=True)
    for name, run in (("pareto_delaware", lambda: bench_pareto(network, grounds, args.pairs, seed=2)),
                      ("dijkstra_trees", lambda: bench_trees(network, grounds, args.trees, seed=3)),
                      ("batch_delaware", lambda: bench_batch(network, grounds, args.drones, args.origins,
                                                             args.workers, seed=4, rounds=args.rounds,
                                                             ceiling_loop=args.ceiling_loop))):
        if name not in args.parts:
            continue
        report[name] = run()
        print(f"{name}: {json.dumps(report[name])}", flush=True)
    print(json.dumps(report))
    return 0


if __name__ == "__main__":
    sys.exit(main())
