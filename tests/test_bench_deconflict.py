"""bench/deconflict.py end to end at a tiny size: 20 flights over 5 minutes, one space-time A* flight."""

import json

import pytest

from _planner_oracles import bench_module

FLIGHTS = 20


def test_deconflict_bench_runs_at_a_tiny_size_and_its_plans_are_conflict_free(capsys):
    code = bench_module("deconflict").main(["--flights", str(FLIGHTS), "--window", "5", "--astar-flights", "1",
                                            "--counter-sample", str(FLIGHTS)])
    report = json.loads(capsys.readouterr().out.splitlines()[-1])
    assert code == 0
    assert {"demand_s", "candidates_s", "candidates_cpu_s", "candidates_per_flight", "ours", "ground_delay_fcfs",
            "space_time_astar", "counter_ours", "counter_ground_delay", "counter_undeconflicted", "counter_s",
            "airspace_s", "intents_ours", "intents_ground_delay",
            "flights", "both_placed", "mean_delay_below_ground_delay",
            "mean_delay_below_ground_delay_on_both_placed", "service_s", "service_cpu_s", "load_average_1_5_15",
            "within_60_s"} <= set(report)
    assert report["flights"] == FLIGHTS
    assert 1 <= report["candidates_per_flight"] <= 3          # its own layer and the two others (no --pareto)
    for name in ("ours", "ground_delay_fcfs"):                # every flight placed or refused with a reason
        row = report[name]
        assert row["placed"] + row["refused"] == FLIGHTS and row["refused_without_reason"] == 0
        assert row["placed"] == 0 or 0 <= row["mean_delay_s"] <= row["max_delay_s"]
        assert row["placed"] == 0 or row["p95_delay_s"] <= row["max_delay_s"]
        assert row["placed_fraction"] == round(row["placed"] / FLIGHTS, 4)
        intents = report[f"intents_{'ours' if name == 'ours' else 'ground_delay'}"]
        assert intents["intents"] == row["placed"] and intents["intersecting_volume_pairs"] == 0    # F3548 accepts them
        assert intents["intersecting_flight_pairs"] == 0 and intents["largest_intent_vertices"] <= 10_000
    astar = report["space_time_astar"]
    assert astar["flights_tried"] == 1 and astar["placed"] + astar["refused"] == 1
    assert astar["refused_without_reason"] == 0
    assert report["counter_ours"]["total"] == 0               # the independent counter finds no conflict
    assert report["counter_ground_delay"]["total"] == 0
    assert report["counter_undeconflicted"]["total"] >= 0
    assert report["both_placed"]["flights"] <= min(report["ours"]["placed"], report["ground_delay_fcfs"]["placed"])
    assert all(isinstance(report[key], bool) for key in (
        "mean_delay_below_ground_delay", "mean_delay_below_ground_delay_on_both_placed", "within_60_s"))


@pytest.mark.parametrize("argv, message", [
    (["--flights", "0"], "--flights must be at least 1, got 0"),
    (["--counter-sample", "0"], "--counter-sample must be at least 1, got 0"),
    (["--astar-flights", "0"], "--astar-flights must be at least 1, got 0"),
    (["--graph-expansions", "-1"], "--graph-expansions must be at least 0, got -1"),
])
def test_counts_below_their_minimum_are_refused_by_name(argv, message, capsys):
    with pytest.raises(SystemExit) as stop:
        bench_module("deconflict").main(argv)
    assert stop.value.code == 2 and message in capsys.readouterr().err
