"""Issue 15's first "done when": ``zsp upload`` with verification exits 0 against the ArduPilot flavour
of ``zsp sim`` with every download rule on, and the same upload fails the old byte-for-byte comparison.

``zsp sim`` runs as its own process, as a user starts it; the upload is the real command. The mission
the upload built is rebuilt here with the same library calls, and the vehicle's read-back is downloaded
independently (gateway.driver): it is what ArduPilot returns (frame 3 for 6, frame 0 for
DO_CHANGE_SPEED, no acceptance radius, NaN yaw as 0, the NAV_LAND yaw as 1, its own home in item 0),
so the byte-for-byte comparison fails on it while the comparison by meaning passes.
"""

from __future__ import annotations

import math
import signal
import socket
import subprocess

from _gateway_fixtures import start_zsp_sim
from zsp.cli import main
from gateway.driver import transfer, wait_vehicle
from gateway.link import Link
from gateway.protocol import Download
from gateway.verify import compare, compare_items
from missions.items import Command, Flavour, Frame, MissionType
from zsp.jobs import mission_builder, plan_routes
from zsp.scenario import load_scenario

SCENARIO, DRONE = "simulation-2", "drone-001"


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def _start_sim(port: int, flavour: str = "ardupilot") -> subprocess.Popen:
    return start_zsp_sim("--flavor", flavour, "--base-port", str(port), "--scenario", SCENARIO)   # at the takeoff


def _sent_mission():
    """The mission ``zsp upload`` builds for the drone (its job: zsp.jobs)."""
    scenario = load_scenario(SCENARIO)
    route = next(r for r in plan_routes(scenario, "dijkstra") if r.drone.id == DRONE)
    return mission_builder(scenario, route.drone, route.route)(Flavour.ARDUPILOT)


def test_zsp_upload_verifies_against_the_ardupilot_sim_where_byte_for_byte_fails(capsys):
    port = _free_udp_port()
    url = f"udpout:127.0.0.1:{port}"
    sim = _start_sim(port)
    try:
        code = main(["upload", SCENARIO, "--drone", DRONE, "--link", f"{DRONE}={url}"])
        out = capsys.readouterr().out
        assert code == 0, out
        assert "yes" in out  # verified
        with Link(url) as link:
            info = wait_vehicle(link, None)
            read = {t: transfer(link, Download(t, vehicle=info.address)) for t in (MissionType.MISSION,
                                                                                   MissionType.FENCE)}
    finally:
        sim.send_signal(signal.SIGINT)
        sim.communicate(timeout=10)
    sent = _sent_mission()
    mission, fence = read[MissionType.MISSION].items, read[MissionType.FENCE].items
    assert compare(sent.items, mission, flavour=Flavour.ARDUPILOT) is None
    assert compare(sent.fence, fence, flavour=Flavour.ARDUPILOT) is None
    assert compare_items(sent.items, mission) is not None  # the comparison before issue 15 ...
    old = compare_items(sent.items[1:], mission[1:])      # ... fails even with home left out, as issue 15 saw
    assert (old.seq, old.field, old.sent, old.received) == (1, "frame", Frame.GLOBAL_RELATIVE_ALT_INT,
                                                             Frame.GLOBAL_RELATIVE_ALT), str(old)
    # what ArduPilot's storage did to the flight, item by item, and that none of it changed the flight
    takeoff = mission[1]
    assert (sent.items[1].frame, takeoff.frame) == (Frame.GLOBAL_RELATIVE_ALT_INT, Frame.GLOBAL_RELATIVE_ALT)
    assert math.isnan(sent.items[1].param4) and takeoff.param4 == 0.0
    speed = next(i for i in mission if i.command == Command.DO_CHANGE_SPEED)
    assert speed.frame == Frame.GLOBAL and sent.items[speed.seq].frame == Frame.MISSION
    waypoint = next(i for i in mission if i.command == Command.NAV_WAYPOINT and i.seq > 0)
    assert sent.items[waypoint.seq].param2 > 0 and waypoint.param2 == 0.0
    land = next((i for i in mission if i.command == Command.NAV_LAND), None)
    if land is not None:
        assert math.isnan(sent.items[land.seq].param4) and land.param4 == 1.0
    assert [i.command for i in mission] == [i.command for i in sent.items]
    positional = [i.seq for i in sent.items[1:] if i.frame != Frame.MISSION]
    assert [(mission[s].x, mission[s].y) for s in positional] == [(sent.items[s].x, sent.items[s].y)
                                                                   for s in positional]


def test_zsp_upload_verifies_against_the_px4_sim_too(capsys):
    port = _free_udp_port()
    sim = _start_sim(port, "px4")
    try:
        code = main(["upload", SCENARIO, "--drone", DRONE, "--link", f"{DRONE}=udpout:127.0.0.1:{port}"])
    finally:
        sim.send_signal(signal.SIGINT)
        out, _ = sim.communicate(timeout=10)
    assert code == 0, capsys.readouterr().out
    assert "system 1: 2 uploads accepted" in out   # the mission and its corridor fence
