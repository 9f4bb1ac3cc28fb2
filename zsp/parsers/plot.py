"""``zsp plot``: the scenario, the folder for the pictures, the route drawn, deconfliction."""

from __future__ import annotations


from zsp.argtypes import add_drone_option, route_spec


def register(subparsers) -> None:
    """Add ``zsp plot`` to the ``zsp`` parser."""
    parser = subparsers.add_parser(
        "plot",
        help="draw the airway map, uncertainty and altitude profiles as PNG",
        description="Plan a scenario and draw its pictures: the airway map (streets, layers, connectors, "
                    "closures, every drone's route and its non-dominated alternatives dashed), the "
                    "membership functions of the non-dominated routes with their possibility degrees, "
                    "and an altitude profile per route.",
        epilog="Example: zsp plot simulation-2 --out zsp-out/pictures",
    )
    parser.add_argument("scenario", metavar="SCENARIO",
                        help="a bundled scenario name (see `zsp scenarios`) or a scenario JSON file")
    parser.add_argument("--out", metavar="DIR", default="zsp-out/pictures",
                        help="directory for the PNG files (default: %(default)s)")
    parser.add_argument("--route", type=route_spec, default="dijkstra", metavar="SPEC",
                        help="the route drawn as chosen: dijkstra, pareto, pareto:K or crisp "
                             "(default: %(default)s); the other non-dominated routes are dashed")
    add_drone_option(parser)
    parser.add_argument("--deconflict", action="store_true",
                        help="draw the deconflicted plan instead: a time-space diagram per busy street and "
                             "the delay distribution")
