"""Ground networks from real street data: OpenStreetMap, GeoJSON and OSMnx GraphML files.

Every reader builds the same *segment graph* first (one node per OSM node or shape point, one arc
per street segment and direction), then simplifies it to the intersection graph: chains of degree-2
shape points merge into one arc that keeps the street's polyline as its ``geometry``, so a drone
flying the arc follows the street.  Arc lengths are geodesic (``pyproj.Geod`` on WGS84), in metres.

The result is the ground network of docs/ARCHITECTURE.md: a ``networkx.DiGraph`` keyed by ground id
(a string: the OSM node id, the GraphML node id, or for GeoJSON a Point's ``id`` or ``n<k>``), node
attributes ``lat`` and ``lon``, arc attributes ``length_m`` and ``geometry`` (``(lat, lon)`` pairs,
endpoints included), graph attributes ``source``, ``format``, ``dropped_nodes`` (left out by
``largest_scc``), ``shape_points`` (merged into arcs), ``bbox`` and ``outside_bbox`` (the street nodes
it cut), returned together with an :class:`ImportReport`.

Directions: ``oneway=yes|1|true`` is one-way along the line, ``oneway=-1`` against it, and
``junction=roundabout|circular`` is one-way along it unless ``oneway=no``; everything else is
two-way.  The same properties are honoured on GeoJSON features.
"""

from __future__ import annotations

import itertools
import json
import math
from collections import defaultdict
from collections.abc import Collection, Hashable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import networkx as nx
import numpy as np
import osmium
import pyproj
import shapely.wkt
from shapely.errors import ShapelyError

from planner.errors import StreetDataError
from planner.airspace.geo import pair_distances
from planner.airspace.options import FORMATS, HIGHWAY_PRESETS

__all__ = [
    "HIGHWAY_PRESETS",
    "ImportReport",
    "Streets",
    "keep_largest_scc",
    "read_geojson",
    "read_graphml",
    "read_osm",
    "read_streets",
    "to_geojson",
    "to_intersection_graph",
]

_SUFFIXES = {
    ".osm": "osm", ".pbf": "osm", ".bz2": "osm", ".gz": "osm", ".o5m": "osm", ".opl": "osm",
    ".geojson": "geojson", ".json": "geojson",
    ".graphml": "graphml",
}
_ONEWAY_FORWARD = frozenset({"yes", "1", "true"})
_ONEWAY_REVERSE = frozenset({"-1"})
_ROUNDABOUTS = frozenset({"roundabout", "circular"})
_UNDEFINED_COORDINATE = osmium.osm.Location().x   # a way's node that is not in the file


@dataclass(frozen=True)
class ImportReport:
    """What an import read, kept and dropped.

    ``raw_*`` count the segment graph (every street node / shape point, one arc per segment and
    direction), ``nodes``/``arcs`` the graph returned; ``dropped_*`` the segment-graph nodes, arcs
    and length that :func:`keep_largest_scc` removed before simplification (empty unless asked).
    ``skipped_refs`` counts way node references without a usable location (an extract's clipped
    ends); the way is split there. With a ``bbox`` the segment graph is what lies inside it.
    """

    source: str
    format: str
    lines: int
    raw_nodes: int
    raw_arcs: int
    nodes: int
    arcs: int
    length_m: float
    skipped_refs: int = 0
    dropped_nodes: tuple[str, ...] = ()
    dropped_arcs: int = 0
    dropped_length_m: float = 0.0
    highway: tuple[str, ...] | None = field(default=None)
    bbox: tuple[float, float, float, float] | None = None

    def summary(self) -> str:
        """One line for a terminal: what was read, what was kept, what was dropped."""
        text = (
            f"{Path(self.source).name}: {self.raw_nodes} street nodes and {self.raw_arcs} segments → "
            f"{self.nodes} nodes and {self.arcs} arcs, {self.length_m / 1000:.1f} km"
        )
        if self.dropped_nodes or self.dropped_arcs:
            text += (
                f"; dropped {len(self.dropped_nodes)} street nodes and {self.dropped_arcs} segments "
                f"({self.dropped_length_m / 1000:.1f} km) outside the largest strongly connected component"
            )
        return text


class Streets(NamedTuple):
    """An imported ground network and the report of its import (unpacks as ``graph, report``)."""

    graph: nx.DiGraph
    report: ImportReport


@dataclass
class _Lines:
    """The street lines a reader found, as a segment graph under construction."""

    source: str
    graph: nx.DiGraph = field(default_factory=nx.DiGraph)
    lines: int = 0
    skipped_refs: int = 0
    #: Nodes the file names itself (GeoJSON Points): simplification keeps them as nodes.
    named: frozenset[str] = frozenset()
    #: ``(west, south, east, north)``: only the street nodes inside are kept (:func:`_finish`).
    bbox: tuple[float, float, float, float] | None = None

    def add_node(self, node: str, lat: float, lon: float, where: str) -> None:
        _check_position(self.source, where, lat, lon)
        self.graph.add_node(node, lat=lat, lon=lon)

    def add_line(self, nodes: Sequence[str], direction: int) -> None:
        """Add a line through already-added ``nodes``: direction 1 along, -1 against, 0 both ways."""
        self.lines += 1
        for tail, head in zip(nodes, nodes[1:]):
            if tail == head:
                continue
            if direction >= 0:
                self.graph.add_edge(tail, head)
            if direction <= 0:
                self.graph.add_edge(head, tail)


# --------------------------------------------------------------------------------------------
# Public entry points


def read_streets(
    path: str | Path,
    *,
    format: str | None = None,
    highway: str | Collection[str] | None = None,
    simplify: bool = True,
    largest_scc: bool = False,
    bbox: Sequence[float] | None = None,
) -> Streets:
    """Import the street network in ``path`` as a ground network.

    Parameters
    ----------
    path : the file; ``.osm``, ``.osm.bz2``, ``.osm.pbf`` (OSM), ``.geojson``/``.json``, ``.graphml``.
    format : ``"osm"``, ``"geojson"`` or ``"graphml"``; guessed from the file name when ``None``.
    highway : a preset name (:data:`HIGHWAY_PRESETS`) or the ``highway`` values to keep. ``None``
        keeps the main roads of an OSM file and every line of a GeoJSON or GraphML file.
    simplify : merge chains of shape points into arcs between intersections.
    largest_scc : keep only the largest strongly connected component (see the report's ``dropped_*``).
    bbox : ``(west, south, east, north)`` in degrees: keep only the street nodes inside it (edges
        included), a district of a city file; a street that leaves it ends at its last node inside.

    Raises
    ------
    StreetDataError : a missing, empty or unreadable file, an unknown format or highway preset,
        coordinates out of range, a bad bbox, or no street left after filtering. The message names the file.
    """
    path = Path(path)
    kind = format if format is not None else guess_format(path)
    if kind not in FORMATS:
        raise StreetDataError(f"{path}: unknown street-data format {kind!r} (use one of {', '.join(FORMATS)})")
    reader = {"osm": read_osm, "geojson": read_geojson, "graphml": read_graphml}[kind]
    return reader(path, highway=highway, simplify=simplify, largest_scc=largest_scc, bbox=bbox)


def guess_format(path: str | Path) -> str:
    """The format of a street-data file from its name (``.osm.pbf`` → ``"osm"``)."""
    path = Path(path)
    for suffix in reversed(path.suffixes):
        if suffix.lower() in _SUFFIXES:
            return _SUFFIXES[suffix.lower()]
    raise StreetDataError(
        f"{path}: cannot tell the street-data format from the file name "
        f"(use .osm, .osm.bz2, .osm.pbf, .geojson or .graphml, or give the format)"
    )


def read_osm(
    path: str | Path,
    *,
    highway: str | Collection[str] | None = None,
    simplify: bool = True,
    largest_scc: bool = False,
    bbox: Sequence[float] | None = None,
) -> Streets:
    """Import the ways of an OpenStreetMap file (XML, bz2/gz-compressed XML or PBF) via pyosmium.

    Only ways whose ``highway`` tag is in the filter are read (default: the ``main`` preset).
    """
    path = _existing_file(path)
    wanted = _highway_filter(path, "main" if highway is None else highway)
    lines = _Lines(str(path), bbox=_bbox(path, bbox))
    processor = (
        osmium.FileProcessor(_osmium_file(path), osmium.osm.NODE | osmium.osm.WAY)
        .with_locations()
        .with_filter(osmium.filter.EntityFilter(osmium.osm.WAY))
        .with_filter(osmium.filter.KeyFilter("highway"))
    )
    try:
        for way in processor:
            if way.tags.get("highway") not in wanted:
                continue
            direction = _direction(way.tags.get("oneway"), way.tags.get("junction"))
            for piece in _located_pieces(lines, way):
                lines.add_line(piece, direction)
    except StreetDataError:
        raise
    except (RuntimeError, ValueError, osmium.InvalidLocationError) as exc:  # libosmium's parse errors
        raise StreetDataError(f"{path}: cannot read OpenStreetMap data: {exc}") from exc
    return _finish(lines, "osm", wanted, simplify=simplify, largest_scc=largest_scc)


def _osmium_file(path: Path) -> osmium.io.File:
    """The file for libosmium, its format told from the content when the name does not tell it.

    libosmium picks the format from the file name alone, so ``--format osm`` on ``extract.xml`` or
    a name without a suffix needs the format given: PBF, bzip2- or gzip-compressed XML, or XML.
    """
    name = path.name.lower()
    if name.endswith((".osm", ".osm.pbf", ".pbf", ".osm.bz2", ".osm.gz", ".osc", ".osc.gz", ".osc.bz2")):
        return osmium.io.File(str(path))
    with path.open("rb") as handle:
        head = handle.read(16)
    if head.startswith(b"BZh"):
        kind = "osm.bz2"
    elif head.startswith(b"\x1f\x8b"):
        kind = "osm.gz"
    elif b"OSMHeader" in head:
        kind = "pbf"
    else:
        kind = "osm"
    return osmium.io.File(str(path), kind)


def read_geojson(
    source: str | Path | Mapping[str, Any],
    *,
    highway: str | Collection[str] | None = None,
    simplify: bool = True,
    largest_scc: bool = False,
    bbox: Sequence[float] | None = None,
) -> Streets:
    """Import the LineString and MultiLineString features of a GeoJSON FeatureCollection (RFC 7946).

    Lines meet where they share a position (exact to 1e-7 degrees, about a centimetre).  A node is
    named by the ``id`` property of a Point feature at its position (as :func:`to_geojson` writes),
    otherwise ``n0``, ``n1``, ... in order of first appearance.  A named node stays a node even where
    it is only a shape point, so that simplification cannot rename or drop it: the network
    :func:`to_geojson` writes reads back as it is.  ``source`` is a file or the decoded
    FeatureCollection.  A ``highway`` filter keeps only features whose ``highway`` property is in it.
    """
    name, features = read_features(source)
    wanted = _highway_filter(name, highway) if highway is not None else None
    lines = _Lines(name, bbox=_bbox(name, bbox))
    ids = _named_points(name, features)
    taken = frozenset(ids.values())
    lines.named = taken
    unnamed = (f"n{k}" for k in itertools.count() if f"n{k}" not in taken)
    found_lines = False
    for index, feature in enumerate(features):
        where = f"features[{index}]"
        geometry = feature.get("geometry") if isinstance(feature, Mapping) else None
        if not isinstance(geometry, Mapping) or geometry.get("type") not in ("LineString", "MultiLineString"):
            continue
        found_lines = True
        properties = feature.get("properties") or {}
        if not isinstance(properties, Mapping):
            raise StreetDataError(f"{name}: {where}.properties: expected an object, got {properties!r}")
        if wanted is not None and not wanted & _highways(properties.get("highway")):
            continue
        direction = _direction(_tag(properties.get("oneway")), _tag(properties.get("junction")))
        for part_where, part in _line_parts(name, f"{where}.geometry", geometry):
            nodes = []
            for position_index, position in enumerate(part):
                at = f"{part_where}[{position_index}]"
                lon, lat = lon_lat(name, at, position)
                key = _position_key(lat, lon)
                if key not in ids:
                    ids[key] = next(unnamed)
                if ids[key] not in lines.graph:
                    lines.add_node(ids[key], lat, lon, at)
                nodes.append(ids[key])
            lines.add_line(nodes, direction)
    if not found_lines:
        raise StreetDataError(f"{name}: no LineString or MultiLineString features")
    return _finish(lines, "geojson", wanted, simplify=simplify, largest_scc=largest_scc)


def read_graphml(
    path: str | Path,
    *,
    highway: str | Collection[str] | None = None,
    simplify: bool = True,
    largest_scc: bool = False,
    bbox: Sequence[float] | None = None,
) -> Streets:
    """Import an OSMnx GraphML file (read by networkx).

    A directed graph gives one arc per edge; an undirected one (e.g. ``ox.get_undirected``) gives
    both directions unless the edge is ``oneway``, then only ``from`` → ``to``.  Positions are the
    nodes' ``lon``/``lat`` attributes if present, else ``x``/``y`` in the graph's ``crs``; edge
    ``geometry`` (WKT, same CRS) becomes shape points. Lengths are recomputed geodesically.
    """
    path = _existing_file(path)
    box = _bbox(path, bbox)
    try:
        graph = nx.read_graphml(path)
    except Exception as exc:  # noqa: BLE001 - xml, networkx and value errors all mean "unreadable"
        raise StreetDataError(f"{path}: cannot read GraphML: {exc}") from exc
    wanted = _highway_filter(path, highway) if highway is not None else None
    to_wgs84 = _transformer(path, graph.graph.get("crs"))
    lines = _Lines(str(path), bbox=box)
    for node, data in graph.nodes(data=True):
        lon, lat = _graphml_position(path, node, data, to_wgs84)
        lines.add_node(str(node), lat, lon, f"node {node!r}")
    edges = graph.edges(keys=True, data=True) if graph.is_multigraph() else (
        (u, v, 0, d) for u, v, d in graph.edges(data=True)
    )
    for u, v, key, data in edges:
        if wanted is not None and not wanted & _highways(data.get("highway")):
            continue
        tail, head, direction = _graphml_direction(graph, u, v, data)
        shape = _graphml_shape(path, lines, tail, head, key, data, to_wgs84)
        lines.add_line([tail, *shape, head], direction)
    return _finish(lines, "graphml", wanted, simplify=simplify, largest_scc=largest_scc)


def to_geojson(graph: nx.DiGraph) -> dict[str, Any]:
    """A ground network as a GeoJSON FeatureCollection that :func:`read_geojson` reads back as it is.

    Every node is a Point with its ground id as the ``id`` property; every arc a one-way LineString
    along its geometry with ``from``, ``to`` and ``length_m``.  For GIS tools and hand-made scenarios.
    """
    points = [
        {"type": "Feature", "properties": {"id": str(node)},
         "geometry": {"type": "Point", "coordinates": [data["lon"], data["lat"]]}}
        for node, data in graph.nodes(data=True)
    ]
    arcs = [
        {"type": "Feature",
         "properties": {"from": str(u), "to": str(v), "length_m": data["length_m"], "oneway": "yes"},
         "geometry": {"type": "LineString", "coordinates": [[lon, lat] for lat, lon in data["geometry"]]}}
        for u, v, data in graph.edges(data=True)
    ]
    return {"type": "FeatureCollection", "features": points + arcs}


# --------------------------------------------------------------------------------------------
# Simplification and components


def to_intersection_graph(segments: nx.DiGraph, keep: Collection[Hashable] = ()) -> nx.DiGraph:
    """Merge chains of shape points into arcs between intersections, keeping geometry and length.

    A node stays if it is a dead end, a source or sink, has other than two distinct neighbours, or
    is where a one-way chain meets a two-way one (OSMnx's rule).  Each chain between kept nodes
    becomes one arc whose ``geometry`` lists every point (``shape_ids`` their ids, where an
    elevations file may give the ground between intersections) and whose ``length_m`` is the sum of its
    segments'.  Where two chains would join the same ordered pair of nodes (a loop, parallel roads)
    or a chain would close on itself, a middle shape point is kept as well, so no street is lost.
    The nodes in ``keep`` (a file's named nodes) stay whatever their neighbours.
    ``segments`` needs ``lat``/``lon`` on nodes and ``length_m`` on arcs.
    """
    kept = {node for node in segments if node in keep or _is_intersection(segments, node)}
    while True:
        chains = _chains(segments, kept)
        extra = _collision_points(chains)
        if not extra:
            break
        kept |= extra
    graph = nx.DiGraph()
    graph.add_nodes_from((node, segments.nodes[node]) for node in segments if node in kept)
    for chain in chains:
        graph.add_edge(
            chain[0],
            chain[-1],
            length_m=math.fsum(segments.edges[a, b]["length_m"] for a, b in zip(chain, chain[1:])),
            geometry=tuple((segments.nodes[n]["lat"], segments.nodes[n]["lon"]) for n in chain),
            shape_ids=tuple(chain),
        )
    return graph


def keep_largest_scc(graph: nx.DiGraph) -> tuple[nx.DiGraph, tuple[Hashable, ...], int, float]:
    """The largest strongly connected component of ``graph`` (of equal ones, the first in graph order).

    Returns the component as a new graph, the dropped nodes (in graph order), the number of dropped
    arcs and their total ``length_m``.
    """
    if graph.number_of_nodes() == 0:
        return graph.copy(), (), 0, 0.0
    order = {node: index for index, node in enumerate(graph)}
    best = max(nx.strongly_connected_components(graph), key=lambda c: (len(c), -min(order[n] for n in c)))
    kept = graph.subgraph(node for node in graph if node in best).copy()
    dropped_nodes = tuple(node for node in graph if node not in best)
    dropped = [d["length_m"] for u, v, d in graph.edges(data=True) if not kept.has_edge(u, v)]
    return kept, dropped_nodes, len(dropped), math.fsum(dropped)


def _is_intersection(graph: nx.DiGraph, node: Hashable) -> bool:
    predecessors, successors = set(graph.predecessors(node)), set(graph.successors(node))
    if node in successors or not predecessors or not successors:
        return True
    if len(predecessors | successors) != 2:
        return True
    return len(predecessors) + len(successors) not in (2, 4)


def _chains(graph: nx.DiGraph, kept: set[Hashable]) -> list[tuple[Hashable, ...]]:
    """Every maximal path between kept nodes; rings without a kept node get their first node kept."""
    chains: list[tuple[Hashable, ...]] = []
    covered: set[tuple[Hashable, Hashable]] = set()
    starts: Iterable[Hashable] = [node for node in graph if node in kept]
    while True:
        for start in starts:
            for first in graph.successors(start):
                chain = [start, first]
                while chain[-1] not in kept:
                    chain.append(next(n for n in graph.successors(chain[-1]) if n != chain[-2]))
                covered.update(zip(chain, chain[1:]))
                chains.append(tuple(chain))
        ring_nodes = [node for node in graph if any((node, s) not in covered for s in graph.successors(node))]
        if not ring_nodes:
            return chains
        kept.add(ring_nodes[0])
        starts = ring_nodes[:1]


def _collision_points(chains: list[tuple[Hashable, ...]]) -> set[Hashable]:
    """Shape points to keep so that no two chains share an ordered node pair and none is a loop."""
    by_pair: dict[tuple[Hashable, Hashable], list[tuple[Hashable, ...]]] = defaultdict(list)
    for chain in chains:
        by_pair[chain[0], chain[-1]].append(chain)
    extra: set[Hashable] = set()
    for (tail, head), group in by_pair.items():
        if tail != head and len(group) == 1:
            continue
        # Keep one chain whole (the one with fewest points, canonical order so that a two-way
        # chain and its reverse decide alike) unless it is a loop, and split the others.
        group.sort(key=lambda c: (len(c), _canonical(c)))
        for chain in group if tail == head else group[1:]:
            canonical = _canonical(chain)
            extra.add(canonical[len(canonical) // 2])
    return extra


def _canonical(chain: tuple[Hashable, ...]) -> tuple[str, ...]:
    forward = tuple(map(str, chain))
    return min(forward, forward[::-1])


# --------------------------------------------------------------------------------------------
# Shared finishing: lengths, simplification, component, report


def _finish(
    lines: _Lines,
    kind: str,
    wanted: frozenset[str] | None,
    *,
    simplify: bool,
    largest_scc: bool,
) -> Streets:
    """Lengths, the optional component, simplification and the report, the same for every reader."""
    segments = lines.graph
    outside: list = []
    if lines.bbox is not None:
        west, south, east, north = lines.bbox
        outside = [node for node, d in segments.nodes(data=True)
                   if not (west <= d["lon"] <= east and south <= d["lat"] <= north)]
        segments.remove_nodes_from(outside)
    segments.remove_nodes_from([node for node in segments if segments.degree(node) == 0])
    filtered = f" with highway in {sorted(wanted)}" if wanted is not None else ""
    inside = f" inside bbox {list(lines.bbox)}" if lines.bbox is not None else ""
    if segments.number_of_edges() == 0:
        raise StreetDataError(f"{lines.source}: no street lines{filtered}{inside}")
    _set_segment_lengths(segments)
    kept, dropped = segments, ((), 0, 0.0)
    if largest_scc:
        kept, *dropped = keep_largest_scc(segments)
        if kept.number_of_edges() == 0:
            raise StreetDataError(f"{lines.source}: no street left in the largest strongly connected component "
                                  f"(no two of the {segments.number_of_nodes():,} street nodes{filtered}{inside} "
                                  "are joined both ways); without largest_scc the one-way streets are kept")
    graph = to_intersection_graph(kept, lines.named) if simplify else _with_segment_geometry(kept)
    dropped_ids = tuple(map(str, dropped[0]))
    # What a drone's error names (planner.planning): the street nodes the import left out, and why.
    graph.graph.update(source=lines.source, format=kind, dropped_nodes=frozenset(dropped_ids),
                       shape_points=frozenset(node for node in kept if node not in graph),
                       outside_bbox=frozenset(map(str, outside)), bbox=lines.bbox)
    report = ImportReport(
        source=lines.source,
        format=kind,
        lines=lines.lines,
        raw_nodes=segments.number_of_nodes(),
        raw_arcs=segments.number_of_edges(),
        nodes=graph.number_of_nodes(),
        arcs=graph.number_of_edges(),
        length_m=math.fsum(length for _, _, length in graph.edges(data="length_m")),
        skipped_refs=lines.skipped_refs,
        dropped_nodes=dropped_ids,
        dropped_arcs=dropped[1],
        dropped_length_m=dropped[2],
        highway=tuple(sorted(wanted)) if wanted is not None else None,
        bbox=lines.bbox,
    )
    return Streets(graph, report)


def _set_segment_lengths(segments: nx.DiGraph) -> None:
    """Geodesic length of every segment, in one vectorised pyproj call."""
    edges = list(segments.edges)
    nodes = segments.nodes
    lat1 = np.fromiter((nodes[u]["lat"] for u, _ in edges), float, len(edges))
    lon1 = np.fromiter((nodes[u]["lon"] for u, _ in edges), float, len(edges))
    lat2 = np.fromiter((nodes[v]["lat"] for _, v in edges), float, len(edges))
    lon2 = np.fromiter((nodes[v]["lon"] for _, v in edges), float, len(edges))
    for (u, v), distance in zip(edges, pair_distances(lat1, lon1, lat2, lon2).tolist()):
        segments.edges[u, v]["length_m"] = distance


def _with_segment_geometry(segments: nx.DiGraph) -> nx.DiGraph:
    graph = segments.copy()
    for u, v, data in graph.edges(data=True):
        data["geometry"] = ((graph.nodes[u]["lat"], graph.nodes[u]["lon"]), (graph.nodes[v]["lat"], graph.nodes[v]["lon"]))
    return graph


# --------------------------------------------------------------------------------------------
# Validation helpers


def _existing_file(path: str | Path) -> Path:
    path = Path(path)
    if not path.exists():
        raise StreetDataError(f"{path}: no such file")
    if not path.is_file():
        raise StreetDataError(f"{path}: not a file")
    if path.stat().st_size == 0:
        raise StreetDataError(f"{path}: the file is empty")
    return path


def _highway_filter(source: str | Path, highway: str | Collection[str]) -> frozenset[str]:
    if isinstance(highway, str):
        if highway not in HIGHWAY_PRESETS:
            raise StreetDataError(
                f"{source}: highway: unknown preset {highway!r} (use one of {', '.join(HIGHWAY_PRESETS)} or a list)"
            )
        return HIGHWAY_PRESETS[highway]
    values = frozenset(highway)
    if not values or not all(isinstance(value, str) and value for value in values):
        raise StreetDataError(f"{source}: highway: expected a preset name or non-empty strings, got {highway!r}")
    return values


def _bbox(source: str | Path, bbox: Sequence[float] | None) -> tuple[float, float, float, float] | None:
    """``bbox`` as ``(west, south, east, north)`` degrees, each in range and west < east, south < north."""
    if bbox is None:
        return None
    if isinstance(bbox, (str, bytes)) or not isinstance(bbox, Sequence) or len(bbox) != 4 \
            or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in bbox):
        raise StreetDataError(f"{source}: bbox: expected [west, south, east, north] in degrees, got {bbox!r}")
    box = tuple(float(v) for v in bbox)
    for name, value, limit in zip(("west", "south", "east", "north"), box, (180, 90, 180, 90)):
        if not (math.isfinite(value) and -limit <= value <= limit):
            raise StreetDataError(f"{source}: bbox: {name} {value:g} is outside [-{limit}, {limit}]")
    for low, high, (a, b) in ((box[0], box[2], ("west", "east")), (box[1], box[3], ("south", "north"))):
        if low >= high:
            raise StreetDataError(f"{source}: bbox: {a} {low:g} is not below {b} {high:g}")
    return box


def _direction(oneway: str | None, junction: str | None) -> int:
    """1 along the line, -1 against it, 0 both ways."""
    if oneway in _ONEWAY_REVERSE:
        return -1
    if oneway in _ONEWAY_FORWARD:
        return 1
    if junction in _ROUNDABOUTS and oneway != "no":
        return 1
    return 0


def _tag(value: Any) -> str | None:
    """A property or GraphML attribute as an OSM tag value (``True`` → ``"true"``, ``-1`` → ``"-1"``)."""
    if value is None:
        return None
    if isinstance(value, bool):
        return "true" if value else "false"
    return str(value).strip().lower()


def _check_position(source: str, where: str, lat: float, lon: float) -> None:
    if not (math.isfinite(lat) and math.isfinite(lon) and -90 <= lat <= 90 and -180 <= lon <= 180):
        raise StreetDataError(f"{source}: {where}: coordinates out of range: lat {lat}, lon {lon}")


def _located_pieces(lines: _Lines, way: Any) -> Iterator[list[str]]:
    """The runs of a way's nodes that have locations (a clipped extract loses some).

    A node that is in the file with coordinates out of range is an error, not a gap.
    """
    piece: list[str] = []
    for ref in way.nodes:
        location = ref.location
        if not location.valid():
            if location.x != _UNDEFINED_COORDINATE:
                _check_position(lines.source, f"node {ref.ref}", location.lat_without_check(),
                                location.lon_without_check())
            lines.skipped_refs += 1
            if len(piece) > 1:
                yield piece
            piece = []
            continue
        node = str(ref.ref)
        lines.add_node(node, ref.lat, ref.lon, f"node {ref.ref}")
        piece.append(node)
    if len(piece) > 1:
        yield piece


def read_features(source: str | Path | Mapping[str, Any]) -> tuple[str, list[Any]]:
    """The name and the ``features`` list of a GeoJSON FeatureCollection file or decoded object.

    Shared with :mod:`planner.airspace.areas`; only the collection's structure is checked here.
    """
    if isinstance(source, Mapping):
        return "<inline GeoJSON>", _features("<inline GeoJSON>", source)
    path = _existing_file(source)
    try:
        collection = json.loads(path.read_text(encoding="utf-8-sig"))
    except UnicodeDecodeError as exc:
        raise StreetDataError(f"{path}: not UTF-8 text: {exc}") from exc
    except json.JSONDecodeError as exc:
        raise StreetDataError(f"{path}: line {exc.lineno} column {exc.colno}: invalid JSON: {exc.msg}") from exc
    return str(path), _features(str(path), collection)


def _position_key(lat: float, lon: float) -> tuple[float, float]:
    """Positions equal to 1e-7 degrees (about a centimetre) are one node."""
    return round(lat, 7), round(lon, 7)


def _named_points(name: str, features: list[Any]) -> dict[tuple[float, float], str]:
    """Node ids from Point features with an ``id`` property, by position."""
    named: dict[tuple[float, float], str] = {}
    positions: dict[str, str] = {}
    for index, feature in enumerate(features):
        geometry = feature.get("geometry") if isinstance(feature, Mapping) else None
        properties = feature.get("properties") if isinstance(feature, Mapping) else None
        if not (isinstance(geometry, Mapping) and geometry.get("type") == "Point"
                and isinstance(properties, Mapping) and properties.get("id") is not None):
            continue
        where = f"features[{index}]"
        node = properties["id"]
        if isinstance(node, bool) or not isinstance(node, (str, int)):
            raise StreetDataError(f"{name}: {where}.properties.id: expected a string or an integer, got {node!r}")
        lon, lat = lon_lat(name, f"{where}.geometry.coordinates", geometry.get("coordinates"))
        node = str(node)
        if node in positions:
            raise StreetDataError(f"{name}: {where}.properties.id: {node!r} already names {positions[node]}")
        key = _position_key(lat, lon)
        if key in named:
            raise StreetDataError(f"{name}: {where}: a second Point at the position of node {named[key]!r}")
        positions[node] = where
        named[key] = node
    return named


def _features(name: str, collection: Any) -> list[Any]:
    if not isinstance(collection, Mapping) or collection.get("type") != "FeatureCollection":
        got = collection.get("type") if isinstance(collection, Mapping) else type(collection).__name__
        raise StreetDataError(f"{name}: expected a GeoJSON FeatureCollection, got {got!r}")
    features = collection.get("features")
    if not isinstance(features, list):
        raise StreetDataError(f"{name}: features: expected a list, got {features!r}")
    return features


def _line_parts(name: str, where: str, geometry: Mapping[str, Any]) -> list[tuple[str, list[Any]]]:
    """The position lists of a (Multi)LineString, each with the field path that names it."""
    coordinates = geometry.get("coordinates")
    where = f"{where}.coordinates"
    if geometry["type"] == "LineString":
        parts = [(where, coordinates)]
    else:
        parts = [(f"{where}[{i}]", part) for i, part in enumerate(coordinates)] if isinstance(coordinates, list) else []
    if not parts or not all(isinstance(part, list) and len(part) >= 2 for _, part in parts):
        raise StreetDataError(f"{name}: {where}: a {geometry['type']} needs lists of at least two positions")
    return parts


def lon_lat(name: str, where: str, position: Any) -> tuple[float, float]:
    """``(lon, lat)`` of a GeoJSON position ``[lon, lat(, altitude)]``."""
    if (
        not isinstance(position, list)
        or len(position) not in (2, 3)
        or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in position)
    ):
        raise StreetDataError(f"{name}: {where}: expected [lon, lat], got {position!r}")
    lon, lat = float(position[0]), float(position[1])
    _check_position(name, where, lat, lon)
    return lon, lat


def _transformer(path: Path, crs: Any) -> pyproj.Transformer | None:
    """A transformer from the GraphML graph's CRS to WGS84 lon/lat, or None if it is geographic."""
    if crs is None:
        return None
    try:
        source = pyproj.CRS.from_user_input(crs)
    except pyproj.exceptions.CRSError as exc:
        raise StreetDataError(f"{path}: crs: not a coordinate reference system: {crs!r}") from exc
    if source.is_geographic:
        return None
    return pyproj.Transformer.from_crs(source, "EPSG:4326", always_xy=True)


def _number(path: Path, where: str, value: Any) -> float:
    try:
        return float(value)
    except (TypeError, ValueError) as exc:
        raise StreetDataError(f"{path}: {where}: expected a number, got {value!r}") from exc


def _graphml_position(
    path: Path, node: Any, data: Mapping[str, Any], to_wgs84: pyproj.Transformer | None
) -> tuple[float, float]:
    if "lon" in data and "lat" in data:
        return _number(path, f"node {node!r}: lon", data["lon"]), _number(path, f"node {node!r}: lat", data["lat"])
    if "x" in data and "y" in data:
        x, y = _number(path, f"node {node!r}: x", data["x"]), _number(path, f"node {node!r}: y", data["y"])
        return to_wgs84.transform(x, y) if to_wgs84 else (x, y)
    raise StreetDataError(f"{path}: node {node!r}: no position (lon/lat or x/y attributes)")


def _highways(value: Any) -> set[str]:
    """The ``highway`` values of a GeoJSON feature or an OSMnx edge: one, or a merged edge's list, as a
    JSON array (a GeoDataFrame's GeoJSON) or written as ``"['a', 'b']"`` (GraphML, or a list column saved as text)."""
    if isinstance(value, (list, tuple)):
        return {_tag(item) or "" for item in value}
    text = _tag(value) or ""
    if text.startswith("[") and text.endswith("]"):
        return {part.strip(" '\"") for part in text[1:-1].split(",")}
    return {text}


def _graphml_direction(graph: nx.Graph, u: Any, v: Any, data: Mapping[str, Any]) -> tuple[str, str, int]:
    """Tail, head and direction (1 one-way, 0 both) of a GraphML edge."""
    if graph.is_directed():
        return str(u), str(v), 1
    tail, head = str(data.get("from", u)), str(data.get("to", v))
    if {tail, head} != {str(u), str(v)}:
        tail, head = str(u), str(v)
    return tail, head, 1 if _tag(data.get("oneway")) in _ONEWAY_FORWARD else 0


def _graphml_shape(
    path: Path,
    lines: _Lines,
    tail: str,
    head: str,
    key: Any,
    data: Mapping[str, Any],
    to_wgs84: pyproj.Transformer | None,
) -> list[str]:
    """The interior points of an edge's WKT geometry, oriented tail → head, added as shape nodes."""
    wkt = data.get("geometry")
    if wkt is None:
        return []
    where = f"edge {tail!r}-{head!r}: geometry"
    try:
        line = shapely.wkt.loads(str(wkt))
    except ShapelyError as exc:
        raise StreetDataError(f"{path}: {where}: not WKT: {wkt!r}") from exc
    if line.geom_type != "LineString":
        raise StreetDataError(f"{path}: {where}: expected a LINESTRING, got {line.geom_type}")
    coords = list(line.coords)
    if to_wgs84 is not None:
        coords = list(zip(*to_wgs84.transform(*zip(*coords))))
    nodes = lines.graph.nodes
    if _squared_distance(coords[-1], nodes[tail]) < _squared_distance(coords[0], nodes[tail]):
        coords.reverse()
    shape = []
    for index, (lon, lat) in enumerate(coords[1:-1], start=1):
        node = f"{tail}>{head}:{key}:{index}"
        lines.add_node(node, lat, lon, f"{where}[{index}]")
        shape.append(node)
    return shape


def _squared_distance(lon_lat: tuple[float, float], node: Mapping[str, float]) -> float:
    return (lon_lat[0] - node["lon"]) ** 2 + (lon_lat[1] - node["lat"]) ** 2
