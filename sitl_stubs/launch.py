"""The autopilot's mission start: arming, ``MAV_CMD_MISSION_START`` and a first ``NAV_DELAY``, without I/O.

A :class:`Launch` is the part of one simulated vehicle that a ground station starts: it answers
``MAV_CMD_COMPONENT_ARM_DISARM`` and ``MAV_CMD_MISSION_START`` as the flavour's firmware does, runs
the stored mission's first ``NAV_DELAY`` on the vehicle's own UTC clock, and records when the drone
left the ground (the mission moved on to its takeoff while armed). Given a flight set-up, the mission
is then flown (:mod:`sitl_stubs.flight`: where the vehicle is, the items it reaches, its landing,
disarm and failsafe return); without one, flight is not simulated and a vehicle that left the
ground never lands.

ArduPilot (Copter):

* ``GCS_MAVLINK_Copter::handle_MAV_CMD_MISSION_START``: param1 or param2 not 0 is ``DENIED``; otherwise
  ``set_mode(AUTO)`` (``FAILED`` when it refuses), ``set_auto_armed(true)`` and
  ``mission.start_or_resume()``. It does not arm.
* ``ModeAuto::init`` (ArduCopter/mode_auto.cpp): no mission refuses AUTO; armed and landed with a mission
  that does not start with a takeoff refuses it with "Auto: Missing Takeoff Cmd"
  (``AP_Mission::starts_with_takeoff_cmd`` / ``is_takeoff_next`` skip ``NAV_DELAY``).
* ``ModeAuto::do_nav_delay``: ``nav_delay_time_start_ms = millis()``, then param1 > 0 waits that many
  seconds (``seconds * 1000``, truncated to whole ms); otherwise ``AP_RTC::get_time_utc(hour, min, sec, 0)``
  milliseconds, counted from the UTC time truncated to the millisecond (``get_system_clock_utc``:
  ``time_ms = get_utc_usec() / 1000``): 0 without a clock, the wait until that time of day, or until the
  same time tomorrow when it has passed; the text "Delaying %u sec" (the wait's whole seconds).
  ``verify_nav_delay`` ends it at the first ``millis()`` (boot ms, truncated) with ``millis() - start >
  max``: one tick past the wait, so a hold until a time of day ends after that time on the vehicle's
  clock, by up to 2 ms (the two truncations), never before it, and a relative one started on a tick
  (the next item starts as the previous ends) 1 ms after its wait (the main loop runs it every 2.5 ms
  at 400 Hz: later still, not simulated).
* ``GCS_MAVLINK::send_mission_current``: ``mission_state`` ACTIVE while the mission runs, ``seq`` the
  current command.

PX4:

* ``Commander`` ``VEHICLE_CMD_MISSION_START``: no valid mission is ``DENIED`` ("Mission start denied! No
  valid mission"); param1 must be finite, >= -1 and below the mission's item count, else ``DENIED``;
  then it switches to AUTO_MISSION *and arms*: ``ACCEPTED``. The first item is the takeoff, so the
  drone leaves at once.
* navigator ``NAV_CMD_DELAY`` is relative (mission_block.cpp), so PX4 missions here carry no delay.

Both:

* Disarm (param1 0): a landed vehicle disarms (``ACCEPTED``); one that has left the ground refuses unless
  forced (param2 21196): ArduCopter ``FAILED`` (ArduCopter/AP_Arming_Copter.cpp ``AP_Arming_Copter::disarm``:
  "do not allow disarm via mavlink if we think we are flying", a MAVLink disarm needs ``land_complete``), PX4
  ``TEMPORARILY_REJECTED`` with "Disarming denied: not landed" (``Commander::disarm``: not ``landed`` nor
  ``maybe_landed``). On the ground means before liftoff too: armed in a first ``NAV_DELAY``, or spooling up
  for the takeoff (ArduCopter's ``land_complete`` is cleared only once the takeoff's throttle lifts it;
  PX4's land detector says landed through ``COM_SPOOLUP_TIME``): the motors stop, it never leaves. An
  ArduCopter's disarm also resets the mission (``mission.reset()`` in ``AP_Arming_Copter::disarm``), and
  one in AUTO goes on running it from its first item, disarmed (``ModeAuto::run`` calls
  ``AP_Mission::update``, which loads the first command again): a first ``NAV_DELAY`` waits again, and its
  takeoff does not spin the motors (``Copter::update_auto_armed``: disarmed, ``auto_armed`` false).
* Armed on the ground without leaving, it disarms itself after 10 s: ArduCopter's
  ``Copter::auto_disarm_check`` (``DISARM_DELAY``, default 10 s; it runs while landed at zero
  throttle, so also while a first ``NAV_DELAY`` holds the takeoff; it disarms through
  ``AP_Arming_Copter::disarm``, so the mission is reset and run again as after a commanded disarm), PX4's
  ``Commander::handleAutoDisarm`` (``COM_DISARM_PRFLT``, not taken off since arming).
* ``MISSION_CLEAR_ALL`` of an ArduPilot's mission is refused (``MAV_MISSION_ERROR``) while it runs armed
  (:class:`sitl_stubs.vehicle.Vehicle`, ``AP_Mission::clear``); disarmed, even in AUTO, it is cleared.

Arming runs no pre-arm checks (a real vehicle may refuse: the ground side reads the ack).

Its flight mode and what it reports of the flight (HEARTBEAT, MISSION_CURRENT, GLOBAL_POSITION_INT,
EXTENDED_SYS_STATE):

* ``MAV_CMD_MISSION_START`` switches to AUTO (ArduCopter custom mode 3, ``ArduCopter/mode.h``; PX4
  main mode AUTO 4, sub mode MISSION 4, ``px4_custom_mode.h``); a failsafe return switches to its own
  mode (:mod:`sitl_stubs.failsafe`). HEARTBEAT carries the mode and the armed flag.
* ``MISSION_CURRENT`` (``GCS_MAVLINK::send_mission_current``): the current navigation item,
  ``mission_state`` ACTIVE while the mission runs, NOT_STARTED once another mode stopped it
  (``AP_Mission::stop`` in ``ModeAuto::exit``), COMPLETE when it ran out; ``mission_mode`` 1 in AUTO
  (``current_mode_requires_mission``); the seq is 0 once a disarm reset the mission
  (``AP_Mission::get_current_nav_index`` of ``AP_MISSION_CMD_INDEX_NONE``).
* ``GLOBAL_POSITION_INT`` and ``HOME_POSITION`` are the vehicle's :class:`sitl_stubs.position.Position`'s
  (at home before a flight, where the flight has it during one; nothing, or zeros, before its GPS fix);
  ``EXTENDED_SYS_STATE`` (``GCS_MAVLINK_Copter::landed_state``) on the ground before a flight, as the
  flight says during it.

Its clock and what it sends of it (``SYSTEM_TIME``, ``TIMESYNC``):

* The UTC clock is ``rtc`` (seconds, None: no time source, as before a GPS fix), read the first time it
  gives a time and kept from then on as a shift from the vehicle's own clock, as ArduPilot keeps it
  (libraries/AP_RTC/AP_RTC.cpp ``AP_RTC::get_utc_usec``: ``AP_HAL::micros64() + rtc_shift``): its UTC
  at a moment is that moment on its clock plus the shift, so that what it sends of both
  (``SYSTEM_TIME``) and the ``NAV_DELAY`` it waits agree to the microsecond however late the peer
  gets to them (a peer at a speed-up would multiply any gap between two clock reads).
  :func:`offset_clock` makes an ``rtc`` that runs ahead of or behind ours (the fault an ArduCopter SITL
  has: its GPS time ran 0.7–0.9 s behind this machine's). Its boot clock is the peer's clock since ``boot``.
* ``SYSTEM_TIME`` (time_unix_usec, time_boot_ms read together), like every streamed message here
  (:data:`STREAMED`), goes out only at the interval a ground station set with
  ``MAV_CMD_SET_MESSAGE_INTERVAL``, or once on ``MAV_CMD_REQUEST_MESSAGE``, unless the behaviour
  streams it unasked (``system_time_s``, ``position_intervals_s``: PX4's home and position). ArduPilot: SYSTEM_TIME is in the ``EXTRA3`` stream, position
  in ``POSITION``, MISSION_CURRENT in ``EXT_STAT``, EXTENDED_SYS_STATE in none
  (libraries/GCS_MAVLink/GCS_MAVLink_Parameters.cpp, ``STREAM_*_msgs``), at the ``SRn_*`` rates,
  all 0 by default on Copter (``AP_MAV_DEFAULT_STREAM_RATE_*``): a ground station asks (an
  ArduCopter V4.7.0-dev SITL sent none to one that asked for nothing);
  ``GCS_MAVLINK::send_system_time`` sends 0 without a time (``AP_RTC::get_utc_usec`` fails);
  ``handle_command_set_message_interval``: param3 not 0 ``DENIED``, -1 stops, 0 the default rate, other
  negatives ``DENIED``, below 1 ms 1 ms, above 60 s 60 s; ``handle_command_request_message``: sent,
  ``ACCEPTED``; a message it has no ``ap_message`` for ``DENIED`` / ``FAILED`` (libraries/GCS_MAVLink/
  GCS_Common.cpp). PX4: not streamed on a normal link (mavlink_main.cpp ``configure_streams_to_default``),
  nothing sent before the clock is set (streams/SYSTEM_TIME.hpp: only after 2001);
  ``MavlinkReceiver::set_message_interval``: negative stops, 0 the default, a stream it lacks ``FAILED``;
  ``handle_request_message_command``: ``DENIED`` when nothing was sent (mavlink_receiver.cpp).
* ``TIMESYNC`` with tc1 0 is answered at once with ts1 echoed and tc1 the boot clock in ns at receipt
  (ArduPilot ``GCS_MAVLINK::handle_timesync``: ``timesync_receive_timestamp_ns``; PX4
  ``MavlinkTimesync::handle_message``: ``hrt_absolute_time() * 1000``); one with tc1 set is an answer
  to the vehicle's own request and gets none.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from itertools import groupby
from typing import Callable

from gateway.dialect import mavlink
from gateway.messages import (CommandLong, ExtendedSysState, GlobalPositionInt, MissionCurrent, MissionItemReached,
                              StatusText, SystemTime, Timesync)
from missions.items import Command, Flavour, MissionItem
from planner.errors import FlightModelError
from sitl_stubs.battery import Battery
from sitl_stubs.failsafe import AUTO, LAND, LOITER, RTL, SMART_RTL_MODE
from sitl_stubs.flight import ON_GROUND, Flight, FlightSetup, Kind, mission_route
from sitl_stubs.position import GLOBAL_POSITION_INT, HOME_POSITION, POSITION_MESSAGES, Position

#: ``MAV_RESULT`` values.
ACCEPTED, DENIED, FAILED = mavlink.MAV_RESULT_ACCEPTED, mavlink.MAV_RESULT_DENIED, mavlink.MAV_RESULT_FAILED
TEMPORARILY_REJECTED = mavlink.MAV_RESULT_TEMPORARILY_REJECTED
#: ``MAV_CMD_COMPONENT_ARM_DISARM`` param2 that forces a disarm (MAVLink common.xml).
FORCE_DISARM = 21196
#: How long a vehicle armed on the ground waits for its takeoff before it disarms itself (both defaults).
AUTO_DISARM_S = 10.0
_DAY_MS = 24 * 60 * 60 * 1000
_TAKEOFFS = frozenset({Command.NAV_TAKEOFF, mavlink.MAV_CMD_NAV_VTOL_TAKEOFF})
SYSTEM_TIME, MISSION_CURRENT = mavlink.MAVLINK_MSG_ID_SYSTEM_TIME, mavlink.MAVLINK_MSG_ID_MISSION_CURRENT
EXTENDED_SYS_STATE, SYS_STATUS = mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, mavlink.MAVLINK_MSG_ID_SYS_STATUS
#: The messages whose interval a ground station may set here (what a peer sends of them: its launch's
#: SYSTEM_TIME and EXTENDED_SYS_STATE, its :mod:`sitl_stubs.position` HOME_POSITION and GLOBAL_POSITION_INT,
#: its mission service's MISSION_CURRENT); any other is refused as one the firmware has no stream for (the
#: real firmware would take those it has, such as ATTITUDE, which the stub never sends).
STREAMED = frozenset({SYSTEM_TIME, MISSION_CURRENT, HOME_POSITION, GLOBAL_POSITION_INT, EXTENDED_SYS_STATE, SYS_STATUS})
#: ArduPilot's bounds on a set interval (GCS_MAVLINK::set_message_interval), seconds.
_MIN_INTERVAL_S, _MAX_INTERVAL_S = 0.001, 60.0
#: Per flavour, how many intervals late a stream's message may go out and the next still be due on its
#: regular clock (:meth:`Launch.streams_due`): ArduPilot one, PX4 a half.
_CATCH_UP = {Flavour.ARDUPILOT: 1.0, Flavour.PX4: 0.5}
#: The HEARTBEAT custom mode in AUTO: ArduCopter ``Mode::Number::AUTO``; PX4 main mode AUTO (4) with
#: sub mode MISSION (4), ``custom_mode = main << 16 | sub << 24`` (px4_custom_mode.h).
_AUTO_MODE = {Flavour.ARDUPILOT: AUTO, Flavour.PX4: 4 << 16 | 4 << 24}
#: PX4's AUTO sub modes a ground station may switch to here (px4_custom_mode.h: LOITER 3, RTL 5, LAND 6), and the
#: ArduCopter mode the stub flies each as (PX4's own Return, RTL_TYPE, is not simulated: flown as ArduCopter's RTL).
_PX4_AUTO, _PX4_SUB_MODES = 4, {3: LOITER, 5: RTL, 6: LAND}
#: The ArduCopter modes a ground station may switch a vehicle to here (sitl_stubs.failsafe.plan_mode), and GUIDED
#: on the ground (to arm in: its flight in GUIDED is not simulated).
_SWITCHABLE = frozenset({LOITER, RTL, LAND, SMART_RTL_MODE})
_GUIDED = 4
#: The ArduCopter modes that refuse a ground station's arm, by their names (ArduCopter/mode.h: ``allows_arming``
#: false; AUTO's only with an ``AUTO_OPTIONS`` bit, off by default; AUTO_RTL is AUTO flying a landing sequence).
_NOT_ARMABLE = {AUTO: "AUTO", RTL: "RTL", LAND: "LAND", SMART_RTL_MODE: "SMARTRTL", 27: "AUTO RTL"}


def offset_clock(seconds: float, clock: Callable[[], float] = time.time) -> Callable[[], float]:
    """A UTC clock ``seconds`` ahead of ``clock`` (behind when negative): a vehicle whose time is off."""
    return lambda: clock() + seconds


def ms_until_time_of_day(now_utc_s: float, hour: int, minute: int, second: int) -> int:
    """``AP_RTC::get_time_utc(hour, min, sec, 0)``: milliseconds from ``now_utc_s`` to that UTC time of
    day, the same time tomorrow when it has passed today."""
    now_ms = int(now_utc_s * 1000) % _DAY_MS
    delay = (hour * 3600 + minute * 60 + second) * 1000 - now_ms
    return delay + _DAY_MS if delay < 0 else delay


@dataclass(frozen=True)
class Departure:
    """When a vehicle left the ground: its peer clock and its own UTC clock at that moment."""

    at: float
    utc: float | None


class Launch:
    """One vehicle's arming, mission start and flight (see the module docstring). Not thread-safe.

    ``setup`` gives what a flight flies with (:class:`sitl_stubs.flight.FlightSetup`), read when its
    takeoff starts, and ``position`` the vehicle's home and position (:mod:`sitl_stubs.position`), which
    the flight moves (both None: flight is not simulated, and no position is reported).
    """

    def __init__(self, flavour: Flavour, stored: Callable[[], tuple[MissionItem, ...]],
                 rtc: Callable[[], float] | None, *, boot: float = 0.0, system_time_s: float | None = None,
                 mission_current_unasked: bool = True,
                 position_intervals_s: tuple[float | None, float | None] = (None, None),
                 sys_status_s: float | None = None,
                 setup: Callable[[], FlightSetup] | None = None, position: Position | None = None,
                 battery: Battery | None = None) -> None:
        self.flavour = flavour
        self.battery = battery
        self._stored = stored
        self._rtc = rtc
        #: Its UTC less its clock (AP_RTC's ``rtc_shift``), once ``rtc`` has given a time (None: not yet).
        self._utc_shift: float | None = None
        self._boot = boot
        self._setup, self.position = setup, position
        #: Per streamed message: its interval (s) unasked; a ground station's interval replaces it.
        self._default_intervals = ({msg_id: None for msg_id in STREAMED} | {SYSTEM_TIME: system_time_s,
                                                                             SYS_STATUS: sys_status_s}
                                   | dict(zip((HOME_POSITION, GLOBAL_POSITION_INT), position_intervals_s)))
        self.intervals: dict[int, float | None] = dict(self._default_intervals)
        self._next_send: dict[int, float] = {}
        #: Whether MISSION_CURRENT goes out unasked with every heartbeat (the peer's default stream).
        self.mission_current_unasked = mission_current_unasked
        self.armed = False
        self.running = False
        self.seq: int | None = None
        #: The HEARTBEAT custom mode (0 until a mission starts: ArduCopter STABILIZE).
        self.mode = 0
        #: What MISSION_CURRENT says besides the vehicle's own while the mission does not run:
        #: ``(seq, mission_state, mission_mode)``, None for the vehicle's own (never started, or disarmed).
        self._reported: tuple[int, int, int] | None = None
        self.departure: Departure | None = None
        #: The flight the vehicle flies or flew last (None: none yet, or not simulated).
        self.flight: Flight | None = None
        self._armed_at: float | None = None
        self._delay_ends: float | None = None
        self._disarm_at: float | None = None                  # the auto-disarm, while armed on the ground
        self._grounded = False                                # its takeoff never leaves the ground (a fault)
        self._takeoff = 0                                     # the index of the real item its flight took off at

    # --- what the vehicle reports ------------------------------------------------------------------

    def utc(self, now: float) -> float | None:
        """The vehicle's UTC clock in seconds at ``now`` on its clock, None while it has no time source."""
        if self._utc_shift is None:
            source = None if self._rtc is None else self._rtc()
            if source is None:
                return None
            self._utc_shift = source - now
        return now + self._utc_shift

    def system_time(self, now: float) -> SystemTime | None:
        """The SYSTEM_TIME it sends now: ArduPilot with time 0 without a clock, PX4 none then."""
        utc = self.utc(now)
        if utc is None and self.flavour is not Flavour.ARDUPILOT:
            return None
        return SystemTime(0 if utc is None else int(utc * 1e6), self._boot_ms(now))

    def _boot_ms(self, now: float) -> int:
        return int((now - self._boot) * 1000) % 2**32

    def global_position(self, now: float) -> GlobalPositionInt | None:
        """GLOBAL_POSITION_INT now (:mod:`sitl_stubs.position`: where the flight has the vehicle, or at home;
        None: no position given)."""
        return None if self.position is None else self.position.message(GLOBAL_POSITION_INT, now, self.flight)

    def extended_sys_state(self, now: float) -> ExtendedSysState | None:
        """EXTENDED_SYS_STATE now: the flight's landed state, on the ground without one (None: no position given)."""
        if self.position is None:
            return None
        landed = self.flight.landed_state(now) if self.flight is not None else ON_GROUND
        return ExtendedSysState(mavlink.MAV_VTOL_STATE_UNDEFINED, landed)

    def sys_status(self, now: float):
        """SYS_STATUS now: the battery's charge, drawn in flight (:mod:`sitl_stubs.battery`; None: no battery)."""
        if self.battery is None:
            return None
        self.battery.update(now, self._in_air)
        return self.battery.status(self._in_air(now))

    def streamed(self, msg_id: int, now: float):
        """The message of a stream ``msg_id`` now (MISSION_CURRENT is the peer's: None here; None when the
        vehicle sends none, :meth:`system_time`, :meth:`sitl_stubs.position.Position.message`)."""
        if msg_id == SYSTEM_TIME:
            return self.system_time(now)
        if msg_id == EXTENDED_SYS_STATE:
            return self.extended_sys_state(now)
        if msg_id == SYS_STATUS:
            return self.sys_status(now)
        if msg_id in POSITION_MESSAGES and self.position is not None:
            return self.position.message(msg_id, now, self.flight)
        return None

    def timesync(self, message: Timesync, now: float) -> list:
        """The answer to a TIMESYNC request: ts1 echoed, tc1 the boot clock (ns) at receipt."""
        if message.tc1 != 0:
            return []
        return [Timesync(max(int((now - self._boot) * 1e9), 1), message.ts1)]

    def set_interval(self, m: CommandLong, now: float) -> int:
        """``MAV_CMD_SET_MESSAGE_INTERVAL`` (param1 message id, param2 µs) as the flavour answers it."""
        ardupilot = self.flavour is Flavour.ARDUPILOT
        if ardupilot and m.param3 != 0:
            return DENIED
        msg_id, interval_us = int(round(m.param1)), m.param2
        if msg_id not in STREAMED:
            return DENIED if ardupilot else FAILED
        if interval_us == 0:
            interval = self._default_intervals[msg_id]
        elif interval_us < 0:
            if ardupilot and interval_us != -1:
                return DENIED
            interval = None
        else:
            interval = min(max(interval_us / 1e6, _MIN_INTERVAL_S), _MAX_INTERVAL_S)
        self.intervals[msg_id] = interval
        self._next_send.pop(msg_id, None)
        if interval is not None:
            self._next_send[msg_id] = now            # the first one at once, then every interval
        return ACCEPTED

    def streams_due(self, now: float) -> list[int]:
        """The streamed message ids due now, each then scheduled as the firmware reschedules a stream: one
        interval after the time it was due, on a regular clock, unless it went out later than
        :data:`_CATCH_UP` intervals after that, then one interval after it went out (the slots in between
        are not sent: a vehicle whose loop ran late does not burst to catch up). ArduPilot:
        ``GCS_MAVLINK::update_send`` (libraries/GCS_MAVLink/GCS_Common.cpp, "we do not want to try to catch
        up too much"); PX4: ``MavlinkStream::update`` (src/modules/mavlink/mavlink_stream.cpp, ``1.5f *
        interval``)."""
        due, catch_up = [], _CATCH_UP[self.flavour]
        for msg_id, interval in self.intervals.items():
            if interval is None:
                continue
            at = self._next_send.setdefault(msg_id, now)
            if now >= at:
                due.append(msg_id)
                self._next_send[msg_id] = at + interval if now - at <= catch_up * interval else now + interval
        return due

    @property
    def mission_current_with_heartbeat(self) -> bool:
        """Whether MISSION_CURRENT goes with each heartbeat (unasked, and no interval set for it)."""
        return self.mission_current_unasked and self.intervals[MISSION_CURRENT] is None

    def mission_current(self, idle: MissionCurrent) -> MissionCurrent:
        """The MISSION_CURRENT the vehicle streams: ``idle`` (the mission service's) unless its mission
        runs or a flight changed what it reports (module docstring)."""
        if self.running:
            seq, state, mode = self.seq, mavlink.MISSION_STATE_ACTIVE, 1
        elif self._reported is not None:
            seq, state, mode = self._reported
        else:
            return idle
        return MissionCurrent(seq=seq, total=idle.total, mission_state=state, mission_mode=mode,
                              mission_id=idle.mission_id, fence_id=idle.fence_id, rally_points_id=idle.rally_points_id)

    def next_deadline(self) -> float | None:
        flight = self.flight.next_deadline() if self.flight is not None else None
        return min((t for t in (self._delay_ends, self._disarm_at, flight) if t is not None), default=None)

    def next_stream(self) -> float | None:
        """When the next streamed message is due (:meth:`streams_due`), None when nothing streams."""
        return min((self._next_send.get(m, -math.inf) for m, i in self.intervals.items() if i is not None),
                   default=None)

    # --- commands ------------------------------------------------------------------------------------

    def command(self, m: CommandLong, now: float) -> tuple[int, list]:
        """``(MAV_RESULT, messages)`` for an arm or mission-start command."""
        if m.command != mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            return self._mission_start(m, now)
        if m.param1 == 1:
            if self.flavour is Flavour.ARDUPILOT and not self.armed and self.mode in _NOT_ARMABLE:
                # AP_Arming_Copter::arm: "%s mode not armable" (check_failed, prefixed "Arm: ")
                return FAILED, [StatusText(mavlink.MAV_SEVERITY_CRITICAL, f"Arm: {_NOT_ARMABLE[self.mode]} mode not armable")]
            self._arm(now)
            return ACCEPTED, []
        if self.armed and self._in_air(now) and m.param2 != FORCE_DISARM:
            if self.flavour is Flavour.ARDUPILOT:
                return FAILED, []
            return TEMPORARILY_REJECTED, [StatusText(mavlink.MAV_SEVERITY_CRITICAL, "Disarming denied: not landed")]
        if self.flight is not None and self.armed:
            self.flight.halt(now)                     # the motors stop where it is (in the air: forced)
        return ACCEPTED, self._ground_disarm(now)

    def _ground_disarm(self, now: float) -> list:
        """A disarm on the ground, commanded or its own (``DISARM_DELAY``): ArduPilot's goes through
        ``AP_Arming_Copter::disarm`` either way (``Copter::auto_disarm_check`` calls
        ``arming.disarm(AP_Arming::Method::DISARMDELAY)``), which resets the mission (module docstring)."""
        if self.flavour is Flavour.ARDUPILOT and self.armed:
            return self._landed_disarm(True, now)
        self._disarm()
        return []

    def set_mode(self, m: CommandLong, now: float) -> int:
        """``MAV_CMD_DO_SET_MODE`` (param1 the base mode with ``MAV_MODE_FLAG_CUSTOM_MODE_ENABLED``). ArduPilot:
        param2 the custom mode (``GCS_MAVLINK::_set_mode_common``: no custom flag ``UNSUPPORTED``,
        ``set_mode`` refusing ``FAILED``); PX4: param2 the main mode, param3 the sub mode
        (``Commander::handle_command`` ``VEHICLE_CMD_DO_SET_MODE``). A flying vehicle flies the new mode
        (:meth:`sitl_stubs.flight.Flight.switch`); one on the ground changes mode only, but switched to LAND it
        disarms (ArduCopter/mode_land.cpp ``ModeLand::run``: landed at ground idle, ``arming.disarm(LANDED)``;
        PX4's land detector disarms it after ``COM_DISARM_LAND``, here at once). Modes beyond
        LOITER, RTL, LAND and SMART_RTL, and GUIDED on the ground (PX4: AUTO's LOITER, RTL and LAND) are not
        simulated: ``FAILED``."""
        if not int(m.param1) & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return mavlink.MAV_RESULT_UNSUPPORTED
        if self.flavour is Flavour.PX4:
            mode = _PX4_SUB_MODES.get(int(m.param3)) if int(m.param2) == _PX4_AUTO else None
            reported = _PX4_AUTO << 16 | int(m.param3) << 24
        else:
            mode = int(m.param2) if int(m.param2) in _SWITCHABLE or int(m.param2) == _GUIDED else None
            reported = mode
        flying = self.flight is not None and self.flight.active and self.flight.in_air(now)
        if mode is None or (mode == _GUIDED and flying):
            return FAILED
        if reported == self.mode:
            return ACCEPTED                                # Copter::set_mode: already in it
        if flying and not self.flight.switch(mode, now):
            return FAILED
        self._switched(reported)
        if mode == LAND and self.armed and not flying:
            self._disarm()
        return ACCEPTED

    def set_current(self, seq: int, now: float) -> tuple[int, list]:
        """``(MAV_RESULT, messages)`` for ``MAV_CMD_DO_SET_MISSION_CURRENT`` (or ``MISSION_SET_CURRENT``) to
        item ``seq`` while the mission runs: ArduPilot's ``AP_Mission::set_current_cmd`` starts that item at
        once (``advance_current_nav_cmd``; ``FAILED`` for an index not in the mission, GCS_Common.cpp
        ``handle_command_do_set_mission_current``). Simulated while a ``NAV_DELAY`` holds the vehicle on the
        ground (the item starts now) or in flight (:meth:`sitl_stubs.flight.Flight.release`); elsewhere
        ``FAILED`` (not simulated)."""
        items = self._real_items()
        index = next((k for k, item in enumerate(items) if item.seq == seq), None)
        if index is None or not self.running or self.flavour is not Flavour.ARDUPILOT:
            return FAILED, []
        if self._delay_ends is not None:
            self._delay_ends = None
            return ACCEPTED, self._enter(index, now)
        if self.flight is None or not self.flight.active:
            return FAILED, []
        out = self._flown(now)
        if not self.flight.release(seq, now):
            return FAILED, out
        return ACCEPTED, out + self._flown(now)

    def _switched(self, mode: int) -> None:
        """In another flight mode than the mission's: the mission stops (``AP_Mission::stop`` in ``ModeAuto::exit``)."""
        if self.running:
            self._reported = (self.seq, mavlink.MISSION_STATE_NOT_STARTED, 0)
        self.mode, self.running = mode, False

    def _in_air(self, now: float) -> bool:
        """Whether the vehicle has left the ground and not landed (without a flight: once it left, unless
        it never could)."""
        if self.flight is not None:
            return self.flight.in_air(now)
        return self.departure is not None and not self._grounded

    def _arm(self, now: float) -> None:
        if not self.armed:
            self._armed_at = now
            if not self._in_air(now):
                self._disarm_at = now + AUTO_DISARM_S
        self.armed = True

    def _disarm(self) -> None:
        self.armed = self.running = False
        self._reported = None
        self._delay_ends = self._disarm_at = None

    def _mission_start(self, m: CommandLong, now: float) -> tuple[int, list]:
        items = self._real_items()
        if self.flavour is Flavour.ARDUPILOT:
            if m.param1 != 0 or m.param2 != 0:
                return DENIED, []
            if not items:
                return FAILED, []
            if self.armed and not self._starts_with_takeoff(items):
                return FAILED, [StatusText(mavlink.MAV_SEVERITY_CRITICAL, "Auto: Missing Takeoff Cmd")]
        else:
            if not items:
                return DENIED, [StatusText(mavlink.MAV_SEVERITY_CRITICAL, "Mission start denied! No valid mission")]
            if not (math.isfinite(m.param1) and -1 <= m.param1 < len(items)):
                return DENIED, []
            self._arm(now)
        self.mode = _AUTO_MODE.get(self.flavour, 0)
        if self.running:
            return ACCEPTED, []
        self.running = True
        return ACCEPTED, self._enter(0, now)

    # --- the mission ---------------------------------------------------------------------------------

    def on_timeout(self, now: float) -> list:
        """Disarmed for waiting too long on the ground, the NAV_DELAY is over (go on to the next item),
        or the flight's moment has come."""
        if self._disarm_at is not None and now >= self._disarm_at:
            return self._ground_disarm(now)
        out = self._flown(now) if self.flight is not None else []
        if self._delay_ends is None or now < self._delay_ends:
            return out
        # the next item starts when the delay ends (ModeAuto::verify_nav_delay, every loop), however late the
        # peer got to it: the flight computed ahead from then (upcoming) is the one flown
        ends, self._delay_ends = self._delay_ends, None
        # ArduCopter ModeAuto::verify_command (mode_auto.cpp) reports every completed item, asked or not
        return [*out, MissionItemReached(self.seq), *self._enter(self._index + 1, ends)]

    def _flown(self, now: float) -> list:
        """What the flight's events up to ``now`` make the vehicle do and say; of items reached at one
        instant, ArduPilot sends only the last (one pending MISSION_ITEM_REACHED index per link)."""
        out = []
        for _, moment in groupby(self.flight.due(now), key=lambda e: e.at):
            reached = None
            for event in moment:
                if event.kind is Kind.REACHED:
                    if self.flavour is not Flavour.ARDUPILOT:
                        out.append(MissionItemReached(event.value))
                    reached = event.value
                elif event.kind is Kind.CURRENT:
                    self.seq = event.value
                elif event.kind is Kind.TEXT:
                    out.append(StatusText(*event.value))
                elif event.kind is Kind.MODE:
                    self._switched(event.value)
                else:
                    out += self._landed_disarm(event.value, now)
            if reached is not None and self.flavour is Flavour.ARDUPILOT:
                out.append(MissionItemReached(reached))
        return out

    def _landed_disarm(self, restart: bool, now: float) -> list:
        """A disarm on the ground (once landed, or commanded): the mission reset (seq 0) and, ArduPilot in AUTO
        still running, started again from its first item, disarmed (module docstring); else complete or stopped."""
        running, in_auto = self.running, self.mode == _AUTO_MODE.get(self.flavour)
        self._disarm()
        if restart and running:
            self.running = True
            return self._enter(0, now)
        state = mavlink.MISSION_STATE_COMPLETE if in_auto else mavlink.MISSION_STATE_NOT_STARTED
        self._reported = (0 if self.flavour is Flavour.ARDUPILOT else self.seq or 0, state, int(in_auto))
        return []

    def _enter(self, index: int, now: float) -> list:
        items = self._real_items()
        if index >= len(items):
            self.running = False
            return []
        self._index = index
        self.seq = items[index].seq
        item = items[index]
        if item.command == Command.NAV_DELAY:
            return self._nav_delay(item, now)
        if item.command in _TAKEOFFS and self.armed and (self.flight is None or not self.flight.active):
            if self.departure is None:
                self.departure = Departure(now, self.utc(now))
            self._disarm_at = None
            self._fly(items, index, now)
        return []

    def upcoming(self) -> tuple | None:
        """:func:`sitl_stubs.flight.prepare`'s arguments for the flight the vehicle's next takeoff would fly now
        (None: no takeoff to come, or one flying): a PX4's ``MISSION_START`` arms it and takes off at once from its
        first item; an ArduPilot takes off when its first ``NAV_DELAY`` ends: while that runs, at its end, armed
        when it was, with the holds its later ``NAV_DELAY`` items make from then; before, armed long enough before
        (the ground station arms it ahead, :mod:`gateway.start`), and None for a mission with later ``NAV_DELAY``
        items, whose holds wait for its start."""
        items = self._real_items()
        if self._setup is None or not items or (self.flight is not None and self.flight.active):
            return None
        if self.flavour is not Flavour.ARDUPILOT:
            if self.armed or items[0].command != Command.NAV_TAKEOFF:
                return None
            setup = self._setup()
            return mission_route(items, 0, setup.home), setup, 0.0
        start = self._delay_ends if self.running else None
        if start is not None:
            takeoff, armed_s = self._index + 1, start - self._armed_at if self.armed else math.inf
        else:
            takeoff = next((k for k, item in enumerate(items) if item.command != Command.NAV_DELAY), len(items))
            armed_s = math.inf
        if takeoff >= len(items) or items[takeoff].command != Command.NAV_TAKEOFF:
            return None
        setup = self._setup()
        route = mission_route(items, takeoff, setup.home)
        if start is None and any(route.delays):
            return None
        return route, setup, armed_s, start, self._delay

    def _fly(self, items: tuple[MissionItem, ...], index: int, now: float) -> None:
        """Fly the mission from its takeoff at ``index`` (a mission the model cannot fly: not at all)."""
        if self._setup is None or items[index].command != Command.NAV_TAKEOFF:
            return
        setup = self._setup()
        self._grounded = setup.grounded
        if setup.grounded:                            # the motors spin, the vehicle stays where it is
            return
        try:
            self.flight = Flight(mission_route(items, index, setup.home), setup, start=now, armed_at=self._armed_at,
                                 nav_delay=self._delay)
        except FlightModelError:
            self.flight = None
        self._takeoff = index

    def mission_changed(self, now: float, flagged: int | None = None) -> None:
        """A mission item was stored at ``now`` (an upload's or a partial write's; ``flagged``: the item a whole
        upload marked ``current``, None: none): a vehicle flying its mission flies the holds of the stored items
        (:meth:`sitl_stubs.flight.Flight.rehold`). An ArduPilot those of the waypoints not yet current
        (``ModeAuto::do_nav_wp`` reads ``p1`` when a waypoint becomes current). A PX4 swaps in a whole mission
        once its last item is stored and, none flagged (or the item it flies), flies it on from its current item
        (``MissionBase::updateMavlinkMission`` keeps its index for the upload's -1); one flagging another item
        would send it there (the same function takes that index): not simulated, the flight goes on as it was."""
        flight = self.flight
        if flight is None or not flight.active or self.flavour not in (Flavour.ARDUPILOT, Flavour.PX4):
            return
        if self.flavour is Flavour.PX4 and flagged not in (None, self.seq):
            return
        items = self._real_items()
        if self._takeoff >= len(items) or items[self._takeoff].command != Command.NAV_TAKEOFF:
            return
        try:
            self.flight = flight.rehold(mission_route(items, self._takeoff, flight.setup.home), now)
        except FlightModelError:
            pass                                  # holds the model cannot fly: the flight goes on as it was

    def _nav_delay(self, item: MissionItem, now: float) -> list:
        """ArduCopter ``ModeAuto::do_nav_delay`` (see the module docstring)."""
        delay_ms, held_s = self._delay(item, now)
        self._delay_ends = now + held_s
        return [StatusText(mavlink.MAV_SEVERITY_INFO, f"Delaying {delay_ms // 1000} sec")]

    def _delay(self, item: MissionItem, now: float) -> tuple[int, float]:
        """A ``NAV_DELAY`` started at ``now``: ``(nav_delay_time_max_ms, how long it holds the vehicle in s)``:
        param1 seconds, or until its UTC time of day on the vehicle's clock (0 without one), ended by
        ``verify_nav_delay`` at the first boot millisecond more than that after the one it started on."""
        if item.param1 > 0:
            delay_ms = int(item.param1 * 1000)
        else:
            utc = self.utc(now)
            delay_ms = 0 if utc is None else ms_until_time_of_day(utc, int(item.param2), int(item.param3),
                                                                  int(item.param4))
        started_ms = (now - self._boot) * 1000.0
        return delay_ms, (math.floor(started_ms) + delay_ms + 1 - started_ms) / 1000.0

    def _real_items(self) -> tuple[MissionItem, ...]:
        items = self._stored()
        return items[1:] if self.flavour is Flavour.ARDUPILOT else items

    @staticmethod
    def _starts_with_takeoff(items: tuple[MissionItem, ...]) -> bool:
        """``AP_Mission::is_takeoff_next`` from the first item: over the next nav commands
        (``get_next_nav_cmd``: ids up to ``MAV_CMD_NAV_LAST``), skipping ``NAV_DELAY``, a takeoff."""
        for item in [i for i in items if i.command <= mavlink.MAV_CMD_NAV_LAST][:16]:
            if item.command in _TAKEOFFS:
                return True
            if item.command != Command.NAV_DELAY:
                return False
        return False

