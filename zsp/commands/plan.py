"""``zsp plan``: plan every drone of a scenario and print the routes as a table or as JSON."""

from __future__ import annotations

import argparse
import itertools
import json
import sys

from rich.table import Table

from planner.deconflict import STRATEGIES
from planner.flight.fields import OBJECTIVES
from planner.search.pareto import DEFAULT_LABEL_BUDGET, DEFAULT_MAX_PATHS, DEFAULT_TIME_BUDGET
from planner.planning import ALGORITHMS, DronePlan, plan_batch
from planner.search.routes import Route
from zsp import console
from zsp.argtypes import add_drone_option, positive_int, positive_number
from zsp.console import plural
from zsp.deconfliction import deconflict_scenario, plan_json
from zsp.jobs import plans_to_json
from zsp.scenario import Scenario, load_scenario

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
                        help="stop each drone's Pareto search after N routes; a set cut so is reported as cut "
                             "(default: no limit)")
    parser.add_argument("--label-budget", type=positive_int, default=DEFAULT_LABEL_BUDGET, metavar="N",
                        help="stop a drone's Pareto search after N final labels, with the routes found so far "
                             f"reported as incomplete (default: {DEFAULT_LABEL_BUDGET:,})")
    parser.add_argument("--time-budget", type=positive_number, default=DEFAULT_TIME_BUDGET, metavar="SECONDS",
                        help="stop a drone's Pareto search after SECONDS, likewise (default: "
                             f"{DEFAULT_TIME_BUDGET:g}; a budgeted set depends on the machine's speed)")
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--workers", type=positive_int, default=1, metavar="N",
                       help="plan on N local processes that share the network (default: 1)")
    where.add_argument("--dask", metavar="ADDRESS",
                       help="plan on the Dask cluster whose scheduler is at ADDRESS (e.g. tcp://10.0.0.5:8786); "
                            "needs the dask extra")
    add_drone_option(parser)
    parser.add_argument("--objective", choices=OBJECTIVES, default=None,
                        help="what Dijkstra minimises: the fuzzy length or the fuzzy energy of the drone's "
                             "aircraft (default: the scenario's flight.objective, else length)")
    parser.add_argument("--deconflict", action="store_true",
                        help="give every drone a route and a departure time clear of all others (strategic "
                             "deconfliction, docs/deconfliction.md); exit 1 when some flight is refused")
    parser.add_argument("--strategy", choices=STRATEGIES, default="sipp",
                        help="with --deconflict: safe-interval search over the candidate routes (default) or "
                             "the ground-delay-only baseline")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    scenario = load_scenario(args.scenario).only(args.drone)
    if args.deconflict:
        return _run_deconflicted(scenario, args)
    algorithms = ALGORITHMS if args.algorithm == "all" else (args.algorithm,)
    with console.progress() as bar:
        task = bar.add_task(f"planning {plural(len(scenario.drones), 'drone')}", total=None)
        batch = plan_batch(scenario.airspace, algorithms=algorithms, all_paths=args.all_paths,
                           max_paths=args.max_paths, label_budget=args.label_budget, time_budget=args.time_budget,
                           objective=args.objective, workers=args.workers, dask=args.dask,
                           progress=lambda done, total: bar.update(task, completed=done, total=total))
    plans = batch.plans
    for drone_plan in plans:
        for note in drone_plan.notes:
            print(f"zsp plan: note: drone {drone_plan.drone.id!r}: {note}", file=sys.stderr)
    if args.workers > 1 or args.dask:
        memory = ", ".join(f"{name} {mb:.0f} MB" for name, mb in batch.peak_rss_mb.items())
        print(f"zsp plan: peak memory per process: {memory}", file=sys.stderr)
    if args.json:
        print(json.dumps(plans_to_json(plans, scenario.aircraft)))
    else:
        _print_tables(scenario, plans)
    return console.exit_code(sum(bool(p.error) for p in plans))


def _run_deconflicted(scenario: Scenario, args: argparse.Namespace) -> int:
    result, airspace = deconflict_scenario(scenario, strategy=args.strategy)
    document = plan_json(result, airspace)
    if args.json:
        print(json.dumps(document))
        return console.exit_code(len(document["summary"]["refused"]))
    out = console.stdout()
    summary = document["summary"]
    table = Table(title=f"{scenario.name}: {summary['placed']} of {summary['flights']} flights placed "
                        f"(α = {summary['conflict_possibility']:g}, {summary['strategy']})", title_justify="left")
    for column in ("drone", "departure (s)", "delay (s)", "route", "legs", "arrival (modal s)", "arrival support (s)"):
        table.add_column(column, overflow="fold")
    for entry, placement in zip(document["drones"], result.placements):
        if "error" in entry:
            table.add_row(entry["id"], "", "", f"[red]{entry['error']}[/red]", "", "", "")
            continue
        last = entry["legs"][-1]["exit_s"]
        exit_ = placement.times()[-1][1]
        table.add_row(entry["id"], f"{entry['departure_s']:.1f}", f"{entry['delay_s']:.1f}", entry["route"],
                      str(len(entry["legs"])), f"{last[0]:.1f}", f"[{exit_.lower:.1f}, {exit_.upper:.1f}]")
    console.print_table(table, out)
    before, after = summary["conflicts_before"], summary["conflicts_after"]
    kinds = [k for k in before if k != "total"]
    out.print("conflicts before → after: " + ", ".join(f"{k} {before[k]} → {after[k]}" for k in kinds)
              + f"; total {before['total']} → {after['total']}")
    out.print(f"delay: total {summary['delay_total_s']:.1f} s, largest {summary['delay_max_s']:.1f} s; "
              f"route efficiency (planned length / shortest candidate) {summary['route_efficiency_mean']:.3f}")
    for drone, reason in summary["refused"].items():
        print(f"zsp plan: drone {drone!r} refused: {reason}", file=sys.stderr)
    return console.exit_code(len(summary["refused"]))


def _print_tables(scenario: Scenario, plans: list[DronePlan]) -> None:
    out = console.stdout()
    several_layers = len(scenario.network.layers) > 1
    out.print(f"[bold]{scenario.name}[/bold]: {plural(len(plans), 'drone')}")
    for p in plans:
        aircraft = scenario.aircraft_of(p.drone)
        system = scenario.vehicle(p.drone).system_id
        title = f"drone {p.drone.id}{'' if system is None else f' (system {system})'}: {p.drone.origin} → " \
                f"{p.drone.destination} on {p.drone.layer}, {aircraft.name} ({aircraft.usable_wh:.1f} Wh usable)"
        if p.error and not (p.dijkstra or p.pareto or p.crisp):
            out.print(f"{title}: [red]{p.error}[/red]")
            continue
        if p.error:
            title += f": [red]{p.error}[/red]"
        caption = f"Pareto set incomplete: {p.notes[0]}" if p.pareto_stopped_by else None
        table = Table(title=title, title_justify="left", caption=caption, caption_justify="left")
        for column in ("route", "path", "arcs", "fuzzy cost (l, m, u)", "GMIR", "possibility", "ETA", "energy Wh",
                       "Nec(E ≤ C)"):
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
                          f"{route.gmir:.2f}", possibility, *console.flight_cells(route.flight))
        console.print_table(table, out)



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
