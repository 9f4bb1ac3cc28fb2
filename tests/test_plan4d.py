"""missions.plan4d against the fleet's exported F3548 intents (missions.intents) and an independent geometry:
the outlines projected here with pyproj's own azimuthal-equidistant frame and compared with shapely, the
times read back from RFC 3339, the heights against the EGM2008 undulation at the outline's vertices, the
legs' end items measured with pyproj's geodesics, and the energy's α-cut from its trapezoid."""

from __future__ import annotations

import math
from datetime import datetime

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from pyproj import Geod, Transformer
from shapely.geometry import LineString, Point, Polygon
from shapely.ops import unary_union

from _live import START
from _watched import scenario_document
from missions.heights import IntentHeights, egm2008
from missions.intents import operational_intents
from missions.items import Command, Flavour
from missions.plan4d import ITEM_MATCH_M, planned_flight
from missions.slices import OUTLINE_REACH, VERTICAL_SLACK_M
from zsp.deconfliction import deconflict_scenario, departure_times, planned_holds
from zsp.jobs import mission_builder
from zsp.scenario import load_scenario

GEOD = Geod(ellps="WGS84")
#: m: the heights are rounded outwards to the centimetre, and the undulation is read over the posts around
#: the outline rather than at its vertices only.
HEIGHT_M = 0.05


@pytest.fixture(scope="module")
def fleet():
    """Per drone ``(placement, mission, plan, intent)`` of the watched grid scenario, home-referenced at
    ground elevation 0 everywhere."""
    scenario = load_scenario(scenario_document())
    result, _ = deconflict_scenario(scenario)
    settings_ = scenario.deconfliction.settings
    placements = {p.request.id: p for p in result.placed}
    departures, _ = departure_times(result, START, {d.id: Flavour.ARDUPILOT for d in scenario.drones})
    holds = planned_holds(result)
    heights = IntentHeights("home", {gid: 0.0 for _, gid in scenario.network.graph.nodes}, egm2008())
    intents = operational_intents(result, START, heights=heights)
    out = {}
    for drone in scenario.drones:
        placement = placements[drone.id]
        mission = mission_builder(scenario, drone, placement.chosen.route, departure=departures[drone.id],
                                  holds_s=holds.get(drone.id))(Flavour.ARDUPILOT)
        plan = planned_flight(placement, START, mission, horizontal_m=settings_.separation.horizontal_m,
                              vertical_m=settings_.separation.vertical_m, level=settings_.conflict_possibility,
                              battery_wh=scenario.aircraft_of(drone).battery_wh)
        out[drone.id] = (placement, mission, plan, intents[drone.id])
    return out, settings_


def _utc(value: str) -> float:
    return datetime.fromisoformat(value.replace("Z", "+00:00")).timestamp()


def _vertical(volume) -> bool:
    """Whether a plan volume is a vertical leg's (takeoff, landing, connector: one point, not a hover)."""
    return len(volume.xy) == 1 and volume.kind != "hover"


def _shape(volume):
    return Point(volume.xy[0]) if len(volume.xy) == 1 else LineString(volume.xy)


def test_its_volumes_envelop_the_exported_intents_slices_in_space_and_time(fleet):
    """Each exported volume (a slice of a leg, missions.slices) lies in one of the plan's leg volumes, in
    space, height and time, and each leg volume is the envelope of its slices: their outlines reach as
    far as its buffer (drawn around it, OUTLINE_REACH), their times span its own, and their heights reach
    its ceiling (each slice of a horizontal leg; a vertical leg's, sliced in altitude, together)."""
    fleet, _ = fleet
    geoid = egm2008()
    for placement, _, plan, intent in fleet.values():
        aeqd = Transformer.from_crs("EPSG:4326", f"+proj=aeqd +lat_0={plan.home[0]} +lon_0={plan.home[1]} "
                                    "+datum=WGS84 +units=m", always_xy=True)
        exported = intent["details"].volumes
        assert len(exported) >= len(plan.volumes) == len(placement.chosen.legs) + sum(h > 0 for h in placement.hovers)
        members = {k: [] for k in range(len(plan.volumes))}
        reaches = [_shape(v).buffer(v.radius_m * OUTLINE_REACH + 0.05, quad_segs=64) for v in plan.volumes]
        for v4 in exported:
            start, end = _utc(v4.time_start.value), _utc(v4.time_end.value)
            vertices = [(p.lng, p.lat) for p in v4.volume.outline_polygon.vertices]
            outline = Polygon([aeqd.transform(lon, lat) for lon, lat in vertices])
            undulations = geoid.undulation([lat for _, lat in vertices], [lon for lon, _ in vertices])
            lower = v4.volume.altitude_lower.value - min(undulations)
            upper = v4.volume.altitude_upper.value - max(undulations)
            holders = [k for k, volume in enumerate(plan.volumes)
                       if volume.start_s - 1e-3 <= start and end <= volume.end_s + 1e-3 and reaches[k].contains(outline)
                       and volume.floor_m - HEIGHT_M <= lower and upper <= volume.ceiling_m + HEIGHT_M
                       and (upper >= volume.ceiling_m - VERTICAL_SLACK_M - HEIGHT_M or _vertical(volume))]
            assert holders, (plan.drone, start, end)
            for k in holders:
                members[k].append((start, end, outline, upper))
        for k, volume in enumerate(plan.volumes):
            starts, ends, outlines, uppers = zip(*members[k])
            assert max(uppers) >= volume.ceiling_m - VERTICAL_SLACK_M - HEIGHT_M
            assert min(starts) == pytest.approx(volume.start_s, abs=1e-3)
            assert max(ends) == pytest.approx(volume.end_s, abs=1e-3)
            ours = _shape(volume).buffer(volume.radius_m, quad_segs=64)
            assert unary_union(outlines).hausdorff_distance(ours) <= volume.radius_m * (OUTLINE_REACH - 1) + 0.05


def test_each_leg_ends_at_its_mission_item_and_is_timed_by_its_placement(fleet):
    fleet, settings_ = fleet
    for placement, mission, plan, _ in fleet.values():
        items = {i.seq: i for i in mission.items}
        t0 = START.timestamp() + placement.departure_s
        times = placement.times()
        for leg, window in zip(placement.chosen.legs, plan.legs):
            k = window.leg
            assert window.entry == pytest.approx((t0 + placement.footprint.entry[k][0], t0 + placement.footprint.entry[k][1]))
            # the waypoint's item is reported once its hover (its own hold) is over
            hover = placement.hovers[k] if placement.hovers else 0.0
            assert window.exit == pytest.approx((t0 + placement.footprint.exit[k][0] + hover,
                                                 t0 + placement.footprint.exit[k][1] + hover))
            assert window.exit_modal == pytest.approx(START.timestamp() + times[k][1].modal + hover)
            assert window.exit[0] <= window.exit_modal <= window.exit[1]
            item = items[window.seq]
            # the takeoff leg ends at the waypoint straight above the origin after NAV_TAKEOFF: its flight time
            # runs to it (planner.flight.flown: the takeoff's climb and that waypoint's)
            wanted = {"landing": Command.NAV_LAND}.get(window.kind, Command.NAV_WAYPOINT)
            assert item.command == wanted
            if window.kind == "takeoff":
                before = [i for i in mission.items if i.seq < item.seq and i.command in (Command.NAV_TAKEOFF,
                                                                                        Command.NAV_WAYPOINT)]
                assert before[-1].command == Command.NAV_TAKEOFF and (item.x, item.y) == (before[-1].x, before[-1].y)
                assert item.z == pytest.approx(leg.altitude_to_m)
            elif wanted is Command.NAV_WAYPOINT:
                lat, lon = leg.track[-1]
                _, _, apart = GEOD.inv(lon, lat, item.y / 1e7, item.x / 1e7)
                assert apart <= ITEM_MATCH_M
        assert [w.seq for w in plan.legs] == sorted(w.seq for w in plan.legs)
        assert plan.departure_s == pytest.approx(START.timestamp() + times[0][0].modal)
        assert plan.arrival_s == pytest.approx(START.timestamp() + times[-1][1].modal)


def test_its_energy_is_the_modal_value_and_the_upper_end_of_the_alpha_cut(fleet):
    fleet, settings_ = fleet
    alpha = settings_.conflict_possibility
    for placement, _, plan, _ in fleet.values():
        a, b, c, d = placement.energy_wh.corners
        assert plan.energy_wh == pytest.approx(((b + c) / 2, d - alpha * (d - c)))


@settings(max_examples=200, deadline=None)
@given(x=st.floats(-300, 1300), y=st.floats(-300, 1300), up=st.floats(-20, 120), k=st.integers(0, 10))
def test_how_far_a_point_lies_outside_a_volume_is_shapelys_distance(fleet, x, y, up, k):
    fleet, _ = fleet
    volumes = [v for _, _, plan, _ in fleet.values() for v in plan.volumes]
    volume = volumes[k % len(volumes)]
    horizontal = _shape(volume).distance(Point(x, y))
    assert volume.distance_m(x, y) == pytest.approx(horizontal, abs=1e-6)
    below = volume.floor_m - up if volume.floor_m > 0 else 0.0      # a floor on the ground bounds nothing
    vertical = max(below, up - volume.ceiling_m, 0.0)
    assert volume.outside_by_m(x, y, up) == pytest.approx(max(horizontal - volume.radius_m, vertical, 0.0), abs=1e-6)


def test_local_is_metres_east_and_north_of_home(fleet):
    fleet, _ = fleet
    plan = next(iter(fleet.values()))[2]
    for azimuth, distance in ((0.0, 500.0), (90.0, 300.0), (225.0, 800.0)):
        lon, lat, _ = GEOD.fwd(plan.home[1], plan.home[0], azimuth, distance)
        x, y = plan.local(lat, lon)
        assert math.hypot(x, y) == pytest.approx(distance, abs=0.01)
        assert math.degrees(math.atan2(x, y)) % 360 == pytest.approx(azimuth, abs=0.01)
    assert np.allclose(plan.local(*plan.home), (0.0, 0.0))
