"""``zsp demand``: write a scenario with N random flights over a time window (planner.demand).

``zsp demand SCENARIO --flights N --window MINUTES --seed S --out FILE`` keeps the scenario's
airspace (its network and no-fly files are referred to from FILE's folder) and replaces its drones
by N flights: origins and destinations on the first layer at least ``--min-distance`` metres apart
and joined by a path, Poisson departures over the window (``departure_s: [requested, latest]``),
priorities drawn from the scenario's classes. MAVLink gives a fleet at most 255 system ids: a demand
of at most 255 flights gives each drone a vehicle (``system_id`` 1..N), a larger one is a planning
scenario, whose drones have no ``system_id`` (planned, deconflicted and exported to files; ``zsp
upload`` refuses them by name), as the Metropolis-sized demands of the benchmarks are.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

from missions._files import write_atomically
from planner.deconflict.scenario import SECTION
from planner.demand import generate_demand
from planner.scenario import read_scenario_document
from zsp import console
from zsp.argtypes import non_negative_int, non_negative_number, positive_int, positive_number
from zsp.scenario import load_scenario

__all__ = ["register", "run", "MAX_DRONES"]

#: MAVLink system ids are 1..255 and every drone of a scenario needs its own.
MAX_DRONES = 255


def register(subparsers) -> None:
    """Add ``zsp demand`` to the ``zsp`` parser."""
    parser = subparsers.add_parser(
        "demand", help="write a scenario with N random flights (Poisson departures) for deconfliction",
        description="Keep a scenario's airspace and give it N random flights: far-apart origins and destinations "
                    "joined by a path, Poisson departures over the window, priority classes, each with a departure "
                    "window [requested, requested + max delay].",
        epilog="Example: zsp demand city --flights 200 --window 10 --seed 1 --out city-200.json")
    parser.add_argument("scenario", help="a scenario JSON file or the name of a bundled scenario")
    parser.add_argument("--flights", type=positive_int, required=True, metavar="N")
    parser.add_argument("--window", type=positive_number, required=True, metavar="MINUTES")
    parser.add_argument("--seed", type=non_negative_int, default=0)
    parser.add_argument("--min-distance", type=non_negative_number, default=1000.0, metavar="M",
                        help="least distance between origin and destination (default: 1000 m)")
    parser.add_argument("--max-delay", type=non_negative_number, default=None, metavar="S",
                        help="latest departure = requested + S (default: the scenario's deconfliction.max_delay_s, "
                             "else 900 s)")
    parser.add_argument("--out", type=Path, required=True, metavar="FILE")
    parser.set_defaults(func=run)


def _relocated(value: str, base: Path | None, out_dir: Path) -> str:
    """A file path of the scenario, relative to its own folder, made relative to the new file's folder."""
    path = Path(value)
    if path.is_absolute() or base is None:
        return value
    return os.path.relpath((base / path).resolve(), out_dir.resolve())


def run(args: argparse.Namespace) -> int:
    scenario = load_scenario(args.scenario)
    document = read_scenario_document(args.scenario)
    data = json.loads(json.dumps(document.data))
    section = data.get(SECTION, {})
    max_delay = args.max_delay if args.max_delay is not None else section.get("max_delay_s", 900.0)
    priorities = scenario.deconfliction.priorities
    shares = {name: share for name, share in zip(priorities, (0.01, 0.09, 0.90))} if len(priorities) == 3 else \
        {name: 1.0 for name in priorities}
    flights = generate_demand(scenario.network, args.flights, args.window * 60.0, seed=args.seed,
                              min_distance_m=args.min_distance, max_delay_s=max_delay, classes=shares)
    out_dir = args.out.parent
    network = data.get("network", {})
    if isinstance(network.get("file"), str):
        network["file"] = _relocated(network["file"], document.base_dir, out_dir)
    if isinstance(data.get("no_fly"), str):
        data["no_fly"] = _relocated(data["no_fly"], document.base_dir, out_dir)
    data["name"] = f"{scenario.name}: {args.flights} flights over {args.window:g} min (seed {args.seed})"
    vehicles = len(flights) <= MAX_DRONES
    data["drones"] = [{"id": f.id, **({"system_id": i + 1} if vehicles else {}), "origin": f.origin,
                       "destination": f.destination, "layer": f.layer, "departure_s": [f.earliest_s, f.latest_s],
                       "priority": f.priority}
                      for i, f in enumerate(flights)]
    write_atomically(args.out, json.dumps(data, indent=2) + "\n")
    load_scenario(args.out)                                   # what it wrote reads back
    planning = "" if vehicles else f" (planning only: more than {MAX_DRONES} drones, so no MAVLink system ids)"
    console.stdout().print(f"{args.out}: {len(flights)} flights over {args.window:g} min{planning}")
    return console.EXIT_OK
