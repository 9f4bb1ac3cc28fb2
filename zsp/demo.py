"""``zsp demo``: the whole job in one command, on a real city, against simulated autopilots.

:data:`zsp.parsers.demo.DESCRIPTION` (the command's help) lists the steps and the files. The pieces are the
packages' own: :func:`planner.plan`, :func:`missions.build.route_to_mission` (through
:func:`zsp.plot.route_missions`, which also gives the profiles their missions), the
``zsp export`` writers, :mod:`zsp.plot`, :class:`sitl_stubs.fleet.Fleet` and
:func:`gateway.fleet.upload_fleet` with its live progress, and for the deconflicted flights flown and
watched :mod:`zsp.demo_fly` (``zsp fly``'s monitor). ``upload.json`` is the summary table as data, for
scripts and CI.
"""

from __future__ import annotations

import dataclasses
import json
from functools import partial
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.progress import Progress
from rich.table import Table

from gateway.fleet import DroneReport, FleetProgress, Target, upload_fleet
from gateway.home import HomeCheck
from missions._files import write_atomically
from missions.errors import MissionError
from missions.items import Flavour, Mission
from planner.fuzzy import as_fuzzy
from planner.planning import DronePlan, plan
from sitl_stubs.errors import SimError
from sitl_stubs.faults import FaultScript, LinkFaults
from sitl_stubs.fleet import Fleet
from sitl_stubs.peer import Peer
from zsp import console, plot
from zsp.deconfliction import check_lands
from zsp.errors import AppInputError
from zsp.export_set import ExportSet
from zsp.jobs import FORMATS, comes_back, home_offset_m, plans_to_json
from zsp.flying import conformance_table
from zsp.options import DEMO_FLIGHTS, DEMO_SPEEDUP
from zsp.scenario import Scenario, load_scenario
from zsp import demo_deconflict, demo_fly
from zsp.demo_deconflict import DemandDemo

#: The route every drone flies: the GMIR-optimal one (its alternatives are drawn dashed).
ROUTE = "dijkstra"
#: Peers alternate these flavours, drone by drone.
FLAVOURS = (Flavour.ARDUPILOT, Flavour.PX4)
#: The fault-script seed of the first peer (each next peer adds one, see ``Fleet``).
LOSS_SEED = 7


@dataclass(frozen=True)
class DroneJob:
    """One drone of the demo: its plan and, when it could be planned, its flavour and mission."""

    plan: DronePlan
    system_id: int
    flavour: Flavour
    mission: Mission | None
    error: str | None


def run_demo(spec: str, *, out: Path, loss: float = 0.0, drones: int | None = None,
             demand: int = DEMO_FLIGHTS, verbose: bool = False, speedup: float = DEMO_SPEEDUP,
             live_map: bool = True) -> int:
    """Run the demo on scenario ``spec`` (a bundled name or a file) with a deconflicted demand of
    ``demand`` flights (0: none), whose first flights are then flown at ``speedup`` and watched
    (:mod:`zsp.demo_fly`; ``live_map``: their map served meanwhile); returns the exit code. The missions'
    warnings are printed one line per kind (``verbose``: per drone) and kept in full in ``upload.json``."""
    progress = console.stderr()
    started = time.monotonic()
    scenario = _select_drones(load_scenario(spec), drones, spec)
    highest = max((scenario.vehicle(d).system_id or 0 for d in scenario.drones), default=0)
    if demand and max(highest, len(scenario.drones)) + demand > 255:
        raise AppInputError(f"--demand: {demand} flights beside the scenario's drones need system ids above 255 "
                            "(one simulated autopilot each)")
    if demand:
        check_lands(scenario, None, instead="--demand 0 leaves the deconfliction out")
    out.mkdir(parents=True, exist_ok=True)  # an unusable --out fails now, not after the planning
    with progress.status(f"planning {len(scenario.drones)} drones of {scenario.name or spec}"):
        plans = plan(scenario.airspace, returns=comes_back(scenario))
    flavours = {p.drone.id: FLAVOURS[i % len(FLAVOURS)] for i, p in enumerate(plans)}
    with progress.status("building missions"):
        missions, jobs = _build_missions(scenario, plans, flavours)
    console.print_warnings("zsp demo", {job.plan.drone.id: job.mission.warnings for job in jobs
                                        if job.mission is not None and job.mission.warnings}, verbose=verbose)
    dc: DemandDemo | None = None
    if demand:
        with progress.status(f"deconflicting a demand of {demand} flights"):
            dc = demo_deconflict.deconflict_demand(spec, out, demand, FLAVOURS, first_system_id=1 + max(
                (job.system_id for job in jobs), default=0))

    written = _write_files(out, scenario, plans, jobs, missions, progress)
    dc_jobs = _deconflicted_jobs(dc) if dc is not None else []
    reports, peer_failure = _upload([*jobs, *dc_jobs], loss, progress, HomeCheck(home_offset_m(scenario)))
    rows = summary_rows(jobs, reports)
    write_atomically(out / "upload.json", json.dumps({"scenario": scenario.name, "loss": loss,
                                                      "drones": rows}, indent=2) + "\n")
    console.print_table(summary_table(rows, scenario.name or spec))
    verified = sum(row["verified"] is True for row in rows)
    closing = f"{verified} of {len(rows)} missions verified"
    failed = len(rows) - verified
    if dc is not None:
        dc_rows = demo_deconflict.rows(dc, reports)
        write_atomically(out / demo_deconflict.FOLDER / "upload.json",
                         json.dumps({"scenario": dc.scenario.name, "loss": loss, "summary": dc.summary,
                                     "flights": dc_rows}, indent=2) + "\n")
        console.print_table(demo_deconflict.summary_table(dc))
        print(demo_deconflict.summary_line(dc))
        console.print_table(demo_deconflict.flights_table(dc, reports))
        dc_verified = demo_deconflict.verified_count(dc_rows)
        s = dc.summary
        closing += (f"; deconfliction: {s['placed']} of {s['flights']} flights placed, conflicts "
                    f"{s['conflicts_before']['total']:,} → {s['conflicts_after']['total']}, "
                    f"{dc_verified} of {len(dc_rows)} deconflicted missions verified")
        failed += len(dc_rows) - dc_verified
        written += dc.files + 1
        flown = demo_fly.fly_deconflicted(dc, out, progress, speedup=speedup, live_map=live_map)
        console.print_table(conformance_table(flown.report))
        print(demo_fly.summary_line(flown))
        closing += f", {len(flown.flown) - flown.failed} of {len(flown.flown)} flown conforming"
        failed += flown.failed
        written += len(flown.flown) + 1
    print(f"{closing} in {time.monotonic() - started:.1f} s; {written + 1} files in {out}")
    if peer_failure:
        print(f"zsp demo: error: a simulated autopilot failed: {peer_failure}", file=sys.stderr)
    return console.exit_code(failed + bool(peer_failure))


def _deconflicted_jobs(dc: DemandDemo) -> list[DroneJob]:
    """The deconflicted flights as demo jobs, each on its own simulated autopilot."""
    drones = {d.id: d for d in dc.scenario.drones}
    return [DroneJob(DronePlan(drones[f.id], None), f.system_id, f.flavour, f.mission, f.error) for f in dc.flights]


def _build_missions(scenario: Scenario, plans: Sequence[DronePlan],
                    flavours: dict[str, Flavour]) -> tuple[dict, list[DroneJob]]:
    """Each drone's missions (chosen route and alternatives, for the profiles) and its job.

    A route that cannot become a mission is that drone's error; the others go on.
    """
    missions, jobs = {}, []
    for p in plans:
        flavour, system_id = flavours[p.drone.id], scenario.vehicle(p.drone).system_id
        try:
            missions.update(plot.route_missions(scenario, [p], ROUTE, {p.drone.id: flavour}))
        except MissionError as exc:
            jobs.append(DroneJob(p, system_id, flavour, None, str(exc)))
            continue
        mission = missions.get(p.drone.id, {}).get(ROUTE)
        jobs.append(DroneJob(p, system_id, flavour, mission, p.error))
    return missions, jobs


def _select_drones(scenario: Scenario, count: int | None, name: str) -> Scenario:
    """The scenario with only its first ``count`` drones (all when None)."""
    if count is None:
        return scenario
    if count > len(scenario.drones):
        raise AppInputError(f"--drones: {count} asked, but scenario {name!r} has {len(scenario.drones)} drones")
    return scenario.first_drones(count)


def _write_files(out: Path, scenario: Scenario, plans: Sequence[DronePlan], jobs: Sequence[DroneJob],
                 missions: dict, console: Console) -> int:
    """Write the plan JSON, every mission file and the pictures; returns how many files.

    Missions and pictures are two export sets (:mod:`zsp.export_set`): the files a previous demo
    wrote there for drones not in this one are removed, so the folders show this run only, and a
    file the demo did not write is never touched.
    """
    write_atomically(out / "plan.json", json.dumps(plans_to_json(list(plans), scenario.aircraft), indent=2) + "\n")
    written: list[Path] = []
    with Progress(console=console, transient=True) as progress, \
            ExportSet(out / "missions", f"{scenario.name}.demo") as mission_files, \
            ExportSet(out / "pictures", f"{scenario.name}.demo") as pictures:
        task = progress.add_task("writing missions", total=sum(job.mission is not None for job in jobs))
        for job in jobs:
            if job.mission is None:
                continue
            for suffix, write in FORMATS.values():
                name = f"{plot.safe_file_name(job.plan.drone.id)}{suffix}"
                written.append(mission_files.write(name, partial(write, job.mission, route=job.plan.route(ROUTE))))
            progress.advance(task)
        task = progress.add_task("drawing pictures", total=None)
        written += [pictures.adopt(path) for path in plot.render_all(
            plans, scenario.network, pictures.staging, no_fly=scenario.no_fly, route=ROUTE,
            missions=missions, name=scenario.name, credit=plot.data_credit(scenario),
            progress=lambda done, total, _: progress.update(task, completed=done, total=total),
            aircraft={d.id: scenario.aircraft_of(d) for d in scenario.drones}, winds=scenario.winds,
            flight=scenario.airspace.flight)]
    return 1 + len(written)


def start_peers(jobs: Sequence[DroneJob], loss: float) -> Fleet:
    """One started peer per drone with a mission, of its flavour and system id, on a free port, standing at
    its mission's takeoff point."""
    faults = FaultScript(seed=LOSS_SEED, inbound=LinkFaults(loss=loss), outbound=LinkFaults(loss=loss))
    peers = [Peer(job.flavour.value, system_id=job.system_id, home=job.mission.home,
                  faults=dataclasses.replace(faults, seed=LOSS_SEED + index))
             for index, job in enumerate(j for j in jobs if j.mission is not None)]
    return Fleet(peers).start()


def _upload(jobs: Sequence[DroneJob], loss: float, console: Console,
            home_check: HomeCheck) -> tuple[dict[str, DroneReport], str | None]:
    """Upload and verify every mission against its own peer, each checked to stand at its takeoff point.

    Returns the reports by drone id and, when a simulated autopilot's thread failed, what it said:
    the uploads are reported all the same, and the demo then exits 1.
    """
    ready = [job for job in jobs if job.mission is not None]
    if not ready:
        return {}, None
    fleet = start_peers(ready, loss)
    failure = None
    try:
        targets = [Target(drone=job.plan.drone.id, url=peer.url, system=job.system_id,
                          mission=job.mission) for job, peer in zip(ready, fleet.peers)]
        with FleetProgress(targets, console=console) as progress:
            reports = upload_fleet(targets, on_change=progress.update, home_check=home_check)
    finally:
        try:
            fleet.stop()
        except SimError as exc:
            failure = str(exc)
    return {report.drone: report for report in reports}, failure


def summary_rows(jobs: Sequence[DroneJob], reports: dict[str, DroneReport]) -> list[dict[str, Any]]:
    """One JSON-ready row per drone: route, fuzzy cost (its components l, m, u), GMIR, possibility
    (of the Pareto route with the same path), alternatives (the other Pareto routes), upload."""
    rows = []
    for job in jobs:
        drone = job.plan.drone
        row: dict[str, Any] = {"drone": drone.id, "system_id": job.system_id, "flavour": job.flavour.value,
                               "route": None, "cost": None, "gmir": None, "possibility": None,
                               "alternatives": None, "aircraft": drone.aircraft, "duration_s": None,
                               "energy_wh": None, "energy_necessity": None, "battery_ok": None,
                               "items": None, "seconds": None, "retries": None, "home_offset_m": None,
                               "verified": False, "error": job.error,
                               "warnings": list(job.mission.warnings) if job.mission is not None else []}
        if job.mission is not None:
            route = job.plan.route(ROUTE)
            twin = next((r for r in job.plan.pareto if r.nodes == route.nodes), None)
            report = reports[drone.id]
            row.update(route=_route_text(route), cost=list(route.cost.components), gmir=route.gmir,
                       possibility=None if twin is None else twin.possibility,
                       alternatives=sum(r.nodes != route.nodes for r in job.plan.pareto),
                       **_flight_row(route.flight),
                       items=len(job.mission.items), seconds=round(report.seconds, 3), retries=report.retries,
                       home_offset_m=report.home_offset_m,
                       verified=report.verified is True and report.ok, error=report.error)
        rows.append(row)
    return rows


def _flight_row(flight: Any) -> dict[str, Any]:
    """The route's fuzzy flight time and energy and the battery's necessity, for ``upload.json``."""
    if flight is None:
        return {}
    return {"duration_s": flight.duration_s.as_list(), "energy_wh": flight.energy_wh.as_list(),
            "energy_necessity": flight.necessity, "battery_ok": flight.battery_ok}


def _route_text(route: Any) -> str:
    """``dijkstra, 14 arcs, low→high→low``: the kind, the length in arcs and the layers in order."""
    layers = [route.nodes[0][0]]
    for layer, _ in route.nodes[1:]:
        if layer != layers[-1]:
            layers.append(layer)
    return f"{route.kind}, {len(route.nodes) - 1 - (len(layers) - 1)} arcs, {'→'.join(layers)}"


def summary_table(rows: Sequence[dict[str, Any]], title: str) -> Table:
    """The closing table of the demo, one row per drone."""
    table = Table(title=f"zsp demo: {title}", title_justify="left")
    for name in ("drone", "flavour", "route", "fuzzy cost (m)", "GMIR", "possibility", "alternatives",
                 "ETA", "energy Wh", "items", "upload", "verified"):
        table.add_column(name, justify="right" if name in ("GMIR", "possibility", "alternatives", "items",
                                                           "upload") else "left", overflow="fold",
                         no_wrap=name != "verified")
    for row in rows:
        if row["route"] is None:
            table.add_row(row["drone"], row["flavour"], f"[red]{row['error']}[/]", *["-"] * 8, "[red]no[/]")
            continue
        cost = ", ".join(f"{value:,.0f}" for value in row["cost"])
        possibility = "-" if row["possibility"] is None else f"{row['possibility']:.3f}"
        verified = "[green]yes[/]" if row["verified"] else f"[red]no[/] {row['error'] or ''}".rstrip()
        eta, energy = ("-", "-") if row["duration_s"] is None else console.flight_text(
            as_fuzzy(row["duration_s"]).corners, as_fuzzy(row["energy_wh"]).corners, row["energy_necessity"],
            row["battery_ok"])[:2]
        table.add_row(row["drone"], row["flavour"], row["route"], f"({cost})", f"{row['gmir']:,.1f}", possibility,
                      str(row["alternatives"]), eta, energy, str(row["items"]), f"{row['seconds']:.2f} s", verified)
    return table

