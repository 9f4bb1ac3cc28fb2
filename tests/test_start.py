"""gateway.start: the sans-IO mission start at the departure, on a fake clock."""

from __future__ import annotations

from dataclasses import replace
from datetime import datetime, timezone

import pytest

from gateway.dialect import mavlink
from gateway.errors import GatewayInputError
from gateway.messages import Address, CommandAck, Heartbeat, MissionCurrent, StatusText, SystemTime
from gateway.start import StartMission, StartResult, StartTiming
from missions.items import Command, Flavour, Frame, MissionItem
from missions.start import start_items
from sitl_stubs.launch import Launch

VEHICLE = Address(7, 1)
GROUND = (255, 190)
T0 = datetime(2026, 12, 16, 17, 0, 30, tzinfo=timezone.utc).timestamp()   # the departure, UTC s
ARM, START = mavlink.MAV_CMD_COMPONENT_ARM_DISARM, mavlink.MAV_CMD_MISSION_START
ACTIVE = mavlink.MISSION_STATE_ACTIVE


def _ack(command, result=mavlink.MAV_RESULT_ACCEPTED):
    return CommandAck(command, result, 0, 0, *GROUND)


def _heartbeat(armed):
    return Heartbeat(2, 3, mavlink.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0)


def _time(utc):
    return SystemTime(int(utc * 1e6), 1000)


def px4(**kw):
    return StartMission(T0, vehicle=VEHICLE, flavour=Flavour.PX4, **kw)


def ardupilot(**kw):
    return StartMission(T0, vehicle=VEHICLE, flavour=Flavour.ARDUPILOT, delay_seq=1, **kw)


def test_px4_gets_mission_start_at_its_departure_and_resends_a_lost_one():
    start = px4()
    assert start.start(T0 - 60) == [] and start.next_deadline() == T0
    assert start.on_timeout(T0 - 0.01) == []                           # not a moment early
    [first] = start.on_timeout(T0)
    assert (first.command, first.confirmation, first.param1, first.param2) == (START, 0, 0.0, 0.0)
    [again] = start.on_timeout(T0 + 0.5)                              # lost: re-sent, confirmation counts up
    assert again.confirmation == 1
    assert start.receive(VEHICLE, _ack(START), T0 + 0.6) == []
    assert start.outcome.result is StartResult.STARTED and start.outcome.late_s == pytest.approx(0.6)
    assert start.outcome.retries == 1


def test_px4_start_is_never_sent_after_the_departure_plus_late():
    start = px4(timing=StartTiming(late_s=1.0, reply_s=0.4))
    start.start(T0 - 5)
    sent = []
    while not start.done:
        sent.append((start.next_deadline() - T0, len(start.on_timeout(start.next_deadline()))))
    # three starts, a look for the mission running, three disarms (it may be armed), a wait for a heartbeat
    assert [n for _, n in sent] == [1, 1, 1, 0, 1, 1, 1, 0]
    assert all(t <= 1.0 for t, _ in sent[:3]) and sent[4][0] == pytest.approx(sent[3][0] + 2.5)
    assert start.outcome.result is StartResult.NO_ANSWER and start.outcome.disarmed is False
    assert "may still have taken" in start.outcome.message and "no heartbeat showed it disarmed" in start.outcome.message
    flying = px4()
    flying.start(T0)
    for t in (T0, T0 + 0.5, T0 + 1.0):                                 # every ack lost
        flying.on_timeout(t)
    flying.receive(VEHICLE, MissionCurrent(1, 5, ACTIVE), T0 + 2.0)  # but it flies: no disarm
    assert flying.outcome.result is StartResult.STARTED and flying.outcome.disarmed is None
    late = px4()
    assert late.start(T0 + 1.5) == [] and late.outcome.result is StartResult.MISSED


def test_px4_active_mission_counts_as_started_when_the_ack_is_lost():
    start = px4()
    start.start(T0)
    start.receive(VEHICLE, MissionCurrent(0, 5, ACTIVE), T0 + 0.2)
    assert start.outcome.result is StartResult.STARTED
    refused = px4()
    refused.start(T0)
    refused.receive(VEHICLE, StatusText(2, "Mission start denied! No valid mission"), T0 + 0.1)
    refused.receive(VEHICLE, _ack(START, mavlink.MAV_RESULT_DENIED), T0 + 0.1)
    assert refused.outcome.result is StartResult.REFUSED and "No valid mission" in refused.outcome.message


def test_ardupilot_checks_its_clock_arms_early_and_leaves_on_its_own_delay():
    start = ardupilot(timing=StartTiming(arm_lead_s=3.0))
    assert start.start(T0 - 10) == []
    start.receive(VEHICLE, _time(T0 - 4.2), T0 - 4.0)                 # 0.2 s off: within tolerance
    assert start.next_deadline() == T0 - 3.0
    [arm] = start.on_timeout(T0 - 3.0)
    assert (arm.command, arm.param1) == (ARM, 1.0)
    [go] = start.receive(VEHICLE, _ack(ARM), T0 - 2.9)
    assert go.command == START
    assert start.receive(VEHICLE, _ack(START), T0 - 2.8) == []
    start.receive(VEHICLE, MissionCurrent(1, 9, ACTIVE), T0 - 1.0)   # holding in its NAV_DELAY
    assert not start.done
    start.receive(VEHICLE, MissionCurrent(2, 9, ACTIVE), T0 + 0.3)   # moved on to the takeoff
    assert start.outcome.result is StartResult.STARTED and start.outcome.late_s == pytest.approx(0.3)


def test_ardupilot_start_never_reaches_the_vehicle_after_its_whole_departure_second():
    """The first NAV_DELAY waits until the departure's whole second, and a day for a second past:
    with a departure at x.9 s the last start goes out a clock tolerance and a reply before x.0."""
    departure = T0 + 0.9
    timing = StartTiming(arm_lead_s=3.0, reply_s=0.5, clock_tolerance_s=0.5)
    late = StartMission(departure, vehicle=VEHICLE, flavour=Flavour.ARDUPILOT, delay_seq=1, timing=timing)
    assert late.start(T0 - 0.9) == [] and late.outcome.result is StartResult.MISSED   # x.9 - 0.5 would be too late
    slow = StartMission(departure, vehicle=VEHICLE, flavour=Flavour.ARDUPILOT, delay_seq=1, timing=timing)
    slow.start(T0 - 10)
    slow.receive(VEHICLE, _time(T0 - 3.5), T0 - 3.5)
    [arm] = slow.on_timeout(T0 - 2.1)
    [disarm] = slow.receive(VEHICLE, _ack(ARM), T0 - 0.95)                       # armed too late to start
    assert (disarm.command, disarm.param1, disarm.param2) == (ARM, 0.0, 0.0)
    assert slow.receive(VEHICLE, _ack(ARM), T0 - 0.9) == [] and not slow.done    # perhaps a late arm's ack
    slow.receive(VEHICLE, _heartbeat(armed=True), T0 - 0.8)                     # sent before the disarm
    slow.receive(VEHICLE, _heartbeat(armed=False), T0 - 0.2)
    assert slow.outcome.result is StartResult.MISSED and slow.outcome.disarmed is True


@pytest.mark.parametrize("vehicle_time, result", [(None, StartResult.NO_VEHICLE_TIME), (0.0, StartResult.NO_VEHICLE_TIME),
                                                  (T0 - 8.0, StartResult.CLOCK_OFFSET)])
def test_ardupilot_is_not_armed_without_a_good_clock(vehicle_time, result):
    start = ardupilot()
    start.start(T0 - 10)
    if vehicle_time is not None:
        start.receive(VEHICLE, SystemTime(int(vehicle_time * 1e6)), T0 - 4.0)
    assert start.on_timeout(T0 - 3.0) == [] if vehicle_time is not None else True
    while not start.done:                                              # without any SYSTEM_TIME it looks again
        assert start.on_timeout(start.next_deadline()) == []
        assert start.next_deadline() is None or start.next_deadline() < T0
    assert start.outcome.result is result


def test_ardupilot_early_departure_refusal_and_no_departure():
    early = ardupilot()
    early.start(T0 - 10)
    early.receive(VEHICLE, _time(T0 - 4.0), T0 - 4.0)
    early.on_timeout(T0 - 3.0)
    early.receive(VEHICLE, _ack(ARM), T0 - 3.0)
    early.receive(VEHICLE, _ack(START), T0 - 3.0)
    early.receive(VEHICLE, MissionCurrent(2, 9, ACTIVE), T0 - 2.0)
    assert early.outcome.result is StartResult.EARLY
    refused = ardupilot()
    refused.start(T0 - 10)
    refused.receive(VEHICLE, _time(T0 - 4.0), T0 - 4.0)
    refused.on_timeout(T0 - 3.0)
    refused.receive(VEHICLE, _ack(ARM), T0 - 3.0)
    refused.receive(VEHICLE, StatusText(2, "Auto: Missing Takeoff Cmd"), T0 - 3.0)
    [disarm] = refused.receive(VEHICLE, _ack(START, mavlink.MAV_RESULT_FAILED), T0 - 3.0)   # armed: disarmed
    refused.receive(VEHICLE, _heartbeat(armed=False), T0 - 2.5)
    assert refused.outcome.result is StartResult.REFUSED and "Missing Takeoff" in refused.outcome.message
    assert disarm.param1 == 0.0 and refused.outcome.disarmed is True and refused.outcome.message.endswith("disarmed")
    stuck = ardupilot(timing=StartTiming(late_s=1.0, report_s=2.0))
    stuck.start(T0 - 10)
    stuck.receive(VEHICLE, _time(T0 - 4.0), T0 - 4.0)
    stuck.on_timeout(T0 - 3.0)
    stuck.receive(VEHICLE, _ack(ARM), T0 - 3.0)
    stuck.receive(VEHICLE, _ack(START), T0 - 3.0)
    assert stuck.next_deadline() == T0 + 3.0
    [disarm] = stuck.on_timeout(T0 + 3.0)
    stuck.receive(VEHICLE, _ack(ARM, mavlink.MAV_RESULT_FAILED), T0 + 3.1)      # it is flying after all
    assert stuck.outcome.result is StartResult.NOT_DEPARTED and stuck.outcome.disarmed is False
    assert "disarm failed: it may be armed or flying" in stuck.outcome.message


def _armed_ardupilot(**kw):
    start = ardupilot(**kw)
    start.start(T0 - 10)
    start.receive(VEHICLE, _time(T0 - 4.0), T0 - 4.0)
    [arm] = start.on_timeout(T0 - 3.0)
    return start


def test_a_temporarily_rejected_command_is_sent_anew_while_there_is_time():
    start = _armed_ardupilot()
    assert start.receive(VEHICLE, _ack(ARM, mavlink.MAV_RESULT_TEMPORARILY_REJECTED), T0 - 2.9) == []
    assert start.next_deadline() == pytest.approx(T0 - 2.4)
    [arm] = start.on_timeout(T0 - 2.4)
    assert (arm.command, arm.param1, arm.confirmation) == (ARM, 1.0, 0)      # a new command: confirmation 0
    [go] = start.receive(VEHICLE, _ack(ARM), T0 - 2.3)
    assert go.command == START and start.outcome is None
    while not start.done:                                              # MISSION_START unanswered: no answer
        start.on_timeout(start.next_deadline())
    assert start.outcome.result is StartResult.NO_ANSWER and start.outcome.retries == 1 + 2   # the arm, MISSION_START twice
    rejected = _armed_ardupilot()
    rejected.receive(VEHICLE, _ack(ARM, mavlink.MAV_RESULT_TEMPORARILY_REJECTED), T0 - 2.9)
    assert rejected.on_timeout(T0 + 1.0) == []                         # the driver came back too late
    assert rejected.outcome.result is StartResult.REFUSED and rejected.outcome.disarmed is None   # never armed
    late = px4()
    late.start(T0)
    late.receive(VEHICLE, StatusText(2, "Arming denied: throttle not centered"), T0 + 0.1)
    assert late.receive(VEHICLE, _ack(START, mavlink.MAV_RESULT_TEMPORARILY_REJECTED), T0 + 0.1) == []
    assert late.outcome.result is StartResult.REFUSED and late.outcome.disarmed is None   # no time left; not armed
    assert "temporarily rejected (Arming denied" in late.outcome.message


def test_only_the_vehicles_own_component_counts():
    companion = Address(VEHICLE.system, 191)
    start = ardupilot()
    start.start(T0 - 10)
    start.receive(VEHICLE, SystemTime(0), T0 - 4.0)                      # the autopilot has no clock
    start.receive(companion, _time(T0 - 3.5), T0 - 3.5)                # a companion's good one
    assert start.on_timeout(T0 - 3.0) == [] and start.outcome.result is StartResult.NO_VEHICLE_TIME
    started = _armed_ardupilot()
    started.receive(VEHICLE, _ack(ARM), T0 - 2.9)
    started.receive(companion, _ack(START), T0 - 2.8)
    started.receive(companion, MissionCurrent(2, 9, ACTIVE), T0 + 0.1)
    assert not started.done


def test_ardupilot_running_its_hold_counts_as_started_when_the_ack_is_lost():
    start = _armed_ardupilot()
    start.receive(VEHICLE, _ack(ARM), T0 - 2.9)                          # MISSION_START sent; its ack lost
    start.receive(VEHICLE, MissionCurrent(1, 9, ACTIVE), T0 - 2.0)       # but the NAV_DELAY runs
    assert start.next_deadline() == T0 + 0.5 + 2.5 and start.on_timeout(T0 - 1.0) == []   # nothing re-sent
    start.receive(VEHICLE, MissionCurrent(2, 9, ACTIVE), T0 + 0.2)
    assert start.outcome.result is StartResult.STARTED and start.outcome.retries == 0


def test_bad_input_is_refused():
    with pytest.raises(GatewayInputError, match="DISARM_DELAY"):
        StartTiming(arm_lead_s=12)
    with pytest.raises(GatewayInputError, match="NAV_DELAY"):
        StartMission(T0, vehicle=VEHICLE, flavour=Flavour.ARDUPILOT)
    with pytest.raises(GatewayInputError, match="reply_s"):
        StartTiming(reply_s=0)


def _mission(flavour, takeoff=True):
    waypoint = MissionItem(seq=0, frame=Frame.GLOBAL_RELATIVE_ALT_INT, command=Command.NAV_WAYPOINT, x=1, y=1, z=30.0)
    items = [replace(waypoint, command=Command.NAV_TAKEOFF, x=0, y=0)] * takeoff + [waypoint]
    if flavour is Flavour.ARDUPILOT:
        home = MissionItem(seq=0, frame=Frame.GLOBAL, command=Command.NAV_WAYPOINT)
        items = [home, *start_items(datetime.fromtimestamp(T0 - 0.25, timezone.utc)), *items]
    return tuple(item.with_seq(i) for i, item in enumerate(items))


@pytest.mark.parametrize("flavour", [Flavour.ARDUPILOT, Flavour.PX4])
def test_machine_and_simulated_firmware_agree_on_a_fake_clock(flavour):
    """The machine against sitl_stubs.launch, both driven by one fake clock (no sockets): the vehicle
    leaves at its departure, and the machine sees it."""
    launch, start, departure = _fly(flavour, _mission(flavour))
    assert start.outcome.result is StartResult.STARTED, start.outcome.message
    assert launch.departure.utc == pytest.approx(departure, abs=0.051)
    assert 0 <= start.outcome.late_s <= 0.11 and start.outcome.disarmed is None and launch.armed


def test_a_vehicle_whose_start_fails_after_arming_is_left_disarmed():
    launch, start, _ = _fly(Flavour.ARDUPILOT, _mission(Flavour.ARDUPILOT, takeoff=False))
    assert start.outcome.result is StartResult.REFUSED and "Missing Takeoff Cmd" in start.outcome.message
    assert start.outcome.disarmed is True and not launch.armed and launch.departure is None


def _fly(flavour, mission):
    """The machine against sitl_stubs.launch on one fake clock, 50 ms steps, until the start ends."""
    clock = {"now": T0 - 20.0}
    launch = Launch(flavour, lambda: mission, lambda: clock["now"])
    departure = T0 - 0.25 if flavour is Flavour.ARDUPILOT else T0       # held to its fraction of a second
    start = StartMission(departure, vehicle=VEHICLE, flavour=flavour,
                         delay_seq=2 if flavour is Flavour.ARDUPILOT else None)
    outbox = start.start(clock["now"])
    idle = MissionCurrent(0, 2)
    while not start.done and clock["now"] < T0 + 10:
        replies = []
        for command in outbox:
            result, messages = launch.command(command, clock["now"])
            replies += [*messages, _ack(command.command, result), launch.mission_current(idle)]
        if launch.next_deadline() is not None and clock["now"] >= launch.next_deadline():
            replies += [*launch.on_timeout(clock["now"]), launch.mission_current(idle)]
        if round(clock["now"], 2) % 1 == 0:                                    # the 1 Hz streams
            replies += [launch.system_time(clock["now"]), launch.mission_current(idle), _heartbeat(launch.armed)]
        outbox = [m for reply in replies for m in start.receive(VEHICLE, reply, clock["now"])]
        deadline = start.next_deadline()
        if not outbox and deadline is not None and clock["now"] >= deadline:
            outbox = start.on_timeout(clock["now"])
        clock["now"] = round(clock["now"] + 0.05, 2)
    return launch, start, departure


def test_a_fleets_progress_shows_the_start_once_it_is_past_waiting():
    from types import SimpleNamespace

    from gateway.fleet import DroneReport, _reporter

    report = DroneReport("d1", "memory", 7)
    report.phase = "waiting for its departure at 17:00:30 UTC"
    start = _armed_ardupilot()
    changed = _reporter(report, None)
    waiting = ardupilot()
    waiting.start(T0 - 10)
    changed(SimpleNamespace(machine=waiting, done=False))
    assert report.phase == "waiting for its departure at 17:00:30 UTC"
    changed(SimpleNamespace(machine=start, done=False))
    assert report.phase == "arming"
    start.receive(VEHICLE, _ack(ARM), T0 - 2.9)
    start.receive(VEHICLE, _ack(START, mavlink.MAV_RESULT_FAILED), T0 - 2.8)      # refused: it disarms
    changed(SimpleNamespace(machine=start, done=False))
    assert report.phase == "disarming"
