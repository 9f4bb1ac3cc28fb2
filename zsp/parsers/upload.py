"""``zsp upload``: the scenario, each drone's link, the route, fence, home check, deconflicted start and
recovery."""

from __future__ import annotations

import argparse

from gateway.options import HOME_OFFSET_M, HOME_WAIT_S, UPLOAD_RESTARTS
from zsp.argtypes import positive_number, route_spec, value_type
from zsp.parsers._link import add_link_options

#: The upload engines ``--backend`` offers.
BACKENDS = ("native", "mavsdk")

_restarts = value_type(int, "a number of restarts in 0..100", lambda v: 0 <= v <= 100)


def register(subparsers) -> None:
    """Add ``zsp upload`` to the ``zsp`` parser."""
    upload = subparsers.add_parser(
        "upload", help="send every drone of a scenario its mission over MAVLink, concurrently",
        description="Plan a scenario and upload each drone's mission (plus its corridor fence) to the drone, "
                    "all drones at once, then verify each by downloading it again. Each drone is found by "
                    "its HEARTBEAT, whose autopilot decides the mission flavour. Exit 1 if any drone failed.",
        epilog="Example: zsp upload simulation-2 --route pareto:1 --link d1=udpout:127.0.0.1:14550")
    add_upload_options(upload)
    upload.add_argument("--start-missions", action="store_true",
                        help="with --deconflict: also start each mission at its departure (arm and MISSION_START) "
                             "and wait for the last one to leave")
    upload.add_argument("--backend", choices=BACKENDS, default="native",
                        help="native (this package's transfer core) or mavsdk (MAVSDK's mission_raw)")


def add_upload_options(parser: argparse.ArgumentParser) -> None:
    """The options ``zsp upload`` and ``zsp fly`` share: the scenario, the drones and their links, the route,
    the fence, the home check, the deconflicted plan and its start, recovery, and the link's own."""
    parser.add_argument("scenario", help="a scenario JSON file or the name of a bundled scenario")
    parser.add_argument("--route", type=route_spec, default="dijkstra", metavar="dijkstra|pareto[:k]|crisp",
                        help="which planned route each drone flies (default: dijkstra); with --deconflict, the route it "
                             "was placed on")
    parser.add_argument("--link", action="append", default=[], type=_link_arg, metavar="DRONE=URL",
                        help="a drone's connection (udpin:/udpout:/tcp:HOST:PORT or a serial device); "
                             "repeatable; default: the drone's link in the scenario")
    parser.add_argument("--drone", action="append", default=None, metavar="ID",
                        help="upload only these drones (repeatable; default: every drone)")
    parser.add_argument("--end", choices=("land", "rtl"), default=None,
                        help="end with NAV_LAND or RETURN_TO_LAUNCH (default: the scenario's)")
    parser.add_argument("--no-verify", dest="verify", action="store_false",
                        help="skip the read-back and field comparison after upload")
    parser.add_argument("--fence-altitude-margin", type=positive_number, default=None, metavar="M",
                        help="also bound the fence in altitude, lowest layer - M to highest layer + M metres "
                             "(sent as the autopilot's altitude-fence parameters)")
    parser.add_argument("--no-fence-params", dest="fence_params", action="store_false",
                        help="do not switch the uploaded fence on through the autopilot's fence parameters "
                             "(FENCE_ENABLE, GF_ACTION, ... and the altitude limits)")
    parser.add_argument("--allow-home-offset", type=positive_number, default=None, metavar="M",
                        help="upload to a vehicle standing up to M metres from its mission's takeoff point "
                             f"(default: {HOME_OFFSET_M:g} m, or half the corridor half-width when less); one "
                             f"further away, or with no home (no GPS fix) within {HOME_WAIT_S:g} s, is refused "
                             "and nothing is uploaded to it")
    parser.add_argument("--deconflict", action="store_true",
                        help="upload the deconflicted plan: each drone's given route, its mission waiting for its "
                             "departure (ArduPilot: NAV_DELAY; PX4: started by --start-missions)")
    parser.add_argument("--start", default=None, metavar="RFC3339",
                        help="with --deconflict: the UTC time departure 0 means (default: deconfliction.start_time)")
    parser.add_argument("--keep-partial", action="store_true",
                        help="when an upload fails part way on an autopilot that writes items as they arrive "
                             "(ArduPilot), leave it with what it accepted instead of restoring its previous mission")
    parser.add_argument("--restarts", type=_restarts, default=UPLOAD_RESTARTS, metavar="N",
                        help="uploads started again for a vehicle that restarted mid-upload "
                             f"(default: {UPLOAD_RESTARTS})")
    add_link_options(parser, with_system=False)


def _link_arg(text: str) -> tuple[str, str]:
    """``DRONE=URL``: one drone's connection."""
    drone, sep, url = text.partition("=")
    if not sep or not drone or not url:
        raise argparse.ArgumentTypeError(f"expected DRONE=URL, got {text!r}")
    return drone, url
