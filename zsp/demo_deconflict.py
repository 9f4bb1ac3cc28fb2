"""The deconfliction part of ``zsp demo``: a denser demand on the demo's city, before and after.

``zsp demand`` draws the demand (its own command, so the file is what ``zsp demand`` writes), the
deconfliction places it (:mod:`zsp.deconfliction`), and the demo shows conflicts by kind before
(every flight on its first route at its requested time) and after, the delays, and the pictures of
``zsp plot --deconflict``; the missions of the deconflicted plan are built with their departures
(an ArduPilot's first ``NAV_DELAY``, :mod:`missions.start`; a PX4 is started by the gateway at its
time, which the demo does not wait for) and are uploaded and verified with the demo's own.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass
from datetime import datetime, timedelta, timezone
from functools import partial
from pathlib import Path

from rich.table import Table

from gateway.fleet import DroneReport
from missions._files import write_atomically
from missions.items import Flavour, Mission
from missions.qgc_plan import write_qgc_plan
from missions.start import held_departure
from planner.deconflict import Airspace, Deconfliction
from planner.deconflict.reservations import CONFLICT_KINDS
from planner.errors import ScenarioError
from zsp import console
from zsp.commands.demand import write_demand
from zsp.errors import AppInputError
from zsp.deconfliction import (deconflict_scenario, delay_text, departure_times, given_routes,
                               planned_holds,
                                plan_json)
from zsp.deconfliction_plot import render_deconfliction
from zsp.export_set import ExportSet
from zsp.jobs import build_missions
from zsp.scenario import Scenario, load_scenario

__all__ = ["DemandDemo", "DeconflictedFlight", "deconflict_demand", "summary_table", "summary_line",
           "flights_table", "rows", "verified_count"]

#: The denser demand: this many flights over this many minutes, drawn with this seed.
WINDOW_MIN, SEED = 3, 1
FOLDER = "deconfliction"


@dataclass(frozen=True)
class DeconflictedFlight:
    """One placed flight of the demand and its mission (None with an ``error``)."""

    id: str
    system_id: int
    flavour: Flavour
    departure: datetime
    delay_s: float
    route: str
    mission: Mission | None
    error: str | None


@dataclass(frozen=True)
class DemandDemo:
    """The deconfliction part of a demo run: the plan, its summary, its flights, the files written."""

    scenario: Scenario
    result: Deconfliction
    airspace: Airspace
    summary: dict
    start: datetime
    flights: tuple[DeconflictedFlight, ...]
    files: int


def draw_demand(spec: str, out: Path, flights: int, flavours: Sequence[Flavour]) -> Path:
    """``zsp demand SPEC --flights N --window M --seed S --out DIR/deconfliction/scenario.json``, each drone
    then given its flavour, ``flavours`` in turn: the plan times each flight as its autopilot flies it
    (scenario ``flight.times`` ``autopilot``: a PX4 drone on the IRIS+ as ``iris-plus@px4``)."""
    path = out / FOLDER / "scenario.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    console.stdout().print(write_demand(spec, path, flights=flights, window_min=WINDOW_MIN, seed=SEED))
    document = json.loads(path.read_text())
    for i, drone in enumerate(document["drones"]):
        drone["flavour"] = flavours[i % len(flavours)].value
    write_atomically(path, json.dumps(document, indent=1) + "\n")
    return path


def deconflict_demand(spec: str, out: Path, flights: int, flavours: Sequence[Flavour], *, first_system_id: int = 1,
                      now: datetime | None = None) -> DemandDemo:
    """Draw the demand, deconflict it, build its missions and write its files (see the module docstring).

    The flights alternate ``flavours`` and are numbered from ``first_system_id`` (one simulated
    autopilot each, beside the demo's). The plan's time 0 is the next whole minute after ``now``:
    the ArduPilot missions wait until their departure from it.
    """
    try:
        scenario = load_scenario(draw_demand(spec, out, flights, flavours))
    except ScenarioError as exc:
        raise AppInputError(f"--demand: {exc} (--demand 0 leaves the deconfliction out)") from None
    result, airspace = deconflict_scenario(scenario)
    now = now or datetime.now(timezone.utc)
    start = (now + timedelta(minutes=1)).replace(second=0, microsecond=0)
    chosen = {d.id: scenario.vehicle(d).flavour for d in scenario.drones}
    system_ids = {d.id: first_system_id + i for i, d in enumerate(scenario.drones)}
    departures, late = departure_times(result, start, chosen)
    summary = {**result.summary(airspace), "start_time": start.isoformat(), "start_late_max_s": late,
               "start_tolerance_s": scenario.deconfliction.start_tolerance_s}
    placed = list(result.placed)
    given = given_routes(scenario, result)
    built = build_missions(scenario, [given[p.request.id] for p in placed],
                           flavours=chosen, departures=departures, holds=planned_holds(result, start),
                           per_drone_errors=True)
    flights_out = tuple(
        DeconflictedFlight(p.request.id, system_ids[p.request.id], chosen[p.request.id],
                           departures[p.request.id], p.delay_s, p.chosen.label, m.mission, m.error)
        for p, m in zip(placed, built))
    files = _write(out / FOLDER, scenario, result, airspace, summary, flights_out)
    return DemandDemo(scenario, result, airspace, summary, start, flights_out, files)


def _write(folder: Path, scenario: Scenario, result: Deconfliction, airspace: Airspace, summary: dict,
           flights: Sequence[DeconflictedFlight]) -> int:
    """plan.json (as ``zsp plan --deconflict --json``), missions/*.plan and pictures/*.png; how many files."""
    write_atomically(folder / "plan.json", json.dumps({**plan_json(result, airspace), "summary": summary},
                                                      indent=2) + "\n")
    written = 0
    with ExportSet(folder / "missions", f"{scenario.name}.demo") as missions, \
            ExportSet(folder / "pictures", f"{scenario.name}.demo") as pictures:
        for flight in flights:
            if flight.mission is not None:
                missions.write(f"{flight.id}.plan", partial(write_qgc_plan, flight.mission))
                written += 1
        for path in render_deconfliction(result, airspace, pictures.staging):
            pictures.adopt(path)
            written += 1
    return written + 2  # plan.json and scenario.json


def summary_table(demo: DemandDemo) -> Table:
    """Conflicts by kind before (first route, requested time) and after deconfliction."""
    s = demo.summary
    table = Table(title="deconfliction", title_justify="left")
    for column in ("conflicts", "before", "after"):
        table.add_column(column, justify="left" if column == "conflicts" else "right")
    for kind in (*CONFLICT_KINDS, "total"):
        table.add_row(kind, f"{s['conflicts_before'][kind]:,}", f"{s['conflicts_after'][kind]:,}")
    return table


def summary_line(demo: DemandDemo) -> str:
    """Placed and refused flights, the delays, the route efficiency and the plan's time 0."""
    s = demo.summary
    return (f"{s['flights']} flights over {WINDOW_MIN} min (zsp demand, seed {SEED}): "
            f"{s['placed']} placed, {len(s['refused'])} refused; delay {delay_text(s)}; "
            f"time 0 = {demo.start:%H:%M} UTC")


def flights_table(demo: DemandDemo, reports: dict[str, DroneReport]) -> Table:
    """One row per placed flight: departure, delay, route, how it starts, upload and verify."""
    table = Table(title="deconflicted missions", title_justify="left")
    for column in ("flight", "flavour", "departure UTC", "delay", "route", "starts by", "items", "verified"):
        table.add_column(column, justify="right" if column in ("delay", "items") else "left", overflow="fold")
    for f in demo.flights:
        report = reports.get(f.id)
        verified = "[green]yes[/]" if report is not None and report.ok and report.verified else \
            f"[red]no[/] {f.error or (report.error if report is not None else '') or ''}".rstrip()
        held = held_departure(f.mission) if f.mission is not None else None
        starts = "NAV_DELAY (its own clock)" if held else "MISSION_START (gateway)"
        table.add_row(f.id, f.flavour.value, f"{f.departure:%H:%M:%S.%f}"[:-3], f"{f.delay_s:.1f} s", f.route, starts,
                      "-" if f.mission is None else str(len(f.mission.items)), verified)
    return table


def rows(demo: DemandDemo, reports: dict[str, DroneReport]) -> list[dict]:
    """The flights as JSON-ready rows, for ``DIR/deconfliction/upload.json``."""
    out = []
    for f in demo.flights:
        report = reports.get(f.id)
        out.append({"flight": f.id, "system_id": f.system_id, "flavour": f.flavour.value,
                    "departure": f.departure.isoformat(), "delay_s": f.delay_s, "route": f.route,
                    "items": None if f.mission is None else len(f.mission.items),
                    "home_offset_m": None if report is None else report.home_offset_m,
                    "verified": bool(report is not None and report.ok and report.verified),
                    "error": f.error or (report.error if report is not None else None)})
    return out


def verified_count(rows_: Sequence[dict]) -> int:
    return sum(row["verified"] for row in rows_)
