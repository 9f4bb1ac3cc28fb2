"""Fuzzy Dijkstra: the GMIR-optimal path, one array search per origin.

GMIR is additive (the GMIR of a component-wise sum is the sum of the GMIRs), so the GMIR-optimal
path is an ordinary shortest path on the arcs' GMIR values: one ``scipy.sparse.csgraph.dijkstra``
per origin on arrays built once per network. Ties are broken as :mod:`planner._arrays` documents
(fewest arcs, then the lexicographically smallest node-index sequence).

>>> from planner.scenario import load_scenario
>>> net = load_scenario({"name": "four", "layers": [{"name": "low", "altitude_m": 30}],
...     "network": {"nodes": [{"id": i, "lat": 52.0, "lon": 21.0 + i / 1000} for i in range(4)],
...                 "arcs": [{"from": 0, "to": 1, "cost": [5, 1, 2]}, {"from": 1, "to": 3, "cost": [5, 3, 1]},
...                          {"from": 0, "to": 2, "cost": [3, 1, 1]}, {"from": 2, "to": 3, "cost": [8, 1, 1]}]},
...     "drones": []}).network
>>> route = fuzzy_dijkstra_path(net, ("low", 0), ("low", 3))
>>> route.nodes, route.cost, round(route.gmir, 3)
((('low', 0), ('low', 1), ('low', 3)), Triangular(m=10.0, alpha=4.0, beta=3.0), 9.833)
"""

from __future__ import annotations

from collections.abc import Hashable, Iterable

import numpy as np

from planner._arrays import Weight, arc_arrays, open_node_index, path_indices, prepare, shortest_path_tree
from planner.errors import NoPathError, RoutingError
from planner.routes import Route, route_from_nodes

__all__ = ["fuzzy_dijkstra_path", "fuzzy_dijkstra_routes", "shortest_route", "shortest_routes"]


def fuzzy_dijkstra_path(network, source: Hashable, target: Hashable, weight: Weight = "cost") -> Route:
    """The GMIR-optimal route from ``source`` to ``target`` (node keys ``(layer, ground_id)``).

    Raises :class:`~planner.errors.RoutingError` for an unknown or closed node or when ``target``
    cannot be reached.
    """
    return shortest_route(network, source, target, weight, kind="dijkstra")


def fuzzy_dijkstra_routes(
    network, source: Hashable, targets: Iterable[Hashable], weight: Weight = "cost"
) -> dict[Hashable, Route | None]:
    """GMIR-optimal routes from ``source`` to each of ``targets`` (``None`` if unreachable), one search."""
    return shortest_routes(network, source, targets, weight, kind="dijkstra")


def shortest_route(network, source, target, weight: Weight, *, kind: str) -> Route:
    """The one route of :func:`shortest_routes` to ``target``; NoPathError when there is none."""
    route = shortest_routes(network, source, [target], weight, kind=kind)[target]
    if route is None:
        raise NoPathError(f"no open path from {source!r} to {target!r}")
    return route


def shortest_routes(network, source, targets, weight: Weight, *, kind: str) -> dict[Hashable, Route | None]:
    """Shortest routes on GMIR (``kind="dijkstra"``) or on modal values with Bellman–Ford (``"crisp"``)."""
    arrays = arc_arrays(network, weight)
    values = arrays.gmir() if kind == "dijkstra" else arrays.modal()
    negative = np.flatnonzero(values < 0)
    if negative.size:
        i = int(negative[0])
        what = "GMIR" if kind == "dijkstra" else "modal value"
        raise RoutingError(f"arc {arrays.nodes[arrays.tails[i]]!r}->{arrays.nodes[arrays.heads[i]]!r} "
                           f"has a negative {what} {float(values[i])!r}")
    method = "dijkstra" if kind == "dijkstra" else "bellman_ford"
    key = ("prepared", weight, method)
    cache = network._cache if isinstance(weight, str) else {}
    if key not in cache:
        cache[key] = prepare(arrays, values, method)
    start = open_node_index(network, arrays, source)
    ends = [(target, open_node_index(network, arrays, target)) for target in targets]
    dist, pred = shortest_path_tree(arrays, values, cache[key], start, method=method)
    routes: dict[Hashable, Route | None] = {}
    for target, end in ends:
        path = path_indices(pred, start, end)
        if path is None:
            routes[target] = None
            continue
        nodes = [arrays.nodes[i] for i in path]
        extra = {"crisp_cost": float(dist[end])} if kind == "crisp" else {}
        routes[target] = route_from_nodes(network.graph, kind, nodes, weight, **extra)
    return routes
