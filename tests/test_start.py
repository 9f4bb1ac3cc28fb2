"""gateway.start: the sans-IO mission start at the departure, on a fake clock."""

from __future__ import annotations

import heapq
import math
from dataclasses import replace
from datetime import datetime, timezone

import pytest

from gateway.dialect import mavlink
from gateway.errors import GatewayInputError
from gateway.messages import (Address, CommandAck, CommandLong, Heartbeat, MissionCurrent, MissionItemReached,
                              StatusText, SystemTime, Timesync)
from gateway.start import ClockReading, StartMission, StartResult, StartTiming, planned_offset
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


def _heartbeat(armed, mode=0):
    return Heartbeat(2, 3, mavlink.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0, mode)


def _time(utc):
    return SystemTime(int(utc * 1e6), 1000)


def px4(**kw):
    return StartMission(T0, vehicle=VEHICLE, flavour=Flavour.PX4, **kw)


#: s: the clock offset a hold is written for (gateway.start.planned_offset) when the vehicle's clock reads as
#: ours to within a millisecond or two: its uncertainty and the margin, so that it is never left early.
WRITTEN_S = StartTiming().clock_margin_s + 0.002


def ardupilot(**kw):
    return StartMission(T0, vehicle=VEHICLE, flavour=Flavour.ARDUPILOT, delay_seq=1,
                        **{"clock_offset_s": WRITTEN_S, **kw})


def _commands(out, command):
    """The COMMAND_LONGs of ``command`` in what a machine sent (it also asks for messages and syncs clocks)."""
    return [m for m in out if isinstance(m, CommandLong) and m.command == command]


def _only(out, command):
    [one] = _commands(out, command)
    return one


def _acked_asks(start, out, now):
    """What ``start`` sends after each of its message requests in ``out`` is acked at once."""
    more = []
    for ask in _commands(out, mavlink.MAV_CMD_REQUEST_MESSAGE) + _commands(out, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL):
        more += start.receive(VEHICLE, _ack(ask.command), now)
    return more + (_acked_asks(start, more, now) if more else [])


def _started(start, now):
    """``start`` begun at ``now``, its first message request acked at once (a command round trip of 0)."""
    out = start.start(now)
    return out + _acked_asks(start, out, now)


def _until_armed(start, answer=True):
    """Run ``start``'s timeouts (its message requests acked when ``answer``) until it sends its arm:
    ``(the time, the arm)``."""
    out, now = [], None
    while not _commands(out, ARM):
        assert not start.done, start.outcome
        now = start.next_deadline()
        out = start.on_timeout(now)
        out += _acked_asks(start, out, now) if answer else []
    return now, _only(out, ARM)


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
    assert not _commands(_started(start, T0 - 10), ARM)
    start.receive(VEHICLE, _time(T0 - 4.2), T0 - 4.0)                 # 0.2 s off: within tolerance
    assert start.next_deadline() < T0 - 3.0                           # its requests and clock readings first
    when, arm = _until_armed(start)
    assert when == T0 - 3.0 and (arm.command, arm.param1) == (ARM, 1.0)
    [go] = start.receive(VEHICLE, _ack(ARM), T0 - 2.9)
    assert go.command == START
    assert start.receive(VEHICLE, _ack(START), T0 - 2.8) == []
    start.receive(VEHICLE, MissionCurrent(1, 9, ACTIVE), T0 - 1.0)   # holding in its NAV_DELAY
    assert not start.done
    start.receive(VEHICLE, MissionCurrent(2, 9, ACTIVE), T0 + 0.3)   # moved on to the takeoff
    assert start.outcome.result is StartResult.STARTED and start.outcome.late_s == pytest.approx(0.3)


def test_a_missed_start_says_how_far_the_departure_is_in_words_that_fit():
    """Not 'it is -0.0 s from its departure': before the departure, how far it is and what a start needs;
    after it, how long ago it passed."""
    timing = StartTiming(arm_lead_s=3.0, reply_s=0.5, clock_tolerance_s=0.5)
    soon = StartMission(T0 + 0.9, vehicle=VEHICLE, flavour=Flavour.ARDUPILOT, delay_seq=1, timing=timing)
    assert soon.start(T0 - 0.9) == [] and soon.outcome.result is StartResult.MISSED
    assert soon.outcome.message.endswith("its departure is 1.8 s away, less than the 1.9 s it takes to arm and start: "
                                         "too late to start it on time; plan it again")
    passed = StartMission(T0, vehicle=VEHICLE, flavour=Flavour.PX4, timing=timing)
    assert passed.start(T0 + 2.5) == [] and passed.outcome.result is StartResult.MISSED
    assert "its departure passed 2.5 s ago: too late to start it on time" in passed.outcome.message


def test_ardupilot_start_never_reaches_the_vehicle_after_its_whole_departure_second():
    """The first NAV_DELAY waits until the departure's whole second, and a day for a second past:
    with a departure at x.9 s the last start goes out a clock tolerance and a reply before x.0 (the
    hold written for our clock, the vehicle's 0.1 s behind: it would leave 0.1 s late, never early)."""
    departure = T0 + 0.9
    timing = StartTiming(arm_lead_s=3.0, reply_s=0.5, clock_tolerance_s=0.5)
    late = StartMission(departure, vehicle=VEHICLE, flavour=Flavour.ARDUPILOT, delay_seq=1, timing=timing)
    assert late.start(T0 - 0.9) == [] and late.outcome.result is StartResult.MISSED   # x.9 - 0.5 would be too late
    slow = StartMission(departure, vehicle=VEHICLE, flavour=Flavour.ARDUPILOT, delay_seq=1, timing=timing)
    _started(slow, T0 - 10)
    slow.receive(VEHICLE, _time(T0 - 3.6), T0 - 3.5)
    assert _until_armed(slow)[0] == pytest.approx(T0 - 2.1)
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
    while not start.done:                                              # without any SYSTEM_TIME it looks again
        assert not _commands(start.on_timeout(start.next_deadline()), ARM)
        assert start.next_deadline() is None or start.next_deadline() < T0
    assert start.outcome.result is result and start.outcome.disarmed is None


def test_ardupilot_early_departure_refusal_and_no_departure():
    early = ardupilot()
    _started(early, T0 - 10)
    early.receive(VEHICLE, _time(T0 - 4.0), T0 - 4.0)
    _until_armed(early)
    early.receive(VEHICLE, _ack(ARM), T0 - 3.0)
    early.receive(VEHICLE, _ack(START), T0 - 3.0)
    early.receive(VEHICLE, MissionCurrent(2, 9, ACTIVE), T0 - 2.0)
    assert early.outcome.result is StartResult.EARLY
    refused = ardupilot()
    _started(refused, T0 - 10)
    refused.receive(VEHICLE, _time(T0 - 4.0), T0 - 4.0)
    _until_armed(refused)
    refused.receive(VEHICLE, _ack(ARM), T0 - 3.0)
    refused.receive(VEHICLE, StatusText(2, "Auto: Missing Takeoff Cmd"), T0 - 3.0)
    [disarm] = refused.receive(VEHICLE, _ack(START, mavlink.MAV_RESULT_FAILED), T0 - 3.0)   # armed: disarmed
    refused.receive(VEHICLE, _heartbeat(armed=False), T0 - 2.5)
    assert refused.outcome.result is StartResult.REFUSED and "Missing Takeoff" in refused.outcome.message
    assert disarm.param1 == 0.0 and refused.outcome.disarmed is True and refused.outcome.message.endswith("disarmed")
    stuck = ardupilot(timing=StartTiming(late_s=1.0, report_s=2.0))
    _started(stuck, T0 - 10)
    stuck.receive(VEHICLE, _time(T0 - 4.0), T0 - 4.0)
    _until_armed(stuck)
    stuck.receive(VEHICLE, _ack(ARM), T0 - 3.0)
    stuck.receive(VEHICLE, _ack(START), T0 - 3.0)
    while stuck.next_deadline() < T0 + 3.0:                           # its own requests go on meanwhile
        assert not _commands(stuck.on_timeout(stuck.next_deadline()), ARM)
    assert stuck.next_deadline() == T0 + 3.0
    disarm = _only(stuck.on_timeout(T0 + 3.0), ARM)
    stuck.receive(VEHICLE, _ack(ARM, mavlink.MAV_RESULT_FAILED), T0 + 3.1)      # it is flying after all
    assert stuck.outcome.result is StartResult.NOT_DEPARTED and stuck.outcome.disarmed is False
    assert "disarm failed: it may be armed or flying" in stuck.outcome.message


def _armed_ardupilot(**kw):
    """An ArduPilot start that asked for its messages (all acked), read the clock and just sent its arm."""
    start = ardupilot(**kw)
    _started(start, T0 - 10)
    start.receive(VEHICLE, _time(T0 - 4.0), T0 - 4.0)
    assert _until_armed(start)[0] == T0 - 3.0
    assert start.next_deadline() == pytest.approx(T0 - 2.5)         # only the arm's reply is due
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


def test_a_refused_arm_waits_a_reply_for_the_words_arducopter_sends_after_its_ack():
    """ArduCopter acks a refused arm at once and sends why ("PreArm: ...") from its next update: the start
    listens for them, for a reply's time at most, and says them; a vehicle that says nothing is refused without."""
    told = _armed_ardupilot()
    assert told.receive(VEHICLE, _ack(ARM, mavlink.MAV_RESULT_FAILED), T0 - 2.9) == [] and not told.done
    told.receive(VEHICLE, StatusText(2, "PreArm: Need Position Estimate"), T0 - 2.88)
    assert told.outcome.result is StartResult.REFUSED and told.outcome.disarmed is None
    assert told.outcome.message == "system 7: arm failed (PreArm: Need Position Estimate)"
    silent = _armed_ardupilot()
    silent.receive(VEHICLE, _ack(ARM, mavlink.MAV_RESULT_FAILED), T0 - 2.9)
    assert silent.next_deadline() == pytest.approx(T0 - 2.4)
    assert silent.on_timeout(T0 - 2.4) == [] and silent.outcome.message == "system 7: arm failed"


def test_only_the_vehicles_own_component_counts():
    companion = Address(VEHICLE.system, 191)
    start = ardupilot()
    start.start(T0 - 10)
    start.receive(VEHICLE, SystemTime(0), T0 - 4.0)                      # the autopilot has no clock
    start.receive(companion, _time(T0 - 3.5), T0 - 3.5)                # a companion's good one
    assert not _commands(start.on_timeout(T0 - 3.0), ARM) and start.outcome.result is StartResult.NO_VEHICLE_TIME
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


def _mission(flavour, takeoff=True, *, offset=0.0):
    """A mission leaving at T0 - 0.25 s (ArduPilot: its NAV_DELAY items written for a clock ``offset`` s from ours)."""
    waypoint = MissionItem(seq=0, frame=Frame.GLOBAL_RELATIVE_ALT_INT, command=Command.NAV_WAYPOINT, x=1, y=1, z=30.0)
    items = [replace(waypoint, command=Command.NAV_TAKEOFF, x=0, y=0)] * takeoff + [waypoint]
    if flavour is Flavour.ARDUPILOT:
        home = MissionItem(seq=0, frame=Frame.GLOBAL, command=Command.NAV_WAYPOINT)
        items = [home, *start_items(datetime.fromtimestamp(T0 - 0.25 + offset, timezone.utc)), *items]
    return tuple(item.with_seq(i) for i, item in enumerate(items))


#: s: what the start measures a fake-clock vehicle's offset to (_Air: 10 ms each way, half the round trip and
#: SYSTEM_TIME's millisecond), and the offset the gateway writes a hold for on a clock ``offset`` s from ours.
MEASURED_S = 0.011


def _written(offset):
    return planned_offset(ClockReading(offset, MEASURED_S, 2 * MEASURED_S, True))


@pytest.mark.parametrize("flavour", [Flavour.ARDUPILOT, Flavour.PX4])
def test_machine_and_simulated_firmware_agree_on_a_fake_clock(flavour):
    """The machine against sitl_stubs.launch, both driven by one fake clock (no sockets): the vehicle
    leaves at its departure, never before, and the machine sees it."""
    written = _written(0.0) if flavour is Flavour.ARDUPILOT else 0.0
    launch, start, departure = _fly(flavour, _mission(flavour, offset=written), written_for=written)
    assert start.outcome.result is StartResult.STARTED, start.outcome.message
    # ArduPilot on its own clock when its hold, written for the latest its clock may be, ends: after that
    # time (rounded up to the ms), by up to 2 ms (verify_nav_delay); PX4 when MISSION_START reaches it (10 ms on)
    late = launch.departure.utc - departure
    if flavour is Flavour.ARDUPILOT:
        assert written < late <= written + 0.003
    else:
        assert late == pytest.approx(0.01, abs=0.002)
    assert 0 <= start.outcome.late_s <= written + 0.03 and start.outcome.disarmed is None and launch.armed


def test_a_vehicle_whose_start_fails_after_arming_is_left_disarmed():
    launch, start, _ = _fly(Flavour.ARDUPILOT, _mission(Flavour.ARDUPILOT, takeoff=False, offset=_written(0.0)),
                            written_for=_written(0.0))
    assert start.outcome.result is StartResult.REFUSED and "Missing Takeoff Cmd" in start.outcome.message
    assert start.outcome.disarmed is True and not launch.armed and launch.departure is None


def test_a_vehicle_clock_most_of_a_second_off_leaves_at_our_departure():
    """An ArduCopter SITL's clock ran 0.87 s behind ours: the NAV_DELAY written in its time (the departure
    plus its offset, its uncertainty and the margin) makes it leave at our departure, never before, late by
    what was added; the start measured the same offset before arming (TIMESYNC against SYSTEM_TIME: to
    half a round trip) and saw the departure from MISSION_ITEM_REACHED at once, not at the next 1 Hz
    MISSION_CURRENT."""
    offset = -0.87
    written = _written(offset)
    launch, start, departure = _fly(Flavour.ARDUPILOT, _mission(Flavour.ARDUPILOT, offset=written), offset=offset,
                                    written_for=written)
    assert start.outcome.result is StartResult.STARTED, start.outcome.message
    added = written - offset                                                    # the uncertainty and the margin
    assert added < launch.departure.at - departure <= added + 0.003             # on the true (our) clock
    assert added < launch.departure.utc - offset - departure <= added + 0.003    # on its own
    clock = start.outcome.clock
    assert clock.offset_s == pytest.approx(offset, abs=0.002) and clock.uncertainty_s == pytest.approx(0.011)
    assert clock.round_trip_s == pytest.approx(0.02) and added <= start.outcome.late_s <= added + 0.013


@pytest.mark.parametrize("offset, written_for, words", [
    (-0.87, 0.0, "it could leave up to 0.88 s late (more than 0.5 s); not armed: upload the mission again"),
    (0.6, 0.0, "it could leave up to 0.61"),
    # written for the measured offset alone: it could leave as early as the measurement is uncertain
    (-0.5, -0.5, "it could leave up to 0.011 s before its departure"),
    (7.0, 7.0, "beyond 5 s: one of the clocks is wrong; not armed")])
def test_a_vehicle_clock_off_from_what_its_mission_was_written_for_is_not_armed(offset, written_for, words):
    launch, start, _ = _fly(Flavour.ARDUPILOT, _mission(Flavour.ARDUPILOT, offset=written_for), offset=offset,
                            written_for=written_for)
    assert start.outcome.result is StartResult.CLOCK_OFFSET and words in start.outcome.message
    assert start.outcome.disarmed is None and not launch.armed and launch.departure is None


#: When the fake vehicle's start arms (the departure, T0 - 0.25, less the default arm lead of 3 s).
ARM_AT = T0 - 0.25 - 3.0


@pytest.mark.parametrize("begin, slow_until, offset, result", [
    (T0 - 20.0, ARM_AT - 1.2, 0.0, StartResult.STARTED), (T0 - 20.0, ARM_AT - 1.2, 0.6, StartResult.CLOCK_OFFSET),
    (T0 - 20.0, ARM_AT + 5.0, 0.0, StartResult.CLOCK_OFFSET), (ARM_AT - 1.8, ARM_AT - 1.2, 0.0, StartResult.STARTED)])
def test_a_clock_measured_too_uncertain_before_arming_is_measured_again_the_arm_keeps_its_time(begin, slow_until,
                                                                                              offset, result):
    """The link's round trip is 0.6 s while the start first measures the clock before arming (2 s before
    it, or as it begins when that is later): too uncertain to show the clock has not moved, not that it
    has, so it is measured again, and that measurement, on a quick link again, arms the vehicle at its
    arming moment, its hold as written. A clock 0.6 s ahead of what its hold was written for is refused at
    that moment, whatever the round trip; so is one whose link stays slow through it: the arm is not put
    off to measure once more."""
    slow = lambda now: 0.3 if now < slow_until else 0.01          # noqa: E731
    written = _written(0.0)
    air = _Air(Flavour.ARDUPILOT, _mission(Flavour.ARDUPILOT, offset=written), offset=offset, written_for=written,
               latency=slow, begin=begin)
    launch, start, departure = air.run()
    assert start.outcome.result is result, start.outcome.message
    syncs = [t for t, m in air.sent if isinstance(m, Timesync) and max(begin, ARM_AT - 2.0) <= t < ARM_AT]
    arms = [t for t, m in air.sent if isinstance(m, CommandLong) and m.command == ARM]
    if result is StartResult.STARTED:
        assert len(syncs) == 10                                                     # measured twice
        assert arms == [pytest.approx(ARM_AT)]
        assert start.outcome.clock.uncertainty_s == pytest.approx(MEASURED_S)      # the new measurement's
        assert written < launch.departure.utc - departure <= written + 0.003
    else:
        assert len(syncs) == (5 if offset else 10)      # a clock shown to have moved is not measured again
        assert "it could leave up to" in start.outcome.message and not arms and not launch.armed


@pytest.mark.parametrize("mode", [3, 6, 9])
def test_a_vehicle_left_in_a_mode_that_refuses_an_arm_is_switched_to_guided_and_armed_at_its_time(mode):
    """ArduCopter stays in AUTO after a mission (landed, or stopped on the ground) and refuses an arm there
    ("Arm: AUTO mode not armable"), as in RTL and LAND: the start switches it to GUIDED first, and arms on
    the switch's ack, at its arming moment but for that round trip; it then leaves at its departure."""
    written = _written(0.0)
    air = _Air(Flavour.ARDUPILOT, _mission(Flavour.ARDUPILOT, offset=written), written_for=written)
    air.launch.mode = mode                                 # where its last flight left it
    launch, start, departure = air.run()
    assert start.outcome.result is StartResult.STARTED, start.outcome.message
    commands = [(t, m.command, m.param2) for t, m in air.sent if isinstance(m, CommandLong)
                and m.command in (mavlink.MAV_CMD_DO_SET_MODE, ARM, START)]
    assert commands == [(pytest.approx(ARM_AT), mavlink.MAV_CMD_DO_SET_MODE, 4.0),
                        (pytest.approx(ARM_AT + 0.02), ARM, 0.0), (pytest.approx(ARM_AT + 0.04), START, 0.0)]
    assert written < launch.departure.utc - departure <= written + 0.003


def test_an_arm_in_auto_is_refused_as_arducopter_refuses_it():
    """The simulated ArduPilot (sitl_stubs.launch) refuses it as AP_Arming_Copter::arm does, with its words."""
    launch = Launch(Flavour.ARDUPILOT, lambda: (), lambda: T0, boot=T0 - 100.0)
    launch.mode = 3
    result, said = launch.command(CommandLong(1, 1, ARM, 0, 1.0), T0)
    assert result == mavlink.MAV_RESULT_FAILED and not launch.armed
    assert [m.text for m in said] == ["Arm: AUTO mode not armable"]


@pytest.mark.parametrize("utc_from, result", [(T0 - 5.0, StartResult.STARTED), (T0 - 2.0, StartResult.NO_VEHICLE_TIME)])
def test_the_start_waits_for_a_utc_time_until_its_arming_moment(utc_from, result):
    """A vehicle whose GPS gives it a time late (SYSTEM_TIME 0 until then): started when the time comes
    before its arming moment (T0 - 3.25 here), refused at that moment otherwise, never armed."""
    # no UTC time at the upload: the hold written for our clock, and the margin (gateway.start.planned_offset)
    written = planned_offset(ClockReading(None))
    launch, start, departure = _fly(Flavour.ARDUPILOT, _mission(Flavour.ARDUPILOT, offset=written),
                                    utc_from=utc_from, written_for=written)
    assert start.outcome.result is result, start.outcome.message
    if result is StartResult.STARTED:
        assert written < launch.departure.utc - departure <= written + 0.003
    else:
        assert "no UTC time from the vehicle by its arming moment (its SYSTEM_TIME says 0: no GPS time yet)" \
            in start.outcome.message and not launch.armed


def test_the_start_asks_for_what_it_reads_and_the_firmware_sends_nothing_else():
    """SYSTEM_TIME once (REQUEST_MESSAGE), then SYSTEM_TIME and MISSION_CURRENT at 1 Hz
    (SET_MESSAGE_INTERVAL), one request at a time: the fake firmware of _fly sends nothing unasked but
    heartbeats (an ArduCopter's way), and the start needed nothing more."""
    air = _Air(Flavour.ARDUPILOT, _mission(Flavour.ARDUPILOT, offset=_written(0.0)), written_for=_written(0.0))
    air.run()
    asks = [(t, m.command, int(m.param1), m.param2) for t, m in air.sent
            if isinstance(m, CommandLong) and m.command in (mavlink.MAV_CMD_REQUEST_MESSAGE,
                                                            mavlink.MAV_CMD_SET_MESSAGE_INTERVAL)]
    request, interval = mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL
    system_time, current = mavlink.MAVLINK_MSG_ID_SYSTEM_TIME, mavlink.MAVLINK_MSG_ID_MISSION_CURRENT
    assert [a[1:] for a in asks] == [(request, system_time, 0.0), (interval, system_time, 1e6),
                                     (interval, current, 1e6)]
    assert asks[1][0] == pytest.approx(asks[0][0] + 0.02) and asks[2][0] == pytest.approx(asks[1][0] + 0.02)
    assert air.start.outcome.result is StartResult.STARTED
    heard = {type(m).__name__ for _, m in air.heard}
    assert heard <= {"Heartbeat", "CommandAck", "SystemTime", "Timesync", "MissionCurrent", "MissionItemReached",
                     "StatusText"}


class _Air:
    """A start and sitl_stubs.launch on one fake clock, ``latency`` s each way (or ``latency(now)`` for what is
    sent then): the vehicle answers as its
    firmware does (sitl_stubs.launch), sends HEARTBEAT every second and, ArduPilot, nothing else it was
    not asked for; its UTC clock is ``offset`` s from ours, none before ``utc_from``."""

    def __init__(self, flavour, mission, *, offset=0.0, written_for=0.0, utc_from=-math.inf, latency=0.01,
                 begin=T0 - 20.0):
        self.now, self.latency = begin, latency
        utc = lambda: self.now + offset if self.now >= utc_from else None        # noqa: E731
        self.launch = Launch(flavour, lambda: mission, utc, boot=T0 - 1000.0,
                             mission_current_unasked=flavour is Flavour.PX4)
        self.departure = T0 - 0.25 if flavour is Flavour.ARDUPILOT else T0    # held to its fraction of a second
        ardupilot = flavour is Flavour.ARDUPILOT
        delay_seq = len(start_items(datetime.fromtimestamp(T0 - 0.25 + written_for, timezone.utc))) if ardupilot \
            else None
        self.start = StartMission(self.departure, vehicle=VEHICLE, flavour=flavour, delay_seq=delay_seq,
                                  clock_offset_s=written_for)
        self.idle = MissionCurrent(0, 2)
        self.sent, self.heard, self._queue, self._n, self._beat = [], [], [], 0, self.now

    def run(self, until=T0 + 10):
        self._ground(self.start.start(self.now))
        while not self.start.done and self.now < until:
            launch = self.launch
            times = [(t, kind) for t, kind in ((self.start.next_deadline(), "ground"),
                                               (launch.next_deadline(), "mission"), (launch.next_stream(), "stream"),
                                               (self._beat, "beat")) if t is not None]
            times += [(self._queue[0][0], "arrival")] if self._queue else []
            self.now, kind = min(times, key=lambda e: e[0])
            if kind == "arrival":
                _, _, to_vehicle, msg = heapq.heappop(self._queue)
                if to_vehicle:
                    self._vehicle(self._answer(msg))
                else:
                    self.heard.append((self.now, msg))
                    self._ground(self.start.receive(VEHICLE, msg, self.now))
            elif kind == "ground":
                self._ground(self.start.on_timeout(self.now))
            elif kind == "mission":
                self._vehicle([*launch.on_timeout(self.now), *self._unasked()])
            elif kind == "stream":
                self._vehicle([m for i in launch.streams_due(self.now) if (m := self._message(i)) is not None])
            else:
                self._beat += 1.0
                self._vehicle([_heartbeat(launch.armed, launch.mode), *self._unasked()])
        return self.launch, self.start, self.departure

    def _ground(self, messages):
        self.sent += [(self.now, m) for m in messages]
        self._post(messages, to_vehicle=True)

    def _vehicle(self, messages):
        self._post(messages, to_vehicle=False)

    def _post(self, messages, *, to_vehicle):
        latency = self.latency(self.now) if callable(self.latency) else self.latency
        for m in messages:
            self._n += 1
            heapq.heappush(self._queue, (self.now + latency, self._n, to_vehicle, m))

    def _unasked(self):
        return [self.launch.mission_current(self.idle)] if self.launch.mission_current_with_heartbeat else []

    def _message(self, msg_id):
        if msg_id == mavlink.MAVLINK_MSG_ID_SYSTEM_TIME:
            return self.launch.system_time(self.now)
        return self.launch.mission_current(self.idle)

    def _answer(self, msg):
        launch, now = self.launch, self.now
        if isinstance(msg, Timesync):
            return launch.timesync(msg, now)
        if msg.command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
            return [_ack(msg.command, launch.set_interval(msg, now))]
        if msg.command == mavlink.MAV_CMD_DO_SET_MODE:
            return [_ack(msg.command, launch.set_mode(msg, now))]
        if msg.command == mavlink.MAV_CMD_REQUEST_MESSAGE:
            one = self._message(int(msg.param1))
            return [_ack(msg.command, mavlink.MAV_RESULT_ACCEPTED if one else mavlink.MAV_RESULT_DENIED),
                    *([one] if one else [])]
        result, messages = launch.command(msg, now)
        return [*messages, _ack(msg.command, result), *self._unasked()]


def _fly(flavour, mission, **kw):
    """The machine against sitl_stubs.launch on one fake clock (:class:`_Air`), until the start ends."""
    return _Air(flavour, mission, **kw).run()


def test_a_fleets_progress_shows_the_start_once_it_is_past_waiting():
    from types import SimpleNamespace

    from gateway.fleet import DroneReport, _reporter

    report = DroneReport("d1", "memory", 7)
    report.phase = "waiting for its departure at 17:00:30 UTC"
    start = _armed_ardupilot()
    changed = _reporter(report, None)
    waiting = ardupilot()
    waiting.start(T0 - 10)
    changed(SimpleNamespace(machine=waiting, done=False, machine_started_at=T0 - 10))
    assert report.phase == "waiting for its departure at 17:00:30 UTC"
    changed(SimpleNamespace(machine=start, done=False, machine_started_at=T0 - 3))
    assert report.phase == "arming"
    start.receive(VEHICLE, _ack(ARM), T0 - 2.9)
    start.receive(VEHICLE, _ack(START, mavlink.MAV_RESULT_FAILED), T0 - 2.8)      # refused: it disarms
    changed(SimpleNamespace(machine=start, done=False, machine_started_at=T0 - 3))
    assert report.phase == "disarming"


# --- the vehicle's clock (gateway.start.VehicleClock), fed by hand on a fake clock ----------------------

REQUEST, INTERVAL = mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL
SYSTEM_TIME_ID = mavlink.MAVLINK_MSG_ID_SYSTEM_TIME
BOOT = 43.0                    # the vehicle's boot clock is the driver's clock less this
OURS = 1000.0                  # our UTC is the driver's clock plus this


def _timesyncs(out):
    return [m for m in out if isinstance(m, Timesync)]


def _vehicle_time(stamped_at, offset):
    """The SYSTEM_TIME a vehicle ``offset`` s from our UTC stamps at driver time ``stamped_at``."""
    return SystemTime(int((stamped_at + OURS + offset) * 1e6), int((stamped_at - BOOT) * 1000))


def test_the_vehicle_clock_is_read_from_timesync_and_system_time_whatever_their_latency():
    """TIMESYNC pins its boot clock to ours to half the best round trip; SYSTEM_TIME pins its UTC to its
    boot clock, so a SYSTEM_TIME that comes 0.3 s late changes nothing."""
    from gateway.start import VehicleClock

    clock = VehicleClock(vehicle=VEHICLE, utc_offset_s=OURS)
    out = clock.start(50.0)
    assert [(m.command, m.param1) for m in out if isinstance(m, CommandLong)] == [(REQUEST, SYSTEM_TIME_ID)]
    [sync] = _timesyncs(out)
    assert sync.tc1 == 0
    [interval] = clock.receive(VEHICLE, _ack(REQUEST), 50.02)            # the next request after the ack
    assert (interval.command, interval.param1, interval.param2) == (INTERVAL, SYSTEM_TIME_ID, 1e6)
    assert clock.receive(VEHICLE, _ack(INTERVAL), 50.04) == []
    clock.receive(VEHICLE, Timesync(0, 999), 50.05)                     # the vehicle's own request: no answer
    clock.receive(VEHICLE, Timesync(int((50.01 - BOOT) * 1e9), sync.ts1 + 1), 50.05)   # not one of ours
    clock.receive(VEHICLE, Timesync(int((50.03 - BOOT) * 1e9), sync.ts1), 50.06)       # 60 ms round trip
    clock.receive(VEHICLE, _vehicle_time(50.5, -0.87), 50.8)            # stamped at 50.5, here 0.3 s later
    assert not clock.done                                               # the burst is not over
    now = 50.0
    while not clock.done:
        now = clock.next_deadline()
        for request in _timesyncs(clock.on_timeout(now)):               # 20 ms round trips, answered mid-way
            clock.receive(VEHICLE, Timesync(int((now + 0.01 - BOOT) * 1e9), request.ts1), now + 0.02)
    assert now == pytest.approx(50.4)                      # five TIMESYNCs 0.1 s apart, done at the last answer
    reading = clock.outcome
    assert reading.offset_s == pytest.approx(-0.87, abs=0.001) and reading.round_trip_s == pytest.approx(0.02)
    assert reading.uncertainty_s == pytest.approx(0.011) and reading.refused == ()
    assert reading.describe().endswith("s from ours (±0.011 s, TIMESYNC)")


def test_a_clock_reading_without_a_utc_time_waits_its_time_and_says_why():
    from gateway.start import VehicleClock

    timing = StartTiming(clock_wait_s=2.0)
    clock = VehicleClock(vehicle=VEHICLE, utc_offset_s=OURS, start_timing=timing)
    clock.start(50.0)
    sent, now = [], 50.0
    while not clock.done:
        now = clock.next_deadline()
        out = clock.on_timeout(now)
        sent += [m for m in out if isinstance(m, CommandLong)]
        clock.receive(VEHICLE, SystemTime(0, int((now - BOOT) * 1000)), now)     # no GPS time yet
    assert now == 52.0 and not clock.outcome.has_utc and clock.outcome.heard_time
    # each request sent three times, reply_s apart, confirmation counting, then the next one
    assert [(m.command, m.confirmation) for m in sent] == [(REQUEST, 1), (REQUEST, 2), (INTERVAL, 0), (INTERVAL, 1)]
    assert clock.outcome.refused == ("REQUEST_MESSAGE SYSTEM_TIME: no answer",)
    silent = VehicleClock(vehicle=VEHICLE, start_timing=timing)
    silent.start(0.0)
    while not silent.done:
        silent.on_timeout(silent.next_deadline())
    assert silent.outcome.describe() == "no UTC time from the vehicle (no SYSTEM_TIME)"


def test_without_timesync_the_clock_is_read_from_system_time_arrival():
    """A vehicle that answers no TIMESYNC: SYSTEM_TIME's UTC less our time at its arrival is a lower
    bound; half a command's round trip is added, the whole round trip is the uncertainty."""
    from gateway.start import VehicleClock

    clock = VehicleClock(vehicle=VEHICLE, utc_offset_s=OURS)
    clock.start(50.0)
    clock.receive(VEHICLE, _ack(REQUEST), 50.04)                         # a 40 ms command round trip
    clock.receive(VEHICLE, _vehicle_time(50.02, -0.5), 50.04)
    clock.receive(VEHICLE, _vehicle_time(51.02, -0.5), 51.20)            # a late one: no better bound
    while not clock.done:
        clock.on_timeout(clock.next_deadline())
    reading = clock.outcome
    assert reading.round_trip_s is None and reading.offset_s == pytest.approx(-0.5, abs=0.001)
    assert reading.uncertainty_s == pytest.approx(0.041)


def test_the_offset_a_mission_is_written_for_and_the_refusal_beyond_the_bound():
    from gateway.errors import TransferFailed
    from gateway.start import ClockReading, on_vehicle_clock, planned_offset
    from missions.items import Home, Mission
    from missions.start import held_departure, ms_of_day

    timing = StartTiming()
    margin = timing.clock_margin_s
    # the latest the vehicle's clock may be, and the margin: no UTC yet, our clock
    assert planned_offset(ClockReading(None)) == margin
    assert planned_offset(ClockReading(0.004, 0.006, 0.01, True)) == pytest.approx(0.010 + margin)
    assert planned_offset(ClockReading(-0.87, 0.003, 0.004, True)) == pytest.approx(-0.867 + margin)
    departure = datetime(2026, 12, 16, 17, 0, 30, tzinfo=timezone.utc)
    takeoff = MissionItem(seq=0, frame=Frame.GLOBAL_RELATIVE_ALT_INT, command=Command.NAV_TAKEOFF, z=30.0)
    mission = Mission.assemble([*start_items(departure), takeoff], home=Home(21.8, -102.3, 1880.0),
                               flavour=Flavour.ARDUPILOT)
    moved, offset, note = on_vehicle_clock("d1", mission, departure, ClockReading(-0.87, 0.003, 0.004, True), timing)
    assert offset == pytest.approx(-0.767) and "its NAV_DELAY is written on its clock, for -0.767 s" in note
    assert held_departure(moved).departure_ms == ms_of_day(departure) - 767      # two items now: 17:00:29 + 0.233 s
    assert [i.command for i in moved.real_items] == [Command.NAV_DELAY, Command.NAV_DELAY, Command.NAV_TAKEOFF]
    later, offset, note = on_vehicle_clock("d1", mission, None, ClockReading(None, heard_time=True), timing)
    assert offset == margin and note.startswith("no UTC time from the vehicle yet: its NAV_DELAY is written on our")
    assert held_departure(later).departure_ms == ms_of_day(departure) + 100      # its own items, the margin on
    with pytest.raises(TransferFailed, match="beyond 5 s, one of the clocks is wrong; not uploaded") as failed:
        on_vehicle_clock("d1", mission, departure, ClockReading(-18.0, 0.003, 0.004, True), timing)
    assert failed.value.result is StartResult.CLOCK_OFFSET


def test_the_last_moment_to_start_is_the_departures_whole_second_on_the_vehicles_clock():
    """Departure at x.9 s on our clock; on a clock 0.95 s behind it is (x-1).95: the NAV_DELAY waits
    for second x-1 there, which is x-0.05 here, so the start must go out before x-1.05 (tolerance and
    a reply) where without the offset x-1.0 is still in time."""
    departure, timing = T0 + 0.9, StartTiming(arm_lead_s=1.0, reply_s=0.5, clock_tolerance_s=0.5)
    on_ours = StartMission(departure, vehicle=VEHICLE, flavour=Flavour.ARDUPILOT, delay_seq=1, timing=timing)
    behind = StartMission(departure, vehicle=VEHICLE, flavour=Flavour.ARDUPILOT, delay_seq=1, timing=timing,
                          clock_offset_s=-0.95)
    on_ours.start(T0 - 1.02)
    behind.start(T0 - 1.02)
    assert on_ours.outcome is None and behind.outcome.result is StartResult.MISSED


def test_the_departure_is_seen_when_the_last_delay_item_is_reached():
    start = _armed_ardupilot()
    start.receive(VEHICLE, _ack(ARM), T0 - 2.9)
    start.receive(VEHICLE, _ack(START), T0 - 2.8)
    start.receive(VEHICLE, MissionItemReached(0), T0 - 0.5)             # not the delay item
    assert not start.done
    start.receive(VEHICLE, MissionItemReached(1), T0 + 0.004)          # ArduCopter: every completed item
    assert start.outcome.result is StartResult.STARTED and start.outcome.late_s == pytest.approx(0.004, abs=1e-6)
