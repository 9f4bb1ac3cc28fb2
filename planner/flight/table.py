"""The flight model on arrays: every arc of a network at once, routes of whole fleets, energy routing.

:func:`arc_flights` evaluates :mod:`planner.flight.model`'s model for every open arc of a network (in the
order of :func:`planner.search.arrays.arc_arrays`), once per aircraft type and wind, and caches the table
on the network. Then :func:`annotate_routes` gives thousands of routes their fuzzy duration and
energy by gathering and summing rows (plus the takeoff and landing columns),
:func:`route_leg_times` their legs' fuzzy entry and exit times (the deconfliction's input), and
:func:`energy_routes` runs the planners' Dijkstra on the GMIR of the arcs' fuzzy energy. The results
equal the leg-by-leg :func:`planner.flight.model.route_flight` (tests/test_flight_table.py).
"""

from __future__ import annotations

from collections.abc import Hashable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from itertools import chain

import numpy as np

from planner.search.arrays import arc_arrays, open_node_index, path_indices, prepare, route_along, shortest_path_tree
from planner.flight.aircraft import Aircraft
from planner.errors import FlightModelError, RoutingError
from planner.flight.flown import MissionTimes
from planner.flight.model import CALM, FlightEstimate, Wind, _arc_corners, _column, bearing_ranges, fuzzy_from_corners
from planner.search.routes import Route

__all__ = ["ArcFlights", "RouteFlights", "arc_flights", "annotate_routes", "route_leg_times", "energy_weights",
           "energy_routes"]


@dataclass(frozen=True, eq=False)
class ArcFlights:
    """Duration (s) and energy (Wh) corners ``(n_arcs, 4)`` of every open arc, NaN where unflyable."""

    aircraft: Aircraft
    durations: np.ndarray
    energies: np.ndarray
    keys: np.ndarray          # tail * n_nodes + head, sorted: the arcs of arc_arrays(network)

    def energy_gmir(self) -> np.ndarray:
        a1, a2, a3, a4 = self.energies.T
        return (a1 + 2.0 * a2 + 2.0 * a3 + a4) / 6.0


def _wind_key(winds: Mapping[str, Wind] | None) -> tuple:
    return tuple(sorted((winds or {}).items()))


def arc_flights(network, aircraft: Aircraft, winds: Mapping[str, Wind] | None = None) -> ArcFlights:
    """The flight table of ``network`` for ``aircraft`` in ``winds``; cached on the network."""
    key = ("arc_flights", aircraft, _wind_key(winds))
    return network.derived(key, lambda: _build(network, aircraft, dict(winds or {})))


def _build(network, aircraft: Aircraft, winds: dict[str, Wind]) -> ArcFlights:
    arrays = arc_arrays(network)
    graph = network.graph
    nodes = arrays.nodes
    tails, heads = arrays.tails.tolist(), arrays.heads.tolist()
    layers = [nodes[t][0] for t in tails]
    connector = np.array([nodes[t][0] != nodes[h][0] for t, h in zip(tails, heads)], dtype=bool)
    altitude = {layer.name: float(network.altitude(layer.name)) for layer in network.layers}
    rise = np.array([altitude[nodes[h][0]] - altitude[nodes[t][0]] for t, h in zip(tails, heads)], dtype=float)
    if any(wind.from_deg is not None for wind in winds.values()):
        def track(t: int, h: int) -> tuple:
            """As planner.airspace.legs builds it: the street geometry between the nodes' own positions."""
            interior = tuple(graph.edges[nodes[t], nodes[h]].get("geometry") or ())[1:-1]
            return (_at(graph, nodes[t]), *interior, _at(graph, nodes[h]))
        bearings = bearing_ranges([track(t, h) for t, h in zip(tails, heads)])
    else:
        bearings = np.full((len(tails), 2), np.nan)
    durations, energies = _arc_corners(arrays.corners, layers, bearings, connector, rise, aircraft, winds)
    return ArcFlights(aircraft, durations, energies, arrays.tails.astype(np.int64) * arrays.n + arrays.heads)


def _at(graph, node) -> tuple[float, float]:
    data = graph.nodes[node]
    return (float(data["lat"]), float(data["lon"]))


@dataclass(frozen=True, eq=False)
class RouteFlights(Sequence):
    """The flights of many routes as arrays; item ``i`` is route ``i``'s
    :class:`~planner.flight.model.FlightEstimate`, or the :class:`~planner.errors.FlightModelError` of a
    route the aircraft cannot fly (``errors``). ``durations``/``energies`` are corners ``(n, 4)``."""

    durations: np.ndarray
    energies: np.ndarray
    capacity_wh: float
    errors: Mapping[int, FlightModelError]

    def __len__(self) -> int:
        return len(self.durations)

    def __getitem__(self, i):
        if isinstance(i, slice):
            return [self[j] for j in range(*i.indices(len(self)))]
        if i < 0:
            i += len(self)
        if i in self.errors:
            return self.errors[i]
        return FlightEstimate(fuzzy_from_corners(*self.durations[i].tolist()),
                              fuzzy_from_corners(*self.energies[i].tolist()), self.capacity_wh)

    def possibility(self) -> np.ndarray:
        """``Poss(E <= C)`` of every route (NaN for the unflyable), :func:`planner.flight.model.energy_possibility` on arrays."""
        a1, a2 = self.energies[:, 0], self.energies[:, 1]
        c = self.capacity_wh
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(a2 <= c, 1.0, np.where(c <= a1, 0.0, (c - a1) / (a2 - a1)))

    def necessity(self) -> np.ndarray:
        """``Nec(E <= C)`` of every route (NaN for the unflyable), :func:`planner.flight.model.energy_necessity` on arrays."""
        a3, a4 = self.energies[:, 2], self.energies[:, 3]
        c = self.capacity_wh
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(np.isnan(a4), np.nan, np.where(c >= a4, 1.0, np.where(c < a3, 0.0, (c - a3) / (a4 - a3))))


def annotate_routes(network, routes: Sequence, aircraft: Aircraft, winds: Mapping[str, Wind] | None = None, *,
                    times: MissionTimes | None = None) -> RouteFlights:
    """The fuzzy duration and energy of each route (a Route or a node sequence), takeoff to touchdown.

    With ``times`` the durations (and the energies) are those of the autopilot flying the route's
    mission (:mod:`planner.flight.flown`), else the constant-speed model's. A route over a layer whose wind
    the aircraft cannot fly against gets the :class:`~planner.errors.FlightModelError` saying so in its place.
    """
    if not routes:
        return RouteFlights(np.zeros((0, 4)), np.zeros((0, 4)), aircraft.usable_wh, {})
    rows = _RouteRows.of(network, routes, aircraft, winds)
    durations = _sums(rows.durations, rows.first, rows.counts) + (rows.up[0] + rows.down[0])[:, None]
    energies = _sums(rows.energies, rows.first, rows.counts) + (rows.up[1] + rows.down[1])[:, None]
    if times is not None:
        legs = [times.legs(path) for path in rows.paths]
        shifts = [times.shifts(route) for route in legs]
        durations = durations + np.array([shift.sum(axis=0) for shift in shifts])
        energies = energies + np.array([times.energy_shifts(route, shift, winds).sum(axis=0)
                                        for route, shift in zip(legs, shifts)])
    unflyable = np.flatnonzero(np.isnan(durations).any(axis=1)).tolist()
    errors = {i: _unflyable(aircraft, rows.paths[i], dict(winds or {})) for i in unflyable}
    return RouteFlights(durations, energies, aircraft.usable_wh, errors)


def route_leg_times(network, routes: Sequence, aircraft: Aircraft, winds: Mapping[str, Wind] | None = None, *,
                    departure_s: float | Sequence[float] = 0.0, times: MissionTimes | None = None
                    ) -> list[tuple[np.ndarray, np.ndarray]]:
    """:func:`planner.flight.model.leg_times` of many routes at once, as arrays (``times`` as there).

    For each route ``(entry, exit)``: the corners ``(a1, a2, a3, a4)`` of the fuzzy entry and exit
    time (seconds from ``departure_s``, one number or one per route) of each of its legs, in the
    order of :func:`planner.airspace.legs.route_legs` (takeoff column, every arc, landing column), shape
    ``(legs, 4)``; NaN from the first leg the wind forbids on.
    """
    if not routes:
        return []
    rows = _RouteRows.of(network, routes, aircraft, winds)
    starts = rows.first + 2 * np.arange(len(rows.paths))      # each route before has its arcs and two columns
    landing = starts + rows.counts + 1
    durations = np.empty((rows.durations.shape[0] + 2 * len(rows.paths), 4))
    arcs = np.ones(len(durations), dtype=bool)
    arcs[starts] = arcs[landing] = False
    durations[arcs] = rows.durations
    durations[starts], durations[landing] = rows.up[0][:, None], rows.down[0][:, None]
    if times is not None:
        durations += np.concatenate([times.shifts(times.legs(path)) for path in rows.paths])
    sizes = rows.counts + 2
    total = np.cumsum(durations, axis=0)
    before = np.repeat(total[starts] - durations[starts], sizes, axis=0)
    departure = np.broadcast_to(np.asarray(departure_s, dtype=float), (len(starts),))
    exits = total - before + np.repeat(departure, sizes)[:, None]
    entries = exits - durations
    return [(entries[a:a + n], exits[a:a + n]) for a, n in zip(starts.tolist(), sizes.tolist())]


@dataclass(frozen=True, eq=False)
class _RouteRows:
    """The table rows of every arc of every route (route ``i``'s ``counts[i]`` from ``first[i]``) and
    the crisp ``(durations, energies)`` of their takeoff (``up``) and landing (``down``) columns."""

    paths: list
    durations: np.ndarray
    energies: np.ndarray
    first: np.ndarray
    counts: np.ndarray
    up: tuple[np.ndarray, np.ndarray]
    down: tuple[np.ndarray, np.ndarray]

    @classmethod
    def of(cls, network, routes: Sequence, aircraft: Aircraft, winds: Mapping[str, Wind] | None) -> _RouteRows:
        table = arc_flights(network, aircraft, winds)
        arrays = arc_arrays(network)
        lookup = arrays.index.__getitem__
        paths = [tuple(getattr(route, "nodes", route)) for route in routes]
        counts = np.fromiter(map(len, paths), dtype=np.int64, count=len(paths)) - 1
        flat = np.fromiter(map(lookup, chain.from_iterable(paths)), dtype=np.int64,
                           count=int(counts.sum()) + len(paths))
        starts = np.concatenate([[0], np.cumsum(counts + 1)[:-1]])
        tails = np.delete(flat, starts + counts)              # every node but each path's last
        heads = np.delete(flat, starts)                       # every node but each path's first
        wanted = tails * arrays.n + heads
        position = np.minimum(np.searchsorted(table.keys, wanted), max(table.keys.size - 1, 0))
        found = table.keys[position] == wanted if table.keys.size else np.zeros(wanted.size, dtype=bool)
        if not found.all():
            bad = int(np.argmin(found))
            raise RoutingError(f"route: no open arc {arrays.nodes[tails[bad]]!r} -> {arrays.nodes[heads[bad]]!r}")
        altitude = {layer.name: float(network.altitude(layer.name)) for layer in network.layers}
        up = np.array([altitude[p[0][0]] - network.ground(p[0]) for p in paths])
        down = np.array([network.ground(p[-1]) - altitude[p[-1][0]] for p in paths])
        return cls(paths, table.durations[position], table.energies[position], starts - np.arange(len(paths)), counts,
                   _column(up, np.zeros(len(paths), dtype=bool), aircraft),
                   _column(down, np.ones(len(paths), dtype=bool), aircraft))


def _sums(rows: np.ndarray, first: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """Per-path sums of consecutive ``rows``: path ``i`` owns ``counts[i]`` rows from ``first[i]``."""
    sums = np.zeros((first.size, rows.shape[1]))
    some = counts > 0
    if rows.size:
        sums[some] = np.add.reduceat(rows, first[some], axis=0)
    return sums


def _unflyable(aircraft: Aircraft, path: Sequence, winds: dict[str, Wind]) -> FlightModelError:
    layer = next(node[0] for node in path if winds.get(node[0], CALM).speed_m_s.upper >= aircraft.max_speed_m_s)
    return FlightModelError(f"aircraft {aircraft.name!r} cannot fly layer {layer!r}: wind up to "
                            f"{winds[layer].speed_m_s.upper:g} m/s is not below its maximum airspeed "
                            f"{aircraft.max_speed_m_s:g} m/s")


def energy_weights(network, aircraft: Aircraft, winds: Mapping[str, Wind] | None = None) -> tuple[np.ndarray, object]:
    """The arcs' energy GMIR for ``aircraft`` in ``winds`` (``inf`` where the wind forbids an arc)
    and what Dijkstra needs of them; built once per network, aircraft and winds."""
    def build():
        values = arc_flights(network, aircraft, winds).energy_gmir()
        weights = np.where(np.isnan(values), np.inf, values)
        return weights, prepare(arc_arrays(network), weights, "dijkstra")
    return network.derived(("energy weights", aircraft, _wind_key(winds)), build)


def energy_routes(network, source: Hashable, targets: Iterable[Hashable], aircraft: Aircraft,
                  winds: Mapping[str, Wind] | None = None, *, kind: str = "dijkstra") -> dict[Hashable, Route | None]:
    """Routes from ``source`` minimising the GMIR of the fuzzy energy (arcs the wind forbids left out).

    The planners' Dijkstra and tie-break (:mod:`planner.search.arrays`) on the energy table; the takeoff
    and landing columns are the same for every path between two nodes, so arcs suffice. Each route's
    ``cost`` stays the fuzzy length cost of its arcs (the energy is :func:`annotate_routes`').
    """
    arrays = arc_arrays(network)
    weights, prepared = energy_weights(network, aircraft, winds)
    start = open_node_index(arrays, source)
    ends = [(target, open_node_index(arrays, target)) for target in targets]
    _, pred = shortest_path_tree(arrays, weights, prepared, start, targets=[end for _, end in ends], scratch=True)
    routes: dict[Hashable, Route | None] = {}
    for target, end in ends:
        path = path_indices(pred, start, end)
        routes[target] = None if path is None else route_along(arrays, kind, path)
    return routes
