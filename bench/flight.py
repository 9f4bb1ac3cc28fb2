"""Flight-model benchmark: fuzzy time and energy for the routes of 10,000 drones, against planning them.

Run serially (``python bench/flight.py``); the last line of output is one JSON object.

On the bundled ``city`` network (three airways over Aguascalientes), ``--drones`` drones (default
10,000) get random origins and destinations on the low airway (seeded). The baseline is planning
them: GMIR Dijkstra, one search per distinct origin (planner.planning's way). Then their routes are
annotated with :func:`planner.flight.table.annotate_routes` for the IRIS+ and the M210 in calm air
and in a wind of known direction on every layer: the first call per aircraft and wind builds the
arc table (cold: on a copy of the network with its arc arrays only, :func:`without_tables`), later
calls reuse it (warm); both best of ``--repeats`` (three). The target: annotating takes at most 1 s beyond
planning. On a sample of routes the leg-by-leg model (:func:`planner.flight.model.route_flight`) is timed
too and must give the same numbers. Wall-clock and process CPU times are both reported: the
machine is shared, and under other agents' load the wall clock mostly measures waiting.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from planner.airspace.network import AirwayNetwork  # noqa: E402
from planner.flight.aircraft import IRIS_PLUS, M210  # noqa: E402
from planner.search.arrays import arc_arrays  # noqa: E402
from planner.search.dijkstra import fuzzy_dijkstra_routes  # noqa: E402
from planner.flight.model import Wind, route_flight  # noqa: E402
from planner.flight.table import annotate_routes  # noqa: E402
from planner.fuzzy import Triangular  # noqa: E402
from zsp.scenario import load_scenario  # noqa: E402


def _seconds(function) -> tuple[float, object]:
    start = time.perf_counter()
    result = function()
    return time.perf_counter() - start, result


def _cpu_seconds(function) -> float:
    """The process CPU time of one call (other agents' load does not count in it)."""
    start = time.process_time()
    function()
    return time.process_time() - start


def plan_routes(network, drones: int, seed: int) -> list:
    """GMIR routes of ``drones`` random origin-destination pairs on the first layer, one search per origin."""
    layer = network.layers[0].name
    ground = [gid for (name, gid), closed in network.graph.nodes(data="closed") if name == layer and not closed]
    rng = np.random.default_rng(seed)
    pairs = []
    while len(pairs) < drones:
        a, b = rng.integers(0, len(ground), size=2).tolist()
        if a != b:
            pairs.append(((layer, ground[a]), (layer, ground[b])))
    by_origin: dict = {}
    for source, target in pairs:
        by_origin.setdefault(source, []).append(target)
    routes = []
    for source, targets in by_origin.items():
        found = fuzzy_dijkstra_routes(network, source, targets)
        routes += [found[t] for t in targets if found[t] is not None]
    return routes


def without_tables(network: AirwayNetwork) -> AirwayNetwork:
    """The same network with nothing derived but its arc arrays (built here, before any timing):
    annotating on it builds the flight table again (cold), as on a network just planned on."""
    fresh = AirwayNetwork(network.graph, network.layers, network.altitude_reference, network.volumes)
    arc_arrays(fresh)
    return fresh


def _best_cold(network, routes, aircraft, winds, repeats: int):
    """Best of ``repeats`` cold annotations, each on a network without flight tables: the best wall
    time with its estimates, and the best CPU time (timed apart)."""
    runs = []
    for _ in range(repeats):
        fresh = without_tables(network)
        runs.append(_seconds(lambda: annotate_routes(fresh, routes, aircraft, winds)))
    cold_s, estimates = min(runs, key=lambda run: run[0])
    cpu = []
    for _ in range(repeats):
        fresh = without_tables(network)
        cpu.append(_cpu_seconds(lambda: annotate_routes(fresh, routes, aircraft, winds)))
    return cold_s, estimates, min(cpu)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--drones", type=int, default=10_000)
    parser.add_argument("--sample", type=int, default=200, help="routes timed leg by leg and compared")
    parser.add_argument("--seed", type=int, default=7)
    parser.add_argument("--repeats", type=int, default=3, help="best-of repeats of each annotation timing (default 3)")
    args = parser.parse_args(argv)
    for name in ("drones", "sample", "repeats"):
        if getattr(args, name) < 1:
            parser.error(f"--{name} must be at least 1, got {getattr(args, name)}")

    network = load_scenario("city").network
    plan_s, routes = _seconds(lambda: plan_routes(network, args.drones, args.seed))
    legs = sum(len(r.nodes) + 1 for r in routes)               # arcs plus takeoff and landing columns
    print(f"planned {len(routes)} routes ({legs} legs) in {plan_s:.2f} s", file=sys.stderr)
    windy = {layer.name: Wind(Triangular(5.0 + 2.0 * i, 2.0, 3.0), Triangular(250.0, 20.0, 20.0))
             for i, layer in enumerate(network.layers)}
    cases = {}
    for aircraft in (IRIS_PLUS, M210):
        for wind_name, winds in (("calm", None), ("wind", windy)):
            cold_s, estimates, cold_cpu_s = _best_cold(network, routes, aircraft, winds, args.repeats)
            annotate_routes(network, routes, aircraft, winds)                # the table built: warm from here
            warm_s = min(_seconds(lambda: annotate_routes(network, routes, aircraft, winds))[0]
                         for _ in range(args.repeats))
            sample = routes[:args.sample]
            leg_s, reference = _seconds(lambda: [route_flight(network, r, aircraft, winds=winds) for r in sample])
            same = all(np.allclose(a.energy_wh.corners, b.energy_wh.corners, rtol=1e-9)
                       and np.allclose(a.duration_s.corners, b.duration_s.corners, rtol=1e-9)
                       for a, b in zip(estimates[:len(sample)], reference))
            feasible = int(np.count_nonzero(estimates.necessity() >= 1.0))
            cases[f"{aircraft.name}/{wind_name}"] = {
                "annotate_cold_s": round(cold_s, 3), "annotate_warm_s": round(warm_s, 3),
                "annotate_cold_cpu_s": round(cold_cpu_s, 3),
                "leg_by_leg_per_route_ms": round(leg_s / len(sample) * 1000, 3),
                "leg_by_leg_all_routes_est_s": round(leg_s / len(sample) * len(routes), 2),
                "same_as_leg_by_leg": bool(same), "routes_surely_flyable": int(feasible),
            }
            print(f"{aircraft.name}/{wind_name}: {cases[f'{aircraft.name}/{wind_name}']}", file=sys.stderr)
    worst = max(case["annotate_cold_s"] for case in cases.values())
    worst_cpu = max(case["annotate_cold_cpu_s"] for case in cases.values())
    result = {
        "bench": "flight", "network": "city", "drones": args.drones, "routes": len(routes), "legs": legs,
        "plan_s": round(plan_s, 2), "annotate_worst_cold_s": worst, "annotate_worst_cold_cpu_s": worst_cpu,
        "target_s": 1.0, "met": worst <= 1.0, "met_cpu": worst_cpu <= 1.0,
        "annotate_over_plan": round(worst / plan_s, 4), "cases": cases,
        "all_same": all(case["same_as_leg_by_leg"] for case in cases.values()),
        "note": f"planning: one run; annotating: best of {args.repeats}; on a shared 2-core machine loaded by other "
                "agents",
    }
    print(json.dumps(result))
    return 0 if result["met"] and result["all_same"] else 1       # wall clock: the machine's load counts against us


if __name__ == "__main__":
    sys.exit(main())
