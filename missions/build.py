"""Planned routes become waypoint missions that fly the same on ArduPilot and PX4.

:func:`route_to_mission` turns a :class:`~planner.search.routes.Route` through an
:class:`~planner.airspace.network.AirwayNetwork` into a :class:`~missions.items.Mission`, from the route's
3-D legs (:func:`planner.airspace.legs.route_legs`):

0. for a mission with a ``departure`` on ArduPilot, ``MAV_CMD_NAV_DELAY`` until that UTC second and
   one more for the fraction of a second (:mod:`missions.start`);
1. ``MAV_CMD_NAV_TAKEOFF`` at the origin, straight up to the first layer's altitude;
2. ``MAV_CMD_DO_CHANGE_SPEED`` (ground speed, ``MAV_FRAME_MISSION``) when a cruise speed is set,
   and again on arriving on a layer whose speed (``layer_speeds_m_s``) differs;
3. one ``MAV_CMD_NAV_WAYPOINT`` per airway node and per kept shape point of each arc's geometry
   (Douglas–Peucker within the tolerance, in metres, in a local metric projection), each at its
   layer's altitude; at a layer change a vertical waypoint at the same position with the new
   altitude, so the drone never flies a diagonal between layers;
4. ``MAV_CMD_NAV_LAND`` at the destination; or, for a mission that comes home (``end`` ``"rtl"``),
   the planned way back (``back``, a route from the destination to the origin on the airways) and
   ``MAV_CMD_NAV_LAND`` at the origin; without a planned way back, ``MAV_CMD_NAV_RETURN_TO_LAUNCH``.

Every airway leg is flown at its layer's altitude, and a simplified leg that would cut into a
no-fly volume of the network keeps its whole street geometry. The autopilot's own return-to-launch
stays the failsafe: the mission warns where its straight line home (at ``rtl_altitude_m``, the
vehicle's ``RTL_ALT`` / PX4 ``RTL_RETURN_ALT``, or at the altitude the drone has when it is not
given) would cross a no-fly volume or leave the fence.

Positions use ``MAV_FRAME_GLOBAL_RELATIVE_ALT_INT`` when layer altitudes are above the takeoff point,
which is home, and ``MAV_FRAME_GLOBAL_INT`` with AMSL altitudes when the network's altitude reference
is ``"amsl"`` (so every drone flies a layer at the same height whatever its home's elevation);
commands without a position use ``MAV_FRAME_MISSION``, which PX4 requires. Yaw
parameters are NaN ("keep the yaw mode"), as QGroundControl writes them. The corridor fence of
:mod:`missions.fence` goes to ``Mission.fence``.
"""

from __future__ import annotations

import math
from datetime import datetime
from collections.abc import Iterator, Mapping, Sequence
from typing import Any

from shapely.geometry import LineString, Point, Polygon

from planner.airspace.geo import LocalProjection
from missions.errors import RouteError
from missions.fence import FENCE_MAX_VERTICES, corridor_fence
from missions.settings import FENCE_ALTITUDE_MARGIN, settings_problem
from missions.items import Command, Flavour, Frame, Home, Mission, MissionItem, degrees_to_e7
from missions.start import start_items, waits_in_mission
from planner.errors import RoutingError
from planner.airspace.legs import Leg, route_legs

__all__ = ["route_to_mission", "flight_points", "PX4_NUTTX_MAX_ITEMS"]

#: PX4 on NuttX stores at most this many mission items (PX4 PR #18827); a longer mission warns.
PX4_NUTTX_MAX_ITEMS = 500
#: ``SPEED_TYPE`` of ``MAV_CMD_DO_CHANGE_SPEED`` for a multicopter: ground speed.
_SPEED_TYPE_GROUND = 1.0
_THROTTLE_NO_CHANGE = -1.0

def route_to_mission(network: Any, route: Any, *, flavour: Flavour | str, settings: Any,
                     drone: Any = None, end: str | None = None, home_altitude_m: float | None = None,
                     fence_altitude_margin_m: float | None = None,
                     fence_max_vertices: int = FENCE_MAX_VERTICES,
                     layer_speeds_m_s: Mapping[str, float] | None = None, back: Any = None,
                     rtl_altitude_m: float | None = None, departure: datetime | None = None) -> Mission:
    """The mission that flies ``route``, numbered as ``flavour`` stores it.

    ``settings`` is a :class:`~missions.settings.MissionSettings`; ``end`` (``"land"`` or
    ``"rtl"``) overrides ``settings.end``. ``home_altitude_m`` is home's AMSL altitude where
    known (it only fills ``Home.alt`` and ArduPilot's item 0; on an AMSL network it defaults to the
    origin's ground elevation, else 0). With ``fence_altitude_margin_m`` the mission also asks for
    an altitude fence, relative to home, from the lowest layer minus the margin to the highest plus
    the margin (``Mission.fence_altitude``). ``layer_speeds_m_s`` gives a ground speed per layer
    name (layers not named keep ``settings.cruise_speed_m_s``).
    ``back`` is the planned way home (a route from the route's last node to a node at its origin)
    that an ``"rtl"`` end flies. ``rtl_altitude_m`` is the altitude of the autopilot's failsafe
    return, for its warnings (hook for the vehicle parameters ``RTL_ALT`` / ``RTL_RETURN_ALT``;
    ``None``: the altitude the drone has).
    ``departure`` (a UTC time) is when the mission must start: an ArduPilot mission then begins with
    ``NAV_DELAY`` items until that millisecond (:mod:`missions.start`); the other flavours are started at that
    time by the gateway (:mod:`gateway.start`), so their items do not change.
    """
    flavour = _flavour(flavour)
    end = settings.end if end is None else end
    if end not in ("land", "rtl"):
        raise RouteError(f"mission end: expected 'land' or 'rtl', got {end!r}")
    problem = settings_problem(settings)
    if problem:
        raise RouteError(problem)
    radius, tolerance = float(settings.acceptance_radius_m), float(settings.geometry_tolerance_m)
    speed = settings.cruise_speed_m_s

    if back is not None and end != "rtl":
        raise RouteError(f"a planned way back is flown by missions that end with 'rtl', not {end!r}")
    takeoff, *flown, landing = _legs(network, route)
    if back is not None:
        flown, landing = flown + _back_legs(network, route, back), None
    frame = Frame.GLOBAL_INT if getattr(network, "altitude_reference", "home") == "amsl" else Frame.GLOBAL_RELATIVE_ALT_INT
    ground = takeoff.altitude_from_m
    if home_altitude_m is None:
        home_altitude_m = ground if frame == Frame.GLOBAL_INT else 0.0
    origin = takeoff.track[0]
    altitudes = [takeoff.altitude_to_m] + [leg.altitude_to_m for leg in flown]
    projection = LocalProjection(*origin)
    speeds = _layer_speeds(takeoff, flown, speed, layer_speeds_m_s)
    real = list(start_items(departure)) if departure is not None and waits_in_mission(flavour) else []
    real.append(_takeoff(origin, altitudes[0], frame))
    current = next(speeds, None)
    if current is not None:
        real.append(_change_speed(current))
    previous = None
    points = flight_points(flown, origin, altitudes[0], tolerance, projection, volumes=network.volumes)
    for lat, lon, alt in points:
        real.append(_waypoint(lat, lon, alt, radius, frame))
        if previous is not None and alt != previous:         # arrived on another layer
            new = next(speeds)
            if new is not None and new != current:
                real.append(_change_speed(new))
                current = new
        previous = alt
    if end == "land":
        real.append(_land(*landing.track[0], landing.altitude_to_m, frame))
    else:
        real.append(_rtl() if back is None else _land(*origin, ground, frame))

    track = [origin] + [position for leg in flown for position in leg.track]
    fence = corridor_fence(track, settings.corridor_half_width_m, max_vertices=fence_max_vertices,
                           projection=projection)
    # Home on the 1e-7 degree grid MISSION_ITEM_INT carries, so every file gives it back exactly.
    home = Home(degrees_to_e7(origin[0]) / 1e7, degrees_to_e7(origin[1]) / 1e7, home_altitude_m)
    return Mission.assemble(
        real, home=home, flavour=flavour, cruise_speed=speed, hover_speed=settings.hover_speed_m_s,
        fence=fence.items, fence_altitude=_fence_altitude([a - ground for a in altitudes], fence_altitude_margin_m),
        warnings=_warnings(real, fence.half_width_m, tolerance + radius)
        + failsafe_warnings(points, origin, fence.polygon.vertices, network.volumes, rtl_altitude_m, projection),
        name=str(drone.id) if drone is not None else "",
    )


def _layer_speeds(takeoff: Leg, flown: Sequence[Leg], cruise: float | None,
                  layer_speeds: Mapping[str, float] | None) -> Iterator[float | None]:
    """The ground speed of the first layer, then of the layer reached at each layer change, in order."""
    layers = [takeoff.tail[0]] + [leg.head[0] for leg in flown if leg.altitude_to_m != leg.altitude_from_m]
    for layer in layers:
        value = (layer_speeds or {}).get(layer, cruise)
        if value is not None and not _non_negative(value, f"speed of layer {layer!r}") > 0:
            raise RouteError(f"mission settings: the speed of layer {layer!r} must be above 0 m/s, got {value!r}")
        yield None if value is None else float(value)


def _fence_altitude(altitudes: Sequence[float], margin: float | None) -> tuple[float, float] | None:
    """``(floor, ceiling)``: the route's lowest layer minus ``margin`` (not below 0), highest plus it."""
    if margin is None:
        return None
    if isinstance(margin, bool) or not isinstance(margin, (int, float)) or not FENCE_ALTITUDE_MARGIN.admits(margin):
        raise RouteError(f"fence altitude margin: must be within {FENCE_ALTITUDE_MARGIN}, got {margin!r}")
    return (max(min(altitudes) - margin, 0.0), max(altitudes) + margin)


def _warnings(real: Sequence[MissionItem], half_width_m: float, corner_margin_m: float) -> tuple[str, ...]:
    """What an integrator should know before uploading: storage limits, a corridor too tight."""
    warnings = []
    if len(real) > PX4_NUTTX_MAX_ITEMS:
        warnings.append(f"mission has {len(real)} items; PX4 on NuttX stores at most {PX4_NUTTX_MAX_ITEMS}")
    # The flown track keeps within the tolerance of the airway plus the acceptance radius at corners.
    if half_width_m <= corner_margin_m:
        warnings.append(f"corridor half-width {half_width_m:g} m is not above geometry tolerance + "
                        f"acceptance radius ({corner_margin_m:g} m): the drone may touch the fence at corners")
    return tuple(warnings)


def _legs(network: Any, route: Any, **columns: bool) -> tuple[Leg, ...]:
    """The route's legs, takeoff and landing columns included; a route that does not fit is a RouteError."""
    try:
        return route_legs(network, route, **columns)
    except RoutingError as exc:
        raise RouteError(str(exc)) from None


def _back_legs(network: Any, route: Any, back: Any) -> list[Leg]:
    """The airway and connector legs of the way back, checked to join the route at both ends."""
    start, end = tuple(back.nodes)[:1], tuple(back.nodes)[-1:]
    if start != tuple(route.nodes)[-1:]:
        raise RouteError(f"way back: starts at {start[0] if start else None!r}, "
                         f"not where the route ends ({route.nodes[-1]!r})")
    if end[0][1] != route.nodes[0][1]:
        raise RouteError(f"way back: ends at {end[0]!r}, not at the origin {route.nodes[0][1]!r}")
    *legs, landing = _legs(network, back, takeoff=False)
    return legs


def failsafe_warnings(points: Sequence[tuple[float, float, float]], home: tuple[float, float],
                      fence: Sequence[tuple[float, float]], volumes: Sequence[Any],
                      rtl_altitude_m: float | None, projection: LocalProjection) -> tuple[str, ...]:
    """Where the autopilot's return-to-launch failsafe, triggered at a waypoint, would go wrong.

    From each waypoint ``(lat, lon, alt)`` RTL climbs on the spot to ``rtl_altitude_m`` (when above
    the drone), flies the straight line to ``home`` and descends there (ArduPilot's RTL mode and
    PX4's return mode without rally points do this). Warns when that line leaves the ``fence``
    polygon (``(lat, lon)`` vertices) or a part of it meets a no-fly volume in 3-D.
    """
    fence_xy = Polygon(projection.to_xy(fence)) if len(fence) >= 3 else None
    home_xy = projection.to_xy([home])[0]
    outside, crossed = 0, set()
    for (lat, lon, alt), xy in zip(points, projection.to_xy([p[:2] for p in points])):
        altitude = alt if rtl_altitude_m is None else max(alt, rtl_altitude_m)
        line = LineString([xy, home_xy]) if tuple(xy) != tuple(home_xy) else None
        if fence_xy is not None and line is not None and not fence_xy.covers(line):
            outside += 1
        ground = LineString([(lon, lat), (home[1], home[0])])
        for volume in volumes:
            if (volume.overlaps(alt, altitude) and volume.shape.intersects(Point(lon, lat))) \
                    or (volume.overlaps(altitude, altitude) and volume.shape.intersects(ground)) \
                    or (volume.overlaps(0.0, altitude) and volume.shape.intersects(Point(home[1], home[0]))):
                crossed.add(volume.name)
    at = "its altitude" if rtl_altitude_m is None else f"{rtl_altitude_m:g} m"
    warnings = []
    if outside:
        warnings.append(f"failsafe RTL (straight home at {at}) leaves the fence from {outside} of "
                        f"{len(points)} waypoints")
    if crossed:
        warnings.append(f"failsafe RTL (straight home at {at}) crosses no-fly volume(s) "
                        f"{', '.join(map(repr, sorted(crossed)))}")
    return tuple(warnings)


def flight_points(legs: Sequence[Leg], origin: tuple[float, float], altitude: float, tolerance_m: float,
                  projection: LocalProjection | None = None,
                  volumes: Sequence[Any] = ()) -> list[tuple[float, float, float]]:
    """The waypoints ``(lat, lon, alt)`` of the airway and connector ``legs``: nodes, kept shape
    points and vertical layer changes, from ``origin`` at ``altitude`` (the top of the takeoff).

    An arc's interior shape points are kept where Douglas–Peucker needs them to stay within ``tolerance_m`` of the geometry. A layer
    change first reaches the head's position at the old altitude (a connector is already there),
    then climbs or descends on the spot. Where the simplified leg would meet one of the no-fly
    ``volumes`` at its altitude (the street itself does not: the arc is open), every shape point
    is kept.
    """
    projection = projection or LocalProjection(*origin)
    points = [(*origin, altitude)]
    for leg in legs:
        head = leg.track[-1]
        kept = _kept_shape_points(leg.track, projection, tolerance_m)
        if len(kept) < len(leg.track) - 2 and _meets(volumes, [leg.track[0], *kept, head], leg.altitude_from_m):
            kept = list(leg.track[1:-1])
        for lat, lon in kept:
            _append(points, lat, lon, leg.altitude_from_m)
        if leg.altitude_to_m != leg.altitude_from_m:
            _append(points, *head, leg.altitude_from_m)
        points.append((*head, leg.altitude_to_m))
    return points


def _meets(volumes: Sequence[Any], track: Sequence[tuple[float, float]], altitude: float) -> bool:
    """Whether the ``(lat, lon)`` polyline at ``altitude`` meets any of the no-fly ``volumes``."""
    spanning = [volume for volume in volumes if volume.spans(altitude)]
    if not spanning:
        return False
    line = LineString([(lon, lat) for lat, lon in track])
    return any(volume.shape.intersects(line) for volume in spanning)


def _append(points: list[tuple[float, float, float]], lat: float, lon: float, alt: float) -> None:
    """Append a waypoint unless it repeats the previous one (same 1e-7 position and altitude)."""
    last = points[-1]
    same = (degrees_to_e7(last[0]) == degrees_to_e7(lat) and degrees_to_e7(last[1]) == degrees_to_e7(lon)
            and last[2] == alt)
    if not same:
        points.append((lat, lon, alt))


def _kept_shape_points(geometry, projection: LocalProjection, tolerance_m: float) -> list[tuple[float, float]]:
    """The interior points of ``geometry`` that Douglas–Peucker keeps within ``tolerance_m`` metres."""
    if len(geometry) <= 2:
        return []
    xy = projection.to_xy(geometry)
    kept = LineString(xy).simplify(tolerance_m, preserve_topology=False).coords
    # Douglas–Peucker keeps a subset of the vertices, in order, with their exact coordinates.
    kept_xy, indices, k = [tuple(c) for c in kept], [], 0
    for i, point in enumerate(map(tuple, xy.tolist())):
        if k < len(kept_xy) and point == kept_xy[k]:
            indices.append(i)
            k += 1
    return [geometry[i] for i in indices if 0 < i < len(geometry) - 1]


def _non_negative(value: Any, what: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
        raise RouteError(f"mission settings: {what} must be a non-negative number, got {value!r}")
    return float(value)


def _flavour(flavour: Flavour | str) -> Flavour:
    try:
        return flavour if isinstance(flavour, Flavour) else Flavour(flavour)
    except ValueError:
        raise RouteError(f"flavour: {flavour!r} is not one of {[f.value for f in Flavour]}") from None


def _takeoff(origin: tuple[float, float], altitude: float, frame: Frame) -> MissionItem:
    return MissionItem(seq=0, frame=frame, command=Command.NAV_TAKEOFF,
                       param4=math.nan, x=degrees_to_e7(origin[0]), y=degrees_to_e7(origin[1]), z=altitude)


def _change_speed(speed: float) -> MissionItem:
    return MissionItem(seq=0, frame=Frame.MISSION, command=Command.DO_CHANGE_SPEED,
                       param1=_SPEED_TYPE_GROUND, param2=speed, param3=_THROTTLE_NO_CHANGE)


def _waypoint(lat: float, lon: float, altitude: float, acceptance_radius: float, frame: Frame) -> MissionItem:
    return MissionItem(seq=0, frame=frame, command=Command.NAV_WAYPOINT,
                       param2=acceptance_radius, param4=math.nan,
                       x=degrees_to_e7(lat), y=degrees_to_e7(lon), z=altitude)


def _land(lat: float, lon: float, ground: float, frame: Frame) -> MissionItem:
    return MissionItem(seq=0, frame=frame, command=Command.NAV_LAND,
                       param4=math.nan, x=degrees_to_e7(lat), y=degrees_to_e7(lon), z=ground)


def _rtl() -> MissionItem:
    return MissionItem(seq=0, frame=Frame.MISSION, command=Command.NAV_RETURN_TO_LAUNCH)
