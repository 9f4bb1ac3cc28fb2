"""``zsp upload``: send every drone of a scenario its mission over MAVLink, concurrently, verified.

``zsp upload SCENARIO --route R [--link DRONE=URL ...] [--signing-key K]`` plans the
scenario, builds each drone's mission for the autopilot its HEARTBEAT announces and
sends the whole fleet its missions concurrently, verifying each by download, then
switches each uploaded fence on through the autopilot's fence parameters (set and read
back; ``--no-fence-params`` skips it, docs/parameters.md lists them); the closing table
has a row per drone (then a table of the flights the missions will fly: aircraft, ETA,
energy, battery necessity) and the exit code is 1 when any drone failed.
A drone's link comes from ``--link`` or else from the scenario's ``link`` field.
Before anything is uploaded each vehicle's home and position are read and compared with its mission's
takeoff point (:mod:`gateway.home`): one further away than ``--allow-home-offset`` (default
:func:`zsp.jobs.home_offset_m`), or with no home, is refused with one line saying how far and how to
override; the others go on.
An upload that fails part way leaves each vehicle with its previous mission (restored
on ArduPilot, whose uploads are not atomic) unless ``--keep-partial``; the table's
``holds`` column says which mission each vehicle holds (new, previous, none, partial).
``--deconflict`` uploads the deconflicted plan instead (:mod:`zsp.deconfliction`): each drone's route,
its mission waiting for its departure (``--start`` or ``deconfliction.start_time`` + its departure; an
ArduPilot's first ``NAV_DELAY`` items, :mod:`missions.start`); with ``--start-missions`` the command
also starts each mission at its departure (:mod:`gateway.start`: ArduPilot armed and started ahead,
PX4 sent ``MISSION_START`` at the time) and returns after the last one left.
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass, field
from datetime import datetime, timedelta, timezone

from rich.table import Table

from gateway.errors import GatewayInputError
from gateway.fleet import DroneReport, FleetProgress, Target, check_targets, report_table, upload_fleet
from gateway.home import HomeCheck, HomeResult
from gateway.link import resolve_url
from gateway.params import ParamTiming
from gateway.protocol import Timing
from gateway.recovery import Recovery
from gateway.signing import Signing
from missions.start import START_HORIZON_S, waits_in_mission
from zsp import console
from zsp.commands._vehicle import signing, timing
from zsp.deconfliction import (
    check_lands, deconflict_scenario, given_routes, independent, plan_start, planned_holds, start_timing,
)
from zsp.jobs import home_offset_m, mission_builder, plan_routes
from zsp.scenario import Scenario, load_scenario


@dataclass(frozen=True)
class Prepared:
    """A fleet ready to upload: its targets, the drones not planned, and with ``--deconflict`` the plan's
    start and placements (what ``zsp fly`` watches the flights against)."""

    scenario: Scenario
    targets: list[Target]
    routes: dict
    departures: dict
    unplanned: list
    start: datetime | None = None
    placements: dict = field(default_factory=dict)
    airspace: object = None                  # the deconflicted plan's (its footprints' pieces), for re-planning


def run(args: argparse.Namespace) -> int:
    prepared = prepare(args)
    reports = upload(prepared, args)
    report_tables(prepared, reports, args)
    return console.exit_code(len(prepared.unplanned) + sum(not r.ok for r in reports))


def prepare(args: argparse.Namespace) -> Prepared:
    """Read and check the command line, plan (and deconflict) the scenario, and build each drone's target;
    bad input raises before anything is sent."""
    scenario = load_scenario(args.scenario)
    drones = {d.id: d for d in scenario.drones}
    links = dict(args.link)
    if len(links) < len(args.link):
        twice = next(d for i, (d, _) in enumerate(args.link) if d in dict(args.link[:i]))
        raise GatewayInputError(f"--link: drone {twice!r} is given two links")
    for drone_id in [*links, *(args.drone or ())]:
        if drone_id not in drones:
            raise GatewayInputError(f"drone {drone_id!r} is not in scenario {scenario.name or args.scenario!r} "
                                    f"(drones: {', '.join(drones)})")
    order = list(dict.fromkeys(args.drone)) if args.drone else list(drones)
    url = {d: links.get(d) or scenario.vehicle(d).link for d in order}
    missing = [d for d in order if not url[d]]
    if missing:
        raise GatewayInputError(f"no link for drone{'s' if len(missing) > 1 else ''} {', '.join(missing)}: "
                                f"give --link DRONE=URL or a link in the scenario")
    planning_only = [d for d in order if scenario.vehicle(d).system_id is None]
    if planning_only:
        raise GatewayInputError(f"drone{'s' if len(planning_only) > 1 else ''} {', '.join(planning_only[:10])}"
                                f"{' ...' if len(planning_only) > 10 else ''}: no system_id in the scenario (a "
                                "planning-only flight); give each drone to upload its MAVLink system id 1..255")
    for drone_id in order:  # every URL checked before the planning, which takes its time
        resolve_url(url[drone_id])
    signing(args), timing(args)                            # a bad key or timing fails before the planning
    if (args.start is not None or args.start_missions) and not args.deconflict:
        raise GatewayInputError("--start and --start-missions need --deconflict (the departures are the plan's)")
    if args.start_missions and args.backend != "native":
        raise GatewayInputError("--start-missions: the mavsdk backend does not start missions; use --backend native")
    departures, holds, start, placements, airspace = {}, {}, None, {}, None
    if args.deconflict:
        routes, departures, holds, start, placements, airspace = _deconflicted(scenario, order, args)
    else:
        routes = {r.drone.id: r for r in plan_routes(scenario, args.route, end=args.end)}
    targets = [Target(d, url[d], scenario.vehicle(d).system_id,
                      builder(scenario, args, drones[d], routes[d].route, departures.get(d), holds.get(d),
                              back=None if args.deconflict else routes[d].plan.back),
                      departure=departures.get(d) if args.start_missions else None)
               for d in order if routes[d].route is not None]
    unplanned = [routes[d] for d in order if routes[d].route is None]
    check_targets(targets)
    return Prepared(scenario, targets, routes, departures, unplanned, start, placements, airspace)


def builder(scenario: Scenario, args: argparse.Namespace, drone, route, departure: datetime | None, holds, *,
            back=None):
    """A drone's mission builder (:func:`zsp.jobs.mission_builder`) with the command line's mission options."""
    return mission_builder(scenario, drone, route, end=args.end, back=back,
                           fence_altitude_margin_m=args.fence_altitude_margin, departure=departure, holds_s=holds)


def upload(prepared: Prepared, args: argparse.Namespace, **more) -> list[DroneReport]:
    """Upload (verify, start) every target as the options say, with a progress bar; ``more`` goes to the
    fleet upload (``zsp fly``'s watch)."""
    scenario, targets = prepared.scenario, prepared.targets
    signing_, timing_ = signing(args), timing(args)
    backend = _backend(args.backend, timing_, signing_)
    home_check = HomeCheck(home_offset_m(scenario, args.allow_home_offset))
    options = dict(enable_fence=args.fence_params, home_check=home_check)
    if backend is upload_fleet:  # MAVSDK's parameter protocol keeps its own timing, and starts nothing
        options["param_timing"] = ParamTiming(reply=timing_.reply, retries=timing_.retries)
        options["start_timing"] = start_timing(scenario)
    with FleetProgress(targets) as progress:
        return backend(targets, timing=timing_, signing=signing_, check=args.verify,
                       discovery_timeout=args.discovery_timeout, on_change=progress.update,
                       recovery=Recovery(keep_partial=args.keep_partial, restarts=args.restarts), **options, **more)


def report_tables(prepared: Prepared, reports: list[DroneReport], args: argparse.Namespace) -> None:
    """The closing tables of an upload, and a line per drone not uploaded (named after ``args.command``)."""
    console.print_table(report_table(reports))
    if args.deconflict:
        console.print_table(_departure_table(prepared.targets, prepared.departures, reports))
    else:
        console.print_table(_flight_table(prepared.scenario, [prepared.routes[t.drone] for t in prepared.targets]))
    for routed in prepared.unplanned:
        print(f"zsp {args.command}: drone {routed.drone.id!r} not uploaded: {routed.error}", file=sys.stderr)
    for report in reports:
        if isinstance(report.result, HomeResult):
            print(f"zsp {args.command}: {_not_at_takeoff(report)}", file=sys.stderr)


def _not_at_takeoff(report: DroneReport) -> str:
    """One line for a drone refused by its home check: how far it stands, the limit, how to go on."""
    home = report.home
    if home.result is HomeResult.NO_HOME:
        return (f"drone {report.drone!r} not uploaded: it told no home position (no GPS fix yet?), so where it "
                "stands cannot be checked; upload again once it has one")
    return (f"drone {report.drone!r} not uploaded: it stands {home.offset_m:.1f} m from its mission's takeoff point, "
            f"more than the {home.limit_m:g} m allowed; put it there, or give --allow-home-offset "
            f"{math.ceil(home.offset_m)} to upload anyway")


def _deconflicted(scenario, order, args) -> tuple[dict, dict, dict, datetime, dict, object]:
    """Each drone's deconflicted route (a refused one with its reason), its departure as a UTC time, its
    planned hovers, the plan's start, the placements and the airspace they were placed in; a departure already past is refused before
    anything is sent (its mission would wait a day). ``args.independent`` (``zsp fly`` without
    ``--deconflict``): each drone on its first candidate at its requested time instead."""
    start = plan_start(scenario, args.start)              # a bad --start fails before the deconfliction
    check_lands(scenario, args.end)
    result, airspace = deconflict_scenario(scenario)
    if getattr(args, "independent", False):
        result = independent(result, airspace)
    placements = {p.request.id: p for p in result.placements}
    given = given_routes(scenario, result)
    routes = {d: given[d] for d in order}
    departures = {d: start + timedelta(seconds=placements[d].departure_s) for d in order if routes[d].route is not None}
    now = datetime.now(timezone.utc)
    past = [d for d, when in departures.items() if when <= now]
    if past:
        raise GatewayInputError(f"drone{'s' if len(past) > 1 else ''} {', '.join(past[:10])}: the departure is past "
                                f"(departure 0 is {start.isoformat()}); give a later --start")
    far = [d for d, when in departures.items() if (when - now).total_seconds() > START_HORIZON_S]
    if far:
        first = departures[far[0]]
        raise GatewayInputError(f"drone{'s' if len(far) > 1 else ''} {', '.join(far[:10])}: the departure "
                                f"{first:%Y-%m-%d %H:%M:%S} UTC is more than {START_HORIZON_S / 3600:g} h ahead, beyond "
                                "what a mission's start item holds (an ArduPilot NAV_DELAY is a time of day); "
                                "upload it on the day")
    return routes, departures, planned_holds(result, start), start, placements, airspace


def _departure_table(targets, departures, reports) -> Table:
    """The deconflicted drones' departures (date and time) and how each started, or what starts it."""
    table = Table(title="departures", title_justify="left")
    for name in ("drone", "departure UTC", "start", "late"):
        table.add_column(name, overflow="fold")
    for target, report in zip(targets, reports):
        start = report.start
        state = _not_started(report) if start is None else start.result.value + \
            {True: "; disarmed", False: "; may still be armed", None: ""}[start.disarmed]
        late = "-" if start is None or start.late_s is None else f"{start.late_s:+.3f} s"
        table.add_row(target.drone, f"{departures[target.drone]:%Y-%m-%d %H:%M:%S.%f}"[:-3], state, late)
    return table


def _not_started(report) -> str:
    """What holds a mission uploaded without ``--start-missions`` until its departure, said plainly."""
    if not report.ok or report.flavour is None:
        return "not started (not uploaded)"
    if waits_in_mission(report.flavour):
        return "not started: its first NAV_DELAY holds it until the departure"
    return ("not started, and nothing holds it: it leaves as soon as anyone starts it (no delay item on "
            f"{report.flavour.value}); start it at the departure (--start-missions)")


def _flight_table(scenario, routed) -> Table:
    """What the uploaded missions will fly: each drone's aircraft, ETA, energy and battery necessity."""
    table = Table(title="planned flights", title_justify="left")
    for name in ("drone", "aircraft", "usable Wh", "ETA", "energy Wh", "Nec(E ≤ C)"):
        table.add_column(name, overflow="fold")
    for r in routed:
        aircraft = scenario.aircraft_of(r.drone)
        table.add_row(r.drone.id, aircraft.name, f"{aircraft.usable_wh:.1f}", *console.flight_cells(r.route.flight))
    return table


def _backend(name: str, timing: Timing, signing: Signing | None):
    if name == "mavsdk":
        try:
            from mavsdk import LogLevel, log_subscribe
        except ModuleNotFoundError as exc:
            raise GatewayInputError("--backend mavsdk needs the mavsdk package: "
                                    "pip install 'zsp-gateway[mavsdk]'") from exc

        from gateway.mavsdk_backend import check_options, upload_fleet as mavsdk_upload_fleet

        check_options(timing, signing)

        def to_stderr(level, message, file, line) -> bool:  # keep stdout for the table
            if level >= LogLevel.WARN:
                print(f"mavsdk: {message}", file=sys.stderr)
            return True

        log_subscribe(to_stderr)
        return mavsdk_upload_fleet
    return upload_fleet


