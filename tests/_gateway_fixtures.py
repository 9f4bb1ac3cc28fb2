"""Helpers for the gateway tests: missions of any size and flavour, where a scenario's vehicles stand, and
a MAVSDK autopilot.

``mavsdk_autopilot()`` runs MAVSDK's own ``MissionRawServer`` (libmavsdk, an
autopilot side written by others) on a free UDP port of 127.0.0.1.
"""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import sys
import time
from dataclasses import dataclass, field

from missions.items import Command, Flavour, Frame, Home, Mission, MissionItem, MissionType

HOME = Home(21.8818, -102.2916, 1880.0)


def takeoffs(spec) -> dict[int, Home]:
    """Where ``zsp upload`` expects each vehicle of scenario ``spec`` (a file, bundled name or document) to
    stand: its drone's takeoff point, by system id (the ``home`` a ``Peer`` takes)."""
    from zsp.scenario import load_scenario

    scenario = load_scenario(spec)
    return {scenario.vehicle(d).system_id: scenario.takeoff(d) for d in scenario.drones
            if scenario.vehicle(d).system_id is not None}


def start_zsp_sim(*args: str) -> subprocess.Popen:
    """``zsp sim *args`` in its own process, returned once it says "Ctrl-C to stop.".

    Its Ctrl-C (SIGINT) is live even when this process ignores SIGINT, as a job started in the
    background does (Python then installs no KeyboardInterrupt handler): the tests stop it with it.
    """
    proc = subprocess.Popen([sys.executable, "-m", "zsp.cli", "sim", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env={**os.environ, "COLUMNS": "200"},
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        assert line, f"zsp sim exited early: {proc.stderr.read()}"
        if "Ctrl-C to stop." in line:
            return proc
    proc.kill()
    raise AssertionError("zsp sim did not start")


def waypoints(n: int, *, start: int = 0, mission_type: int = MissionType.MISSION) -> list[MissionItem]:
    """``n`` waypoints on a small zig-zag north of HOME (seq numbers are set later)."""
    command = {MissionType.MISSION: Command.NAV_WAYPOINT, MissionType.RALLY: Command.NAV_RALLY_POINT,
               MissionType.FENCE: Command.NAV_FENCE_POLYGON_VERTEX_INCLUSION}[MissionType(mission_type)]
    return [MissionItem(seq=i, frame=Frame.GLOBAL_RELATIVE_ALT_INT, command=command,
                        param1=float(n) if mission_type == MissionType.FENCE else 0.0,
                        param2=2.5 if mission_type == MissionType.MISSION else 0.0,
                        x=218_818_000 + (start + i) * 450, y=-1_022_916_000 + ((start + i) % 2) * 300,
                        z=30.1 + i % 7, mission_type=mission_type) for i in range(n)]


def mission(flavour: Flavour | str = Flavour.PX4, n: int = 20, *, fence: int = 0, rally: int = 0) -> Mission:
    """A mission of ``n`` real items (a takeoff then waypoints), plus an optional fence and rally."""
    flavour = Flavour(flavour)
    takeoff = MissionItem(0, Frame.GLOBAL_RELATIVE_ALT_INT, Command.NAV_TAKEOFF, x=218_818_000,
                          y=-1_022_916_000, z=30.0)
    return Mission.assemble([takeoff, *waypoints(n - 1, start=1)], home=HOME, flavour=flavour,
                            fence=tuple(waypoints(fence, mission_type=MissionType.FENCE)),
                            rally=tuple(waypoints(rally, mission_type=MissionType.RALLY)))


def free_udp_port() -> int:
    with contextlib.closing(socket.socket(socket.AF_INET, socket.SOCK_DGRAM)) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@dataclass
class MavsdkAutopilot:
    """MAVSDK acting as the vehicle (``MissionRawServer``) on ``udpin://127.0.0.1:port``."""

    port: int
    incoming: list = field(default_factory=list)

    @property
    def url(self) -> str:
        return f"udpout:127.0.0.1:{self.port}"


@contextlib.contextmanager
def mavsdk_autopilot(connect_to: int | None = None):
    """MAVSDK's autopilot side: listening on a free port, or sending to ``connect_to``."""
    from mavsdk import ComponentType, Configuration, Mavsdk
    from mavsdk.plugins.mission_raw_server.mission_raw_server import MissionRawServer

    port = free_udp_port() if connect_to is None else connect_to
    config = Configuration.create_with_component_type(ComponentType.AUTOPILOT)
    system = Mavsdk(config)
    try:
        url = f"udpin://127.0.0.1:{port}" if connect_to is None else f"udpout://127.0.0.1:{port}"
        result = system.add_any_connection(url)
        assert int(result) == 0, f"MAVSDK could not open {url}: {result!r}"
        server = MissionRawServer(system.server_component())
        autopilot = MavsdkAutopilot(port)
        server.subscribe_incoming_mission(lambda res, plan, _: autopilot.incoming.append((res, plan)))
        yield autopilot
    finally:
        system.destroy()
        config.destroy()


def keep_busy(port: int, system: int = 1, count: int = 5, sender: int = 254) -> None:
    """Start an upload to the vehicle on ``127.0.0.1:port`` from another ground station (system
    ``sender``) and never send an item: the vehicle stays busy until its own transfer timeout."""
    from gateway.dialect import new_mav
    from gateway.messages import MissionCount, encode

    mav = new_mav(sender, 190)
    data = bytes(encode(MissionCount(system, 1, count, MissionType.MISSION), mav).pack(mav))
    with contextlib.closing(socket.socket(socket.AF_INET, socket.SOCK_DGRAM)) as s:
        s.sendto(data, ("127.0.0.1", port))
