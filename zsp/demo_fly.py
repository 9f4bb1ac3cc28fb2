"""The flying part of ``zsp demo``: the deconflicted flights flown on simulated vehicles and watched.

The flights of the deconflicted plan that leave in its first :data:`WINDOW_S` seconds are
flown again from the start, on fresh simulated vehicles (:class:`sitl_stubs.peer.Peer`, one per flavour, every
flight its own system id, in this process, over loopback UDP) whose clocks run ``speedup`` times as
fast as the wall's: their boot clock and their UTC clock (the simulated GPS time) alike, and the
gateway's clocks with them (one :class:`sitl_stubs.clock.VehicleClock`, ``clock``, and ``utc`` on it), so
that the vehicles' UTC agrees with the gateway's to the millisecond, far inside the start's 5 s clock check
(:class:`gateway.start.StartTiming`).
Each flight is uploaded, started at its departure and watched against its 4-D plan until it has landed
and disarmed, by ``zsp fly``'s own code (:func:`zsp.flying.watch_flights`, the scenario's monitor
section: its rate and response); every state change is a line on stderr as it happens. The live map
(:func:`zsp.live.serve_fleet`) is served on a free port of 127.0.0.1 meanwhile, its address a line
on stderr (nothing waits for a browser). Written to ``DIR/deconfliction/flown/``: a tlog per vehicle
and ``conformance.json`` (as ``zsp fly`` writes them).

ArduPilot and PX4 flights alike: each plan times its firmware flying the aircraft type's climb, descent
and landing rates (:mod:`planner.flight.flown`, :mod:`planner.flight.flown_px4`), which the upload sets on
each vehicle and reads back (``Mission.parameters``, :func:`planner.flight.vehicle.vehicle_parameters`)
before it starts, and the simulated vehicle flies with what its table holds.

The simulated vehicles, the gateway and its monitor share this process, whose every thread a full pass of
Python's garbage collector stops: over what the planning and deconfliction left (a few hundred thousand
objects) such a pass took 150-180 ms, 1.5-1.8 s of the vehicles' clock at 10x in which none of them
streamed a position (a "no position" excursion on every flight then in the air). So the objects made before
the flights are frozen (:func:`gc.freeze`, CPython's permanent generation) while they fly, and the passes
walk only what the flights make.

Each vehicle draws from its pack what its plan says: the plan's modal energy over its modal flight
time (:func:`zsp.flying.planned_battery`), so that the battery rule sees a pack drained as planned.
"""

from __future__ import annotations

import gc
import json
import math
import sys
import time
from collections.abc import Callable
from contextlib import ExitStack
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path

from rich.console import Console

from gateway.fleet import DroneReport, FleetProgress, upload_fleet
from gateway.home import HomeCheck
from gateway.tlog import Tlogs
from gateway.watch import FleetWatch
from missions._files import write_atomically
from sitl_stubs.clock import VehicleClock
from sitl_stubs.peer import Peer
from zsp.deconfliction import start_timing
from zsp.demo_deconflict import FOLDER, DemandDemo
from zsp.flying import conformance_report, flight_targets, planned_battery, transition_line, watch_flights
from zsp.jobs import home_offset_m
from zsp.live import serve_fleet
from zsp.options import DEMO_SPEEDUP


__all__ = ["WINDOW_S", "FlownDemo", "fly_deconflicted", "summary_line"]

#: The flights flown: those that leave in this many seconds of the plan's time 0 (the rest would stretch
#: the demo by the plan's longest delays, a quarter of an hour of vehicle time).
WINDOW_S = 300.0
#: Vehicle seconds from the upload to the plan's time 0 (the uploads, verifies and starts come first).
LEAD_S = 40.0
#: Vehicle seconds the watch may go on past the plan's latest touchdown before it gives up.
OVERRUN_S = 120.0
FLOWN = "flown"


@dataclass(frozen=True)
class FlownDemo:
    """What the flying part did: the flights flown, their upload reports, the conformance report, the
    live map's address (None: not served) and the wall time."""

    flown: tuple[str, ...]
    left_out: int
    reports: tuple[DroneReport, ...]
    report: dict
    url: str | None
    wall_s: float
    speedup: float

    @property
    def failed(self) -> int:
        """Flights not uploaded or started, and flights that fell out of conformance."""
        fell_out = sum(any(t["to"] in ("nonconforming", "contingent") for t in d["transitions"])
                       for d in self.report["drones"])
        return sum(not r.ok for r in self.reports) + fell_out


def fly_deconflicted(dc: DemandDemo, out: Path, console: Console, *, speedup: float = DEMO_SPEEDUP,
                     window_s: float = WINDOW_S, live_map: bool = True,
                     say: Callable[[str], None] = lambda line: print(line, file=sys.stderr)) -> FlownDemo:
    """Fly and watch the flights of ``dc`` that leave in ``window_s`` (module docstring); ``say`` gets the
    live map's address and every state change, ``console`` the upload's progress."""
    began = time.monotonic()
    scenario = dc.scenario
    placements = {p.request.id: p for p in dc.result.placed}
    flights = [f for f in dc.flights if f.mission is not None and placements[f.id].departure_s <= window_s]
    drones = {d.id: d for d in scenario.drones}
    folder = out / FOLDER / FLOWN
    folder.mkdir(parents=True, exist_ok=True)
    by_flavour: dict = {}
    for f in flights:
        by_flavour.setdefault(f.flavour, []).append(f)
    with ExitStack() as stack:
        gc.freeze()                    # what the demo made so far out of the collector's full passes (module docstring)
        stack.callback(gc.unfreeze)
        clock = VehicleClock(speedup) if speedup != 1 else time.monotonic     # every peer's, and the ground's
        peers = {flavour: stack.enter_context(Peer(
            flavour.value, system_id=tuple(f.system_id for f in group), speedup=speedup, clock=clock,
            home={f.system_id: f.mission.home for f in group},
            battery={f.system_id: planned_battery(placements[f.id], scenario.aircraft_of(drones[f.id])) for f in group}))
            for flavour, group in by_flavour.items()}
        offset = time.time() - time.monotonic()
        utc = lambda: clock() + offset  # noqa: E731  (the vehicles' UTC: their clock, sped up as theirs)
        start = datetime.fromtimestamp(math.ceil(utc() + LEAD_S), timezone.utc)
        targets = flight_targets(scenario, dc.result, start, {f.id: (peers[f.flavour].url, f.system_id) for f in flights},
                                 {f.id: f.flavour for f in flights})
        latest = max((placements[f.id].times()[-1][1].upper for f in flights), default=0.0)
        fleet = FleetWatch()
        monitor = scenario.monitor
        then = watch_flights(scenario, start, placements, fleet, policy=monitor.response, rate_hz=monitor.rate_hz,
                             until_utc=start.timestamp() + latest + OVERRUN_S,
                             on_transition=lambda drone, move: say(transition_line(drone, move)))
        url = None
        if live_map:
            url = stack.enter_context(serve_fleet(scenario, fleet)).url
            say(f"live map: {url} (the flights at {speedup:g}x)")
        tlogs = Tlogs(folder, {f.system_id: f.id for f in flights}, clock=utc)
        stack.callback(tlogs.close)
        with FleetProgress(targets, console=console) as progress:
            reports = upload_fleet(targets, clock=clock, utc=utc, speedup=speedup, then=then,
                                   start_timing=start_timing(scenario),
                                   home_check=HomeCheck(home_offset_m(scenario)), on_change=progress.update,
                                   on_link=lambda link: setattr(link, "tap", tlogs))
        report = conformance_report(fleet, clock(), scenario=scenario.name, policy=monitor.response)
    report = {**report, "speedup": speedup, "window_s": window_s}
    write_atomically(folder / "conformance.json", json.dumps(report, indent=1) + "\n")
    return FlownDemo(tuple(f.id for f in flights), len(dc.flights) - len(flights), tuple(reports), report, url,
                     time.monotonic() - began, speedup)


def summary_line(flown: FlownDemo) -> str:
    """How many flights flew, which were left out, at what speed-up, in what wall time."""
    ended = sum(d["state"] == "ended" for d in flown.report["drones"])
    return (f"{len(flown.flown)} deconflicted flights flown (those leaving in the plan's first "
            f"{flown.report['window_s'] / 60:g} min; {flown.left_out} later ones not flown) at {flown.speedup:g}x "
            f"on simulated vehicles and watched: {ended} landed and disarmed, "
            f"{flown.failed} out of conformance or not started, in {flown.wall_s:.1f} s")
