"""The real-firmware tier: the home check on ArduPilot's own ArduCopter (SITL), one boot for the file.

What gateway.home says of ArduPilot, checked on the real one: before its EKF has an origin it accepts
``MAV_CMD_REQUEST_MESSAGE`` for ``HOME_POSITION`` and sends none; then it tells the home it was started
at, and stands there. ``zsp upload`` then refuses a mission whose origin is a kilometre from it, with
nothing uploaded, and uploads the one that starts where it stands.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from pyproj import Geod

import planner
from _real_sitl import real_copter, require_sitl, table_row
from gateway.driver import transfer, wait_vehicle
from gateway.home import HomeCheck, HomeResult, ReadHome
from gateway.link import Link
from gateway.protocol import Download
from missions.items import Home, MissionType
from zsp.cli import main
from zsp.scenario import load_scenario

pytestmark = [pytest.mark.sitl, pytest.mark.timeout(240)]

require_sitl()

SCENARIOS = Path(planner.__file__).parent / "data" / "scenarios"
#: simulation-2's streets are in Aguascalientes; its layers are above home, here the ground's height.
GROUND_AMSL_M = 1880.0
DRONE = "drone-001"
#: A drone of simulation-2 whose origin is about a kilometre from drone-001's.
FAR_DRONE = "drone-009"


def _origin(drone_id: str) -> tuple[float, float]:
    scenario = load_scenario("simulation-2")
    drone = next(d for d in scenario.drones if d.id == drone_id)
    node = scenario.network.graph.nodes[(drone.layer, drone.origin)]
    return node["lat"], node["lon"]


@pytest.fixture(scope="module")
def copter():
    with real_copter(home=(*_origin(DRONE), GROUND_AMSL_M), speedup=5) as vehicle:
        yield vehicle


def _read_home(url: str, wait_s: float) -> ReadHome:
    with Link(url) as link:
        info = wait_vehicle(link, 1, timeout=30.0)
        machine = ReadHome(Home(*_origin(DRONE)), vehicle=info.address, own=link.own, check=HomeCheck(wait_s=wait_s))
        transfer(link, machine)
    return machine


def test_it_accepts_the_request_and_sends_no_home_until_it_has_one_then_tells_where_it_was_started(copter):
    early = _read_home(copter.url, 1.0)                 # its first seconds: no EKF origin, so no home
    assert early.outcome.result is HomeResult.NO_HOME, early.outcome.message
    assert "HOME_POSITION asked 2 times: accepted, none sent" in early.outcome.message
    later = _read_home(copter.url, 60.0)
    outcome = later.outcome
    assert outcome.result is HomeResult.AT_TAKEOFF, outcome.message
    assert outcome.home_m < 0.05 and outcome.position_m < 1.0, outcome.message   # the --home it was started at
    lat, lon = later.reading.home
    _, _, metres = Geod(ellps="WGS84").inv(lon, lat, copter.home[1], copter.home[0])
    assert metres < 0.05


def test_a_mission_a_kilometre_away_is_refused_with_nothing_uploaded_and_one_at_its_home_uploads(copter, capsys,
                                                                                                 tmp_path):
    document = json.loads((SCENARIOS / "simulation-2.json").read_text())
    document["network"]["file"] = str((SCENARIOS / document["network"]["file"]).resolve())
    document["no_fly"] = str((SCENARIOS / document["no_fly"]).resolve())
    far = next(d for d in document["drones"] if d["id"] == FAR_DRONE)
    for drone in document["drones"]:
        if drone["id"] == DRONE:
            drone["origin"] = far["origin"]                 # the same drone and vehicle, its takeoff moved
    _, _, apart = Geod(ellps="WGS84").inv(*reversed(_origin(DRONE)), *reversed(_origin(FAR_DRONE)))
    assert 800 < apart < 1500
    path = tmp_path / "moved.json"
    path.write_text(json.dumps(document))
    code = main(["upload", str(path), "--drone", DRONE, "--link", f"{DRONE}={copter.url}"])
    captured = capsys.readouterr()
    assert code == 1, captured.out
    [line] = [line for line in captured.err.splitlines() if line.startswith("zsp upload:")]
    stands = float(line.split("it stands ")[1].split(" m")[0])
    assert stands == pytest.approx(apart, abs=1.0) and "--allow-home-offset" in line
    with Link(copter.url) as link:
        info = wait_vehicle(link, 1)
        held = transfer(link, Download(MissionType.MISSION, vehicle=info.address))
    assert held.result.ok and len(held.items) == 1          # its home item only: nothing was uploaded
    code = main(["upload", "simulation-2", "--drone", DRONE, "--link", f"{DRONE}={copter.url}"])
    out = capsys.readouterr().out
    assert code == 0, out
    assert table_row(out, DRONE)[6:8] == ["yes", "new"], out
    assert "at its takeoff point: position" in " ".join(out.split())
