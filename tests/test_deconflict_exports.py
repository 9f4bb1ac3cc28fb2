"""Exports of a deconflicted plan: F3548 operational intents (uas-standards types) and GeoJSON with times."""

from __future__ import annotations

import json
import math
from datetime import datetime, timedelta, timezone

import pytest
from implicitdict import ImplicitDict
from shapely.geometry import Point, Polygon
from shapely.ops import unary_union
from uas_standards.astm.f3548.v21.api import OperationalIntentDetails

from _deconflict_fixtures import grid_scenario, request
from missions.errors import MissionFileError
from missions.heights import IntentHeights, egm2008
from missions.intents import operational_intents, rfc3339_outwards, write_intents
from missions.slices import flight_slices
from missions.timed_geojson import timed_geojson
from planner.deconflict import DeconflictSettings, Separation, alpha_cut, deconflict

START = datetime(2026, 12, 16, 17, 0, tzinfo=timezone.utc)


@pytest.fixture(scope="module")
def plan():
    network = grid_scenario().network
    requests = [request(network, "east", "0-0", "0-2", 0, k=1), request(network, "west", "0-2", "0-0", 0, k=1),
                request(network, "north", "2-1", "0-1", 3, k=2, priority=1)]
    return deconflict(requests, network.layers, DeconflictSettings(Separation(50.0, 30.0), 0.1))


@pytest.fixture(scope="module")
def heights():
    """The grid's ground at 1880 m AMSL everywhere (Aguascalientes), its altitudes above home."""
    network = grid_scenario().network
    return IntentHeights("home", {gid: 1880.0 for _, gid in network.graph}, egm2008())


def test_every_placed_drone_has_an_intent_that_parses_as_f3548_types(plan, heights, tmp_path):
    paths = write_intents(operational_intents(plan, START, heights=heights), tmp_path)
    assert sorted(p.name for p in paths) == ["east.intent.json", "north.intent.json", "west.intent.json"]
    for placement in plan.placed:
        data = json.loads((tmp_path / f"{placement.request.id}.intent.json").read_text())
        details = ImplicitDict.parse(data["details"], OperationalIntentDetails)
        slices = flight_slices(placement, plan)
        assert len(details.volumes) == len(slices) > len(placement.chosen.legs)       # legs cut into pieces
        assert data["vertices"] == sum(len(v.volume.outline_polygon.vertices) for v in details.volumes) <= 10_000
        outlines = [Polygon([(v.lng, v.lat) for v in volume.volume.outline_polygon.vertices]) for volume in details.volumes]
        for k, (leg, (entry, exit_)) in enumerate(zip(placement.chosen.legs, placement.times())):
            mine = [(o, v, s) for o, v, s in zip(outlines, details.volumes, slices) if s.leg is leg]
            union = unary_union([o for o, *_ in mine])
            assert all(union.contains(Point(lon, lat)) for lat, lon in leg.track)        # the whole track
            undulation = heights.geoid.undulation(*zip(*leg.track))      # about -14 m here (EGM96: -13.9)
            assert -15 < undulation.min() and undulation.max() < -13
            low, high = alpha_cut(entry, 0.1)[0], alpha_cut(exit_, 0.1)[1]
            parts = sorted((s.floor_m, s.ceiling_m) for *_, s in mine)          # a vertical leg's, in altitude
            assert parts[0][0] == leg.floor_m and parts[-1][1] == leg.ceiling_m
            assert all(below[1] == above[0] for below, above in zip(parts, parts[1:]))
            for outline, volume, part in mine:
                assert volume.volume.altitude_lower.value <= 1880.0 + part.floor_m + undulation.min()
                assert volume.volume.altitude_upper.value >= 1880.0 + part.ceiling_m + undulation.max()
                assert volume.volume.altitude_lower.value >= 1880.0 + undulation.min() - 0.5   # not below the ground
                assert volume.volume.altitude_lower.reference == "W84"
                begin, end = (datetime.fromisoformat(t.value.replace("Z", "+00:00")) for t in (volume.time_start, volume.time_end))
                assert START + timedelta(seconds=low - 1e-6) <= begin < end <= START + timedelta(seconds=high + 1e-6)
        assert data["time_start"]["value"] == rfc3339_outwards(START, placement.departure_s, up=False)
        assert "EGM2008" in data["heights"]
    intents = operational_intents(plan, START, heights=heights)
    assert intents["north"]["details"]["priority"] < intents["east"]["details"]["priority"]


def test_the_timed_geojson_carries_the_intents_volumes(plan, heights):
    intents = operational_intents(plan, START, heights=heights)
    volumes = [f for f in timed_geojson(plan, START)["features"] if f["properties"]["kind"] == "volume"]
    assert len(volumes) == sum(len(i["details"].volumes) for i in intents.values())
    for feature, volume in zip(volumes, (v for i in intents.values() for v in i["details"].volumes)):
        ring = feature["geometry"]["coordinates"][0]
        assert ring[0] == ring[-1] and ring[:-1] == [[v.lng, v.lat] for v in volume.volume.outline_polygon.vertices]
        assert (feature["properties"]["time_start"], feature["properties"]["time_end"]) == \
            (volume.time_start.value, volume.time_end.value)
        lower, upper = feature["properties"]["altitude_lower_m"], feature["properties"]["altitude_upper_m"]
        assert lower < upper and volume.volume.altitude_upper.value - volume.volume.altitude_lower.value == \
            pytest.approx(upper - lower, abs=0.1)       # the same range, W84 shifted by the geoid there


def test_a_start_time_without_a_zone_is_refused(plan, heights):
    with pytest.raises(MissionFileError, match="time zone"):
        operational_intents(plan, datetime(2026, 12, 16, 17, 0), heights=heights)


def test_intents_without_heights_are_refused_and_nothing_is_written(plan, tmp_path):
    with pytest.raises(MissionFileError, match=r"WGS84 ellipsoid heights \(W84\)"):
        write_intents(operational_intents(plan, START), tmp_path)
    assert list(tmp_path.iterdir()) == []


def test_geojson_legs_carry_fuzzy_times_and_increasing_vertex_times(plan):
    document = timed_geojson(plan, START)
    features = [f for f in document["features"] if f["properties"]["kind"] != "volume"]
    assert len(features) == sum(len(p.chosen.legs) for p in plan.placed)
    for feature in features:
        times = feature["properties"]["coordTimes"]
        assert times == sorted(times) and len(times) == len(feature["geometry"]["coordinates"])
        assert feature["properties"]["reserved_from"] <= times[0] <= times[-1] <= feature["properties"]["reserved_until"]
    json.dumps(document, allow_nan=False)


#: s b hovers at 1-1 so that a's passage of 2-1 and its own, 445 m on, are apart.
HOVER_S = 45.0


@pytest.fixture(scope="module")
def hovering():
    """b waits at 1-1, in the air, for a to cross its street at 2-1 (neither may wait on the ground)."""
    network = grid_scenario(4, 4, layers=(("low", 100.0),), spacing_deg=0.004).network
    requests = [request(network, "a", "2-0", "2-3", 42, k=1, window=0),
                request(network, "b", "0-1", "3-1", 0, k=1, window=0, priority=1)]
    plan = deconflict(requests, network.layers, DeconflictSettings(Separation(50.0, 30.0), 0.1,
                                                                    hover_nodes=frozenset({"1-1"}), max_hover_s=300))
    b = plan.placements[1]
    assert b.error is None and [h for h in b.hovers if h] == [HOVER_S]
    return plan, network


def test_an_intent_holds_the_hover_as_a_volume_of_its_own(hovering, tmp_path):
    plan, network = hovering
    heights = IntentHeights("home", {gid: 1880.0 for _, gid in network.graph}, egm2008())
    b = plan.placements[1]
    details = ImplicitDict.parse(operational_intents(plan, START, heights=heights)["b"]["details"],
                                 OperationalIntentDetails)
    k = next(k for k, h in enumerate(b.hovers) if h)
    slices = flight_slices(b, plan)
    assert len(details.volumes) == len(slices)
    hover = details.volumes[max(i for i, s in enumerate(slices) if s.leg is b.chosen.legs[k])]   # after the leg's
    node = network.graph.nodes[("low", "1-1")]
    outline = Polygon([(v.lng, v.lat) for v in hover.volume.outline_polygon.vertices])
    assert outline.contains(Point(node["lon"], node["lat"])) and outline.area < 2 * math.pi * 25.5 ** 2 / 111_000 ** 2
    fp = b.footprint
    assert hover.time_start.value == rfc3339_outwards(START, b.departure_s + fp.exit[k][0], up=False)
    assert hover.time_end.value == rfc3339_outwards(START, b.departure_s + fp.entry[k + 1][1], up=True)
    for before, after in zip(details.volumes, details.volumes[1:]):       # no moment of the flight left out
        assert after.time_start.value.datetime <= before.time_end.value.datetime


def test_the_timed_geojson_shows_the_hover_at_its_node(hovering):
    plan, network = hovering
    b = plan.placements[1]
    features = [f for f in timed_geojson(plan, START)["features"]
                if f["properties"]["drone"] == "b" and f["properties"]["kind"] != "volume"]
    [hover] = [f for f in features if f["properties"]["kind"] == "hover"]
    node = network.graph.nodes[("low", "1-1")]
    assert hover["geometry"]["coordinates"] == [[node["lon"], node["lat"], 100.0]] * 2
    assert hover["properties"]["hover_s"] == HOVER_S and hover["properties"]["head"] == ["low", "1-1"]
    first, last = (datetime.fromisoformat(t.replace("Z", "+00:00")) for t in hover["properties"]["coordTimes"])
    assert (last - first).total_seconds() == pytest.approx(HOVER_S, abs=0.002)
    for before, after in zip(features, features[1:]):                    # one timeline, hover included
        assert before["properties"]["coordTimes"][-1] == after["properties"]["coordTimes"][0]
    assert len(features) == len(b.chosen.legs) + 1
