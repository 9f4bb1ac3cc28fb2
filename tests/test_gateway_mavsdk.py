"""Against MAVSDK: our gateway to MAVSDK's own autopilot side (``MissionRawServer``), and the
``--backend mavsdk`` fleet upload to the sitl peer, with the same reports as the native one."""

from __future__ import annotations

import time

import pytest

from gateway import mavsdk_backend
from gateway.errors import GatewayInputError
from gateway.fleet import Target, Verdict, upload_fleet
from gateway.driver import transfer, wait_vehicle
from gateway.link import Link
from gateway.messages import MissionResult
from gateway.protocol import Clear, Download, Result, Timing, Upload
from gateway.recovery import Holding
from gateway.signing import Signing
from gateway.verify import compare, compare_items
from missions.items import Flavour, MissionType
from sitl_stubs.behaviours import behaviour_for
from sitl_stubs.faults import FaultScript
from _gateway_fixtures import keep_busy, mavsdk_autopilot, mission

pytestmark = pytest.mark.mavsdk
BEAT = 0.05


def _wait_for(condition, timeout: float = 5.0) -> bool:
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() >= deadline:
            return False
        time.sleep(0.01)
    return True


def test_our_uploads_and_read_backs_against_mavsdk_mission_raw_server():
    plan = mission(Flavour.GENERIC, 40, fence=6, rally=3)
    with mavsdk_autopilot() as autopilot, Link(autopilot.url) as link:
        info = wait_vehicle(link, None)
        assert info.flavour is Flavour.GENERIC   # MAVSDK's autopilot heartbeat: MAV_AUTOPILOT_GENERIC
        rtt = link.round_trip(info.address.system)
        for mission_type in (MissionType.MISSION, MissionType.FENCE, MissionType.RALLY):
            items = plan.of_type(mission_type)
            up = transfer(link, Upload(items, mission_type, vehicle=info.address, rtt=rtt))
            assert up.result is Result.SUCCESS, up.message
            down = transfer(link, Download(mission_type, vehicle=info.address, rtt=rtt))
            assert down.result is Result.SUCCESS, down.message
            assert compare_items(items, down.items) is None
        # What MAVSDK's server handed its application: exactly our mission.
        assert _wait_for(lambda: autopilot.incoming)
        result, received = autopilot.incoming[0]
        assert result.name == "SUCCESS"
        got = [(i.seq, i.frame, i.command, i.x, i.y, i.mission_type) for i in received.mission_items]
        assert got == [(i.seq, i.frame, i.command, i.x, i.y, i.mission_type) for i in plan.items]
        assert transfer(link, Clear(MissionType.MISSION, vehicle=info.address)).result is Result.SUCCESS


def test_a_listening_ground_station_finds_a_vehicle_that_calls_it():
    with Link("udpin:127.0.0.1:0") as link, mavsdk_autopilot(connect_to=link.local_port):
        info = wait_vehicle(link, None)
        plan = mission(Flavour.GENERIC, 15)
        assert transfer(link, Upload(plan.items, 0, vehicle=info.address)).result is Result.SUCCESS
        down = transfer(link, Download(0, vehicle=info.address))
        assert down.result is Result.SUCCESS and compare_items(plan.items, down.items) is None


def test_our_fleet_upload_to_mavsdk():
    with mavsdk_autopilot() as autopilot:
        (report,) = upload_fleet([Target("m", autopilot.url, None, lambda f: mission(f, 25, fence=4))])
    assert report.ok and report.verified and report.counts[MissionType.FENCE] == 4


@pytest.mark.parametrize("flavour", [Flavour.PX4, Flavour.ARDUPILOT])
def test_mavsdk_backend_uploads_and_verifies_against_the_sitl_peer(sitl_peer, flavour):
    peer = sitl_peer(flavour.value, system_id=[2, 3], heartbeat_period_s=BEAT)
    plan = mission(flavour, 30, fence=5, rally=2)
    reports = mavsdk_backend.upload_fleet([Target("a", peer.url, 2, plan), Target("b", peer.url, 3, plan)])
    assert [(r.drone, r.result) for r in reports] == [("a", Result.SUCCESS), ("b", Result.SUCCESS)], \
        [r.error for r in reports]
    assert all(r.verified and r.retries is None for r in reports)
    for system in (2, 3):
        assert compare(plan.items, peer.stored(system_id=system), flavour=flavour) is None
        assert len(peer.stored(system_id=system)) == len(plan.items)   # ArduPilot: home item 0 sent as well
        assert compare(plan.fence, peer.stored(MissionType.FENCE, system_id=system), flavour=flavour) is None
    assert all(r.holds == dict.fromkeys(r.counts, Holding.NEW) for r in reports)


class _System:
    """A MAVSDK system whose autopilot type is UNKNOWN for its first ``polls`` looks (as right after discovery),
    and, when first heard from another message than its HEARTBEAT (an ArduPilot's unasked HOME_POSITION),
    GENERIC and not connected for its first ``unconnected`` looks."""

    def __init__(self, polls: int, autopilot: int, unconnected: int = 0) -> None:
        self.polls, self.autopilot, self.unconnected = polls, autopilot, unconnected

    def has_autopilot(self) -> bool:
        return True

    def is_connected(self) -> bool:
        self.unconnected -= 1
        return self.unconnected < 0

    def get_system_id(self) -> int:
        return 1

    def autopilot_type(self) -> int:
        if self.unconnected >= 0:
            return 3
        self.polls -= 1
        return 0 if self.polls >= 0 else self.autopilot


class _Instance:
    def __init__(self, *systems) -> None:
        self.systems = list(systems)

    def get_systems(self):
        return self.systems


@pytest.mark.parametrize(("autopilot", "flavour"), [(2, Flavour.ARDUPILOT), (1, Flavour.PX4), (3, Flavour.GENERIC)])
def test_the_flavour_waits_until_mavsdk_knows_the_autopilot(autopilot, flavour):
    system = _System(polls=3, autopilot=autopilot)
    assert mavsdk_backend._find_system(_Instance(system), 1, 2.0, "u") == (system, flavour)
    with pytest.raises(Exception, match="found no autopilot of system 1"):
        mavsdk_backend._find_system(_Instance(_System(polls=10**6, autopilot=2)), 1, 0.1, "u")


def test_a_system_heard_before_its_heartbeat_is_not_taken_for_a_generic_autopilot():
    system = _System(polls=0, autopilot=2, unconnected=3)
    assert mavsdk_backend._find_system(_Instance(system), 1, 2.0, "u") == (system, Flavour.ARDUPILOT)


@pytest.mark.parametrize("flavour", [Flavour.ARDUPILOT, Flavour.PX4])
@pytest.mark.parametrize("backend", ["native", "mavsdk"])
def test_both_backends_wait_out_a_vehicle_busy_with_another_upload(sitl_peer, flavour, backend):
    """Another ground station opened an upload and went away: the vehicle refuses (ArduPilot DENIED, PX4
    ERROR) until its own transfer timeout (shortened to 2 s here) ends that upload."""
    from dataclasses import replace

    peer = sitl_peer(replace(behaviour_for(flavour.value), transfer_timeout_s=2.0), heartbeat_period_s=BEAT)
    keep_busy(peer.port)
    assert _wait_for(lambda: peer.vehicle().state.value == "receiving", 2.0)
    started = time.monotonic()
    upload = upload_fleet if backend == "native" else mavsdk_backend.upload_fleet
    plan = mission(flavour, 8)
    (report,) = upload([Target("d", peer.url, 1, plan)])
    assert report.ok and report.verified, report.error
    assert time.monotonic() - started > 1.0   # it really had to wait
    assert compare(plan.items, peer.stored(), flavour=flavour) is None


@pytest.mark.parametrize("flavour", [Flavour.ARDUPILOT, Flavour.PX4])
def test_the_mavsdk_backend_leaves_the_previous_mission_after_a_rejected_item(sitl_peer, flavour):
    peer = sitl_peer(flavour.value, heartbeat_period_s=BEAT,
                     faults=FaultScript(nack_item=(5, int(MissionResult.INVALID_PARAM7))))
    old, new = mission(flavour, 3), mission(flavour, 9)
    (first,) = mavsdk_backend.upload_fleet([Target("d", peer.url, 1, old)])
    assert first.ok
    (report,) = mavsdk_backend.upload_fleet([Target("d", peer.url, 1, new)])
    assert report.result is Result.INVALID and report.holds == {MissionType.MISSION: Holding.PREVIOUS}
    assert len(peer.stored()) == len(old.items) and compare(old.items, peer.stored(), flavour=flavour) is None
    assert report.error.endswith("the vehicle holds its previous mission")
    assert ("restored the previous mission" in report.error) is (flavour is Flavour.ARDUPILOT)


@pytest.mark.parametrize(("faults", "count", "result"), [
    (FaultScript(nack_item=(2, int(MissionResult.DENIED))), 10, Result.DENIED),
    (FaultScript(nack_item=(2, int(MissionResult.OPERATION_CANCELLED))), 10, Result.CANCELLED),
    (FaultScript(), 800, Result.NO_SPACE),
], ids=["denied", "cancelled", "no-space"])
def test_both_backends_name_the_same_vehicle_outcome(sitl_peer, faults, count, result):
    plan = mission(Flavour.ARDUPILOT, count)
    outcomes = []
    for backend in (upload_fleet, mavsdk_backend.upload_fleet):
        peer = sitl_peer("ardupilot", faults=faults, heartbeat_period_s=BEAT)
        (report,) = backend([Target("d", peer.url, 1, plan)])
        outcomes.append((report.result, report.error))
        assert report.error.startswith("d")
    assert [r for r, _ in outcomes] == [result, result], outcomes


def test_mavsdk_backend_drone_not_found_and_others_go_on(sitl_peer):
    peer = sitl_peer("px4", heartbeat_period_s=BEAT)
    reports = mavsdk_backend.upload_fleet([Target("ghost", peer.url, 9, mission(Flavour.PX4, 5)),
                                           Target("real", peer.url, 1, mission(Flavour.PX4, 5))],
                                          discovery_timeout=0.5)
    assert [r.result for r in reports] == [Verdict.NOT_FOUND, Result.SUCCESS]
    assert "no autopilot of system 9" in reports[0].error


def test_mavsdk_backend_refuses_what_mavsdk_cannot_do():
    with pytest.raises(GatewayInputError, match="cannot sign"):
        mavsdk_backend.upload_fleet([], signing=Signing(bytes(32)))
    with pytest.raises(GatewayInputError, match="own timeouts"):
        mavsdk_backend.upload_fleet([], timing=Timing(retries=2))


@pytest.mark.parametrize(("ours", "theirs"), [
    ("udpout:127.0.0.1:14550", "udpout://127.0.0.1:14550"),
    ("udpin:0.0.0.0:14550", "udpin://0.0.0.0:14550"),
    ("tcp:10.0.0.2:5760", "tcpout://10.0.0.2:5760"),
    ("/dev/ttyUSB0:921600", "serial:///dev/ttyUSB0:921600"),
])
def test_urls_in_mavsdk_spelling(ours, theirs):
    assert mavsdk_backend.mavsdk_url(ours) == theirs
