"""How a mission waits for its departure time, per autopilot flavour.

A deconflicted flight must leave at its planned departure, not when it is uploaded or armed.

* **ArduPilot**: the mission begins with ``MAV_CMD_NAV_DELAY`` until an absolute UTC time of day
  (param1 = -1, params 2–4 = hour, minute, second) and, when the departure is not on a whole second,
  a second ``NAV_DELAY`` of the remaining fraction (param1 > 0, seconds). ArduCopter's
  ``ModeAuto::do_nav_delay`` (ArduCopter/mode_auto.cpp) takes a positive param1 as a relative delay
  (``seconds * 1000`` ms: ``Navigation_Delay_Command.seconds`` is a float, so milliseconds count)
  and otherwise waits ``AP::rtc().get_time_utc(hour, min, sec, 0)`` ms, a whole-second time of day;
  ``verify_nav_delay`` ends each once ``millis() - start > max``. Together they leave at the departure
  rounded up to the millisecond, never before it. The items may come before the takeoff:
  ``AP_Mission::is_takeoff_next`` skips ``NAV_DELAY`` when AUTO checks that a landed, armed copter's
  mission starts with a takeoff (the ArduPilot autotest ``NavDelayTakeoffAbsTime`` flies this). The
  vehicle's clock must be set: ``get_time_utc`` returns 0 without a time source (``AP_RTC``: GPS by
  default, ``RTC_TYPES``), and a time of day already past waits until the same time tomorrow;
  :mod:`gateway.start` checks both before it arms.
* **PX4** and **generic**: ``NAV_CMD_DELAY`` is relative only (PX4
  src/modules/navigator/mission_block.cpp: the item is "reached" at once and waits ``params[0]``
  seconds; an absolute param1 of -1 would not wait at all), so the mission carries nothing and the
  gateway sends ``MAV_CMD_MISSION_START`` at the departure (:mod:`gateway.start`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from datetime import datetime, timedelta, timezone

from missions.errors import RouteError
from missions.items import Command, Flavour, Frame, Mission, MissionItem

__all__ = ["NAV_DELAY_UTC", "Hold", "start_items", "departure_instant", "held_departure", "waits_in_mission",
           "ms_of_day"]

#: ``NAV_DELAY`` param1 meaning "until the UTC time of day in params 2–4" (ArduCopter: any param1 <= 0).
NAV_DELAY_UTC = -1.0
_DAY_MS = 24 * 3600 * 1000


def waits_in_mission(flavour: Flavour) -> bool:
    """Whether the flavour's mission itself holds the departure (first ``NAV_DELAY`` items)."""
    return flavour is Flavour.ARDUPILOT


def departure_instant(departure: datetime) -> datetime:
    """When the ArduPilot start items make the vehicle leave: the departure rounded up to the millisecond."""
    if departure.tzinfo is None:
        raise RouteError(f"departure time: needs a time zone, got {departure.isoformat()}")
    utc = departure.astimezone(timezone.utc)
    whole = utc.replace(microsecond=utc.microsecond // 1000 * 1000)
    return whole if whole == utc else whole + timedelta(milliseconds=1)


def ms_of_day(moment: datetime) -> int:
    """Milliseconds since UTC midnight."""
    utc = moment.astimezone(timezone.utc)
    return ((utc.hour * 60 + utc.minute) * 60 + utc.second) * 1000 + utc.microsecond // 1000


def start_items(departure: datetime) -> tuple[MissionItem, ...]:
    """The ``NAV_DELAY`` items that hold an ArduPilot on the ground until ``departure`` (frame MISSION)."""
    when = departure_instant(departure)
    second = when.replace(microsecond=0)
    items = [MissionItem(seq=0, frame=Frame.MISSION, command=Command.NAV_DELAY, param1=NAV_DELAY_UTC,
                         param2=float(second.hour), param3=float(second.minute), param4=float(second.second))]
    fraction_ms = when.microsecond // 1000
    if fraction_ms:
        # half a millisecond more, so that the float32 param times 1000, truncated, is the fraction itself
        items.append(MissionItem(seq=0, frame=Frame.MISSION, command=Command.NAV_DELAY,
                                 param1=(fraction_ms + 0.5) / 1000.0))
    return tuple(items)


@dataclass(frozen=True, slots=True)
class Hold:
    """A mission's start items: the seq of the last one and the departure they make, in ms of the UTC day."""

    last_seq: int
    departure_ms: int


def held_departure(mission: Mission) -> Hold | None:
    """The departure the mission's first items hold it until (as :func:`start_items` writes them), or None."""
    real = mission.real_items
    if not real or real[0].command != Command.NAV_DELAY or not (real[0].param1 <= 0 or math.isnan(real[0].param1)):
        return None
    first = real[0]
    clock = (first.param2, first.param3, first.param4)
    if not all(math.isfinite(x) and x == int(x) and 0 <= x < top for x, top in zip(clock, (24, 60, 60))):
        return None                                       # not a time of day ArduPilot would wait until
    ms = ((int(first.param2) * 60 + int(first.param3)) * 60 + int(first.param4)) * 1000
    last = first
    if len(real) > 1 and real[1].command == Command.NAV_DELAY and real[1].param1 > 0:
        last = real[1]
        if not math.isfinite(last.param1):
            return None
        ms += int(last.param1 * 1000)
    return Hold(last.seq, ms % _DAY_MS)
