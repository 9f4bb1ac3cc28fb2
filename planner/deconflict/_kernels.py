"""The reservation table's hot loops, compiled with numba: pairs of occupancies and their safe windows.

:func:`footprint_rows` builds a route's footprint rows (see :func:`planner.deconflict.trajectory.footprint`).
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

__all__ = ["F_FIELDS", "I_FIELDS", "KIND_STREET", "KIND_ZONE", "KIND_COLUMN", "KIND_NEAR", "SHARED_BY_COLUMNS",
           "link_rows", "pair_intervals",
           "safe_windows", "zone_free_until", "footprint_rows"]

#: The kinds of a footprint row (re-exported by :mod:`planner.deconflict.trajectory`).
KIND_STREET, KIND_ZONE, KIND_COLUMN, KIND_NEAR = 0, 1, 2, 3
#: The direction of a vertical leg's zone and nearby rows (:data:`planner.deconflict.airspace.SHARED_BY_COLUMNS`):
#: two of them never conflict, their column windows keep the two drones apart.
SHARED_BY_COLUMNS = -2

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
            if I[r, _DIR] == SHARED_BY_COLUMNS and dirs[m] == SHARED_BY_COLUMNS:     # two columns' zone rows
                r = nxt[r]
                continue
            s = F[r, _LO] - rows[m, 1]
            e = F[r, _HI] - rows[m, 0]
            directed = I[r, _KIND] == KIND_STREET or I[r, _KIND] == KIND_NEAR
            same = directed and I[r, _DIR] == dirs[m] and dirs[m] >= 0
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
                elif I[r, _KIND] == KIND_NEAR:
                    kind[n] = 4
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


@njit(cache=True)
def _node_clearance(v, cuts, legs, lengths, reach_m, clearance):
    """The clearance time at node ``v``: ``reach_m`` over the slowest speed (``length / hi``) of the
    horizontal legs within ``reach_m`` of it along the track, either side; the flight's ``clearance``
    (its slowest leg's) where a side reaches a vertical leg or the route's end first."""
    worst = 0.0
    for step in (-1, 1):
        left = reach_m
        j = v - 1 if step < 0 else v
        while True:
            if j < 0 or j >= legs.shape[0] or legs[j, 0] != 0:
                return clearance
            if lengths[j] > 0:
                worst = max(worst, cuts[j, 1] / lengths[j])
            if lengths[j] >= left:
                break
            left -= lengths[j]
            j += step
    return reach_m * worst


@njit(cache=True)
def footprint_rows(cuts, waits, legs, vrows, vspan, lengths, segs, split, reach_m, resync):
    """The rows of a footprint, in the order of :func:`planner.deconflict.trajectory.footprint`: streets,
    vertical legs' rows, node visits, then the hover points' second zone rows.

    ``legs`` is ``(K, 6)``: vertical (0/1), street piece, direction, tail zone, head zone, number of
    vertical rows (theirs in order in ``vrows``, ``(M, 3)``: piece, kind, direction, and ``vspan``,
    ``(M, 2)``: the fractions of the leg they are held from and to). Returns the entry and exit α-cuts,
    the clearance time, the float columns (lo, hi, in_lo, in_hi, out_lo, out_hi) as ``(n, 6)``, the
    int columns (piece, kind, direction, vertical, segment) as ``(n, 5)``, and the leg index of each
    hover point row (``-1`` for the others).

    ``resync`` is ``(K, 2)``: after a leg with a finite ``resync[k, 0]`` the drone holds until that
    offset and leaves by ``resync[k, 1]`` (a time resynchronisation), so the next leg's entry is that
    interval, not the sum of the legs before it (:mod:`planner.deconflict.resync`).
    """
    k_legs = cuts.shape[0]
    entry = np.zeros((k_legs, 2))
    acc_lo, acc_hi = 0.0, 0.0
    for k in range(k_legs):
        entry[k, 0], entry[k, 1] = acc_lo, acc_hi
        acc_lo += cuts[k, 0] + waits[k]
        acc_hi += cuts[k, 1] + waits[k]
        if np.isfinite(resync[k, 0]):
            acc_lo, acc_hi = resync[k, 0], resync[k, 1]
    exit_ = entry + cuts
    slowest = np.inf
    for k in range(k_legs):
        if legs[k, 0] == 0 and cuts[k, 1] > 0:
            slowest = min(slowest, lengths[k] / cuts[k, 1])
    clearance = reach_m / slowest if slowest < np.inf else 0.0
    n = 0
    for k in range(k_legs):
        n += legs[k, 5] if legs[k, 0] else 1
    for v in range(k_legs + 1):
        if (v >= 1 and legs[v - 1, 0] == 0) or (v < k_legs and legs[v, 0] == 0):
            n += 2 if v >= 1 and split[v - 1] else 1
    f = np.empty((n, 6))
    i = np.empty((n, 5), dtype=np.int64)
    hover_leg = np.full(n, -1, dtype=np.int64)
    r = 0
    for k in range(k_legs):                                  # streets
        if legs[k, 0] == 0:
            f[r, 0], f[r, 1], f[r, 2], f[r, 3] = entry[k, 0], exit_[k, 1], entry[k, 0], entry[k, 1]
            f[r, 4], f[r, 5] = exit_[k, 0], exit_[k, 1]
            i[r, 0], i[r, 1], i[r, 2], i[r, 3], i[r, 4] = legs[k, 1], KIND_STREET, legs[k, 2], 0, segs[k]
            r += 1
    c = 0
    for k in range(k_legs):                                  # vertical legs: each row over its span of the leg
        if legs[k, 0]:
            for _ in range(legs[k, 5]):
                a, b = vspan[c, 0], vspan[c, 1]
                f[r, 0] = (1 - a) * entry[k, 0] + a * exit_[k, 0]
                f[r, 1] = (1 - b) * entry[k, 1] + b * exit_[k, 1]
                f[r, 2], f[r, 3], f[r, 4], f[r, 5] = entry[k, 0], entry[k, 1], exit_[k, 0], exit_[k, 1]
                i[r, 0], i[r, 1], i[r, 2], i[r, 3], i[r, 4] = vrows[c, 0], vrows[c, 1], vrows[c, 2], 1, segs[k]
                c += 1
                r += 1
    start_hover = n
    for v in range(k_legs + 1):
        if (v >= 1 and legs[v - 1, 0] == 0) or (v < k_legs and legs[v, 0] == 0):
            if v >= 1 and split[v - 1]:
                start_hover -= 1
    h = start_hover
    for v in range(k_legs + 1):                              # node visits, and the hover points' copies
        if not ((v >= 1 and legs[v - 1, 0] == 0) or (v < k_legs and legs[v, 0] == 0)):
            continue
        zone = legs[v, 3] if v < k_legs else legs[k_legs - 1, 4]
        margin = _node_clearance(v, cuts, legs, lengths, reach_m, clearance)
        arrive = (entry[0, 0] if v == 0 else exit_[v - 1, 0]) - margin
        leave = (entry[v, 1] if v < k_legs else exit_[k_legs - 1, 1]) + margin
        seg = segs[min(v, k_legs - 1)]
        rows = (r, h) if v >= 1 and split[v - 1] else (r, -1)
        for q in rows:
            if q < 0:
                continue
            f[q, 0], f[q, 1], f[q, 2], f[q, 3], f[q, 4], f[q, 5] = arrive, leave, arrive, leave, arrive, leave
            i[q, 0], i[q, 1], i[q, 2], i[q, 3], i[q, 4] = zone, KIND_ZONE, -1, 0, seg if q == r else seg - 1
        if rows[1] >= 0:
            hover_leg[h] = v - 1
            h += 1
        r += 1
    return entry, exit_, clearance, f, i, hover_leg
