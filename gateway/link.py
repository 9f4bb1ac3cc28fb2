"""The ground station's MAVLink transport: one :class:`Link` per connection.

:class:`Link` wraps one pymavlink connection (``udpin:``, ``udpout:``, ``tcp:``,
``tcpin:`` or a serial device) with the :mod:`gateway.dialect` codec, MAVLink 2
always, optional signing, and a ground-station HEARTBEAT at 1 Hz. It learns the
vehicles on the link from their HEARTBEATs (system id, component, autopilot,
hence the mission flavour). It runs no protocol: :mod:`gateway.driver` feeds
what it receives to the sans-IO machines and sends what they return.
"""

from __future__ import annotations

import re
import socket
from dataclasses import dataclass
from typing import Any, Callable, Iterable

from pymavlink import mavutil

from gateway import dialect
from gateway.errors import GatewayInputError, LinkError, MalformedMessage
from gateway.messages import (MAVLINK2_FRAME_OVERHEAD, MAVLINK2_MAGIC, Address, Heartbeat, MavType, Message, decode,
                              decode_frame, encode, frame, one_unsigned_frame)
from gateway.protocol import GCS_ADDRESS, RoundTrip, Timing
from gateway.signing import Signing
from gateway.waits import Heard, VehicleInfo, vehicle_of

HEARTBEAT_PERIOD_S = 1.0
#: Bytes a UDP link's socket may queue: a ZSP watching a fleet on one port hears hundreds of datagrams a
#: second, and the kernel's default (about 200 kB) drops them after a fraction of a second in which the
#: driver's thread waits for the CPU.
RECEIVE_BUFFER_BYTES = 4 * 1024 * 1024
MAVLINK2_SIGNATURE_LEN = 13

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


def resolve_url(url: str) -> Endpoint:
    """:func:`parse_url`, and its host looked up: a name that does not resolve is bad input
    (:class:`GatewayInputError`), found before any link is opened or message sent."""
    endpoint = parse_url(url)
    if endpoint.kind != "serial":
        host, port = endpoint.device.rsplit(":", 1)
        try:
            socket.getaddrinfo(host, int(port))
        except (socket.gaierror, UnicodeError) as exc:
            raise GatewayInputError(f"link {endpoint.url}: unknown host {host!r} "
                                    f"({getattr(exc, 'strerror', None) or exc})") from None
    return endpoint


def _roomy(sock: socket.socket) -> None:
    """Give a UDP socket :data:`RECEIVE_BUFFER_BYTES` to queue datagrams in (the kernel caps it at
    ``net.core.rmem_max``; a refusal leaves its default)."""
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RECEIVE_BUFFER_BYTES)
    except OSError:
        pass


class Link:
    """One MAVLink connection of the ground station; a context manager."""

    def __init__(self, url: str, *, timing: Timing = Timing(), signing: Signing | None = None,
                 own: Address = GCS_ADDRESS, heartbeat_period: float = HEARTBEAT_PERIOD_S) -> None:
        self.endpoint = parse_url(url)
        self.url, self.timing, self.signing, self.own = self.endpoint.url, timing, signing, Address(*own)
        self.heartbeat_period = heartbeat_period
        self.heard = Heard()
        self.malformed = 0
        self._round_trips: dict[int, RoundTrip] = {}
        self._conn: Any = None
        self._datagrams = False
        self._socket: socket.socket | None = None
        self._next_heartbeat = 0.0
        #: Called with every datagram or chunk read and every frame sent, as bytes (a recorder: ``zsp fly``'s tlogs).
        self.tap: Callable[[bytes], None] | None = None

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
        if self._datagrams:
            _roomy(conn.port)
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

    @property
    def vehicles(self) -> dict[int, VehicleInfo]:
        """The vehicles heard on this link, by system id."""
        return self.heard.vehicles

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
                    data = frame(msg, conn.mav)       # the lean path: no pymavlink message built
                    conn.write(data)
                else:
                    pm = encode(msg, conn.mav)
                    conn.mav.send(pm)
                    data = bytes(pm.get_msgbuf())
                if self.tap is not None:
                    self.tap(data)
            except OSError as exc:
                raise LinkError(f"link {self.url}: send failed: {exc}") from exc

    def heartbeat(self, now: float) -> None:
        """Send the ground station's HEARTBEAT when it is due (every ``heartbeat_period``)."""
        if now >= self._next_heartbeat:
            self.send([Heartbeat(MavType.GCS, dialect.mavlink.MAV_AUTOPILOT_INVALID,
                                 system_status=dialect.mavlink.MAV_STATE_ACTIVE)])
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
            self.heard.reads += 1
            if self.tap is not None:
                self.tap(data)
            for decoded in self._messages(data):
                self._learn(*decoded)
                received.append(decoded)

    def _messages(self, data: bytes) -> list[tuple[Address, Message]]:
        """The messages we model in one read. An unsigned datagram holding exactly one MAVLink 2
        frame on a link without signing (the usual case) is decoded at once by
        :func:`decode_frame`; anything else goes through pymavlink's stream parser."""
        mav = self._conn.mav
        if self._datagrams and self.signing is None and not mav.buf_len() and one_unsigned_frame(data):
            try:
                decoded = decode_frame(data)
            except MalformedMessage:
                self.malformed += 1
                return []
            return [] if decoded is None else [decoded]
        out = []
        for raw in self._frames(data):
            if raw.get_type() == "BAD_DATA":
                self._note_refusal(raw.data, raw.reason)  # a CRC error, or refused by signing
                continue
            if self.signing is None and raw.get_header().incompat_flags & 1:
                self.heard.unchecked_signers.add(raw.get_srcSystem())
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
            except dialect.mavlink.MAVError as exc:
                self._note_refusal(data, exc.message)  # a CRC error, or refused by signing
                return []
        return mav.parse_buffer(bytearray(data)) or []

    def _note_refusal(self, data: bytes, reason: str) -> None:
        """Count a MAVLink 2 frame our signing refused, by its sender and whether it was signed."""
        if reason == "Invalid signature" and len(data) >= 10 and data[0] == MAVLINK2_MAGIC:
            refused = self.heard.refused_signed if data[2] & 1 else self.heard.refused_unsigned
            refused[data[5]] += 1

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
                if not self._datagrams and isinstance(exc, ConnectionResetError):  # closed with our data unread
                    raise LinkError(f"link {self.url}: closed by the other end ({exc.strerror})") from exc
                raise LinkError(f"link {self.url}: {exc}") from exc
            if not data and not self._datagrams:
                raise LinkError(f"link {self.url}: closed by the other end")
            return data
        try:
            return conn.recv(65536)
        except OSError as exc:
            raise LinkError(f"link {self.url}: {exc}") from exc

    def _learn(self, source: Address, msg: Message) -> None:
        info = vehicle_of(source, msg)
        if info is not None:
            self.vehicles[source.system] = info
