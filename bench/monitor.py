"""The flights' monitor under a fleet's telemetry: 100 vehicles at 5 Hz, detection latency and CPU.

``VEHICLES`` simulated ArduPilot vehicles (sitl_stubs, one peer with every system id on one socket,
in its own process: an autopilot's work is not the monitor's) stand at their homes; the monitor (this
process) asks each for its telemetry at ``RATE_HZ`` (position, mission progress, battery; landed state
at 1 Hz: what ``zsp fly`` asks) on one link, and watches each against a 4-D plan
(:class:`gateway.watch.Watch`, :class:`missions.conformance.Conformance`, the alert-only policy): a
takeoff column over its home whose time window closes for vehicle ``k`` at ``FIRST_CLOSE_S + k *
STAGGER_S`` after the start, so that every vehicle falls out of conformance once, at a moment the
rules fix (the budget of 5 % of its planned flight spent after the window closed), spread over the
run while every other vehicle streams on.

* ``detection_latency_p99_s``: the 99th percentile, over the vehicles, of the time from each one's
  threshold (its nonconforming transition's time, which the rules date) to the moment the monitor
  saw it. Goal (issue 25): at most 1 s.
* ``cpu_cores``: the monitor process's CPU time over the wall time of the watch (telemetry decoding,
  conformance, the per-second fleet snapshot). Goal: at most half a core.

Baselines named in the output: the goals themselves (``latency_vs_goal``, ``cpu_vs_goal``: below 1 is
within). The last line is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))   # the repository's planner, not bench/planner.py

from gateway.driver import Job, drive  # noqa: E402
from gateway.link import Link  # noqa: E402
from gateway.messages import Address  # noqa: E402
from gateway.response import Policy  # noqa: E402
from gateway.watch import FleetWatch, Watch  # noqa: E402
from missions.items import Flavour, Home  # noqa: E402
from missions.plan4d import LegWindow, PlannedFlight, Volume  # noqa: E402
from sitl_stubs.peer import Peer  # noqa: E402

VEHICLES, RATE_HZ = 100, 5.0
HOME = Home(21.88, -102.29, 1880.0)
#: s after the start: when the first vehicle's window closes, and how far apart the others' do.
FIRST_CLOSE_S, STAGGER_S = 8.0, 0.1
#: s: each plan's planned flight (its 5 % budget: 1.5 s) and how long the watch runs past the last threshold.
PLANNED_S, TAIL_S = 30.0, 3.0
LATENCY_GOAL_S, CPU_GOAL_CORES = 1.0, 0.5


def _serve(conn, count: int) -> None:
    """Child process: one peer with ``count`` ArduPilot vehicles until the parent says stop."""
    with Peer("ardupilot", system_id=tuple(range(1, count + 1)), home=HOME) as peer:
        conn.send(peer.url)
        conn.recv()


def _plan(drone: str, start: float, closes: float) -> PlannedFlight:
    column = Volume(0, "takeoff", np.zeros((1, 2)), 25.0, 0.0, 100.0, start, closes)
    leg = LegWindow(0, "takeoff", (start, start), (closes, closes), closes, None)
    return PlannedFlight(drone, (HOME.lat, HOME.lon), start, start + PLANNED_S, (column,), (leg,), None, None, None)


def run(vehicles: int, rate_hz: float) -> dict:
    parent, child = multiprocessing.Pipe()
    server = multiprocessing.Process(target=_serve, args=(child, vehicles), daemon=True)
    server.start()
    url = parent.recv()
    try:
        with Link(url) as link:
            fleet, seen = FleetWatch(), {}
            snapshots = []
            fleet.subscribe(lambda snapshot: snapshots.append(len(snapshot["vehicles"])))
            offset = time.time() - time.monotonic()
            start = time.time()
            end = start + FIRST_CLOSE_S + vehicles * STAGGER_S + PLANNED_S * 0.05 + TAIL_S

            def noted(drone, move):
                if move.new.value == "nonconforming" and drone not in seen:
                    seen[drone] = (move.t, time.time())

            jobs = []
            for k in range(vehicles):
                watch = Watch(_plan(f"v{k + 1:03d}", start, start + FIRST_CLOSE_S + k * STAGGER_S),
                              Address(k + 1, 1), Flavour.ARDUPILOT, Policy.ALERT, utc_offset_s=offset,
                              rate_hz=rate_hz, until=end - offset, fleet=fleet, on_transition=noted)

                def script(watch=watch):
                    yield watch
                jobs.append(Job(link, k + 1, script()))
            cpu0, wall0 = time.process_time(), time.monotonic()
            drive(jobs)
            cpu, wall = time.process_time() - cpu0, time.monotonic() - wall0
            reads = link.heard.reads
    finally:
        parent.send("stop")
        server.join(timeout=10)
    latencies = sorted(detected - threshold for threshold, detected in seen.values())
    p99 = latencies[min(len(latencies) - 1, math.ceil(0.99 * len(latencies)) - 1)] if latencies else math.inf
    cores = cpu / wall
    return {"vehicles": vehicles, "rate_hz": rate_hz, "detected": len(latencies),
            "datagrams_per_s": round(reads / wall),
            "detection_latency_p50_s": round(statistics.median(latencies), 3) if latencies else None,
            "detection_latency_p99_s": round(p99, 3), "detection_latency_max_s": round(latencies[-1], 3)
            if latencies else None, "cpu_cores": round(cores, 3), "wall_s": round(wall, 1),
            "snapshots": len(snapshots), "latency_vs_goal": round(p99 / LATENCY_GOAL_S, 3),
            "cpu_vs_goal": round(cores / CPU_GOAL_CORES, 3),
            "ok": len(latencies) == vehicles and p99 <= LATENCY_GOAL_S and cores <= CPU_GOAL_CORES}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--vehicles", type=int, default=VEHICLES)
    parser.add_argument("--rate", type=float, default=RATE_HZ, help="telemetry rate asked (Hz)")
    args = parser.parse_args(argv)
    result = run(args.vehicles, args.rate)
    print(f"{result['vehicles']} vehicles at {result['rate_hz']:g} Hz: {result['detected']} detections, latency "
          f"p50 {result['detection_latency_p50_s']} s, p99 {result['detection_latency_p99_s']} s "
          f"(goal {LATENCY_GOAL_S:g} s); monitor CPU {result['cpu_cores']} cores (goal {CPU_GOAL_CORES:g})")
    print(json.dumps(result))
    return 0 if result["ok"] else 1


if __name__ == "__main__":
    sys.exit(main())
