"""Intents over F3548-21's vertex limit: a long flight's volumes joined where no other flight's meets them.

The oracle is tests/_intent_counter.py (the written JSON, intersected pairwise with shapely as F3548-21
defines it); what a joined intent must still hold (each slice's track, buffered by half the minimum, over
the slice's times) is checked against :func:`missions.slices.flight_slices` in local metres.
"""

from __future__ import annotations

import math
from datetime import datetime, timezone

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from shapely import STRtree
from shapely.geometry import LineString, Point, Polygon

from _deconflict_fixtures import deconflicted_demand, grid_demands, grid_scenario, request
from _intent_counter import as_json, intent_boxes, intersecting_pairs, vertex_counts
from missions.errors import IntentRefused
from missions.heights import IntentHeights, egm2008
from missions.intents import operational_intents, rfc3339_outwards
from missions.slices import Slice, flight_slices, joined
from planner.airspace.geo import LocalProjection
from planner.deconflict import DeconflictSettings, Separation, deconflict
from planner.scenario import load_scenario
from zsp.cli import main
from zsp.deconfliction import deconflict_scenario
from zsp.scenario import load_scenario as load_app_scenario

START = datetime(2026, 12, 16, 17, 0, tzinfo=timezone.utc)
SEP = Separation(50.0, 30.0)


def _street(*others):
    """A 14 km street (row 0 of a 2 x 70 grid, 220 m blocks): ``long`` flies all of it, 779 slices, about
    14,000 vertices; ``others`` are ``(id, origin, destination)``."""
    network = grid_scenario(rows=2, cols=70).network
    requests = [request(network, "long", "0-0", "0-69", 0, k=1, window=3600.0),
                *(request(network, drone, o, d, 0, k=1, window=3600.0) for drone, o, d in others)]
    plan = deconflict(requests, network.layers, DeconflictSettings(SEP, 0.1))
    assert {p.request.id for p in plan.placed} == {"long", *(drone for drone, *_ in others)}
    return plan, IntentHeights("home", {gid: 1880.0 for _, gid in network.graph}, egm2008())


#: A follower over the first 30 blocks, a crossing flight and a short one at the street's start.
TRAFFIC = (("follow", "0-0", "0-30"), ("cross", "1-20", "0-21"), ("short", "0-0", "0-2"))


@pytest.fixture(scope="module")
def street():
    return _street(*TRAFFIC)


def _held(slice_: Slice, volume: dict) -> bool:
    """Whether an exported volume holds a slice: its outline around the slice's track buffered by half the
    minimum (less a centimetre for the polygons' own drawing), its times around the slice's."""
    projection = LocalProjection(*slice_.track[0])
    outline = Polygon(projection.to_xy([(v["lat"], v["lng"]) for v in volume["volume"]["outline_polygon"]["vertices"]]))
    xy = projection.to_xy(slice_.track)
    shape = LineString(xy) if len(xy) > 1 else Point(xy[0])
    return (outline.contains(shape.buffer(SEP.horizontal_m / 2 - 0.01))
            and volume["time_start"]["value"] <= rfc3339_outwards(START, slice_.begin_s, up=False)
            and volume["time_end"]["value"] >= rfc3339_outwards(START, slice_.end_s, up=True))


def _all_held(slices: list[Slice], volumes: list[dict]) -> bool:
    """Whether every slice is :func:`_held` by one of the volumes, tried only on those whose outline holds
    the slice's track (a track outside a volume's outline is outside its buffer's too)."""
    outlines = [Polygon([(v["lng"], v["lat"]) for v in volume["volume"]["outline_polygon"]["vertices"]])
                for volume in volumes]
    tree = STRtree(outlines)
    for s in slices:
        track = [(lon, lat) for lat, lon in s.track]
        shape = LineString(track) if len(track) > 1 else Point(track[0])
        if not any(_held(s, volumes[i]) for i in tree.query(shape, predicate="within")):
            return False
    return True


def test_a_flight_over_the_vertex_limit_is_joined_within_it_meeting_no_other_flights_intent(street):
    """On the old export ``long`` was refused (14,076 vertices)."""
    plan, flat = street
    slices = {p.request.id: flight_slices(p, plan) for p in plan.placed}
    assert sum(len(s.outline) for s in slices["long"]) > 10_000
    intents = as_json(operational_intents(plan, START, heights=flat).values())
    assert set(intents) == {"long", "follow", "cross", "short"}
    assert intersecting_pairs(intent_boxes(intents)) == set()
    counts = vertex_counts(intents)
    assert 9_000 < counts["long"] <= 10_000 and intents["long"]["vertices"] == counts["long"]
    volumes = intents["long"]["details"]["volumes"]
    assert len(volumes) < len(slices["long"])
    for drone in ("follow", "cross", "short"):                      # within the limit: their slices, as before
        assert [len(v["volume"]["outline_polygon"]["vertices"]) for v in intents[drone]["details"]["volumes"]] \
            == [len(s.outline) for s in slices[drone]]
    horizontal = [s for s in slices["long"] if s.track is not None]
    assert _all_held(horizontal, volumes)                             # every piece of track, over its times


def test_a_join_is_not_made_where_it_would_meet_another_flight_and_a_flight_still_over_is_refused_alone(street):
    """At a limit of 400 vertices the long flight alone joins within it (358: a joined piece of street ends
    where the geoid under it changes by more than its heights allow); beside the follower, whose volumes
    its joins may not meet, it cannot, and is refused alone: the others are joined within it."""
    alone, flat = _street()
    assert vertex_counts(as_json(operational_intents(alone, START, heights=flat, max_vertices=400).values()))["long"] <= 400
    plan, flat = street
    refused: dict[str, str] = {}
    intents = as_json(operational_intents(plan, START, heights=flat, refused=refused, max_vertices=400).values())
    assert set(intents) == {"follow", "cross", "short"} and all(n <= 400 for n in vertex_counts(intents).values())
    assert list(refused) == ["long"] and refused["long"].endswith(
        "vertices with its volumes joined wherever no other drone's meets them, more than the 400 per operational intent")
    assert intersecting_pairs(intent_boxes(intents)) == set()
    with pytest.raises(IntentRefused, match="'long': .* more than the 400 per operational intent"):
        operational_intents(plan, START, heights=flat, max_vertices=400)


def test_a_drones_joined_intent_is_the_same_whichever_others_are_made_with_it(street):
    plan, flat = street
    every = as_json(operational_intents(plan, START, heights=flat, max_vertices=2_000).values())
    assert 1_000 < every["long"]["vertices"] <= 2_000 and every["follow"]["vertices"] <= 2_000
    for drone in ("long", "follow"):
        alone = as_json(operational_intents(plan, START, heights=flat, drones={drone}, max_vertices=2_000).values())
        assert list(alone) == [drone] and alone[drone] == every[drone]


def test_joined_takes_adjacent_parts_of_a_climb_and_tracks_that_meet_at_one_altitude(street):
    plan, _ = street
    slices = flight_slices(next(p for p in plan.placed if p.request.id == "short"), plan)
    takeoff = [s for s in slices if s.altitudes is not None and s.leg is slices[0].leg]
    climb = joined(takeoff[0], takeoff[1], SEP.horizontal_m / 2)
    assert climb.altitudes == (takeoff[0].altitudes[0], takeoff[1].altitudes[1]) and climb.outline == takeoff[0].outline
    assert (climb.begin_s, climb.end_s) == (takeoff[0].begin_s, takeoff[1].end_s)
    assert joined(takeoff[0], takeoff[2], SEP.horizontal_m / 2) is None            # not next to each other
    track = [s for s in slices if s.track is not None]
    assert joined(takeoff[-1], track[0], SEP.horizontal_m / 2) is None             # a climb and a street
    assert joined(track[1], track[0], SEP.horizontal_m / 2) is None                # not end to start
    across = next(k for k in range(len(track) - 1) if track[k].leg is not track[k + 1].leg)
    both = joined(track[across], track[across + 1], SEP.horizontal_m / 2)           # over a node, onto the next leg
    volume = {"volume": {"outline_polygon": {"vertices": [{"lat": a, "lng": b} for a, b in both.outline]}},
              "time_start": {"value": rfc3339_outwards(START, both.begin_s, up=False)},
              "time_end": {"value": rfc3339_outwards(START, both.end_s, up=True)}}
    assert _held(track[across], volume) and _held(track[across + 1], volume)
    assert len(both.outline) < len(track[across].outline) + len(track[across + 1].outline)


#: The city's three layers and one: flights climbing through the lower ones, hovers, every α.
LAYERS = [(("low", 100.0),), (("low", 100.0), ("mid", 175.0), ("high", 250.0))]


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(case=grid_demands(LAYERS, (0.0007, 0.002, 0.004), max_flights=8), limit=st.integers(40, 1_500))
def test_joined_intents_of_a_random_demand_do_not_intersect_and_keep_within_the_limit(case, limit):
    network, plan = deconflicted_demand(case, SEP)
    flat = IntentHeights("home", {gid: 1880.0 for _, gid in network.graph}, egm2008())
    refused: dict[str, str] = {}
    intents = as_json(operational_intents(plan, START, heights=flat, refused=refused, max_vertices=limit).values())
    assert set(intents) | set(refused) == {p.request.id for p in plan.placed} and not set(intents) & set(refused)
    assert all(count <= limit for count in vertex_counts(intents).values())
    assert all(f"more than the {limit:,} per operational intent" in why for why in refused.values())
    assert intersecting_pairs(intent_boxes(intents)) == set()


@pytest.mark.parametrize("turn_deg", [22.6, 30.0, 33.5, 50.0])
def test_a_volume_joined_over_a_bend_holds_half_the_minimum_around_its_track(turn_deg):
    """A bend of 22.5-33.75° is drawn rounded with one side, whose middle is 0.976 of the radius from the
    node: a volume joined over it (a limit of a third of the slices' vertices) holds the whole radius, as
    its slices did (on the round-cornered join it did not)."""
    lat0, lon0, metres = 21.88, -102.29, 1 / 111_320
    heading = math.radians(turn_deg)
    east = metres / math.cos(math.radians(lat0))
    nodes = [{"id": "a", "lat": lat0, "lon": lon0}, {"id": "b", "lat": lat0, "lon": lon0 + 300 * east},
             {"id": "c", "lat": lat0 + 300 * math.sin(heading) * metres,
              "lon": lon0 + (300 + 300 * math.cos(heading)) * east}]
    network = load_scenario({"name": "bend", "layers": [{"name": "low", "altitude_m": 100.0}],
                             "network": {"nodes": nodes, "arcs": [{"from": "a", "to": "b"}, {"from": "b", "to": "c"}]},
                             "uncertainty": {"model": "proportional", "alpha": 0.1, "beta": 0.3}, "drones": []}).network
    plan = deconflict([request(network, "bend", "a", "c", 0, k=1)], network.layers, DeconflictSettings(SEP, 0.1))
    flat = IntentHeights("home", {gid: 1880.0 for _, gid in network.graph}, egm2008())
    slices = flight_slices(plan.placed[0], plan)
    limit = sum(len(s.outline) for s in slices) // 3
    [intent] = as_json(operational_intents(plan, START, heights=flat, max_vertices=limit).values()).values()
    volumes = intent["details"]["volumes"]
    assert len(volumes) < len(slices) and intent["vertices"] <= limit
    assert _all_held([s for s in slices if s.track is not None], volumes)


def test_every_slice_of_a_real_city_holds_its_track_buffered_by_half_the_minimum_round_its_bends(tmp_path):
    """Aguascalientes' streets bend by any angle; GEOS cut a round bend of 22.5-33.75 deg into one side whose
    middle came to 0.976 of half the minimum (90 of 33,800 slices at a 15 m minimum): a drone there, inside
    its plan, was outside its intent. Each outline now holds the circle around every point of its track."""
    demand = tmp_path / "demand.json"
    assert main(["demand", "city", "--flights", "12", "--window", "3", "--seed", "5", "--out", str(demand)]) == 0
    plan, _ = deconflict_scenario(load_app_scenario(demand))
    radius = plan.settings.separation.horizontal_m / 2
    pieces = [s for p in plan.placed for s in flight_slices(p, plan) if s.track is not None and len(s.track) > 2]
    assert len(pieces) > 100
    for piece in pieces:
        projection = LocalProjection(*piece.track[0])
        outline = Polygon(projection.to_xy(piece.outline))
        assert outline.contains(LineString(projection.to_xy(piece.track)).buffer(radius - 1e-6, quad_segs=64)), piece
