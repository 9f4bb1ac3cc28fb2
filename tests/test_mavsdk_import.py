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

import math
import socket
import threading
import time

import numpy as np
import pytest

from _mission_fixtures import SETTINGS, network_from_walk
from missions.build import route_to_mission
from missions.items import Flavour, Frame, MissionItem
from missions.plan import write_plan
from missions.wpl import write_wpl

mavsdk = pytest.importorskip("mavsdk")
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


def test_qgroundcontrol_import_sees_our_plan(system, mission, tmp_path):
    flavour, mission_raw = system
    data = mission_raw.import_qgroundcontrol_mission(str(write_plan(mission, tmp_path / "drone-1.plan")))
    theirs = list(data.mission_items)
    assert len(theirs) == len(mission.items)
    for index, (their_item, our_item) in enumerate(zip(theirs, mission.items)):
        if flavour.home_is_item0 and index == 0:
            assert (their_item.frame, our_item.frame) == (Frame.GLOBAL_INT, Frame.GLOBAL)  # both AMSL
            assert_same(their_item, our_item, ignore=("frame",))
        else:
            assert_same(their_item, our_item)
    assert len(data.geofence_items) == len(mission.fence)
    for their_item, our_item in zip(data.geofence_items, mission.fence):
        assert_same(their_item, our_item, ignore=("current",))
    assert list(data.rally_items) == []


def test_mission_planner_import_sees_our_wpl(system, mission, tmp_path):
    flavour, mission_raw = system
    data = mission_raw.import_mission_planner_mission(str(write_wpl(mission, tmp_path / "drone-1.waypoints")))
    theirs = list(data.mission_items)
    home_row = 1 if flavour.home_is_item0 else 0  # where our row 0 lands in MAVSDK's list
    rows = theirs[home_row:]
    ours = list(mission.items) if flavour.home_is_item0 else [None, *mission.items]
    assert len(rows) == len(ours)
    for offset, (their_item, our_item) in enumerate(zip(rows, ours)):
        if our_item is None:  # PX4: our home row, read by MAVSDK as an item
            assert (their_item.frame, their_item.command, their_item.z) == (Frame.GLOBAL, 16, np.float32(1880.5))
            assert (their_item.x, their_item.y) == (round(mission.home.lat * 1e7), round(mission.home.lon * 1e7))
            continue
        assert their_item.seq == offset + home_row
        assert_same(their_item, our_item, ignore=("seq", "current"))
    assert [item.current for item in theirs].count(1) == 1 and theirs[0].current == 1
    assert list(data.geofence_items) == []


@pytest.mark.parametrize("end", ["land", "rtl"])
def test_positionless_items_keep_frame_mission(system, end, tmp_path):
    flavour, mission_raw = system
    network, route = network_from_walk(WALK)
    mission = route_to_mission(network, route, flavour=flavour, settings=SETTINGS, end=end)
    data = mission_raw.import_qgroundcontrol_mission(str(write_plan(mission, tmp_path / "m.plan")))
    speed = [item for item in data.mission_items if item.command == 178]
    assert len(speed) == 1 and (speed[0].frame, speed[0].param2, speed[0].x, speed[0].y) == (2, 8.5, 0, 0)
    last = list(data.mission_items)[-1]
    assert (last.command, last.frame) == ((21, 6) if end == "land" else (20, 2))

