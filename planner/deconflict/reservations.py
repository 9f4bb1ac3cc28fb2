"""The reservation table: every placed flight's footprint at its departure, and which departures a new one may take.

Two occupancies of one piece conflict when their intervals overlap, except two drones on one street in
the same direction (on the street, or on a nearby piece of it): they may follow each other when the follower enters and leaves at least the
headway ``h = max(h_A, h_B)`` after the leader (each drone's clearance time, see
:mod:`planner.deconflict.trajectory`), and two vertical legs' zone and nearby rows, which never conflict
(their column windows keep them apart: :data:`planner.deconflict.airspace.SHARED_BY_COLUMNS`). For a footprint shifted by ``t0`` each reservation therefore
forbids one open interval of departures ``t0``; :meth:`ReservationTable.forbidden` returns them all
as arrays, and :meth:`ReservationTable.windows` the safe windows of departures outside all of them
(compiled, :mod:`planner.deconflict._kernels`; :func:`free_windows` is the same in numpy over a
:class:`Forbidden`).
"""

from __future__ import annotations

import numpy as np

from planner.deconflict._kernels import F_FIELDS, I_FIELDS, link_rows, pair_intervals, safe_windows, zone_free_until
from planner.deconflict.trajectory import Footprint

__all__ = ["ReservationTable", "Forbidden", "free_windows", "CONFLICT_KINDS"]

#: The kinds of conflict the summaries count.
CONFLICT_KINDS = ("same piece", "head-on", "crossing", "vertical", "nearby")
#: Forbidden intervals are widened by this much (s) on both sides, so that floating-point rounding in
#: the sums of interval ends can never leave a conflict that exact arithmetic would find, and two
#: reservations kept apart stay apart in the exported intents, whose times are written to the
#: microsecond, rounded outwards (:mod:`missions.intents`): more than twice that.
MARGIN_S = 2.5e-6


class Forbidden:
    """Open intervals ``(start, end)`` of forbidden departures, each with the flight and kind that forbid it."""

    __slots__ = ("start", "end", "flight", "kind")

    def __init__(self, start: np.ndarray, end: np.ndarray, flight: np.ndarray, kind: np.ndarray) -> None:
        self.start, self.end, self.flight, self.kind = start, end, flight, kind

    def covering(self, t0: float) -> np.ndarray:
        """A mask of the intervals that contain ``t0``."""
        return (self.start < t0) & (t0 < self.end)


class ReservationTable:
    """Occupancies of placed flights, in absolute time, indexed by piece (a list of rows per piece,
    walked by the compiled kernels of :mod:`planner.deconflict._kernels`)."""

    def __init__(self) -> None:
        self._size = 0
        self._f = np.empty((1024, len(F_FIELDS)))
        self._i = np.empty((1024, len(I_FIELDS)), dtype=np.int64)
        self._nxt = np.empty(1024, dtype=np.int64)
        self._head = np.full(256, -1, dtype=np.int64)
        self._tail = np.full(256, -1, dtype=np.int64)
        self._count = np.zeros(256, dtype=np.int64)

    def __len__(self) -> int:
        return self._size

    def _grow(self, extra: int, pieces: int) -> None:
        need = self._size + extra
        if need > self._nxt.size:
            capacity = max(need, 2 * self._nxt.size)
            self._f = np.concatenate([self._f[:self._size], np.empty((capacity - self._size, self._f.shape[1]))])
            self._i = np.concatenate([self._i[:self._size],
                                      np.empty((capacity - self._size, self._i.shape[1]), dtype=np.int64)])
            self._nxt = np.concatenate([self._nxt[:self._size], np.empty(capacity - self._size, dtype=np.int64)])
        if pieces > self._head.size:
            more = max(pieces, 2 * self._head.size) - self._head.size
            self._head = np.concatenate([self._head, np.full(more, -1, dtype=np.int64)])
            self._tail = np.concatenate([self._tail, np.full(more, -1, dtype=np.int64)])
            self._count = np.concatenate([self._count, np.zeros(more, dtype=np.int64)])

    def add(self, fp: Footprint, t0: float, flight: int) -> None:
        """Reserve ``fp`` departing at ``t0`` for flight number ``flight``."""
        n = len(fp)
        if not n:
            return
        self._grow(n, int(fp.piece.max()) + 1)
        rows = slice(self._size, self._size + n)
        for column, name in enumerate(F_FIELDS[:-1]):
            self._f[rows, column] = getattr(fp, name) + t0
        self._f[rows, -1] = fp.clearance_s
        for column, value in enumerate((fp.direction, fp.kind, fp.vertical, flight)):
            self._i[rows, column] = value
        link_rows(fp.piece, self._size, self._head, self._tail, self._nxt)
        np.add.at(self._count, fp.piece, 1)
        self._size += n

    def _query(self, fp: Footprint) -> tuple:
        rows = np.column_stack([fp.lo, fp.hi, fp.in_lo, fp.in_hi, fp.out_lo, fp.out_hi])
        return (self._f, self._i, self._head, self._nxt, self._count, fp.piece, fp.direction.astype(np.int64),
                fp.vertical, rows, fp.clearance_s)

    def piece_intervals(self, piece: int) -> tuple[np.ndarray, np.ndarray]:
        """The ``(lo, hi)`` arrays of the reservations of one piece, in insertion order."""
        rows = []
        r = self._head[piece] if piece < self._head.size else -1
        while r >= 0:
            rows.append(r)
            r = self._nxt[r]
        return self._f[rows, 0], self._f[rows, 1]

    def zone_free_until(self, zone: int, start: float, hi_offset: float) -> float:
        """The latest segment start ``tau'`` for which ``zone`` stays free from ``start`` to ``tau' + hi_offset``."""
        return float(zone_free_until(self._f, self._head, self._nxt, zone, start, hi_offset))

    def forbidden(self, fp: Footprint, margin_s: float = MARGIN_S, t_min: float = -np.inf,
                  t_max: float = np.inf) -> Forbidden:
        """The departures ``t0`` at which ``fp`` would conflict with a reservation, one interval per pair
        (only those that meet ``(t_min, t_max)``).

        Each interval is widened by ``margin_s`` (0 to count conflicts exactly as they are).
        """
        return Forbidden(*pair_intervals(*self._query(fp), margin_s, t_min, t_max))

    def windows(self, fp: Footprint, t_min: float, t_max: float) -> list[tuple[float, float]]:
        """``free_windows(self.forbidden(fp), t_min, t_max)``, computed without the intervals outside it."""
        found = safe_windows(*self._query(fp), MARGIN_S, t_min, t_max)
        return [(a, b) for a, b in found.tolist()]

    def windows_of(self, spec: list[tuple], t_min: float, t_max: float, clearance_s: float = 0.0) -> list[tuple[float, float]]:
        """The safe windows of explicit query rows ``(piece, direction, vertical, lo, hi, in_lo, in_hi, out_lo,
        out_hi)`` (offsets as in :class:`Footprint`; zones and columns do not read the in/out columns)."""
        cols = list(zip(*spec))
        return self.query_windows(np.asarray(cols[0], dtype=np.int64), np.asarray(cols[1], dtype=np.int64),
                                  np.asarray(cols[2], dtype=bool), np.asarray([row[3:] for row in spec], dtype=float),
                                  t_min, t_max, clearance_s)

    def query_windows(self, pieces: np.ndarray, directions: np.ndarray, verticals: np.ndarray, rows: np.ndarray,
                      t_min: float, t_max: float, clearance_s: float = 0.0) -> list[tuple[float, float]]:
        """:meth:`windows_of` with the query's columns as arrays (``rows``: the six float columns, ``(n, 6)``)."""
        found = safe_windows(self._f, self._i, self._head, self._nxt, self._count, pieces, directions, verticals,
                             rows.reshape(-1, 6), clearance_s, MARGIN_S, t_min, t_max)
        return [(a, b) for a, b in found.tolist()]


def free_windows(forbidden: Forbidden, t_min: float, t_max: float) -> list[tuple[float, float]]:
    """The maximal closed windows of ``[t_min, t_max]`` outside every forbidden open interval, in order."""
    if not forbidden.start.size:
        return [(t_min, t_max)] if t_min <= t_max else []
    order = np.argsort(forbidden.start, kind="stable")
    start = forbidden.start[order]
    reach = np.maximum.accumulate(forbidden.end[order])
    # A block of overlapping intervals starts where a start is at or past the reach of all before it.
    new = np.concatenate(([True], start[1:] >= reach[:-1]))
    first = np.flatnonzero(new)
    block_start = start[first]
    block_end = reach[np.concatenate((first[1:] - 1, [start.size - 1]))]
    lows = np.concatenate(([-np.inf], block_end))
    highs = np.concatenate((block_start, [np.inf]))
    lows, highs = np.maximum(lows, t_min), np.minimum(highs, t_max)
    keep = lows <= highs
    return list(zip(lows[keep].tolist(), highs[keep].tolist()))
