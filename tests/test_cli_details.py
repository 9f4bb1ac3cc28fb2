"""Issue 11, point 9: the command line's small betrayals, each fixed and tested."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from planner.catalog import scenario_path
from planner.errors import ScenarioError
from planner.airspace.streets import read_streets
from zsp.cli import build_parser, main
from zsp.scenario import load_scenario

STREETS = Path(__file__).parent / "data" / "streets"
ZSP = [sys.executable, "-m", "zsp"]


def _bundled(tmp_path, change=lambda data: None, *, bom=False) -> Path:
    base = scenario_path("simulation-1")
    data = json.loads(base.read_text())
    data["network"]["file"] = str((base.parent / data["network"]["file"]).resolve())
    change(data)
    path = tmp_path / "s.json"
    path.write_bytes((b"\xef\xbb\xbf" if bom else b"") + json.dumps(data).encode())
    return path


def test_format_osm_is_used_for_a_file_whose_name_does_not_tell(tmp_path):
    for source, name in ((STREETS / "west-oakland.osm.bz2", "oakland-extract"), (STREETS / "directions.osm", "d.xml"),
                         (scenario_path("city").parent.parent / "osm" / "aguascalientes.osm.pbf", "ags.data")):
        copy = tmp_path / name
        shutil.copy(source, copy)
        assert read_streets(copy, format="osm", highway="drive").graph.edges == \
            read_streets(source, highway="drive").graph.edges


def test_a_closed_pipe_ends_quietly_with_exit_0():
    process = subprocess.Popen([*ZSP, "plan", "city"], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    process.stdout.close()  # the reader is gone before zsp writes (as `| head -0` would be)
    _, err = process.communicate(timeout=300)
    assert process.returncode == 0 and err == b""


def test_progress_is_silent_when_piped():
    done = subprocess.run([*ZSP, "export", "simulation-1", "--out", "/dev/null/x"], capture_output=True, timeout=300)
    assert done.returncode == 2 and done.stderr.decode().count("\n") == 1  # the one error line, no bar
    done = subprocess.run([*ZSP, "plan", "simulation-1", "--json"], capture_output=True, timeout=300)
    assert done.returncode == 0 and done.stderr == b"" and json.loads(done.stdout)["drones"]


def test_sim_refuses_an_unknown_message_and_takes_mavlinks_spelling(capsys):
    with pytest.raises(SystemExit) as stop:
        build_parser().parse_args(["sim", "--drop", "NOPE"])
    assert stop.value.code == 2 and "'NOPE' is not a MAVLink message name" in capsys.readouterr().err
    args = build_parser().parse_args(["sim", "--drop", "mission_ack:2", "--nack-item", "3:MAV_MISSION_NO_SPACE"])
    assert args.nack_item == (3, 4) and args.drop[0].message == "MISSION_ACK" and args.drop[0].count == 2


def test_a_bad_link_is_refused_when_the_scenario_is_read(tmp_path):
    path = _bundled(tmp_path, lambda data: data["drones"][2].update(link="htp://x"))
    with pytest.raises(ScenarioError, match=r"s\.json: drones\[2\]\.link: link 'htp://x': expected udpin"):
        load_scenario(path)


def test_a_byte_order_mark_is_fine_and_one_drone_is_one_drone(tmp_path, capsys):
    path = _bundled(tmp_path, lambda data: data.update(drones=data["drones"][:1]), bom=True)
    assert main(["plan", str(path)]) == 0
    assert ": 1 drone\n" in capsys.readouterr().out
    geojson = tmp_path / "nofly.geojson"
    geojson.write_bytes(b"\xef\xbb\xbf" + json.dumps({"type": "FeatureCollection", "features": []}).encode())
    path = _bundled(tmp_path, lambda data: data.update(no_fly=str(geojson)))
    assert load_scenario(path).no_fly == ()  # an empty no-fly collection is no volume, not an error


def test_a_number_for_a_text_street_id_gets_a_hint(tmp_path, capsys):
    data = json.loads(scenario_path("simulation-1").read_text())
    origin = data["drones"][0]["origin"]
    path = _bundled(tmp_path, lambda d: d["drones"][0].update(origin=int(origin)))
    assert main(["plan", str(path), "--json"]) == 1
    error = json.loads(capsys.readouterr().out)["drones"][0]["error"]
    assert error == (f"origin node {int(origin)} not in network (the network has {origin!r}: its ids are "
                     f"text, write it as \"{origin}\")")
