"""Fuzzy Dijkstra: the GMIR-optimal path, one array search per origin.

GMIR is additive (the GMIR of a component-wise sum is the sum of the GMIRs), so the GMIR-optimal
path is an ordinary shortest path on the arcs' GMIR values: one ``scipy.sparse.csgraph.dijkstra``
per origin on arrays built once per network. Ties are broken as :mod:`planner.search.arrays` documents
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

from planner.search.arrays import Weight
from planner.search.trees import GMIR, shortest_route, shortest_routes
from planner.search.routes import Route

__all__ = ["fuzzy_dijkstra_path", "fuzzy_dijkstra_routes"]


def fuzzy_dijkstra_path(network, source: Hashable, target: Hashable, weight: Weight = "cost") -> Route:
    """The GMIR-optimal route from ``source`` to ``target`` (node keys ``(layer, ground_id)``).

    Raises :class:`~planner.errors.RoutingError` for an unknown or closed node or when ``target``
    cannot be reached.
    """
    return shortest_route(network, source, target, weight, GMIR)


def fuzzy_dijkstra_routes(
    network, source: Hashable, targets: Iterable[Hashable], weight: Weight = "cost"
) -> dict[Hashable, Route | None]:
    """GMIR-optimal routes from ``source`` to each of ``targets`` (``None`` if unreachable), one search."""
    return shortest_routes(network, source, targets, weight, GMIR)
