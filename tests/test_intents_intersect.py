"""Intents that F3548 accepts: no two exported volumes of a deconflicted plan intersect.

The oracle is tests/_intent_counter.py: the written JSON alone, intersected pairwise with shapely as
ASTM F3548-21 defines intersecting operational intents (outlines overlapping with positive area,
altitude ranges and time ranges overlapping), with no planner code. Checked on the demo's demand
(``zsp demand simulation-2 --flights 24 --window 3 --seed 1``) and a city one through ``zsp export``,
on drones climbing through a layer under its traffic, and on random grids (Hypothesis) with streets
and nodes closer than the horizontal minimum, layers exactly the vertical minimum apart, the city's
three layers, hovers and every α.
"""

from __future__ import annotations

import dataclasses
import json
import random
from datetime import datetime, timedelta, timezone

import pytest
from hypothesis import HealthCheck, given, settings
from shapely.geometry import LineString, Point

from _deconflict_fixtures import (climb_under_traffic, deconflicted_demand, durations_of, grid_data, grid_demands,
                                  grid_scenario, request)
from _intent_counter import Box, as_json, geojson_boxes, intent_boxes, intersecting_pairs, vertex_counts
from missions.heights import IntentHeights, egm2008
from missions.intents import operational_intents
from missions.timed_geojson import timed_geojson
from planner.airspace.geo import LocalProjection
from planner.airspace.legs import route_legs
from planner.deconflict import Candidate, DeconflictSettings, FlightRequest, Separation, deconflict
from planner.deconflict.resync import Resync
from zsp.cli import main
from zsp.scenario import load_scenario

START = datetime(2026, 12, 16, 17, 0, tzinfo=timezone.utc)
SEP = Separation(50.0, 30.0)
GROUND_M = 1880.0          # Aguascalientes: one ground height for every node


@pytest.fixture(scope="module")
def geoid():
    return egm2008()


def _flat(network, geoid) -> IntentHeights:
    return IntentHeights("home", {gid: GROUND_M for _, gid in network.graph}, geoid)


def _exported(tmp_path, spec: str, flights: int, window: int, seed: int, capsys) -> tuple[dict, dict, str]:
    """``zsp demand``, then ``zsp export --deconflict`` as intents and as GeoJSON, the ground flat."""
    demand = tmp_path / "demand.json"
    assert main(["demand", spec, "--flights", str(flights), "--window", str(window), "--seed", str(seed),
                 "--out", str(demand)]) == 0
    data = json.loads(demand.read_text())
    network = load_scenario(demand).network
    (tmp_path / "elevations.json").write_text(json.dumps({str(gid): GROUND_M for _, gid in network.graph}))
    data["network"]["elevations"] = "elevations.json"
    demand.write_text(json.dumps(data))
    capsys.readouterr()
    start = START.strftime("%Y-%m-%dT%H:%M:%SZ")
    main(["export", str(demand), "--deconflict", "--format", "intents", "--start", start, "--out", str(tmp_path / "i")])
    table = capsys.readouterr().out
    main(["export", str(demand), "--deconflict", "--format", "geojson", "--start", start, "--out", str(tmp_path / "g")])
    intents = {p.name.removesuffix(".intent.json"): json.loads(p.read_text()) for p in (tmp_path / "i").iterdir()
               if p.name.endswith(".intent.json")}
    return intents, json.loads((tmp_path / "g" / "fleet-times.geojson").read_text()), table


@pytest.mark.parametrize("spec, flights, window, seed", [("simulation-2", 24, 3, 1), ("city", 40, 3, 7)])
def test_the_exported_intents_of_a_bundled_demand_do_not_intersect(tmp_path, capsys, spec, flights, window, seed):
    intents, document, table = _exported(tmp_path, spec, flights, window, seed, capsys)
    assert len(intents) > flights / 2
    assert intersecting_pairs(intent_boxes(intents)) == set()
    assert intersecting_pairs(geojson_boxes(document)) == set()
    counts = vertex_counts(intents)
    assert all(intent["vertices"] == counts[drone] <= 10_000 for drone, intent in intents.items())
    assert f"{max(counts.values()):,} of 10,000" in table                 # the largest intent, reported


def _one_volume_per_leg(result) -> list[Box]:
    """What the export wrote before slicing: each leg's whole track, buffered by half the minimum, over its
    whole α-cut reservation (the altitudes do not matter on one layer)."""
    boxes = []
    for placement in result.placed:
        for k, leg in enumerate(placement.chosen.legs):
            projection = LocalProjection(*leg.track[0])
            xy = projection.to_xy(leg.track if len(leg.track) > 1 else leg.track * 2)
            shape = LineString(xy).buffer(SEP.horizontal_m / 2) if leg.horizontal_m else \
                LineString(xy).centroid.buffer(SEP.horizontal_m / 2)
            outline = type(shape)([(lon, lat) for lat, lon in projection.to_latlon(shape.exterior.coords)])
            begin, end = (START + timedelta(seconds=placement.departure_s + t) for t in
                          (placement.footprint.entry[k][0], placement.footprint.exit[k][1]))
            boxes.append(Box(placement.request.id, k, outline, 0.0, 1.0, begin, end))
    return boxes


def _follower_plan():
    """Two drones on one 440 m street, the second joining it where the first passes and held behind by
    the zones: the tightest following the plan allows."""
    network = grid_scenario(3, 4, (("low", 100.0),), spacing_deg=0.004).network

    def flight(name, path, t):
        legs = route_legs(network, [("low", n) for n in path])
        return FlightRequest(name, (Candidate(legs, durations_of(legs)),), float(t), float(t) + 600)
    requests = [flight("A", ["0-0", "0-1", "0-2", "0-3"], 0), flight("B", ["1-1", "0-1", "0-2", "1-2"], 0)]
    return network, deconflict(requests, network.layers, DeconflictSettings(SEP, 1.0))


def test_a_follower_at_the_plans_headway_is_apart_in_volumes_that_whole_legs_would_not_keep_apart(geoid):
    network, result = _follower_plan()
    assert len(result.placed) == 2
    intents = as_json(operational_intents(result, START, heights=_flat(network, geoid)).values())
    assert intersecting_pairs(intent_boxes(intents)) == set()
    assert intersecting_pairs(_one_volume_per_leg(result)) != set()       # the counter sees what slicing removes


def test_climbs_through_a_layer_under_its_traffic_are_apart_in_altitude_while_they_share_its_time(geoid):
    """Drones climbing to 250 m at 0-1 and 0-2 while one flies under them on the 100 m layer, placed to
    pass each node as soon as its climber is above 130 m: their volumes meet in outline and time, and
    stay apart in altitude (each vertical leg sliced in altitude with its own times)."""
    network, requests = climb_under_traffic(0.0, climbers=("0-1", "0-2"))
    result = deconflict(requests, network.layers, DeconflictSettings(SEP, 0.1))
    assert len(result.placed) == 3
    intents = as_json(operational_intents(result, START, heights=_flat(network, geoid)).values())
    boxes = intent_boxes(intents)
    assert intersecting_pairs(boxes) == set()
    assert intersecting_pairs(geojson_boxes(timed_geojson(result, START))) == set()
    through = [b for b in boxes if b.owner == "through"]
    for climber in ("climber-0-1", "climber-0-2"):
        shared = [(a, b) for a in through for b in boxes if b.owner == climber and a.start < b.end and b.start < a.end
                  and a.outline.relate_pattern(b.outline, "T********")]
        assert shared and all(a.high <= b.low for a, b in shared)               # below the climber, never beside


#: One layer; two exactly the vertical minimum apart (two levels); two closer (one level); the city's three,
#: whose flights climb through the lower ones.
LAYERS = [(("low", 100.0),), (("low", 100.0), ("high", 130.0)), (("low", 100.0), ("near", 120.0)),
          (("low", 100.0), ("mid", 175.0), ("high", 250.0))]
#: Grid spacings (degrees): 44 m (nodes and streets closer than the horizontal minimum) to 440 m.
SPACINGS = (0.0004, 0.0007, 0.002, 0.004)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(case=grid_demands(LAYERS, SPACINGS, max_flights=10))
def test_the_intents_of_a_random_deconflicted_demand_do_not_intersect(geoid, case):
    network, result = deconflicted_demand(case, SEP)
    intents = as_json(operational_intents(result, START, heights=_flat(network, geoid)).values())
    assert intersecting_pairs(intent_boxes(intents)) == set()
    assert intersecting_pairs(geojson_boxes(timed_geojson(result, START))) == set()
    assert all(count <= 10_000 for count in vertex_counts(intents).values())


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(case=grid_demands(LAYERS, SPACINGS, max_flights=10))
def test_the_intents_of_a_random_demand_with_syncs_do_not_intersect(geoid, case):
    """Time resynchronisation: a sync node is held by a circle from the arrival to the latest departure
    (missions.slices), the legs after it narrow again."""
    network, result = deconflicted_demand(case, SEP, Resync(spread_s=1.0))
    intents = as_json(operational_intents(result, START, heights=_flat(network, geoid)).values())
    assert intersecting_pairs(intent_boxes(intents)) == set()
    assert intersecting_pairs(geojson_boxes(timed_geojson(result, START))) == set()


def test_a_sync_node_is_held_from_the_arrival_to_the_latest_departure(geoid):
    """A synced flight's intent covers its hold: a volume around the sync node spanning the earliest
    arrival there to the latest departure (the sync's time plus its tolerance)."""
    network = grid_scenario(4, 4).network
    resync = Resync(spread_s=1.0)
    result = deconflict([request(network, "a", "0-0", "3-3", 0, k=1, resync=resync)], network.layers,
                        DeconflictSettings(SEP, 0.1, resync=resync))
    placement = result.placements[0]
    assert placement.syncs
    boxes = intent_boxes(as_json(operational_intents(result, START, heights=_flat(network, geoid)).values()))
    for k, until, leave in placement.syncs:
        node = placement.chosen.legs[k].head
        arrive = placement.departure_s + placement.footprint.exit[k][0]
        lat, lon = network.graph.nodes[node]["lat"], network.graph.nodes[node]["lon"]
        held = [b for b in boxes if b.outline.contains(Point(lon, lat))
                and b.start <= START + timedelta(seconds=arrive) and b.end >= START + timedelta(seconds=leave)]
        assert held, (k, until, leave)


def _sloped_crossings(tmp_path, layers) -> dict:
    """A 4 x 4 grid whose ground rises 20 m from row 0 to row 3, home-referenced, ``layers``; 16 drones
    from random homes, every other one on the second layer, all asking to leave in the first 2 minutes."""
    data = grid_data(4, 4, layers=layers)
    for node in data["network"]["nodes"]:
        node["elevation_m"] = 1880.0 + 20.0 * int(node["id"].split("-")[0]) / 3
    rng = random.Random(4)
    names = [f"{r}-{c}" for r in range(4) for c in range(4)]
    data["drones"] = [{"id": f"d{i}", "system_id": i + 1, "origin": o, "destination": d,
                       "layer": layers[i % 2][0], "departure_s": [rng.uniform(0, 120), 900]}
                      for i, (o, d) in enumerate(rng.sample(names, 2) for _ in range(16))]
    data["deconfliction"] = {"start_time": START.strftime("%Y-%m-%dT%H:%M:%SZ")}
    ground = {n["id"]: n["elevation_m"] for n in data["network"]["nodes"]}
    heights = [ground[d["origin"]] for d in data["drones"]]                 # the homes' ground
    path = tmp_path / "sloped.json"
    path.write_text(json.dumps(data))
    spread = load_scenario(path).deconfliction.settings.separation.height_spread_m
    assert spread == pytest.approx(max(h for h in heights) - min(h for h in heights))
    assert main(["export", str(path), "--deconflict", "--format", "intents", "--out", str(tmp_path / "i")]) in (0, 1)
    return {p.name.removesuffix(".intent.json"): json.loads(p.read_text()) for p in (tmp_path / "i").iterdir()
            if p.name.endswith(".intent.json")}


def test_home_referenced_intents_over_sloping_ground_do_not_intersect(tmp_path, capsys):
    """Layers 100 and 130 m above home at a 30 m minimum over ground that rises 20 m: a drone from the
    top of the slope on the 100 m layer flies 10 m below one from its foot on the 130 m layer. The plan
    must see the heights the intents write (W84, from each home's ground), not only those above home."""
    intents = _sloped_crossings(tmp_path, (("low", 100.0), ("high", 130.0)))
    assert len(intents) >= 8
    boxes = intent_boxes(intents)
    assert intersecting_pairs(boxes) == set()
    flat = [dataclasses.replace(b, low=0.0, high=1.0) for b in boxes]
    assert {frozenset((a[0], b[0])) for a, b in intersecting_pairs(flat)} & \
        {frozenset((f"d{i}", f"d{j}")) for i in range(0, 16, 2) for j in range(1, 16, 2)}   # layers share outline and time
