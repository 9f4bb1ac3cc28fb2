"""``zsp demo``: the whole job in one command (see :mod:`zsp.demo`)."""

from __future__ import annotations

import argparse
from pathlib import Path

from zsp.argtypes import non_negative_int, positive_int, value_type
from zsp.demo import DEFAULT_SCENARIO, DESCRIPTION, run_demo
from zsp.demo_deconflict import FLIGHTS

#: ``--loss``: below 1, so that every upload can finish.
loss_probability = value_type(float, "a probability 0 <= P < 1", lambda v: 0 <= v < 1)


def register(subparsers) -> None:
    """Add ``zsp demo`` to the ``zsp`` parser."""
    parser = subparsers.add_parser(
        "demo",
        help="plan a real city, write missions and pictures, upload to simulated autopilots",
        description=DESCRIPTION,
        epilog="Example: zsp demo --loss 0.1 --drones 6 --out zsp-out",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--scenario", default=DEFAULT_SCENARIO, metavar="NAME|FILE",
                        help="a bundled scenario name (see `zsp scenarios`) or a scenario JSON file "
                             "(default: %(default)s)")
    parser.add_argument("--loss", type=loss_probability, default=0.0, metavar="P",
                        help="probability that a message is lost, each direction of every simulated "
                             "link, 0 <= P < 1 (default: %(default)s)")
    parser.add_argument("--drones", type=positive_int, default=None, metavar="N",
                        help="only the first N drones of the scenario (default: all)")
    parser.add_argument("--demand", type=non_negative_int, default=FLIGHTS, metavar="N",
                        help="flights of the denser demand the demo deconflicts, 0 for none (default: %(default)s)")
    parser.add_argument("--out", type=Path, default=Path("zsp-out"), metavar="DIR",
                        help="directory for every file the demo writes (default: %(default)s)")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    return run_demo(args.scenario, out=args.out, loss=args.loss, drones=args.drones, demand=args.demand)
