"""The reservation table's hot loops, compiled with numba: pairs of occupancies and their safe windows.

The table keeps its occupancies in flat arrays, one linked list of rows per piece in insertion order
(``head``/``tail`` per piece, ``nxt`` per row), so that a query walks only the rows of its pieces
and an insertion costs O(1). ``F`` holds the float columns of each row (:data:`F_FIELDS`), ``I`` the
integer ones (:data:`I_FIELDS`). The arithmetic is that of :mod:`planner.deconflict.reservations`
(the closed form per pair, in the same order of operations), so the intervals are bit for bit the
ones numpy computed before.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from planner.deconflict.trajectory import KIND_STREET

__all__ = ["F_FIELDS", "I_FIELDS", "link_rows", "pair_intervals", "safe_windows", "zone_free_until"]

#: Float columns of a row: occupancy, street entry and exit intervals (absolute s), clearance time.
F_FIELDS = ("lo", "hi", "in_lo", "in_hi", "out_lo", "out_hi", "clearance")
#: Integer columns of a row: street direction, KIND_*, vertical (0/1), flight number.
I_FIELDS = ("direction", "kind", "vertical", "flight")
_LO, _HI, _IN_LO, _IN_HI, _OUT_LO, _OUT_HI, _CLEAR = range(7)
_DIR, _KIND, _VERT, _FLIGHT = range(4)


@njit(cache=True)
def link_rows(pieces, first_row, head, tail, nxt):
    """Append rows ``first_row, first_row + 1, ...`` (one per entry of ``pieces``) to their pieces' lists."""
    for k in range(pieces.size):
        row = first_row + k
        p = pieces[k]
        nxt[row] = -1
        if head[p] < 0:
            head[p] = row
        else:
            nxt[tail[p]] = row
        tail[p] = row


@njit(cache=True)
def _count(pieces, count):
    total = 0
    for k in range(pieces.size):
        p = pieces[k]
        if p < count.size:
            total += count[p]
    return total


@njit(cache=True)
def pair_intervals(F, I, head, nxt, count, pieces, dirs, verts, rows, clearance, margin, t_min, t_max):
    """The forbidden open intervals of departures, one per (query row, table row of its piece) pair.

    ``rows`` holds the query's float columns (lo, hi, in_lo, in_hi, out_lo, out_hi offsets). Only the
    intervals that meet ``(t_min, t_max)`` are returned (``-inf, inf`` for all). Returns
    ``(start, end, flight, kind)`` with kind an index into CONFLICT_KINDS.
    """
    total = _count(pieces, count)
    start = np.empty(total)
    end = np.empty(total)
    flight = np.empty(total, dtype=np.int64)
    kind = np.empty(total, dtype=np.int8)
    n = 0
    for m in range(pieces.size):
        p = pieces[m]
        if p >= head.size:
            continue
        r = head[p]
        while r >= 0:
            s = F[r, _LO] - rows[m, 1]
            e = F[r, _HI] - rows[m, 0]
            same = I[r, _KIND] == KIND_STREET and I[r, _DIR] == dirs[m]
            if same:
                h = max(F[r, _CLEAR], clearance)
                s = min(F[r, _IN_LO] - h - rows[m, 3], F[r, _OUT_LO] - h - rows[m, 5])
                e = max(F[r, _IN_HI] + h - rows[m, 2], F[r, _OUT_HI] + h - rows[m, 4])
            s -= margin
            e += margin
            if s < e and e > t_min and s < t_max:
                start[n] = s
                end[n] = e
                flight[n] = I[r, _FLIGHT]
                if I[r, _VERT] != 0 or verts[m]:
                    kind[n] = 3
                elif I[r, _KIND] == KIND_STREET:
                    kind[n] = 0 if same else 1
                else:
                    kind[n] = 2
                n += 1
            r = nxt[r]
    return start[:n], end[:n], flight[:n], kind[:n]


@njit(cache=True)
def _merge(start, end, t_min, t_max):
    """The maximal closed windows of ``[t_min, t_max]`` outside the open intervals, as ``(k, 2)``: the gap
    before each block of overlapping intervals (in start order) and after the last one."""
    out = np.empty((start.size + 1, 2))
    k = 0
    reach = -np.inf
    for i in np.argsort(start, kind="mergesort"):
        if start[i] >= reach:
            a, b = max(reach, t_min), min(start[i], t_max)
            if a <= b:
                out[k, 0], out[k, 1] = a, b
                k += 1
        reach = max(reach, end[i])
    a = max(reach, t_min)
    if a <= t_max:
        out[k, 0], out[k, 1] = a, t_max
        k += 1
    return out[:k]


@njit(cache=True)
def safe_windows(F, I, head, nxt, count, pieces, dirs, verts, rows, clearance, margin, t_min, t_max):
    """The windows of departures in ``[t_min, t_max]`` at which the query rows conflict with no reservation."""
    start, end, _, _ = pair_intervals(F, I, head, nxt, count, pieces, dirs, verts, rows, clearance, margin,
                                      t_min, t_max)
    return _merge(start, end, t_min, t_max)


@njit(cache=True)
def zone_free_until(F, head, nxt, piece, start, hi_offset):
    """The latest segment start for which ``piece`` stays free from ``start`` to it plus ``hi_offset``."""
    best = np.inf
    if piece < head.size:
        r = head[piece]
        while r >= 0:
            if F[r, _HI] > start and F[r, _LO] < best:
                best = F[r, _LO]
            r = nxt[r]
    return best - hi_offset
