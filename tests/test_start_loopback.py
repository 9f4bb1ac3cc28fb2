"""Deconflicted missions start at their time: planned, built, uploaded over loopback UDP to simulated
ArduPilot and PX4 autopilots, verified, then started by the gateway; each vehicle leaves at its
departure (the ArduPilot on its own NAV_DELAY, the PX4 on the gateway's MISSION_START). The plan's
start is set a few seconds ahead, so the test waits seconds, not the plan's minutes."""

from __future__ import annotations

import json
import math
import re
import time
from datetime import datetime, timedelta, timezone

import pytest

from _conflict_counter import count_conflicts
from _deconflict_fixtures import counter_flights, grid_data
from _gateway_fixtures import takeoffs
from gateway.dialect import mavlink
from gateway.fleet import Target, upload_fleet
from gateway.recovery import Holding
from gateway.messages import CommandAck, CommandLong, Heartbeat, SystemTime, Timesync
from gateway.start import StartResult, StartTiming
from missions.items import Command, Flavour, Mission, MissionType
from missions.start import departure_instant, held_departure, ms_of_day
from sitl_stubs.behaviours import ARDUPILOT
from sitl_stubs.fleet import Fleet
from sitl_stubs.launch import offset_clock
from sitl_stubs.peer import Peer
from zsp.cli import main
from zsp.deconfliction import deconflict_scenario, departure_times
from zsp.jobs import DroneRoute, build_missions
from zsp.scenario import load_scenario

#: How far ahead of now the plan's time 0 is: room for the uploads before the first departure.
LEAD_S = 6.0


def _grid(drones, **extra):
    return {**grid_data(3, 3, spacing_deg=0.004, beta=0.2, drones=drones), **extra}


#: Two drones on parallel streets, leaving between whole seconds, and one head-on with the first.
DRONES = [{"id": "ap", "system_id": 1, "origin": "0-0", "destination": "0-2", "flavour": "ardupilot", "departure_s": 0.25},
          {"id": "px", "system_id": 2, "origin": "2-2", "destination": "2-0", "flavour": "px4", "departure_s": 1.5},
          {"id": "late", "system_id": 3, "origin": "0-2", "destination": "0-0", "flavour": "px4", "departure_s": 0.5}]


def _scenario():
    return load_scenario(_grid(DRONES, deconfliction={"start_time": "2026-12-16T17:00:00Z"}))


#: Where the grid's vehicles stand: at their drones' takeoff points, by system id.
AT = takeoffs(_grid(DRONES))


def test_uploaded_deconflicted_missions_leave_at_their_departures():
    scenario = _scenario()
    result, _ = deconflict_scenario(scenario)
    assert len(result.placed) == 3
    placed = {p.request.id: p for p in result.placed}
    assert placed["late"].delay_s > 0 or placed["late"].candidate != 0   # head-on with "ap": deconflicted
    # The plan's time 0 on a whole second a few seconds from now: the two drones leaving first are flown.
    start = datetime.fromtimestamp(math.ceil(time.time() + LEAD_S), timezone.utc)
    flavours = {d.id: scenario.vehicle(d).flavour for d in scenario.drones}
    departures, late = departure_times(result, start, flavours)
    sep = result.settings.separation
    assert count_conflicts(counter_flights(result), sep.horizontal_m, sep.vertical_m,
                           result.settings.conflict_possibility)["total"] == 0 and late == 0.0
    flown = ["ap", "px"]
    assert placed["ap"].departure_s == 0.25 and placed["px"].departure_s == 1.5   # between whole seconds
    routes = [DroneRoute(_plan(scenario, i), placed[i].chosen.route, None) for i in flown]
    built = {m.drone.id: m.mission for m in build_missions(scenario, routes, departures=departures)}
    assert [i.command for i in built["ap"].real_items[:3]] == [Command.NAV_DELAY, Command.NAV_DELAY, Command.NAV_TAKEOFF]
    assert all(i.command != Command.NAV_DELAY for i in built["px"].items)
    peers = [Peer("ardupilot", system_id=1), Peer("px4", system_id=2)]
    with Fleet(peers) as fleet:
        targets = [Target(i, peer.url, peer.system_ids[0], built[i], departure=departures[i])
                   for i, peer in zip(flown, fleet.peers)]
        began = time.time()
        reports = upload_fleet(targets, start_timing=StartTiming(arm_lead_s=2.0))
        left = {i: peer.launch().departure for i, peer in zip(flown, fleet.peers)}
    for report in reports:
        assert report.ok and report.verified, report.error
        assert report.start.result is StartResult.STARTED and 0 <= report.start.late_s < 0.5
        # its time is the upload's, which ended before the departure it then waited for (the table's "time")
        assert 0 < report.seconds < departures[report.drone].timestamp() - began
    # ArduPilot leaves on its own clock (its NAV_DELAY items); PX4 when MISSION_START arrives.
    assert 0 <= left["ap"].utc - departures["ap"].timestamp() < 0.3
    assert 0 <= left["px"].utc - departures["px"].timestamp() < 0.3
    assert reports[0].start.departed_utc < reports[1].start.departed_utc


def test_a_missed_departure_leaves_no_mission_on_the_vehicle():
    """Uploaded too close to its departure to arm in time: the start is missed, said in plain words,
    and the mission cleared (its NAV_DELAY would hold it until that time tomorrow)."""
    scenario = _scenario()
    result, _ = deconflict_scenario(scenario)
    placed = {p.request.id: p for p in result.placed}
    # both departures passed (ap 2.75 s, px 1.5 s ago): missed however fast the uploads go (a PX4 may start
    # 0.5 s late, so px 0.5 s ahead was missed only when its upload took longer than a second)
    start = datetime.fromtimestamp(time.time() - 3.0, timezone.utc)
    departures, _ = departure_times(result, start, {d.id: scenario.vehicle(d).flavour for d in scenario.drones})
    routes = [DroneRoute(_plan(scenario, i), placed[i].chosen.route, None) for i in ("ap", "px")]
    built = {m.drone.id: m.mission for m in build_missions(scenario, routes, departures=departures)}
    with Fleet([Peer("ardupilot", system_id=1, home=AT), Peer("px4", system_id=2, home=AT)]) as fleet:
        targets = [Target(i, peer.url, peer.system_ids[0], built[i], departure=departures[i])
                   for i, peer in zip(("ap", "px"), fleet.peers)]
        reports = upload_fleet(targets, start_timing=StartTiming(arm_lead_s=2.0))
        stored = [peer.stored() for peer in fleet.peers]
        armed = [peer.launch().armed for peer in fleet.peers]
    for report, held in zip(reports, stored):
        assert report.result is StartResult.MISSED and report.holds[MissionType.MISSION] is Holding.NONE
        assert re.search(r": its departure (is \d+\.\d s away, less than the 9\.\d s it takes to arm and start|passed "
                         r"\d+\.\d s ago): too late to start it on time", report.error), report.error
        assert "-0.0 s" not in report.error and report.error.endswith("its mission was cleared, so that it "
                                                                      "cannot leave at another time")
        assert [i for i in held if i.seq > 0] == []                        # nothing left but an ArduPilot's home
    assert armed == [False, False]


def _plan(scenario, drone_id):
    from planner.planning import DronePlan
    drone = next(d for d in scenario.drones if d.id == drone_id)
    return DronePlan(drone, None)


def test_an_ardupilot_mission_that_does_not_wait_for_the_departure_is_not_uploaded():
    scenario = _scenario()
    result, _ = deconflict_scenario(scenario)
    placed = {p.request.id: p for p in result.placed}
    [built] = build_missions(scenario, [DroneRoute(_plan(scenario, "ap"), placed["ap"].chosen.route, None)])
    departure = datetime.now(timezone.utc) + timedelta(seconds=30)
    with Peer("ardupilot", system_id=1) as peer:
        [report] = upload_fleet([Target("ap", peer.url, 1, built.mission, departure=departure)])
        assert peer.history() == [] and not peer.launch().armed
    assert not report.ok and report.result.value == "mission does not wait for its departure"
    assert "no first NAV_DELAY" in report.error and Flavour.ARDUPILOT.value == "ardupilot"


def _scenario_file(tmp_path, peers):
    path = tmp_path / "grid.json"
    path.write_text(json.dumps(_grid([{**d, "link": peer.url} for d, peer in zip(DRONES, peers)])))
    return str(path)


def test_zsp_upload_deconflict_start_missions_starts_each_at_its_departure(tmp_path, capsys):
    with Fleet([Peer("ardupilot", system_id=1, home=AT), Peer("px4", system_id=2, home=AT)]) as fleet:
        path = _scenario_file(tmp_path, fleet.peers)
        start = datetime.fromtimestamp(math.ceil(time.time() + LEAD_S + 2), timezone.utc)   # planning first
        code = main(["upload", path, "--deconflict", "--start", start.isoformat(), "--start-missions"])
        out = capsys.readouterr().out
        left = [peer.launch().departure for peer in fleet.peers]
        stored = fleet.peers[0].stored()
    assert code == 0, out
    assert "departures" in out and out.count("started") >= 2
    assert 0 <= left[0].utc - (start.timestamp() + 0.25) < 0.3 and 0 <= left[1].utc - (start.timestamp() + 1.5) < 0.3
    assert [i.command for i in stored[1:4]] == [Command.NAV_DELAY, Command.NAV_DELAY, Command.NAV_TAKEOFF]


def test_zsp_upload_refuses_a_departure_already_past_before_sending_anything(tmp_path, capsys):
    with Fleet([Peer("ardupilot", system_id=1, home=AT), Peer("px4", system_id=2, home=AT)]) as fleet:
        path = _scenario_file(tmp_path, fleet.peers)
        assert main(["upload", path, "--deconflict", "--start", "2026-01-01T00:00:00Z"]) == 2
        assert all(peer.history() == [] for peer in fleet.peers)
    assert "the departure is past" in capsys.readouterr().err
    assert main(["upload", path, "--start-missions"]) == 2
    assert "need --deconflict" in capsys.readouterr().err


def test_zsp_upload_refuses_a_departure_beyond_what_the_start_item_holds(tmp_path, capsys):
    with Fleet([Peer("ardupilot", system_id=1, home=AT), Peer("px4", system_id=2, home=AT)]) as fleet:
        path = _scenario_file(tmp_path, fleet.peers)
        tomorrow = datetime.fromtimestamp(math.ceil(time.time() + 24 * 3600), timezone.utc)
        assert main(["upload", path, "--deconflict", "--start", tomorrow.isoformat()]) == 2
        assert all(peer.history() == [] for peer in fleet.peers)
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and f"{tomorrow:%Y-%m-%d}" in err
    assert "more than 23 h ahead, beyond what a mission's start item holds" in err


def test_without_start_missions_each_flavour_says_what_holds_its_mission(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("COLUMNS", "400")
    with Fleet([Peer("ardupilot", system_id=1, home=AT), Peer("px4", system_id=2, home=AT)]) as fleet:
        path = _scenario_file(tmp_path, fleet.peers)
        start = datetime.fromtimestamp(math.ceil(time.time() + 600), timezone.utc)
        assert main(["upload", path, "--deconflict", "--start", start.isoformat()]) == 0
        assert not any(peer.launch().armed for peer in fleet.peers)
    out = capsys.readouterr().out
    rows = {line.split("│")[1].strip(): line for line in out.splitlines() if line.count("│") >= 4}
    ardupilot, px4 = rows["ap"], rows["px"]                      # the departures table, printed last
    assert f"{start:%Y-%m-%d}" in ardupilot and "its first NAV_DELAY holds it until the departure" in ardupilot
    assert "nothing holds it: it leaves as soon as anyone starts it" in px4 and "--start-missions" in px4


def test_a_vehicle_of_another_autopilot_than_the_plan_timed_is_sent_no_mission(tmp_path, capsys, monkeypatch):
    """The plan times "ap" as ArduCopter flies and "px" as PX4 does; their vehicles are the other way round:
    neither is sent anything (a PX4 flying the ArduPilot-timed route would leave its reservation)."""
    monkeypatch.setenv("COLUMNS", "400")
    with Fleet([Peer("px4", system_id=1, home=AT), Peer("ardupilot", system_id=2, home=AT)]) as fleet:
        path = _scenario_file(tmp_path, fleet.peers)
        start = datetime.fromtimestamp(math.ceil(time.time() + 600), timezone.utc)
        assert main(["upload", path, "--deconflict", "--start", start.isoformat()]) == 1
        assert all(peer.history() == [] for peer in fleet.peers)
    out = " ".join(capsys.readouterr().out.split())
    assert "the vehicle is px4, the plan timed the drone as ardupilot flies" in out
    assert "the vehicle is ardupilot, the plan timed the drone as px4 flies" in out


# --- the vehicle's clock on loopback: asked for as the firmware expects, measured, planned around -------

def _ardupilot_mission(scenario, departure):
    """The "ap" drone's deconflicted mission, waiting until ``departure``."""
    result, _ = deconflict_scenario(scenario)
    placed = {p.request.id: p for p in result.placed}
    [built] = build_missions(scenario, [DroneRoute(_plan(scenario, "ap"), placed["ap"].chosen.route, None)],
                             departures={"ap": departure})
    return built.mission




@pytest.mark.parametrize("offset", [-0.87, 0.4])
def test_an_ardupilot_whose_clock_is_off_leaves_at_our_departure_never_before(offset):
    """A vehicle 0.87 s behind us (an ArduCopter SITL's GPS time was), or 0.4 s ahead: its clock is read
    before the upload (TIMESYNC and SYSTEM_TIME, asked for), the NAV_DELAY written in its time for the latest
    it may be (the offset, its uncertainty and the margin), and it leaves at our departure, not 0.87 s late nor
    0.4 s early, and never before it; the start, which streams nothing unasked, sees it go."""
    scenario = _scenario()
    departure = datetime.fromtimestamp(math.ceil(time.time() + LEAD_S), timezone.utc) + timedelta(seconds=0.25)
    mission = _ardupilot_mission(scenario, departure)
    timing = StartTiming(arm_lead_s=2.0)
    with Peer(ARDUPILOT, system_id=1, rtc=offset_clock(offset)) as peer:
        [report] = upload_fleet([Target("ap", peer.url, 1, mission, departure=departure)], start_timing=timing)
        left, stored = peer.launch().departure, peer.stored()
    assert report.ok and report.start.result is StartResult.STARTED, report.error
    [note] = [note for note in report.notes if note.startswith("vehicle clock")]
    said = re.match(r"vehicle clock (\S+) s from ours \(±(\S+) s, TIMESYNC\): its NAV_DELAY is written on its "
                    r"clock, for (\S+) s ", note)
    measured, uncertainty, written = float(said[1]), float(said[2]), report.start.clock_offset_s
    assert measured == pytest.approx(offset, abs=0.01) and float(said[3]) == pytest.approx(written, abs=0.0005)
    assert written == pytest.approx(measured + uncertainty + timing.clock_margin_s, abs=0.001)
    assert report.start.clock.offset_s == pytest.approx(offset, abs=0.01)
    # held until the departure plus the offset written for, on its clock (to the ms, rounded up)
    held = held_departure(Mission(stored, mission.home, Flavour.ARDUPILOT)).departure_ms
    assert abs(held - ms_of_day(departure_instant(departure + timedelta(seconds=written)))) <= 1
    # it left at or after our departure (its clock less its true offset), late by what was written on top of
    # that offset and the firmware's 3 ms at most
    late = left.utc - offset - departure.timestamp()
    assert 0 <= late <= written - offset + 0.004 <= 2 * uncertainty + timing.clock_margin_s + 0.006
    assert 0 <= report.start.late_s < late + 0.1                       # MISSION_ITEM_REACHED, at once


def test_an_ardupilot_without_a_utc_time_is_not_armed_and_one_far_off_not_even_uploaded():
    scenario = _scenario()
    # the upload and verify take about 3 s on a loaded machine: the clock watch must still have its
    # answers (a SYSTEM_TIME of 0) before the arming moment, 2 s before the departure
    departure = datetime.fromtimestamp(math.ceil(time.time() + 8.0), timezone.utc)
    mission = _ardupilot_mission(scenario, departure)
    timing = StartTiming(arm_lead_s=2.0, clock_wait_s=0.5)
    with Peer(ARDUPILOT, system_id=1, rtc=None) as no_gps, Peer(ARDUPILOT, system_id=2, rtc=offset_clock(-18.0)) \
            as leap:
        reports = upload_fleet([Target("ap", no_gps.url, 1, mission, departure=departure),
                                Target("far", leap.url, 2, mission, departure=departure)], start_timing=timing)
        armed, far_history = no_gps.launch().armed, leap.history()
    blind, far = reports
    assert blind.result is StartResult.NO_VEHICLE_TIME and not armed and blind.verified    # uploaded, not armed
    assert "its SYSTEM_TIME says 0: no GPS time yet" in blind.error
    assert any(note.startswith("no UTC time from the vehicle yet") for note in blind.notes)
    assert far.result is StartResult.CLOCK_OFFSET and far_history == []
    assert "vehicle clock -1" in far.error and "beyond 5 s, one of the clocks is wrong; not uploaded" in far.error


@pytest.mark.parametrize("flavour", ["ardupilot", "px4"])
def test_a_peer_sends_system_time_only_when_asked_and_answers_timesync(sitl_peer, ground, flavour):
    peer = sitl_peer(flavour, heartbeat_period_s=0.2)
    link = ground(peer)
    link.send(Heartbeat(6, 8))
    link.quiet(SystemTime, window=1.5)                                  # unasked: none (both firmwares)
    link.send(CommandLong(1, 1, mavlink.MAV_CMD_REQUEST_MESSAGE, 0, float(mavlink.MAVLINK_MSG_ID_SYSTEM_TIME)))
    assert link.expect(CommandAck).result == mavlink.MAV_RESULT_ACCEPTED
    one = link.expect(SystemTime)
    assert abs(one.time_unix_usec / 1e6 - time.time()) < 0.5
    link.quiet(SystemTime, window=1.2)
    link.send(CommandLong(1, 1, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0, float(mavlink.MAVLINK_MSG_ID_SYSTEM_TIME),
                          200_000.0))
    assert link.expect(CommandAck).result == mavlink.MAV_RESULT_ACCEPTED
    stamps = [link.expect(SystemTime).time_boot_ms for _ in range(4)]
    assert all(150 <= b - a <= 250 for a, b in zip(stamps, stamps[1:]))   # every 0.2 s, as asked
    link.send(Timesync(0, 123456789))
    answer = link.expect(Timesync)
    assert answer.ts1 == 123456789 and abs(answer.tc1 / 1e6 - link.expect(SystemTime).time_boot_ms) < 300
    refused = mavlink.MAV_RESULT_DENIED if flavour == "ardupilot" else mavlink.MAV_RESULT_FAILED
    link.send(CommandLong(1, 1, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0, float(2**23 - 1), 1e6))
    assert link.expect(CommandAck).result == refused                   # a message no firmware has
    link.send(CommandLong(1, 1, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0, float(mavlink.MAVLINK_MSG_ID_SYSTEM_TIME), -1))
    assert link.expect(CommandAck).result == mavlink.MAV_RESULT_ACCEPTED
    while link.recv(SystemTime, timeout=0.3) is not None:              # those already on their way
        pass
    link.quiet(SystemTime, window=0.6)                                 # stopped


def test_without_a_clock_ardupilot_says_time_0_and_px4_says_nothing(sitl_peer, ground):
    for flavour, result, count in (("ardupilot", mavlink.MAV_RESULT_ACCEPTED, 1), ("px4", mavlink.MAV_RESULT_DENIED, 0)):
        peer = sitl_peer(flavour, rtc=None)
        link = ground(peer)
        link.send(Heartbeat(6, 8))
        link.send(CommandLong(1, 1, mavlink.MAV_CMD_REQUEST_MESSAGE, 0, float(mavlink.MAVLINK_MSG_ID_SYSTEM_TIME)))
        assert link.expect(CommandAck).result == result
        got = link.recv(SystemTime, timeout=0.5)
        assert (got is not None) == bool(count) and (got is None or got.time_unix_usec == 0)


def test_zsp_upload_starts_the_missions_within_the_scenarios_start_tolerance(tmp_path, capsys, monkeypatch):
    """``deconfliction.start_tolerance_s`` is what the plan reserves for a late start, so it is what the
    gateway's starts are given (zsp.deconfliction.start_timing): a PX4's MISSION_START no later, an
    ArduPilot's clock no further behind what its hold was written for."""
    import zsp.commands.upload as upload_command

    given = []

    def fleet(targets, **options):
        given.append(options["start_timing"])
        return []

    monkeypatch.setattr(upload_command, "upload_fleet", fleet)
    data = _grid([{**d, "link": f"udpout:127.0.0.1:{14550 + i}"} for i, d in enumerate(DRONES)],
                 deconfliction={"start_tolerance_s": 0.8})
    path = tmp_path / "grid.json"
    path.write_text(json.dumps(data))
    start = datetime.fromtimestamp(math.ceil(time.time() + 600), timezone.utc)
    main(["upload", str(path), "--deconflict", "--start", start.isoformat(), "--start-missions"])
    [timing] = given
    assert (timing.late_s, timing.clock_tolerance_s) == (0.8, 0.8) and timing.arm_lead_s == StartTiming().arm_lead_s


def test_ctrl_c_before_the_departure_leaves_no_vehicle_armed_nor_a_mission_to_leave_on():
    """Interrupted (Ctrl-C) once its start has armed the vehicle, before it leaves: the interrupt goes on up,
    but the vehicle is disarmed first, and its mission (a NAV_DELAY that would take off at the departure, or
    at that time tomorrow) cleared: nothing flies that nobody watches."""
    scenario = _scenario()
    result, _ = deconflict_scenario(scenario)
    placed = {p.request.id: p for p in result.placed}
    start = datetime.fromtimestamp(math.ceil(time.time() + LEAD_S), timezone.utc)
    departures, _ = departure_times(result, start, {d.id: scenario.vehicle(d).flavour for d in scenario.drones})
    [built] = build_missions(scenario, [DroneRoute(_plan(scenario, "ap"), placed["ap"].chosen.route, None)],
                             departures=departures)
    armed_then: list[bool] = []

    with Peer("ardupilot", system_id=1, home=AT) as peer:
        def interrupt(report):
            if report.phase == "holding until the departure" and not armed_then:
                armed_then.append(peer.launch().armed)
                raise KeyboardInterrupt
        target = Target("ap", peer.url, 1, built.mission, departure=departures["ap"])
        with pytest.raises(KeyboardInterrupt, match="ap: stopped on the ground"):
            upload_fleet([target], start_timing=StartTiming(arm_lead_s=2.0), on_change=interrupt)
        time.sleep(max(departures["ap"].timestamp() - time.time(), 0.0) + 1.0)   # past its departure
        launch, stored = peer.launch(), peer.stored()
    assert armed_then == [True]
    assert not launch.armed and launch.departure is None
    assert [i for i in stored if i.seq > 0] == []                        # nothing left but its home
