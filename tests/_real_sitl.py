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
           "require_sitl", "table_row", "fly_sitl_script"]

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
