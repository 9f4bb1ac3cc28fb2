"""Geofences: the airway corridor of a route as an inclusion polygon the autopilot enforces.

:func:`corridor_fence` buffers the route's track by a half-width in metres (shapely, in a local
metric projection from pyproj) and returns the polygon with its fence items
(``MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION``, mission_type FENCE). The polygon always contains
every point within the half-width of the track: the buffer is widened before it is simplified,
its rounded joins are circumscribed, and the clearance is checked on the result.

Autopilots store few fence points (PX4 keeps 63 or so on NuttX builds, ArduPilot's vertex count
is a uint8), so the outline is simplified until it has at most ``max_vertices`` vertices. Holes
(a route that crosses itself) are dropped: fence items cannot express them, and the outer ring
alone still contains the whole corridor.

:func:`fence_shapes` and :func:`fence_items` convert between fence items and the polygons and
circles that the ``.plan`` geoFence and GeoJSON hold. Vertex items use ``MAV_FRAME_GLOBAL`` and
``autocontinue`` 0, exactly as QGroundControl's GeoFenceManager and MAVSDK's plan importer make
them; ``param1`` is the vertex count and ``param2`` the inclusion group (0).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

from shapely.geometry import LineString, Point, Polygon
from shapely.geometry.polygon import orient
from shapely.ops import unary_union

from planner.airspace.geo import LocalProjection
from missions.errors import MissionValueError, RouteError
from missions.items import Command, Frame, MissionItem, MissionType, degrees_to_e7

#: Default vertex budget: PX4 on NuttX stores at most 63 fence items in the builds we read.
FENCE_MAX_VERTICES = 63
#: Segments per quarter circle of the buffer's rounded joins and caps.
_QUAD_SEGS = 4
_POLYGON_COMMANDS = {Command.NAV_FENCE_POLYGON_VERTEX_INCLUSION: True,
                     Command.NAV_FENCE_POLYGON_VERTEX_EXCLUSION: False}
_CIRCLE_COMMANDS = {Command.NAV_FENCE_CIRCLE_INCLUSION: True, Command.NAV_FENCE_CIRCLE_EXCLUSION: False}


@dataclass(frozen=True, slots=True)
class FencePolygon:
    """A fence polygon: ``vertices`` are ``(lat, lon)`` degrees, not closed (clockwise when built here)."""

    vertices: tuple[tuple[float, float], ...]
    inclusion: bool = True

    def __post_init__(self) -> None:
        if len(self.vertices) < 3:
            raise MissionValueError(f"fence polygon: needs at least 3 vertices, got {len(self.vertices)}")


@dataclass(frozen=True, slots=True)
class FenceCircle:
    """A fence circle: centre ``(lat, lon)`` degrees and radius in metres."""

    center: tuple[float, float]
    radius_m: float
    inclusion: bool = True


FenceShape = FencePolygon | FenceCircle


@dataclass(frozen=True, slots=True)
class CorridorFence:
    """A route's corridor: the inclusion polygon and the fence items that upload it."""

    polygon: FencePolygon
    items: tuple[MissionItem, ...]
    half_width_m: float


def corridor_fence(track: Sequence[tuple[float, float]], half_width_m: float, *,
                   max_vertices: int = FENCE_MAX_VERTICES,
                   projection: LocalProjection | None = None) -> CorridorFence:
    """The inclusion fence around ``track`` (``(lat, lon)`` points) at ``half_width_m`` metres.

    ``projection`` is the local metric projection to work in (default: one centred on the
    track's first point).
    """
    if not (isinstance(half_width_m, (int, float)) and math.isfinite(half_width_m) and half_width_m > 0):
        raise RouteError(f"corridor half-width: must be a positive number of metres, got {half_width_m!r}")
    if max_vertices < 4:
        raise RouteError(f"fence max_vertices: must be at least 4 (a rectangle), got {max_vertices!r}")
    if not track:
        raise RouteError("corridor: the route has no positions")
    projection = projection or LocalProjection(*track[0])
    xy = projection.to_xy(track)
    # Node the track first: GEOS buffers a line that retraces itself wrongly (a notch in the
    # outline), the noded pieces correctly.
    line = Point(xy[0]) if len({tuple(p) for p in xy.tolist()}) == 1 else unary_union(LineString(xy))
    outline = _outline(line, float(half_width_m), max_vertices)
    # Round to the 1e-7 degrees that MISSION_ITEM_INT carries, so the polygon is the uploaded one.
    vertices = tuple((degrees_to_e7(lat) / 1e7, degrees_to_e7(lon) / 1e7)
                     for lat, lon in projection.to_latlon(outline).tolist())
    polygon = FencePolygon(vertices, inclusion=True)
    return CorridorFence(polygon=polygon, items=fence_items([polygon]), half_width_m=float(half_width_m))


def _outline(line, half_width_m: float, max_vertices: int) -> list[tuple[float, float]]:
    """Clockwise outer ring (not closed) of a simplified buffer containing ``line.buffer(half_width_m)``.

    The buffer is widened by a margin and simplified within a tolerance; the result is accepted
    only once its boundary is at least ``half_width_m`` from the line (checked, not assumed:
    GEOS's ring simplification can cut a little deeper than its tolerance). The tolerance grows
    until the outline fits ``max_vertices``; past the corridor's own size the outline is the
    smallest rectangle around the corridor, which always fits.
    """
    # Circumscribe the rounded parts: the polygonal buffer then contains the true disc of the radius.
    circumscribe = 1.0 / math.cos(math.pi / (4 * _QUAD_SEGS))
    tolerance = max(0.05 * half_width_m, 0.1)
    margin = tolerance
    size = max(line.length, half_width_m)
    while tolerance <= size:
        ring = _buffer(line, (half_width_m + margin) * circumscribe).simplify(tolerance, preserve_topology=True)
        clearance = ring.exterior.distance(line) if ring.contains(line) else -math.inf
        if clearance < half_width_m:
            margin += max(half_width_m - clearance, 0.01 * half_width_m) if clearance > 0 else tolerance
            continue
        coords = _clockwise(ring)
        if len(coords) <= max_vertices:
            return coords
        tolerance *= 1.5
        margin = max(margin, tolerance)
    return _clockwise(_buffer(line, half_width_m * circumscribe).oriented_envelope)


def _buffer(line, distance: float) -> Polygon:
    buffered = line.buffer(distance, quad_segs=_QUAD_SEGS)
    if not isinstance(buffered, Polygon):
        raise RouteError(f"corridor: the track's buffer is a {buffered.geom_type}, not one polygon")
    return Polygon(buffered.exterior)


def _clockwise(polygon: Polygon) -> list[tuple[float, float]]:
    return list(orient(polygon, sign=-1.0).exterior.coords)[:-1]


def fence_items(shapes: Iterable[FenceShape]) -> tuple[MissionItem, ...]:
    """Fence items (numbered from 0) for polygons and circles, in order."""
    items: list[MissionItem] = []
    for shape in shapes:
        if isinstance(shape, FencePolygon):
            command = (Command.NAV_FENCE_POLYGON_VERTEX_INCLUSION if shape.inclusion
                       else Command.NAV_FENCE_POLYGON_VERTEX_EXCLUSION)
            for lat, lon in shape.vertices:
                items.append(_fence_item(len(items), command, float(len(shape.vertices)), lat, lon))
        else:
            command = Command.NAV_FENCE_CIRCLE_INCLUSION if shape.inclusion else Command.NAV_FENCE_CIRCLE_EXCLUSION
            items.append(_fence_item(len(items), command, float(shape.radius_m), *shape.center))
    return tuple(items)


def _fence_item(seq: int, command: Command, param1: float, lat: float, lon: float) -> MissionItem:
    return MissionItem(seq=seq, frame=Frame.GLOBAL, command=command, autocontinue=0, param1=param1,
                       x=degrees_to_e7(lat), y=degrees_to_e7(lon), mission_type=MissionType.FENCE)


def fence_shapes(items: Sequence[MissionItem]) -> list[FenceShape]:
    """The polygons and circles that fence items describe; raises on a broken polygon."""
    shapes: list[FenceShape] = []
    i = 0
    while i < len(items):
        item = items[i]
        if item.command in _CIRCLE_COMMANDS:
            if not (math.isfinite(item.param1) and item.param1 > 0):
                raise MissionValueError(f"fence item {item.seq}: circle radius param1 {item.param1!r} is not a "
                                        "positive number of metres")
            shapes.append(FenceCircle((item.lat, item.lon), item.param1, _CIRCLE_COMMANDS[item.command]))
            i += 1
            continue
        if item.command not in _POLYGON_COMMANDS:
            raise MissionValueError(f"fence item {item.seq}: command {item.command} is not a fence polygon or circle")
        count = item.param1
        if not (math.isfinite(count) and count >= 3 and count == int(count)):
            raise MissionValueError(f"fence item {item.seq}: vertex count param1 {count!r} is not an integer >= 3")
        vertices = items[i:i + int(count)]
        if len(vertices) != count or any(v.command != item.command or v.param1 != count for v in vertices):
            raise MissionValueError(
                f"fence item {item.seq}: polygon of {int(count)} vertices is cut short or mixed with other items")
        shapes.append(FencePolygon(tuple((v.lat, v.lon) for v in vertices), _POLYGON_COMMANDS[item.command]))
        i += int(count)
    return shapes
