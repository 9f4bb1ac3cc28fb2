"""MAVSDK's own importers read our files and see the same items, under a PX4 and an ArduPilot system.

``MissionRaw.import_qgroundcontrol_mission`` and ``import_mission_planner_mission`` decide the home
item by the connected system's autopilot, so each test runs against a system made on the spot: a
pymavlink socket on 127.0.0.1 answers MAVSDK's heartbeats with ``HEARTBEAT``\\s of the wanted
autopilot from a thread the fixture stops.

What MAVSDK's readers do differently, and the tests state explicitly:

- its ArduPilot home item from a ``.plan`` is ``MAV_FRAME_GLOBAL_INT``; ours (and ArduPilot's) is
  ``MAV_FRAME_GLOBAL`` -- both AMSL;
- its fence items mark the first one ``current``, which means nothing for a fence (its uploader
  checks ``current`` only for missions);
- its WPL reader keeps row 0 (home) as an item for PX4, and for ArduPilot puts a copy of row 0
  in front of it; it marks item 0 current.
"""

from __future__ import annotations

import dataclasses
import json
import math
import socket
import threading
import time

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from _mission_fixtures import SETTINGS, network_from_walk, random_routes
from missions.build import route_to_mission
from missions.fence import FenceCircle, fence_items
from missions.items import Command, Flavour, Frame, MissionItem, MissionType
from missions.qgc_plan import plan_document, write_qgc_plan
from missions.wpl import wpl_text, write_wpl

import mavsdk  # noqa: E402 - a test extra: missing, these tests fail rather than skip
from mavsdk.plugins.mission_raw import MissionRaw  # noqa: E402

pytestmark = pytest.mark.mavsdk

WALK = [("airway", (250.0, 30.0), [(0.4, 5.0, 20.0)]), ("connector", 1), ("airway", (-30.0, -120.0), []),
        ("connector", 2), ("airway", (80.0, 10.0), [(0.5, 30.0, 0.0)])]
AUTOPILOTS = {Flavour.ARDUPILOT: (3, mavsdk.Autopilot.ARDUPILOT), Flavour.PX4: (12, mavsdk.Autopilot.PX4)}
DEADLINE_S = 10.0


class HeartbeatAutopilot:
    """A vehicle that only sends heartbeats: enough for MAVSDK to know it and its autopilot."""

    def __init__(self, mav_autopilot: int) -> None:
        from pymavlink.dialects.v20 import common

        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.05)
        self.port = self.sock.getsockname()[1]
        self.mav = common.MAVLink(None, srcSystem=1, srcComponent=1)
        self.heartbeat = self.mav.heartbeat_encode(common.MAV_TYPE_QUADROTOR, mav_autopilot, 0, 0,
                                                   common.MAV_STATE_STANDBY)
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._run, name="heartbeat-autopilot", daemon=True)

    def _run(self) -> None:
        peer = None
        while not self.stop.is_set():
            try:
                _, peer = self.sock.recvfrom(4096)
            except socket.timeout:
                pass
            if peer is not None:
                self.sock.sendto(self.heartbeat.pack(self.mav), peer)

    def close(self) -> None:
        self.stop.set()
        self.thread.join(timeout=DEADLINE_S)
        self.sock.close()


@pytest.fixture(scope="module", params=list(AUTOPILOTS), ids=lambda f: f.value)
def system(request):
    """``(flavour, MissionRaw)`` of a MAVSDK ground station connected to a heartbeat-only autopilot."""
    flavour = request.param
    mav_autopilot, expected = AUTOPILOTS[flavour]
    vehicle = HeartbeatAutopilot(mav_autopilot)
    vehicle.thread.start()
    instance = mavsdk.Mavsdk(mavsdk.Configuration.create_manual(245, 190, True))
    try:
        assert instance.add_any_connection(f"udpout://127.0.0.1:{vehicle.port}") == mavsdk.ConnectionResult.SUCCESS
        found = instance.first_autopilot(DEADLINE_S)
        assert found is not None, "MAVSDK did not discover the heartbeat autopilot"
        deadline = time.monotonic() + DEADLINE_S
        while found.autopilot_type() != expected and time.monotonic() < deadline:
            time.sleep(0.01)
        assert found.autopilot_type() == expected
        yield flavour, MissionRaw(found)
    finally:
        instance.destroy()
        vehicle.close()
    assert not vehicle.thread.is_alive()


@pytest.fixture
def mission(system):
    flavour, _ = system
    network, route = network_from_walk(WALK)
    drone = type("Drone", (), {"id": "drone-1"})()
    return route_to_mission(network, route, flavour=flavour, settings=SETTINGS, drone=drone, home_altitude_m=1880.5)


def assert_same(theirs, ours: MissionItem, *, ignore=()) -> None:
    """MAVSDK's item equals ours field by field; parameters as the float32 MAVLink carries."""
    for name in ("seq", "frame", "command", "current", "autocontinue", "x", "y", "mission_type"):
        if name not in ignore:
            assert getattr(theirs, name) == int(getattr(ours, name)), (name, theirs, ours)
    for name in ("param1", "param2", "param3", "param4", "z"):
        a, b = getattr(theirs, name), np.float32(getattr(ours, name))
        assert a == b or (math.isnan(a) and math.isnan(b)), (name, theirs, ours)


def assert_plan_import(data, mission) -> None:
    """MAVSDK's import of our ``.plan`` holds our mission, fence and rally items."""
    theirs = list(data.mission_items)
    assert len(theirs) == len(mission.items)
    for index, (their_item, our_item) in enumerate(zip(theirs, mission.items)):
        if mission.flavour.home_is_item0 and index == 0:
            assert (their_item.frame, our_item.frame) == (Frame.GLOBAL_INT, Frame.GLOBAL)  # both AMSL
            assert_same(their_item, our_item, ignore=("frame",))
        else:
            assert_same(their_item, our_item)
    for kind, our_items in (("geofence_items", mission.fence), ("rally_items", mission.rally)):
        their_items = list(getattr(data, kind))
        assert len(their_items) == len(our_items)
        for their_item, our_item in zip(their_items, our_items):
            assert_same(their_item, our_item, ignore=("current",))


def assert_wpl_import(data, mission) -> None:
    """MAVSDK's import of our WPL holds our rows (see the module docstring for where row 0 goes)."""
    flavour = mission.flavour
    theirs = list(data.mission_items)
    home_row = 1 if flavour.home_is_item0 else 0  # where our row 0 lands in MAVSDK's list
    rows = theirs[home_row:]
    ours = list(mission.items) if flavour.home_is_item0 else [None, *mission.items]
    assert len(rows) == len(ours)
    home = (round(mission.home.lat * 1e7), round(mission.home.lon * 1e7), np.float32(mission.home.alt))
    if flavour.home_is_item0:  # ArduPilot: MAVSDK's own home item, a copy of our row 0
        assert (theirs[0].frame, theirs[0].command, (theirs[0].x, theirs[0].y, theirs[0].z)) == (
            Frame.GLOBAL_INT, 16, home)
    for offset, (their_item, our_item) in enumerate(zip(rows, ours)):
        if our_item is None:  # PX4: our home row, read by MAVSDK as an item
            assert (their_item.frame, their_item.command) == (Frame.GLOBAL, 16)
            assert (their_item.x, their_item.y, their_item.z) == home
            continue
        assert their_item.seq == offset + home_row
        assert_same(their_item, our_item, ignore=("seq", "current"))
    assert [item.current for item in theirs].count(1) == 1 and theirs[0].current == 1
    assert list(data.geofence_items) == []


def test_qgroundcontrol_import_sees_our_plan(system, mission, tmp_path):
    _, mission_raw = system
    assert_plan_import(mission_raw.import_qgroundcontrol_mission(str(write_qgc_plan(mission, tmp_path / "d.plan"))),
                       mission)


def test_mission_planner_import_sees_our_wpl(system, mission, tmp_path):
    _, mission_raw = system
    path = write_wpl(mission, tmp_path / "drone-1.waypoints")
    assert_wpl_import(mission_raw.import_mission_planner_mission(str(path)), mission)


def test_circles_and_rally_points_import_too(system, mission, tmp_path):
    _, mission_raw = system
    circle = fence_items([FenceCircle((21.8821, -102.2912), 150.5, inclusion=False)])
    rally = (MissionItem(seq=0, frame=Frame.GLOBAL_RELATIVE_ALT, command=Command.NAV_RALLY_POINT, autocontinue=0,
                         x=218822000, y=-1022913000, z=45.0, mission_type=MissionType.RALLY),)
    extended = dataclasses.replace(mission, fence=mission.fence + tuple(i.with_seq(len(mission.fence))
                                                                         for i in circle), rally=rally)
    assert_plan_import(mission_raw.import_qgroundcontrol_mission(str(write_qgc_plan(extended, tmp_path / "x.plan"))),
                       extended)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(random_routes(), st.sampled_from(["land", "rtl"]), st.floats(-400.0, 4000.0, width=32))
def test_random_missions_import_the_same_in_both_formats(system, network_route, end, home_altitude):
    flavour, mission_raw = system
    network, route = network_route
    mission = route_to_mission(network, route, flavour=flavour, settings=SETTINGS, end=end,
                               home_altitude_m=home_altitude)
    assert_plan_import(mission_raw.import_qgroundcontrol_mission_from_string(
        json.dumps(plan_document(mission), allow_nan=False)), mission)
    assert_wpl_import(mission_raw.import_mission_planner_mission_from_string(wpl_text(mission)), mission)


@pytest.mark.parametrize("end", ["land", "rtl"])
def test_positionless_items_keep_frame_mission(system, end, tmp_path):
    flavour, mission_raw = system
    network, route = network_from_walk(WALK)
    mission = route_to_mission(network, route, flavour=flavour, settings=SETTINGS, end=end)
    data = mission_raw.import_qgroundcontrol_mission(str(write_qgc_plan(mission, tmp_path / "m.plan")))
    speed = [item for item in data.mission_items if item.command == 178]
    assert len(speed) == 1 and (speed[0].frame, speed[0].param2, speed[0].x, speed[0].y) == (2, 8.5, 0, 0)
    last = list(data.mission_items)[-1]
    assert (last.command, last.frame) == ((21, 6) if end == "land" else (20, 2))

