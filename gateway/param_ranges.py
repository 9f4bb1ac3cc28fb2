"""The documented ranges of autopilot parameters: is a value one the firmware's documentation allows?

The autopilots store any value a parameter's type holds (ArduPilot's ``AP_Param::set_float``
only constrains to the type, PX4's ``param_set`` not even that); the ranges and values are in
their documentation, which ground stations read to warn. ``gateway/data/param_ranges.json``
holds that documentation per flavour, extracted by ``scripts/param_ranges.py`` from the
firmware's source at the commit recorded in it: ArduPilot's ``@Range`` / ``@Values`` /
``@Bitmask`` comments for ArduCopter, PX4's ``@min`` / ``@max`` / ``@value`` / ``@bit`` /
``@boolean`` comments and module YAML files.

:func:`check` names a value outside what is documented; :func:`unchecked` says when nothing is
documented to check against (an undocumented name, a parameter documented without a range, a
flavour without data). The file is read on the first question, not on import.
"""

from __future__ import annotations

import functools
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Union

Value = Union[int, float]

DATA = Path(__file__).resolve().parent / "data" / "param_ranges.json"
#: Documented values shown in a message before it says how many more there are.
SHOWN_VALUES = 16


@dataclass(frozen=True, slots=True)
class Documentation:
    """What one firmware documents of one parameter: a ``range`` (either end may be None: open),
    ``values`` (a value within the range or among the values is documented), ``bitmask_bits``."""

    name: str
    firmware: str
    range: tuple[Value | None, Value | None] | None = None
    values: tuple[Value, ...] | None = None
    bitmask_bits: int | None = None

    @property
    def constrained(self) -> bool:
        return self.range is not None or self.values is not None or self.bitmask_bits is not None

    def describe(self) -> str:
        """The documented constraint in words: "the range 30..10000", "the values 0, 1", ..."""
        parts = []
        if self.bitmask_bits is not None:
            parts.append(f"a bitmask of {self.bitmask_bits} bits (0..{2 ** self.bitmask_bits - 1})")
        if self.range is not None:
            low, high = self.range
            parts.append(f"the range {_shown(low) if low is not None else ''}..{_shown(high) if high is not None else ''}")
        if self.values is not None:
            parts.append(f"the values {_codes(self.values)}")
        return " or ".join(parts) if parts else "no range"

    def problem(self, value: Value) -> str | None:
        """None when ``value`` is documented; else one line naming the parameter, the value and the
        documented range or values, and the firmware."""
        if not self.constrained or self.accepts(value):
            return None
        what = []
        if self.bitmask_bits is not None:
            what.append(f"not a bitmask of the {self.bitmask_bits} documented bits "
                        f"(0..{2 ** self.bitmask_bits - 1})")
        if self.range is not None:
            low, high = self.range
            if low is not None and high is not None:
                what.append(f"outside the documented range {_shown(low)}..{_shown(high)}")
            elif low is not None:
                what.append(f"below the documented minimum {_shown(low)}")
            else:
                what.append(f"above the documented maximum {_shown(high)}")
        if self.values is not None and (self.range is None or not all(map(self._in_range, self.values))):
            what.append(f"not among the documented values {_codes(self.values)}")  # else the range says it all
        return f"{self.name}={_shown(value)} is {' and '.join(what)} ({self.firmware})"

    def accepts(self, value: Value) -> bool:
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            return False
        if self.bitmask_bits is not None and float(value).is_integer():
            bits = self.bitmask_bits
            # a 32-bit mask may use the sign bit of the INT32 it is stored in
            low = -(2 ** 31) if bits >= 32 else 0
            if low <= value <= 2 ** bits - 1:
                return True
        if self.range is not None and self._in_range(value):
            return True
        if self.values is not None and any(value == code for code in self.values):
            return True
        return False


    def _in_range(self, value: Value) -> bool:
        low, high = self.range
        return (low is None or value >= low) and (high is None or value <= high)


def check(flavour: Any, name: str, value: Value) -> str | None:
    """None when ``value`` is within what ``flavour``'s firmware documents for ``name`` (or nothing
    is documented: see :func:`unchecked`); else the problem in one line."""
    documentation = lookup(flavour, name)
    return None if documentation is None else documentation.problem(value)


def unchecked(flavour: Any, name: str) -> str | None:
    """Why ``name`` cannot be checked for ``flavour`` (one line), or None when it can."""
    section = _section(flavour)
    if section is None:
        return f"no parameter documentation is shipped for {_flavour(flavour)} autopilots, so {name} is not checked"
    documentation = lookup(flavour, name)
    if documentation is None:
        return f"{name} is not in the parameter documentation of {_firmware(section)}, so it is not checked"
    if not documentation.constrained:
        return f"{_firmware(section)} publishes no range or values for {name}, so it is not checked"
    return None


def lookup(flavour: Any, name: str) -> Documentation | None:
    """What ``flavour``'s firmware documents of ``name``; None when it does not document it."""
    section = _section(flavour)
    entry = None if section is None else section["parameters"].get(name)
    if entry is None:
        return None
    low_high = entry.get("range")
    values = entry.get("values")
    return Documentation(name, _firmware(section), None if low_high is None else (low_high[0], low_high[1]),
                         None if values is None else tuple(values), entry.get("bitmask_bits"))


def firmware(flavour: Any) -> str | None:
    """The firmware, repository and commit the documentation of ``flavour`` comes from ("ArduCopter
    V4.7.0-dev, ArduPilot/ardupilot@90700977c553..."), None when there is none."""
    section = _section(flavour)
    return None if section is None else f"{section['firmware']}, {section['repository']}@{section['commit']}"


@functools.cache
def _data() -> dict[str, Any]:
    return json.loads(DATA.read_text(encoding="utf-8"))


def _flavour(flavour: Any) -> str:
    return str(getattr(flavour, "value", flavour))


def _section(flavour: Any) -> dict[str, Any] | None:
    return _data()["flavours"].get(_flavour(flavour))


def _firmware(section: dict[str, Any]) -> str:
    return f"{section['firmware']} at {section['commit'][:12]}"


def _shown(value: Value) -> str:
    if isinstance(value, float) and value.is_integer() and abs(value) < 1e15:
        return str(int(value))
    return str(value) if isinstance(value, int) else f"{value:.7g}"


def _codes(values: tuple[Value, ...]) -> str:
    """``0, 1, 2, 3, 5`` as ``0..3, 5``; past :data:`SHOWN_VALUES` items, how many more."""
    items: list[str] = []
    run: list[int] = []

    def flush() -> None:
        if len(run) >= 3:
            items.append(f"{run[0]}..{run[-1]}")
        else:
            items.extend(str(code) for code in run)
        run.clear()

    for code in values:
        if isinstance(code, int) and run and code == run[-1] + 1:
            run.append(code)
            continue
        flush()
        if isinstance(code, int):
            run.append(code)
        else:
            items.append(_shown(code))
    flush()
    if len(items) > SHOWN_VALUES:
        return ", ".join(items[:SHOWN_VALUES]) + f" and {len(items) - SHOWN_VALUES} more"
    return ", ".join(items)
