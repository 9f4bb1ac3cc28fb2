"""GeoJSON export of a mission for any GIS viewer: the flown route and its corridor fence.

One FeatureCollection (RFC 7946) per mission:

- the route as a ``LineString`` of ``[lon, lat, alt]`` from home on the ground through the takeoff,
  every waypoint and the landing, with altitudes in metres above home, or above mean sea level for
  a mission in ``MAV_FRAME_GLOBAL_INT`` (``altitude_reference`` says which: RFC 7946 would mean the
  ellipsoid). Its properties name the drone and flavour and, when the planner's route is given, the
  route kind, Pareto rank, fuzzy cost, GMIR, possibility, crisp cost and, once planned, its fuzzy
  flight time and energy with the battery's possibility and necessity;
- each waypoint that holds (a deconflicted plan's hover: ``NAV_WAYPOINT`` param1 > 0) as a ``Point``
  with its ``hold_s``;
- each fence polygon as a ``Polygon`` (counter-clockwise outer ring, as RFC 7946 asks, whatever
  the fence items' order; the ``.plan`` keeps the items' order, clockwise when built here), with the altitude bounds when the mission has them; a
  fence circle becomes a ``Point`` with its ``radius_m``.

GeoJSON is a view, not a mission format: :mod:`missions.qgc_plan` and :mod:`missions.wpl` read back.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any

from shapely.geometry import LinearRing

from missions._files import write_atomically
from missions.errors import MissionError, MissionFileError
from missions.fence import FenceCircle, fence_shapes
from missions.items import Command, Frame, Mission

__all__ = ["write_geojson", "geojson_document"]

#: Commands whose position is a point of the flown path.
_PATH_COMMANDS = frozenset({Command.NAV_TAKEOFF, Command.NAV_WAYPOINT, Command.NAV_LAND})


def write_geojson(mission: Mission, path: str | os.PathLike[str], *, route: Any = None) -> Path:
    """Write ``mission`` (and the planner ``route`` it flies, for its properties) as GeoJSON, atomically."""
    return write_atomically(path, json.dumps(geojson_document(mission, route=route), indent=2,
                                             allow_nan=False) + "\n")


def geojson_document(mission: Mission, *, route: Any = None) -> dict[str, Any]:
    """The FeatureCollection of ``mission``: its route and its fence shapes."""
    base = {"drone": mission.name, "flavour": mission.flavour.value}
    amsl = any(item.frame == Frame.GLOBAL_INT for item in mission.real_items if item.command in _PATH_COMMANDS)
    path = [[mission.home.lon, mission.home.lat, mission.home.alt if amsl else 0.0]]
    for item in mission.real_items:
        if item.command in _PATH_COMMANDS and item.is_global:
            if not math.isfinite(item.z):
                raise MissionFileError(f"mission {mission.name!r} item {item.seq}: altitude {item.z!r} "
                                       "cannot be written to GeoJSON")
            path.append([item.lon, item.lat, item.z])
    reference = "metres above mean sea level" if amsl else "metres above home"
    features = [_feature({"type": "LineString", "coordinates": path},
                         {**base, "feature": "route", "altitude_reference": reference, **_route_properties(route)})]
    features += [_feature({"type": "Point", "coordinates": [item.lon, item.lat, item.z]},
                          {**base, "feature": "hold", "seq": item.seq, "hold_s": item.param1,
                           "altitude_reference": reference})
                 for item in mission.real_items if item.command == Command.NAV_WAYPOINT and item.param1 > 0]
    try:
        shapes = fence_shapes(mission.fence)
    except MissionError as exc:
        raise MissionFileError(f"mission {mission.name!r} fence: {exc}") from exc
    bounds = {}
    if mission.fence_altitude is not None:
        bounds = {"floor_m": mission.fence_altitude[0], "ceiling_m": mission.fence_altitude[1]}
    for shape in shapes:
        properties = {**base, "feature": "corridor", "inclusion": shape.inclusion, **bounds}
        if isinstance(shape, FenceCircle):
            geometry = {"type": "Point", "coordinates": [shape.center[1], shape.center[0]]}
            properties["radius_m"] = shape.radius_m
        else:
            ring = [[lon, lat] for lat, lon in shape.vertices]
            if not LinearRing(ring).is_ccw:
                ring.reverse()
            geometry = {"type": "Polygon", "coordinates": [ring + ring[:1]]}
        features.append(_feature(geometry, properties))
    return {"type": "FeatureCollection", "features": features}


def _feature(geometry: dict[str, Any], properties: dict[str, Any]) -> dict[str, Any]:
    return {"type": "Feature", "geometry": geometry, "properties": properties}


def _route_properties(route: Any) -> dict[str, Any]:
    """The planner route's kind, rank, fuzzy cost, GMIR, possibility and crisp cost (JSON-safe)."""
    if route is None:
        return {}
    cost = route.cost
    return {
        "route_kind": route.kind,
        "rank": route.rank,
        "fuzzy_cost": {"type": type(cost).__name__, "values": [float(v) for v in cost.as_list()]},
        "gmir": _finite(route.gmir),
        "possibility": _finite(route.possibility),
        "crisp_cost": _finite(getattr(route, "crisp_cost", None)),
        "nodes": [[layer, ground_id if isinstance(ground_id, (str, int)) else str(ground_id)]
                  for layer, ground_id in route.nodes],
        **_flight_properties(getattr(route, "flight", None)),
    }


def _flight_properties(flight: Any) -> dict[str, Any]:
    """The planned flight's fuzzy duration (s) and energy (Wh), the usable battery and its chances."""
    if flight is None:
        return {}
    return {
        "duration_s": {"type": type(flight.duration_s).__name__, "values": flight.duration_s.as_list()},
        "energy_wh": {"type": type(flight.energy_wh).__name__, "values": flight.energy_wh.as_list()},
        "usable_wh": flight.capacity_wh, "energy_possibility": flight.possibility,
        "energy_necessity": flight.necessity, "battery_ok": flight.battery_ok,
    }


def _finite(value: float | None) -> float | None:
    return None if value is None or not math.isfinite(value) else float(value)
