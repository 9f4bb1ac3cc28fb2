"""The crisp baseline: shortest paths on the arcs' modal values with Bellman–Ford (vectorised passes).

This is the comparison the fuzzy-shortest-path literature tabulates: forget the spreads, route on
the most possible value (``m``, or the middle of a trapezoid's core) and report the fuzzy cost of
the path found as well. Ties are broken as :mod:`planner.search.arrays` documents.
"""

from __future__ import annotations

from collections.abc import Hashable, Iterable

from planner.search.arrays import Weight
from planner.search.trees import MODAL, shortest_route, shortest_routes
from planner.search.routes import Route

__all__ = ["crisp_path", "crisp_routes"]


def crisp_path(network, source: Hashable, target: Hashable, weight: Weight = "cost") -> Route:
    """The modal-value shortest route; ``route.crisp_cost`` is its modal sum, ``route.cost`` its fuzzy sum."""
    return shortest_route(network, source, target, weight, MODAL)


def crisp_routes(
    network, source: Hashable, targets: Iterable[Hashable], weight: Weight = "cost"
) -> dict[Hashable, Route | None]:
    """Modal-value shortest routes from ``source`` to each target (``None`` if unreachable), one search."""
    return shortest_routes(network, source, targets, weight, MODAL)
