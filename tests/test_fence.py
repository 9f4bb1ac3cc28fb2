"""Corridor fences: the polygon holds the whole airway corridor and fits what autopilots store; the failsafe
return's warnings say where the return the gateway sets can still leave it."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely.geometry import LineString, Point, Polygon, box

from _mission_fixtures import BASE_LAT, BASE_LON, SETTINGS, metric, network_from_walk, offset
from missions.build import SMARTRTL_POINTS_DEFAULT, failsafe_warnings, route_to_mission
from missions.errors import MissionValueError, RouteError
from missions.fence import (
    FENCE_MAX_VERTICES,
    FenceCircle,
    FencePolygon,
    corridor_fence,
    fence_items,
    fence_shapes,
)
from missions.items import Command, Flavour, Frame, MissionItem, MissionType
from planner.airspace.areas import Area
from planner.airspace.geo import LocalProjection

tracks = st.lists(st.tuples(st.floats(-800, 800), st.floats(-800, 800)), min_size=1, max_size=25).map(
    lambda offsets: [offset(BASE_LAT, BASE_LON, east, north) for east, north in offsets])


def corridor_in_metres(track, half_width):
    """The true corridor, computed independently: UTM projection, fine round buffer."""
    xy = metric(track)
    line = Point(xy[0]) if len(set(xy)) == 1 else LineString(xy)
    return line, line.buffer(half_width, quad_segs=32)


@settings(max_examples=80, deadline=None)
@given(tracks, st.floats(2.0, 60.0))
def test_fence_contains_the_corridor_and_fits_the_vertex_budget(track, half_width):
    fence = corridor_fence(track, half_width)
    polygon = Polygon(metric(fence.polygon.vertices))
    line, corridor = corridor_in_metres(track, half_width)
    assert polygon.is_valid
    # Everything within the half-width of the track is inside (1 cm for the projections, 1e-7 rounding).
    assert polygon.buffer(0.01).contains(corridor)
    assert 3 <= len(fence.polygon.vertices) <= FENCE_MAX_VERTICES
    assert not LineString(metric(fence.polygon.vertices)).is_ring  # not closed: the autopilot closes it
    assert not polygon.exterior.is_ccw  # clockwise, as QGC writes polygons


@settings(max_examples=40, deadline=None)
@given(tracks, st.integers(4, 20))
def test_a_small_vertex_budget_is_honoured_and_still_holds_the_corridor(track, budget):
    fence = corridor_fence(track, 10.0, max_vertices=budget)
    assert len(fence.items) <= budget
    _, corridor = corridor_in_metres(track, 10.0)
    assert Polygon(metric(fence.polygon.vertices)).buffer(0.01).contains(corridor)


def test_fence_items_are_inclusion_vertices_as_qgc_and_mavsdk_make_them():
    track = [(BASE_LAT, BASE_LON), offset(BASE_LAT, BASE_LON, 500, 0), offset(BASE_LAT, BASE_LON, 500, 300)]
    fence = corridor_fence(track, 15.0)
    n = len(fence.items)
    assert [item.seq for item in fence.items] == list(range(n))
    for item, (lat, lon) in zip(fence.items, fence.polygon.vertices):
        assert item.command == Command.NAV_FENCE_POLYGON_VERTEX_INCLUSION
        assert (item.frame, item.mission_type, item.autocontinue, item.current) == (
            Frame.GLOBAL, MissionType.FENCE, 0, 0)
        assert (item.param1, item.param2) == (float(n), 0.0)
        assert (item.x, item.y) == (round(lat * 1e7), round(lon * 1e7))


def test_a_route_that_crosses_itself_gets_the_outer_ring_only():
    square = [(0, 0), (300, 0), (300, 300), (0, 300), (0, -50)]
    track = [offset(BASE_LAT, BASE_LON, east, north) for east, north in square]
    fence = corridor_fence(track, 10.0)
    polygon = Polygon(metric(fence.polygon.vertices))
    middle = metric([offset(BASE_LAT, BASE_LON, 150, 150)])[0]
    assert polygon.contains(Point(middle))  # the hole of the loop is not expressible: it is inside


def test_a_single_position_gets_a_disc():
    fence = corridor_fence([(BASE_LAT, BASE_LON)], 20.0)
    polygon = Polygon(metric(fence.polygon.vertices))
    centre = Point(metric([(BASE_LAT, BASE_LON)])[0])
    assert polygon.exterior.distance(centre) >= 20.0 - 0.01
    assert polygon.exterior.hausdorff_distance(centre) < 20.0 * 1.3


def test_shapes_and_items_convert_both_ways():
    polygon = FencePolygon(((21.0, -102.0), (21.001, -102.0), (21.001, -101.999)), inclusion=False)
    circle = FenceCircle((21.0005, -102.0005), 75.5, inclusion=True)
    items = fence_items([polygon, circle])
    assert [item.command for item in items] == [Command.NAV_FENCE_POLYGON_VERTEX_EXCLUSION] * 3 + [
        Command.NAV_FENCE_CIRCLE_INCLUSION]
    assert items[3].param1 == 75.5
    assert fence_shapes(items) == [polygon, circle]


def vertex(seq, count, command=Command.NAV_FENCE_POLYGON_VERTEX_INCLUSION):
    return MissionItem(seq=seq, frame=Frame.GLOBAL, command=command, param1=count, x=seq, y=seq,
                       mission_type=MissionType.FENCE)


@pytest.mark.parametrize("items, message", [
    ([vertex(0, 3), vertex(1, 3)], "cut short"),
    ([vertex(0, 2), vertex(1, 2)], "not an integer >= 3"),
    ([vertex(0, 3.5), vertex(1, 3.5), vertex(2, 3.5)], "not an integer >= 3"),
    ([vertex(0, math.inf), vertex(1, math.inf), vertex(2, math.inf)], "not an integer >= 3"),
    ([vertex(0, 0.0, Command.NAV_FENCE_CIRCLE_INCLUSION)], "circle radius param1 0.0 is not a positive number"),
    ([vertex(0, math.nan, Command.NAV_FENCE_CIRCLE_EXCLUSION)], "circle radius param1 nan is not a positive"),
    ([vertex(0, math.inf, Command.NAV_FENCE_CIRCLE_INCLUSION)], "circle radius param1 inf is not a positive"),
    ([vertex(0, 3), vertex(1, 3), vertex(2, 3, Command.NAV_FENCE_POLYGON_VERTEX_EXCLUSION)], "mixed"),
    ([MissionItem(seq=0, frame=0, command=5000, mission_type=MissionType.FENCE)], "not a fence polygon"),
])
def test_broken_fence_items_are_refused(items, message):
    with pytest.raises(MissionValueError, match=message):
        fence_shapes(items)


@pytest.mark.parametrize("half_width", [0.0, -5.0, math.nan, math.inf, "10"])
def test_bad_half_widths_are_refused(half_width):
    with pytest.raises(RouteError, match="half-width"):
        corridor_fence([(BASE_LAT, BASE_LON)], half_width)


def test_empty_track_and_tiny_budget_are_refused():
    with pytest.raises(RouteError, match="no positions"):
        corridor_fence([], 10.0)
    with pytest.raises(RouteError, match="max_vertices"):
        corridor_fence([(BASE_LAT, BASE_LON)], 10.0, max_vertices=3)


# --- the failsafe return's warnings (missions.build.failsafe_warnings) ---------------------------

#: An L out and along at 100 m: 400 m east, then 400 m north. Home is its start.
L_TRACK = [(0, 0), (400, 0), (400, 400)]


def l_flight(altitude=100.0, steps=L_TRACK):
    points = [(*offset(BASE_LAT, BASE_LON, e, n), altitude) for e, n in steps]
    fence = corridor_fence([p[:2] for p in points], 10.0).polygon.vertices
    return points, fence


def area_around(east, north, half_m, name, floor_m=0.0, ceiling_m=math.inf):
    (s_lat, w_lon), (n_lat, e_lon) = (offset(BASE_LAT, BASE_LON, east - half_m, north - half_m),
                                      offset(BASE_LAT, BASE_LON, east + half_m, north + half_m))
    return Area(name, box(w_lon, s_lat, e_lon, n_lat), floor_m, ceiling_m)


def warn(flavour, volumes=(), *, half_width=10.0, margin=3.0, ends_with_rtl=False, rtl_alt=None, flight=None):
    points, fence = flight or l_flight()
    return failsafe_warnings(points, (BASE_LAT, BASE_LON), fence, volumes, rtl_alt, LocalProjection(BASE_LAT, BASE_LON),
                             flavour=flavour, half_width_m=half_width, track_margin_m=margin,
                             ends_with_rtl=ends_with_rtl)


def test_the_straight_rtl_of_a_generic_autopilot_cuts_the_corner_of_the_l():
    """From the far end of the L the straight line home crosses the inside of the corner."""
    inside_corner = area_around(150, 200, 30, "yard")
    assert warn(Flavour.GENERIC, [inside_corner]) == (
        "failsafe RTL (straight home at its altitude) leaves the fence from 1 of 3 waypoints",
        "failsafe RTL (straight home at its altitude) crosses no-fly volume(s) 'yard'")


def test_smartrtl_retraces_the_l_so_ardupilot_warns_nothing_and_px4_returns_along_the_mission():
    inside_corner = area_around(150, 200, 30, "yard")
    assert warn(Flavour.ARDUPILOT, [inside_corner]) == ()
    assert warn(Flavour.PX4, [inside_corner]) == ()


def test_a_corridor_too_narrow_for_smartrtls_accuracy_warns():
    (warning,) = warn(Flavour.ARDUPILOT, half_width=4.5, margin=3.0)
    assert warning.startswith("failsafe SmartRTL retraces the flown track within SRTL_ACCURACY 2 m: corridor "
                              "half-width 4.5 m is not above geometry tolerance + acceptance radius + 2 m (5 m)")
    assert warn(Flavour.ARDUPILOT, half_width=5.5, margin=3.0) == ()


def test_the_land_fallback_warns_for_a_volume_below_the_corridor_only():
    below = area_around(200, 8, 5, "low roof", ceiling_m=50.0)          # under the first leg, at its edge
    above = area_around(200, 0, 5, "high band", floor_m=150.0)
    beside = area_around(200, 30, 5, "off the corridor", ceiling_m=50.0)
    assert warn(Flavour.ARDUPILOT, [below, above, beside]) == (
        "failsafe SmartRTL or Land: where SmartRTL cannot start the drone lands where it is, descending through "
        "no-fly volume(s) 'low roof'",)
    # A volume the leg flies through is closed by the planner and is no failsafe matter.
    through = area_around(200, 0, 5, "full height")
    assert warn(Flavour.ARDUPILOT, [through]) == ()


def test_a_mission_that_ends_with_rtl_on_ardupilot_flies_the_straight_line_from_its_last_waypoint():
    (warning,) = warn(Flavour.ARDUPILOT, ends_with_rtl=True, rtl_alt=15.0)
    assert warning == "the mission's closing RTL (straight home at 15 m) leaves the fence from its last waypoint"
    assert warn(Flavour.PX4, ends_with_rtl=True) == ()                     # PX4: Return reverses the mission


def test_a_flight_longer_than_smartrtls_default_buffer_warns():
    many = [(0, 0)] + [(10 * i, 20 * (i % 2)) for i in range(1, 110)]
    points, fence = l_flight(steps=many)
    warnings = warn(Flavour.ARDUPILOT, flight=(points, fence))
    assert any(f"more than SRTL_POINTS' default {SMARTRTL_POINTS_DEFAULT}" in w for w in warnings), warnings


def test_route_to_mission_warns_per_flavour():
    network, route = network_from_walk([("airway", (400, 0), []), ("airway", (0, 400), [])])
    warnings = {flavour: route_to_mission(network, route, flavour=flavour, settings=SETTINGS).warnings
                for flavour in (Flavour.ARDUPILOT, Flavour.PX4, Flavour.GENERIC)}
    assert warnings[Flavour.ARDUPILOT] == warnings[Flavour.PX4] == ()
    assert any(w.startswith("failsafe RTL (straight home") for w in warnings[Flavour.GENERIC])
    rtl = route_to_mission(network, route, flavour=Flavour.ARDUPILOT, settings=SETTINGS, end="rtl").warnings
    assert any(w.startswith("the mission's closing RTL (straight home at its altitude) leaves the fence")
               for w in rtl), rtl
