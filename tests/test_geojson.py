"""GeoJSON export: the route as a 3-D LineString with the planner's properties, the corridor as a polygon."""

from __future__ import annotations

import dataclasses
import json
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely.geometry import Point, shape

from _mission_fixtures import SETTINGS, network_from_walk, random_routes
from missions.build import route_to_mission
from missions.errors import MissionFileError
from missions.geojson import geojson_document, write_geojson
from missions.items import Command, Frame, MissionItem, MissionType

WALK = [("airway", (250.0, 30.0), [(0.4, 5.0, 20.0)]), ("connector", 1), ("airway", (-30.0, -120.0), [])]


@pytest.fixture
def planned():
    network, route = network_from_walk(WALK)
    drone = type("Drone", (), {"id": "drone-3"})()
    mission = route_to_mission(network, route, flavour="ardupilot", settings=SETTINGS, drone=drone,
                               fence_altitude_margin_m=5.0)
    return mission, route


def test_route_line_follows_the_flight_with_altitudes(planned, tmp_path):
    mission, route = planned
    document = json.loads(write_geojson(mission, tmp_path / "drone-3.geojson", route=route).read_text())
    assert document["type"] == "FeatureCollection"
    line = document["features"][0]
    assert line["geometry"]["type"] == "LineString"
    coordinates = line["geometry"]["coordinates"]
    flown = [item for item in mission.real_items
             if item.command in (Command.NAV_TAKEOFF, Command.NAV_WAYPOINT, Command.NAV_LAND)]
    assert coordinates[0] == [mission.home.lon, mission.home.lat, 0.0]
    assert coordinates[1:] == [[item.lon, item.lat, item.z] for item in flown]
    assert [c[2] for c in coordinates][:2] == [0.0, 30.0] and coordinates[-1][2] == 0.0


def test_route_properties_carry_the_planner_numbers(planned):
    mission, route = planned
    properties = geojson_document(mission, route=route)["features"][0]["properties"]
    assert properties["drone"] == "drone-3" and properties["flavour"] == "ardupilot"
    assert properties["route_kind"] == "dijkstra" and properties["rank"] is None
    assert properties["fuzzy_cost"] == {"type": "Triangular", "values": list(route.cost.as_list())}
    assert properties["gmir"] == route.gmir and properties["possibility"] is None
    assert properties["nodes"] == [list(node) for node in route.nodes]
    assert properties["altitude_reference"] == "metres above home"
    assert "route_kind" not in geojson_document(mission)["features"][0]["properties"]


def test_corridor_polygon_is_counter_clockwise_and_holds_the_route(planned):
    mission, route = planned
    features = geojson_document(mission, route=route)["features"]
    corridor = features[1]
    assert corridor["properties"]["feature"] == "corridor" and corridor["properties"]["inclusion"] is True
    assert (corridor["properties"]["floor_m"], corridor["properties"]["ceiling_m"]) == (25.0, 65.5)
    ring = corridor["geometry"]["coordinates"][0]
    assert ring[0] == ring[-1] and len(ring) == len(mission.fence) + 1
    polygon = shape(corridor["geometry"])
    assert polygon.is_valid and polygon.exterior.is_ccw  # RFC 7946 winding
    for lon, lat, _ in features[0]["geometry"]["coordinates"]:
        assert polygon.contains(Point(lon, lat))


def test_a_counter_clockwise_fence_read_from_a_file_stays_counter_clockwise(planned):
    mission, _ = planned
    reversed_fence = tuple(dataclasses.replace(item, seq=seq) for seq, item in enumerate(reversed(mission.fence)))
    ring = geojson_document(dataclasses.replace(mission, fence=reversed_fence))["features"][1]["geometry"]
    assert shape(ring).exterior.is_ccw
    original = geojson_document(mission)["features"][1]["geometry"]["coordinates"][0]
    assert sorted(map(tuple, ring["coordinates"][0][:-1])) == sorted(map(tuple, original[:-1]))


@pytest.mark.parametrize("altitude", [math.nan, math.inf])
def test_a_waypoint_without_a_finite_altitude_is_refused(planned, tmp_path, altitude):
    mission, _ = planned
    items = list(mission.items)
    items[3] = dataclasses.replace(items[3], z=altitude)
    assert items[3].command == Command.NAV_WAYPOINT
    with pytest.raises(MissionFileError, match=f"mission 'drone-3' item 3: altitude {altitude!r} cannot be written"):
        write_geojson(dataclasses.replace(mission, items=tuple(items)), tmp_path / "d.geojson")
    assert not (tmp_path / "d.geojson").exists()


def test_circles_become_points_with_a_radius_and_broken_fences_are_refused(planned):
    mission, _ = planned
    circle = MissionItem(seq=0, frame=Frame.GLOBAL, command=Command.NAV_FENCE_CIRCLE_INCLUSION, param1=80.0,
                         x=218818000, y=-1022916000, autocontinue=0, mission_type=MissionType.FENCE)
    features = geojson_document(dataclasses.replace(mission, fence=(circle,)))["features"]
    assert features[1]["geometry"] == {"type": "Point", "coordinates": [-102.2916, 21.8818]}
    assert features[1]["properties"]["radius_m"] == 80.0
    with pytest.raises(MissionFileError, match=r"mission .drone-3. fence: fence item 0: polygon of \d+ vertices is cut short"):
        geojson_document(dataclasses.replace(mission, fence=mission.fence[:1]))


@settings(max_examples=40, deadline=None)
@given(random_routes(), st.sampled_from(["land", "rtl"]))
def test_random_routes_lie_inside_their_corridor(network_route, end):
    network, route = network_route
    mission = route_to_mission(network, route, flavour="px4", settings=SETTINGS, end=end)
    line, corridor = geojson_document(mission, route=route)["features"]
    polygon = shape(corridor["geometry"])
    assert polygon.is_valid and polygon.exterior.is_ccw
    assert all(polygon.contains(Point(lon, lat)) for lon, lat, _ in line["geometry"]["coordinates"])
    assert {z for _, _, z in line["geometry"]["coordinates"][1:-1]} <= {layer.altitude_m for layer in network.layers}
