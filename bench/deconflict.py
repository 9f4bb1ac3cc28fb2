"""Deconfliction benchmark: the city, 10,000 flights over 90 minutes, beside two baselines on the same demand.

Run serially (``python bench/deconflict.py``); the last line of output is one JSON object.

1. Demand: ``planner.demand.generate_demand`` on the bundled ``city`` (3 layers; ``--heading-layers``: each
   layer carries the arcs of one 120-degree sector of headings, planner.airspace.headings), ``--flights`` over
   ``--window`` minutes (Poisson departures, ends at least ``--min-distance`` m apart, departure window
   of ``--max-delay`` s, priority classes 1 % emergency, 9 % medical, 90 % delivery).
2. Candidates: each flight's GMIR Dijkstra route on its layer and on the two other layers (``--pareto``
   adds the ranked non-dominated routes), legs from planner.airspace.legs, leg durations from the flight model
   (planner.flight.model, the default aircraft, calm air). Timed apart (route planning), and with ours as
   the service's time for the demand (``service_s``, against the 60 s goal). The airspace's nearby pairs
   (``Airspace.of_network``) are found once per network, apart (``airspace_s``).
3. Ours: ``deconflict(strategy="sipp")``, with the whole-graph SIPP (``--graph-expansions`` states) for
   the urgent flights no candidate fits (``--graph-classes all``: every such flight); the
   ground-delay-only FCFS baseline (first route, wait on the ground) on the same requests; plain space-time A* (bench/space_time_astar.py) on the same
   reservations model, in our order, for ``--astar-budget`` seconds or its first ``--astar-flights``
   flights, whichever ends first (it is far slower: its time per flight is the figure compared).
4. Checks: every flight placed or refused with a reason; conflicts by the independent counter of the
   tests (tests/_conflict_counter.py, exact arithmetic, indexed by ground arc and node) on our plan,
   on the baseline's, and on the demand flown as requested (first route, requested time); and the
   ASTM F3548-21 operational intents of our plan and of the baseline's (missions.intents, the city's
   ground taken flat at :data:`GROUND_AMSL_M`: it has no elevations) intersected volume by volume
   by the tests' independent counter (tests/_intent_counter.py: outlines overlapping with positive
   area, altitude and time ranges overlapping), with the largest intent's vertices.
5. Peak memory: the process's maximum resident set after our run (before the baselines).
6. Time resynchronisation (``--resync-spread``, on by default): ours again on the same demand, each
   candidate holding until a crisp time at its sync points (planner.deconflict.resync) and timed as
   stopping there, counted and intersected as ours (``*_resync`` rows), with its stops, its holds and
   its mean airborne time beside ours on the flights both place (``flight_time_increase_s``).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import sys
import time
from datetime import datetime, timezone
from pathlib import Path
from typing import NamedTuple

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

from _conflict_counter import count_conflicts_indexed  # noqa: E402
from _intent_counter import as_json, intent_boxes, intersecting_flights, intersecting_pairs, vertex_counts  # noqa: E402
from bench import space_time_astar  # noqa: E402
from missions.heights import IntentHeights, egm2008  # noqa: E402
from missions.intents import operational_intents  # noqa: E402
from planner.flight.aircraft import BUNDLED, DEFAULT_AIRCRAFT  # noqa: E402
from planner.deconflict import Airspace, DeconflictSettings, Separation, deconflict  # noqa: E402
from planner.deconflict.graph_sipp import GraphSIPP  # noqa: E402
from planner.deconflict.resync import Resync  # noqa: E402
from planner.deconflict.requests import Window, flight_model_durations, flight_requests  # noqa: E402
from planner.flight.flown import mission_times  # noqa: E402
from planner.demand import DEFAULT_CLASSES, generate_demand  # noqa: E402
from planner.planning import plan  # noqa: E402
from planner.scenario import Drone, Scenario, ScenarioDocument, read_scenario_document  # noqa: E402
from zsp.scenario import load_scenario  # noqa: E402

#: The ground under the city's intents (m AMSL): Aguascalientes' valley floor, one height for every node.
GROUND_AMSL_M = 1880.0
#: The UTC time departure 0 means in the intents.
START = datetime(2026, 12, 16, 17, 0, tzinfo=timezone.utc)


def _mb() -> float:
    return round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1)


def _stats(placements) -> dict:
    placed = [p for p in placements if p.error is None]
    delays = [p.delay_s for p in placed]
    return {"placed": len(placed), "refused": len(placements) - len(placed),
            "placed_fraction": round(len(placed) / len(placements), 4) if placements else None,
            "refused_without_reason": sum(1 for p in placements if p.error is not None and not p.error.strip()),
            "mean_delay_s": round(statistics.fmean(delays), 2) if delays else None,
            "p95_delay_s": round(statistics.quantiles(delays, n=20, method="inclusive")[-1], 2)
            if len(delays) > 1 else (round(delays[0], 2) if delays else None),
            "max_delay_s": round(max(delays), 2) if delays else None,
            "mean_flight_s": round(statistics.fmean(_airborne(p) for p in placed), 2) if placed else None}


def _airborne(placement) -> float:
    """A placed flight's modal time from its departure to its touchdown (hovers and sync holds in)."""
    return placement.arrival_modal_s - placement.departure_s


def _holds(placed) -> dict:
    """The syncs of the placed flights: how many per flight, and how long each holds (modal arrival
    to its time, the wait chosen by the search included)."""
    holds = [until - p.times()[k][1].modal for p in placed for k, until, _ in p.syncs]
    return {"syncs_per_placed_flight": round(len(holds) / len(placed), 2) if placed else None,
            "mean_sync_hold_s": round(statistics.fmean(holds), 2) if holds else None}


def _increase(plain, synced) -> dict:
    """The mean modal airborne time of the flights both runs place, without and with syncs."""
    both = [(_airborne(a), _airborne(b)) for a, b in zip(plain, synced) if a.error is None and b.error is None]
    if not both:
        return {"flights": 0}
    without, with_ = statistics.fmean(a for a, _ in both), statistics.fmean(b for _, b in both)
    return {"flights": len(both), "without_s": round(without, 2), "with_s": round(with_, 2),
            "mean_increase_s": round(with_ - without, 2)}


def _counted(flights, separation, alpha) -> dict:
    counts = count_conflicts_indexed(flights, separation.horizontal_m, separation.vertical_m, alpha)
    return {key: int(value) for key, value in sorted(counts.items())}


def _intents(result, heights: IntentHeights) -> dict:
    """The F3548 intersecting pairs among a plan's operational intents, by the independent counter."""
    intents = as_json(operational_intents(result, START, heights=heights).values())
    pairs = intersecting_pairs(intent_boxes(intents))
    vertices = vertex_counts(intents)
    return {"intents": len(intents), "volumes": sum(len(i["details"]["volumes"]) for i in intents.values()),
            "largest_intent_vertices": max(vertices.values(), default=0),
            "intersecting_volume_pairs": len(pairs), "intersecting_flight_pairs": len(intersecting_flights(pairs))}


def demand_arguments(parser: argparse.ArgumentParser) -> None:
    """The demand's, the candidates' and the rule's options (also bench/capacity.py's)."""
    parser.add_argument("--flights", type=int, default=10_000)
    parser.add_argument("--window", type=float, default=90.0, help="minutes")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--min-distance", type=float, default=1000.0)
    parser.add_argument("--max-delay", type=float, default=900.0)
    parser.add_argument("--alpha", type=float, default=0.1)
    parser.add_argument("--horizontal", type=float, default=50.0)
    parser.add_argument("--vertical", type=float, default=30.0)
    parser.add_argument("--pareto", action="store_true")
    parser.add_argument("--constant-speed", action="store_true",
                        help="leg times of the constant-speed model instead of ArduCopter's (planner.flight.flown)")
    parser.add_argument("--heading-layers", action="store_true",
                        help='the city with heading layers ("layering": {"by": "heading"}: each layer carries the '
                             "arcs of one 120-degree sector of headings) instead of every arc on every layer")
    parser.add_argument("--heading-offset", type=float, default=40.0,
                        help="where the first sector starts, degrees from north (default 40: the city's grid runs "
                             "about 355, 85, 175 and 265 degrees, each then 15 degrees or more inside its sector)")


def city_scenario(heading_offset_deg: float | None = None):
    """The bundled city, with heading layers from ``heading_offset_deg`` when given (its file's own
    layering otherwise)."""
    document = read_scenario_document("city")
    if heading_offset_deg is not None:
        document = ScenarioDocument({**document.data, "layering": {"by": "heading", "offset_deg": heading_offset_deg}},
                                    document.source, document.base_dir)
    return load_scenario(document)


class CityDemand(NamedTuple):
    network: object
    aircraft: object
    durations: object          # per-arc fuzzy durations (flight_model_durations)
    flights: list              # the generated demand (planner.demand)
    requests: list             # their FlightRequests with candidates
    synced: list | None = None  # the same with sync points (flight_requests' resync), None without one


def city_requests(args: argparse.Namespace, report: dict | None = None, *, resync: Resync | None = None) -> CityDemand:
    """The city's demand and its flight requests with their candidates (module docstring, 1-2), and with
    ``resync`` the same requests with their sync points (6); the times taken go into ``report``."""
    report = {} if report is None else report
    scenario = city_scenario(args.heading_offset if args.heading_layers else None)
    report["layering"] = {"by": "heading", "offset_deg": args.heading_offset} if args.heading_layers else {"by": "drone"}
    network = scenario.network
    t = time.perf_counter()
    flights = generate_demand(network, args.flights, args.window * 60, seed=args.seed,
                              min_distance_m=args.min_distance, max_delay_s=args.max_delay)
    report["demand_s"] = round(time.perf_counter() - t, 2)
    report["times"] = "constant-speed" if args.constant_speed else "arducopter"
    ranks = {name: rank for rank, name in enumerate(DEFAULT_CLASSES)}
    drones = tuple(Drone(f.id, f.origin, f.destination, f.layer) for f in flights)
    windows = {f.id: Window(f.earliest_s, f.latest_s, ranks[f.priority]) for f in flights}
    aircraft = BUNDLED[DEFAULT_AIRCRAFT]
    t, c = time.perf_counter(), time.process_time()
    plans = plan(Scenario("bench", network, drones, "bench"),
                 algorithms=("dijkstra", "pareto") if args.pareto else ("dijkstra",))
    times = None if args.constant_speed else mission_times(network, aircraft, scenario.airspace.flight)
    durations = flight_model_durations(network, aircraft, times=times)
    requests = flight_requests(network, plans, windows, durations)
    report["candidates_s"] = round(time.perf_counter() - t, 2)
    report["candidates_cpu_s"] = round(time.process_time() - c, 2)
    report["candidates_per_flight"] = round(statistics.fmean(len(r.candidates) for r in requests), 2)
    synced = None
    if resync is not None:
        t = time.perf_counter()
        synced = flight_requests(network, plans, windows, durations, resync=resync)
        report["resync_candidates_s"] = round(time.perf_counter() - t, 2)
    return CityDemand(network, aircraft, durations, flights, requests, synced)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    demand_arguments(parser)
    parser.add_argument("--astar-budget", type=float, default=60.0)
    parser.add_argument("--astar-flights", type=int, default=None,
                        help="space-time A* tries at most this many flights, in our order (default: as many as "
                             "--astar-budget allows)")
    parser.add_argument("--graph-expansions", type=int, default=300,
                        help="budget of the whole-graph SIPP per flight no candidate fits (0: off)")
    parser.add_argument("--graph-classes", choices=("urgent", "all"), default="urgent",
                        help="the whole-graph SIPP for the emergency and medical flights only (default), or all")
    parser.add_argument("--resync-spread", type=float, default=20.0,
                        help="ours again with time resynchronisation (planner.deconflict.resync): a sync once the "
                             "arrival's support spread this many s since the last (0: not run)")
    parser.add_argument("--no-counter", action="store_true", help="skip the independent count")
    parser.add_argument("--counter-sample", type=int, default=1000,
                        help="count the undeconflicted demand on its first N flights only (it has millions of "
                             "conflicting pairs at full size)")
    args = parser.parse_args(argv)
    for name in ("flights", "counter_sample"):
        if getattr(args, name) < 1:
            parser.error(f"--{name.replace('_', '-')} must be at least 1, got {getattr(args, name)}")
    if args.astar_flights is not None and args.astar_flights < 1:
        parser.error(f"--astar-flights must be at least 1, got {args.astar_flights}")
    if args.graph_expansions < 0:
        parser.error(f"--graph-expansions must be at least 0, got {args.graph_expansions}")
    report: dict = {}

    resync = Resync(spread_s=args.resync_spread) if args.resync_spread > 0 else None
    network, aircraft, durations, flights, requests, synced_requests = city_requests(args, report, resync=resync)
    print(f"demand and candidates: {json.dumps(report)}", flush=True)

    separation = Separation(args.horizontal, args.vertical)
    settings = DeconflictSettings(separation=separation, conflict_possibility=args.alpha)
    t = time.perf_counter()
    airspace = Airspace.of_network(network, separation)          # once per network and minima: its nearby pairs
    report["airspace_s"] = round(time.perf_counter() - t, 2)
    t, c = time.perf_counter(), time.process_time()
    graph = GraphSIPP(network, airspace, aircraft, args.alpha, max_expansions=args.graph_expansions,
                      durations=durations) \
        if args.graph_expansions else None
    ours = deconflict(requests, network.layers, settings, airspace=airspace, graph=graph,
                      graph_below=len(DEFAULT_CLASSES) - 1 if args.graph_classes == "urgent" else None)
    ours_s, ours_cpu_s = time.perf_counter() - t, time.process_time() - c
    report["ours"] = {"seconds": round(ours_s, 2), "cpu_seconds": round(ours_cpu_s, 2), **_stats(ours.placements),
                      "peak_rss_mb": _mb()}
    print(f"ours: {json.dumps(report['ours'])}", flush=True)
    synced = None
    if resync is not None:
        t, c = time.perf_counter(), time.process_time()
        synced = deconflict(synced_requests, network.layers, DeconflictSettings(
            separation=separation, conflict_possibility=args.alpha, resync=resync), airspace=airspace, graph=graph,
            graph_below=len(DEFAULT_CLASSES) - 1 if args.graph_classes == "urgent" else None)
        synced_s, synced_cpu_s = time.perf_counter() - t, time.process_time() - c
        report["ours_resync"] = {"seconds": round(synced_s, 2), "cpu_seconds": round(synced_cpu_s, 2),
                                 **_stats(synced.placements), **_holds(synced.placed), "spread_s": args.resync_spread,
                                 "flight_time_increase_s": _increase(ours.placements, synced.placements),
                                 "candidates_s": report["resync_candidates_s"],
                                 "service_s": round(report["resync_candidates_s"] + synced_s, 2)}
        print(f"ours with resync: {json.dumps(report['ours_resync'])}", flush=True)

    t, c = time.perf_counter(), time.process_time()
    ground = deconflict(requests, network.layers, settings, strategy="ground-delay", airspace=airspace)
    report["ground_delay_fcfs"] = {"seconds": round(time.perf_counter() - t, 2),
                                   "cpu_seconds": round(time.process_time() - c, 2), **_stats(ground.placements)}
    print(f"ground-delay FCFS: {json.dumps(report['ground_delay_fcfs'])}", flush=True)

    astar, astar_s, tried = space_time_astar.run(network, Airspace.of_network(network, separation), aircraft, settings,
                                                 flights, requests, budget_s=args.astar_budget,
                                                 max_flights=args.astar_flights)
    ours_per_flight = ours_s / len(requests)
    report["space_time_astar"] = {"seconds": round(astar_s, 2), "flights_tried": tried, **_stats(astar),
                                  "seconds_per_flight": round(astar_s / max(tried, 1), 4),
                                  "ours_seconds_per_flight": round(ours_per_flight, 5),
                                  "ratio_per_flight": round(astar_s / max(tried, 1) / ours_per_flight, 1)}
    print(f"space-time A*: {json.dumps(report['space_time_astar'])}", flush=True)

    if not args.no_counter:
        t = time.perf_counter()
        as_flown = [(p.request.id, p.chosen.legs, p.chosen.durations, p.departure_s, p.hovers, p.syncs)
                    for p in ours.placed]
        report["counter_ours"] = _counted(as_flown, separation, args.alpha)
        if synced is not None:
            report["counter_ours_resync"] = _counted(
                [(p.request.id, p.chosen.legs, p.chosen.durations, p.departure_s, p.hovers, p.syncs)
                 for p in synced.placed], separation, args.alpha)
        baseline = [(p.request.id, p.chosen.legs, p.chosen.durations, p.departure_s, p.hovers) for p in ground.placed]
        report["counter_ground_delay"] = _counted(baseline, separation, args.alpha)
        requested = [(r.id, r.candidates[0].legs, r.candidates[0].durations, r.earliest_s, ()) for r in requests
                     if r.candidates][:args.counter_sample]
        report["counter_undeconflicted"] = _counted(requested, separation, args.alpha)
        heights = IntentHeights("home", {gid: GROUND_AMSL_M for _, gid in network.graph}, egm2008())
        report["intents_ours"] = _intents(ours, heights)
        if synced is not None:
            report["intents_ours_resync"] = _intents(synced, heights)
        report["intents_ground_delay"] = _intents(ground, heights)
        report["counter_s"] = round(time.perf_counter() - t, 1)
    report["flights"] = len(requests)
    both = [(a.delay_s, b.delay_s) for a, b in zip(ours.placements, ground.placements)
            if a.error is None and b.error is None]
    report["both_placed"] = {"flights": len(both), "ours_mean_delay_s": round(statistics.fmean(a for a, _ in both), 2),
                             "ground_delay_mean_delay_s": round(statistics.fmean(b for _, b in both), 2)} \
        if both else {"flights": 0}
    report["mean_delay_below_ground_delay"] = (
        report["ours"]["mean_delay_s"] is not None and report["ground_delay_fcfs"]["mean_delay_s"] is not None
        and report["ours"]["mean_delay_s"] < report["ground_delay_fcfs"]["mean_delay_s"])
    report["mean_delay_below_ground_delay_on_both_placed"] = bool(both) and (
        report["both_placed"]["ours_mean_delay_s"] < report["both_placed"]["ground_delay_mean_delay_s"])
    report["service_s"] = round(report["candidates_s"] + ours_s, 2)
    report["service_cpu_s"] = round(report["candidates_cpu_s"] + ours_cpu_s, 2)
    report["load_average_1_5_15"] = [round(x, 2) for x in os.getloadavg()]
    report["within_60_s"] = report["service_s"] <= 60.0
    print(json.dumps(report))
    return 0


if __name__ == "__main__":
    sys.exit(main())
