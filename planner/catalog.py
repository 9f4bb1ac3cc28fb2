"""The bundled scenarios: real street networks from OpenStreetMap shipped as package data.

``scenario_names()`` lists them and ``scenario_path(name)`` finds one's file (``zsp plan
simulation-2`` uses it). ``recorded_sizes()`` reads what ``scripts/make_scenarios.py`` counted in
them, valid while :func:`data_fingerprint` is unchanged: ``zsp scenarios`` lists the sizes without
building three networks (and importing what builds them).
"""

from __future__ import annotations

import hashlib
import json
from importlib import resources
from pathlib import Path

from planner.errors import ScenarioError

__all__ = ["scenario_names", "scenario_path", "data_fingerprint", "recorded_sizes", "SIZES_FILE"]

#: The index of the scenarios' sizes, beside the data it was counted from.
SIZES_FILE = "scenario-sizes.json"


def _data() -> Path:
    return Path(str(resources.files("planner") / "data"))


def _directory() -> Path:
    return _data() / "scenarios"


def data_fingerprint() -> str:
    """SHA-256 of every bundled data file (scenarios, streets, no-fly areas; names and bytes) but
    the sizes index: it changes whenever any file a scenario is built from does."""
    digest = hashlib.sha256()
    data = _data()
    for path in sorted(p for p in data.rglob("*") if p.is_file() and p.name != SIZES_FILE):
        digest.update(path.relative_to(data).as_posix().encode() + b"\0")
        digest.update(hashlib.sha256(path.read_bytes()).digest())
    return digest.hexdigest()


def recorded_sizes() -> list[dict] | None:
    """The sizes of the bundled scenarios as last recorded (one dict per scenario, by name), or
    None when there is no index or the data changed since it was written."""
    try:
        index = json.loads((_data() / SIZES_FILE).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(index, dict) or index.get("fingerprint") != data_fingerprint():
        return None
    sizes = index.get("scenarios")
    if not isinstance(sizes, list) or [s.get("name") for s in sizes] != list(scenario_names()):
        return None
    return sizes


def scenario_names() -> tuple[str, ...]:
    """The names of the bundled scenarios, sorted."""
    return tuple(sorted(path.stem for path in _directory().glob("*.json")))


def scenario_path(name: str) -> Path:
    """The file of the bundled scenario ``name``.

    Raises
    ------
    ScenarioError : if there is no such bundled scenario (the message lists the ones there are).
    """
    path = _directory() / f"{name}.json"
    if not path.is_file():
        raise ScenarioError(
            f"{name}: no such scenario file or bundled scenario; bundled are {', '.join(scenario_names())}"
        )
    return path
