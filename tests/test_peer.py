"""The peer on real loopback sockets, driven by a hand-written pymavlink ground station."""

from __future__ import annotations

import os
import random
import resource
import socket
import threading
import time
from dataclasses import replace

import pytest

from gateway.messages import (CommandAck, CommandLong, Heartbeat, MissionAck, MissionClearAll, MissionCount,
                              MissionCurrent, MissionItemInt, MissionRequest, MissionRequestInt, MissionRequestList,
                              MissionResult, MissionSetCurrent, StatusText)
from gateway.verify import compare
from missions.items import Flavour, Home, MissionItem, MissionType, home_item
from sitl_stubs.behaviours import ARDUPILOT
from sitl_stubs.errors import PeerError, PeerStartError, SimInputError
from sitl_stubs.fleet import Fleet
from sitl_stubs.peer import Peer
from sitl_stubs.vehicle import plan_id

REQUESTS = (MissionRequest, MissionRequestInt)


def items(n: int, mission_type: int = 0) -> list[MissionItem]:
    command = {0: 16, 1: 5003, 2: 5100}[mission_type]
    return [MissionItem(seq=i, frame=6, command=command, current=int(i == 0 and mission_type == 0),
                        param1=30.0 if mission_type == 1 else 0.0, x=473977418 + 1000 * i, y=85455939,
                        z=10.0 + i, mission_type=mission_type) for i in range(n)]


def upload(link, plan, *, system=1, mission_type=0) -> MissionAck:
    link.send(MissionCount(system, 1, len(plan), mission_type))
    while True:
        reply = link.expect(*REQUESTS, MissionAck, source_system=system)
        if isinstance(reply, MissionAck):
            return reply
        link.send(MissionItemInt(system, 1, plan[reply.seq]))


def download(link, *, system=1, mission_type=0) -> tuple[MissionCount, list[MissionItem]]:
    link.send(MissionRequestList(system, 1, mission_type))
    count = link.expect(MissionCount, source_system=system)
    got = []
    for seq in range(count.count):
        link.send(MissionRequestInt(system, 1, seq, mission_type))
        got.append(link.expect(MissionItemInt, source_system=system).item)
    link.send(MissionAck(system, 1, 0, mission_type))
    return count, got


def first_current(link, condition, timeout: float = 3.0) -> MissionCurrent:
    """The first MISSION_CURRENT meeting ``condition`` within ``timeout`` seconds."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        current = link.recv(MissionCurrent, timeout=deadline - time.monotonic())
        if current is not None and condition(current):
            return current
    raise AssertionError(f"no matching MISSION_CURRENT within {timeout} s")


@pytest.mark.parametrize("transport", ["udp", "tcp"])
@pytest.mark.parametrize("flavour, autopilot, empty_total", [("ardupilot", 3, 0), ("px4", 12, 0xFFFF)])
def test_heartbeat_is_a_quadrotor_of_the_flavour_from_its_own_system(sitl_peer, ground, transport, flavour,
                                                                     autopilot, empty_total):
    peer = sitl_peer(flavour, transport=transport, system_id=42, heartbeat_period_s=0.1)
    link = ground(peer)
    link.send(Heartbeat(6, 8))  # a GCS heartbeat makes a UDP peer learn our address
    beats = [link.expect(Heartbeat, source_system=42) for _ in range(3)]
    assert all((b.type, b.autopilot) == (2, autopilot) for b in beats)
    if flavour == "ardupilot":       # ArduCopter streams MISSION_CURRENT only when asked (SRn_EXT_STAT 0)
        link.quiet(MissionCurrent, window=0.3)
        link.send(CommandLong(42, 1, 511, 0, 42, 1e5))              # SET_MESSAGE_INTERVAL, 10 Hz
    current = link.expect(MissionCurrent, source_system=42)
    assert (current.total, current.mission_state) == (empty_total, 1)  # MISSION_STATE_NO_MISSION


@pytest.mark.parametrize("transport", ["udp", "tcp"])
@pytest.mark.parametrize("flavour", ["ardupilot", "px4"])
@pytest.mark.parametrize("mission_type", [0, 1, 2])
def test_upload_then_download_round_trips(sitl_peer, ground, transport, flavour, mission_type):
    home = Home(47.3977, 8.5456, 488.0)
    peer = sitl_peer(flavour, transport=transport, home=home)
    link = ground(peer)
    plan = items(4, mission_type)
    if flavour == "ardupilot" and mission_type == 0:
        plan[0] = replace(home_item(home), current=1)
    ack = upload(link, plan, mission_type=mission_type)
    assert (ack.type, ack.mission_type) == (MissionResult.ACCEPTED, mission_type)
    kept = [peer.behaviour.storage[MissionType(mission_type)].keep(i) for i in plan]  # as the firmware keeps it
    assert list(peer.stored(MissionType(mission_type))) == kept
    expected_id = plan_id(tuple(kept)) if flavour == "px4" else 0
    assert ack.opaque_id == expected_id == peer.plan_id(MissionType(mission_type))
    count, got = download(link, mission_type=mission_type)
    assert count.opaque_id == expected_id and got == kept
    assert compare(plan, got, flavour=Flavour(flavour)) is None


def test_ardupilot_home_overwrites_item_zero_on_the_wire(sitl_peer, ground):
    home = Home(-35.363261, 149.165230, 584.0)
    peer = sitl_peer("ardupilot", home=home)
    link = ground(peer)
    plan = items(3)
    upload(link, plan)
    _, got = download(link)
    assert got[0] == replace(home_item(home), current=1) != plan[0]
    assert got[1:] == [peer.behaviour.storage[MissionType.MISSION].keep(i) for i in plan[1:]]


def test_mission_current_streams_the_plan_ids_and_follows_set_current(sitl_peer, ground):
    peer = sitl_peer("px4", heartbeat_period_s=0.1)
    link = ground(peer)
    ack = upload(link, items(4))
    fence_ack = upload(link, items(3, 1), mission_type=1)
    current = first_current(link, lambda m: m.fence_id != 0)  # the stream catches up within a period
    assert (current.total, current.mission_id, current.fence_id) == (4, ack.opaque_id, fence_ack.opaque_id)
    link.send(MissionSetCurrent(1, 1, 2))
    assert first_current(link, lambda m: m.seq == 2).total == 4
    assert peer.vehicle().current_seq == 2
    link.send(MissionSetCurrent(1, 1, 99))
    assert "Not in list" in link.expect(StatusText).text


def test_commands_set_current_report_capabilities_and_refuse_the_rest(sitl_peer, ground):
    peer = sitl_peer("ardupilot")
    link = ground(peer)
    upload(link, items(4))
    mav = link.mav
    link.send_bytes(mav.command_long_encode(1, 1, 224, 0, 3, 0, 0, 0, 0, 0, 0).pack(mav))
    ack = link.expect(CommandAck)
    assert (ack.command, ack.result, ack.target_system) == (224, 0, 255)
    assert peer.vehicle().current_seq == 3
    link.send_bytes(mav.command_long_encode(1, 1, 224, 0, 40, 0, 0, 0, 0, 0, 0).pack(mav))
    assert link.expect(CommandAck).result == 2  # MAV_RESULT_DENIED: not in the mission
    link.send_bytes(mav.command_long_encode(1, 1, 512, 0, 148, 0, 0, 0, 0, 0, 0).pack(mav))
    version = link.expect("AUTOPILOT_VERSION")
    assert version.capabilities & 4 and version.capabilities & 16384 and version.capabilities & 32768
    link.send_bytes(mav.command_long_encode(1, 1, 241, 0, 1, 0, 0, 0, 0, 0, 0).pack(mav))  # PREFLIGHT_CALIBRATION
    assert link.expect(CommandAck).result == 3  # MAV_RESULT_UNSUPPORTED


def test_clear_all_over_the_socket(sitl_peer, ground):
    peer = sitl_peer("px4")
    link = ground(peer)
    upload(link, items(3))
    link.send(MissionClearAll(1, 1, 255))
    assert link.expect(MissionAck) == MissionAck(255, 190, 0, 255)
    assert peer.stored() == ()


def test_only_messages_for_its_system_or_broadcast_are_answered(sitl_peer, ground):
    peer = sitl_peer("px4", system_id=3)
    link = ground(peer)
    link.send(MissionRequestList(9, 1))
    link.quiet(MissionCount)
    assert peer.stats.not_for_us == 1
    link.send(MissionRequestList(3, 2))  # right system, wrong component
    link.quiet(MissionCount)
    link.send(MissionRequestList(0, 0))  # broadcast
    assert link.expect(MissionCount, source_system=3).count == 0


def test_second_uploader_is_denied_by_ardupilot_on_the_wire(sitl_peer, ground):
    peer = sitl_peer("ardupilot")
    first, second = ground(peer), ground(peer, system_id=254)
    first.send(MissionCount(1, 1, 3))
    assert isinstance(first.expect(*REQUESTS), MissionRequest)
    second.send(MissionCount(1, 1, 2))
    ack = second.expect(MissionAck)
    assert (ack.target_system, ack.type) == (254, MissionResult.DENIED)


def test_ardupilot_cancel_after_silence_on_a_real_socket(sitl_peer, ground):
    """The 8 s cancel, with the behaviour's timeouts shortened: re-requests, then OPERATION_CANCELLED."""
    quick = replace(ARDUPILOT, rerequest_s=0.1, transfer_timeout_s=0.5)
    peer = sitl_peer(quick)
    link = ground(peer)
    link.send(MissionCount(1, 1, 3))
    seqs = []
    while True:
        reply = link.expect(MissionRequest, MissionAck, timeout=2.0)
        if isinstance(reply, MissionAck):
            break
        seqs.append(reply.seq)
    assert reply.type == MissionResult.OPERATION_CANCELLED
    assert len(seqs) >= 3 and set(seqs) == {0}
    assert peer.history()[-1].ending.value == "timed-out"


def test_behind_one_port_each_vehicle_keeps_its_own_timers(sitl_peer, ground):
    """Only system 2 is spoken to: it re-requests and gives up on its own timers while its neighbours, and
    the heartbeats (one a minute here), give the pump no reason to look at it."""
    quick = replace(ARDUPILOT, rerequest_s=0.1, transfer_timeout_s=0.5)
    peer = sitl_peer(quick, system_id=(1, 2, 3), heartbeat_period_s=60.0)
    link = ground(peer)
    link.send(MissionCount(2, 1, 3))
    replies = [link.expect(MissionRequest, timeout=2.0, source_system=2)]
    while isinstance(replies[-1], MissionRequest):
        replies.append(link.expect(MissionRequest, MissionAck, timeout=2.0, source_system=2))
    assert len(replies) >= 4 and replies[-1].type == MissionResult.OPERATION_CANCELLED
    assert [r.ending.value for r in peer.history(2)] == ["timed-out"] and peer.history(1) == peer.history(3) == []


def test_several_system_ids_behind_one_port(sitl_peer, ground):
    peer = sitl_peer("px4", system_id=(1, 2, 3))
    link = ground(peer)
    plans = {s: items(s + 1) for s in peer.system_ids}
    for system, plan in plans.items():
        assert upload(link, plan, system=system).type == MissionResult.ACCEPTED
    for system, plan in plans.items():
        assert peer.stored(system_id=system) == tuple(plan)
        assert download(link, system=system)[1] == plan
    with pytest.raises(PeerError, match="serves systems"):
        peer.stored()


def test_a_fleet_of_peers_each_on_its_own_port(ground):
    with Fleet.separate_ports(3, "ardupilot", heartbeat_period_s=0.1) as fleet:
        ports = {p.port for p in fleet.peers}
        assert len(ports) == 3 and fleet.system_ids == (1, 2, 3)
        for peer in fleet.peers:
            link = ground(peer)
            link.send(Heartbeat(6, 8))
            assert link.expect(Heartbeat).autopilot == 3
            sid = peer.system_ids[0]
            upload(link, items(2), system=sid)
            assert compare(items(2), fleet.stored(sid), flavour=Flavour.ARDUPILOT) is None
        threads = [p.thread for p in fleet.peers]
    assert not any(t.is_alive() for t in threads)
    assert all(p.open_sockets == [] for p in fleet.peers)


@pytest.fixture
def many_files_open():
    """A function that opens files until the next descriptor is past what select() can watch (1024)."""
    soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
    wanted = 1200
    if hard != resource.RLIM_INFINITY and hard < wanted:
        pytest.skip(f"the hard limit of open files ({hard}) leaves no descriptor past select()'s 1024")
    resource.setrlimit(resource.RLIMIT_NOFILE, (max(soft, wanted), hard))
    held: list[int] = []

    def fill() -> None:
        while not held or held[-1] < 1100:
            held.append(os.open(os.devnull, os.O_RDONLY))

    yield fill
    for fd in held:
        os.close(fd)
    resource.setrlimit(resource.RLIMIT_NOFILE, (soft, hard))


@pytest.mark.parametrize("transport, when", [("udp", "before it starts"), ("tcp", "before its client connects")])
def test_a_peer_serves_with_its_sockets_past_what_select_can_watch(sitl_peer, ground, many_files_open, transport,
                                                                   when):
    """select() watches descriptors below 1024 only: the peer's pump then watches with the platform's selector."""
    if when == "before it starts":
        many_files_open()
    peer = sitl_peer("px4", transport=transport)
    if when == "before its client connects":
        many_files_open()
    link = ground(peer)
    plan = items(3)
    assert upload(link, plan).type == MissionResult.ACCEPTED and download(link)[1] == plan
    assert max(sock.fileno() for sock in peer.open_sockets) >= 1024 and peer.running


@pytest.mark.parametrize("transport", ["udp", "tcp"])
def test_garbage_on_the_socket_does_not_stop_the_peer(sitl_peer, ground, transport):
    peer = sitl_peer("px4", transport=transport)
    link = ground(peer)
    rng = random.Random(5)
    good = link.send(MissionRequestList(1, 1))
    link.expect(MissionCount)
    for _ in range(30):
        link.send_bytes(bytes(rng.randrange(256) for _ in range(rng.randrange(1, 300))))
    link.send_bytes(good[:-3])  # a truncated packet
    # UDP: the next datagram is parsed afresh. TCP: the stream resynchronises once the bytes
    # a bogus header announced have gone by, as on a serial link.
    for _ in range(1 if transport == "udp" else 40):
        link.send(MissionRequestList(1, 1))
        if (reply := link.recv(MissionCount, timeout=2.0 if transport == "udp" else 0.1)) is not None:
            break
    assert reply is not None and reply.count == 0
    assert peer.running and peer.stats.bad_data > 0


def test_fleet_input_errors():
    with pytest.raises(SimInputError, match="count: 0"):
        Fleet.separate_ports(0)
    with pytest.raises(SimInputError, match="not distinct"):
        Fleet([Peer("px4", system_id=1), Peer("px4", system_id=(2, 1))])
    with pytest.raises(PeerError, match="no system 9"):
        Fleet.shared_port(2).peer_for(9)


def test_stop_leaves_no_thread_and_no_socket():
    before = set(threading.enumerate())
    peer = Peer("px4", transport="tcp").start()
    client = socket.create_connection(("127.0.0.1", peer.port))
    peer.stop()
    client.close()
    assert set(threading.enumerate()) <= before
    assert peer.open_sockets == [] and not peer.running
    peer.stop()  # idempotent
    with pytest.raises(PeerError, match="already started"):
        peer.start()


def test_a_stuck_pump_still_gives_its_sockets_back():
    release = threading.Event()

    def stuck_clock() -> float:
        release.wait(5.0)
        return time.monotonic()

    peer = Peer("px4", clock=stuck_clock).start()
    try:
        with pytest.raises(PeerError, match="did not stop within 0.2 s"):
            peer.stop(timeout=0.2)
        assert peer.open_sockets == []
    finally:
        release.set()
        peer.thread.join(5.0)
    assert not peer.running


def test_a_port_in_use_is_a_start_error(sitl_peer):
    peer = sitl_peer("px4", transport="tcp")
    with pytest.raises(PeerStartError, match=f"tcp port {peer.port}"):
        Peer("px4", transport="tcp", port=peer.port).start()


@pytest.mark.parametrize("kwargs, message", [
    ({"system_id": 0}, "system id"), ({"system_id": (1, 1)}, "system id"), ({"transport": "serial"}, "transport"),
    ({"port": 70000}, "port"), ({"signing_key": b"short"}, "signing key"), ({"heartbeat_period_s": 0}, "heartbeat"),
])
def test_bad_options_are_input_errors(kwargs, message):
    with pytest.raises(SimInputError, match=message):
        Peer("px4", **kwargs)
