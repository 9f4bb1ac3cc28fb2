"""SIPP over the whole layered graph: for a flight none of whose candidate routes fits its window.

The search runs on the arrays of the network (every open arc on every layer, connectors included)
with the flight model's per-arc durations (:func:`planner.flight.table.arc_flights`, cut at α). A
state is an airway node with the *window* of departures ``t0`` that keep the path so far clear of
every reservation, plus the α-cut offsets of the arrival there; expanding an arc keeps the part of
the window its street and head zone (or a vertical arc's column windows and zones), and their nearby pieces, leave free: the safe intervals of
SIPP (Phillips & Likhachev 2011) on the departure axis, since without airborne waiting the whole
route moves with ``t0``. One successor per free window; states are closed per (node, safe interval
of its zone), keyed by the earliest arrival. The zone clearance uses the aircraft's slowest speed over
the whole network, at least the route's own. The route found is rebuilt from planner.airspace.legs and the
flight model and checked against the table once more, and against the flight's battery, before it is
returned; one that fails either lets the search go on.
"""

from __future__ import annotations

import heapq
from types import SimpleNamespace

import numpy as np
from scipy.sparse import csgraph, csr_matrix

from planner.search.arrays import arc_arrays
from planner.deconflict.planner import Candidate
from planner.deconflict.reservations import ReservationTable
from planner.deconflict.trajectory import alpha_cut, footprint
from planner.flight.model import leg_flights
from planner.flight.table import arc_flights
from planner.airspace.legs import LegBuilder
from planner.search.routes import route_from_nodes

__all__ = ["GraphSIPP"]


class GraphSIPP:
    """The whole-graph search for one network, airspace, aircraft (in ``winds``, default calm air) and α.

    The search steps with the table's constant-speed arc times; ``durations(legs)`` gives a whole
    route's leg durations as it is planned with (the autopilot's, a takeoff that may end later:
    ``zsp.deconfliction.start_tolerant``; default the flight model's); a route is only returned clear
    with those, and one that is not lets the search go on.
    """

    def __init__(self, network, airspace, aircraft, alpha: float, *, winds=None, max_expansions: int = 5000,
                 durations=None):
        self.network, self.airspace, self.aircraft, self.alpha = network, airspace, aircraft, alpha
        self.winds, self.max_expansions = winds, max_expansions
        self.durations = durations or (lambda legs: leg_flights(legs, aircraft, winds)[0])
        self.legs = LegBuilder(network)
        arrays = self.arrays = arc_arrays(network)
        corners = arc_flights(network, aircraft, winds).durations
        spread = 1.0 - alpha
        self.lo = corners[:, 1] - spread * (corners[:, 1] - corners[:, 0])
        self.hi = corners[:, 2] + spread * (corners[:, 3] - corners[:, 2])
        nodes, tails, heads = arrays.nodes, arrays.tails.tolist(), arrays.heads.tolist()
        airway = np.array([nodes[t][0] == nodes[h][0] for t, h in zip(tails, heads)], dtype=bool)
        lengths = np.array([leg.horizontal_m for leg in self.legs.arcs((nodes[t], nodes[h]) for t, h in zip(tails, heads))])
        usable = airway & np.isfinite(self.hi) & (self.hi > 0)
        # No airway arc to fly (every one closed, or too windy): nothing to search, no headway to keep.
        self.clearance = airspace.reach_m / float(np.min(lengths[usable] / self.hi[usable])) \
            if usable.any() else 0.0
        self.out: list[list[tuple[int, int]]] = [[] for _ in range(arrays.n)]
        for i, (t, h) in enumerate(zip(tails, heads)):
            if np.isfinite(self.hi[i]):
                self.out[t].append((i, h))
        self._queries: dict[int, tuple] = {}
        finite = np.isfinite(self.lo)
        self.reverse = csr_matrix((self.lo[finite], (arrays.heads[finite], arrays.tails[finite])),
                                  shape=(arrays.n, arrays.n))
        self._to: dict[int, np.ndarray] = {}

    def _query(self, arc: int) -> tuple:
        """:meth:`_arc_query` of arc number ``arc``, made when a search first flies it: a search expands a few
        hundred states, a city has tens of thousands of arcs."""
        found = self._queries.get(arc)
        if found is None:
            nodes, network = self.arrays.nodes, self.network
            tail, head = nodes[self.arrays.tails[arc]], nodes[self.arrays.heads[arc]]
            leg = SimpleNamespace(tail=tail, head=head, altitude_from_m=network.altitude(tail[0]),
                                  altitude_to_m=network.altitude(head[0]), horizontal_m=0.0 if tail[1] == head[1] else 1.0)
            found = self._queries[arc] = self._arc_query(self.airspace.leg_pieces(leg), self.airspace.zone(head),
                                                         self.airspace.near_rows(leg), self.lo[arc], self.hi[arc])
        return found

    def _arc_query(self, kind, zone, near, d_lo, d_hi):
        """The query rows of flying an arc as ``(pieces, directions, verticals, A, B, C)``: their float
        columns are ``lo * A + hi * B + C`` for the arc's entry cut ``[lo, hi]`` (the arc's street and
        nearby spans at constant speed, or a vertical arc's rows over their spans at constant rate; then
        its head's zone from the earliest arrival less the clearance to the latest plus it)."""
        c = self.clearance
        spans = [(piece, direction, a, b) for piece, _, direction, a, b in kind[1]] if kind[0] else \
            ((kind[1], kind[2], 0.0, 1.0), *near)
        rows = [(piece, direction, kind[0], (1, 0, 1, 0, 1, 0), (0, 1, 0, 1, 0, 1),
                 (a * d_lo, b * d_hi, a * d_lo, a * d_hi, b * d_lo, b * d_hi))
                for piece, direction, a, b in spans]
        rows.append((zone, -1, False, (1, 0, 0, 0, 0, 0), (0, 1, 0, 0, 0, 0), (d_lo, d_hi, 0.0, 0.0, 0.0, 0.0)))
        columns = list(zip(*rows))
        offset = np.zeros((len(rows), 6))
        offset[-1, :2] = (-c, c)
        return (np.asarray(columns[0], dtype=np.int64), np.asarray(columns[1], dtype=np.int64),
                np.asarray(columns[2], dtype=bool), np.asarray(columns[3], dtype=float),
                np.asarray(columns[4], dtype=float), np.asarray(columns[5], dtype=float), offset)

    def place(self, table: ReservationTable, start_node, goal_node, earliest_s: float, latest_s: float, *,
              battery=None):
        """``(t0, candidate, footprint)`` of the earliest-arriving clear route in the window whose energy
        ``battery`` (a :class:`~planner.deconflict.energy.Battery`, ``None``: not checked) can fly, or ``None``."""
        index = self.arrays.index
        start, goal = index[start_node], index[goal_node]
        if goal not in self._to:
            self._to[goal] = csgraph.dijkstra(self.reverse, indices=goal)
        to_goal = self._to[goal]
        if not np.isfinite(to_goal[start]):
            return None
        columns = (self.legs([start_node])[0], self.legs([goal_node])[-1])        # the takeoff, the landing at the goal
        up, down = (alpha_cut(d, self.alpha) for d in leg_flights(columns, self.aircraft, self.winds)[0])
        c = self.clearance
        takeoff = self.airspace.vertical_spec(columns[0], (0.0, 0.0), up) + [
            (self.airspace.zone(start_node), -1, False, up[0] - c, up[1] + c, 0, 0, 0, 0)]
        landing = self.airspace.vertical_spec(columns[1], (0.0, 0.0), down)
        heap = []
        for lo_t0, hi_t0 in table.windows_of(takeoff, earliest_s, latest_s):
            heapq.heappush(heap, (lo_t0 + up[0] + to_goal[start], lo_t0, hi_t0, start, up[0], up[1], (start,)))
        closed, expansions = set(), 0
        while heap and expansions < self.max_expansions:
            _, w_lo, w_hi, node, lo, hi, path = heapq.heappop(heap)
            key = (node, round(w_lo + lo, 3))
            if key in closed:
                continue
            closed.add(key)
            expansions += 1
            if node == goal:
                rows = [(p, d, v, lo + a, hi + b, lo + a, hi + b, lo + a, hi + b) for p, d, v, a, b, *_ in landing]
                for t0, _ in table.windows_of(rows, w_lo, w_hi):
                    found = self._checked(table, path, t0, battery)
                    if found is not None:
                        return found
                continue
            for arc, head in self.out[node]:
                if head in path or not np.isfinite(to_goal[head]):
                    continue
                d_lo, d_hi = self.lo[arc], self.hi[arc]
                pieces, dirs, verts, at_lo, at_hi, plus, offset = self._query(arc)
                rows = lo * at_lo + hi * at_hi + plus + offset
                for n_lo, n_hi in table.query_windows(pieces, dirs, verts, rows, w_lo, w_hi):
                    heapq.heappush(heap, (n_lo + lo + d_lo + to_goal[head], n_lo, n_hi, head, lo + d_lo, hi + d_hi,
                                          path + (head,)))
        return None

    def _checked(self, table, path, t0, battery):
        nodes = [self.arrays.nodes[i] for i in path]
        legs = self.legs(nodes)
        if battery is not None:
            energy = battery.legs_energy(legs)
            if not battery.within(energy):
                return None
        else:
            energies = leg_flights(legs, self.aircraft, self.winds)[1]
            energy = sum(energies[1:], energies[0])
        durations = tuple(self.durations(legs))
        fp = footprint(legs, durations, self.airspace, self.alpha)
        if table.forbidden(fp, t_min=t0, t_max=t0).covering(t0).any():      # only the intervals around t0
            return None
        route = route_from_nodes(self.network.graph, "sipp", nodes)
        return t0, Candidate(legs, durations, label=f"sipp@{nodes[0][0]}", route=route, energy_wh=energy), fp
