"""``zsp plan``: plan every drone of a scenario and print the routes as a table or as JSON.

``zsp scenarios``: list the bundled scenarios with their sizes.
``zsp streets``: import a street-data file as a scenario would and report what it kept and dropped.
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import json
import sys

from rich.console import Console
from rich.table import Table

from planner.argtypes import positive_int
from planner.catalog import scenario_sizes
from planner.pareto import DEFAULT_MAX_PATHS
from planner.plot import add_plot_arguments, run_plot
from planner.planning import ALGORITHMS, DronePlan, plan
from planner.routes import Route
from planner.scenario import load_scenario
from planner.streets import FORMATS, HIGHWAY_PRESETS, read_streets, to_geojson

EXIT_OK, EXIT_SOME_DRONE_FAILED = 0, 1
#: Width of the tables when the output is not a terminal (rich would use 80).
TABLE_WIDTH = 120
#: Longest run of nodes on one layer that a table shows in full.
PATH_RUN_SHOWN = 8


def register(subparsers) -> None:
    """Add ``zsp plan`` to the ``zsp`` parser."""
    parser = subparsers.add_parser(
        "plan",
        help="plan fuzzy routes for every drone of a scenario",
        description="Plan every drone of a scenario: the GMIR-optimal route (fuzzy Dijkstra), the ranked "
                    "non-dominated routes (Okada-Soper Pareto, with possibility degrees) and the crisp "
                    "baseline (modal values, Bellman-Ford). Exit 1 when some drone cannot be planned.",
        epilog="Example: zsp plan simulation-2 --algorithm pareto --json > plans.json",
    )
    parser.add_argument("scenario", help="a scenario JSON file or the name of a bundled scenario")
    parser.add_argument("--algorithm", choices=(*ALGORITHMS, "all"), default="all",
                        help="which planner to run (default: all)")
    parser.add_argument("--json", action="store_true", help="print the plans as one JSON object")
    parser.add_argument("--all-paths", action="store_true",
                        help="list every path with a non-dominated cost, not one per distinct cost")
    parser.add_argument("--max-paths", type=positive_int, default=DEFAULT_MAX_PATHS, metavar="N",
                        help=f"with --all-paths, stop after N paths (default: {DEFAULT_MAX_PATHS})")
    parser.set_defaults(func=run)
    _register_scenarios(subparsers)
    _register_streets(subparsers)
    _register_plot(subparsers)


def _register_plot(subparsers) -> None:
    parser = subparsers.add_parser(
        "plot",
        help="draw the airway map, uncertainty and altitude profiles as PNG",
        description="Plan a scenario and draw its pictures: the airway map (streets, layers, connectors, "
                    "closures, every drone's route and its non-dominated alternatives dashed), the "
                    "membership functions of the non-dominated routes with their possibility degrees, "
                    "and an altitude profile per route.",
        epilog="Example: zsp plot simulation-2 --out zsp-out/pictures",
    )
    add_plot_arguments(parser)
    parser.set_defaults(func=run_plot)


def _register_scenarios(subparsers) -> None:
    parser = subparsers.add_parser(
        "scenarios",
        help="list the bundled scenarios with their sizes",
        description="List the bundled scenarios (real OpenStreetMap street networks): layers, airway "
                    "nodes and arcs, connector arcs, closed arcs and drones. Plan one with "
                    "`zsp plan NAME`.",
        epilog="Example: zsp scenarios --json",
    )
    parser.add_argument("--json", action="store_true", help="print the list as one JSON array")
    parser.set_defaults(func=run_scenarios)


def run_scenarios(args: argparse.Namespace) -> int:
    sizes = scenario_sizes()
    if args.json:
        print(json.dumps([dataclasses.asdict(size) for size in sizes]))
        return EXIT_OK
    table = Table(title="bundled scenarios (street data © OpenStreetMap contributors, ODbL)", title_justify="left")
    for column in ("name", "layers", "nodes", "airway arcs", "connectors", "closed", "drones"):
        table.add_column(column, justify="left" if column == "name" else "right", no_wrap=True)
    for size in sizes:
        table.add_row(size.name, *(str(n) for n in (size.layers, size.nodes, size.airway_arcs, size.connector_arcs,
                                                   size.closed_arcs, size.drones)))
    console = Console(soft_wrap=False, width=None if sys.stdout.isatty() else TABLE_WIDTH)
    console.print(table)
    for size in sizes:
        console.print(f"[bold]{size.name}[/bold]: {size.title}", highlight=False)
    return EXIT_OK


def _register_streets(subparsers) -> None:
    parser = subparsers.add_parser(
        "streets",
        help="import a street-data file and report what it kept and dropped",
        description="Import an OpenStreetMap (.osm, .osm.bz2, .osm.pbf), GeoJSON or OSMnx GraphML file "
                    "the way a scenario's \"network\": {\"file\": ...} does, and report the street "
                    "nodes and segments read, the intersections and arcs kept, the length, and what "
                    "--largest-scc dropped.",
        epilog="Example: zsp streets city.osm.pbf --highway main --largest-scc --geojson > streets.geojson",
    )
    parser.add_argument("file", help="the street-data file")
    parser.add_argument("--format", choices=FORMATS, help="the file's format (default: from its name)")
    parser.add_argument("--highway", metavar="VALUE", nargs="+",
                        help=f"a preset ({', '.join(HIGHWAY_PRESETS)}) or the highway values to keep "
                             "(default: main for OSM, everything otherwise)")
    parser.add_argument("--largest-scc", action="store_true",
                        help="keep only the largest strongly connected component")
    output = parser.add_mutually_exclusive_group()
    output.add_argument("--json", action="store_true", help="print the import report as one JSON object")
    output.add_argument("--geojson", action="store_true",
                        help="print the imported network as GeoJSON (nodes as Points with their ids, arcs as "
                             "one-way LineStrings), e.g. to view it or to pick drone origins")
    parser.set_defaults(func=run_streets)


def run_streets(args: argparse.Namespace) -> int:
    highway = args.highway
    if highway and len(highway) == 1 and highway[0] in HIGHWAY_PRESETS:
        highway = highway[0]
    graph, report = read_streets(args.file, format=args.format, highway=highway, largest_scc=args.largest_scc)
    if args.geojson:
        print(json.dumps(to_geojson(graph)))
    else:
        print(json.dumps(dataclasses.asdict(report)) if args.json else report.summary())
    return EXIT_OK


def run(args: argparse.Namespace) -> int:
    scenario = load_scenario(args.scenario)
    algorithms = ALGORITHMS if args.algorithm == "all" else (args.algorithm,)
    plans = plan(scenario, algorithms=algorithms, all_paths=args.all_paths, max_paths=args.max_paths)
    for drone_plan in plans:
        for note in drone_plan.notes:
            print(f"zsp plan: note: drone {drone_plan.drone.id!r}: {note}", file=sys.stderr)
    if args.json:
        print(json.dumps(plans_to_json(plans)))
    else:
        _print_tables(scenario, plans)
    return EXIT_SOME_DRONE_FAILED if any(p.error for p in plans) else EXIT_OK


def plans_to_json(plans: list[DronePlan]) -> dict:
    """The ``--json`` document: ``{"drones": [...]}`` as docs/scenario.md describes."""
    return {"drones": [
        {
            "id": p.drone.id,
            "origin": p.drone.origin,
            "destination": p.drone.destination,
            "error": p.error,
            "dijkstra": _route_json(p.dijkstra),
            "pareto": [{**_route_json(route), "possibility": route.possibility} for route in p.pareto],
            "crisp": None if p.crisp is None else {"nodes": _nodes_json(p.crisp), "cost": p.crisp.crisp_cost},
        }
        for p in plans
    ]}


def _nodes_json(route: Route) -> list[list]:
    return [[layer, ground_id] for layer, ground_id in route.nodes]


def _route_json(route: Route | None) -> dict | None:
    if route is None:
        return None
    return {"nodes": _nodes_json(route), "cost": route.cost.as_list(), "gmir": route.gmir}


def _print_tables(scenario, plans: list[DronePlan]) -> None:
    console = Console(soft_wrap=False, width=None if sys.stdout.isatty() else TABLE_WIDTH)
    several_layers = len(scenario.network.layers) > 1
    console.print(f"[bold]{scenario.name}[/bold]: {len(plans)} drones")
    for p in plans:
        title = f"drone {p.drone.id} (system {p.drone.system_id}): {p.drone.origin} → {p.drone.destination} " \
                f"on {p.drone.layer}"
        if p.error:
            console.print(f"{title}: [red]{p.error}[/red]")
            continue
        table = Table(title=title, title_justify="left")
        for column in ("route", "path", "arcs", "fuzzy cost (l, m, u)", "GMIR", "possibility"):
            table.add_column(column, overflow="fold")
        rows = [("dijkstra", p.dijkstra)] + [(f"pareto #{r.rank}", r) for r in p.pareto] + [("crisp", p.crisp)]
        for name, route in rows:
            if route is None:
                continue
            cost = ", ".join(f"{x:.6g}" for x in route.cost.components)
            possibility = "" if route.possibility is None else f"{route.possibility:.4f}"
            if route.crisp_cost is not None:
                name = f"crisp (modal {route.crisp_cost:.6g})"
            table.add_row(name, _path_text(route, several_layers), str(len(route.nodes) - 1), f"({cost})",
                          f"{route.gmir:.2f}", possibility)
        console.print(table)


def _path_text(route: Route, several_layers: bool) -> str:
    """The ground ids along the route, per layer (``low: 1 → 3 ⇅ high: 3 → 5``), long runs elided."""
    parts = []
    for layer, group in itertools.groupby(route.nodes, key=lambda node: node[0]):
        ids = [str(ground_id) for _, ground_id in group]
        if len(ids) > PATH_RUN_SHOWN:
            ids = ids[:2] + [f"… {len(ids) - 4} more …"] + ids[-2:]
        text = " → ".join(ids)
        parts.append(f"{layer}: {text}" if several_layers else text)
    return " ⇅ ".join(parts)
