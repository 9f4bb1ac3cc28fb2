"""Many simulated autopilots in one process: each on its own port, or several behind one port.

A :class:`Fleet` starts and stops its :class:`~sitl_stubs.peer.Peer` s together
and finds a vehicle by system id. Each peer of a fleet gets its own fault-script
seed (``seed + index``), so the drones of one run do not all fail alike, and
every run of the same fleet repeats.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

from missions.items import MissionItem, MissionType
from sitl_stubs.errors import PeerError, SimInputError
from sitl_stubs.faults import NO_FAULTS, FaultScript
from sitl_stubs.peer import Peer


class Fleet:
    """Peers started and stopped together; use ``with`` or ``start``/``stop``."""

    def __init__(self, peers: list[Peer]) -> None:
        self.peers = tuple(peers)
        ids = [i for p in self.peers for i in p.system_ids]
        if len(set(ids)) != len(ids):
            raise SimInputError(f"fleet: system ids {ids} are not distinct")

    @classmethod
    def separate_ports(cls, count: int, flavour: Any = "px4", *, base_port: int = 0, first_system_id: int = 1,
                       faults: FaultScript = NO_FAULTS, **peer_options: Any) -> "Fleet":
        """``count`` peers, system ids from ``first_system_id``, ports ``base_port + i`` (0: free ports)."""
        _check_count(count, first_system_id)
        if base_port and base_port + count - 1 > 65535:
            raise SimInputError(f"base port: {base_port} + {count} peers runs past port 65535")
        return cls([Peer(flavour, system_id=first_system_id + i, port=base_port + i if base_port else 0,
                         faults=replace(faults, seed=faults.seed + i), **peer_options) for i in range(count)])

    @classmethod
    def shared_port(cls, count: int, flavour: Any = "px4", *, port: int = 0, first_system_id: int = 1,
                    **peer_options: Any) -> "Fleet":
        """One peer on one port with ``count`` system ids behind it."""
        _check_count(count, first_system_id)
        return cls([Peer(flavour, system_id=tuple(range(first_system_id, first_system_id + count)), port=port,
                         **peer_options)])

    @property
    def system_ids(self) -> tuple[int, ...]:
        return tuple(i for p in self.peers for i in p.system_ids)

    def peer_for(self, system_id: int) -> Peer:
        for peer in self.peers:
            if system_id in peer.system_ids:
                return peer
        raise PeerError(f"fleet: no system {system_id} (has {self.system_ids})")

    def stored(self, system_id: int, mission_type: MissionType = MissionType.MISSION) -> tuple[MissionItem, ...]:
        """The plan one vehicle of the fleet holds."""
        return self.peer_for(system_id).stored(mission_type, system_id=system_id)

    def start(self) -> "Fleet":
        started = []
        try:
            for peer in self.peers:
                started.append(peer.start())
        except BaseException:
            for peer in started:
                peer.stop()
            raise
        return self

    def stop(self) -> None:
        errors = []
        for peer in self.peers:
            try:
                peer.stop()
            except PeerError as exc:
                errors.append(exc)
        if errors:
            raise errors[0]

    def __enter__(self) -> "Fleet":
        return self.start()

    def __exit__(self, *exc_info: object) -> None:
        self.stop()


def _check_count(count: int, first_system_id: int) -> None:
    if isinstance(count, bool) or not isinstance(count, int) or count < 1:
        raise SimInputError(f"count: {count!r} is not a positive number of vehicles")
    if not (isinstance(first_system_id, int) and 1 <= first_system_id and first_system_id + count - 1 <= 255):
        raise SimInputError(f"system ids: {first_system_id}..{first_system_id + count - 1} do not fit in 1..255")
