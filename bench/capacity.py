"""How many flights of a demand any deconfliction could place: an upper bound from the nodes' zones.

Run serially (``python bench/capacity.py``); the last line of output is one JSON object.

Every horizontal leg through a node holds the node's zone on its level over its whole α-cut passage
(docs/deconfliction.md, "Shared airspace"), and two flights' zone occupancies must not overlap,
whatever else the planner does. So over a horizon ``H`` (the first earliest departure to the last
latest departure plus the longest flight) the occupancies a zone holds sum to at most ``H``. The
linear programme

    maximise Σ x_fc   subject to   Σ_c x_fc ≤ 1 (each flight),   Σ_fc x_fc · occ_fc(z) ≤ H (each zone),

``x_fc ∈ [0, 1]`` the share of flight ``f`` on candidate ``c`` and ``occ_fc(z)`` the seconds its
passages hold zone ``z`` (their union), bounds how many flights can be placed at level α: any
conflict-free plan is a feasible 0/1 point of it. It is loose (a zone is not one pool of seconds, the
streets, columns and nearby pieces are left out), so a plan may place far fewer; a bound below a
target says the target needs a change of the model, not of the search. Solved with scipy's HiGHS.

The demand and candidates are bench/deconflict.py's (the city, its Poisson demand, each flight's
Dijkstra route on its three layers with ArduCopter's leg times; ``--heading-layers``: the layers by
heading, each candidate then changing layer where its heading leaves a layer's sector); the bound is computed at the
benchmark's α and, to compare, at α = 1 (modal times only: the passage is the clearance times alone),
beside what ours places at the benchmark's α (the named baseline of the ratio).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
from scipy.optimize import linprog
from scipy.sparse import coo_matrix, vstack

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from bench.deconflict import city_requests, demand_arguments  # noqa: E402
from planner.deconflict import Airspace, DeconflictSettings, Separation, deconflict  # noqa: E402
from planner.deconflict._kernels import KIND_ZONE  # noqa: E402
from planner.deconflict.trajectory import footprint  # noqa: E402


def zone_seconds(candidate, airspace: Airspace, level: float) -> dict[int, float]:
    """Per zone, the seconds the candidate's horizontal passages hold it (the union of its rows)."""
    fp = footprint(candidate.legs, candidate.durations, airspace, level)
    rows = np.flatnonzero((fp.kind == KIND_ZONE) & ~fp.vertical.astype(bool))
    held: dict[int, float] = {}
    for zone in np.unique(fp.piece[rows]):
        mine = rows[fp.piece[rows] == zone]
        spans = sorted(zip(fp.lo[mine].tolist(), fp.hi[mine].tolist()))
        total, (start, end) = 0.0, spans[0]
        for lo, hi in spans[1:]:
            if lo > end:
                total, start, end = total + end - start, lo, hi
            else:
                end = max(end, hi)
        held[int(zone)] = total + end - start
    return held


def bound(requests, airspace: Airspace, level: float) -> dict:
    """The programme's optimum (module docstring) at level ``level``."""
    zones: dict[int, int] = {}
    zone_of, column_of, seconds, owner, longest = [], [], [], [], 0.0
    for f, request in enumerate(requests):
        for candidate in request.candidates:
            for zone, held in zone_seconds(candidate, airspace, level).items():
                zone_of.append(zones.setdefault(zone, len(zones)))
                column_of.append(len(owner))
                seconds.append(held)
            owner.append(f)
            longest = max(longest, sum(d.m + d.beta for d in candidate.durations))     # the support's end
    horizon = max(r.latest_s for r in requests) - min(r.earliest_s for r in requests) + longest
    n = len(owner)
    a = vstack([coo_matrix((seconds, (zone_of, column_of)), shape=(len(zones), n)),
                coo_matrix((np.ones(n), (owner, np.arange(n))), shape=(len(requests), n))]).tocsr()
    b = np.concatenate([np.full(len(zones), horizon), np.ones(len(requests))])
    t = time.perf_counter()
    result = linprog(-np.ones(n), A_ub=a, b_ub=b, bounds=(0.0, 1.0), method="highs")
    if result.status != 0:
        raise RuntimeError(f"the programme did not solve: {result.message}")
    return {"level": level, "bound_placed": round(-result.fun, 1), "bound_fraction": round(-result.fun / len(requests), 4),
            "zones": len(zones), "horizon_s": round(horizon, 1), "solve_s": round(time.perf_counter() - t, 2)}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    demand_arguments(parser)
    args = parser.parse_args(argv)
    demand = city_requests(args)
    network, requests = demand.network, demand.requests
    separation = Separation(args.horizontal, args.vertical)
    airspace = Airspace.of_network(network, separation)
    report: dict = {"flights": len(requests), "window_min": args.window, "seed": args.seed, "alpha": args.alpha,
                    "layering": {"by": "heading", "offset_deg": args.heading_offset} if args.heading_layers
                    else {"by": "drone"}}
    for level in (args.alpha, 1.0):
        report[f"bound_alpha_{level:g}"] = result = bound(requests, airspace, level)
        print(f"bound at alpha {level:g}: {json.dumps(result)}", flush=True)
    settings = DeconflictSettings(separation=separation, conflict_possibility=args.alpha)
    placed = len(deconflict(requests, network.layers, settings, airspace=airspace).placed)
    report["ours_placed"] = placed
    report["ours_vs_bound"] = round(placed / report[f"bound_alpha_{args.alpha:g}"]["bound_placed"], 4)
    print(json.dumps(report))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
