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
   altitude, so the drone never flies a diagonal between layers; the waypoint at the head of a leg
   the plan hovers after (``holds_s``, :func:`check_holds`) holds that long (param1);
4. ``MAV_CMD_NAV_LAND`` at the destination; or, for a mission that comes home (``end`` ``"rtl"``),
   the planned way back (``back``, a route from the destination to the origin on the airways) and
   ``MAV_CMD_NAV_LAND`` at the origin; without a planned way back, ``MAV_CMD_NAV_RETURN_TO_LAUNCH``.

Every airway leg is flown at its layer's altitude, and a simplified leg that would cut into a
no-fly volume of the network keeps its whole street geometry. The autopilot's failsafe return is the
one :mod:`gateway.fence` sets (ArduCopter SmartRTL, retracing the flown track, or Land; PX4 Return
along the mission path): :func:`failsafe_warnings` warns only where that return can leave the
corridor or meet a no-fly volume, and, where a straight-line return-to-launch is still flown (a
generic autopilot's failsafe, an ArduPilot mission ending with ``NAV_RETURN_TO_LAUNCH``), where its
straight line home (at ``rtl_altitude_m``, the vehicle's ``RTL_ALT``, or at the altitude the drone
has when it is not given) would cross a no-fly volume or leave the fence.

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

import shapely
from shapely.geometry import LineString, Point, Polygon

from planner.airspace.geo import LocalProjection
from missions.errors import RouteError
from missions.fence import FENCE_MAX_VERTICES, corridor_fence
from missions.settings import FENCE_ALTITUDE_MARGIN, settings_problem
from missions.items import Command, Flavour, Frame, Home, Mission, MissionItem, degrees_to_e7
from missions.start import start_items, waits_in_mission
from planner.errors import RoutingError
from planner.fields import is_number
from planner.airspace.legs import Leg, route_legs
from planner.airspace.waypoints import flight_points_and_heads

__all__ = ["route_to_mission", "failsafe_warnings", "smartrtl_points_needed", "check_holds", "PX4_NUTTX_MAX_ITEMS",
           "ARDUPILOT_MAX_HOLD_S"]

#: PX4 on NuttX stores at most this many mission items (PX4 PR #18827); a longer mission warns.
PX4_NUTTX_MAX_ITEMS = 500
#: ``SPEED_TYPE`` of ``MAV_CMD_DO_CHANGE_SPEED`` for a multicopter: ground speed.
_SPEED_TYPE_GROUND = 1.0
_THROTTLE_NO_CHANGE = -1.0
#: An ArduCopter waypoint's hold is its 16-bit ``p1`` in whole seconds (below).
ARDUPILOT_MAX_HOLD_S = 65535

def route_to_mission(network: Any, route: Any, *, flavour: Flavour | str, settings: Any,
                     drone: Any = None, end: str | None = None, home_altitude_m: float | None = None,
                     fence_altitude_margin_m: float | None = None,
                     fence_max_vertices: int = FENCE_MAX_VERTICES,
                     layer_speeds_m_s: Mapping[str, float] | None = None, back: Any = None,
                     rtl_altitude_m: float | None = None, departure: datetime | None = None,
                     holds_s: Sequence[float] | None = None,
                     holds_until: Mapping[int, datetime] | None = None) -> Mission:
    """The mission that flies ``route``, numbered as ``flavour`` stores it.

    ``settings`` is a :class:`~missions.settings.MissionSettings`; ``end`` (``"land"`` or
    ``"rtl"``) overrides ``settings.end``. ``home_altitude_m`` is home's AMSL altitude where
    known (it only fills ``Home.alt`` and ArduPilot's item 0; on an AMSL network it defaults to the
    origin's ground elevation, else 0). With ``fence_altitude_margin_m`` the mission also asks for
    an altitude fence, relative to home, from the lowest layer minus the margin to the highest plus
    the margin (``Mission.fence_altitude``). ``layer_speeds_m_s`` gives a ground speed per layer
    name (layers not named keep ``settings.cruise_speed_m_s``).
    ``back`` is the planned way home (a route from the route's last node to a node at its origin)
    that an ``"rtl"`` end flies. ``rtl_altitude_m`` is the altitude of a straight-line
    return-to-launch, for its warnings (hook for the vehicle parameter ``RTL_ALT``; ``None``: the
    altitude the drone has; see :func:`failsafe_warnings`).
    ``departure`` (a UTC time) is when the mission must start: an ArduPilot mission then begins with
    ``NAV_DELAY`` items until that millisecond (:mod:`missions.start`); the other flavours are started at that
    time by the gateway (:mod:`gateway.start`), so their items do not change.
    ``holds_s`` gives, per leg of :func:`planner.airspace.legs.route_legs` (takeoff first), the seconds
    the drone hovers at the leg's head (a deconflicted plan's ``Placement.hovers``): that waypoint
    holds it (:func:`check_holds` says what each flavour can hold; a hold it cannot is a RouteError).
    ``holds_until`` maps such a leg to a UTC time the drone holds there until (a deconflicted plan's
    time resynchronisation, ``Placement.syncs``): on ArduPilot the waypoint is followed by the
    ``NAV_DELAY`` items of :func:`missions.start.start_items` (ArduCopter ``ModeAuto::do_nav_delay``
    holds mid-mission at the last waypoint until that UTC time of day); PX4's ``NAV_DELAY`` is
    relative only, so another flavour with one is a RouteError.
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
    holds = check_holds(holds_s, 2 + len(flown), flavour)[1:-1]
    untils = _check_untils(holds_until, 2 + len(flown), flavour)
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
    points, heads = flight_points_and_heads(flown, origin, altitudes[0], tolerance, volumes=network.volumes)
    hold_at = dict(zip(heads, holds))
    until_at = {heads[k - 1]: when for k, when in untils.items()}
    for index, (lat, lon, alt) in enumerate(points):
        real.append(_waypoint(lat, lon, alt, radius, frame, hold_at.get(index, 0.0)))
        if index in until_at:
            real.extend(start_items(until_at[index]))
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
    home = Home.on_grid(*origin, home_altitude_m)
    return Mission.assemble(
        real, home=home, flavour=flavour, cruise_speed=speed, hover_speed=settings.hover_speed_m_s,
        fence=fence.items, fence_altitude=_fence_altitude([a - ground for a in altitudes], fence_altitude_margin_m),
        warnings=_warnings(real, fence.half_width_m, tolerance + radius)
        + failsafe_warnings(points, origin, fence.polygon.vertices, network.volumes, rtl_altitude_m, projection,
                            flavour=flavour, half_width_m=fence.half_width_m, track_margin_m=tolerance + radius,
                            ends_with_rtl=real[-1].command == Command.NAV_RETURN_TO_LAUNCH),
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


#: ``SRTL_ACCURACY``'s default, metres (``SMARTRTL_ACCURACY_DEFAULT``, ``libraries/AP_SmartRTL/
#: AP_SmartRTL.h``): SmartRTL records a point every this far, simplifies within half of it
#: (``SMARTRTL_SIMPLIFY_EPSILON``, ``AP_SmartRTL::detect_simplifications``) and cuts loops whose
#: segments come within 0.99 of it (``SMARTRTL_PRUNING_DELTA``, ``detect_loops``): the retraced path
#: stays within it of the flown track. :mod:`gateway.fence` holds the vehicle to it.
SMARTRTL_ACCURACY_M = 2.0
#: ``SRTL_POINTS``' default and maximum (``SMARTRTL_POINTS_DEFAULT``, ``SMARTRTL_POINTS_MAX``).
SMARTRTL_POINTS_DEFAULT, SMARTRTL_POINTS_MAX = 300, 500
#: SmartRTL points a position item of a mission may keep after its cleanup: a corner flown round
#: (S-curves) keeps up to 3 points within ``SRTL_ACCURACY`` / 2; home and the takeoff column add 2.
#: ArduCopter 4.7.0-dev SITL kept at most 53 for drone-006 of simulation-2 (33 position items:
#: 101 here).
SMARTRTL_POINTS_PER_ITEM, SMARTRTL_POINTS_EXTRA = 3, 2
_POSITION_COMMANDS = frozenset({Command.NAV_WAYPOINT, Command.NAV_TAKEOFF, Command.NAV_LAND})


def smartrtl_points_needed(items: Sequence[MissionItem]) -> int:
    """An upper estimate of the SmartRTL points the flight of ``items`` (a mission's real items)
    keeps: :data:`SMARTRTL_POINTS_PER_ITEM` per position item plus :data:`SMARTRTL_POINTS_EXTRA`."""
    return _points_needed(sum(1 for item in items if item.command in _POSITION_COMMANDS))


def _points_needed(positions: int) -> int:
    return SMARTRTL_POINTS_PER_ITEM * positions + SMARTRTL_POINTS_EXTRA


def failsafe_warnings(points: Sequence[tuple[float, float, float]], home: tuple[float, float],
                      fence: Sequence[tuple[float, float]], volumes: Sequence[Any],
                      rtl_altitude_m: float | None, projection: LocalProjection, *,
                      flavour: Flavour = Flavour.GENERIC, half_width_m: float | None = None,
                      track_margin_m: float = 0.0, ends_with_rtl: bool = False) -> tuple[str, ...]:
    """Where the autopilot's failsafe return, triggered anywhere on the flight of ``points``
    (``(lat, lon, alt)`` waypoints from the top of the takeoff), can leave the ``fence`` polygon
    (``(lat, lon)`` vertices) or meet a no-fly volume; the return is the one :mod:`gateway.fence`
    sets for ``flavour``.

    ArduPilot: SmartRTL or Land (``FENCE_ACTION`` 5, the failsafes set alike). SmartRTL retraces the
    flown track (``libraries/AP_SmartRTL/AP_SmartRTL.cpp``) within :data:`SMARTRTL_ACCURACY_M` of
    it, back to the arming point, where it lands (``ArduCopter/mode_smart_rtl.cpp``,
    ``ModeSmartRTL::pre_land_position_run``): inside the corridor unless its half-width
    (``half_width_m``) is not above the track's own margin (``track_margin_m``: geometry tolerance
    plus acceptance radius) plus that accuracy. Where SmartRTL cannot start (no position at arming,
    its path buffer full, the position lost for 15 s: ``AP_SmartRTL::update``) the drone lands
    where it is (``ArduCopter/fence.cpp``, ``Copter::fence_check``; ``ArduCopter/events.cpp``,
    ``Copter::set_mode_SmartRTL_or_land_with_pause``): warned where that vertical descent from
    anywhere in a leg's corridor meets a no-fly volume, and where the flight may keep more SmartRTL
    points (:func:`smartrtl_points_needed`) than ``SRTL_POINTS``' default. A mission ending with
    ``NAV_RETURN_TO_LAUNCH`` (``ends_with_rtl``) flies ArduCopter's RTL mode from its last
    waypoint (``ModeAuto::do_RTL``): the straight line home, checked as a generic one below.

    PX4: Return with ``RTL_TYPE`` 2 flies the mission's own legs, on to its landing or back to home
    (``src/modules/navigator/rtl_mission_fast.cpp``, ``rtl_mission_fast_reverse.cpp``): nothing to
    warn (from outside mission mode it starts with a straight line to the closest mission item;
    :mod:`gateway.fence` says so).

    A generic autopilot's failsafe is unknown and assumed a plain return-to-launch: from each
    waypoint it climbs on the spot to ``rtl_altitude_m`` (when above the drone), flies the straight
    line to ``home`` and descends there; warned where that line leaves the fence or a part of it
    meets a no-fly volume in 3-D.
    """
    if flavour is Flavour.PX4:
        return ()
    fence_xy = Polygon(projection.to_xy(fence)) if len(fence) >= 3 else None
    if flavour is not Flavour.ARDUPILOT:
        return tuple(_straight_rtl_warnings(points, home, fence_xy, volumes, rtl_altitude_m, projection,
                                            "failsafe RTL"))
    warnings = []
    if half_width_m is not None and half_width_m <= track_margin_m + SMARTRTL_ACCURACY_M:
        warnings.append(f"failsafe SmartRTL retraces the flown track within SRTL_ACCURACY {SMARTRTL_ACCURACY_M:g} m: "
                        f"corridor half-width {half_width_m:g} m is not above geometry tolerance + acceptance radius "
                        f"+ {SMARTRTL_ACCURACY_M:g} m ({track_margin_m + SMARTRTL_ACCURACY_M:g} m), the return may "
                        "touch the fence")
    below = _volumes_below(points, volumes, projection, half_width_m, fence_xy)
    if below:
        warnings.append("failsafe SmartRTL or Land: where SmartRTL cannot start the drone lands where it is, "
                        f"descending through no-fly volume(s) {', '.join(map(repr, below))}")
    needed = _points_needed(len(points) + 2)          # the waypoints, the takeoff and the landing
    if needed > SMARTRTL_POINTS_DEFAULT:
        warnings.append(f"failsafe SmartRTL may keep up to {needed} points, more than SRTL_POINTS' default "
                        f"{SMARTRTL_POINTS_DEFAULT}: where its path fills up SmartRTL stops and the drone lands "
                        "where it is")
    if ends_with_rtl and points:
        warnings += _straight_rtl_warnings(points[-1:], home, fence_xy, volumes, rtl_altitude_m, projection,
                                           "the mission's closing RTL", count=False)
    return tuple(warnings)


def _straight_rtl_warnings(points: Sequence[tuple[float, float, float]], home: tuple[float, float],
                           fence_xy: Polygon | None, volumes: Sequence[Any], rtl_altitude_m: float | None,
                           projection: LocalProjection, what: str, *, count: bool = True) -> list[str]:
    """A straight-line return-to-launch from each of ``points`` (ArduCopter ``ModeRTL``: climb to
    ``RTL_ALT`` on the spot, fly straight home, descend): whether it leaves the fence, which no-fly
    volumes it meets in 3-D."""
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
        where = f"from {outside} of {len(points)} waypoints" if count else "from its last waypoint"
        warnings.append(f"{what} (straight home at {at}) leaves the fence {where}")
    if crossed:
        warnings.append(f"{what} (straight home at {at}) crosses no-fly volume(s) "
                        f"{', '.join(map(repr, sorted(crossed)))}")
    return warnings


def _volumes_below(points: Sequence[tuple[float, float, float]], volumes: Sequence[Any],
                   projection: LocalProjection, half_width_m: float | None,
                   fence_xy: Polygon | None) -> list[str]:
    """The names of the no-fly volumes below a leg of ``points`` (their ceiling under the leg) that a
    vertical descent from anywhere in its corridor (within ``half_width_m`` of the leg, inside the
    fence) would meet. A volume the leg's own altitude is in is the planner's and the fence's
    concern, not the failsafe's: the network closes the arcs through it."""
    if not volumes or len(points) < 2:
        return []
    xy = projection.to_xy([p[:2] for p in points])
    shapes = [(volume, shapely.transform(volume.shape, lambda lon_lat: projection.to_xy(lon_lat[:, ::-1])))
              for volume in volumes]
    met = set()
    for a, b, pa, pb in zip(xy, xy[1:], points, points[1:]):
        leg = LineString([a, b]) if tuple(a) != tuple(b) else Point(a)
        section = leg.buffer(half_width_m) if half_width_m else leg
        if fence_xy is not None and half_width_m:
            section = section.intersection(fence_xy)
        top = min(pa[2], pb[2])
        met.update(volume.name for volume, shape in shapes
                   if volume.ceiling_m < top and volume.overlaps(0.0, top) and shape.intersects(section))
    return sorted(met)


def _check_untils(holds_until: Mapping[int, datetime] | None, legs: int, flavour: Flavour) -> dict[int, datetime]:
    """``holds_until`` checked: legs between the takeoff and the landing, ArduPilot only (PX4's and a
    generic ``NAV_DELAY`` wait a relative time, src/modules/navigator/mission_block.cpp)."""
    untils = dict(holds_until or {})
    if untils and not waits_in_mission(flavour):
        raise RouteError(f"a hold until a time of day needs an ArduPilot mission ({flavour.value}'s NAV_DELAY "
                         "is relative)")
    for k in untils:
        if not 0 < k < legs - 1:
            raise RouteError(f"a hold until a time after leg {k}: only between the takeoff (0) and the landing "
                             f"({legs - 1})")
    return untils


def check_holds(holds_s: Sequence[float] | None, legs: int, flavour: Flavour) -> list[float]:
    """``holds_s`` (seconds after each of ``legs`` legs; ``None``: none) checked for a mission of
    ``flavour``: a hold is a number >= 0 after a leg that ends at a waypoint (not the takeoff nor the
    landing column), and one the flavour's ``NAV_WAYPOINT`` holds exactly:

    * ArduPilot: whole seconds up to :data:`ARDUPILOT_MAX_HOLD_S`. ``AP_Mission::mavlink_int_to_mission_cmd``
      (libraries/AP_Mission/AP_Mission.cpp) stores param1 in the 16-bit ``cmd.p1`` (``uint16_t``, so a
      fraction is truncated); ``ModeAuto::do_nav_wp`` (ArduCopter/mode_auto.cpp) sets ``loiter_time_max
      = cmd.p1`` and ``verify_nav_wp`` completes the waypoint once ``(millis() - loiter_time) / 1000 >=
      loiter_time_max``, the timer started when the waypoint is reached; with ``p1 > 0``
      ``ModeAuto::set_next_wp`` adds no next leg, so the copter stops there.
    * PX4 and generic: param1 in seconds (MAVLink ``MAV_CMD_NAV_WAYPOINT`` "Hold"); PX4's
      ``MavlinkMissionManager::parse_mavlink_mission_item`` keeps it as the float ``time_inside``
      (src/modules/mavlink/mavlink_mission.cpp) and ``MissionBlock::is_mission_item_reached_or_completed``
      (src/modules/navigator/mission_block.cpp) waits ``get_time_inside() * 1 s`` (microseconds) after
      the waypoint is reached, for a multicopter. A MAVLink parameter is a float32: whole seconds are
      exact up to 2^24.

    Returns one hold per leg (zeros without ``holds_s``).
    """
    holds = [0.0] * legs if holds_s is None else list(holds_s)
    if len(holds) != legs:
        raise RouteError(f"holds: the route has {legs} legs, got {len(holds)} holds")
    for k, hold in enumerate(holds):
        if not (is_number(hold) and hold >= 0):
            raise RouteError(f"holds: the hold after leg {k} must be seconds >= 0, got {hold!r}")
        if hold and k in (0, legs - 1):
            raise RouteError(f"holds: leg {k} is the {'takeoff' if k == 0 else 'landing'}, which ends at no "
                             f"waypoint to hold at, got {hold!r} s")
        if hold and flavour is Flavour.ARDUPILOT and (hold != int(hold) or hold > ARDUPILOT_MAX_HOLD_S):
            raise RouteError(f"holds: an ArduPilot waypoint holds whole seconds up to {ARDUPILOT_MAX_HOLD_S} "
                             f"(AP_Mission's 16-bit p1), so the hold of {hold!r} s after leg {k} would not be "
                             "flown as planned")
    return [float(hold) for hold in holds]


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


def _waypoint(lat: float, lon: float, altitude: float, acceptance_radius: float, frame: Frame,
              hold_s: float = 0.0) -> MissionItem:
    return MissionItem(seq=0, frame=frame, command=Command.NAV_WAYPOINT,
                       param1=hold_s, param2=acceptance_radius, param4=math.nan,
                       x=degrees_to_e7(lat), y=degrees_to_e7(lon), z=altitude)


def _land(lat: float, lon: float, ground: float, frame: Frame) -> MissionItem:
    return MissionItem(seq=0, frame=frame, command=Command.NAV_LAND,
                       param4=math.nan, x=degrees_to_e7(lat), y=degrees_to_e7(lon), z=ground)


def _rtl() -> MissionItem:
    return MissionItem(seq=0, frame=Frame.MISSION, command=Command.NAV_RETURN_TO_LAUNCH)
