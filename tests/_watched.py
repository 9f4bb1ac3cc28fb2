"""A deconflicted fleet flown on simulated vehicles over loopback UDP and watched, at a speed-up.

:func:`fly_watched` plans a small grid scenario, uploads and starts every drone with the gateway, and
watches each flight (:func:`zsp.flying.watch_flights`) until it has landed and disarmed; the vehicles
are one :class:`~sitl_stubs.peer.Peer` (one socket, a fault script per vehicle) whose clock runs
``SPEEDUP`` times as fast, the ground's clocks with it. It returns what an oracle needs: the plans,
the report, every transition with the moment it was *detected* (UTC of the vehicles' clock), and the
tlogs read back with pymavlink.
"""

from __future__ import annotations

import math
import struct
import tempfile
import time
from contextlib import AbstractContextManager, nullcontext
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Callable

from pymavlink import mavutil

from _deconflict_fixtures import grid_data
from _flying import collector_spared
from _gateway_fixtures import takeoffs
from gateway.dialect import mavlink
from gateway.fleet import Verdict, upload_fleet
from gateway.response import Policy
from gateway.retime import Departures
from gateway.start import StartTiming
from gateway.tlog import Tlogs
from gateway.watch import FleetWatch
from sitl_stubs.battery import BatterySpec
from sitl_stubs.faults import NO_FAULTS, FaultScript
from sitl_stubs.launch import offset_clock
from sitl_stubs.peer import Peer
from zsp.deconfliction import deconflict_scenario
from zsp.flying import conformance_report, flight_targets, planned_battery, watch_flights
from zsp.jobs import mission_builder
from zsp.replanning import COMMIT_S, Replanning
from zsp.scenario import Scenario, load_scenario

SPEEDUP = 20.0
#: Vehicle seconds from the upload to the plan's time 0.
LEAD_S = 40.0
#: Two drones on parallel streets of a 3 x 3 grid (440 m between nodes), both ArduPilot.
DRONES = [{"id": "a", "system_id": 1, "origin": "0-0", "destination": "0-2", "flavour": "ardupilot"},
          {"id": "b", "system_id": 2, "origin": "2-0", "destination": "2-2", "flavour": "ardupilot",
           "departure_s": 5}]


def scenario_document(response: str = "alert", drones=DRONES, grid: tuple[int, int] = (3, 3), **deconfliction) -> dict:
    return {**grid_data(*grid, spacing_deg=0.004, beta=0.2, layers=(("low", 60.0),), drones=drones),
            "deconfliction": {"start_time": "2026-12-16T17:00:00Z", **deconfliction}, "monitor": {"response": response}}


@dataclass
class Flown:
    plans: dict
    report: dict
    detected: list = field(default_factory=list)          # (drone, transition, detected UTC)
    tlogs: dict = field(default_factory=dict)             # drone -> [(UTC s, pymavlink message)]
    modes: dict = field(default_factory=dict)             # system id -> the vehicle's custom mode at the end
    first_plan: dict = field(default_factory=dict)        # drone -> its placement as first planned
    replanning: Replanning | None = None
    reports: list = field(default_factory=list)
    released: list = field(default_factory=list)          # (drone, gateway.release.Released) as told

    def drone(self, name: str) -> dict:
        return next(d for d in self.report["drones"] if d["drone"] == name)

    def detections(self, name: str, state: str) -> list[tuple[float, float]]:
        """``(transition time, detected)`` of the drone's moves into ``state``."""
        return [(move.t, at) for drone, move, at in self.detected if drone == name and move.new.value == state]

    def messages(self, name: str, kind: str) -> list[tuple[float, object]]:
        return [(t, m) for t, m in self.tlogs[name] if m.get_type() == kind]

    def watched_before_arming(self, name: str, flavour: str) -> None:
        """The drone's watch ran before the ground sent the command that arms it (ArduPilot's
        ``COMPONENT_ARM_DISARM``, PX4's ``MISSION_START``): the conformance was evaluated by then, and the
        vehicle's positions reached the ground at the asked 5 Hz in the second before (one may be lost to a
        stall of this loaded machine: at a speed-up of 20 a tenth of a second of it is two of the vehicles')."""
        system = self.drone(name)["system_id"]
        arms = {"ardupilot": mavlink.MAV_CMD_COMPONENT_ARM_DISARM, "px4": mavlink.MAV_CMD_MISSION_START}[flavour]
        armed = next(t for t, m in self.messages(name, "COMMAND_LONG") if m.target_system == system
                     and m.command == arms)
        positions = [t for t, m in self.messages(name, "GLOBAL_POSITION_INT") if m.get_srcSystem() == system]
        assert sum(armed - 1.0 <= t < armed for t in positions) >= 4, (name, armed, positions[:10])
        assert self.drone(name)["watched_from_utc"] < armed


def planned_batteries(scenario: Scenario, placements: dict) -> dict[int, BatterySpec]:
    """Per system id, a pack of the drone's aircraft that draws its plan's modal energy over its modal time."""
    return {scenario.vehicle(d).system_id: planned_battery(placements[d.id], scenario.aircraft_of(d))
            for d in scenario.drones}


def fly_watched(faults: dict[int, FaultScript], *, response: str = "alert", enable_fence: bool = True,
                until_s: float = 400.0, drones=DRONES, replan: bool = False, flavour: str = "ardupilot",
                clock_off_s: float = 0.0, commit_s: float = COMMIT_S, grid: tuple[int, int] = (3, 3),
                on_fleet: Callable[[Scenario, FleetWatch], AbstractContextManager] | None = None,
                link_faults: FaultScript = NO_FAULTS, **deconfliction) -> Flown:
    """Fly ``drones`` (:data:`DRONES`) with ``faults`` per system id, answered by ``response`` (module
    docstring), re-planned when one falls out with ``replan`` (:class:`zsp.replanning.Replanning`), on
    vehicles of ``flavour``, on a ``grid`` of rows and columns; ``deconfliction`` adds to the scenario's fields. ``on_fleet(scenario, fleet)``
    is entered around the flight (e.g. the fleet's live map) and left after it; ``link_faults`` is the peer's
    link (every vehicle's messages both ways); the vehicles' UTC clocks are
    ``clock_off_s`` off the ground's; a re-plan takes flights leaving within ``commit_s`` as committed. A
    re-plan may keep a drone on the ground (``CANCELLED``); every other
    drone must have been uploaded and started."""
    document = scenario_document(response, drones, grid, **deconfliction)
    scenario = load_scenario(document)
    result, airspace = deconflict_scenario(scenario)
    placements = {p.request.id: p for p in result.placed}
    first_plan = dict(placements)
    systems = tuple(scenario.vehicle(d).system_id for d in scenario.drones)
    with collector_spared(), Peer(flavour, system_id=systems, home=takeoffs(document), speedup=SPEEDUP,
                                   battery=planned_batteries(scenario, placements), flight_faults=faults,
                                   faults=link_faults,
                                   rtc=offset_clock(clock_off_s)) as peer:
        offset = time.time() - time.monotonic()
        clock, utc = peer.now, lambda: peer.now() + offset
        start = datetime.fromtimestamp(math.ceil(utc() + LEAD_S), timezone.utc)
        drones = {d.id: d for d in scenario.drones}
        targets = flight_targets(scenario, result, start,
                                 {d.id: (peer.url, scenario.vehicle(d).system_id) for d in scenario.drones},
                                 {d.id: scenario.vehicle(d).flavour for d in scenario.drones})
        fleet, detected, departures, released = FleetWatch(), [], Departures(), []
        replanning = Replanning(placements, airspace, scenario.deconfliction.settings, scenario.network.layers, start,
                                fleet, departures, Policy(response),
                                lambda drone, p, when: mission_builder(scenario, drones[drone], p.chosen.route,
                                                                       departure=when, holds_s=p.hovers or None),
                                utc, commit_s=commit_s) if replan else None
        then = watch_flights(scenario, start, placements, fleet, policy=Policy(response), rate_hz=5.0,
                             until_utc=start.timestamp() + until_s,
                             on_transition=lambda drone, move: detected.append((drone, move, utc())),
                             replanning=replanning, on_release=lambda drone, r: released.append((drone, r)))
        with tempfile.TemporaryDirectory() as out:
            tlogs = Tlogs(out, {scenario.vehicle(d).system_id: d.id for d in scenario.drones}, clock=utc)
            with on_fleet(scenario, fleet) if on_fleet is not None else nullcontext():
                reports = upload_fleet(targets, clock=clock, utc=utc, speedup=SPEEDUP, enable_fence=enable_fence,
                                       start_timing=StartTiming(arm_lead_s=3.0), then=then,
                                       on_link=lambda link: setattr(link, "tap", tlogs), departures=departures)
            tlogs.close()
            assert all(r.ok or r.result is Verdict.CANCELLED for r in reports), [r.error for r in reports]
            report = conformance_report(fleet, clock(), scenario="grid", policy=Policy(response))
            logs = {d.id: read_tlog(tlogs.paths[scenario.vehicle(d).system_id]) for d in scenario.drones}
        modes = {system: peer.launch(system).mode for system in systems}
    plans = {drone: watch.plan for drone, watch in fleet.watches.items()}
    return Flown(plans, report, detected, logs, modes, first_plan, replanning, reports, released)


def read_tlog(path: Path) -> list[tuple[float, object]]:
    """Every message of a tlog with its time, read by pymavlink (its own stamps checked against ours)."""
    log = mavutil.mavlink_connection(str(path), dialect="ardupilotmega")
    out = []
    raw = path.read_bytes()
    first = struct.unpack(">Q", raw[:8])[0] / 1e6 if raw else None
    while (m := log.recv_match()) is not None:
        out.append((m._timestamp, m))
    log.close()
    assert not out or abs(out[0][0] - first) < 1e-3
    return out
