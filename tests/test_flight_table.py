"""The array flight model equals the leg-by-leg one; energy routing finds the least-energy path."""

from __future__ import annotations

import dataclasses
import itertools

import networkx as nx
import numpy as np
import pytest

from planner.search.arrays import arc_arrays
from planner.flight.aircraft import IRIS_PLUS, M210
from planner.errors import FlightModelError
from planner.flight.model import Wind, leg_times, route_flight
from planner.flight.table import annotate_routes, arc_flights, energy_routes, route_leg_times
from planner.fuzzy import Triangular
from planner.airspace.legs import route_legs
from planner.planning import plan
from zsp.scenario import load_scenario

WINDS = [
    None,
    {"low": Wind(Triangular(4.0, 2.0, 3.0)), "high": Wind(Triangular(7.0, 3.0, 3.0), Triangular(250.0, 20.0, 20.0))},
]


@pytest.fixture(scope="module")
def simulation2():
    scenario = load_scenario("simulation-2").airspace
    return scenario, plan(scenario, algorithms=("dijkstra", "pareto"))


def close(a, b):
    return a.corners == pytest.approx(b.corners, rel=1e-9, abs=1e-9)


@pytest.mark.parametrize("winds", WINDS)
@pytest.mark.parametrize("aircraft", [IRIS_PLUS, M210])
def test_annotate_equals_route_flight(simulation2, winds, aircraft):
    scenario, plans = simulation2
    routes = [route for p in plans if not p.error for route in (p.dijkstra, *p.pareto)]
    assert len(routes) > 15
    for route, estimate in zip(routes, annotate_routes(scenario.network, routes, aircraft, winds)):
        expected = route_flight(scenario.network, route, aircraft, winds=winds)
        assert close(estimate.duration_s, expected.duration_s)
        assert close(estimate.energy_wh, expected.energy_wh)
        assert estimate.capacity_wh == aircraft.usable_wh


def test_vectorised_possibility_and_necessity_match_the_scalar_ones(simulation2):
    scenario, plans = simulation2
    routes = [p.dijkstra for p in plans if not p.error]
    typical = float(np.median(annotate_routes(scenario.network, routes, IRIS_PLUS, WINDS[1]).energies[:, 1]))
    aircraft = dataclasses.replace(IRIS_PLUS, battery_wh=typical, reserve_fraction=0.0)   # a battery that may not do
    flights = annotate_routes(scenario.network, routes, aircraft, WINDS[1])
    poss, nec = flights.possibility(), flights.necessity()
    assert np.count_nonzero((0 < poss) & (poss < 1)) + np.count_nonzero((0 < nec) & (nec < 1)) > 0
    assert np.count_nonzero(nec == 0) and np.count_nonzero(poss == 1)
    for i, flight in enumerate(flights):
        assert poss[i] == pytest.approx(flight.possibility) and nec[i] == pytest.approx(flight.necessity)


def test_the_table_is_cached_per_aircraft_and_wind(simulation2):
    network = simulation2[0].network
    assert arc_flights(network, IRIS_PLUS) is arc_flights(network, IRIS_PLUS, {})
    assert arc_flights(network, IRIS_PLUS) is not arc_flights(network, M210)


def test_a_route_into_a_wind_too_strong_gets_its_error(simulation2):
    scenario, plans = simulation2
    route = next(p.dijkstra for p in plans if not p.error)
    gale = {route.nodes[0][0]: Wind(Triangular(19.0, 0.0, 3.0))}
    [result] = annotate_routes(scenario.network, [route], IRIS_PLUS, gale)
    assert isinstance(result, FlightModelError)
    assert "wind up to 22 m/s is not below its maximum airspeed 20 m/s" in str(result)
    with pytest.raises(FlightModelError, match="wind up to 22 m/s"):
        route_flight(scenario.network, route, IRIS_PLUS, winds=gale)


def test_energy_routes_minimise_energy_gmir_against_networkx(simulation2):
    scenario, plans = simulation2
    network = scenario.network
    winds = {"low": Wind(Triangular(9.0, 3.0, 3.0), Triangular(90.0, 10.0, 10.0))}
    aircraft = dataclasses.replace(M210, payload_kg=1.0)
    table = arc_flights(network, aircraft, winds)
    gmir = dict(zip(map(tuple, _arc_pairs(network)), table.energy_gmir().tolist()))
    graph = nx.DiGraph()
    graph.add_weighted_edges_from((u, v, w) for (u, v), w in gmir.items())
    for p in itertools.islice((p for p in plans if not p.error), 8):
        source, target = p.dijkstra.nodes[0], p.dijkstra.nodes[-1]
        route = energy_routes(network, source, [target], aircraft, winds)[target]
        best = nx.dijkstra_path_length(graph, source, target)
        assert sum(gmir[a] for a in route.arcs) == pytest.approx(best, rel=1e-9)
        assert close(route.cost, route_legs_cost(network, route))
        mine = annotate_routes(network, [route], aircraft, winds)[0].energy_wh.gmir
        theirs = annotate_routes(network, [p.dijkstra], aircraft, winds)[0].energy_wh.gmir
        assert mine <= theirs + 1e-9


def route_legs_cost(network, route):
    costs = [leg.cost for leg in route_legs(network, route) if leg.cost is not None]
    total = costs[0]
    for cost in costs[1:]:
        total = total + cost
    return total


def _arc_pairs(network):
    arrays = arc_arrays(network)
    return [(arrays.nodes[t], arrays.nodes[h]) for t, h in zip(arrays.tails.tolist(), arrays.heads.tolist())]


@pytest.mark.parametrize("winds", WINDS)
def test_route_leg_times_equal_leg_times(simulation2, winds):
    scenario, plans = simulation2
    routes = [p.dijkstra for p in plans if not p.error]
    departures = [60.0 * i for i in range(len(routes))]
    batched = route_leg_times(scenario.network, routes, M210, winds, departure_s=departures)
    for route, departure, (entries, exits) in zip(routes, departures, batched):
        times = leg_times(scenario.network, route, M210, departure_s=departure, winds=winds)
        assert entries.shape == exits.shape == (len(times), 4)
        for time, entry, leave in zip(times, entries, exits):
            assert tuple(entry) == pytest.approx(time.entry.corners, rel=1e-9)
            assert tuple(leave) == pytest.approx(time.exit.corners, rel=1e-9)
