"""Fewer, larger volumes for an operational intent over F3548-21's vertex limit, meeting no other flight's.

An intent holds one volume per slice of its flight (:mod:`missions.slices`), about 18 vertices for every
piece of street; a route of 5.5-7 km of a real city's streets is over ``OiMaxVertices`` (10,000). Such
a flight's adjacent volumes are joined (:func:`missions.slices.joined`: a longer piece of track, or a
taller part of a climb, over both times) one pair at a time, the pair whose joined volume lasts the
shortest first, and a join is kept only where the joined volume meets no volume of another flight of
the plan, until the intent is within the limit. *Meeting* is F3548-21's test of intersecting volumes
with margins (:func:`meets`): so the intents of a plan whose slices do not intersect still do not,
whatever the joins, by construction; only the joined flight's own airspace grows, where no one else
is. Flights within the limit keep their slices.
"""

from __future__ import annotations

import heapq
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property

from shapely import STRtree
from shapely.geometry import Polygon

from missions.slices import Slice

__all__ = ["IntentVolume", "meets", "coarsened", "vertex_count", "MARGIN_DEG", "MARGIN_M", "MARGIN_S"]

#: What :func:`meets` adds to F3548-21's test: outlines closer than this (degrees; 0.11 m of latitude),
#: W84 altitude ranges closer than ``MARGIN_M`` (the bounds are centimetres) and time ranges closer
#: than ``MARGIN_S`` (the times are written to the microsecond, rounded outwards) meet, touching included.
MARGIN_DEG = 1e-6
MARGIN_M = 0.005
MARGIN_S = 1e-5


@dataclass(frozen=True, eq=False)
class IntentVolume:
    """One volume of an intent: its slice, its W84 floor and ceiling (m), and ``amsl`` (what its heights
    were made of, :meth:`missions.heights.IntentHeights.amsl`: lowest and highest altitude, lowest ground)."""

    slice: Slice
    lower: float
    upper: float
    amsl: tuple[float, float, float]

    @cached_property
    def polygon(self) -> Polygon:
        """The outline as ``(lon, lat)``: made only for the volumes a join is checked against."""
        return Polygon([(lon, lat) for lat, lon in self.slice.outline])

    @property
    def vertices(self) -> int:
        return len(self.slice.outline)


def meets(a: IntentVolume, b: IntentVolume) -> bool:
    """Whether two volumes' altitude and time ranges overlap or touch (within the margins); their outlines'
    closeness is the caller's (the index's ``dwithin`` query)."""
    return (a.lower < b.upper + MARGIN_M and b.lower < a.upper + MARGIN_M
            and a.slice.begin_s < b.slice.end_s + MARGIN_S and b.slice.begin_s < a.slice.end_s + MARGIN_S)


def vertex_count(volumes: Sequence[IntentVolume]) -> int:
    return sum(v.vertices for v in volumes)


def coarsened(flights: Mapping[str, list[IntentVolume]], join: Callable[[IntentVolume, IntentVolume], IntentVolume | None],
              limit: int) -> dict[str, list[IntentVolume]]:
    """``flights`` (per drone, its volumes in flight order) with every flight of more than ``limit`` vertices
    joined (module docstring) until it has at most ``limit``, or no join is left that meets no one.

    ``join`` makes one volume of two adjacent ones, or None where they cannot be one.
    """
    out = dict(flights)
    over = [drone for drone, volumes in flights.items() if vertex_count(volumes) > limit]
    if not over:
        return out
    fixed = _Index([v for drone, volumes in flights.items() if drone not in over for v in volumes])
    for drone in over:
        changing = _Index([v for other in over if other != drone for v in out[other]])

        def clear(candidate: IntentVolume) -> bool:
            return not (fixed.meets(candidate) or changing.meets(candidate))

        out[drone] = _joined_until(out[drone], join, limit, clear)
    return out


class _Index:
    """Volumes of other flights, by their outlines."""

    def __init__(self, volumes: list[IntentVolume]) -> None:
        self.volumes = volumes
        self.tree = STRtree([v.polygon for v in volumes]) if volumes else None

    def meets(self, candidate: IntentVolume) -> bool:
        """Whether a volume here meets ``candidate``: outlines within :data:`MARGIN_DEG`, then :func:`meets`."""
        return self.tree is not None and any(
            meets(candidate, self.volumes[k])
            for k in self.tree.query(candidate.polygon, predicate="dwithin", distance=MARGIN_DEG))


def _joined_until(volumes: list[IntentVolume], join, limit: int, clear: Callable[[IntentVolume], bool]) -> list[IntentVolume]:
    """One flight's volumes joined, the shortest joined volume first, while over ``limit`` vertices."""
    current: list[IntentVolume | None] = list(volumes)
    following = list(range(1, len(volumes) + 1))
    preceding = list(range(-1, len(volumes) - 1))
    version = [0] * len(volumes)
    count = vertex_count(volumes)
    queue: list[tuple[float, int, int, int, int]] = []

    def offer(i: int, j: int) -> None:
        if 0 <= i and j < len(volumes):
            a, b = current[i], current[j]
            span = max(a.slice.end_s, b.slice.end_s) - min(a.slice.begin_s, b.slice.begin_s)
            heapq.heappush(queue, (span, i, j, version[i], version[j]))

    for i in range(len(volumes) - 1):
        offer(i, i + 1)
    while count > limit and queue:
        _, i, j, vi, vj = heapq.heappop(queue)
        if current[i] is None or current[j] is None or following[i] != j or (version[i], version[j]) != (vi, vj):
            continue                                    # a pair one of whose volumes has been joined since
        a, b = current[i], current[j]
        both = join(a, b)
        if both is None or both.vertices >= a.vertices + b.vertices or not clear(both):
            continue
        count -= a.vertices + b.vertices - both.vertices
        current[i], current[j], version[i] = both, None, version[i] + 1
        following[i] = following[j]
        if following[j] < len(volumes):
            preceding[following[j]] = i
        offer(preceding[i], i)
        offer(i, following[i])
    return [v for v in current if v is not None]
