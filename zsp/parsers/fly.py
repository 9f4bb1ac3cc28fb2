"""``zsp fly``: ``zsp upload``'s options, then the watch over the flights until they land."""

from __future__ import annotations

from zsp.argtypes import non_negative_number, port, positive_number
from zsp.parsers.upload import add_upload_options

#: s the live map stays open once the last drone is done, so that an open page shows the fleet's end.
WEB_LINGER_S = 5.0


def register(subparsers) -> None:
    """Add ``zsp fly`` to the ``zsp`` parser."""
    fly = subparsers.add_parser(
        "fly", help="upload, start and watch every flight of a scenario until it lands (conformance, responses)",
        description="Upload and verify each drone's mission and start it at its departure, as zsp upload "
                    "--deconflict --start-missions does, then keep each vehicle's link: ask it for its telemetry, "
                    "check its conformance to its 4-D plan (ASTM F3548-21: its volumes, its legs' time windows, "
                    "its battery against the plan's energy), answer a flight that falls out of it as the "
                    "scenario's monitor.response says (alert, hold, return, land), and stay until every drone "
                    "has landed and disarmed (or --until). Prints each state change, then a conformance table; "
                    "writes a tlog per vehicle, conformance.json and planned-vs-flown.png (each leg's exit window "
                    "against when it was left). Without --deconflict each drone flies its "
                    "first route at its requested departure. Exit 1 if any drone failed or fell out of conformance.",
        epilog="Example: zsp fly simulation-2 --deconflict --start 2026-12-16T17:00:00Z --out flown/")
    add_upload_options(fly)
    fly.add_argument("--until", type=positive_number, default=None, metavar="S",
                     help="stop watching S seconds after the plan's time 0 (default: when every drone has landed "
                          "and disarmed)")
    fly.add_argument("--out", default=".", metavar="DIR",
                     help="where the tlogs (DRONE.tlog), conformance.json and planned-vs-flown.png go (default: the "
                          "current directory)")
    fly.add_argument("--web", type=port, default=None, metavar="PORT",
                     help="show the fleet on a live map at http://127.0.0.1:PORT/ while it flies (0: a free port, "
                          "printed; loopback only): airways, reservations, positions, trails, conformance, a table")
    fly.add_argument("--web-linger", type=non_negative_number, default=WEB_LINGER_S, metavar="S",
                     help=f"with --web: keep the map open S seconds after the last drone is done, its final state "
                          f"shown (default {WEB_LINGER_S:g})")
