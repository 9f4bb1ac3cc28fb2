"""The start at the departure, checked on ArduPilot's own ArduCopter (SITL): a deconflicted mission
uploaded with ``--start-missions`` leaves the ground at its departure on *our* clock, though the
vehicle's clock (its simulated GPS time) is most of a second off ours and the vehicle sends nothing
a ground station did not ask for.

Speedup 1: at a speedup the simulation, and with it the vehicle's UTC (from its simulated GPS), runs
faster than our clock. The vehicle must have a GPS fix and its EKF using it before it can arm: the
module waits for its pre-arm checks to pass (``SYS_STATUS``, ``MAV_SYS_STATUS_PREARM_CHECK``) first.

When it left is read from the vehicle itself, independently of the gateway: the start of its takeoff
(the ``MSG`` "Mission: N Takeoff" of the dataflash log ArduCopter writes while armed) and its first
climb (``CTUN.CRt``), on its boot clock, which this test maps onto ours with its own TIMESYNC round
trips (pymavlink on a second connection after the upload). Runs where the binary is and a network namespace can be made (as
tests/test_real_arducopter.py); ``make test-sitl`` runs this tier.
"""

from __future__ import annotations

import math
import time
from datetime import datetime, timedelta, timezone
from pathlib import Path

import pytest

from _real_sitl import latest_log, real_copter, require_sitl, table_row
from gateway.start import StartTiming
from zsp.cli import main
from zsp.deconfliction import deconflict_scenario
from zsp.scenario import load_scenario

pytestmark = [pytest.mark.sitl, pytest.mark.timeout(420)]

require_sitl()

from pymavlink import DFReader, mavutil  # noqa: E402  (after the skips: only this tier needs them)

#: simulation-2's streets are in Aguascalientes; its layers are above home, here the ground's height.
GROUND_AMSL_M = 1880.0
DRONE = "drone-001"
#: How far ahead of the command the departure is: the CLI plans (about 10 s), uploads and verifies first.
AHEAD_S = 50.0
#: How long the vehicle may take to pass its pre-arm checks (GPS fix, EKF using it: 20-40 s observed).
READY_S = 150.0
#: The acceptance: it leaves its start (its NAV_DELAY over, the takeoff begun) within this of its departure.
WITHIN_S = 1.0
#: How long ArduCopter's takeoff may take from its start to the first climb: the motors' spool-up and the
#: throttle slew until the thrust lifts it (about 1 s seen with copter.parm; MOT_SPOOL_TIME, TKOFF_SLEW_TIME).
TAKEOFF_RAMP_S = 1.0
PREARM_OK = mavutil.mavlink.MAV_SYS_STATUS_PREARM_CHECK


def _origin(scenario_name: str, drone_id: str) -> tuple[float, float, float]:
    scenario = load_scenario(scenario_name)
    drone = next(d for d in scenario.drones if d.id == drone_id)
    node = scenario.network.graph.nodes[(drone.layer, drone.origin)]
    return node["lat"], node["lon"], GROUND_AMSL_M


def _connect(url: str):
    link = mavutil.mavlink_connection(url, source_system=250, source_component=190, dialect="common")
    link.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
    return link


def _ask(link, message_id: int, interval_us: float) -> None:
    link.mav.command_long_send(1, 1, mavutil.mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0, message_id, interval_us,
                               0, 0, 0, 0, 0)


def _wait_ready(url: str) -> None:
    """Until the vehicle's pre-arm checks pass (it asks for SYS_STATUS: ArduCopter sends none unasked)."""
    link = _connect(url)
    try:
        deadline, asked, said = time.monotonic() + READY_S, 0.0, []
        while time.monotonic() < deadline:
            if time.monotonic() - asked > 2.0:                    # heartbeats, and the request until it streams
                link.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
                _ask(link, mavutil.mavlink.MAVLINK_MSG_ID_SYS_STATUS, 1e6)
                asked = time.monotonic()
            msg = link.recv_match(type=["SYS_STATUS", "STATUSTEXT"], blocking=True, timeout=0.5)
            if msg is None:
                continue
            if msg.get_type() == "STATUSTEXT":
                said.append(msg.text)
            elif msg.onboard_control_sensors_health & PREARM_OK and any("using GPS" in t for t in said):
                return
        pytest.fail(f"the SITL did not pass its pre-arm checks in {READY_S:g} s; it said: {said[-5:]}")
    finally:
        link.close()


@pytest.fixture(scope="module")
def copter():
    with real_copter(home=_origin("simulation-2", DRONE), speedup=1) as vehicle:
        _wait_ready(vehicle.url)
        yield vehicle


def _boot_minus_ours(link, samples: int = 10) -> tuple[float, float]:
    """The vehicle's boot clock less our UTC clock, from TIMESYNC (tc1: its boot clock in ns when it got
    ours, GCS_MAVLINK::handle_timesync), and the best round trip: half of it is the uncertainty."""
    best = (math.inf, math.nan)
    for _ in range(samples):
        sent, stamp = time.time(), time.monotonic_ns()
        link.mav.timesync_send(0, stamp)
        deadline = time.monotonic() + 1.0
        while time.monotonic() < deadline:
            msg = link.recv_match(type="TIMESYNC", blocking=True, timeout=0.2)
            if msg is not None and msg.tc1 != 0 and msg.ts1 == stamp:
                back = time.time()
                best = min(best, (back - sent, msg.tc1 / 1e9 - (sent + back) / 2))
                break
        time.sleep(0.05)
    assert math.isfinite(best[0]), "the vehicle answered no TIMESYNC"
    return best[1], best[0]


def _takeoff_in_log(path: Path, after_boot_s: float) -> tuple[float, float | None]:
    """On the vehicle's boot clock (s): when its takeoff began (its NAV_DELAY items over: the text
    ``Mission: N Takeoff`` that ``AP_Mission::start_command`` sends and the log keeps as ``MSG``; the
    log's ``CMD`` records are the whole mission, written when it opens at arming) and when it first
    climbed (``CTUN.CRt``, the climb rate, above 0), None when not yet."""
    log = DFReader.DFReader_binary(str(path))
    started, climbed = None, None
    while True:
        msg = log.recv_match(type=["MSG", "CTUN"])
        if msg is None:
            break
        at = msg.TimeUS / 1e6
        if at < after_boot_s:
            continue
        if msg.get_type() == "MSG" and msg.Message.startswith("Mission: ") and msg.Message.endswith(" Takeoff"):
            started = at if started is None else started
        elif msg.get_type() == "CTUN" and started is not None and climbed is None and msg.CRt > 0:
            climbed = at
    assert started is not None, f"no takeoff in {path}"
    return started, climbed



def _left_in_auto(url: str) -> None:
    """The vehicle as an earlier mission leaves it: a mission stored and the vehicle in AUTO, disarmed on the
    ground (ArduCopter stays in AUTO after a mission has landed), where it refuses a ground station's arm."""
    assert main(["upload", "simulation-2", "--drone", DRONE, "--link", f"{DRONE}={url}"]) == 0
    link = _connect(url)
    try:
        for _ in range(10):
            link.mav.command_long_send(1, 1, mavutil.mavlink.MAV_CMD_DO_SET_MODE, 0,
                                       mavutil.mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 3, 0, 0, 0, 0, 0)
            beat = link.recv_match(type="HEARTBEAT", condition="HEARTBEAT.custom_mode == 3", blocking=True,
                                   timeout=1.5)
            if beat is not None:
                assert not beat.base_mode & mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED
                return
        pytest.fail("the SITL did not switch to AUTO on the ground")
    finally:
        link.close()


def test_a_deconflicted_mission_leaves_the_ground_at_its_departure(copter, capsys):
    """Also from AUTO, where an earlier mission left it: the start switches it to GUIDED to arm it."""
    _left_in_auto(copter.url)
    capsys.readouterr()
    scenario = load_scenario("simulation-2")
    result, _ = deconflict_scenario(scenario)
    planned = next(p.departure_s for p in result.placed if p.request.id == DRONE)
    # departure 0 so that this drone leaves AHEAD_S from now, between whole seconds (two NAV_DELAY items)
    departure = datetime.fromtimestamp(math.floor(time.time() + AHEAD_S) + 0.37, timezone.utc)
    start = departure - timedelta(seconds=planned)
    utc_before = time.time()
    code = main(["upload", "simulation-2", "--deconflict", "--start", start.isoformat(), "--start-missions",
                 "--drone", DRONE, "--link", f"{DRONE}={copter.url}"])
    out = capsys.readouterr().out
    assert code == 0, out
    upload = table_row(out, DRONE)
    assert upload[6:8] == ["yes", "new"], out                        # verified, holds the new mission
    assert "vehicle clock" in out and "written on its clock" in out, out
    departures = [line for line in out.splitlines() if f"│ {DRONE} " in line][-1]
    assert "started" in departures, out
    reported_late = float(table_row("\n".join([departures]), DRONE)[3].split()[0])   # the upload's own report, s

    # The vehicle's own account: its clock against ours, its log of the takeoff, and that it flies.
    link = _connect(copter.url)
    try:
        boot_minus_ours, round_trip = _boot_minus_ours(link)
        _ask(link, mavutil.mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, 2e5)
        _ask(link, mavutil.mavlink.MAVLINK_MSG_ID_MISSION_CURRENT, 5e5)
        _ask(link, mavutil.mavlink.MAVLINK_MSG_ID_SYSTEM_TIME, 5e5)
        beat = link.recv_match(type="HEARTBEAT", blocking=True, timeout=3)
        current = link.recv_match(type="MISSION_CURRENT", blocking=True, timeout=3)
        clock = link.recv_match(type="SYSTEM_TIME", condition="SYSTEM_TIME.time_unix_usec > 0", blocking=True,
                                timeout=3)
        position, until = None, time.monotonic() + 5.0               # climbing: the log has its liftoff by then
        while time.monotonic() < until:                              # the latest position, not one queued
            position = link.recv_match(type="GLOBAL_POSITION_INT", blocking=True, timeout=0.5) or position
    finally:
        link.close()
    vehicle_minus_ours = clock.time_unix_usec / 1e6 - clock.time_boot_ms / 1e3 + boot_minus_ours
    assert beat.base_mode & mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED and beat.custom_mode == 3   # armed, AUTO
    assert current.seq >= 3 and position.relative_alt > 2000          # past both NAV_DELAYs, climbing (mm)
    started, climbed = _takeoff_in_log(latest_log(copter.workdir), after_boot_s=utc_before + boot_minus_ours)
    error = started - boot_minus_ours - departure.timestamp()                 # on our clock
    climb = None if climbed is None else climbed - boot_minus_ours - departure.timestamp()
    with capsys.disabled():
        print(f"\nvehicle clock {vehicle_minus_ours:+.3f} s from ours (TIMESYNC round trip {round_trip * 1e3:.1f} ms); "
              f"its takeoff began {error:+.3f} s from the departure (the upload's report: {reported_late:+.3f} s); "
              f"first climb {climb if climb is None else f'{climb:+.3f} s'}")
    assert abs(vehicle_minus_ours) > 0.1                              # the clock was off: the offset path ran
    # never before its departure (to this test's own reading of the clocks: half its round trip), and no later
    # than the start allows (its hold written for the latest the vehicle's clock may be, gateway.start)
    assert -round_trip / 2 <= error <= StartTiming().clock_tolerance_s + round_trip / 2
    assert 0 <= reported_late <= WITHIN_S
    # ArduCopter's own takeoff then spools its motors up and slews the throttle until it climbs
    # (MOT_SPOOL_TIME, TKOFF_SLEW_TIME: about 1 s on this frame), which the start cannot shorten
    assert climb is not None and 0 < climb <= WITHIN_S + TAKEOFF_RAMP_S
