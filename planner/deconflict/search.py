"""Safe-interval search for one flight on one candidate route against the reservation table.

The time axis of a route is its departure ``t0`` plus the hovers at the nodes where hovering is
allowed. Between two hover points the drone cannot wait, so the legs there form a *segment* whose
footprint moves rigidly with the segment's start time ``tau_i = t0 + w_1 + ... + w_i``; the
reservations forbid a union of open intervals of ``tau_i`` and the safe intervals are the windows in
between (:meth:`~planner.deconflict.reservations.ReservationTable.windows`). As in SIPP (Phillips & Likhachev
2011), a state is a segment and one of its safe intervals, reached at the earliest time in it;
successors are the safe intervals of the next segment reachable by hovering, which also needs the
hover node's zone (and its nearby pieces) free for the whole wait. Departure windows are the ground delay at the origin
(free, up to the latest departure); without hover points the search is one window lookup.

A hover is what the mission can hold (:class:`Hovering`): a whole multiple of ``step_s`` (an
ArduPilot waypoint holds whole seconds), reached as the smallest such wait that gets into the next
safe interval, and the hovers together within the energy the battery leaves for them. The state is
still closed at its earliest time, so the search stays the SIPP heuristic it was: a later time in a
safe interval, which a whole-second wait from it might fit where the earliest does not, is not tried.
A hover point that is a sync (:mod:`planner.deconflict.resync`) holds until a time of day, to the
millisecond: its wait is any length, added to the earliest time the sync allows.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass

import numpy as np

from planner.deconflict.reservations import Forbidden, ReservationTable
from planner.deconflict.trajectory import Footprint

__all__ = ["Slot", "Hovering", "place", "blockers"]


@dataclass(frozen=True, slots=True)
class Slot:
    """Where a flight fits: its departure and the hover after each leg named in ``hover_after``."""

    departure_s: float
    hovers: tuple[float, ...]


@dataclass(frozen=True, slots=True)
class Hovering:
    """What a flight may hover: at most ``max_s`` each time, in whole multiples of ``step_s`` (0: any
    length), and together at most ``budget_wh``, a second at hover point ``i`` costing ``wh_per_s[i]``."""

    max_s: float = 0.0
    step_s: float = 0.0
    wh_per_s: tuple[float, ...] = ()
    budget_wh: float = math.inf

    def wait(self, needed_s: float) -> float:
        """The shortest hover of whole steps that lasts at least ``needed_s`` (to rounding, 1e-9 of a step)."""
        if self.step_s <= 0 or needed_s <= 0:
            return max(needed_s, 0.0)
        return math.ceil(needed_s / self.step_s - 1e-9) * self.step_s

    def room_s(self, point: int, spent_wh: float) -> float:
        """The longest hover at hover point ``point`` after ``spent_wh`` went on the hovers before it."""
        rate = self.wh_per_s[point] if self.wh_per_s else 0.0
        return self.max_s if rate <= 0 else min(self.max_s, (self.budget_wh - spent_wh) / rate)


def place(fp: Footprint, table: ReservationTable, earliest_s: float, latest_s: float,
          hovering: Hovering = Hovering()) -> Slot | None:
    """The earliest-arriving conflict-free departure and hovers for ``fp``, or ``None``."""
    segments = int(fp.segment.max()) + 1 if len(fp) else 1
    if segments == 1:
        windows = table.windows(fp, earliest_s, latest_s)
        return Slot(windows[0][0], ()) if windows else None
    horizon = latest_s + hovering.max_s * (segments - 1)
    safe = [table.windows(fp.rows(fp.segment == i), earliest_s, horizon) for i in range(segments)]
    start = [(lo, 0, index, lo, (), 0.0) for index, (lo, _) in enumerate(safe[0]) if lo <= latest_s]
    heapq.heapify(start)
    heap, closed = start, set()
    while heap:
        tau, i, window, departure, waits, spent = heapq.heappop(heap)
        if (i, window) in closed:
            continue
        closed.add((i, window))
        if i == segments - 1:
            return Slot(departure, waits)
        _, pieces, lo, hi, sync = fp.hover_points[i]
        room = hovering.room_s(i, spent)
        zone_limit = min(table.zone_free_until(piece, tau + lo, hi) for piece in pieces)
        for index, (w_lo, w_hi) in enumerate(safe[i + 1]):
            if w_hi < tau or (i + 1, index) in closed:
                continue
            if w_lo > min(tau + room, zone_limit):
                break
            wait = hovering.wait(w_lo - tau) if sync is None else max(w_lo - tau, 0.0)
            nxt = tau + wait
            if wait > room or nxt > w_hi or nxt > zone_limit:
                continue
            cost = wait * hovering.wh_per_s[i] if hovering.wh_per_s else 0.0
            heapq.heappush(heap, (nxt, i + 1, index, departure, waits + (wait,), spent + cost))
    return None


def blockers(forbidden: Forbidden, earliest_s: float, latest_s: float, limit: int = 3) -> list[tuple[int, int]]:
    """The flights (and conflict kinds) whose reservations cover most of the departure window, most first."""
    start = np.maximum(forbidden.start, earliest_s)
    end = np.minimum(forbidden.end, latest_s)
    overlap = end - start
    touching = (overlap > 0) | forbidden.covering(earliest_s)
    if not touching.any():
        return []
    flights, kinds, lengths = forbidden.flight[touching], forbidden.kind[touching], np.maximum(overlap[touching], 0)
    named, first, owner = np.unique(flights, return_index=True, return_inverse=True)
    totals = np.bincount(owner, weights=lengths, minlength=named.size)
    ranked = np.lexsort((named, -totals))[:limit]
    return [(int(named[i]), int(kinds[first[i]])) for i in ranked]
