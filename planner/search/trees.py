"""The one-origin search shared by GMIR Dijkstra and the crisp baseline: a shortest-path tree on
one per-arc value, and the routes read off it.

A :class:`Metric` says what is minimised (GMIR with scipy's Dijkstra, modal values with
Bellman–Ford); :func:`shortest_routes` is the kernel the public planners in :mod:`planner.search.dijkstra`
and :mod:`planner.search.crisp` call, each with its own metric.
"""

from __future__ import annotations

from collections.abc import Callable, Hashable, Iterable
from dataclasses import dataclass

import numpy as np

from planner.search.arrays import (
    ArcArrays, Weight, arc_arrays, open_node_index, path_indices, per_weight, prepare, route_along,
    shortest_path_tree,
)
from planner.errors import NoPathError, RoutingError
from planner.search.routes import Route, RouteKind

__all__ = ["Metric", "GMIR", "MODAL", "prepared_values", "shortest_routes", "shortest_route"]


@dataclass(frozen=True, slots=True)
class Metric:
    """What a single-route planner minimises: per-arc ``values`` searched with ``method``."""

    kind: RouteKind                             # the kind of the routes found
    name: str                                   # what the value is called in error messages
    values: Callable[[ArcArrays], np.ndarray]
    method: str                                 # "dijkstra" (scipy) or "bellman_ford" (vectorised passes)
    crisp_cost: bool                            # whether routes carry the minimised sum as crisp_cost


GMIR = Metric("dijkstra", "GMIR", ArcArrays.gmir, "dijkstra", crisp_cost=False)
MODAL = Metric("crisp", "modal value", ArcArrays.modal, "bellman_ford", crisp_cost=True)


def shortest_routes(
    network, source: Hashable, targets: Iterable[Hashable], weight: Weight, metric: Metric
) -> dict[Hashable, Route | None]:
    """The ``metric``-shortest routes from ``source`` to each of ``targets`` (``None`` if unreachable)."""
    arrays = arc_arrays(network, weight)
    values, prepared = prepared_values(network, weight, metric)
    start = open_node_index(arrays, source)
    ends = [(target, open_node_index(arrays, target)) for target in targets]
    dist, pred = shortest_path_tree(arrays, values, prepared, start, method=metric.method,
                                    targets=[end for _, end in ends], scratch=True)
    routes: dict[Hashable, Route | None] = {}
    for target, end in ends:
        path = path_indices(pred, start, end)
        if path is None:
            routes[target] = None
            continue
        extra = {"crisp_cost": float(dist[end])} if metric.crisp_cost else {}
        routes[target] = route_along(arrays, metric.kind, path, **extra)
    return routes


def prepared_values(network, weight: Weight, metric: Metric) -> tuple[np.ndarray, object]:
    """The arcs' ``metric`` values and what the search needs of them, built once per network and weight."""
    arrays = arc_arrays(network, weight)
    values = per_weight(network, weight, f"{metric.name} values", lambda: metric.values(arrays))
    negative = np.flatnonzero(values < 0)
    if negative.size:
        i = int(negative[0])
        raise RoutingError(f"arc {arrays.nodes[arrays.tails[i]]!r}->{arrays.nodes[arrays.heads[i]]!r} "
                           f"has a negative {metric.name} {float(values[i])!r}")
    prepared = per_weight(network, weight, f"prepared {metric.method}", lambda: prepare(arrays, values, metric.method))
    return values, prepared


def shortest_route(network, source: Hashable, target: Hashable, weight: Weight, metric: Metric) -> Route:
    """The one route of :func:`shortest_routes` to ``target``; NoPathError when there is none."""
    route = shortest_routes(network, source, [target], weight, metric)[target]
    if route is None:
        raise NoPathError(f"no open path from {source!r} to {target!r}")
    return route
