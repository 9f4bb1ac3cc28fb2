"""The waypoints a route's mission flies: its airway nodes, the shape points it keeps, its layer changes.

One definition for the two that need it: ``missions.build`` writes a ``NAV_WAYPOINT`` per point, and
the flight times of :mod:`planner.flight.flown` are those of the autopilot flying the same points.
An arc's interior shape points are kept where Douglas–Peucker needs them to stay within the tolerance
of the street geometry (in a local metric projection at the arc's tail, so that an arc keeps the same
points in every route); where the simplified arc would meet a no-fly volume at its altitude (the
street itself does not: the arc is open), every shape point is kept. A layer change first reaches the
head's position at the old altitude (a connector is already there), then climbs or descends on the
spot, so the drone never flies a diagonal between layers.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from shapely.geometry import LineString

from planner.airspace.geo import LocalProjection
from planner.airspace.legs import Leg

__all__ = ["Waypoint", "leg_waypoints", "flight_points", "flight_points_and_heads", "same_waypoint"]

#: ``(lat, lon, alt)``: a waypoint's position and altitude.
Waypoint = tuple[float, float, float]


def leg_waypoints(leg: Leg, tolerance_m: float, volumes: Sequence[Any] = ()) -> list[Waypoint]:
    """The waypoints an airway or connector ``leg`` adds after its tail (the previous leg's last one):
    its kept shape points at the tail's altitude, then its head (at the old altitude first where the
    altitude changes). Repeats of the point before are dropped, except the head: an arc between two
    nodes at one position is a waypoint repeated, which the autopilot flies as a stop."""
    head = leg.track[-1]
    kept = _kept_shape_points(leg.track, tolerance_m)
    if len(kept) < len(leg.track) - 2 and _meets(volumes, [leg.track[0], *kept, head], leg.altitude_from_m):
        kept = list(leg.track[1:-1])
    points = [(*leg.track[0], leg.altitude_from_m)]
    for lat, lon in kept:
        _append(points, (lat, lon, leg.altitude_from_m))
    if leg.altitude_to_m != leg.altitude_from_m:
        _append(points, (*head, leg.altitude_from_m))
    points.append((*head, leg.altitude_to_m))
    return points[1:]


def flight_points(legs: Sequence[Leg], origin: tuple[float, float], altitude: float, tolerance_m: float,
                  volumes: Sequence[Any] = ()) -> list[Waypoint]:
    """The waypoints ``(lat, lon, alt)`` of the airway and connector ``legs`` from ``origin`` at
    ``altitude`` (the top of the takeoff): the first point, then every leg's :func:`leg_waypoints`."""
    return flight_points_and_heads(legs, origin, altitude, tolerance_m, volumes)[0]


def flight_points_and_heads(legs: Sequence[Leg], origin: tuple[float, float], altitude: float, tolerance_m: float,
                            volumes: Sequence[Any] = ()) -> tuple[list[Waypoint], list[int]]:
    """:func:`flight_points` and, per leg, the index of the point at its head (where a hold is flown)."""
    points, heads = [(*origin, altitude)], []
    for leg in legs:
        *between, head = leg_waypoints(leg, tolerance_m, volumes)
        for point in between:
            _append(points, point)
        points.append(head)
        heads.append(len(points) - 1)
    return points, heads


def same_waypoint(a: Waypoint, b: Waypoint) -> bool:
    """Whether two waypoints are one ``MISSION_ITEM_INT``: the same 1e-7 degree position and altitude."""
    return round(a[0] * 1e7) == round(b[0] * 1e7) and round(a[1] * 1e7) == round(b[1] * 1e7) and a[2] == b[2]


def _append(points: list[Waypoint], point: Waypoint) -> None:
    if not same_waypoint(points[-1], point):
        points.append(point)


def _meets(volumes: Sequence[Any], track: Sequence[tuple[float, float]], altitude: float) -> bool:
    """Whether the ``(lat, lon)`` polyline at ``altitude`` meets any of the no-fly ``volumes``."""
    spanning = [volume for volume in volumes if volume.spans(altitude)]
    if not spanning:
        return False
    line = LineString([(lon, lat) for lat, lon in track])
    return any(volume.shape.intersects(line) for volume in spanning)


def _kept_shape_points(geometry: Sequence[tuple[float, float]], tolerance_m: float) -> list[tuple[float, float]]:
    """The interior points of ``geometry`` that Douglas–Peucker keeps within ``tolerance_m`` metres."""
    if len(geometry) <= 2:
        return []
    xy = LocalProjection(*geometry[0]).to_xy(geometry)
    kept = LineString(xy).simplify(tolerance_m, preserve_topology=False).coords
    # Douglas–Peucker keeps a subset of the vertices, in order, with their exact coordinates.
    kept_xy, indices, k = [tuple(c) for c in kept], [], 0
    for i, point in enumerate(map(tuple, xy.tolist())):
        if k < len(kept_xy) and point == kept_xy[k]:
            indices.append(i)
            k += 1
    return [geometry[i] for i in indices if 0 < i < len(geometry) - 1]
