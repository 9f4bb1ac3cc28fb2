"""Shared test fixtures."""

from __future__ import annotations

import json
import socket
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

import planner

from gateway.dialect import new_mav
from gateway.messages import Address, decode, encode
from sitl_stubs.errors import PeerError
from sitl_stubs.peer import HOST, Peer, signing_timestamp


class GroundLink:
    """A hand-written ground station for the sitl peer: a raw socket plus a pymavlink codec.

    ``send`` takes :mod:`gateway.messages` dataclasses, ``recv`` returns them (or
    ``None`` at the deadline); ``raw`` keeps every packet sent, for replay tests.
    """

    def __init__(self, peer: Peer, *, system_id: int = 255, component_id: int = 190,
                 signing_key: bytes | None = None, link_id: int = 1) -> None:
        self.peer = peer
        self.mav = new_mav(system_id, component_id)
        self.parser = new_mav(system_id, component_id)
        if signing_key is not None:
            for mav in (self.mav, self.parser):
                mav.signing.secret_key = signing_key
                mav.signing.timestamp = signing_timestamp(time.time())
                mav.signing.link_id = link_id
            self.mav.signing.sign_outgoing = True
            self.parser.signing.allow_unsigned_callback = lambda mav, msg_id: False
        kind = socket.SOCK_DGRAM if peer.transport == "udp" else socket.SOCK_STREAM
        self.sock = socket.socket(socket.AF_INET, kind)
        self.sock.connect((HOST, peer.port))
        self.sock.settimeout(0.05)
        self.sent: list[bytes] = []
        self._pending: list = []

    def send(self, message) -> bytes:
        pm = encode(message, self.mav)
        data = pm.pack(self.mav)
        self.mav.seq = (self.mav.seq + 1) % 256
        self.send_bytes(data)
        return data

    def send_bytes(self, data: bytes) -> None:
        self.sent.append(data)
        if self.peer.transport == "udp":
            self.sock.send(data)
        else:
            self.sock.sendall(data)

    def _fill(self) -> None:
        try:
            data = self.sock.recv(65535)
        except (socket.timeout, ConnectionRefusedError):
            return
        for m in self.parser.parse_buffer(data) or ():
            if m.get_type() == "BAD_DATA":
                continue
            decoded = decode(m)
            self._pending.append(decoded or (Address(m.get_srcSystem(), m.get_srcComponent()), m))

    def recv(self, *types: type | str, timeout: float = 2.0, source_system: int | None = None):
        """The next received message of one of ``types`` (others are skipped), or None at the deadline.

        A type is a :mod:`gateway.messages` class, or a MAVLink message name for the messages that
        module does not model (those come back as pymavlink messages).
        """
        classes = tuple(t for t in types if isinstance(t, type))
        names = {t for t in types if isinstance(t, str)}
        deadline = time.monotonic() + timeout
        while True:
            while self._pending:
                source, message = self._pending.pop(0)
                wanted = (not types or isinstance(message, classes)
                          or (hasattr(message, "get_type") and message.get_type() in names))
                if wanted and source_system in (None, source.system):
                    return message
            if time.monotonic() >= deadline:
                return None
            self._fill()

    def expect(self, *types: type | str, timeout: float = 2.0, source_system: int | None = None):
        message = self.recv(*types, timeout=timeout, source_system=source_system)
        assert message is not None, f"no {[getattr(t, '__name__', t) for t in types]} within {timeout} s"
        return message

    def quiet(self, *types: type | str, window: float = 0.4) -> None:
        """Assert that nothing of ``types`` arrives for ``window`` seconds (silence cannot be polled)."""
        message = self.recv(*types, timeout=window)
        assert message is None, f"expected silence, got {message}"

    def drain(self, window: float) -> None:
        """Discard whatever arrives within ``window`` seconds."""
        while self.recv(timeout=window) is not None:
            pass

    def close(self) -> None:
        self.sock.close()


@pytest.fixture
def sitl_peer() -> Iterator[Callable[..., Peer]]:
    """Factory fixture: ``sitl_peer("ardupilot", **Peer kwargs)`` returns a started :class:`Peer`.

    Every peer is stopped at teardown, and the test fails if one left a thread or
    a socket behind.
    """
    peers: list[Peer] = []

    def make(flavour="px4", **kwargs) -> Peer:
        peer = Peer(flavour, **kwargs).start()
        peers.append(peer)
        return peer

    yield make
    failures = []
    for peer in peers:
        try:
            peer.stop()
        except PeerError as exc:  # a pump thread that failed: stop the others first, then report
            failures.append(exc)
    for peer in peers:
        assert not peer.running and peer.thread not in threading.enumerate()
        assert peer.open_sockets == []
    if failures:
        raise failures[0]


@pytest.fixture
def ground() -> Iterator[Callable[..., GroundLink]]:
    """Factory fixture: ``ground(peer, **GroundLink kwargs)`` returns a connected :class:`GroundLink`."""
    links: list[GroundLink] = []

    def make(peer: Peer, **kwargs) -> GroundLink:
        link = GroundLink(peer, **kwargs)
        links.append(link)
        return link

    yield make
    for link in links:
        link.close()


@pytest.fixture
def scenario_file(tmp_path) -> Callable[..., Path]:
    """``scenario_file(links)``: simulation-1 as a file of the test's own, its network file made absolute,
    with the drones' links of ``links`` (drone id → URL)."""
    scenarios = Path(planner.__file__).parent / "data" / "scenarios"

    def make(links: dict[str, str] | None = None) -> Path:
        document = json.loads((scenarios / "simulation-1.json").read_text())
        document["network"]["file"] = str((scenarios / document["network"]["file"]).resolve())
        for drone in document["drones"]:
            if links and drone["id"] in links:
                drone["link"] = links[drone["id"]]
        path = tmp_path / "scenario.json"
        path.write_text(json.dumps(document))
        return path
    return make
