"""Connector rules: where they go, what climbing and descending cost, how they are fuzzified."""

from __future__ import annotations

from pathlib import Path

import networkx as nx
import pytest

from planner.airspace.connectors import ConnectorRule, connector_nodes, parse_connector_rule, rule_connectors
from planner.errors import ScenarioError
from planner.fuzzy import Triangular
from planner.airspace.network import Layer, ProportionalSpreads, RandomSpreads
from planner.scenario import parse_scenario

BUNDLED = Path(__file__).parent.parent / "planner" / "data" / "osm" / "aguascalientes.osm.pbf"
LAYERS = (Layer("mid", 175.0), Layer("low", 100.0), Layer("high", 250.0))   # not in altitude order


def _ground(n: int = 7) -> nx.DiGraph:
    ground = nx.DiGraph()
    for i in range(n):
        ground.add_node(f"g{i}", lat=0.0, lon=0.001 * i)
    for i in range(n - 1):
        geometry = ((0.0, 0.001 * i), (0.0, 0.001 * (i + 1)))
        ground.add_edge(f"g{i}", f"g{i + 1}", length_m=111.0, geometry=geometry)
    return ground


@pytest.mark.parametrize(
    ("at", "nodes"),
    [("all", ["g0", "g1", "g2", "g3", "g4", "g5", "g6"]), (3, ["g0", "g3", "g6"]), (10, ["g0"]),
     (("g5", "g1", "g5"), ["g5", "g1"])],
)
def test_connector_nodes(at, nodes):
    assert list(connector_nodes(ConnectorRule(at=at), _ground())) == nodes


def test_costs_follow_climb_and_descent_rates_between_adjacent_layers():
    rule = ConnectorRule(at=("g2",), climb_m_per_m=2.0, descent_m_per_m=0.5)
    connectors = rule_connectors(rule, _ground(), LAYERS, ProportionalSpreads(alpha=0.1, beta=0.2))
    found = {(c.from_layer, c.to_layer): c.cost for c in connectors}
    assert all(c.node == "g2" and not c.bidirectional for c in connectors)
    assert found == {
        ("low", "mid"): Triangular(150.0, 15.0, 30.0), ("mid", "low"): Triangular(37.5, 3.75, 7.5),
        ("mid", "high"): Triangular(150.0, 15.0, 30.0), ("high", "mid"): Triangular(37.5, 3.75, 7.5),
    }


def test_random_spreads_are_seeded_and_leave_airway_costs_alone():
    base = {"name": "t", "layers": [{"name": "low", "altitude_m": 100}, {"name": "high", "altitude_m": 250}],
            "network": {"file": str(BUNDLED), "largest_scc": True},
            "uncertainty": {"model": "random", "seed": 7}, "drones": []}
    rule = {"at": {"every": 2}, "climb_m_per_m": 3.0}
    first = parse_scenario({**base, "connectors": rule}, source="t.json").network.graph
    again = parse_scenario({**base, "connectors": rule}, source="t.json").network.graph
    without = parse_scenario(base, source="t.json").network.graph
    connector = {(u, v): d["cost"] for u, v, d in first.edges(data=True) if d["kind"] == "connector"}
    assert connector == {(u, v): d["cost"] for u, v, d in again.edges(data=True) if d["kind"] == "connector"}
    assert len(connector) == 2 * 35 and len({c.alpha for c in connector.values()}) > 1
    assert all(c.m == (450.0 if u[0] == "low" else 150.0) for (u, _), c in connector.items())
    airway = {(u, v): d["cost"] for u, v, d in first.edges(data=True) if d["kind"] == "airway"}
    assert airway == {(u, v): d["cost"] for u, v, d in without.edges(data=True)}


def test_a_route_that_changes_layer_pays_the_connector():
    scenario = parse_scenario({
        "name": "t", "layers": [{"name": "low", "altitude_m": 100}, {"name": "high", "altitude_m": 150}],
        "network": {"nodes": [{"id": "a", "lat": 0, "lon": 0}, {"id": "b", "lat": 0, "lon": 0.001}],
                    "arcs": [{"from": "a", "to": "b", "cost": [100, 0, 0]}]},
        "connectors": {"at": ["a"], "climb_m_per_m": 2, "descent_m_per_m": 1},
        "uncertainty": {"model": "proportional", "alpha": 0, "beta": 0}, "drones": [],
    }, source="t.json")
    graph = scenario.network.graph
    assert graph.edges[("low", "a"), ("high", "a")]["cost"] == Triangular(100.0, 0.0, 0.0)
    assert graph.edges[("high", "a"), ("low", "a")]["cost"] == Triangular(50.0, 0.0, 0.0)
    assert not graph.has_edge(("low", "b"), ("high", "b"))


def test_one_layer_has_no_connectors():
    assert rule_connectors(ConnectorRule(), _ground(), LAYERS[:1], RandomSpreads()) == []


@pytest.mark.parametrize(
    ("value", "message"),
    [
        ([], "connectors: expected an object"),
        ({"at": "some"}, r'connectors.at: expected "all", {"every": k} or a non-empty list'),
        ({"at": []}, "connectors.at: expected"),
        ({"at": {"every": 0}}, r"connectors.at.every: expected an integer >= 1, got 0"),
        ({"at": {"every": True}}, r"connectors.at.every: expected an integer >= 1, got True"),
        ({"at": {"each": 2}}, r"connectors.at: expected {\"every\": k}"),
        ({"at": ["g1", 2.5]}, r"connectors.at\[1\]: expected a node id"),
        ({"climb_m_per_m": -1}, r"connectors.climb_m_per_m: expected a number within \[0, 1000\] m per m, got -1"),
        ({"descent_m_per_m": "1"}, r"connectors.descent_m_per_m: expected a number within \[0, 1000\] m per m"),
        ({"climb": 1}, r"connectors.climb: unknown field"),
    ],
)
def test_bad_rules_name_the_field(value, message):
    with pytest.raises(ScenarioError, match=f"^s.json: {message}"):
        parse_connector_rule(value, "s.json")


def test_a_listed_node_must_exist():
    with pytest.raises(ScenarioError, match=r"s.json: connectors.at\[1\]: node 'zz' not in network"):
        connector_nodes(ConnectorRule(at=("g1", "zz")), _ground(), "s.json")
