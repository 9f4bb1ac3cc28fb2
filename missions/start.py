"""How a mission waits for its departure time, per autopilot flavour.

A deconflicted flight must leave at its planned departure, not when it is uploaded or armed.

* **ArduPilot**: the mission begins with ``MAV_CMD_NAV_DELAY`` until an absolute UTC time of day
  (param1 = -1, params 2–4 = hour, minute, second) and, when the departure is not on a whole second,
  a second ``NAV_DELAY`` of the remaining fraction (param1 > 0, seconds). ArduCopter's
  ``ModeAuto::do_nav_delay`` (ArduCopter/mode_auto.cpp) takes a positive param1 as a relative delay
  (``seconds * 1000`` ms: ``Navigation_Delay_Command.seconds`` is a float, so milliseconds count)
  and otherwise waits ``AP::rtc().get_time_utc(hour, min, sec, 0)`` ms, a whole-second time of day
  counted from the UTC time truncated to the ms (``get_system_clock_utc``); ``verify_nav_delay`` ends
  each on the first ``millis()`` with ``millis() - start > max``. Together they leave after the departure
  rounded up to the millisecond, by 0-2 ms after the second and 1 ms after the fraction's wait (the
  truncations and the ``>``; then the main loop's step), never before it on the vehicle's clock. The
  items may come before the takeoff:
  ``AP_Mission::is_takeoff_next`` skips ``NAV_DELAY`` when AUTO checks that a landed, armed copter's
  mission starts with a takeoff (the ArduPilot autotest ``NavDelayTakeoffAbsTime`` flies this). The
  vehicle's clock must be set: ``get_time_utc`` returns 0 without a time source (``AP_RTC``: GPS by
  default, ``RTC_TYPES``), and a time of day already past waits until the same time tomorrow;
  :mod:`gateway.start` checks both before it arms.
  That clock is the vehicle's, not ours (an ArduCopter SITL's GPS time ran 0.7–0.9 s behind this
  machine's clock), so the items must name the departure *on the vehicle's clock*: the planned UTC
  departure plus the vehicle clock's offset from ours. The builder writes the planned departure;
  :func:`retimed` (or :func:`shifted`, for a mission whose departure is known only from its items)
  writes it again for the offset :mod:`gateway.fleet` measures before the upload
  (:class:`gateway.start.VehicleClock`), so the offset reaches the mission before it is uploaded: the
  latest the vehicle's clock may be (:func:`gateway.start.planned_offset`), so that it never leaves early.
* **PX4** and **generic**: ``NAV_CMD_DELAY`` is relative only (PX4
  src/modules/navigator/mission_block.cpp: the item is "reached" at once and waits ``params[0]``
  seconds; an absolute param1 of -1 would not wait at all), so the mission carries nothing and the
  gateway sends ``MAV_CMD_MISSION_START`` at the departure (:mod:`gateway.start`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from datetime import datetime, timedelta, timezone

from missions.errors import RouteError
from missions.items import Command, Flavour, Frame, Mission, MissionItem

__all__ = ["NAV_DELAY_UTC", "START_HORIZON_S", "Hold", "start_items", "departure_instant", "held_departure",
           "waits_in_mission", "ms_of_day", "mid_mission_holds", "retimed", "shifted"]

#: ``NAV_DELAY`` param1 meaning "until the UTC time of day in params 2–4" (ArduCopter: any param1 <= 0).
NAV_DELAY_UTC = -1.0
_DAY_MS = 24 * 3600 * 1000
#: How far ahead a timed mission's departure may be when it is uploaded: the NAV_DELAY holds a UTC
#: time of day, and the vehicle leaves at its next occurrence (ArduCopter ``ModeAuto::do_nav_delay``),
#: so a departure a day or more ahead would leave early; an hour is left for the upload and the start.
START_HORIZON_S = 23 * 3600.0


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
    return _held(mission.real_items)


def _held(real: Sequence[MissionItem]) -> Hold | None:
    """The time the first of ``real`` hold the vehicle until, as :func:`start_items` writes it, or None."""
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


def _runs(items: Sequence[MissionItem]) -> Iterator[tuple[MissionItem, Hold | None]]:
    """``items`` walked as written: ``(item, None)`` for each item, but ``(first item, its Hold)`` once for
    the items of a hold until a time (:func:`start_items`' one or two)."""
    i = 0
    while i < len(items):
        hold = _held(items[i:])
        yield items[i], hold
        i += 1 if hold is None else hold.last_seq - items[i].seq + 1


def mid_mission_holds(mission: Mission) -> tuple[tuple[int, Hold], ...]:
    """The holds until a time after the mission's start items (its syncs, ``route_to_mission(holds_until=)``),
    in order: each as the seq of its ``NAV_DELAY`` until the UTC second (the item current while it waits)
    and its :class:`Hold`."""
    real = mission.real_items
    held = held_departure(mission)
    after = real if held is None else real[held.last_seq - real[0].seq + 1:]
    return tuple((item.seq, hold) for item, hold in _runs(after) if hold is not None)


#: The commands this project writes: none of them names another item's seq (as a DO_JUMP would).
_WRITTEN = frozenset(int(c) for c in Command)


def retimed(mission: Mission, departure: datetime) -> Mission:
    """``mission`` held until ``departure`` instead: its start items (:func:`held_departure`) written anew
    by :func:`start_items`, and every hold until a time mid-mission (a sync: the same items after a
    waypoint) moved by as much, the rest of the flight unchanged (renumbered when the number of items
    changes, one or two per hold). A mission that has commands this project does not write is
    renumbered never (a ``DO_JUMP`` would then point at the wrong item): a :class:`~missions.errors.RouteError`.
    """
    held = held_departure(mission)
    if held is None:
        raise RouteError(f"mission {mission.name!r}: no first NAV_DELAY to hold a departure")
    real = mission.real_items
    count = held.last_seq - real[0].seq + 1
    moved_ms = (ms_of_day(departure_instant(departure)) - held.departure_ms + _DAY_MS // 2) % _DAY_MS - _DAY_MS // 2
    new, rest = start_items(departure), []
    midnight = datetime(2000, 1, 1, tzinfo=timezone.utc)
    for item, sync in _runs(real[count:]):
        rest += [item] if sync is None else \
            start_items(midnight + timedelta(milliseconds=(sync.departure_ms + moved_ms) % _DAY_MS))
    if len(new) + len(rest) != len(real) and any(int(item.command) not in _WRITTEN for item in rest):
        raise RouteError(f"mission {mission.name!r}: a departure at {departure.isoformat()} needs {len(new)} "
                         f"NAV_DELAY items, it has {count}, and its items cannot be renumbered (it has commands "
                         "this project does not write, such as DO_JUMP)")
    head = mission.items[:len(mission.items) - len(real)]
    everything = (*head, *new, *rest)
    current = len(head) if len(everything) > len(head) else 0
    items = tuple(item.with_seq(seq, current=int(seq == current)) for seq, item in enumerate(everything))
    return dataclasses.replace(mission, items=items)


def shifted(mission: Mission, seconds: float) -> Mission:
    """``mission`` held ``seconds`` later (earlier when negative) than its start items say, to the
    millisecond, never earlier: for a mission whose departure is known from its items only (a UTC time
    of day; the date does not matter to a ``NAV_DELAY``)."""
    held = held_departure(mission)
    if held is None:
        raise RouteError(f"mission {mission.name!r}: no first NAV_DELAY to hold a departure")
    if not math.isfinite(seconds):
        raise RouteError(f"mission {mission.name!r}: cannot shift its departure by {seconds!r} s")
    midnight = datetime(2000, 1, 1, tzinfo=timezone.utc)
    return retimed(mission, midnight + timedelta(milliseconds=held.departure_ms) + timedelta(seconds=seconds))
