"""What the live map draws that does not move, as GeoJSON (RFC 7946: ``[lon, lat]``, WGS84).

:func:`airspace_layer` is the scenario's airspace, drawn once: one ``LineString`` per street of each
airway layer (``feature: "airway"``, its layer's name, index, altitude and colour, the colours of
:func:`zsp.plot.airway_map`; ``closed`` when the scenario closes it), one ``Point`` per connector
between layers, and one ``Polygon`` (or ``MultiPolygon``) per no-fly area with its floor and ceiling
(``null``: no ceiling). :func:`reservations_layer` is each drone's reservation: the volumes of its
4-D plan (:class:`missions.plan4d.Volume`, a leg's track buffered by its radius, in the drone's own
frame about its home) turned back into WGS84, with their leg, altitudes and UTC time span.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any

from shapely.geometry import LineString, Point, mapping
from shapely.geometry.polygon import orient

from missions.plan4d import PlannedFlight
from planner.airspace.geo import LocalProjection
from zsp.plot import LAYER_COLOURS

__all__ = ["airspace_layer", "reservations_layer"]

#: Segments per quarter circle of a reservation's rounded ends: smooth enough at any zoom the map allows.
QUAD_SEGMENTS = 8


def airspace_layer(network: Any, no_fly: Iterable[Any] = ()) -> dict:
    """The airways, connectors and no-fly areas (module docstring)."""
    graph, features, seen = network.graph, [], set()
    index = {layer.name: k for k, layer in enumerate(network.layers)}
    connectors = {}
    for tail, head, data in graph.edges(data=True):
        if data["kind"] == "connector":
            connectors.setdefault(tail[1], data["geometry"][0])
            continue
        layer = graph.nodes[tail]["layer"]
        street = (layer, frozenset((tail[1], head[1])))
        if street in seen:
            continue
        seen.add(street)
        k = index[layer]
        features.append(_feature({"type": "LineString", "coordinates": [[lon, lat] for lat, lon in data["geometry"]]},
                                 feature="airway", layer=layer, layer_index=k, altitude_m=network.altitude(layer),
                                 colour=LAYER_COLOURS[k % len(LAYER_COLOURS)], closed=bool(data["closed"])))
    features += [_feature({"type": "Point", "coordinates": [lon, lat]}, feature="connector", node=str(node))
                 for node, (lat, lon) in connectors.items()]
    features += [_feature(mapping(area.shape), feature="no-fly", name=area.name, floor_m=area.floor_m,
                          ceiling_m=area.ceiling_m if math.isfinite(area.ceiling_m) else None)
                 for area in no_fly]
    return {"type": "FeatureCollection", "features": features}


def reservations_layer(plans: Iterable[PlannedFlight]) -> dict:
    """Every volume of each plan in ``plans`` (module docstring), ``feature: "reservation"``."""
    features = []
    for plan in plans:
        projection = LocalProjection(*plan.home)
        for volume in plan.volumes:
            track = Point(volume.xy[0]) if len(volume.xy) == 1 else LineString(volume.xy)
            ring = orient(track.buffer(volume.radius_m, quad_segs=QUAD_SEGMENTS)).exterior.coords  # counter-clockwise
            lat_lon = projection.to_latlon(ring)
            features.append(_feature({"type": "Polygon", "coordinates": [[[lon, lat] for lat, lon in lat_lon]]},
                                     feature="reservation", drone=plan.drone, leg=volume.leg, kind=volume.kind,
                                     floor_m=volume.floor_m, ceiling_m=volume.ceiling_m,
                                     start_utc=volume.start_s, end_utc=volume.end_s))
    return {"type": "FeatureCollection", "features": features}


def _feature(geometry: dict, **properties: Any) -> dict:
    return {"type": "Feature", "geometry": geometry, "properties": properties}
