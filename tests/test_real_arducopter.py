"""The real-firmware tier: what we claim about a vehicle, checked on ArduPilot's own ArduCopter (SITL).

Runs where the binary is (``ARDUPILOT_SITL``, default ``../shared/sitl/arducopter`` beside the
project) and a private network namespace can be made; skipped elsewhere with a line saying how to
build one. ``make test-sitl`` runs only this tier (``pytest -m sitl``).
"""

from __future__ import annotations

import pytest

from _real_sitl import real_copter, require_sitl, table_row
from missions.items import MissionType
from missions.qgc_plan import read_qgc_plan
from zsp.cli import main
from zsp.scenario import load_scenario

pytestmark = [pytest.mark.sitl, pytest.mark.timeout(240)]

require_sitl()

#: simulation-2's streets are in Aguascalientes; its layers are above home, here the ground's height.
GROUND_AMSL_M = 1880.0
DRONE = "drone-001"


def _origin(scenario_name: str, drone_id: str) -> tuple[float, float, float]:
    scenario = load_scenario(scenario_name)
    drone = next(d for d in scenario.drones if d.id == drone_id)
    node = scenario.network.graph.nodes[(drone.layer, drone.origin)]
    return node["lat"], node["lon"], GROUND_AMSL_M


@pytest.fixture(scope="module")
def copter():
    with real_copter(home=_origin("simulation-2", DRONE), speedup=5) as vehicle:
        yield vehicle


def test_upload_verifies_and_switches_the_fence_on(copter, capsys, tmp_path):
    code = main(["upload", "simulation-2", "--drone", DRONE, "--link", f"{DRONE}={copter.url}"])
    out = capsys.readouterr().out
    assert code == 0, out
    assert table_row(out, DRONE)[6:8] == ["yes", "new"], out  # verified, holds
    assert main(["params", copter.url, "FENCE_ENABLE", "FENCE_TYPE"]) == 0
    params = capsys.readouterr().out
    assert table_row(params, "FENCE_ENABLE")[2] == "1", params     # index, name, value, ...
    assert table_row(params, "FENCE_TYPE")[2] == "4", params       # the polygon fence (AC_FENCE_TYPE_POLYGON)



def test_download_reads_back_what_was_uploaded(copter, capsys, tmp_path):
    assert main(["upload", "simulation-2", "--drone", DRONE, "--link", f"{DRONE}={copter.url}"]) == 0
    capsys.readouterr()
    path = tmp_path / "back.plan"
    assert main(["download", copter.url, "--out", str(path)]) == 0
    mission = read_qgc_plan(path)
    assert mission.of_type(MissionType.MISSION) and mission.of_type(MissionType.FENCE)


def test_clear_all_empties_every_plan(copter, capsys, tmp_path):
    # ArduCopter acks MISSION_CLEAR_ALL of MAV_MISSION_TYPE_ALL MAV_MISSION_UNSUPPORTED: zsp clears each type
    assert main(["upload", "simulation-2", "--drone", DRONE, "--link", f"{DRONE}={copter.url}"]) == 0
    capsys.readouterr()
    assert main(["clear", copter.url, "--type", "all"]) == 0, capsys.readouterr().err
    assert main(["download", copter.url, "--out", str(tmp_path / "empty.plan")]) == 0
    assert "0 mission items, 0 fence items, 0 rally items" in capsys.readouterr().out
