"""``zsp scenarios``: list the bundled scenarios with their sizes."""

from __future__ import annotations

import argparse
import dataclasses
import json
from dataclasses import dataclass

from rich.table import Table

from planner.catalog import recorded_sizes, scenario_names, scenario_path
from zsp import console


@dataclass(frozen=True)
class ScenarioSize:
    """What a scenario holds: its layers, airway nodes and arcs (closed ones counted apart), drones."""

    name: str
    title: str
    layers: int
    nodes: int
    airway_arcs: int
    connector_arcs: int
    closed_arcs: int
    drones: int


def scenario_size(name: str) -> ScenarioSize:
    """Load the bundled scenario ``name`` and count what it holds."""
    from zsp.scenario import load_scenario  # builds the network: only when the recorded sizes are stale

    scenario = load_scenario(scenario_path(name))
    graph = scenario.network.graph
    kinds = [kind for _, _, kind in graph.edges(data="kind")]
    return ScenarioSize(
        name=name,
        title=scenario.name,
        layers=len(scenario.network.layers),
        nodes=graph.number_of_nodes(),
        airway_arcs=kinds.count("airway"),
        connector_arcs=kinds.count("connector"),
        closed_arcs=sum(1 for _, _, closed in graph.edges(data="closed") if closed),
        drones=len(scenario.drones),
    )


def counted_sizes() -> list[ScenarioSize]:
    """:func:`scenario_size` of every bundled scenario, by name."""
    return [scenario_size(name) for name in scenario_names()]


def scenario_sizes() -> list[ScenarioSize]:
    """The sizes of every bundled scenario, by name: as recorded (:func:`planner.catalog.recorded_sizes`)
    while the bundled data is unchanged since, else counted again."""
    recorded = recorded_sizes()
    if recorded is not None:
        try:
            return [ScenarioSize(**size) for size in recorded]
        except TypeError:  # an index of other fields: count instead
            pass
    return counted_sizes()


def run(args: argparse.Namespace) -> int:
    sizes = scenario_sizes()
    if args.json:
        print(json.dumps([dataclasses.asdict(size) for size in sizes]))
        return console.EXIT_OK
    table = Table(title="bundled scenarios (street data © OpenStreetMap contributors, ODbL)", title_justify="left")
    for column in ("name", "layers", "nodes", "airway arcs", "connectors", "closed", "drones"):
        table.add_column(column, justify="left" if column == "name" else "right", no_wrap=True)
    for size in sizes:
        table.add_row(size.name, *(str(n) for n in (size.layers, size.nodes, size.airway_arcs, size.connector_arcs,
                                                   size.closed_arcs, size.drones)))
    out = console.stdout()
    console.print_table(table, out)
    for size in sizes:
        out.print(f"[bold]{size.name}[/bold]: {size.title}", highlight=False)
    return console.EXIT_OK
