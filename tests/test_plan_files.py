"""QGC ``.plan`` files: the document QGC and MAVSDK expect, exact round trips, liberal and strict reading."""

from __future__ import annotations

import copy
import dataclasses
import json
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from _mission_fixtures import SETTINGS, network_from_walk, random_routes
from missions.build import route_to_mission
from missions.errors import MissionFileError, MissionValueError
from missions.items import Command, Flavour, Frame, Home, Mission, MissionItem, MissionType
from missions.qgc_plan import parse_plan, plan_document, read_qgc_plan, write_qgc_plan

WALK = [("airway", (250.0, 30.0), [(0.4, 5.0, 20.0)]), ("connector", 1), ("airway", (0.0, -120.0), [])]


@pytest.fixture(params=list(Flavour), ids=lambda f: f.value)
def mission(request):
    network, route = network_from_walk(WALK)
    drone = type("Drone", (), {"id": "drone-1"})()
    return route_to_mission(network, route, flavour=request.param, settings=SETTINGS, drone=drone,
                            home_altitude_m=1880.5, fence_altitude_margin_m=5.0)


def test_document_has_the_versions_and_fields_qgc_and_mavsdk_require(mission):
    document = plan_document(mission)
    assert (document["fileType"], document["version"], document["groundStation"]) == ("Plan", 1, "zsp-gateway")
    body = document["mission"]
    assert (body["version"], body["vehicleType"]) == (2, 2)
    assert body["firmwareType"] == {Flavour.ARDUPILOT: 3, Flavour.PX4: 12, Flavour.GENERIC: 0}[mission.flavour]
    assert (body["cruiseSpeed"], body["hoverSpeed"]) == (8.5, 4.0)
    assert body["plannedHomePosition"] == [mission.home.lat, mission.home.lon, 1880.5]
    assert document["geoFence"]["version"] == 2 and document["rallyPoints"] == {"version": 2, "points": []}
    # Home is only in plannedHomePosition: the first item is the takeoff on every flavour.
    items = body["items"]
    assert items[0]["command"] == Command.NAV_TAKEOFF
    assert len(items) == len(mission.real_items)
    assert [item["doJumpId"] for item in items] == list(range(1, len(items) + 1))
    for entry, item in zip(items, mission.real_items):
        assert entry["type"] == "SimpleItem" and entry["autoContinue"] is True
        assert len(entry["params"]) == 7
        if item.frame == Frame.GLOBAL_RELATIVE_ALT_INT:
            assert entry["params"][4:] == [item.x / 1e7, item.y / 1e7, item.z]
            assert (entry["AltitudeMode"], entry["Altitude"], entry["AMSLAltAboveTerrain"]) == (1, item.z, None)
        else:
            assert entry["params"][4:6] == [0, 0] and "AltitudeMode" not in entry
    waypoint = next(entry for entry in items if entry["command"] == Command.NAV_WAYPOINT)
    assert waypoint["params"][3] is None  # NaN yaw, written as QGC writes it
    polygons = document["geoFence"]["polygons"]
    assert len(polygons) == 1 and polygons[0]["inclusion"] is True
    assert len(polygons[0]["polygon"]) == len(mission.fence)
    assert document["geoFence"]["zspAltitudeBounds"] == [25.0, 65.5]


def test_file_round_trip_is_exact(mission, tmp_path):
    path = write_qgc_plan(mission, tmp_path / "drone-1.plan")
    text = path.read_text()
    assert text.endswith("}\n") and "NaN" not in text
    back = read_qgc_plan(path)
    assert back == mission and back.warnings == ()


@settings(max_examples=40, deadline=None)
@given(random_routes(), st.sampled_from(list(Flavour)), st.sampled_from(["land", "rtl"]),
       st.one_of(st.none(), st.floats(0.5, 20.0)))
def test_random_missions_survive_the_file(network_route, flavour, end, margin):
    network, route = network_route
    mission = route_to_mission(network, route, flavour=flavour, settings=SETTINGS, end=end,
                               fence_altitude_margin_m=margin)
    back = parse_plan(json.loads(json.dumps(plan_document(mission))), flavour=None)
    assert back == mission
    assert sum(item.current for item in back.items) == 1
    for ours, theirs in zip(mission.items, back.items):
        assert abs(ours.lat - theirs.lat) < 1e-7 / 2 and abs(ours.lon - theirs.lon) < 1e-7 / 2


def test_rally_points_and_circles_round_trip(tmp_path):
    home = Home(21.88, -102.29, 1880.0)
    takeoff = MissionItem(seq=0, frame=Frame.GLOBAL_RELATIVE_ALT_INT, command=Command.NAV_TAKEOFF, current=1,
                          x=218800000, y=-1022900000, z=20.0)
    rally = MissionItem(seq=0, frame=Frame.GLOBAL_RELATIVE_ALT, command=Command.NAV_RALLY_POINT, autocontinue=0,
                        x=218810000, y=-1022910000, z=35.0, mission_type=MissionType.RALLY)
    circle = MissionItem(seq=0, frame=Frame.GLOBAL, command=Command.NAV_FENCE_CIRCLE_EXCLUSION, autocontinue=0,
                         param1=40.0, x=218805000, y=-1022905000, mission_type=MissionType.FENCE)
    mission = Mission(items=(takeoff,), home=home, flavour=Flavour.PX4, rally=(rally,), fence=(circle,),
                      name="m")
    assert read_qgc_plan(write_qgc_plan(mission, tmp_path / "m.plan")) == mission


# ---------------------------------------------------------------------------------- liberal reading

def qgc_style_plan(firmware=12):
    """A plan laid out as QGroundControl saves one: takeoff, two waypoints, RTL, an inclusion polygon."""
    def simple(jump, command, frame, params):
        item = {"type": "SimpleItem", "command": command, "frame": frame, "params": params,
                "autoContinue": True, "doJumpId": jump}
        if frame == 3:
            item.update({"AMSLAltAboveTerrain": None, "Altitude": params[6], "AltitudeMode": 1})
        return item

    return {
        "fileType": "Plan", "version": 1, "groundStation": "QGroundControl",
        "mission": {
            "version": 2, "firmwareType": firmware, "vehicleType": 2, "cruiseSpeed": 15, "hoverSpeed": 5,
            "globalPlanAltitudeMode": 1, "plannedHomePosition": [47.3977419, 8.545594, 487.989],
            "items": [
                simple(1, 22, 3, [15, 0, 0, None, 47.3985099, 8.5451002, 50]),
                simple(2, 16, 3, [0, 0, 0, None, 47.3990001, 8.5460003, 50]),
                simple(3, 16, 3, [0, 0, 0, None, 47.3979995, 8.5470004, 50]),
                simple(4, 20, 2, [0, 0, 0, 0, 0, 0, 0]),
            ],
        },
        "geoFence": {"version": 2, "circles": [], "polygons": [
            {"inclusion": True, "version": 1,
             "polygon": [[47.398, 8.543], [47.3998, 8.550], [47.3964, 8.545], [47.3956, 8.539]]}]},
        "rallyPoints": {"version": 2, "points": [[47.3976, 8.5509, 50]]},
    }


def test_a_qgc_style_plan_reads_as_qgc_means_it():
    mission = parse_plan(qgc_style_plan(firmware=3))
    assert mission.flavour is Flavour.ARDUPILOT
    assert mission.home == Home(47.3977419, 8.545594, 487.989)
    home, takeoff = mission.items[0], mission.items[1]
    assert (home.frame, home.command, home.x, home.y, home.z) == (0, 16, 473977419, 85455940, 487.989)
    assert (takeoff.command, takeoff.frame, takeoff.current, takeoff.param1, takeoff.x) == (22, 3, 1, 15.0, 473985099)
    assert math.isnan(takeoff.param4)
    assert mission.items[-1].command == Command.NAV_RETURN_TO_LAUNCH
    assert [item.command for item in mission.fence] == [5001] * 4
    assert mission.rally[0].command == Command.NAV_RALLY_POINT and mission.rally[0].z == 50.0
    assert (mission.cruise_speed, mission.hover_speed) == (15.0, 5.0)


def test_rally_v3_missing_sections_complex_items_and_unknown_commands_are_read_with_warnings():
    document = qgc_style_plan()
    document["rallyPoints"] = {"version": 3, "points": [{"coordinate": [47.3976, 8.5509, 510.5], "frame": 0}]}
    survey = {"type": "ComplexItem", "complexItemType": "survey", "version": 5,
              "TransectStyleComplexItem": {"Items": [
                  {"type": "SimpleItem", "command": 16, "frame": 3, "autoContinue": True,
                   "params": [0, 0, 0, None, 47.3981, 8.5452, 50]}]}}
    document["mission"]["items"][2:2] = [survey, {
        "type": "SimpleItem", "command": 31999, "frame": 2, "params": [1, 2, 3, 4, 0, 0, 0], "autoContinue": True}]
    mission = parse_plan(document, source="qgc.plan")
    assert mission.rally[0].frame == Frame.GLOBAL and mission.rally[0].z == 510.5
    assert [item.command for item in mission.items] == [22, 16, 16, 31999, 16, 20]
    assert any("ComplexItem 'survey' kept as its 1 raw items" in w for w in mission.warnings)
    assert any("qgc.plan: mission.items[3]: command 31999" in w for w in mission.warnings)
    del document["geoFence"], document["rallyPoints"]
    bare = parse_plan(document)
    assert bare.fence == () and bare.rally == ()
    assert {w.split(": ")[1] for w in bare.warnings} >= {"geoFence", "rallyPoints"}


def test_the_flavour_can_be_forced():
    assert parse_plan(qgc_style_plan(firmware=12), flavour=Flavour.ARDUPILOT).items[0].command == 16
    assert parse_plan(qgc_style_plan(firmware=12)).items[0].command == 22


# ---------------------------------------------------------------------------------------- bad files

def broken(change):
    document = copy.deepcopy(qgc_style_plan())
    change(document)
    return document


BAD_DOCUMENTS = [
    (lambda d: d.update(fileType="Mission"), 'fileType: expected "Plan", got "Mission"'),
    (lambda d: d.pop("fileType"), "fileType: missing"),
    (lambda d: d.update(version=2), "version: version 2 is not supported"),
    (lambda d: d.pop("mission"), "mission: missing"),
    (lambda d: d.update(mission=[]), "mission: expected an object, got \\[\\]"),
    (lambda d: d["mission"].update(version=1), "mission.version: version 1 is not supported"),
    (lambda d: d["geoFence"].update(version=1), "geoFence.version: version 1 is not supported"),
    (lambda d: d["rallyPoints"].update(version=4), "rallyPoints.version: version 4 is not supported"),
    (lambda d: d["mission"].pop("items"), "mission.items: missing"),
    (lambda d: d["mission"].pop("plannedHomePosition"), "mission.plannedHomePosition: missing"),
    (lambda d: d["mission"].update(plannedHomePosition=[47.0, 8.0]), r"plannedHomePosition: expected \[latitude"),
    (lambda d: d["mission"].update(plannedHomePosition=[97.0, 8.0, 0]), r"plannedHomePosition\[0\]: latitude"),
    (lambda d: d["mission"].update(firmwareType="px4"), 'mission.firmwareType: expected an integer, got "px4"'),
    (lambda d: d["mission"].update(cruiseSpeed=-3), "mission.cruiseSpeed: must be above 0"),
    (lambda d: d["mission"]["items"][1].update(type="Waypoint"), r"mission.items\[1\].type: expected"),
    (lambda d: d["mission"]["items"][1].pop("command"), r"mission.items\[1\].command: missing"),
    (lambda d: d["mission"]["items"][1].update(command=70000), r"mission.items\[1\].command: is not in 0..65535"),
    (lambda d: d["mission"]["items"][1]["params"].pop(), r"mission.items\[1\].params: expected 7 values, got 6"),
    (lambda d: d["mission"]["items"][1]["params"].__setitem__(0, "x"),
     r'mission.items\[1\].params\[0\]: expected a number or null, got "x"'),
    (lambda d: d["mission"]["items"][1]["params"].__setitem__(5, 200.0),
     r"mission.items\[1\].params\[5\]: longitude is not in"),
    (lambda d: d["mission"]["items"][3]["params"].__setitem__(4, 0.5), r"mission.items\[3\].params\[4\]: frame 2 carries an int32"),
    (lambda d: d["mission"]["items"][1].update(autoContinue=1), r"autoContinue: expected true or false, got 1"),
    (lambda d: d["mission"]["items"].append({"type": "ComplexItem", "complexItemType": "CorridorScan"}),
     r"mission.items\[4\]: ComplexItem 'CorridorScan' has no TransectStyleComplexItem"),
    (lambda d: d["geoFence"]["polygons"][0]["polygon"].__setitem__(slice(2, None), []),
     r"geoFence.polygons\[0\].polygon: needs at least 3 vertices"),
    (lambda d: d["geoFence"]["polygons"][0]["polygon"][1].append(5),
     r"geoFence.polygons\[0\].polygon\[1\]: expected \[latitude, longitude\]"),
    (lambda d: d["rallyPoints"]["points"][0].__setitem__(1, None), r"rallyPoints.points\[0\]\[1\]: expected a number"),
    (lambda d: d["rallyPoints"]["points"][0].__setitem__(2, math.inf),
     r"rallyPoints.points\[0\]\[2\]: expected a finite number, got Infinity"),
    (lambda d: d["mission"].update(cruiseSpeed=math.inf), r"mission.cruiseSpeed: expected a finite number, got Infinity"),
    (lambda d: d["mission"]["plannedHomePosition"].__setitem__(2, math.nan),
     r"mission.plannedHomePosition\[2\]: expected a finite number, got NaN"),
    (lambda d: d["mission"]["items"][1]["params"].__setitem__(6, -math.inf),
     r"mission.items\[1\].params\[6\]: expected a finite number, got -Infinity"),
]


@pytest.mark.parametrize("change, message", BAD_DOCUMENTS)
def test_bad_documents_name_the_file_and_field(change, message):
    with pytest.raises(MissionFileError, match=f"^bad.plan: (.*){message}"):
        parse_plan(broken(change), source="bad.plan")


def test_not_json_not_utf8_and_not_an_object(tmp_path):
    (tmp_path / "a.plan").write_text('{"fileType": "Plan",\n  "version": }')
    with pytest.raises(MissionFileError, match=r"a.plan:2:14: not JSON: Expecting value"):
        read_qgc_plan(tmp_path / "a.plan")
    (tmp_path / "b.plan").write_bytes(b'{"fileType": "\xff"}')
    with pytest.raises(MissionFileError, match=r"b.plan: not UTF-8 text"):
        read_qgc_plan(tmp_path / "b.plan")
    (tmp_path / "c.plan").write_text("[1, 2]")
    with pytest.raises(MissionFileError, match=r"c.plan: \(top level\): expected an object, got \[1, 2\]"):
        read_qgc_plan(tmp_path / "c.plan")
    with pytest.raises(FileNotFoundError):
        read_qgc_plan(tmp_path / "missing.plan")


def test_writing_refuses_what_the_format_cannot_hold(tmp_path):
    home = Home(21.88, -102.29)
    takeoff = MissionItem(seq=0, frame=6, command=22, current=1, param1=math.inf, x=1, y=1, z=10.0)
    with pytest.raises(MissionFileError, match="param1: inf cannot be written"):
        write_qgc_plan(Mission(items=(takeoff,), home=home), tmp_path / "x.plan")
    ok = dataclasses.replace(takeoff, param1=0.0)
    rally = MissionItem(seq=0, frame=0, command=5100, mission_type=MissionType.RALLY)
    with pytest.raises(MissionFileError, match="rally item 0: only rally points relative to home"):
        write_qgc_plan(Mission(items=(ok,), home=home, rally=(rally,)), tmp_path / "x.plan")
    assert not (tmp_path / "x.plan").exists()
    for altitude in (math.nan, math.inf):
        high = dataclasses.replace(rally, frame=Frame.GLOBAL_RELATIVE_ALT, z=altitude)
        with pytest.raises(MissionFileError, match=f"rally item 0: altitude {altitude!r} cannot be written"):
            write_qgc_plan(Mission(items=(ok,), home=home, rally=(high,)), tmp_path / "x.plan")
        assert not (tmp_path / "x.plan").exists()


@settings(max_examples=150, deadline=None)
@given(st.recursive(st.none() | st.booleans() | st.integers() | st.floats(allow_nan=False) | st.text(max_size=5),
                    lambda children: st.lists(children, max_size=4)
                    | st.dictionaries(st.sampled_from(["fileType", "version", "mission", "items", "params",
                                                       "geoFence", "rallyPoints", "type", "command"]),
                                      children, max_size=5), max_leaves=20))
def test_fuzzed_documents_raise_only_our_error(document):
    try:
        parse_plan(document)
    except MissionFileError:
        pass


@settings(max_examples=150, deadline=None)
@given(st.data())
def test_fuzzed_plan_fields_raise_only_our_error(data):
    document = qgc_style_plan()
    paths = [("mission", "items", 1, "params", 4), ("mission", "items", 2, "frame"), ("mission", "cruiseSpeed"),
             ("geoFence", "polygons", 0, "polygon", 0), ("rallyPoints", "points", 0), ("mission", "items", 0)]
    *parents, key = data.draw(st.sampled_from(paths))
    target = document
    for part in parents:
        target = target[part]
    target[key] = data.draw(st.none() | st.booleans() | st.integers(-2**40, 2**40) | st.floats() | st.text(max_size=3)
                            | st.lists(st.floats(), max_size=8))
    try:
        parse_plan(json.loads(json.dumps(document)))
    except MissionFileError:
        pass


def test_an_empty_mission_keeps_one_current_item():
    document = qgc_style_plan(firmware=3)
    document["mission"]["items"] = []
    ardupilot = parse_plan(document)
    assert [(item.command, item.current) for item in ardupilot.items] == [(Command.NAV_WAYPOINT, 1)]
    assert parse_plan(document, flavour=Flavour.PX4).items == ()


@pytest.mark.parametrize("field", ["cruise_speed", "hover_speed"])
@pytest.mark.parametrize("speed", [math.inf, math.nan, 0.0, -2.0, True, "8"])
def test_a_mission_refuses_a_speed_no_plan_file_can_hold(field, speed):
    with pytest.raises(MissionValueError, match=f"mission {field}: .* is not a positive number of m/s"):
        Mission(items=(), home=Home(21.0, -102.0), **{field: speed})
    assert getattr(Mission(items=(), home=Home(21.0, -102.0), **{field: 7}), field) == 7


@pytest.mark.parametrize("bounds", [("a", 3.0), (1.0,), (5.0, 5.0), (0.0, math.inf), [0.0, 10.0], (True, 10.0)])
def test_a_mission_refuses_fence_altitudes_that_are_not_a_floor_below_a_ceiling(bounds):
    with pytest.raises(MissionValueError, match="mission fence_altitude: .* is not a floor below a ceiling"):
        Mission(items=(), home=Home(21.0, -102.0), fence_altitude=bounds)
    assert Mission(items=(), home=Home(21.0, -102.0), fence_altitude=(0, 10.5)).fence_altitude == (0, 10.5)
