"""bench/upload.py end to end at a tiny size: 3-item uploads at 0 % and 20 % loss, one trial per client and
level, a 2-drone fleet (about fifteen seconds: each loss level and fleet run starts its own autopilot processes,
and a fleet run waits up to a second for its vehicles' HEARTBEAT)."""

import json

import pytest

from _planner_oracles import bench_module

ITEMS, DRONES, FLEET_ITEMS = 3, 2, 2
LOSSES = (0.0, 0.2)


def _check_loss_row(row: dict, loss: float, latency_ms: float) -> None:
    assert {"loss", "latency_ms", "items", "trials", "ours_median_s", "mavsdk_median_s", "speedup", "ours_success",
            "mavsdk_success", "ours_failures", "mavsdk_failures"} <= set(row)
    assert (row["loss"], row["latency_ms"], row["items"], row["trials"]) == (loss, latency_ms, ITEMS, 1)
    assert 0 <= row["ours_success"] <= 1 and 0 <= row["mavsdk_success"] <= 1
    assert (row["ours_median_s"] is None) == (row["ours_success"] == 0)
    assert sum(row["ours_failures"].values()) == round((1 - row["ours_success"]) * row["trials"])


@pytest.mark.mavsdk
def test_upload_bench_runs_at_a_tiny_size_and_every_upload_without_loss_succeeds(capsys):
    pytest.importorskip("mavsdk")
    bench = bench_module("upload")
    code = bench.main(["--items", str(ITEMS), "--trials", "1", "--drones", str(DRONES),
                       "--fleet-items", str(FLEET_ITEMS), "--losses", *map(str, LOSSES)])
    report = json.loads(capsys.readouterr().out.splitlines()[-1])
    assert code == 0
    assert set(report) == {"benchmark", "baseline", "loss", "fleet", "latency", "goals"}
    assert report["benchmark"] == "upload"
    assert [row["loss"] for row in report["loss"]] == list(LOSSES)
    for row in report["loss"]:
        _check_loss_row(row, row["loss"], 0.0)
    _check_loss_row(report["latency"], 0.0, bench.LATENCY_S * 1000)
    assert report["loss"][0]["ours_success"] == 1.0 and report["latency"]["ours_success"] == 1.0
    assert [row["latency_ms"] for row in report["fleet"]] == [0.0, bench.LATENCY_S * 1000]
    for row in report["fleet"]:                    # every upload downloaded again and found the same
        assert (row["drones"], row["items"]) == (DRONES, FLEET_ITEMS)
        assert row["single_verified"] == 1 and row["fleet_verified"] == DRONES
        for run in ("single", "fleet"):            # timed from the HEARTBEAT found, the CPU of both sides said
            assert row[f"{run}_s"] > 0 and row[f"{run}_found_s"] >= 0
            assert row[f"{run}_ground_cpu_s"] > 0 and row[f"{run}_vehicles_cpu_s"] > 0
        assert row["ratio"] == round(row["fleet_s"] / row["single_s"], 2) and row["load_average"] >= 0
    assert set(report["goals"]) == {"no_slower_at_0", "no_slower_at_0_with_latency", "2x_faster_under_loss",
                                    "success_at_least_mavsdk", "fleet_within_3x", "fleet_within_3x_with_latency",
                                    "fleet_within_1.2x_with_latency"}
    assert all(isinstance(met, bool) for met in report["goals"].values())     # timings: reported, not asserted


@pytest.mark.parametrize("argv, message", [
    *[([option, "0"], f"{option} must be at least 1, got 0") for option in ("--items", "--trials", "--drones",
                                                                            "--fleet-items")],
    (["--losses", "0.1", "0.2"], "--losses must start at 0"),
    (["--losses", "0", "1"], "--losses must start at 0 (the reference) and stay in [0, 1)"),
])
def test_counts_and_losses_out_of_range_are_refused_by_name(argv, message, capsys):
    with pytest.raises(SystemExit) as stop:
        bench_module("upload").main(argv)
    assert stop.value.code == 2 and message in capsys.readouterr().err
