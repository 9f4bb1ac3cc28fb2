"""``zsp demand``: write a scenario with N random flights over a time window (planner.demand).

``zsp demand SCENARIO --flights N --window MINUTES --seed S --out FILE`` keeps the scenario's
airspace (its network, elevation and no-fly files are referred to from FILE's folder) and replaces its
drones by N flights, each of the default aircraft without a link or flavour (the command says so):
origins and destinations on one layer (``--layer``, default the first) at least ``--min-distance`` metres apart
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

from missions._files import check_folder, write_atomically
from planner.deconflict.scenario import SECTION
from planner.demand import generate_demand
from planner.errors import ScenarioError
from planner.scenario import read_scenario_document
from zsp import console
from zsp.console import plural
from zsp.errors import AppInputError
from zsp.options import DEMAND_MIN_DISTANCE_M
from zsp.scenario import load_scenario

__all__ = ["run", "write_demand", "MAX_DRONES"]

#: MAVLink system ids are 1..255 and every drone of a scenario needs its own.
MAX_DRONES = 255


def _relocated(value: str, base: Path | None, out_dir: Path) -> str:
    """A file path of the scenario, relative to its own folder, made relative to the new file's folder."""
    path = Path(value)
    if path.is_absolute() or base is None:
        return value
    return os.path.relpath((base / path).resolve(), out_dir.resolve())


def run(args: argparse.Namespace) -> int:
    said = write_demand(args.scenario, args.out, flights=args.flights, window_min=args.window, seed=args.seed,
                        min_distance_m=args.min_distance, max_delay_s=args.max_delay, layer=args.layer)
    console.stdout().print(said)
    return console.EXIT_OK


def write_demand(spec: str, out: Path, *, flights: int, window_min: float, seed: int,
                 min_distance_m: float = DEMAND_MIN_DISTANCE_M, max_delay_s: float | None = None,
                 layer: str | None = None) -> str:
    """Write the scenario ``spec`` with ``flights`` random flights over ``window_min`` minutes on
    ``layer`` (default the first) to ``out`` (see the module docstring) and return the line that
    says what it holds. ``max_delay_s`` None: the scenario's ``deconfliction.max_delay_s``, else
    900 s. The file is checked by reading it back before it takes ``out``'s place: on any error
    nothing is written; ``out`` may not be the scenario itself."""
    scenario = load_scenario(spec)
    document = read_scenario_document(spec)
    if Path(document.source).resolve() == out.resolve():
        raise AppInputError(f"--out: {out} is the scenario the demand is drawn from; write it to another file")
    check_folder(out)
    data = json.loads(json.dumps(document.data))
    section = data.get(SECTION, {})
    max_delay = max_delay_s if max_delay_s is not None else section.get("max_delay_s", 900.0)
    priorities = scenario.deconfliction.priorities
    shares = {name: share for name, share in zip(priorities, (0.01, 0.09, 0.90))} if len(priorities) == 3 else \
        {name: 1.0 for name in priorities}
    try:
        drawn = generate_demand(scenario.network, flights, window_min * 60.0, seed=seed, layer=layer,
                                min_distance_m=min_distance_m, max_delay_s=max_delay, classes=shares)
    except ScenarioError as exc:                      # the planner names its parameter; the user gave the flag
        raise AppInputError(str(exc).replace("min_distance_m", "--min-distance")) from exc
    out_dir = out.parent
    network = data.get("network", {})
    for holder, key in ((network, "file"), (network, "elevations"), (data, "no_fly")):
        if isinstance(holder.get(key), str):
            holder[key] = _relocated(holder[key], document.base_dir, out_dir)
    data["name"] = f"{scenario.name}: {plural(flights, 'flight')} over {window_min:g} min (seed {seed})"
    vehicles = len(drawn) <= MAX_DRONES
    data["drones"] = [{"id": f.id, **({"system_id": i + 1} if vehicles else {}), "origin": f.origin,
                       "destination": f.destination, "layer": f.layer, "departure_s": [f.earliest_s, f.latest_s],
                       "priority": f.priority}
                      for i, f in enumerate(drawn)]
    staged = out.with_name(f".{out.name}.demand")              # beside it: relative paths read the same
    try:
        load_scenario(write_atomically(staged, json.dumps(data, indent=2) + "\n"))   # what it holds reads back
        os.replace(staged, out)
    finally:
        staged.unlink(missing_ok=True)
    planning = "" if vehicles else f" (planning only: more than {MAX_DRONES} drones, so no MAVLink system ids)"
    return (f"{out}: {plural(len(drawn), 'flight')} over {window_min:g} min on layer {drawn[0].layer!r}, each the default "
            f"aircraft {scenario.airspace.flight.default_aircraft!r} without link or flavour{planning}")
