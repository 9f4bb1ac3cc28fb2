"""Time resynchronisation: a hold until a crisp time at nodes fixed per route resets the fuzzy times after it.

A flight's entry times grow wider leg by leg (α-cuts of sums are sums of α-cuts). At a *sync point*
the drone always stops and holds *until a crisp time* ``T`` (ArduCopter: a mid-mission ``NAV_DELAY``
until a UTC time of day, :mod:`missions.start`): it leaves at ``T`` whenever it arrived, so the legs
after it are fuzzy from ``[T, T + tolerance_s]`` only, narrow again. The plan asks that it arrive
before ``T`` for every duration the model allows: the *support's* upper end of the arrival at most
``T - margin_s`` (a time of day already past when the ``NAV_DELAY`` starts waits until the next day).
docs/deconfliction.md, "Time resynchronisation", proves the guarantee kept.

Sync points are fixed per candidate route before the search (:func:`sync_points`, called where the
candidates get their leg times, so that the legs either side are timed as definite stops): the first
node after which the drone may hold where the arrival's support has spread ``spread_s`` or more since
the departure or the last sync.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from planner.deconflict.airspace import is_vertical
from planner.errors import RoutingError
from planner.fuzzy import Fuzzy

__all__ = ["Resync", "sync_points", "resync_rows"]


@dataclass(frozen=True, slots=True)
class Resync:
    """When and how a flight resynchronises: once its arrival's support has spread ``spread_s``
    since the last sync; leaving at most ``tolerance_s`` after its time (ArduCopter's ``NAV_DELAY``
    ends on the loop after the millisecond; the vehicle's clock is held to ours as for the departure,
    the start tolerance); arriving, at the support's latest, ``margin_s`` before it."""

    spread_s: float = 20.0
    tolerance_s: float = 0.5
    margin_s: float = 0.5

    def __post_init__(self) -> None:
        for name in ("spread_s", "tolerance_s", "margin_s"):
            value = getattr(self, name)
            if isinstance(value, bool) or not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise RoutingError(f"resync {name} must be a number >= 0, got {value!r}")
        if self.spread_s <= self.tolerance_s:
            raise RoutingError(f"resync spread_s must exceed tolerance_s ({self.tolerance_s:g} s), "
                               f"got {self.spread_s!r}")


def sync_points(legs: Sequence, durations: Sequence[Fuzzy], resync: Resync) -> tuple[int, ...]:
    """The legs after which the drone holds until a crisp time: a horizontal leg, before the last
    horizontal one, at whose head the support of the arrival is ``spread_s`` wider than at the
    departure or the last sync (which leaves ``tolerance_s`` wide)."""
    flat = [k for k, leg in enumerate(legs) if not is_vertical(leg)]
    chosen, width = [], 0.0
    for k, (leg, duration) in enumerate(zip(legs[: flat[-1]] if flat else (), durations)):
        width += duration.upper - duration.lower
        if width >= resync.spread_s and not is_vertical(leg):
            chosen.append(k)
            width = resync.tolerance_s
    return tuple(chosen)


def resync_rows(
    support: np.ndarray, waits: np.ndarray, syncs: Mapping[int, float | None], resync: Resync
) -> tuple[np.ndarray, dict[int, float]]:
    """The ``(K, 2)`` hold-until rows of :func:`planner.deconflict._kernels.footprint_rows` (NaN where
    there is no sync) and each sync's longest hold (s: its time less the support's earliest arrival).

    ``support`` is each leg's support ``(lo, hi)`` (the α = 0 cut), ``waits`` the plain hovers, ``syncs``
    maps a leg to its hold-until offset from the departure, or ``None`` for the earliest the plan allows
    (the support's latest arrival plus ``margin_s``). An offset before that is a :class:`RoutingError`.
    """
    rows = np.full((support.shape[0], 2), np.nan)
    holds = {}
    lo = hi = 0.0
    start = 0
    for k in sorted(syncs):
        arrive_lo = lo + float((support[start : k + 1, 0] + waits[start : k + 1]).sum()) - float(waits[k])
        arrive_hi = hi + float((support[start : k + 1, 1] + waits[start : k + 1]).sum()) - float(waits[k])
        earliest = arrive_hi + resync.margin_s
        until = syncs[k]
        if until is None:
            until = earliest
        elif until < earliest - 1e-6:
            raise RoutingError(
                f"a hold until {until:g} s after leg {k} is before the latest arrival there plus "
                f"the margin, {earliest:g} s"
            )
        rows[k] = until, until + resync.tolerance_s
        holds[k] = until - arrive_lo
        lo, hi, start = until, until + resync.tolerance_s, k + 1
    return rows, holds
