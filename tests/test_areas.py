"""No-fly areas: the arcs and nodes they close, against shapely per arc, and bad polygon files."""

from __future__ import annotations

import json
import math
from pathlib import Path

import networkx as nx
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

from planner.airspace.areas import Area, area_closures, read_areas
from planner.errors import StreetDataError
from planner.airspace.network import Layer
from planner.scenario import parse_scenario
from planner.airspace.streets import read_osm

BUNDLED = Path(__file__).parent.parent / "planner" / "data" / "osm" / "aguascalientes.osm.pbf"
GROUND, _ = read_osm(BUNDLED, largest_scc=True)


def _feature(geometry, **properties) -> dict:
    return {"type": "Feature", "properties": properties, "geometry": geometry}


def _collection(*features) -> dict:
    return {"type": "FeatureCollection", "features": list(features)}


def _square(lon: float, lat: float, half: float) -> dict:
    ring = [[lon - half, lat - half], [lon + half, lat - half], [lon + half, lat + half],
            [lon - half, lat + half], [lon - half, lat - half]]
    return {"type": "Polygon", "coordinates": [ring]}


def _brute_force(ground: nx.DiGraph, shapes) -> tuple[set, set]:
    """The oracle: shapely ``intersects`` per node and per arc polyline, one pair at a time."""
    nodes = {n for n, d in ground.nodes(data=True)
             if any(shapely.Point(d["lon"], d["lat"]).intersects(s) for s in shapes)}
    arcs = {(u, v) for u, v, g in ground.edges(data="geometry")
            if any(shapely.LineString([(lon, lat) for lat, lon in g]).intersects(s) for s in shapes)}
    return nodes, arcs


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.floats(-102.2772, -102.2634), st.floats(21.8680, 21.8758), st.floats(0.0001, 0.002)),
                min_size=1, max_size=3))
def test_closures_are_exactly_the_arcs_and_nodes_that_meet_an_area(squares):
    areas = read_areas(_collection(*(_feature(_square(*square)) for square in squares)))
    closures = area_closures(GROUND, areas)
    nodes, arcs = _brute_force(GROUND, [area.shape for area in areas])
    assert closures.nodes == {(None, n) for n in nodes}
    assert closures.arcs == {(None, u, v) for u, v in arcs}


def test_an_arc_is_closed_by_its_street_geometry_not_its_chord():
    ground = nx.DiGraph()
    ground.add_node("a", lat=0.0, lon=0.0)
    ground.add_node("b", lat=0.0, lon=0.004)
    bend = ((0.0, 0.0), (0.002, 0.002), (0.0, 0.004))       # the street bends north through the area
    ground.add_edge("a", "b", length_m=1.0, geometry=bend)
    ground.add_edge("b", "a", length_m=1.0, geometry=((0.0, 0.004), (0.0, 0.0)))   # straight back
    area = read_areas(_collection(_feature(_square(0.002, 0.002, 0.0005))))
    closures = area_closures(ground, area)
    assert closures.arcs == {(None, "a", "b")}
    assert closures.nodes == frozenset()


def test_touching_the_border_closes():
    ground = nx.DiGraph()
    ground.add_node("a", lat=0.0, lon=0.0)
    ground.add_node("b", lat=0.0, lon=0.001)
    ground.add_edge("a", "b", length_m=1.0, geometry=((0.0, 0.0), (0.0, 0.001)))
    closures = area_closures(ground, [Area("edge", shapely.box(0.001, -0.001, 0.002, 0.001))])
    assert closures.arcs == {(None, "a", "b")} and closures.nodes == {(None, "b")}


def test_no_fly_closes_on_every_layer_in_a_scenario(tmp_path):
    (tmp_path / "nofly.geojson").write_text(json.dumps(_collection(_feature(_square(-102.272, 21.873, 0.0006)))))
    scenario = parse_scenario({
        "name": "t", "layers": [{"name": "low", "altitude_m": 100}, {"name": "high", "altitude_m": 250}],
        "network": {"file": str(BUNDLED), "largest_scc": True}, "no_fly": "nofly.geojson", "drones": [],
    }, source="t.json", base_dir=tmp_path)
    nodes, arcs = _brute_force(GROUND, [shapely.geometry.shape(_square(-102.272, 21.873, 0.0006))])
    assert arcs and nodes
    assert [area.name for area in scenario.no_fly] == ["features[0]"]
    graph = scenario.network.graph
    for layer in ("low", "high"):
        closed = {(u[1], v[1]) for u, v, d in graph.edges(data=True) if d["closed"] and u[0] == v[0] == layer}
        # Arcs meeting the area, plus those whose end node is inside it.
        assert closed == arcs | {(u, v) for u, v in GROUND.edges if u in nodes or v in nodes}
        assert {n[1] for n, d in graph.nodes(data=True) if d["closed"] and n[0] == layer} == nodes


def test_inline_no_fly_and_multipolygons():
    areas = read_areas(_collection(_feature(
        {"type": "MultiPolygon", "coordinates": [_square(0, 0, 1)["coordinates"], _square(5, 5, 1)["coordinates"]]},
        name="twin")))
    assert [area.name for area in areas] == ["twin"] and areas[0].shape.area == pytest.approx(8.0)


_RING = [[0, 0], [1, 0], [1, 1], [0, 1], [0, 0]]
BAD = [
    ({"type": "Polygon", "coordinates": [[[0, 0], [1, 0], [1, 1], [0, 1], [0, 0.5]]]},
     r"geometry\.coordinates\[0\]: polygon not closed: the ring starts at \[0.0, 0.0\] "
     r"and ends at \[0.0, 0.5\]"),
    ({"type": "Polygon", "coordinates": [[[0, 0], [1, 0], [0, 0]]]}, "a linear ring needs at least four positions"),
    ({"type": "Polygon", "coordinates": [[[0, 0], [200, 0], [1, 1], [0, 0]]]},
     r"coordinates\[0\]\[1\]: coordinates out of range: lat 0.0, lon 200.0"),
    ({"type": "Polygon", "coordinates": [[[0, 0], [1, 1], [1, 0], [0, 1], [0, 0]]]}, "invalid polygon: Self-intersection"),
    ({"type": "Polygon", "coordinates": []}, "expected a list of linear rings"),
    ({"type": "MultiPolygon", "coordinates": []}, "expected a list of polygons"),
    ({"type": "LineString", "coordinates": [[0, 0], [1, 1]]}, "expected a Polygon or MultiPolygon, got 'LineString'"),
]


@pytest.mark.parametrize(("geometry", "message"), BAD)
def test_bad_polygons_name_the_file_and_feature(tmp_path, geometry, message):
    path = tmp_path / "areas.geojson"
    path.write_text(json.dumps(_collection(_feature({"type": "Polygon", "coordinates": [_RING]}), _feature(geometry))))
    with pytest.raises(StreetDataError, match=message) as caught:
        read_areas(path)
    assert str(caught.value).startswith(f"{path}: features[1]")


def test_bad_area_files(tmp_path):
    with pytest.raises(StreetDataError, match="nofly.geojson: no such file"):
        read_areas(tmp_path / "nofly.geojson")
    assert read_areas(_collection()) == ()  # an empty no-fly list is allowed (issue 11, point 9)
    with pytest.raises(StreetDataError, match=r"features\[0\].geometry: expected a Polygon or MultiPolygon, got 'Point'"):
        read_areas(_collection({"type": "Feature", "geometry": {"type": "Point", "coordinates": [0, 0]}}))
    with pytest.raises(StreetDataError, match=r"features\[0\]: expected a Feature with a geometry"):
        read_areas(_collection({"type": "Feature"}))


LAYERS = (Layer("low", 100.0), Layer("mid", 175.0), Layer("high", 250.0))


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(st.floats(-102.2772, -102.2634), st.floats(21.8680, 21.8758), st.floats(0.0001, 0.002),
                          st.sampled_from([0.0, 90.0, 100.0, 150.0, 200.0]), st.sampled_from([100.0, 180.0, 1e4])),
                min_size=1, max_size=3))
def test_a_bounded_area_closes_exactly_the_layers_within_its_floor_and_ceiling(volumes):
    areas = read_areas(_collection(*(_feature(_square(lon, lat, half), floor_m=floor, ceiling_m=max(floor, ceiling))
                                     for lon, lat, half, floor, ceiling in volumes)))
    closures = area_closures(GROUND, areas, LAYERS)
    for layer in LAYERS:
        over = [a.shape for a in areas if a.floor_m <= layer.altitude_m <= a.ceiling_m]
        nodes, arcs = _brute_force(GROUND, over)
        assert {n for n in GROUND.nodes if closures.node_closed(layer.name, n)} == nodes
        assert {(u, v) for u, v in GROUND.edges if closures.arc_closed(layer.name, u, v)} == arcs


def test_a_low_altitude_restriction_leaves_the_higher_layer_open():
    areas = read_areas(_collection(_feature(_square(-102.272, 21.873, 0.0006), name="helipad", ceiling_m=150)))
    closures = area_closures(GROUND, areas, LAYERS[::2])
    assert closures.nodes and {layer for layer, _ in closures.nodes} == {"low"}
    assert {arc[0] for arc in closures.arcs} == {"low"}
    unbounded = area_closures(GROUND, read_areas(_collection(_feature(_square(-102.272, 21.873, 0.0006)))), LAYERS)
    assert {layer for layer, _ in unbounded.nodes} == {None}


@pytest.mark.parametrize(("properties", "message"), [
    ({"floor_m": 200, "ceiling_m": 100}, r"features\[0\]\.properties: floor_m 200.0 is above ceiling_m 100.0"),
    ({"ceiling_m": "150 m"}, r"features\[0\]\.properties\.ceiling_m: expected a number within \[0, 20000\] m above home, got '150 m'"),
    ({"floor_m": True}, r"features\[0\]\.properties\.floor_m: expected a number within \[0, 20000\] m above home, got True"),
    ({"floor_m": math.inf}, r"features\[0\]\.properties\.floor_m: expected a number within \[0, 20000\] m above home, got inf"),
    ({"ceiling_m": math.inf}, r"features\[0\]\.properties\.ceiling_m: expected a number within \[0, 20000\] m above home, got inf"),
    ({"ceiling_m": None}, r"features\[0\]\.properties\.ceiling_m: expected a number within \[0, 20000\] m above home, got None"),
])
def test_bad_area_altitudes_name_the_property(tmp_path, properties, message):
    path = tmp_path / "areas.geojson"
    path.write_text(json.dumps(_collection(_feature({"type": "Polygon", "coordinates": [_RING]}, **properties))))
    with pytest.raises(StreetDataError, match=message) as caught:
        read_areas(path)
    assert str(caught.value).startswith(f"{path}: features[0]")
