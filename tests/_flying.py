"""Flying missions on simulated vehicles over loopback UDP and timing them as scripts/fly_sitl.py times the real
ArduCopter: one ground station for every vehicle behind a peer (:class:`Ground`), what each vehicle said on its
own clock (:class:`Timed`), and :func:`fly_missions`, which uploads, asks for telemetry, arms, starts and listens.
"""

from __future__ import annotations

import gc
import socket
import time
from contextlib import contextmanager
from dataclasses import dataclass, field

from gateway.dialect import mavlink, new_mav
from gateway.link import RECEIVE_BUFFER_BYTES
from gateway.messages import (CommandAck, CommandLong, ExtendedSysState, GlobalPositionInt, Heartbeat, MissionAck,
                              MissionCount, MissionCurrent, MissionItemInt, MissionItemReached, MissionRequest,
                              MissionRequestInt, decode, encode)
from missions.items import MissionItem
from sitl_stubs.peer import HOST, Peer

#: Hz of the vehicle's clock: positions (the clock the events are timed on), landed state, mission item.
RATES = {mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 2.0, mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 1.0,
         mavlink.MAVLINK_MSG_ID_MISSION_CURRENT: 1.0}


@dataclass
class Timed:
    """What one vehicle said, each on its own clock (ms): the newest position's time when it came."""

    clock_ms: int | None = None
    start_ms: int | None = None
    armed: bool = False
    reached: dict[int, int] = field(default_factory=dict)
    steps: list[tuple[int, int]] = field(default_factory=list)      # (seq, ms) at each change
    landed: list[tuple[int, int]] = field(default_factory=list)     # (state, ms) at each change
    disarmed_ms: int | None = None
    positions: int = 0

    def heard(self, message) -> None:
        if isinstance(message, GlobalPositionInt):
            self.clock_ms, self.positions = message.time_boot_ms, self.positions + 1
        elif self.clock_ms is None:
            return
        elif isinstance(message, CommandAck) and message.command == mavlink.MAV_CMD_MISSION_START:
            self.start_ms = self.clock_ms
        elif self.start_ms is None:
            return
        elif isinstance(message, MissionItemReached):
            self.reached.setdefault(message.seq, self.clock_ms)
        elif isinstance(message, MissionCurrent) and (not self.steps or self.steps[-1][0] != message.seq):
            self.steps.append((message.seq, self.clock_ms))
        elif isinstance(message, ExtendedSysState) and (not self.landed or self.landed[-1][0] != message.landed_state):
            self.landed.append((message.landed_state, self.clock_ms))
        elif isinstance(message, Heartbeat):
            armed = bool(message.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
            if self.armed and not armed and self.disarmed_ms is None:
                self.disarmed_ms = self.clock_ms
            self.armed = armed

    @property
    def down(self) -> bool:
        """Disarmed, and said to be on the ground: the landed state is sampled at its own rate, so it may come
        a second of the vehicle's clock after the heartbeat that says disarmed."""
        return self.disarmed_ms is not None and bool(self.landed) \
            and self.landed[-1][0] == mavlink.MAV_LANDED_STATE_ON_GROUND

    def item_times(self, items: list[MissionItem]) -> dict[int, float]:
        """fly_sitl.py's reach time of every item, seconds from MISSION_START accepted."""
        times = dict(self.reached)
        for item in items[1:-1]:
            if item.seq not in times:
                later = [ms for seq, ms in self.reached.items() if seq > item.seq]
                later += [ms for (seq, _), (after, ms) in zip(self.steps, self.steps[1:]) if seq <= item.seq < after]
                if later:
                    times[item.seq] = min(later)
        lift = next((k for k, (state, _) in enumerate(self.landed) if state != mavlink.MAV_LANDED_STATE_ON_GROUND), None)
        if lift is not None:
            times.setdefault(items[-1].seq, next((ms for state, ms in self.landed[lift:]
                                                  if state == mavlink.MAV_LANDED_STATE_ON_GROUND), None))
        return {seq: (ms - self.start_ms) / 1000 for seq, ms in times.items() if ms is not None}


class Ground:
    """One UDP ground station for every vehicle behind the peer."""

    def __init__(self, peer: Peer) -> None:
        self.mav, self.parser = new_mav(255, 190), new_mav(255, 190)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        # a fleet at a speed-up sends thousands of datagrams a second: room for a few seconds of them while
        # this thread waits for the CPU, so that what the vehicles said is not lost in our own socket
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RECEIVE_BUFFER_BYTES)
        self.sock.connect((HOST, peer.port))

    def send(self, message) -> None:
        pm = encode(message, self.mav)
        self.sock.send(pm.pack(self.mav))
        self.mav.seq = (self.mav.seq + 1) % 256

    def receive(self, timeout_s: float = 0.05):
        """The decoded messages of one datagram (``[(source, message)]``), [] when none came in ``timeout_s``."""
        self.sock.settimeout(max(timeout_s, 1e-4))
        try:
            data = self.sock.recv(65535)
        except (socket.timeout, ConnectionRefusedError):
            return []
        return [d for m in self.parser.parse_buffer(data) or () if m.get_type() != "BAD_DATA"
                and (d := decode(m)) is not None]

    def upload(self, system: int, items: list[MissionItem]) -> None:
        self.send(MissionCount(system, 1, len(items), 0))
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline:
            for source, m in self.receive():
                if source.system != system:
                    continue
                if isinstance(m, (MissionRequest, MissionRequestInt)):
                    self.send(MissionItemInt(system, 1, items[m.seq]))
                elif isinstance(m, MissionAck):
                    assert m.type == 0, m
                    return
        raise AssertionError(f"system {system}: no MISSION_ACK")


def fly_missions(peer: Peer, flights: list[tuple[int, list[MissionItem], float, float]],
                 rates: dict[int, float] = RATES) -> dict[int, Timed]:
    """Fly ``(system, items, armed_s, flown_s)`` on ``peer``: upload each mission, ask for ``rates``, then one
    vehicle after the other (the peer plans each flight in its pump) arm, start ``armed_s`` of vehicle time
    later and wait for the start's acknowledgement; listen until every vehicle has disarmed and said it is
    on the ground (:attr:`Timed.down`; at most 1.5 times the longest ``flown_s`` of vehicle time)."""
    ground = Ground(peer)
    timed = {system: Timed() for system, _, _, _ in flights}

    def listen(until: float, done=lambda: False) -> None:
        """What the vehicles say until ``until`` on their clock, or ``done()``."""
        while (left := until - peer.now()) > 0 and not done():
            for source, message in ground.receive(min(left / peer.speedup, 0.05)):
                if source.system in timed:
                    timed[source.system].heard(message)

    try:
        ground.send(Heartbeat(6, 8))
        for system, items, _, _ in flights:
            ground.upload(system, items)
            for msg_id, hz in rates.items():
                ground.send(CommandLong(system, 1, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0, msg_id, 1e6 / hz))
        for system, _, armed_s, _ in flights:
            ground.send(CommandLong(system, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1.0))
            listen(peer.now() + armed_s)
            ground.send(CommandLong(system, 1, mavlink.MAV_CMD_MISSION_START, 0, 0.0, 0.0))
            listen(peer.now() + 5.0 * peer.speedup, lambda: timed[system].start_ms is not None)
        longest = max(flown_s for _, _, _, flown_s in flights)
        listen(peer.now() + 1.5 * longest + 10 * peer.speedup, lambda: all(t.down for t in timed.values()))
    finally:
        ground.sock.close()
    return timed


@contextmanager
def collector_spared():
    """The objects made so far (modules, the scenario, its plan) left out of the garbage collector's passes
    while a sped-up fleet flies. The vehicles share this process with the ground station, and their clock
    runs many times as fast: a full pass over them all (50 to 200 ms on a loaded machine) would stop
    both for one to four seconds of their time, and the monitor would rightly see no position from either."""
    gc.collect()
    gc.freeze()
    try:
        yield
    finally:
        gc.unfreeze()
