"""MAVLink telemetry logs, one per vehicle: what the ground station heard from it and sent to it.

The format is pymavlink's ``.tlog`` (``mavutil.mavlogfile``, what MAVProxy and QGroundControl write):
every MAVLink frame preceded by its time, 8 bytes big-endian, microseconds since the Unix epoch.
:class:`Tlogs` is a :attr:`gateway.link.Link.tap`: it splits what a link reads and sends into frames
(MAVLink 2: 12 bytes around the payload, 13 more when signed; MAVLink 1: 8) and files each under the
vehicle it came from, or, sent by us, the vehicle it is addressed to (every vehicle's for a broadcast).
"""

from __future__ import annotations

import struct
import time
from pathlib import Path
from typing import BinaryIO, Callable, Mapping

from gateway import dialect

__all__ = ["Tlogs", "frames"]

_STAMP = struct.Struct(">Q")
_V1, _V2 = 0xFE, 0xFD


def frames(data: bytes) -> list[bytes]:
    """The whole MAVLink frames in ``data``, in order (a truncated tail or stray bytes are dropped)."""
    out, k = [], 0
    while k + 2 <= len(data):
        magic = data[k]
        if magic == _V2 and k + 3 <= len(data):
            size = 12 + data[k + 1] + (13 if data[k + 2] & 1 else 0)
        elif magic == _V1:
            size = 8 + data[k + 1]
        else:
            k += 1
            continue
        if k + size > len(data):
            break
        out.append(bytes(data[k:k + size]))
        k += size
    return out


class Tlogs:
    """The tlogs of the vehicles ``names`` (system id → file stem) in ``directory``; ``own`` is our system id."""

    def __init__(self, directory: str | Path, names: Mapping[int, str], *, own: int = 255,
                 clock: Callable[[], float] = time.time) -> None:
        self.directory, self.names, self.own, self.clock = Path(directory), dict(names), own, clock
        self.paths = {system: self.directory / f"{name}.tlog" for system, name in self.names.items()}
        self._files: dict[int, BinaryIO] = {}
        self._parser = dialect.new_mav(own, 0)

    def __call__(self, data: bytes) -> None:
        stamp = _STAMP.pack(int(self.clock() * 1e6))
        for frame in frames(data):
            source = frame[5] if frame[0] == _V2 else frame[3]
            for system in self._systems(source, frame):
                self._file(system).write(stamp + frame)

    def _systems(self, source: int, frame: bytes) -> list[int]:
        if source != self.own:
            return [source] if source in self.names else []
        messages = self._parser.parse_buffer(bytearray(frame)) or []
        target = getattr(messages[0], "target_system", 0) if messages else 0
        return list(self.names) if target == 0 else [target] if target in self.names else []

    def _file(self, system: int) -> BinaryIO:
        f = self._files.get(system)
        if f is None:
            self.directory.mkdir(parents=True, exist_ok=True)
            f = self._files[system] = open(self.paths[system], "wb")
        return f

    def close(self) -> None:
        for f in self._files.values():
            f.close()
        self._files.clear()
