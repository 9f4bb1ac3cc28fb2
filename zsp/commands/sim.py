"""``zsp sim``: run simulated autopilots in the foreground until Ctrl-C.

Point QGroundControl (a UDP link with the peer as target host), MAVProxy
(``--master=udpout:127.0.0.1:PORT``), MAVSDK (``udpout://127.0.0.1:PORT``) or
your own code at them; every option of the fault script is a flag. Each flavour
behaves as its firmware does (``sitl_stubs.behaviours``: download normalisation,
refusal while booting, ArduPilot's non-atomic upload and 8 s cancel, PX4's atomic
swap, capacities); faults are opt-in.
"""

from __future__ import annotations

import argparse
import signal
import threading
import time

from rich.table import Table

from missions.items import Home, MissionType
from sitl_stubs.faults import FaultScript, LinkFaults
from sitl_stubs.fleet import Fleet
from sitl_stubs.vehicle import Ending, Operation
from zsp import console
from zsp.errors import AppInputError
from zsp.scenario import load_scenario


def fault_script(args: argparse.Namespace) -> FaultScript:
    """The fault script the flags describe."""
    def link(loss: float | None) -> LinkFaults:
        return LinkFaults(loss=loss if loss is not None else (args.loss or 0.0), duplicate=args.duplicate,
                          reorder_window=args.reorder, latency_s=args.latency_ms / 1000.0,
                          jitter_s=args.jitter_ms / 1000.0)
    return FaultScript(seed=args.seed, inbound=link(args.loss_in), outbound=link(args.loss_out),
                       drops=tuple(args.drop), nack_item=args.nack_item, crash_after_item=args.crash_after_item,
                       crash_for_s=args.crash_for, come_back_empty=args.come_back_empty, no_fix_s=args.no_fix)


def homes(args: argparse.Namespace) -> Home | dict[int, Home] | None:
    """Where the vehicles stand: ``--home`` for all, or with ``--scenario`` each at the takeoff point of the
    drone with its system id (every vehicle needs one)."""
    if args.scenario is None:
        return args.home
    if args.home is not None:
        raise AppInputError("--home and --scenario: give one (--scenario stands each vehicle at its drone's takeoff)")
    scenario = load_scenario(args.scenario)
    takeoffs = {scenario.vehicle(d).system_id: scenario.takeoff(d) for d in scenario.drones}
    wanted = range(args.first_system_id, args.first_system_id + args.count)
    missing = [i for i in wanted if i not in takeoffs]
    if missing:
        raise AppInputError(f"--scenario {args.scenario}: no drone has system id {missing[0]} (vehicles "
                            f"{wanted.start}..{wanted.stop - 1}); give --count and --first-system-id of its drones")
    return {i: takeoffs[i] for i in wanted}


def build_fleet(args: argparse.Namespace) -> Fleet:
    options = dict(transport=args.transport, home=homes(args), signing_key=args.signing_key,
                   faults=fault_script(args), cold_start=not args.booted)
    if args.shared_port:
        return Fleet.shared_port(args.count, args.flavour, port=args.base_port,
                                 first_system_id=args.first_system_id, **options)
    return Fleet.separate_ports(args.count, args.flavour, base_port=args.base_port,
                                first_system_id=args.first_system_id, **options)


def run(args: argparse.Namespace) -> int:
    fleet = build_fleet(args)
    out = console.stdout()
    stop = threading.Event()
    previous = signal.signal(signal.SIGTERM, lambda *_: stop.set())
    try:
        with fleet:
            console.print_table(_endpoints(fleet, args), out)
            out.print("Ctrl-C to stop.", highlight=False)
            deadline = None if args.duration is None else time.monotonic() + args.duration
            try:
                while not stop.wait(0.2):
                    if deadline is not None and time.monotonic() >= deadline:
                        break
            except KeyboardInterrupt:
                pass
        out.print(_summary(fleet), highlight=False, soft_wrap=True)
    finally:
        signal.signal(signal.SIGTERM, previous)
    return console.EXIT_OK


def _endpoints(fleet: Fleet, args: argparse.Namespace) -> Table:
    table = Table(title=f"zsp sim: {args.count} × {args.flavour}", title_justify="left")
    for column in ("system", "port", "pymavlink / MAVProxy", "MAVSDK", "home"):
        table.add_column(column, no_wrap=True)
    for peer in fleet.peers:
        for system_id in peer.system_ids:
            home = peer.vehicle(system_id).home
            table.add_row(str(system_id), str(peer.port), peer.url, peer.mavsdk_url, f"{home.lat:.7f}, {home.lon:.7f}")
    return table


def _summary(fleet: Fleet) -> str:
    lines = []
    for peer in fleet.peers:
        for system_id in peer.system_ids:
            accepted = sum(r.ending is Ending.ACCEPTED and r.operation is Operation.UPLOAD
                           for r in peer.history(system_id))
            sizes = "/".join(str(len(peer.stored(t, system_id=system_id)))
                             for t in (MissionType.MISSION, MissionType.FENCE, MissionType.RALLY))
            lines.append(f"system {system_id}: {accepted} uploads accepted, mission/fence/rally items {sizes}, "
                         f"{peer.stats.refused} refused unsigned or badly signed")
    return "\n".join(lines)


# --- argument types: each names the bad value (argparse turns them into one line and exit 2) ---------------
