"""Seeded fault scripts: what goes wrong on the link and in the vehicle, the same way every run.

A :class:`FaultScript` says what to do; a :class:`FaultPipe` (one per direction,
no I/O, driven by ``now``) does it to the messages passing through:

- random loss, duplication, latency plus jitter and reordering within a window
  of messages, per direction (:class:`LinkFaults`);
- dropping chosen messages, e.g. the first two ``MISSION_ACK`` going out
  (:class:`DropRule`);

and the vehicle consults it for the faults that live on board: a NACK with a
chosen code on item *k*, going silent after item *k* (a crash) for a while or
for good, coming back with empty storage, no GPS fix (no home) for a while,
a push in flight (:class:`Push`, a gust that carries the vehicle off its track),
and the faults of a flight a monitor must notice: a vehicle slower than it is
commanded (``speed_factor``), one that never leaves the ground (``no_takeoff``),
a battery that drains faster (``battery_drain``) and a radio link lost for a
while in flight (:class:`Outage`).

Every random choice comes from a generator seeded by ``(seed, direction,
message name)``, so the fate of the *n*-th ``MISSION_ITEM_INT`` does not depend
on how many heartbeats happened to pass before it: the same seed gives the same
run even on a real socket.
"""

from __future__ import annotations

import enum
import heapq
import itertools
import math
import random
from dataclasses import dataclass, field
from typing import Generic, TypeVar

from sitl_stubs.errors import FaultScriptError

#: A reorder window is released at the latest this long after its first message (keeps stop-and-wait moving).
REORDER_HOLD_S = 0.05

T = TypeVar("T")


class Direction(enum.Enum):
    """Which way a message travels, seen from the vehicle."""

    INBOUND = "in"    # ground → vehicle
    OUTBOUND = "out"  # vehicle → ground


class Fate(enum.Enum):
    """What a pipe did with one message (recorded in :attr:`FaultPipe.log`)."""

    PASSED = "passed"
    LOST = "lost"
    DROPPED = "dropped"        # by a DropRule
    DUPLICATED = "duplicated"  # passed, and a copy followed


def _check_probability(where: str, value: float) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0.0 <= value <= 1.0:
        raise FaultScriptError(f"fault script: {where}: {value!r} is not a probability in 0..1")


def _check_seconds(where: str, value: float) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (math.isfinite(value) and value >= 0):
        raise FaultScriptError(f"fault script: {where}: {value!r} is not a non-negative number of seconds")


def _check_count(where: str, value: int, minimum: int = 0) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise FaultScriptError(f"fault script: {where}: {value!r} is not an integer >= {minimum}")


@dataclass(frozen=True)
class LinkFaults:
    """Random faults of one direction of the link."""

    loss: float = 0.0
    duplicate: float = 0.0
    #: Messages are released in a shuffled order in groups of up to this many (0 or 1: in order).
    reorder_window: int = 0
    latency_s: float = 0.0
    jitter_s: float = 0.0

    def validate(self, where: str) -> None:
        _check_probability(f"{where}.loss", self.loss)
        _check_probability(f"{where}.duplicate", self.duplicate)
        _check_count(f"{where}.reorder_window", self.reorder_window)
        _check_seconds(f"{where}.latency_s", self.latency_s)
        _check_seconds(f"{where}.jitter_s", self.jitter_s)


@dataclass(frozen=True)
class DropRule:
    """Drop messages ``skip+1`` … ``skip+count`` of one MAVLink message name in one direction."""

    message: str
    direction: Direction = Direction.OUTBOUND
    count: int = 1
    skip: int = 0

    def validate(self, where: str) -> None:
        if not (isinstance(self.message, str) and self.message.isupper()):
            raise FaultScriptError(f"fault script: {where}.message: {self.message!r} is not a MAVLink message name")
        if not isinstance(self.direction, Direction):
            raise FaultScriptError(f"fault script: {where}.direction: {self.direction!r} is not a Direction")
        _check_count(f"{where}.count", self.count, 1)
        _check_count(f"{where}.skip", self.skip)


@dataclass(frozen=True)
class Push:
    """A lateral push in flight: ``after_s`` seconds after its takeoff command the vehicle is carried
    ``north_m``, ``east_m`` off its track at a steady speed over ``over_s`` seconds, then back over as
    long (a gust its position controller does not resist while it blows, as a real ArduCopter pushed
    in GUIDED with avoidance off). Seen from the vehicle: :meth:`offset` ``s`` s after the takeoff
    command, in metres east, north, up, and its rate."""

    after_s: float
    north_m: float
    east_m: float
    over_s: float = 5.0

    def validate(self, where: str) -> None:
        _check_seconds(f"{where}.after_s", self.after_s)
        for name in ("north_m", "east_m"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise FaultScriptError(f"fault script: {where}.{name}: {value!r} is not a finite number of metres")
        _check_seconds(f"{where}.over_s", self.over_s)
        if self.over_s == 0:
            raise FaultScriptError(f"fault script: {where}.over_s: 0 is not a positive number of seconds")

    @property
    def end_s(self) -> float:
        return self.after_s + 2 * self.over_s

    def active(self, s: float) -> bool:
        return self.after_s <= s < self.end_s

    def offset(self, s: float) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        """How far off its track the push has carried the vehicle ``s`` s after the takeoff command,
        and how fast (m/s) it carries it then."""
        if not self.active(s):
            return (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
        out = s - self.after_s < self.over_s
        share = (s - self.after_s) / self.over_s if out else (self.end_s - s) / self.over_s
        rate = (1.0 if out else -1.0) / self.over_s
        return (self.east_m * share, self.north_m * share, 0.0), (self.east_m * rate, self.north_m * rate, 0.0)


@dataclass(frozen=True)
class Outage:
    """The radio link lost in flight: from ``after_s`` seconds after the vehicle's takeoff command, for
    ``for_s`` seconds, nothing passes either way (the vehicle flies on: ArduCopter's ground-station
    failsafe, ``FS_GCS_ENABLE``, is off by default, ArduCopter/Parameters.cpp)."""

    after_s: float
    for_s: float

    def validate(self, where: str) -> None:
        _check_seconds(f"{where}.after_s", self.after_s)
        _check_seconds(f"{where}.for_s", self.for_s)

    def active(self, s: float) -> bool:
        return self.after_s <= s < self.after_s + self.for_s


@dataclass(frozen=True)
class FaultScript:
    """Everything that goes wrong in one peer's run; validated when built."""

    seed: int = 0
    inbound: LinkFaults = field(default_factory=LinkFaults)
    outbound: LinkFaults = field(default_factory=LinkFaults)
    #: Random faults touch only these message names (None: every message).
    only: frozenset[str] | None = None
    drops: tuple[DropRule, ...] = ()
    #: ``(k, code)``: answer upload item k with MISSION_ACK(code), which ends the upload.
    nack_item: tuple[int, int] | None = None
    #: How many uploads get that NACK (None: every one).
    nack_count: int | None = 1
    #: Go silent (no replies, no heartbeat) right after accepting upload item k.
    crash_after_item: int | None = None
    #: How long the crash lasts; None: for good.
    crash_for_s: float | None = None
    #: After the crash, come back with every stored plan gone (a reboot that lost storage).
    come_back_empty: bool = False
    #: No GPS fix, so no home (:mod:`sitl_stubs.position`), for this long after the peer starts (inf: never).
    no_fix_s: float = 0.0
    #: A push in flight (None: none).
    push: Push | None = None
    #: The share of every commanded speed the vehicle makes (1: all; 0.8: a headwind it cannot beat, worn motors).
    speed_factor: float = 1.0
    #: The mission starts and the motors spin, but the vehicle never leaves the ground (a payload too heavy
    #: for its thrust: ArduCopter's land detector keeps ``land_complete``).
    no_takeoff: bool = False
    #: How many times the planned power the vehicle draws from its battery (:mod:`sitl_stubs.battery`).
    battery_drain: float = 1.0
    #: The radio link lost for a while in flight (None: never).
    outage: Outage | None = None

    def __post_init__(self) -> None:
        _check_count("seed", self.seed)
        self.inbound.validate("inbound")
        self.outbound.validate("outbound")
        if self.only is not None:
            object.__setattr__(self, "only", frozenset(self.only))
        object.__setattr__(self, "drops", tuple(self.drops))
        for i, rule in enumerate(self.drops):
            rule.validate(f"drops[{i}]")
        if self.nack_item is not None:
            if not (isinstance(self.nack_item, tuple) and len(self.nack_item) == 2):
                raise FaultScriptError(f"fault script: nack_item: {self.nack_item!r} is not (item, code)")
            _check_count("nack_item[0]", self.nack_item[0])
            _check_count("nack_item[1]", self.nack_item[1], 1)
        if self.nack_count is not None:
            _check_count("nack_count", self.nack_count, 1)
        if self.crash_after_item is not None:
            _check_count("crash_after_item", self.crash_after_item)
        if self.crash_for_s is not None:
            _check_seconds("crash_for_s", self.crash_for_s)
        if isinstance(self.no_fix_s, bool) or not isinstance(self.no_fix_s, (int, float)) or not self.no_fix_s >= 0:
            raise FaultScriptError(f"fault script: no_fix_s: {self.no_fix_s!r} is not 0 or more seconds (inf: never)")
        if self.push is not None:
            if not isinstance(self.push, Push):
                raise FaultScriptError(f"fault script: push: {self.push!r} is not a Push")
            self.push.validate("push")
        for name, low, high in (("speed_factor", 0.05, 2.0), ("battery_drain", 0.1, 20.0)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not low <= value <= high:
                raise FaultScriptError(f"fault script: {name}: {value!r} is not a number from {low:g} to {high:g}")
        if not isinstance(self.no_takeoff, bool):
            raise FaultScriptError(f"fault script: no_takeoff: {self.no_takeoff!r} is not true or false")
        if self.outage is not None:
            if not isinstance(self.outage, Outage):
                raise FaultScriptError(f"fault script: outage: {self.outage!r} is not an Outage")
            self.outage.validate("outage")

    def link(self, direction: Direction) -> LinkFaults:
        return self.inbound if direction is Direction.INBOUND else self.outbound

    def pipe(self, direction: Direction) -> "FaultPipe":
        return FaultPipe(self, direction)


@dataclass(frozen=True)
class LogEntry:
    """One message through a pipe: its name, its index among messages of that name, its fate."""

    name: str
    index: int
    fate: Fate


class FaultPipe(Generic[T]):
    """One direction of a faulty link, without I/O: ``push`` messages in, ``due`` takes them out.

    ``push(name, payload, now)`` decides the message's fate; ``due(now)`` returns
    the payloads whose delivery time has come, in delivery order;
    ``next_deadline()`` says when to call ``due`` next.
    """

    def __init__(self, script: FaultScript, direction: Direction) -> None:
        self._script = script
        self._direction = direction
        self._link = script.link(direction)
        self._rules = [r for r in script.drops if r.direction is direction]
        #: Whether a message's fate or delay is ever drawn: a faultless direction draws nothing (its
        #: random streams are read by nothing else, so every seeded run stays the same).
        self._random = self._link.loss > 0 or self._link.duplicate > 0 or self._link.jitter_s > 0
        self._seen: dict[str, int] = {}
        self._streams: dict[str, random.Random] = {}
        self._reorder_rng = random.Random(f"{script.seed}/{direction.value}/reorder")
        self._order = itertools.count()
        self._scheduled: list[tuple[float, int, T]] = []
        self._window: list[tuple[float, T]] = []
        self._window_opened: float | None = None
        self._last_release = -math.inf
        self.log: list[LogEntry] = []

    def _stream(self, name: str) -> random.Random:
        if name not in self._streams:
            self._streams[name] = random.Random(f"{self._script.seed}/{self._direction.value}/{name}")
        return self._streams[name]

    def push(self, name: str, payload: T, now: float) -> Fate:
        """Take one message; returns what happened to it."""
        index = self._seen.get(name, 0)
        self._seen[name] = index + 1
        fate = self._decide(name, index)
        self.log.append(LogEntry(name, index, fate))
        if fate in (Fate.LOST, Fate.DROPPED):
            return fate
        copies = 2 if fate is Fate.DUPLICATED else 1
        for _ in range(copies):
            self._admit(payload, now, name)
        return fate

    def _decide(self, name: str, index: int) -> Fate:
        for rule in self._rules:
            if rule.message == name and rule.skip <= index < rule.skip + rule.count:
                return Fate.DROPPED
        if not self._random or (self._script.only is not None and name not in self._script.only):
            return Fate.PASSED
        rng = self._stream(name)
        lost, duplicated = rng.random() < self._link.loss, rng.random() < self._link.duplicate
        if lost:
            return Fate.LOST
        return Fate.DUPLICATED if duplicated else Fate.PASSED

    def _delay(self, name: str) -> float:
        """Latency plus seeded jitter for one copy of a message."""
        link = self._link
        if link.jitter_s == 0 or (self._script.only is not None and name not in self._script.only):
            return link.latency_s
        return link.latency_s + self._stream(name).uniform(0.0, link.jitter_s)

    def _admit(self, payload: T, now: float, name: str) -> None:
        deliver_at = now + self._delay(name)
        if self._link.reorder_window > 1:
            if self._window_opened is None:
                self._window_opened = now
            self._window.append((deliver_at, payload))
            if len(self._window) >= self._link.reorder_window:
                self._flush_window()
            return
        # Without a reorder window the link stays FIFO even with jitter.
        self._schedule(max(deliver_at, self._last_release), payload)

    def _flush_window(self) -> None:
        """Release the window in a seeded order; nobody is delivered before its own time."""
        batch, self._window, self._window_opened = self._window, [], None
        self._reorder_rng.shuffle(batch)
        for deliver_at, payload in batch:
            self._schedule(max(deliver_at, self._last_release), payload)

    def _schedule(self, at: float, payload: T) -> None:
        self._last_release = at
        heapq.heappush(self._scheduled, (at, next(self._order), payload))

    def next_deadline(self) -> float | None:
        candidates = []
        if self._scheduled:
            candidates.append(self._scheduled[0][0])
        if self._window_opened is not None:
            candidates.append(self._window_opened + REORDER_HOLD_S)
        return min(candidates) if candidates else None

    def due(self, now: float) -> list[T]:
        """Payloads to deliver now, in order."""
        if self._window_opened is not None and now >= self._window_opened + REORDER_HOLD_S:
            self._flush_window()
        out = []
        while self._scheduled and self._scheduled[0][0] <= now:
            out.append(heapq.heappop(self._scheduled)[2])
        return out


NO_FAULTS = FaultScript()
