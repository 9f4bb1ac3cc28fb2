"""Plain space-time A*: the textbook baseline for prioritized deconfliction, on the same reservations.

Each flight searches states ``(node, arrival time step)`` over the whole layered graph: wait on the
ground at the origin one ``step_s`` at a time until the latest departure, take off, fly any open arc
(no airborne waiting), land at the destination. Every move is checked against the reservation table
of :mod:`planner.deconflict` with the rows the move would reserve (street and head zone, or a vertical
arc's column windows and zones over their spans; the zone clearance from the slowest speed of the aircraft over the whole network,
at least the route's own), so its plans are conflict-free in the same model as ours; it differs in
search, not in safety. The heuristic is the remaining earliest (α-cut lower) flight time, from a
reverse Dijkstra per destination. Used by bench/deconflict.py only.
"""

from __future__ import annotations

import heapq
import time
from types import SimpleNamespace

import numpy as np
from scipy.sparse import csgraph, csr_matrix

from planner.search.arrays import arc_arrays
from planner.deconflict.planner import Placement
from planner.deconflict.reservations import ReservationTable
from planner.deconflict.trajectory import alpha_cut, footprint
from planner.flight.model import leg_flights
from planner.flight.table import arc_flights
from planner.airspace.legs import LegBuilder


class SpaceTimeAStar:
    """The baseline planner for one network, aircraft and settings."""

    def __init__(self, network, airspace, aircraft, settings, *, step_s: float = 1.0, max_expansions: int = 20000):
        self.network, self.airspace, self.settings = network, airspace, settings
        self.aircraft, self.step_s, self.max_expansions = aircraft, step_s, max_expansions
        self.legs = LegBuilder(network)
        self.alpha = settings.conflict_possibility
        arrays = arc_arrays(network)
        table = arc_flights(network, aircraft)
        corners = table.durations
        spread = 1.0 - self.alpha
        self.lo = corners[:, 1] - spread * (corners[:, 1] - corners[:, 0])
        self.hi = corners[:, 2] + spread * (corners[:, 3] - corners[:, 2])
        self.arrays = arrays
        lengths = np.array([network.graph.edges[arrays.nodes[t], arrays.nodes[h]].get("cost").m
                            for t, h in zip(arrays.tails.tolist(), arrays.heads.tolist())])
        airway = np.array([arrays.nodes[t][0] == arrays.nodes[h][0] for t, h in zip(arrays.tails, arrays.heads)])
        self.clearance = settings.separation.horizontal_m / float(np.min(lengths[airway] / self.hi[airway]))
        self.out = [[] for _ in range(arrays.n)]
        for i, (t, h) in enumerate(zip(arrays.tails.tolist(), arrays.heads.tolist())):
            self.out[t].append((i, h))
        self.pieces = [self._arc_pieces(i) for i in range(arrays.tails.size)]
        self.reverse = csr_matrix((self.lo, (arrays.heads, arrays.tails)), shape=(arrays.n, arrays.n))
        self._heuristics: dict[int, np.ndarray] = {}
        self.table = ReservationTable()

    def _leg(self, tail, head):
        return SimpleNamespace(tail=tail, head=head, altitude_from_m=self.network.altitude(tail[0]),
                               altitude_to_m=self.network.altitude(head[0]), horizontal_m=0.0)

    def _arc_pieces(self, i: int):
        tail, head = self.arrays.nodes[self.arrays.tails[i]], self.arrays.nodes[self.arrays.heads[i]]
        zone = self.airspace.zone(head)
        if tail[0] == head[0]:
            street, direction = self.airspace.street(SimpleNamespace(tail=tail, head=head))
            return ("airway", street, direction, zone)
        return ("vertical", self._leg(tail, head), zone)

    def _free(self, rows, t0: float) -> bool:
        return bool(self.table.windows_of(rows, t0, t0))

    def place(self, index: int, request, origin, destination, layer: str) -> Placement:
        """Search, reserve and return the placement of one flight (offsets from its departure)."""
        n = self.arrays.index
        start, goal = n[(layer, origin)], n[(layer, destination)]
        if goal not in self._heuristics:
            self._heuristics[goal] = csgraph.dijkstra(self.reverse, indices=goal)
        h = self._heuristics[goal]
        columns = self.legs([(layer, origin)])
        up_cut, down_cut = (alpha_cut(d, self.alpha) for d in leg_flights(columns, self.aircraft)[0])
        landing = self.legs([(layer, destination)])[-1]
        c = self.clearance
        takeoff = self.airspace.vertical_spec(columns[0], (0.0, 0.0), up_cut) + [
            (self.airspace.zone((layer, origin)), -1, False, up_cut[0] - c, up_cut[1] + c, 0, 0, 0, 0)]
        ground = -1                                     # the state "on the ground at the origin"
        heap = [(request.earliest_s + up_cut[0] + h[start], request.earliest_s, ground, 0.0, 0.0, ())]
        closed, expansions = set(), 0
        while heap and expansions < self.max_expansions:
            _, t0, node, lo, hi, path = heapq.heappop(heap)
            if node == ground:                          # wait one more step, or take off now
                expansions += 1
                if t0 + self.step_s <= request.latest_s:
                    heapq.heappush(heap, (t0 + self.step_s + up_cut[0] + h[start], t0 + self.step_s, ground,
                                          0.0, 0.0, ()))
                if self._free(takeoff, t0):
                    heapq.heappush(heap, (t0 + up_cut[0] + h[start], t0, start, up_cut[0], up_cut[1], (start,)))
                continue
            key = (node, int((t0 + lo) // self.step_s))
            if key in closed:
                continue
            closed.add(key)
            expansions += 1
            if node == goal:
                rows = self.airspace.vertical_spec(landing, (lo, hi), (lo + down_cut[0], hi + down_cut[1]))
                if self._free(rows, t0):
                    return self._reserve(index, request, path, t0)
                continue
            for arc, head in self.out[node]:
                d_lo, d_hi = self.lo[arc], self.hi[arc]
                if not np.isfinite(h[head]) or head in path:
                    continue
                pieces = self.pieces[arc]
                if pieces[0] == "airway":
                    _, street, direction, zone = pieces
                    rows = [(street, direction, False, lo, hi + d_hi, lo, hi, lo + d_lo, hi + d_hi),
                            (zone, -1, False, lo + d_lo - c, hi + d_hi + c, 0, 0, 0, 0)]
                else:
                    rows = self.airspace.vertical_spec(pieces[1], (lo, hi), (lo + d_lo, hi + d_hi))
                if self._free(rows, t0):
                    heapq.heappush(heap, (t0 + lo + d_lo + h[head], t0, head, lo + d_lo, hi + d_hi, path + (head,)))
        return Placement(request, f"space-time A*: nothing found in {expansions} expansions")

    def _reserve(self, index, request, path, t0) -> Placement:
        from planner.deconflict.planner import Candidate

        nodes = [self.arrays.nodes[i] for i in path]
        legs = self.legs(nodes)
        durations = tuple(leg_flights(legs, self.aircraft)[0])
        fp = footprint(legs, durations, self.airspace, self.alpha)
        self.table.add(fp, t0, index)
        request = type(request)(request.id, (Candidate(legs, durations, "space-time A*"),), request.earliest_s,
                                request.latest_s, request.priority)
        return Placement(request, None, 0, t0, (), fp)


def run(network, airspace, aircraft, settings, flights, requests, *, budget_s: float,
        max_flights: int | None = None, **options):
    """Place flights in our order until ``budget_s`` has passed (or ``max_flights`` were tried):
    ``(placements, seconds, flights tried)``."""
    planner = SpaceTimeAStar(network, airspace, aircraft, settings, **options)
    order = sorted(range(len(requests)), key=lambda i: (requests[i].priority, requests[i].earliest_s, i))
    order = order[:max_flights]
    started = time.perf_counter()
    placements = []
    for index in order:
        if time.perf_counter() - started > budget_s:
            break
        f = flights[index]
        placements.append(planner.place(index, requests[index], f.origin, f.destination, f.layer))
    return placements, time.perf_counter() - started, len(placements)


__all__ = ["SpaceTimeAStar", "run"]
