"""``zsp export``: the scenario, the file format, the route, the folder and the fence's altitude margin."""

from __future__ import annotations

from pathlib import Path

from zsp.argtypes import add_drone_option, bounded, route_spec
from zsp.options import MISSION_FORMATS, PLAN_FORMATS


def register(subparsers) -> None:
    """Add ``zsp export`` to the ``zsp`` parser."""
    parser = subparsers.add_parser(
        "export",
        help="write each drone's mission as a QGC .plan, QGC WPL 110 or GeoJSON file",
        description="Plan a scenario and write one mission file per drone: takeoff, cruise speed, a "
                    "waypoint per airway node and kept shape point at its layer's altitude, vertical "
                    "layer changes, land or RTL, and the airway corridor as an inclusion geofence. "
                    "Files are written as one set (aside, then moved into place; a manifest removes what an earlier run of the "
                    "same scenario and format wrote and this one does not). WPL fences go to <id>.fence.waypoints. "
                    "Exit 1 when some drone has no such route.",
        epilog="Example: zsp export simulation-2 --format plan --route pareto --out zsp-out",
    )
    parser.add_argument("scenario", help="a scenario JSON file or the name of a bundled scenario")
    parser.add_argument("--format", choices=(*MISSION_FORMATS, *PLAN_FORMATS), default="plan",
                        help="file format (default: plan); intents and bluesky are the fleet's 4-D plan")
    parser.add_argument("--deconflict", action="store_true",
                        help="export the deconflicted plan: each drone's given route and departure time")
    parser.add_argument("--start", default=None, metavar="RFC3339",
                        help="the UTC time departure 0 means (default: the scenario's deconfliction.start_time)")
    parser.add_argument("--route", type=route_spec, default=None, metavar="dijkstra|pareto[:k]|crisp",
                        help="which planned route becomes the mission (default: dijkstra; pareto is pareto:1); "
                             "not with --deconflict, intents or bluesky: those export the route each drone was placed on")
    parser.add_argument("--out", type=Path, default=Path("zsp-out"), metavar="DIR",
                        help="directory for the files, created if needed (default: zsp-out)")
    parser.add_argument("--end", choices=("land", "rtl"), default=None,
                        help="end with NAV_LAND at the destination or RETURN_TO_LAUNCH (default: the scenario's)")
    parser.add_argument("--fence-altitude-margin", type=bounded(_fence_altitude_margin), default=None, metavar="M",
                        help="also bound the fence in altitude: lowest layer - M to highest layer + M metres")
    parser.add_argument("--verbose", action="store_true",
                        help="print each drone's mission warnings (default: one line per kind of warning)")
    add_drone_option(parser)


def _fence_altitude_margin():
    from missions.settings import FENCE_ALTITUDE_MARGIN

    return FENCE_ALTITUDE_MARGIN
