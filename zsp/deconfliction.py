"""The deconfliction job: a scenario's drones planned, given candidate routes and leg times, placed conflict-free.

Routes come from the planner (GMIR Dijkstra and the ranked Pareto routes, plus the same trip on the
other layers; the whole layered graph for a flight none of them fits), leg durations from the flight model (planner.flight, the scenario's aircraft, calm
air), windows, priorities and minima from the scenario's ``deconfliction`` fields. ``independent``
is the same demand without deconfliction (each drone on its first route at its requested time), so
exports of both can be compared.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from datetime import datetime, timedelta

from missions.items import Flavour
from missions.start import departure_second, waits_in_mission

from planner.deconflict import Airspace, Deconfliction, count_conflicts, deconflict, footprint
from planner.deconflict.graph_sipp import GraphSIPP
from planner.deconflict.requests import flight_model_durations, flight_requests
from planner.planning import plan
from zsp.scenario import Scenario

__all__ = ["deconflict_scenario", "independent", "plan_json", "departure_times"]


def deconflict_scenario(scenario: Scenario, *, strategy: str = "sipp") -> tuple[Deconfliction, Airspace]:
    """The deconflicted plan of every drone of ``scenario`` and the airspace it was placed in."""
    spec = scenario.deconfliction
    plans = plan(scenario.airspace, algorithms=("dijkstra", "pareto"))
    aircraft = spec.aircraft
    requests = flight_requests(scenario.network, plans, spec.windows, flight_model_durations(scenario.network, aircraft))
    airspace = Airspace(scenario.network.layers, spec.settings.separation)
    graph = GraphSIPP(scenario.network, airspace, aircraft, spec.settings.conflict_possibility)
    return deconflict(requests, scenario.network.layers, spec.settings, strategy=strategy, airspace=airspace,
                      graph=graph), airspace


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
    """``{"summary": ..., "drones": [...]}``: per drone its departure, delay, route, fuzzy leg times or error."""
    drones = []
    for p in result.placements:
        if p.error is not None:
            drones.append({"id": p.request.id, "error": p.error})
            continue
        chosen = p.chosen
        drones.append({
            "id": p.request.id, "departure_s": p.departure_s, "delay_s": p.delay_s, "route": chosen.label,
            "nodes": [list(node) for node in chosen.route.nodes] if chosen.route is not None else None,
            "hovers_s": list(p.hovers), "arrival_modal_s": p.arrival_modal_s,
            "legs": [{"kind": getattr(leg.kind, "value", leg.kind), "tail": list(leg.tail), "head": list(leg.head),
                      "entry_s": entry.as_list(), "exit_s": exit_.as_list()}
                     for leg, (entry, exit_) in zip(chosen.legs, p.times())],
        })
    return {"summary": result.summary(airspace), "drones": drones}


def departure_times(result: Deconfliction, start: datetime,
                    flavours: Mapping[str, Flavour]) -> tuple[dict[str, datetime], dict[str, int]]:
    """Each placed flight's departure as a UTC time (``start`` + its departure), and the conflicts of
    the plan as the vehicles will fly it: a flight whose mission holds its own start (ArduPilot's
    whole-second ``NAV_DELAY``, :mod:`missions.start`) leaves at the next whole second, the others at
    the planned time. Counted by the planner's own counter; non-zero means the rounding broke the plan.
    """
    times, flown = {}, []
    for p in result.placed:
        when = start + timedelta(seconds=p.departure_s)
        if waits_in_mission(flavours.get(p.request.id, Flavour.GENERIC)):
            when = departure_second(when)
        times[p.request.id] = when
        flown.append((p.footprint, (when - start).total_seconds()))
    return times, count_conflicts(flown)
