"""``zsp plan``: plan every drone of a scenario and print the routes as a table or as JSON."""

from __future__ import annotations

import argparse
import itertools
import json
import sys

from rich.table import Table

from planner.planning import ALGORITHMS, DronePlan, plan_batch
from planner.search.routes import Route
from zsp import console
from zsp.console import plural
from zsp.errors import AppInputError
from zsp.deconfliction import deconflict_scenario, delay_text, plan_json
from zsp.jobs import plans_to_json
from zsp.scenario import Scenario, load_scenario

#: Longest run of nodes on one layer that a table shows in full.
PATH_RUN_SHOWN = 8


def run(args: argparse.Namespace) -> int:
    if args.deconflict and args.algorithm != "all":
        raise AppInputError(f"--algorithm {args.algorithm} with --deconflict: the candidates are every drone's "
                            "Dijkstra route and Pareto set (leave --algorithm out)")
    for name, given in (("--strategy", args.strategy is not None), ("--graph-search", args.graph_search != "auto"),
                        ("--graph-expansions", args.graph_expansions is not None)):
        if given and not args.deconflict:
            raise AppInputError(f"{name} needs --deconflict")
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
    planning = dict(all_paths=args.all_paths, max_paths=args.max_paths, label_budget=args.label_budget,
                    time_budget=args.time_budget, objective=args.objective, workers=args.workers, dask=args.dask)
    with console.progress() as bar:
        task = bar.add_task(f"placing {plural(len(scenario.drones), 'flight')}", total=len(scenario.drones))
        result, airspace = deconflict_scenario(
            scenario, strategy=args.strategy or "sipp", planning=planning, graph_search=args.graph_search,
            graph_expansions=args.graph_expansions, progress=lambda done, total: bar.update(task, completed=done))
    document = plan_json(result, airspace)
    if args.json:
        print(json.dumps(document))
        return console.exit_code(len(document["summary"]["refused"]))
    out = console.stdout()
    summary = document["summary"]
    table = Table(title=f"{scenario.name}: {summary['placed']} of {summary['flights']} flights placed "
                        f"(α = {summary['conflict_possibility']:g}, {summary['strategy']})", title_justify="left")
    for column in ("drone", "departure (s)", "delay (s)", "route", "legs", "arrival (modal s)", "arrival support (s)",
                   "waited for"):
        table.add_column(column, overflow="fold")
    for entry, placement in zip(document["drones"], result.placements):
        if "error" in entry:
            table.add_row(entry["id"], "", "", f"[red]{entry['error']}[/red]", "", "", "", "")
            continue
        last = entry["legs"][-1]["exit_s"]
        exit_ = placement.times()[-1][1]
        waited = ", ".join(f"{flight} ({kind})" for flight, kind in placement.waited_for)
        table.add_row(entry["id"], f"{entry['departure_s']:.1f}", f"{entry['delay_s']:.1f}", entry["route"],
                      str(len(entry["legs"])), f"{last[0]:.1f}", f"[{exit_.lower:.1f}, {exit_.upper:.1f}]", waited)
    console.print_table(table, out)
    before, after = summary["conflicts_before"], summary["conflicts_after"]
    kinds = [k for k in before if k != "total"]
    out.print("conflicts before → after: " + ", ".join(f"{k} {before[k]} → {after[k]}" for k in kinds)
              + f"; total {before['total']} → {after['total']}")
    out.print(f"delay: {delay_text(summary)}")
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
