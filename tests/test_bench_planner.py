"""bench/planner.py end to end at a tiny size: Pareto grids of 6, 7 and 8 intersections a side, Dijkstra on 10."""

import json

import pytest

from _planner_oracles import bench_module

PAIRS = 3
PARETO_K = (6, 7, 8)
DIJKSTRA_K = 10


def test_planner_bench_runs_at_a_tiny_size_and_our_pareto_sets_are_the_baselines(capsys):
    code = bench_module("planner").main(["--dijkstra-k", str(DIJKSTRA_K), "--repeats", "1", "--pairs", str(PAIRS),
                                         "--baseline-pairs", str(PAIRS), "--pareto-k", *map(str, PARETO_K)])
    report = json.loads(capsys.readouterr().out.splitlines()[-1])
    assert code == 0
    assert set(report) == {"benchmark", "pareto_k30", "pareto_k58", "pareto_k100", "dijkstra", "peak_rss_mb"}
    assert report["benchmark"] == "planner" and report["peak_rss_mb"] > 0
    for name, k in zip(("pareto_k30", "pareto_k58", "pareto_k100"), PARETO_K):
        row = report[name]
        assert row["k"] == k and row["nodes"] == 3 * k * k and row["pairs"] == PAIRS
        assert 1 <= row["set_size_median"] <= row["set_size_max"]
    baseline = report["pareto_k30"]
    assert baseline["baseline_pairs"] == PAIRS and baseline["identical_sets"] is True
    for name in ("pareto_k58", "pareto_k100"):
        assert 0 <= report[name]["complete"] <= PAIRS
    dijkstra = report["dijkstra"]                     # its distances were checked against networkx's in the run
    assert dijkstra["k"] == DIJKSTRA_K and dijkstra["nodes"] == 3 * DIJKSTRA_K ** 2
    assert dijkstra["arcs"] > dijkstra["nodes"]


@pytest.mark.parametrize("argv, message", [
    (["--pairs", "0"], "--pairs must be at least 1, got 0"),
    (["--baseline-pairs", "0"], "--baseline-pairs must be at least 1, got 0"),
    (["--pareto-k", "30", "1", "100"], "--pareto-k must be at least 2"),
])
def test_counts_below_their_minimum_are_refused_by_name(argv, message, capsys):
    with pytest.raises(SystemExit) as stop:
        bench_module("planner").main(argv)
    assert stop.value.code == 2 and message in capsys.readouterr().err
