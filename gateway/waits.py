"""Sans-IO machines that only wait: for a vehicle's HEARTBEAT, and out late replies between transfers.

They fit :func:`gateway.driver.drive` like the transfers of :mod:`gateway.protocol`
(``start``, ``receive(source, msg, now)``, ``next_deadline``, ``on_timeout``,
``done``, ``outcome``) and, like them, do no I/O and read no clock.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field

from gateway.dialect import mavlink
from gateway.messages import Address, Heartbeat, MavType, Message
from gateway.options import DISCOVERY_TIMEOUT_S
from gateway.protocol import Machine, Outcome, Result, Timing
from missions.items import Flavour

LINGER_UNKNOWN_RTT_S = 0.1
#: HEARTBEAT senders that are not autopilots: ground stations, onboard controllers, gimbals, ADS-B receivers.
NOT_VEHICLES = frozenset({MavType.GCS, mavlink.MAV_TYPE_ONBOARD_CONTROLLER, mavlink.MAV_TYPE_GIMBAL,
                          mavlink.MAV_TYPE_ADSB})


@dataclass(frozen=True, slots=True)
class VehicleInfo:
    """A vehicle heard on a link: its address, ``MAV_AUTOPILOT``, ``MAV_TYPE`` and flavour."""

    address: Address
    autopilot: int
    mav_type: int

    @property
    def flavour(self) -> Flavour:
        return Flavour.from_autopilot(self.autopilot)


@dataclass
class Heard:
    """What a link has heard so far (the link keeps it up to date; the waits only read it).

    ``vehicles``: the vehicles whose HEARTBEAT passed, by system id. ``refused_signed`` /
    ``refused_unsigned``: per system, messages our signing refused because they were signed
    with another key (or an old timestamp), or not signed at all. ``unchecked_signers``:
    systems that sign while this link does not. ``reads``: every read from the link, good
    or bad.
    """

    vehicles: dict[int, VehicleInfo] = field(default_factory=dict)
    refused_signed: Counter = field(default_factory=Counter)
    refused_unsigned: Counter = field(default_factory=Counter)
    unchecked_signers: set[int] = field(default_factory=set)
    reads: int = 0

    def refusals(self, system: int | None = None) -> str:
        """What the signing refused from ``system`` (every system when None), or ""."""
        said = []
        for s in sorted({*self.refused_signed, *self.refused_unsigned}):
            if system not in (None, s):
                continue
            if self.refused_signed[s]:
                said.append(f"system {s} signs with another key ({_count(self.refused_signed[s])} refused)")
            if self.refused_unsigned[s]:
                said.append(f"system {s} does not sign its messages and this link requires signing "
                            f"({_count(self.refused_unsigned[s])} refused)")
        return "; ".join(said)

    def signing_hint(self, system: int) -> str:
        """Why a vehicle that signs may ignore us: this link sends unsigned messages; or ""."""
        if system in self.unchecked_signers:
            return (f"system {system} signs its messages and this link does not: it refuses ours "
                    f"unless it is given the signing key")
        return ""


def _count(n: int) -> str:
    return "1 message" if n == 1 else f"{n} messages"


def vehicle_of(source: Address, msg: Message) -> VehicleInfo | None:
    """The vehicle announced by a message: an autopilot's HEARTBEAT, else None."""
    if (isinstance(msg, Heartbeat) and msg.autopilot != mavlink.MAV_AUTOPILOT_INVALID
            and msg.type not in NOT_VEHICLES):
        return VehicleInfo(source, msg.autopilot, msg.type)
    return None


class WaitHeartbeat:
    """A machine that ends when a vehicle's HEARTBEAT arrives (``.info``) or after ``timeout``.

    ``system`` None waits for any vehicle. ``heard`` is what the link heard so far
    (:attr:`gateway.link.Link.heard`): a vehicle already known ends the wait at once,
    unless ``fresh`` asks for a HEARTBEAT sent after the wait began (a vehicle coming back
    from a restart); the timeout message says what was heard instead — vehicles, messages
    refused by signing (another key, unsigned), or nothing at all. ``where`` names the link. ``started_at`` and ``heard_at``
    are the clock readings of the start and of the HEARTBEAT. A driver ends a job whose
    wait timed out (the drone is not there), unless the wait is ``optional``: then the
    script that yielded it gets it back and decides.
    """

    def __init__(self, system: int | None, timeout: float = DISCOVERY_TIMEOUT_S, *,
                 heard: Heard | None = None, where: str = "the link",
                 fresh: bool = False, optional: bool = False) -> None:
        self.system, self.timeout, self.where, self.fresh, self.optional = system, timeout, where, fresh, optional
        self.heard = heard if heard is not None else Heard()
        self.info: VehicleInfo | None = None
        self.outcome: Outcome | None = None
        self.started_at: float | None = None
        self.heard_at: float | None = None
        self._heard: set[int] = set()
        self._got = 0
        self._deadline: float | None = None

    @property
    def done(self) -> bool:
        return self.outcome is not None

    def start(self, now: float) -> list[Message]:
        self.started_at, self._deadline = now, now + self.timeout
        vehicles = self.heard.vehicles
        known = vehicles.get(self.system) if self.system is not None else next(iter(vehicles.values()), None)
        if known is not None and not self.fresh:
            self._found(known, now)
        return []

    def receive(self, source: Address, msg: Message, now: float) -> list[Message]:
        self._got += 1
        info = None if self.done else vehicle_of(source, msg)
        if info is not None:
            self._heard.add(source.system)
            if self.system in (None, source.system):
                self._found(info, now)
        return []

    def _found(self, info: VehicleInfo, now: float) -> None:
        self.info, self.heard_at = info, now
        self.outcome = Outcome(Result.SUCCESS)

    def next_deadline(self) -> float | None:
        return None if self.done else self._deadline

    def on_timeout(self, now: float) -> list[Message]:
        if not self.done and now >= self._deadline:
            self.outcome = Outcome(Result.TIMEOUT, self._silence())
        return []

    def _silence(self) -> str:
        who = f"system {self.system}" if self.system is not None else "any vehicle"
        said = f"no HEARTBEAT from {who} on {self.where} within {self.timeout:g} s"
        refused = self.heard.refusals(self.system)
        if refused:
            return f"{said}: {refused}"
        if not self.heard.reads and not self._got:
            return f"{said}: nothing at all was heard on the link"
        heard = ", ".join(str(s) for s in sorted({*self.heard.vehicles, *self._heard})) or "none"
        return f"{said} (vehicles heard: {heard})"


class Linger:
    """Between two transfers with one vehicle: swallow late replies to the first for a moment.

    A vehicle answers every message it got, so the answer to a duplicate (one we
    re-sent, or one the network doubled: an ``INVALID_SEQUENCE`` or ``ERROR`` NACK,
    a repeated request) may still be in flight when a transfer ends, and would be
    taken as the reply to the next one (a "stale ack", as QGroundControl calls them).
    Twice the link's round-trip timeout is enough for them to land (at most the reply
    timeout; 100 ms before the round trip is known). Then ``then`` starts.
    """

    @staticmethod
    def between(previous: Machine | None, following: Machine) -> Machine:
        """``following``, preceded by a Linger when ``previous`` was a transfer (not when ``following`` has
        run beside it, ``already_started``: :mod:`gateway.beside`)."""
        if previous is None or isinstance(previous, (Linger, WaitHeartbeat)) \
                or getattr(following, "already_started", False):
            return following
        return Linger(previous, following)

    def __init__(self, previous: Machine, then: Machine) -> None:
        self.then = then
        rtt, timing = getattr(previous, "rtt", None), getattr(previous, "timing", None)
        if not isinstance(timing, Timing):                     # a start (its own StartTiming) before a transfer
            timing = Timing()
        rto = rtt.timeout(timing.min_resend) if rtt is not None else None
        self.seconds = min(timing.reply, 2 * rto if rto is not None else LINGER_UNKNOWN_RTT_S)
        self.outcome: Outcome | None = None
        self._until = 0.0

    @property
    def done(self) -> bool:
        return self.outcome is not None

    def start(self, now: float) -> list[Message]:
        self._until = now + self.seconds
        return []

    def receive(self, source: Address, msg: Message, now: float) -> list[Message]:
        return []

    def next_deadline(self) -> float | None:
        return None if self.done else self._until

    def on_timeout(self, now: float) -> list[Message]:
        if now >= self._until:
            self.outcome = Outcome(Result.SUCCESS)
        return []
