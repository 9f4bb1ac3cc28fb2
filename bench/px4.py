"""PX4 mission-time benchmark: the plan's leg times as PX4 flies each route's mission, against ArduCopter's.

Run serially (``python bench/px4.py``); the last line of output is one JSON object.

On the bundled ``city`` network, ``--routes`` random routes of the low airway (seeded, as
bench/flight.py plans them) get their leg times with a hover possible after every leg, as a
deconfliction with every node a hover node asks for them (:meth:`AutopilotTimes.shifts` with
``hover_after`` every leg): PX4's (:class:`planner.flight.flown_px4.Px4MissionTimes`, which flies each
route's whole mission twice, through its waypoints and stopping at each, at the flight task's 10 ms
loop: :func:`planner.flight.px4.fly_path`) against the named baseline, ArduCopter's
(:class:`planner.flight.flown.MissionTimes`, whose arcs and corners are cached, so a route costs a few
lookups). Each is timed from empty caches (a fresh times object per repeat), best of ``--repeats``;
the first PX4 flight is timed apart (``first_flight_s``: loading the compiled loop from numba's cache,
or compiling it on a first run). Wall-clock and process CPU times are both reported: the machine is
shared.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from bench.flight import plan_routes  # noqa: E402
from planner.flight.aircraft import IRIS_PLUS  # noqa: E402
from planner.flight.flown import MissionTimes  # noqa: E402
from planner.flight.flown_px4 import Px4MissionTimes  # noqa: E402
from zsp.scenario import load_scenario  # noqa: E402

#: m, the missions' waypoint tolerance (the application's ``geometry_tolerance_m`` default).
TOLERANCE_M = 1.0


def _timed(function) -> tuple[float, float]:
    """Wall-clock and process CPU seconds of one call."""
    wall, cpu = time.perf_counter(), time.process_time()
    function()
    return time.perf_counter() - wall, time.process_time() - cpu


def all_shifts(times, route_legs) -> list:
    """Every route's leg-time shifts, a hover possible after each leg."""
    return [times.shifts(legs, hover_after=range(len(legs))) for legs in route_legs]


def best(make, route_legs, repeats: int) -> tuple[float, float]:
    """Best wall-clock and CPU seconds of :func:`all_shifts` with a fresh times object from ``make``."""
    runs = [_timed(lambda: all_shifts(make(), route_legs)) for _ in range(repeats)]
    return min(wall for wall, _ in runs), min(cpu for _, cpu in runs)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--routes", type=int, default=100)
    parser.add_argument("--seed", type=int, default=7)
    parser.add_argument("--repeats", type=int, default=3, help="best-of repeats of each timing (default 3)")
    args = parser.parse_args(argv)
    for name in ("routes", "repeats"):
        if getattr(args, name) < 1:
            parser.error(f"--{name} must be at least 1, got {getattr(args, name)}")

    network = load_scenario("city").network
    routes = plan_routes(network, args.routes, args.seed)
    px4 = lambda: Px4MissionTimes(network, IRIS_PLUS, TOLERANCE_M)                      # noqa: E731
    ardupilot = lambda: MissionTimes(network, IRIS_PLUS, TOLERANCE_M)                   # noqa: E731
    route_legs = [px4().legs(route) for route in routes]
    first_s, _ = _timed(lambda: all_shifts(px4(), route_legs[:1]))
    counted = px4()
    all_shifts(counted, route_legs)
    missions = len(counted._flown)                                     # the distinct missions it flew
    px4_s, px4_cpu_s = best(px4, route_legs, args.repeats)
    ardupilot_s, ardupilot_cpu_s = best(ardupilot, route_legs, args.repeats)
    result = {
        "bench": "px4", "network": "city", "routes": len(routes), "legs": sum(map(len, route_legs)),
        "missions": missions, "first_flight_s": round(first_s, 3),
        "px4_s": round(px4_s, 3), "px4_cpu_s": round(px4_cpu_s, 3),
        "px4_missions_per_s": round(missions / px4_cpu_s, 1), "px4_routes_per_s": round(len(routes) / px4_cpu_s, 1),
        "ardupilot_s": round(ardupilot_s, 3), "ardupilot_cpu_s": round(ardupilot_cpu_s, 3),
        "ardupilot_routes_per_s": round(len(routes) / ardupilot_cpu_s, 1),
        "px4_over_ardupilot_cpu": round(px4_cpu_s / ardupilot_cpu_s, 2),
        "note": f"best of {args.repeats} from empty caches, a hover possible after every leg; per-second rates "
                "from CPU time; on a shared 2-core machine",
    }
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
