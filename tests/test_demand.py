"""The demand generator: seeded, far-apart ends joined by a path, Poisson departures in the window."""

from __future__ import annotations

import networkx as nx
import numpy as np
import pytest
from pyproj import Geod

from _deconflict_fixtures import grid_scenario
from planner.demand import generate_demand
from planner.errors import ScenarioError


@pytest.fixture(scope="module")
def network():
    return grid_scenario(4, 4, spacing_deg=0.004).network


def test_the_same_seed_gives_the_same_demand_and_another_seed_another(network):
    a = generate_demand(network, 50, 600, seed=4, min_distance_m=500)
    assert a == generate_demand(network, 50, 600, seed=4, min_distance_m=500)
    assert a != generate_demand(network, 50, 600, seed=5, min_distance_m=500)


def test_ends_are_far_apart_reachable_and_departures_fill_the_window(network):
    flights = generate_demand(network, 200, 900, seed=1, min_distance_m=800, max_delay_s=120)
    geod, graph = Geod(ellps="WGS84"), network.graph
    for f in flights:
        a, b = graph.nodes[(f.layer, f.origin)], graph.nodes[(f.layer, f.destination)]
        assert geod.inv(a["lon"], a["lat"], b["lon"], b["lat"])[2] >= 800
        assert nx.has_path(graph, (f.layer, f.origin), (f.layer, f.destination))
        assert f.latest_s == pytest.approx(f.earliest_s + 120)
    times = np.array([f.earliest_s for f in flights])
    assert (np.diff(times) >= 0).all() and 0 <= times.min() and times.max() <= 900
    # A Poisson process given its count is uniform on the window: each third gets about a third.
    thirds = np.histogram(times, bins=3, range=(0, 900))[0]
    assert (thirds > 40).all()
    assert {f.priority for f in flights} <= {"emergency", "medical", "delivery"}
    assert sum(f.priority == "delivery" for f in flights) > 150


@pytest.mark.parametrize("options, message", [
    ({"n": 0}, "flights"), ({"window_s": 0}, "window"), ({"min_distance_m": 1e7}, "lower min_distance_m"),
    ({"layer": "nope"}, "nope"), ({"classes": {"a": -1}}, "shares"),
    ({"n": 100_001}, "at most 100,000"), ({"window_s": 30 * 86400.0}, "within 30 days"),
    ({"window_s": 60.0, "max_delay_s": 30 * 86400.0}, "within 30 days"),
])
def test_bad_demand_options_are_named(network, options, message):
    arguments = {"n": 5, "window_s": 60} | options
    with pytest.raises(ScenarioError, match=message):
        generate_demand(network, **arguments)


def test_a_distance_no_two_ends_reach_says_the_farthest_they_do(network):
    """A small city is narrower than the default 1000 m: the refusal gives the distance to ask for instead."""
    geod, graph = Geod(ellps="WGS84"), network.graph
    ends = [d for node, d in graph.nodes(data=True) if node[0] == network.layers[0].name]
    farthest = max(geod.inv(a["lon"], a["lat"], b["lon"], b["lat"])[2] for a in ends for b in ends)
    with pytest.raises(ScenarioError, match=rf"\(the farthest two are {farthest:.0f} m apart\); lower min_distance_m"):
        generate_demand(network, 5, 60, min_distance_m=farthest + 1)
