"""``zsp plot``: plan a scenario and draw its pictures as PNG files."""

from __future__ import annotations

import argparse
import sys


from planner.planning import plan
from zsp import console
from zsp.deconfliction import deconflict_scenario
from zsp.deconfliction_plot import render_deconfliction
from zsp.jobs import comes_back
from zsp.plot import data_credit, render_all, route_missions, shown_routes
from zsp.scenario import load_scenario


def run(args: argparse.Namespace) -> int:
    """Plan the scenario and write its pictures, one line per file; 1 when some drone could not be planned."""
    scenario = load_scenario(args.scenario).only(args.drone)
    if args.deconflict:
        result, airspace = deconflict_scenario(scenario)
        for path in render_deconfliction(result, airspace, args.out):
            print(path)
        return console.exit_code(len(result.placements) - len(result.placed))
    with console.progress() as bar:
        bar.add_task(f"planning {console.plural(len(scenario.drones), 'drone')}", total=None)
        plans = plan(scenario.airspace, returns=comes_back(scenario))
    for drone_plan in plans:
        if drone_plan.error:
            print(f"zsp plot: drone {drone_plan.drone.id!r} is left out: {drone_plan.error}", file=sys.stderr)
        elif shown_routes(drone_plan, args.route) is None:  # e.g. pareto:5 for a drone with fewer routes
            print(f"zsp plot: drone {drone_plan.drone.id!r} has no route {args.route!r} "
                  f"({len(drone_plan.pareto)} Pareto routes): it is left off the map", file=sys.stderr)
    with console.progress() as bar:
        task = bar.add_task("drawing", total=None)
        written = render_all(plans, scenario.network, args.out, route=args.route, name=scenario.name,
                             no_fly=scenario.no_fly, credit=data_credit(scenario),
                             missions=route_missions(scenario, plans, args.route),
                             aircraft={d.id: scenario.aircraft_of(d) for d in scenario.drones}, winds=scenario.winds,
                             flight=scenario.airspace.flight,
                             progress=lambda done, total, _: bar.update(task, completed=done, total=total))
    for path in written:
        print(path)
    return console.exit_code(sum(bool(p.error) for p in plans))
