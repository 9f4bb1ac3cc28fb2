"""Simulated vehicles that fly (sitl_stubs.flight, sitl_stubs.failsafe): on a fake clock, and over loopback UDP.

The oracles are independent of the stub: missions are laid out with pyproj (planner.airspace.geo)
and corridors with shapely, the fence test is checked against shapely, positions against the
mission's own polyline and their own finite differences, and what the firmware reports (which item
reached when, the landed states, the modes) against the firmware sources the modules cite.
"""

from __future__ import annotations

import math
import time
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from shapely.geometry import LineString, Point, Polygon

from gateway.dialect import mavlink
from gateway.messages import (CommandAck, CommandLong, ExtendedSysState, GlobalPositionInt, Heartbeat,
                              MissionCurrent, MissionItemReached, StatusText)
from missions.items import Command, Flavour, Frame, Home, MissionItem, MissionType, home_item
from planner.airspace.geo import LocalProjection
from planner.flight.autopilot import DEFAULTS, descent_time, stopping_distance
from sitl_stubs.clock import VehicleClock
from sitl_stubs.errors import FaultScriptError
from sitl_stubs.failsafe import AUTO, LAND, RTL, SMART_RTL_MODE, Fence, smartrtl_path
from sitl_stubs.faults import FaultScript, Push
from sitl_stubs.flight import FlightSetup
from sitl_stubs.launch import Launch
from sitl_stubs.location import north_east, offset, polygon_outside
from sitl_stubs.peer import Peer
from sitl_stubs.position import Position

HOME = Home(47.397742, 8.545594, 488.0)
PROJECTION = LocalProjection(HOME.lat, HOME.lon)
ON_GROUND, IN_AIR, TAKEOFF, LANDING = (mavlink.MAV_LANDED_STATE_ON_GROUND, mavlink.MAV_LANDED_STATE_IN_AIR,
                                       mavlink.MAV_LANDED_STATE_TAKEOFF, mavlink.MAV_LANDED_STATE_LANDING)
#: An L: 300 m east, then 300 m north, at 50 m; the corridor 10 m either side of it.
TRACK = [(0.0, 0.0), (300.0, 0.0), (300.0, 300.0)]
CORRIDOR = LineString(TRACK).buffer(10.0, cap_style=2, join_style=2)


def _e7(x: float, y: float) -> tuple[int, int]:
    lat, lon = PROJECTION.to_latlon([(x, y)])[0]
    return round(lat * 1e7), round(lon * 1e7)


def _xy(lat_e7: int, lon_e7: int) -> tuple[float, float]:
    return tuple(float(c) for c in PROJECTION.to_xy([(lat_e7 / 1e7, lon_e7 / 1e7)])[0])


def mission(flavour: Flavour = Flavour.ARDUPILOT, track=TRACK, *, altitude=50.0, end=Command.NAV_LAND,
            speed: float | None = 8.0, first: tuple[MissionItem, ...] = ()) -> tuple[MissionItem, ...]:
    """Takeoff, DO_CHANGE_SPEED (unless ``speed`` is None), a waypoint at each track point, then ``end``."""
    items = [*first, MissionItem(seq=0, frame=Frame.GLOBAL_RELATIVE_ALT_INT, command=Command.NAV_TAKEOFF, z=altitude)]
    if speed is not None:
        items.append(MissionItem(seq=0, frame=Frame.MISSION, command=Command.DO_CHANGE_SPEED, param1=1.0,
                                 param2=speed, param3=-1.0))
    for x, y in track:
        items.append(MissionItem(seq=0, frame=Frame.GLOBAL_RELATIVE_ALT_INT, command=Command.NAV_WAYPOINT,
                                 x=_e7(x, y)[0], y=_e7(x, y)[1], z=altitude))
    if end == Command.NAV_LAND:
        items.append(MissionItem(seq=0, frame=Frame.GLOBAL_RELATIVE_ALT_INT, command=Command.NAV_LAND,
                                 x=_e7(*track[-1])[0], y=_e7(*track[-1])[1], z=0.0))
    elif end is not None:
        items.append(MissionItem(seq=0, frame=Frame.MISSION, command=end))
    if flavour is Flavour.ARDUPILOT:
        items.insert(0, home_item(HOME))
    return tuple(replace(item, seq=k, current=int(k == 0)) for k, item in enumerate(items))


def corridor_fence(polygon: Polygon = CORRIDOR) -> tuple[MissionItem, ...]:
    vertices = list(polygon.exterior.coords)[:-1]
    return tuple(MissionItem(seq=k, frame=Frame.GLOBAL_INT, command=Command.NAV_FENCE_POLYGON_VERTEX_INCLUSION,
                             param1=float(len(vertices)), x=_e7(*v)[0], y=_e7(*v)[1], mission_type=MissionType.FENCE)
                 for k, v in enumerate(vertices))


class Flown:
    """A Launch flying ``items`` on a fake clock: armed at 0, started at ``start``, stepped to ``until``, told
    to make an item current at each ``(t, seq)`` of ``set_current`` (``results``: its MAV_RESULTs); what it
    said (``said``: ``(t, message)``) and where it was (``track``: every ``step`` seconds). With
    ``change`` ``(t, items)`` its stored mission becomes those items at ``t`` (a partial write, or a PX4's whole
    upload: the item it flags ``current`` told)."""

    def __init__(self, items, *, flavour=Flavour.ARDUPILOT, fence=None, action=5, push=None, params=None,
                 start=0.5, until=400.0, step=0.25, rtc=None, set_current=(), change=None):
        params = {"SRTL_ACCURACY": 2.0, "SRTL_POINTS": 300, "RTL_ALT": 1500.0, **(params or {})}
        setup = FlightSetup(flavour, HOME, DEFAULTS, lambda name, default: params.get(name, default),
                            None if fence is None else Fence.from_items(4, 100.0, 300.0, fence), action, push)
        stored = [items]
        self.launch = launch = Launch(flavour, lambda: stored[0], rtc, setup=lambda: setup,
                                      position=Position(flavour, HOME))
        self.said, self.track = [], []
        for t, command in ((0.0, CommandLong(1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1.0)),
                           (start, CommandLong(1, 1, mavlink.MAV_CMD_MISSION_START, 0, 0.0, 0.0))):
            result, replies = launch.command(command, t)
            assert result == mavlink.MAV_RESULT_ACCEPTED
            self.said += [(t, m) for m in replies]
        t, jumps, self.results = start, sorted(set_current), []
        while t < until:
            deadline = launch.next_deadline()
            t = min(t + step, deadline) if deadline is not None and deadline > t else t + step
            if jumps and jumps[0][0] <= t:
                t, seq = jumps.pop(0)
                result, replies = launch.set_current(seq, t)
                self.results.append(result)
                self.said += [(t, m) for m in replies]
            if change is not None and t >= change[0] and stored[0] is items:
                stored[0] = change[1]
                launch.mission_changed(t, next((i.seq for i in change[1] if i.current), None))
            self.said += [(t, m) for m in launch.on_timeout(t)]
            self.track.append((t, launch.global_position(t), launch.extended_sys_state(t).landed_state,
                               launch.mode, launch.armed))

    def of(self, kind):
        return [(t, m) for t, m in self.said if isinstance(m, kind)]

    def xy(self, position: GlobalPositionInt) -> tuple[float, float]:
        return _xy(position.lat, position.lon)

    def landed_states(self) -> list[int]:
        states = [s for _, _, s, _, _ in self.track]
        return [s for k, s in enumerate(states) if k == 0 or states[k - 1] != s]


# --- the mission on a fake clock ------------------------------------------------------------------

def test_an_ardupilot_flies_its_mission_reports_what_arducopter_reports_lands_and_disarms():
    items = mission()
    flown = Flown(items)
    reached = [m.seq for _, m in flown.of(MissionItemReached)]
    # the DO_CHANGE_SPEED overwrites the NAV_TAKEOFF's report (one pending index per link); NAV_LAND none
    assert reached == [2, 3, 4, 5]
    assert flown.landed_states() == [ON_GROUND, TAKEOFF, IN_AIR, LANDING, ON_GROUND]
    assert not flown.launch.armed and flown.launch.mode == AUTO
    landing = next(k for k, (_, _, s, _, _) in enumerate(flown.track) if s == LANDING)
    landed_at = next(t for t, _, s, _, _ in flown.track[landing:] if s == ON_GROUND)
    disarmed_at = next(t for t, _, _, _, armed in flown.track if not armed)
    assert 0 < disarmed_at - landed_at <= 0.5 + 0.25                  # MOT_SPOOL_TIME to ground idle, then disarmed
    _, last, _, _, _ = flown.track[-1]
    assert math.dist(flown.xy(last), TRACK[-1]) < 0.05 and last.relative_alt == 0 and last.alt == 488000
    # the disarm resets the mission, which starts again from its first item, disarmed (the SITL's
    # "Mission: 1 Takeoff" after "Disarming motors")
    current = flown.launch.mission_current(MissionCurrent(0, 6))
    assert (current.seq, current.mission_state, current.mission_mode) == (1, mavlink.MISSION_STATE_ACTIVE, 1)


def test_the_reported_positions_follow_the_mission_at_the_speeds_they_say():
    flown = Flown(mission(), step=0.1)
    cruise = [(t, p) for t, p, state, _, _ in flown.track if state == IN_AIR]
    line = LineString(TRACK)
    assert max(line.distance(Point(flown.xy(p))) for _, p in cruise) < 2.5        # corners cut within WPNAV_RADIUS
    assert all(abs(p.relative_alt - 50_000) < 50 and p.alt == p.relative_alt + 488_000 for _, p in cruise)
    speeds = [math.hypot(p.vx, p.vy) / 100 for _, p in cruise]
    assert max(speeds) == pytest.approx(8.0, abs=0.02)                            # the DO_CHANGE_SPEED's 8 m/s
    for (t0, a), (t1, b) in zip(cruise, cruise[1:]):
        (x0, y0), (x1, y1) = flown.xy(a), flown.xy(b)
        east, north = (x1 - x0) / (t1 - t0), (y1 - y0) / (t1 - t0)
        assert (north, east) == pytest.approx(((a.vx + b.vx) / 200, (a.vy + b.vy) / 200), abs=0.15)  # vx north
    east = [p.hdg for _, p in cruise if 50 < flown.xy(p)[0] < 250 and flown.xy(p)[1] < 20]
    north = [p.hdg for _, p in cruise if 50 < flown.xy(p)[1] < 250]
    assert set(east) == {9000} and set(north) == {0}                             # faces the leg it flies
    climbing = [p.vz for _, p, state, _, _ in flown.track if state == TAKEOFF]
    assert min(climbing) == -250                                                  # WPNAV_SPEED_UP, down positive


def test_a_px4_reports_every_item_the_landing_too_and_disarms_after_landing():
    items = mission(Flavour.PX4)
    flown = Flown(items, flavour=Flavour.PX4)
    assert [m.seq for _, m in flown.of(MissionItemReached)] == [i.seq for i in items]
    landed_at = next(t for t, m in flown.of(MissionItemReached) if m.seq == items[-1].seq)
    disarmed_at = next(t for t, _, _, _, armed in flown.track if not armed)
    assert disarmed_at - landed_at == pytest.approx(2.0, abs=0.25)                # COM_DISARM_LAND
    current = flown.launch.mission_current(MissionCurrent(0, len(items)))
    assert (current.seq, current.mission_state) == (items[-1].seq, mavlink.MISSION_STATE_COMPLETE)
    assert flown.launch.mode == 4 << 16 | 4 << 24                                 # AUTO_MISSION


def test_each_flavour_flies_its_own_firmware_s_model():
    """The simulated PX4 reaches its items when planner.flight.px4 says (its acceptance radius the items'
    param2, armed 0.5 s before MISSION_START), the ArduPilot when planner.flight.autopilot says."""
    from planner.flight import autopilot, px4
    from sitl_stubs.flight import mission_route

    for flavour, model, params in ((Flavour.PX4, px4, px4.PX4_DEFAULTS), (Flavour.ARDUPILOT, autopilot, DEFAULTS)):
        items = mission(flavour)
        items = tuple(replace(i, param2=3.0) if i.command == Command.NAV_WAYPOINT else i for i in items)
        takeoff = next(k for k, i in enumerate(items) if i.command == Command.NAV_TAKEOFF)
        route = mission_route(items, takeoff, HOME)
        extra = {"radii_m": [3.0 if r else None for r in route.radii]} if flavour is Flavour.PX4 else {}
        flight = model.fly_path(route.points, route.speeds, params=params, holds_s=route.holds, armed_s=0.5, **extra)
        flown = Flown(items, flavour=flavour)
        reported = {m.seq: t for t, m in flown.of(MissionItemReached)}
        expected = {done[0]: 0.5 + flight.reached_s[k] for k, done in enumerate(route.done) if k and done}
        shared = sorted(set(reported) & set(expected))
        assert len(shared) >= len(TRACK)
        for seq in shared:
            assert reported[seq] == pytest.approx(expected[seq], abs=1e-6), (flavour, seq)


def test_a_px4_s_next_flight_computed_ahead_is_the_one_its_mission_start_flies():
    """sitl_stubs.flight.prepare on what the launch would fly (Launch.upcoming), then MISSION_START: the flight
    takes the model computed ahead (the very object, not computed again), and it is the model of its route."""
    from planner.flight import px4
    from sitl_stubs.flight import flight_model, prepare

    items = mission(Flavour.PX4, speed=7.5)
    setup = FlightSetup(Flavour.PX4, HOME, DEFAULTS, lambda name, default: default)
    launch = Launch(Flavour.PX4, lambda: items, None, setup=lambda: setup, position=Position(Flavour.PX4, HOME))
    upcoming = launch.upcoming()
    route = upcoming[0]
    prepare(*upcoming)
    computed = flight_model.cache_info().misses
    result, _ = launch.command(CommandLong(1, 1, mavlink.MAV_CMD_MISSION_START, 0, 0.0, 0.0), 3.0)
    assert result == mavlink.MAV_RESULT_ACCEPTED and flight_model.cache_info().misses == computed
    own = px4.fly_path(route.points, route.speeds, params=setup.px4, holds_s=route.holds, armed_s=0.0,
                       radii_m=route.radii)
    assert launch.flight.model.reached_s == pytest.approx(own.reached_s) and launch.upcoming() is None   # armed


@pytest.mark.parametrize("lead", [5.0, 0.5])
def test_an_ardupilot_s_next_flight_computed_ahead_is_the_one_its_takeoff_flies(lead):
    """Armed at 0, MISSION_START at 0.5 runs the first NAV_DELAY (``lead`` s; at 0.5 s the motors are still in
    their ARMING_DELAY_SEC at the takeoff), then sitl_stubs.flight.prepare on what Launch.upcoming says: the
    takeoff at the delay's end, however late the clock gets to it, flies the model computed ahead (none computed
    again), armed when it was and held at its mid-mission NAV_DELAY until that one's UTC time. Before its start, a
    mission with such a hold has nothing computed ahead: the hold's length waits for the start."""
    from planner.flight.autopilot import liftoff_time, spool_up_time
    from sitl_stubs.flight import flight_model, prepare

    utc0, target = 1_766_552_400.25, 1_766_552_497.0             # 2025-12-24 05:00:00.25, 05:01:37 UTC
    first = MissionItem(seq=0, frame=Frame.MISSION, command=Command.NAV_DELAY, param1=lead)
    hold = MissionItem(seq=0, frame=Frame.MISSION, command=Command.NAV_DELAY, param1=-1.0, param2=5.0, param3=1.0,
                       param4=37.0)
    plain = mission(first=(first,))
    corner = next(k for k, i in enumerate(plain) if i.command == Command.NAV_WAYPOINT and (i.x, i.y) == _e7(*TRACK[1]))
    items = tuple(replace(item, seq=k) for k, item in enumerate((*plain[:corner + 1], hold, *plain[corner + 1:])))
    setup = FlightSetup(Flavour.ARDUPILOT, HOME, DEFAULTS, lambda name, default: default)
    launch = Launch(Flavour.ARDUPILOT, lambda: items, lambda: utc0, setup=lambda: setup,
                    position=Position(Flavour.ARDUPILOT, HOME))
    launch.utc(0.0)                                              # its UTC read at boot, as the peer does
    assert launch.upcoming() is None
    for t, command in ((0.0, CommandLong(1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1.0)),
                       (0.5, CommandLong(1, 1, mavlink.MAV_CMD_MISSION_START, 0, 0.0, 0.0))):
        assert launch.command(command, t)[0] == mavlink.MAV_RESULT_ACCEPTED
    prepare(*launch.upcoming())
    computed = flight_model.cache_info().misses
    launch.on_timeout(0.5 + lead + 0.3)                          # the clock gets to the delay's end late
    flight = launch.flight
    assert flight is not None and flight_model.cache_info().misses == computed
    assert flight.start == pytest.approx(0.5 + lead + 0.001, abs=1e-9) and launch.upcoming() is None   # + the tick
    assert flight.model.liftoff_s == pytest.approx(spool_up_time(DEFAULTS, flight.start) + liftoff_time(DEFAULTS))
    k = flight.route.done.index((items[corner].seq,))            # the corner waypoint, where it is held
    assert launch.utc(flight.start + flight.model.reached_s[k]) == pytest.approx(target, abs=1e-3)   # millis()


@pytest.mark.parametrize("kind", ["seconds", "utc"])
def test_a_nav_delay_after_a_waypoint_holds_the_copter_there_until_it_ends(kind):
    """ArduCopter (mode_auto.cpp): ``set_next_wp`` stops at a waypoint whose next navigation command is
    a ``NAV_DELAY``, ``do_nav_delay`` holds it there 20 s or until a UTC time of day on its clock
    ("Delaying N sec"), ``verify_nav_delay`` completes it; then the next waypoint, from rest."""
    utc0 = 1_766_552_400.25                                       # 2025-12-24 05:00:00.25 UTC
    target = 1_766_552_497.0                                      # 05:01:37
    hms = (5.0, 1.0, 37.0)
    delay = (MissionItem(seq=0, frame=Frame.MISSION, command=Command.NAV_DELAY, param1=20.0) if kind == "seconds"
             else MissionItem(seq=0, frame=Frame.MISSION, command=Command.NAV_DELAY, param1=-1.0, param2=hms[0],
                              param3=hms[1], param4=hms[2]))
    plain = mission()
    corner = next(k for k, i in enumerate(plain) if i.command == Command.NAV_WAYPOINT and (i.x, i.y) == _e7(*TRACK[1]))
    items = (*plain[:corner + 1], delay, *plain[corner + 1:])
    items = tuple(replace(item, seq=k) for k, item in enumerate(items))
    flown = Flown(items, until=400.0, step=0.05, rtc=lambda: utc0)
    reached = {m.seq: t for t, m in flown.of(MissionItemReached)}
    arrived, left = reached[corner], reached[corner + 1]
    if kind == "seconds":
        assert 20.0 < left - arrived <= 20.001 + 1e-9          # verify_nav_delay: the first millis() past the wait
    else:
        assert flown.launch.utc(left) == pytest.approx(target, abs=1e-3)
        assert utc0 + 30 < flown.launch.utc(arrived) < target   # it arrived well before its time
    texts = [m.text for t, m in flown.of(StatusText) if arrived <= t <= left]
    assert texts == [f"Delaying {int(left - arrived)} sec"]
    held = [(t, p) for t, p, *_ in flown.track if arrived < t < left]
    assert held and all(math.dist(flown.xy(p), TRACK[1]) < 0.05 and (p.vx, p.vy, p.vz) == (0, 0, 0)
                        for _, p in held)
    # the next waypoint, 300 m on from rest at 8 m/s at most, and the landing after it
    assert reached[corner + 2] - left > 300 / 8.0
    assert flown.landed_states()[-1] == ON_GROUND


def test_a_sync_reached_after_its_time_holds_a_day_until_a_ground_station_makes_the_next_waypoint_current():
    """AP_RTC::get_time_utc: a time of day just passed is "roughly 86340000" ms away, so ModeAuto::do_nav_delay
    holds the copter at the waypoint a day ("Delaying 86xxx sec"); MAV_CMD_DO_SET_MISSION_CURRENT to the
    waypoint after it (AP_Mission::set_current_cmd -> advance_current_nav_cmd) starts it at once: the delay is
    never reported reached, and the next leg is flown from rest as after a delay that ended."""
    utc0 = 1_766_552_400.25                                       # 2025-12-24 05:00:00.25 UTC
    late = MissionItem(seq=0, frame=Frame.MISSION, command=Command.NAV_DELAY, param1=-1.0, param2=5.0, param3=0.0,
                       param4=10.0)                               # 05:00:10: passed before it gets there
    ended = MissionItem(seq=0, frame=Frame.MISSION, command=Command.NAV_DELAY, param1=20.0)
    plain = mission()
    corner = next(k for k, i in enumerate(plain) if i.command == Command.NAV_WAYPOINT and (i.x, i.y) == _e7(*TRACK[1]))

    def held(delay):
        return tuple(replace(item, seq=k) for k, item in enumerate((*plain[:corner + 1], delay, *plain[corner + 1:])))

    probe = Flown(held(late), until=200.0, step=0.05, rtc=lambda: utc0)
    arrived = next(t for t, m in probe.of(MissionItemReached) if m.seq == corner)
    [(_, text)] = [(t, m) for t, m in probe.of(StatusText) if t >= arrived]
    day_ms = 24 * 3600 * 1000
    wait_s = int(text.text.split()[1])
    assert text.text.startswith("Delaying ") and day_ms - 200_000 < wait_s * 1000 < day_ms
    assert wait_s == (10_000 - round((probe.launch.utc(arrived) - utc0 + 0.25) * 1000) + day_ms) // 1000
    assert not any(t > arrived for t, m in probe.of(MissionItemReached))          # still there at 200 s
    release_at = arrived + 15.0
    flown = Flown(held(late), until=400.0, step=0.05, rtc=lambda: utc0, set_current=((release_at, corner + 2),))
    assert flown.results == [mavlink.MAV_RESULT_ACCEPTED]
    reached = {m.seq: t for t, m in flown.of(MissionItemReached)}
    assert corner + 1 not in reached                             # the delay it dropped
    still = [(t, p) for t, p, *_ in flown.track if arrived < t < release_at]
    assert still and all(math.dist(flown.xy(p), TRACK[1]) < 0.05 and (p.vx, p.vy, p.vz) == (0, 0, 0)
                         for _, p in still)
    # the leg after it takes what it takes after a delay that ended (20 s) there
    after_delay = Flown(held(ended), until=400.0, step=0.05)
    ended_reached = {m.seq: t for t, m in after_delay.of(MissionItemReached)}
    assert reached[corner + 2] - release_at == pytest.approx(ended_reached[corner + 2] - ended_reached[corner + 1],
                                                              abs=1e-6)
    assert flown.landed_states()[-1] == ON_GROUND and not flown.launch.armed


def test_a_jump_the_stub_cannot_fly_is_refused():
    """In flight, an item made current anywhere but past the NAV_DELAY holding the copter is not simulated."""
    flown = Flown(mission(), until=60.0, set_current=((30.0, 5),))
    assert flown.results == [mavlink.MAV_RESULT_FAILED]
    assert [m.seq for _, m in flown.of(MissionItemReached)][:1] == [2]


def _holding(items, holds: dict[int, float]):
    """``items`` with the waypoints ``holds`` names (by seq) holding those seconds."""
    return tuple(replace(i, param1=holds[i.seq]) if i.seq in holds else i for i in items)


#: An ArduPilot mission along four points: home, takeoff, speed, waypoints 3..6, landing.
FOUR = [(0.0, 0.0), (300.0, 0.0), (300.0, 300.0), (600.0, 300.0)]


def _reached(flown: Flown) -> dict[int, float]:
    return {m.seq: t for t, m in flown.of(MissionItemReached)}


@pytest.mark.parametrize("before", [{}, {5: 4.0}], ids=["a stop made", "a hold lengthened"])
def test_a_hold_written_ahead_of_the_copter_is_flown_from_then_on(before):
    """A partial write (ArduPilot's ``replace_cmd``) while the copter flies to waypoint 4 makes waypoint 5 hold
    12 s: the flight until then is the one it flew (every position, every report), and from then on it is the
    flight of the mission that held 12 s there from the start (``do_nav_wp`` reads ``p1`` when 5 becomes
    current): the same reports at the same times."""
    plain = _holding(mission(track=FOUR), before)
    held = _holding(plain, {5: 12.0})
    unchanged, oracle = Flown(plain, step=0.1), Flown(held, step=0.1)
    at = next(t for t, m in unchanged.of(MissionItemReached) if m.seq == 3) + 5.0       # flying to waypoint 4
    changed = Flown(plain, step=0.1, change=(at, held))
    assert [(t, p) for t, p, *_ in changed.track if t < at] == [(t, p) for t, p, *_ in unchanged.track if t < at]
    assert _reached(changed) == pytest.approx(_reached(oracle), abs=1e-9)
    assert _reached(changed)[5] - _reached(unchanged)[5] > 12.0 - before.get(5, 0.0) - 1.0
    assert [(t, p) for t, p, *_ in changed.track if t > at] == [(t, p) for t, p, *_ in oracle.track if t > at]


def test_a_hold_written_at_the_current_waypoint_or_one_passed_is_not_flown():
    """``AP_Mission::replace_cmd``: a replaced active command has no effect until it is restarted; a waypoint
    passed is never flown again: neither is held."""
    plain = mission(track=FOUR)
    unchanged = Flown(plain, step=0.1)
    at = next(t for t, m in unchanged.of(MissionItemReached) if m.seq == 3) + 5.0       # 4 is current
    changed = Flown(plain, step=0.1, change=(at, _holding(plain, {3: 9.0, 4: 9.0})))
    assert _reached(changed) == _reached(unchanged)


def _unflagged(items):
    """``items`` as a PX4 in flight is sent them (gateway.rehover.px4_items): no item ``current``."""
    return tuple(replace(i, current=0) for i in items)


def test_a_px4_given_its_whole_mission_with_a_hold_ahead_flies_it_on_from_its_current_waypoint():
    """A whole mission uploaded with no item current while the PX4 flies to waypoint 3 (``MissionBase::
    updateMavlinkMission`` keeps its index, waypoint 4 is read from the new mission when it becomes current):
    the flight until then is the one it flew, and from then on that of the mission holding 12 s at 4 from the
    start."""
    plain = mission(Flavour.PX4, track=FOUR)
    held = _unflagged(_holding(plain, {4: 12.0}))
    unchanged, oracle = Flown(plain, flavour=Flavour.PX4, step=0.1), Flown(held, flavour=Flavour.PX4, step=0.1)
    at = next(t for t, m in unchanged.of(MissionItemReached) if m.seq == 2) + 5.0       # flying to waypoint 3
    changed = Flown(plain, flavour=Flavour.PX4, step=0.1, change=(at, held))
    assert [(t, p) for t, p, *_ in changed.track if t < at] == [(t, p) for t, p, *_ in unchanged.track if t < at]
    assert _reached(changed) == pytest.approx(_reached(oracle), abs=1e-9)
    assert _reached(changed)[4] - _reached(unchanged)[4] > 11.0


def test_a_px4_holding_at_its_current_waypoint_when_its_mission_is_replaced_begins_the_hold_again():
    """``Mission::setActiveMissionItems`` ends with ``reset_mission_item_reached``: 4 s into waypoint 3's 10 s
    hold, a new mission (a hold ahead changed) makes it hold 10 s from then, and every item after is as late."""
    plain = _holding(mission(Flavour.PX4, track=FOUR), {3: 10.0})
    unchanged = Flown(plain, flavour=Flavour.PX4, step=0.1)
    at = _reached(unchanged)[3] - 6.0                                                    # 4 s into the hold
    changed = Flown(plain, flavour=Flavour.PX4, step=0.1, change=(at, _unflagged(_holding(plain, {5: 3.0}))))
    assert _reached(changed)[3] == pytest.approx(at + 10.0, abs=0.11)
    assert _reached(changed)[4] - _reached(unchanged)[4] == pytest.approx(4.0, abs=0.11)


def test_a_px4_upload_flagging_another_item_in_flight_is_not_simulated():
    """PX4 would fly the flagged item next (``MissionBase::updateMavlinkMission``): the stub does not, the flight
    goes on as it was (documented in sitl_stubs.launch.Launch.mission_changed)."""
    plain = mission(Flavour.PX4, track=FOUR)
    unchanged = Flown(plain, flavour=Flavour.PX4, step=0.1)
    at = next(t for t, m in unchanged.of(MissionItemReached) if m.seq == 2) + 5.0
    changed = Flown(plain, flavour=Flavour.PX4, step=0.1, change=(at, _holding(plain, {4: 12.0})))   # item 0 flagged
    assert _reached(changed) == _reached(unchanged)


def test_a_mission_without_a_landing_hovers_at_its_last_waypoint():
    flown = Flown(mission(end=None), until=200.0)
    assert [m.seq for _, m in flown.of(MissionItemReached)] == [2, 3, 4, 5]
    _, last, state, _, armed = flown.track[-1]
    assert state == IN_AIR and armed and math.dist(flown.xy(last), TRACK[-1]) < 0.05
    assert last.relative_alt == 50_000 and (last.vx, last.vy, last.vz) == (0, 0, 0)


def test_a_return_to_launch_item_flies_home_straight_lands_and_completes_the_mission():
    items = mission(end=Command.NAV_RETURN_TO_LAUNCH)
    flown = Flown(items, until=500.0)
    rtl = items[-1].seq
    assert [m.seq for _, m in flown.of(MissionItemReached)] == [2, 3, 4, 5, rtl]   # verify_RTL: reached once down
    home_leg = [flown.xy(p) for t, p, state, _, _ in flown.track if state == IN_AIR and t > flown.of(
        MissionItemReached)[3][0] + 1.0]
    assert max(LineString([TRACK[-1], (0, 0)]).distance(Point(xy)) for xy in home_leg) < 0.5   # the straight line
    _, last, state, _, armed = flown.track[-1]
    assert state == ON_GROUND and not armed and math.hypot(*flown.xy(last)) < 0.05
    current = flown.launch.mission_current(MissionCurrent(0, len(items) - 1))
    assert (current.seq, current.mission_state) == (0, mavlink.MISSION_STATE_COMPLETE)


def test_after_landing_a_mission_held_for_its_departure_waits_again_for_it():
    """The reset mission restarts with its NAV_DELAY (ModeAuto::do_nav_delay), disarmed: a time of day
    would be tomorrow's, a relative delay (this one) waits again, and its takeoff never leaves."""
    delay = MissionItem(seq=0, frame=Frame.MISSION, command=Command.NAV_DELAY, param1=3.0)
    flown = Flown(mission(first=(delay,)), until=300.0)
    texts = [m.text for _, m in flown.of(StatusText)]
    assert texts == ["Delaying 3 sec", "Delaying 3 sec"] and not flown.launch.armed
    assert flown.launch.departure.at == pytest.approx(3.501)          # verify_nav_delay's tick past the wait


# --- the failsafe return ---------------------------------------------------------------------------

def _outside(flown: Flown, samples) -> list[float]:
    return [0.0 if CORRIDOR.covers(Point(flown.xy(p))) else CORRIDOR.exterior.distance(Point(flown.xy(p)))
            for _, p, _, _, _ in samples]


def test_pushed_out_of_its_corridor_it_returns_on_smartrtl_along_the_way_it_came_and_lands_home():
    push = Push(after_s=40.0, north_m=30.0, east_m=0.0, over_s=5.0)               # while it flies east
    flown = Flown(mission(), fence=corridor_fence(), action=5, push=push, until=500.0)
    [(breach, text)] = flown.of(StatusText)
    assert (text.text, text.severity) == ("Polygon breached", mavlink.MAV_SEVERITY_NOTICE)
    assert not any(t > breach for t, _ in flown.of(MissionItemReached))           # the mission stopped
    back = [s for s in flown.track if s[0] >= breach]
    assert {mode for _, _, _, mode, _ in back} == {SMART_RTL_MODE}
    current = flown.launch.mission_current(MissionCurrent(0, 6))
    assert (current.mission_state, current.mission_mode) == (mavlink.MISSION_STATE_NOT_STARTED, 0)
    outside = _outside(flown, back)
    # it brakes to its stopping point (WPNAV_ACCEL, PSC_POSXY_P 1) beyond the breach, then comes back in
    at_breach = next(p for t, p, _, _, _ in flown.track if t >= breach)
    speed = math.hypot(at_breach.vx, at_breach.vy) / 100
    assert 0 < max(outside) <= stopping_distance(speed, 1.0, 2.5) + 0.5
    back_in = next(k for k in range(outside.index(max(outside)), len(outside)) if outside[k] == 0.0)
    assert max(outside[back_in:]) <= 1.0                                          # SRTL_ACCURACY / 2 of the track
    _, last, state, mode, armed = flown.track[-1]
    assert state == ON_GROUND and not armed and math.hypot(*flown.xy(last)) < 0.05   # home, where it armed
    landing = [t for t, _, s, _, _ in back if s == LANDING]
    assert landing[-1] - landing[0] == pytest.approx(descent_time(2.0) + 1.0, abs=0.5)   # from 2 m up, detected


def test_the_straight_rtl_it_replaces_cuts_across_and_report_only_flies_on():
    push = Push(after_s=80.0, north_m=0.0, east_m=-30.0, over_s=5.0)               # while it flies north
    rtl = Flown(mission(), fence=corridor_fence(), action=1, push=push, until=500.0)
    back = [s for s in rtl.track if s[0] >= rtl.of(StatusText)[0][0]]
    assert {mode for _, _, _, mode, _ in back} == {RTL}
    assert max(_outside(rtl, back)) > 50                                          # home in a straight line
    report = Flown(mission(), fence=corridor_fence(), action=0, push=push, until=500.0)
    assert [m.text for _, m in report.of(StatusText)] == ["Polygon breached"]
    assert [m.seq for _, m in report.of(MissionItemReached)] == [2, 3, 4, 5]         # the mission went on
    assert math.dist(report.xy(report.track[-1][1]), TRACK[-1]) < 0.05


def test_without_room_for_its_path_smartrtl_cannot_start_and_the_vehicle_lands_where_it_stops():
    push = Push(after_s=40.0, north_m=30.0, east_m=0.0, over_s=5.0)
    flown = Flown(mission(), fence=corridor_fence(), action=5, push=push, params={"SRTL_POINTS": 5}, until=300.0)
    breach = flown.of(StatusText)[0][0]
    back = [s for s in flown.track if s[0] >= breach]
    assert {mode for _, _, _, mode, _ in back} == {LAND}
    _, last, state, _, armed = back[-1]
    assert state == ON_GROUND and not armed and not CORRIDOR.covers(Point(flown.xy(last)))


def test_smartrtl_keeps_the_corners_of_its_path_and_drops_what_lies_on_a_line():
    climb = [np.array([0.0, 0.0, z]) for z in np.arange(0.0, 50.0, 2.5)]
    east = [np.array([x, 0.01 * (-1) ** k, 50.0]) for k, x in enumerate(np.arange(0.0, 300.0, 3.3))]
    north = [np.array([300.0, y, 50.0]) for y in np.arange(0.0, 300.0, 3.3)]
    path = smartrtl_path([*climb, *east, *north], 2.0, 300)
    corners = [(0, 0, 0), (0, 0, 50), (300, 0, 50), (300, 297, 50)]
    assert len(path) <= 6 and all(min(np.linalg.norm(p - np.array(c)) for p in path) < 3.5 for c in corners)
    assert smartrtl_path([*climb, *east, *north], 2.0, 40) is None                # full before it is simplified
    assert smartrtl_path([*climb], 2.0, 0) is None                               # SRTL_POINTS 0: off


# --- the fence, ArduPilot's arithmetic, the push ------------------------------------------------

@given(st.lists(st.tuples(st.floats(-50, 50), st.floats(-50, 50)), min_size=3, max_size=8),
       st.tuples(st.floats(-60, 60), st.floats(-60, 60)))
@settings(max_examples=300, deadline=None)
def test_polygon_outside_agrees_with_shapely_off_the_boundary(vertices, point):
    polygon = Polygon(vertices)
    if not polygon.is_valid or polygon.area < 1.0 or polygon.exterior.distance(Point(point)) < 1e-6:
        return
    assert polygon_outside(point, vertices) == (not polygon.contains(Point(point)))


@pytest.mark.parametrize("north, east", [(0.0, 0.0), (1000.0, -400.0), (-2500.0, 3000.0)])
def test_arducopters_flat_earth_offsets_agree_with_pyproj_near_home(north, east):
    """ArduPilot's metres are a sphere's (``LATLON_TO_M``: the equator's 6378137 m radius), so near 47 degrees
    its distances are within 0.2 % of WGS84's; its offsets and distances are each other's inverse."""
    home = (round(HOME.lat * 1e7), round(HOME.lon * 1e7))
    lat, lon = offset(home, north, east)
    x, y = _xy(lat, lon)
    assert (y, x) == pytest.approx((north, east), abs=0.02 + 2e-3 * math.hypot(north, east))
    assert north_east(home, lat, lon) == pytest.approx((north, east), abs=0.02)


def test_a_push_carries_the_vehicle_out_and_back_and_a_bad_one_is_refused():
    push = Push(after_s=10.0, north_m=20.0, east_m=-10.0, over_s=4.0)
    assert push.offset(9.9) == ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    assert push.offset(14.0)[0] == pytest.approx((-10.0, 20.0, 0.0))
    assert push.offset(16.0) == (pytest.approx((-5.0, 10.0, 0.0)), pytest.approx((2.5, -5.0, 0.0)))
    assert not push.active(18.0)
    for bad, field in ((Push(-1.0, 1.0, 0.0), "push.after_s"), (Push(1.0, math.nan, 0.0), "push.north_m"),
                       (Push(1.0, 1.0, 0.0, 0.0), "push.over_s")):
        with pytest.raises(FaultScriptError, match=field):
            FaultScript(push=bad)


# --- over loopback UDP ------------------------------------------------------------------------------

def _upload(link, system, items) -> None:
    from gateway.messages import MissionAck, MissionCount, MissionItemInt, MissionRequest, MissionRequestInt
    link.send(MissionCount(system, 1, len(items), 0))
    while not isinstance(reply := link.expect(MissionRequest, MissionRequestInt, MissionAck), MissionAck):
        link.send(MissionItemInt(system, 1, items[reply.seq]))
    assert reply.type == 0


def _fly_over_udp(sitl_peer, ground, rates: dict[int, float], speedup: float = 30.0):
    """One ArduPilot peer at ``speedup`` flies the L mission; every message it sent, with its arrival."""
    peer = sitl_peer("ardupilot", home=HOME, speedup=speedup)
    link = ground(peer)
    link.send(Heartbeat(6, 8))
    _upload(link, 1, mission())
    for msg_id, hz in rates.items():
        link.send(CommandLong(1, 1, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0, msg_id, 1e6 / hz))
    link.send(CommandLong(1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1.0))
    link.send(CommandLong(1, 1, mavlink.MAV_CMD_MISSION_START, 0, 0.0, 0.0))
    heard, armed, deadline = [], None, time.monotonic() + 400.0 / speedup + 10
    while time.monotonic() < deadline:
        message = link.recv(timeout=0.5)
        if message is None:
            continue
        heard.append(message)
        if isinstance(message, Heartbeat):
            now = bool(message.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
            if armed and not now:                          # disarmed: what it says in its next 2 s
                deadline = min(deadline, time.monotonic() + 2.0 / speedup)
            armed = now
    return heard


def _spans_of(stamps_ms: list[int], sends: int) -> np.ndarray:
    """The vehicle's time (ms) from each send to the one ``sends`` later."""
    stamps = np.asarray(stamps_ms)
    return stamps[sends:] - stamps[:-sends]


def _streamed_at(stamps_ms: list[int], interval_ms: int, *, run: int = 10) -> None:
    """The sends (their time_boot_ms) kept to ArduPilot's stream schedule at ``interval_ms``: each due one
    interval after the last was due, or, that one sent over an interval late (its loop ran late), one
    interval after it went out (GCS_MAVLINK::update_send, libraries/GCS_MAVLink/GCS_Common.cpp: "we do not
    want to try to catch up too much"). So a send is never due before the one before it went out, and any
    m + 1 sends span at least m - 1 intervals, however late the vehicle was (never faster than asked); and
    where it was on time for ``run`` intervals, ``run`` + 1 sends span at most ``run`` + 1 (not slower)."""
    for m in range(2, len(stamps_ms)):
        shortest = int(_spans_of(stamps_ms, m).min())
        assert shortest >= (m - 1) * interval_ms - 1, (m, shortest)      # 1 ms: time_boot_ms truncates
    assert int(_spans_of(stamps_ms, run).min()) <= (run + 1) * interval_ms


def test_over_udp_it_streams_what_is_asked_at_the_rate_asked_and_lands_disarmed(sitl_peer, ground):
    """The rate is judged by the vehicle's own clock and its firmware's schedule, not by a count over the
    flight: at a speed-up of 30, 7 ms of this machine's is an interval of the vehicle's, and a stall that
    long drops a send, as a real ArduPilot whose loop ran that late would (:func:`_streamed_at`)."""
    position, landed, current = (mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE,
                                 mavlink.MAVLINK_MSG_ID_MISSION_CURRENT)
    heard = _fly_over_udp(sitl_peer, ground, {position: 5.0, landed: 2.0, current: 2.0})
    positions = [m for m in heard if isinstance(m, GlobalPositionInt)]
    _streamed_at([p.time_boot_ms for p in positions], 200)                       # 5 Hz of the vehicle's clock
    seqs = [m.seq for m in heard if isinstance(m, MissionCurrent)]
    progress = [s for k, s in enumerate(seqs) if k == 0 or seqs[k - 1] != s]
    assert progress[-6:] == [1, 3, 4, 5, 6, 1]                                    # item by item, then restarted
    states = [m.landed_state for m in heard if isinstance(m, ExtendedSysState)]
    assert [s for k, s in enumerate(states) if k == 0 or states[k - 1] != s] == [ON_GROUND, TAKEOFF, IN_AIR,
                                                                                   LANDING, ON_GROUND]
    assert [m.seq for m in heard if isinstance(m, MissionItemReached)] == [2, 3, 4, 5]
    beats = [m for m in heard if isinstance(m, Heartbeat)]
    assert beats[-1].custom_mode == AUTO and not beats[-1].base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    assert math.dist(_xy(positions[-1].lat, positions[-1].lon), TRACK[-1]) < 0.05


def test_over_udp_an_ardupilot_asked_for_nothing_sends_only_what_arducopter_sends_unasked(sitl_peer, ground):
    """Copter's stream rates are 0 by default (GCS_MAVLink_Parameters.cpp): no MISSION_CURRENT, position,
    landed state or SYSTEM_TIME; heartbeats, texts, acks and the items reached go out regardless."""
    heard = _fly_over_udp(sitl_peer, ground, {})
    kinds = {type(m).__name__ for m in heard}
    assert kinds == {"Heartbeat", "StatusText", "CommandAck", "MissionItemReached"}
    assert [m.seq for m in heard if isinstance(m, MissionItemReached)] == [2, 3, 4, 5]
    assert {m.command for m in heard if isinstance(m, CommandAck)} == {mavlink.MAV_CMD_COMPONENT_ARM_DISARM,
                                                                       mavlink.MAV_CMD_MISSION_START}


def test_a_peer_at_a_speedup_runs_its_vehicles_clocks_that_many_times_faster():
    now, utc = [100.0], [1_800_000_000.0]
    peer = Peer("ardupilot", clock=VehicleClock(10.0, lambda: now[0], catch_up_s=None), rtc=lambda: utc[0],
                speedup=10.0)
    launch = peer.launch()
    before_utc, before_boot = launch.utc(peer.now()), launch.system_time(peer.now()).time_boot_ms
    now[0] += 1.5
    utc[0] += 1.5
    assert launch.utc(peer.now()) - before_utc == pytest.approx(15.0)
    assert launch.system_time(peer.now()).time_boot_ms - before_boot == 15000


def test_over_udp_an_ardupilot_refuses_to_clear_its_mission_armed_in_its_nav_delay_and_clears_it_disarmed(
        sitl_peer, ground):
    """AP_Mission::clear refuses a mission running armed (MAV_MISSION_ERROR) and clears it once disarmed, though
    still in AUTO (ArduPilot PR #23301); what ArduCopter V4.7.0-dev SITL did (tests/test_real_arducopter_stop.py)."""
    from gateway.messages import MissionAck, MissionClearAll, MissionCount, MissionRequestList
    peer = sitl_peer("ardupilot", home=HOME)
    link = ground(peer)
    link.send(Heartbeat(6, 8))
    delay = MissionItem(seq=0, frame=Frame.MISSION, command=Command.NAV_DELAY, param1=60.0, param2=-1.0,
                        param3=-1.0, param4=-1.0)
    _upload(link, 1, mission(first=(delay,)))
    for command, param1 in ((mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1.0), (mavlink.MAV_CMD_MISSION_START, 0.0)):
        link.send(CommandLong(1, 1, command, 0, param1))
        assert link.expect(CommandAck).result == mavlink.MAV_RESULT_ACCEPTED
    link.send(MissionClearAll(1, 1, MissionType.MISSION))
    assert link.expect(MissionAck).type == mavlink.MAV_MISSION_ERROR
    link.send(CommandLong(1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0.0))
    assert link.expect(CommandAck).result == mavlink.MAV_RESULT_ACCEPTED
    assert peer.launch().running and not peer.launch().armed and peer.launch().mode == AUTO
    link.send(MissionClearAll(1, 1, MissionType.MISSION))
    assert link.expect(MissionAck).type == mavlink.MAV_MISSION_ACCEPTED
    link.send(MissionRequestList(1, 1, MissionType.MISSION))
    assert link.expect(MissionCount).count <= 1                          # at most its home (item 0)
