"""Nearby pairs: airspace closer than the deconfliction's reach that no street or zone separates.

Ground plans drawn in metres east/north of a point near Aguascalientes; the reach is 51 m (a 50 m
horizontal minimum and 2 %).
"""

from __future__ import annotations

import math

import pytest

from planner.airspace.geo import LocalProjection
from planner.airspace.legs import Leg, LegKind
from planner.deconflict import Airspace, Separation
from planner.deconflict.proximity import FOLDED_PIECE, GroundPlan, Proximity, piece_m

ORIGIN = LocalProjection(21.88, -102.29)
REACH_M = 51.0
LEVELS = {"low": 0, "near": 0, "high": 1}


def track(*xy) -> tuple:
    return tuple(tuple(p) for p in ORIGIN.to_latlon(xy))


def plan(arcs: dict, nodes: dict | None = None) -> GroundPlan:
    """``arcs`` ``{(tail, head): metres}`` with ``tail``/``head`` ``(layer, ground id)``; the ends are nodes."""
    tracks = {arc: track(*points) for arc, points in arcs.items()}
    ends = {arc[i][1]: tracks[arc][-i] for arc in tracks for i in (0, 1)}
    return GroundPlan(tracks, {**ends, **{n: track(p)[0] for n, p in (nodes or {}).items()}})


def near(ground: GroundPlan, element) -> set:
    """The elements nearby ``element``."""
    return {pair[1 - side] for pair, side, _ in Proximity(ground, LEVELS, REACH_M).near(element)}


def span(ground: GroundPlan, element, other) -> tuple[float, float]:
    """Where along ``element`` (fractions) it is near ``other``."""
    return {pair[1 - side]: span for pair, side, span in Proximity(ground, LEVELS, REACH_M).near(element)}[other]


A = (("low", "a0"), ("low", "a1"))


@pytest.mark.parametrize("apart_m, nearby", [(30.0, True), (50.9, True), (51.2, False), (80.0, False)])
def test_parallel_streets_are_nearby_when_closer_than_the_reach(apart_m, nearby):
    B = (("low", "b0"), ("low", "b1"))
    ground = plan({A: [(0, 0), (300, 0)], B: [(0, apart_m), (300, apart_m)]})
    assert (("arc", *B) in near(ground, ("arc", *A))) == nearby


def test_streets_on_two_levels_or_of_one_street_are_no_pair():
    high = (("high", "a0"), ("high", "a1"))
    back = (("low", "a1"), ("low", "a0"))
    ground = plan({A: [(0, 0), (300, 0)], high: [(0, 20), (300, 20)], back: [(300, 10), (0, 10)]})
    assert near(ground, ("arc", *A)) == set()


def test_a_street_near_another_only_at_one_end_holds_the_pair_only_there():
    B = (("low", "b0"), ("low", "b1"))
    ground = plan({A: [(0, 0), (300, 0)], B: [(250, 40), (550, 40)]})     # side by side from 250 m to 300 m
    start, end = span(ground, ("arc", *A), ("arc", *B))
    piece = REACH_M / 2
    assert 300 * start == pytest.approx(250 - 31.0 - piece - 0.5, abs=1.0) and end == 1.0   # 31 m: sqrt(51² - 40²)
    start, end = span(ground, ("arc", *B), ("arc", *A))
    assert start == 0.0 and 300 * end == pytest.approx(50 + 31.0 + piece + 0.5, abs=1.0)


@pytest.mark.parametrize("degrees", [90.0, 65.0, 10.0])
def test_streets_leaving_one_node_are_nearby_where_one_has_left_the_reach_of_it(degrees):
    """Within the reach of the node, along each track, the zone holds both; a drone past it on one street
    is within the reach of the other's first reach for any angle under 90°: the pair holds the streets
    only from the node to a little past that."""
    turn = math.radians(degrees)
    C = (("low", "a0"), ("low", "c1"))
    ground = plan({A: [(0, 0), (300, 0)], C: [(0, 0), (300 * math.cos(turn), 300 * math.sin(turn))]})
    assert (("arc", *C) in near(ground, ("arc", *A))) == (degrees < 90)
    if degrees < 90:
        start, end = span(ground, ("arc", *A), ("arc", *C))
        farthest = REACH_M / math.sin(turn)          # where the other street is a reach from this one
        assert start == 0.0 and 300 * end == pytest.approx(min(300.0, farthest + REACH_M / 2), abs=2.0)


def test_a_node_beside_a_street_and_two_close_nodes_are_nearby():
    ground = plan({A: [(0, 0), (300, 0)]}, {"n": (150, 40), "m": (150, 75), "far": (150, 130)})
    assert near(ground, ("node", "n")) == {("arc", *A), ("node", "m")}
    assert near(ground, ("node", "far")) == set()


def test_a_straight_track_is_cut_into_half_reaches_and_a_hairpin_is_folded():
    straight = track((0, 0), (400, 0))
    assert REACH_M / 2 - REACH_M / 32 <= piece_m(straight, REACH_M) <= REACH_M / 2
    corner = track((0, 0), (200, 0), (200, 200))         # a right angle: points 51 m apart are 72 m along it
    assert FOLDED_PIECE * REACH_M < piece_m(corner, REACH_M) < REACH_M - 72.0 / 2
    hairpin = track((0, 0), (200, 0), (200, 20), (0, 20))
    assert piece_m(hairpin, REACH_M) < FOLDED_PIECE * REACH_M
    ground = plan({A: [(0, 0), (200, 0), (200, 20), (0, 20)]})
    assert Proximity(ground, LEVELS, REACH_M).folded(("arc", *A))


def _leg(tail, head, points) -> Leg:
    line = track(*points)
    length = sum(math.dist(p, q) for p, q in zip(points, points[1:]))
    return Leg(LegKind.AIRWAY, tail, head, line, 100.0, 100.0, length, None)


def test_an_airspace_shares_a_nearby_piece_between_two_streets_and_gives_a_folded_one_its_own():
    B = (("low", "b0"), ("low", "b1"))
    a, b = _leg(*A, [(0, 0), (300, 0)]), _leg(*B, [(0, 30), (300, 30)])
    folded = _leg(("low", "f0"), ("low", "f1"), [(0, 500), (200, 500), (200, 520), (0, 520)])
    layers = [type("Layer", (), {"name": "low", "altitude_m": 100.0})()]
    airspace = Airspace(layers, Separation(50.0, 30.0), GroundPlan.of_legs([a, b, folded]))
    rows_a, rows_b = airspace.near_rows(a), airspace.near_rows(b)       # each other's, and the other's end nodes
    assert len(rows_a) == len(rows_b) == 3
    [(piece, side_a, *span_a)] = [row for row in rows_a if row[0] in {r[0] for r in rows_b}]
    [side_b] = [side for p, side, *_ in rows_b if p == piece]
    assert {side_a, side_b} == {0, 1}                               # different sides: never followers
    assert span_a == [0.0, 1.0]                                     # side by side all along
    arc = ("arc", folded.tail, folded.head)
    [(direction, *whole)] = [rest for p, *rest in airspace.near_rows(folded) if airspace.keys[p][2:] == (arc, arc)]
    assert direction == -1 and whole == [0.0, 1.0]                  # its drones hold it against each other, whole
    assert Airspace(layers, Separation(50.0, 30.0)).near_rows(a) == ()
