"""Re-planning benchmark: how long a re-plan takes after one flight falls out, against planning the whole demand.

A ``--rows`` x ``--rows`` street grid on two layers (tests/_deconflict_fixtures.py: made-up fuzzy leg
times, 8–12 m/s), ``--flights`` trips between random nodes requested over ``--window`` s, deconflicted
(``planner.deconflict.deconflict``, hovers allowed at a third of the nodes). Then ``--replans`` times, each
from that plan: a random flight in the air is seen leaving its first airway leg at ``--pace`` times its
modal time, and the plan is re-planned (``planner.deconflict.replan.replan``, policy ``alert``, 15 s to
commit) just after.

* ``replan_ms_median``, ``replan_ms_max``: the re-plan's wall time;
* ``ratio_vs_full_deconflict``: the median re-plan over the time to deconflict the whole demand (the
  baseline: planning it all again);
* ``moved_mean``: flights re-timed or given hovers per re-plan; ``unresolved``: re-plans that left a pair;
* ``counter_agrees``: on every re-plan the independent counter of the tests (tests/_conflict_counter.py,
  exact arithmetic, pairs that can still meet after the re-plan's moment) finds exactly the pairs the
  re-plan reports.

The last line is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import random
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

from _conflict_counter import count_conflicts  # noqa: E402
from _deconflict_fixtures import grid_scenario, request  # noqa: E402
from planner.deconflict import Airspace, DeconflictSettings, Separation, deconflict  # noqa: E402
from planner.deconflict.replan import Action, replan  # noqa: E402

SEP, ALPHA, COMMIT_S = Separation(50.0, 30.0), 0.1, 15.0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rows", type=int, default=6)
    parser.add_argument("--flights", type=int, default=120)
    parser.add_argument("--window", type=float, default=900.0)
    parser.add_argument("--replans", type=int, default=30)
    parser.add_argument("--pace", type=float, default=1.4)
    parser.add_argument("--seed", type=int, default=7)
    args = parser.parse_args(argv)
    rng = random.Random(args.seed)
    network = grid_scenario(args.rows, args.rows).network
    ground = sorted({gid for _, gid in network.graph.nodes})
    trips = []
    while len(trips) < args.flights:
        a, b = rng.sample(ground, 2)
        trips.append((a, b, rng.uniform(0, args.window)))
    requests = [request(network, f"f{i}", a, b, t, window=900.0, layer=rng.choice(("low", "high")))
                for i, (a, b, t) in enumerate(trips)]
    settings = DeconflictSettings(separation=SEP, conflict_possibility=ALPHA, hover_nodes=frozenset(ground[::3]))
    airspace = Airspace(network.layers, SEP)
    began = time.perf_counter()
    result = deconflict(requests, network.layers, settings, airspace=airspace)
    full_s = time.perf_counter() - began
    placed = [p for p in result.placements if p.error is None]
    print(f"deconflicted {len(placed)} of {len(requests)} flights in {full_s:.2f} s", flush=True)
    times, moved, unresolved, agrees = [], [], 0, True
    for _ in range(args.replans):
        late = rng.choice(placed)
        t0 = late.departure_s
        reached = {j: t0 + (exit_.modal - t0) * args.pace for j, (_, exit_) in enumerate(late.times()[:2])}
        now = reached[1] + 0.5
        began = time.perf_counter()
        out = replan(result.placements, airspace, settings, network.layers, late=late.request.id, now_s=now,
                     reached={late.request.id: reached}, policy="alert", commit_s=COMMIT_S)
        times.append(time.perf_counter() - began)
        moved.append(sum(f.action in (Action.RETIMED, Action.HELD) for f in out.flights))
        unresolved += not out.clear
        named: set = set()
        count_conflicts([(f.id, f.future.legs, f.future.durations, f.future.departure_s, f.future.hovers)
                         for f in out.flights if f.future.legs], SEP.horizontal_m, SEP.vertical_m, ALPHA,
                        after=now, named=named)
        agrees &= named == {tuple(sorted((f.id, o))) for f in out.flights for o in f.conflicts_with}
    median = statistics.median(times)
    report = {"flights": len(requests), "placed": len(placed), "replans": args.replans,
              "deconflict_s": round(full_s, 3), "replan_ms_median": round(1000 * median, 2),
              "replan_ms_max": round(1000 * max(times), 2), "ratio_vs_full_deconflict": round(median / full_s, 4),
              "moved_mean": round(statistics.mean(moved), 2), "unresolved": unresolved, "counter_agrees": agrees}
    print(f"re-plan: median {report['replan_ms_median']} ms, largest {report['replan_ms_max']} ms, "
          f"{report['ratio_vs_full_deconflict']} of deconflicting the whole demand", flush=True)
    print(json.dumps(report))
    return 0 if agrees else 1


if __name__ == "__main__":
    sys.exit(main())
