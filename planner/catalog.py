"""The bundled scenarios: real street networks from OpenStreetMap shipped as package data.

``scenario_path(name)`` finds a bundled scenario file (``zsp plan simulation-2`` uses it) and
``scenario_sizes()`` loads each to report its size for ``zsp scenarios``.
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from planner.errors import ScenarioError

__all__ = ["ScenarioSize", "scenario_names", "scenario_path", "scenario_size", "scenario_sizes"]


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


def _directory() -> Path:
    return Path(str(resources.files("planner") / "data" / "scenarios"))


def scenario_names() -> tuple[str, ...]:
    """The names of the bundled scenarios, sorted."""
    return tuple(sorted(path.stem for path in _directory().glob("*.json")))


def scenario_path(name: str) -> Path:
    """The file of the bundled scenario ``name``.

    Raises
    ------
    ScenarioError : if there is no such bundled scenario (the message lists the ones there are).
    """
    path = _directory() / f"{name}.json"
    if not path.is_file():
        raise ScenarioError(
            f"{name}: no such scenario file or bundled scenario; bundled are {', '.join(scenario_names())}"
        )
    return path


def scenario_size(name: str) -> ScenarioSize:
    """Load the bundled scenario ``name`` and count what it holds."""
    from planner.scenario import load_scenario  # lazily: planner.scenario imports this module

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


def scenario_sizes() -> list[ScenarioSize]:
    """:func:`scenario_size` of every bundled scenario, by name."""
    return [scenario_size(name) for name in scenario_names()]
