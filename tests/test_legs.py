"""planner.airspace.legs: a route as its 3-D segments, checked on a fixed walk, random walks and a real scenario."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from pyproj import Geod

from _mission_fixtures import network_from_walk, random_routes
from planner.errors import RoutingError
from planner.airspace.legs import Leg, LegBuilder, LegKind, route_legs
from zsp.scenario import load_scenario

GEOD = Geod(ellps="WGS84")
# East 300 m on L0 with a bend, climb to L1 (60.5 m), north 200 m.
WALK = [("airway", (300.0, 0.0), [(0.5, 0.0, 40.0)]), ("connector", 1), ("airway", (0.0, 200.0), [])]


def geodesic(track) -> float:
    lats, lons = zip(*track)
    return GEOD.line_length(lons, lats)


def test_a_walk_is_takeoff_airway_connector_airway_landing():
    network, route = network_from_walk(WALK)
    legs = route_legs(network, route)
    assert [leg.kind for leg in legs] == [LegKind.TAKEOFF, LegKind.AIRWAY, LegKind.CONNECTOR, LegKind.AIRWAY,
                                          LegKind.LANDING]
    takeoff, east, climb, north, landing = legs
    start, end = route.nodes[0], route.nodes[-1]
    assert (takeoff.tail, takeoff.head) == (start, start) and (landing.tail, landing.head) == (end, end)
    assert [(leg.altitude_from_m, leg.altitude_to_m) for leg in legs] == [
        (0.0, 30.0), (30.0, 30.0), (30.0, 60.5), (60.5, 60.5), (60.5, 0.0)]
    assert [leg.vertical_m for leg in legs] == [30.0, 0.0, 30.5, 0.0, 60.5]
    assert (landing.floor_m, landing.ceiling_m) == (0.0, 60.5)
    for leg in (takeoff, climb, landing):
        assert leg.horizontal_m == 0.0 and len(leg.track) == 2 and leg.track[0] == leg.track[1]
    assert len(east.track) == 3 and east.horizontal_m == pytest.approx(geodesic(east.track), abs=1e-6)
    assert east.horizontal_m == pytest.approx(2 * (150**2 + 40**2) ** 0.5, rel=1e-2)  # the bend
    assert north.horizontal_m == pytest.approx(200.0, rel=1e-2)
    assert takeoff.cost is None and landing.cost is None
    assert east.cost == network.graph.edges[route.nodes[0], route.nodes[1]]["cost"]


def test_without_columns_and_from_a_bare_node_sequence():
    network, route = network_from_walk(WALK)
    assert route_legs(network, route.nodes) == route_legs(network, route)
    inner = route_legs(network, route, takeoff=False, landing=False)
    assert inner == route_legs(network, route)[1:-1]
    single = route_legs(network, route.nodes[:1])
    assert [leg.kind for leg in single] == [LegKind.TAKEOFF, LegKind.LANDING]
    assert route_legs(network, route.nodes[:1], takeoff=False, landing=False) == ()


@pytest.mark.parametrize("nodes, message", [
    ((), "has no nodes"),
    ((("L2", 99),), "not in the airway network"),
])
def test_routes_that_do_not_fit_are_refused(nodes, message):
    network, _ = network_from_walk(WALK)
    with pytest.raises(RoutingError, match=message):
        route_legs(network, nodes)


def test_missing_closed_and_bad_arcs_are_refused():
    network, route = network_from_walk(WALK)
    with pytest.raises(RoutingError, match="no arc"):
        route_legs(network, (route.nodes[0], route.nodes[2]))
    edge = network.graph.edges[route.nodes[0], route.nodes[1]]
    edge["closed"] = True
    with pytest.raises(RoutingError, match="is closed"):
        route_legs(network, route)
    edge["closed"] = False
    edge["geometry"] = ((0.0, 0.0), (95.0, 0.0))
    with pytest.raises(RoutingError, match=r"geometry point \(95.0, 0.0\)"):
        route_legs(network, route)
    edge["geometry"] = None  # no street geometry: the straight line between the nodes
    assert route_legs(network, route)[1].track == (
        tuple(network.graph.nodes[route.nodes[0]][k] for k in ("lat", "lon")),
        tuple(network.graph.nodes[route.nodes[1]][k] for k in ("lat", "lon")))


@settings(max_examples=60, deadline=None)
@given(random_routes())
def test_legs_join_up_in_3d_and_measure_their_tracks(network_route):
    network, route = network_route
    legs = route_legs(network, route)
    assert all(isinstance(leg, Leg) for leg in legs)
    assert legs[0].kind is LegKind.TAKEOFF and legs[-1].kind is LegKind.LANDING
    assert legs[0].altitude_from_m == 0.0 and legs[-1].altitude_to_m == 0.0
    assert [leg.head for leg in legs[:-1]] == list(route.nodes)
    for before, after in zip(legs, legs[1:]):
        assert before.track[-1] == after.track[0]  # no jump on the ground
        assert before.altitude_to_m == after.altitude_from_m  # nor in the air
    for leg in legs:
        assert leg.horizontal_m == pytest.approx(geodesic(leg.track), abs=1e-6)
        if leg.kind in (LegKind.AIRWAY,):
            assert leg.altitude_from_m == leg.altitude_to_m == network.altitude(leg.tail[0])
        else:
            assert leg.horizontal_m == 0.0 and leg.track[0] == leg.track[-1]


def test_a_planned_scenario_route():
    from planner import plan

    scenario = load_scenario("city").airspace
    drone_plan = plan(scenario)[0]
    legs = route_legs(scenario.network, drone_plan.dijkstra)
    arcs = legs[1:-1]
    assert [(leg.tail, leg.head) for leg in arcs] == drone_plan.dijkstra.arcs
    assert sum(leg.cost.m for leg in arcs) == pytest.approx(drone_plan.dijkstra.cost.m)
    graph = scenario.network.graph
    assert all(leg.kind.value == graph.edges[leg.tail, leg.head]["kind"] for leg in arcs)


def test_the_leg_builder_gives_the_legs_of_route_legs_and_shares_them():
    network, route = network_from_walk(WALK)
    build = LegBuilder(network)
    assert build(route) == route_legs(network, route)
    assert build(route.nodes[1:], takeoff=False) == route_legs(network, route.nodes[1:], takeoff=False)
    assert build(route.nodes[:1]) == route_legs(network, route.nodes[:1])
    assert build(route)[1] is build(route.nodes[:2])[1]
    with pytest.raises(RoutingError, match="has no nodes"):
        build(())
    arcs = list(zip(route.nodes, route.nodes[1:]))
    together = LegBuilder(network).arcs(arcs)                        # built together: the same legs
    assert together == [route_legs(network, arc, takeoff=False, landing=False)[0] for arc in arcs]
    assert build.arcs(arcs[:1])[0] is build(route)[1]
    with pytest.raises(RoutingError, match="no arc"):
        LegBuilder(network).arcs([arcs[0], (route.nodes[0], route.nodes[-1])])
    with pytest.raises(RoutingError, match="no arc"):
        build((route.nodes[0], route.nodes[-1]))


def test_a_whole_city_s_arcs_built_together_are_the_legs_of_route_legs():
    network = load_scenario("city").airspace.network
    arcs = list(network.graph.edges)
    assert LegBuilder(network).arcs(arcs) == [route_legs(network, arc, takeoff=False, landing=False)[0] for arc in arcs]
