"""``QGC WPL 110`` files: exact text, exact round trips, pymavlink's loader as an independent reader,
liberal reading of Mission Planner's variants and clear errors for broken files."""

from __future__ import annotations

import dataclasses
import math
import re

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink import mavwp

from _mission_fixtures import SETTINGS, network_from_walk, random_routes
from missions.build import route_to_mission
from missions.errors import MissionFileError
from missions.items import Command, Flavour, Frame, Home, Mission, MissionItem
from missions.wpl import parse_wpl, read_wpl, wpl_text, write_wpl

WALK = [("airway", (250.0, 30.0), [(0.4, 5.0, 20.0)]), ("connector", 1), ("airway", (-30.0, -120.0), [])]


@pytest.fixture(params=list(Flavour), ids=lambda f: f.value)
def mission(request):
    network, route = network_from_walk(WALK)
    drone = type("Drone", (), {"id": "drone-1"})()
    return route_to_mission(network, route, flavour=request.param, settings=SETTINGS, drone=drone,
                            home_altitude_m=1880.5)


def without_what_wpl_cannot_hold(mission: Mission) -> Mission:
    return dataclasses.replace(mission, fence=(), fence_altitude=None, hover_speed=None)


def test_text_is_tab_separated_12_columns_home_first_7_decimals_lf(mission):
    text = wpl_text(mission)
    assert "\r" not in text and text.endswith("\n")
    lines = text.split("\n")[:-1]
    assert lines[0] == "QGC WPL 110"
    rows = [line.split("\t") for line in lines[1:]]
    assert all(len(row) == 12 for row in rows)
    assert [int(row[0]) for row in rows] == list(range(len(rows)))
    home = rows[0]
    assert home[2:4] == ["0", "16"] and home[10] == "1880.5"
    assert len(rows) == len(mission.real_items) + 1
    for row in rows:
        if int(row[2]) in (Frame.GLOBAL, Frame.GLOBAL_RELATIVE_ALT_INT):
            assert re.fullmatch(r"-?\d+\.\d{7}", row[8]) and re.fullmatch(r"-?\d+\.\d{7}", row[9])
    assert [row[1] for row in rows].count("1") == 1


def test_file_round_trip_is_exact_except_what_the_format_cannot_hold(mission, tmp_path):
    path = write_wpl(mission, tmp_path / "drone-1.waypoints")
    back = read_wpl(path, flavour=mission.flavour)
    assert back == without_what_wpl_cannot_hold(mission)
    assert back.cruise_speed == 8.5 and back.warnings == ()


def test_only_a_finite_positive_change_speed_is_the_cruise_speed():
    rows = ["0\t0\t0\t16\t0\t0\t0\t0\t21.0\t-102.0\t0\t1",
            "1\t1\t2\t178\t1\tinf\t-1\t0\t0\t0\t0\t1",
            "2\t0\t2\t178\t1\t7.5\t-1\t0\t0\t0\t0\t1"]
    assert parse_wpl("\n".join(["QGC WPL 110", *rows])).cruise_speed == 7.5
    assert parse_wpl("\n".join(["QGC WPL 110", *rows[:2]])).cruise_speed is None


def assert_pymavlink_sees(path, mission: Mission) -> None:
    """pymavlink's MAVWPLoader reads our rows as ours: row 0 home, then the items."""
    loader = mavwp.MAVWPLoader()
    assert loader.load(str(path)) == len(mission.real_items) + 1
    # Row 0 is home on every flavour; for ArduPilot it is the mission's own item 0.
    ours = list(mission.items) if mission.flavour.home_is_item0 else [None, *mission.items]
    for seq in range(loader.count()):
        theirs = loader.wp(seq)
        assert theirs.seq == seq
        if ours[seq] is None:
            home = mission.home
            assert (theirs.frame, theirs.command) == (Frame.GLOBAL, Command.NAV_WAYPOINT)
            assert (round(theirs.x * 1e7), round(theirs.y * 1e7), theirs.z) == (
                round(home.lat * 1e7), round(home.lon * 1e7), home.alt)
            continue
        item = ours[seq]
        assert (theirs.frame, theirs.command, theirs.current, theirs.autocontinue) == (
            item.frame, item.command, item.current, item.autocontinue)
        for name in ("param1", "param2", "param3", "param4", "z"):
            a, b = getattr(theirs, name), getattr(item, name)
            assert a == b or (math.isnan(a) and math.isnan(b)), name
        scale = 1e7 if item.is_global else 1
        assert (round(theirs.x * scale), round(theirs.y * scale)) == (item.x, item.y)


def test_pymavlink_loader_sees_the_same_items(mission, tmp_path):
    assert_pymavlink_sees(write_wpl(mission, tmp_path / "drone-1.waypoints"), mission)


@settings(max_examples=30, deadline=None)
@given(random_routes(), st.sampled_from(list(Flavour)), st.sampled_from(["land", "rtl"]))
def test_pymavlink_loader_sees_random_missions(tmp_path_factory, network_route, flavour, end):
    network, route = network_route
    mission = route_to_mission(network, route, flavour=flavour, settings=SETTINGS, end=end)
    assert_pymavlink_sees(write_wpl(mission, tmp_path_factory.mktemp("wpl") / "m.waypoints"), mission)


@settings(max_examples=40, deadline=None)
@given(random_routes(), st.sampled_from(list(Flavour)), st.sampled_from(["land", "rtl"]),
       st.floats(-500, 9000, allow_nan=False))
def test_random_missions_survive_the_file(network_route, flavour, end, home_altitude):
    network, route = network_route
    mission = route_to_mission(network, route, flavour=flavour, settings=SETTINGS, end=end,
                               home_altitude_m=home_altitude)
    back = parse_wpl(wpl_text(mission), flavour=flavour)
    assert back == without_what_wpl_cannot_hold(mission)
    assert sum(item.current for item in back.items) == 1


@settings(max_examples=100, deadline=None)
@given(st.lists(st.tuples(st.integers(-900_000_000, 900_000_000), st.integers(-1_800_000_000, 1_800_000_000),
                          st.floats(allow_nan=True, allow_infinity=False, width=32)), min_size=1, max_size=5))
def test_any_position_and_parameter_is_exact_to_1e7(points):
    items = [MissionItem(seq=0, frame=Frame.GLOBAL_RELATIVE_ALT_INT, command=Command.NAV_WAYPOINT,
                         param1=value, param4=value, x=x, y=y, z=value) for x, y, value in points]
    mission = Mission.assemble(items, home=Home(points[0][0] / 1e7, points[0][1] / 1e7, 0.0),
                               flavour=Flavour.PX4)
    assert parse_wpl(wpl_text(mission), flavour=Flavour.PX4) == mission


# ---------------------------------------------------------------------------------- liberal reading

MISSION_PLANNER = (
    "QGC WPL 110\r\n"
    "0 1 0 16 0.000000 0.000000 0.000000 0.000000 -35.3632621 149.1652374 584.090000 1\r\n"
    "# a comment line\r\n"
    "\r\n"
    "1  0  3  22  0.000000 0.000000 0.000000 0.000000 -35.3632621 149.1652374 20.000000 1\r\n"
    "2\t0\t3\t16\t0.000000\t0.000000\t0.000000\t0.000000\t-35.3628502\t149.1650391\t20.000000\t1\r\n"
    "3\t0\t0\t177\t1.000000\t2.000000\t0.000000\t0.000000\t0.000000\t0.000000\t0.000000\t1\r\n"
    "4\t0\t3\t21\t0.000000\t0.000000\t0.000000\t0.000000\t-35.3632621\t149.1652374\t0.000000\t1\r\n"
)


def test_mission_planner_style_files_read_with_crlf_spaces_and_comments():
    mission = parse_wpl(MISSION_PLANNER, source="mp.waypoints")
    assert mission.home == Home(-35.3632621, 149.1652374, 584.09)
    assert [item.command for item in mission.items] == [16, 22, 16, 177, 21]
    assert [item.current for item in mission.items] == [0, 1, 0, 0, 0]  # the first real item
    assert mission.items[1].frame == Frame.GLOBAL_RELATIVE_ALT and mission.items[1].x == -353632621
    assert mission.items[3].param1 == 1.0 and mission.items[3].x == 0  # DO_JUMP, frame 0, no position
    assert mission.warnings == ()
    px4 = parse_wpl(MISSION_PLANNER.replace("\r\n", "\r"), flavour=Flavour.PX4)
    assert [item.command for item in px4.items] == [22, 16, 177, 21]


def test_unknown_commands_are_kept_raw_with_a_warning_and_seq_gaps_renumbered():
    text = MISSION_PLANNER.replace("3\t0\t0\t177", "7\t0\t0\t31999")
    mission = parse_wpl(text, source="mp.waypoints")
    assert mission.items[3].command == 31999 and mission.items[3].seq == 3
    assert any("mp.waypoints:7: command 31999" in w for w in mission.warnings)
    assert any("mp.waypoints:7: seq 7 where 3 was expected" in w for w in mission.warnings)


# ---------------------------------------------------------------------------------------- bad files

GOOD_ROW = "1\t0\t3\t16\t0\t0\t0\t0\t-35.3628502\t149.1650391\t20\t1"
HOME_ROW = "0\t1\t0\t16\t0\t0\t0\t0\t-35.3632621\t149.1652374\t584.09\t1"


@pytest.mark.parametrize("text, message", [
    ("", r"bad.txt:1: unknown header ''"),
    ("QGC WPL 120\n" + HOME_ROW, r"bad.txt:1: unknown header 'QGC WPL 120'; expected 'QGC WPL 110'"),
    ("QGC WPL 110\n", r"bad.txt: has no home row"),
    ("QGC WPL 110\n" + HOME_ROW + "\n1\t0\t3\t16\t0\t0\t0\t0\t1\t2\t3", r"bad.txt:3: expected 12 columns, got 11"),
    ("QGC WPL 110\n" + HOME_ROW + "\n" + GOOD_ROW + "\t5", r"bad.txt:3: expected 12 columns, got 13"),
    ("QGC WPL 110\n" + HOME_ROW + "\n" + GOOD_ROW.replace("\t16\t", "\tx\t"), r"bad.txt:3: column 4 \(command\): 'x'"),
    ("QGC WPL 110\n" + HOME_ROW + "\n" + GOOD_ROW.replace("\t20\t", "\t2O\t"),
     r"bad.txt:3: column 11 \(z\): '2O' is not a number"),
    ("QGC WPL 110\n" + HOME_ROW + "\n" + GOOD_ROW.replace("-35.3628502", "-95.0"),
     r"bad.txt:3: column 9 \(x\): -95.0 is not a valid latitude"),
    ("QGC WPL 110\n" + HOME_ROW + "\n" + GOOD_ROW.replace("149.1650391", "inf"),
     r"bad.txt:3: column 10 \(y\): inf is not a valid longitude"),
    ("QGC WPL 110\n" + HOME_ROW + "\n" + GOOD_ROW.replace("1\t0\t3", "1\t2\t3", 1),
     r"bad.txt:3: column 2 \(current\): 2 is not in 0..1"),
    ("QGC WPL 110\n" + HOME_ROW + "\n1\t0\t2\t178\t1\t2\t0\t0\t0.5\t0\t0\t1",
     r"bad.txt:3: column 9 \(x\): frame 2 carries an int32, got 0.5"),
    ("QGC WPL 110\n0\t1\t2\t16\t0\t0\t0\t0\t0\t0\t0\t1", r"bad.txt:2: row 0 is home and needs a global frame"),
    ("QGC WPL 110\n" + HOME_ROW.replace("584.09", "nan"), r"bad.txt:2: column 11 \(z\): home altitude nan"),
])
def test_broken_files_name_the_line_and_column(text, message):
    with pytest.raises(MissionFileError, match=f"^{message}"):
        parse_wpl(text, source="bad.txt")


def test_not_utf8(tmp_path):
    (tmp_path / "m.waypoints").write_bytes(b"QGC WPL 110\n\xff\n")
    with pytest.raises(MissionFileError, match=r"m.waypoints: not UTF-8 text"):
        read_wpl(tmp_path / "m.waypoints")


@settings(max_examples=300, deadline=None)
@given(st.lists(st.lists(st.sampled_from(["0", "1", "3", "16", "-1", "1e9", "nan", "inf", "x", "", "65536",
                                          "21.5", "-102.25", "2147483648"]), min_size=10, max_size=13),
                max_size=4),
       st.sampled_from(["\t", " ", "  "]))
def test_fuzzed_rows_raise_only_our_error(rows, separator):
    text = "QGC WPL 110\n" + "\n".join(separator.join(row) for row in rows)
    try:
        parse_wpl(text)
    except MissionFileError:
        pass
