"""The autopilot's mission start: arming, ``MAV_CMD_MISSION_START`` and a first ``NAV_DELAY``, without I/O.

A :class:`Launch` is the part of one simulated vehicle that a ground station starts: it answers
``MAV_CMD_COMPONENT_ARM_DISARM`` and ``MAV_CMD_MISSION_START`` as the flavour's firmware does, runs
the stored mission's first ``NAV_DELAY`` on the vehicle's own UTC clock, and records when the drone
left the ground (the mission moved on to its takeoff while armed). Flight itself is not simulated.

ArduPilot (Copter):

* ``GCS_MAVLINK_Copter::handle_MAV_CMD_MISSION_START``: param1 or param2 not 0 is ``DENIED``; otherwise
  ``set_mode(AUTO)`` (``FAILED`` when it refuses), ``set_auto_armed(true)`` and
  ``mission.start_or_resume()``. It does not arm.
* ``ModeAuto::init`` (ArduCopter/mode_auto.cpp): no mission refuses AUTO; armed and landed with a mission
  that does not start with a takeoff refuses it with "Auto: Missing Takeoff Cmd"
  (``AP_Mission::starts_with_takeoff_cmd`` / ``is_takeoff_next`` skip ``NAV_DELAY``).
* ``ModeAuto::do_nav_delay``: param1 > 0 waits that many seconds; otherwise
  ``AP_RTC::get_time_utc(hour, min, sec, 0)`` milliseconds: 0 without a clock, the wait until that
  time of day, or until the same time tomorrow when it has passed; the text "Delaying %u sec".
  ``verify_nav_delay`` ends it once ``millis() - start > max``.
* ``GCS_MAVLINK::send_mission_current``: ``mission_state`` ACTIVE while the mission runs, ``seq`` the
  current command.

PX4:

* ``Commander`` ``VEHICLE_CMD_MISSION_START``: no valid mission is ``DENIED`` ("Mission start denied! No
  valid mission"); param1 must be finite, >= -1 and below the mission's item count, else ``DENIED``;
  then it switches to AUTO_MISSION *and arms*: ``ACCEPTED``. The first item is the takeoff, so the
  drone leaves at once.
* navigator ``NAV_CMD_DELAY`` is relative (mission_block.cpp), so PX4 missions here carry no delay.

Both:

* Disarm (param1 0): a landed vehicle disarms (``ACCEPTED``; ArduCopter's ``AP_Arming_Copter::disarm``
  also resets the mission); one that has left the ground refuses unless forced (param2 21196):
  ArduCopter ``FAILED`` (``AP_Arming_Copter::disarm``: a GCS disarm needs ``land_complete``), PX4
  ``TEMPORARILY_REJECTED`` with "Disarming denied: not landed" (``Commander::disarm``).
* Armed on the ground without leaving, it disarms itself after 10 s: ArduCopter's
  ``Copter::auto_disarm_check`` (``DISARM_DELAY``, default 10 s; it runs while landed at zero
  throttle, so also while a first ``NAV_DELAY`` holds the takeoff), PX4's
  ``Commander::handleAutoDisarm`` (``COM_DISARM_PRFLT``, not taken off since arming).

Arming runs no pre-arm checks (a real vehicle may refuse: the ground side reads the ack). Flight is
not simulated: a vehicle that left the ground never lands.

Its clock and what it sends of it (``SYSTEM_TIME``, ``TIMESYNC``):

* The UTC clock is ``rtc`` (seconds, None: no time source, as before a GPS fix); :func:`offset_clock`
  makes one that runs ahead of or behind ours (the fault an ArduCopter SITL has: its GPS time ran
  0.7–0.9 s behind this machine's). Its boot clock is the peer's clock since ``boot``.
* ``SYSTEM_TIME`` (time_unix_usec, time_boot_ms read together) goes out only at the interval a ground
  station set with ``MAV_CMD_SET_MESSAGE_INTERVAL``, or once on ``MAV_CMD_REQUEST_MESSAGE``, unless the
  behaviour streams it unasked (``system_time_s``). ArduPilot: SYSTEM_TIME is in the ``EXTRA3`` stream
  (ArduCopter/GCS_MAVLink_Copter.cpp ``STREAM_EXTRA3_msgs``) at the ``SRn_EXTRA3`` rate, which a ground
  station asks for (an ArduCopter V4.7.0-dev SITL sent none to one that asked for nothing);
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
from typing import Callable

from gateway.dialect import mavlink
from gateway.messages import CommandLong, MissionCurrent, MissionItemReached, StatusText, SystemTime, Timesync
from missions.items import Command, Flavour, MissionItem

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
HOME_POSITION, GLOBAL_POSITION_INT = mavlink.MAVLINK_MSG_ID_HOME_POSITION, mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT
#: The messages whose interval a ground station may set here (what a peer sends of them: its launch's
#: SYSTEM_TIME and MISSION_CURRENT, its :mod:`sitl_stubs.position`); any other is refused as one the firmware
#: has no stream for (the real firmware would take those it has, such as ATTITUDE, which the stub never sends).
STREAMED = frozenset({SYSTEM_TIME, MISSION_CURRENT, HOME_POSITION, GLOBAL_POSITION_INT})
#: ArduPilot's bounds on a set interval (GCS_MAVLINK::set_message_interval), seconds.
_MIN_INTERVAL_S, _MAX_INTERVAL_S = 0.001, 60.0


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
    """One vehicle's arming and mission start (see the module docstring). Not thread-safe."""

    def __init__(self, flavour: Flavour, stored: Callable[[], tuple[MissionItem, ...]],
                 rtc: Callable[[], float] | None, *, boot: float = 0.0, system_time_s: float | None = None,
                 mission_current_unasked: bool = True,
                 position_intervals_s: tuple[float | None, float | None] = (None, None)) -> None:
        self.flavour = flavour
        self._stored = stored
        self._rtc = rtc
        self._boot = boot
        #: Per streamed message: its interval (s) unasked; a ground station's interval replaces it.
        self._default_intervals = {SYSTEM_TIME: system_time_s, MISSION_CURRENT: None,
                                   **dict(zip((HOME_POSITION, GLOBAL_POSITION_INT), position_intervals_s))}
        self.intervals: dict[int, float | None] = dict(self._default_intervals)
        self._next_send: dict[int, float] = {}
        #: Whether MISSION_CURRENT goes out unasked with every heartbeat (the peer's default stream).
        self.mission_current_unasked = mission_current_unasked
        self.armed = False
        self.running = False
        self.seq: int | None = None
        self.departure: Departure | None = None
        self._delay_ends: float | None = None
        self._disarm_at: float | None = None                  # the auto-disarm, while armed on the ground

    # --- what the vehicle reports ------------------------------------------------------------------

    def utc(self) -> float | None:
        """The vehicle's UTC clock in seconds, None when it has no time source."""
        return None if self._rtc is None else self._rtc()

    def system_time(self, now: float) -> SystemTime | None:
        """The SYSTEM_TIME it sends now: ArduPilot with time 0 without a clock, PX4 none then."""
        utc = self.utc()
        if utc is None and self.flavour is not Flavour.ARDUPILOT:
            return None
        return SystemTime(0 if utc is None else int(utc * 1e6), int((now - self._boot) * 1000) % 2**32)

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
        """The streamed message ids due now (each then scheduled one interval on)."""
        due = []
        for msg_id, interval in self.intervals.items():
            if interval is None:
                continue
            at = self._next_send.setdefault(msg_id, now)
            if now >= at:
                due.append(msg_id)
                self._next_send[msg_id] = max(at + interval, now)
        return due

    @property
    def mission_current_with_heartbeat(self) -> bool:
        """Whether MISSION_CURRENT goes with each heartbeat (unasked, and no interval set for it)."""
        return self.mission_current_unasked and self.intervals[MISSION_CURRENT] is None

    def mission_current(self, idle: MissionCurrent) -> MissionCurrent:
        """The MISSION_CURRENT the vehicle streams: ``idle`` (the mission service's) unless running."""
        if not self.running:
            return idle
        return MissionCurrent(seq=self.seq, total=idle.total, mission_state=mavlink.MISSION_STATE_ACTIVE,
                              mission_mode=1, mission_id=idle.mission_id, fence_id=idle.fence_id,
                              rally_points_id=idle.rally_points_id)

    def next_deadline(self) -> float | None:
        return min((t for t in (self._delay_ends, self._disarm_at) if t is not None), default=None)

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
            self._arm(now)
            return ACCEPTED, []
        if self.armed and self.departure is not None and m.param2 != FORCE_DISARM:
            if self.flavour is Flavour.ARDUPILOT:
                return FAILED, []
            return TEMPORARILY_REJECTED, [StatusText(mavlink.MAV_SEVERITY_CRITICAL, "Disarming denied: not landed")]
        self._disarm()
        return ACCEPTED, []

    def _arm(self, now: float) -> None:
        if not self.armed and self.departure is None:
            self._disarm_at = now + AUTO_DISARM_S
        self.armed = True

    def _disarm(self) -> None:
        self.armed = self.running = False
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
        if self.running:
            return ACCEPTED, []
        self.running = True
        return ACCEPTED, self._enter(0, now)

    # --- the mission ---------------------------------------------------------------------------------

    def on_timeout(self, now: float) -> list:
        """Disarmed for waiting too long on the ground, or the NAV_DELAY is over: go on to the next item."""
        if self._disarm_at is not None and now >= self._disarm_at:
            self._disarm()
            return []
        if self._delay_ends is None or now < self._delay_ends:
            return []
        self._delay_ends = None
        # ArduCopter ModeAuto::verify_command (mode_auto.cpp) reports every completed item, asked or not
        return [MissionItemReached(self.seq), *self._enter(self._index + 1, now)]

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
        if item.command in _TAKEOFFS and self.armed and self.departure is None:
            self.departure = Departure(now, self.utc())
            self._disarm_at = None
        return []

    def _nav_delay(self, item: MissionItem, now: float) -> list:
        """ArduCopter ``ModeAuto::do_nav_delay`` (see the module docstring)."""
        if item.param1 > 0:
            delay_ms = int(item.param1 * 1000)
        else:
            utc = self.utc()
            delay_ms = 0 if utc is None else ms_until_time_of_day(utc, int(item.param2), int(item.param3),
                                                                   int(item.param4))
        self._delay_ends = now + delay_ms / 1000.0
        return [StatusText(mavlink.MAV_SEVERITY_INFO, f"Delaying {delay_ms // 1000} sec")]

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
