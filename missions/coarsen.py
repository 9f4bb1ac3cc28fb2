"""Fewer, larger volumes for an operational intent over F3548-21's vertex limit, meeting no other flight's.

An intent holds one volume per slice of its flight (:mod:`missions.slices`), about 18 vertices for every
piece of street; a route of 5.5-7 km of a real city's streets is over ``OiMaxVertices`` (10,000). Such
a flight's adjacent volumes are joined (:func:`missions.slices.joined`: a longer piece of track, or a
taller part of a climb, over both times) one pair at a time, the pair whose joined volume lasts the
shortest first, and a join is kept only where the joined volume meets no volume of another flight of
the plan, until the intent is within the limit. *Meeting* is F3548-21's test of intersecting volumes
with margins (``meets``): so the intents of a plan whose slices do not intersect still do not,
whatever the joins, by construction; only the joined flight's own airspace grows, where no one else
is. Flights within the limit keep their slices.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import shapely
from shapely import STRtree
from shapely.geometry import Polygon

from missions.slices import Slice

__all__ = ["IntentVolume", "coarsened", "vertex_count"]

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
        """Its outline's vertices."""
        return len(self.slice.outline)

    @cached_property
    def box(self) -> tuple[float, float, float, float]:
        """Its outline's bounds: west, south, east, north (degrees)."""
        lat, lon = np.asarray(self.slice.outline).T
        return float(lon.min()), float(lat.min()), float(lon.max()), float(lat.max())


def meets(a: IntentVolume, b: IntentVolume) -> bool:
    """Whether two volumes' altitude and time ranges overlap or touch (within the margins); their outlines'
    closeness is the caller's."""
    return (a.lower < b.upper + MARGIN_M and b.lower < a.upper + MARGIN_M
            and a.slice.begin_s < b.slice.end_s + MARGIN_S and b.slice.begin_s < a.slice.end_s + MARGIN_S)


def vertex_count(volumes: Sequence[IntentVolume]) -> int:
    """The vertices of all the volumes' outlines: what F3548-21 limits to ``OiMaxVertices`` per intent."""
    return sum(v.vertices for v in volumes)


def coarsened(flights: Mapping[str, list[IntentVolume]], join: Callable[[IntentVolume, IntentVolume], IntentVolume | None],
              limit: int) -> dict[str, list[IntentVolume]]:
    """``flights`` (per drone, its volumes in flight order) with every flight of more than ``limit`` vertices
    joined (module docstring), one after the other in their order, until it has at most ``limit``, or no
    join is left that meets no one.

    ``join`` makes one volume of two adjacent ones, or None where they cannot be one.
    """
    out = dict(flights)
    over = [drone for drone, volumes in flights.items() if vertex_count(volumes) > limit]
    if not over:
        return out
    others = _Others(flights, over)
    for drone in over:
        out[drone] = _joined_until(out[drone], join, limit, lambda v, drone=drone: not others.meet(v, drone))
        parts = {id(v) for v in flights[drone]}
        others.add(drone, [v for v in out[drone] if id(v) not in parts])
    return out


class _Others:
    """What a join must not meet: every volume of the flights as they are, by outline.

    The volumes as the flights have them are in a tree of their outlines' boxes (of those that may be
    met in time: a flight over the limit flies then); a flight's joined volumes, once it is done, are
    added to a grid of :data:`_CELL_DEG` cells. The parts they were joined of stay in the tree: each is
    (nearly) inside its joined volume, so keeping it out of the way can only refuse a join more.
    """

    def __init__(self, flights: Mapping[str, list[IntentVolume]], over: Sequence[str]) -> None:
        begin = min(v.slice.begin_s for drone in over for v in flights[drone])
        end = max(v.slice.end_s for drone in over for v in flights[drone])
        self.volumes = [(drone, v) for drone, volumes in flights.items() for v in volumes
                        if v.slice.begin_s < end + MARGIN_S and begin < v.slice.end_s + MARGIN_S]
        self.tree = STRtree(shapely.box(*np.array([v.box for _, v in self.volumes]).reshape(-1, 4).T))
        self.cells: dict[tuple[int, int], list[tuple[str, IntentVolume]]] = {}

    def meet(self, candidate: IntentVolume, drone: str) -> bool:
        """Whether a volume of another drone than ``drone`` meets ``candidate``: outlines within
        :data:`MARGIN_DEG`, then :func:`meets`."""
        x0, y0, x1, y1 = candidate.box
        probe = shapely.box(x0 - MARGIN_DEG, y0 - MARGIN_DEG, x1 + MARGIN_DEG, y1 + MARGIN_DEG)
        near = [self.volumes[k] for k in self.tree.query(probe).tolist()]
        near += [entry for cell in _cells(candidate.box) for entry in self.cells.get(cell, ())]
        return any(owner != drone and meets(candidate, v) and candidate.polygon.dwithin(v.polygon, MARGIN_DEG)
                   for owner, v in near)

    def add(self, drone: str, volumes: list[IntentVolume]) -> None:
        """A finished flight's joined volumes."""
        for v in volumes:
            for cell in _cells(v.box):
                self.cells.setdefault(cell, []).append((drone, v))


#: The side of a cell of :class:`_Others`' grid of joined volumes (degrees; 110 m of latitude).
_CELL_DEG = 1e-3


def _cells(box: tuple[float, float, float, float]) -> list[tuple[int, int]]:
    """The grid cells a box (widened by :data:`MARGIN_DEG`) touches."""
    x0, y0, x1, y1 = (math.floor((c + d) / _CELL_DEG) for c, d in zip(box, (-MARGIN_DEG, -MARGIN_DEG, MARGIN_DEG, MARGIN_DEG)))
    return [(x, y) for x in range(x0, x1 + 1) for y in range(y0, y1 + 1)]


def _joined_until(volumes: list[IntentVolume], join: Callable[[IntentVolume, IntentVolume], IntentVolume | None],
                  limit: int, clear: Callable[[IntentVolume], bool]) -> list[IntentVolume]:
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
        if current[i] is None or current[j] is None or (version[i], version[j]) != (vi, vj):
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
