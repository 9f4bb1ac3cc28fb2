"""Every metre a mission flies stays out of the no-fly volumes (in 3-D) and inside its fence.

The oracle reads the exported mission back from its .plan file and flies it as the vehicle would
(from the ground at home up the takeoff column, waypoint to waypoint, down the landing column),
then tests each 3-D segment with shapely (ground track meets the polygon) and the altitude
interval (its span overlaps the volume's floor–ceiling), and the fence with shapely in metres.
"""

from __future__ import annotations

import copy
import json
import math
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from shapely.geometry import LineString, Point, Polygon

from missions.build import route_to_mission
from missions.fence import fence_shapes
from missions.items import Command
from missions.qgc_plan import read_qgc_plan, write_qgc_plan
from planner import plan
from planner.catalog import scenario_path
from planner.airspace.geo import LocalProjection
from planner.airspace.legs import LegKind, route_legs
from missions.settings import MissionSettings
from planner.scenario import parse_scenario
from zsp.scenario import VEHICLE_FIELDS, load_scenario

SCENARIOS = scenario_path("simulation-2").parent
SETTINGS = MissionSettings()
OTHER_FIELDS = {"": {"mission"}, "drones": VEHICLE_FIELDS}


def scenario_with(name: str, volumes: list[dict], **changes):
    """A bundled scenario with ``volumes`` (``[west, south, east, north]`` boxes with optional
    ``floor_m``/``ceiling_m``) as its no-fly collection."""
    data = json.loads((SCENARIOS / f"{name}.json").read_text())
    data = {**copy.deepcopy(data), **changes}
    data["no_fly"] = {"type": "FeatureCollection", "features": [_feature(i, v) for i, v in enumerate(volumes)]}
    return parse_scenario(data, source=f"{name}+volumes", base_dir=SCENARIOS, other_fields=OTHER_FIELDS)


def _feature(index: int, volume: dict) -> dict:
    w, s, e, n = volume["box"]
    properties = {"name": volume.get("name", f"V{index}")}
    properties.update({k: volume[k] for k in ("floor_m", "ceiling_m") if k in volume})
    ring = [[w, s], [e, s], [e, n], [w, n], [w, s]]
    return {"type": "Feature", "properties": properties, "geometry": {"type": "Polygon", "coordinates": [ring]}}


def flown(mission) -> list[tuple[float, float, float]]:
    """The 3-D points a vehicle flies through for ``mission``, from the ground at home to the ground."""
    home = mission.home
    points = [(home.lat, home.lon, 0.0)]
    for item in mission.real_items:
        lat, lon, alt = points[-1]
        if item.command == Command.NAV_TAKEOFF:
            points.append((lat, lon, item.z))
        elif item.command == Command.NAV_WAYPOINT:
            points.append((item.lat, item.lon, item.z))
        elif item.command == Command.NAV_LAND:
            points += [(item.lat, item.lon, alt), (item.lat, item.lon, 0.0)]
        elif item.command == Command.NAV_RETURN_TO_LAUNCH:
            points += [(home.lat, home.lon, alt), (home.lat, home.lon, 0.0)]
    return points


def violations(mission, volumes) -> list[str]:
    """Each flown 3-D segment that enters a volume or leaves the mission's fence."""
    points = flown(mission)
    projection = LocalProjection(mission.home.lat, mission.home.lon)
    fence = Polygon(projection.to_xy(fence_shapes(mission.fence)[0].vertices))
    found = []
    for (lat1, lon1, z1), (lat2, lon2, z2) in zip(points, points[1:]):
        same = (lat1, lon1) == (lat2, lon2)
        track = Point(lon1, lat1) if same else LineString([(lon1, lat1), (lon2, lat2)])
        for volume in volumes:
            if volume.floor_m <= max(z1, z2) and min(z1, z2) <= volume.ceiling_m and volume.shape.intersects(track):
                found.append(f"{(lat1, lon1, z1)} -> {(lat2, lon2, z2)} enters {volume.name!r}")
        xy = projection.to_xy([(lat1, lon1), (lat2, lon2)])
        metric = Point(xy[0]) if same else LineString(xy)
        if not fence.covers(metric):
            found.append(f"{(lat1, lon1, z1)} -> {(lat2, lon2, z2)} leaves the fence")
    return found


def exported(scenario, drone_plan, tmp_path: Path, end: str):
    """The drone's mission as written to and read back from a .plan file."""
    mission = route_to_mission(scenario.network, drone_plan.dijkstra, flavour="ardupilot", settings=SETTINGS,
                               drone=drone_plan.drone, end=end, back=drone_plan.back if end == "rtl" else None)
    path = tmp_path / f"{drone_plan.drone.id}-{end}.plan"
    write_qgc_plan(mission, path)
    return read_qgc_plan(path)


# ------------------------------------------------------------------ issue 11, point 1 and point 2

def test_a_volume_up_to_100_m_over_the_origin_stops_the_takeoff_and_is_named():
    base = scenario_with("simulation-2", [])
    drone = base.drones[0]
    lat, lon = (base.network.graph.nodes[(drone.layer, drone.origin)][k] for k in ("lat", "lon"))
    box = [lon - 0.0002, lat - 0.0002, lon + 0.0002, lat + 0.0002]
    scenario = scenario_with("simulation-2", [{"name": "hospital", "box": box, "ceiling_m": 100.0}])
    first = plan(scenario, algorithms=["dijkstra"])[0]
    assert first.error is not None and "takeoff column" in first.error and "'hospital'" in first.error
    # Only up to 50 m: the column to the 100 m layer still crosses it, so nothing changes in the verdict.
    scenario = scenario_with("simulation-2", [{"name": "hospital", "box": box, "floor_m": 120.0, "ceiling_m": 130.0}])
    first = plan(scenario, algorithms=["dijkstra"])[0]
    if drone.layer == "high":  # the column to 250 m crosses 120-130 m: the drone takes off to 'low'
        assert first.error is None and first.dijkstra.nodes[0] == ("low", drone.origin)
        assert any("'hospital'" in note for note in first.notes)
    else:
        assert first.error is None and first.dijkstra.nodes[0] == (drone.layer, drone.origin)


def test_a_volume_from_70_to_80_m_over_the_whole_map_closes_every_connector_and_the_high_columns(tmp_path):
    base = scenario_with("simulation-2", [])
    lats = [d["lat"] for _, d in base.network.graph.nodes(data=True)]
    lons = [d["lon"] for _, d in base.network.graph.nodes(data=True)]
    box = [min(lons) - 0.01, min(lats) - 0.01, max(lons) + 0.01, max(lats) + 0.01]
    layers = [{"name": "low", "altitude_m": 60.0}, {"name": "high", "altitude_m": 100.0}]
    scenario = scenario_with("simulation-2", [{"name": "band", "box": box, "floor_m": 70.0, "ceiling_m": 80.0}],
                             layers=layers)
    graph = scenario.network.graph
    connectors = [(u, v) for u, v, kind in graph.edges(data="kind") if kind == "connector"]
    assert connectors and all(graph.edges[arc]["closed"] for arc in connectors)
    plans = plan(scenario, algorithms=["dijkstra"], returns=True)
    assert any(p.drone.layer == "high" for p in plans)
    for drone_plan in plans:
        assert drone_plan.error is None, drone_plan.error
        assert {node[0] for node in drone_plan.dijkstra.nodes} == {"low"}  # never climbs through the band
        if drone_plan.drone.layer == "high":
            assert any("'band'" in note for note in drone_plan.notes)
        for end in ("land", "rtl"):
            assert violations(exported(scenario, drone_plan, tmp_path, end), scenario.no_fly) == []


def test_planned_returns_stay_on_the_airways_inside_the_fence_and_land_at_the_origin(tmp_path):
    """Point 2: 'end': 'rtl' flew a straight line home that left the corridor and crossed no-fly areas."""
    scenario = load_scenario("simulation-2").airspace  # with its own no-fly square
    plans = plan(scenario, algorithms=["dijkstra"], returns=True)
    unplanned_outside = 0
    for drone_plan in plans:
        assert drone_plan.error is None
        back = drone_plan.back
        assert back.nodes[0] == drone_plan.dijkstra.nodes[-1] and back.nodes[-1][1] == drone_plan.drone.origin
        mission = exported(scenario, drone_plan, tmp_path, "rtl")
        assert violations(mission, scenario.no_fly) == []
        last = mission.real_items[-1]
        assert last.command == Command.NAV_LAND
        assert (last.lat, last.lon) == pytest.approx((mission.home.lat, mission.home.lon), abs=1e-7)
        # The old mission (a bare RTL) flies a straight line home: the failsafe warning says where it goes wrong.
        bare = route_to_mission(scenario.network, drone_plan.dijkstra, flavour="ardupilot", settings=SETTINGS,
                                end="rtl")
        unplanned = violations(bare, scenario.no_fly)
        unplanned_outside += bool(unplanned)
        if unplanned:
            assert any(warning.startswith("the mission's closing RTL (straight home") for warning in bare.warnings)
    assert unplanned_outside > 0  # the scenario does show the problem the planned returns solve


def test_failsafe_rtl_altitude_hook_names_the_volume_above():
    """A straight RTL climbing to RTL_ALT into a volume above the route is warned about (a generic
    autopilot's failsafe; PX4's Return with RTL_TYPE 2 flies the mission's altitudes)."""
    base = scenario_with("simulation-2", [])
    lats = [d["lat"] for _, d in base.network.graph.nodes(data=True)]
    lons = [d["lon"] for _, d in base.network.graph.nodes(data=True)]
    box = [min(lons) - 0.01, min(lats) - 0.01, max(lons) + 0.01, max(lats) + 0.01]
    scenario = scenario_with("simulation-2", [{"name": "ceiling", "box": box, "floor_m": 300.0}])
    drone_plan = plan(scenario, algorithms=["dijkstra"], returns=True)[0]
    quiet = route_to_mission(scenario.network, drone_plan.dijkstra, flavour="generic", settings=SETTINGS,
                             end="rtl", back=drone_plan.back, rtl_altitude_m=120.0)
    assert not any("'ceiling'" in warning for warning in quiet.warnings)
    high = route_to_mission(scenario.network, drone_plan.dijkstra, flavour="generic", settings=SETTINGS,
                            end="rtl", back=drone_plan.back, rtl_altitude_m=320.0)
    assert any("crosses no-fly volume(s) 'ceiling'" in warning for warning in high.warnings)


# ------------------------------------------------------------------ the property

def _bounds():
    base = scenario_with("simulation-2", [])
    lats = [d["lat"] for _, d in base.network.graph.nodes(data=True)]
    lons = [d["lon"] for _, d in base.network.graph.nodes(data=True)]
    return min(lats), max(lats), min(lons), max(lons)


SOUTH, NORTH, WEST, EAST = _bounds()
ALTITUDE = st.floats(0.0, 300.0)


@st.composite
def volumes(draw):
    """A box somewhere over the network, 30 to 800 m a side, unbounded or with a floor and/or ceiling."""
    lat = draw(st.floats(SOUTH, NORTH))
    lon = draw(st.floats(WEST, EAST))
    half_lat = draw(st.floats(15, 400)) / 111_320.0
    half_lon = draw(st.floats(15, 400)) / (111_320.0 * math.cos(math.radians(lat)))
    volume = {"box": [lon - half_lon, lat - half_lat, lon + half_lon, lat + half_lat]}
    low, high = sorted((draw(ALTITUDE), draw(ALTITUDE)))
    bounded = draw(st.sampled_from(["none", "floor", "ceiling", "both"]))
    if bounded in ("floor", "both"):
        volume["floor_m"] = low
    if bounded in ("ceiling", "both"):
        volume["ceiling_m"] = high
    return volume


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.lists(volumes(), min_size=1, max_size=4))
def test_no_exported_leg_enters_a_volume_and_every_leg_stays_inside_its_fence(tmp_path, boxes):
    scenario = scenario_with("simulation-2", boxes)
    for drone_plan in plan(scenario, algorithms=["dijkstra"], returns=True):
        if drone_plan.error is not None:
            assert "no-fly volume" in drone_plan.error or "unreachable" in drone_plan.error
            continue
        # The planner's own legs already keep out, in 3-D.
        for route in (drone_plan.dijkstra, drone_plan.back):
            for leg in route_legs(scenario.network, route):
                track = LineString([(lon, lat) for lat, lon in leg.track])
                for volume in scenario.no_fly:
                    assert not (volume.overlaps(leg.floor_m, leg.ceiling_m) and volume.shape.intersects(track)), \
                        f"{leg.kind.value} leg {leg.tail} -> {leg.head} enters {volume.name}"
        for end in ("land", "rtl"):
            assert violations(exported(scenario, drone_plan, tmp_path, end), scenario.no_fly) == []


def test_leg_kinds_cover_a_planned_round_trip():
    scenario = scenario_with("simulation-2", [])
    drone_plan = plan(scenario, algorithms=["dijkstra"], returns=True)[0]
    out = route_legs(scenario.network, drone_plan.dijkstra, landing=False)
    back = route_legs(scenario.network, drone_plan.back, takeoff=False)
    assert out[0].kind is LegKind.TAKEOFF and back[-1].kind is LegKind.LANDING
    assert out[-1].head == back[0].tail
