"""No-fly and private areas: GeoJSON polygons that close the airways crossing them.

An area is a volume: by default it reaches from the ground up without limit, but its ``floor_m``
and ``ceiling_m`` properties (metres above the takeoff ground, as layer altitudes) bound it, as UTM
constraint volumes are bounded (a low-altitude restriction over a hospital that drones may overfly
on a higher layer). It closes every segment of the 3-D route (:mod:`planner.airspace.legs`) whose ground
track meets its polygon (enters it or touches its border) and whose altitude span overlaps its
floor–ceiling:

- an airway arc or node on a layer whose altitude lies within the floor and ceiling;
- a connector (a vertical change of layer on the spot) whose two layers' altitudes span a part of
  the volume, even when neither layer lies within it;
- the takeoff or landing column from the ground to a node's layer, at the node's position: such a
  node may not start or end a route (``Closures.columns``, named after the volume, so the planner
  can pick another layer or say which volume is in the way).

Shapely does the geometry, in planar
longitude/latitude, which is exact for whether a polyline meets a polygon given in the same
coordinates (RFC 7946 draws straight edges in lon/lat as well).
"""

from __future__ import annotations

import math
from collections.abc import Hashable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import networkx as nx
import shapely
from shapely.geometry import MultiPolygon, Polygon
from shapely.validation import explain_validity

from planner.errors import StreetDataError
from planner.airspace.legs import GROUND_M
from planner.limits import VOLUME_ALTITUDE
from planner.airspace.network import Closures, Connector, Layer
from planner.airspace.streets import lon_lat, read_features

__all__ = ["Area", "area_closures", "read_areas"]


@dataclass(frozen=True)
class Area:
    """One no-fly or private area: a name (the feature's ``name`` property or its index), its shape
    and the altitudes it spans (metres above the takeoff ground; every altitude by default)."""

    name: str
    shape: Polygon | MultiPolygon
    floor_m: float = 0.0
    ceiling_m: float = math.inf

    def spans(self, altitude_m: float) -> bool:
        """Whether a layer at ``altitude_m`` lies within the area's floor and ceiling."""
        return self.floor_m <= altitude_m <= self.ceiling_m

    def overlaps(self, low_m: float, high_m: float) -> bool:
        """Whether the altitudes from ``low_m`` to ``high_m`` (closed interval) meet the volume's."""
        return self.floor_m <= high_m and low_m <= self.ceiling_m


def read_areas(source: str | Path | Mapping[str, Any]) -> tuple[Area, ...]:
    """The Polygon and MultiPolygon features of a GeoJSON FeatureCollection (a file or decoded).

    Every ring must be closed (first position equal to the last) and have at least four positions,
    positions must be ``[lon, lat]`` in range and the polygon must be valid (no self-intersection).
    The optional properties ``floor_m`` and ``ceiling_m`` must be finite numbers, floor <= ceiling.
    An empty collection is no volume at all (a scenario's no-fly list may be empty today).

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
        if not isinstance(properties, Mapping):
            raise StreetDataError(f"{name}: {where}.properties: expected an object, got {properties!r:.60}")
        label = properties.get("name")
        floor = _altitude(name, f"{where}.properties", properties, "floor_m", 0.0)
        ceiling = _altitude(name, f"{where}.properties", properties, "ceiling_m", math.inf)
        if floor > ceiling:
            raise StreetDataError(f"{name}: {where}.properties: floor_m {floor} is above ceiling_m {ceiling}")
        areas.append(Area(str(label) if label is not None else where, shape, floor, ceiling))
    return tuple(areas)


def area_closures(ground: nx.DiGraph, areas: Sequence[Area], layers: Sequence[Layer] = (),
                  connectors: Iterable[Connector] = ()) -> Closures:
    """What ``areas`` close of ``ground`` copied onto ``layers``, with its ``connectors``, in 3-D.

    Arcs are tested with their whole ``geometry`` (the street polyline), not just their ends. An
    area that spans every one of ``layers`` (or any area, when no layers are given) closes on every
    layer (layer ``None``); a bounded one closes on the layers within its floor and ceiling. A
    connector is closed when its position is in an area whose altitudes overlap the connector's
    climb; a takeoff or landing column when its position is in an area whose altitudes overlap
    the ground to the layer (the first such area names it).
    """
    spanned = [_spanned_layers(area, layers) for area in areas]
    tree = shapely.STRtree([area.shape for area in areas])
    nodes: list[Hashable] = list(ground.nodes)
    points = shapely.points([(ground.nodes[n]["lon"], ground.nodes[n]["lat"]) for n in nodes])
    arcs = list(ground.edges(data="geometry"))
    lines = [shapely.LineString([(lon, lat) for lat, lon in geometry]) for _, _, geometry in arcs]
    node_hits = tree.query(points, predicate="intersects").T if nodes else ()
    arc_hits = tree.query(lines, predicate="intersects").T if arcs else ()
    altitude = {layer.name: layer.altitude_m for layer in layers}
    covering: dict[Hashable, list[Area]] = {}
    for i, a in sorted(node_hits, key=tuple):
        covering.setdefault(nodes[i], []).append(areas[a])
    columns: dict[tuple[str, Hashable], str] = {}
    for gid, over in covering.items():
        for layer in layers:
            blocking = [area.name for area in over if area.overlaps(GROUND_M, layer.altitude_m)]
            if blocking:
                columns[(layer.name, gid)] = blocking[0]
    closed_connectors = frozenset(
        (c.node, c.from_layer, c.to_layer) for c in connectors
        if c.from_layer in altitude and c.to_layer in altitude and any(
            area.overlaps(*sorted((altitude[c.from_layer], altitude[c.to_layer])))
            for area in covering.get(c.node, ())))
    return Closures(
        nodes=frozenset((layer, nodes[i]) for i, a in node_hits for layer in spanned[a]),
        arcs=frozenset((layer, *arcs[i][:2]) for i, a in arc_hits for layer in spanned[a]),
        connectors=closed_connectors,
        columns=frozenset((layer, gid, name) for (layer, gid), name in columns.items()),
    )


def _spanned_layers(area: Area, layers: Sequence[Layer]) -> tuple[str | None, ...]:
    """``(None,)`` for every layer, else the names of the layers within the area's altitudes."""
    inside = tuple(layer.name for layer in layers if area.spans(layer.altitude_m))
    return (None,) if len(inside) == len(layers) else inside


def _altitude(name: str, where: str, properties: Mapping[str, Any], key: str, default: float) -> float:
    """The finite altitude ``properties[key]`` in metres, or ``default`` when the property is absent."""
    if key not in properties:
        return default
    value = properties[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not VOLUME_ALTITUDE.admits(value):
        raise StreetDataError(f"{name}: {where}.{key}: expected a number within {VOLUME_ALTITUDE}, got {value!r:.60}")
    return float(value)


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
