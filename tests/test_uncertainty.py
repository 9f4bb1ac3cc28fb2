"""Fuzzy costs do not depend on file format or order: the uncertainty is seeded per arc identity."""

from __future__ import annotations

import json
import random

import numpy as np
import pytest

from planner.search.dijkstra import fuzzy_dijkstra_routes
from planner.airspace.network import Layer, ProportionalSpreads, RandomSpreads, arc_uniforms, build_airway_network
from planner.scenario import parse_scenario
from zsp.scenario import VEHICLE_FIELDS, load_scenario
from planner.catalog import scenario_path
from planner.airspace.streets import read_geojson, read_streets, to_geojson

CITY = scenario_path("city")


def test_uniforms_depend_on_the_seed_and_the_key_only():
    keys = [("airway", "low", str(i), str(i + 1)) for i in range(2000)]
    u = arc_uniforms(3, keys)
    assert u.shape == (2000, 2) and ((0 <= u) & (u < 1)).all()
    assert np.abs(u.mean(axis=0) - 0.5).max() < 0.03 and abs(np.corrcoef(u.T)[0, 1]) < 0.06
    shuffled = keys[::-1]
    assert (arc_uniforms(3, shuffled)[::-1] == u).all()
    assert not (arc_uniforms(4, keys) == u).any()
    assert (arc_uniforms(3, [("airway", "low", 7, 8)]) == arc_uniforms(3, [("airway", "low", "7", "8")])).all()


def _ground_from_geojson(collection: dict, seed: int):
    features = list(collection["features"])
    random.Random(seed).shuffle(features)
    return read_geojson({"type": "FeatureCollection", "features": features}).graph


def test_one_network_in_any_format_and_order_gets_the_same_costs():
    data = json.loads(CITY.read_text())
    osm = read_streets(CITY.parent / data["network"]["file"], highway="main", largest_scc=True).graph
    collection = to_geojson(osm)
    layers = [Layer("low", 100.0), Layer("high", 200.0)]
    model = RandomSpreads(seed=11)
    networks = [build_airway_network(ground, layers, uncertainty=model)
                for ground in (osm, _ground_from_geojson(collection, 1), _ground_from_geojson(collection, 2))]
    reference = networks[0].graph
    for network in networks[1:]:
        graph = network.graph
        assert set(graph.edges) == set(reference.edges)
        for u, v, cost in graph.edges(data="cost"):
            expected = reference.edges[u, v]["cost"]
            assert (cost.m, cost.alpha, cost.beta) == pytest.approx((expected.m, expected.alpha, expected.beta),
                                                                    rel=1e-9)
        # Every Dijkstra route the same (issue 11, point 7: 55 of 198 changed before).
        sources = sorted(n for n in reference if n[0] == "low")[:3]
        for source in sources:
            targets = sorted(n for n in reference if n[0] == "high")[:40]
            before = fuzzy_dijkstra_routes(networks[0], source, targets)
            after = fuzzy_dijkstra_routes(network, source, targets)
            assert {t: r.nodes if r else None for t, r in before.items()} == \
                   {t: r.nodes if r else None for t, r in after.items()}


def test_a_scenario_through_the_geojson_round_trip_plans_the_same(tmp_path):
    data = json.loads(CITY.read_text())
    scenario = load_scenario(CITY)
    ground_path = tmp_path / "streets.geojson"
    osm = read_streets(CITY.parent / data["network"]["file"], highway=data["network"]["highway"],
                       largest_scc=True).graph
    collection = to_geojson(osm)
    collection["features"].reverse()
    ground_path.write_text(json.dumps(collection))
    data["network"] = {"file": str(ground_path)}
    again = parse_scenario(data, source="round-trip", base_dir=CITY.parent,
                           other_fields={"": {"mission"}, "drones": VEHICLE_FIELDS})
    for u, v, cost in scenario.network.graph.edges(data="cost"):
        other = again.network.graph.edges[u, v]["cost"]
        assert (other.m, other.alpha, other.beta) == pytest.approx((cost.m, cost.alpha, cost.beta), rel=1e-9)


def test_proportional_spreads_draw_nothing():
    model = ProportionalSpreads(alpha=0.1, beta=0.2)
    costs = model.costs(np.array([10.0, 20.0]), [("airway", "a", 1, 2), ("airway", "a", 2, 1)])
    assert [(c.m, c.alpha, c.beta) for c in costs] == [(10.0, 1.0, 2.0), (20.0, 2.0, 4.0)]
