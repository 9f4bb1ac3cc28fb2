"""``zsp demand``: the scenario, how many flights over which window, and the file to write."""

from __future__ import annotations

from pathlib import Path

from zsp.argtypes import non_negative_int, non_negative_number, positive_int, positive_number
from zsp.options import DEMAND_MIN_DISTANCE_M


def register(subparsers) -> None:
    """Add ``zsp demand`` to the ``zsp`` parser."""
    parser = subparsers.add_parser(
        "demand", help="write a scenario with N random flights (Poisson departures) for deconfliction",
        description="Keep a scenario's airspace and give it N random flights: far-apart origins and destinations "
                    "joined by a path, Poisson departures over the window, priority classes, each with a departure "
                    "window [requested, requested + max delay].",
        epilog="Example: zsp demand city --flights 200 --window 10 --seed 1 --out city-200.json")
    parser.add_argument("scenario", help="a scenario JSON file or the name of a bundled scenario")
    parser.add_argument("--flights", type=positive_int, required=True, metavar="N")
    parser.add_argument("--window", type=positive_number, required=True, metavar="MINUTES")
    parser.add_argument("--seed", type=non_negative_int, default=0)
    parser.add_argument("--min-distance", type=non_negative_number, default=DEMAND_MIN_DISTANCE_M, metavar="M",
                        help=f"least distance between origin and destination (default: {DEMAND_MIN_DISTANCE_M:g} m)")
    parser.add_argument("--max-delay", type=non_negative_number, default=None, metavar="S",
                        help="latest departure = requested + S (default: the scenario's deconfliction.max_delay_s, "
                             "else 900 s)")
    parser.add_argument("--layer", default=None, metavar="NAME",
                        help="the layer every flight flies (default: the scenario's first)")
    parser.add_argument("--out", type=Path, required=True, metavar="FILE",
                        help="the scenario to write (not the one it is drawn from)")
