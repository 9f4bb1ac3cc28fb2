"""Missions start at their time: the ArduPilot NAV_DELAY, the simulated firmware's start (sitl_stubs.launch)."""

from __future__ import annotations

import dataclasses
import math
from datetime import datetime, timedelta, timezone

import struct

import pytest

from gateway.dialect import mavlink
from gateway.messages import CommandLong, MissionItemReached, Timesync
from missions.errors import RouteError
from missions.items import Command, Flavour, Frame, MissionItem
from missions.start import Hold, departure_instant, held_departure, ms_of_day, retimed, shifted, start_items
from sitl_stubs.launch import Launch, ms_until_time_of_day
from _mission_fixtures import SETTINGS, network_from_walk
from missions.build import route_to_mission
from missions.qgc_plan import read_qgc_plan, write_qgc_plan

UTC = timezone.utc


def test_departure_is_held_to_the_millisecond_never_before():
    at = datetime(2026, 12, 16, 17, 0, 5, tzinfo=UTC)
    assert departure_instant(at) == at
    assert departure_instant(at.replace(microsecond=1)) == at.replace(microsecond=1000)
    assert departure_instant(datetime(2026, 12, 16, 23, 59, 59, 999001, tzinfo=UTC)) == datetime(2026, 12, 17, tzinfo=UTC)
    # a whole second: one absolute item; another time zone is the same instant in UTC
    cet = timezone(timedelta(hours=1))
    [item] = start_items(datetime(2026, 12, 16, 18, 30, 0, tzinfo=cet))
    assert (item.command, item.frame, item.params) == (Command.NAV_DELAY, Frame.MISSION, (-1.0, 17.0, 30.0, 0.0))
    # a fraction: the whole second, then the fraction as a relative delay ArduCopter truncates to its ms
    absolute, fraction = start_items(at.replace(microsecond=218_400))
    assert absolute.params == (-1.0, 17.0, 0.0, 5.0) and fraction.param1 > 0
    assert int(struct.unpack("<f", struct.pack("<f", fraction.param1))[0] * 1000) == 219
    with pytest.raises(RouteError, match="time zone"):
        departure_instant(datetime(2026, 12, 16, 17, 0, 0))


def test_ardupilot_time_of_day_wait_matches_ap_rtc():
    noon = datetime(2026, 12, 16, 12, 0, 0, 250000, tzinfo=UTC).timestamp()
    assert ms_until_time_of_day(noon, 12, 0, 10) == 9750
    assert ms_until_time_of_day(noon, 12, 0, 0) == 24 * 3600 * 1000 - 250  # passed: the same time tomorrow
    assert ms_until_time_of_day(noon, 0, 0, 0) == 12 * 3600 * 1000 - 250


def _items(*commands):
    return tuple(MissionItem(seq=i, frame=Frame.MISSION if c in (Command.NAV_DELAY, Command.DO_CHANGE_SPEED)
                             else Frame.GLOBAL_RELATIVE_ALT, command=c, current=int(i == 0))
                 for i, c in enumerate(commands))


def _start(launch, now, p1=0.0):
    return launch.command(CommandLong(1, 1, mavlink.MAV_CMD_MISSION_START, 0, p1, 0.0), now)


def _arm(launch, now):
    return launch.command(CommandLong(1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1.0), now)


def test_ardupilot_holds_the_takeoff_until_its_utc_second():
    clock = {"utc": datetime(2026, 12, 16, 17, 0, 24, tzinfo=UTC).timestamp()}
    stored = _items(Command.NAV_WAYPOINT, Command.NAV_DELAY, Command.NAV_TAKEOFF, Command.NAV_WAYPOINT)
    stored = (stored[0],) + tuple(item if item.command != Command.NAV_DELAY else
                                  start_items(datetime(2026, 12, 16, 17, 0, 30, tzinfo=UTC))[0].with_seq(1)
                                  for item in stored[1:])
    launch = Launch(Flavour.ARDUPILOT, lambda: stored, lambda: clock["utc"])
    assert _start(launch, 0.0, p1=1)[0] == mavlink.MAV_RESULT_DENIED      # first-item not supported
    assert _arm(launch, 0.0)[0] == mavlink.MAV_RESULT_ACCEPTED
    result, messages = _start(launch, 0.0)
    assert result == mavlink.MAV_RESULT_ACCEPTED and messages[0].text == "Delaying 6 sec"
    # verify_nav_delay: done at the first millis() more than the 6000 ms after the one it began on (0)
    assert (launch.seq, launch.departure) == (1, None) and launch.next_deadline() == pytest.approx(6.001)
    assert launch.on_timeout(6.0) == [] and launch.departure is None
    clock["utc"] += 6.001
    launch.on_timeout(6.001)
    assert launch.seq == 2 and launch.departure.at == 6.001 and launch.next_deadline() is None


def test_armed_on_the_ground_a_vehicle_disarms_itself_after_10_s_even_in_its_nav_delay():
    """Copter::auto_disarm_check (DISARM_DELAY 10 s) runs while landed at zero throttle, and disarms through
    AP_Arming_Copter::disarm as a commanded disarm does: the mission reset, run again from its first item."""
    stored = _items(Command.NAV_WAYPOINT, Command.NAV_DELAY, Command.NAV_TAKEOFF)
    stored = (stored[0], start_items(datetime(2026, 12, 16, 17, 0, 30, tzinfo=UTC))[0].with_seq(1), stored[2])
    launch = Launch(Flavour.ARDUPILOT, lambda: stored, lambda: datetime(2026, 12, 16, 17, 0, 0, tzinfo=UTC).timestamp())
    _arm(launch, 0.0)
    _start(launch, 2.0)
    assert launch.running and launch.next_deadline() == 10.0        # before the 30 s delay ends
    texts = launch.on_timeout(10.0)
    assert not launch.armed and launch.departure is None
    assert launch.running and launch.seq == 1 and [t.text for t in texts] == ["Delaying 22 sec"]
    # its clock read first at 2.0: 17:00:30 waited for again, done on the millisecond after it
    assert launch.next_deadline() == pytest.approx(32.001)
    launch.on_timeout(launch.next_deadline())
    assert launch.seq == 2 and launch.departure is None and not launch.armed and launch.flight is None


def test_a_px4_disarms_itself_after_10_s_armed_on_the_ground_and_its_mission_stops():
    """Commander::handleAutoDisarm (COM_DISARM_PRFLT): disarmed, nothing running."""
    stored = _items(Command.NAV_TAKEOFF, Command.NAV_WAYPOINT)
    launch = Launch(Flavour.PX4, lambda: stored, None)
    _arm(launch, 0.0)
    assert launch.next_deadline() == 10.0
    assert launch.on_timeout(10.0) == [] and not launch.armed and not launch.running and launch.next_deadline() is None


def test_ardupilot_disarmed_in_its_nav_delay_runs_its_mission_again_disarmed_and_never_takes_off():
    """AP_Arming_Copter::disarm on the ground: ACCEPTED, the mission reset; in AUTO it runs again from its first
    item (the NAV_DELAY waits again for the same second) and its takeoff, disarmed, spins nothing."""
    clock = {"utc": datetime(2026, 12, 16, 17, 0, 24, tzinfo=UTC).timestamp()}
    stored = _items(Command.NAV_WAYPOINT, Command.NAV_DELAY, Command.NAV_TAKEOFF, Command.NAV_WAYPOINT)
    stored = (stored[0], start_items(datetime(2026, 12, 16, 17, 0, 30, tzinfo=UTC))[0].with_seq(1), *stored[2:])
    launch = Launch(Flavour.ARDUPILOT, lambda: stored, lambda: clock["utc"])
    _arm(launch, 0.0)
    _start(launch, 0.0)
    clock["utc"] += 2
    result, texts = _disarm(launch, 2.0)
    assert result == mavlink.MAV_RESULT_ACCEPTED and not launch.armed
    assert launch.running and launch.seq == 1 and [t.text for t in texts] == ["Delaying 4 sec"]
    assert launch.next_deadline() == pytest.approx(6.001)               # the same second: 17:00:30, and a tick
    clock["utc"] += 4.001
    launch.on_timeout(launch.next_deadline())
    assert launch.seq == 2 and launch.departure is None and not launch.armed and launch.flight is None


@pytest.mark.parametrize("flavour, refusal", [(Flavour.ARDUPILOT, mavlink.MAV_RESULT_FAILED),
                                              (Flavour.PX4, mavlink.MAV_RESULT_TEMPORARILY_REJECTED)])
def test_a_vehicle_that_left_the_ground_refuses_a_disarm_unless_forced(flavour, refusal):
    stored = _items(*([Command.NAV_WAYPOINT] if flavour is Flavour.ARDUPILOT else []), Command.NAV_TAKEOFF,
                    Command.NAV_WAYPOINT)
    launch = Launch(flavour, lambda: stored, None)
    landed = Launch(flavour, lambda: stored, None)
    for vehicle in (launch, landed):
        _arm(vehicle, 0.0)
    _start(launch, 1.0)
    assert launch.departure is not None
    result, texts = _disarm(launch, 2.0)
    assert result == refusal and launch.armed
    assert [t.text for t in texts] == ([] if flavour is Flavour.ARDUPILOT else ["Disarming denied: not landed"])
    assert _disarm(launch, 2.0, force=True)[0] == mavlink.MAV_RESULT_ACCEPTED and not launch.armed
    assert _disarm(landed, 2.0)[0] == mavlink.MAV_RESULT_ACCEPTED and not landed.armed


def _disarm(launch, now, force=False):
    return launch.command(CommandLong(1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0.0, 21196.0 if force else 0.0),
                          now)


def test_ardupilot_without_a_clock_does_not_wait_and_refuses_auto_without_takeoff():
    stored = _items(Command.NAV_WAYPOINT, Command.NAV_DELAY, Command.NAV_TAKEOFF)
    stored = (stored[0], start_items(datetime(2026, 12, 16, 17, 0, 30, tzinfo=UTC))[0].with_seq(1), stored[2])
    launch = Launch(Flavour.ARDUPILOT, lambda: stored, None)
    _arm(launch, 5.0)
    assert _start(launch, 5.0)[1][0].text == "Delaying 0 sec"        # AP_RTC has no time: get_time_utc is 0
    assert launch.next_deadline() == pytest.approx(5.001)           # verify_nav_delay: the next millisecond
    launch.on_timeout(launch.next_deadline())
    assert launch.departure.at == pytest.approx(5.001) and launch.departure.utc is None
    no_takeoff = _items(Command.NAV_WAYPOINT, Command.NAV_DELAY, Command.NAV_WAYPOINT)
    armed = Launch(Flavour.ARDUPILOT, lambda: no_takeoff, None)
    _arm(armed, 0.0)
    result, messages = _start(armed, 0.0)
    assert result == mavlink.MAV_RESULT_FAILED and messages[0].text == "Auto: Missing Takeoff Cmd"


def test_px4_mission_start_arms_and_leaves_at_once():
    stored = _items(Command.NAV_TAKEOFF, Command.NAV_WAYPOINT)
    launch = Launch(Flavour.PX4, lambda: stored, lambda: 0.0)
    assert _start(launch, 1.0, p1=2)[0] == mavlink.MAV_RESULT_DENIED      # not below the item count
    assert _start(launch, 1.0)[0] == mavlink.MAV_RESULT_ACCEPTED
    assert launch.armed and launch.departure.at == 1.0
    empty = Launch(Flavour.PX4, lambda: (), lambda: 0.0)
    assert _start(empty, 1.0)[0] == mavlink.MAV_RESULT_DENIED and not empty.armed


def test_an_ardupilot_mission_waits_in_its_first_item_and_the_others_do_not_change(tmp_path):
    network, route = network_from_walk([("airway", (300, 0), []), ("airway", (0, 300), [])])
    when = datetime(2026, 12, 16, 17, 4, 5, 300000, tzinfo=UTC)
    plain = route_to_mission(network, route, flavour=Flavour.ARDUPILOT, settings=SETTINGS)
    timed = route_to_mission(network, route, flavour=Flavour.ARDUPILOT, settings=SETTINGS, departure=when)
    first, second = timed.real_items[:2]
    assert (first.seq, first.current, first.command, second.command) == (1, 1, Command.NAV_DELAY, Command.NAV_DELAY)
    hold = Hold(2, ((17 * 60 + 4) * 60 + 5) * 1000 + 300)
    assert held_departure(timed) == hold and held_departure(plain) is None
    assert [i.command for i in timed.real_items[2:]] == [i.command for i in plain.real_items]
    assert timed.real_items[2].command == Command.NAV_TAKEOFF
    write_qgc_plan(timed, tmp_path / "timed.plan")                      # and it survives a .plan file
    assert held_departure(read_qgc_plan(tmp_path / "timed.plan")) == hold
    for flavour in (Flavour.PX4, Flavour.GENERIC):                   # started by the gateway instead
        assert route_to_mission(network, route, flavour=flavour, settings=SETTINGS, departure=when) == \
            route_to_mission(network, route, flavour=flavour, settings=SETTINGS)



@pytest.mark.parametrize("clock", [(25.0, 0.0, 0.0), (12.0, 61.0, 0.0), (12.0, 0.0, math.nan), (12.0, 0.5, 0.0)])
def test_a_first_nav_delay_that_is_no_time_of_day_holds_no_departure(clock):
    network, route = network_from_walk([("airway", (300, 0), []), ("airway", (0, 300), [])])
    timed = route_to_mission(network, route, flavour=Flavour.ARDUPILOT, settings=SETTINGS,
                             departure=datetime(2026, 12, 16, 17, 4, 5, tzinfo=UTC))
    first = timed.real_items[0]
    broken = dataclasses.replace(first, param2=clock[0], param3=clock[1], param4=clock[2])
    items = tuple(broken if item is first else item for item in timed.items)
    assert held_departure(timed) is not None
    assert held_departure(dataclasses.replace(timed, items=items)) is None


def test_retimed_writes_the_departure_anew_and_renumbers_the_flight():
    """The vehicle's clock is 0.87 s behind: the same flight, held until the departure on that clock
    (two NAV_DELAY items where one was), numbered again; :func:`shifted` does it from the items alone."""
    network, route = network_from_walk([("airway", (300, 0), []), ("airway", (0, 300), [])])
    when = datetime(2026, 12, 16, 17, 4, 5, tzinfo=UTC)
    timed = route_to_mission(network, route, flavour=Flavour.ARDUPILOT, settings=SETTINGS, departure=when)
    later = when - timedelta(seconds=0.87)
    moved = retimed(timed, later)
    assert held_departure(moved) == Hold(2, ms_of_day(departure_instant(later)))
    assert [i.seq for i in moved.items] == list(range(len(timed.items) + 1))
    assert [i.current for i in moved.items] == [0, 1] + [0] * (len(moved.items) - 2)
    strip = lambda items: [dataclasses.replace(i, seq=0, current=0) for i in items]     # noqa: E731
    assert strip(moved.real_items[2:]) == strip(timed.real_items[1:])      # the flight itself unchanged
    assert moved.fence == timed.fence and moved.home == timed.home
    assert retimed(moved, when) == timed                                   # and back
    assert held_departure(shifted(timed, -0.87)) == held_departure(moved)
    with pytest.raises(RouteError, match="no first NAV_DELAY"):
        retimed(route_to_mission(network, route, flavour=Flavour.ARDUPILOT, settings=SETTINGS), when)
    jumping = dataclasses.replace(timed, items=(*timed.items[:-1], dataclasses.replace(timed.items[-1], command=177)))
    with pytest.raises(RouteError, match="cannot be renumbered"):           # a DO_JUMP would point elsewhere
        retimed(jumping, later)
    assert held_departure(retimed(jumping, when + timedelta(seconds=2))).departure_ms == ms_of_day(when) + 2000


def test_system_time_goes_out_only_at_the_interval_asked_for():
    """sitl_stubs.launch as ArduPilot's GCS_MAVLINK::set_message_interval and PX4's: nothing unasked, the
    interval bounded to 1 ms..60 s, -1 stops, 0 the default (none), other negatives and param3 refused."""
    utc = datetime(2026, 12, 16, 17, 0, 0, tzinfo=UTC).timestamp()
    launch = Launch(Flavour.ARDUPILOT, lambda: (), lambda: utc, boot=100.0)
    assert launch.streams_due(105.0) == [] and launch.next_stream() is None
    ask = lambda us, p3=0.0: CommandLong(1, 1, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0,       # noqa: E731
                                         float(mavlink.MAVLINK_MSG_ID_SYSTEM_TIME), us, p3)
    assert launch.set_interval(ask(500_000.0), 105.0) == mavlink.MAV_RESULT_ACCEPTED
    assert launch.streams_due(105.0) == [mavlink.MAVLINK_MSG_ID_SYSTEM_TIME] and launch.next_stream() == 105.5
    assert launch.streams_due(105.4) == [] and launch.streams_due(105.5) == [mavlink.MAVLINK_MSG_ID_SYSTEM_TIME]
    sent = launch.system_time(105.5)
    assert (sent.time_unix_usec, sent.time_boot_ms) == (int(utc * 1e6), 5500)
    assert launch.set_interval(ask(-2.0), 106.0) == mavlink.MAV_RESULT_DENIED
    assert launch.set_interval(ask(1e6, 1.0), 106.0) == mavlink.MAV_RESULT_DENIED       # param3 must be 0
    assert launch.set_interval(ask(1e9), 106.0) == mavlink.MAV_RESULT_ACCEPTED and launch.intervals[2] == 60.0
    assert launch.set_interval(ask(10.0), 106.0) == mavlink.MAV_RESULT_ACCEPTED and launch.intervals[2] == 0.001
    for stop in (-1.0, 0.0):                                               # 0: the default, none here
        launch.set_interval(ask(1e6), 106.0)
        assert launch.set_interval(ask(stop), 107.0) == mavlink.MAV_RESULT_ACCEPTED and launch.next_stream() is None
    px4 = Launch(Flavour.PX4, lambda: (), None)
    assert px4.set_interval(ask(-5.0), 0.0) == mavlink.MAV_RESULT_ACCEPTED                 # PX4: any negative stops
    assert px4.system_time(1.0) is None                                    # PX4 sends none before its clock is set


def test_timesync_is_answered_with_the_boot_clock_and_reached_items_are_reported():
    launch = Launch(Flavour.ARDUPILOT, lambda: (), None, boot=100.0)
    assert launch.timesync(Timesync(0, 77), 102.5) == [Timesync(2_500_000_000, 77)]
    assert launch.timesync(Timesync(5, 77), 102.5) == []                   # an answer, not a request
    stored = _items(Command.NAV_WAYPOINT, Command.NAV_DELAY, Command.NAV_TAKEOFF)
    stored = (stored[0], start_items(datetime(2026, 12, 16, 17, 0, 30, tzinfo=UTC))[0].with_seq(1), stored[2])
    clock = {"utc": datetime(2026, 12, 16, 17, 0, 28, tzinfo=UTC).timestamp()}
    vehicle = Launch(Flavour.ARDUPILOT, lambda: stored, lambda: clock["utc"])
    _arm(vehicle, 0.0)
    _start(vehicle, 0.0)
    clock["utc"] += 2.001
    assert vehicle.on_timeout(2.001) == [MissionItemReached(1)] and vehicle.departure.at == 2.001


def test_its_utc_is_its_own_clock_plus_a_shift_so_a_late_read_changes_nothing():
    """AP_RTC::get_utc_usec is micros64() + rtc_shift: the UTC a vehicle sends and waits on follows its own
    clock, not whatever the time source says when the peer gets round to it (at a speed-up of 20, a
    thread held up 1.4 s between taking the time and reading the source would put it 28 s off)."""
    source = {"utc": datetime(2026, 12, 16, 17, 0, 0, tzinfo=UTC).timestamp()}
    launch = Launch(Flavour.ARDUPILOT, lambda: (), lambda: source["utc"], boot=100.0)
    first = launch.system_time(101.0)
    source["utc"] += 28.0                                          # the source read late, the moment the same
    again = launch.system_time(101.0)
    assert again == first and launch.utc(101.0) == source["utc"] - 28.0
    later = launch.system_time(103.5)
    assert later.time_unix_usec - first.time_unix_usec == (later.time_boot_ms - first.time_boot_ms) * 1000
