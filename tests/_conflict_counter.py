"""An independent conflict counter for deconflicted plans: brute force over all pairs of 4-D segments.

Written apart from planner.deconflict (it shares no code with it): every time is an exact
``Fraction`` (the α-cut of each fuzzy leg duration, summed from the departure), every pair of
segments of two different flights is compared, and the rules are those of docs/deconfliction.md
stated directly in space and time:

* two horizontal legs over the same two ground nodes at altitudes less than the vertical minimum
  apart: in opposite directions they conflict when their occupancy intervals overlap (head-on); in
  the same direction unless one enters and leaves at least the headway after the other (same piece);
* two node passages (the time a drone is within the horizontal minimum of a node, along its track,
  at the slowest speed of its horizontal legs that far from the node along its track, or of all of
  them where a vertical leg or the route's end is that near) at one ground node and altitudes less than the vertical minimum apart
  conflict when they overlap (crossing);
* a vertical leg at a ground node, flown at constant rate between its α-cuts (it is at the fraction
  ``f`` of its climb or descent at some time from ``(1 - f) lo(E) + f lo(X)`` to ``(1 - f) hi(E) + f
  hi(X)``, so where it may be in time and altitude is the quadrilateral of its four corners),
  conflicts with a passage of that node when at some instant of the passage it may be less than the
  vertical minimum from the passage's altitude, and with another vertical leg there when at some
  common instant the two may be less than the vertical minimum apart (vertical).

A flight is ``(id, legs, durations, departure_s, hovers)``: legs with ``tail``, ``head`` (layer,
ground id), ``altitude_from_m``, ``altitude_to_m``, ``horizontal_m``; durations with ``lower``,
``upper`` and, for the α-cut, the triangle's ``m`` (a trapezoid's ``m1``, ``m2``), ``alpha``, ``beta``.
A sixth element, when there, lists the flight's time resynchronisations ``(leg, leave_lo, leave_hi)``:
after that leg the drone holds at its head until ``leave_lo`` and is gone by ``leave_hi``, so the
next leg is entered in that interval whenever it arrived; a drone whose α-cut arrival there may
come after ``leave_lo`` is counted as a conflict of its own (``late for a sync``): it would not
leave at that time.
"""

from __future__ import annotations

from collections import Counter
from fractions import Fraction as F
from itertools import combinations


def _cut(duration, level: F) -> tuple[F, F]:
    low, high = (duration.m1, duration.m2) if hasattr(duration, "m1") else (duration.m, duration.m)
    return F(low) - (1 - level) * F(duration.alpha), F(high) + (1 - level) * F(duration.beta)


def segments(flight, horizontal_m: float, vertical_m: float, level: float) -> list[tuple]:
    """The 4-D segments of one flight: ``("leg", ...)``, ``("vertical", ...)`` and ``("node", ...)`` tuples."""
    _, legs, durations, departure, hovers, *rest = flight
    level = F(level)
    hovers = list(hovers) if hovers else [0] * len(legs)
    syncs = {k: (F(lo), F(hi)) for k, lo, hi in (rest[0] if rest else ())}
    enter_lo = enter_hi = F(departure)
    times = []
    out = []
    for k, (duration, wait) in enumerate(zip(durations, hovers)):
        lo, hi = _cut(duration, level)
        times.append((enter_lo, enter_hi, enter_lo + lo, enter_hi + hi))
        enter_lo, enter_hi = enter_lo + lo + F(wait), enter_hi + hi + F(wait)
        if k in syncs:
            if enter_hi > syncs[k][0]:
                out.append(("late",))
            enter_lo, enter_hi = syncs[k]
    flat = [leg.tail[1] != leg.head[1] for leg in legs]
    slowest = min((F(leg.horizontal_m) / (t[3] - t[1]) for leg, t, f in zip(legs, times, flat) if f), default=None)
    clear = F(horizontal_m) / slowest if slowest else F(0)       # only vertical legs (a landing left): no passage
    for leg, (e_lo, e_hi, x_lo, x_hi), f in zip(legs, times, flat):
        if f:
            out.append(("leg", leg.tail[1], leg.head[1], F(leg.altitude_from_m), e_lo, e_hi, x_lo, x_hi, clear))
        else:
            out.append(("vertical", leg.tail[1], F(leg.altitude_from_m), F(leg.altitude_to_m), e_lo, e_hi, x_lo, x_hi))
    for k in range(len(legs) + 1):
        touching = [j for j in (k - 1, k) if 0 <= j < len(legs) and flat[j]]
        if not touching:
            continue
        node = legs[k].tail if k < len(legs) else legs[-1].head
        arrive = times[k - 1][2] if k > 0 else times[0][0]
        leave = times[k][1] if k < len(legs) else times[-1][3]
        altitude = F(legs[touching[0]].altitude_from_m)
        near = _node_clear(legs, times, flat, k, F(horizontal_m), clear)
        out.append(("node", node[1], altitude, arrive - near, leave + near))
    return out


def _node_clear(legs, times, flat, k, distance: F, otherwise: F) -> F:
    """The time to fly ``distance`` at the slowest speed (``length / hi``) of the horizontal legs within
    it of node ``k`` along the track, either side; ``otherwise`` where a side reaches a vertical leg or
    the route's end first."""
    slowest = []
    for side in (range(k - 1, -1, -1), range(k, len(legs))):
        left = distance
        for j in side:
            if not flat[j]:
                return otherwise
            length = F(legs[j].horizontal_m)
            slowest.append(length / (times[j][3] - times[j][1]))
            if length >= left:
                break
            left -= length
        else:
            return otherwise
    return distance / min(slowest)


def _late(each) -> Counter:
    """The ``late for a sync`` count of flights' segments ``(id, segments)``, and each late one dropped."""
    counts: Counter = Counter()
    for _, segs in each:
        late = sum(1 for s in segs if s[0] == "late")
        if late:
            counts["late for a sync"] += late
        segs[:] = [s for s in segs if s[0] != "late"]
    return counts


def _overlap(a_lo, a_hi, b_lo, b_hi) -> bool:
    return a_lo < b_hi and b_lo < a_hi


def _pair(a, b, dv: F) -> str | None:
    if a[0] > b[0]:
        a, b = b, a                          # order: leg < node < vertical
    if a[0] == "leg" and b[0] == "leg":
        if {a[1], a[2]} != {b[1], b[2]} or abs(a[3] - b[3]) >= dv:
            return None
        if (a[1], a[2]) != (b[1], b[2]):
            return "head-on" if _overlap(a[4], a[7], b[4], b[7]) else None
        h = max(a[8], b[8])
        follows = lambda p, q: q[4] >= p[5] + h and q[6] >= p[7] + h   # noqa: E731
        return None if follows(a, b) or follows(b, a) else "same piece"
    if a[0] == "node" and b[0] == "node":
        if a[1] == b[1] and abs(a[2] - b[2]) < dv and _overlap(a[3], a[4], b[3], b[4]):
            return "crossing"
        return None
    if a[0] == "node" and b[0] == "vertical":
        near = _within(b, a[2], dv) if a[1] == b[1] else None
        return "vertical" if near and _overlap(a[3], a[4], *near) else None
    if a[0] == "vertical" and b[0] == "vertical":
        if a[1] == b[1] and _closer_than(a, b, dv):
            return "vertical"
    return None


def _within(v, altitude: F, dv: F) -> tuple[F, F] | None:
    """When a vertical leg may be less than ``dv`` from ``altitude``: from the earliest time it may reach the
    first fraction of the leg that close to the latest it may leave the last (None: never that close)."""
    _, _, z0, z1, e_lo, e_hi, x_lo, x_hi = v
    if z0 == z1:
        if abs(z0 - altitude) >= dv:
            return None
        first, last = F(0), F(1)
    else:
        p, q = sorted(((altitude - dv - z0) / (z1 - z0), (altitude + dv - z0) / (z1 - z0)))
        if not (p < 1 and q > 0):
            return None
        first, last = max(p, F(0)), min(q, F(1))
    return (1 - first) * e_lo + first * x_lo, (1 - last) * e_hi + last * x_hi


def _corners(v) -> list[tuple[F, F]]:
    """The (time, altitude) corners of where a vertical leg may be: it enters at ``z0`` in ``[e_lo, e_hi]``,
    leaves at ``z1`` in ``[x_lo, x_hi]``, and between them is at each altitude for the times in between."""
    _, _, z0, z1, e_lo, e_hi, x_lo, x_hi = v
    return [(e_lo, z0), (e_hi, z0), (x_hi, z1), (x_lo, z1)]


def _closer_than(a, b, dv: F) -> bool:
    """Whether at some instant two vertical legs may be less than ``dv`` apart: whether the differences of
    their (convex) regions, ``b - a``, reach the time difference 0 at an altitude difference below ``dv``.
    That set is the convex hull of the differences of their corners, and its points at time 0 lie on the
    segments between two of them."""
    points = [(tb - ta, zb - za) for ta, za in _corners(a) for tb, zb in _corners(b)]
    at_zero = [z for t, z in points if t == 0]
    at_zero += [z1 + (z2 - z1) * (-t1) / (t2 - t1) for (t1, z1), (t2, z2) in combinations(points, 2)
                if t1 < 0 < t2 or t2 < 0 < t1]
    return bool(at_zero) and min(at_zero) < dv and max(at_zero) > -dv


def count_conflicts(flights, horizontal_m: float, vertical_m: float, level: float, after: float | None = None,
                    named: set | None = None) -> Counter:
    """Conflicting pairs of segments of different flights, by kind, and the flight pairs under ``"pairs"``
    (added to ``named`` when given, each pair in sorted order). With ``after`` only the pairs both of whose segments can still take
    part in a conflict after that time (their :func:`_span` ends after it): what is past cannot be re-planned."""
    dv = F(vertical_m)
    each = [(flight[0], segments(flight, horizontal_m, vertical_m, level)) for flight in flights]
    counts: Counter = _late(each)
    if after is not None:
        each = [(name, [s for s in segs if _span(s)[1] > F(after)]) for name, segs in each]
    pairs = set()
    for (id_a, segs_a), (id_b, segs_b) in combinations(each, 2):
        for a in segs_a:
            for b in segs_b:
                kind = _pair(a, b, dv)
                if kind:
                    counts[kind] += 1
                    pairs.add((id_a, id_b))
    if named is not None:
        named |= {tuple(sorted(pair)) for pair in pairs}
    counts["total"] = sum(counts.values())
    counts["pairs"] = len(pairs)
    return counts


def _span(segment) -> tuple:
    """The time a segment can take part in a conflict: its interval, the headway added for legs."""
    if segment[0] == "leg":
        return segment[4], segment[7] + segment[8]
    return (segment[3], segment[4]) if segment[0] == "node" else (segment[4], segment[7])


def count_conflicts_indexed(flights, horizontal_m: float, vertical_m: float, level: float) -> Counter:
    """The same count as :func:`count_conflicts` for large plans: the same pair rule, applied only to
    segments that share a ground arc or node and whose times (plus the headway) overlap, found by a
    sweep in start order. Every pair the rules can call a conflict is among those."""
    dv = F(vertical_m)
    groups: dict = {}
    each = [(flight[0], segments(flight, horizontal_m, vertical_m, level)) for flight in flights]
    late = _late(each)
    for (owner, segs) in each:
        for segment in segs:
            key = ("arc", frozenset((segment[1], segment[2]))) if segment[0] == "leg" else ("node", segment[1])
            groups.setdefault(key, []).append((*_span(segment), owner, segment))
    counts: Counter = late
    pairs = set()
    slack = max((s[8] for group in groups.values() for *_, s in group if s[0] == "leg"), default=F(0))
    for group in groups.values():
        group.sort(key=lambda item: item[0])
        for i, (start, end, owner, a) in enumerate(group):
            for start_b, _, owner_b, b in group[i + 1:]:
                if start_b >= end + slack:
                    break
                if owner_b == owner:
                    continue
                kind = _pair(a, b, dv)
                if kind:
                    counts[kind] += 1
                    pairs.add(tuple(sorted((owner, owner_b))))
    counts["total"] = sum(counts.values())
    counts["pairs"] = len(pairs)
    return counts
