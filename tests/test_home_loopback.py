"""``zsp upload`` reads each vehicle's home before anything else and refuses one that does not stand at its
mission's takeoff point: simulated ArduPilot and PX4 autopilots on loopback UDP, answering as their
firmware does (sitl_stubs.position). Where a vehicle stands is placed here from the drone's origin node
in the planner's network with pyproj's forward geodesic, apart from the code under test (its mission's
home, the gateway's check)."""

from __future__ import annotations

import functools
import math

import pytest
from pyproj import Geod

from gateway.fleet import Target, upload_fleet
from gateway.home import HomeCheck, HomeResult
from missions.items import Home, MissionType
from sitl_stubs.faults import Direction, FaultScript
from zsp.cli import main
from zsp.commands import upload as upload_command
from zsp.scenario import load_scenario
from _gateway_fixtures import HOME, mission

BEAT = 0.05
WGS84 = Geod(ellps="WGS84")


@functools.cache
def _origin(drone_id: str) -> Home:
    """The drone's origin street node in simulation-1, from the planner's network (not its mission's home)."""
    scenario = load_scenario("simulation-1")
    drone = next(d for d in scenario.drones if d.id == drone_id)
    node = scenario.network.graph.nodes[(drone.layer, drone.origin)]
    return Home(node["lat"], node["lon"], 0.0)


def _away(home: Home, metres: float, azimuth: float = 0.0) -> Home:
    lon, lat, _ = WGS84.fwd(home.lon, home.lat, azimuth, metres)
    return Home(lat, lon, home.alt)


def _said(err: str) -> list[str]:
    """The command's own lines on stderr (the progress bars go there too)."""
    return [line for line in err.splitlines() if line.startswith("zsp upload:")]


def _nothing_but_the_read(peer) -> None:
    """The vehicle got message requests only: no transfer began, no parameter was touched."""
    assert peer.history() == [] and [i for i in peer.stored() if i.seq > 0] == []
    assert {entry.name for entry in peer.fault_log(Direction.INBOUND)} == {"COMMAND_LONG"}


@pytest.mark.parametrize("flavour", ["ardupilot", "px4"])
def test_a_vehicle_a_kilometre_from_its_takeoff_point_is_refused_with_one_line(sitl_peer, scenario_file, capsys,
                                                                                 flavour):
    origin = _origin("drone-001")
    peer = sitl_peer(flavour, heartbeat_period_s=BEAT, home=_away(origin, 1000.0, 45.0))
    code = main(["upload", str(scenario_file({"drone-001": peer.url})), "--drone", "drone-001"])
    captured = capsys.readouterr()
    assert code == 1, captured.out
    [line] = _said(captured.err)
    distance = float(line.split("it stands ")[1].split(" m")[0])
    assert distance == pytest.approx(1000.0, abs=0.1)
    assert line == (f"zsp upload: drone 'drone-001' not uploaded: it stands {distance:.1f} m from its mission's "
                    f"takeoff point, more than the 5 m allowed; put it there, or give --allow-home-offset "
                    f"{math.ceil(distance)} to upload anyway")
    row = next(r for r in captured.out.splitlines() if "drone-001" in r)
    assert "not at its takeoff point" in " ".join(captured.out.split()) and " - " in row   # nothing verified
    _nothing_but_the_read(peer)


@pytest.mark.parametrize("flavour", ["ardupilot", "px4"])
def test_a_vehicle_at_its_takeoff_point_uploads_and_the_table_says_how_far_it_stood(sitl_peer, scenario_file,
                                                                                      capsys, monkeypatch, flavour):
    monkeypatch.setenv("COLUMNS", "400")
    peer = sitl_peer(flavour, heartbeat_period_s=BEAT, home=_away(_origin("drone-001"), 3.0, 200.0))
    code = main(["upload", str(scenario_file({"drone-001": peer.url})), "--drone", "drone-001"])
    out = capsys.readouterr().out
    assert code == 0, out
    assert "at its takeoff point: position 3.0 m, home 3.0 m from it (limit 5 m)" in out
    assert peer.stored(MissionType.FENCE)


def test_allow_home_offset_lets_a_vehicle_a_kilometre_away_through(sitl_peer, scenario_file, capsys):
    peer = sitl_peer("ardupilot", heartbeat_period_s=BEAT, home=_away(_origin("drone-001"), 1000.0))
    code = main(["upload", str(scenario_file({"drone-001": peer.url})), "--drone", "drone-001",
                 "--allow-home-offset", "2000"])
    out = capsys.readouterr().out
    assert code == 0, out
    assert "limit 2000 m" in " ".join(out.split()) and len(peer.stored()) > 2


def test_a_smaller_allowance_refuses_a_vehicle_the_default_would_take(sitl_peer, scenario_file, capsys):
    peer = sitl_peer("px4", heartbeat_period_s=BEAT, home=_away(_origin("drone-001"), 3.0))
    code = main(["upload", str(scenario_file({"drone-001": peer.url})), "--drone", "drone-001",
                 "--allow-home-offset", "2"])
    assert code == 1 and "more than the 2 m allowed" in capsys.readouterr().err
    _nothing_but_the_read(peer)


def test_in_a_fleet_the_vehicle_that_is_off_is_refused_and_the_others_upload(sitl_peer, scenario_file, capsys):
    at = sitl_peer("ardupilot", system_id=1, heartbeat_period_s=BEAT, home=_origin("drone-001"))
    off = sitl_peer("px4", system_id=2, heartbeat_period_s=BEAT, home=_away(_origin("drone-002"), 1000.0))
    also = sitl_peer("px4", system_id=3, heartbeat_period_s=BEAT, home=_origin("drone-003"))
    path = scenario_file({"drone-001": at.url, "drone-002": off.url, "drone-003": also.url})
    code = main(["upload", str(path), "--drone", "drone-001", "--drone", "drone-002", "--drone", "drone-003"])
    captured = capsys.readouterr()
    assert code == 1
    [line] = _said(captured.err)
    assert line.startswith("zsp upload: drone 'drone-002' not uploaded: it stands 1000.0 m")
    assert len(at.stored()) > 2 and at.stored(MissionType.FENCE) and also.stored() and also.stored(MissionType.FENCE)
    _nothing_but_the_read(off)


def test_a_vehicle_without_a_home_is_refused_once_the_wait_is_over(sitl_peer, scenario_file, capsys, monkeypatch):
    monkeypatch.setattr(upload_command, "HomeCheck", functools.partial(HomeCheck, wait_s=1.0))   # not the 10 s a user waits
    peer = sitl_peer("ardupilot", heartbeat_period_s=BEAT, home=_origin("drone-001"),
                     faults=FaultScript(no_fix_s=math.inf))
    code = main(["upload", str(scenario_file({"drone-001": peer.url})), "--drone", "drone-001"])
    captured = capsys.readouterr()
    assert code == 1
    [line] = _said(captured.err)
    assert line == ("zsp upload: drone 'drone-001' not uploaded: it told no home position (no GPS fix yet?), so "
                    "where it stands cannot be checked; upload again once it has one")
    assert "HOME_POSITION asked 2 times: accepted, none sent" in " ".join(captured.out.split())
    _nothing_but_the_read(peer)


# --- the library on loopback: both flavours answer as their firmware does, and MAVSDK hears the same -------

CASES = {"at its takeoff point": (0.0, 0.0), "a kilometre off": (1000.0, 0.0), "a fix after 0.6 s": (0.0, 0.6),
         "no fix": (0.0, math.inf)}
EXPECTED = {"at its takeoff point": HomeResult.AT_TAKEOFF, "a kilometre off": HomeResult.TOO_FAR,
            "a fix after 0.6 s": HomeResult.AT_TAKEOFF, "no fix": HomeResult.NO_HOME}


def _uploads(sitl_peer, flavour, backend):
    """Each case's report through ``backend``, one simulated vehicle each."""
    reports = {}
    for case, (metres, no_fix_s) in CASES.items():
        peer = sitl_peer(flavour, home=_away(HOME, metres, 120.0), faults=FaultScript(no_fix_s=no_fix_s))
        [reports[case]] = backend([Target("d", peer.url, 1, mission(flavour, 3))],
                                  home_check=HomeCheck(wait_s=1.5))
    return reports


@pytest.mark.parametrize("flavour", ["ardupilot", "px4"])
def test_each_flavour_answers_the_home_check_as_its_firmware_does(sitl_peer, flavour):
    reports = _uploads(sitl_peer, flavour, upload_fleet)
    assert {case: r.result if not r.ok else HomeResult.AT_TAKEOFF for case, r in reports.items()} == EXPECTED
    assert reports["a kilometre off"].home.offset_m == pytest.approx(1000.0, abs=0.01)
    said = "accepted, none sent" if flavour == "ardupilot" else "denied"   # ArduPilot accepts and sends nothing
    assert f": {said})" in reports["no fix"].error


@pytest.mark.mavsdk
@pytest.mark.parametrize("flavour", ["ardupilot", "px4"])
def test_the_mavsdk_backend_judges_each_vehicle_as_the_native_one_does(sitl_peer, flavour):
    pytest.importorskip("mavsdk")
    from gateway.mavsdk_backend import upload_fleet as mavsdk_upload_fleet

    native, through_mavsdk = _uploads(sitl_peer, flavour, upload_fleet), _uploads(sitl_peer, flavour,
                                                                                  mavsdk_upload_fleet)
    for case in CASES:
        ours, theirs = native[case], through_mavsdk[case]
        assert (ours.ok, ours.result, ours.home.result) == (theirs.ok, theirs.result, theirs.home.result), case
        assert ours.home_offset_m == theirs.home_offset_m, case
        if ours.home.result is not HomeResult.NO_HOME:              # what was asked differs in its wording only
            assert ours.home.message == theirs.home.message, case
