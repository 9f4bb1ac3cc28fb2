"""The reservation table's compiled queries against plain numpy and Python over the same reservations."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings, strategies as st

from planner.deconflict.reservations import MARGIN_S, ReservationTable, free_windows
from planner.deconflict.trajectory import KIND_STREET, KIND_ZONE, Footprint

STREETS = 3                     # pieces 0..2 are streets, 3..5 zones


def _footprint(rows: list[tuple], clearance: float) -> Footprint:
    """Rows ``(piece, direction, vertical, lo, width, in_width)``: a street's entry and exit intervals inside."""
    piece = np.array([r[0] for r in rows], dtype=np.int64)
    street = piece < STREETS
    lo = np.array([r[3] for r in rows], dtype=float)
    hi = lo + np.array([r[4] for r in rows], dtype=float)
    in_hi = np.minimum(lo + np.array([r[5] for r in rows]), hi)
    return Footprint(piece, np.where(street, KIND_STREET, KIND_ZONE).astype(np.int8),
                     np.where(street, [r[1] for r in rows], -1).astype(np.int8), np.array([r[2] for r in rows]),
                     lo, hi, lo, in_hi, np.maximum(hi - (in_hi - lo), lo), hi, clearance, np.zeros((0, 2)),
                     np.zeros((0, 2)), np.zeros(len(rows), dtype=np.int64))


row = st.tuples(st.integers(0, 5), st.integers(0, 1), st.booleans(), st.floats(0, 300), st.floats(0.5, 80),
                st.floats(0, 40))
flight = st.tuples(st.lists(row, min_size=1, max_size=6), st.floats(0, 600), st.floats(0, 10))


def _pairs(placed, fp: Footprint) -> list[tuple[float, float, int]]:
    """The forbidden intervals by the closed form of docs/deconfliction.md, pair by pair in Python."""
    out = []
    for m in range(len(fp)):
        for number, (other, t0) in enumerate(placed):
            for r in range(len(other)):
                if other.piece[r] != fp.piece[m]:
                    continue
                start, end = other.lo[r] + t0 - fp.hi[m], other.hi[r] + t0 - fp.lo[m]
                if other.kind[r] == KIND_STREET and other.direction[r] == fp.direction[m]:
                    h = max(other.clearance_s, fp.clearance_s)
                    start = min(other.in_lo[r] + t0 - h - fp.in_hi[m], other.out_lo[r] + t0 - h - fp.out_hi[m])
                    end = max(other.in_hi[r] + t0 + h - fp.in_lo[m], other.out_hi[r] + t0 + h - fp.out_lo[m])
                if start - MARGIN_S < end + MARGIN_S:
                    out.append((start, end, number))
    return out


@settings(max_examples=150, deadline=None)
@given(st.lists(flight, max_size=8), flight, st.floats(0, 500), st.floats(0, 900))
def test_windows_and_forbidden_intervals_are_those_of_the_pairs(flights, query, t_min, span):
    table, placed = ReservationTable(), []
    for number, (rows, t0, clearance) in enumerate(flights):
        fp = _footprint(rows, clearance)
        table.add(fp, t0, number)
        placed.append((fp, t0))
    fp = _footprint(query[0], query[2])
    forbidden = table.forbidden(fp)
    expected = _pairs(placed, fp)
    assert forbidden.flight.tolist() == [number for *_, number in expected]
    assert forbidden.start.tolist() == [s - MARGIN_S for s, *_ in expected]
    assert forbidden.end.tolist() == [e + MARGIN_S for _, e, _ in expected]
    t_max = t_min + span
    windows = table.windows(fp, t_min, t_max)
    assert windows == free_windows(forbidden, t_min, t_max)
    for a, b in windows:                  # free points are free, and the points between windows are not
        for t in (a, (a + b) / 2, b):
            assert not forbidden.covering(t).any()
    for (_, b), (a, _) in zip(windows, windows[1:]):
        assert forbidden.covering((a + b) / 2).any()


@settings(max_examples=100, deadline=None)
@given(st.lists(flight, max_size=8), st.integers(3, 5), st.floats(0, 900), st.floats(0, 60))
def test_zone_free_until_is_the_first_later_reservation(flights, zone, start, offset):
    table, lows = ReservationTable(), []
    for number, (rows, t0, clearance) in enumerate(flights):
        fp = _footprint(rows, clearance)
        table.add(fp, t0, number)
        lows += [fp.lo[r] + t0 for r in range(len(fp)) if fp.piece[r] == zone and fp.hi[r] + t0 > start]
    assert table.zone_free_until(zone, start, offset) == (min(lows) - offset if lows else np.inf)
    lo, hi = table.piece_intervals(zone)
    assert lo.size == sum(int((_footprint(r, c).piece == zone).sum()) for r, _, c in flights)
