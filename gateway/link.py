"""MAVLink connections and the loop that drives the sans-IO transfers over them.

:class:`Link` wraps one pymavlink connection (``udpin:``, ``udpout:``, ``tcp:``,
``tcpin:`` or a serial device) with the :mod:`gateway.dialect` codec, MAVLink 2
always, optional signing, and a ground-station HEARTBEAT at 1 Hz. It learns the
vehicles on the link from their HEARTBEATs (system id, component, autopilot,
hence the mission flavour).

:func:`drive` runs any number of :class:`Job` s — one drone's sequence of
machines (heartbeat wait, uploads, downloads) written as a generator — over any
number of links at once, in one thread: it reads every ready link, hands each
message to the jobs of the sending system, fires timeouts and sleeps in
``select`` until the next deadline. One job's failure ends only that job.
"""

from __future__ import annotations

import re
import select
import socket
import time
from dataclasses import dataclass
from typing import Any, Callable, Generator, Iterable, Protocol, Sequence

from pymavlink import mavutil

from gateway import dialect
from gateway.errors import DroneNotFound, GatewayError, GatewayInputError, LinkError, MalformedMessage
from gateway.messages import Address, Heartbeat, MavType, Message, decode, decode_frame, encode, frame
from gateway.protocol import GCS_ADDRESS, Outcome, Result, RoundTrip, Timing
from gateway.signing import Signing
from missions.items import Flavour

HEARTBEAT_PERIOD_S = 1.0
MAVLINK2_MAGIC, MAVLINK2_FRAME_OVERHEAD, MAVLINK2_SIGNATURE_LEN = 0xFD, 12, 13
LINGER_UNKNOWN_RTT_S = 0.1
DISCOVERY_TIMEOUT_S = 5.0
MAV_AUTOPILOT_INVALID = 8
MAV_STATE_ACTIVE = 4
_NOT_VEHICLES = {MavType.GCS, 18, 26, 27}  # GCS, onboard controller, gimbal, ADS-B: not autopilots

_NET_URL = re.compile(r"(?P<scheme>udpin|udpout|udp|tcp|tcpin):(?P<host>[^:]+):(?P<port>\d+)")
_SERIAL_URL = re.compile(r"(?:serial:)?(?P<device>/dev/[^:,]+|COM\d+)(?:[:,](?P<baud>\d+))?")


@dataclass(frozen=True, slots=True)
class Endpoint:
    """A parsed connection URL: ``kind`` is the pymavlink prefix or ``serial``."""

    url: str
    kind: str
    device: str
    baud: int = 57600


def parse_url(url: str) -> Endpoint:
    """Check a connection URL; :class:`GatewayInputError` names what is wrong."""
    text = url.strip() if isinstance(url, str) else ""
    net = _NET_URL.fullmatch(text)
    if net:
        port = int(net["port"])
        listening = net["scheme"] in ("udpin", "udp", "tcpin")
        if not (0 if listening else 1) <= port <= 65535:
            raise GatewayInputError(f"link {url!r}: port {port} is not in 1..65535")
        kind = "udpin" if net["scheme"] == "udp" else net["scheme"]
        return Endpoint(text, kind, f"{net['host']}:{port}")
    serial = _SERIAL_URL.fullmatch(text)
    if serial:
        return Endpoint(text, "serial", serial["device"], int(serial["baud"] or 57600))
    raise GatewayInputError(f"link {url!r}: expected udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT, "
                            f"tcpin:HOST:PORT or a serial device like /dev/ttyUSB0:57600")


@dataclass(frozen=True, slots=True)
class VehicleInfo:
    """A vehicle heard on a link: its address, ``MAV_AUTOPILOT``, ``MAV_TYPE`` and flavour."""

    address: Address
    autopilot: int
    mav_type: int

    @property
    def flavour(self) -> Flavour:
        return Flavour.from_autopilot(self.autopilot)


class Link:
    """One MAVLink connection of the ground station; a context manager."""

    def __init__(self, url: str, *, timing: Timing = Timing(), signing: Signing | None = None,
                 own: Address = GCS_ADDRESS, heartbeat_period: float = HEARTBEAT_PERIOD_S) -> None:
        self.endpoint = parse_url(url)
        self.url, self.timing, self.signing, self.own = self.endpoint.url, timing, signing, Address(*own)
        self.heartbeat_period = heartbeat_period
        self.vehicles: dict[int, VehicleInfo] = {}
        self.malformed = 0
        self._round_trips: dict[int, RoundTrip] = {}
        self._conn: Any = None
        self._datagrams = False
        self._socket: socket.socket | None = None
        self._next_heartbeat = 0.0

    # --- life cycle -------------------------------------------------------------------------

    def open(self) -> "Link":
        if self._conn is not None:
            return self
        ep = self.endpoint
        try:
            # Resolve the host first: pymavlink leaks its socket on an unknown one, and a udpout:
            # link would drop every datagram in silence.
            if ep.kind != "serial":
                host, port = ep.device.rsplit(":", 1)
                socket.getaddrinfo(host, int(port))
            if ep.kind == "serial":
                conn = mavutil.mavserial(ep.device, baud=ep.baud, source_system=self.own.system,
                                         source_component=self.own.component)
            elif ep.kind == "tcp":
                conn = mavutil.mavtcp(ep.device, source_system=self.own.system,
                                      source_component=self.own.component, retries=0)
            else:
                conn = mavutil.mavlink_connection(f"{ep.kind}:{ep.device}", source_system=self.own.system,
                                                  source_component=self.own.component)
        except (OSError, ValueError) as exc:
            raise LinkError(f"link {self.url}: cannot open: {exc}") from exc
        try:
            # Our dialect (with the plan ids), MAVLink 2, instead of pymavlink's process-wide default.
            conn.mav = dialect.new_mav(self.own.system, self.own.component, file=conn)
            if self.signing is not None:
                self.signing.apply(conn)
        except BaseException:
            conn.close()
            raise
        self._conn = conn
        self._datagrams = isinstance(conn, mavutil.mavudp)
        # Read TCP and outgoing UDP from the socket directly; a listening UDP link goes through
        # pymavlink, which remembers whom to answer.
        direct = isinstance(conn, mavutil.mavtcp) or (self._datagrams and not conn.udp_server)
        self._socket = conn.port if direct else None
        return self

    def close(self) -> None:
        if self._conn is not None:
            self._conn.close()
            self._conn, self._socket = None, None

    def __enter__(self) -> "Link":
        return self.open()

    def __exit__(self, *exc: object) -> None:
        self.close()

    def fileno(self) -> int:
        return self._conn.fd

    @property
    def local_port(self) -> int | None:
        """The bound local port of a UDP/TCP link (useful after ``udpin:127.0.0.1:0``)."""
        port = getattr(self._conn, "port", None)
        return port.getsockname()[1] if isinstance(port, socket.socket) else None

    def round_trip(self, system: int) -> RoundTrip:
        """The round-trip estimator of one vehicle on this link, shared by its transfers."""
        return self._round_trips.setdefault(system, RoundTrip())

    @property
    def rejected(self) -> int:
        """Incoming messages refused by the signing policy so far."""
        return self._conn.mav.signing.reject_count if self._conn is not None else 0

    # --- traffic ----------------------------------------------------------------------------

    def send(self, messages: Iterable[Message]) -> None:
        conn = self._conn
        for msg in messages:
            try:
                if self.signing is None:
                    conn.write(frame(msg, conn.mav))  # the lean path: no pymavlink message built
                else:
                    conn.mav.send(encode(msg, conn.mav))
            except OSError as exc:
                raise LinkError(f"link {self.url}: send failed: {exc}") from exc

    def heartbeat(self, now: float) -> None:
        """Send the ground station's HEARTBEAT when it is due (every ``heartbeat_period``)."""
        if now >= self._next_heartbeat:
            self.send([Heartbeat(MavType.GCS, MAV_AUTOPILOT_INVALID, system_status=MAV_STATE_ACTIVE)])
            self._next_heartbeat = now + self.heartbeat_period

    @property
    def next_heartbeat(self) -> float:
        return self._next_heartbeat

    def receive(self) -> list[tuple[Address, Message]]:
        """Every message that arrived since the last call (non-blocking)."""
        received: list[tuple[Address, Message]] = []
        while True:
            data = self._read()
            if not data:
                return received
            for decoded in self._messages(data):
                self._learn(*decoded)
                received.append(decoded)

    def _messages(self, data: bytes) -> list[tuple[Address, Message]]:
        """The messages we model in one read. An unsigned datagram holding exactly one MAVLink 2
        frame on a link without signing (the usual case) is decoded at once by
        :func:`decode_frame`; anything else goes through pymavlink's stream parser."""
        mav = self._conn.mav
        if (self._datagrams and len(data) > 2 and data[0] == MAVLINK2_MAGIC and not data[2]
                and self.signing is None and not mav.buf_len() and len(data) == MAVLINK2_FRAME_OVERHEAD + data[1]):
            try:
                decoded = decode_frame(data)
            except MalformedMessage:
                self.malformed += 1
                return []
            return [] if decoded is None else [decoded]
        out = []
        for raw in self._frames(data):
            if raw.get_type() == "BAD_DATA":
                continue  # a CRC error, or refused by signing (counted in .rejected)
            try:
                decoded = decode(raw)
            except MalformedMessage:
                self.malformed += 1
                continue
            if decoded is not None:
                out.append(decoded)
        return out

    def _frames(self, data: bytes) -> list:
        """The pymavlink messages in one read. A datagram holding exactly one MAVLink 2 frame, signed
        or not, goes to pymavlink's ``decode`` at once; anything else through its stream parser."""
        mav = self._conn.mav
        if (self._datagrams and len(data) > 2 and data[0] == MAVLINK2_MAGIC and not mav.buf_len()
                and len(data) == MAVLINK2_FRAME_OVERHEAD + data[1] + (MAVLINK2_SIGNATURE_LEN if data[2] & 1 else 0)):
            try:
                return [mav.decode(bytearray(data))]
            except dialect.mavlink.MAVError:
                return []  # a CRC error, or refused by signing (counted in .rejected)
        return mav.parse_buffer(bytearray(data)) or []

    def _read(self) -> bytes:
        conn = self._conn
        if self._socket is not None:  # TCP, UDP out: the socket itself (pymavlink would print and spin on EOF)
            try:
                data = self._socket.recv(65536)
            except BlockingIOError:
                return b""
            except OSError as exc:
                if self._datagrams and isinstance(exc, ConnectionRefusedError):
                    return b""  # an ICMP "port unreachable" of UDP: nobody listens yet (pymavlink's way)
                raise LinkError(f"link {self.url}: {exc}") from exc
            if not data and not self._datagrams:
                raise LinkError(f"link {self.url}: closed by the other end")
            return data
        try:
            return conn.recv(65536)
        except OSError as exc:
            raise LinkError(f"link {self.url}: {exc}") from exc

    def _learn(self, source: Address, msg: Message) -> None:
        if isinstance(msg, Heartbeat) and msg.autopilot != MAV_AUTOPILOT_INVALID and msg.type not in _NOT_VEHICLES:
            self.vehicles[source.system] = VehicleInfo(source, msg.autopilot, msg.type)

    # --- blocking conveniences --------------------------------------------------------------

    def run(self, script: "Script", system: int | None = None, *, clock: Callable[[], float] = time.monotonic):
        """Run one job on this link to its end; returns its value or raises its error."""
        job = Job(self, system, script)
        drive([job], clock=clock)
        if job.error is not None:
            raise job.error
        return job.value

    def wait_vehicle(self, system: int | None = None, timeout: float = DISCOVERY_TIMEOUT_S) -> VehicleInfo:
        """The first vehicle (of ``system``, if given) whose HEARTBEAT arrives."""
        def script():
            wait = yield WaitHeartbeat(self, system, timeout)
            return wait.info
        return self.run(script(), system)


class Machine(Protocol):
    """What :func:`drive` needs of a machine (the transfers of :mod:`gateway.protocol` fit)."""

    outcome: Outcome | None

    @property
    def done(self) -> bool: ...
    def start(self, now: float) -> list[Message]: ...
    def receive(self, source: Address, msg: Message, now: float) -> list[Message]: ...
    def next_deadline(self) -> float | None: ...
    def on_timeout(self, now: float) -> list[Message]: ...


class WaitHeartbeat:
    """A machine that ends when a vehicle's HEARTBEAT arrives (``.info``) or after ``timeout``."""

    def __init__(self, link: Link, system: int | None, timeout: float = DISCOVERY_TIMEOUT_S) -> None:
        self.link, self.system, self.timeout = link, system, timeout
        self.info: VehicleInfo | None = None
        self.outcome: Outcome | None = None
        self._deadline: float | None = None

    @property
    def done(self) -> bool:
        return self.outcome is not None

    def start(self, now: float) -> list[Message]:
        self._deadline = now + self.timeout
        known = self.link.vehicles.get(self.system) if self.system is not None else \
            next(iter(self.link.vehicles.values()), None)
        if known is not None:
            self._found(known)
        return []

    def receive(self, source: Address, msg: Message, now: float) -> list[Message]:
        if self.done or not isinstance(msg, Heartbeat):
            return []
        info = self.link.vehicles.get(source.system)
        if info is not None and info.address == source and self.system in (None, source.system):
            self._found(info)
        return []

    def _found(self, info: VehicleInfo) -> None:
        self.info = info
        self.outcome = Outcome(Result.SUCCESS)

    def next_deadline(self) -> float | None:
        return None if self.done else self._deadline

    def on_timeout(self, now: float) -> list[Message]:
        if not self.done and now >= self._deadline:
            heard = ", ".join(str(s) for s in sorted(self.link.vehicles)) or "none"
            who = f"system {self.system}" if self.system is not None else "any vehicle"
            self.outcome = Outcome(Result.TIMEOUT, f"no HEARTBEAT from {who} on {self.link.url} within "
                                                   f"{self.timeout:g} s (vehicles heard: {heard})")
        return []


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
        """``following``, preceded by a Linger when ``previous`` was a transfer."""
        if previous is None or isinstance(previous, (Linger, WaitHeartbeat)):
            return following
        return Linger(previous, following)

    def __init__(self, previous: Machine, then: Machine) -> None:
        self.then = then
        rtt, timing = getattr(previous, "rtt", None), getattr(previous, "timing", Timing())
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


#: A job's script: yields machines, is sent each finished machine back, returns the job's value.
Script = Generator[Machine, Machine, Any]


class Job:
    """One drone's work on one link: a script of machines, run by :func:`drive`.

    A script raising a :class:`GatewayError` (e.g. ``TransferFailed``) ends the job
    with ``.error``; a :class:`WaitHeartbeat` timing out ends it with ``DroneNotFound``.
    """

    def __init__(self, link: Link, system: int | None, script: Script,
                 on_change: Callable[["Job"], None] | None = None) -> None:
        self.link, self.system, self._script, self.on_change = link, system, script, on_change
        self.machine: Machine | None = None
        self.value: Any = None
        self.error: GatewayError | None = None
        self.done = False
        self.started_at: float | None = None
        self.finished_at: float | None = None

    def begin(self, now: float) -> None:
        self.started_at = now
        self._advance(now, None)

    def feed(self, source: Address, msg: Message, now: float) -> None:
        if self.machine is not None:
            self._after(now, self.machine.receive(source, msg, now))

    def expire(self, now: float) -> None:
        if self.machine is not None:
            deadline = self.machine.next_deadline()
            if deadline is not None and now >= deadline:
                self._after(now, self.machine.on_timeout(now))

    def fail(self, error: GatewayError, now: float) -> None:
        self._script.close()
        self.started_at = now if self.started_at is None else self.started_at
        self._end(now, error=error)

    def deadline(self) -> float | None:
        return self.machine.next_deadline() if self.machine is not None else None

    def _after(self, now: float, out: Sequence[Message]) -> None:
        self.link.send(out)
        if self.machine.done:
            self._advance(now, self.machine)
        elif self.on_change:
            self.on_change(self)

    def _advance(self, now: float, finished: Machine | None) -> None:
        while True:
            if isinstance(finished, WaitHeartbeat):
                if not finished.outcome.result.ok:
                    self._script.close()
                    return self._end(now, error=DroneNotFound(finished.outcome.message))
                self.system = finished.info.address.system
            if isinstance(finished, Linger):
                machine = finished.then
            else:
                try:
                    machine = self._script.send(finished) if finished is not None else next(self._script)
                except StopIteration as stop:
                    return self._end(now, value=stop.value)
                except GatewayError as exc:
                    return self._end(now, error=exc)
                machine = Linger.between(finished, machine)
            self.machine = machine
            self.link.send(machine.start(now))
            if not machine.done:
                if self.on_change:
                    self.on_change(self)
                return
            finished = machine

    def _end(self, now: float, value: Any = None, error: GatewayError | None = None) -> None:
        self.machine, self.value, self.error, self.done, self.finished_at = None, value, error, True, now
        if self.on_change:
            self.on_change(self)


def drive(jobs: Sequence[Job], *, clock: Callable[[], float] = time.monotonic) -> None:
    """Run every job to its end, concurrently, over all their links, in this thread."""
    links = {id(job.link): job.link for job in jobs}
    groups = [(link, [job for job in jobs if job.link is link]) for link in links.values()]
    now = clock()
    for link, group in groups:
        link.heartbeat(now)
        _discard_stale(link, group, now)
    for job in jobs:
        if not job.done:
            job.begin(now)
    ready = set(links)
    while True:
        now = clock()
        live = []
        for link, group in groups:
            active = [job for job in group if not job.done]
            if active:
                _pump(link, active, now, readable=id(link) in ready)
                live.append((link, active))
        if not live:
            return
        for _, active in live:
            for job in active:
                job.expire(now)
        ready = _wait(live, clock)


def _discard_stale(link: Link, jobs: Sequence[Job], now: float) -> None:
    """Drop what arrived before these jobs began (late replies to earlier transfers);
    the link still learns the vehicles' heartbeats from it."""
    try:
        link.receive()
    except LinkError as exc:
        for job in jobs:
            if job.link is link:
                job.fail(exc, now)


def _pump(link: Link, jobs: list[Job], now: float, *, readable: bool) -> None:
    """Heartbeat if due; if the link is readable, hand each message to the jobs of its sender."""
    try:
        link.heartbeat(now)
        received = link.receive() if readable else []
    except LinkError as exc:
        for job in jobs:
            job.fail(exc, now)
        return
    if not received:
        return
    by_system: dict[int | None, list[Job]] = {}
    for job in jobs:
        by_system.setdefault(job.system, []).append(job)
    anyone = by_system.get(None, [])
    for source, msg in received:
        for job in by_system.get(source.system, anyone) if not anyone else [*by_system.get(source.system, []),
                                                                              *anyone]:
            if not job.done:
                job.feed(source, msg, now)


def _wait(live: list[tuple[Link, list[Job]]], clock: Callable[[], float]) -> set[int]:
    """Sleep until a link is readable or the next deadline; returns the readable links' ids."""
    wake: list[float] = []
    fds: dict[int, int] = {}
    for link, jobs in live:
        deadlines = [job.deadline() for job in jobs if not job.done]
        if deadlines:
            fds[link.fileno()] = id(link)
            wake.append(link.next_heartbeat)
            wake += [d for d in deadlines if d is not None]
    if not fds:
        return set()
    readable, _, _ = select.select(list(fds), [], [], max(0.0, min(wake) - clock()))
    return {fds[fd] for fd in readable}


def transfer(link: Link, machine: Machine) -> Outcome:
    """Run one machine on a link and return its outcome (never raises for a vehicle outcome)."""
    def script():
        yield machine
    link.run(script(), getattr(getattr(machine, "vehicle", None), "system", None))
    return machine.outcome
