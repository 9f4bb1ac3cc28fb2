"""The plain fuzzy label-correcting algorithm of Hernandes et al. (2007), kept as a baseline.

Hernandes, Lamata, Verdegay and Yamakami, "The shortest path problem on networks with fuzzy
parameters", Fuzzy Sets and Systems 158 (2007): a Ford–Moore–Bellman label-correcting method in
which every node holds its set of non-dominated (Okada–Soper) labels. A FIFO list of nodes is
scanned; scanning node ``i`` extends *every* label of ``i`` over every arc ``(i, j)`` and merges the
results into ``j``'s set, putting ``j`` back on the list when the set changed. There is no target
pruning and no lower bound: the sets are computed for every node. Equal costs are kept once
(the minimal complete set), as in :func:`planner.search.pareto.pareto_routes`.

Used by ``bench/planner.py`` (the speed baseline) and by the tests (an independent oracle). It
reads ``network.graph`` directly and shares no code with :mod:`planner.search.pareto`.
"""

from __future__ import annotations

from collections import deque


def _open_adjacency(graph) -> dict:
    closed = {node for node, is_closed in graph.nodes(data="closed") if is_closed}
    adjacency = {node: [] for node in graph.nodes if node not in closed}
    for u, v, data in graph.edges(data=True):
        if not data.get("closed") and u not in closed and v not in closed:
            adjacency[u].append((v, tuple(data["cost"].components)))
    return adjacency


def label_correcting(network, source) -> dict:
    """Per reachable node, its non-dominated labels as ``(cost components, path)``."""
    adjacency = _open_adjacency(network.graph)
    d = len(next(iter(adjacency[source]), (None, (0.0,) * 3))[1])
    labels = {source: [((0.0,) * d, (source,))]}
    queue, queued = deque([source]), {source}
    while queue:
        i = queue.popleft()
        queued.discard(i)
        for j, step in adjacency[i]:
            current = labels.setdefault(j, [])
            changed = False
            for cost, path in labels[i]:
                new = tuple(a + b for a, b in zip(cost, step))
                if any(all(x <= y for x, y in zip(old, new)) for old, _ in current):
                    continue
                current[:] = [(old, p) for old, p in current if not all(x <= y for x, y in zip(new, old))]
                current.append((new, path + (j,)))
                changed = True
            if changed and j not in queued:
                queue.append(j)
                queued.add(j)
    return labels


def label_correcting_costs(network, source, target) -> list[tuple[float, ...]]:
    """The non-dominated cost vectors from ``source`` to ``target`` (empty if unreachable)."""
    return [cost for cost, _ in label_correcting(network, source).get(target, [])]
