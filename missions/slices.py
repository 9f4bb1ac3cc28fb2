"""Where and when a placed flight may be at its plan's α: the 4-D volumes of its intents and 4-D GeoJSON.

A flight's *slices* hold where the drone may be, and when, finely enough that two drones' slices meet
(outlines overlapping with positive area, altitude ranges and time ranges overlapping: F3548-21's
test of intersecting intents) only where the deconfliction lets them come within the separation
minima at the same time; its rule keeps them apart (docs/deconfliction.md, "Operational intents"):

* a **horizontal leg** is cut along its track at the deconfliction's reach ``R`` from either end
  (the part of it a node's zone holds: :attr:`planner.deconflict.airspace.Airspace.reach_m`), and
  every part into pieces of at most :func:`planner.deconflict.proximity.piece_m` (half the reach on a
  straight street, less around its bends). A piece's outline is its part of the track buffered by
  half the horizontal minimum; its time, drone at constant speed between the leg's α-cuts (the
  deconfliction's model), from the earliest it may reach the piece's start, ``(1 - f) E- + f X-`` at
  the fraction ``f`` of the leg, to the latest it may leave its end, ``(1 - f) E+ + f X+``;
* a **vertical leg** (takeoff, landing, connector) is cut in altitude at every multiple of the
  column band (:attr:`planner.deconflict.airspace.Airspace.band_m`) and where it enters or leaves a
  level's zone window (:attr:`~planner.deconflict.airspace.Airspace.zone_windows_m`), so that each
  part lies in one band and wholly inside or outside every window; a part is a circle of that
  radius around its node, with the part's altitudes, from the earliest the drone may reach the
  part's start to the latest it may leave its end (constant rate between the leg's α-cuts, as
  along a street); a **hover**, or a hold until a time (a sync, :mod:`planner.deconflict.resync`),
  a circle around its node from the earliest arrival to the latest
  departure.

Outlines are polygons with :data:`QUADRANT_SEGMENTS` sides per quarter circle drawn around the circles
(their radius over the cosine of half a side's angle), so each reaches at most :data:`OUTLINE_REACH` times
half the minimum, within the deconfliction's reach, and contains what it stands for; at a bend of a
piece's track, whose arc GEOS draws with whole sides (one of up to 33.75°, whose middle came to 0.976 of
the radius), the bend point's own circle polygon is added. Altitudes
(:func:`widening_m`) are each leg's (or vertical part's) floor and ceiling widened by half the vertical minimum less
:data:`VERTICAL_SLACK_M`, so that slices on two levels (layers at least the vertical minimum apart)
stay apart when written as heights rounded outwards.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from shapely.geometry import LineString, Point
from shapely.ops import substring, unary_union

from planner.airspace.geo import LocalProjection
from planner.deconflict.airspace import COLUMN_BANDS, Separation, is_vertical
from planner.deconflict.proximity import FOLDED_PIECE, REACH, piece_m

__all__ = ["Slice", "flight_slices", "joined", "widening_m", "QUADRANT_SEGMENTS", "OUTLINE_REACH", "VERTICAL_SLACK_M"]

#: Polygon sides per quarter circle of an outline: 16 around a circle, reaching 1/cos(11.25°) = 1.0196
#: times its radius, within the deconfliction's reach (:data:`planner.deconflict.proximity.REACH`).
QUADRANT_SEGMENTS = 4
#: How far an outline reaches, in radii of the circle it is drawn around.
OUTLINE_REACH = 1.0 / math.cos(math.pi / (4 * QUADRANT_SEGMENTS))
#: What the altitude bounds give up of half the vertical minimum (m): room for the bounds' rounding to
#: the centimetre and for the geoid's change over two overlapping outlines (:mod:`missions.intents`).
VERTICAL_SLACK_M = 0.1
#: How close (degrees) one track's end and the next's start are to be one point (0.1 mm): a node of the route.
_SAME_POINT_DEG = 1e-9
#: How far a joined track may be straightened (m): the points of a street's straight runs are one side each.
_STRAIGHT_M = 1e-3


@dataclass(frozen=True, slots=True)
class Slice:
    """One volume of a flight: the leg it belongs to, its outline's ``(lat, lon)`` vertices (not closed),
    when the drone may be in it (s of the plan, earliest to latest), for a part of a vertical leg
    the part's altitudes ``(from, to)`` in the leg's direction (None: the whole leg), and for a piece
    of a horizontal leg or a hover the ``(lat, lon)`` track its outline is drawn around (None: a
    vertical leg's)."""

    leg: object
    outline: tuple[tuple[float, float], ...]
    begin_s: float
    end_s: float
    altitudes: tuple[float, float] | None = None
    track: tuple[tuple[float, float], ...] | None = None

    @property
    def floor_m(self) -> float:
        return self.leg.floor_m if self.altitudes is None else min(self.altitudes)

    @property
    def ceiling_m(self) -> float:
        return self.leg.ceiling_m if self.altitudes is None else max(self.altitudes)


def widening_m(separation: Separation) -> float:
    """How far a slice reaches above and below its leg (m): half the vertical minimum less the slack."""
    return separation.vertical_m / 2 - VERTICAL_SLACK_M


def flight_slices(placement, deconfliction) -> list[Slice]:
    """Every slice of a flight placed in ``deconfliction`` (its separation and zone windows), in flight
    order (see the module docstring)."""
    separation = deconfliction.settings.separation
    fp, t0, legs = placement.footprint, placement.departure_s, placement.chosen.legs
    radius, reach = separation.horizontal_m / 2, separation.horizontal_m * REACH
    bounds = [bound for window in deconfliction.zone_windows_m for bound in window]
    hovers = placement.holds_s()                   # hovers and holds until a time (syncs)
    out = []
    for k, (leg, hover) in enumerate(zip(legs, hovers)):
        entry, exit_ = t0 + fp.entry[k], t0 + fp.exit[k]
        if is_vertical(leg):
            out += _column_slices(leg, entry, exit_, radius, separation.held_vertical_m / COLUMN_BANDS, bounds)
        else:
            out += _leg_slices(leg, entry, exit_, radius, reach)
        if hover:
            node = tuple(leg.track[-1])
            out.append(Slice(leg, _disc(node, radius), float(exit_[0]), float(t0 + fp.entry[k + 1][1]), track=(node,)))
    return out


def joined(first: Slice, second: Slice, radius: float) -> Slice | None:
    """One slice for two adjacent ones of a flight, ``first`` before ``second``, from the earlier's earliest
    time to the later's latest; None where the two cannot be one:

    * two parts of one vertical leg next to each other in altitude: the node's circle over both parts;
    * two tracks (pieces of horizontal legs, hovers) at one floor and ceiling, the first ending where the
      second begins: their joined track, straightened within :data:`_STRAIGHT_M`, buffered by ``radius``
      (half the horizontal minimum) and that much more, its bends mitred: a round bend is drawn with
      whole segments of up to 33.75°, whose chords come to 0.976 of the radius, where the mitre keeps
      all of it. A joined outline's reach is not bounded as a slice's is: every join is checked against
      the other drones' volumes (:mod:`missions.coarsen`).
    """
    begin, end = min(first.begin_s, second.begin_s), max(first.end_s, second.end_s)
    if first.altitudes is not None and second.altitudes is not None:
        if first.leg is second.leg and first.altitudes[1] == second.altitudes[0]:
            return Slice(first.leg, first.outline, begin, end, (first.altitudes[0], second.altitudes[1]))
        return None
    if (first.track is None or second.track is None or (first.floor_m, first.ceiling_m) != (second.floor_m, second.ceiling_m)
            or math.dist(first.track[-1], second.track[0]) > _SAME_POINT_DEG):
        return None
    track = first.track + (second.track[1:] if first.track[-1] == second.track[0] else second.track)
    projection = LocalProjection(*track[0])
    shape = LineString(projection.to_xy(track)).simplify(_STRAIGHT_M) if len(track) > 1 else Point(0.0, 0.0)
    return Slice(first.leg, _outline(projection, shape, radius + _STRAIGHT_M, mitred=True), begin, end, track=track)


def _leg_slices(leg, entry, exit_, radius: float, reach: float) -> list[Slice]:
    """The pieces of a horizontal leg, their times at constant speed between its α-cuts."""
    projection = LocalProjection(*leg.track[0])
    line = LineString(projection.to_xy(leg.track))
    longest = piece_m(tuple(leg.track), reach)
    if longest < FOLDED_PIECE * reach:            # a folded track: its drones are nearby each other wholly
        longest = reach / 2
    fractions = _cuts(float(leg.horizontal_m), reach, longest)
    early = (1 - fractions) * entry[0] + fractions * exit_[0]
    late = (1 - fractions) * entry[1] + fractions * exit_[1]
    along = fractions * line.length
    parts = [substring(line, a, b) for a, b in zip(along, along[1:])]
    return [Slice(leg, _outline(projection, part, radius), float(early[j]), float(late[j + 1]),
                  track=_latlon(projection, part.coords)) for j, part in enumerate(parts)]


def _column_slices(leg, entry, exit_, radius: float, band_m: float, bounds: list[float]) -> list[Slice]:
    """The parts of a vertical leg between its cuts in altitude (module docstring), at constant rate."""
    z0, z1 = leg.altitude_from_m, leg.altitude_to_m
    disc = _disc(leg.track[0], radius)
    if z0 == z1:
        return [Slice(leg, disc, float(entry[0]), float(exit_[1]))]
    low, high = sorted((z0, z1))
    bands = range(math.floor(low / band_m) + 1, math.ceil(high / band_m))
    inner = {z for z in (*(j * band_m for j in bands), *bounds) if low < z < high}
    cuts = sorted({low, high} | inner, reverse=z1 < z0)
    fractions = np.array([(z - z0) / (z1 - z0) for z in cuts])
    fractions[0], fractions[-1] = 0.0, 1.0
    early = (1 - fractions) * entry[0] + fractions * exit_[0]
    late = (1 - fractions) * entry[1] + fractions * exit_[1]
    return [Slice(leg, disc, float(early[j]), float(late[j + 1]), (cuts[j], cuts[j + 1])) for j in range(len(cuts) - 1)]


def _cuts(length: float, reach: float, longest: float) -> np.ndarray:
    """Where a leg of ``length`` (m) is cut, as fractions of it: at ``reach`` from either end, then every
    part into equal pieces of at most ``longest``."""
    if length <= 0:
        return np.array([0.0, 1.0])
    ends = sorted({0.0, length, *(x for x in (reach, length - reach) if 0.0 < x < length)})
    parts = [np.linspace(a, b, max(1, math.ceil((b - a) / longest)) + 1)[:-1] for a, b in zip(ends, ends[1:])]
    cuts = np.append(np.concatenate(parts), length) / length
    cuts[-1] = 1.0
    return cuts


def _outline(projection: LocalProjection, shape, radius: float, *, mitred: bool = False) -> tuple[tuple[float, float], ...]:
    """The ``(lat, lon)`` vertices of a polygon around ``shape`` (local metres) buffered by ``radius``; its bends
    round (``mitred``: mitred up to :data:`OUTLINE_REACH`)."""
    joins = {"join_style": "mitre", "mitre_limit": OUTLINE_REACH} if mitred else {}
    reach = radius * OUTLINE_REACH
    polygon = shape.buffer(reach, quad_segs=QUADRANT_SEGMENTS, **joins)
    if not mitred:                               # GEOS cuts a round bend into round(angle / side) sides
        short = [Point(xy) for xy in shape.coords[1:-1] if polygon.exterior.distance(Point(xy)) < radius]
        if short:
            polygon = unary_union([polygon, *(c.buffer(reach, quad_segs=QUADRANT_SEGMENTS) for c in short)])
    return _latlon(projection, polygon.exterior.coords[:-1])


def _latlon(projection: LocalProjection, points) -> tuple[tuple[float, float], ...]:
    """Local metres to ``(lat, lon)`` pairs."""
    return tuple((float(lat), float(lon)) for lat, lon in projection.to_latlon(points))


def _disc(position: tuple[float, float], radius: float) -> tuple[tuple[float, float], ...]:
    """The ``(lat, lon)`` vertices of a polygon around the circle of ``radius`` at ``position``."""
    return _outline(LocalProjection(*position), Point(0.0, 0.0), radius)
