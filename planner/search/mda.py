"""The targeted multi-objective Dijkstra (T-MDA), compiled with numba: the engine of :mod:`planner.search.pareto`.

Maristany de las Casas, Sedeño-Noda and Borndörfer, "An improved multiobjective shortest path
algorithm", Computers & Operations Research 135 (2021) (MDA), and Maristany de las Casas, Kraus,
Sedeño-Noda and Borndörfer, "Targeted multiobjective Dijkstra algorithm", Networks 82 (2023)
(T-MDA, arXiv:2110.10978). What this module does, in their terms:

- the priority queue holds at most **one label per node**, the lexicographically smallest
  candidate of that node, keyed by ``cost + bound`` (the bounds are per-objective lower bounds to
  the target, so that the search is targeted); keys leave the queue in lexicographic order, so a
  label that leaves it is final (*permanent*);
- the other candidates wait in one list per arc, in lexicographic order (lazy: they are checked
  only when they reach the list's front). When a node's label becomes permanent, the next one of
  that node is the smallest front of its incoming arcs' lists that neither the new permanent
  label, nor the node's permanent labels, nor the target's labels dominate (*nextQueuePath*);
  then the permanent label is extended along the outgoing arcs (*propagate*): a new label either
  replaces the queued one of its head (which goes back to the front of its arc's list) or joins
  the list of its arc;
- because of the lexicographic order, a label is compared with a node's permanent labels and
  with the target's on the last ``d - 1`` components only (*dimensionality reduction*); for three
  objectives those truncated fronts are 2-D staircases searched by bisection, for four a list;
- ``keep_equal`` keeps labels whose cost equals a permanent one (every path of a non-dominated
  cost, not one per cost), which is only finite without zero-cost cycles.

The search runs in steps (one permanent label each) and returns to Python every ``max_steps``
steps, when it ends, when it needs more room (the caller grows the arrays and calls again, see
:class:`Search`) or at a budget, so that a time budget is checked between calls.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from numba import njit

__all__ = ["Search", "Graph", "Outcome"]

# counters[...]
_USED, _FREE, _PERM, _HEAP, _POOL, _SOLS = range(6)
# status codes of _run
_DONE, _STEPS, _GROW_LABELS, _GROW_PERM, _GROW_POOL, _GROW_SOLS, _MAX_SOLS, _MAX_PERM = range(8)
_NONE = -1


@dataclass(frozen=True, eq=False)
class Graph:
    """A network's arcs for the search: out-arcs in CSR order, in-arcs by head, objectives per arc."""

    out_ptr: np.ndarray        # int64 (n + 1): arcs of tail v are out_ptr[v]:out_ptr[v+1] (arcs sorted by tail)
    heads: np.ndarray          # int32 (A)
    tails: np.ndarray          # int32 (A)
    in_ptr: np.ndarray         # int64 (n + 1)
    in_arcs: np.ndarray        # int32: arc indices sorted by head
    costs: np.ndarray          # float64 (A, d)
    max_degree: int

    @classmethod
    def of(cls, tails: np.ndarray, heads: np.ndarray, costs: np.ndarray, n: int) -> Graph:
        """``tails``/``heads`` sorted by (tail, head), as :class:`planner.search.arrays.ArcArrays` holds them."""
        out_ptr = np.zeros(n + 1, dtype=np.int64)
        np.cumsum(np.bincount(tails, minlength=n), out=out_ptr[1:])
        in_ptr = np.zeros(n + 1, dtype=np.int64)
        np.cumsum(np.bincount(heads, minlength=n), out=in_ptr[1:])
        in_arcs = np.lexsort((tails, heads)).astype(np.int32)
        degree = int(np.diff(out_ptr).max(initial=0))
        return cls(out_ptr, heads.astype(np.int32), tails.astype(np.int32), in_ptr, in_arcs,
                   np.ascontiguousarray(costs, dtype=np.float64), degree)

    @property
    def n(self) -> int:
        return self.out_ptr.size - 1


@dataclass(frozen=True, slots=True)
class Outcome:
    """What a search found: its target labels' arc paths (lexicographic order of cost), and why it stopped."""

    arcs: np.ndarray             # the paths' arc indices from the source to the target, one after the other
    offsets: np.ndarray          # path i is arcs[offsets[i]:offsets[i + 1]]
    stopped_by: str | None       # None (complete), "max_paths", "label_budget" or "time_budget"
    labels: int                  # permanent labels set

    @property
    def count(self) -> int:
        return self.offsets.size - 1

    def sums(self, values: np.ndarray) -> np.ndarray:
        """Per path, the sums of ``values`` (one row per arc), added left to right from the first arc."""
        return _path_sums(self.arcs, self.offsets, np.ascontiguousarray(values, dtype=np.float64))


class Search:
    """One T-MDA search from ``source`` to ``target`` with the lower bounds ``bounds`` (n x d)."""

    def __init__(self, graph: Graph, bounds: np.ndarray, source: int, target: int, *, keep_equal: bool) -> None:
        self.graph, self.source, self.target, self.keep_equal = graph, source, target, keep_equal
        self.bounds = np.ascontiguousarray(bounds, dtype=np.float64)
        n, arcs, d = graph.n, graph.heads.size, graph.costs.shape[1]
        labels = max(1024, 4 * (graph.max_degree + 1))
        self.labels = {"cost": np.zeros((labels, d)), "key": np.zeros((labels, d)),
                       "node": np.zeros(labels, np.int32), "arc": np.zeros(labels, np.int32),
                       "pred": np.zeros(labels, np.int32), "next": np.zeros(labels, np.int32),
                       "free": np.zeros(labels, np.int32)}
        self.perm = {"parent": np.zeros(4096, np.int32), "arc": np.zeros(4096, np.int32)}
        self.first, self.last = np.full(arcs, _NONE, np.int32), np.full(arcs, _NONE, np.int32)
        self.heap, self.position, self.queued = (np.zeros(n, np.int32), np.full(n, _NONE, np.int32),
                                                 np.full(n, _NONE, np.int32))
        self.front_offset, self.front_size, self.front_room = (np.zeros(n, np.int64), np.zeros(n, np.int32),
                                                               np.zeros(n, np.int32))
        self.pool = np.zeros((4096, d))
        self.solutions = np.zeros(64, np.int32)
        self.counters = np.zeros(6, np.int64)
        # the source's label: cost 0, key = its bound, queued
        self.labels["key"][0] = self.bounds[source]
        self.labels["node"][0], self.labels["arc"][0], self.labels["pred"][0] = source, _NONE, _NONE
        self.counters[_USED] = 1
        self.heap[0], self.position[source], self.queued[source] = source, 0, 0
        self.counters[_HEAP] = 1

    def run(self, *, max_paths: int | None, label_budget: int | None, deadline: float | None) -> Outcome:
        """Search until done or a limit; ``max_paths`` stops after that many target labels plus one,
        ``deadline`` is a ``time.perf_counter()`` value.

        The deadline is looked at between calls of the compiled search, after 1,000 steps, then
        after twice as many each time up to 16,000 (a few milliseconds).
        """
        steps_per_call = 1000
        max_solutions = np.iinfo(np.int64).max if max_paths is None else max_paths + 1
        max_perm = np.iinfo(np.int64).max if label_budget is None else label_budget
        stopped_by = None
        if self.bounds[self.source, 0] == np.inf:
            return Outcome(np.zeros(0, np.int32), np.zeros(1, np.int64), None, 0)
        while True:
            status = self._call(max_solutions, max_perm, steps_per_call)
            if status == _DONE:
                break
            if status == _MAX_SOLS:
                stopped_by = "max_paths"
                break
            if status == _MAX_PERM:
                stopped_by = "label_budget"
                break
            if status == _STEPS:
                if deadline is not None and time.perf_counter() >= deadline:
                    stopped_by = "time_budget"
                    break
                steps_per_call = min(2 * steps_per_call, 16000)
                continue
            self._grow(status)
        found = self.solutions[:int(self.counters[_SOLS])]
        arcs, offsets = _trace(self.perm["parent"], self.perm["arc"], found[:max_paths] if max_paths else found)
        return Outcome(arcs, offsets, stopped_by, int(self.counters[_PERM]))

    def _call(self, max_solutions: int, max_perm: int, max_steps: int) -> int:
        g, lab = self.graph, self.labels
        return _run(g.out_ptr, g.heads, g.tails, g.in_ptr, g.in_arcs, g.costs, self.bounds, self.target,
                    self.keep_equal, max_solutions, max_perm, max_steps, g.max_degree,
                    lab["cost"], lab["key"], lab["node"], lab["arc"], lab["pred"], lab["next"], lab["free"],
                    self.perm["parent"], self.perm["arc"], self.first, self.last, self.heap, self.position,
                    self.queued, self.front_offset, self.front_size, self.front_room, self.pool, self.solutions,
                    self.counters)

    def _grow(self, status: int) -> None:
        if status == _GROW_LABELS:
            self.labels = {name: _doubled(array) for name, array in self.labels.items()}
        elif status == _GROW_PERM:
            self.perm = {name: _doubled(array) for name, array in self.perm.items()}
        elif status == _GROW_POOL:
            self.pool = _doubled(self.pool, at_least=self.pool.shape[0] + 2 * int(self.front_room.max()) + 8)
        elif status == _GROW_SOLS:
            self.solutions = _doubled(self.solutions)
        else:
            raise AssertionError(f"unknown search status {status}")


def _doubled(array: np.ndarray, at_least: int = 0) -> np.ndarray:
    size = max(2 * array.shape[0], at_least)
    grown = np.zeros((size, *array.shape[1:]), dtype=array.dtype)
    grown[:array.shape[0]] = array
    return grown


@njit(cache=True, inline="always")
def _lex_less(a, b) -> bool:
    for k in range(a.size):
        if a[k] != b[k]:
            return a[k] < b[k]
    return False


@njit(cache=True, inline="always")
def _dominates(a, b, keep_equal) -> bool:
    """``a <= b`` component-wise (with ``keep_equal``: and ``a != b``)."""
    equal = True
    for k in range(a.size):
        if a[k] > b[k]:
            return False
        if a[k] != b[k]:
            equal = False
    return not (keep_equal and equal)


@njit(cache=True)
def _covers(pool, offset, size, value, keep_equal) -> bool:
    """Whether a truncated front (points lexicographically <= ``value``) dominates ``value``.

    Three objectives: a staircase on components 1 and 2 (component 1 ascending, 2 descending),
    searched by bisection; more: every point is checked on components 1 and up.
    """
    d = value.size
    if size == 0:
        return False
    if d == 3:
        lo, hi = 0, size                                  # last point with x <= value[1]
        while lo < hi:
            mid = (lo + hi) // 2
            if pool[offset + mid, 1] <= value[1]:
                lo = mid + 1
            else:
                hi = mid
        if lo == 0:
            return False
        i = offset + lo - 1
        if pool[i, 2] > value[2]:
            return False
        return not (keep_equal and pool[i, 0] == value[0] and pool[i, 1] == value[1] and pool[i, 2] == value[2])
    for i in range(offset, offset + size):
        below, equal = True, True
        for k in range(1, d):
            if pool[i, k] > value[k]:
                below = False
                break
        if below:
            for k in range(d):
                if pool[i, k] != value[k]:
                    equal = False
            if not (keep_equal and equal):
                return True
    return False


@njit(cache=True)
def _insert(pool, counters, front_offset, front_size, front_room, v, value) -> None:
    """Add a point the front of ``v`` does not cover, dropping what it covers (staircase) or appending."""
    d = value.size
    offset, size, room = front_offset[v], front_size[v], front_room[v]
    if d == 3:
        lo, hi = 0, size                                  # first point with x >= value[1]
        while lo < hi:
            mid = (lo + hi) // 2
            if pool[offset + mid, 1] < value[1]:
                lo = mid + 1
            else:
                hi = mid
        j = lo
        while j < size and pool[offset + j, 2] >= value[2]:
            j += 1
    else:
        lo = j = size
    new_size = size - (j - lo) + 1
    if new_size > room:                                   # move the front to the pool's end, twice as roomy
        new_room = max(4, 2 * room)
        new_offset = counters[_POOL]
        counters[_POOL] += new_room
        for i in range(lo):
            pool[new_offset + i] = pool[offset + i]
        for i in range(j, size):
            pool[new_offset + i - j + lo + 1] = pool[offset + i]
        pool[new_offset + lo] = value
        front_offset[v], front_room[v] = new_offset, new_room
    elif j - lo == 0:                                     # shift the tail right by one
        for i in range(size - 1, lo - 1, -1):
            pool[offset + i + 1] = pool[offset + i]
        pool[offset + lo] = value
    else:                                                 # overwrite, then shift the tail left
        pool[offset + lo] = value
        shift = j - lo - 1
        if shift:
            for i in range(j, size):
                pool[offset + i - shift] = pool[offset + i]
    front_size[v] = new_size


@njit(cache=True, inline="always")
def _heap_less(keys, queued, u, v) -> bool:
    a, b = keys[queued[u]], keys[queued[v]]
    for k in range(a.size):
        if a[k] != b[k]:
            return a[k] < b[k]
    return u < v


@njit(cache=True)
def _sift_up(heap, position, keys, queued, i) -> None:
    node = heap[i]
    while i > 0:
        parent = (i - 1) // 2
        if not _heap_less(keys, queued, node, heap[parent]):
            break
        heap[i] = heap[parent]
        position[heap[i]] = i
        i = parent
    heap[i] = node
    position[node] = i


@njit(cache=True)
def _sift_down(heap, position, keys, queued, size, i) -> None:
    node = heap[i]
    while True:
        child = 2 * i + 1
        if child >= size:
            break
        if child + 1 < size and _heap_less(keys, queued, heap[child + 1], heap[child]):
            child += 1
        if not _heap_less(keys, queued, heap[child], node):
            break
        heap[i] = heap[child]
        position[heap[i]] = i
        i = child
    heap[i] = node
    position[node] = i


@njit(cache=True)
def _run(out_ptr, heads, tails, in_ptr, in_arcs, arc_costs, bounds, target, keep_equal, max_solutions, max_perm,
         max_steps, max_degree, cost, key, node, arc, pred, nxt, free, perm_parent, perm_arc, first, last,
         heap, position, queued, front_offset, front_size, front_room, pool, solutions, counters) -> int:
    d = arc_costs.shape[1]
    new_cost = np.empty(d)
    new_key = np.empty(d)
    steps = 0
    while counters[_HEAP] > 0:
        if steps >= max_steps:
            return _STEPS
        if counters[_PERM] >= max_perm:
            return _MAX_PERM
        v = heap[0]
        if cost.shape[0] - counters[_USED] + counters[_FREE] < max_degree + 1:
            return _GROW_LABELS
        if counters[_PERM] + 1 > perm_parent.size:
            return _GROW_PERM
        if counters[_POOL] + 2 * max(front_room[v], front_room[target]) + 8 > pool.shape[0]:
            return _GROW_POOL
        if counters[_SOLS] + 1 > solutions.size:
            return _GROW_SOLS
        steps += 1
        # extract the queued label of v: it is permanent
        size = counters[_HEAP] - 1
        counters[_HEAP] = size
        if size > 0:
            heap[0] = heap[size]
            position[heap[0]] = 0
            _sift_down(heap, position, key, queued, size, 0)
        position[v] = _NONE
        m = queued[v]
        p = counters[_PERM]
        counters[_PERM] += 1
        perm_parent[p], perm_arc[p] = pred[m], arc[m]
        _insert(pool, counters, front_offset, front_size, front_room, v, cost[m])
        dead = v != target and _covers(pool, front_offset[target], front_size[target], key[m], keep_equal)
        # nextQueuePath: the smallest undominated front of v's incoming lists becomes v's queued label
        best, best_arc = _NONE, _NONE
        for k in range(in_ptr[v], in_ptr[v + 1]):
            a = in_arcs[k]
            label = first[a]
            while label != _NONE:
                if best != _NONE and not _lex_less(cost[label], cost[best]):
                    if _dominates(cost[best], cost[label], keep_equal) or _dominates(cost[m], cost[label],
                                                                                      keep_equal):
                        first[a] = nxt[label]
                        if first[a] == _NONE:
                            last[a] = _NONE
                        free[counters[_FREE]] = label
                        counters[_FREE] += 1
                    break
                if not (_dominates(cost[m], cost[label], keep_equal)
                        or _covers(pool, front_offset[target], front_size[target], key[label], keep_equal)
                        or _covers(pool, front_offset[v], front_size[v], cost[label], keep_equal)):
                    best, best_arc = label, a
                    break
                first[a] = nxt[label]
                if first[a] == _NONE:
                    last[a] = _NONE
                free[counters[_FREE]] = label
                counters[_FREE] += 1
                label = first[a]
        if best != _NONE:
            first[best_arc] = nxt[best]
            if first[best_arc] == _NONE:
                last[best_arc] = _NONE
            queued[v] = best
            i = counters[_HEAP]
            counters[_HEAP] += 1
            heap[i] = v
            _sift_up(heap, position, key, queued, i)
        else:
            queued[v] = _NONE
        if v == target:
            solutions[counters[_SOLS]] = p
            counters[_SOLS] += 1
            if counters[_SOLS] >= max_solutions:
                return _MAX_SOLS
        elif not dead:
            # propagate: extend the permanent label along v's outgoing arcs
            came_from = tails[arc[m]] if arc[m] != _NONE else _NONE
            for a in range(out_ptr[v], out_ptr[v + 1]):
                w = heads[a]
                if w == came_from or bounds[w, 0] == np.inf:
                    continue
                for k in range(d):
                    new_cost[k] = cost[m, k] + arc_costs[a, k]
                    new_key[k] = new_cost[k] + bounds[w, k]
                old = queued[w]
                if old != _NONE and not _lex_less(new_cost, cost[old]):
                    if _dominates(cost[old], new_cost, keep_equal):
                        continue
                    to_list = True
                else:
                    if (_covers(pool, front_offset[target], front_size[target], new_key, keep_equal)
                            or _covers(pool, front_offset[w], front_size[w], new_cost, keep_equal)):
                        continue
                    to_list = False
                if counters[_FREE] > 0:
                    counters[_FREE] -= 1
                    label = free[counters[_FREE]]
                else:
                    label = counters[_USED]
                    counters[_USED] += 1
                cost[label] = new_cost
                key[label] = new_key
                node[label], arc[label], pred[label] = w, a, p
                if to_list:                                   # wait at the back of arc a's list
                    nxt[label] = _NONE
                    if last[a] == _NONE:
                        first[a] = label
                    else:
                        nxt[last[a]] = label
                    last[a] = label
                    continue
                queued[w] = label
                if old == _NONE:
                    i = counters[_HEAP]
                    counters[_HEAP] += 1
                    heap[i] = w
                    _sift_up(heap, position, key, queued, i)
                    continue
                _sift_up(heap, position, key, queued, position[w])
                if _dominates(new_cost, cost[old], keep_equal):
                    free[counters[_FREE]] = old
                    counters[_FREE] += 1
                else:                                         # back to the front of its arc's list
                    b = arc[old]
                    nxt[old] = first[b]
                    first[b] = old
                    if last[b] == _NONE:
                        last[b] = old
        free[counters[_FREE]] = m
        counters[_FREE] += 1
    return _DONE


@njit(cache=True)
def _trace(perm_parent, perm_arc, solutions):
    """The arc paths of the final labels ``solutions``, concatenated, and where each starts."""
    offsets = np.zeros(solutions.size + 1, np.int64)
    for i in range(solutions.size):
        p, length = solutions[i], 0
        while perm_arc[p] != _NONE:
            length += 1
            p = perm_parent[p]
        offsets[i + 1] = offsets[i] + length
    arcs = np.empty(offsets[-1], np.int32)
    for i in range(solutions.size):
        p, j = solutions[i], offsets[i + 1]
        while perm_arc[p] != _NONE:
            j -= 1
            arcs[j] = perm_arc[p]
            p = perm_parent[p]
    return arcs, offsets


@njit(cache=True)
def _path_sums(arcs, offsets, values):
    sums = np.zeros((offsets.size - 1, values.shape[1]))
    for i in range(offsets.size - 1):
        for j in range(offsets[i], offsets[i + 1]):
            for k in range(values.shape[1]):
                sums[i, k] += values[arcs[j], k]
    return sums
