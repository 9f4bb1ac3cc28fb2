"""The deconfliction job: a scenario's drones planned, given candidate routes and leg times, placed conflict-free.

Routes come from the planner (GMIR Dijkstra and the ranked Pareto routes, plus the same trip on the
other layers; the whole layered graph for a flight none of them fits), leg durations from the flight
model (planner.flight: each drone's own aircraft type, in the scenario's winds), windows, priorities and minima from the scenario's ``deconfliction`` fields. ``independent``
is the same demand without deconfliction (each drone on its first route at its requested time), so
exports of both can be compared.
"""

from __future__ import annotations

import dataclasses

from planner.deconflict import Airspace, Deconfliction, deconflict, footprint
from planner.deconflict.graph_sipp import GraphSIPP
from planner.deconflict.requests import flight_model_durations, flight_requests
from planner.planning import plan
from zsp.scenario import Scenario

__all__ = ["deconflict_scenario", "independent", "plan_json", "GRAPH_FOR_ALL", "LARGE_DEMAND_EXPANSIONS"]

#: Up to this many drones (a fleet's MAVLink system ids) every flight no candidate fits gets the
#: whole-graph search with its default budget; a larger demand (a planning scenario) keeps it for the
#: classes above the least urgent, with :data:`LARGE_DEMAND_EXPANSIONS` states each: the search costs
#: its whole budget for every flight it cannot place, and most flights of a saturated sky are refused.
GRAPH_FOR_ALL = 255
LARGE_DEMAND_EXPANSIONS = 300


def deconflict_scenario(scenario: Scenario, *, strategy: str = "sipp") -> tuple[Deconfliction, Airspace]:
    """The deconflicted plan of every drone of ``scenario`` and the airspace it was placed in."""
    spec, network, winds = scenario.deconfliction, scenario.network, scenario.winds
    plans = plan(scenario.airspace, algorithms=("dijkstra", "pareto"))
    fleet = {name: scenario.aircraft[name] for name in dict.fromkeys(d.aircraft for d in scenario.drones)}
    durations = {name: flight_model_durations(network, aircraft, winds) for name, aircraft in fleet.items()}
    requests = flight_requests(network, plans, spec.windows, durations)
    airspace = Airspace(network.layers, spec.settings.separation)
    large = len(requests) > GRAPH_FOR_ALL
    budget = {"max_expansions": LARGE_DEMAND_EXPANSIONS} if large else {}
    graphs = {name: GraphSIPP(network, airspace, aircraft, spec.settings.conflict_possibility, winds=winds, **budget)
              for name, aircraft in fleet.items()}
    urgent = len(spec.priorities) - 1 if large and len(spec.priorities) > 1 else None
    return deconflict(requests, network.layers, spec.settings, strategy=strategy, airspace=airspace,
                      graph=graphs, graph_below=urgent), airspace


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
