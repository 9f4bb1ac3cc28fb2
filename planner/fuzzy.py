"""Triangular and trapezoidal fuzzy numbers: arithmetic, GMIR, dominance and possibility.

A triangular number ``Triangular(m, alpha, beta)`` is the triangle ``(m - alpha, m, m + beta)``; a
trapezoidal number ``Trapezoidal(m1, m2, alpha, beta)`` is ``(m1 - alpha, m1, m2, m2 + beta)``.
Both are immutable and validate when built. Arithmetic is the usual extension-principle arithmetic
on L-R numbers (sum component-wise, scalar multiples swap the spreads when k < 0, ``a - b`` is
``a + (-1) * b``); a triangle mixed with a trapezoid gives a trapezoid.

>>> a, b = Triangular(10, 7, 10), Triangular(5, 1, 2)
>>> a + b
Triangular(m=15.0, alpha=8.0, beta=12.0)
>>> (a + b).components
(7.0, 15.0, 27.0)
>>> round(Triangular.from_lmu(8, 13, 29).gmir, 4)
14.8333
>>> round(possibility_leq(Triangular.from_lmu(6, 19, 32), Triangular.from_lmu(8, 13, 29)), 4)
0.7931
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Union

import numpy as np

from planner.errors import FuzzyValueError

__all__ = ["Triangular", "Trapezoidal", "Fuzzy", "dominates", "possibility_leq", "possibility_matrix", "as_fuzzy",
           "fuzzy_sum"]


def _check_finite(**values: float) -> None:
    for name, value in values.items():
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise FuzzyValueError(f"{name} must be a finite number, got {value!r}")


def _plain_floats(*values: object) -> bool:
    """Whether every value is a finite ``float`` already (``x - x`` is NaN for inf and NaN)."""
    for x in values:
        if type(x) is not float or x - x != 0.0:
            return False
    return True


def _unpickled(cls, *values):
    """A fuzzy number of ``cls`` with its fields ``values``, checked when it was first made: how
    pickle remakes one. The slots' own setters (:data:`_FIELD_SETTERS`) skip the frozen
    ``__setattr__``, and the dataclass's setstate for slots, which looks up ``fields()`` per
    object: a city-scale network's 400k costs, sent to each Dask worker, unpickle in 0.6 s."""
    number = object.__new__(cls)
    for set_field, value in zip(_FIELD_SETTERS[cls], values):
        set_field(number, value)
    return number


def _check_spreads(alpha: float, beta: float) -> None:
    for name, value in (("alpha", alpha), ("beta", beta)):
        if value < 0:
            raise FuzzyValueError(f"{name} must be >= 0, got {value!r}")


@dataclass(frozen=True, slots=True)
class Triangular:
    """The triangular fuzzy number ``(m - alpha, m, m + beta)``."""

    m: float
    alpha: float = 0.0
    beta: float = 0.0

    def __post_init__(self) -> None:
        if _plain_floats(self.m, self.alpha, self.beta) and self.alpha >= 0 and self.beta >= 0:
            return                                           # the common case, checked cheaply
        _check_finite(m=self.m, alpha=self.alpha, beta=self.beta)
        _check_spreads(self.alpha, self.beta)
        for name in ("m", "alpha", "beta"):
            object.__setattr__(self, name, float(getattr(self, name)))

    def __reduce__(self):
        return _unpickled, (Triangular, self.m, self.alpha, self.beta)

    @classmethod
    def from_lmu(cls, lower: float, modal: float, upper: float) -> Triangular:
        """The triangle with support ``[lower, upper]`` and peak ``modal``."""
        _check_finite(lower=lower, modal=modal, upper=upper)
        if not lower <= modal <= upper:
            raise FuzzyValueError(f"need lower <= modal <= upper, got ({lower!r}, {modal!r}, {upper!r})")
        return cls(modal, modal - lower, upper - modal)

    @property
    def lower(self) -> float:
        return self.m - self.alpha

    @property
    def upper(self) -> float:
        return self.m + self.beta

    @property
    def components(self) -> tuple[float, float, float]:
        """``(l, m, u)``: what dominance compares and what path sums add up."""
        return (self.lower, self.m, self.upper)

    @property
    def corners(self) -> tuple[float, float, float, float]:
        """``(a1, a2, a3, a4)`` with ``a2 == a3``: the shape shared with trapezoids."""
        return (self.lower, self.m, self.m, self.upper)

    @property
    def gmir(self) -> float:
        """Graded mean integration representation ``(l + 4m + u) / 6``."""
        return (self.lower + 4.0 * self.m + self.upper) / 6.0

    @property
    def modal(self) -> float:
        """The most possible value ``m`` (what the crisp baseline uses)."""
        return self.m

    def membership(self, x: float) -> float:
        return _membership(self.corners, x)

    def as_list(self) -> list[float]:
        """``[m, alpha, beta]``, the scenario and JSON form."""
        return [self.m, self.alpha, self.beta]

    def __add__(self, other: object) -> Fuzzy:
        if isinstance(other, Triangular):
            return Triangular(self.m + other.m, self.alpha + other.alpha, self.beta + other.beta)
        if isinstance(other, Trapezoidal):
            return _as_trapezoid(self) + other
        return NotImplemented

    def __mul__(self, k: object) -> Triangular:
        if isinstance(k, bool) or not isinstance(k, (int, float)):
            return NotImplemented
        _check_finite(k=k)
        if k >= 0:
            return Triangular(k * self.m, k * self.alpha, k * self.beta)
        return Triangular(k * self.m, -k * self.beta, -k * self.alpha)

    __rmul__ = __mul__

    def __neg__(self) -> Triangular:
        return self * -1

    def __sub__(self, other: object) -> Fuzzy:
        if not isinstance(other, (Triangular, Trapezoidal)):
            return NotImplemented
        return self + (-other)


@dataclass(frozen=True, slots=True)
class Trapezoidal:
    """The trapezoidal fuzzy number ``(m1 - alpha, m1, m2, m2 + beta)``."""

    m1: float
    m2: float
    alpha: float = 0.0
    beta: float = 0.0

    def __post_init__(self) -> None:
        if (_plain_floats(self.m1, self.m2, self.alpha, self.beta) and self.m1 <= self.m2 and self.alpha >= 0
                and self.beta >= 0):
            return                                           # the common case, checked cheaply
        _check_finite(m1=self.m1, m2=self.m2, alpha=self.alpha, beta=self.beta)
        if self.m1 > self.m2:
            raise FuzzyValueError(f"need m1 <= m2, got m1={self.m1!r} > m2={self.m2!r}")
        _check_spreads(self.alpha, self.beta)
        for name in ("m1", "m2", "alpha", "beta"):
            object.__setattr__(self, name, float(getattr(self, name)))

    def __reduce__(self):
        return _unpickled, (Trapezoidal, self.m1, self.m2, self.alpha, self.beta)

    @classmethod
    def from_corners(cls, a1: float, a2: float, a3: float, a4: float) -> Trapezoidal:
        """The trapezoid with support ``[a1, a4]`` and core ``[a2, a3]``."""
        _check_finite(a1=a1, a2=a2, a3=a3, a4=a4)
        if not a1 <= a2 <= a3 <= a4:
            raise FuzzyValueError(f"need a1 <= a2 <= a3 <= a4, got ({a1!r}, {a2!r}, {a3!r}, {a4!r})")
        return cls(a2, a3, a2 - a1, a4 - a3)

    @property
    def lower(self) -> float:
        return self.m1 - self.alpha

    @property
    def upper(self) -> float:
        return self.m2 + self.beta

    @property
    def corners(self) -> tuple[float, float, float, float]:
        return (self.lower, self.m1, self.m2, self.upper)

    components = corners

    @property
    def gmir(self) -> float:
        """Graded mean integration representation ``(a1 + 2a2 + 2a3 + a4) / 6``."""
        a1, a2, a3, a4 = self.corners
        return (a1 + 2.0 * a2 + 2.0 * a3 + a4) / 6.0

    @property
    def modal(self) -> float:
        """The middle of the core ``(m1 + m2) / 2`` (what the crisp baseline uses)."""
        return (self.m1 + self.m2) / 2.0

    def membership(self, x: float) -> float:
        return _membership(self.corners, x)

    def as_list(self) -> list[float]:
        """``[m1, m2, alpha, beta]``, the scenario and JSON form."""
        return [self.m1, self.m2, self.alpha, self.beta]

    def __add__(self, other: object) -> Trapezoidal:
        if isinstance(other, Triangular):
            other = _as_trapezoid(other)
        if not isinstance(other, Trapezoidal):
            return NotImplemented
        return Trapezoidal(self.m1 + other.m1, self.m2 + other.m2, self.alpha + other.alpha, self.beta + other.beta)

    def __mul__(self, k: object) -> Trapezoidal:
        if isinstance(k, bool) or not isinstance(k, (int, float)):
            return NotImplemented
        _check_finite(k=k)
        if k >= 0:
            return Trapezoidal(k * self.m1, k * self.m2, k * self.alpha, k * self.beta)
        return Trapezoidal(k * self.m2, k * self.m1, -k * self.beta, -k * self.alpha)

    __rmul__ = __mul__

    def __neg__(self) -> Trapezoidal:
        return self * -1

    def __sub__(self, other: object) -> Trapezoidal:
        if not isinstance(other, (Triangular, Trapezoidal)):
            return NotImplemented
        return self + (-other)


Fuzzy = Union[Triangular, Trapezoidal]

#: Each fuzzy class's slot setters, in field order (see :func:`_unpickled`).
_FIELD_SETTERS = {cls: tuple(cls.__dict__[name].__set__ for name in cls.__slots__) for cls in (Triangular, Trapezoidal)}


def _as_trapezoid(a: Triangular) -> Trapezoidal:
    return Trapezoidal(a.m, a.m, a.alpha, a.beta)


def _membership(corners: tuple[float, float, float, float], x: float) -> float:
    a1, a2, a3, a4 = corners
    if a2 <= x <= a3:
        return 1.0
    if a1 < x < a2:
        return (x - a1) / (a2 - a1)
    if a3 < x < a4:
        return (a4 - x) / (a4 - a3)
    return 0.0


def dominates(a: Fuzzy, b: Fuzzy) -> bool:
    """Okada–Soper dominance: every component of ``a`` is <= that of ``b``, and ``a != b``.

    Triangles compare ``(l, m, u)``; when a trapezoid is involved both compare ``(a1, a2, a3, a4)``.
    """
    if isinstance(a, Triangular) and isinstance(b, Triangular):
        ca, cb = a.components, b.components
    else:
        ca, cb = a.corners, b.corners
    return ca != cb and all(x <= y for x, y in zip(ca, cb))


def possibility_leq(a: Fuzzy, b: Fuzzy) -> float:
    """``Poss(A <= B) = sup over u <= v of min(muA(u), muB(v))`` in closed form.

    It is 1 when the core of ``A`` starts at or before the end of the core of ``B``; otherwise it is
    the height where the left side of ``A`` meets the right side of ``B`` (0 if they do not meet).
    """
    a1, a2, _, _ = a.corners
    _, _, b3, b4 = b.corners
    if a2 <= b3:
        return 1.0
    if a1 >= b4:
        return 0.0
    return (b4 - a1) / ((a2 - a1) + (b4 - b3))


def possibility_matrix(numbers: Sequence[Fuzzy]) -> np.ndarray:
    """``P[i, j] = Poss(numbers[i] <= numbers[j])`` for every pair: :func:`possibility_leq` on arrays."""
    corners = np.array([x.corners for x in numbers], dtype=float).reshape(-1, 4)
    a1, a2 = corners[:, 0:1], corners[:, 1:2]
    b3, b4 = corners[:, 2], corners[:, 3]
    with np.errstate(divide="ignore", invalid="ignore"):
        meeting = (b4 - a1) / ((a2 - a1) + (b4 - b3))
    return np.where(a2 <= b3, 1.0, np.where(a1 >= b4, 0.0, meeting))


def as_fuzzy(value: object) -> Fuzzy:
    """A fuzzy number from its list form ``[m, alpha, beta]`` or ``[m1, m2, alpha, beta]``."""
    if isinstance(value, (Triangular, Trapezoidal)):
        return value
    if not isinstance(value, (list, tuple)) or len(value) not in (3, 4):
        raise FuzzyValueError(f"a fuzzy cost is [m, alpha, beta] or [m1, m2, alpha, beta], got {value!r}")
    return Triangular(*value) if len(value) == 3 else Trapezoidal(*value)


def fuzzy_sum(values) -> Fuzzy:
    """The component-wise sum of a non-empty iterable of fuzzy numbers, added left to right."""
    iterator = iter(values)
    try:
        total = next(iterator)
    except StopIteration:
        raise FuzzyValueError("cannot sum an empty sequence of fuzzy numbers") from None
    for value in iterator:
        total = total + value
    return total
