"""Layered airway networks: node keys and attributes, layers, connectors, closures, uncertainty."""

import copy

import networkx as nx
import pytest

from planner.errors import ScenarioError
from planner.fuzzy import Triangular
from planner.airspace.network import (
    Closures, Connector, Layer, LayerArc, ProportionalSpreads, RandomSpreads, build_airway_network,
)

LAYERS = (Layer("low", 30.0), Layer("high", 60.0))


def _ground():
    ground = nx.DiGraph()
    for gid, lat in (("a", 52.0), ("b", 52.001), ("c", 52.002)):
        ground.add_node(gid, lat=lat, lon=21.0)
    for u, v in (("a", "b"), ("b", "a"), ("b", "c")):
        ends = ((ground.nodes[u]["lat"], 21.0), (ground.nodes[v]["lat"], 21.0))
        ground.add_edge(u, v, length_m=100.0, geometry=ends)
    ground.edges["b", "c"]["cost"] = Triangular(120, 10, 20)
    return ground


def test_every_layer_carries_the_ground_network_with_the_contract_attributes():
    network = build_airway_network(_ground(), LAYERS)
    assert network.layers == LAYERS and network.altitude("high") == 60.0
    assert list(network.graph.nodes)[:3] == [("low", "a"), ("low", "b"), ("low", "c")]
    assert network.graph.nodes["high", "b"] == {"lat": 52.001, "lon": 21.0, "layer": "high", "ground_id": "b",
                                                 "closed": False}
    arc = network.graph.edges[("high", "b"), ("high", "c")]
    assert arc == {"cost": Triangular(120, 10, 20), "kind": "airway", "closed": False,
                   "geometry": ((52.001, 21.0), (52.002, 21.0))}
    assert network.graph.number_of_edges() == 6
    with pytest.raises(ScenarioError, match="unknown layer 'mid'"):
        network.altitude("mid")


def test_connectors_join_the_same_ground_node_on_two_layers():
    one_way = Connector("b", "low", "high", Triangular(30, 5, 10), bidirectional=False)
    network = build_airway_network(_ground(), LAYERS, connectors=[one_way, Connector("c", "low", "high",
                                                                                      Triangular(30, 5, 10))])
    up = network.graph.edges[("low", "b"), ("high", "b")]
    assert up == {"cost": Triangular(30, 5, 10), "kind": "connector", "closed": False,
                  "geometry": ((52.001, 21.0), (52.001, 21.0))}
    assert not network.graph.has_edge(("high", "b"), ("low", "b"))
    assert network.graph.has_edge(("high", "c"), ("low", "c"))
    with pytest.raises(ScenarioError, match=r"no node \('low', 'z'\)"):
        build_airway_network(_ground(), LAYERS, connectors=[Connector("z", "low", "high", Triangular(1))])


def test_layer_arcs_replace_the_every_layer_arc_on_their_layer():
    extra = LayerArc("high", "a", "b", 100.0, ((52.0, 21.0), (52.001, 21.0)), Triangular(500))
    network = build_airway_network(_ground(), LAYERS, layer_arcs=[extra])
    assert network.graph.edges[("high", "a"), ("high", "b")]["cost"] == Triangular(500)
    assert network.graph.edges[("low", "a"), ("low", "b")]["cost"] != Triangular(500)


def test_closures_mark_nodes_arcs_and_the_arcs_touching_closed_nodes():
    closures = Closures(nodes=frozenset({("high", "c")}), arcs=frozenset({(None, "a", "b")}))
    network = build_airway_network(_ground(), LAYERS, closures=closures,
                                   connectors=[Connector("c", "low", "high", Triangular(1))])
    graph = network.graph
    assert graph.nodes["high", "c"]["closed"] and not graph.nodes["low", "c"]["closed"]
    assert graph.edges[("low", "a"), ("low", "b")]["closed"] and graph.edges[("high", "a"), ("high", "b")]["closed"]
    assert not graph.edges[("low", "b"), ("low", "a")]["closed"]
    assert graph.edges[("high", "b"), ("high", "c")]["closed"]                 # its head is closed
    assert graph.edges[("low", "c"), ("high", "c")]["closed"]                  # connector into a closed node
    assert not graph.edges[("low", "b"), ("low", "c")]["closed"]


def _drawn(network):
    return [d["cost"] for _, _, d in network.graph.edges(data=True)]


def test_random_spreads_are_seeded_and_within_their_ranges():
    model = RandomSpreads(seed=7, alpha=(0.0, 0.3), beta=(0.1, 0.6))
    first, again = (build_airway_network(_ground(), LAYERS, uncertainty=model) for _ in range(2))
    assert _drawn(first) == _drawn(again)
    other = build_airway_network(_ground(), LAYERS, uncertainty=RandomSpreads(seed=8))
    assert _drawn(first) != _drawn(other)
    drawn = [c for c in _drawn(first) if c != Triangular(120, 10, 20)]
    assert len(drawn) == 4 and len(set(drawn)) == 4                          # every arc of every layer draws
    assert all(c.m == 100 and 0 <= c.alpha <= 30 and 10 <= c.beta <= 60 for c in drawn)


def test_proportional_spreads():
    network = build_airway_network(_ground(), LAYERS, uncertainty=ProportionalSpreads(alpha=0.1, beta=0.25))
    assert network.graph.edges[("low", "a"), ("low", "b")]["cost"] == Triangular(100, 10, 25)
    assert network.graph.edges[("high", "b"), ("high", "c")]["cost"] == Triangular(120, 10, 20)   # given cost kept


def test_duplicate_layer_names_are_refused():
    with pytest.raises(ScenarioError, match="layer names must be unique"):
        build_airway_network(_ground(), (Layer("low", 30), Layer("low", 60)))


def test_building_does_not_touch_the_ground_network():
    ground = _ground()
    before = copy.deepcopy(ground)
    build_airway_network(ground, LAYERS)
    assert nx.utils.graphs_equal(ground, before)


def test_derived_values_are_built_once_per_key():
    network = build_airway_network(_ground(), LAYERS)
    built = []
    first = network.derived(("arrays", "cost"), lambda: built.append(1) or object())
    assert network.derived(("arrays", "cost"), lambda: built.append(2) or object()) is first
    assert network.derived(("arrays", "other"), lambda: built.append(3) or object()) is not first
    assert built == [1, 3]
