"""``zsp fly``'s command line: its bad input is one line and exit 2, before anything is planned or sent; and a
whole run on simulated vehicles, to the end."""

from __future__ import annotations

import json
import math
import socket
import time
from datetime import datetime, timedelta, timezone

import pytest
from matplotlib.image import imread
from pymavlink import mavutil

from _deconflict_fixtures import grid_data
from _gateway_fixtures import takeoffs
from _watched import planned_batteries, read_tlog, scenario_document
from sitl_stubs.failsafe import AUTO as AUTO_MODE
from sitl_stubs.peer import Peer
from zsp.cli import main
from zsp.deconfliction import deconflict_scenario
from zsp.plot_flown import FILE_NAME
from zsp.scenario import load_scenario


@pytest.mark.parametrize("monitor, message", [
    ({"response": "fly"}, "monitor.response: expected one of ['alert', 'hold', 'return', 'land'], got 'fly'"),
    ({"rate_hz": 100}, "monitor.rate_hz: must be within [0.2, 50] Hz, got 100.0"),
    ({"rate": 5}, "monitor.rate: unknown field; allowed are ['rate_hz', 'response']"),
])
def test_a_bad_monitor_section_is_one_line(tmp_path, capsys, monitor, message):
    path = tmp_path / "grid.json"
    path.write_text(json.dumps({**scenario_document(), "monitor": monitor}))
    assert main(["fly", str(path), "--link", "a=udpout:127.0.0.1:9", "--link", "b=udpout:127.0.0.1:9"]) == 2
    err = capsys.readouterr().err.splitlines()
    assert err == [f"zsp fly: error: {path}: {message}"]


def test_until_must_be_positive(capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["fly", "simulation-2", "--until", "-5"])
    assert exit_.value.code == 2 and "argument --until" in capsys.readouterr().err


def test_web_must_be_a_port(capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["fly", "simulation-2", "--web", "70000"])
    assert exit_.value.code == 2 and "argument --web: expected a port in 0..65535, got '70000'" in capsys.readouterr().err


def test_a_taken_web_port_is_one_line_before_anything_is_sent(tmp_path, capsys):
    path = tmp_path / "grid.json"
    path.write_text(json.dumps(scenario_document()))
    start = (datetime.now(timezone.utc) + timedelta(hours=1)).strftime("%Y-%m-%dT%H:%M:%SZ")
    with socket.create_server(("127.0.0.1", 0)) as taken:
        port = taken.getsockname()[1]
        assert main(["fly", str(path), "--deconflict", "--start", start, "--link", "a=udpout:127.0.0.1:9", "--link",
                     "b=udpout:127.0.0.1:9", "--web", str(port), "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.splitlines()
    assert err[-1].startswith(f"zsp fly: error: --web {port}: cannot listen on 127.0.0.1:{port}: "), err
    assert not list(tmp_path.glob("*.tlog"))                      # nothing was opened, let alone sent


#: A short plan for a flight at the wall clock's pace: two drones, one 110 m street each, at 20 m.
SHORT = [{"id": "a", "system_id": 1, "origin": "0-0", "destination": "0-1", "flavour": "ardupilot"},
         {"id": "b", "system_id": 2, "origin": "1-0", "destination": "1-1", "flavour": "ardupilot"}]
#: s from the command to the plan's time 0: its planning, upload, verify and clock measurement.
LEAD_S = 15


def test_zsp_fly_flies_a_short_plan_on_simulated_vehicles_to_the_end(tmp_path, capsys):
    """``zsp fly`` as typed, against two simulated ArduCopters over loopback UDP at the wall clock's pace
    (a sped-up vehicle's UTC runs ahead of ours, as ArduPilot SITL's --speedup does: its plan's times would
    not be its own), until both have landed and disarmed: exit 0, a tlog per vehicle pymavlink reads,
    conformance.json as zsp.flying.conformance_report documents it, the picture, the table on stdout."""
    document = {**grid_data(2, 2, spacing_deg=0.001, beta=0.2, layers=(("low", 20.0),), drones=SHORT),
                "monitor": {"response": "hold"}}
    path = tmp_path / "short.json"
    path.write_text(json.dumps(document))
    scenario = load_scenario(document)
    result, _ = deconflict_scenario(scenario)
    placements = {p.request.id: p for p in result.placed}
    out = tmp_path / "flown"
    with Peer("ardupilot", system_id=(1, 2), home=takeoffs(document),
              battery=planned_batteries(scenario, placements)) as peer:
        start = datetime.fromtimestamp(math.ceil(time.time()) + LEAD_S, timezone.utc)
        code = main(["fly", str(path), "--deconflict", "--start", start.strftime("%Y-%m-%dT%H:%M:%SZ"),
                     "--link", f"a={peer.url}", "--link", f"b={peer.url}", "--out", str(out)])
        modes = {system: peer.launch(system).mode for system in (1, 2)}
    captured = capsys.readouterr()
    assert code == 0, captured.err
    report = json.loads((out / "conformance.json").read_text())
    assert (report["scenario"], report["policy"]) == ("grid", "hold")
    assert sorted(d["drone"] for d in report["drones"]) == ["a", "b"]                 # in the order they started
    for drone in report["drones"]:
        assert drone["state"] == "ended" and drone["response"] is None and drone["battery_fault"] is None
        assert [(t["from"], t["to"]) for t in drone["transitions"]] == [("planned", "conforming"),
                                                                       ("conforming", "ended")]
        assert set(drone["seconds"]) == {"planned", "conforming", "nonconforming", "contingent"}
        assert drone["conforming_share"] == 1.0 and drone["out_s"] < 1.0
        placement = placements[drone["drone"]]
        assert [leg["kind"] for leg in drone["legs"]] == [getattr(leg.kind, "value", leg.kind)
                                                          for leg in placement.chosen.legs]
        for leg, window in zip(drone["legs"], _windows(placement, start)):
            assert leg["reached_utc"] is not None
            assert leg["lateness_s"] == pytest.approx(leg["reached_utc"] - window["modal"], abs=1e-3)
        log = read_tlog(out / f"{drone['drone']}.tlog")
        kinds = {m.get_type() for _, m in log}
        assert {"HEARTBEAT", "GLOBAL_POSITION_INT", "MISSION_ITEM_REACHED", "COMMAND_LONG", "COMMAND_ACK"} <= kinds
        assert all(m.get_srcSystem() in (drone["system_id"], 255) for _, m in log)
        landed = [t for t, m in log if m.get_type() == "HEARTBEAT" and m.get_srcSystem() == drone["system_id"]
                  and not m.base_mode & mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED]
        assert landed[-1] >= drone["transitions"][-1]["t_utc"] - 0.01
    assert modes == {1: AUTO_MODE, 2: AUTO_MODE}                           # flown as planned, never commanded
    height, width, _ = imread(out / FILE_NAME).shape                       # the picture of planned against flown
    assert width > height > 0
    table = captured.out[captured.out.index("conformance"):]
    assert all(line in table for line in ("a", "b", "ended", "100.0 %"))


def _windows(placement, start) -> list[dict]:
    """Per leg, its modal exit (UTC s), from the placement's own fuzzy times."""
    return [{"modal": start.timestamp() + float(times[1].modal)} for times in placement.times()]


def test_zsp_fly_interrupted_writes_what_it_watched_and_says_what_it_left(tmp_path, capsys, monkeypatch):
    """Ctrl-C as b's departure comes, a in the air: exit 130, one line saying b was stopped on the ground and a
    left flying, and the record of what was watched until then (tlogs, conformance.json, the picture) written."""
    drones = [SHORT[0], {**SHORT[1], "departure_s": 8}]
    document = grid_data(2, 2, spacing_deg=0.001, beta=0.2, layers=(("low", 20.0),), drones=drones)
    path = tmp_path / "short.json"
    path.write_text(json.dumps(document))
    out = tmp_path / "flown"

    def ctrl_c_as_b_departs(drone, move):
        if drone == "b":
            raise KeyboardInterrupt
        return f"{drone} {move}"
    monkeypatch.setattr("zsp.commands.fly.transition_line", ctrl_c_as_b_departs)
    with Peer("ardupilot", system_id=(1, 2), home=takeoffs(document)) as peer:
        start = datetime.fromtimestamp(math.ceil(time.time()) + LEAD_S, timezone.utc)
        code = main(["fly", str(path), "--deconflict", "--start", start.strftime("%Y-%m-%dT%H:%M:%SZ"),
                     "--link", f"a={peer.url}", "--link", f"b={peer.url}", "--out", str(out)])
        armed = {system: peer.launch(system).armed for system in (1, 2)}
    said = capsys.readouterr().err.strip().splitlines()[-1]
    assert code == 130 and said.startswith("zsp: interrupted: "), said
    assert "a: interrupted while flying: watched, left as it is" in said and "b: stopped on the ground" in said
    assert armed == {1: True, 2: False}
    [drone] = json.loads((out / "conformance.json").read_text())["drones"]      # b never left: not in the record
    assert drone["drone"] == "a" and [t["to"] for t in drone["transitions"]] == ["conforming"]
    assert (out / FILE_NAME).is_file() and read_tlog(out / "a.tlog")
