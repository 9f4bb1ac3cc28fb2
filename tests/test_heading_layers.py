"""Heading-dependent layers (scenario ``layering``): each layer carries the arcs of its heading sector.

Oracles independent of planner.airspace.headings: an arc's heading is its geodesic forward azimuth
(pyproj's ``Geod.inv``, not the local projection the network uses), arcs within half a degree of a
sector's edge being left out; reachability is networkx's on the ground graph; the mission is checked
in UTM (tests/_mission_fixtures.py's ``metric``); conflicts and intersecting intents are counted by
tests/_conflict_counter.py and tests/_intent_counter.py.
"""

from __future__ import annotations

import json
from datetime import datetime, timezone

import networkx as nx
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pyproj import Geod
from shapely.geometry import Point, Polygon

from _conflict_counter import count_conflicts
from _deconflict_fixtures import counter_flights, grid_data
from _intent_counter import as_json, intent_boxes, intersecting_pairs
from _mission_fixtures import SETTINGS, metric
from missions.build import route_to_mission
from missions.fence import fence_shapes
from missions.heights import IntentHeights, egm2008
from missions.intents import operational_intents
from missions.items import Command
from planner.errors import ScenarioError
from planner.scenario import load_scenario as load_airspace
from planner.search.routes import route_from_nodes
from zsp.cli import main
from zsp.deconfliction import deconflict_scenario
from zsp.scenario import load_scenario

GEOD = Geod(ellps="WGS84")
START = datetime(2026, 12, 16, 17, 0, tzinfo=timezone.utc)
THREE = (("low", 100.0), ("mid", 175.0), ("high", 250.0))
#: Sectors from 40 degrees: east on low, south and west on mid, north on high (none near an edge).
BY_HEADING = {"by": "heading", "offset_deg": 40}


def _azimuth(graph, u, v) -> float:
    a, b = graph.nodes[u], graph.nodes[v]
    forward, _, _ = GEOD.inv(a["lon"], a["lat"], b["lon"], b["lat"])
    return forward % 360.0


def _airways(network) -> dict[tuple, list[str]]:
    """Ground arc -> the layers it is an open airway arc on."""
    found: dict[tuple, list[str]] = {}
    for (layer, u), (_, v), data in network.graph.edges(data=True):
        if data["kind"] == "airway":
            found.setdefault((u, v), []).append(layer)
    return found


def _ground_reach(network) -> dict:
    """Ground id -> the ground ids reachable from it on any layer (takeoff at any layer, landing at any)."""
    graph = nx.DiGraph((u, v) for u, v, d in network.graph.edges(data=True) if not d["closed"])
    graph.add_nodes_from(network.graph)
    reach: dict = {}
    for layer, gid in graph:
        reach.setdefault(gid, set()).update(g for _, g in nx.descendants(graph, (layer, gid)) | {(layer, gid)})
    return reach


@st.composite
def random_streets(draw):
    """``(document, offset)``: up to 9 nodes within about 600 m, random one-way arcs, 2 to 4 layers,
    connectors at one node only (heading layers add the others), a sector offset in [0, 360]."""
    count = draw(st.integers(3, 9))
    points = draw(st.lists(st.tuples(st.integers(-300, 300), st.integers(-300, 300)), min_size=count,
                           max_size=count, unique=True))
    nodes = [{"id": i, "lat": 21.88 + north / 111_320, "lon": -102.29 + east / 103_300}
             for i, (east, north) in enumerate(points)]
    pairs = draw(st.sets(st.tuples(st.integers(0, count - 1), st.integers(0, count - 1)).filter(lambda p: p[0] != p[1]),
                         min_size=1, max_size=3 * count))
    layers = draw(st.integers(2, 4))
    document = {"name": "streets", "layers": [{"name": f"L{i}", "altitude_m": 60.0 + 40 * i} for i in range(layers)],
                "network": {"nodes": nodes, "arcs": [{"from": a, "to": b} for a, b in sorted(pairs)]},
                "connectors": {"at": [0], "climb_m_per_m": 2.0, "descent_m_per_m": 1.0},
                "uncertainty": {"model": "proportional", "alpha": 0.1, "beta": 0.2}, "drones": []}
    return document, draw(st.floats(0, 360))


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(random_streets())
def test_every_arc_is_on_the_layer_of_its_heading_and_what_was_connected_stays_connected(case):
    document, offset = case
    per_drone = load_airspace(document).network
    network = load_airspace({**document, "layering": {"by": "heading", "offset_deg": offset}}).network
    names = [layer.name for layer in network.layers]
    width = 360.0 / len(names)
    airways = _airways(network)
    assert set(airways) == set(_airways(per_drone))                      # every ground arc is somewhere
    for (u, v), on in airways.items():
        assert len(on) == 1                                               # on one layer only
        azimuth = (_azimuth(network.graph, (on[0], u), (on[0], v)) - offset) % 360.0
        if min(azimuth % width, width - azimuth % width) > 0.5:           # not within half a degree of an edge
            assert on[0] == names[int(azimuth // width)]
    assert _ground_reach(network) == _ground_reach(per_drone)


def test_the_sector_offset_turns_the_layers_and_heading_connectors_cost_as_the_rule_says():
    data = {**grid_data(3, 3, layers=THREE), "connectors": {"at": ["1-1"], "climb_m_per_m": 2.0,
                                                             "descent_m_per_m": 1.0},
            "uncertainty": {"model": "proportional", "alpha": 0.0, "beta": 0.0}}
    network = load_airspace({**data, "layering": BY_HEADING}).network
    airways = _airways(network)
    assert airways[("0-0", "0-1")] == ["low"] and airways[("0-1", "0-0")] == ["mid"]      # east, west
    assert airways[("0-0", "1-0")] == ["high"] and airways[("1-0", "0-0")] == ["mid"]     # north, south
    turned = _airways(load_airspace({**data, "layering": {"by": "heading", "offset_deg": 130}}).network)
    assert turned[("0-0", "0-1")] == ["high"] and turned[("0-0", "1-0")] == ["mid"]
    connectors = {(u, v): d["cost"].m for u, v, d in network.graph.edges(data=True) if d["kind"] == "connector"}
    for gid in ("0-0", "1-1", "2-2"):                                     # the rule's node and the others alike
        assert connectors[("low", gid), ("mid", gid)] == connectors[("mid", gid), ("high", gid)] == 150.0
        assert connectors[("high", gid), ("mid", gid)] == connectors[("mid", gid), ("low", gid)] == 75.0
        assert (("low", gid), ("high", gid)) not in connectors             # adjacent layers only
    assert network.by_heading and not load_airspace(data).network.by_heading


@pytest.mark.parametrize("layering, field, shown", [
    ("heading", "layering", '"heading"'),
    ({"by": "sideways"}, "layering.by", '"sideways"'),
    ({"by": "heading", "offset_deg": 400}, "layering.offset_deg", "400"),
    ({"by": "heading", "offset_deg": -1}, "layering.offset_deg", "-1"),
    ({"by": "heading", "offset_deg": "north"}, "layering.offset_deg", "north"),
    ({"by": "heading", "sectors": 4}, "layering.sectors", "unknown field"),
    ({"by": "drone", "offset_deg": 10}, "layering.offset_deg", "only heading layers"),
    ({}, "layering.by", "missing"),
])
def test_a_bad_layering_names_its_field_and_value(layering, field, shown):
    with pytest.raises(ScenarioError, match=rf"<scenario>: {field}: .*{shown}"):
        load_airspace({**grid_data(2, 2), "layering": layering})


def test_heading_layers_need_two_layers_and_a_bad_one_through_the_cli_is_exit_2(tmp_path, capsys):
    with pytest.raises(ScenarioError, match="layering.by: heading layers need at least two layers, got 1"):
        load_airspace({**grid_data(2, 2, layers=(("low", 100.0),)), "layering": {"by": "heading"}})
    path = tmp_path / "s.json"
    path.write_text(json.dumps({**grid_data(2, 2), "layering": {"by": "heading", "offset_deg": 361}}))
    assert main(["plan", str(path)]) == 2
    err = capsys.readouterr().err
    assert "layering.offset_deg: must be within [0, 360] degrees, got 361" in err and "Traceback" not in err


def test_a_route_changing_layer_at_three_nodes_is_a_mission_inside_its_fence():
    """East, north, east, north on the 40-degree sectors: low, high, low, high, so the drone climbs two
    layers at 0-1, descends two at 1-1 and climbs two at 1-2, each change a vertical on the spot."""
    network = load_airspace({**grid_data(3, 3, layers=THREE), "layering": BY_HEADING}).network
    ups, downs = [("low", "mid"), ("mid", "high")], [("high", "mid"), ("mid", "low")]
    nodes = [("low", "0-0"), ("low", "0-1")]
    for gid, changes in (("0-1", ups), ("1-1", downs), ("1-2", ups)):
        nodes += [(b, gid) for _, b in changes]
        nodes.append((nodes[-1][0], {"0-1": "1-1", "1-1": "1-2", "1-2": "2-2"}[gid]))
    route = route_from_nodes(network.graph, "dijkstra", nodes)
    mission = route_to_mission(network, route, flavour="ardupilot", settings=SETTINGS)
    points = [(item.lat, item.lon, item.z) for item in mission.real_items
              if item.command in (Command.NAV_TAKEOFF, Command.NAV_WAYPOINT)]
    altitude = {name: network.altitude(name) for name in ("low", "mid", "high")}
    graph = network.graph
    for node in nodes:                                          # every node waypoint at its layer's altitude
        lat, lon = round(graph.nodes[node]["lat"], 7), round(graph.nodes[node]["lon"], 7)
        assert any(abs(p[0] - lat) < 1e-7 and abs(p[1] - lon) < 1e-7 and p[2] == altitude[node[0]] for p in points)
    for a, b in zip(points, points[1:]):                        # climbs and descents are vertical, never diagonal
        assert a[2] == b[2] or (abs(a[0] - b[0]) < 1e-7 and abs(a[1] - b[1]) < 1e-7)
    assert sum(1 for a, b in zip(points, points[1:]) if a[2] != b[2]) >= 3
    fence = Polygon(metric(fence_shapes(mission.fence)[0].vertices))
    for point in metric([(p[0], p[1]) for p in points] + [(mission.home.lat, mission.home.lon)]):
        assert fence.contains(Point(point))
        assert fence.exterior.distance(Point(point)) >= SETTINGS.corridor_half_width_m - 0.02


def _deconflicted(document) -> tuple:
    scenario = load_scenario(document)
    result, _ = deconflict_scenario(scenario)
    flat = IntentHeights("home", {gid: 1880.0 for _, gid in scenario.airspace.network.graph}, egm2008())
    return result, as_json(operational_intents(result, START, heights=flat).values())


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.tuples(st.integers(0, 8), st.integers(0, 8), st.integers(0, 60)), min_size=2, max_size=8)
       .filter(lambda fs: all(o != d for o, d, _ in fs)), st.sampled_from([0.0, 0.1, 1.0]))
def test_a_heading_layer_demand_is_deconflicted_without_conflicts_or_intersecting_intents(flights, alpha):
    cells = [f"{r}-{c}" for r in range(3) for c in range(3)]
    drones = [{"id": f"d{i}", "system_id": i + 1, "origin": cells[o], "destination": cells[d], "departure_s": t}
              for i, (o, d, t) in enumerate(flights)]
    document = {**grid_data(3, 3, layers=THREE, drones=drones), "layering": BY_HEADING,
                "deconfliction": {"conflict_possibility": alpha}}
    result, intents = _deconflicted(document)
    assert result.placed
    assert count_conflicts(counter_flights(result), 50.0, 30.0, alpha)["total"] == 0
    assert intersecting_pairs(intent_boxes(intents)) == set()


def test_a_city_demand_on_heading_layers_changes_layer_and_is_deconflicted(tmp_path):
    demand = tmp_path / "demand.json"
    assert main(["demand", "city", "--flights", "40", "--window", "3", "--seed", "7", "--out", str(demand)]) == 0
    data = json.loads(demand.read_text())
    demand.write_text(json.dumps({**data, "layering": BY_HEADING}))
    result, intents = _deconflicted(demand)
    assert len(result.placed) > 10
    assert any(sum(1 for leg in p.chosen.legs if leg.kind.value == "connector") >= 2 for p in result.placed)
    assert count_conflicts(counter_flights(result), 50.0, 30.0, 0.1)["total"] == 0
    assert intersecting_pairs(intent_boxes(intents)) == set()
