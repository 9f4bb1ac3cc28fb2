"""Connector rules: where drones may change layer, and what the climb or descent costs.

A scenario gives one rule instead of listing every connector::

    "connectors": {"at": "all" | {"every": k} | [ground ids], "climb_m_per_m": 2.0, "descent_m_per_m": 1.0}

Each chosen ground node gets a connector between every two adjacent layers (by altitude), one arc
up and one down.  The modal cost of the up arc is ``climb_m_per_m × Δh`` and of the down arc
``descent_m_per_m × Δh`` (metres of level flight that a metre of climb or descent is worth); the
scenario's uncertainty model fuzzifies it like any arc length, by the connector's own identity
(``("connector", node, from_layer, to_layer)``), so adding connectors changes no airway cost.
"""

from __future__ import annotations

from collections.abc import Hashable, Mapping, Sequence
from dataclasses import dataclass

import networkx as nx
import numpy as np

from planner.errors import ScenarioError
from planner.limits import RATE
from planner.airspace.network import Connector, Layer, UncertaintyModel

__all__ = ["ConnectorRule", "connector_nodes", "parse_connector_rule", "rule_connectors"]

_FIELDS = ("at", "climb_m_per_m", "descent_m_per_m")


@dataclass(frozen=True)
class ConnectorRule:
    """``at`` is ``"all"``, an ``int`` k (every k-th ground node, by id as text) or ground ids."""

    at: str | int | tuple[Hashable, ...] = "all"
    climb_m_per_m: float = 1.0
    descent_m_per_m: float = 1.0


def parse_connector_rule(value: object, source: str, where: str = "connectors") -> ConnectorRule:
    """Validate the ``connectors`` object of a scenario; errors name ``source: where.field``."""

    def error(field: str, message: str) -> ScenarioError:
        return ScenarioError(f"{source}: {where}{'.' + field if field else ''}: {message}")

    if not isinstance(value, Mapping):
        raise error("", f"expected an object, got {value!r}")
    unknown = sorted(set(value) - set(_FIELDS))
    if unknown:
        raise error(unknown[0], f"unknown field; allowed are {list(_FIELDS)}")
    rates = {}
    for field in ("climb_m_per_m", "descent_m_per_m"):
        rate = value.get(field, 1.0)
        if isinstance(rate, bool) or not isinstance(rate, (int, float)) or not RATE.admits(rate):
            raise error(field, f"expected a number within {RATE}, got {rate!r}")
        rates[field] = float(rate)
    return ConnectorRule(at=_parse_at(value.get("at", "all"), error), **rates)


def _parse_at(at: object, error) -> str | int | tuple[Hashable, ...]:
    if at == "all":
        return "all"
    if isinstance(at, Mapping):
        if set(at) != {"every"}:
            raise error("at", f"expected {{\"every\": k}}, got {at!r}")
        every = at["every"]
        if isinstance(every, bool) or not isinstance(every, int) or every < 1:
            raise error("at.every", f"expected an integer >= 1, got {every!r}")
        return every
    if isinstance(at, list) and at:
        for index, node in enumerate(at):
            if isinstance(node, bool) or not isinstance(node, (str, int)):
                raise error(f"at[{index}]", f"expected a node id (integer or string), got {node!r}")
        return tuple(at)
    raise error("at", f'expected "all", {{"every": k}} or a non-empty list of node ids, got {at!r}')


def connector_nodes(rule: ConnectorRule, ground: nx.DiGraph, source: str = "<scenario>") -> tuple[Hashable, ...]:
    """The ground nodes that get connectors: all in network order, every k-th in the order of their
    ids as text (so the choice does not depend on the order a file lists them), listed ids in the
    order given."""
    if rule.at == "all":
        return tuple(ground)
    if isinstance(rule.at, int):
        return tuple(sorted(ground, key=str)[::rule.at])
    for index, node in enumerate(rule.at):
        if node not in ground:
            raise ScenarioError(f"{source}: connectors.at[{index}]: node {node!r} not in network")
    return tuple(dict.fromkeys(rule.at))


def rule_connectors(
    rule: ConnectorRule,
    ground: nx.DiGraph,
    layers: Sequence[Layer],
    uncertainty: UncertaintyModel,
    source: str = "<scenario>",
) -> list[Connector]:
    """The connectors a rule makes: per chosen node and adjacent layer pair, one up and one down."""
    by_altitude = sorted(layers, key=lambda layer: layer.altitude_m)
    pairs = list(zip(by_altitude, by_altitude[1:]))
    nodes = connector_nodes(rule, ground, source)
    ends = []
    for node in nodes:
        for low, high in pairs:
            climb = high.altitude_m - low.altitude_m
            ends.append((node, low.name, high.name, rule.climb_m_per_m * climb))
            ends.append((node, high.name, low.name, rule.descent_m_per_m * climb))
    if not ends:
        return []
    costs = uncertainty.costs(np.array([length for *_, length in ends], dtype=float),
                              [("connector", node, tail, head) for node, tail, head, _ in ends])
    return [
        Connector(node, tail, head, cost, bidirectional=False)
        for (node, tail, head, _), cost in zip(ends, costs)
    ]
