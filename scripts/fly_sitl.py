"""Fly the bundled scenarios' missions on the real ArduCopter SITL and time every waypoint (issue 22).

Calibration of the flight model against ArduPilot's own flight code. For each drone asked::

    python scripts/fly_sitl.py                                  # every drone of simulation-2, speedup 10
    python scripts/fly_sitl.py --scenario city --drones 20      # the first 20 drones of city
    python scripts/fly_sitl.py --only drone-004 --speedup 2     # one drone
    python scripts/fly_sitl.py --speedup-check drone-004 --speedups 1,10

1. the drone's plan and mission, as the project makes them: ``zsp.jobs.plan_routes`` (the Dijkstra
   route, what ``zsp upload`` flies by default), the mission of ``zsp.jobs.mission_builder`` for
   ArduPilot, the fuzzy flight time of the route (``duration_s`` of ``zsp plan --json``) and of every
   leg (``planner.flight.model.leg_times``), from which each mission item gets its planned time;
2. a real ArduCopter powered on at the drone's origin (``sitl_stubs.ardupilot_sitl.real_copter``,
   its own process in a network namespace of its own, stopped by its process id whatever happens);
3. its mission uploaded with the project's own command, ``zsp upload SCENARIO --drone ID --link
   ID=URL`` (verified by read-back, the corridor fence switched on);
4. a second ground connection (``sitl_stubs.ardupilot_telemetry.Monitor``) that asks for the telemetry ArduPilot
   sends only when asked (``MAV_CMD_SET_MESSAGE_INTERVAL``: GLOBAL_POSITION_INT at 10 Hz,
   MISSION_CURRENT, SYSTEM_TIME, SYS_STATUS, EXTENDED_SYS_STATE), waits until the pre-arm checks pass
   (SYS_STATUS' ``MAV_SYS_STATUS_PREARM_CHECK`` health bit; the refusals' STATUSTEXTs are kept),
   switches to GUIDED, arms, waits ``arm_lead_s`` (3 s, as ``zsp upload --start-missions`` arms
   before a departure) and sends ``MAV_CMD_MISSION_START`` (ArduCopter's GCS_Mavlink.cpp: it
   switches to AUTO and sets ``auto_armed``, so the mission's NAV_TAKEOFF climbs with the throttle
   stick down; arming in AUTO itself needs ``AUTO_OPTIONS`` bit 0, which the defaults leave off);
5. every ``MISSION_ITEM_REACHED`` (a MISSION_CURRENT step where one was lost), the touchdown (the
   NAV_LAND item reached; EXTENDED_SYS_STATE on ground) and the disarm, each timed on the vehicle's
   own clock (``time_boot_ms`` of the last timestamped message before it, at most 0.1 s early:
   SITL's speedup makes wall time meaningless), and the GLOBAL_POSITION_INT track.

Per drone the JSON holds the reach time of every mission item against its planned time, the flown
total (MISSION_START accepted to touchdown, what the plan's ``duration_s`` models: takeoff column to
landing column), the plan's low / modal / high total, flown / modal, and the largest horizontal
cross-track distance of the track from the planned path (the route's street geometry) and from the
mission's straight waypoint legs. A flight times out at 3 × the plan's high duration of vehicle time.
One drone's failure is recorded and the others fly. Results: ``docs/calibration/arducopter-
<scenario>.json`` (written atomically) and the generated part of ``docs/calibration/README.md``; the
last line of stdout is a JSON summary.
"""

from __future__ import annotations

import argparse
import contextlib
import hashlib
import io
import json
import math
import os
import platform
import re
import statistics
import sys
import time
import traceback
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from shapely.geometry import LineString, Point

from gateway.dialect import mavlink
from missions._files import write_atomically
from missions.items import Command, Flavour, Mission, degrees_to_e7
from planner.airspace.geo import LocalProjection
from gateway.start import StartTiming  # noqa: E402
from planner.flight.flown import mission_times  # noqa: E402
from planner.flight.model import leg_times
from sitl_stubs.ardupilot_sitl import BUILD_HINT, binary, namespace_problem, real_copter
from sitl_stubs.ardupilot_telemetry import Monitor
from zsp.cli import main as zsp_main
from zsp.jobs import mission_builder, plan_routes
from zsp.scenario import load_scenario

ROOT = Path(__file__).resolve().parent.parent
CALIBRATION = ROOT / "docs" / "calibration"
#: The bundled scenarios' streets are in Aguascalientes; their layers are above home, here the ground.
GROUND_AMSL_M = 1880.0
ROUTE = "dijkstra"                     # what `zsp upload` flies by default
#: Telemetry the monitor asks for: message id → rate in Hz of the vehicle's clock.
STREAMS = {
    mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 10.0,
    mavlink.MAVLINK_MSG_ID_MISSION_CURRENT: 5.0,
    mavlink.MAVLINK_MSG_ID_SYSTEM_TIME: 1.0,
    mavlink.MAVLINK_MSG_ID_SYS_STATUS: 2.0,
    mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 10.0,
}
#: ArduCopter's custom modes (ArduCopter/mode.h, ``Mode::Number``).
MODES = {0: "STABILIZE", 2: "ALT_HOLD", 3: "AUTO", 4: "GUIDED", 5: "LOITER", 6: "RTL", 9: "LAND",
         16: "POSHOLD", 17: "BRAKE", 21: "SMART_RTL"}
GUIDED, AUTO = 4, 3
MAV_CMD_DO_SEND_BANNER = 42428         # ardupilotmega.xml (not in common): the firmware sends its version banner
TIMEOUT_FACTOR = 3.0                   # a flight may last 3 × the plan's high duration (vehicle clock)
READY_TIMEOUT_S = 240.0                # vehicle seconds from power-on to armed
ARM_LEAD_S = StartTiming().arm_lead_s  # vehicle seconds armed before MISSION_START, as the gateway starts
TRACK_PERIOD_S = 0.5                   # the track kept in the JSON: one point per half second
MARK_BEGIN, MARK_END = "<!-- fly_sitl:begin (generated by scripts/fly_sitl.py; edit outside) -->", "<!-- fly_sitl:end -->"


# --- the plan ---------------------------------------------------------------------------------

@dataclass(frozen=True)
class ItemPlan:
    """One mission item and when the plan has the drone complete it (seconds from departure)."""

    seq: int
    command: str
    position: tuple[float, float, float] | None         # lat, lon, altitude (m above home)
    planned_s: tuple[float, float, float]               # low, modal, high


@dataclass(frozen=True)
class PlannedFlight:
    """A drone's mission and its plan: fuzzy total, per-item times and the planned ground track."""

    scenario: str
    drone: str
    system_id: int
    layer: str
    aircraft: str
    home: tuple[float, float, float]
    mission: Mission
    duration_s: tuple[float, float, float]               # the route's flight (``zsp plan --json``)
    fuzzy: list[float]
    items: tuple[ItemPlan, ...]
    path: tuple[tuple[float, float], ...]                # the route's ground track (lat, lon)
    legs: int

    @property
    def last_seq(self) -> int:
        return self.items[-1].seq


def _span(fuzzy: Any) -> tuple[float, float, float]:
    """``(low, modal, high)`` of a triangle or trapezoid (modal: the core's middle)."""
    a1, a2, a3, a4 = fuzzy.corners
    return (float(a1), (float(a2) + float(a3)) / 2.0, float(a4))


def _mix(a: tuple[float, float, float], b: tuple[float, float, float], f: float) -> tuple[float, float, float]:
    return tuple(x + f * (y - x) for x, y in zip(a, b))


def _same_place(lat: float, lon: float, other: tuple[float, float]) -> bool:
    return degrees_to_e7(lat) == degrees_to_e7(other[0]) and degrees_to_e7(lon) == degrees_to_e7(other[1])


def item_plans(mission: Mission, times: Sequence[Any], projection: LocalProjection) -> tuple[ItemPlan, ...]:
    """Each mission item's planned completion time, from the legs' fuzzy entry and exit times.

    The takeoff ends with the takeoff column; a waypoint at a leg's head (position and altitude)
    with that leg; a waypoint on a leg's street geometry in between at the fraction of the leg's
    length it lies at; the landing with the landing column; a command without a position with the
    item before it (ArduPilot runs it on the way to the next waypoint).
    """
    legs = [t.leg for t in times]
    plans, k = [], 1                         # k: the airway/connector leg being flown
    previous = (0.0, 0.0, 0.0)
    for item in mission.real_items:
        command = Command(item.command)
        position = None
        if command in (Command.NAV_TAKEOFF, Command.NAV_WAYPOINT, Command.NAV_LAND):
            position = (item.x / 1e7, item.y / 1e7, float(item.z))
        if command is Command.NAV_TAKEOFF:
            planned = _span(times[0].exit)
        elif command is Command.NAV_LAND:
            planned = _span(times[-1].exit)
        elif command is Command.NAV_WAYPOINT:
            lat, lon, alt = position
            planned = None
            for j in range(k, len(legs) - 1):            # a leg's head closes it (skipping legs of no length)
                head = legs[j].track[-1]
                if _same_place(lat, lon, head) and math.isclose(alt, legs[j].altitude_to_m, abs_tol=1e-3):
                    if j == k or not _on_track(lat, lon, legs[k]):
                        planned, k = _span(times[j].exit), j + 1
                    break
            if planned is None:
                if k < len(legs) - 1 and legs[k].track[0] != legs[k].track[-1] and _on_track(lat, lon, legs[k]):
                    fraction = _fraction(lat, lon, legs[k], projection)
                    planned = _mix(_span(times[k].entry), _span(times[k].exit), fraction)
                else:                                    # the top of the takeoff, or a repeated point
                    planned = previous
        else:
            planned = previous
        plans.append(ItemPlan(item.seq, command.name, position, planned))
        previous = planned
    return tuple(plans)


def _on_track(lat: float, lon: float, leg: Any) -> bool:
    return any(_same_place(lat, lon, p) for p in leg.track)


def _fraction(lat: float, lon: float, leg: Any, projection: LocalProjection) -> float:
    line = LineString(projection.to_xy(leg.track))
    return float(line.project(Point(projection.to_xy([(lat, lon)])[0]), normalized=True)) if line.length else 1.0


def plan_flights(scenario_name: str, drones: Sequence[str] | None = None, count: int | None = None,
                 ground_amsl_m: float = GROUND_AMSL_M) -> tuple[list[PlannedFlight], dict[str, str]]:
    """The planned flights of the drones asked (``drones`` by id, else the first ``count``, else all)
    and, by drone id, why a drone has none."""
    scenario = load_scenario(scenario_name)
    wanted = list(drones) if drones else [d.id for d in scenario.drones][:count]
    unknown = [d for d in wanted if d not in {x.id for x in scenario.drones}]
    if unknown:
        raise SystemExit(f"fly_sitl: drones not in {scenario_name}: {', '.join(unknown)}")
    network = scenario.network
    flights, errors = [], {}
    for routed in plan_routes(scenario, ROUTE):
        drone = routed.drone
        if drone.id not in wanted:
            continue
        if routed.route is None:
            errors[drone.id] = routed.error or "no route"
            continue
        try:
            mission = mission_builder(scenario, drone, routed.route, back=routed.plan.back)(Flavour.ARDUPILOT)
        except Exception as exc:                          # a mission that cannot be built: that drone's error
            errors[drone.id] = f"mission: {exc}"
            continue
        aircraft = scenario.aircraft_of(drone)
        times = leg_times(network, routed.route, aircraft, winds=scenario.airspace.winds,
                          times=mission_times(network, aircraft, scenario.airspace.flight))
        origin = times[0].leg.track[0]
        projection = LocalProjection(*origin)
        path = [origin]
        for t in times:
            path.extend(p for p in t.leg.track if p != path[-1])
        ground = (network.ground(times[0].leg.tail) if getattr(network, "altitude_reference", "home") == "amsl"
                  else ground_amsl_m)
        flights.append(PlannedFlight(
            scenario=scenario_name, drone=drone.id, system_id=scenario.vehicle(drone.id).system_id or 1,
            layer=drone.layer, aircraft=aircraft.name, home=(origin[0], origin[1], float(ground)), mission=mission,
            duration_s=_span(routed.route.flight.duration_s), fuzzy=routed.route.flight.duration_s.as_list(),
            items=item_plans(mission, times, projection), path=tuple(path), legs=len(times)))
    flights.sort(key=lambda f: wanted.index(f.drone))
    return flights, errors


# --- the vehicle link -------------------------------------------------------------------------

class FlightError(Exception):
    """A flight that could not be done: the vehicle refused, timed out or left its mission."""


def ask_for_telemetry(monitor: Monitor) -> None:
    """Ask for the :data:`STREAMS`, the firmware's version (AUTOPILOT_VERSION) and its banner (a STATUSTEXT)."""
    monitor.set_rates(STREAMS)
    monitor.command(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    monitor.command(MAV_CMD_DO_SEND_BANNER)


def banner(monitor: Monitor) -> str | None:
    """The firmware's version banner, once heard."""
    with monitor.lock:
        return next((text for _, _, text in monitor.statustext if text.startswith("ArduCopter V")), None)


def mode_name(mode: int) -> str:
    return MODES.get(mode, str(mode))


# --- one flight -------------------------------------------------------------------------------

def _seconds(ms: int | None, zero: int) -> float | None:
    return None if ms is None else round((ms - zero) / 1000.0, 2)


def upload(flight: PlannedFlight, url: str) -> tuple[int, str]:
    """``zsp upload SCENARIO --drone ID --link ID=URL``: its exit code and what it printed."""
    out = io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(out):
        try:
            code = zsp_main(["upload", flight.scenario, "--drone", flight.drone, "--link", f"{flight.drone}={url}"])
        except SystemExit as exc:                     # argparse refusing the arguments
            code = exc.code if isinstance(exc.code, int) else 2
    return code, out.getvalue()


def arm_and_start(monitor: Monitor, speedup: float) -> dict[str, int]:
    """Wait for the pre-arm checks, GUIDED, arm, MISSION_START; the vehicle times (boot ms) of each."""
    wall = READY_TIMEOUT_S / speedup * 4 + 60
    if not monitor.wait(lambda: monitor.prearm_ok, vehicle_s=READY_TIMEOUT_S, wall_s=wall):
        raise FlightError(f"pre-arm checks did not pass in {READY_TIMEOUT_S:g} s: {_prearm_texts(monitor)}")
    times = {"prearm_ok": monitor.boot_ms}
    deadline = time.monotonic() + wall
    while True:
        if time.monotonic() > deadline:
            raise FlightError(f"could not arm: {_prearm_texts(monitor)}")
        if monitor.mode != GUIDED:
            monitor.command(mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, GUIDED)
        times["arm_command"] = monitor.boot_ms
        result = monitor.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        if result == mavlink.MAV_RESULT_ACCEPTED and monitor.wait(lambda: monitor.armed, wall_s=10):
            break
        monitor.wait(lambda: False, vehicle_s=2.0, wall_s=max(2.0 / speedup, 0.2) * 3)   # the checks run at 1 Hz
    times["armed"] = next(t for t, armed in reversed(monitor.arming) if armed)
    # as zsp upload --start-missions does: armed arm_lead_s before the mission starts, so that
    # ArduCopter's 2 s arming delay is over and the motors idle (the plan times the takeoff so)
    monitor.wait(lambda: False, vehicle_s=ARM_LEAD_S, wall_s=ARM_LEAD_S / speedup * 4 + 5)
    result = monitor.command(mavlink.MAV_CMD_MISSION_START, 0, 0)
    if result != mavlink.MAV_RESULT_ACCEPTED:
        raise FlightError(f"MISSION_START refused (result {result}): {_recent_texts(monitor)}")
    times["mission_start"] = monitor.boot_ms
    return times


def _prearm_texts(monitor: Monitor) -> str:
    with monitor.lock:
        texts = [text for _, _, text in monitor.statustext if "PreArm" in text or "Arm" in text]
    return "; ".join(dict.fromkeys(texts[-6:])) or "no STATUSTEXT said why"


def _recent_texts(monitor: Monitor) -> str:
    with monitor.lock:
        return "; ".join(text for _, _, text in monitor.statustext[-5:])


def fly(flight: PlannedFlight, *, speedup: float = 10.0, log: Callable[[str], None] = lambda _: None) -> dict:
    """Fly one planned flight on its own SITL; the drone's record (``status`` "ok" or "failed")."""
    started = time.monotonic()
    record: dict[str, Any] = {"id": flight.drone, "system_id": flight.system_id, "layer": flight.layer,
                              "aircraft": flight.aircraft, "route": ROUTE, "speedup": speedup,
                              "home": list(flight.home), "items": len(flight.mission.real_items),
                              "plan": {"duration_s": dict(zip(("low", "modal", "high"), _r(flight.duration_s))),
                                       "fuzzy": flight.fuzzy, "legs": flight.legs},
                              "status": "failed", "error": None}
    wall: dict[str, float] = {}
    monitor = None
    try:
        with real_copter(home=flight.home, speedup=speedup, sysid=flight.system_id) as copter:
            record["sitl_pid"] = copter.pid
            monitor = Monitor(copter.url, flight.system_id)
            if not monitor.wait(lambda: monitor.heard_heartbeat, wall_s=60):
                raise FlightError("no HEARTBEAT from the SITL in 60 s")
            ask_for_telemetry(monitor)
            t = time.monotonic()
            code, printed = upload(flight, copter.url)
            wall["upload"] = time.monotonic() - t
            if code != 0:
                raise FlightError(f"zsp upload exit {code}: {printed.strip()[-2000:]}")
            log(f"{flight.drone}: uploaded {len(flight.mission.real_items)} items in {wall['upload']:.1f} s")
            t = time.monotonic()
            events = arm_and_start(monitor, speedup)
            wall["ready"] = time.monotonic() - t
            start = events["mission_start"]
            log(f"{flight.drone}: armed, mission started at {start / 1000:.1f} s vehicle time")
            limit = TIMEOUT_FACTOR * flight.duration_s[2]
            t = time.monotonic()

            def done() -> bool:
                return monitor.armed is False and monitor.boot_ms > start
            finished = monitor.wait(done, vehicle_s=limit + 30, wall_s=limit / speedup * 4 + 120)
            wall["flight"] = time.monotonic() - t
            monitor.wait(lambda: False, wall_s=0.3)                   # the last messages
            record.update(_results(flight, monitor, events))
            record["vehicle"] = {"banner": banner(monitor), **monitor.version}
            left = [mode_name(mode) for ms, mode in monitor.modes if ms > start and mode != AUTO]
            if not finished:
                raise FlightError(f"not landed and disarmed {limit:.0f} s ({TIMEOUT_FACTOR:g} x the plan's high) after the start; "
                                  f"last item reached {record['reached_last_seq']}, modes {left}")
            if left:
                raise FlightError(f"left AUTO: {left}: {_recent_texts(monitor)}")
            missing = record["missing_seqs"]
            if missing:
                raise FlightError(f"mission items never reached: {missing}")
            record["status"] = "ok"
    except Exception as exc:
        record["error"] = f"{type(exc).__name__}: {exc}" if not isinstance(exc, FlightError) else str(exc)
        if not isinstance(exc, (FlightError, AssertionError)):
            record["traceback"] = traceback.format_exc(limit=6)
        if monitor is not None and "reached" not in record:
            with contextlib.suppress(Exception):
                record.update(_results(flight, monitor, {}))
    finally:
        if monitor is not None:
            record["statustext"] = [[ms, sev, text] for ms, sev, text in monitor.statustext][:300]
            record["messages_heard"] = monitor.messages
            monitor.close()
    wall["total"] = time.monotonic() - started
    record["wall_s"] = {k: round(v, 1) for k, v in wall.items()}
    log(f"{flight.drone}: {record['status']}"
        + (f", flown {record.get('flown_s')} s vs modal {flight.duration_s[1]:.1f} s" if record["status"] == "ok"
           else f": {record['error']}") + f" ({wall['total']:.0f} s wall)")
    return record


def _r(values, digits: int = 2) -> list[float]:
    return [round(float(v), digits) for v in values]


def _results(flight: PlannedFlight, monitor: Monitor, events: dict[str, int]) -> dict:
    """The timed record of a flight: items reached against the plan, totals, cross-track, track."""
    with monitor.lock:
        reached = list(monitor.reached)
        steps = list(monitor.current_steps)
        track = list(monitor.track)
        arming, modes, landed = list(monitor.arming), list(monitor.modes), list(monitor.landed)
    start = events.get("mission_start")
    zero = start if start is not None else 0
    after = (lambda ms: ms >= start) if start is not None else (lambda ms: True)
    first: dict[int, tuple[int, str]] = {}
    for seq, ms in reached:
        if after(ms):
            first.setdefault(seq, (ms, "MISSION_ITEM_REACHED"))
    # ArduPilot keeps one pending MISSION_ITEM_REACHED index per link, so an item done in the same
    # instant as the next one (the takeoff and the DO_CHANGE_SPEED after it) can go unreported: it
    # was done when a later item was reached, or when MISSION_CURRENT stepped past it.
    filled = {}
    for plan in flight.items[:-1]:
        if plan.seq in first:
            continue
        later = [(ms, "next item reached") for seq, (ms, source) in first.items()
                 if seq > plan.seq and source == "MISSION_ITEM_REACHED"]
        later += [(next_ms, "MISSION_CURRENT") for (seq, _), (next_seq, next_ms) in zip(steps, steps[1:])
                  if seq <= plan.seq < next_seq and after(next_ms)]
        if later:
            filled[plan.seq] = min(later)
    first.update(filled)
    disarm_ms = next((ms for ms, armed in arming if not armed and start is not None and ms > start), None)
    liftoff_ms = next((ms for ms, _, _, alt, _ in track if start is not None and ms >= start and alt > 0.2), None)
    on_ground = next((ms for ms, state in landed if start is not None and ms > (liftoff_ms or start)
                      and state == mavlink.MAV_LANDED_STATE_ON_GROUND), None)
    # The landing ends when ArduCopter's land detector says so (EXTENDED_SYS_STATE on ground, about a
    # second after contact) unless a MISSION_ITEM_REACHED says it; the touchdown itself is the first
    # moment of the landing item the altitude is within 0.15 m of where the vehicle rests.
    last_seq = flight.last_seq
    if last_seq not in first and on_ground is not None:
        first[last_seq] = (on_ground, "EXTENDED_SYS_STATE")
    land_ms = None
    landing_from = max((ms for seq, (ms, _) in first.items() if seq < last_seq), default=None)
    if landing_from is not None and disarm_ms is not None:
        resting = [alt for ms, _, _, alt, _ in track if ms <= disarm_ms][-1:]
        land_ms = next((ms for ms, _, _, alt, _ in track if landing_from <= ms <= disarm_ms
                        and alt <= resting[0] + 0.15), None) if resting else None
    items = []
    for plan in flight.items:
        got = first.get(plan.seq)
        flown = _seconds(got[0], zero) if got else None
        items.append({"seq": plan.seq, "command": plan.command,
                      "position": None if plan.position is None else _r(plan.position, 7),
                      "planned_s": _r(plan.planned_s), "reached_s": flown,
                      "minus_modal_s": None if flown is None else round(flown - plan.planned_s[1], 2),
                      "source": got[1] if got else None})
    order = [i["reached_s"] for i in items if i["reached_s"] is not None]
    flown_total = _seconds(land_ms, zero) if land_ms is not None and start is not None else None
    deviation = _cross_track(flight, track, start, disarm_ms)
    modal = flight.duration_s[1]
    kept, last = [], None
    for ms, lat, lon, alt, speed in track:
        if start is not None and ms < start - 2000:
            continue
        if last is None or ms - last >= TRACK_PERIOD_S * 1000:
            kept.append([_seconds(ms, zero), round(lat, 7), round(lon, 7), round(alt, 1), round(speed, 1)])
            last = ms
    flying = [speed for ms, *_, speed in track if start is not None and ms >= start]
    return {
        "events_s": {name: _seconds(ms, zero) for name, ms in
                     [*events.items(), ("liftoff", liftoff_ms), ("touchdown", land_ms),
                      ("on_ground", on_ground), ("disarmed", disarm_ms)]},
        "vehicle_clock_at_start_ms": start,
        "flown_s": flown_total,
        "flown_over_modal": None if flown_total is None else round(flown_total / modal, 3),
        "flown_minus_modal_s": None if flown_total is None else round(flown_total - modal, 2),
        "reached": items,
        "reached_in_order": order == sorted(order),
        "phases_s": _phases(items, flown_total, flight.duration_s[1]),
        "reached_last_seq": max(first) if first else None,
        "missing_seqs": [i["seq"] for i in items if i["reached_s"] is None],
        **deviation,
        "modes": [[_seconds(ms, zero), mode_name(mode)] for ms, mode in modes],
        "landed_states": [[_seconds(ms, zero), state] for ms, state in landed],
        "max_ground_speed_m_s": round(max(flying), 2) if flying else None,
        "track": {"columns": ["t_s", "lat", "lon", "alt_m_above_home", "ground_speed_m_s"], "period_s": TRACK_PERIOD_S, "points": kept},
    }


def _phases(items: Sequence[dict], flown_total: float | None, modal: float) -> dict | None:
    """Flown and planned (modal) seconds of the takeoff (to the NAV_TAKEOFF reached), the way on the
    airways (to the last item before the landing) and the landing (to the touchdown)."""
    if flown_total is None or any(i["reached_s"] is None for i in items) or len(items) < 2:
        return None
    takeoff, last = items[0], items[-2]
    return {"takeoff": [takeoff["reached_s"], takeoff["planned_s"][1]],
            "en_route": [round(last["reached_s"] - takeoff["reached_s"], 2),
                         round(last["planned_s"][1] - takeoff["planned_s"][1], 2)],
            "landing": [round(flown_total - last["reached_s"], 2), round(modal - last["planned_s"][1], 2)]}


def timing_model(records: Sequence[dict]) -> dict | None:
    """What the flown items say about the flight model, over every drone flown.

    Horizontal waypoint-to-waypoint segments (one altitude) fit ``flown = s_per_m × length +
    s_per_waypoint`` by least squares; vertical ones (layer changes) and the takeoff and landing
    columns are summed, flown against planned.
    """
    ok = [r for r in records if r["status"] == "ok" and r.get("phases_s")]
    if not ok:
        return None
    lengths, flown, planned_h = [], [], []
    vertical = [0.0, 0.0, 0]
    for r in ok:
        waypoints = [i for i in r["reached"] if i["command"] == "NAV_WAYPOINT"]
        projection = LocalProjection(*r["home"][:2])
        xy = projection.to_xy([tuple(i["position"][:2]) for i in waypoints])
        for (a, b), (pa, pb) in zip(zip(waypoints, waypoints[1:]), zip(xy, xy[1:])):
            length = math.dist(pa, pb)
            if a["position"][2] != b["position"][2]:
                vertical[0] += b["reached_s"] - a["reached_s"]
                vertical[1] += b["planned_s"][1] - a["planned_s"][1]
                vertical[2] += 1
            elif length > 0.5:
                lengths.append(length)
                flown.append(b["reached_s"] - a["reached_s"])
                planned_h.append(b["planned_s"][1] - a["planned_s"][1])
    fit = None
    if len(lengths) >= 3:
        n, sx, sy = len(lengths), sum(lengths), sum(flown)
        sxx, sxy = sum(x * x for x in lengths), sum(x * y for x, y in zip(lengths, flown))
        slope = (n * sxy - sx * sy) / (n * sxx - sx * sx)
        fit = {"segments": n, "s_per_m": round(slope, 4), "s_per_waypoint": round((sy - slope * sx) / n, 2),
               "flown_s": round(sy, 1), "planned_s": round(sum(planned_h), 1), "length_m": round(sx, 1)}
    phases = {name: [round(sum(r["phases_s"][name][k] for r in ok) / len(ok), 2) for k in (0, 1)]
              for name in ("takeoff", "en_route", "landing")}
    return {"horizontal_segments": fit,
            "layer_changes": {"count": vertical[2], "flown_s": round(vertical[0], 1), "planned_s": round(vertical[1], 1)},
            "mean_phases_flown_planned_s": phases,
            "liftoff_lag_s_mean": round(statistics.fmean(r["events_s"]["liftoff"] for r in ok), 2)}


def _cross_track(flight: PlannedFlight, track: Sequence[tuple], start: int | None,
                 end: int | None) -> dict:
    """The largest horizontal distance (m) of the flown track from the planned path (the route's
    street geometry) and from the mission's straight legs, between the start and the disarm."""
    points = [(ms, lat, lon) for ms, lat, lon, *_ in track
              if start is not None and ms >= start and (end is None or ms <= end)]
    if not points:
        return {"cross_track_max_m": None, "cross_track_mission_max_m": None, "cross_track_at_s": None}
    projection = LocalProjection(*flight.home[:2])
    planned = LineString(projection.to_xy(flight.path)) if len(flight.path) > 1 else Point(projection.to_xy(flight.path)[0])
    waypoints = [p.position[:2] for p in flight.items if p.position is not None]
    straight = [w for i, w in enumerate(waypoints) if i == 0 or w != waypoints[i - 1]]
    mission = LineString(projection.to_xy(straight)) if len(straight) > 1 else planned
    xy = projection.to_xy([(lat, lon) for _, lat, lon in points])
    worst, worst_at, worst_mission = 0.0, None, 0.0
    for (ms, _, _), (x, y) in zip(points, xy):
        p = Point(x, y)
        d = planned.distance(p)
        if d > worst:
            worst, worst_at = d, ms
        worst_mission = max(worst_mission, mission.distance(p))
    return {"cross_track_max_m": round(worst, 2), "cross_track_mission_max_m": round(worst_mission, 2),
            "cross_track_at_s": _seconds(worst_at, start)}


# --- the files ----------------------------------------------------------------------------------

def firmware_info() -> dict:
    sitl = binary()
    info: dict[str, Any] = {"binary": sitl.name if sitl else None}   # its sha256 says which; no path of this machine
    if sitl is not None:
        info["binary_sha256"] = hashlib.sha256(sitl.read_bytes()).hexdigest()
    return info


def document(scenario: str, records: Sequence[dict], speedup: float, errors: dict[str, str], wall_s: float) -> dict:
    ok = [r for r in records if r["status"] == "ok"]
    ratios = [r["flown_over_modal"] for r in ok if r.get("flown_over_modal") is not None]
    vehicle = next((r["vehicle"] for r in records if r.get("vehicle")), {})
    return {
        "scenario": scenario, "route": ROUTE,
        "produced": {"by": "scripts/fly_sitl.py", "date": datetime.now(timezone.utc).isoformat(timespec="seconds"),
                     "speedup": speedup, "host": platform.node(), "cpus": os.cpu_count(), "wall_s": round(wall_s, 1),
                     "firmware": vehicle, **firmware_info()},
        "summary": {"drones": len(records) + len(errors), "flown": len(ok),
                    "failed": len(records) - len(ok) + len(errors),
                    "flown_over_modal_mean": round(statistics.fmean(ratios), 3) if ratios else None,
                    "flown_over_modal_min": min(ratios, default=None),
                    "flown_over_modal_max": max(ratios, default=None),
                    "within_plan_high": sum(r["flown_s"] <= r["plan"]["duration_s"]["high"] for r in ok),
                    "cross_track_max_m": max((r["cross_track_max_m"] for r in ok), default=None),
                    "timing_model": timing_model(records)},
        "not_planned": errors,
        "drones": list(records),
    }


_LEAF_LIST = re.compile(r"\[\s+([^\[\]{}]*?)\s+\]")


def write_json(path: Path, doc: dict) -> Path:
    """``doc`` written atomically, indented, each innermost list (a track point, a time triple) on one line."""
    text = _LEAF_LIST.sub(lambda m: "[" + re.sub(r",\s+", ", ", m.group(1)) + "]", json.dumps(doc, indent=1))
    return write_atomically(path, text + "\n")


def _f(value: Any, digits: int = 1) -> str:
    return "–" if value is None else f"{value:.{digits}f}"


def readme_section(calibration: Path) -> str:
    """The generated part of docs/calibration/README.md: one table per scenario file, the speedup check."""
    lines = []
    for path in sorted(calibration.glob("arducopter-*.json")):
        doc = json.loads(path.read_text())
        if "drones" not in doc:
            continue
        p, s = doc["produced"], doc["summary"]
        fw = p.get("firmware", {})
        lines += [f"### {doc['scenario']} ({path.name})", "",
                  f"{s['flown']} of {s['drones']} drones flown, {s['failed']} failed; {fw.get('banner') or 'ArduCopter'} "
                  f"(AUTOPILOT_VERSION {fw.get('flight_sw_version', '?')}, git {fw.get('git', '?')}), "
                  f"speedup {p['speedup']:g}, {p['date']}, {p['wall_s']:.0f} s wall on {p['cpus']} CPUs. "
                  f"flown / modal: mean {_f(s['flown_over_modal_mean'], 3)}, "
                  f"range {_f(s['flown_over_modal_min'], 3)}–{_f(s['flown_over_modal_max'], 3)}; "
                  f"{s['within_plan_high']} of {s['flown']} within the plan's high; largest cross-track "
                  f"{_f(s.get('cross_track_max_m'), 2)} m.", ""]
        model = s.get("timing_model")
        if model:
            h, v, ph = model["horizontal_segments"], model["layer_changes"], model["mean_phases_flown_planned_s"]
            if h:
                lines.append(f"- waypoint to waypoint on a layer ({h['segments']} segments, {h['length_m'] / 1000:.1f} km): "
                             f"flown {h['flown_s']:.0f} s against {h['planned_s']:.0f} s planned; least squares "
                             f"flown ≈ {h['s_per_m']:.4f} s/m × length + {h['s_per_waypoint']:.2f} s per waypoint")
            if v["count"]:
                lines.append(f"- layer changes on a connector ({v['count']}): flown {v['flown_s']:.0f} s against "
                             f"{v['planned_s']:.0f} s planned")
            lines.append("- mean per drone, flown / planned (s): takeoff {0[0]:.1f} / {0[1]:.1f}, en route {1[0]:.1f} / "
                         "{1[1]:.1f}, landing {2[0]:.1f} / {2[1]:.1f}; MISSION_START to liftoff {3:.1f} s".format(
                             ph["takeoff"], ph["en_route"], ph["landing"], model["liftoff_lag_s_mean"]))
            lines.append("")
        lines += ["| drone | layer | items | plan low (s) | plan modal (s) | plan high (s) | flown (s) | flown / modal "
                  "| max cross-track from path / mission legs (m) | wall (s) | status |",
                  "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---|"]
        for r in doc["drones"]:
            d = r["plan"]["duration_s"]
            status = "ok" if r["status"] == "ok" else f"failed: {r['error'][:120]}".replace("|", "/")
            lines.append(f"| {r['id']} | {r['layer']} | {r['items']} | {_f(d['low'])} | {_f(d['modal'])} | "
                         f"{_f(d['high'])} | {_f(r.get('flown_s'))} | {_f(r.get('flown_over_modal'), 3)} | "
                         f"{_f(r.get('cross_track_max_m'))} / {_f(r.get('cross_track_mission_max_m'))} | "
                         f"{_f(r['wall_s'].get('total'), 0)} | {status} |")
        for drone, error in doc.get("not_planned", {}).items():
            lines.append(f"| {drone} | | | | | | | | | | not planned: {error} |")
        lines.append("")
    check = calibration / "speedup-check.json"
    if check.exists():
        doc = json.loads(check.read_text())
        lines += [f"### Speedup check ({check.name})", "",
                  f"{doc['drone']} of {doc['scenario']} flown at speedups {', '.join(f'{s:g}' for s in doc['speedups'])}; "
                  f"reach times on the vehicle's clock, from MISSION_START accepted. Largest difference of an item's "
                  f"reach time: {_f(doc['max_abs_difference_s'], 2)} s; of the flown total: "
                  f"{_f(doc['total_difference_s'], 2)} s.", "",
                  "| speedup | flown (s) | flown / modal | wall (s) |", "|---:|---:|---:|---:|"]
        for run in doc["runs"]:
            lines.append(f"| {run['speedup']:g} | {_f(run.get('flown_s'), 2)} | {_f(run.get('flown_over_modal'), 3)} "
                         f"| {_f(run['wall_s'].get('total'), 0)} |")
        speedups = " | ".join(f"reached at speedup {s:g} (s)" for s in doc["speedups"])
        lines += ["", f"| seq | item | {speedups} |", "|---:|---|" + "---:|" * len(doc["speedups"])]
        for item in doc["per_item"]:
            lines.append(f"| {item['seq']} | {item['command']} | "
                         + " | ".join(_f(t, 2) for t in item["reached_s"]) + " |")
        lines.append("")
    return "\n".join(lines)


README_INTRO = """# Calibration: the plan's flight times against ArduCopter's (issue 22)

`scripts/fly_sitl.py` flies each drone's mission, as `zsp upload` builds and uploads it, on ArduPilot's
own ArduCopter built for SITL (`../shared/sitl/arducopter`, see `../shared/sitl/README`), and times
every mission item on the vehicle's clock. See the script's docstring for the method.
"""


def write_readme(calibration: Path) -> Path:
    path = calibration / "README.md"
    text = path.read_text() if path.exists() else README_INTRO + "\n" + MARK_BEGIN + "\n" + MARK_END + "\n"
    if MARK_BEGIN not in text or MARK_END not in text:
        text = text.rstrip("\n") + "\n\n" + MARK_BEGIN + "\n" + MARK_END + "\n"
    head, rest = text.split(MARK_BEGIN, 1)
    _, tail = rest.split(MARK_END, 1)
    return write_atomically(path, head + MARK_BEGIN + "\n\n" + readme_section(calibration) + "\n" + MARK_END + tail)


# --- the command --------------------------------------------------------------------------------

def speedup_check(scenario: str, drone: str, speedups: Sequence[float], out: Path, log: Callable[[str], None]) -> dict:
    """Fly ``drone`` at each speedup and compare its items' reach times on the vehicle's clock."""
    flights, errors = plan_flights(scenario, [drone])
    if errors:
        raise SystemExit(f"fly_sitl: {drone}: {errors[drone]}")
    runs = [fly(flights[0], speedup=s, log=log) for s in speedups]
    base = runs[0]
    diffs = []
    for run in runs[1:]:
        for a, b in zip(base.get("reached", []), run.get("reached", [])):
            if a["reached_s"] is not None and b["reached_s"] is not None:
                diffs.append(abs(a["reached_s"] - b["reached_s"]))
    totals = [r["flown_s"] for r in runs if r.get("flown_s") is not None]
    doc = {"scenario": scenario, "drone": drone, "speedups": list(speedups),
           "date": datetime.now(timezone.utc).isoformat(timespec="seconds"),
           "max_abs_difference_s": round(max(diffs), 2) if diffs else None,
           "total_difference_s": round(max(totals) - min(totals), 2) if len(totals) == len(runs) else None,
           "per_item": [{"seq": items[0]["seq"], "command": items[0]["command"],
                         "reached_s": [i["reached_s"] for i in items]}
                        for items in zip(*(r.get("reached", []) for r in runs))],
           "runs": [{k: r.get(k) for k in ("speedup", "status", "error", "flown_s", "flown_over_modal", "wall_s",
                                           "events_s", "cross_track_max_m")} for r in runs]}
    write_json(out / "speedup-check.json", doc)
    return doc


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenario", default="simulation-2")
    parser.add_argument("--drones", type=int, default=None, help="the first N drones (default: all)")
    parser.add_argument("--only", nargs="+", metavar="ID", help="these drones (ids)")
    parser.add_argument("--speedup", type=float, default=10.0)
    parser.add_argument("--out", type=Path, default=CALIBRATION)
    parser.add_argument("--merge", action="store_true",
                        help="keep the records of drones already in the JSON that this run does not fly")
    parser.add_argument("--speedup-check", metavar="ID", help="fly this drone at each of --speedups and compare")
    parser.add_argument("--speedups", default="1,10")
    parser.add_argument("--ground-amsl", type=float, default=GROUND_AMSL_M)
    parser.add_argument("--refresh", action="store_true",
                        help="fly nothing: recompute the derived figures of the scenario's JSON and the README")
    args = parser.parse_args(argv)
    if args.refresh:
        path = args.out / f"arducopter-{args.scenario}.json"
        doc = refresh(path)
        write_readme(args.out)
        print(json.dumps({"scenario": args.scenario, "json": str(path), **{k: v for k, v in doc["summary"].items()
                                                                            if k != "timing_model"}}))
        return 0
    problem = BUILD_HINT if binary() is None else namespace_problem()
    if problem is not None:
        if binary() is not None:
            problem = f"the SITL runs in a network namespace of its own: {problem}"
        print(f"fly_sitl: {problem}", file=sys.stderr)
        print(json.dumps({"scenario": args.scenario, "error": problem}))
        return 2
    args.out.mkdir(parents=True, exist_ok=True)

    def log(text: str) -> None:
        print(text, flush=True)

    began = time.monotonic()
    if args.speedup_check:
        doc = speedup_check(args.scenario, args.speedup_check, [float(s) for s in args.speedups.split(",")],
                            args.out, log)
        write_readme(args.out)
        print(json.dumps({k: doc[k] for k in ("scenario", "drone", "speedups", "max_abs_difference_s",
                                               "total_difference_s")}
                         | {"statuses": [r["status"] for r in doc["runs"]],
                            "wall_s": round(time.monotonic() - began, 1)}))
        return 0 if all(r["status"] == "ok" for r in doc["runs"]) else 1
    flights, errors = plan_flights(args.scenario, args.only, args.drones, args.ground_amsl)
    log(f"{args.scenario}: {len(flights)} drones to fly at speedup {args.speedup:g}"
        + (f", {len(errors)} without a plan" if errors else ""))
    path = args.out / f"arducopter-{args.scenario}.json"
    previous = []
    if args.merge and path.exists():
        previous = json.loads(path.read_text()).get("drones", [])
    records: list[dict] = []
    for flight in flights:
        records.append(fly(flight, speedup=args.speedup, log=log))
        merged = _merge(previous, records)
        write_json(path, document(args.scenario, merged, args.speedup, errors, time.monotonic() - began))
    write_readme(args.out)
    doc = json.loads(path.read_text()) if path.exists() else document(args.scenario, [], args.speedup, errors, 0)
    print(json.dumps({"scenario": args.scenario, "json": str(path.relative_to(ROOT) if path.is_relative_to(ROOT) else path),
                      **doc["summary"], "wall_s": round(time.monotonic() - began, 1)}))
    return 0 if doc["summary"]["failed"] == 0 else 1


def refresh(path: Path) -> dict:
    """Recompute what is derived from the flights recorded in ``path`` (phases, summary, timing
    model) with this version of the script, keeping when and how they were flown."""
    doc = json.loads(path.read_text())
    for r in doc["drones"]:
        if r.get("reached") and r.get("flown_s") is not None:
            r["phases_s"] = _phases(r["reached"], r["flown_s"], r["plan"]["duration_s"]["modal"])
    new = document(doc["scenario"], doc["drones"], doc["produced"]["speedup"], doc.get("not_planned", {}),
                   doc["produced"]["wall_s"])
    new["produced"] = doc["produced"]
    write_json(path, new)
    return new


def _merge(previous: Sequence[dict], records: Sequence[dict]) -> list[dict]:
    flown = {r["id"] for r in records}
    return [r for r in previous if r["id"] not in flown] + list(records)


if __name__ == "__main__":
    sys.exit(main())
