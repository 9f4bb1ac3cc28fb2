"""Plan every drone of a scenario: GMIR Dijkstra, ranked Pareto routes and the crisp baseline.

A drone whose origin or destination is unknown, closed or unreachable gets an ``error`` message;
the other drones are still planned. The work is shared: one tree per distinct origin serves the
Dijkstra and crisp routes of all its drones, one Pareto search per distinct (origin, destination)
pair, and the Pareto searches to one destination share its lower bounds. The searches run as a
batch (:mod:`planner.batch`): here, on local worker processes or on a Dask cluster, with the same
plans either way. Dijkstra minimises the GMIR of the fuzzy length, or with the ``energy``
objective that of the fuzzy energy of the drone's aircraft. Every route then gets its fuzzy flight
time and energy, and a drone whose battery can fly none of its routes gets an error
(:mod:`planner.flight.annotate`).

A drone takes off and lands on its layer, unless the column from the ground up to that layer at
its origin (or destination) crosses a no-fly volume (``column_closed_by``): then it uses the open
layer nearest in altitude, with a note, or gets an error naming the volume. With ``returns`` each
drone also gets a planned way back (:attr:`DronePlan.back`): the GMIR-best route from where it
arrived to its origin, on the same airways under the same rules, for missions that come home.
"""

from __future__ import annotations

import json
from collections.abc import Hashable, Iterable
from dataclasses import dataclass

import shapely

from planner.search.arrays import arc_arrays
from planner.search.trees import GMIR, MODAL, Metric, prepared_values, shortest_routes
from planner.batch import Progress, run_tasks
from planner.errors import RoutingError
from planner.search.pareto import (
    DEFAULT_LABEL_BUDGET, DEFAULT_MAX_PATHS, DEFAULT_TIME_BUDGET, ParetoSet, pareto_routes_to, search_arrays,
)
from planner.flight.fields import OBJECTIVES
from planner.flight.annotate import with_flights
from planner.flight.table import energy_routes, energy_weights
from planner.search.options import ALGORITHMS
from planner.search.routes import Route
from planner.scenario import Drone, Scenario

__all__ = ["DronePlan", "Plans", "plan", "plan_batch", "ALGORITHMS", "algorithm_of"]

_METRICS: dict[str, Metric] = {"dijkstra": GMIR, "crisp": MODAL}
#: Sources per Pareto task: the bounds of a destination are computed once per task.
_SOURCES_PER_TASK = 8


@dataclass(frozen=True, slots=True)
class DronePlan:
    """The routes of one drone; ``error`` is set when it cannot be planned (the routes then empty) or
    when its battery can fly none of them (the routes kept, each with its ``flight``).

    ``notes`` carries warnings such as a Pareto list cut short by ``max_paths`` or a budget;
    ``pareto_stopped_by`` names that limit (``None`` when the set is complete or not planned) and
    ``pareto_limit`` its value; ``back`` is the planned way home (``plan(returns=True)``).
    """

    drone: Drone
    error: str | None
    dijkstra: Route | None = None
    pareto: tuple[Route, ...] = ()
    crisp: Route | None = None
    notes: tuple[str, ...] = ()
    pareto_stopped_by: str | None = None
    pareto_limit: float | None = None
    back: Route | None = None

    def route(self, spec: str) -> Route:
        """The route named by ``"dijkstra"``, ``"crisp"``, ``"pareto"`` (rank 1) or ``"pareto:k"``."""
        if self.error:
            raise RoutingError(f"drone {self.drone.id!r}: {self.error}")
        name, _, rank_text = spec.partition(":")
        if name in ("dijkstra", "crisp") and not rank_text:
            route = getattr(self, name)
            if route is None:
                raise RoutingError(f"drone {self.drone.id!r}: no {name} route was planned")
            return route
        if name != "pareto":
            raise RoutingError(f"unknown route {spec!r}; use dijkstra, crisp, pareto or pareto:K")
        try:
            rank = int(rank_text) if rank_text else 1
        except ValueError:
            raise RoutingError(f"route {spec!r}: the Pareto rank must be an integer") from None
        if not 1 <= rank <= len(self.pareto):
            count = len(self.pareto)
            raise RoutingError(f"drone {self.drone.id!r}: route {spec!r}: there {'is' if count == 1 else 'are'} {count} "
                               f"Pareto route{'' if count == 1 else 's'}")
        return self.pareto[rank - 1]


def algorithm_of(spec: str) -> str:
    """The algorithm that plans a route spec: ``"pareto:3"`` → ``"pareto"``, ``"crisp"`` → ``"crisp"``."""
    return spec.partition(":")[0]


@dataclass(frozen=True, slots=True)
class Plans:
    """The plans of a batch, in scenario order, and the peak memory (MB) of each process that planned."""

    plans: list[DronePlan]
    peak_rss_mb: dict[str, float]


def plan(scenario: Scenario, **options) -> list[DronePlan]:
    """Plan every drone of ``scenario`` with the chosen algorithms, in scenario order (see :func:`plan_batch`)."""
    return plan_batch(scenario, **options).plans


def plan_batch(
    scenario: Scenario,
    *,
    algorithms: Iterable[str] = ALGORITHMS,
    all_paths: bool = False,
    max_paths: int | None = DEFAULT_MAX_PATHS,
    label_budget: int | None = DEFAULT_LABEL_BUDGET,
    time_budget: float | None = DEFAULT_TIME_BUDGET,
    objective: str | None = None,
    workers: int = 1,
    dask=None,
    progress: Progress | None = None,
    returns: bool = False,
) -> Plans:
    """Plan every drone of ``scenario``: here, on ``workers`` local processes, or on the Dask cluster
    ``dask`` (a scheduler address or a ``distributed.Client``); ``progress(done, total)`` counts searches.

    ``objective`` (``"length"`` or ``"energy"``, default the scenario's ``flight.objective``) is what
    Dijkstra minimises. The budgets hold per Pareto search (see :func:`planner.search.pareto.pareto_routes`);
    a time budget depends on the machine, so only a batch without one is sure to give the same plans
    everywhere. With ``returns`` every drone also gets its way back (``DronePlan.back``); a drone
    that cannot get back gets an error.
    """
    algorithms = tuple(algorithms)
    unknown = sorted(set(algorithms) - set(ALGORITHMS))
    if unknown:
        raise RoutingError(f"unknown algorithm {unknown[0]!r}; algorithms are {list(ALGORITHMS)}")
    objective = scenario.flight.objective if objective is None else objective
    if objective not in OBJECTIVES:
        raise RoutingError(f"unknown objective {objective!r}; objectives are {list(OBJECTIVES)}")
    network = scenario.network
    ends, errors, notes = {}, {}, {}
    for drone in scenario.drones:
        found_ends = _endpoints(network, drone)
        if isinstance(found_ends, str):
            errors[drone.id] = found_ends
        else:
            ends[drone.id], notes[drone.id] = found_ends[:2], found_ends[2]
    plannable = [drone for drone in scenario.drones if drone.id in ends]
    energy = "dijkstra" in algorithms and objective == "energy"
    metrics = tuple(name for name in ALGORITHMS if name in _METRICS and name in algorithms
                    and not (name == "dijkstra" and energy))
    pareto_options = {"all_paths": all_paths, "max_paths": max_paths, "label_budget": label_budget,
                      "time_budget": time_budget}
    tasks: list = []
    if plannable and metrics:
        origins: dict[tuple, dict[tuple, None]] = {}
        for drone in plannable:
            source, target = ends[drone.id]
            origins.setdefault(source, {})[target] = None
        tasks += [_Trees(source, tuple(targets), metrics) for source, targets in origins.items()]
    if plannable and energy:
        for kind in dict.fromkeys(drone.aircraft for drone in plannable):
            origins = {}
            for drone in plannable:
                if drone.aircraft == kind:
                    source, target = ends[drone.id]
                    origins.setdefault(source, {})[target] = None
            tasks += [_EnergyTrees(source, tuple(targets), kind, scenario.aircraft[kind], scenario.winds)
                      for source, targets in origins.items()]
    if plannable and "pareto" in algorithms:
        destinations: dict[tuple, dict[tuple, None]] = {}
        for drone in plannable:
            source, target = ends[drone.id]
            destinations.setdefault(target, {})[source] = None
        for target, sources in destinations.items():
            sources = tuple(sources)
            tasks += [_ParetoSets(target, sources[i:i + _SOURCES_PER_TASK], pareto_options)
                      for i in range(0, len(sources), _SOURCES_PER_TASK)]
    if plannable and returns:                              # the ways back: GMIR trees from each destination
        backs: dict[tuple, dict[tuple, None]] = {}
        for drone in plannable:
            source, target = ends[drone.id]
            backs.setdefault(target, {})[source] = None
        tasks += [_Trees(target, tuple(sources), ("dijkstra",)) for target, sources in backs.items()]
    shipped = network
    if tasks and (workers > 1 or dask is not None):          # built once: forked, or sent without the graph
        with network.noting_derived() as needed:
            _prepare(network, metrics + (("dijkstra",) if returns and "dijkstra" not in metrics else ()),
                     "pareto" in algorithms,
                     [(scenario.aircraft[kind], scenario.winds) for kind in dict.fromkeys(d.aircraft for d in plannable)]
                     if energy else [])
        shipped = network if dask is None else network.without_graph(needed)
    batch = run_tasks(shipped, tasks, workers=workers, dask=dask, progress=progress)
    found: dict[tuple, object] = {}
    for result in batch.results:
        found.update(result)
    plans = []
    for drone in scenario.drones:
        if drone.id in errors:
            plans.append(DronePlan(drone, errors[drone.id]))
            continue
        source, target = ends[drone.id]
        routes = {name: found[name, source, target] for name in metrics}
        if energy:
            routes["dijkstra"] = found["energy", drone.aircraft, source, target]
        pareto: ParetoSet | None = found["pareto", source, target] if "pareto" in algorithms else None
        if any(route is None for route in routes.values()) or ("pareto" in algorithms and pareto is None):
            plans.append(DronePlan(drone, _unreachable(network, drone, source, target)))
            continue
        back = found["dijkstra", target, source] if returns else None
        if returns and back is None:
            plans.append(DronePlan(drone, "no way back: " + _unreachable(network, drone, target, source)))
            continue
        cut = pareto is not None and not pareto.complete
        plans.append(DronePlan(drone, None, routes.get("dijkstra"), pareto.routes if pareto else (),
                               routes.get("crisp"), notes[drone.id] + ((pareto.message,) if cut else ()),
                               pareto.stopped_by if cut else None, pareto.limit if cut else None, back))
    return Plans(with_flights(scenario, plans), batch.peak_rss_mb)


@dataclass(frozen=True, slots=True)
class _Trees:
    """A batch task: one tree per metric from ``source``, the routes to ``targets``."""

    source: Hashable
    targets: tuple
    metrics: tuple[str, ...]

    def __call__(self, network) -> dict[tuple, Route | None]:
        found = {}
        for name in self.metrics:
            routes = shortest_routes(network, self.source, self.targets, "cost", _METRICS[name])
            found.update({(name, self.source, target): route for target, route in routes.items()})
        return found


@dataclass(frozen=True, slots=True)
class _EnergyTrees:
    """A batch task: the energy-optimal routes of aircraft ``kind`` from ``source`` to ``targets``."""

    source: Hashable
    targets: tuple
    kind: str
    aircraft: object
    winds: object

    def __call__(self, network) -> dict[tuple, Route | None]:
        routes = energy_routes(network, self.source, self.targets, aircraft=self.aircraft, winds=self.winds)
        return {("energy", self.kind, self.source, target): route for target, route in routes.items()}


@dataclass(frozen=True, slots=True)
class _ParetoSets:
    """A batch task: the Pareto sets from each of ``sources`` to ``target``, its bounds computed once."""

    target: Hashable
    sources: tuple
    options: dict

    def __call__(self, network) -> dict[tuple, ParetoSet | None]:
        sets = pareto_routes_to(network, self.sources, self.target, **self.options)
        return {("pareto", source, self.target): found for source, found in sets.items()}


def _prepare(network, metrics: tuple[str, ...], pareto: bool, flights: list[tuple]) -> None:
    """Build the arrays the tasks use, so that workers inherit them (fork) or receive them with the
    network (Dask), which has no graph to build them from; ``flights`` holds the ``(aircraft,
    winds)`` of the energy trees."""
    arc_arrays(network)
    for name in metrics:
        prepared_values(network, "cost", _METRICS[name])
    if pareto:
        search_arrays(network, "cost")
    for aircraft, winds in flights:
        energy_weights(network, aircraft, winds)


def _endpoints(network, drone: Drone) -> tuple[tuple, tuple, tuple[str, ...]] | str:
    """``(source, target, notes)`` for the drone, or the error that stops it from being planned."""
    picked, notes = [], []
    for role, ground_id in (("origin", drone.origin), ("destination", drone.destination)):
        node = (drone.layer, ground_id)
        if node not in network.graph:
            return f"{role} node {ground_id!r} not in network{_id_hint(network, drone.layer, ground_id)}"
        data = network.graph.nodes[node]
        volume = data.get("column_closed_by")
        if volume is None and data.get("closed"):
            return f"{role} node {ground_id!r} is closed on layer {drone.layer!r}"
        if volume is not None:
            column = "takeoff" if role == "origin" else "landing"
            other = _open_column_layer(network, ground_id, drone.layer)
            if other is None:
                return (f"the {column} column at {role} {ground_id!r} crosses no-fly volume {volume!r} "
                        f"on every layer")
            notes.append(f"the {column} column at {role} {ground_id!r} to layer {drone.layer!r} crosses "
                         f"no-fly volume {volume!r}; the drone uses layer {other!r} there")
            node = (other, ground_id)
        picked.append(node)
    if drone.origin == drone.destination:
        return f"origin and destination are the same node {drone.origin!r}"
    return picked[0], picked[1], tuple(notes)


def _id_hint(network, layer: str, ground_id) -> str:
    """A hint when the id is there spelt as text (street ids are strings) or as a number, or when the
    street import left it out (:func:`planner.airspace.streets.read_streets`: its graph's attributes: outside
    its bbox, outside the largest component, a shape point)."""
    for other in (str(ground_id), int(ground_id) if str(ground_id).isdigit() else None):
        if other is not None and other != ground_id and (layer, other) in network.graph:
            kind = "text" if isinstance(other, str) else "numbers"
            return f" (the network has {other!r}: its ids are {kind}, write it as {json.dumps(other)})"
    streets = network.graph.graph
    if str(ground_id) in streets.get("outside_bbox", ()):
        return f" (outside network.bbox {list(streets['bbox'])}: the import kept only the streets inside it)"
    if str(ground_id) in streets.get("dropped_nodes", ()):
        return " (network.largest_scc dropped it: it is outside the largest strongly connected component of the streets)"
    if str(ground_id) in streets.get("shape_points", ()):
        return " (a shape point of a street: the network's nodes are the streets' intersections and dead ends)"
    return ""


def _open_column_layer(network, ground_id, layer: str) -> str | None:
    """The layer nearest in altitude to ``layer`` (lower first) whose column at ``ground_id`` is open."""
    own = network.altitude(layer)
    for candidate in sorted(network.layers, key=lambda c: (abs(c.altitude_m - own), c.altitude_m)):
        data = network.graph.nodes.get((candidate.name, ground_id))
        if data is not None and not data.get("closed") and data.get("column_closed_by") is None:
            return candidate.name
    return None


def _unreachable(network, drone: Drone, source: tuple, target: tuple) -> str:
    """Why the drone cannot get from ``source`` to ``target``, naming the no-fly volumes in the way."""
    if (source[1], target[1]) == (drone.origin, drone.destination) and source[0] == target[0] == drone.layer:
        text = f"destination {target[1]!r} unreachable from origin {source[1]!r} on layer {drone.layer!r}"
    else:
        text = f"{target[1]!r} on layer {target[0]!r} unreachable from {source[1]!r} on layer {source[0]!r}"
    volumes = _blocking_volumes(network, source)
    return text + (f"; closed by no-fly volume(s) {', '.join(map(repr, volumes))}" if volumes else "")


def _blocking_volumes(network, source: tuple) -> list[str]:
    """The no-fly volumes that close an arc leaving the part of the network open to ``source``."""
    if not network.volumes:
        return []
    graph = network.graph
    reached, stack = {source}, [source]
    while stack:
        for _, head, closed in graph.out_edges(stack.pop(), data="closed"):
            if not closed and head not in reached:
                reached.add(head)
                stack.append(head)
    frontier = [(tail, head) for tail in reached for _, head, closed in graph.out_edges(tail, data="closed")
                if closed]
    names = []
    for tail, head in frontier:
        track = shapely.LineString([(lon, lat) for lat, lon in graph.edges[tail, head]["geometry"]])
        low, high = sorted((network.altitude(tail[0]), network.altitude(head[0])))
        names += [v.name for v in network.volumes if v.overlaps(low, high) and v.shape.intersects(track)]
    return sorted(set(names))
