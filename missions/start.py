"""How a mission waits for its departure time, per autopilot flavour.

A deconflicted flight must leave at its planned departure, not when it is uploaded or armed.

* **ArduPilot**: the first real item is ``MAV_CMD_NAV_DELAY`` until an absolute UTC time of day
  (param1 = -1, params 2–4 = hour, minute, second). ArduCopter's ``ModeAuto::do_nav_delay``
  (ArduCopter/mode_auto.cpp) takes a positive param1 as a relative delay and otherwise waits
  ``AP::rtc().get_time_utc(hour, min, sec, 0)`` milliseconds, checked by ``verify_nav_delay``; the
  item may come before the takeoff (``AP_Mission::is_takeoff_next`` skips ``NAV_DELAY`` when AUTO
  checks that a landed, armed copter's mission starts with a takeoff; the ArduPilot autotest
  ``NavDelayTakeoffAbsTime`` flies exactly this). The resolution is one second, so the departure is
  rounded *up* to the next whole second. The vehicle's clock must be set: ``get_time_utc`` returns 0
  without a time source (``AP_RTC``: GPS by default, ``RTC_TYPES``), and a time of day already
  past waits until the same time tomorrow; :mod:`gateway.start` checks both before it arms.
* **PX4** and **generic**: ``NAV_CMD_DELAY`` is relative only (PX4
  src/modules/navigator/mission_block.cpp: the item is "reached" at once and waits ``params[0]``
  seconds; an absolute param1 of -1 would not wait at all), so the mission carries nothing and the
  gateway sends ``MAV_CMD_MISSION_START`` at the departure (:mod:`gateway.start`).
"""

from __future__ import annotations

import math
from datetime import datetime, timedelta, timezone

from missions.errors import RouteError
from missions.items import Command, Flavour, Frame, Mission, MissionItem

__all__ = ["NAV_DELAY_UTC", "nav_delay_until", "delay_departure", "departure_second", "waits_in_mission"]

#: ``NAV_DELAY`` param1 meaning "until the UTC time of day in params 2–4" (ArduCopter: any param1 <= 0).
NAV_DELAY_UTC = -1.0


def waits_in_mission(flavour: Flavour) -> bool:
    """Whether the flavour's mission itself holds the departure (a first absolute ``NAV_DELAY``)."""
    return flavour is Flavour.ARDUPILOT


def departure_second(departure: datetime) -> datetime:
    """The departure rounded up to the whole UTC second an ArduPilot ``NAV_DELAY`` can express."""
    if departure.tzinfo is None:
        raise RouteError(f"departure time: needs a time zone, got {departure.isoformat()}")
    utc = departure.astimezone(timezone.utc)
    whole = utc.replace(microsecond=0)
    return whole if whole == utc else whole + timedelta(seconds=1)


def nav_delay_until(departure: datetime) -> MissionItem:
    """``MAV_CMD_NAV_DELAY`` until ``departure`` (rounded up to the second), UTC time of day, frame MISSION."""
    when = departure_second(departure)
    return MissionItem(seq=0, frame=Frame.MISSION, command=Command.NAV_DELAY, param1=NAV_DELAY_UTC,
                       param2=float(when.hour), param3=float(when.minute), param4=float(when.second))


def delay_departure(mission: Mission) -> tuple[int, int, int] | None:
    """``(hour, minute, second)`` UTC of the mission's first-item absolute ``NAV_DELAY``, or None."""
    real = mission.real_items
    if not real or real[0].command != Command.NAV_DELAY or not (real[0].param1 <= 0 or math.isnan(real[0].param1)):
        return None
    return int(real[0].param2), int(real[0].param3), int(real[0].param4)
