"""bench/capacity.py end to end at a small size: its bound holds what ours places, and holds more at α = 1."""

import json

from _planner_oracles import bench_module

FLIGHTS = 150


def test_capacity_bench_bounds_what_ours_places(capsys):
    code = bench_module("capacity").main(["--flights", str(FLIGHTS), "--window", "2"])
    report = json.loads(capsys.readouterr().out.splitlines()[-1])
    assert code == 0 and report["flights"] == FLIGHTS
    tight, crisp = report["bound_alpha_0.1"], report["bound_alpha_1"]
    assert report["ours_placed"] <= tight["bound_placed"] + 1e-6 <= FLIGHTS + 1e-6   # no plan beats the programme
    assert tight["bound_placed"] <= crisp["bound_placed"] + 1e-6                      # wider cuts hold more
    assert report["ours_vs_bound"] == round(report["ours_placed"] / tight["bound_placed"], 4)
