"""Warnings that repeat per drone are one line per kind (count, first ids), ``--verbose`` prints each."""

from __future__ import annotations

import json

from zsp.cli import main
from zsp.console import warning_lines

FENCE = "failsafe RTL (straight home at its altitude) leaves the fence from {} of {} waypoints"
NO_FLY = "failsafe RTL (straight home at 60 m) crosses no-fly volume(s) {}"


def test_one_line_per_kind_with_the_first_drones_text_and_ids():
    by_drone = {f"d{i}": [FENCE.format(i, 10 + i)] for i in range(1, 6)}
    by_drone["d2"].append(NO_FLY.format("'park', 'school'"))
    by_drone["d4"].append(NO_FLY.format("'park'"))
    assert warning_lines("zsp x", by_drone) == [
        f"zsp x: warning: 5 drones, e.g. 'd1': {FENCE.format(1, 11)} (also 'd2', 'd3' and 2 more; --verbose prints each)",
        f"zsp x: warning: 2 drones, e.g. 'd2': {NO_FLY.format(repr('park') + ', ' + repr('school'))} "
        "(also 'd4'; --verbose prints each)",
    ]


def test_a_warning_of_one_drone_reads_as_before_and_verbose_lists_all():
    by_drone = {"d1": [FENCE.format(1, 2)], "d2": [FENCE.format(3, 4)], "d3": []}
    assert warning_lines("zsp x", {"d1": by_drone["d1"]}) == [f"zsp x: warning: drone 'd1': {FENCE.format(1, 2)}"]
    assert warning_lines("zsp x", by_drone, verbose=True) == [
        f"zsp x: warning: drone 'd1': {FENCE.format(1, 2)}", f"zsp x: warning: drone 'd2': {FENCE.format(3, 4)}"]
    assert warning_lines("zsp x", {}) == []


def test_export_summarises_and_verbose_prints_every_drone(tmp_path, capsys):
    assert main(["export", "simulation-2", "--out", str(tmp_path / "a")]) == 0
    summary = [line for line in capsys.readouterr().err.splitlines() if "warning" in line]
    assert main(["export", "simulation-2", "--out", str(tmp_path / "b"), "--verbose"]) == 0
    each = [line for line in capsys.readouterr().err.splitlines() if "warning" in line]
    # SmartRTL retraces the airways (gateway.fence): only its Land fallback over the 150 m restriction remains.
    assert len(summary) == 1 and len(each) == 6
    assert summary[0].startswith("zsp export: warning: 6 drones, e.g. 'drone-002': failsafe SmartRTL or Land")
    assert summary[0].endswith("(also 'drone-005', 'drone-007' and 3 more; --verbose prints each)")
    assert each[0] == f"zsp export: warning: drone 'drone-002': {summary[0].split(': ', 3)[3].split(' (also')[0]}"
    assert sorted({line.split("'")[1] for line in each}) == ["drone-002", "drone-005", "drone-007", "drone-008",
                                                            "drone-009", "drone-012"]


def test_demo_keeps_every_warning_in_its_report(tmp_path, capsys):
    """drone-005 of simulation-2 flies over the 150 m restriction, where a Land fallback would descend
    through it: its warning is printed (each with --verbose) and kept in upload.json."""
    assert main(["demo", "--drones", "5", "--demand", "0", "--out", str(tmp_path / "a"), "--verbose"]) == 0
    printed = [line for line in capsys.readouterr().err.splitlines() if "warning" in line]
    rows = json.loads((tmp_path / "a" / "upload.json").read_text())["drones"]
    kept = [f"zsp demo: warning: drone {row['drone']!r}: {text}" for row in rows for text in row["warnings"]]
    assert printed == kept and any("'drone-005'" in line for line in printed)
    assert not any("failsafe RTL (straight home" in line for line in printed)   # the return flies the airways
