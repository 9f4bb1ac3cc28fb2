"""Exact fuzzy Pareto routes: every path cost no other path dominates (Okada–Soper), ranked.

The components of a triangular cost ``(l, m, u)`` (four corners for trapezoids) are each additive
along a path, so the non-dominated paths are the Pareto-optimal paths of a multi-objective shortest
path problem. :func:`pareto_routes` solves it exactly with the targeted multi-objective Dijkstra
(T-MDA, Maristany de las Casas et al. 2021, 2023; :mod:`planner.search.mda`): one queued label per node,
keys ``cost + bound`` with admissible, consistent per-objective lower bounds to the target (one
reverse Dijkstra per objective), truncated dominance checks against each node's and the
target's final labels.

The minimal complete set keeps one path per distinct non-dominated cost (equal costs are pruned);
``all_paths=True`` keeps every path with a non-dominated cost. A search stops early at
``max_paths`` routes or at its label or time budget: the routes it returns are non-dominated (every
label the search sets is final) but the set may lack some, and :class:`ParetoSet` says which limit
cut it. Costs are compared in floating point as summed along the path; two costs that differ only by
rounding (a few ulps) may be told apart or merged, which the tests and the benchmark tolerate.

Each route gets its possibility degree ``D_T = min over the other non-dominated costs C_k of
Poss(C_T <= C_k)`` (1 for a single cost) and a rank: by ``D_T`` descending, then GMIR, then cost.

>>> from planner.scenario import load_scenario
>>> net = load_scenario("tests/data/golden.json", other_fields={"drones": {"system_id"}}).network
>>> [(r.rank, [n[1] for n in r.nodes], r.cost.components, round(r.possibility, 4))
...  for r in pareto_routes(net, ("low", 1), ("low", 5)).routes]  # doctest: +NORMALIZE_WHITESPACE
[(1, [1, 3, 4, 5], (8.0, 13.0, 29.0), 1.0), (2, [1, 4, 5], (5.0, 13.0, 35.0), 1.0),
 (3, [1, 2, 5], (6.0, 19.0, 32.0), 0.7931), (4, [1, 3, 5], (18.0, 22.0, 27.0), 0.55)]
"""

from __future__ import annotations

import time
from collections.abc import Hashable, Iterable, Sequence
from dataclasses import dataclass

import numpy as np
from numba import njit

from planner.search.arrays import ArcArrays, Weight, arc_arrays, dijkstra, open_node_index, per_weight
from planner.search.mda import Graph, Search
from planner.search.options import DEFAULT_LABEL_BUDGET, DEFAULT_MAX_PATHS, DEFAULT_TIME_BUDGET
from planner.errors import NoPathError, RoutingError
from planner.fuzzy import Triangular
from planner.search.routes import Route, route_from_costs

__all__ = ["ParetoSet", "pareto_routes", "pareto_routes_to", "rank_routes", "search_arrays", "DEFAULT_MAX_PATHS",
           "DEFAULT_LABEL_BUDGET", "DEFAULT_TIME_BUDGET", "LIMITS"]

#: How far, in multiples of the farthest source's distance, the lower bounds are exact (see :func:`lower_bounds`).
BOUND_RADIUS = 1.0
#: The limits that can cut a set short, as ``ParetoSet.stopped_by`` names them.
LIMITS = ("max_paths", "label_budget", "time_budget")


@dataclass(frozen=True, slots=True)
class ParetoSet:
    """Ranked Pareto routes and whether they are all of them.

    ``stopped_by`` is ``None`` for a complete set, else the limit that cut the search short
    (``"max_paths"``, ``"label_budget"``, ``"time_budget"``) and ``limit`` its value; ``labels``
    counts the final labels the search set, ``seconds`` its time.
    """

    routes: tuple[Route, ...]
    stopped_by: str | None = None
    limit: float | None = None
    labels: int = 0
    seconds: float = 0.0

    @property
    def complete(self) -> bool:
        return self.stopped_by is None

    @property
    def message(self) -> str | None:
        if self.stopped_by is None:
            return None
        if self.stopped_by == "max_paths":
            return (f"stopped at {self.limit} paths with non-dominated costs; "
                    f"more exist (raise max_paths to see them)")
        what = f"{self.limit} labels" if self.stopped_by == "label_budget" else f"{self.limit:g} s"
        return (f"stopped at its {self.stopped_by.replace('_', ' ')} ({what}) with {len(self.routes)} "
                f"non-dominated routes; more may exist (raise the budget to see them)")


def pareto_routes(
    network,
    source: Hashable,
    target: Hashable,
    weight: Weight = "cost",
    *,
    all_paths: bool = False,
    max_paths: int | None = DEFAULT_MAX_PATHS,
    label_budget: int | None = DEFAULT_LABEL_BUDGET,
    time_budget: float | None = DEFAULT_TIME_BUDGET,
) -> ParetoSet:
    """The exact non-dominated routes from ``source`` to ``target``, ranked.

    Raises :class:`~planner.errors.RoutingError` for an unknown or closed node, an unreachable
    target (:class:`~planner.errors.NoPathError`) or an arc with a negative lower bound (``m - alpha < 0``).
    """
    found = pareto_routes_to(network, [source], target, weight, all_paths=all_paths, max_paths=max_paths,
                             label_budget=label_budget, time_budget=time_budget)[source]
    if found is None:
        raise NoPathError(f"no open path from {source!r} to {target!r}")
    return found


def pareto_routes_to(
    network,
    sources: Iterable[Hashable],
    target: Hashable,
    weight: Weight = "cost",
    *,
    all_paths: bool = False,
    max_paths: int | None = DEFAULT_MAX_PATHS,
    label_budget: int | None = DEFAULT_LABEL_BUDGET,
    time_budget: float | None = DEFAULT_TIME_BUDGET,
) -> dict[Hashable, ParetoSet | None]:
    """The Pareto set from each of ``sources`` to ``target`` (``None`` if unreachable), the lower
    bounds to ``target`` computed once; budgets hold per source."""
    for name, value in (("max_paths", max_paths), ("label_budget", label_budget)):
        if value is not None and value < 1:
            raise RoutingError(f"{name} must be >= 1, got {value!r}")
    if time_budget is not None and not time_budget > 0:
        raise RoutingError(f"time_budget must be > 0 seconds, got {time_budget!r}")
    arrays = arc_arrays(network, weight)
    end = open_node_index(arrays, target)
    starts = {source: open_node_index(arrays, source) for source in sources}
    search = search_arrays(network, weight)
    if all_paths and search.zero_arc is not None:
        raise RoutingError(f"arc {search.zero_arc} costs nothing, so there are infinitely many paths "
                           "with a non-dominated cost; use the minimal complete set")
    started = time.perf_counter()                   # the first search's time includes the bounds
    bounds = lower_bounds(search.reverse, end, list(starts.values()))
    limits = {"max_paths": max_paths, "label_budget": label_budget, "time_budget": time_budget}
    found: dict[Hashable, ParetoSet | None] = {}
    for source, start in starts.items():
        deadline = None if time_budget is None else started + time_budget
        outcome = Search(search.graph, bounds, start, end, keep_equal=all_paths).run(
            max_paths=max_paths, label_budget=label_budget, deadline=deadline)
        if not outcome.count and outcome.stopped_by is None:
            found[source] = None
            started = time.perf_counter()
            continue
        routes = rank_routes(_routes(arrays, start, outcome)) if outcome.count else []
        found[source] = ParetoSet(tuple(routes), outcome.stopped_by, limits.get(outcome.stopped_by),
                                  outcome.labels, time.perf_counter() - started)
        started = time.perf_counter()
    return found


def _routes(arrays: ArcArrays, start: int, outcome) -> list[Route]:
    """The outcome's paths as routes, costs added arc by arc as :func:`planner.search.routes.route_from_costs` does."""
    arcs, offsets, first = outcome.arcs, outcome.offsets.tolist(), (arrays.nodes[start],)
    visited = list(map(arrays.nodes.__getitem__, arrays.heads[arcs].tolist()))
    paths = [first + tuple(visited[a:b]) for a, b in zip(offsets, offsets[1:])]
    if arrays.triangles is None:
        costs = arrays.costs
        return [route_from_costs("pareto", path, [costs[i] for i in arcs[a:b].tolist()])
                for path, a, b in zip(paths, offsets, offsets[1:])]
    routes = []
    for path, (m, alpha, beta) in zip(paths, outcome.sums(arrays.triangles).tolist()):
        cost = Triangular(m, alpha, beta)
        routes.append(Route(kind="pareto", nodes=path, cost=cost, gmir=cost.gmir))
    return routes


def rank_routes(routes: list[Route]) -> list[Route]:
    """Routes with their possibility degree and 1-based rank (D_T descending, GMIR, cost)."""
    position = {cost: i for i, cost in enumerate(dict.fromkeys(route.cost for route in routes))}
    degrees = _possibility_degrees(np.array([cost.corners for cost in position], dtype=float).reshape(-1, 4)).tolist()
    scored = []
    for order, route in enumerate(routes):
        degree = degrees[position[route.cost]]
        scored.append((-degree, route.gmir, route.cost.corners, order, route, degree))
    scored.sort(key=lambda item: item[:4])
    return [Route(kind="pareto", nodes=route.nodes, cost=route.cost, gmir=route.gmir,
                  possibility=degree, rank=rank)
            for rank, (*_, route, degree) in enumerate(scored, start=1)]


@njit(cache=True)
def _possibility_degrees(corners: np.ndarray) -> np.ndarray:
    """Per cost ``i``, ``min(1, min over j != i of Poss(C_i <= C_j))``, the formula of
    :func:`planner.fuzzy.possibility_matrix` without holding the whole matrix."""
    degrees = np.ones(corners.shape[0])
    for i in range(corners.shape[0]):
        a1, a2 = corners[i, 0], corners[i, 1]
        for j in range(corners.shape[0]):
            b3, b4 = corners[j, 2], corners[j, 3]
            if j == i or a2 <= b3:
                continue
            degree = 0.0 if a1 >= b4 else (b4 - a1) / ((a2 - a1) + (b4 - b3))
            if degree < degrees[i]:
                degrees[i] = degree
    return degrees


@dataclass(frozen=True, slots=True)
class _SearchArrays:
    reverse: tuple                    # per objective: the reversed CSR matrix, for lower bounds
    graph: Graph                      # the arcs and their objectives, for the search
    zero_arc: str | None              # an arc whose components are all zero, if any


def search_arrays(network, weight: Weight = "cost") -> _SearchArrays:
    """What every Pareto search on ``network`` shares (arcs, objectives, reverse matrices), built once."""
    return per_weight(network, weight, "pareto", lambda: _build_search_arrays(arc_arrays(network, weight)))


def _build_search_arrays(arrays: ArcArrays) -> _SearchArrays:
    objectives = arrays.objectives()
    negative = np.flatnonzero(objectives[:, 0] < 0)
    if negative.size:
        i = int(negative[0])
        raise RoutingError(f"arc {arrays.nodes[arrays.tails[i]]!r}->{arrays.nodes[arrays.heads[i]]!r} has "
                           f"a negative lower bound {float(objectives[i, 0])!r} (m - alpha < 0)")
    zero = np.flatnonzero(~objectives.any(axis=1))
    zero_arc = (f"{arrays.nodes[arrays.tails[zero[0]]]!r}->{arrays.nodes[arrays.heads[zero[0]]]!r}"
                if zero.size else None)
    reverse = tuple(arrays.matrix(objectives[:, j], reverse=True) for j in range(objectives.shape[1]))
    return _SearchArrays(reverse, Graph.of(arrays.tails, arrays.heads, objectives, arrays.n), zero_arc)


def lower_bounds(reverse: tuple, target: int, sources: Sequence[int] = ()) -> np.ndarray:
    """Per node (rows), admissible and consistent per-objective lower bounds on the cost to ``target``
    (``inf`` where it cannot reach it). ``reverse`` holds one reversed CSR matrix per objective.

    Without ``sources``, the exact distances. With them, each reverse Dijkstra stops at
    ``BOUND_RADIUS`` times the farthest source's distance and the nodes it did not settle get the
    key it stopped at: their distance is at least that, and a constant below every distance it
    replaces keeps the bounds consistent. Labels farther from the target than the source are
    mostly pruned by the target's own, so exact bounds there buy almost nothing (the same sets
    and within 0.05 % of the labels on bench/planner.py's grids and Delaware), and the bounds of a
    short trip no longer cost a whole tree.
    """
    wanted = np.asarray(sources, dtype=np.int64)
    columns = []
    for matrix in reverse:
        dist, _, settled, stopped_at, _ = dijkstra(matrix.indptr, matrix.indices, matrix.data, target, wanted,
                                                   BOUND_RADIUS, 0.0, 0.0)
        dist[~settled] = stopped_at
        columns.append(dist)
    return np.column_stack(columns)
