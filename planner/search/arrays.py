"""CSR arrays of an airway network, built once, and the deterministic shortest-path-tree kernel.

Every planner runs on :class:`ArcArrays`: node keys numbered in graph order, the open arcs (neither
the arc nor an end closed, weight not ``None``) sorted by (tail, head), and their fuzzy costs as
corner arrays. :func:`shortest_path_tree` runs Dijkstra's algorithm (a binary heap compiled with
numba, its distances scipy's to the bit) or the vectorised Bellman–Ford here (for the crisp
baseline), and fixes the tie-break:

*Tie-break.* Among paths whose weight equals the optimum (within a relative ``1e-9``), the one
with the fewest arcs wins, then the one whose sequence of node indices (graph order: layers in
scenario order, ground nodes in scenario order) is lexicographically smallest. When no node has
two tight incoming arcs (``dist[u] + w`` equal to ``dist[v]``) the tree of tight arcs is unique
and Dijkstra's is it; otherwise one breadth-first pass over the tight arcs builds it.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Hashable, Sequence
from dataclasses import dataclass, fields
from functools import cached_property
from typing import Union

import numpy as np
from numba import njit
from scipy.sparse import csr_matrix

from planner.errors import RoutingError
from planner.fuzzy import Fuzzy, Trapezoidal, Triangular
from planner.search.routes import Route, RouteKind, route_from_costs, route_from_triangles

__all__ = [
    "ArcArrays", "ArcsByHead", "Weight", "arc_arrays", "bellman_ford", "dijkstra", "open_node_index", "path_indices",
    "per_weight", "prepare", "route_along", "shortest_path_tree", "TIE_RTOL",
]

#: Weights equal within this relative tolerance count as a tie.
TIE_RTOL = 1e-9

#: An arc attribute name, or ``(u, v, data) -> fuzzy cost or None`` (``None`` hides the arc).
Weight = Union[str, Callable[[Hashable, Hashable, dict], Union[Fuzzy, None]]]


@dataclass(frozen=True, eq=False)
class ArcArrays:
    """The open arcs of a network as arrays; ``corners[i]`` is ``(a1, a2, a3, a4)`` of arc ``i``.

    ``closed[i]`` says whether node ``i`` is closed, so that the searches need nothing but the
    arrays. When every cost is a :class:`~planner.fuzzy.Triangular`, ``triangles`` holds their
    ``(m, alpha, beta)``; the cost objects are then made only when :attr:`costs` is asked for
    (and kept), and never pickled. A network's arrays reach a Dask worker as numbers only
    (Delaware as three layers: 408k costs took 0.5 s to pickle and as long to unpickle, per worker).
    """

    nodes: tuple
    index: dict
    tails: np.ndarray
    heads: np.ndarray
    corners: np.ndarray
    closed: np.ndarray
    triangles: np.ndarray | None
    other_costs: tuple | None = None            # the costs when some is not a triangle

    @property
    def n(self) -> int:
        return len(self.nodes)

    @cached_property
    def costs(self) -> tuple:
        """The arcs' fuzzy costs, in arc order."""
        if self.triangles is None:
            return self.other_costs
        return tuple(Triangular(m, alpha, beta) for m, alpha, beta in self.triangles.tolist())

    def __getstate__(self) -> dict:
        """The fields alone: what is cached (``costs`` when remade, ``arc_keys``, ``indptr``) is
        remade where it is asked for, so equal arrays pickle to equal bytes whatever was asked of them."""
        return {f.name: getattr(self, f.name) for f in fields(self)}

    @cached_property
    def arc_keys(self) -> np.ndarray:
        """``tail * n + head`` of every arc, ascending (the arcs are sorted by (tail, head))."""
        return self.tails.astype(np.int64) * self.n + self.heads

    @cached_property
    def indptr(self) -> np.ndarray:
        """CSR row pointers: the arcs of tail ``u`` are ``indptr[u]:indptr[u + 1]``."""
        return _row_pointers(self.tails, self.n)

    def objectives(self) -> np.ndarray:
        """Per-arc additive objectives: ``(l, m, u)`` when every cost is a triangle, else 4 corners."""
        return self.corners[:, [0, 1, 3]] if self.triangles is not None else self.corners

    def gmir(self) -> np.ndarray:
        a1, a2, a3, a4 = self.corners.T
        return (a1 + 2.0 * a2 + 2.0 * a3 + a4) / 6.0

    def modal(self) -> np.ndarray:
        return (self.corners[:, 1] + self.corners[:, 2]) / 2.0

    def matrix(self, weights: np.ndarray, *, reverse: bool = False) -> csr_matrix:
        """The ``n x n`` CSR matrix of ``weights`` (explicit zeros stay arcs); ``reverse`` flips arcs."""
        rows, cols = (self.heads, self.tails) if reverse else (self.tails, self.heads)
        order = np.lexsort((cols, rows)) if reverse else np.arange(rows.size)
        indptr = _row_pointers(rows, self.n) if reverse else self.indptr.copy()   # scipy may own it
        return csr_matrix((weights[order], cols[order], indptr), shape=(self.n, self.n))

    def node_index(self, node: Hashable) -> int:
        try:
            return self.index[node]
        except KeyError:
            raise RoutingError(f"node {node!r} not in network") from None


def _row_pointers(rows: np.ndarray, n: int) -> np.ndarray:
    """CSR row pointers of sorted ``rows``: row ``u`` is ``indptr[u]:indptr[u + 1]``."""
    indptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(np.bincount(rows, minlength=n), out=indptr[1:])
    return indptr


def per_weight(network, weight: Weight, name: str, build: Callable[[], object]):
    """``build()``, kept on ``network`` (:meth:`~planner.airspace.network.AirwayNetwork.derived`) under
    ``(name, weight)`` when ``weight`` is an attribute name; a weight function is built every call."""
    return network.derived((name, weight), build) if isinstance(weight, str) else build()


def arc_arrays(network, weight: Weight = "cost") -> ArcArrays:
    """The arrays of ``network`` for ``weight``; kept on the network for attribute names."""
    weight_of = (lambda u, v, d: d.get(weight)) if isinstance(weight, str) else weight
    return per_weight(network, weight, "arc_arrays", lambda: _build(network.graph, weight_of))


def _build(graph, weight_of) -> ArcArrays:
    nodes = tuple(graph.nodes)
    index = {node: i for i, node in enumerate(nodes)}
    closed = np.array([bool(flag) for _, flag in graph.nodes(data="closed")], dtype=bool)
    closed_node = {node for node, flag in graph.nodes(data="closed") if flag}
    tails, heads, costs = [], [], []
    for u, v, data in graph.edges(data=True):
        if data.get("closed") or u in closed_node or v in closed_node:
            continue
        cost = weight_of(u, v, data)
        if cost is None:
            continue
        if not isinstance(cost, (Triangular, Trapezoidal)):
            raise RoutingError(f"arc {u!r}->{v!r}: the weight must be a fuzzy number or None, got {cost!r}")
        tails.append(index[u])
        heads.append(index[v])
        costs.append(cost)
    tails_a = np.asarray(tails, dtype=np.int32)
    heads_a = np.asarray(heads, dtype=np.int32)
    order = np.lexsort((heads_a, tails_a))
    costs_sorted = tuple(costs[i] for i in order.tolist())
    corners = np.array([c.corners for c in costs_sorted], dtype=float).reshape(-1, 4)
    triangular = all(type(c) is Triangular for c in costs_sorted)
    triangles = np.array([(c.m, c.alpha, c.beta) for c in costs_sorted], dtype=float).reshape(-1, 3) if triangular else None
    return ArcArrays(
        nodes=nodes, index=index, tails=tails_a[order], heads=heads_a[order], corners=corners,
        closed=closed, triangles=triangles, other_costs=None if triangular else costs_sorted,
    )


@dataclass(frozen=True)
class ArcsByHead:
    """The arcs sorted by head, for Bellman–Ford passes: ``starts[i]`` opens the run of ``heads[i]``."""

    tails: np.ndarray
    weights: np.ndarray
    heads: np.ndarray
    starts: np.ndarray


def prepare(arrays: ArcArrays, weights: np.ndarray, method: str) -> csr_matrix | ArcsByHead:
    """What :func:`shortest_path_tree` needs for ``weights``, built once per network and weight.

    ``method`` is ``"dijkstra"`` (a CSR matrix for scipy) or ``"bellman_ford"`` (arcs by head).
    """
    if method == "dijkstra":
        return arrays.matrix(weights)
    order = np.lexsort((arrays.tails, arrays.heads))
    heads = arrays.heads[order]
    starts = np.flatnonzero(np.r_[True, heads[1:] != heads[:-1]]) if heads.size else np.zeros(0, dtype=np.int64)
    return ArcsByHead(arrays.tails[order], weights[order], heads[starts], starts)


def bellman_ford(arcs: ArcsByHead, n: int, source: int) -> np.ndarray:
    """Moore–Bellman–Ford distances: passes relaxing every arc at once until a pass changes nothing.

    scipy's ``bellman_ford`` always makes n passes; stopping early makes the crisp baseline usable
    on city-size networks. More than ``n - 1`` improving passes mean a negative cycle.
    """
    dist = np.full(n, np.inf)
    dist[source] = 0.0
    for _ in range(n):
        if not arcs.starts.size:
            break
        best = np.minimum.reduceat(dist[arcs.tails] + arcs.weights, arcs.starts)
        better = best < dist[arcs.heads]
        if not better.any():
            return dist
        dist[arcs.heads[better]] = best[better]
    else:
        raise RoutingError("the weights have a negative cycle")
    return dist


def shortest_path_tree(
    arrays: ArcArrays, weights: np.ndarray, prepared, source: int, *, method: str = "dijkstra",
    targets: Sequence[int] = (), scratch: bool = False,
) -> tuple[np.ndarray, np.ndarray]:
    """Distances and predecessors (``-9999`` for none) from ``source``, with the documented tie-break.

    With ``scratch`` (Dijkstra only) they are this thread's work arrays (:func:`_scratch`),
    overwritten by its next search: for callers that read the routes off them at once.

    ``prepared`` is ``prepare(arrays, weights, method)``, passed in so callers build it once. Given
    ``targets`` (node indices), Dijkstra stops once no node it has not settled can lie on a tight
    path to one of them, and those nodes read as unreached: the paths to the targets stay those of
    the whole tree. Along a tight path each arc may gain at most ``rtol max(1, dist)`` on the
    distances, and a fewest-arcs tight path to a node on a tight path to a target has fewer than
    ``2n`` arcs; so with ``slack = 2 n rtol`` no node farther than ``(D + slack) / (1 - slack)`` is
    on one, ``D`` the farthest target's distance.
    """
    indptr, n = arrays.indptr, arrays.n
    if method == "dijkstra":
        slack = 2.0 * n * TIE_RTOL
        wanted = np.asarray(targets if slack < 1.0 else (), dtype=np.int64)
        out = (_scratch("dist", n, np.float64), _scratch("pred", n, np.int32), _scratch("settled", n, np.bool_)) \
            if scratch else None
        dist, pred, settled, _, tied = dijkstra(indptr, prepared.indices, prepared.data, source, wanted,
                                                1.0 / (1.0 - slack), slack / (1.0 - slack), TIE_RTOL, out=out)
        _unreached(dist, pred, settled)
        if not tied:                                   # the tree of tight arcs is unique: Dijkstra's is it
            return dist, pred
    else:
        dist, pred = bellman_ford(prepared, n, source), None
    return dist, _tie_broken_tree(indptr, arrays.heads, weights, dist, source, TIE_RTOL, pred)


@njit(cache=True)
def _unreached(dist, pred, settled):
    """The nodes Dijkstra did not settle read as unreached: no distance, no predecessor."""
    for v in range(dist.size):
        if not settled[v]:
            dist[v] = np.inf
            pred[v] = -9999


def dijkstra(indptr, heads, weights, source, targets, scale, offset, rtol, *, out=None):
    """Dijkstra's algorithm over the CSR arcs ``indptr``/``heads``/``weights`` (a binary heap, lazy deletion).

    ``dist[v]`` is the least ``dist[u] + w`` over ``v``'s arcs from settled nodes, exactly as
    scipy's Dijkstra computes it, so the tie-break sees the same floats. Once every node of
    ``targets`` (indices; none: the whole tree) is settled, the search stops before the first key
    above ``D * scale + offset``, ``D`` the farthest target's distance.

    Returns the distances, the predecessors, which nodes are settled (the others' distances are
    upper bounds, their true ones at least the key the search stopped at), that key (``inf`` when
    it ran out of nodes), and whether a settled node may have two tight incoming arcs (within
    ``rtol``): the second-best offer a node got, or an arc into a node already settled, is tight.
    If not, the predecessors are the one tree of tight arcs. ``out`` holds the arrays to fill with
    the distances, predecessors (int32) and settled flags; new ones by default.
    """
    n = indptr.size - 1
    dist, pred, settled = out if out is not None else (np.empty(n), np.empty(n, np.int32), np.empty(n, np.bool_))
    stopped_at, tied = _dijkstra(indptr, heads, weights, source, targets, scale, offset, rtol, dist, pred, settled,
                                 _scratch("second", n, np.float64), _scratch("wanted", n, np.bool_),
                                 _scratch("keys", heads.size + 1, np.float64), _scratch("items", heads.size + 1, np.int64))
    return dist, pred, settled, stopped_at, tied


#: Each thread's work arrays for the kernels (see :func:`_scratch`).
_SCRATCH = threading.local()


def _scratch(name: str, size: int, dtype) -> np.ndarray:
    """This thread's work array ``name`` of ``size`` items, its contents left over from the last call.

    Kept between calls rather than allocated per tree (a tree of Delaware as three layers needs
    about 10 MB of them, and 2 MB more for its distances, predecessors and settled flags when the
    caller takes the tree as scratch): where malloc's mmap threshold is fixed, as on Dask workers
    (their nanny sets ``MALLOC_TRIM_THRESHOLD_``), every large block is mapped afresh and unmapped
    when freed, and the chunks of bench/scale.py's batch took about a fifth longer there than with
    the work arrays kept; with the outputs kept too, they ran as fast as on workers started
    without the variable (interleaved, twice each).
    """
    array = _SCRATCH.__dict__.get(name)
    if array is None or array.size < size:
        array = _SCRATCH.__dict__[name] = np.empty(size, dtype)
    return array[:size]


@njit(cache=True)
def _dijkstra(indptr, heads, weights, source, targets, scale, offset, rtol, dist, pred, settled,
              second, wanted, keys, items):
    """:func:`dijkstra` with its outputs and work arrays passed in (any contents; ``keys``/``items``
    the heap); returns the key it stopped at and whether a tie may exist."""
    dist[:] = np.inf
    pred[:] = -9999
    settled[:] = False
    second[:] = np.inf
    wanted[:] = False
    left = 0
    for t in targets:
        if not wanted[t]:
            wanted[t] = True
            left += 1
    stop, farthest, tied = np.inf, 0.0, False
    keys[0], items[0], size = 0.0, source, 1
    dist[source] = 0.0
    while size:
        d, u = keys[0], items[0]
        if d > stop:
            return d, tied
        size -= 1
        _sift_down(keys, items, size, keys[size], items[size])
        if settled[u]:
            continue
        settled[u] = True
        if second[u] <= d + rtol * max(1.0, d):
            tied = True
        if wanted[u]:
            farthest = max(farthest, d)
            left -= 1
            if left == 0:
                stop = farthest * scale + offset
        for k in range(indptr[u], indptr[u + 1]):
            v = heads[k]
            candidate = d + weights[k]
            if settled[v]:
                if candidate <= dist[v] + rtol * max(1.0, dist[v]):
                    tied = True
            elif candidate < dist[v]:
                second[v] = dist[v]
                dist[v] = candidate
                pred[v] = u
                _sift_up(keys, items, size, candidate, v)
                size += 1
            elif candidate < second[v]:
                second[v] = candidate
    return np.inf, tied


@njit(cache=True, inline="always")
def _sift_up(keys, items, hole, key, item):
    """Put ``(key, item)`` into the heap's free slot ``hole`` and restore the heap above it."""
    while hole:
        parent = (hole - 1) >> 1
        if keys[parent] <= key:
            break
        keys[hole], items[hole] = keys[parent], items[parent]
        hole = parent
    keys[hole], items[hole] = key, item


@njit(cache=True, inline="always")
def _sift_down(keys, items, size, key, item):
    """Put ``(key, item)`` (the heap's old last entry) at the emptied root of a heap of ``size``."""
    hole = 0
    while True:
        child = 2 * hole + 1
        if child >= size:
            break
        if child + 1 < size and keys[child + 1] < keys[child]:
            child += 1
        if keys[child] >= key:
            break
        keys[hole], items[hole] = keys[child], items[child]
        hole = child
    if size:
        keys[hole], items[hole] = key, item


def _tie_broken_tree(indptr, heads, weights, dist, source, rtol, pred=None):
    """Predecessors of the fewest-arcs, then lexicographically smallest, paths over the tight arcs.

    An arc ``u -> v`` into a reached ``v`` other than the source is tight when ``dist[u] + w`` is
    within ``rtol`` of ``dist[v]``. Breadth-first over the tight arcs: a level's nodes are queued in
    the order of their lexicographically smallest paths, because the level before was, its nodes
    are scanned in that order and each one's arcs in order of head (the CSR arcs are sorted by
    (tail, head)). So the first tail that reaches a node is its predecessor. ``pred`` is the int32
    array to fill; a new one by default.
    """
    n = indptr.size - 1
    pred = np.empty(n, dtype=np.int32) if pred is None else pred
    _breadth_first_tree(indptr, heads, weights, dist, source, rtol, pred,
                        _scratch("seen", n, np.bool_), _scratch("queue", n, np.int64))
    return pred


@njit(cache=True)
def _breadth_first_tree(indptr, heads, weights, dist, source, rtol, pred, seen, queue):
    """:func:`_tie_broken_tree` with its output and work arrays passed in (any contents)."""
    n = indptr.size - 1
    pred[:] = -9999
    seen[:] = False
    queue[0] = source
    seen[source] = True
    end = 1
    for i in range(n):
        if i == end:
            break
        u = queue[i]
        du = dist[u]
        for k in range(indptr[u], indptr[u + 1]):
            v = heads[k]
            dv = dist[v]
            if not seen[v] and du + weights[k] <= dv + rtol * max(1.0, abs(dv)) and dv < np.inf:
                seen[v] = True
                pred[v] = u
                queue[end] = v
                end += 1


def open_node_index(arrays: ArcArrays, node: Hashable) -> int:
    """The index of an open node; a RoutingError names an unknown or closed one."""
    index = arrays.node_index(node)
    if arrays.closed[index]:
        raise RoutingError(f"node {node!r} is closed")
    return index


def path_indices(pred: np.ndarray, source: int, target: int) -> np.ndarray | None:
    """The node indices from ``source`` to ``target`` along ``pred``, or ``None`` if unreachable."""
    path = _walk_back(pred, source, target)
    return path if path.size else None


@njit(cache=True)
def _walk_back(pred, source, target):
    """``path_indices`` on ``pred``: an empty array when ``target`` is not reached."""
    path = [target]
    while path[-1] != source:
        previous = pred[path[-1]]
        if previous < 0:
            return np.empty(0, dtype=np.int64)
        path.append(np.int64(previous))
    return np.array(path[::-1], dtype=np.int64)


def route_along(arrays: ArcArrays, kind: RouteKind, path: np.ndarray, **extra) -> Route:
    """The :class:`Route` along the node indices ``path``, its cost the arcs' costs added arc by arc."""
    arcs = np.searchsorted(arrays.arc_keys, path[:-1] * arrays.n + path[1:])
    nodes = [arrays.nodes[i] for i in path.tolist()]
    if arrays.triangles is not None:
        return route_from_triangles(kind, nodes, arrays.triangles[arcs].tolist(), **extra)
    costs = arrays.costs
    return route_from_costs(kind, nodes, [costs[k] for k in arcs.tolist()], **extra)
