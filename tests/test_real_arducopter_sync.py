"""A sync on ArduPilot's own ArduCopter (SITL): a mid-mission NAV_DELAY until a UTC time, held, then released.

A short mission built by missions.build (takeoff at node 0-0 of a 55 m grid, out to 0-1 and back at 20 m,
landing where it took off, so that each flight starts at home) waits for its departure and holds at 0-1 until a UTC time (``holds_until``: the sync's
items, missions.start.start_items). Both times are on the vehicle's clock, which at a speed-up runs
faster than ours: read from its SYSTEM_TIME (time_unix_usec and time_boot_ms of one instant), as is
every event of its telemetry (MISSION_CURRENT, MISSION_ITEM_REACHED, GLOBAL_POSITION_INT, STATUSTEXT on
its boot clock). Where it arrives is foreseen with the simulated vehicle's model (sitl_stubs.flight).

* In time: the sync's time some 20 s after it gets there; it must stop at 0-1, stay there at rest,
  complete the NAV_DELAY at that UTC time (``ModeAuto::verify_nav_delay``), fly on and land.
* Late: the sync's time 10 s before it gets there; it must say it waits a day ("Delaying 86xxx sec",
  ``AP_RTC::get_time_utc``) and not move on for 15 s; then gateway.release, driven on the vehicle's
  clock, sends DO_SET_MISSION_CURRENT to the next waypoint, which it must fly to, and land.

Runs where the binary is and a network namespace can be made (as tests/test_real_arducopter.py).
"""

from __future__ import annotations

import math
from datetime import datetime, timezone

import pytest

from _deconflict_fixtures import grid_data
from _real_sitl import fly_sitl_script, latest_log, mission_starts, real_copter, require_sitl
from gateway.driver import Job, drive, transfer, wait_vehicle
from gateway.link import Link
from gateway.protocol import Upload
from gateway.release import Release, ReleaseResult, syncs_of
from missions.build import route_to_mission
from missions.items import Command, Flavour, MissionType
from missions.settings import MissionSettings
from planner.airspace.geo import LocalProjection
from planner.airspace.legs import route_legs
from planner.flight.autopilot import SITL_DEFAULTS
from planner.search.routes import route_from_nodes
from sitl_stubs.ardupilot_telemetry import Monitor
from sitl_stubs.flight import FlightSetup, flight_inputs, mission_route
from zsp.scenario import load_scenario

pytestmark = [pytest.mark.sitl, pytest.mark.timeout(180)]

require_sitl()

GROUND_AMSL_M = 1880.0
SPEEDUP = 5
ALTITUDE_M, SPACING_DEG = 20.0, 0.0005
#: Vehicle seconds from building the mission to its departure (its upload, then armed 6 s before it:
#: within ArduCopter's DISARM_DELAY of 10 s armed on the ground).
LEAD_S, ARM_BEFORE_S = 25.0, 6.0
#: The sync's time after the foreseen arrival at 0-1 (in time), and before it (late).
HELD_S, LATE_S = 20.0, 10.0
#: s: the NAV_DELAY completes on the main loop's step after its time (``ModeAuto::verify_nav_delay``: 2.5 ms
#: at 400 Hz), but MISSION_ITEM_REACHED carries no time: the monitor stamps it with the newest time_boot_ms
#: heard, positions at 10 Hz, so up to their period early (and SYSTEM_TIME's boot ms is truncated: 1 ms);
#: late only by the loop steps it may wait to be sent (one pending index per link). Flown: -0.001 to -0.091 s,
#: while the vehicle's own log (the next waypoint's start, to the microsecond) had it at or after the second.
STAMP_EARLY_S, STAMP_LATE_S = 0.11, 0.02
#: s: how far before the true UTC a boot time read through SYSTEM_TIME may be put (its time_boot_ms is read
#: after its time_unix_usec, GCS_MAVLINK::send_system_time: microseconds; 1 ms allowed).
READ_AFTER_S = 0.001
#: How long the late copter must stay at its sync before the release (vehicle seconds).
STAYS_S = 15.0
#: m and m/s: at the waypoint and at rest (WPNAV_RADIUS is 2 m; a held copter drifts centimetres).
AT_M, RESTING_M_S = 1.0, 0.3
#: s from the arrival before the copter is at rest there (its S-curve's end: about 1 s seen, tests/
#: test_real_arducopter_hover.py).
SETTLING_S = 2.0


@pytest.fixture(scope="module")
def network():
    return load_scenario(grid_data(1, 2, layers=(("low", ALTITUDE_M),), spacing_deg=SPACING_DEG)).network


@pytest.fixture(scope="module")
def copter(network):
    node = network.graph.nodes[("low", "0-0")]
    with real_copter(home=(node["lat"], node["lon"], GROUND_AMSL_M), speedup=SPEEDUP) as vehicle:
        monitor = Monitor(vehicle.url, 1)
        try:
            assert monitor.wait(lambda: monitor.heard_heartbeat, wall_s=60)
            fly_sitl_script().ask_for_telemetry(monitor)
            assert monitor.wait(lambda: monitor.prearm_ok and monitor.utc() is not None, vehicle_s=240, wall_s=120)
            yield vehicle, monitor
        finally:
            monitor.close()


def _mission(network, monitor: Monitor, after_arrival_s: float):
    """The mission leaving LEAD_S from now on the vehicle's clock and held at 0-1 until ``after_arrival_s``
    after it is foreseen there (whole seconds: one NAV_DELAY each); its departure, sync time and arrival."""
    found = route_from_nodes(network.graph, "dijkstra", [("low", "0-0"), ("low", "0-1"), ("low", "0-0")])
    k = next(k for k, leg in enumerate(route_legs(network, found)) if leg.head[1] == "0-1")
    departure = math.ceil(monitor.utc() + LEAD_S)
    plain = route_to_mission(network, found, flavour="ardupilot", settings=MissionSettings(),
                             departure=_utc(departure), holds_until={k: _utc(departure + 3600)})
    real = plain.real_items
    takeoff = next(i for i, item in enumerate(real) if item.command == Command.NAV_TAKEOFF)
    setup = FlightSetup(Flavour.ARDUPILOT, plain.home, SITL_DEFAULTS, lambda name, default: default)
    _, arrived, _ = flight_inputs(mission_route(real, takeoff, plain.home), setup, ARM_BEFORE_S, 0.0,
                                  lambda item, at: (0, 0.0))
    [arrival] = arrived.values()
    until = math.ceil(departure + arrival + after_arrival_s)
    mission = route_to_mission(network, found, flavour="ardupilot", settings=MissionSettings(),
                               departure=_utc(departure), holds_until={k: _utc(until)})
    return mission, departure, until


def _utc(seconds: float) -> datetime:
    return datetime.fromtimestamp(seconds, timezone.utc)


def _fly(copter, mission, departure: float) -> int:
    """Upload ``mission``, arm and start it before its ``departure``: the boot ms it was uploaded at."""
    vehicle, monitor = copter
    since = monitor.boot_ms
    with Link(vehicle.url) as link:
        info = wait_vehicle(link, 1, timeout=30.0)
        sent = transfer(link, Upload(mission.of_type(MissionType.MISSION), MissionType.MISSION,
                                     vehicle=info.address, reacks_last=False))
        assert sent.result.ok, sent.message
    assert monitor.wait(lambda: monitor.utc() >= departure - ARM_BEFORE_S, wall_s=LEAD_S)
    fly_sitl_script().arm_and_start(monitor, SPEEDUP)
    return since


def _sync_item(mission) -> int:
    [seq] = [i.seq for i in mission.real_items[1:] if i.command == Command.NAV_DELAY and i.param1 <= 0]
    return seq


def _arrival_ms(monitor: Monitor, seq: int, since: int) -> int:
    with monitor.lock:
        return next(ms for s, ms in monitor.current_steps if s == seq and ms > since)


def _at_rest_there(monitor: Monitor, mission, seq: int, start_ms: float, end_ms: float) -> list:
    """The track between the two boot times, each point's distance from the waypoint before ``seq``."""
    waypoint = next(i for i in mission.items if i.seq == seq - 1)
    projection = LocalProjection(waypoint.x / 1e7, waypoint.y / 1e7)
    with monitor.lock:
        points = [(ms, math.hypot(*projection.to_xy([(lat, lon)])[0]), speed)
                  for ms, lat, lon, _, speed in monitor.track if start_ms <= ms <= end_ms]
    assert points
    return points


def _lands(monitor: Monitor, last_seq: int, since: int) -> None:
    assert monitor.wait(lambda: monitor.armed is False and any(s == last_seq and ms > since
                                                               for s, ms in monitor.current_steps),
                        vehicle_s=200, wall_s=200 / SPEEDUP * 4 + 30), monitor.current_steps


def test_a_copter_holds_at_its_sync_until_its_utc_time_then_flies_on(copter, network):
    vehicle, monitor = copter
    mission, departure, until = _mission(network, monitor, HELD_S)
    seq = _sync_item(mission)
    since = _fly(copter, mission, departure)
    assert monitor.wait(lambda: any(s == seq and ms > since for s, ms in monitor.reached), vehicle_s=120,
                        wall_s=120), monitor.current_steps
    arrived_ms = _arrival_ms(monitor, seq, since)
    with monitor.lock:
        left_ms = next(ms for s, ms in monitor.reached if s == seq and ms > since)
    arrived, left = monitor.utc(arrived_ms), monitor.utc(left_ms)
    print(f"sync at {until} (vehicle UTC): arrived {arrived - until:+.3f} s, NAV_DELAY completed {left - until:+.3f} s")
    assert arrived <= until - HELD_S / 2                        # it got there well before its time
    assert -STAMP_EARLY_S <= left - until <= STAMP_LATE_S        # and stayed until that UTC second
    held = _at_rest_there(monitor, mission, seq, arrived_ms + SETTLING_S * 1000, left_ms)
    assert all(distance < AT_M and speed < RESTING_M_S for _, distance, speed in held), held[:5]
    assert monitor.wait(lambda: any(s == seq + 1 and ms > since for s, ms in monitor.reached), vehicle_s=60, wall_s=60)
    with monitor.lock:
        assert [s for s, ms in monitor.current_steps if ms > arrived_ms][:1] == [seq + 1]   # then the next waypoint
    _lands(monitor, mission.items[-1].seq, since)
    # the vehicle's own account of when it went on: the next waypoint's start in its log, on its boot clock
    # (ModeAuto::verify_nav_delay completes the delay, AP_Mission::start_command begins the next item)
    began = [at for at, s, _ in mission_starts(latest_log(vehicle.workdir)) if s == seq + 1 and at * 1000 > since]
    went_on = monitor.utc(began[0] * 1000) - until
    print(f"its log: the waypoint after the sync began {went_on:+.4f} s from its UTC second")
    assert -READ_AFTER_S <= went_on <= STAMP_LATE_S                # at or after its time, never before


def test_a_copter_late_at_its_sync_waits_a_day_until_the_gateway_releases_it(copter, network):
    vehicle, monitor = copter
    mission, departure, until = _mission(network, monitor, -LATE_S)
    seq = _sync_item(mission)
    [sync] = syncs_of(mission, _utc(departure))                  # on the vehicle's clock: no offset to ours
    assert (sync.seq, sync.resume_seq, sync.utc_s) == (seq, seq + 1, until)
    since = _fly(copter, mission, departure)
    assert monitor.wait(lambda: any(s == seq and ms > since for s, ms in monitor.current_steps), vehicle_s=120,
                        wall_s=120)
    arrived_ms = _arrival_ms(monitor, seq, since)
    late = monitor.utc(arrived_ms) - until
    assert monitor.wait(lambda: False, vehicle_s=STAYS_S, wall_s=STAYS_S / SPEEDUP * 4 + 5) is False
    with monitor.lock:
        texts = [text for ms, _, text in monitor.statustext if ms >= arrived_ms - 200 and text.startswith("Delaying")]
        moved_on = [s for s, ms in monitor.current_steps if ms > arrived_ms]
    assert moved_on == [], moved_on                              # still at its sync, STAYS_S on
    [text] = texts
    waits_s = int(text.split()[1])
    print(f"late by {late:.3f} s: {text}")
    assert abs(waits_s - (86400 - late)) <= 1                    # until the same time tomorrow
    held = _at_rest_there(monitor, mission, seq, arrived_ms + SETTLING_S * 1000, monitor.boot_ms)
    assert all(distance < AT_M and speed < RESTING_M_S for _, distance, speed in held), held[:5]
    told = []
    release = Release((1, 1), [sync], utc_offset_s=0.0, on_release=told.append)

    def script():
        yield release

    with Link(vehicle.url) as link:
        drive([Job(link, 1, script())], clock=monitor.utc, speedup=SPEEDUP)
    [released] = told
    assert released.result is ReleaseResult.RELEASED and released.late_s > STAYS_S, released
    # the release saw MISSION_CURRENT move on over its own link; the monitor's thread may hear it later
    assert monitor.wait(lambda: any(ms > arrived_ms for _, ms in monitor.current_steps), vehicle_s=10, wall_s=10)
    with monitor.lock:
        after = [(s, ms) for s, ms in monitor.current_steps if ms > arrived_ms]
    assert after[0][0] == seq + 1 and monitor.utc(after[0][1]) >= released.commanded_utc - STAMP_EARLY_S
    assert monitor.wait(lambda: any(s == seq + 1 and ms > since for s, ms in monitor.reached), vehicle_s=60, wall_s=60)
    with monitor.lock:
        assert not any(s == seq and ms > since for s, ms in monitor.reached)   # the delay it dropped: never reported
    _lands(monitor, mission.items[-1].seq, since)
