"""bench/cli.py end to end at a tiny size: every case once (a few seconds: most of it importing every command)."""

import json

import pytest

from _planner_oracles import bench_module


def test_cli_bench_runs_once_per_case_and_reports_every_subcommand(capsys):
    bench = bench_module("cli")
    code = bench.main(["--repeats", "1"])
    report = json.loads(capsys.readouterr().out.splitlines()[-1])
    assert {"benchmark", "repeats", "baseline_interpreter_s", "baseline_eager_imports_s", "help_s", "slowest_help",
            "slowest_help_s", "slowest_help_over_eager", "scenarios_s", "scenarios_over_eager", "help_target_s",
            "scenarios_target_s", "met", "load_average_1"} <= set(report)
    assert report["benchmark"] == "cli" and report["repeats"] == 1
    names = [command.__name__.rsplit(".", 1)[-1] for command in bench.COMMANDS]
    assert set(report["help_s"]) == {"zsp --help", *(f"zsp {name} --help" for name in names)}
    assert report["slowest_help"] in report["help_s"]
    assert report["slowest_help_s"] == max(report["help_s"].values())
    assert (report["help_target_s"], report["scenarios_target_s"]) == (bench.HELP_TARGET_S, bench.SCENARIOS_TARGET_S)
    assert isinstance(report["met"], bool)
    assert code == (0 if report["met"] else 1)             # "met" is wall clock: reported, not asserted


def test_repeats_below_one_are_refused_by_name(capsys):
    with pytest.raises(SystemExit) as stop:
        bench_module("cli").main(["--repeats", "0"])
    assert stop.value.code == 2 and "--repeats must be at least 1, got 0" in capsys.readouterr().err
