"""Issue 25 on ArduPilot's own ArduCopter (SITL): two deconflicted flights uploaded, started and watched
end to end by ``zsp fly``'s monitor, one paused from a second link and answered by the policy.

Two real ArduCopters (``real_copter``, each in a network namespace of its own, speedup 1: the start is
timed on the vehicles' UTC clock, their simulated GPS time, which a sped-up SITL runs fast) stand at
their drones' origins on two parallel streets of a grid near Aguascalientes (220 m blocks, one layer
at 30 m: flights of one block, about 75 s). Each gets its GPS fix first (the pre-arm checks pass: SYS_STATUS,
which ArduCopter sends only when asked; and "EKF3 IMU0 is using GPS", without which the fence the upload
switches on refuses the arming). Then one :func:`gateway.fleet.upload_fleet` uploads, verifies,
starts both at their departures and watches each (:func:`zsp.flying.watch_flights`, the scenario's
``land`` policy) until it has landed and disarmed.

* Drone ``a`` flies its plan: conforming from its departure until it landed and disarmed.
* Drone ``b`` is paused once on its street: a second ground link (:class:`Monitor`) switches it to
  GUIDED, where ArduCopter stops at its stopping point and stays (``ModeGuided::init``). It is then
  late; its threshold is worked out from the plan and from what the vehicle said (tests/test_fly_faults.py's
  oracles, on the tlog read back by pymavlink), the detection must come within 1 s of it, and the
  answer must be the policy's LAND, seen from the vehicle itself on the second link: its mode, and its
  touchdown where it began to land.

The telemetry the monitor asked for (``MAV_CMD_SET_MESSAGE_INTERVAL``) must stream at the asked rates,
measured from the tlog on the vehicle's own clock (``time_boot_ms``) where the message has one.
Runs where the binary is and a network namespace can be made (as tests/test_real_arducopter.py).
"""

from __future__ import annotations

import math
import tempfile
import threading
import time
from datetime import datetime, timezone

import pytest
from uas_standards.astm.f3548.v21.constants import OiMaxDurationPerExcursionSeconds, OiMinConformancePercent

from _deconflict_fixtures import grid_data
from _real_sitl import real_copter, require_sitl
from gateway.dialect import mavlink
from gateway.fleet import upload_fleet
from gateway.home import HomeCheck
from gateway.response import Policy
from gateway.telemetry import STATUS_RATE_HZ
from gateway.tlog import Tlogs
from gateway.watch import FleetWatch
from planner.airspace.geo import LocalProjection
from sitl_stubs.ardupilot_telemetry import Monitor
from zsp.deconfliction import deconflict_scenario
from zsp.flying import conformance_report, flight_targets, watch_flights
from zsp.jobs import home_offset_m
from zsp.scenario import load_scenario

pytestmark = [pytest.mark.sitl, pytest.mark.timeout(480)]

require_sitl()

from _watched import Flown, read_tlog  # noqa: E402  (after the skip: pymavlink's tlog reader)
from test_fly_faults import _detected_once, _reach_times, _rule  # noqa: E402

#: The grid's streets are near Aguascalientes; its layer is above home, here the ground's height.
GROUND_AMSL_M = 1880.0
DRONES = [{"id": "a", "system_id": 1, "origin": "0-0", "destination": "0-1", "flavour": "ardupilot",
           "aircraft": "sitl-quad"},
          {"id": "b", "system_id": 2, "origin": "2-0", "destination": "2-1", "flavour": "ardupilot",
           "departure_s": 5, "aircraft": "sitl-quad"}]
#: The SITL's own quadcopter: 3 kg (libraries/SITL/SIM_Frame.h, ``default_model.mass``), a pack of 3300 mAh
#: (``BATT_CAPACITY``'s default, what its SYS_STATUS ``battery_remaining`` counts against) at 12.6 V (the
#: model's ``maxVoltage``; ``battCapacityAh`` 0, so it never sags). It draws about 29 A in flight (seen
#: here; the model's ``refCurrent`` 29.3 A): 365 W, where the IRIS+ the scenarios fly by default draws 139 W
#: from 56.6 Wh. With that one the battery rule makes every flight nonconforming about 9 s after its
#: departure (2 % of the pack drawn, the plan allowing 1.6 %): right, the vehicle is not that aircraft.
#: Here the IRIS+'s power model at 3 kg plans 498 W hovering.
SITL_QUAD = {"base": "iris-plus", "empty_mass_kg": 3.0, "max_takeoff_mass_kg": 3.0, "battery_wh": 3.3 * 12.6}
RATE_HZ = 5.0
#: s from now to the plan's time 0: the uploads (mission and fence), verifies and the arming lead come first
#: (about 4 s for both here).
LEAD_S = 15.0
#: s the SITL may take to pass its pre-arm checks (GPS fix, EKF using it: 20-40 s observed).
READY_S = 150.0
#: m along its street from its origin where drone b is paused (its first block is 220 m).
PAUSE_AFTER_M = 80.0
GUIDED, LAND = 4, 9
#: m: how far from where its LAND began a vehicle may touch down (it descends on the spot, LAND_* params).
LANDING_DRIFT_M = 3.0
#: The measured rate of each stream may be off the asked one by this share (ArduCopter schedules
#: its streams on its main loop, 400 Hz; the link and the GIL add jitter to the tlog's stamps).
RATE_TOLERANCE = 0.1


def _document() -> dict:
    return {**grid_data(3, 3, spacing_deg=0.002, beta=0.2, layers=(("low", 30.0),), drones=DRONES),
            "aircraft": {"sitl-quad": SITL_QUAD}, "monitor": {"response": "land", "rate_hz": RATE_HZ}}


def _ready(url: str, system: int) -> Monitor:
    """A second ground link to the vehicle, once its pre-arm checks pass and its EKF uses GPS (it asks for
    SYS_STATUS only)."""
    monitor = Monitor(url, system)
    try:
        assert monitor.wait(lambda: monitor.heard_heartbeat, wall_s=60), "no HEARTBEAT in 60 s"
        monitor.set_rates({mavlink.MAVLINK_MSG_ID_SYS_STATUS: STATUS_RATE_HZ})
        # the pre-arm checks pass before the EKF uses GPS; the fence the upload switches on needs it
        assert monitor.wait(lambda: monitor.prearm_ok and any("using GPS" in text for *_, text in monitor.statustext),
                            wall_s=READY_S), f"no pre-arm pass with the EKF using GPS in {READY_S:g} s"
    except BaseException:
        monitor.close()
        raise
    return monitor


def _pause_on_the_street(monitor: Monitor, home, paused: dict) -> threading.Thread:
    """A thread that switches the vehicle to GUIDED once it is :data:`PAUSE_AFTER_M` from ``home``."""
    projection = LocalProjection(home[0], home[1])

    def away() -> bool:
        return bool(monitor.track) and math.hypot(*projection.to_xy([monitor.track[-1][1:3]])[0]) > PAUSE_AFTER_M

    def run() -> None:
        if monitor.wait(away, wall_s=LEAD_S + 120):
            paused["utc"] = time.time()
            paused["ack"] = monitor.command(mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                                            GUIDED)

    thread = threading.Thread(target=run, name="pause-b", daemon=True)
    thread.start()
    return thread


def _rates(log, system: int, since: float, until: float) -> dict[str, float]:
    """Per stream the monitor asked for, its rate (Hz) from the tlog between ``since`` and ``until`` (UTC s):
    on the vehicle's boot clock where the message carries it, else on the tlog's stamps."""
    out = {}
    for kind in ("GLOBAL_POSITION_INT", "MISSION_CURRENT", "EXTENDED_SYS_STATE", "SYS_STATUS"):
        seen = [(t, m) for t, m in log if m.get_type() == kind and m.get_srcSystem() == system and since <= t <= until]
        assert len(seen) > 2, (kind, len(seen))
        if hasattr(seen[0][1], "time_boot_ms"):
            span = (seen[-1][1].time_boot_ms - seen[0][1].time_boot_ms) / 1000
        else:
            span = seen[-1][0] - seen[0][0]
        out[kind] = (len(seen) - 1) / span
    return out


def _threshold(plan, excursions, spells) -> float:
    """When the first of F3548's two excursion rules is broken by the fault's ``spells`` (start, end), after
    the brief excursions the monitor reported before them: one longer than OiMaxDurationPerExcursionSeconds,
    or all of them beyond what OiMinConformancePercent leaves of the planned flight."""
    first = min(start for start, _ in spells)
    before = [(e["start_utc"], e["start_utc"] + e["length_s"]) for e in excursions
              if e["start_utc"] + e["length_s"] < first]
    assert sum(end - start for start, end in before) < 1.0, (before, spells)
    budget, spent = (1 - OiMinConformancePercent / 100) * plan.duration_s, 0.0
    for start, end in sorted(before + list(spells)):
        limit = start + min(OiMaxDurationPerExcursionSeconds, budget - spent)
        if end > limit:
            return limit
        spent += end - start
    raise AssertionError(f"no rule broken by {spells}")


def test_two_deconflicted_flights_are_watched_end_to_end_and_a_paused_one_is_landed():
    began = time.monotonic()
    document = _document()
    scenario = load_scenario(document)
    result, _ = deconflict_scenario(scenario)
    placements = {p.request.id: p for p in result.placed}
    homes = {d.id: scenario.takeoff(d) for d in scenario.drones}
    systems = {d.id: scenario.vehicle(d).system_id for d in scenario.drones}
    with real_copter(home=(homes["a"].lat, homes["a"].lon, GROUND_AMSL_M), sysid=1) as copter_a, \
            real_copter(home=(homes["b"].lat, homes["b"].lon, GROUND_AMSL_M), sysid=2) as copter_b:
        urls = {"a": copter_a.url, "b": copter_b.url}
        monitors = {}
        try:
            for drone in ("a", "b"):
                monitors[drone] = _ready(urls[drone], systems[drone])
            ready_s = time.monotonic() - began
            start = datetime.fromtimestamp(math.ceil(time.time() + LEAD_S), timezone.utc)
            targets = flight_targets(scenario, result, start, {d: (urls[d], systems[d]) for d in urls},
                                     {d.id: scenario.vehicle(d).flavour for d in scenario.drones})
            fleet, detected, paused = FleetWatch(), [], {}
            then = watch_flights(scenario, start, placements, fleet, policy=Policy.LAND, rate_hz=RATE_HZ,
                                 until_utc=start.timestamp() + 300,
                                 on_transition=lambda drone, move: detected.append((drone, move, time.time())))
            pause = _pause_on_the_street(monitors["b"], (homes["b"].lat, homes["b"].lon), paused)
            with tempfile.TemporaryDirectory() as out:
                tlogs = Tlogs(out, {systems[d]: d for d in urls})
                try:
                    reports = upload_fleet(targets, then=then, home_check=HomeCheck(home_offset_m(scenario)),
                                           on_link=lambda link: setattr(link, "tap", tlogs))
                finally:
                    tlogs.close()
                report = conformance_report(fleet, time.monotonic(), scenario="grid", policy=Policy.LAND)
                logs = {d: read_tlog(tlogs.paths[systems[d]]) for d in urls}
            pause.join(timeout=5)
            with monitors["b"].lock:
                modes_b, track_b = list(monitors["b"].modes), list(monitors["b"].track)
            modes = {systems[d]: monitors[d].mode for d in urls}
        finally:
            for monitor in monitors.values():
                monitor.close()
    wall_s = time.monotonic() - began
    assert all(r.ok for r in reports), [(r.drone, r.error) for r in reports]
    flown = Flown({d: w.plan for d, w in fleet.watches.items()}, report, detected, logs, modes)
    for drone in report["drones"]:
        print(f"\n{drone['drone']}: {[(t['to'], t['cause']) for t in drone['transitions']]}; excursions "
              f"{[(e['rule'], round(e['start_utc'] - start.timestamp(), 2), e['length_s']) for e in drone['excursions']]}; "
              f"legs {[(leg['kind'], leg['lateness_s'], leg['in_window']) for leg in drone['legs']]}")

    # each watched from before its arming: its streams asked for beside the start, read from then
    for drone in ("a", "b"):
        flown.watched_before_arming(drone, "ardupilot")

    # a: conforming throughout, landed and disarmed, never answered; out only as its takeoff ended a fraction
    # of a second early.
    a = flown.drone("a")
    assert [(t["to"], t["cause"]) for t in a["transitions"]] == [
        ("conforming", "departed: its intent is active"), ("ended", "landed and disarmed")], a
    assert a["response"] is None and a["out_s"] < 1.0 and all(e["rule"] == "early" for e in a["excursions"])
    assert all(leg["in_window"] for leg in a["legs"] if leg["kind"] == "airway")

    # b: paused on its street, so late; detected within 1 s of the threshold; landed as the policy says
    assert paused.get("ack") == mavlink.MAV_RESULT_ACCEPTED, paused
    plan, reached = flown.plans["b"], _reach_times(flown, "b")
    spells = [(leg.exit[1], reached.get(leg.leg, 1e12)) for leg in plan.legs
              if leg.seq is not None and reached.get(leg.leg, 1e12) > leg.exit[1]]
    threshold = _threshold(flown.plans["b"], flown.drone("b")["excursions"], spells)
    _detected_once(flown, "b", "nonconforming", threshold)
    assert _rule(flown, "b") == "late" and paused["utc"] < threshold
    b = flown.drone("b")
    response = b["response"]
    assert response["policy"] == "land" and response["result"] == "confirmed by its mode and position", response
    assert b["state"] == "ended" and modes[2] == LAND
    # the vehicle's own account, on the second link: GUIDED (the pause), then LAND, and it came down there
    assert [mode for _, mode in modes_b][-2:] == [GUIDED, LAND], modes_b
    land_ms = modes_b[-1][0]
    _, lat, lon, _, _ = next(p for p in track_b if p[0] >= land_ms)
    _, lat_end, lon_end, up_end, _ = track_b[-1]
    assert up_end < 0.5 and math.hypot(*LocalProjection(lat, lon).to_xy([(lat_end, lon_end)])[0]) < LANDING_DRIFT_M

    # the telemetry asked for streamed at the rates asked, on each vehicle, while watched
    asked = {"GLOBAL_POSITION_INT": RATE_HZ, "MISSION_CURRENT": RATE_HZ, "EXTENDED_SYS_STATE": STATUS_RATE_HZ,
             "SYS_STATUS": STATUS_RATE_HZ}
    rates = {d: _rates(logs[d], systems[d], start.timestamp(), flown.drone(d)["transitions"][-1]["t_utc"])
             for d in urls}
    (_, detected_at), *_ = flown.detections("b", "nonconforming")
    print(f"\nready {ready_s:.0f} s, wall {wall_s:.0f} s; streamed (Hz): {rates}; b paused at "
          f"{paused['utc'] - start.timestamp():.1f} s, threshold {threshold - start.timestamp():.1f} s, detected "
          f"{detected_at - threshold:+.3f} s after it; response {response}")
    for d in urls:
        for kind, hz in asked.items():
            assert abs(rates[d][kind] / hz - 1) <= RATE_TOLERANCE, (d, kind, rates[d][kind], hz)
    # the conformance report as documented (gateway.watch.Watch.report)
    for drone in report["drones"]:
        assert {"drone", "system_id", "state", "seconds", "conforming_share", "out_s", "excursions", "transitions",
                "legs", "battery_fault", "response", "telemetry_refused", "releases"} <= set(drone)
        assert drone["telemetry_refused"] == [] and drone["battery_fault"] is None
        assert drone["seconds"]["conforming"] > 0
