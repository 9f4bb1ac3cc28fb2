"""The flying job: each uploaded, started drone watched against its 4-D plan until it lands, and the record.

:func:`watch_flights` is what ``zsp fly`` hands :func:`gateway.fleet.upload_fleet` as ``then``: beside a
drone's start, from before it arms (:mod:`gateway.beside`: the takeoff watched from its first instant), and
on until it has landed, its job runs, on the same link, a :class:`gateway.watch.Watch` of its flight against its :func:`missions.plan4d.planned_flight` (its placement in the plan and the
mission as uploaded to its autopilot, whose item seqs its reports name). :func:`conformance_report` and :func:`conformance_table` are the
record of the fleet once flown.

With a :class:`zsp.replanning.Replanning` every transition also goes to it: a drone that falls out
has the fleet re-planned (its reservations replaced by what it will now fly, the flights not yet left
that would meet it re-timed); a re-timed drone is watched against its new placement, read from
``placements`` when its new start begins.

A drone whose mission holds until a time mid-flight (``deconfliction.resync``) and that reaches such a sync
after its time is released to its next waypoint (:class:`gateway.release.Release`), one line per release.
"""

from __future__ import annotations

from datetime import datetime
from typing import TYPE_CHECKING, Callable

from rich.table import Table

from gateway.fleet import Target
from gateway.release import Released, syncs_of
from gateway.response import Policy
from gateway.watch import FleetWatch, Watch
from missions.conformance import Transition
from missions.items import Flavour
from missions.plan4d import planned_flight
from sitl_stubs.battery import BatterySpec
from zsp.deconfliction import departure_times, planned_holds
from zsp.jobs import mission_builder
from zsp.scenario import Scenario

if TYPE_CHECKING:
    from planner.deconflict import Placement
    from planner.flight.aircraft import Aircraft

__all__ = ["flight_targets", "planned_battery", "watch_flights", "conformance_report", "conformance_table", "transition_line",
           "release_line"]


def flight_targets(scenario: Scenario, result, start: datetime, vehicles: dict[str, tuple[str, int]],
                   flavours: dict[str, Flavour]) -> list[Target]:
    """The upload targets of the placed flights of ``result`` (a deconfliction of ``scenario``) that
    ``vehicles`` names (drone id → its vehicle's link URL and system id), in that order: each its mission,
    with its planned hovers, leaving at its departure after ``start`` (its ``flavours`` entry says whether
    the mission waits for it itself), and started then."""
    departures, _ = departure_times(result, start, flavours)
    holds = planned_holds(result, start)
    drones = {d.id: d for d in scenario.drones}
    placed = {p.request.id: p for p in result.placed}
    return [Target(drone, url, system,
                   mission_builder(scenario, drones[drone], placed[drone].chosen.route, departure=departures[drone],
                                   holds_s=holds.get(drone)),
                   departure=departures[drone])
            for drone, (url, system) in vehicles.items()]


def planned_battery(placement: Placement, aircraft: Aircraft) -> BatterySpec:
    """A simulated vehicle's pack for a placed flight: the aircraft's, drawn at the plan's modal energy over its
    modal flight time, so that the battery rule sees a pack drained as planned."""
    times = placement.times()
    modal_s = times[-1][1].modal - times[0][0].modal
    _, low, high, _ = placement.energy_wh.corners
    return BatterySpec(aircraft.battery_wh, (low + high) / 2 * 3600 / modal_s)


def watch_flights(scenario: Scenario, start: datetime, placements: dict, fleet: FleetWatch, *, policy: Policy,
                  rate_hz: float, until_utc: float | None = None,
                  on_transition: Callable[[str, Transition], None] | None = None,
                  replanning: Callable[[str, Transition], None] | None = None,
                  on_release: Callable[[str, Released], None] | None = None):
    """``then(target, info, report, utc_offset_s)`` for :func:`gateway.fleet.upload_fleet`: the watch of
    each started drone (module docstring), ending at ``until_utc`` (UTC s) at the latest; every transition
    goes to ``on_transition``, then to ``replanning``; every release from a sync to ``on_release``."""
    settings = scenario.deconfliction.settings
    amsl = scenario.network.altitude_reference == "amsl"
    drones = {d.id: d for d in scenario.drones}
    told = [f for f in (on_transition, replanning) if f is not None]

    def transition(drone: str, move: Transition) -> None:
        for callback in told:
            callback(drone, move)

    def then(target: Target, info, report, utc_offset_s: float):
        # the mission the vehicle holds, whose seqs its reports name: one written for its clock may have one
        # more NAV_DELAY than the target's, every later item numbered one on (gateway.fleet.DroneReport.mission)
        mission = report.mission
        plan = planned_flight(placements[target.drone], start, mission,
                              horizontal_m=settings.separation.horizontal_m, vertical_m=settings.separation.vertical_m,
                              level=settings.conflict_possibility, home_altitude_m=mission.home.alt if amsl else 0.0,
                              battery_wh=scenario.aircraft_of(drones[target.drone]).battery_wh)
        syncs = syncs_of(mission, target.departure) if target.departure is not None else ()
        yield Watch(plan, info.address, info.flavour, policy, utc_offset_s=utc_offset_s, rate_hz=rate_hz,
                    until=None if until_utc is None else until_utc - utc_offset_s, fleet=fleet,
                    on_transition=transition if told else None, syncs=syncs, on_release=on_release,
                    mission=mission)
    return then


def transition_line(drone: str, move: Transition) -> str:
    """One line for a state change: ``drone-003 12:00:41.2 conforming -> nonconforming: late: ...``."""
    when = datetime.fromtimestamp(move.t).astimezone().strftime("%H:%M:%S.%f")[:-5]
    return f"{drone} {when} {move.old.value} -> {move.new.value}: {move.cause}"


def release_line(drone: str, released: Released) -> str:
    """One line for a release: ``drone-003 12:00:41.2 released from sync 1: late by 3.4 s``."""
    when = datetime.fromtimestamp(released.confirmed_utc or released.commanded_utc).astimezone()
    return f"{drone} {when.strftime('%H:%M:%S.%f')[:-5]} {released.line()}"


def conformance_report(fleet: FleetWatch, now: float, *, scenario: str, policy: Policy) -> dict:
    """The fleet's conformance record (JSON-ready): per drone its time in each state, excursions, lateness
    per leg, transitions and response."""
    return {"scenario": scenario, "policy": policy.value,
            "drones": [watch.report(now) for watch in fleet.watches.values()]}


def conformance_table(report: dict) -> Table:
    """The closing table: per drone its state, conforming share, excursions, worst lateness and response."""
    table = Table(title="conformance", title_justify="left")
    for name in ("drone", "state", "conforming", "excursions", "late (s)", "response"):
        table.add_column(name, overflow="fold")
    for drone in report["drones"]:
        share = drone["conforming_share"]
        lateness = [leg["lateness_s"] for leg in drone["legs"] if leg["lateness_s"] is not None]
        response = drone["response"]
        table.add_row(drone["drone"], drone["state"], "-" if share is None else f"{100 * share:.1f} %",
                      str(len(drone["excursions"])), f"{max(lateness):+.1f}" if lateness else "-",
                      "-" if response is None else f"{response['policy']}: {response['result']}")
    return table
