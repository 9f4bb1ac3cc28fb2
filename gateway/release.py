"""Sans-IO release of an ArduPilot that reached a sync late: it goes on to the item after the sync's hold.

A sync (docs/deconfliction.md, "Time resynchronisation") holds the drone at a waypoint with a
``NAV_DELAY`` until a UTC time of day (:func:`missions.start.start_items` after the waypoint).
ArduCopter's ``ModeAuto::do_nav_delay`` (ArduCopter/mode_auto.cpp) waits
``AP::rtc().get_time_utc(hour, min, sec, 0)`` ms, and ``AP_RTC::get_time_utc``
(libraries/AP_RTC/AP_RTC.cpp) counts to the *next* occurrence of that time of day: "if this time has
just past then you can expect a return value of roughly 86340000". A drone that reaches its sync after
its time hovers there a day, until its battery fails safe. The simulated ArduPilot does the same
(:func:`sitl_stubs.launch.ms_until_time_of_day`).

A :class:`Release` reads what the vehicle sends (``MISSION_CURRENT``, ``HEARTBEAT``, ``COMMAND_ACK``) and
releases it when it is at a sync's ``NAV_DELAY`` (the item ``MISSION_CURRENT`` names, mission ``ACTIVE``,
in AUTO and armed) more than ``tolerance_s`` after the sync's time: ``MAV_CMD_DO_SET_MISSION_CURRENT``
with param1 the first item after the sync's ``NAV_DELAY`` items (the next waypoint), param2 0 (no
reset). ArduPilot (libraries/GCS_MAVLink/GCS_Common.cpp): ``handle_command_long`` runs it as a
``COMMAND_INT`` (``try_command_long_as_command_int``); ``handle_command_do_set_mission_current`` answers
``DENIED`` for a param1 below -1, ``FAILED`` for an index not in the mission, else calls
``AP_Mission::set_current_cmd``, which with the mission running hands the index to
``advance_current_nav_cmd``: the waypoint starts at once (the delay is dropped, never reported reached),
the new current item is volunteered (``send_message(MSG_CURRENT_WAYPOINT)``) and the command ``ACCEPTED``.
The command rather than the older ``MISSION_SET_CURRENT`` message because it is acknowledged:
``handle_mission_set_current`` answers only with a ``MISSION_CURRENT`` of the seq asked for.
In AUTO that is all ArduCopter does (Plane alone also resumes a stopped mission, GCS_Mavlink.cpp);
a vehicle the planned response took out of AUTO (:mod:`gateway.response`) is not released.

The tolerance: a drone that reached its sync in time leaves at the sync's time on its clock, for which its
mission was written as for the latest that clock may be (:func:`gateway.start.planned_offset`): at or after
the sync's time on ours, by up to ``StartTiming.clock_tolerance_s`` (0.5 s), and says so in its next
``MISSION_CURRENT`` (5 Hz, :mod:`gateway.telemetry`); still at the sync
``TOLERANCE_S`` (2 s) after its time, it has passed that time on its clock and waits for the next day.

The command is sent again every ``reply_s`` (``confirmation`` counting up) until ``MISSION_CURRENT``
names an item after the sync's (:attr:`ReleaseResult.RELEASED`, acked or not: a lost ack changes
nothing), at most ``sends`` times while the vehicle is heard (a send into a silent link does not
count), then :attr:`ReleaseResult.NO_ANSWER`; an ack other than ``ACCEPTED`` ends it ``REFUSED``; a
vehicle taken out of AUTO, or off its mission, meanwhile ends it ``ABANDONED``. A send after the vehicle
did go on (its ``MISSION_CURRENT`` lost) starts the same waypoint again from where it is, on the same
line. The machine does no I/O and reads no clock.
"""

from __future__ import annotations

import enum
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from datetime import datetime

from gateway.dialect import mavlink
from gateway.errors import GatewayInputError
from gateway.messages import Address, CommandAck, CommandLong, Heartbeat, Message, MissionCurrent
from gateway.protocol import GCS_ADDRESS, Outcome, Result
from gateway.waits import vehicle_of
from missions.items import Mission
from missions.start import departure_instant, held_departure, mid_mission_holds

__all__ = ["TOLERANCE_S", "SENDS", "Sync", "ReleaseResult", "Released", "Release", "syncs_of"]

#: s after a sync's time from which a vehicle still at its NAV_DELAY is released (module docstring).
TOLERANCE_S = 2.0
#: Sends of the command before the release gives up.
SENDS = 5
_SET_CURRENT, _AUTO = mavlink.MAV_CMD_DO_SET_MISSION_CURRENT, 3     # ArduCopter Mode::Number::AUTO
_DAY_S = 24 * 3600


@dataclass(frozen=True)
class Sync:
    """A mission's ``number``-th sync (from 1): its ``NAV_DELAY`` until the UTC second (``seq``), the item
    after its delays (``resume_seq``) and its time on our UTC clock (``utc_s``)."""

    number: int
    seq: int
    resume_seq: int
    utc_s: float


def syncs_of(mission: Mission, departure: datetime) -> tuple[Sync, ...]:
    """The syncs of ``mission`` (as uploaded: written for the vehicle's clock, :func:`missions.start.retimed`)
    that leaves at ``departure`` (our clock): each sync's time is the departure plus as much as its items
    hold past the start items' (both moved alike for the vehicle's clock), at most a day on."""
    holds = mid_mission_holds(mission)
    if not holds:
        return ()
    start = held_departure(mission)
    if start is None:
        raise GatewayInputError(f"mission {mission.name!r}: holds until a time mid-mission but has no departure "
                                "to time them by")
    leaves = departure_instant(departure).timestamp()
    last = mission.items[-1].seq
    syncs = []
    for number, (seq, hold) in enumerate(holds, 1):
        if hold.last_seq >= last:
            raise GatewayInputError(f"mission {mission.name!r}: its sync at item {seq} is its last item")
        after_s = ((hold.departure_ms - start.departure_ms) / 1000.0) % _DAY_S
        syncs.append(Sync(number, seq, hold.last_seq + 1, leaves + after_s))
    return tuple(syncs)


class ReleaseResult(enum.Enum):
    SENT = "commanded, not yet confirmed"
    RELEASED = "released"
    REFUSED = "refused"
    NO_ANSWER = "no answer"
    ABANDONED = "abandoned"


@dataclass(frozen=True)
class Released:
    """A release of one sync: when the vehicle was first seen at it (``arrived_utc``), commanded, acked and
    seen past it (our UTC seconds)."""

    sync: Sync
    result: ReleaseResult
    arrived_utc: float
    commanded_utc: float
    acked_utc: float | None = None
    confirmed_utc: float | None = None
    message: str = ""

    @property
    def late_s(self) -> float:
        """How long after its time the vehicle reached the sync."""
        return self.arrived_utc - self.sync.utc_s

    def line(self) -> str:
        """``released from sync 2: late by 3.4 s`` (or what else became of it)."""
        late = f"late by {self.late_s:.1f} s"
        if self.result is ReleaseResult.RELEASED:
            return f"released from sync {self.sync.number}: {late}"
        return f"release from sync {self.sync.number} ({late}) {self.result.value}: {self.message}"

    def json(self) -> dict:
        def r(t: float | None) -> float | None:
            return None if t is None else round(t, 3)
        return {"sync": self.sync.number, "seq": self.sync.seq, "resume_seq": self.sync.resume_seq,
                "sync_utc": r(self.sync.utc_s), "arrived_utc": r(self.arrived_utc), "late_s": round(self.late_s, 3),
                "result": self.result.value, "commanded_utc": r(self.commanded_utc), "acked_utc": r(self.acked_utc),
                "confirmed_utc": r(self.confirmed_utc), "message": self.message}


class Release:
    """Releases one vehicle from the syncs it reaches late (module docstring). A :class:`gateway.protocol.Machine`
    (:attr:`done` once it is past its last sync), or a part of :class:`gateway.watch.Watch`, which forwards it
    every message. ``utc_offset_s``: our UTC less the driver's clock; ``on_release(released)`` is told each
    release once it ends. Not thread-safe."""

    def __init__(self, vehicle: Address, syncs: Sequence[Sync], *, utc_offset_s: float,
                 tolerance_s: float = TOLERANCE_S, own: Address = GCS_ADDRESS, reply_s: float = 0.5,
                 sends: int = SENDS, on_release: Callable[[Released], None] | None = None) -> None:
        self.vehicle, self.syncs, self.offset = Address(*vehicle), tuple(syncs), utc_offset_s
        self.tolerance_s, self.own, self.reply_s, self.sends = tolerance_s, Address(*own), reply_s, sends
        self._by_seq = {s.seq: s for s in self.syncs}
        self._on_release = on_release
        self.releases: list[Released] = []
        self._arrived: dict[int, float] = {}           # sync seq -> when first seen there (UTC)
        self._auto = False
        self._current: int | None = None
        self._pending: Released | None = None
        self._command: CommandLong | None = None
        self._sent = 0
        self._deadline: float | None = None
        self._heard: float | None = None

    @property
    def done(self) -> bool:
        """Past its last sync (MISSION_CURRENT beyond it), nothing pending."""
        return self._pending is None and (not self.syncs or (self._current or 0) > self.syncs[-1].seq)

    @property
    def outcome(self) -> Outcome | None:
        return Outcome(Result.SUCCESS) if self.done else None

    @property
    def phase(self) -> str:
        return "releasing from a sync" if self._pending is not None else "watching the syncs"

    def start(self, now: float) -> list[Message]:
        return []

    def next_deadline(self) -> float | None:
        return self._deadline

    def receive(self, source: Address, msg: Message, now: float) -> list[Message]:
        if source.system != self.vehicle.system:
            return []
        self._heard = now
        if isinstance(msg, CommandAck):
            self._acked(msg, now)
        elif isinstance(msg, Heartbeat) and source.component == self.vehicle.component and vehicle_of(source, msg):
            self._auto = msg.custom_mode == _AUTO and bool(msg.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
            if not self._auto and self._pending is not None:
                self._end(ReleaseResult.ABANDONED, now, "the vehicle left AUTO")
        elif isinstance(msg, MissionCurrent):
            return self._progress(msg, now)
        return []

    def on_timeout(self, now: float) -> list[Message]:
        """Send the command again when due, unless nothing was heard from the vehicle since (not counted)."""
        if self._deadline is None or now < self._deadline or self._pending is None:
            return []
        if self._heard is None or now - self._heard > self.reply_s:
            self._sent -= 1                                 # into a silent link
        if self._sent < self.sends:
            return self._send(now)
        self._end(ReleaseResult.NO_ANSWER, now, f"still at item {self._pending.sync.seq} after {self._sent} sends "
                                                "of DO_SET_MISSION_CURRENT")
        return []

    # --- what the vehicle says --------------------------------------------------------------------------

    def _progress(self, msg: MissionCurrent, now: float) -> list[Message]:
        utc, self._current = now + self.offset, msg.seq
        pending = self._pending
        if pending is not None:
            if msg.seq > pending.sync.seq:
                self._end(ReleaseResult.RELEASED, now, f"MISSION_CURRENT {msg.seq}")
            elif msg.seq != pending.sync.seq:
                self._end(ReleaseResult.ABANDONED, now, f"the vehicle went to item {msg.seq}")
            return []
        sync = self._by_seq.get(msg.seq)
        if sync is None or msg.mission_state != mavlink.MISSION_STATE_ACTIVE or not self._auto:
            return []
        arrived = self._arrived.setdefault(sync.seq, utc)
        if utc <= sync.utc_s + self.tolerance_s or any(r.sync == sync for r in self.releases):
            return []
        self._pending = Released(sync, ReleaseResult.SENT, arrived, utc)
        self._command = CommandLong(self.vehicle.system, self.vehicle.component, _SET_CURRENT, 0,
                                    float(sync.resume_seq), 0.0)
        self._sent = 0
        return self._send(now)

    def _acked(self, msg: CommandAck, now: float) -> None:
        pending = self._pending
        if pending is None or msg.command != _SET_CURRENT or msg.result == mavlink.MAV_RESULT_IN_PROGRESS \
                or msg.target_system not in (0, self.own.system):
            return
        if msg.result != mavlink.MAV_RESULT_ACCEPTED:
            self._pending = replace(pending, acked_utc=now + self.offset)
            self._end(ReleaseResult.REFUSED, now, f"DO_SET_MISSION_CURRENT refused (MAV_RESULT {msg.result})")
        elif pending.acked_utc is None:
            self._pending = replace(pending, acked_utc=now + self.offset)
            self._deadline = now + self.reply_s             # its MISSION_CURRENT should follow at once

    def _send(self, now: float) -> list[Message]:
        self._sent += 1
        self._deadline = now + self.reply_s
        return [replace(self._command, confirmation=min(self._sent - 1, 255))]

    def _end(self, result: ReleaseResult, now: float, message: str) -> None:
        confirmed = now + self.offset if result is ReleaseResult.RELEASED else None
        done = replace(self._pending, result=result, confirmed_utc=confirmed, message=message)
        self.releases.append(done)
        self._pending, self._command, self._deadline = None, None, None
        if self._on_release is not None:
            self._on_release(done)
