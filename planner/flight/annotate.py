"""Every planned route gets its flight, and a drone is sent only on a route its battery can fly.

:func:`with_flights` gives each route of each :class:`~planner.planning.DronePlan` its
:class:`~planner.flight.model.FlightEstimate` (``Route.flight``) for the drone's aircraft in the
scenario's winds, all routes of one type at once (:func:`planner.flight.table.annotate_routes`), timed
as the scenario's ``flight.times`` says (by default as ArduCopter flies the mission, :mod:`planner.flight.flown`).
A route whose ``Nec(E <= C)`` is below the scenario's ``flight.min_energy_necessity`` is marked
(``flight.battery_ok`` false); a drone none of whose routes passes gets an error naming the most
certain route's energy interval and the capacity, and keeps its routes so that tables, JSON and
pictures show why. A route over a layer whose wind the aircraft cannot fly against has no flight
(a note says so); when that is every route, the wind is the drone's error.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

from planner.errors import FlightModelError
from planner.flight.flown import mission_times
from planner.flight.table import annotate_routes

__all__ = ["with_flights", "ROUTE_FIELDS"]

#: The fields of a plan that hold routes (``pareto`` a tuple of them).
ROUTE_FIELDS = ("dijkstra", "pareto", "crisp")


def with_flights(scenario, plans: Sequence) -> list:
    """``plans`` with a flight on every route and the battery threshold applied (see the module docstring)."""
    threshold = scenario.flight.min_energy_necessity
    wanted: dict[str, list] = {}
    for p in plans:
        wanted.setdefault(p.drone.aircraft, []).extend(_routes(p))
    flown: dict[str, dict] = {}
    for name, routes in wanted.items():
        unique = list(dict.fromkeys(routes))
        aircraft = scenario.aircraft[name]
        flights = annotate_routes(scenario.network, unique, aircraft, scenario.winds,
                                  times=mission_times(scenario.network, aircraft, scenario.flight))
        flown[name] = {route: route if isinstance(found, FlightModelError) else
                       replace(route, flight=replace(found, min_necessity=threshold))
                       for route, found in zip(unique, flights)}
        flown[name].update({(route, "error"): str(found) for route, found in zip(unique, flights)
                            if isinstance(found, FlightModelError)})
    shared: dict[tuple, tuple] = {}                       # drones sharing a Pareto set keep sharing it
    return [_checked(p, flown.get(p.drone.aircraft, {}), shared, threshold, scenario.aircraft[p.drone.aircraft])
            for p in plans]


def _routes(p) -> list:
    return [r for r in (p.dijkstra, *p.pareto, p.crisp) if r is not None]


def _checked(p, flown: dict, shared: dict, threshold: float, aircraft):
    if not _routes(p):
        return p
    key = (p.drone.aircraft, id(p.pareto))
    if key not in shared:
        shared[key] = tuple(flown[r] for r in p.pareto)
    with_flight = replace(p, dijkstra=p.dijkstra and flown[p.dijkstra], pareto=shared[key],
                          crisp=p.crisp and flown[p.crisp])
    notes = list(p.notes)
    problems = [flown[(r, "error")] for r in _routes(p) if (r, "error") in flown]
    routes = _routes(with_flight)
    estimated = [r for r in routes if r.flight is not None]
    if problems and not estimated:
        return replace(with_flight, error=problems[0], notes=tuple(notes))
    if problems:
        notes.append(f"{len(problems)} of {len(routes)} routes cannot be flown: {problems[0]}")
    error = p.error
    if error is None and not any(r.flight.battery_ok for r in estimated):
        error = _battery_error(estimated, aircraft, threshold)
    return replace(with_flight, error=error, notes=tuple(notes))


def _battery_error(routes: Sequence, aircraft, threshold: float) -> str:
    best = max(routes, key=lambda r: (r.flight.necessity, -r.flight.energy_wh.upper))
    energy = best.flight.energy_wh
    name = best.kind if best.rank is None else f"pareto:{best.rank}"
    return (f"no route is within its battery: the most certain, {name}, needs {energy.lower:.1f} to "
            f"{energy.upper:.1f} Wh (most possibly {_core(energy)} Wh), Nec(E <= C) = {best.flight.necessity:.2f} "
            f"< {threshold:g}, and aircraft {aircraft.name!r} has {aircraft.usable_wh:.1f} Wh usable "
            f"({aircraft.battery_wh:.1f} Wh less {aircraft.reserve_fraction:.0%} reserve)")


def _core(energy) -> str:
    _, a2, a3, _ = energy.corners
    return f"{a2:.1f}" if a2 == a3 else f"{a2:.1f} to {a3:.1f}"
