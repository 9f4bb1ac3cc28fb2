"""``zsp params``: a vehicle's connection, the parameters to read or set, the protocol's timing."""

from __future__ import annotations

from gateway.options import PARAM_REPLY_S, PARAM_RETRIES, PARAM_STALL_S
from zsp.argtypes import param_name, param_setting, positive_number, retry_count
from zsp.parsers._link import add_discovery_option, add_vehicle_options


def register(subparsers) -> None:
    """Add ``zsp params`` to the ``zsp`` parser."""
    params = subparsers.add_parser(
        "params", help="read and set a vehicle's parameters",
        description="Read every parameter of a vehicle, or the ones named; --set NAME=VALUE sets a parameter "
                    "(its type read from the vehicle first) and reads it back. Each value is checked first "
                    "against the range or values the firmware documents (ArduCopter's and PX4's, from their "
                    "source): outside them nothing is sent (exit 2) unless --force; a parameter documented "
                    "without a range is sent with a warning. Values travel as the autopilot encodes them "
                    "(ArduPilot: C cast, PX4 and others: byte-wise). Exit 1 if any of it failed.",
        epilog="Example: zsp params udpout:127.0.0.1:14560 FENCE_ENABLE --set FENCE_ALT_MAX=120")
    params.add_argument("url", help="the vehicle's connection")
    params.add_argument("names", nargs="*", type=param_name, metavar="NAME", help="parameters to read")
    params.add_argument("--set", dest="settings", action="append", default=[], type=param_setting,
                        metavar="NAME=VALUE", help="set a parameter and read it back (repeatable)")
    params.add_argument("--force", action="store_true",
                        help="send a --set value outside the firmware's documented range or values (with a warning)")
    add_vehicle_options(params, with_system=True)
    params.add_argument("--reply-timeout", type=positive_number, default=PARAM_REPLY_S, metavar="S",
                        help=f"seconds to wait for the answer to a request (default: {PARAM_REPLY_S})")
    params.add_argument("--stall-timeout", type=positive_number, default=PARAM_STALL_S, metavar="S",
                        help=f"seconds of silence that end the list stream (default: {PARAM_STALL_S})")
    params.add_argument("--retries", type=retry_count, default=PARAM_RETRIES, metavar="N",
                        help=f"retries per request and per missing parameter (default: {PARAM_RETRIES})")
    add_discovery_option(params)
