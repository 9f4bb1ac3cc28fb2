"""Write the bundled scenarios (planner/data/scenarios/*.json) with seeded, reachable drone pairs.

Each scenario is a template (street file, layers, connectors, no-fly areas, uncertainty) plus, per
layer, how many drones start there.  Origin and destination are drawn with a seeded numpy
generator from the ground nodes, and a pair is kept only if it is distinct, not drawn before, and
joined by a path over open arcs of the built airway network, so every drone is reachable.
Run ``python scripts/make_scenarios.py`` after changing a template or a data file; the output is
deterministic. It also records every scenario's size, with the data's fingerprint, in
``planner/data/scenario-sizes.json`` (what ``zsp scenarios`` lists while the data is unchanged).
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import networkx as nx
import numpy as np

from missions._files import write_atomically
from planner.catalog import SIZES_FILE, data_fingerprint
from planner.scenario import parse_scenario
from zsp.commands.scenarios import counted_sizes

SCENARIOS = Path(__file__).resolve().parent.parent / "planner" / "data" / "scenarios"
_AIRWAYS_LOW_HIGH = [{"name": "low", "altitude_m": 100.0}, {"name": "high", "altitude_m": 250.0}]
_MAIN_ROADS = {"file": "../osm/aguascalientes.osm.pbf", "highway": "main", "largest_scc": True}

#: name → (template, drones per layer, seed).
TEMPLATES: dict[str, tuple[dict, dict[str, int], int]] = {
    "simulation-1": (
        {
            "name": "Simulation 1: one airway at 100 m over the main roads of Aguascalientes (OSM)",
            "layers": [{"name": "airway", "altitude_m": 100.0}],
            "network": _MAIN_ROADS,
            "uncertainty": {"model": "random", "seed": 1},
        },
        {"airway": 10},
        101,
    ),
    "simulation-2": (
        {
            "name": "Simulation 2: airways at 100 m and 250 m over the main roads of Aguascalientes (OSM), "
            "a no-fly area in the centre and a low-altitude restriction that drones overfly on the high airway",
            "layers": _AIRWAYS_LOW_HIGH,
            "network": _MAIN_ROADS,
            "connectors": {"at": {"every": 2}, "climb_m_per_m": 1.0, "descent_m_per_m": 0.5},
            "no_fly": "../no-fly/aguascalientes-centre.geojson",
            "uncertainty": {"model": "random", "seed": 2},
        },
        {"low": 10, "high": 5},
        202,
    ),
    "city": (
        {
            "name": "City: three airways over the drivable roads of Aguascalientes (OSM, service roads left out)",
            "layers": [
                {"name": "low", "altitude_m": 100.0},
                {"name": "mid", "altitude_m": 175.0},
                {"name": "high", "altitude_m": 250.0},
            ],
            "network": {"file": "../osm/aguascalientes.osm.pbf", "highway": "drive", "largest_scc": True},
            "connectors": {"at": {"every": 4}, "climb_m_per_m": 2.0, "descent_m_per_m": 1.0},
            "uncertainty": {"model": "random", "seed": 3},
        },
        {"low": 34, "mid": 33, "high": 33},
        303,
    ),
}


def drones_for(template: dict, per_layer: dict[str, int], seed: int) -> list[dict]:
    """Seeded drone entries whose origin reaches the destination over open arcs of the network."""
    scenario = parse_scenario({**template, "drones": []}, source="template", base_dir=SCENARIOS)
    graph = scenario.network.graph
    open_graph = graph.edge_subgraph((u, v) for u, v, closed in graph.edges(data="closed") if not closed)
    rng = np.random.default_rng(seed)
    drones: list[dict] = []
    seen: set[tuple[str, str, str]] = set()
    for layer, count in per_layer.items():
        candidates = [node for node in open_graph if node[0] == layer]
        while sum(d["layer"] == layer for d in drones) < count:
            origin, destination = (candidates[i] for i in rng.choice(len(candidates), size=2, replace=False))
            key = (layer, origin[1], destination[1])
            if key in seen or not nx.has_path(open_graph, origin, destination):
                continue
            seen.add(key)
            number = len(drones) + 1
            drones.append({
                "id": f"drone-{number:03d}", "system_id": number, "origin": origin[1],
                "destination": destination[1], "layer": layer,
            })
    return drones


def main() -> None:
    for name, (template, per_layer, seed) in TEMPLATES.items():
        scenario = {**template, "drones": drones_for(template, per_layer, seed)}
        write_atomically(SCENARIOS / f"{name}.json", json.dumps(scenario, indent=2) + "\n")
        print(f"{name}: {len(scenario['drones'])} drones")
    write_sizes()


def write_sizes() -> None:
    """Record every bundled scenario's size with the fingerprint of the data it was counted from."""
    index = {"fingerprint": data_fingerprint(), "scenarios": [dataclasses.asdict(s) for s in counted_sizes()]}
    write_atomically(SCENARIOS.parent / SIZES_FILE, json.dumps(index, indent=2) + "\n")


if __name__ == "__main__":
    main()
