"""The real ArduCopter (ArduPilot's SITL build) as a test vehicle: :mod:`sitl_stubs.ardupilot_sitl`,
and what the real-firmware tier's tests share.

The launcher lives in the package so that scripts (``scripts/fly_sitl.py``) fly with it too. A tier
module calls :func:`require_sitl` at its top, so it is skipped, with a line saying why and how to
build the binary, where it cannot run.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

from sitl_stubs.ardupilot_sitl import (BUILD_HINT, DEFAULT_BINARY, INNER_PORT, RealCopter, binary,
                                       namespace_problem, real_copter)

__all__ = ["BUILD_HINT", "DEFAULT_BINARY", "INNER_PORT", "RealCopter", "binary", "namespace_problem", "real_copter",
           "require_sitl", "table_row", "fly_sitl_script", "shortest_flight", "latest_log", "mission_starts"]

FLY_SITL = Path(__file__).resolve().parent.parent / "scripts" / "fly_sitl.py"


def require_sitl() -> None:
    """Skip the calling test module where there is no SITL binary or no network namespace for it."""
    if binary() is None:
        pytest.skip(BUILD_HINT, allow_module_level=True)
    if (problem := namespace_problem()) is not None:
        pytest.skip(f"the SITL runs in a network namespace of its own: {problem}", allow_module_level=True)


def table_row(table: str, key: str) -> list[str]:
    """The cells of the row of a printed table that has the cell ``key``."""
    line = next(line for line in table.splitlines() if f"│ {key} " in line)
    return [cell.strip() for cell in line.strip("│").split("│")]


def fly_sitl_script():
    """scripts/fly_sitl.py as a module, for its ``Monitor`` and flights (registered first: its
    dataclasses look their module up)."""
    if "fly_sitl" not in sys.modules:
        spec = importlib.util.spec_from_file_location("fly_sitl", FLY_SITL)
        module = importlib.util.module_from_spec(spec)
        sys.modules["fly_sitl"] = module
        spec.loader.exec_module(module)
    return sys.modules["fly_sitl"]


def shortest_flight(scenario: str = "simulation-2"):
    """fly_sitl.py's plan of the scenario's drone with the shortest modal flight time."""
    flights, errors = fly_sitl_script().plan_flights(scenario)
    assert not errors, errors
    return min(flights, key=lambda f: f.duration_s[1])


def latest_log(workdir: Path) -> Path:
    """The SITL's newest dataflash log (ArduCopter writes one while armed, under ``logs/``)."""
    logs = sorted((workdir / "logs").glob("*.BIN"), key=lambda p: p.stat().st_mtime)
    assert logs, f"no dataflash log under {workdir / 'logs'}"
    return logs[-1]


def mission_starts(path: Path) -> list[tuple[float, int, str]]:
    """When each mission command began, on the vehicle's boot clock: ``(s, seq, type)`` from the text
    ``Mission: N Type`` that ``AP_Mission::start_command`` sends as it starts one, kept as the log's ``MSG``
    (stamped to the microsecond, unlike a MAVLink message, which carries no time of its own)."""
    from pymavlink import DFReader

    log, out = DFReader.DFReader_binary(str(path)), []
    while (msg := log.recv_match(type="MSG")) is not None:
        words = msg.Message.split(" ", 2)
        if len(words) == 3 and words[0] == "Mission:" and words[1].isdigit():
            out.append((msg.TimeUS / 1e6, int(words[1]), words[2]))
    return out
