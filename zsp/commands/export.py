"""``zsp export``: plan a scenario and write one mission file per drone.

``zsp export SCENARIO --format plan|wpl|geojson --route dijkstra|pareto[:k]|crisp --out DIR``
builds each drone's mission from the chosen route (:mod:`zsp.jobs`: the scenario's mission
settings and the drone's flavour) and writes ``DIR/<drone id>.plan``, ``.waypoints`` (with the
fence beside it in ``<drone id>.fence.waypoints``) or ``.geojson``. Every mission is built and
checked first; the files are then written as one set (:mod:`zsp.export_set`): aside, moved into
place together, with a manifest, so that the files an earlier export of the same scenario and
format wrote and this one does not (a drone that now fails) are removed, and no other file is
touched. A drone that cannot be planned, or has no route of the chosen kind, is reported on
stderr and the others are still written; the exit code is then 1. ``--drone ID`` exports only
those drones and replaces only their files (the 4-D plans still deconflict the whole fleet, as ``zsp
upload`` does).
``--deconflict`` exports the strategic deconfliction's plan instead (:mod:`zsp.deconfliction`):
each drone's mission on the route it was given, with its departure time in the table, and with
``geojson`` also ``DIR/fleet-times.geojson`` (every leg with its times). ``--format intents`` (ASTM
F3548-21 operational intents, ``DIR/<drone id>.intent.json``) and ``--format bluesky`` (one
``DIR/fleet.scn``) are 4-D plans: with ``--deconflict`` the deconflicted one, without it the drones'
independent plans (first route, requested time), so the two can be compared.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from functools import partial
from pathlib import Path

from rich.table import Table

from missions.bluesky import write_bluesky
from missions.errors import MissionFileError
from missions.heights import intent_heights
from missions.intents import OiMaxVertices, operational_intents, write_intents
from missions.timed_geojson import write_timed_geojson
from missions.wpl import FENCE_SUFFIX, write_wpl_fence
from zsp import console
from zsp.deconfliction import (
    check_lands, deconflict_scenario, departure_times, given_routes, independent, plan_start, planned_holds,
)
from zsp.export_set import ExportSet
from zsp.errors import AppInputError
from zsp.jobs import FORMATS, build_missions, plan_routes
from zsp.options import PLAN_FORMATS
from zsp.scenario import load_scenario

__all__ = ["run", "FORMATS"]

WPL_NOT_ARDUPILOT = ("a WPL file's row 0 is home, but MAVSDK's importer for a non-ArduPilot vehicle keeps "
                     "it as a first waypoint at that AMSL altitude; prefer --format plan for PX4")


def _export_plan(scenario, chosen: set[str], args: argparse.Namespace) -> int:
    """The 4-D exports: intents, bluesky, and the missions of the deconflicted routes, of the
    ``chosen`` drones; the whole fleet is deconflicted, as ``zsp upload`` does, so that a drone
    gets the same plan whichever others are exported with it."""
    fleet_format = args.format in PLAN_FORMATS
    timed = args.start is not None or scenario.deconfliction.start_time is not None
    start = plan_start(scenario, args.start) if fleet_format or args.format == "geojson" or timed else None
    try:
        heights = intent_heights(scenario.network) if args.format == "intents" else None   # refused before any work
    except MissionFileError as exc:
        raise AppInputError(f"{args.scenario}: {exc}") from None
    if not fleet_format:
        check_lands(scenario, args.end)                    # the deconflicted missions land
    result, airspace = deconflict_scenario(scenario)
    if not args.deconflict:
        result = independent(result, airspace)
    whole = result                                         # every drone's volumes, which an intent's joins keep out of
    result = replace(result, placements=tuple(p for p in result.placements if p.request.id in chosen))
    args.out.mkdir(parents=True, exist_ok=True)
    for placement in result.placements:
        if placement.error is not None:
            print(f"zsp export: drone {placement.request.id!r}: {placement.error}", file=sys.stderr)
    failed = sum(p.error is not None for p in result.placements)
    vertices = None
    if args.format == "intents":
        refused: dict[str, str] = {}
        intents = operational_intents(whole, start, heights=heights, refused=refused, drones=chosen)
        for why in refused.values():
            print(f"zsp export: {why}; its intent is not written", file=sys.stderr)
        failed += len(refused)
        paths = write_intents(intents, args.out)
        vertices = max((intent["vertices"] for intent in intents.values()), default=0)
    elif args.format == "bluesky":
        paths = [write_bluesky(result, args.out / "fleet.scn")]
    else:
        given = given_routes(scenario, result)
        routes = [given[p.request.id] for p in result.placed]
        departures = {p.request.id: p.departure_s for p in result.placed}
        starts = _mission_starts(scenario, result, start) if args.deconflict else None
        return _write_missions(scenario, args, routes, failed, departures, starts,
                               write_timed_geojson(result, start, args.out / "fleet-times.geojson")
                               if args.format == "geojson" else None, planned_holds(result, start))
    table = Table(title=f"{scenario.name or args.scenario}: {'deconflicted' if args.deconflict else 'independent'} "
                        f"4-D plan as {args.format}", title_justify="left")
    columns = ("placed", "refused", *(() if vertices is None else ("vertices (largest intent)",)), "file(s)")
    for column in columns:
        table.add_column(column, overflow="fold")
    table.add_row(str(len(result.placed)), str(failed),
                  *(() if vertices is None else (f"{vertices:,} of {OiMaxVertices:,}",)),
                  ", ".join(str(p) for p in paths[:3]) + (f" … ({len(paths)} files)" if len(paths) > 3 else ""))
    console.print_table(table)
    return console.exit_code(failed)


def _mission_starts(scenario, result, start):
    """Each deconflicted mission's UTC start (its ArduPilot ``NAV_DELAY``), or None without a start time;
    says on stderr when a start cannot be carried."""
    if start is None:
        print("zsp export: warning: no deconfliction.start_time (or --start): the missions carry no start "
              "time; ArduPilot missions get no NAV_DELAY", file=sys.stderr)
        return None
    flavours = {p.request.id: scenario.vehicle(p.request.id).flavour for p in result.placed}
    starts, _ = departure_times(result, start, flavours)    # within a millisecond (missions.start)
    return starts


def run(args: argparse.Namespace) -> int:
    four_d = args.deconflict or args.format in PLAN_FORMATS
    if four_d and args.route is not None:
        raise AppInputError(f"--route {args.route}: not with {'--deconflict' if args.deconflict else args.format}, "
                            "which exports the route each drone was placed on")
    args.route = args.route or "dijkstra"
    whole = load_scenario(args.scenario)
    scenario = whole.only(args.drone)
    if four_d:
        return _export_plan(whole, {d.id for d in scenario.drones}, args)
    with console.progress() as bar:
        bar.add_task(f"planning {console.plural(len(scenario.drones), 'drone')}", total=None)
        routes = plan_routes(scenario, args.route, end=args.end)  # plans only what is exported
    return _write_missions(scenario, args, routes, 0, None, None, None)


def _write_missions(scenario, args, routes, failed: int, departures: dict | None, starts: dict | None,
                    fleet_file, holds: dict | None = None) -> int:
    """Each routed drone's mission file as one export set, a table of them; ``departures`` adds each
    drone's departure time, ``starts`` (UTC, by drone) makes the missions wait for it (:mod:`missions.start`),
    ``holds`` (by drone) hold its planned hovers. Every mission is built (and checked) before the first
    file is written."""
    suffix, write = FORMATS[args.format]
    routed = [r for r in routes if r.route is not None]
    for one in routes:
        if one.route is None:
            print(f"zsp export: {one.error}", file=sys.stderr)
    with console.progress() as bar:
        task = bar.add_task("building missions", total=len(routed))
        built = []
        for one in routed:
            built += build_missions(scenario, [one], end=args.end, fence_altitude_margin_m=args.fence_altitude_margin,
                                    departures=starts, holds=holds)
            bar.advance(task)
    kind = "deconflicted" if departures is not None else args.route
    table = Table(title=f"{scenario.name or args.scenario}: {kind} missions as {args.format}",
                  title_justify="left")
    columns = ("drone", "flavour", "items", "fence vertices") + (("departure (s)",) if departures is not None else ()) + ("file",)
    for column in columns:
        table.add_column(column, justify="right" if column in ("items", "fence vertices") else "left",
                         overflow="fold")
    warnings: dict[str, list[str]] = {}
    only = set(args.drone) if args.drone else None           # --drone: the other drones' files stay
    with ExportSet(args.out, f"{Path(scenario.source).stem}.{args.format}", only) as files:
        for one in built:
            mission, drone = one.mission, one.drone
            names = [str(files.write(f"{drone.id}{suffix}", partial(write, mission, route=one.route), drone.id))]
            if args.format == "wpl" and mission.fence:  # WPL holds no fence: it goes beside, in its own file
                names.append(str(files.write(f"{drone.id}{FENCE_SUFFIX}", partial(write_wpl_fence, mission),
                                             drone.id)))
            warnings[drone.id] = [*mission.warnings, *((WPL_NOT_ARDUPILOT,) if args.format == "wpl"
                                                       and not mission.flavour.home_is_item0 else ())]
            departure = (f"{departures[drone.id]:.1f}",) if departures is not None else ()
            table.add_row(drone.id, one.flavour.value, str(len(mission.items)), str(len(mission.fence)), *departure,
                          "\n".join(names))
    console.print_warnings("zsp export", warnings, verbose=args.verbose)
    console.print_table(table)
    if fleet_file is not None:
        console.stdout().print(f"legs with their times: {fleet_file}")
    return console.exit_code(failed + len(routes) - len(routed))
