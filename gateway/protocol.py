"""Sans-IO ground-side mission transfers: upload, download and clear as state machines.

A machine does no I/O and reads no clock. The caller (``gateway.driver``, a test,
a benchmark) owns the socket and the time::

    upload = Upload(items, MissionType.MISSION, vehicle=Address(7, 1))
    send(upload.start(now))
    while not upload.done:
        msg = receive_until(upload.next_deadline())
        send(upload.receive(source, msg, now) if msg else upload.on_timeout(now))
    upload.outcome  # Outcome(result=Result.SUCCESS, plan_id=..., retries=...)

Behaviour follows the MAVLink mission protocol (mavlink.io, "Mission Protocol"),
QGroundControl's ``PlanManager`` and MAVSDK's ``MavlinkMissionTransferClient``:

* Spec timing: 1500 ms for a reply, 250 ms between item re-requests on download,
  5 retries (:class:`Timing`, configurable per link). A timeout is not an error until
  the retries are spent; then the outcome says which step and how many retries.
* Upload answers ``MISSION_REQUEST`` and ``MISSION_REQUEST_INT`` alike with
  ``MISSION_ITEM_INT``; a request for an item already sent is a retry (more than
  ``retries`` of one item ends the transfer); a request beyond the count, or an
  ``ACCEPTED`` ack before every item was sent (requested, or pushed in order, see
  below), is a protocol error.
  ``MAV_MISSION_INVALID_SEQUENCE`` acks during upload are ignored as QGroundControl
  does for ArduPilot (the spec calls out-of-sequence messages recoverable).
* Two timers per step. The *spec timer* (1500 ms, or 250 ms for download items)
  counts retries and ends the transfer when they are spent: how long we wait
  for a slow vehicle never drops below the spec. The *fast resend* timer fires
  after the link's measured round-trip timeout (RFC 6298: srtt + 4 rttvar, at
  least ``Timing.min_resend``, doubling while nothing comes back, never past the
  spec timer) and re-sends without spending a retry: a message lost on a
  loopback or LAN link costs tens of milliseconds instead of 250 ms or the
  vehicle's own re-request timer (1 s on ArduPilot). Before the first sample the
  item period (250 ms) stands in for the round-trip timeout. RTT samples follow Karn's
  rule (never from a re-sent message). During upload a resend pushes the item
  the vehicle asked for last and the one after it, in order, so every autopilot
  either accepts or drops them; after the last item it re-sends that one, which
  makes PX4 and MAVSDK re-send a lost final ack; nothing else is pushed once the
  last item went out, as a finished vehicle answers stray items with
  ``MAV_MISSION_ERROR``. ArduPilot re-acks nothing: it gets the last item again
  once per reply timeout, and answers it ``MAV_MISSION_ERROR`` when its upload is
  over; that, or silence through every retry after the last item went out,
  ends the upload ``NO_FINAL_ACK``, and the read-back decides (``gateway.fleet`` does).
* Every message's ``mission_type`` is checked; others are stale (a late duplicate
  of an earlier transfer) and dropped, as QGroundControl does. Messages from other
  systems or addressed to someone else are dropped too.
* The plan id (``opaque_id``) of the final ack / of ``MISSION_COUNT`` is kept.
* Stale acks (QGroundControl's term): a late NACK answering a duplicate the vehicle
  got after an earlier transfer ended can land at the start of the next one. A
  generic ``MAV_MISSION_ERROR`` to the opening message is therefore asked once more
  (during a download, up to ``retries`` times, restarting it from the beginning with
  ``MISSION_REQUEST_LIST``: PX4 drops a download with ERROR when a late duplicate of an
  old item request or of an upload item reaches it, and serves seq 0 first after a new
  list request); a real error comes again. :class:`gateway.waits.Linger` waits
  out such replies between two transfers.
* Every ``MAV_MISSION_RESULT`` of an error ack is a named :class:`Result` with a
  readable message ("drone 7 has room for 500 items, the mission has 812", the
  room taken from ArduPilot's ``STATUSTEXT`` when it sent one).

Moves are data: each machine has a ``{(Step, message type): handler}`` table; a
message with no entry for the current step is ignored (it is stale or early), as
both reference implementations do.
"""

from __future__ import annotations

import enum
import re
from dataclasses import dataclass
from typing import Callable, ClassVar, Protocol, Sequence

from gateway.dialect import mavlink
from gateway.errors import GatewayInputError, LocalProtocolError
from gateway.options import DEFAULT_ITEM_TIMEOUT_S, DEFAULT_REPLY_TIMEOUT_S, DEFAULT_RETRIES
from gateway.messages import (TYPED_MESSAGES, Address, Message, MissionAck, MissionClearAll,
                              MissionCount, MissionItemFloat, MissionItemInt, MissionRequest,
                              MissionRequestInt, MissionRequestList, MissionResult, MissionWritePartialList,
                              StatusText)
from missions.items import MissionItem, MissionType

#: Shortest fast-resend period (a floor under the measured round-trip timeout).
DEFAULT_MIN_RESEND_S = 0.02

#: Our own address on the link: a ground station (MAV_COMP_ID_MISSIONPLANNER).
GCS_ADDRESS = Address(255, mavlink.MAV_COMP_ID_MISSIONPLANNER)


@dataclass(frozen=True, slots=True)
class Timing:
    """Timeouts in seconds and the retry budget of one link.

    ``reply`` waits for a vehicle's reply (request, count, ack); ``item`` is the
    re-request period of download; ``retries`` how many times each step is tried
    again before the transfer times out. ``adaptive`` turns the fast resends on
    (see the module docstring); ``min_resend`` is their shortest period.
    """

    reply: float = DEFAULT_REPLY_TIMEOUT_S
    item: float = DEFAULT_ITEM_TIMEOUT_S
    retries: int = DEFAULT_RETRIES
    adaptive: bool = True
    min_resend: float = DEFAULT_MIN_RESEND_S

    def __post_init__(self) -> None:
        for name in ("reply", "item", "min_resend"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0:
                raise GatewayInputError(f"timing {name}: {value!r} is not a positive number of seconds")
        if isinstance(self.retries, bool) or not isinstance(self.retries, int) or self.retries < 0:
            raise GatewayInputError(f"timing retries: {self.retries!r} is not a non-negative integer")
        if not isinstance(self.adaptive, bool):
            raise GatewayInputError(f"timing adaptive: {self.adaptive!r} is not true or false")


class RoundTrip:
    """The smoothed round-trip time of one vehicle's link (RFC 6298), shared by its transfers."""

    ALPHA, BETA, K = 1 / 8, 1 / 4, 4

    def __init__(self) -> None:
        self.srtt: float | None = None
        self.rttvar = 0.0
        self.samples = 0

    def observe(self, sample: float) -> None:
        sample = max(sample, 0.0)
        if self.srtt is None:
            self.srtt, self.rttvar = sample, sample / 2
        else:
            self.rttvar = (1 - self.BETA) * self.rttvar + self.BETA * abs(self.srtt - sample)
            self.srtt = (1 - self.ALPHA) * self.srtt + self.ALPHA * sample
        self.samples += 1

    def timeout(self, floor: float) -> float | None:
        """The retransmission timeout, or None before the first sample."""
        return None if self.srtt is None else max(floor, self.srtt + self.K * self.rttvar)


class Step(enum.Enum):
    """Where a transfer is; the value reads as "timed out while ..."."""

    SEND_COUNT = "waiting for the first MISSION_REQUEST after MISSION_COUNT"
    SEND_RANGE = "waiting for the first MISSION_REQUEST after MISSION_WRITE_PARTIAL_LIST"
    SEND_ITEMS = "waiting for the next MISSION_REQUEST or the final MISSION_ACK"
    REQUEST_LIST = "waiting for MISSION_COUNT after MISSION_REQUEST_LIST"
    REQUEST_ITEMS = "waiting for the requested MISSION_ITEM_INT"
    CLEAR = "waiting for the MISSION_ACK of MISSION_CLEAR_ALL"
    DONE = "done"

    __hash__ = object.__hash__  # members are singletons: hash by identity (Enum's hashes the name, in Python)


class Result(enum.Enum):
    """How a transfer ended: success, one of the vehicle's ``MAV_MISSION_RESULT`` errors, or ours.

    What a fleet concludes about a drone beyond its transfers (not found, read-back
    differs, ...) is a :class:`gateway.fleet.Verdict`.
    """

    SUCCESS = "success"
    # a MISSION_ACK error from the vehicle, one per MAV_MISSION_RESULT
    ERROR = "generic error"
    UNSUPPORTED_FRAME = "coordinate frame not supported"
    UNSUPPORTED = "command not supported"
    NO_SPACE = "not enough room"
    INVALID = "invalid parameter"
    INVALID_PARAM1 = "invalid param1"
    INVALID_PARAM2 = "invalid param2"
    INVALID_PARAM3 = "invalid param3"
    INVALID_PARAM4 = "invalid param4"
    INVALID_PARAM5_X = "invalid param5 / x"
    INVALID_PARAM6_Y = "invalid param6 / y"
    INVALID_PARAM7 = "invalid param7 / z"
    INVALID_SEQUENCE = "item out of sequence"
    DENIED = "denied"
    CANCELLED = "cancelled by the vehicle"
    UNKNOWN_ACK = "unknown MAV_MISSION_RESULT"
    # the ground side's own verdicts
    TIMEOUT = "timeout"
    PROTOCOL_ERROR = "protocol error"
    NO_FINAL_ACK = "every item was sent, the final ack never came"
    INTERRUPTED = "interrupted (Ctrl-C)"

    @property
    def ok(self) -> bool:
        return self is Result.SUCCESS

    @classmethod
    def from_ack(cls, code: int) -> "Result":
        """The Result for a ``MISSION_ACK.type`` that is not ``ACCEPTED``."""
        try:
            name = MissionResult(code).name
        except ValueError:
            return cls.UNKNOWN_ACK
        return cls.CANCELLED if name == "OPERATION_CANCELLED" else cls[name]


@dataclass(frozen=True, slots=True)
class Outcome:
    """The end of one transfer: ``result``, a readable ``message`` (empty on success) and facts."""

    result: Result
    message: str = ""
    items: tuple[MissionItem, ...] = ()
    plan_id: int | None = None
    retries: int = 0
    step: Step = Step.DONE


class Machine(Protocol):
    """What :func:`gateway.driver.drive` needs of a machine (the transfers of this module and
    the waits of :mod:`gateway.waits` fit)."""

    outcome: Outcome | None

    @property
    def done(self) -> bool: ...
    def start(self, now: float) -> list[Message]: ...
    def receive(self, source: Address, msg: Message, now: float) -> list[Message]: ...
    def next_deadline(self) -> float | None: ...
    def on_timeout(self, now: float) -> list[Message]: ...


_ONLY_N_ITEMS = re.compile(r"only (\d+) (?:items|points)", re.IGNORECASE)
_TYPE_WORDS = {MissionType.MISSION: "mission", MissionType.FENCE: "fence",
               MissionType.RALLY: "rally", MissionType.ALL: "all plans"}


def _plural(n: int, word: str, words: str | None = None) -> str:
    return f"{n} {word}" if n == 1 else f"{n} {words or word + 's'}"


Handler = Callable[["Transfer", Address, Message, float], list]


class Transfer:
    """Common machinery: addressing, mission_type checks, both timers, retries, outcome.

    Subclasses set ``HANDLERS`` (``{(Step, message class): method}``) and
    ``OPERATION``, and implement ``_first`` (the opening messages, after
    :meth:`_arm`) and ``_resend`` (what to send again in the current step).
    """

    HANDLERS: ClassVar[dict[tuple[Step, type], Handler]] = {}
    OPERATION: ClassVar[str] = ""
    OPENING: ClassVar[Step]

    def __init__(self, mission_type: int, *, vehicle: Address, own: Address = GCS_ADDRESS,
                 timing: Timing = Timing(), rtt: RoundTrip | None = None, drone: str | None = None) -> None:
        try:
            self.mission_type = MissionType(mission_type)
        except ValueError:
            raise GatewayInputError(f"mission type {mission_type!r} is not 0 (mission), 1 (fence), "
                                    f"2 (rally) or 255 (all)") from None
        self.vehicle, self.own, self.timing = Address(*vehicle), Address(*own), timing
        self.rtt = rtt if rtt is not None else RoundTrip()
        self.drone = drone or f"system {self.vehicle.system}"
        self.step: Step | None = None
        self.outcome: Outcome | None = None
        self.retries = 0          # every resend of this transfer, for the report
        self._tries = 0           # spec timeouts in the current step
        self._spec = timing.reply
        self._deadline: float | None = None
        self._resend_at: float | None = None
        self._backoff = 0
        self._probe: float | None = None  # when the message awaiting its reply was first sent
        self._doubts = 0                  # generic ERRORs taken for stale acks and asked again
        self._texts: list[str] = []

    # --- the public interface ------------------------------------------------------------

    @property
    def done(self) -> bool:
        return self.outcome is not None

    @property
    def kind(self) -> str:
        return _TYPE_WORDS[self.mission_type]

    def start(self, now: float) -> list[Message]:
        """Begin the transfer; returns the messages to send."""
        if self.step is not None:
            raise LocalProtocolError(f"{self.OPERATION} of {self.drone} already started")
        return self._first(now)

    def receive(self, source: Address, msg: Message, now: float) -> list[Message]:
        """Feed one received message; returns the messages to send (maybe none)."""
        self._require_running("receive")
        if not self._concerns_us(source, msg):
            return []
        if isinstance(msg, StatusText):
            self._texts.append(msg.text)
            return []
        handler = self.HANDLERS.get((self.step, type(msg)))
        return handler(self, source, msg, now) if handler else []

    def next_deadline(self) -> float | None:
        """When :meth:`on_timeout` must be called (None once done)."""
        if self.done:
            return None
        return self._deadline if self._resend_at is None else min(self._deadline, self._resend_at)

    def on_timeout(self, now: float) -> list[Message]:
        """Call at or after :meth:`next_deadline`; returns the messages to send."""
        self._require_running("on_timeout")
        if self.done:
            return []
        if now >= self._deadline:
            return self._retry(now)
        if self._resend_at is not None and now >= self._resend_at:
            self._backoff += 1
            self._resend_at = self._fast_resend_time(now)
            out = self._resend(now, fast=True)
            if out:
                self.retries += 1
                self._probe = None
            return out
        return []

    # --- helpers for subclasses ----------------------------------------------------------

    def _require_running(self, what: str) -> None:
        if self.step is None:
            raise LocalProtocolError(f"{what}: the {self.OPERATION} of {self.drone} has not started")

    def _concerns_us(self, source: Address, msg: Message) -> bool:
        if self.done or source.system != self.vehicle.system:
            return False
        target = (getattr(msg, "target_system", 0), getattr(msg, "target_component", 0))
        if target[0] not in (0, self.own.system) or target[1] not in (0, self.own.component):
            return False
        return not isinstance(msg, TYPED_MESSAGES) or self._type_matches(msg.mission_type)

    def _type_matches(self, mission_type: int) -> bool:
        return mission_type == self.mission_type

    def _arm(self, now: float, spec: float, *, new_step: bool = True) -> None:
        """Start waiting for the reply to a message just sent (first time: probe the RTT)."""
        if new_step:
            self._tries = 0
        self._spec, self._deadline, self._backoff = spec, now + spec, 0
        self._resend_at = self._fast_resend_time(now)

    def _probe_from(self, now: float, first_time: bool) -> None:
        self._probe = now if first_time else None

    def _replied(self, now: float) -> None:
        """The awaited reply came: take an RTT sample unless the message was re-sent (Karn)."""
        if self._probe is not None:
            self.rtt.observe(now - self._probe)
            self._probe = None

    def _fast_resend_time(self, now: float) -> float | None:
        if not self.timing.adaptive:
            return None
        # Before the first round trip is measured, the spec's item period stands in for it.
        rto = self.rtt.timeout(self.timing.min_resend) or self.timing.item
        at = now + rto * 2 ** self._backoff
        return at if at < self._deadline else None

    def _retry(self, now: float) -> list[Message]:
        """The spec timer ran out: resend, or give up once the retries are spent."""
        if self._tries >= self.timing.retries:
            return self._finish(Result.TIMEOUT, self._timeout_message())
        self._tries += 1
        self.retries += 1
        self._probe = None
        self._arm(now, self._spec, new_step=False)
        return self._resend(now, fast=False)

    def _stale_error(self, msg: MissionAck, now: float) -> list[Message] | None:
        """A generic ERROR may be a late reply to an earlier transfer (to a duplicate the vehicle
        got after it ended, or while it serves this one): ask again; a real error comes again."""
        if msg.type != MissionResult.ERROR or self._doubts >= self._doubt_budget():
            return None
        self._doubts += 1
        self.retries += 1
        self._probe = None
        self._arm(now, self._spec, new_step=False)
        return self._resend(now, fast=False)

    def _doubt_budget(self) -> int:
        """How many generic ERRORs may be asked again now: one, for the opening message."""
        return 1 if self.step is self.OPENING else 0

    def _timeout_message(self) -> str:
        return (f"{self.drone}: {self.kind} {self.OPERATION} timed out {self.step.value} "
                f"({_plural(self._tries, 'retry', 'retries')}, {self._spec:g} s each)")

    def _ack(self, result: int) -> MissionAck:
        return MissionAck(self.vehicle.system, self.vehicle.component, result, int(self.mission_type))

    def _finish(self, result: Result, message: str = "", *, send: Sequence[Message] = (),
                items: tuple[MissionItem, ...] = (), plan_id: int | None = None) -> list[Message]:
        self.outcome = Outcome(result, message, items, plan_id, self.retries, self.step)
        self.step = Step.DONE
        self._deadline = self._resend_at = None
        return list(send)

    def _nack_message(self, ack: MissionAck, detail: str = "") -> str:
        """'drone 7 refused the mission upload: denied (MAV_MISSION_DENIED); vehicle said: ...'."""
        code = ack.result.name if isinstance(ack.result, MissionResult) else str(ack.type)
        text = detail or f"{self.drone} refused the {self.kind} {self.OPERATION}: {Result.from_ack(ack.type).value}"
        said = f"; vehicle said: {' / '.join(self._texts[-2:])}" if self._texts else ""
        return f"{text} (MAV_MISSION_{code}){said}"

    def _first(self, now: float) -> list[Message]:  # pragma: no cover - abstract
        raise NotImplementedError

    def _resend(self, now: float, fast: bool) -> list[Message]:  # pragma: no cover - abstract
        raise NotImplementedError


class Upload(Transfer):
    """Send ``items`` (one mission type, seq 0..n-1) to the vehicle.

    ``reacks_last``: the vehicle answers a repeated last item with its final ack
    again (PX4, MAVSDK); ArduPilot does not (it answers ``MAV_MISSION_ERROR``), so
    for it the last item is never pushed again. ``first`` is the seq of ``items[0]``: 0 for an
    upload, where a :class:`PartialWrite` starts.
    """

    OPERATION = "upload"
    OPENING = Step.SEND_COUNT

    def __init__(self, items: Sequence[MissionItem], mission_type: int, *, reacks_last: bool = True,
                 first: int = 0, **kwargs) -> None:
        super().__init__(mission_type, **kwargs)
        if self.mission_type is MissionType.ALL:
            raise GatewayInputError(f"{self.OPERATION}: mission type ALL (255) is only for clearing")
        self.reacks_last = reacks_last
        self.items, self.first = tuple(items), first
        self.last = first + len(self.items) - 1
        for i, item in enumerate(self.items):
            if not isinstance(item, MissionItem):
                raise GatewayInputError(f"{self.OPERATION} items[{i}]: {item!r} is not a MissionItem")
            if item.seq != first + i:
                raise GatewayInputError(f"{self.OPERATION} items[{i}]: seq is {item.seq}, expected {first + i}")
            if item.mission_type != self.mission_type:
                raise GatewayInputError(f"{self.OPERATION} items[{i}]: mission_type is {item.mission_type}, "
                                        f"the {self.OPERATION} is of type {int(self.mission_type)}")
        self._sends: dict[int, int] = {}
        self._messages: dict[int, MissionItemInt] = {}
        self._requests_of: dict[int, int] = {}
        self._last_requested = -1

    @property
    def progress(self) -> tuple[int, int]:
        """(items sent at least once, item count)."""
        return len(self._sends), len(self.items)

    def interrupt(self, now: float) -> list[Message]:
        """End the upload ``INTERRUPTED`` (the user's Ctrl-C) where it is: a vehicle that honours a cancel (PX4)
        is told so, one that writes items as they arrive (ArduPilot) holds what it took, for the caller to undo
        (:func:`gateway.recovery.deliver`)."""
        if self.done:
            return []
        sent, total = self.progress
        return self._finish(Result.INTERRUPTED, f"{self.drone}: {self.kind} upload interrupted (Ctrl-C) after "
                            f"{sent} of {total} items", send=[self._ack(MissionResult.OPERATION_CANCELLED)])

    @property
    def room(self) -> int | None:
        """How many items the vehicle said it has room for (ArduPilot's "Only N items are
        supported" STATUSTEXT with its ``NO_SPACE``), or None when it said nothing."""
        found = next((m for m in map(_ONLY_N_ITEMS.search, reversed(self._texts)) if m), None)
        return int(found.group(1)) if found else None

    def _opening(self) -> MissionCount:
        return MissionCount(self.vehicle.system, self.vehicle.component, len(self.items),
                            int(self.mission_type), 0)

    def _item(self, seq: int) -> MissionItemInt:
        self._sends[seq] = self._sends.get(seq, 0) + 1
        msg = self._messages.get(seq)
        if msg is None:  # built (and validated) once per item, however often it is sent
            msg = self._messages[seq] = MissionItemInt(self.vehicle.system, self.vehicle.component,
                                                       self.items[seq - self.first])
        return msg

    def _first(self, now: float) -> list[Message]:
        self.step = self.OPENING
        self._arm(now, self.timing.reply)
        self._probe_from(now, True)
        return [self._opening()]

    @property
    def _last_item_sent(self) -> bool:
        return bool(self.items) and self.last in self._sends

    def _no_final_ack(self, why: str) -> list[Message]:
        said = f"; vehicle said: {' / '.join(self._texts[-2:])}" if self._texts else ""
        return self._finish(Result.NO_FINAL_ACK,
                            f"{self.drone} was sent all {len(self.items)} {self.kind} items but its final "
                            f"MISSION_ACK never came ({why}); only a read-back can confirm it{said}")

    def _retry(self, now: float) -> list[Message]:
        if self.step is Step.SEND_ITEMS and self._last_item_sent and self._tries >= self.timing.retries:
            # The last item went out, then the vehicle stayed silent through all our resends
            # of it: its final ack was lost, or it went away. Only a read-back can tell.
            return self._no_final_ack(f"{_plural(self._tries, 'retry', 'retries')}, {self._spec:g} s each")
        return super()._retry(now)

    def _resend(self, now: float, fast: bool) -> list[Message]:
        if self.step is self.OPENING:
            return [self._opening()]
        last = self.last
        if last in self._sends:
            # The vehicle may be done: any other item would now be answered MAV_MISSION_ERROR.
            # The last one is repeated quickly to a vehicle that re-acks it, else once per reply
            # timeout (ArduPilot answers ERROR when it has it all, or takes it when it lacked it).
            return [self._item(last)] if self.reacks_last or not fast else []
        # The item asked for last (our answer may be lost) and the next (its request may be lost).
        return [self._item(s) for s in (self._last_requested, self._last_requested + 1) if self.first <= s <= last]

    def _on_request(self, source: Address, msg: MissionRequest | MissionRequestInt, now: float) -> list:
        seq = msg.seq
        if not self.first <= seq <= self.last:
            return self._protocol_error(self._beyond(seq))
        times = self._requests_of.get(seq, 0)
        if times:
            self.retries += 1
            if times > self.timing.retries:
                return self._finish(Result.TIMEOUT,
                                    f"{self.drone}: {self.kind} upload gave up: item {seq} was requested "
                                    f"{times + 1} times ({self.timing.retries} retries)",
                                    send=[self._ack(MissionResult.OPERATION_CANCELLED)])
        first_time = seq not in self._sends
        if first_time:
            self._replied(now)
        self._requests_of[seq] = times + 1
        self.step = Step.SEND_ITEMS
        self._last_requested = seq
        self._arm(now, self.timing.reply)
        self._probe_from(now, first_time)
        return [self._item(seq)]

    def _beyond(self, seq: int) -> str:
        return f"{self.drone} requested item {seq} of a {len(self.items)}-item {self.kind}"

    def _on_ack(self, source: Address, msg: MissionAck, now: float) -> list:
        if msg.type == MissionResult.INVALID_SEQUENCE:
            return []  # ArduPilot answers duplicates this way; QGC ignores it too
        again = self._stale_error(msg, now)
        if again is not None:
            return again
        if msg.type == MissionResult.ERROR and self._last_item_sent:
            # A vehicle whose upload is over answers any further copy of an item (ours, or one
            # the network doubled) with a generic ERROR: the final ack we missed may have been
            # ACCEPTED. A genuine ERROR to the last item shows up in the read-back instead.
            return self._no_final_ack("an item after the last was answered MAV_MISSION_ERROR")
        if msg.type != MissionResult.ACCEPTED:
            return self._finish(Result.from_ack(msg.type), self._nack_message(msg, self._nack_detail(msg)))
        missing = len(self.items) - len(self._sends)
        if missing:
            return self._protocol_error(
                f"{self.drone} accepted the {self.kind} before {_plural(missing, 'item')} "
                f"(of {len(self.items)}) were sent", cancel=False)
        self._replied(now)
        return self._finish(Result.SUCCESS, plan_id=msg.opaque_id or None)

    def _nack_detail(self, ack: MissionAck) -> str:
        """What to say about an error ack: the room for NO_SPACE, else the item it concerns."""
        if ack.type == MissionResult.NO_SPACE:
            room = self.room
            have = f"the {self.kind} has {len(self.items)}"
            if room is not None:
                return f"{self.drone} has room for {room} items, {have}"
            return f"{self.drone} has no room for the {self.kind}: {have} items"
        if self.first <= self._last_requested <= self.last and ack.type != MissionResult.DENIED:
            item = self.items[self._last_requested - self.first]
            return (f"{self.drone} refused the {self.kind} upload: {Result.from_ack(ack.type).value} at "
                    f"item {item.seq} (command {item.command}, frame {item.frame})")
        return ""

    def _protocol_error(self, message: str, *, cancel: bool = True) -> list:
        send = [self._ack(MissionResult.OPERATION_CANCELLED)] if cancel else []
        return self._finish(Result.PROTOCOL_ERROR, message, send=send)

    HANDLERS = {
        (Step.SEND_COUNT, MissionRequestInt): _on_request,
        (Step.SEND_COUNT, MissionRequest): _on_request,
        (Step.SEND_COUNT, MissionAck): _on_ack,
        (Step.SEND_ITEMS, MissionRequestInt): _on_request,
        (Step.SEND_ITEMS, MissionRequest): _on_request,
        (Step.SEND_ITEMS, MissionAck): _on_ack,
    }


class PartialWrite(Upload):
    """Replace the stored items ``items[0].seq`` to ``items[-1].seq`` of one plan type
    (``MISSION_WRITE_PARTIAL_LIST``), then answer the vehicle's requests for them as an upload does.

    ArduPilot only (``MissionItemProtocol::handle_mission_write_partial_list``: a range beyond the stored
    plan is answered ``MAV_MISSION_ERROR`` with "Flight plan update rejected"; each item is stored as it
    arrives, ``MissionItemProtocol_Waypoints::replace_item``; the last one is acked ``ACCEPTED``); PX4's
    ``MavlinkMissionManager::handle_message`` has no case for it and says nothing. ArduPilot re-acks
    nothing, so by default the last item is not pushed again (``reacks_last``)."""

    OPERATION = "partial write"
    OPENING = Step.SEND_RANGE

    def __init__(self, items: Sequence[MissionItem], mission_type: int = MissionType.MISSION, *,
                 reacks_last: bool = False, **kwargs) -> None:
        items = tuple(items)
        if not items or not isinstance(items[0], MissionItem):
            raise GatewayInputError(f"partial write: {items!r} is not one or more MissionItems")
        super().__init__(items, mission_type, reacks_last=reacks_last, first=items[0].seq, **kwargs)

    def _opening(self) -> MissionWritePartialList:
        return MissionWritePartialList(self.vehicle.system, self.vehicle.component, self.first, self.last,
                                       int(self.mission_type))

    def _beyond(self, seq: int) -> str:
        return f"{self.drone} requested item {seq}, the partial write is of items {self.first} to {self.last}"

    HANDLERS = {**Upload.HANDLERS, (Step.SEND_RANGE, MissionRequestInt): Upload._on_request,
                (Step.SEND_RANGE, MissionRequest): Upload._on_request, (Step.SEND_RANGE, MissionAck): Upload._on_ack}


class Download(Transfer):
    """Read the vehicle's plan of one type; ``outcome.items`` holds it on success."""

    OPERATION = "download"
    OPENING = Step.REQUEST_LIST

    def __init__(self, mission_type: int, **kwargs) -> None:
        super().__init__(mission_type, **kwargs)
        if self.mission_type is MissionType.ALL:
            raise GatewayInputError(f"{self.OPERATION}: mission type ALL (255) is only for clearing")
        self.first = 0
        self.count: int | None = None
        self.plan_id: int | None = None
        self.received: list[MissionItem] = []

    @property
    def progress(self) -> tuple[int, int]:
        return len(self.received), self.count or 0

    def _doubt_budget(self) -> int:
        # PX4 aborts a download with a generic ERROR when a request is neither the seq it
        # expects nor the one before (a late duplicate of an old MISSION_REQUEST_INT on a link
        # that reorders; mavlink_mission.cpp, handle_mission_request_both), or when it meets a
        # late upload item: so a generic ERROR restarts the download, at most ``retries`` times.
        return self.timing.retries

    def _stale_error(self, msg: MissionAck, now: float) -> list[Message] | None:
        again = super()._stale_error(msg, now)
        if again is not None and self.step is Step.REQUEST_ITEMS:
            # From the beginning: a new MISSION_REQUEST_LIST sets PX4's expected seq back to 0
            # (handle_mission_request_list), so asking for the item we had reached would abort
            # the download again. What arrived is dropped and read again.
            self.step = Step.REQUEST_LIST
            self.received.clear()
            self._arm(now, self.timing.reply)    # the list's reply timer, not the item period
            return [self._request_list()]
        return again

    def _request_list(self) -> MissionRequestList:
        return MissionRequestList(self.vehicle.system, self.vehicle.component, int(self.mission_type))

    def _request_next(self) -> MissionRequestInt:
        return MissionRequestInt(self.vehicle.system, self.vehicle.component, self.first + len(self.received),
                                 int(self.mission_type))

    def _first(self, now: float) -> list[Message]:
        self.step = Step.REQUEST_LIST
        self._arm(now, self.timing.reply)
        self._probe_from(now, True)
        return [self._request_list()]

    def _resend(self, now: float, fast: bool) -> list[Message]:
        return [self._request_list() if self.step is Step.REQUEST_LIST else self._request_next()]

    def _ask_next(self, now: float) -> list[Message]:
        self._replied(now)
        self._arm(now, self.timing.item)
        self._probe_from(now, True)
        return [self._request_next()]

    def _on_count(self, source: Address, msg: MissionCount, now: float) -> list:
        self.count, self.plan_id = msg.count, msg.opaque_id or None
        if msg.count == 0:
            return self._complete()
        self.step = Step.REQUEST_ITEMS
        return self._ask_next(now)

    def _on_item(self, source: Address, msg: MissionItemInt | MissionItemFloat, now: float) -> list:
        if msg.seq != self.first + len(self.received):
            return []  # a duplicate, or ArduPilot's unrequested home update
        self.received.append(msg.item)
        if len(self.received) == self.count:
            return self._complete()
        return self._ask_next(now)

    def _on_nack(self, source: Address, msg: MissionAck, now: float) -> list:
        if msg.type in (MissionResult.ACCEPTED, MissionResult.INVALID_SEQUENCE):
            return []  # late replies to an upload: nothing to accept or re-sequence on download
        again = self._stale_error(msg, now)
        if again is not None:
            return again
        return self._finish(Result.from_ack(msg.type), self._nack_message(msg))

    def _complete(self) -> list:
        return self._finish(Result.SUCCESS, send=[self._ack(MissionResult.ACCEPTED)],
                            items=tuple(self.received), plan_id=self.plan_id)

    HANDLERS = {
        (Step.REQUEST_LIST, MissionCount): _on_count,
        (Step.REQUEST_LIST, MissionAck): _on_nack,
        (Step.REQUEST_ITEMS, MissionItemInt): _on_item,
        (Step.REQUEST_ITEMS, MissionItemFloat): _on_item,
        (Step.REQUEST_ITEMS, MissionAck): _on_nack,
    }


class ReadItems(Download):
    """Read the stored items ``first`` to ``first + count - 1`` of one plan type, one ``MISSION_REQUEST_INT``
    each (no ``MISSION_REQUEST_LIST``, no final ack: ArduPilot answers a request for any stored item at any
    time, ``MissionItemProtocol::handle_mission_request_int``, and refuses it ``DENIED`` while it receives);
    ``outcome.items`` holds them. The read-back of a :class:`PartialWrite`."""

    OPERATION = "read-back"
    OPENING = Step.REQUEST_ITEMS

    def __init__(self, first: int, count: int, mission_type: int = MissionType.MISSION, **kwargs) -> None:
        super().__init__(mission_type, **kwargs)
        if isinstance(first, bool) or not isinstance(first, int) or first < 0 \
                or isinstance(count, bool) or not isinstance(count, int) or count < 1:
            raise GatewayInputError(f"read-back of items {first!r} on ({count!r} of them): not a seq and a count >= 1")
        self.first, self.count = first, count

    def _first(self, now: float) -> list[Message]:
        self.step = Step.REQUEST_ITEMS
        self._arm(now, self.timing.item)
        self._probe_from(now, True)
        return [self._request_next()]

    def _stale_error(self, msg: MissionAck, now: float) -> list[Message] | None:
        return Transfer._stale_error(self, msg, now)         # asked again once: no list to start over from

    def _complete(self) -> list:
        return self._finish(Result.SUCCESS, items=tuple(self.received))


class Clear(Transfer):
    """Delete the vehicle's plan of one type (or all: ``MissionType.ALL``)."""

    OPERATION = "clear"
    OPENING = Step.CLEAR

    def _clear(self) -> MissionClearAll:
        return MissionClearAll(self.vehicle.system, self.vehicle.component, int(self.mission_type))

    def _first(self, now: float) -> list[Message]:
        self.step = Step.CLEAR
        self._arm(now, self.timing.reply)
        self._probe_from(now, True)
        return [self._clear()]

    def _resend(self, now: float, fast: bool) -> list[Message]:
        return [self._clear()]

    def _type_matches(self, mission_type: int) -> bool:
        return self.mission_type is MissionType.ALL or mission_type == self.mission_type

    def _on_ack(self, source: Address, msg: MissionAck, now: float) -> list:
        if msg.type == MissionResult.INVALID_SEQUENCE:
            return []  # a late reply to an upload's duplicate item
        again = self._stale_error(msg, now)
        if again is not None:
            return again
        self._replied(now)
        if msg.type == MissionResult.ACCEPTED:
            return self._finish(Result.SUCCESS)
        return self._finish(Result.from_ack(msg.type), self._nack_message(msg))

    HANDLERS = {(Step.CLEAR, MissionAck): _on_ack}

