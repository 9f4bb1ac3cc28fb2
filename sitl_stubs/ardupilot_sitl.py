"""The real ArduCopter (ArduPilot's SITL build) as a test vehicle, in a network namespace of its own.

ArduCopter's SITL binds ports on every address (its physics input, 5501 + 10·I, and TCP servers for
the serial ports it is not told otherwise about), so it runs in a private network namespace with
only a loopback device. This module, run as a script, is the process that bridges the two: it binds
a UDP socket on the host's 127.0.0.1, moves itself into a new network namespace (``unshare(2)``,
which needs root), binds the SITL's ground-station port there, starts ``arducopter`` as its child
(inheriting the namespace) and relays datagrams both ways until it is terminated; then it stops the
child. The host side is a plain ``udpout:127.0.0.1:PORT`` link: a ground station's first datagram
tells the relay where to send the vehicle's. Several ground stations may talk to one vehicle at
once (a mission upload and a telemetry monitor, say): every datagram of the vehicle goes to the
ground address heard last and to every other one heard within :data:`GROUND_TTL_S`, as a
MAVLink router would.

:func:`real_copter` starts one (tests, ``scripts/fly_sitl.py``) and stops it by its process id
(the relay leads a process group of its own, the SITL in it); :mod:`sitl_stubs.ardupilot_telemetry`
watches it. Standard library only: the package's
import contract (``pyproject.toml``) holds trivially, and the file runs as a script in the relay.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import select
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

__all__ = ["DEFAULT_BINARY", "BUILD_HINT", "INNER_PORT", "GROUND_TTL_S", "RealCopter", "binary",
           "namespace_problem", "real_copter"]

#: Where the ArduCopter SITL binary is looked for, unless ``ARDUPILOT_SITL`` names one: the
#: ``shared/sitl`` folder beside the project's checkout.
DEFAULT_BINARY = Path(__file__).resolve().parents[2] / "shared" / "sitl" / "arducopter"
BUILD_HINT = ("no ArduCopter SITL binary: set ARDUPILOT_SITL to one, built from ArduPilot's source with "
              "`./waf configure --board sitl && ./waf copter` (build/sitl/bin/arducopter)")
#: The vehicle's ground-station port inside its namespace (SERIAL0 as a UDP client).
INNER_PORT = 14550
#: A ground address not heard from for this long (wall seconds) stops getting the vehicle's
#: datagrams, unless it is the one heard last.
GROUND_TTL_S = 30.0
CLONE_NEWNET = 0x40000000


def binary() -> Path | None:
    """The SITL binary to fly with, or None when there is none."""
    path = Path(os.environ.get("ARDUPILOT_SITL", DEFAULT_BINARY))
    return path if path.is_file() and os.access(path, os.X_OK) else None


def namespace_problem() -> str | None:
    """Why a private network namespace cannot be made here (None when it can)."""
    if shutil.which("unshare") is None or shutil.which("ip") is None:
        return "unshare(1) or ip(8) is missing"
    probe = subprocess.run(["unshare", "-n", "true"], capture_output=True, text=True)
    return None if probe.returncode == 0 else f"cannot make a network namespace: {probe.stderr.strip()}"


@dataclass(frozen=True)
class RealCopter:
    """A running SITL: its ground-station URL, home, the relay's process id and the SITL's folder."""

    url: str
    home: tuple[float, float, float]
    pid: int
    workdir: Path


@contextlib.contextmanager
def real_copter(*, home: tuple[float, float, float], speedup: float = 1.0, sysid: int = 1,
                params: Path | None = None) -> Iterator[RealCopter]:
    """An ArduCopter SITL powered on at ``home`` (lat, lon, metres AMSL), stopped afterwards.

    ``speedup`` runs its clock that many times faster than the wall's; ``params`` is its defaults
    file (``copter.parm`` beside the binary). The SITL is stopped by the relay's process group id
    whatever happens in the ``with`` block, and its folder removed.
    """
    sitl = binary()
    assert sitl is not None, BUILD_HINT
    defaults = params or sitl.parent / "copter.parm"
    workdir = Path(tempfile.mkdtemp(prefix="arducopter-"))
    command = [sys.executable, __file__, str(sitl), str(defaults), ",".join(map(str, (*home, 0))),
               str(speedup), str(sysid)]
    relay = subprocess.Popen(command, cwd=workdir, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                             start_new_session=True, text=True)
    try:
        line = relay.stdout.readline()
        assert line.startswith("port "), f"the SITL relay did not start (exit {relay.poll()})"
        yield RealCopter(f"udpout:127.0.0.1:{int(line.split()[1])}", home, relay.pid, workdir)
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(relay.pid, signal.SIGTERM)
        try:
            relay.wait(timeout=10)
        except subprocess.TimeoutExpired:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(relay.pid, signal.SIGKILL)
            relay.wait()
        relay.stdout.close()
        shutil.rmtree(workdir, ignore_errors=True)


def _relay(sitl: str, defaults: str, home: str, speedup: str, sysid: str) -> None:
    outer = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    outer.bind(("127.0.0.1", 0))
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.unshare(CLONE_NEWNET) != 0:
        raise OSError(ctypes.get_errno(), "unshare(CLONE_NEWNET)")
    subprocess.run(["ip", "link", "set", "lo", "up"], check=True)
    inner = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    inner.bind(("127.0.0.1", INNER_PORT))
    copter = subprocess.Popen([sitl, "--model", "+", "--speedup", speedup, "--defaults", defaults, "-I0",
                               "--wipe", "--home", home, "--sysid", sysid,
                               "--serial0", f"udpclient:127.0.0.1:{INNER_PORT}"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    stop = []
    signal.signal(signal.SIGTERM, lambda *_: stop.append(True))
    print("port", outer.getsockname()[1], flush=True)
    grounds: dict[tuple[str, int], float] = {}     # ground address → when it was last heard
    last = vehicle = None
    try:
        while not stop and copter.poll() is None:
            try:
                ready, _, _ = select.select([outer, inner], [], [], 0.5)
            except InterruptedError:
                continue
            for sock in ready:
                data, source = sock.recvfrom(65535)
                if sock is outer:
                    grounds[source] = time.monotonic()
                    last = source
                    if vehicle is not None:
                        inner.sendto(data, vehicle)
                else:
                    vehicle = source
                    now = time.monotonic()
                    for ground, heard in list(grounds.items()):
                        if ground != last and now - heard > GROUND_TTL_S:
                            del grounds[ground]
                            continue
                        with contextlib.suppress(OSError):      # a ground station that went away
                            outer.sendto(data, ground)
    finally:
        copter.terminate()
        try:
            copter.wait(timeout=5)
        except subprocess.TimeoutExpired:
            copter.kill()
            copter.wait()


if __name__ == "__main__":
    _relay(*sys.argv[1:6])
