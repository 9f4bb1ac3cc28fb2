"""Altitudes that mean the same for everyone: AMSL layers, columns from the ground, per-layer speeds."""

from __future__ import annotations

import networkx as nx
import pytest

from missions.build import route_to_mission
from missions.items import Command, Frame
from planner.flight.aircraft import IRIS_PLUS
from planner.errors import ScenarioError
from planner.flight.model import route_flight
from planner.flight.table import annotate_routes
from planner.airspace.legs import LegKind, route_legs
from planner.airspace.network import Connector, Layer, build_airway_network
from planner.fuzzy import Triangular
from planner.search.routes import route_from_nodes
from missions.settings import MissionSettings

LAYERS = (Layer("low", 1950.0), Layer("high", 2000.0))      # metres AMSL, over a city at ~1880 m
ELEVATIONS = {"hill": 1910.0, "valley": 1870.0, "mid": 1890.0}


def ground_network(elevations=ELEVATIONS):
    ground = nx.DiGraph()
    for i, (gid, elevation) in enumerate(elevations.items()):
        ground.add_node(gid, lat=21.88 + 0.002 * i, lon=-102.29, **({} if elevation is None else
                                                                  {"elevation_m": elevation}))
    for u, v in (("hill", "mid"), ("valley", "mid"), ("mid", "hill"), ("mid", "valley")):
        a, b = ground.nodes[u], ground.nodes[v]
        ground.add_edge(u, v, length_m=222.0, geometry=((a["lat"], a["lon"]), (b["lat"], b["lon"])),
                        cost=Triangular(222.0, 10.0, 20.0))
    return ground


def amsl_network(**kwargs):
    return build_airway_network(ground_network(), LAYERS, altitude_reference="amsl",
                                connectors=[Connector("mid", "low", "high", Triangular(50.0, 5.0, 5.0))], **kwargs)


def test_two_drones_at_different_elevations_fly_one_layer_at_one_amsl_height():
    network = amsl_network()
    settings = MissionSettings()
    missions = {}
    for origin in ("hill", "valley"):
        route = route_from_nodes(network.graph, "dijkstra", [("low", origin), ("low", "mid")])
        takeoff, airway, landing = route_legs(network, route)
        assert (takeoff.kind, landing.kind) == (LegKind.TAKEOFF, LegKind.LANDING)
        assert takeoff.altitude_from_m == ELEVATIONS[origin] and takeoff.altitude_to_m == 1950.0
        assert airway.altitude_from_m == airway.altitude_to_m == 1950.0
        assert landing.altitude_to_m == ELEVATIONS["mid"]
        missions[origin] = route_to_mission(network, route, flavour="ardupilot", settings=settings)
    for origin, mission in missions.items():
        positioned = [item for item in mission.real_items if item.command in (Command.NAV_TAKEOFF, Command.NAV_WAYPOINT)]
        assert {item.frame for item in positioned} == {Frame.GLOBAL_INT}
        assert {item.z for item in positioned} == {1950.0}                 # the same height for both drones
        assert mission.home.alt == ELEVATIONS[origin]
        land = mission.real_items[-1]
        assert (land.command, land.frame, land.z) == (Command.NAV_LAND, Frame.GLOBAL_INT, ELEVATIONS["mid"])


def test_columns_from_the_ground_take_the_time_of_their_height():
    network = amsl_network()
    flights = {}
    for origin in ("hill", "valley"):
        route = route_from_nodes(network.graph, "dijkstra", [("low", origin), ("low", "mid")])
        flights[origin] = route_flight(network, route, IRIS_PLUS)
        [table] = annotate_routes(network, [route], IRIS_PLUS)
        assert table.duration_s.corners == pytest.approx(flights[origin].duration_s.corners)
        assert table.energy_wh.corners == pytest.approx(flights[origin].energy_wh.corners)
    # the valley drone climbs 40 m more at 2.5 m/s
    assert flights["valley"].duration_s.m - flights["hill"].duration_s.m == pytest.approx(40.0 / 2.5)


def test_home_reference_is_unchanged():
    network = build_airway_network(ground_network(), (Layer("low", 30.0),))
    route = route_from_nodes(network.graph, "dijkstra", [("low", "hill"), ("low", "mid")])
    takeoff, _, landing = route_legs(network, route)
    assert takeoff.altitude_from_m == 0.0 and landing.altitude_to_m == 0.0
    mission = route_to_mission(network, route, flavour="ardupilot", settings=MissionSettings())
    assert mission.real_items[0].frame == Frame.GLOBAL_RELATIVE_ALT_INT and mission.home.alt == 0.0


def test_an_amsl_network_needs_every_elevation_below_every_layer():
    with pytest.raises(ScenarioError, match="node 'valley': an AMSL altitude reference needs its elevation_m"):
        build_airway_network(ground_network({**ELEVATIONS, "valley": None}), LAYERS, altitude_reference="amsl")
    with pytest.raises(ScenarioError, match="layer 'low': 1950 m AMSL is less than 30 m above the ground at node "
                                            r"'hill' \(1921 m AMSL\)"):
        build_airway_network(ground_network({**ELEVATIONS, "hill": 1921.0}), LAYERS, altitude_reference="amsl")
    build_airway_network(ground_network({**ELEVATIONS, "hill": 1920.0}), LAYERS, altitude_reference="amsl")
    ground = ground_network()
    ground.edges["valley", "mid"]["ground_max_m"] = 1925.0             # a rise between two intersections
    with pytest.raises(ScenarioError, match="less than 30 m above the ground at a shape point of the street "
                                            r"'valley' -> 'mid' \(1925 m AMSL\)"):
        build_airway_network(ground, LAYERS, altitude_reference="amsl")
    with pytest.raises(ScenarioError, match="altitude reference must be one of"):
        build_airway_network(ground_network(), LAYERS, altitude_reference="agl")


def test_do_change_speed_where_the_layer_speed_changes():
    network = amsl_network()
    route = route_from_nodes(network.graph, "dijkstra", [("low", "hill"), ("low", "mid"), ("high", "mid"),
                                                         ("high", "valley")])
    mission = route_to_mission(network, route, flavour="px4", settings=MissionSettings(cruise_speed_m_s=10.0),
                               layer_speeds_m_s={"high": 14.0})
    kinds = [(item.command, item.param2 if item.command == Command.DO_CHANGE_SPEED else item.z)
             for item in mission.real_items]
    assert kinds == [
        (Command.NAV_TAKEOFF, 1950.0), (Command.DO_CHANGE_SPEED, 10.0),
        (Command.NAV_WAYPOINT, 1950.0), (Command.NAV_WAYPOINT, 1950.0), (Command.NAV_WAYPOINT, 2000.0),
        (Command.DO_CHANGE_SPEED, 14.0), (Command.NAV_WAYPOINT, 2000.0), (Command.NAV_LAND, ELEVATIONS["valley"]),
    ]
    same = route_to_mission(network, route, flavour="px4", settings=MissionSettings(cruise_speed_m_s=10.0),
                            layer_speeds_m_s={"high": 10.0})
    assert [i.command for i in same.real_items].count(Command.DO_CHANGE_SPEED) == 1
