"""``zsp demo``: the scenario, the simulated links' loss, how many drones and flights, the folder."""

from __future__ import annotations

import argparse
from pathlib import Path

from zsp.argtypes import non_negative_int, positive_int, speedup, value_type
from zsp.options import DEMO_FLIGHTS, DEMO_SCENARIO, DEMO_SPEEDUP

#: ``--loss``: below 1, so that every upload can finish.
loss_probability = value_type(float, "a probability 0 <= P < 1", lambda v: 0 <= v < 1)

DESCRIPTION = """\
The whole job in one command, against simulated autopilots:
  1. plan the scenario (default simulation-2: real OpenStreetMap streets, two airway
     layers, 15 drones) with the fuzzy Dijkstra, fuzzy Pareto and crisp planners;
  2. build each drone's mission from its GMIR-optimal (Dijkstra) route, the drones
     alternating ArduPilot and PX4;
  3. write DIR/plan.json (as `zsp plan --json`), DIR/missions/<drone>.plan, .waypoints
     and .geojson, and DIR/pictures/*.png (airway map, uncertainty, altitude profiles);
  4. deconfliction: draw a denser demand on the same city (`zsp demand`, --demand
     flights over 3 minutes, into DIR/deconfliction/scenario.json), deconflict it and
     show conflicts by kind before and after and the delays; write
     DIR/deconfliction/plan.json, missions/<flight>.plan (each starting at its
     departure: ArduPilot by a first NAV_DELAY) and pictures/ (time-space diagrams
     of the busiest streets, the delay distribution);
  5. start one simulated autopilot per drone and per deconflicted flight on 127.0.0.1,
     each standing at its drone's origin, check that it does (its home, as `zsp upload`),
     upload every mission concurrently, verify each by read-back, print the summaries,
     write DIR/upload.json and DIR/deconfliction/upload.json (home_offset_m: how far it stood);
  6. fly the deconflicted flights that leave in the plan's first 5 minutes on fresh
     simulated autopilots at --speedup (vehicles and gateway clocks alike), each started
     at its departure and watched against its 4-D plan as `zsp fly` does (state changes
     on stderr, the live map's address on stderr while they fly, unless --no-map), until
     every one has landed and disarmed; print the conformance table, write a tlog per
     vehicle and DIR/deconfliction/flown/conformance.json.
Exit 0 only when every mission verified and every flight flown stayed conforming, 1 when
some drone failed, 2 on bad input."""


def register(subparsers) -> None:
    """Add ``zsp demo`` to the ``zsp`` parser."""
    parser = subparsers.add_parser(
        "demo",
        help="plan a real city, write missions and pictures, upload to simulated autopilots",
        description=DESCRIPTION,
        epilog="Example: zsp demo --loss 0.1 --drones 6 --out zsp-out",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--scenario", default=DEMO_SCENARIO, metavar="NAME|FILE",
                        help="a bundled scenario name (see `zsp scenarios`) or a scenario JSON file "
                             "(default: %(default)s)")
    parser.add_argument("--loss", type=loss_probability, default=0.0, metavar="P",
                        help="probability that a message is lost, each direction of every simulated "
                             "link, 0 <= P < 1 (default: %(default)s)")
    parser.add_argument("--drones", type=positive_int, default=None, metavar="N",
                        help="only the first N drones of the scenario (default: all)")
    parser.add_argument("--demand", type=non_negative_int, default=DEMO_FLIGHTS, metavar="N",
                        help="flights of the denser demand the demo deconflicts, 0 for none (default: %(default)s)")
    parser.add_argument("--speedup", type=speedup, default=DEMO_SPEEDUP, metavar="S",
                        help="how much faster than the wall clock the deconflicted flights are flown "
                             "(default: %(default)g)")
    parser.add_argument("--no-map", dest="live_map", action="store_false",
                        help="do not serve the live map of the flights (default: served on a free port of 127.0.0.1)")
    parser.add_argument("--out", type=Path, default=Path("zsp-out"), metavar="DIR",
                        help="directory for every file the demo writes (default: %(default)s)")
    parser.add_argument("--verbose", action="store_true",
                        help="print each drone's mission warnings (default: one line per kind; all are in "
                             "DIR/upload.json)")
