"""No-fly and private areas: GeoJSON polygons that close the airways crossing them.

An arc is closed on every layer when its street geometry *intersects* an area (enters it or touches
its border); a node is closed when its position does.  Shapely does the geometry, in planar
longitude/latitude, which is exact for whether a polyline meets a polygon given in the same
coordinates (RFC 7946 draws straight edges in lon/lat as well).
"""

from __future__ import annotations

from collections.abc import Hashable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import networkx as nx
import shapely
from shapely.geometry import MultiPolygon, Polygon
from shapely.validation import explain_validity

from planner.errors import StreetDataError
from planner.network import Closures
from planner.streets import lon_lat, read_features

__all__ = ["Area", "area_closures", "read_areas"]


@dataclass(frozen=True)
class Area:
    """One no-fly or private area: a name (the feature's ``name`` property or its index) and its shape."""

    name: str
    shape: Polygon | MultiPolygon


def read_areas(source: str | Path | Mapping[str, Any]) -> tuple[Area, ...]:
    """The Polygon and MultiPolygon features of a GeoJSON FeatureCollection (a file or decoded).

    Every ring must be closed (first position equal to the last) and have at least four positions,
    positions must be ``[lon, lat]`` in range and the polygon must be valid (no self-intersection).

    Raises
    ------
    StreetDataError : naming the file, the feature and the problem.
    """
    name, features = read_features(source)
    areas = []
    for index, feature in enumerate(features):
        where = f"features[{index}]"
        if not isinstance(feature, Mapping) or not isinstance(feature.get("geometry"), Mapping):
            raise StreetDataError(f"{name}: {where}: expected a Feature with a geometry, got {feature!r:.60}")
        geometry = feature["geometry"]
        kind = geometry.get("type")
        coordinates = geometry.get("coordinates")
        if kind == "Polygon":
            shape = _polygon(name, f"{where}.geometry.coordinates", coordinates)
        elif kind == "MultiPolygon":
            if not isinstance(coordinates, list) or not coordinates:
                raise StreetDataError(f"{name}: {where}.geometry.coordinates: expected a list of polygons")
            shape = MultiPolygon(
                [_polygon(name, f"{where}.geometry.coordinates[{i}]", part) for i, part in enumerate(coordinates)]
            )
        else:
            raise StreetDataError(f"{name}: {where}.geometry: expected a Polygon or MultiPolygon, got {kind!r}")
        if not shape.is_valid:
            raise StreetDataError(f"{name}: {where}: invalid polygon: {explain_validity(shape)}")
        properties = feature.get("properties") or {}
        label = properties.get("name") if isinstance(properties, Mapping) else None
        areas.append(Area(str(label) if label is not None else where, shape))
    if not areas:
        raise StreetDataError(f"{name}: no Polygon or MultiPolygon features")
    return tuple(areas)


def area_closures(ground: nx.DiGraph, areas: Sequence[Area]) -> Closures:
    """The nodes and arcs of ``ground`` that meet any of ``areas``, closed on every layer.

    Arcs are tested with their whole ``geometry`` (the street polyline), not just their ends.
    """
    tree = shapely.STRtree([area.shape for area in areas])
    nodes: list[Hashable] = list(ground.nodes)
    points = shapely.points([(ground.nodes[n]["lon"], ground.nodes[n]["lat"]) for n in nodes])
    arcs = list(ground.edges(data="geometry"))
    lines = [shapely.LineString([(lon, lat) for lat, lon in geometry]) for _, _, geometry in arcs]
    closed_nodes = {nodes[i] for i in tree.query(points, predicate="intersects")[0]} if nodes else set()
    closed_arcs = {arcs[i][:2] for i in tree.query(lines, predicate="intersects")[0]} if arcs else set()
    return Closures(
        nodes=frozenset((None, node) for node in closed_nodes),
        arcs=frozenset((None, tail, head) for tail, head in closed_arcs),
    )


def _polygon(name: str, where: str, rings: Any) -> Polygon:
    if not isinstance(rings, list) or not rings:
        raise StreetDataError(f"{name}: {where}: expected a list of linear rings, got {rings!r:.60}")
    shells = [_ring(name, f"{where}[{i}]", ring) for i, ring in enumerate(rings)]
    return Polygon(shells[0], shells[1:])


def _ring(name: str, where: str, ring: Any) -> list[tuple[float, float]]:
    if not isinstance(ring, list) or len(ring) < 4:
        raise StreetDataError(f"{name}: {where}: a linear ring needs at least four positions, got {ring!r:.60}")
    positions = [lon_lat(name, f"{where}[{i}]", position) for i, position in enumerate(ring)]
    if positions[0] != positions[-1]:
        raise StreetDataError(
            f"{name}: {where}: polygon not closed: the ring starts at {list(positions[0])} "
            f"and ends at {list(positions[-1])}"
        )
    return positions
