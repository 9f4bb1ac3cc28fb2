"""bench/replan.py end to end at a tiny size: every re-plan agrees with the independent counter, its last line the JSON."""

import json

from _planner_oracles import bench_module


def test_replan_bench_runs_at_a_tiny_size(capsys):
    bench = bench_module("replan")
    code = bench.main(["--rows", "4", "--flights", "20", "--replans", "5"])
    report = json.loads(capsys.readouterr().out.splitlines()[-1])
    assert {"flights", "placed", "replans", "deconflict_s", "replan_ms_median", "replan_ms_max",
            "ratio_vs_full_deconflict", "moved_mean", "unresolved", "counter_agrees"} <= set(report)
    assert report["flights"] == 20 and report["replans"] == 5
    assert report["counter_agrees"] is True and code == 0                 # times are wall clock: not asserted
