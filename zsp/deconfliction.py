"""The deconfliction job: a scenario's drones planned, given candidate routes and leg times, placed conflict-free.

Routes come from the planner (GMIR Dijkstra and the ranked Pareto routes, plus the same trip on the
other layers; the whole layered graph for a flight none of them fits), leg durations from the flight
model (planner.flight.model: each drone's own aircraft type, in the scenario's winds), windows, priorities and minima from the scenario's ``deconfliction`` fields;
every placement is within its drone's battery at the scenario's ``flight.min_energy_necessity``, its
hovers included (planner.deconflict.energy). ``independent``
is the same demand without deconfliction (each drone on its first route at its requested time), so
exports of both can be compared.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping, Sequence
from datetime import datetime, timedelta
from typing import Any

from gateway.start import StartTiming
from missions.items import Flavour
from missions.start import departure_instant, waits_in_mission

from planner.deconflict import Airspace, Deconfliction, deconflict, footprint
from planner.deconflict.energy import Battery
from planner.deconflict.graph_sipp import GraphSIPP
from planner.deconflict.requests import flight_model_durations, flight_requests
from planner.deconflict.scenario import START_TOLERANCE_S, utc_time
from planner.flight.flown import mission_times
from planner.fuzzy import Fuzzy, Trapezoidal
from planner.planning import DronePlan, plan_batch
from zsp.errors import AppInputError
from zsp.options import GRAPH_SEARCHES
from zsp.jobs import DroneRoute, comes_back
from zsp.scenario import Scenario

__all__ = ["deconflict_scenario", "check_lands", "given_routes", "planned_holds", "independent", "plan_json", "delay_text", "departure_times", "plan_start",
           "start_tolerant", "later_takeoff", "start_timing",
           "START_TOLERANCE_S", "GRAPH_SEARCHES", "GRAPH_FOR_ALL", "GRAPH_EXPANSIONS", "LARGE_DEMAND_EXPANSIONS"]


#: The whole-graph search, ``auto``: up to :data:`GRAPH_FOR_ALL` drones (a fleet's MAVLink system ids)
#: every flight no candidate fits gets it with :data:`GRAPH_EXPANSIONS` states; a larger demand (a
#: planning scenario) keeps it for the classes above the least urgent, with
#: :data:`LARGE_DEMAND_EXPANSIONS` states each: the search costs its whole budget for every flight it
#: cannot place, and most flights of a saturated sky are refused. ``all``, ``urgent`` and ``off`` say
#: it outright (``zsp plan --graph-search``, ``--graph-expansions``).
GRAPH_FOR_ALL = 255
GRAPH_EXPANSIONS = 5000
LARGE_DEMAND_EXPANSIONS = 300


def deconflict_scenario(scenario: Scenario, *, strategy: str = "sipp", planning: Mapping[str, Any] | None = None,
                        graph_search: str = "auto", graph_expansions: int | None = None,
                        progress: Callable[[int, int], None] | None = None) -> tuple[Deconfliction, Airspace]:
    """The deconflicted plan of every drone of ``scenario`` and the airspace it was placed in.

    The candidates are each drone's GMIR Dijkstra route and Pareto set, planned by
    :func:`planner.planning.plan_batch` with ``planning``'s options (its budgets, objective,
    workers or Dask cluster: what ``zsp plan`` takes). ``graph_search`` (:data:`GRAPH_SEARCHES`) and
    ``graph_expansions`` (states per search, default by the policy) set the whole-graph search;
    ``progress(placed, total)`` counts the flights placed.

    Leg times are the scenario's ``flight.times`` (by default as ArduCopter flies each candidate's
    mission, :mod:`planner.flight.flown`), and every route's takeoff may end up to the scenario's
    ``deconfliction.start_tolerance_s`` (default :data:`START_TOLERANCE_S`) later (:func:`start_tolerant`,
    for the whole-graph search too), so each flight's reservations hold for any start in
    ``[departure, departure + start_tolerance_s]``: the gateway's starts keep to it (:func:`start_timing`).
    """
    spec, network, winds, level = scenario.deconfliction, scenario.network, scenario.winds, \
        scenario.deconfliction.settings.conflict_possibility
    plans = plan_batch(scenario.airspace, algorithms=("dijkstra", "pareto"), **(planning or {})).plans
    fleet = {name: scenario.aircraft[name] for name in dict.fromkeys(d.aircraft for d in scenario.drones)}
    hover_nodes = spec.settings.hover_nodes if strategy != "ground-delay" else frozenset()
    times = {name: mission_times(network, aircraft, scenario.airspace.flight) for name, aircraft in fleet.items()}
    durations = {name: start_tolerant(flight_model_durations(network, aircraft, winds, times=times[name],
                                                             hover_nodes=hover_nodes), spec.start_tolerance_s)
                 for name, aircraft in fleet.items()}
    batteries = {name: Battery(aircraft, scenario.flight.min_energy_necessity, winds, times[name])
                 for name, aircraft in fleet.items()}
    resync = {d.id: spec.settings.resync for d in scenario.drones        # PX4's NAV_DELAY is relative: never there
              if spec.settings.resync is not None and waits_in_mission(scenario.vehicle(d).flavour)}
    requests = flight_requests(network, plans, spec.windows, durations, batteries=batteries, resync=resync)
    airspace = Airspace.of_network(network, spec.settings.separation)
    if graph_search not in GRAPH_SEARCHES:
        raise AppInputError(f"graph search {graph_search!r}: expected one of {', '.join(GRAPH_SEARCHES)}")
    large = len(requests) > GRAPH_FOR_ALL
    policy = ("urgent" if large else "all") if graph_search == "auto" else graph_search
    expansions = graph_expansions or (LARGE_DEMAND_EXPANSIONS if large and graph_search == "auto" else GRAPH_EXPANSIONS)
    graphs = None if policy == "off" else {
        name: GraphSIPP(network, airspace, aircraft, level, winds=winds, durations=durations[name],
                        max_expansions=expansions)
        for name, aircraft in fleet.items()}
    urgent = len(spec.priorities) - 1 if policy == "urgent" and len(spec.priorities) > 1 else None
    return deconflict(requests, network.layers, spec.settings, strategy=strategy, airspace=airspace,
                      graph=graphs, graph_below=urgent, progress=progress), airspace


def given_routes(scenario: Scenario, result: Deconfliction) -> dict[str, DroneRoute]:
    """Each placement's drone with the route the deconfliction gave it, or its refusal as the error."""
    drones = {d.id: d for d in scenario.drones}
    return {p.request.id: DroneRoute(DronePlan(drones[p.request.id], None),
                                     None if p.error is not None else p.chosen.route, p.error)
            for p in result.placements}


def planned_holds(result: Deconfliction, start: datetime | None = None) -> dict[str, tuple[float | datetime, ...]]:
    """Each placed flight that hovers or resynchronises: per leg its hover after it (s), what its
    mission holds at the waypoint there (:func:`missions.build.check_holds`), or at a sync the UTC time
    it holds until (``start`` plus the sync's time; without a ``start`` a plan with syncs is refused)."""
    holds = {}
    for p in result.placed:
        if not (p.hovers or p.syncs):
            continue
        if p.syncs and start is None:
            raise AppInputError(f"drone {p.request.id!r} holds until a time mid-flight (deconfliction.resync): "
                                "its mission needs the time departure 0 means (deconfliction.start_time or --start)")
        each: list[float | datetime] = list(p.hovers or (0.0,) * len(p.chosen.legs))
        for k, until, _ in p.syncs:
            each[k] = start + timedelta(seconds=until)
        holds[p.request.id] = tuple(each)
    return holds


def start_timing(scenario: Scenario) -> StartTiming:
    """The gateway's start timing for the scenario's deconflicted missions: no later after its departure than
    the plan's ``start_tolerance_s`` (a PX4's ``MISSION_START``, ``late_s``; an ArduPilot's own hold, at the
    latest its clock may be, ``clock_tolerance_s``), the rest as :class:`gateway.start.StartTiming` has it."""
    tolerance = scenario.deconfliction.start_tolerance_s
    return StartTiming(late_s=tolerance, clock_tolerance_s=tolerance)


def later_takeoff(durations: Sequence[Fuzzy], tolerance_s: float) -> list[Fuzzy]:
    """``durations`` with the first leg (the takeoff) ending up to ``tolerance_s`` later: its core
    reaches ``tolerance_s`` further, so every α-cut's upper end, and every later leg's entry and exit,
    move by exactly that and nothing earlier does."""
    times = list(durations)
    if times:
        low, core_low, core_high, high = times[0].corners          # a triangle's core is one point
        times[0] = Trapezoidal.from_corners(low, core_low, core_high + tolerance_s, high + tolerance_s)
    return times


def start_tolerant(durations: Callable[[Sequence], Sequence[Fuzzy]],
                   tolerance_s: float) -> Callable[[Sequence], list[Fuzzy]]:
    """``durations(legs)`` with :func:`later_takeoff`: a flight's reservations then hold for any start
    in ``[t0, t0 + tolerance_s]`` (docs/deconfliction.md, "Missions start at their time")."""
    return lambda legs, stops=(): later_takeoff(durations(legs, stops), tolerance_s)


def independent(result: Deconfliction, airspace: Airspace) -> Deconfliction:
    """Every flight with a route on its first candidate at its requested departure: no deconfliction."""
    alpha = result.settings.conflict_possibility
    placements = []
    for p in result.placements:
        if not p.request.candidates:
            placements.append(p)
            continue
        first = p.request.candidates[0]
        placements.append(dataclasses.replace(p, error=None, candidate=0, departure_s=p.request.earliest_s, hovers=(),
                                              footprint=footprint(first.legs, first.durations, airspace, alpha)))
    return dataclasses.replace(result, placements=tuple(placements), strategy="none")


def plan_json(result: Deconfliction, airspace: Airspace) -> dict:
    """``{"summary": ..., "drones": [...]}``: per drone its departure, delay, route, energy, fuzzy leg
    times or error."""
    drones = []
    for p in result.placements:
        if p.error is not None:
            drones.append({"id": p.request.id, "error": p.error})
            continue
        chosen = p.chosen
        drones.append({
            "id": p.request.id, "departure_s": p.departure_s, "delay_s": p.delay_s, "route": chosen.label,
            "nodes": [list(node) for node in chosen.route.nodes] if chosen.route is not None else None,
            "hovers_s": list(p.hovers), "arrival_modal_s": p.arrival_modal_s, **_energy_json(p),
            "waited_for": [{"flight": flight, "conflict": kind} for flight, kind in p.waited_for],
            "legs": [{"kind": getattr(leg.kind, "value", leg.kind), "tail": list(leg.tail), "head": list(leg.head),
                      "entry_s": entry.as_list(), "exit_s": exit_.as_list()}
                     for leg, (entry, exit_) in zip(chosen.legs, p.times())],
        })
    return {"summary": result.summary(airspace), "drones": drones}


def _energy_json(placement) -> dict:
    """A placed flight's fuzzy energy with its hovers (``[m, alpha, beta]`` or ``[m1, m2, alpha, beta]``,
    Wh, as ``zsp plan --json`` writes a route's), the hovers' share, and the battery's chances."""
    energy, battery = placement.energy_wh, placement.request.battery
    if energy is None:
        return {"energy_wh": None, "hover_energy_wh": None, "energy_possibility": None, "energy_necessity": None,
                "usable_wh": None}
    return {"energy_wh": energy.as_list(), "hover_energy_wh": placement.hover_energy_wh.as_list(),
            "energy_possibility": battery.possibility(energy), "energy_necessity": battery.necessity(energy),
            "usable_wh": round(battery.usable_wh, 9)}


def delay_text(summary: dict) -> str:
    """``mean 12.3 s, largest 45.6 s, total 100 s; route efficiency 1.002``: the placed flights'
    delays and planned length over their shortest candidate's; what it is when nothing is placed."""
    if summary["placed"] == 0:
        return "none, no flight placed"
    return (f"mean {summary['delay_mean_s']:.1f} s, largest {summary['delay_max_s']:.1f} s, total "
            f"{summary['delay_total_s']:.0f} s; route efficiency (planned length / shortest candidate) "
            f"{summary['route_efficiency_mean']:.3f}")


def check_lands(scenario: Scenario, end: str | None, *, instead: str = "give --end land") -> None:
    """Refuse deconflicted missions that would come back (``end``, else the scenario's ``mission.end``,
    ``"rtl"``): the plan reserves each flight from its origin to its destination only, so a way back
    (planned, or the autopilot's RTL straight home) would fly through airspace reserved for others,
    outside every intent the monitor watches. ``instead`` says how to go on."""
    if comes_back(scenario, end):
        given = "--end rtl" if end == "rtl" else f"{scenario.source}: mission.end: 'rtl'"
        raise AppInputError(f"{given}: a deconflicted plan reserves each flight from its origin to its destination "
                            "only, and a way back (planned, or the autopilot's RTL straight home) would fly through "
                            f"airspace reserved for others; {instead}")


def plan_start(scenario: Scenario, text: str | None) -> datetime:
    """The UTC time departure 0 means: ``text`` (RFC 3339 with a zone, e.g. ``--start``) or the
    scenario's ``deconfliction.start_time``."""
    if text is not None:
        try:
            return utc_time(text)
        except ValueError as exc:
            raise AppInputError(f"--start: {exc}, got {text!r}") from None
    if scenario.deconfliction.start_time is None:
        raise AppInputError(f"{scenario.source}: deconfliction.start_time: missing field; the deconflicted plan's "
                            "times need the time departure 0 means (or give --start)")
    return scenario.deconfliction.start_time


def departure_times(result: Deconfliction, start: datetime,
                    flavours: Mapping[str, Flavour]) -> tuple[dict[str, datetime], float]:
    """Each placed flight's start as a UTC time (``start`` + its departure) and the largest delay of
    a start after its planned departure: a flight whose mission holds its own start (ArduPilot's
    ``NAV_DELAY`` items, :mod:`missions.start`) leaves at the departure rounded up to the millisecond,
    the others are started at the planned time. A delay within the scenario's ``start_tolerance_s`` stays
    inside the reservations.
    """
    times, late = {}, 0.0
    for p in result.placed:
        planned = start + timedelta(seconds=p.departure_s)
        when = departure_instant(planned) if waits_in_mission(flavours.get(p.request.id, Flavour.GENERIC)) \
            else planned
        times[p.request.id] = when
        late = max(late, (when - planned).total_seconds())
    return times, late
