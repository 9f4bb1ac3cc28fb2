"""An ArduPilot never leaves before its planned departure (the plan reserves the airspace from then on).

Its hold is a ``NAV_DELAY`` until a UTC second and one of the remaining fraction, run on its own clock,
which the gateway knows only to the measurement's uncertainty; the hold is written for the latest that
clock may be (gateway.start.planned_offset). Two independent checks:

* the hold as written, run by ArduCopter's arithmetic (an oracle written here from the firmware, not the
  stub's: ArduCopter/mode_auto.cpp ``do_nav_delay`` / ``verify_nav_delay``, libraries/AP_RTC/AP_RTC.cpp
  ``get_system_clock_utc`` / ``get_time_utc``; the float32 of a MAVLink param), for any true offset within
  the measurement: released at or after the departure on our clock, within the tolerance the start allows;
* a PX4, started by the gateway's ``MISSION_START``, is never sent it before the departure;
* the simulated ArduPilot (sitl_stubs.launch) releases its hold at or after the time on its clock, by at
  most what the firmware's ticks add (2 ms after the UTC second, 1 ms after the fraction's wait), whatever
  its boot and UTC clocks' fractions.
"""

from __future__ import annotations

from datetime import datetime, timedelta, timezone

import numpy as np
from hypothesis import given, settings, strategies as st

from gateway.dialect import mavlink
from gateway.messages import Address, CommandLong
from gateway.start import ClockReading, StartMission, StartTiming, on_vehicle_clock
from missions.items import Command, Flavour, Frame, Home, Mission, MissionItem
from missions.start import departure_instant, start_items
from sitl_stubs.launch import Launch

T0 = datetime(2026, 12, 16, 17, 0, 30, tzinfo=timezone.utc)
TIMING = StartTiming()
_DAY_MS = 86_400_000
TAKEOFF = MissionItem(seq=0, frame=Frame.GLOBAL_RELATIVE_ALT_INT, command=Command.NAV_TAKEOFF, z=30.0)


def _get_time_utc_ms(utc_us: int, hour: int, minute: int, second: int) -> int:
    """``AP_RTC::get_time_utc(hour, min, sec, 0)`` at UTC ``utc_us``: the ms to that time of day from the
    UTC time truncated to the ms (``get_system_clock_utc``), a day on when it has passed."""
    now_ms = utc_us // 1000 % _DAY_MS
    delay = ((hour * 60 + minute) * 60 + second) * 1000 - now_ms
    return delay + _DAY_MS if delay < 0 else delay


def _released_boot_us(items: list[MissionItem], boot_us: int, shift_us: int) -> int:
    """The boot time (µs) at which ArduCopter's run of the ``NAV_DELAY`` ``items``, the first started at
    ``boot_us``, ends: each ``do_nav_delay`` takes ``millis()`` and its wait (param1 > 0: the float32 times
    1000, truncated; else ``get_time_utc`` on ``micros64() + rtc_shift``), ``verify_nav_delay`` ends it at the
    first ``millis()`` with ``millis() - start > max``, and the next starts then."""
    for item in items:
        if item.param1 > 0:
            wait_ms = int(np.float32(item.param1) * np.float32(1000.0))
        else:
            wait_ms = _get_time_utc_ms(boot_us + shift_us, int(item.param2), int(item.param3), int(item.param4))
        boot_us = (boot_us // 1000 + wait_ms + 1) * 1000
    return boot_us


@settings(max_examples=400, deadline=None)
@given(fraction_us=st.integers(0, 999_999), true_s=st.floats(-2.0, 2.0), uncertainty_s=st.floats(0.0005, 0.15),
       error=st.floats(-1.0, 1.0), boot_us=st.integers(10**6, 10**10))
def test_a_hold_written_for_a_measured_offset_never_leaves_before_the_departure(fraction_us, true_s, uncertainty_s,
                                                                               error, boot_us):
    departure = T0 + timedelta(microseconds=fraction_us)
    measured = ClockReading(true_s + error * uncertainty_s, uncertainty_s, 2 * uncertainty_s, True)
    mission = Mission.assemble([*start_items(departure), TAKEOFF], home=Home(21.8, -102.3, 1880.0),
                               flavour=Flavour.ARDUPILOT)
    held, written, _ = on_vehicle_clock("d1", mission, departure, measured, TIMING)
    delays = [i for i in held.real_items if i.command == Command.NAV_DELAY]
    # started (MISSION_START) 2 s before the departure; the vehicle's UTC is ours plus true_s
    ours_at_start_us = round((departure.timestamp() - 2.0) * 1e6)
    shift_us = ours_at_start_us + round(true_s * 1e6) - boot_us
    left_us = _released_boot_us(delays, boot_us, shift_us) - boot_us + ours_at_start_us   # on our clock
    late_s = left_us / 1e6 - departure.timestamp()
    assert late_s >= 0, (written, late_s)
    # late by what was added for the clock (at most twice the uncertainty and the margin), the ms of rounding up
    # and the firmware's ticks: up to 2 ms after the UTC second, 1 ms after the fraction's wait
    assert late_s <= written - true_s + 0.004 <= 2 * uncertainty_s + TIMING.clock_margin_s + 0.004 + 1e-9


@settings(max_examples=300, deadline=None)
@given(boot=st.floats(0.0, 5000.0), shift_s=st.floats(-5.0, 5.0), ahead_s=st.floats(1.0, 8.0),
       fraction_us=st.integers(0, 999_999))
def test_the_simulated_ardupilot_releases_its_hold_at_or_after_its_time_on_its_clock(boot, shift_s, ahead_s,
                                                                                      fraction_us):
    """sitl_stubs.launch against the time its items name on its own clock (rounded up to the ms, as they
    hold it): never before it, by at most 3 ms after it (module docstring); armed and started ``ahead_s``
    before its whole second (after it, the hold waits a day), within its 10 s auto-disarm."""
    now = [10_000.0]
    departure = T0 + timedelta(microseconds=fraction_us)          # on its own clock
    items = (MissionItem(seq=0, frame=Frame.GLOBAL, command=Command.NAV_WAYPOINT), *start_items(departure), TAKEOFF)
    stored = tuple(item.with_seq(i) for i, item in enumerate(items))
    launch = Launch(Flavour.ARDUPILOT, lambda: stored, lambda: now[0] + shift_s, boot=now[0] - boot)
    now[0] = departure.timestamp() - shift_s - ahead_s
    arm = CommandLong(1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1.0)
    start = CommandLong(1, 1, mavlink.MAV_CMD_MISSION_START, 0, 0.0, 0.0)
    assert launch.command(arm, now[0])[0] == mavlink.MAV_RESULT_ACCEPTED
    assert launch.command(start, now[0])[0] == mavlink.MAV_RESULT_ACCEPTED
    for _ in range(10):                                              # its two holds, then the takeoff
        if launch.departure is not None:
            break
        now[0] = launch.next_deadline()
        launch.on_timeout(now[0])
    held = departure_instant(departure).timestamp()
    # float seconds of a 2026 UTC time resolve to about 0.25 µs
    assert held - 1e-6 <= launch.departure.utc <= held + 0.003 + 1e-6, launch.departure.utc - held


@settings(max_examples=200, deadline=None)
@given(begun_s=st.floats(0.0, 60.0), pokes=st.lists(st.floats(0.0, 1.0), max_size=20))
def test_a_px4_is_sent_its_mission_start_at_its_departure_never_before(begun_s, pokes):
    """PX4's start is the gateway's MISSION_START, which arms it and takes off (Commander): not one goes out
    before the departure, whenever the start began and however often it is woken before its deadline."""
    departure = T0.timestamp()
    start = StartMission(departure, vehicle=Address(7, 1), flavour=Flavour.PX4)
    now = departure - begun_s
    sent = [(now, m) for m in start.start(now)]
    for poke in sorted(pokes):                                       # woken early: a driver's spurious timeouts
        at = now + poke * (start.next_deadline() - now)
        sent += [(at, m) for m in start.on_timeout(at)]
    at = start.next_deadline()
    sent += [(at, m) for m in start.on_timeout(at)]
    starts = [t for t, m in sent if isinstance(m, CommandLong) and m.command == mavlink.MAV_CMD_MISSION_START]
    assert starts[:1] == [departure] and all(t >= departure for t in starts)   # then its re-sends
