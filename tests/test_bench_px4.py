"""bench/px4.py end to end at a tiny size: 3 routes, one timing each."""

import json

import pytest

from _planner_oracles import bench_module


def test_px4_bench_runs_at_a_tiny_size_and_counts_two_missions_per_route(capsys):
    bench = bench_module("px4")
    code = bench.main(["--routes", "3", "--repeats", "1"])
    report = json.loads(capsys.readouterr().out.splitlines()[-1])
    assert {"bench", "network", "routes", "legs", "missions", "first_flight_s", "px4_s", "px4_cpu_s",
            "px4_missions_per_s", "px4_routes_per_s", "ardupilot_s", "ardupilot_cpu_s", "ardupilot_routes_per_s",
            "px4_over_ardupilot_cpu", "note"} <= set(report)
    assert report["bench"] == "px4" and report["network"] == "city" and report["routes"] == 3
    assert report["missions"] == 2 * report["routes"]          # through its waypoints, and stopping at each
    assert report["legs"] > 2 * report["routes"]                # arcs plus two columns per route
    assert code == 0
    assert report["px4_missions_per_s"] > 0 and report["ardupilot_routes_per_s"] > 0
    assert "best of 1" in report["note"]


@pytest.mark.parametrize("option", ["--routes", "--repeats"])
def test_counts_below_one_are_refused_by_name(option, capsys):
    with pytest.raises(SystemExit) as stop:
        bench_module("px4").main([option, "0"])
    assert stop.value.code == 2 and f"{option} must be at least 1, got 0" in capsys.readouterr().err
