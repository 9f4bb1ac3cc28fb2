"""4-D trajectories: a 3-D route's legs with fuzzy entry and exit times, and their α-cut footprint.

A flight departs at a crisp time ``t0`` (the ZSP chooses it); leg ``k`` lasts the fuzzy duration
``D_k`` (from the flight model) and the drone may hover ``w_k`` seconds after it. The entry time of
leg ``k`` is the fuzzy sum ``E_k = t0 + sum_{j<k} (D_j + w_j)`` and its exit ``X_k = E_k + D_k``; the
α-cut of a sum is the sum of the α-cuts, so every bound below is a plain sum of interval ends.

The *footprint* at level α is what the flight reserves, as offsets from ``t0``:

* every horizontal leg, its street from the earliest entry to the latest exit, with the entry and
  exit intervals kept for the same-direction headway rule;
* every node the drone passes or hovers at, its zone from the earliest arrival minus the node's
  clearance time ``h_n`` to the latest departure plus ``h_n``, where ``h_n = reach / slowest speed`` of
  the horizontal legs within the reach of the node along the track (the reach: the horizontal minimum
  and 2 %, :attr:`~planner.deconflict.airspace.Airspace.reach_m`; a speed is length over latest
  duration), or the flight's clearance ``h`` (over all its horizontal legs) where a vertical leg or the
  route's end is that near;
* every vertical leg, at constant rate between its α-cuts, each column window (and each nearby node's)
  over the part of its altitude range inside the window, and each level's zone and its node's nearby
  pieces there over the part within the vertical minimum of the level
  (:meth:`~planner.deconflict.airspace.Airspace.vertical_rows`): from the earliest arrival at the
  part's start ``(1 - f) lo(E) + f lo(X)`` to the latest departure from its end;
* every nearby piece (:mod:`planner.deconflict.proximity`) of a leg's arc, over the span of the arc
  near the other element, at constant speed between the leg's α-cuts as on a street: from the
  earliest arrival at the span's start ``(1 - f) lo(E) + f lo(X)`` to the latest departure from its
  end, with those two intervals as its entry and exit for the headway rule; of a hover's node, while
  it hovers.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from itertools import chain
from dataclasses import dataclass

import numpy as np

from planner.deconflict._kernels import KIND_COLUMN, KIND_NEAR, KIND_STREET, KIND_ZONE, footprint_rows
from planner.deconflict.airspace import Airspace
from planner.deconflict.resync import Resync, resync_rows
from planner.errors import RoutingError
from planner.fuzzy import Fuzzy, Trapezoidal, Triangular

__all__ = ["alpha_cut", "leg_cuts", "Footprint", "footprint", "fuzzy_times", "KIND_STREET", "KIND_ZONE", "KIND_COLUMN", "KIND_NEAR"]



def alpha_cut(value: Fuzzy, level: float) -> tuple[float, float]:
    """The α-cut ``[lower, upper]`` of a fuzzy number: where its membership is at least ``level``."""
    spread = 1.0 - level
    if isinstance(value, Triangular):
        return value.m - spread * value.alpha, value.m + spread * value.beta
    if isinstance(value, Trapezoidal):
        return value.m1 - spread * value.alpha, value.m2 + spread * value.beta
    raise RoutingError(f"a duration must be a fuzzy number, got {value!r}")


@dataclass(frozen=True, eq=False)
class Footprint:
    """A flight's reservations relative to its departure: one row per (piece, occupancy)."""

    piece: np.ndarray          # int: piece id in the airspace
    kind: np.ndarray           # KIND_*
    direction: np.ndarray      # street direction 0/1, -1 for zones and columns
    vertical: np.ndarray       # bool: the occupancy is a vertical leg's
    lo: np.ndarray             # occupancy start offset (s)
    hi: np.ndarray             # occupancy end offset (s)
    in_lo: np.ndarray          # street entry interval (street rows; else = lo, hi)
    in_hi: np.ndarray
    out_lo: np.ndarray         # street exit interval
    out_hi: np.ndarray
    clearance_s: float         # h: the time this drone needs to fly the horizontal minimum
    entry: np.ndarray          # per leg: entry α-cut (lo, hi) offsets, shape (K, 2)
    exit: np.ndarray           # per leg: exit α-cut offsets, shape (K, 2)
    segment: np.ndarray        # per row: how many hover points come before it (rows shift by the hovers so far)
    hover_points: tuple = ()   # per hover point: (leg index it follows, pieces to keep free while it hovers:
    #                            its zone, then its node's nearby pieces; lo offset, hi offset; for a sync the
    #                            offset it holds until, with no wait added, else None)

    def __len__(self) -> int:
        return int(self.piece.size)

    def rows(self, mask: np.ndarray) -> Footprint:
        """The footprint of the selected rows only (the per-leg times stay whole)."""
        fields = ("piece", "kind", "direction", "vertical", "lo", "hi", "in_lo", "in_hi", "out_lo", "out_hi", "segment")
        return Footprint(**{name: getattr(self, name)[mask] for name in fields}, clearance_s=self.clearance_s,
                         entry=self.entry, exit=self.exit, hover_points=self.hover_points)


def leg_cuts(durations: Sequence[Fuzzy], level: float) -> np.ndarray:
    """Each duration's α-cut at ``level`` as ``(K, 2)``: ``(lo, hi)`` per leg."""
    spread = 1.0 - level
    rows = [(d.m - spread * d.alpha, d.m + spread * d.beta) if type(d) is Triangular else alpha_cut(d, level)
            for d in durations]
    return np.fromiter(chain.from_iterable(rows), dtype=float, count=2 * len(rows)).reshape(-1, 2)


def footprint(legs: Sequence, durations: Sequence[Fuzzy], airspace: Airspace, level: float,
              hovers: Sequence[float] | None = None, hover_after: Sequence[int] = (),
              syncs: Mapping[int, float | None] | None = None, resync: Resync | None = None) -> Footprint:
    """The α-cut footprint of a route's ``legs`` flown with ``durations`` and ``hovers`` (s after each leg).

    ``hover_after`` lists the legs after which the search may still add a hover (at a node where the
    scenario allows it): rows after such a point get the next ``segment`` number, and the zone of that
    node is reserved in both segments (the search checks the wait between them, see ``hover_points``).
    ``syncs`` maps legs after which the drone holds until a crisp time (offset from the departure;
    ``None``: the earliest ``resync`` allows, the search's wait added to it) to that time
    (:mod:`planner.deconflict.resync`): the zone and the nearby pieces of the node are held from the
    earliest arrival to the latest departure, and the legs after it start from that time.
    """
    if len(legs) != len(durations) or not legs:
        raise RoutingError(f"need one duration per leg, got {len(durations)} for {len(legs)} legs")
    cuts = leg_cuts(durations, level)
    if (cuts[:, 0] < 0).any():
        raise RoutingError("a leg duration's α-cut starts below 0 s")
    waits = np.asarray(hovers, dtype=float) if hovers else np.zeros(len(legs))
    if syncs:
        resets, _ = resync_rows(leg_cuts(durations, 0.0), waits, syncs, resync or Resync())
    else:
        resets = np.full((len(legs), 2), np.nan)
    pieces = [airspace.leg_pieces(leg) for leg in legs]
    table = np.fromiter(chain.from_iterable((1, -1, -1, p[3], p[4], len(p[1])) if p[0] else
                                            (0, p[1], p[2], p[3], p[4], 0) for p in pieces),
                        dtype=np.int64, count=6 * len(pieces)).reshape(-1, 6)
    columns = [airspace.vertical_table(leg) for leg, p in zip(legs, pieces) if p[0]]
    vrows = np.concatenate([v[0] for v in columns]) if columns else np.zeros((0, 3), dtype=np.int64)
    vspan = np.concatenate([v[1] for v in columns]) if columns else np.zeros((0, 2))
    lengths = np.fromiter((leg.horizontal_m for leg in legs), dtype=float, count=len(legs))
    splits = np.asarray(sorted(set(hover_after)), dtype=np.int64)
    segs = np.searchsorted(splits, np.arange(len(legs)), side="left")
    split = np.zeros(len(legs), dtype=bool)
    split[splits] = True
    entry, exit_, clearance, f, i, hover_leg = footprint_rows(cuts, waits, table, vrows, vspan, lengths, segs, split,
                                                              float(airspace.reach_m), resets)
    hovering = np.flatnonzero(hover_leg >= 0).tolist()
    points = tuple((int(hover_leg[j]), (int(i[j, 0]), *_hover_near(airspace, legs[hover_leg[j]])),
                    float(f[j, 0]), float(f[j, 1]),
                    float(resets[hover_leg[j], 0]) if np.isfinite(resets[hover_leg[j], 0]) else None)
                   for j in hovering)
    held = (waits > 0) | np.isfinite(resets[:, 0])
    near_f, near_i = _near_rows(legs, airspace, table[:, 0], entry, exit_, held, segs)
    if len(near_f):
        f, i = np.concatenate([f, near_f]), np.concatenate([i, near_i])
    return Footprint(
        piece=i[:, 0], kind=i[:, 1].astype(np.int8), direction=i[:, 2].astype(np.int8), vertical=i[:, 3].astype(bool),
        lo=f[:, 0], hi=f[:, 1], in_lo=f[:, 2], in_hi=f[:, 3], out_lo=f[:, 4], out_hi=f[:, 5], clearance_s=float(clearance),
        entry=entry, exit=exit_, segment=i[:, 4], hover_points=points,
    )


def _hover_near(airspace: Airspace, leg) -> tuple[int, ...]:
    """The nearby pieces of the node a horizontal leg ends at, on its level: what a hover there occupies."""
    return airspace.node_near(airspace.level(leg.head[0]), leg.head[1])


def _near_rows(legs, airspace: Airspace, vertical: np.ndarray, entry: np.ndarray, exit_: np.ndarray,
               held: np.ndarray, segs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The nearby rows: float columns ``(n, 6)`` and int columns ``(n, 5)`` as :func:`footprint_rows`'s.

    Each leg's over its span (module docstring); each hover's or hold's (after the legs ``held``), from
    the earliest arrival at its node to the latest departure from it.
    """
    tables = [airspace.near_table(leg) for leg in legs]
    leg_of = np.repeat(np.arange(len(legs)), [t.shape[0] for t in tables])
    near = np.concatenate(tables)
    a, b = near[:, 2:3], near[:, 3:4]
    inward = (1 - a) * entry[leg_of] + a * exit_[leg_of]
    outward = (1 - b) * entry[leg_of] + b * exit_[leg_of]
    floats = [np.column_stack([inward[:, 0], outward[:, 1], inward, outward])]
    ints = [np.column_stack([near[:, 0], np.full(leg_of.size, KIND_NEAR), near[:, 1], vertical[leg_of], segs[leg_of]])]
    for k in np.flatnonzero(held[:-1]).tolist():
        if not vertical[k]:
            nodes = np.asarray(_hover_near(airspace, legs[k]), dtype=np.int64)
            floats.append(np.tile([exit_[k, 0], entry[k + 1, 1]] * 3, (nodes.size, 1)))
            ints.append(np.column_stack([nodes, np.full(nodes.size, KIND_NEAR), np.full(nodes.size, -1),
                                         np.zeros(nodes.size, dtype=np.int64), np.full(nodes.size, segs[k])]))
    return np.concatenate(floats).reshape(-1, 6), np.concatenate(ints).astype(np.int64).reshape(-1, 5)


def fuzzy_times(durations: Sequence[Fuzzy], departure_s: float, hovers: Sequence[float] | None = None,
                syncs: Sequence[tuple[int, float, float]] = ()) -> list[tuple[Fuzzy, Fuzzy]]:
    """The fuzzy entry and exit time of every leg: ``E_k = t0 + sum_{j<k} (D_j + w_j)``, ``X_k = E_k + D_k``;
    after a sync ``(leg, leave_lo, leave_hi)`` the next leg is entered at the interval ``[leave_lo, leave_hi]``."""
    waits = [float(w) for w in hovers] if hovers else [0.0] * len(durations)
    resets = {k: Trapezoidal(lo, hi) for k, lo, hi in syncs}
    time: Fuzzy = Triangular(float(departure_s))
    times = []
    for k, (duration, wait) in enumerate(zip(durations, waits)):
        end = time + duration
        times.append((time, end))
        time = resets.get(k) or end + Triangular(wait)
    return times
