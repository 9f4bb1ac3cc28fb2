"""A planned hover on ArduPilot's own ArduCopter (SITL): uploaded, read back and held as planned.

The hover crossing (tests/_deconflict_fixtures.py) makes drone b hover at node 1-1 (about 30 s). ``zsp upload
--deconflict`` sends b its mission (waiting for a departure two hours ahead) to a real ArduCopter,
which must verify it and hold it; ``zsp download`` reads it back: the waypoint at 1-1 holds those seconds
(``AP_Mission`` keeps it in its 16-bit ``p1``). Then the same mission without its departure is flown:
the vehicle's own telemetry (``GLOBAL_POSITION_INT`` and ``MISSION_ITEM_REACHED`` on its boot clock)
must show it stopped within ``WPNAV_RADIUS`` of 1-1 for those seconds before that waypoint is reached
(``ModeAuto::verify_nav_wp``: the timer starts when the copter is there, the item completes once
``loiter_time_max`` whole seconds passed). Runs where the binary is and a network namespace can be
made (as tests/test_real_arducopter.py).
"""

from __future__ import annotations

import json
import math
import time
from datetime import datetime, timezone

import pytest

from _deconflict_fixtures import hover_crossing
from _real_sitl import fly_sitl_script, real_copter, require_sitl, table_row
from gateway.fleet import Target, upload_fleet
from missions.items import Command
from planner.airspace.geo import LocalProjection
from planner.flight.autopilot import SITL_DEFAULTS
from sitl_stubs.ardupilot_telemetry import Monitor
from zsp.cli import main
from zsp.deconfliction import deconflict_scenario
from zsp.jobs import mission_builder
from zsp.scenario import load_scenario

pytestmark = [pytest.mark.sitl, pytest.mark.timeout(420)]

require_sitl()

#: The grid's streets are near Aguascalientes; its layer is above home, here the ground's height.
GROUND_AMSL_M = 1880.0
DRONE, SYSTEM_ID = "b", 2
SPEEDUP = 10
#: How much longer than its hold the copter may be within the waypoint's radius before it completes:
#: the last of its approach, decelerating inside the radius to the S-curve's end (its stop).
APPROACH_S = 4.0
#: Ground speed below which it is taken to be at rest, and how long before its stop (the S-curve's end,
#: when the hold's timer starts) it gets that slow: 0.9 s seen.
RESTING_M_S, SETTLING_S = 0.3, 1.5


def _hold(items):
    """``(seq, seconds, lat, lon)`` of the one waypoint that holds."""
    [hold] = [(i.seq, i.param1, i.x / 1e7, i.y / 1e7) for i in items if i.command == Command.NAV_WAYPOINT and i.param1]
    return hold


def test_a_planned_hover_is_uploaded_verified_read_back_and_held_for_its_seconds(tmp_path, capsys):
    data = hover_crossing()
    nodes = {n["id"]: n for n in data["network"]["nodes"]}
    origin = nodes[data["drones"][1]["origin"]]
    (tmp_path / "s.json").write_text(json.dumps(data))
    scenario = load_scenario(str(tmp_path / "s.json"))
    result, _ = deconflict_scenario(scenario)
    placed = next(p for p in result.placed if p.request.id == DRONE)
    hover = [h for h in placed.hovers if h]
    assert len(hover) == 1 and hover[0] == int(hover[0]) > 0               # one hover, whole seconds
    fly = fly_sitl_script()
    home = (origin["lat"], origin["lon"], GROUND_AMSL_M)
    # the upload times its departure on the vehicle's UTC clock, which a sped-up SITL runs fast: real time
    with real_copter(home=home, speedup=1, sysid=SYSTEM_ID) as copter:
        ready = Monitor(copter.url, SYSTEM_ID)                          # a vehicle with its GPS fix: a home
        try:
            assert ready.wait(lambda: ready.heard_heartbeat, wall_s=60)
            fly.ask_for_telemetry(ready)
            assert ready.wait(lambda: ready.prearm_ok, wall_s=120), "no pre-arm pass (GPS fix) in 120 s"
        finally:
            ready.close()
        data["drones"][1]["link"] = copter.url
        (tmp_path / "s.json").write_text(json.dumps(data))
        start = datetime.fromtimestamp(math.ceil(time.time() + 7200), timezone.utc)
        code = main(["upload", str(tmp_path / "s.json"), "--deconflict", "--drone", DRONE, "--start", start.isoformat()])
        out = capsys.readouterr().out
        assert code == 0, out
        assert table_row(out, DRONE)[6:8] == ["yes", "new"], out           # verified, holds the new mission
        assert main(["download", copter.url, "--out", str(tmp_path / "back.plan")]) == 0
        items = json.loads((tmp_path / "back.plan").read_text())["mission"]["items"]
        held = [(i["params"][0], i["params"][4], i["params"][5]) for i in items
                if i["command"] == Command.NAV_WAYPOINT and i["params"][0]]
        node = nodes["1-1"]
        assert [(p1, round(lat, 7), round(lon, 7)) for p1, lat, lon in held] == [(hover[0], node["lat"], node["lon"])]
        assert items[0]["command"] == Command.NAV_DELAY                    # the departure: the first real item

    # The same mission without its departure, flown (sped up): its hold is what the copter does.
    with real_copter(home=home, speedup=SPEEDUP, sysid=SYSTEM_ID) as copter:
        monitor = Monitor(copter.url, SYSTEM_ID)
        try:
            assert monitor.wait(lambda: monitor.heard_heartbeat, wall_s=60)
            fly.ask_for_telemetry(monitor)
            build = mission_builder(scenario, scenario.drones[1], placed.chosen.route, holds_s=placed.hovers)
            [report] = upload_fleet([Target(DRONE, copter.url, SYSTEM_ID, build)], enable_fence=False)
            assert report.ok and report.verified, report.error
            seq, seconds, lat, lon = _hold(build(report.flavour).items)
            fly.arm_and_start(monitor, SPEEDUP)
            assert monitor.wait(lambda: any(s == seq for s, _ in monitor.reached), vehicle_s=400, wall_s=400 / SPEEDUP * 4 + 60), \
                monitor.reached
            with monitor.lock:
                reached_ms = next(ms for s, ms in monitor.reached if s == seq)
                track = list(monitor.track)
        finally:
            monitor.close()
    projection = LocalProjection(lat, lon)
    before = [(ms, math.hypot(*projection.to_xy([(p_lat, p_lon)])[0]), speed) for ms, p_lat, p_lon, _, speed in track
              if ms <= reached_ms]
    within_s = _last_run_s([distance <= SITL_DEFAULTS.radius for _, distance, _ in before], before, reached_ms)
    resting_s = _last_run_s([speed < RESTING_M_S for *_, speed in before], before, reached_ms)
    print(f"hold {seconds:g} s: within {SITL_DEFAULTS.radius:g} m of the waypoint {within_s:.2f} s and below "
          f"{RESTING_M_S:g} m/s {resting_s:.2f} s before it was reached")
    assert seconds <= resting_s <= seconds + SETTLING_S          # a whole second less or more would not pass
    assert resting_s <= within_s <= seconds + APPROACH_S


def _last_run_s(flags: list[bool], track: list[tuple], end_ms: int) -> float:
    """How long before ``end_ms`` the last unbroken run of ``flags`` (per track point) began, in seconds."""
    assert flags and flags[-1], track[-5:]
    first = len(flags) - next((i for i, ok in enumerate(reversed(flags)) if not ok), len(flags))
    return (end_ms - track[first][0]) / 1000.0
