"""gateway.link against the sitl_stubs peer on real loopback sockets: every flavour and
transport, discovery, wrong system id, signing on and off, NACKs, faults, crash, lost link."""

from __future__ import annotations

import socket
from pathlib import Path

import pytest

from gateway.errors import DroneNotFound, GatewayInputError, LinkError
from gateway.driver import transfer, wait_vehicle
from gateway.link import RECEIVE_BUFFER_BYTES, Link, parse_url
from gateway.messages import Address, MissionResult
from gateway.protocol import Clear, Download, Result, Step, Timing, Upload
from gateway.signing import Signing
from gateway.verify import compare
from missions.items import Flavour, MissionType
from gateway.fleet import Target, upload_fleet
from sitl_stubs.faults import Direction, DropRule, FaultScript, LinkFaults
from _gateway_fixtures import mission

KEY = bytes(range(32))
QUICK = Timing(reply=0.2, item=0.05, retries=2)   # short spec timers where a give-up is the point
BEAT = 0.05                                         # fast peer heartbeats, so discovery is quick


RMEM_MAX = Path("/proc/sys/net/core/rmem_max")


@pytest.mark.skipif(not RMEM_MAX.exists(), reason="no net.core.rmem_max to compare with")
@pytest.mark.parametrize("url", ["udpout:127.0.0.1:14555", "udpin:127.0.0.1:0"])
def test_a_udp_link_queues_what_the_kernel_allows_up_to_its_buffer(url):
    """As much of RECEIVE_BUFFER_BYTES as net.core.rmem_max allows (Linux reports twice what it keeps)."""
    with Link(url) as link:
        kept = link._conn.port.getsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF)
    assert kept >= min(RECEIVE_BUFFER_BYTES, int(RMEM_MAX.read_text()))


@pytest.mark.parametrize(("url", "kind", "device"), [
    ("udpin:0.0.0.0:14550", "udpin", "0.0.0.0:14550"),
    ("udp:127.0.0.1:0", "udpin", "127.0.0.1:0"),
    ("udpout:10.0.0.7:14555", "udpout", "10.0.0.7:14555"),
    ("tcp:127.0.0.1:5760", "tcp", "127.0.0.1:5760"),
    ("/dev/ttyUSB0:921600", "serial", "/dev/ttyUSB0"),
    ("serial:/dev/ttyACM0", "serial", "/dev/ttyACM0"),
])
def test_urls(url, kind, device):
    endpoint = parse_url(url)
    assert (endpoint.kind, endpoint.device) == (kind, device)


@pytest.mark.parametrize("url", ["udpout:127.0.0.1:0", "udp:host", "http://x", "tcp:h:70000", "", "udpin:1.2.3.4:-1"])
def test_bad_urls_are_input_errors(url):
    with pytest.raises(GatewayInputError, match="link"):
        parse_url(url)


def _upload_and_verify(link: Link, plan, flavour: Flavour, system: int = 1):
    info = wait_vehicle(link, system)
    assert info.flavour is flavour
    rtt = link.round_trip(system)
    outcomes = {}
    for mission_type in (MissionType.MISSION, MissionType.FENCE, MissionType.RALLY):
        items = plan.of_type(mission_type)
        up = transfer(link, Upload(items, mission_type, vehicle=info.address, rtt=rtt,
                                   reacks_last=flavour is not Flavour.ARDUPILOT))
        assert up.result is Result.SUCCESS, up.message
        down = transfer(link, Download(mission_type, vehicle=info.address, rtt=rtt))
        assert down.result is Result.SUCCESS, down.message
        assert compare(items, down.items, flavour=flavour) is None
        outcomes[mission_type] = (up, down)
    return outcomes


@pytest.mark.parametrize("transport", ["udp", "tcp"])
@pytest.mark.parametrize("flavour", [Flavour.PX4, Flavour.ARDUPILOT])
def test_every_flavour_and_transport_uploads_and_reads_back(sitl_peer, flavour, transport):
    peer = sitl_peer(flavour.value, transport=transport, heartbeat_period_s=BEAT)
    plan = mission(flavour, 30, fence=5, rally=3)
    with Link(peer.url) as link:
        outcomes = _upload_and_verify(link, plan, flavour)
    stored = peer.stored(MissionType.MISSION)
    assert compare(plan.items, stored, flavour=flavour) is None
    for mission_type in (MissionType.FENCE, MissionType.RALLY):
        assert len(plan.of_type(mission_type)) > 0
        assert compare(plan.of_type(mission_type), peer.stored(mission_type), flavour=flavour) is None
    up, down = outcomes[MissionType.MISSION]
    if flavour is Flavour.PX4:   # plan ids: CRC32 from the ack, the same again in MISSION_COUNT
        assert up.plan_id == down.plan_id == peer.plan_id(MissionType.MISSION) != 0
    else:
        assert up.plan_id is None


def test_several_systems_behind_one_link(sitl_peer):
    peer = sitl_peer("ardupilot", system_id=[3, 4], heartbeat_period_s=BEAT)
    with Link(peer.url) as link:
        for system in (3, 4):
            _upload_and_verify(link, mission(Flavour.ARDUPILOT, 10 + system), Flavour.ARDUPILOT, system)
    assert len(peer.stored(system_id=3)) == 14 and len(peer.stored(system_id=4)) == 15


def test_wrong_system_id_is_not_found_and_names_who_was_heard(sitl_peer):
    peer = sitl_peer("px4", system_id=7, heartbeat_period_s=BEAT)
    with Link(peer.url) as link:
        with pytest.raises(DroneNotFound, match=r"no HEARTBEAT from system 8 .* within 0.3 s \(vehicles heard: 7\)"):
            wait_vehicle(link, 8, timeout=0.3)


def test_messages_of_another_system_do_not_feed_a_transfer(sitl_peer):
    peer = sitl_peer("px4", system_id=[1, 2], heartbeat_period_s=BEAT)
    with Link(peer.url) as link:
        outcome = transfer(link, Upload(mission(Flavour.PX4, 5).items, 0, vehicle=Address(1, 1)))
    assert outcome.result is Result.SUCCESS
    assert len(peer.stored(system_id=1)) == 5 and peer.stored(system_id=2) == ()


@pytest.mark.parametrize("transport", ["udp", "tcp"])
def test_signed_link_uploads(sitl_peer, transport):
    peer = sitl_peer("ardupilot", transport=transport, signing_key=KEY, heartbeat_period_s=BEAT)
    with Link(peer.url, signing=Signing(KEY)) as link:
        _upload_and_verify(link, mission(Flavour.ARDUPILOT, 12), Flavour.ARDUPILOT)
        assert link.rejected == 0
    assert peer.stats.refused == 0


def test_unsigned_ground_station_is_refused_by_a_signed_vehicle(sitl_peer):
    peer = sitl_peer("px4", signing_key=KEY, heartbeat_period_s=BEAT)
    with Link(peer.url) as link:
        wait_vehicle(link, 1)               # its signed heartbeats still reach us
        outcome = transfer(link, Upload(mission(Flavour.PX4, 5).items, 0, vehicle=Address(1, 1), timing=QUICK))
    assert outcome.result is Result.TIMEOUT and outcome.step is Step.SEND_COUNT
    assert peer.stats.refused_unsigned > 0 and peer.stored() == ()
    assert outcome.message.endswith("; system 1 signs its messages and this link does not: it refuses ours "
                                    "unless it is given the signing key")


def test_a_wrong_key_refuses_the_vehicle(sitl_peer):
    peer = sitl_peer("px4", signing_key=KEY, heartbeat_period_s=BEAT)
    with Link(peer.url, signing=Signing(bytes(32 * [7]))) as link:
        with pytest.raises(DroneNotFound, match=r"no HEARTBEAT from system 1 on .* within 0.3 s: system 1 signs "
                                                r"with another key \(\d+ messages refused\)$"):
            wait_vehicle(link, 1, timeout=0.3)
        assert link.rejected > 0


def test_unsigned_vehicle_is_refused_unless_allowed(sitl_peer):
    peer = sitl_peer("px4", heartbeat_period_s=BEAT)
    with Link(peer.url, signing=Signing(KEY)) as link:
        with pytest.raises(DroneNotFound, match=r"within 0.3 s: system 1 does not sign its messages and this link "
                                                r"requires signing \(\d+ messages refused\)$"):
            wait_vehicle(link, 1, timeout=0.3)
        assert link.rejected > 0
    with Link(peer.url, signing=Signing(KEY, allow_unsigned=True)) as link:
        _upload_and_verify(link, mission(Flavour.PX4, 6), Flavour.PX4)


@pytest.mark.parametrize("signing", [None, Signing(KEY)])
def test_silence_is_called_silence(signing):
    """Nothing listens on the port: the error says nothing at all was heard, not "vehicles heard: none"."""
    from _gateway_fixtures import free_udp_port

    with Link(f"udpout:127.0.0.1:{free_udp_port()}", signing=signing) as link:
        with pytest.raises(DroneNotFound, match=r"within 0.2 s: nothing at all was heard on the link$"):
            wait_vehicle(link, 1, timeout=0.2)


def test_signed_tcp_links_name_the_refused_system_too(sitl_peer):
    peer = sitl_peer("ardupilot", transport="tcp", signing_key=KEY, heartbeat_period_s=BEAT)
    with Link(peer.url, signing=Signing(bytes(32 * [7]))) as link:
        with pytest.raises(DroneNotFound, match="system 1 signs with another key"):
            wait_vehicle(link, None, timeout=0.3)


NACKS = [code for code in MissionResult if code not in (MissionResult.ACCEPTED, MissionResult.INVALID_SEQUENCE)]


@pytest.mark.parametrize("code", NACKS, ids=[c.name for c in NACKS])
def test_every_nack_of_the_peer_is_a_named_result(sitl_peer, code):
    peer = sitl_peer("px4", faults=FaultScript(nack_item=(3, int(code))))
    with Link(peer.url) as link:
        outcome = transfer(link, Upload(mission(Flavour.PX4, 6).items, 0, vehicle=Address(1, 1), drone="drone 1"))
    expected = Result.CANCELLED if code is MissionResult.OPERATION_CANCELLED else Result[code.name]
    assert outcome.result is expected and f"(MAV_MISSION_{code.name})" in outcome.message
    assert peer.stored() == ()   # PX4 uploads are atomic


def test_no_space_names_the_room_ardupilot_announces(sitl_peer):
    peer = sitl_peer("ardupilot")
    plan = mission(Flavour.ARDUPILOT, 811)
    with Link(peer.url) as link:
        outcome = transfer(link, Upload(plan.items, 0, vehicle=Address(1, 1), drone="drone 7"))
    assert outcome.result is Result.NO_SPACE
    assert outcome.message.startswith("drone 7 has room for 650 items, the mission has 812")


def test_ardupilot_invalid_sequence_nacks_are_tolerated(sitl_peer):
    # Every item pushed again before ArduPilot asks for it is answered INVALID_SEQUENCE.
    peer = sitl_peer("ardupilot", faults=FaultScript(drops=(DropRule("MISSION_REQUEST", Direction.OUTBOUND, 3, 2),)))
    with Link(peer.url) as link:
        outcome = transfer(link, Upload(mission(Flavour.ARDUPILOT, 10).items, 0, vehicle=Address(1, 1),
                                        reacks_last=False))
    assert outcome.result is Result.SUCCESS and outcome.retries >= 1


@pytest.mark.parametrize(("rule", "flavour"), [
    (DropRule("MISSION_COUNT", Direction.INBOUND, 2), "px4"),
    (DropRule("MISSION_REQUEST_INT", Direction.OUTBOUND, 4, 5), "px4"),
    (DropRule("MISSION_ITEM_INT", Direction.INBOUND, 3, 1), "px4"),
    (DropRule("MISSION_ACK", Direction.OUTBOUND, 1), "px4"),        # lost final ack: PX4 re-acks
    (DropRule("MISSION_REQUEST", Direction.OUTBOUND, 3), "ardupilot"),
    (DropRule("MISSION_ITEM_INT", Direction.INBOUND, 2, 4), "ardupilot"),
])
def test_dropped_messages_are_recovered(sitl_peer, rule, flavour):
    peer = sitl_peer(flavour, faults=FaultScript(drops=(rule,)))
    plan = mission(flavour, 12)
    with Link(peer.url) as link:
        outcome = transfer(link, Upload(plan.items, 0, vehicle=Address(1, 1), reacks_last=flavour == "px4"))
    assert outcome.result is Result.SUCCESS and outcome.retries >= 1
    assert compare(plan.items, peer.stored(), flavour=Flavour(flavour)) is None


def test_lost_final_ack_on_ardupilot_is_reported_as_such(sitl_peer):
    peer = sitl_peer("ardupilot", faults=FaultScript(drops=(DropRule("MISSION_ACK", Direction.OUTBOUND, 1),)))
    with Link(peer.url) as link:
        outcome = transfer(link, Upload(mission(Flavour.ARDUPILOT, 4).items, 0, vehicle=Address(1, 1), timing=QUICK,
                                        reacks_last=False))
    assert outcome.result is Result.NO_FINAL_ACK and outcome.step is Step.SEND_ITEMS
    assert outcome.message == ("system 1 was sent all 5 mission items but its final MISSION_ACK never came "
                               "(an item after the last was answered MAV_MISSION_ERROR); "
                               "only a read-back can confirm it; vehicle said: Flight plan received")
    assert len(peer.stored()) == 5


def test_vehicle_silent_before_the_last_request_times_out_with_step_and_retries(sitl_peer):
    peer = sitl_peer("ardupilot", faults=FaultScript(crash_after_item=2))
    with Link(peer.url) as link:
        outcome = transfer(link, Upload(mission(Flavour.ARDUPILOT, 6).items, 0, vehicle=Address(1, 1), timing=QUICK,
                                        reacks_last=False))
    assert outcome.result is Result.TIMEOUT and outcome.step is Step.SEND_ITEMS
    assert "waiting for the next MISSION_REQUEST or the final MISSION_ACK (2 retries, 0.2 s each)" in outcome.message


@pytest.mark.parametrize("flavour", ["px4", "ardupilot"])
def test_crash_mid_upload_times_out(sitl_peer, flavour):
    peer = sitl_peer(flavour, faults=FaultScript(crash_after_item=4))
    with Link(peer.url) as link:
        outcome = transfer(link, Upload(mission(flavour, 10).items, 0, vehicle=Address(1, 1), timing=QUICK,
                                        reacks_last=flavour == "px4"))
    assert outcome.result is Result.TIMEOUT and outcome.step is Step.SEND_ITEMS


def test_vehicle_back_after_a_crash_takes_the_upload_again(sitl_peer):
    peer = sitl_peer("px4", faults=FaultScript(crash_after_item=4, crash_for_s=0.2))
    plan = mission(Flavour.PX4, 10)
    with Link(peer.url) as link:
        first = transfer(link, Upload(plan.items, 0, vehicle=Address(1, 1), timing=QUICK))
        second = transfer(link, Upload(plan.items, 0, vehicle=Address(1, 1), timing=QUICK))
    # Rebooted, PX4 answers our pushed items with MAV_MISSION_ERROR (no transfer running).
    assert first.result is Result.ERROR and second.result is Result.SUCCESS
    assert compare(plan.items, peer.stored(), flavour=Flavour.PX4) is None


def test_clear_every_type(sitl_peer):
    peer = sitl_peer("px4", heartbeat_period_s=BEAT)
    with Link(peer.url) as link:
        _upload_and_verify(link, mission(Flavour.PX4, 5, fence=4, rally=2), Flavour.PX4)
        assert transfer(link, Clear(MissionType.FENCE, vehicle=Address(1, 1))).result is Result.SUCCESS
        assert peer.stored(MissionType.FENCE) == () and len(peer.stored(MissionType.RALLY)) == 2
        assert transfer(link, Clear(MissionType.ALL, vehicle=Address(1, 1))).result is Result.SUCCESS
    assert peer.stored() == () and peer.stored(MissionType.RALLY) == ()


def test_tcp_link_closed_by_the_vehicle_is_a_link_error(sitl_peer):
    peer = sitl_peer("px4", transport="tcp", heartbeat_period_s=BEAT)
    with Link(peer.url) as link:
        wait_vehicle(link, 1)
        peer.stop()
        with pytest.raises(LinkError, match="closed by the other end"):
            transfer(link, Upload(mission(Flavour.PX4, 6).items, 0, vehicle=Address(1, 1)))


def test_signing_keys_from_hex_raw_file_and_hex_file(tmp_path):
    from gateway.signing import load_key

    assert load_key(KEY.hex()) == KEY and load_key(KEY.hex().upper()) == KEY
    raw, text = tmp_path / "raw.key", tmp_path / "hex.key"
    raw.write_bytes(KEY)
    text.write_text(KEY.hex() + "\n")
    assert load_key(str(raw)) == KEY == load_key(str(text))


@pytest.mark.parametrize("spec", ["00" * 31, "zz" * 32, "no-such-file"])
def test_bad_signing_keys(spec):
    from gateway.signing import load_key

    with pytest.raises(GatewayInputError, match="signing key"):
        load_key(spec)


def test_bad_key_file_names_the_file(tmp_path):
    from gateway.signing import load_key

    short = tmp_path / "short.key"
    short.write_bytes(b"123")
    with pytest.raises(GatewayInputError, match=r"short.key: a key file holds 32 raw bytes or 64 hex digits, this one has 3"):
        load_key(str(short))
    with pytest.raises(GatewayInputError, match="link id"):
        Signing(KEY, link_id=300)


@pytest.mark.parametrize("flavour", [Flavour.PX4, Flavour.ARDUPILOT])
def test_duplicated_reordered_and_delayed_messages(sitl_peer, flavour):
    messy = LinkFaults(duplicate=0.05, reorder_window=2, latency_s=0.002, jitter_s=0.004)
    peer = sitl_peer(flavour.value, faults=FaultScript(seed=5, inbound=messy, outbound=messy),
                     heartbeat_period_s=BEAT)
    plan = mission(flavour, 12, fence=3)   # small: the reorder window holds messages up to 50 ms
    (report,) = upload_fleet([Target("d", peer.url, 1, plan)])
    assert report.ok and report.verified, report.error
    assert compare(plan.items, peer.stored(), flavour=flavour) is None


def test_serial_link_uploads_and_reads_back_through_a_pty():
    """The stream path (pymavlink's parser, our frames written through pyserial) on a pseudo
    terminal, with a sitl vehicle on the other end answering through pymavlink."""
    import os
    import select
    import threading
    import time

    from gateway import dialect
    from gateway.messages import Heartbeat, decode, encode
    from sitl_stubs.behaviours import behaviour_for
    from sitl_stubs.vehicle import Vehicle

    master, slave = os.openpty()
    vehicle, mav = Vehicle(behaviour_for("px4")), dialect.new_mav(1, 1)
    stop = threading.Event()

    def write(messages):
        for message in messages:
            os.write(master, bytes(encode(message, mav).pack(mav)))
            mav.seq = (mav.seq + 1) % 256

    def serve():
        beat = 0.0
        while not stop.is_set():
            if time.monotonic() >= beat:
                write([Heartbeat(2, 12)])  # a quadrotor, MAV_AUTOPILOT_PX4
                beat = time.monotonic() + 0.05
            if select.select([master], [], [], 0.01)[0]:
                for raw in mav.parse_buffer(bytearray(os.read(master, 4096))) or []:
                    decoded = decode(raw) if raw.get_type() != "BAD_DATA" else None
                    if decoded is not None:
                        write(vehicle.receive(decoded[0], decoded[1], time.monotonic()))

    server = threading.Thread(target=serve, daemon=True)
    server.start()
    try:
        with Link(f"{os.ttyname(slave)}:115200") as link:
            info = wait_vehicle(link, 1, timeout=5.0)
            plan = mission(Flavour.PX4, 20).items
            assert transfer(link, Upload(plan, MissionType.MISSION, vehicle=info.address)).result.ok
            back = transfer(link, Download(MissionType.MISSION, vehicle=info.address))
            assert back.result.ok and compare(plan, back.items, flavour=Flavour.PX4) is None
        assert tuple(back.items) == vehicle.stored(MissionType.MISSION)  # what it stored is what came back
    finally:
        stop.set()
        server.join(5)
        os.close(master)
        os.close(slave)
    assert not server.is_alive()
