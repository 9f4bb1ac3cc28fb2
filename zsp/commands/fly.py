"""``zsp fly``: upload, start and watch every flight of a scenario (issue 25).

The upload and the start are ``zsp upload --deconflict --start-missions``'s (:mod:`zsp.commands.upload`:
the same preparation, checks and tables); each drone's job then goes on with its watch
(:func:`zsp.flying.watch_flights`), on the same link, until it has landed and disarmed or ``--until``.
Every state change is one line on stderr as it happens, and so is every release of a drone from a sync it
reached late (:class:`gateway.release.Release`: its ArduCopter would hold there until the next day); at the end the conformance table, a tlog per
vehicle (:mod:`gateway.tlog`), ``conformance.json`` (:func:`zsp.flying.conformance_report`) and the picture
of planned against flown times (:mod:`zsp.plot_flown`) in ``--out``.
With ``--web PORT`` the fleet's live map (:func:`zsp.live.serve_fleet`) is served from the end of the
planning until ``--web-linger`` seconds after the last drone is done (the page then shows the final
state), its address a line on stderr. With ``--deconflict`` a drone that
falls out of conformance has the plan re-planned (:class:`zsp.replanning.Replanning`: the drones not yet
left that would meet it re-timed, their new missions uploaded and started at the new time), one line on
stderr per re-plan; a plan flown without ``--deconflict`` has conflicts from the start and is not re-planned.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from contextlib import ExitStack
from pathlib import Path

from gateway.response import Policy
from gateway.retime import Departures
from gateway.tlog import Tlogs
from gateway.watch import FleetWatch
from missions._files import write_atomically
from zsp import console
from zsp.commands import upload as upload_command
from zsp.flying import conformance_report, conformance_table, release_line, transition_line, watch_flights
from zsp.live import serve_fleet
from zsp.replanning import Replanning
from zsp.plot import save_figure
from zsp.plot_flown import FILE_NAME, flown_times_figure


def run(args: argparse.Namespace) -> int:
    args.start_missions, args.backend = True, "native"
    args.independent, args.deconflict = not args.deconflict, True      # a 4-D plan either way
    prepared = upload_command.prepare(args)
    monitor = prepared.scenario.monitor
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    fleet, departures, scenario = FleetWatch(), Departures(), prepared.scenario
    drones = {d.id: d for d in scenario.drones}
    synced = any(p.syncs for p in prepared.placements.values())      # not re-planned: predict knows no syncs
    if synced and not args.independent:
        print("re-planning is off: the plan holds drones until a time mid-flight (deconfliction.resync)",
              file=sys.stderr)
    replanning = None if args.independent or synced else Replanning(
        prepared.placements, prepared.airspace, scenario.deconfliction.settings, scenario.network.layers,
        prepared.start, fleet, departures, monitor.response,
        lambda drone, p, departure: upload_command.builder(scenario, args, drones[drone], p.chosen.route, departure,
                                                           p.hovers or None),
        time.time, log=lambda line: print(line, file=sys.stderr))
    then = watch_flights(scenario, prepared.start, prepared.placements, fleet, policy=monitor.response,
                         rate_hz=monitor.rate_hz,
                         until_utc=None if args.until is None else prepared.start.timestamp() + args.until,
                         on_transition=lambda drone, move: print(transition_line(drone, move), file=sys.stderr),
                         replanning=replanning,
                         on_release=lambda drone, released: print(release_line(drone, released), file=sys.stderr))
    with ExitStack() as stack:
        if args.web is not None:
            live = stack.enter_context(serve_fleet(prepared.scenario, fleet, port=args.web))
            print(f"live map: {live.url}", file=sys.stderr)
        tlogs = Tlogs(out, {t.system: t.drone for t in prepared.targets})
        stack.callback(tlogs.close)
        try:
            reports = upload_command.upload(prepared, args, then=then,
                                            on_link=lambda link: setattr(link, "tap", tlogs), departures=departures)
        except KeyboardInterrupt:
            _record(out, fleet, prepared, monitor.response)            # what was watched until the interrupt
            raise
        for drone, move in departures.heeded:             # the departures table shows the times flown
            if move.departure is not None:
                prepared.departures[drone] = move.departure
        upload_command.report_tables(prepared, reports, args)
        report = _record(out, fleet, prepared, monitor.response)
        console.print_table(conformance_table(report))
        if args.web is not None and args.web_linger > 0:
            print(f"live map: open {args.web_linger:g} s more", file=sys.stderr)
            time.sleep(args.web_linger)
    fell_out = sum(any(t["to"] in ("nonconforming", "contingent") for t in d["transitions"]) for d in report["drones"])
    return console.exit_code(len(prepared.unplanned) + sum(not r.ok for r in reports) + fell_out)


def _record(out: Path, fleet: FleetWatch, prepared: upload_command.Prepared, policy: Policy) -> dict:
    """Write conformance.json and the planned-vs-flown picture of what the fleet's watches have seen (at the end,
    or when interrupted); returns the report."""
    report = conformance_report(fleet, time.monotonic(), scenario=prepared.scenario.name, policy=policy)
    write_atomically(out / "conformance.json", json.dumps(report, indent=1) + "\n")
    save_figure(flown_times_figure({d: w.plan for d, w in fleet.watches.items()}, report,
                                   start_utc=prepared.start.timestamp(), name=prepared.scenario.name),
                out / FILE_NAME)
    return report
