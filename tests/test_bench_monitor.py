"""bench/monitor.py end to end at a tiny size: 5 vehicles, every one detected once, its last line the JSON."""

import json

from _planner_oracles import bench_module


def test_monitor_bench_runs_at_a_tiny_size(capsys):
    bench = bench_module("monitor")
    code = bench.main(["--vehicles", "5"])
    report = json.loads(capsys.readouterr().out.splitlines()[-1])
    assert {"vehicles", "detection_latency_p99_s", "cpu_cores", "detected", "latency_vs_goal", "cpu_vs_goal",
            "ok"} <= set(report)
    assert report["vehicles"] == 5 and report["detected"] == 5            # each window's close seen once
    assert report["datagrams_per_s"] > 5 * 5                             # at least the positions asked for
    assert code == (0 if report["ok"] else 1)                            # latency and CPU are wall clock: not asserted
