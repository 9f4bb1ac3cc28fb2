"""Street import: pinned counts on real extracts, directions, simplification, geometry, bad files."""

from __future__ import annotations

import bz2
import gzip
import json
import math
from collections import Counter
from pathlib import Path

import networkx as nx
import osmium
import pyproj
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from zsp.cli import main
from planner.airspace.areas import read_areas
from planner.errors import ScenarioError, StreetDataError
from planner.airspace.geo import geodesic_length
from planner.planning import plan
from planner.scenario import parse_scenario
from zsp.scenario import load_scenario
from planner.airspace.streets import (
    HIGHWAY_PRESETS,
    read_geojson,
    read_graphml,
    read_osm,
    read_streets,
    to_geojson,
)

DATA = Path(__file__).parent / "data" / "streets"
BUNDLED = Path(__file__).parent.parent / "planner" / "data" / "osm" / "aguascalientes.osm.pbf"
OAKLAND = DATA / "west-oakland.osm.bz2"
UPPER_WEST_SIDE = DATA / "upper-west-side.graphml"
DIRECTIONS = DATA / "directions.osm"
GEOD = pyproj.Geod(ellps="WGS84")


def _osmium_segments(path: Path, highways: frozenset[str]) -> tuple[set[int], set[tuple[int, int]]]:
    """Independent reading with a plain pyosmium handler: nodes and directed segments of the ways."""

    class Handler(osmium.SimpleHandler):
        def __init__(self) -> None:
            super().__init__()
            self.nodes: set[int] = set()
            self.arcs: set[tuple[int, int]] = set()

        def way(self, way) -> None:
            tags = dict(way.tags)
            if tags.get("highway") not in highways:
                return
            refs = [n.ref for n in way.nodes]
            self.nodes.update(refs)
            oneway = tags.get("oneway") in ("yes", "true", "1") or tags.get("junction") == "roundabout"
            for a, b in zip(refs, refs[1:]):
                self.arcs.add((b, a) if tags.get("oneway") == "-1" else (a, b))
                if not oneway and tags.get("oneway") != "-1":
                    self.arcs.add((b, a))

    handler = Handler()
    handler.apply_file(str(path), locations=True)
    return handler.nodes, handler.arcs


def _assert_geodesic(graph: nx.DiGraph) -> None:
    for u, v, data in graph.edges(data=True):
        lats, lons = zip(*data["geometry"])
        assert data["length_m"] == pytest.approx(GEOD.line_length(lons, lats), abs=0.5)
        assert data["geometry"][0] == (graph.nodes[u]["lat"], graph.nodes[u]["lon"])
        assert data["geometry"][-1] == (graph.nodes[v]["lat"], graph.nodes[v]["lon"])


# --- pinned counts on the bundled and test extracts -------------------------------------------


@pytest.mark.parametrize(
    ("highway", "largest_scc", "raw", "simplified", "length_m"),
    [
        ("main", False, (734, 829), (125, 190), 31_887.6),
        ("main", True, (734, 829), (70, 127), 15_067.9),
        ("drive", True, (1642, 2704), (677, 1401), 96_398.7),
    ],
)
def test_bundled_extract_counts_and_lengths_are_pinned(highway, largest_scc, raw, simplified, length_m):
    graph, report = read_osm(BUNDLED, highway=highway, largest_scc=largest_scc)
    assert (report.raw_nodes, report.raw_arcs) == raw
    assert (graph.number_of_nodes(), graph.number_of_edges()) == simplified == (report.nodes, report.arcs)
    assert report.length_m == pytest.approx(length_m, abs=0.5)
    _assert_geodesic(graph)
    if largest_scc:
        assert nx.is_strongly_connected(graph)


def test_raw_segments_agree_with_an_independent_osmium_reading():
    nodes, arcs = _osmium_segments(BUNDLED, HIGHWAY_PRESETS["main"])
    graph, report = read_osm(BUNDLED, simplify=False)
    assert set(graph) == {str(n) for n in nodes}
    assert set(graph.edges) == {(str(a), str(b)) for a, b in arcs}
    assert report.skipped_refs == 0


def test_largest_scc_reports_what_it_dropped():
    whole, _ = read_osm(BUNDLED, simplify=False)
    graph, report = read_osm(BUNDLED, largest_scc=True)
    component = max(nx.strongly_connected_components(whole), key=len)
    assert set(report.dropped_nodes) == set(whole) - component
    assert report.dropped_arcs == whole.number_of_edges() - whole.subgraph(component).number_of_edges()
    kept_m = math.fsum(length for *_, length in whole.subgraph(component).edges(data="length_m"))
    whole_m = math.fsum(length for *_, length in whole.edges(data="length_m"))
    assert report.dropped_length_m == pytest.approx(whole_m - kept_m, abs=1e-6)
    assert report.length_m == pytest.approx(kept_m, abs=1e-6)
    assert set(graph) <= component
    assert "dropped 360 street nodes and 368 segments" in report.summary()


def test_bz2_osm_xml_is_read():
    nodes, arcs = _osmium_segments(OAKLAND, HIGHWAY_PRESETS["drive"])
    raw, _ = read_osm(OAKLAND, highway="drive", simplify=False)
    assert (raw.number_of_nodes(), raw.number_of_edges()) == (len(nodes), len(arcs)) == (111, 192)
    graph, report = read_streets(OAKLAND, highway="drive")
    assert (report.format, report.nodes, report.arcs) == ("osm", 28, 57)
    assert report.length_m == pytest.approx(math.fsum(d for *_, d in raw.edges(data="length_m")), abs=1e-6)
    _assert_geodesic(graph)


def test_osmnx_graphml_matches_networkx_reading():
    file_graph = nx.read_graphml(UPPER_WEST_SIDE)
    directed = nx.DiGraph()
    for _, _, data in file_graph.edges(data=True):
        directed.add_edge(data["from"], data["to"])
        if data["oneway"] != "True":
            directed.add_edge(data["to"], data["from"])
    assert directed.number_of_edges() == 83
    # A node with one way in and one other way out is a shape point, not an intersection.
    through = [n for n in directed if directed.in_degree(n) == directed.out_degree(n) == 1
               and set(directed.predecessors(n)) != set(directed.successors(n))]
    graph, report = read_graphml(UPPER_WEST_SIDE)
    assert set(graph) == set(directed) - set(through)
    assert (report.nodes, report.arcs) == (46 - len(through), 83 - len(through)) == (43, 80)
    for node, data in graph.nodes(data=True):
        assert (data["lat"], data["lon"]) == (float(file_graph.nodes[node]["lat"]), float(file_graph.nodes[node]["lon"]))
    # OSMnx's own lengths are great-circle on a sphere: the ellipsoid differs by well under 0.5 %.
    osmnx_m = sum(float(d["length"]) * (2 if d["oneway"] != "True" else 1) for *_, d in file_graph.edges(data=True))
    assert report.length_m == pytest.approx(osmnx_m, rel=5e-3)
    _assert_geodesic(graph)


# --- directions ---------------------------------------------------------------------------------


def test_oneway_values_and_roundabouts():
    graph, _ = read_osm(DIRECTIONS, simplify=False)
    arcs = set(graph.edges)
    assert {("1", "2"), ("2", "1"), ("2", "3"), ("3", "2")} <= arcs            # no tag: both ways
    assert ("4", "5") in arcs and ("5", "4") not in arcs                       # oneway=yes
    assert ("7", "6") in arcs and ("6", "7") not in arcs                       # oneway=-1
    assert ("8", "9") in arcs and ("9", "8") not in arcs                       # oneway=1
    assert ("10", "11") in arcs and ("11", "10") not in arcs                   # oneway=true
    ring = [("20", "21"), ("21", "22"), ("22", "23"), ("23", "20")]
    assert all(a in arcs and a[::-1] not in arcs for a in ring)                # junction=roundabout
    assert {("30", "31"), ("31", "30"), ("31", "32"), ("32", "31")} <= arcs    # roundabout, oneway=no
    assert "40" not in graph and ("1", "4") not in arcs                        # footway, building


def test_highway_filter_is_configurable():
    graph, report = read_osm(DIRECTIONS, highway=["footway"], simplify=False)
    assert set(graph.edges) == {("40", "41"), ("41", "40")}
    assert report.highway == ("footway",)


def test_a_one_way_ring_keeps_its_length_and_becomes_two_arcs():
    raw, _ = read_osm(DIRECTIONS, simplify=False)
    graph, _ = read_osm(DIRECTIONS)
    ring = [(u, v, d) for u, v, d in graph.edges(data=True) if u in {"20", "21", "22", "23"}]
    assert sorted((u, v) for u, v, _ in ring) == [("20", "22"), ("22", "20")]
    assert math.fsum(d["length_m"] for *_, d in ring) == pytest.approx(
        math.fsum(raw.edges[a]["length_m"] for a in [("20", "21"), ("21", "22"), ("22", "23"), ("23", "20")]))


def test_geojson_oneway_property_and_shared_positions():
    collection = {"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {"oneway": "yes"},
         "geometry": {"type": "LineString", "coordinates": [[0, 0], [0.001, 0], [0.002, 0]]}},
        {"type": "Feature", "properties": {"oneway": -1},
         "geometry": {"type": "LineString", "coordinates": [[0.002, 0], [0.002, 0.001, 12.0]]}},
        {"type": "Feature", "properties": None,
         "geometry": {"type": "MultiLineString", "coordinates": [[[0, 0], [0, 0.001]], [[0.002, 0], [0.003, 0]]]}},
        {"type": "Feature", "properties": {}, "geometry": {"type": "Point", "coordinates": [5, 5]}},
    ]}
    graph, report = read_geojson(collection, simplify=False)
    ids = {(d["lon"], d["lat"]): n for n, d in graph.nodes(data=True)}
    a, b, c, d, e, f = (ids[p] for p in [(0, 0), (0.001, 0), (0.002, 0), (0.002, 0.001), (0, 0.001), (0.003, 0)])
    assert set(graph.edges) == {(a, b), (b, c), (d, c), (a, e), (e, a), (c, f), (f, c)}
    assert (report.lines, report.format) == (4, "geojson")


def test_geojson_highway_filter_reads_merged_lists():
    """OSMnx edges merged from several ways carry a list of highway values: a GeoDataFrame's GeoJSON
    writes it as a JSON array, or as its text when the list column was made a string to save it."""
    def line(highway, lat):
        return {"type": "Feature", "properties": {"highway": highway},
                "geometry": {"type": "LineString", "coordinates": [[0, lat], [0.001, lat]]}}
    collection = {"type": "FeatureCollection", "features": [
        line(["primary", "residential"], 0), line("['secondary', 'service']", 0.001), line("service", 0.002),
        line({"a": 1}, 0.003), line(None, 0.004)]}
    graph, _ = read_geojson(collection, highway="drive", simplify=False)
    assert sorted({d["lat"] for _, d in graph.nodes(data=True)}) == [0, 0.001]
    graph, _ = read_geojson(collection, highway=["service"], simplify=False)
    assert sorted({d["lat"] for _, d in graph.nodes(data=True)}) == [0.001, 0.002]


# --- simplification properties ------------------------------------------------------------------


@st.composite
def street_collections(draw):
    """Random street segments on a small grid, each one-way (either way) or two-way, as GeoJSON."""
    cells = draw(st.lists(st.tuples(st.integers(0, 4), st.integers(0, 4)), min_size=2, max_size=10, unique=True))
    pairs = draw(st.lists(
        st.tuples(st.integers(0, len(cells) - 1), st.integers(0, len(cells) - 1)).filter(lambda p: p[0] < p[1]),
        min_size=1, max_size=16, unique=True))
    features = []
    for i, j in pairs:
        oneway = draw(st.sampled_from([None, "yes", "-1"]))
        line = [[-102.27 + 0.001 * cells[k][0], 21.87 + 0.001 * cells[k][1]] for k in (i, j)]
        features.append({"type": "Feature", "properties": {"oneway": oneway},
                         "geometry": {"type": "LineString", "coordinates": line}})
    return {"type": "FeatureCollection", "features": features}


@settings(max_examples=150, deadline=None)
@given(street_collections())
def test_simplification_keeps_length_endpoints_geometry_and_reachability(collection):
    raw, _ = read_geojson(collection, simplify=False)
    graph, report = read_geojson(collection)
    # Every raw segment lies in exactly one simplified arc, in order, and lengths add up.
    covered = Counter(pair for *_, chain in graph.edges(data="geometry") for pair in zip(chain, chain[1:]))
    position = {n: (d["lat"], d["lon"]) for n, d in raw.nodes(data=True)}
    assert covered == Counter((position[u], position[v]) for u, v in raw.edges)
    assert report.length_m == pytest.approx(math.fsum(d for *_, d in raw.edges(data="length_m")), abs=1e-6)
    _assert_geodesic(graph)
    # Intersections and dead ends stay.
    for node in raw:
        neighbours = set(raw.predecessors(node)) | set(raw.successors(node))
        if len(neighbours) != 2 or raw.in_degree(node) + raw.out_degree(node) not in (2, 4):
            assert node in graph
    # What could reach what still can.
    for u in graph:
        assert nx.descendants(graph, u) == nx.descendants(raw, u) & set(graph)


# --- the scenario's network field -----------------------------------------------------------------


def test_scenario_network_file_is_relative_to_the_scenario(tmp_path):
    (tmp_path / "streets").mkdir()
    (tmp_path / "streets" / "d.osm").write_bytes(DIRECTIONS.read_bytes())
    scenario_file = tmp_path / "s.json"
    scenario_file.write_text(json.dumps({
        "name": "t", "layers": [{"name": "a", "altitude_m": 100}],
        "network": {"file": "streets/d.osm", "highway": ["primary", "secondary"]},
        "drones": [{"id": "x", "system_id": 1, "origin": "1", "destination": "3"}],
    }))
    scenario = load_scenario(scenario_file)
    ground_ids = {gid for _, gid in scenario.network.graph.nodes}
    assert ground_ids == {"1", "3", "4", "5", "20", "22", "30", "31", "32"}
    geometry = scenario.network.graph.edges[("a", "1"), ("a", "3")]["geometry"]
    assert geometry == ((0.0, 0.0), (0.0, 0.001), (0.0, 0.002))


#: The middle of the bundled extract (west, south, east, north): a district of a city file.
MIDDLE = (-102.285, 21.865, -102.265, 21.875)


def test_a_bbox_keeps_the_street_segments_inside_it(tmp_path, capsys):
    whole, _ = read_osm(BUNDLED, simplify=False)
    west, south, east, north = MIDDLE
    inside = whole.subgraph(n for n, d in whole.nodes(data=True)
                            if west <= d["lon"] <= east and south <= d["lat"] <= north)
    inside = inside.subgraph(n for n in inside if inside.degree(n))        # a node left without a segment goes
    raw, _ = read_osm(BUNDLED, simplify=False, bbox=MIDDLE)
    assert set(raw.edges) == set(inside.edges) and set(raw) == set(inside) and 0 < len(raw) < len(whole)
    graph, report = read_streets(BUNDLED, bbox=MIDDLE, largest_scc=True)
    assert all(west <= d["lon"] <= east and south <= d["lat"] <= north for _, d in graph.nodes(data=True))
    assert report.bbox == MIDDLE and (report.raw_nodes, report.raw_arcs) == (len(raw), raw.number_of_edges())
    (tmp_path / "b.osm.pbf").write_bytes(BUNDLED.read_bytes())
    (tmp_path / "s.json").write_text(json.dumps({
        "name": "t", "layers": [{"name": "a", "altitude_m": 100}],
        "network": {"file": "b.osm.pbf", "bbox": list(MIDDLE), "largest_scc": True}, "drones": []}))
    assert {gid for _, gid in load_scenario(tmp_path / "s.json").network.graph} == set(graph)
    assert main(["streets", str(BUNDLED), "--bbox", *map(str, MIDDLE), "--largest-scc", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["nodes"] == graph.number_of_nodes()


@pytest.mark.parametrize(("bbox", "message"), [
    ((10, 0, 5, 1), "bbox: west 10 is not below east 5"),
    ((0, 1, 1, 0), "bbox: south 1 is not below north 0"),
    ((-181, 0, 1, 1), r"bbox: west -181 is outside \[-180, 180\]"),
    ((0, 0, 1, float("nan")), r"bbox: north nan is outside \[-90, 90\]"),
    ((0, 0, 1), r"bbox: expected \[west, south, east, north\]"),
    ((0, 0, 1, 1), "no street lines with highway in .* inside bbox"),
])
def test_a_bad_or_empty_bbox_is_a_street_data_error_naming_it(bbox, message):
    with pytest.raises(StreetDataError, match=message):
        read_streets(BUNDLED, bbox=bbox)


def test_a_drone_end_the_street_import_left_out_is_told_why(tmp_path):
    """An OSM node id picked on a map is often a shape point of its street, was dropped with a small
    component, or lies outside the network's bbox: the drone's error says which, not only that the id is
    not in the network."""
    (tmp_path / "d.osm").write_bytes(DIRECTIONS.read_bytes())
    (tmp_path / "b.osm.pbf").write_bytes(BUNDLED.read_bytes())
    _, report = read_osm(BUNDLED, largest_scc=True)
    raw, _ = read_osm(DIRECTIONS, simplify=False)
    assert "2" in raw                                           # a street node of the file, between 1 and 3
    full, _ = read_osm(BUNDLED)
    lon, lat = (sorted(d[key] for _, d in full.nodes(data=True)) for key in ("lon", "lat"))
    west_half = [lon[0], lat[0], lon[len(lon) // 2], lat[-1]]
    east = next(str(n) for n, d in full.nodes(data=True) if d["lon"] > west_half[2])
    cases = [({"file": "d.osm"}, "2", "a shape point of a street"),
             ({"file": "b.osm.pbf", "largest_scc": True}, report.dropped_nodes[0], "network.largest_scc dropped it"),
             ({"file": "b.osm.pbf", "bbox": west_half}, east,
              f"outside network.bbox {west_half}: the import kept only the streets inside it")]
    for network, origin, why in cases:
        (tmp_path / "s.json").write_text(json.dumps({
            "name": "t", "layers": [{"name": "a", "altitude_m": 100}], "network": network,
            "drones": [{"id": "x", "system_id": 1, "origin": origin, "destination": "nowhere"}]}))
        [drone_plan] = plan(load_scenario(tmp_path / "s.json").airspace)
        assert drone_plan.error.startswith(f"origin node {origin!r} not in network (")
        assert why in drone_plan.error


@pytest.mark.parametrize(
    ("network", "message"),
    [
        ({"file": 3}, "network.file: expected a non-empty string"),
        ({"file": "d.osm", "highway": [1]}, "network.highway[0]: expected a non-empty string"),
        ({"file": "d.osm", "largest_scc": "yes"}, "network.largest_scc: expected a bool"),
        ({"file": "d.osm", "bbox": [0, 0, 1, "1"]}, "network.bbox[3]: expected a number"),
        ({"file": "d.osm", "simplify": False}, "network.simplify: unknown field"),
    ],
)
def test_scenario_network_field_errors(network, message):
    with pytest.raises(ScenarioError, match=message.replace("[", r"\[").replace("]", r"\]")):
        parse_scenario({"name": "t", "layers": [{"name": "a", "altitude_m": 100}], "network": network,
                        "drones": []}, source="s.json", base_dir=DATA)


def test_scenario_network_file_error_names_the_file(tmp_path):
    with pytest.raises(StreetDataError, match=r"missing\.osm\.pbf: no such file"):
        parse_scenario({"name": "t", "layers": [{"name": "a", "altitude_m": 100}],
                        "network": {"file": "missing.osm.pbf"}, "drones": []}, source="s.json", base_dir=tmp_path)


# --- bad files ----------------------------------------------------------------------------------


def _osm_xml(nodes: dict[int, tuple[float, float]], way: list[int]) -> str:
    """A small OSM XML document: ``nodes`` id → (lat, lon) and one primary way through ``way``."""
    return "".join([
        '<osm version="0.6">',
        *(f'<node id="{n}" version="1" lat="{lat}" lon="{lon}"/>' for n, (lat, lon) in nodes.items()),
        '<way id="1" version="1">', *(f'<nd ref="{n}"/>' for n in way), '<tag k="highway" v="primary"/></way>',
        "</osm>",
    ])


def test_a_way_is_split_where_an_extract_lost_its_nodes(tmp_path):
    path = tmp_path / "clipped.osm"
    path.write_text(_osm_xml({1: (0, 0), 2: (0, 0.001), 4: (0, 0.003), 5: (0, 0.004)}, [1, 2, 3, 4, 5, 6]))
    graph, report = read_osm(path, simplify=False)
    assert set(graph.edges) == {("1", "2"), ("2", "1"), ("4", "5"), ("5", "4")}
    assert report.skipped_refs == 2


def _truncated_pbf(path: Path) -> None:
    path.write_bytes(BUNDLED.read_bytes()[:20_000])


def _geojson(data) -> callable:
    return lambda path: path.write_text(json.dumps(data))


_LINE = {"type": "LineString", "coordinates": [[0, 0], [0, 1]]}
BAD_FILES = [
    ("missing.osm.pbf", None, "no such file"),
    ("empty.osm.pbf", lambda p: p.write_bytes(b""), "the file is empty"),
    ("truncated.osm.pbf", _truncated_pbf, "cannot read OpenStreetMap data: PBF error"),
    ("garbage.osm.pbf", lambda p: p.write_bytes(b"not a pbf file at all"), "cannot read OpenStreetMap data"),
    ("cut.osm", lambda p: p.write_text('<osm version="0.6"><node id="1" lat="0" lon="0"'),
     "cannot read OpenStreetMap data"),
    ("compressed.osm.bz2", lambda p: p.write_bytes(bz2.compress(b"<osm>")[:-10]), "cannot read OpenStreetMap data"),
    ("badlat.osm", lambda p: p.write_text('<osm version="0.6"><node id="1" version="1" lat="f.0" lon="0"/></osm>'),
     "cannot read OpenStreetMap data: wrong format for coordinate"),
    ("badversion.osm", lambda p: p.write_text('<osm version="0.6"><node id="1" version="1e999" lat="0" lon="0"/></osm>'),
     "cannot read OpenStreetMap data: illegal version"),
    ("nothing.osm", lambda p: p.write_text('<osm version="0.6"><node id="1" version="1" lat="0" lon="0"/></osm>'),
     "no street lines with highway in"),
    ("range.osm", lambda p: p.write_text(_osm_xml({1: (0, 0), 2: (95, 0.001)}, [1, 2])),
     "node 2: coordinates out of range: lat 95.0, lon 0.001"),
    ("streets.txt", lambda p: p.write_text("x"), "cannot tell the street-data format"),
    ("points.geojson", _geojson({"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {}, "geometry": {"type": "Point", "coordinates": [0, 0]}}]}),
     "no LineString or MultiLineString features"),
    ("range.geojson", _geojson({"type": "FeatureCollection", "features": [
        {"type": "Feature", "geometry": {"type": "LineString", "coordinates": [[0, 0], [10, 95]]}}]}),
     r"features\[0\]\.geometry\.coordinates\[1\]: coordinates out of range: lat 95.0, lon 10.0"),
    ("short.geojson", _geojson({"type": "FeatureCollection", "features": [
        {"type": "Feature", "geometry": {"type": "LineString", "coordinates": [[0, 0]]}}]}),
     "at least two positions"),
    ("position.geojson", _geojson({"type": "FeatureCollection", "features": [
        {"type": "Feature", "geometry": {"type": "LineString", "coordinates": [[0, 0], ["a", 1]]}}]}),
     r"expected \[lon, lat\]"),
    ("feature.geojson", _geojson({"type": "Feature", "geometry": _LINE}), "expected a GeoJSON FeatureCollection"),
    ("broken.geojson", lambda p: p.write_text('{"type": "FeatureCollection", '), "line 1 column 31: invalid JSON"),
    ("latin1.geojson", lambda p: p.write_bytes(b'{"name": "\xe9"}'), "not UTF-8"),
    ("broken.graphml", lambda p: p.write_text("<graphml><graph>"), "cannot read GraphML"),
    ("nopos.graphml", lambda p: nx.write_graphml(nx.path_graph(2), p), "node '0': no position"),
]


@pytest.mark.parametrize(("name", "make", "message"), BAD_FILES, ids=[case[0] for case in BAD_FILES])
def test_bad_files_raise_street_data_errors_naming_the_file(tmp_path, name, make, message):
    path = tmp_path / name
    if make is not None:
        make(path)
    with pytest.raises(StreetDataError, match=message) as caught:
        read_streets(path)
    assert str(caught.value).startswith(f"{path}: ")


def test_bad_arguments():
    with pytest.raises(StreetDataError, match="unknown preset 'roads'"):
        read_osm(DIRECTIONS, highway="roads")
    with pytest.raises(StreetDataError, match="unknown street-data format 'shp'"):
        read_streets(DIRECTIONS, format="shp")
    with pytest.raises(StreetDataError, match="expected a preset name or non-empty strings"):
        read_osm(DIRECTIONS, highway=[])


def _osmnx_style_multidigraph(path: Path) -> None:
    """A directed OSMnx-style GraphML: x/y in lon/lat, WKT geometry, parallel edges, a merged highway list."""
    graph = nx.MultiDiGraph(crs="epsg:4326")
    graph.add_node(1, x=0.0, y=0.0)
    graph.add_node(2, x=0.002, y=0.0)
    graph.add_edge(1, 2, highway="secondary", geometry="LINESTRING (0 0, 0.001 0.0005, 0.002 0)")
    graph.add_edge(1, 2, highway="secondary", geometry="LINESTRING (0 0, 0.001 -0.0005, 0.002 0)")
    graph.add_edge(2, 1, highway="['primary', 'residential']")
    nx.write_graphml(graph, path)


def test_directed_graphml_keeps_parallel_streets(tmp_path):
    path = tmp_path / "parallel.graphml"
    _osmnx_style_multidigraph(path)
    graph, report = read_graphml(path)
    assert (report.raw_nodes, report.raw_arcs) == (4, 5)
    # Two streets from 1 to 2: one stays a single arc, the other keeps its middle point as a node.
    assert graph.number_of_nodes() == 3 and graph.number_of_edges() == 4
    assert report.length_m == pytest.approx(
        geodesic_length([(0, 0), (0.0005, 0.001), (0, 0.002)]) + geodesic_length([(0, 0), (-0.0005, 0.001), (0, 0.002)])
        + geodesic_length([(0, 0.002), (0, 0)]), abs=1e-6)
    assert list(graph.edges["2", "1"]["geometry"]) == [(0.0, 0.002), (0.0, 0.0)]
    _assert_geodesic(graph)
    only, _ = read_graphml(path, highway=["residential"])
    assert list(only.edges) == [("2", "1")]


def test_multilinestring_errors_name_the_part():
    collection = {"type": "FeatureCollection", "features": [{"type": "Feature", "geometry": {
        "type": "MultiLineString", "coordinates": [[[0, 0], [0, 1]], [[0, 0], [0, -91]]]}}]}
    with pytest.raises(StreetDataError, match=r"features\[0\]\.geometry\.coordinates\[1\]\[1\]: coordinates out of range"):
        read_geojson(collection)


def test_zsp_streets_reports_the_import(capsys):
    assert main(["streets", str(BUNDLED), "--largest-scc", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert (report["nodes"], report["arcs"], len(report["dropped_nodes"]), report["dropped_arcs"]) == (70, 127, 360, 368)
    assert main(["streets", str(DIRECTIONS), "--highway", "footway", "primary"]) == 0
    assert capsys.readouterr().out.startswith("directions.osm: 9 street nodes and 10 segments → 6 nodes and 6 arcs")
    assert main(["streets", str(DIRECTIONS), "--geojson"]) == 0
    _same_network(read_osm(DIRECTIONS).graph, read_geojson(json.loads(capsys.readouterr().out)).graph)
    assert main(["streets", str(DATA / "missing.osm")]) == 2
    assert capsys.readouterr().err.strip().endswith("missing.osm: no such file")


_JSON = st.recursive(
    st.none() | st.booleans() | st.integers(-200, 200) | st.floats(allow_nan=True) | st.text(max_size=5),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=5), inner, max_size=3),
    max_leaves=12,
)
_GEOMETRY_TYPES = st.sampled_from(["LineString", "MultiLineString", "Point", "Polygon", "MultiPolygon", None])
_POSITIONS = st.lists(st.lists(st.floats(-200, 200) | st.integers(-200, 200), max_size=4), max_size=6)
_COORDINATES = _POSITIONS | st.lists(_POSITIONS, max_size=3) | st.lists(st.lists(_POSITIONS, max_size=2), max_size=2)


@st.composite
def almost_geojson(draw):
    """FeatureCollections whose features are nearly right: real type names, arbitrary coordinates."""
    features = draw(st.lists(st.fixed_dictionaries(
        {"type": st.just("Feature"),
         "geometry": st.fixed_dictionaries({"type": _GEOMETRY_TYPES, "coordinates": _COORDINATES | _JSON}) | _JSON},
        optional={"properties": _JSON}), max_size=3))
    return {"type": "FeatureCollection", "features": features}


@settings(max_examples=200, deadline=None)
@given(almost_geojson())
def test_fuzzed_geojson_raises_only_street_data_errors(collection):
    for reader in (read_geojson, read_areas):
        try:
            reader(collection)
        except StreetDataError:
            pass


def _same_network(a: nx.DiGraph, b: nx.DiGraph) -> None:
    assert dict(a.nodes(data=True)) == dict(b.nodes(data=True))
    assert {(u, v): d["geometry"] for u, v, d in a.edges(data=True)} == {
        (u, v): d["geometry"] for u, v, d in b.edges(data=True)}
    for u, v, length in a.edges(data="length_m"):
        assert b.edges[u, v]["length_m"] == pytest.approx(length, abs=1e-6)


@pytest.mark.parametrize("path", [BUNDLED, UPPER_WEST_SIDE], ids=["osm", "graphml"])
def test_to_geojson_reads_back_as_the_same_network(path, tmp_path):
    graph, _ = read_streets(path, highway="drive" if path == BUNDLED else None)
    out = tmp_path / "network.geojson"
    out.write_text(json.dumps(to_geojson(graph)))
    _same_network(graph, read_geojson(out).graph)


def _grid_line(oneway, *cells):
    return {"type": "Feature", "properties": {"oneway": oneway}, "geometry": {
        "type": "LineString", "coordinates": [[-102.27 + 0.001 * x, 21.87 + 0.001 * y] for x, y in cells]}}


# A ring n0 → n4 → shape point → n0 whose middle point simplification keeps: once n4 is written as a
# named Point and the shape point is renamed on reading back, the choice must not move to it.
_RENAMED_RING = {"type": "FeatureCollection", "features": [
    _grid_line(None, (0, 1), (0, 2)), _grid_line(None, (0, 1), (0, 3)), _grid_line(None, (0, 2), (0, 3)),
    _grid_line("-1", (0, 0), (1, 2)), _grid_line("yes", (0, 1), (1, 1)), _grid_line("-1", (1, 0), (1, 1)),
    _grid_line("yes", (0, 0), (0, 1)), _grid_line("yes", (0, 1), (1, 2))]}


@settings(max_examples=100, deadline=None)
@given(street_collections())
@example(_RENAMED_RING)
def test_to_geojson_round_trip_of_random_streets(collection):
    for simplify in (True, False):
        graph, _ = read_geojson(collection, simplify=simplify)
        _same_network(graph, read_geojson(json.loads(json.dumps(to_geojson(graph)))).graph)


def test_named_points_name_nodes_and_must_be_unique():
    line = {"type": "Feature", "geometry": {"type": "LineString", "coordinates": [[0, 0], [0, 0.001], [0, 0.002]]}}

    def point(node, lon_lat):
        return {"type": "Feature", "properties": {"id": node}, "geometry": {"type": "Point", "coordinates": lon_lat}}

    graph, _ = read_geojson({"type": "FeatureCollection", "features": [
        point("home", [0, 0]), point(7, [0, 0.002]), point("nowhere", [1, 1]), line]})
    assert set(graph.edges) == {("home", "7"), ("7", "home")}
    named_shape_point, _ = read_geojson({"type": "FeatureCollection", "features": [point("mid", [0, 0.001]), line]})
    assert set(named_shape_point.edges) == {("n0", "mid"), ("mid", "n0"), ("mid", "n1"), ("n1", "mid")}
    with pytest.raises(StreetDataError, match=r"features\[1\]\.properties\.id: 'a' already names features\[0\]"):
        read_geojson({"type": "FeatureCollection", "features": [point("a", [0, 0]), point("a", [0, 0.002]), line]})
    with pytest.raises(StreetDataError, match=r"features\[1\]: a second Point at the position of node 'a'"):
        read_geojson({"type": "FeatureCollection", "features": [point("a", [0, 0]), point("b", [0, 0]), line]})
    with pytest.raises(StreetDataError, match=r"features\[0\]\.properties\.id: expected a string or an integer"):
        read_geojson({"type": "FeatureCollection", "features": [point(1.5, [0, 0]), line]})


def test_gzip_osm_xml_reads_like_the_plain_file(tmp_path):
    path = tmp_path / "directions.osm.gz"
    path.write_bytes(gzip.compress(DIRECTIONS.read_bytes()))
    _same_network(read_streets(DIRECTIONS).graph, read_streets(path).graph)


def test_a_largest_component_without_a_street_is_refused_naming_the_filter():
    """Way 104 is the only trunk street and one-way: no two of its nodes are joined both ways."""
    with pytest.raises(StreetDataError, match=r"no street left in the largest strongly connected component .*"
                                              r"\['trunk'\]"):
        read_osm(DIRECTIONS, highway=["trunk"], largest_scc=True)
    assert read_osm(DIRECTIONS, highway=["trunk"]).graph.number_of_edges() == 1
