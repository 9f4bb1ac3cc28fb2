"""``zsp sim``: how many simulated vehicles, how they behave, where they listen, the fault script."""

from __future__ import annotations

import argparse

from sitl_stubs.options import FLAVOURS, TRANSPORTS
from zsp.argtypes import non_negative_int, non_negative_number, port, positive_int, probability, speedup, value_type
from zsp.argtypes import system_id as system_id_type

#: The first vehicle's port unless told otherwise.
DEFAULT_BASE_PORT = 14560


def register(subparsers) -> None:
    """Add ``zsp sim`` to the ``zsp`` parser."""
    parser = subparsers.add_parser(
        "sim",
        help="run simulated ArduPilot/PX4 mission services on loopback ports until Ctrl-C",
        description="Run N scripted autopilots (MAVLink 2, heartbeat, mission/fence/rally service) on "
                    "127.0.0.1, each on its own port (base-port, base-port+1, ...) or all behind one port "
                    "with --shared-port, optionally with a seeded fault script. Runs until Ctrl-C.",
        epilog="Example: zsp sim --count 3 --flavor ardupilot --base-port 14560 --loss 0.05 --seed 1",
    )
    parser.add_argument("--count", type=positive_int, default=1, metavar="N", help="vehicles (default: 1)")
    parser.add_argument("--flavor", "--flavour", dest="flavour", choices=FLAVOURS, default="px4",
                        help="autopilot behaviour (default: px4)")
    parser.add_argument("--base-port", type=port, default=DEFAULT_BASE_PORT, metavar="P",
                        help=f"port of the first vehicle; 0 picks free ports (default: {DEFAULT_BASE_PORT})")
    parser.add_argument("--transport", choices=TRANSPORTS, default="udp", help="socket type (default: udp)")
    parser.add_argument("--shared-port", action="store_true", help="serve every system id on the base port")
    parser.add_argument("--first-system-id", type=system_id_type, default=1, metavar="ID",
                        help="system id of the first vehicle (default: 1)")
    parser.add_argument("--home", type=_home, metavar="LAT,LON[,ALT]", help="home position (default: 0,0,0)")
    parser.add_argument("--scenario", metavar="S",
                        help="stand each vehicle at the takeoff point of the scenario's drone with its system id "
                             "(a scenario file or bundled name), where zsp upload expects it; instead of --home")
    parser.add_argument("--signing-key", type=_key, metavar="HEX",
                        help="MAVLink 2 signing key, 64 hex digits: unsigned mission traffic is refused")
    parser.add_argument("--booted", action="store_true",
                        help="start as vehicles that booted long ago (default: just powered on, so an "
                             "ArduPilot refuses uploads for its first seconds, as its firmware does)")
    parser.add_argument("--duration", type=non_negative_number, metavar="S", help="stop after S seconds instead of Ctrl-C")
    parser.add_argument("--speedup", type=speedup, default=1.0, metavar="X",
                        help="run the vehicles' clocks X times as fast, their flights and timeouts too, as "
                             "ArduPilot SITL's --speedup (default: 1)")
    faults = parser.add_argument_group("fault script (seeded: the same seed repeats the same run)")
    faults.add_argument("--seed", type=non_negative_int, default=0, help="fault script seed (default: 0)")
    faults.add_argument("--loss", type=probability, metavar="X", help="loss probability, both directions")
    faults.add_argument("--loss-in", type=probability, metavar="X", help="loss probability ground → vehicle")
    faults.add_argument("--loss-out", type=probability, metavar="X", help="loss probability vehicle → ground")
    faults.add_argument("--duplicate", type=probability, default=0.0, metavar="X",
                        help="duplication probability, both directions")
    faults.add_argument("--reorder", type=non_negative_int, default=0, metavar="W",
                        help="shuffle messages in windows of W, both directions")
    faults.add_argument("--latency-ms", type=non_negative_number, default=0.0, metavar="MS",
                        help="one-way latency, both directions")
    faults.add_argument("--jitter-ms", type=non_negative_number, default=0.0, metavar="MS",
                        help="extra random latency up to MS, both directions")
    faults.add_argument("--drop", type=_drop, action="append", default=[], metavar="NAME[:N]",
                        help="drop the first N (default 1) outgoing messages of a type, e.g. MISSION_ACK:2")
    faults.add_argument("--nack-item", type=_nack, metavar="K:CODE",
                        help="answer upload item K with MISSION_ACK(CODE), a MAV_MISSION_RESULT name or number")
    faults.add_argument("--crash-after-item", type=non_negative_int, metavar="K",
                        help="go silent when upload item K arrives")
    faults.add_argument("--crash-for", type=non_negative_number, metavar="S", help="come back after S seconds")
    faults.add_argument("--come-back-empty", action="store_true", help="lose every stored plan in the crash")
    faults.add_argument("--no-fix", type=non_negative_number, default=0.0, metavar="S",
                        help="no GPS fix, so no home, for the first S seconds (zsp upload waits for a home, then "
                             "refuses the vehicle)")


_number = value_type(float, "a number")
_result_code = value_type(int, "a MAV_MISSION_RESULT name or number")


def _home(text: str):
    """``LAT,LON[,ALT]``: a home position."""
    from missions.items import Home

    parts = [_number(p) for p in text.split(",")]
    if len(parts) not in (2, 3):
        raise argparse.ArgumentTypeError(f"{text!r} is not LAT,LON or LAT,LON,ALT")
    try:
        return Home(*parts)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _key(text: str) -> bytes:
    """A MAVLink 2 signing key: 64 hex digits."""
    try:
        key = bytes.fromhex(text)
    except ValueError:
        key = b""
    if len(key) != 32:
        raise argparse.ArgumentTypeError("the signing key is not 64 hex digits")
    return key


def _drop(text: str):
    """``NAME[:N]``: drop the first N outgoing messages of a MAVLink type."""
    from gateway.dialect import mavlink
    from sitl_stubs.errors import SimInputError
    from sitl_stubs.faults import DropRule

    name, _, count = text.partition(":")
    known = {cls.msgname for cls in mavlink.mavlink_map.values()}
    if name.upper() not in known:
        raise argparse.ArgumentTypeError(f"{name!r} is not a MAVLink message name (e.g. MISSION_ACK, MISSION_REQUEST_INT)")
    name = name.upper()
    try:
        return DropRule(name, count=positive_int(count) if count else 1)
    except SimInputError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _nack(text: str) -> tuple[int, int]:
    """``K:CODE``: answer upload item K with MISSION_ACK(CODE)."""
    from gateway.messages import MissionResult

    item, sep, code = text.partition(":")
    if not sep:
        raise argparse.ArgumentTypeError(f"{text!r} is not K:CODE")
    code = code.upper().removeprefix("MAV_MISSION_") if code.upper().startswith("MAV_MISSION_") else code
    if code.upper() in MissionResult.__members__:
        value = MissionResult[code.upper()]
    else:
        value = _result_code(code)
    if not 1 <= value <= 255:
        raise argparse.ArgumentTypeError(f"{code!r} is not an error code (1..255)")
    return non_negative_int(item), int(value)
