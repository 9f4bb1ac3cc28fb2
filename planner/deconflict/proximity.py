"""Airspace that the pieces do not share but that is closer than the horizontal minimum: *nearby* pairs.

The pieces (:mod:`planner.deconflict.airspace`) share airspace along one street and around one node,
within the reach ``R`` of it along each drone's track (``R = REACH x`` the horizontal minimum: see
:data:`REACH`). Two drones elsewhere may still be closer than ``R``: on two streets that run side
by side (a dual carriageway, a short link between two parallel roads), that leave a node at an
acute angle, or on a street that passes near a node it does not touch; at two nodes closer than
``R`` (an intersection mapped as several nodes), where two columns or a column and a street meet.

:class:`Proximity` finds, on the ground, every pair of *elements* (an airway arc ``("arc", tail,
head)`` with its track, or a ground node ``("node", n)``: what a column or a hover occupies) on one
level with a point of each closer than ``R``, leaving out the pairs of points the zone rule already
separates: both within ``R`` along their tracks of one node the two elements share (a drone on a
street is in that node's zone from ``h`` before it reaches the node to ``h`` after it leaves, ``h``
its time over ``R`` at its slowest speed; a hover at the node holds the zone while it lasts, a
column while it is in the level's window). Two arcs of one street (one level, one ground arc) are no pair: the street keeps them
apart, head-on by their whole intervals, and followers over one track by the headway and the zones
at its ends (docs/deconfliction.md, "Operational intents"). A track that comes back within ``R``
of itself too far along it for that (a hairpin: :func:`piece_m`) is *folded*, nearby itself.

For each pair it also finds where along each arc the close points lie (the span from the first to
the last, exactly: each pair of straight segments is a segment against a capsule), widened by one
volume piece (:func:`piece_m`) and :data:`SPAN_SLACK_M`: a drone holds the pair only while it may be
there (:meth:`planner.deconflict.airspace.Airspace.near_rows`), a hover at a node holds it whole, a
column while it is in the level's window (:meth:`~planner.deconflict.airspace.Airspace.vertical_rows`).
"""

from __future__ import annotations

from collections.abc import Hashable, Iterable, Mapping, Sequence
from functools import lru_cache

import numpy as np
import shapely
from scipy.spatial import cKDTree
from shapely import STRtree
from shapely.geometry import LineString

from planner.airspace.geo import LocalProjection
from planner.airspace.legs import LegBuilder

__all__ = ["Proximity", "GroundPlan", "REACH", "FOLDED_PIECE", "SPAN_SLACK_M", "order_key", "piece_m",
           "volume_piece_m"]

#: The deconfliction's reach, in horizontal minima: how far along its track a drone holds a node's
#: zone (its clearance time), and how close two elements must come to be a nearby pair. The 2 % over
#: the minimum is the exported volumes' (:mod:`missions.slices`): a polygon that contains a circle
#: reaches beyond it at its vertices, 1/cos(11.25°) = 1.0196 times the radius with 16 sides, so two
#: volumes around drones ``R`` apart cannot overlap.
REACH = 1.02

#: Distances within this of the reach count as the reach (m): a street leaving a node square to another
#: is exactly the reach from it where the zone ends, and the projection rounds. The exported volumes
#: reach 2 cm less far (:data:`REACH`), so such a pair is apart in them too.
TOLERANCE_M = 1e-3

#: A track whose volume pieces (:func:`piece_m`) would be shorter than this many reaches is folded.
FOLDED_PIECE = 1 / 8

#: How much further (m) than a piece a span of close points is widened on either side: room for the
#: projections (this module's and the volumes') and lengths (projected and geodesic) to differ.
SPAN_SLACK_M = 0.5

#: The step (in reaches) at which :func:`piece_m` samples a track.
_STEP = 1 / 64

Element = tuple


def order_key(ground_id: Hashable) -> tuple[str, str]:
    """A total order over ground ids of any type."""
    return type(ground_id).__name__, str(ground_id)


@lru_cache(maxsize=65536)
def piece_m(track: tuple, reach_m: float) -> float:
    """The longest piece (m) the exported volumes may cut a horizontal ``track`` (``(lat, lon)``) into.

    Two drones following each other along one track are kept apart by the zones at its ends: the
    follower is ``h_A + h_B`` behind at every point, so their volume pieces ``[a, b]`` (the leader's)
    and ``[c, d]`` never meet in time when ``b - c <= 2R`` (docs/deconfliction.md, "Operational
    intents"). They meet in space only where two points of the track less than ``R`` apart are, which
    on this track are at most ``D`` apart along it. So pieces of ``R - D/2`` are short enough: ``R/2``
    on a straight track (``D = R``), less around its bends. ``D`` is bounded from samples every
    ``R/64`` (the farthest samples closer than ``R`` plus a step apart, plus a step). Below
    :data:`FOLDED_PIECE` reaches (a hairpin) the track is *folded*.
    """
    projection = LocalProjection(*track[0])
    line = LineString(projection.to_xy(track))
    step = reach_m * _STEP
    along = np.append(np.arange(0.0, line.length, step), line.length)
    points = shapely.get_coordinates(shapely.line_interpolate_point(line, along))
    pairs = cKDTree(points).query_pairs(reach_m + step, output_type="ndarray")
    farthest = float(np.abs(along[pairs[:, 0]] - along[pairs[:, 1]]).max()) if len(pairs) else 0.0
    return reach_m - (farthest + step) / 2


def volume_piece_m(track: tuple, reach_m: float) -> float:
    """The length the exported volumes cut a track's parts into: :func:`piece_m`, or half the reach on a
    folded track (whose drones are nearby each other wholly: any length will do)."""
    longest = piece_m(track, reach_m)
    return longest if longest >= FOLDED_PIECE * reach_m else reach_m / 2


class GroundPlan:
    """What a deconfliction's drones may fly, on the ground: the track of every airway arc ``{(tail,
    head): ((lat, lon), ...)}`` (``tail``, ``head`` network nodes ``(layer, ground id)``) and the
    position of every ground node ``{ground id: (lat, lon)}``."""

    def __init__(self, tracks: Mapping[tuple, Sequence], nodes: Mapping[Hashable, Sequence[float]]) -> None:
        self.tracks = {arc: tuple(tuple(map(float, p)) for p in track) for arc, track in tracks.items()}
        self.nodes = {gid: tuple(map(float, p)) for gid, p in nodes.items()}

    @classmethod
    def of_legs(cls, legs: Iterable) -> GroundPlan:
        """The ground the ``legs`` fly (every candidate of a demand: what its flights can occupy)."""
        tracks, nodes = {}, {}
        for leg in legs:
            nodes.setdefault(leg.tail[1], leg.track[0])
            nodes.setdefault(leg.head[1], leg.track[-1])
            if leg.tail[1] != leg.head[1]:
                tracks.setdefault((leg.tail, leg.head), leg.track)
        return cls(tracks, nodes)

    @classmethod
    def of_network(cls, network) -> GroundPlan:
        """Every open airway arc of a network with its leg's track (:meth:`planner.airspace.legs.LegBuilder.arcs`),
        and every node: what a whole-graph search may fly."""
        arcs = [(tail, head) for tail, head, data in network.graph.edges(data=True)
                if tail[1] != head[1] and not data.get("closed", False)]
        plan = cls.of_legs(LegBuilder(network).arcs(arcs))
        for (_, gid), data in network.graph.nodes(data=True):
            plan.nodes.setdefault(gid, (float(data["lat"]), float(data["lon"])))
        return plan


class Proximity:
    """The nearby pairs of a :class:`GroundPlan` at the reach ``reach_m``, with ``level`` the level of
    each layer name (arcs on different levels are vertically separated: never a pair)."""

    def __init__(self, ground: GroundPlan, level: Mapping[str, int], reach_m: float) -> None:
        self.reach_m = float(reach_m)
        self._level = level
        self._near: dict[Element, list[tuple[tuple[Element, Element], int, tuple[float, float]]]] = {}
        self._folded = {("arc", *arc) for arc, track in ground.tracks.items()          # a straight one never is
                        if len(track) > 2 and piece_m(track, self.reach_m) < FOLDED_PIECE * self.reach_m}
        elements = [("arc", *arc) for arc in ground.tracks] + [("node", gid) for gid in ground.nodes]
        if not elements:
            return
        positions = list(ground.nodes.values()) + [p for track in ground.tracks.values() for p in track]
        projection = LocalProjection.around(positions)
        lines = [projection.to_xy(ground.tracks[e[1:]]) if e[0] == "arc" else projection.to_xy([ground.nodes[e[1]]] * 2)
                 for e in elements]
        segments = _Segments(elements, lines, self.reach_m)
        pairs = self._pairs(elements, ground, segments)
        if not len(pairs):
            return
        spans = [segments.span(pairs[:, 0], pairs[:, 1]), segments.span(pairs[:, 1], pairs[:, 0])]
        e_of = segments.element[pairs]
        codes, where = np.unique(e_of[:, 0] * len(elements) + e_of[:, 1], return_inverse=True)
        low = np.full((len(codes), 2), np.inf)
        high = np.full((len(codes), 2), -np.inf)
        for side in (0, 1):
            np.fmin.at(low[:, side], where, spans[side][0])
            np.fmax.at(high[:, side], where, spans[side][1])
        for k, code in enumerate(codes.tolist()):
            e, f = elements[code // len(elements)], elements[code % len(elements)]
            self._near.setdefault(e, []).append(((e, f), 0, self._fractions(e, ground, segments, low[k, 0], high[k, 0])))
            self._near.setdefault(f, []).append(((e, f), 1, self._fractions(f, ground, segments, low[k, 1], high[k, 1])))

    def near(self, element: Element) -> tuple[tuple[tuple[Element, Element], int, tuple[float, float]], ...]:
        """The nearby pairs of ``element`` (``("arc", tail, head)`` or ``("node", n)``): each pair (in one
        order, whichever element asks), which of it ``element`` is (0 or 1), and the span of ``element``
        near the other, as fractions of its track from its tail (``(0, 1)`` for a node)."""
        return tuple(self._near.get(element, ()))

    def folded(self, element: Element) -> bool:
        """Whether an arc's track comes back near itself (:func:`piece_m`): drones on it are nearby each other."""
        return element in self._folded

    def level(self, element: Element) -> int:
        """The level of an arc."""
        return self._level[element[1][0]]

    def __len__(self) -> int:
        """The number of nearby pairs."""
        return sum(len(v) for v in self._near.values()) // 2

    def _pairs(self, elements: list, ground: GroundPlan, segments: _Segments) -> np.ndarray:
        """The pairs of segments ``(i, j)`` of two elements that may pair, closer than the reach, that no
        shared node's zone holds both of."""
        # one level at a time (arcs on two levels never pair), each with every node; two nodes once, on the first
        levels = np.array([-1 if e[0] == "node" else self.level(e) for e in elements])[segments.element]
        found = []
        for k, level in enumerate(np.unique(levels[levels >= 0]).tolist() or [-1]):
            mine = np.flatnonzero((levels == level) | (levels < 0))
            a, b = STRtree(segments.shapes[mine]).query(segments.shapes[mine], predicate="dwithin",
                                                         distance=self.reach_m - TOLERANCE_M)
            i, j = mine[a], mine[b]
            keep = (segments.element[i] < segments.element[j]) & ((k == 0) | (levels[i] >= 0) | (levels[j] >= 0))
            found.append(np.column_stack([i[keep], j[keep]]))
        i, j = np.concatenate(found).T
        anchors_i, anchors_j = segments.anchors[i], segments.anchors[j]
        shared = ((anchors_i[:, :, None] == anchors_j[:, None, :]) & (anchors_i[:, :, None] >= 0)).any(axis=(1, 2))
        i, j = i[~shared], j[~shared]
        e, f = segments.element[i], segments.element[j]
        pairable = np.fromiter((self._paired(elements[a], elements[b], ground) for a, b in zip(e.tolist(), f.tolist())),
                               dtype=bool, count=len(e))
        return np.column_stack([i[pairable], j[pairable]])

    def _paired(self, e: Element, f: Element, ground: GroundPlan) -> bool:
        """Whether two elements may be a pair: anything with a node; two arcs on one level, unless the
        street keeps them apart (opposite directions, or one direction over the same track)."""
        if e[0] == "node" or f[0] == "node":
            return True
        if self.level(e) != self.level(f):
            return False
        if {e[1][1], e[2][1]} != {f[1][1], f[2][1]}:
            return True
        return e[1][1] == f[1][1] and ground.tracks[e[1:]] != ground.tracks[f[1:]]

    def _fractions(self, element: Element, ground: GroundPlan, segments: _Segments, low: float,
                   high: float) -> tuple[float, float]:
        """A span of close points (m along the element) widened by a volume piece and the slack, as fractions."""
        length = segments.length[segments.index[element]]
        if element[0] == "node" or length <= 0 or not low <= high:      # (rounding may lose a span: all of it)
            return 0.0, 1.0
        wider = volume_piece_m(ground.tracks[element[1:]], self.reach_m) + SPAN_SLACK_M
        return max(0.0, (low - wider) / length), min(1.0, (high + wider) / length)


class _Segments:
    """Every element's track as straight segments in one projection, cut at the reach from each end of an
    arc: each segment's element, position along it (m) and *anchors*, the ground ids of the ends within
    the reach of it along the track (a node's own id for a node)."""

    def __init__(self, elements: list, lines: list, reach: float) -> None:
        starts, ends, owner, offset, anchors = [], [], [], [], []
        self.length = np.zeros(len(elements))
        self.index = {e: k for k, e in enumerate(elements)}
        codes: dict[Hashable, int] = {}
        code = lambda gid: codes.setdefault(gid, len(codes))  # noqa: E731
        for k, (element, xy) in enumerate(zip(elements, lines)):
            if element[0] == "node":
                rows = [(xy[0], xy[0], 0.0, (code(element[1]), -1))]
            else:
                along = np.r_[0.0, np.cumsum(np.hypot(*np.diff(xy, axis=0).T))]
                total = self.length[k] = float(along[-1])
                cuts = np.unique(np.r_[along, [x for x in (reach, total - reach) if 0.0 < x < total]])
                points = np.column_stack([np.interp(cuts, along, xy[:, 0]), np.interp(cuts, along, xy[:, 1])])
                tail, head = code(element[1][1]), code(element[2][1])
                rows = [(pa, pb, a, (tail if (a + b) / 2 <= reach else -1, head if (a + b) / 2 >= total - reach else -1))
                        for a, b, pa, pb in zip(cuts, cuts[1:], points, points[1:])]
            for start, end, at, anchor in rows:
                starts.append(start)
                ends.append(end)
                owner.append(k)
                offset.append(at)
                anchors.append(anchor)
        self.start, self.end = np.asarray(starts, dtype=float), np.asarray(ends, dtype=float)
        self.element, self.offset = np.asarray(owner), np.asarray(offset)
        self.anchors = np.asarray(anchors, dtype=np.int64)
        point = (self.start == self.end).all(axis=1)          # a node, or a track's zero-length step
        self.shapes = np.where(point, shapely.points(self.start), shapely.linestrings(np.stack([self.start, self.end], axis=1)))
        self.reach = reach

    def span(self, mine: np.ndarray, theirs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Where along its element (m, first and last) each segment ``mine`` comes within the reach of the
        segment ``theirs``: a segment against a capsule (two discs and the band between), exactly."""
        p, d = self.start[mine], self.end[mine] - self.start[mine]
        q0, q1 = self.start[theirs], self.end[theirs]
        low = np.full(len(mine), np.inf)
        high = np.full(len(mine), -np.inf)
        for centre in (q0, q1):
            lo, hi = _disc_span(p, d, centre, self.reach)
            low, high = np.fmin(low, lo), np.fmax(high, hi)
        lo, hi = _band_span(p, d, q0, q1, self.reach)
        low, high = np.fmin(low, lo), np.fmax(high, hi)
        size = np.hypot(*d.T)
        return self.offset[mine] + low * size, self.offset[mine] + high * size


def _disc_span(p, d, centre, reach):
    """The parameters ``t`` in [0, 1] of ``p + t d`` within ``reach`` of ``centre`` (NaN where none)."""
    w = p - centre
    a, b, c = (d * d).sum(axis=1), 2 * (w * d).sum(axis=1), (w * w).sum(axis=1) - reach**2
    point = a == 0
    root = np.sqrt(np.maximum(b * b - 4 * a * c, 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        lo, hi = (-b - root) / (2 * a), (-b + root) / (2 * a)
    lo, hi = np.where(point, 0.0, lo), np.where(point, 1.0, hi)
    miss = (b * b - 4 * a * c < 0) & ~point | point & (c > 0)
    return _clip(lo, hi, miss)


def _band_span(p, d, q0, q1, reach):
    """The parameters ``t`` in [0, 1] of ``p + t d`` in the band of the segment ``q0 q1`` (the points whose
    foot on its line falls inside it, within ``reach`` of it; NaN where none)."""
    axis = q1 - q0
    size = np.hypot(*axis.T)
    flat = size == 0
    u = axis / np.where(flat, 1.0, size)[:, None]
    n = np.column_stack([-u[:, 1], u[:, 0]])
    lo, hi = np.zeros(len(p)), np.ones(len(p))
    miss = flat.copy()
    for direction, bound_lo, bound_hi in ((u, 0.0, size), (n, -reach, reach)):
        x0 = ((p - q0) * direction).sum(axis=1)
        dx = (d * direction).sum(axis=1)
        still = dx == 0
        miss |= still & ((x0 < bound_lo) | (x0 > bound_hi))
        with np.errstate(divide="ignore", invalid="ignore"):
            a, b = (bound_lo - x0) / dx, (bound_hi - x0) / dx
        lo = np.where(still, lo, np.maximum(lo, np.minimum(a, b)))
        hi = np.where(still, hi, np.minimum(hi, np.maximum(a, b)))
    return _clip(lo, hi, miss | (lo > hi))


def _clip(lo, hi, miss):
    lo, hi = np.clip(lo, 0.0, 1.0), np.clip(hi, 0.0, 1.0)
    return np.where(miss | (lo > hi), np.nan, lo), np.where(miss | (lo > hi), np.nan, hi)
