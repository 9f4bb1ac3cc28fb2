"""Flight requests from planned drones: candidate routes as 3-D legs with their fuzzy leg durations.

A drone's candidates, best first: its ranked non-dominated (Pareto) routes, its GMIR Dijkstra route
when it is not one of them, then the same trip starting and ending on each other layer (GMIR
Dijkstra there, one search per distinct origin). On heading layers (``network.by_heading``) a route's
layer changes at its origin and destination are folded into its takeoff and landing. The leg
durations come from the flight model, passed in as ``durations(legs) -> tuple of fuzzy seconds``;
this module computes no time itself.
Given the drones' batteries (:class:`~planner.deconflict.energy.Battery`), each request carries its
own and each candidate its route's fuzzy energy, so that the placement checks both. With a
:class:`~planner.deconflict.resync.Resync`, each candidate gets its sync points
(:func:`~planner.deconflict.resync.sync_points`) and the leg times of a drone that stops there,
``durations(legs, stops)``.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from planner.deconflict.energy import Battery
from planner.deconflict.planner import Candidate, FlightRequest, hover_points
from planner.deconflict.resync import Resync, sync_points
from planner.flight.flown import MissionTimes
from planner.search.dijkstra import fuzzy_dijkstra_routes
from planner.errors import FlightModelError, RoutingError
from planner.fuzzy import Fuzzy
from planner.flight.model import fuzzy_from_corners, leg_flights, unflyable_error
from planner.flight.table import arc_flights
from planner.airspace.legs import LegBuilder
from planner.search.arrays import arc_arrays
from planner.search.routes import Route, route_from_nodes

__all__ = ["Window", "flight_requests", "flight_model_durations"]

Durations = Callable[..., Sequence[Fuzzy]]     # durations(legs, stops=()): the legs' fuzzy times


@dataclass(frozen=True, slots=True)
class Window:
    """A drone's requested departure window (seconds from the scenario start) and priority rank."""

    earliest_s: float = 0.0
    latest_s: float = 900.0
    priority: int = 0


def flight_model_durations(network, aircraft, winds=None, *, times: MissionTimes | None = None,
                           hover_nodes: frozenset = frozenset()) -> Durations:
    """``durations(legs)`` from the flight model's table of every arc (planner.flight.table), for fleets.

    The same numbers as :func:`planner.flight.model.leg_flights` leg by leg, looked up instead of recomputed:
    arcs by their row in the table, takeoff and landing columns once per kind and altitudes. With
    ``times``, ``legs`` are a whole route's and their durations the autopilot's
    (:meth:`planner.flight.flown.MissionTimes.shifted`), the legs next to a node of ``hover_nodes``
    with the range of flying through and stopping to hover, those next to the heads of the legs
    ``stops`` (sync points) with the times of a stop (the constant-speed model knows no stops).
    """
    table = arc_flights(network, aircraft, winds)
    arrays = arc_arrays(network)
    rows = {int(key): i for i, key in enumerate(table.keys.tolist())}
    by_arc: dict[tuple, Fuzzy] = {}
    columns: dict[tuple, Fuzzy] = {}

    def arc(leg) -> Fuzzy:
        row = rows.get(arrays.index[leg.tail] * arrays.n + arrays.index[leg.head])
        if row is None:
            raise RoutingError(f"route: no open arc {leg.tail!r} -> {leg.head!r}")
        corners = table.durations[row]
        if not np.isfinite(corners).all():                       # the table marks an unflyable arc with NaN
            raise unflyable_error(aircraft, leg, winds or {})
        found = by_arc[leg.tail, leg.head] = fuzzy_from_corners(*corners.tolist())
        return found

    def column(leg) -> Fuzzy:
        key = (leg.kind, leg.altitude_from_m, leg.altitude_to_m)
        if key not in columns:
            columns[key] = leg_flights([leg], aircraft, winds)[0][0]
        return columns[key]

    def durations(legs: Sequence, stops: Sequence[int] = ()) -> list[Fuzzy]:
        found = [column(leg) if leg.cost is None else by_arc.get((leg.tail, leg.head)) or arc(leg) for leg in legs]
        return found if times is None else times.shifted(legs, found, hover_points(legs, hover_nodes), stops)

    return durations


def flight_requests(network, plans: Sequence, windows: Mapping[str, Window],
                    durations: Durations | Mapping[str, Durations], *, other_layers: bool = True,
                    batteries: Mapping[str, Battery] | None = None,
                    resync: Resync | Mapping[str, Resync] | None = None) -> list[FlightRequest]:
    """One :class:`FlightRequest` per drone plan (a failed plan gets no candidates and is refused).

    ``durations`` is one function for every drone, or one per aircraft name, taken by each drone's
    ``aircraft`` (a fleet of several types). A route the aircraft cannot fly (a layer's wind reaches
    its top speed: :class:`~planner.errors.FlightModelError`) is no candidate; a request left without
    any says why (the plan's error, else the first such route's) in ``FlightRequest.reason``.
    ``batteries`` (by aircraft name) gives each request its drone's battery and each candidate its
    route's energy (:meth:`~planner.deconflict.energy.Battery.route_energies`, once per aircraft).
    ``resync`` (one for every drone, or by drone id, a drone not there never syncs) gives each candidate its
    sync points and times it as stopping there; its energy then also pays, at the power of holding
    position, the time the stops add to each leg's longest.
    """
    extra = _other_layer_routes(network, plans) if other_layers else {}
    route_legs = LegBuilder(network)
    wanted = [(plan, _routes(network, plan, extra)) for plan in plans]
    energies = _energies(network, wanted, batteries or {})
    requests = []
    for plan, routes in wanted:
        window = windows.get(plan.drone.id, Window())
        timed = durations[plan.drone.aircraft] if isinstance(durations, Mapping) else durations
        syncing = resync.get(plan.drone.id) if isinstance(resync, Mapping) else resync
        battery = (batteries or {}).get(plan.drone.aircraft)
        candidates, unflyable = [], []
        for route in routes:
            legs = route_legs(route)
            try:
                times = tuple(timed(legs))
            except FlightModelError as exc:
                unflyable.append(str(exc))
                continue
            if len(times) != len(legs):
                raise RoutingError(f"drone {plan.drone.id!r}: the flight model gave {len(times)} durations "
                                   f"for {len(legs)} legs")
            energy = energies.get((plan.drone.aircraft, route))
            syncs = sync_points(legs, times, syncing) if syncing is not None else ()
            if syncs:
                through, times = times, tuple(timed(legs, syncs))
                if energy is not None and battery is not None:
                    energy = energy + battery.hover_energy_wh(legs, [max(s.upper - t.upper, 0.0)
                                                                     for s, t in zip(times, through)])
            label = f"{route.kind}:{route.rank}" if route.rank else route.kind
            candidates.append(Candidate(legs, times, label=f"{label}@{route.nodes[0][0]}", route=route,
                                        energy_wh=energy, syncs=syncs))
        reason = None if candidates else plan.error or next(iter(unflyable), None)
        requests.append(FlightRequest(plan.drone.id, tuple(candidates), window.earliest_s, window.latest_s,
                                      window.priority, plan.drone.aircraft, reason, battery))
    return requests


def _routes(network, plan, extra: Mapping[str, list]) -> list:
    """A plan's candidate routes, best first: its Pareto set, its Dijkstra route, the other layers'
    (on heading layers each taking off to its first arc's layer and landing from its last's, once)."""
    routes = [] if plan.error else list(plan.pareto)
    if not plan.error and plan.dijkstra is not None and all(r.nodes != plan.dijkstra.nodes for r in routes):
        routes.append(plan.dijkstra)
    routes += extra.get(plan.drone.id, [])
    if not network.by_heading:
        return routes
    direct = {}
    for route in routes:
        route = _direct_ends(network, route)
        direct.setdefault(route.nodes, route)
    return list(direct.values())


def _direct_ends(network, route: Route) -> Route:
    """``route`` without its layer changes on the spot at its origin and its destination: a drone takes off
    straight to its first arc's layer and lands from its last's (where heading layers put them)."""
    nodes = route.nodes
    first, last = 0, len(nodes) - 1
    while first < last and nodes[first][1] == nodes[first + 1][1]:
        first += 1
    while last > first and nodes[last][1] == nodes[last - 1][1]:
        last -= 1
    if (first, last) == (0, len(nodes) - 1):
        return route
    return route_from_nodes(network.graph, route.kind, nodes[first:last + 1], possibility=route.possibility,
                            rank=route.rank)


def _energies(network, wanted: Sequence[tuple], batteries: Mapping[str, Battery]) -> dict[tuple, Fuzzy | None]:
    """``(aircraft name, route) -> energy`` of every candidate route, one batch per aircraft with a battery."""
    by_type: dict[str, dict] = {}
    for plan, routes in wanted:
        if plan.drone.aircraft in batteries:
            by_type.setdefault(plan.drone.aircraft, {}).update(dict.fromkeys(routes))
    found = {}
    for name, routes in by_type.items():
        for route, energy in zip(routes, batteries[name].route_energies(network, list(routes))):
            found[name, route] = energy
    return found


def _other_layer_routes(network, plans) -> dict[str, list]:
    """Per drone, its GMIR routes on every other layer, one Dijkstra per (layer, origin)."""
    groups: dict[tuple, list] = {}
    for plan in plans:
        if plan.error:
            continue
        drone = plan.drone
        for layer in network.layers:
            if layer.name == drone.layer:
                continue
            source, target = (layer.name, drone.origin), (layer.name, drone.destination)
            graph = network.graph
            if any(node not in graph or graph.nodes[node].get("closed") for node in (source, target)):
                continue
            groups.setdefault(source, []).append((drone.id, target))
    found: dict[str, list] = {}
    for source, wanted in groups.items():
        routes = fuzzy_dijkstra_routes(network, source, [target for _, target in wanted])
        for drone_id, target in wanted:
            if routes[target] is not None:
                found.setdefault(drone_id, []).append(routes[target])
    return found
