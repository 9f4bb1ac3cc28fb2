"""``zsp upload``, ``zsp download``, ``zsp clear`` end to end against sitl peers on loopback."""

from __future__ import annotations

import dataclasses
import gc
import os
import sys
import warnings

import pytest

from zsp.cli import main
from gateway.errors import LinkError
from gateway.link import Link
from gateway.messages import MissionResult
from gateway.verify import compare
from missions.items import Flavour, MissionType
from missions.qgc_plan import read_qgc_plan
from missions.wpl import read_wpl
from gateway.fleet import Target, upload_fleet
from sitl_stubs.faults import FaultScript
from _gateway_fixtures import mission, takeoffs

KEY = bytes(range(100, 132))
BEAT = 0.05
#: Where simulation-1's vehicles stand: at their drones' takeoff points, by system id.
AT = takeoffs("simulation-1")


def _one_line_error(capsys, code: int) -> str:
    captured = capsys.readouterr()
    assert code == 2
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in captured.err
    return lines[0]


def test_upload_a_mixed_fleet_from_links_given_and_in_the_scenario(sitl_peer, scenario_file, capsys):
    px4 = sitl_peer("px4", system_id=[1, 2], heartbeat_period_s=BEAT, home=AT)
    ardupilot = sitl_peer("ardupilot", system_id=3, heartbeat_period_s=BEAT, home=AT)
    path = scenario_file({"drone-003": ardupilot.url})
    code = main(["upload", str(path), "--route", "pareto:1", "--drone", "drone-001", "--drone", "drone-002",
                 "--drone", "drone-003", "--link", f"drone-001={px4.url}", "--link", f"drone-002={px4.url}"])
    out = capsys.readouterr().out
    assert code == 0, out
    for drone in ("drone-001", "drone-002", "drone-003"):
        assert drone in out
    assert out.count("yes") == 3
    assert "planned flights" in out and out.count("iris-plus") == 3 and "45.3" in out   # ETA and energy per drone
    stored = px4.stored(system_id=1)
    assert stored and stored[0].command == 22                       # PX4: the takeoff is item 0
    assert ardupilot.stored()[1].command == 22                      # ArduPilot: home first
    assert len(px4.stored(MissionType.FENCE, system_id=2)) >= 3     # the corridor fence went too


def test_upload_exit_code_says_a_drone_failed(sitl_peer, scenario_file, capsys):
    good = sitl_peer("px4", heartbeat_period_s=BEAT, home=AT)
    bad = sitl_peer("px4", system_id=2, heartbeat_period_s=BEAT, home=AT,
                    faults=FaultScript(nack_item=(1, int(MissionResult.UNSUPPORTED_FRAME))))
    code = main(["upload", str(scenario_file()), "--drone", "drone-001", "--drone", "drone-002",
                 "--link", f"drone-001={good.url}", "--link", f"drone-002={bad.url}", "--no-verify"])
    out = capsys.readouterr().out
    assert code == 1
    assert "MAV_MISSION_UNSUPPORTED_FRAME" in out and good.stored(system_id=1)


@pytest.mark.parametrize(("options", "holds"), [([], "previous"), (["--keep-partial"], "partial")])
def test_upload_says_which_mission_a_vehicle_holds_after_a_failed_upload(sitl_peer, scenario_file, capsys,
                                                                         options, holds):
    peer = sitl_peer("ardupilot", heartbeat_period_s=BEAT, home=AT,
                     faults=FaultScript(nack_item=(3, int(MissionResult.INVALID_PARAM7))))
    old = mission(Flavour.ARDUPILOT, 2)
    assert upload_fleet([Target("drone-001", peer.url, 1, old)])[0].ok
    code = main(["upload", str(scenario_file({"drone-001": peer.url})), "--drone", "drone-001", *options])
    out = capsys.readouterr().out
    assert code == 1 and "MAV_MISSION_INVALID_PARAM7" in out
    row = next(line for line in out.splitlines() if "drone-001" in line)
    assert f" {holds} " in row, out
    assert (compare(old.items, peer.stored(), flavour=Flavour.ARDUPILOT) is None) is (holds == "previous")


def test_upload_with_a_signing_key_file(sitl_peer, scenario_file, tmp_path, capsys):
    peer = sitl_peer("ardupilot", signing_key=KEY, heartbeat_period_s=BEAT, home=AT)
    key_file = tmp_path / "key.bin"
    key_file.write_bytes(KEY)
    code = main(["upload", str(scenario_file({"drone-001": peer.url})), "--drone", "drone-001",
                 "--signing-key", str(key_file)])
    assert code == 0, capsys.readouterr().out
    assert peer.stored() and peer.stats.refused == 0


@pytest.mark.parametrize(("argv", "needle"), [
    (["--link", "drone-999=udpout:127.0.0.1:5"], "drone 'drone-999' is not in scenario"),
    (["--drone", "drone-001"], "no link for drone drone-001: give --link DRONE=URL"),
    (["--link", "drone-001=udpout:127.0.0.1:5", "--link", "drone-001=udpout:127.0.0.1:6"],
     "--link: drone 'drone-001' is given two links"),
    (["--link", "drone-001=udpout:127.0.0.1:0", "--drone", "drone-001"], "port 0 is not in 1..65535"),
    (["--link", "drone-001=udpout:127.0.0.1:5", "--drone", "drone-001", "--signing-key", "abc"],
     "signing key 'abc': neither 64 hex digits nor a readable key file"),
    (["--link", "drone-001=udpout:127.0.0.1:5", "--drone", "drone-001", "--allow-unsigned"],
     "--allow-unsigned needs --signing-key"),
    (["--link", "drone-001=udpout:127.0.0.1:5", "--drone", "drone-001", "--backend", "mavsdk",
      "--signing-key", "00" * 32], "the mavsdk backend cannot sign"),
])
def test_upload_bad_input_is_one_line_and_exit_2(scenario_file, capsys, argv, needle):
    code = main(["upload", str(scenario_file()), *argv])
    assert needle in _one_line_error(capsys, code)


@pytest.mark.parametrize(("argv", "needle"), [
    (["--link", "drone-001"], "expected DRONE=URL"),
    (["--retries", "-1"], "expected a retry count in 0..100, got '-1'"),
    (["--reply-timeout", "0"], "expected a positive finite number, got '0'"),
    (["--backend", "grpc"], "invalid choice: 'grpc'"),
])
def test_upload_bad_options_are_refused_by_the_parser(scenario_file, capsys, argv, needle):
    with pytest.raises(SystemExit) as exit_:
        main(["upload", str(scenario_file()), *argv])
    assert needle in _one_line_error(capsys, exit_.value.code)


def test_download_to_plan_and_waypoints(sitl_peer, tmp_path, capsys):
    peer = sitl_peer("ardupilot", system_id=4, heartbeat_period_s=BEAT)
    plan = mission(Flavour.ARDUPILOT, 12, fence=5, rally=2)
    (report,) = upload_fleet([Target("d", peer.url, 4, plan)])
    assert report.ok
    assert main(["download", peer.url, "--out", str(tmp_path / "d.plan"), "--system", "4"]) == 0
    assert main(["download", peer.url, "--out", str(tmp_path / "d.waypoints")]) == 0
    out = capsys.readouterr().out
    assert "system 4 (ardupilot): 12 mission items and home, 5 fence items, 2 rally items" in out
    from_plan = read_qgc_plan(tmp_path / "d.plan")
    from_wpl = read_wpl(tmp_path / "d.waypoints")
    for back in (from_plan, from_wpl):
        assert back.flavour is Flavour.ARDUPILOT
        assert compare(plan.real_items, back.real_items, flavour=Flavour.ARDUPILOT) is None
    # A .plan keeps fence polygons as lat/lon vertices and rally points as positions.
    assert [(i.command, i.param1, i.x, i.y) for i in from_plan.fence] == [(i.command, i.param1, i.x, i.y)
                                                                         for i in plan.fence]
    assert [(i.x, i.y) for i in from_plan.rally] == [(i.x, i.y) for i in plan.rally]


def test_download_writes_what_was_sent_not_its_float32_widening(sitl_peer, tmp_path, capsys):
    peer = sitl_peer("ardupilot", heartbeat_period_s=BEAT)
    plan = mission(Flavour.ARDUPILOT, 3)
    plan = dataclasses.replace(plan, items=tuple(dataclasses.replace(item, z=59.45) if item.seq else item
                                                 for item in plan.items))
    (report,) = upload_fleet([Target("d", peer.url, 1, plan)])
    assert report.ok
    assert main(["download", peer.url, "--out", str(tmp_path / "d.waypoints")]) == 0
    rows = [line.split("\t") for line in (tmp_path / "d.waypoints").read_text().splitlines()[2:]]
    assert {row[10] for row in rows} == {"59.45"}                            # the altitude column
    assert main(["clear", peer.url, "--type", "all"]) == 0
    assert main(["download", peer.url, "--out", str(tmp_path / "empty.plan")]) == 0
    assert "0 mission items, 0 fence items, 0 rally items" in capsys.readouterr().out


def test_download_bad_suffix_and_no_vehicle(sitl_peer, tmp_path, capsys):
    code = main(["download", "udpout:127.0.0.1:9", "--out", str(tmp_path / "x.json")])
    assert "must end in .plan or .waypoints" in _one_line_error(capsys, code)
    peer = sitl_peer("px4", heartbeat_period_s=BEAT)
    code = main(["download", peer.url, "--out", str(tmp_path / "x.plan"), "--system", "9",
                 "--discovery-timeout", "0.3"])
    captured = capsys.readouterr()
    assert code == 1 and "no HEARTBEAT from system 9" in captured.err and not (tmp_path / "x.plan").exists()


def test_clear_each_type(sitl_peer, capsys):
    peer = sitl_peer("px4", heartbeat_period_s=BEAT)
    upload_fleet([Target("d", peer.url, 1, mission(Flavour.PX4, 6, fence=4, rally=2))])
    assert main(["clear", peer.url, "--type", "rally"]) == 0
    assert peer.stored(MissionType.RALLY) == () and len(peer.stored(MissionType.FENCE)) == 4
    assert main(["clear", peer.url]) == 0
    assert peer.stored() == () and len(peer.stored(MissionType.FENCE)) == 4
    assert main(["clear", peer.url, "--type", "all"]) == 0
    assert peer.stored(MissionType.FENCE) == ()
    assert "system 1: all cleared" in capsys.readouterr().out


def test_clear_all_on_ardupilot_clears_each_type(sitl_peer, capsys):
    # ArduPilot acks MISSION_CLEAR_ALL of MAV_MISSION_TYPE_ALL MAV_MISSION_UNSUPPORTED: one clear per type instead
    peer = sitl_peer("ardupilot", heartbeat_period_s=BEAT)
    upload_fleet([Target("d", peer.url, 1, mission(Flavour.ARDUPILOT, 6, fence=4, rally=2))])
    assert main(["clear", peer.url, "--type", "all"]) == 0
    assert peer.stored() == ()                                               # its home gone too, as ArduCopter's
    assert peer.stored(MissionType.FENCE) == () and peer.stored(MissionType.RALLY) == ()
    assert "system 1: all cleared" in capsys.readouterr().out


def test_clear_refused_by_a_signed_vehicle_exits_1(sitl_peer, capsys):
    peer = sitl_peer("px4", signing_key=KEY, heartbeat_period_s=BEAT)
    code = main(["clear", peer.url, "--reply-timeout", "0.1", "--retries", "1"])
    assert code == 1 and "clear timed out" in capsys.readouterr().err


@pytest.mark.parametrize(("folder", "needle"), [("missing", "does not exist"), ("read-only", "is not writable"),
                                                ("taken", "is a directory, not a file")])
def test_download_refuses_an_unusable_out_directory_before_connecting(tmp_path, capsys, folder, needle):
    out = tmp_path / folder / "x.plan"
    if folder == "read-only":
        out.parent.mkdir(mode=0o500)
    if folder == "taken":
        out.mkdir(parents=True)
    if folder == "read-only" and os.access(out.parent, os.W_OK):
        pytest.skip("running as a user who can write anywhere")
    # No vehicle listens on port 9: had it connected, it would wait 30 s for a HEARTBEAT and exit 1.
    code = main(["download", "udpout:127.0.0.1:9", "--out", str(out), "--discovery-timeout", "30"])
    assert needle in _one_line_error(capsys, code) and out.exists() is (folder == "taken")


@pytest.mark.parametrize(("content", "needle"), [
    (b"abc", "this one has 3 bytes that are neither"),
    (b"zz" * 32, "this one has 64 bytes that are neither"),
    (KEY.hex().encode() + b"00", "this one has 66 bytes that are neither"),
])
def test_clear_with_a_bad_key_file_is_one_line_and_exit_2(tmp_path, capsys, content, needle):
    key_file = tmp_path / "bad.key"
    key_file.write_bytes(content)
    code = main(["clear", "udpout:127.0.0.1:9", "--signing-key", str(key_file), "--discovery-timeout", "30"])
    line = _one_line_error(capsys, code)
    assert str(key_file) in line and needle in line


def test_clear_over_a_link_that_cannot_open_is_one_line_and_exit_1(capsys):
    code = main(["clear", "tcp:127.0.0.1:1", "--discovery-timeout", "30"])
    captured = capsys.readouterr()
    assert code == 1 and "Traceback" not in captured.err
    assert captured.err.strip().splitlines() == [captured.err.strip()]
    assert "link tcp:127.0.0.1:1: cannot open" in captured.err


@pytest.mark.parametrize("command", [["clear"], ["download", "--out", "x.plan"], ["params"]])
@pytest.mark.parametrize("url", ["udpout:nohost.invalid:14550", "tcp:nohost.invalid:5760", "udpin:nohost.invalid:14550"])
def test_a_vehicle_command_on_an_unknown_host_is_bad_input(capsys, tmp_path, monkeypatch, command, url):
    monkeypatch.chdir(tmp_path)
    code = main([command[0], url, *command[1:], "--discovery-timeout", "30"])
    assert f"link {url}: unknown host 'nohost.invalid'" in _one_line_error(capsys, code)


def test_an_upload_to_an_unknown_host_is_refused_before_anything_is_planned(scenario_file, capsys):
    code = main(["upload", str(scenario_file()), "--drone", "drone-001", "--link", "drone-001=udpout:nohost.invalid:5"])
    assert "link udpout:nohost.invalid:5: unknown host 'nohost.invalid'" in _one_line_error(capsys, code)


@pytest.mark.parametrize("url", ["udpin:nohost.invalid:14550", "tcpin:nohost.invalid:5760"])
def test_a_listening_link_on_an_unknown_host_fails_to_open_without_leaking_its_socket(monkeypatch, url):
    unraisable = []  # a socket left open warns in its finalizer, where the warning cannot propagate
    monkeypatch.setattr(sys, "unraisablehook", unraisable.append)
    with warnings.catch_warnings():
        warnings.simplefilter("error", ResourceWarning)
        with pytest.raises(LinkError, match=f"link {url}: cannot open"):
            Link(url).open()
        gc.collect()
    assert [u.exc_value for u in unraisable] == []


def test_the_mavsdk_backend_without_mavsdk_installed_is_one_line_and_exit_2(scenario_file, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "mavsdk", None)  # what an install without the extra sees
    code = main(["upload", str(scenario_file()), "--link", "drone-001=udpout:127.0.0.1:5", "--drone", "drone-001",
                 "--backend", "mavsdk"])
    assert "--backend mavsdk needs the mavsdk package" in _one_line_error(capsys, code)


def test_clear_on_a_shared_link_names_its_vehicles_and_clears_none_without_system(capsys):
    from sitl_stubs.fleet import Fleet

    with Fleet.shared_port(3, "px4", heartbeat_period_s=BEAT) as fleet:
        (peer,) = fleet.peers
        for system in (1, 2, 3):
            upload_fleet([Target(f"d{system}", peer.url, system, mission(Flavour.PX4, 4))])
        code = main(["clear", peer.url])
        line = _one_line_error(capsys, code)
        assert "3 vehicles answer (systems 1, 2, 3)" in line and "--system N" in line
        assert all(len(peer.stored(system_id=s)) == 4 for s in (1, 2, 3))   # nothing was cleared
        assert main(["clear", peer.url, "--system", "2"]) == 0
        assert [len(peer.stored(system_id=s)) for s in (1, 2, 3)] == [4, 0, 4]
