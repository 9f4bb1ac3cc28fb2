"""A planned route: the node sequence and its fuzzy cost, as every planner returns it."""

from __future__ import annotations

from collections.abc import Hashable, Iterable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

from planner.fuzzy import Fuzzy, Triangular, fuzzy_sum

if TYPE_CHECKING:
    from planner.flight.model import FlightEstimate

__all__ = ["Route", "RouteKind", "route_from_nodes", "route_from_costs", "route_from_triangles"]

RouteKind = Literal["dijkstra", "pareto", "crisp"]


@dataclass(frozen=True, slots=True)
class Route:
    """A path through an airway network.

    ``cost`` is the component-wise sum of the arc costs along ``nodes`` (for every kind, crisp
    included); ``crisp_cost`` is the modal sum the crisp planner minimised; ``possibility`` and
    ``rank`` (1-based) are set for Pareto routes only. ``flight`` is the fuzzy duration and energy of
    flying it with the drone's aircraft, once :func:`planner.planning.plan` has estimated them.
    """

    kind: RouteKind
    nodes: tuple[tuple[str, Hashable], ...]
    cost: Fuzzy
    gmir: float
    possibility: float | None = None
    rank: int | None = None
    crisp_cost: float | None = None
    flight: FlightEstimate | None = None

    @property
    def arcs(self) -> list[tuple[tuple[str, Hashable], tuple[str, Hashable]]]:
        return list(zip(self.nodes, self.nodes[1:]))


def route_from_nodes(graph, kind: RouteKind, nodes: Sequence, weight="cost", **extra) -> Route:
    """The :class:`Route` along ``nodes`` in ``graph``, its cost summed from ``weight`` arc by arc.

    ``weight`` is an arc attribute name or a ``(u, v, data) -> fuzzy`` function.
    """
    nodes = tuple(nodes)
    arcs = zip(nodes, nodes[1:])
    if isinstance(weight, str):
        costs = [graph.edges[u, v][weight] for u, v in arcs]
    else:
        costs = [weight(u, v, graph.edges[u, v]) for u, v in arcs]
    return route_from_costs(kind, nodes, costs, **extra)


def route_from_costs(kind: RouteKind, nodes: Sequence, costs: Sequence[Fuzzy], **extra) -> Route:
    """The :class:`Route` along ``nodes`` whose arcs cost ``costs``, summed arc by arc from the first."""
    if costs and all(type(c) is Triangular for c in costs):
        return route_from_triangles(kind, nodes, [(c.m, c.alpha, c.beta) for c in costs], **extra)
    cost = fuzzy_sum(costs) if costs else Triangular(0.0)
    return Route(kind=kind, nodes=tuple(nodes), cost=cost, gmir=cost.gmir, **extra)


def route_from_triangles(kind: RouteKind, nodes: Sequence, triangles: Iterable[Sequence[float]], **extra) -> Route:
    """The :class:`Route` along ``nodes`` whose arcs cost the triangles ``(m, alpha, beta)`` in
    ``triangles``, summed arc by arc from the first."""
    m = alpha = beta = 0.0                      # added left to right (sum() compensates from Python 3.12 on)
    for arc_m, arc_alpha, arc_beta in triangles:
        m += arc_m
        alpha += arc_alpha
        beta += arc_beta
    cost = Triangular(m, alpha, beta)
    return Route(kind=kind, nodes=tuple(nodes), cost=cost, gmir=cost.gmir, **extra)
