"""The stop on the ground, checked on ArduPilot's own ArduCopter (SITL): a mission uploaded and started by
the gateway as ``zsp fly`` starts it (armed, ``MISSION_START``, waiting in its first ``NAV_DELAY``) is
stopped by a posted cancellation (:mod:`gateway.retime`: the start stopped, the vehicle disarmed), or by an
interrupt of the fleet (Ctrl-C), its mission cleared and read back empty, and the vehicle never leaves the
ground.

What the firmware does there, read from the vehicle on a second connection (:class:`Monitor`): a
``MISSION_CLEAR_ALL`` while it is armed in AUTO is refused (``MAV_MISSION_ERROR``: ``AP_Mission::clear``
will not clear a mission running armed); the disarm is taken on the ground (``AP_Arming_Copter::disarm``:
``land_complete``) and the vehicle stays in AUTO, its mission reset and running again from its first item;
yet the clear that follows is taken (disarmed: since ArduPilot PR #23301 ``AP_Mission::clear`` refuses only
armed and running), with no mode change first, and ``MISSION_REQUEST_LIST`` then counts no item beyond
home. The simulated ArduPilot does the same (tests/test_peer_flight.py). Speedup 1: the departure is on
the vehicle's UTC clock, which a sped-up SITL runs fast. Skipped like tests/test_real_arducopter.py
without the binary or a network namespace.
"""

from __future__ import annotations

import math
import time
from datetime import datetime, timezone

import pytest

from _real_sitl import fly_sitl_script, real_copter, require_sitl

pytestmark = [pytest.mark.sitl, pytest.mark.timeout(180)]

require_sitl()

from gateway.dialect import mavlink  # noqa: E402
from gateway.fleet import Target, Verdict, upload_fleet  # noqa: E402
from gateway.recovery import Holding  # noqa: E402
from gateway.retime import Departures  # noqa: E402
from gateway.start import StartTiming  # noqa: E402
from missions.items import MissionType  # noqa: E402
from sitl_stubs.ardupilot_telemetry import Monitor  # noqa: E402
from zsp.deconfliction import deconflict_scenario  # noqa: E402
from zsp.jobs import mission_builder  # noqa: E402
from zsp.scenario import load_scenario  # noqa: E402

SCENARIO, DRONE, SYSTEM_ID = "simulation-2", "drone-001", 1
#: simulation-2's streets are in Aguascalientes; its layers are above home, here the ground's height.
GROUND_AMSL_M = 1880.0
#: How far ahead of the vehicle's readiness its departure is: room for the clock reading, upload and verify.
AHEAD_S = 25.0
#: How long before the departure the start arms: the stop comes while it waits in its NAV_DELAY, armed.
ARM_LEAD_S = 8.0
#: m above home: off the ground.
AIRBORNE_M = 0.5
#: ArduCopter's AUTO (ArduCopter/mode.h).
AUTO = 3
HOLDING = "holding until the departure"


def _stop_while_it_holds(stop):
    """A start stopped by ``stop(departures)`` once it holds, on a real ArduCopter: the report (or the
    interrupt that ended the fleet), what the monitor saw, and the probe's acks."""
    scenario = load_scenario(SCENARIO)
    result, _ = deconflict_scenario(scenario)
    placed = next(p for p in result.placed if p.request.id == DRONE)
    drone = next(d for d in scenario.drones if d.id == DRONE)
    node = scenario.network.graph.nodes[(drone.layer, drone.origin)]
    fly = fly_sitl_script()
    with real_copter(home=(node["lat"], node["lon"], GROUND_AMSL_M), speedup=1, sysid=SYSTEM_ID) as copter:
        monitor = Monitor(copter.url, SYSTEM_ID)
        try:
            assert monitor.wait(lambda: monitor.heard_heartbeat, wall_s=60)
            fly.ask_for_telemetry(monitor)
            # its pre-arm checks passed and its EKF using GPS: AUTO needs a position (Copter::set_mode)
            assert monitor.wait(lambda: monitor.prearm_ok and any("using GPS" in text for *_, text in monitor.statustext),
                                wall_s=120), "no pre-arm pass and GPS position in 120 s"
            departure = datetime.fromtimestamp(math.floor(time.time() + AHEAD_S), timezone.utc)
            build = mission_builder(scenario, drone, placed.chosen.route, departure=departure)
            departures, probe = Departures(), {}

            def stop_once_armed_in_its_delay(report) -> None:
                """In the driver's thread: once the start holds (armed, in AUTO, in its NAV_DELAY), ask the
                vehicle to clear its mission (the firmware's answer, armed), then post the stop."""
                if report.phase != HOLDING or probe or not monitor.wait(
                        lambda: monitor.armed and monitor.mode == AUTO, wall_s=0.0):
                    return
                with monitor.lock:
                    seen = len(monitor.mission_acks)
                monitor.conn.mav.mission_clear_all_send(SYSTEM_ID, mavlink.MAV_COMP_ID_AUTOPILOT1,
                                                        MissionType.MISSION)
                monitor.wait(lambda: len(monitor.mission_acks) > seen, wall_s=2.0)
                with monitor.lock:
                    probe["armed_clear"] = monitor.mission_acks[seen:seen + 1]
                stop(departures)

            try:
                [report] = upload_fleet([Target(DRONE, copter.url, SYSTEM_ID, build, departure=departure)],
                                        enable_fence=False, start_timing=StartTiming(arm_lead_s=ARM_LEAD_S),
                                        departures=departures, on_change=stop_once_armed_in_its_delay)
            except KeyboardInterrupt as interrupt:
                report = interrupt
            # past the departure: a vehicle still holding its mission would have left by now
            time.sleep(max(0.0, departure.timestamp() + 3.0 - time.time()))
            with monitor.lock:
                counted = len(monitor.mission_counts)
            monitor.conn.mav.mission_request_list_send(SYSTEM_ID, mavlink.MAV_COMP_ID_AUTOPILOT1, MissionType.MISSION)
            assert monitor.wait(lambda: len(monitor.mission_counts) > counted, wall_s=3.0), "no MISSION_COUNT"
            with monitor.lock:
                seen = {"count": monitor.mission_counts[counted], "arming": list(monitor.arming),
                        "modes": list(monitor.modes), "track": list(monitor.track), "armed": monitor.armed,
                        "mode": monitor.mode}
        finally:
            monitor.close()
    return report, seen, probe


@pytest.fixture(scope="module")
def stopped():
    return _stop_while_it_holds(lambda departures: departures.cancel(DRONE, "a test's stop"))


@pytest.fixture(scope="module")
def interrupted():
    def ctrl_c(departures):
        raise KeyboardInterrupt
    return _stop_while_it_holds(ctrl_c)


def test_armed_in_its_nav_delay_the_firmware_refuses_to_clear_its_running_mission(stopped):
    report, seen, probe = stopped
    assert probe, report.error                                       # the start held: the probe ran
    assert probe["armed_clear"] == [mavlink.MAV_MISSION_ERROR], probe
    assert [armed for _, armed in seen["arming"]] == [False, True, False], seen["arming"]


def test_the_stop_disarms_it_on_the_ground_clears_its_mission_and_it_never_leaves(stopped):
    report, seen, _ = stopped
    assert report.result is Verdict.CANCELLED, report.error
    assert "stopped on the ground: a test's stop" in report.error and "it is disarmed" in report.error
    assert report.error.endswith("its mission was cleared, so that it cannot leave at another time"), report.error
    assert report.holds[MissionType.MISSION] is Holding.NONE
    assert seen["count"] <= 1                                        # nothing left but its home, if that
    assert seen["armed"] is False and seen["mode"] == AUTO           # disarmed, still in AUTO: no mode change needed
    assert seen["track"] and max(alt for _, _, _, alt, _ in seen["track"]) < AIRBORNE_M


def test_ctrl_c_while_it_holds_disarms_it_clears_its_mission_and_it_never_leaves(interrupted):
    said, seen, probe = interrupted
    assert probe and isinstance(said, KeyboardInterrupt), said       # the start held, then the fleet was interrupted
    assert "stopped on the ground: interrupted (Ctrl-C) before it left" in str(said) and "it is disarmed" in str(said)
    assert str(said).endswith("its mission was cleared, so that it cannot leave at another time"), said
    assert seen["count"] <= 1 and seen["armed"] is False
    assert seen["track"] and max(alt for _, _, _, alt, _ in seen["track"]) < AIRBORNE_M
