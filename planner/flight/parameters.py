"""A firmware's parameters as one frozen dataclass: each field a parameter by its firmware name, in its
firmware units, checked finite and positive (or non-negative where zero has a meaning), and read from a
vehicle's ``{name: value}`` table over a base set. :class:`planner.flight.autopilot.NavParameters`
(ArduCopter) and :class:`planner.flight.px4.Px4Parameters` (PX4) are two."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import fields
from numbers import Real
from typing import ClassVar, TypeVar

from planner.errors import FlightModelError

__all__ = ["ParameterSet", "check_parameter"]

P = TypeVar("P", bound="ParameterSet")


class ParameterSet:
    """Mixin of a frozen dataclass of parameters; ``ZERO_ALLOWED`` names those that may be 0."""

    __slots__ = ()
    ZERO_ALLOWED: ClassVar[frozenset[str]] = frozenset()

    def check_fields(self) -> None:
        """Every field finite and > 0 (>= 0 for ``ZERO_ALLOWED``), else :class:`FlightModelError` naming it."""
        for item in fields(self):                                   # type: ignore[arg-type]
            check_parameter(item.name, getattr(self, item.name), positive=item.name not in self.ZERO_ALLOWED)

    @classmethod
    def from_parameters(cls: type[P], values: Mapping[str, object], *, base: P | None = None) -> P:
        """These parameters from a vehicle's ``{name: value}`` (names they do not hold are ignored), the
        others from ``base`` (default: the firmware defaults, the class's own). A value that is not a
        finite number, or is out of its range, raises :class:`~planner.errors.FlightModelError` naming it."""
        base = base if base is not None else cls()
        known = {item.name for item in fields(cls)}                 # type: ignore[arg-type]
        chosen = {}
        for name, value in values.items():
            if name not in known:
                continue
            check_parameter(name, value, positive=name not in cls.ZERO_ALLOWED)
            chosen[name] = float(value)                             # type: ignore[arg-type]
        merged = {item.name: getattr(base, item.name) for item in fields(cls)} | chosen   # type: ignore[arg-type]
        return cls(**merged)


def check_parameter(name: str, value: object, *, positive: bool) -> None:
    ok = isinstance(value, Real) and not isinstance(value, bool) and math.isfinite(float(value))
    if not ok or float(value) < 0 or (positive and float(value) == 0):   # type: ignore[arg-type]
        raise FlightModelError(f"parameter {name}: must be a finite number {'> 0' if positive else '>= 0'}, "
                               f"got {value!r}")
