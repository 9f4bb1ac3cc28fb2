"""A scripted MAVLink autopilot on a loopback socket: :class:`Peer`.

A peer owns one UDP or TCP socket on 127.0.0.1 (port 0 picks a free one) and a
background thread that pumps it. Behind the socket sit one or more
:class:`~sitl_stubs.vehicle.Vehicle` s, each with its own system id: each sends
HEARTBEAT once a second (a quadrotor with its flavour's ``MAV_AUTOPILOT``, its mode and
armed flag), a PX4 MISSION_CURRENT with it (``Behaviour.mission_current_unasked``), and answers the mission messages addressed to it or broadcast
(an ArduPilot's partial writes too, and a PX4's whole mission in flight, whose new holds its flight then flies,
:meth:`sitl_stubs.launch.Launch.mission_changed`),
plus the few commands a ground station sends first (``COMMAND_LONG``:
``DO_SET_MISSION_CURRENT``, ``AUTOPILOT_VERSION`` requests), those that start a
mission (``COMPONENT_ARM_DISARM``, ``MISSION_START``: :mod:`sitl_stubs.launch`; the mission is then
flown, :mod:`sitl_stubs.flight`), ``DO_SET_MODE`` (a hold, a return, a landing in flight) and those that ask for messages (``SET_MESSAGE_INTERVAL`` and
``REQUEST_MESSAGE`` for ``SYSTEM_TIME``, ``MISSION_CURRENT``, ``HOME_POSITION``, ``GLOBAL_POSITION_INT``,
``EXTENDED_SYS_STATE`` and ``SYS_STATUS`` (its battery, :mod:`sitl_stubs.battery`), which go out only so unless the behaviour says the firmware streams them
unasked, :mod:`sitl_stubs.launch`; each vehicle stands at its ``home``, which it has once it has a GPS
fix, until it flies, :mod:`sitl_stubs.position`); ``TIMESYNC`` requests are answered with the vehicle's
boot clock. Any other command is acked ``MAV_RESULT_UNSUPPORTED``. Everything the peer sends and receives
goes through its seeded fault script (:mod:`sitl_stubs.faults`; its push moves the vehicle in flight).

Time: the vehicles live on the peer's ``clock`` (boot time, timeouts, flights); their UTC clock is
``rtc`` read when the peer starts, kept as a shift from that clock (:mod:`sitl_stubs.launch`, as ArduPilot's
``AP_RTC``); with ``speedup`` both run that many times faster than the clocks given, as ArduPilot's SITL
``--speedup`` runs its vehicle's time (the flight and every timeout take 1/speedup of the wall time), and
paced as SITL paces it: a peer held off the CPU loses that time rather than jumping ahead
(:class:`sitl_stubs.clock.VehicleClock`; several peers, and a ground station in the same process, may share
one given as ``clock``). The pump makes that time (``VehicleClock.driving``): a ground station reading it in
another thread does not move it on, so a pump held off the CPU stops its vehicles' time for the ground too.

With ``signing_key`` set the peer signs what it sends and, as ArduPilot does on
a protected link, refuses every unsigned, wrongly signed or replayed message
(``RADIO_STATUS`` excepted); refusals are counted in :attr:`Peer.stats`.

UDP peers answer every address that has sent them a datagram; TCP peers accept
any number of clients and answer all of them.

>>> with Peer("px4") as peer:          # doctest: +SKIP
...     upload_with_your_gcs(peer.url)
...     assert peer.stored(MissionType.MISSION) == items
"""

from __future__ import annotations

import math
import selectors
import socket
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from contextlib import nullcontext
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields
from typing import Any, Callable

from gateway.dialect import mavlink, new_mav, signing_timestamp
from gateway.messages import (Address, CommandLong, Heartbeat, MalformedMessage, MavType, MissionCurrent,
                              MissionSetCurrent, Timesync, decode, decode_frame, encode, frame, name_of,
                              one_unsigned_frame)
from missions.items import Flavour, Home, MissionItem, MissionType
from sitl_stubs.behaviours import Behaviour, behaviour_for
from sitl_stubs.clock import VehicleClock
from sitl_stubs.errors import PeerError, PeerStartError, SimInputError
from sitl_stubs.faults import NO_FAULTS, Direction, FaultPipe, FaultScript, LogEntry
from planner.flight.autopilot import DEFAULTS, NavParameters
from planner.flight.px4 import Px4Parameters
from sitl_stubs.battery import Battery, BatterySpec
from sitl_stubs.failsafe import Fence
from sitl_stubs.flight import FlightSetup, prepare
from sitl_stubs.launch import MISSION_CURRENT, STREAMED, Launch
from sitl_stubs.options import SPEEDUPS, TRANSPORTS
from sitl_stubs.params import PARAM_MESSAGES, ParamServer, Value
from sitl_stubs.position import Position
from sitl_stubs.vehicle import Vehicle

HOST = "127.0.0.1"
#: The navigation parameters a simulated vehicle flies with (those of its table it has).
NAV_PARAMETERS = tuple(f.name for f in fields(NavParameters))
PX4_PARAMETERS = tuple(f.name for f in fields(Px4Parameters))
#: s of the vehicle's clock without a mission or parameter message before its next flight is computed ahead.
PREPARE_AFTER_S = 1.0
#: MAVLink messages accepted unsigned on a signed link (ArduPilot's exception).
UNSIGNED_ALLOWED = frozenset({mavlink.MAVLINK_MSG_ID_RADIO_STATUS})
#: MAV_PROTOCOL_CAPABILITY bits in AUTOPILOT_VERSION.
CAPABILITIES = (mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT
                | mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2 | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
                | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY)
#: Longest the pump thread sleeps, so it notices a stop even if the wake-up byte is lost.
_MAX_SLEEP_S = 0.2
#: The first descriptor number select() cannot watch (glibc's FD_SETSIZE).
_SELECT_FD_LIMIT = 1024
_RECV_BYTES = 65535


@dataclass
class PeerStats:
    """Counters of what the peer saw; read them from tests (plain ints, updated by the pump thread)."""

    datagrams_in: int = 0
    messages_in: int = 0
    messages_out: int = 0
    not_for_us: int = 0
    malformed: int = 0
    bad_data: int = 0
    refused_unsigned: int = 0
    refused_bad_signature: int = 0  # a wrong key, or a new stream over a minute old
    refused_replayed: int = 0       # a timestamp its stream has already passed (UDP; on TCP: bad signature)
    refused_ids: list[int] = field(default_factory=list)

    @property
    def refused(self) -> int:
        return self.refused_unsigned + self.refused_bad_signature + self.refused_replayed


class _Remote:
    """One ground endpoint: a UDP address or a TCP connection, with its own parser and signing streams.

    A TCP connection is a byte stream, parsed as one. Each UDP datagram is parsed
    on its own (with the endpoint's signing state), so a truncated or garbage
    datagram cannot swallow the packets of the next one.
    """

    def __init__(self, peer: "Peer", key: Any, conn: socket.socket | None = None) -> None:
        self.key = key
        self.conn = conn
        self._stream_parser = new_mav()
        self.signing = self._stream_parser.signing
        self._badsig_seen = 0
        self._replay_suspect = False
        if peer.signing_key is not None:
            self.signing.secret_key = peer.signing_key
            self.signing.timestamp = signing_timestamp(time.time())
            self.signing.allow_unsigned_callback = lambda mav, msg_id: self._allow_unsigned(peer, msg_id)

    def parse(self, data: bytes) -> list:
        """The pymavlink messages in ``data`` (bad packets come back as ``BAD_DATA``)."""
        parser = self._stream_parser
        if self.conn is None:
            parser = new_mav()
            parser.signing = self.signing
            self._replay_suspect = self.signing.secret_key is not None and self._replayed(data)
        return parser.parse_buffer(data) or []

    def _replayed(self, datagram: bytes) -> bool:
        """Whether a one-packet datagram is signed with a timestamp its stream has already passed.

        pymavlink refuses such a packet as a bad signature; looking first lets the
        refusal be counted as a replay.
        """
        if len(datagram) < 25 or datagram[0] != 0xFD or not datagram[2] & 0x01:
            return False
        stream = (datagram[-13], datagram[5], datagram[6])  # link id, system, component
        last = self.signing.stream_timestamps.get(stream)
        return last is not None and int.from_bytes(datagram[-12:-6], "little") <= last

    def _allow_unsigned(self, peer: "Peer", msg_id: int) -> bool:
        """pymavlink asks this for an unsigned message or a signature that failed its checks."""
        if msg_id in UNSIGNED_ALLOWED:
            return True
        badsig = self.signing.badsig_count
        if badsig != self._badsig_seen:
            self._badsig_seen = badsig
            if self._replay_suspect:
                peer.stats.refused_replayed += 1
            else:
                peer.stats.refused_bad_signature += 1
        else:
            peer.stats.refused_unsigned += 1
        peer.stats.refused_ids.append(msg_id)
        return False


class Peer:
    """One socket with one or more simulated autopilots behind it; start it, or use ``with``.

    The vehicles have booted long ago unless ``cold_start``: then they have just been powered on
    and refuse uploads as their firmware does while booting (``Behaviour.boot_refusal_s``), as
    every vehicle does after a restart. Each stands at ``home`` (one for all, or a mapping by system
    id; default 0, 0, 0), and has its GPS fix there ``faults.no_fix_s`` after the peer was made. Each has a
    battery (``battery``: one for all or one per system id, :mod:`sitl_stubs.battery`); ``flight_faults`` gives
    vehicles a fault script of their own for what happens in flight (its push, speed, takeoff, battery drain
    and radio outage), so that one vehicle of a peer misbehaves and the others fly as planned.
    """

    def __init__(self, flavour: str | Flavour | Behaviour = "px4", *, system_id: int | Sequence[int] = 1,
                 component_id: int = 1, transport: str = "udp", port: int = 0,
                 faults: FaultScript = NO_FAULTS, signing_key: bytes | None = None,
                 home: Home | Mapping[int, Home] | None = None,
                 heartbeat_period_s: float = 1.0, clock: Callable[[], float] = time.monotonic,
                 cold_start: bool = False, rtc: Callable[[], float] | None = time.time,
                 speedup: float = 1.0, battery: BatterySpec | Mapping[int, BatterySpec] = BatterySpec(),
                 flight_faults: Mapping[int, FaultScript] | None = None) -> None:
        self.behaviour = flavour if isinstance(flavour, Behaviour) else behaviour_for(flavour)
        ids = (system_id,) if isinstance(system_id, int) else tuple(system_id)
        if not ids or len(set(ids)) != len(ids) or not all(isinstance(i, int) and 1 <= i <= 255 for i in ids):
            raise SimInputError(f"system id: {system_id!r} is not one or more distinct ids in 1..255")
        if not (isinstance(component_id, int) and 1 <= component_id <= 255):
            raise SimInputError(f"component id: {component_id!r} is not in 1..255")
        if transport not in TRANSPORTS:
            raise SimInputError(f"transport: {transport!r} is not one of {', '.join(TRANSPORTS)}")
        if not (isinstance(port, int) and 0 <= port <= 65535):
            raise SimInputError(f"port: {port!r} is not in 0..65535")
        if signing_key is not None and not (isinstance(signing_key, bytes) and len(signing_key) == 32):
            raise SimInputError("signing key: expected 32 bytes")
        if not (isinstance(heartbeat_period_s, (int, float)) and heartbeat_period_s > 0):
            raise SimInputError(f"heartbeat period: {heartbeat_period_s!r} is not a positive number of seconds")
        if not isinstance(faults, FaultScript):
            raise SimInputError(f"faults: {faults!r} is not a FaultScript")
        flight_faults = dict(flight_faults or {})
        if not all(isinstance(f, FaultScript) and i in ids for i, f in flight_faults.items()):
            raise SimInputError(f"flight faults: {flight_faults!r} is not a FaultScript per system id of this peer")
        #: Per system id, the fault script of its flight (push, speed, takeoff, battery, outage): ``faults`` unless
        #: ``flight_faults`` gives the vehicle one of its own.
        self._flight_faults = {i: flight_faults.get(i, faults) for i in ids}
        low, high = SPEEDUPS
        if isinstance(speedup, bool) or not isinstance(speedup, (int, float)) or not low <= speedup <= high:
            raise SimInputError(f"speedup: {speedup!r} is not a number from {low:g} to {high:g}")
        self.speedup = float(speedup)
        if isinstance(clock, VehicleClock):
            if clock.speedup != self.speedup:
                raise SimInputError(f"clock: runs {clock.speedup:g} times as fast, not the speedup {speedup:g}")
        elif self.speedup != 1:
            clock = VehicleClock(self.speedup, clock)
        #: Longest the pump sleeps: it reads a paced clock often enough to keep its speed (sitl_stubs.clock).
        self._max_sleep_s = min(_MAX_SLEEP_S, clock.catch_up_s / 2) \
            if isinstance(clock, VehicleClock) and clock.catch_up_s is not None else _MAX_SLEEP_S
        self.transport = transport
        self.signing_key = signing_key
        self.faults = faults
        self.heartbeat_period_s = float(heartbeat_period_s)
        self.stats = PeerStats()
        booted_at = clock() if cold_start else None  # cold: just powered on, still booting
        homes = _homes(home, ids)
        packs = battery if isinstance(battery, Mapping) else {i: battery for i in ids}
        if not all(isinstance(packs.get(i), BatterySpec) for i in ids):
            raise SimInputError(f"battery: {battery!r} is not a BatterySpec or one per system id")
        self.vehicles = tuple(Vehicle(self.behaviour, system_id=i, component_id=component_id, home=homes[i],
                                      faults=faults, booted_at=booted_at) for i in ids)
        self._requested_port = port
        self._clock = clock
        self._lock = threading.Lock()
        self._inbound: FaultPipe = faults.pipe(Direction.INBOUND)
        self._outbound: FaultPipe = faults.pipe(Direction.OUTBOUND)
        self._encoders = {v.address.system: self._encoder(v) for v in self.vehicles}
        #: Each vehicle's parameters (sitl_stubs.params), served beside its missions.
        self._params = {v.address.system: ParamServer(self.behaviour.flavour, v.address) for v in self.vehicles}
        booted = clock()
        #: Each vehicle's home and position (sitl_stubs.position), with its GPS fix from ``fix_at``; its
        #: flight moves it.
        fix_at = booted + faults.no_fix_s if faults.no_fix_s else -math.inf
        self._positions = {v.address.system: Position(self.behaviour.flavour, v.home, boot=booted, fix_at=fix_at)
                           for v in self.vehicles}
        #: Each vehicle's arming, mission start and flight (sitl_stubs.launch), its UTC ``rtc`` now plus the time
        #: since on the peer's clock (None: no time source, as a vehicle without GPS time;
        #: sitl_stubs.launch.offset_clock: one that is off), its SYSTEM_TIME and TIMESYNC on its boot clock (the
        #: peer's clock since now).
        self._launches = {v.address.system: Launch(self.behaviour.flavour, v.stored, rtc, boot=booted,
                                                   system_time_s=self.behaviour.system_time_interval_s,
                                                   mission_current_unasked=self.behaviour.mission_current_unasked,
                                                   position_intervals_s=self.behaviour.position_intervals_s,
                                                   sys_status_s=self.behaviour.sys_status_interval_s,
                                                   setup=self._flight_setup(v),
                                                   position=self._positions[v.address.system],
                                                   battery=Battery(packs[v.address.system],
                                                                   drain=self._flight_faults[v.address.system]
                                                                   .battery_drain))
                          for v in self.vehicles}
        for vehicle in self.vehicles:
            launch = self._launches[vehicle.address.system]
            launch.utc(clock())                     # its UTC set now: rtc read beside the clock
            vehicle.armed_and_running = lambda launch=launch: launch.armed and launch.running
        self._next_beat = {v.address.system: -math.inf for v in self.vehicles}
        self._by_system = {v.address.system: v for v in self.vehicles}
        #: Per vehicle, when the pump must next run its timers (:meth:`_next_wake`); -inf: at its next turn.
        #: Worked out again after each message to it and each run, so that a turn of the pump costs what
        #: the vehicles spoken to or due need, not a look at every vehicle behind the port.
        self._wake = {v.address.system: -math.inf for v in self.vehicles}
        #: When to compute ahead the flight each vehicle's next takeoff would fly (its mission and parameters
        #: quiet for PREPARE_AFTER_S, or at once after a command), and the thread that does
        #: (sitl_stubs.flight.prepare).
        self._prepare_at: dict[int, float] = {}
        self._preparer: ThreadPoolExecutor | None = None
        self._remotes: dict[Any, _Remote] = {}
        self._sock: socket.socket | None = None
        self._wake_r: socket.socket | None = None
        self._wake_w: socket.socket | None = None
        self._selector: selectors.BaseSelector | None = None
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._errors: list[BaseException] = []

    # --- public API -------------------------------------------------------------------------------

    @property
    def port(self) -> int:
        if self._sock is None:
            raise PeerError("peer: not started, it has no port yet")
        return self._sock.getsockname()[1]

    @property
    def url(self) -> str:
        """pymavlink ``mavutil.mavlink_connection`` string for a ground station talking to this peer."""
        return f"{'udpout' if self.transport == 'udp' else 'tcp'}:{HOST}:{self.port}"

    @property
    def mavsdk_url(self) -> str:
        """MAVSDK connection URL for a ground station talking to this peer."""
        return f"{'udpout' if self.transport == 'udp' else 'tcpout'}://{HOST}:{self.port}"

    def now(self) -> float:
        """The vehicles' clock now: the peer's clock, ``speedup`` times as fast as the one it was given."""
        return self._clock()

    @property
    def system_ids(self) -> tuple[int, ...]:
        return tuple(v.address.system for v in self.vehicles)

    @property
    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    @property
    def thread(self) -> threading.Thread | None:
        return self._thread

    def vehicle(self, system_id: int | None = None) -> Vehicle:
        """The vehicle with this system id (the only one when None)."""
        if system_id is None:
            if len(self.vehicles) != 1:
                raise PeerError(f"peer: serves systems {self.system_ids}; name one")
            return self.vehicles[0]
        for v in self.vehicles:
            if v.address.system == system_id:
                return v
        raise PeerError(f"peer: no system {system_id} (serves {self.system_ids})")

    def stored(self, mission_type: MissionType = MissionType.MISSION, *,
               system_id: int | None = None) -> tuple[MissionItem, ...]:
        """The plan of one type a vehicle holds right now (ArduPilot's item 0 is home)."""
        with self._lock:
            return self.vehicle(system_id).stored(mission_type)

    def plan_id(self, mission_type: MissionType = MissionType.MISSION, *, system_id: int | None = None) -> int:
        with self._lock:
            return self.vehicle(system_id).plan_id(mission_type)

    def param(self, name: str, *, system_id: int | None = None) -> Value:
        """A vehicle's parameter value right now."""
        with self._lock:
            return self._params[self.vehicle(system_id).address.system].value(name)

    def set_param(self, name: str, value: Value, *, system_id: int | None = None) -> None:
        """Change a parameter as another ground station would (no message to us)."""
        with self._lock:
            system = self.vehicle(system_id).address.system
            self._params[system].set(name, value)
            self._wake[system] = -math.inf

    def position(self, system_id: int | None = None) -> Position:
        """A vehicle's home and position (read it from tests)."""
        with self._lock:
            return self._positions[self.vehicle(system_id).address.system]

    def launch(self, system_id: int | None = None) -> Launch:
        """A vehicle's arming and mission-start state (read it from tests)."""
        with self._lock:
            return self._launches[self.vehicle(system_id).address.system]

    def history(self, system_id: int | None = None) -> list:
        """The vehicle's finished transfers (:class:`~sitl_stubs.vehicle.TransferRecord`)."""
        with self._lock:
            return list(self.vehicle(system_id).history)

    def fault_log(self, direction: Direction) -> list[LogEntry]:
        """What the fault script did to each message in one direction, in order."""
        with self._lock:
            pipe = self._inbound if direction is Direction.INBOUND else self._outbound
            return list(pipe.log)

    def start(self) -> "Peer":
        """Bind the socket and start the pump thread; returns self."""
        if self._thread is not None:
            raise PeerError("peer: already started (a peer runs once)")
        try:
            self._open()
        except OSError as exc:
            self._close()
            raise PeerStartError(f"peer: cannot open {self.transport} port {self._requested_port} on {HOST}: "
                                 f"{exc.strerror or exc}") from exc
        self._preparer = ThreadPoolExecutor(max_workers=1, thread_name_prefix=f"sitl-peer-{self.port}-prepare")
        self._thread = threading.Thread(target=self._run, name=f"sitl-peer-{self.port}", daemon=True)
        self._thread.start()
        return self

    def stop(self, timeout: float = 5.0) -> None:
        """Stop the thread and close every socket. Idempotent; raises if the pump thread failed."""
        self._stop.set()
        if self._wake_w is not None:
            try:
                self._wake_w.send(b"x")
            except OSError:
                pass
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout)
            if self._thread.is_alive():
                self._close()  # a stuck pump still gives its sockets back (it fails on them and ends)
                raise PeerError(f"peer: pump thread did not stop within {timeout} s")
        if self._preparer is not None:
            self._preparer.shutdown(wait=True, cancel_futures=True)
        self._close()
        if self._errors:
            errors, self._errors = self._errors, []
            raise PeerError(f"peer: pump thread failed: {errors[0]!r}") from errors[0]

    def __enter__(self) -> "Peer":
        return self.start()

    def __exit__(self, *exc_info: object) -> None:
        self.stop()

    # --- sockets ---------------------------------------------------------------------------------------

    def _open(self) -> None:
        # select() sleeps to the microsecond; epoll, to the millisecond rounded up, would make every simulated
        # latency up to a millisecond longer and release what falls due within one in a burst (_watch).
        self._selector = selectors.SelectSelector()
        self._wake_r, self._wake_w = socket.socketpair()
        self._wake_r.setblocking(False)
        self._watch(self._wake_r, "wake")
        if self.transport == "udp":
            self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        else:
            self._sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            self._sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self._sock.bind((HOST, self._requested_port))
        if self.transport == "tcp":
            self._sock.listen(8)
        self._sock.setblocking(False)
        self._watch(self._sock, "sock")

    def _watch(self, sock: socket.socket, data: Any) -> None:
        """Wake the pump when ``sock`` is readable. A descriptor select() cannot watch (a process with
        over a thousand files open) moves every registration to the platform's selector, which sleeps
        to the millisecond only."""
        if isinstance(self._selector, selectors.SelectSelector) and sock.fileno() >= _SELECT_FD_LIMIT:
            precise, self._selector = self._selector, selectors.DefaultSelector()
            for key in precise.get_map().values():
                self._selector.register(key.fileobj, key.events, key.data)
            precise.close()
        self._selector.register(sock, selectors.EVENT_READ, data)

    def _close(self) -> None:
        for remote in list(self._remotes.values()):
            if remote.conn is not None:
                remote.conn.close()
        self._remotes.clear()
        for sock in (self._sock, self._wake_r, self._wake_w):
            if sock is not None:
                sock.close()
        if self._selector is not None:
            self._selector.close()
            self._selector = None

    @property
    def open_sockets(self) -> list[socket.socket]:
        """Sockets of this peer that are still open (for tests asserting a clean stop)."""
        socks = [self._sock, self._wake_r, self._wake_w, *(r.conn for r in self._remotes.values())]
        return [s for s in socks if s is not None and s.fileno() != -1]

    # --- the pump ------------------------------------------------------------------------------------------

    def _run(self) -> None:
        # the vehicles' time is the pump's to make (sitl_stubs.clock): a ground station reading it does not
        driving = self._clock.driving() if isinstance(self._clock, VehicleClock) else nullcontext()
        try:
            with driving:
                while not self._stop.is_set():
                    for key, _ in self._selector.select(self._sleep_time()):
                        self._ready(key)
                    with self._lock:
                        self._tick(self._clock())
        except BaseException as exc:  # noqa: BLE001 - reported by stop()
            self._errors.append(exc)

    def _sleep_time(self) -> float:
        now = self._clock()
        with self._lock:
            deadlines = [self._inbound.next_deadline(), self._outbound.next_deadline(), min(self._wake.values())]
        soonest = min((d for d in deadlines if d is not None), default=now + self._max_sleep_s * self.speedup)
        return min(max(soonest - now, 0.0) / self.speedup, self._max_sleep_s)

    def _ready(self, key: selectors.SelectorKey) -> None:
        if key.data == "wake":
            try:
                key.fileobj.recv(64)
            except OSError:
                pass
        elif key.data == "sock" and self.transport == "udp":
            self._receive_datagrams()
        elif key.data == "sock":
            self._accept()
        else:
            self._receive_stream(key.data)

    def _receive_datagrams(self) -> None:
        while True:
            try:
                data, address = self._sock.recvfrom(_RECV_BYTES)
            except (BlockingIOError, InterruptedError):
                return
            except ConnectionRefusedError:  # an ICMP error from an earlier send to a closed client
                continue
            remote = self._remotes.get(address)
            if remote is None:
                remote = self._remotes[address] = _Remote(self, address)
            self._parse(remote, data)

    def _accept(self) -> None:
        try:
            conn, address = self._sock.accept()
        except (BlockingIOError, InterruptedError):
            return
        conn.settimeout(1.0)  # reads only follow the selector; sends may wait briefly for buffer space
        remote = self._remotes[address] = _Remote(self, address, conn)
        self._watch(conn, remote)

    def _receive_stream(self, remote: _Remote) -> None:
        try:
            data = remote.conn.recv(_RECV_BYTES)
        except (BlockingIOError, InterruptedError):
            return
        except OSError:
            data = b""
        if not data:
            self._drop_remote(remote)
            return
        self._parse(remote, data)

    def _drop_remote(self, remote: _Remote) -> None:
        self._remotes.pop(remote.key, None)
        if remote.conn is not None:
            try:
                self._selector.unregister(remote.conn)
            except (KeyError, ValueError):
                pass
            remote.conn.close()

    def _parse(self, remote: _Remote, data: bytes) -> None:
        """Hand every message of one datagram (or stream read) to the vehicles it is for. A datagram
        that is one unsigned frame of a type we model, on a peer without signing (the usual case), is
        decoded at once (:func:`~gateway.messages.decode_frame`, what pymavlink's reading gives);
        anything else, a bad or malformed frame too, goes through pymavlink's parser."""
        with self._lock:
            self.stats.datagrams_in += 1
            now = self._clock()
            if remote.conn is None and self.signing_key is None and one_unsigned_frame(data):
                try:
                    decoded = decode_frame(data)
                except MalformedMessage:
                    decoded = None
                if decoded is not None:
                    self.stats.messages_in += 1
                    name = name_of(decoded[1])
                    self._deliver(name, self._addressees(name, decoded[1]), decoded, now)
                    return
            for m in remote.parse(data):
                self._dispatch(m, now)

    def _dispatch(self, m: Any, now: float) -> None:
        """One message of pymavlink's reading: counted, decoded when it is for one of the vehicles."""
        if m.get_type() == "BAD_DATA":
            self.stats.bad_data += 1
            return
        self.stats.messages_in += 1
        targets = self._addressees(m.get_type(), m)
        if not targets:
            return
        try:
            decoded = decode(m)
        except MalformedMessage:
            self.stats.malformed += 1
            return
        if decoded is not None:
            self._deliver(m.get_type(), targets, decoded, now)

    def _addressees(self, name: str, m: Any) -> list[Vehicle]:
        """The vehicles a message is for (pymavlink's or ours: the same field names), by its target."""
        target_system = getattr(m, "target_system", None)
        if target_system is None and name == "TIMESYNC":
            target_system = 0  # no target in it: every autopilot that hears a request answers it
        if target_system is None:
            return []  # a heartbeat or telemetry from the ground: nothing to answer
        target_component = getattr(m, "target_component", 0)
        addressed = self.vehicles if target_system == 0 else (self._by_system.get(target_system),)
        targets = [v for v in addressed if v is not None and v.addressed_to_me(target_system, target_component)]
        if not targets:
            self.stats.not_for_us += 1
        return targets

    def _deliver(self, name: str, targets: list[Vehicle], decoded: tuple[Address, Any], now: float) -> None:
        source, message = decoded
        for v in targets:
            self._inbound.push(name, (v, source, message), now)

    def _tick(self, now: float) -> None:
        spoken_to: dict[int, Vehicle] = {}
        for vehicle, source, message in self._inbound.due(now):
            if not vehicle.alive or self._cut_off(vehicle, now):
                continue
            spoken_to[vehicle.address.system] = vehicle
            if isinstance(message, CommandLong):
                self._send(vehicle, self._answer_command(vehicle, message, source, now), now)
                system = vehicle.address.system    # an arming or a start may fix when and how the next takeoff
                self._prepare_at[system] = min(self._prepare_at.get(system, now), now)  # flies: computed at once
            elif isinstance(message, MissionSetCurrent) and self._launches[vehicle.address.system].running:
                self._send(vehicle, self._set_current_running(vehicle, message.seq, now)[1], now)
            elif isinstance(message, Timesync):
                self._send(vehicle, self._launches[vehicle.address.system].timesync(message, now), now)
            elif isinstance(message, PARAM_MESSAGES):
                self._send(vehicle, self._params[vehicle.address.system].receive(source, message, now), now)
                self._prepare_at[vehicle.address.system] = now + PREPARE_AFTER_S
            else:
                stored = vehicle.stored(MissionType.MISSION)
                self._send(vehicle, vehicle.receive(source, message, now), now)
                if vehicle.stored(MissionType.MISSION) is not stored:     # an item stored: a flight reads it
                    self._launches[vehicle.address.system].mission_changed(now, vehicle.uploaded_current)
                self._prepare_at[vehicle.address.system] = now + PREPARE_AFTER_S
        wake = self._wake
        for system, vehicle in spoken_to.items():      # a message may have set, moved or ended its timers
            wake[system] = self._next_wake(vehicle)
        for vehicle in [v for v in self.vehicles if wake[v.address.system] <= now]:
            self._visit(vehicle, now)
        for data in self._outbound.due(now):
            self._transmit(data)

    def _visit(self, vehicle: Vehicle, now: float) -> None:
        """Run the vehicle's timers that are due, then note when it is next due."""
        system = vehicle.address.system
        params, launch = self._params[system], self._launches[system]
        deadline = vehicle.next_deadline()
        if deadline is not None and now >= deadline:
            self._send(vehicle, vehicle.on_timeout(now), now)
        if not vehicle.alive:
            params.halt()
        elif (deadline := params.next_deadline()) is not None and now >= deadline:
            self._send(vehicle, params.on_timeout(now), now)
        position = self._positions[system]
        if vehicle.alive and (deadline := position.next_deadline()) is not None and now >= deadline:
            self._send(vehicle, position.on_timeout(now), now)
        if vehicle.alive and (deadline := launch.next_deadline()) is not None and now >= deadline:
            self._send(vehicle, [*launch.on_timeout(now), *self._unasked_current(vehicle, launch)], now)
        if now >= self._prepare_at.get(system, math.inf):
            del self._prepare_at[system]
            upcoming = launch.upcoming()
            if upcoming is not None and self._preparer is not None:
                self._preparer.submit(prepare, *upcoming)
        if now >= self._next_beat[system]:
            self._next_beat[system] = now + self.heartbeat_period_s
            if vehicle.alive:
                self._send(vehicle, [self._heartbeat(launch), *self._unasked_current(vehicle, launch)], now)
        if vehicle.alive:
            self._send(vehicle, [m for msg_id in launch.streams_due(now)
                                 if (m := self._streamed(vehicle, launch, msg_id, now)) is not None], now)
        self._wake[system] = self._next_wake(vehicle)

    def _next_wake(self, vehicle: Vehicle) -> float:
        """When the vehicle's soonest timer falls due: its mission service's, its heartbeat's, its next flight's
        computing ahead and, while it is alive (a crashed vehicle says nothing), its parameter stream's, position's, launch's and message
        streams'."""
        system = vehicle.address.system
        timers = [vehicle.next_deadline(), self._next_beat[system], self._prepare_at.get(system)]
        if vehicle.alive:
            launch = self._launches[system]
            timers += [self._params[system].next_deadline(), self._positions[system].next_deadline(),
                       launch.next_deadline(), launch.next_stream()]
        return min(t for t in timers if t is not None)

    def _answer_command(self, vehicle: Vehicle, m: CommandLong, source: Address, now: float) -> list:
        """COMMAND_LONG: set the current item, report AUTOPILOT_VERSION, arm and start the mission
        (:mod:`sitl_stubs.launch`); others are unsupported."""
        mav = self._encoders[vehicle.address.system]
        reply = []
        if m.command == mavlink.MAV_CMD_DO_SET_MISSION_CURRENT and self._launches[vehicle.address.system].running:
            result, reply = self._set_current_running(vehicle, int(m.param1), now)
        elif m.command == mavlink.MAV_CMD_DO_SET_MISSION_CURRENT:
            ok = vehicle.set_current(int(m.param1))
            result = mavlink.MAV_RESULT_ACCEPTED if ok else mavlink.MAV_RESULT_DENIED
            reply = [vehicle.mission_current()] if ok else []
        elif m.command == mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES or (
                m.command == mavlink.MAV_CMD_REQUEST_MESSAGE
                and int(m.param1) == mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION):
            result = mavlink.MAV_RESULT_ACCEPTED
            reply = [mav.autopilot_version_encode(CAPABILITIES, 0, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0,
                                                  vehicle.address.system)]
        elif m.command in (mavlink.MAV_CMD_COMPONENT_ARM_DISARM, mavlink.MAV_CMD_MISSION_START):
            launch = self._launches[vehicle.address.system]
            result, reply = launch.command(m, now)
            reply = [*reply, *self._unasked_current(vehicle, launch)]
        elif m.command == mavlink.MAV_CMD_DO_SET_MODE:
            result = self._launches[vehicle.address.system].set_mode(m, now)
        elif m.command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
            result = self._launches[vehicle.address.system].set_interval(m, now)
        elif m.command == mavlink.MAV_CMD_REQUEST_MESSAGE and int(m.param1) in STREAMED:
            sent = self._streamed(vehicle, self._launches[vehicle.address.system], int(m.param1), now)
            # ArduPilot accepts any message it knows, sent or not (GCS_Common.cpp handle_command_request_message:
            # send_message(id)); PX4 denies when its stream sent none (mavlink_receiver.cpp
            # handle_request_message_command)
            accepted = sent is not None or self.behaviour.flavour is Flavour.ARDUPILOT
            result = mavlink.MAV_RESULT_ACCEPTED if accepted else mavlink.MAV_RESULT_DENIED
            reply = [] if sent is None else [sent]
        else:
            result = mavlink.MAV_RESULT_UNSUPPORTED
        ack = mav.command_ack_encode(m.command, result, 0, 0, source.system, source.component)
        return [ack, *reply]

    def _set_current_running(self, vehicle: Vehicle, seq: int, now: float) -> tuple[int, list]:
        """Item ``seq`` made current while the mission runs (:meth:`sitl_stubs.launch.Launch.set_current`): what
        the vehicle says, then the MISSION_CURRENT it volunteers (GCS_Common.cpp: ``send_message(MSG_CURRENT_WAYPOINT)``)."""
        result, said = self._launches[vehicle.address.system].set_current(seq, now)
        if result != mavlink.MAV_RESULT_ACCEPTED:
            return result, said
        vehicle.set_current(seq)                          # the stored items' current flag
        return result, [*said, self._mission_current(vehicle)]

    def _unasked_current(self, vehicle: Vehicle, launch: Launch) -> list[MissionCurrent]:
        """The MISSION_CURRENT the vehicle sends without being asked (``Behaviour.mission_current_unasked``)."""
        return [self._mission_current(vehicle)] if launch.mission_current_with_heartbeat else []

    def _streamed(self, vehicle: Vehicle, launch: Launch, msg_id: int, now: float):
        """One message of a stream, or asked for (None: none sent, as SYSTEM_TIME of a PX4 without a clock,
        HOME_POSITION without a fix)."""
        return self._mission_current(vehicle) if msg_id == MISSION_CURRENT else launch.streamed(msg_id, now)

    def _mission_current(self, vehicle: Vehicle) -> MissionCurrent:
        """The MISSION_CURRENT ``vehicle`` reports: its mission service's, or its launch's while the mission runs."""
        return self._launches[vehicle.address.system].mission_current(vehicle.mission_current())

    def _heartbeat(self, launch: Launch) -> Heartbeat:
        armed = mavlink.MAV_MODE_FLAG_SAFETY_ARMED if launch.armed else 0
        return Heartbeat(int(MavType.QUADROTOR), self.behaviour.autopilot,
                         mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | armed, launch.mode,
                         mavlink.MAV_STATE_ACTIVE if launch.armed else mavlink.MAV_STATE_STANDBY)

    def _flight_setup(self, vehicle: Vehicle) -> Callable[[], FlightSetup]:
        """What ``vehicle`` flies with, read from its parameters and stored fence when a flight starts
        (the pump holds the lock then): its navigation parameters where its table has them (the
        firmware's defaults otherwise), ``FENCE_ENABLE``, ``FENCE_TYPE``, ``FENCE_ACTION`` and the rest."""
        params = self._params[vehicle.address.system]
        faults = self._flight_faults[vehicle.address.system]

        def param(name: str, default: float) -> float:
            return float(params.value(name)) if name in params.names else default

        def setup() -> FlightSetup:
            nav = NavParameters.from_parameters({n: params.value(n) for n in NAV_PARAMETERS if n in params.names},
                                                base=DEFAULTS)
            fence = None
            if param("FENCE_ENABLE", 0) == 1:
                fence = Fence.from_items(int(param("FENCE_TYPE", 0)), param("FENCE_ALT_MAX", 100.0),
                                         param("FENCE_RADIUS", 300.0), vehicle.stored(MissionType.FENCE))
            px4 = Px4Parameters.from_parameters(px4_flown({n: params.value(n) for n in (*PX4_PARAMETERS, *PX4_LIMITS)
                                                           if n in params.names}))
            return FlightSetup(self.behaviour.flavour, vehicle.home, nav, param, fence,
                               int(param("FENCE_ACTION", 0)), faults.push, px4, faults.speed_factor,
                               faults.no_takeoff)
        return setup

    def _encoder(self, vehicle: Vehicle) -> Any:
        mav = new_mav(vehicle.address.system, vehicle.address.component)
        if self.signing_key is not None:
            mav.signing.secret_key = self.signing_key
            mav.signing.sign_outgoing = True
            mav.signing.timestamp = signing_timestamp(time.time())
        return mav

    def _cut_off(self, vehicle: Vehicle, now: float) -> bool:
        """Whether the vehicle's radio link is lost now (:class:`sitl_stubs.faults.Outage`, timed from its takeoff)."""
        flight, outage = self._launches[vehicle.address.system].flight, self._flight_faults[vehicle.address.system].outage
        return outage is not None and flight is not None and outage.active(now - flight.start)

    def _send(self, vehicle: Vehicle, messages: list, now: float) -> None:
        if self._cut_off(vehicle, now):
            return
        mav = self._encoders[vehicle.address.system]
        if self.signing_key is not None:  # keep the signing clock near real time, as receivers expect
            mav.signing.timestamp = max(mav.signing.timestamp, signing_timestamp(time.time()))
        for message in messages:
            if self.signing_key is None and not hasattr(message, "pack"):
                data, name = frame(message, mav), name_of(message)   # pymavlink's bytes; frame() takes the seq
            else:
                pm = message if hasattr(message, "pack") else encode(message, mav)
                data, name = pm.pack(mav), pm.get_type()
                mav.seq = (mav.seq + 1) % 256
            self.stats.messages_out += 1
            self._outbound.push(name, data, now)

    def _transmit(self, data: bytes) -> None:
        for remote in list(self._remotes.values()):
            try:
                if remote.conn is None:
                    self._sock.sendto(data, remote.key)
                else:
                    remote.conn.sendall(data)
            except (BlockingIOError, InterruptedError):
                continue  # a full socket buffer loses the message, as a radio would
            except OSError:
                if remote.conn is not None:
                    self._drop_remote(remote)


def px4_flown(values: Mapping[str, Value]) -> dict[str, Value]:
    """A PX4's parameters as its position controller flies them: ``MulticopterPositionControl::parameters_update``
    (src/modules/mc_pos_control/MulticopterPositionControl.cpp) keeps ``MPC_XY_CRUISE`` within ``MPC_XY_VEL_MAX``,
    ``MPC_Z_V_AUTO_UP`` and ``MPC_TKO_SPEED`` within ``MPC_Z_VEL_MAX_UP``, ``MPC_Z_V_AUTO_DN`` and
    ``MPC_LAND_SPEED`` within ``MPC_Z_VEL_MAX_DN`` (the speeds it commits back to the table are taken as
    flown here, the table keeping what was set)."""
    flown = dict(values)
    for name, limit in _PX4_LIMITED:
        if name in flown and limit in flown:
            flown[name] = min(flown[name], flown[limit])
    return flown


#: ``(parameter, the limit it is kept within)`` (:func:`px4_flown`), and the limits the flight does not read itself.
_PX4_LIMITED = (("MPC_XY_CRUISE", "MPC_XY_VEL_MAX"), ("MPC_Z_V_AUTO_UP", "MPC_Z_VEL_MAX_UP"),
                ("MPC_TKO_SPEED", "MPC_Z_VEL_MAX_UP"), ("MPC_Z_V_AUTO_DN", "MPC_Z_VEL_MAX_DN"),
                ("MPC_LAND_SPEED", "MPC_Z_VEL_MAX_DN"))
PX4_LIMITS = ("MPC_Z_VEL_MAX_UP",)


def _homes(home: Home | Mapping[int, Home] | None, ids: Sequence[int]) -> dict[int, Home]:
    """Each system id's home: the one given for all, or each its own from a mapping by system id (which
    may hold others too, so that one mapping serves a whole fleet); default 0, 0, 0."""
    if not isinstance(home, Mapping):
        if home is not None and not isinstance(home, Home):
            raise SimInputError(f"home: {home!r} is not a Home or one per system id")
        return {i: home or Home(0.0, 0.0, 0.0) for i in ids}
    missing = [i for i in ids if not isinstance(home.get(i), Home)]
    if missing:
        raise SimInputError(f"home: no Home for system{'s' if len(missing) > 1 else ''} "
                            f"{', '.join(map(str, missing))}")
    return {i: home[i] for i in ids}

