"""``zsp sim``: flags to fault scripts, bad input as one line with exit 2, and a real foreground run."""

from __future__ import annotations

import signal
import socket
import time

import pytest

from _gateway_fixtures import start_zsp_sim
from zsp.cli import build_parser, main
from gateway.dialect import new_mav
from missions.items import Home
from zsp.commands.sim import build_fleet, fault_script
from sitl_stubs.faults import Direction, DropRule, FaultScript, LinkFaults
from zsp.scenario import load_scenario


def parse(*argv: str):
    return build_parser().parse_args(["sim", *argv])


def test_flags_become_the_fault_script():
    args = parse("--seed", "4", "--loss", "0.1", "--loss-out", "0.3", "--duplicate", "0.05", "--reorder", "3",
                 "--latency-ms", "20", "--jitter-ms", "5", "--drop", "MISSION_ACK:2", "--drop", "HEARTBEAT",
                 "--nack-item", "2:denied", "--crash-after-item", "3", "--crash-for", "1.5", "--come-back-empty")
    common = dict(duplicate=0.05, reorder_window=3, latency_s=0.02, jitter_s=0.005)
    assert fault_script(args) == FaultScript(
        seed=4, inbound=LinkFaults(loss=0.1, **common), outbound=LinkFaults(loss=0.3, **common),
        drops=(DropRule("MISSION_ACK", Direction.OUTBOUND, 2), DropRule("HEARTBEAT")), nack_item=(2, 14),
        crash_after_item=3, crash_for_s=1.5, come_back_empty=True)
    assert fault_script(parse()) == FaultScript()


def test_flags_become_the_fleet():
    key = "ab" * 32
    shared = build_fleet(parse("--count", "3", "--shared-port", "--base-port", "0", "--first-system-id", "5",
                               "--flavor", "ardupilot", "--transport", "tcp", "--signing-key", key,
                               "--home", "47.1,8.2,400"))
    (peer,) = shared.peers
    assert peer.system_ids == (5, 6, 7) and peer.transport == "tcp" and peer.behaviour.name == "ardupilot"
    assert peer.signing_key == bytes.fromhex(key) and peer.vehicle(6).home == Home(47.1, 8.2, 400.0)
    separate = build_fleet(parse("--count", "2", "--base-port", "0", "--seed", "3"))
    assert [p.system_ids for p in separate.peers] == [(1,), (2,)]
    assert [p.faults.seed for p in separate.peers] == [3, 4]  # each drone its own seed


def test_scenario_stands_each_vehicle_at_its_drones_origin_and_no_fix_delays_its_home():
    scenario = load_scenario("simulation-2")
    origins = {scenario.vehicle(d).system_id: scenario.network.graph.nodes[(d.layer, d.origin)]
               for d in scenario.drones}
    for shared in (False, True):
        fleet = build_fleet(parse("--count", "3", "--first-system-id", "2", "--base-port", "0", "--scenario",
                                  "simulation-2", "--no-fix", "30", *(["--shared-port"] if shared else [])))
        for peer in fleet.peers:
            for system in peer.system_ids:
                home = peer.vehicle(system).home
                assert (home.lat, home.lon) == pytest.approx((origins[system]["lat"], origins[system]["lon"]),
                                                             abs=1e-7)
                assert not peer.position(system).has_fix(time.monotonic())
    assert parse("--no-fix", "2.5").no_fix == 2.5 and fault_script(parse("--no-fix", "2.5")).no_fix_s == 2.5


@pytest.mark.parametrize("argv, message", [
    (["--count", "0"], "--count: expected a positive integer, got '0'"),
    (["--loss", "2"], "--loss: expected a probability in 0..1, got '2'"),
    (["--flavor", "inav"], "--flavor/--flavour: invalid choice: 'inav'"),
    (["--signing-key", "zz"], "--signing-key: the signing key is not 64 hex digits"),
    (["--home", "91,0"], "--home: home lat: 91.0 is not a valid lat"),
    (["--nack-item", "3"], "--nack-item: '3' is not K:CODE"),
    (["--nack-item", "3:accepted"], "--nack-item: 'accepted' is not an error code"),
    (["--nack-item", "3:zz"], "--nack-item: expected a MAV_MISSION_RESULT name or number, got 'zz'"),
    (["--home", "1,2,x"], "--home: expected a number, got 'x'"),
    (["--drop", "NOPE"], "'NOPE' is not a MAVLink message name"),  # issue 11: no silent never-firing drop
    (["--base-port", "70000"], "--base-port: expected a port in 0..65535, got '70000'"),
    (["--count", "3", "--base-port", "65534"], "base port: 65534 + 3 peers runs past port 65535"),
    (["--count", "3", "--first-system-id", "254"], "system ids: 254..256 do not fit in 1..255"),
    (["--scenario", "simulation-2", "--home", "1,2"], "--home and --scenario: give one"),
    (["--scenario", "simulation-2", "--count", "2", "--first-system-id", "15"],
     "--scenario simulation-2: no drone has system id 16 (vehicles 15..16)"),
    (["--no-fix", "-1"], "--no-fix: expected a non-negative finite number, got '-1'"),
])
def test_bad_input_is_one_line_and_exit_2(capsys, argv, message):
    try:
        code = main(["sim", *argv])
    except SystemExit as exc:  # argparse errors exit from inside the parser
        code = exc.code
    err = capsys.readouterr().err
    assert code == 2
    assert message in err and err.count("\n") == 1 and "Traceback" not in err


def test_a_port_in_use_is_one_line_and_exit_2(capsys):
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as taken:
        taken.bind(("127.0.0.1", 0))
        port = taken.getsockname()[1]
        assert main(["sim", "--base-port", str(port), "--duration", "0"]) == 2
    err = capsys.readouterr().err
    assert f"cannot open udp port {port}" in err and err.count("\n") == 1


def test_a_timed_run_prints_the_endpoints_and_a_summary(capsys):
    assert main(["sim", "--count", "2", "--flavor", "ardupilot", "--base-port", "0", "--duration", "0.2"]) == 0
    out = capsys.readouterr().out
    assert "udpout:127.0.0.1:" in out and "udpout://127.0.0.1:" in out
    assert "system 1: 0 uploads accepted, mission/fence/rally items 1/0/0" in out  # ArduPilot keeps home
    assert "system 2:" in out


def _free_udp_ports(count: int) -> int:
    """A base port with ``count`` consecutive free UDP ports (checked by binding them)."""
    for _ in range(50):
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
            probe.bind(("127.0.0.1", 0))
            base = probe.getsockname()[1]
        if base + count > 65535:
            continue
        socks = []
        try:
            for port in range(base, base + count):
                s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                socks.append(s)
                s.bind(("127.0.0.1", port))
            return base
        except OSError:
            continue
        finally:
            for s in socks:
                s.close()
    raise RuntimeError("no consecutive free UDP ports")


def _heartbeats_from(port: int, systems: set[int], timeout: float = 10.0) -> dict[int, int]:
    """Greet the port as a GCS until HEARTBEATs from all ``systems`` came back: {system: MAV_AUTOPILOT}."""
    mav = new_mav(255, 190)
    seen: dict[int, int] = {}
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.connect(("127.0.0.1", port))
        sock.settimeout(0.1)
        deadline = time.monotonic() + timeout
        while set(seen) < systems and time.monotonic() < deadline:
            sock.send(mav.heartbeat_encode(6, 8, 0, 0, 0).pack(mav))
            try:
                data = sock.recv(65535)
            except (socket.timeout, ConnectionRefusedError):
                continue
            for m in mav.parse_buffer(data) or ():
                if m.get_type() == "HEARTBEAT":
                    seen[m.get_srcSystem()] = m.autopilot
    return seen


@pytest.mark.parametrize("shared", [False, True], ids=["own-ports", "shared-port"])
def test_zsp_sim_runs_in_the_foreground_until_ctrl_c(shared):
    base = _free_udp_ports(2)
    proc = start_zsp_sim("--count", "2", "--flavor", "px4", "--base-port", str(base),
                         *(["--shared-port"] if shared else []))
    try:
        if shared:
            assert _heartbeats_from(base, {1, 2}) == {1: 12, 2: 12}
        else:
            assert [_heartbeats_from(base + i, {i + 1}) for i in range(2)] == [{1: 12}, {2: 12}]
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0, err
    assert "system 1:" in out and "system 2:" in out and "Traceback" not in err
