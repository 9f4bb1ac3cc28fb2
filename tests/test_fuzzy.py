"""Fuzzy numbers: validation, arithmetic, GMIR, membership, dominance and possibility."""

import math
import pickle

import pytest
from hypothesis import given
from hypothesis import strategies as st

from planner.errors import FuzzyValueError, PlannerError
from planner.fuzzy import (
    Trapezoidal, Triangular, as_fuzzy, dominates, fuzzy_sum, possibility_leq, possibility_matrix,
)

from _planner_oracles import numeric_possibility

T, Z = Triangular, Trapezoidal


@pytest.mark.parametrize("make, text", [
    (lambda: T(1, -1, 0), "alpha must be >= 0, got -1"),
    (lambda: T(1, 0, -2.5), "beta must be >= 0, got -2.5"),
    (lambda: T(math.inf, 0, 0), "m must be a finite number, got inf"),
    (lambda: T(math.nan, 0, 0), "m must be a finite number, got nan"),
    (lambda: T(True, 0, 0), "m must be a finite number, got True"),
    (lambda: T("3", 0, 0), "m must be a finite number, got '3'"),
    (lambda: Z(5, 4, 0, 0), "need m1 <= m2, got m1=5 > m2=4"),
    (lambda: Z(1, 2, 3, -1), "beta must be >= 0, got -1"),
    (lambda: T.from_lmu(3, 2, 4), "need lower <= modal <= upper, got (3, 2, 4)"),
    (lambda: Z.from_corners(1, 3, 2, 4), "need a1 <= a2 <= a3 <= a4, got (1, 3, 2, 4)"),
    (lambda: as_fuzzy([1, 2]), "got [1, 2]"),
    (lambda: T(1, 0, 0) * math.inf, "k must be a finite number, got inf"),
    (lambda: fuzzy_sum([]), "empty"),
])
def test_invalid_numbers_are_refused_naming_the_value(make, text):
    with pytest.raises(FuzzyValueError) as info:
        make()
    assert text in str(info.value)
    assert isinstance(info.value, (PlannerError, ValueError))


def test_immutable():
    with pytest.raises(AttributeError):
        T(1, 0, 0).m = 2


def test_arithmetic_triangles():
    a, b = T(10, 7, 10), T(5, 1, 2)
    assert a + b == T(15, 8, 12)
    assert a - b == T(5, 9, 11)            # (3 - 7, 10 - 5, 20 - 4)
    assert (a - b).components == (-4, 5, 16)
    assert a * 2 == T(20, 14, 20) == 2 * a
    assert a * -1 == T(-10, 10, 7)         # spreads swap
    assert (a * -0.5).components == (-10, -5, -1.5)
    assert -a == a * -1


def test_arithmetic_trapezoids_and_mixing():
    a, t = Z(2, 4, 1, 3), T(10, 2, 5)
    assert a + t == Z(12, 14, 3, 8) == t + a
    assert a * -2 == Z(-8, -4, 6, 2)
    assert (a * -2).corners == (-14, -8, -4, -2)
    assert (t - a).corners == (8 - 7, 10 - 4, 10 - 2, 15 - 1)
    assert (a - t).corners == (1 - 15, 2 - 10, 4 - 10, 7 - 8)
    assert fuzzy_sum([t, t, a]) == Z(22, 24, 5, 13)


def test_gmir_and_modal():
    assert T.from_lmu(8, 13, 29).gmir == pytest.approx(89 / 6)
    assert Z.from_corners(1, 2, 4, 7).gmir == pytest.approx((1 + 4 + 8 + 7) / 6)
    assert Z(2, 4, 1, 3).modal == 3 and T(5, 1, 1).modal == 5


@pytest.mark.parametrize("number, x, mu", [
    (T(10, 4, 2), 6, 0.0), (T(10, 4, 2), 8, 0.5), (T(10, 4, 2), 10, 1.0), (T(10, 4, 2), 11, 0.5),
    (T(10, 4, 2), 12, 0.0), (T(10, 0, 0), 10, 1.0), (T(10, 0, 0), 10.001, 0.0),
    (Z(2, 4, 1, 2), 1.5, 0.5), (Z(2, 4, 1, 2), 3, 1.0), (Z(2, 4, 1, 2), 5, 0.5), (Z(2, 4, 1, 2), 7, 0.0),
])
def test_membership(number, x, mu):
    assert number.membership(x) == pytest.approx(mu)


def test_dominance():
    assert dominates(T.from_lmu(1, 2, 3), T.from_lmu(1, 2, 4))
    assert not dominates(T.from_lmu(1, 2, 3), T.from_lmu(1, 2, 3))      # equal does not dominate
    assert not dominates(T.from_lmu(0, 2, 5), T.from_lmu(1, 2, 4))      # incomparable
    assert dominates(Z.from_corners(1, 2, 2, 3), Z.from_corners(1, 2, 3, 3))
    assert not dominates(Z.from_corners(1, 2, 4, 5), Z.from_corners(1, 3, 3, 5))
    assert dominates(T(2, 1, 1), Z(2, 3, 1, 1))                          # mixed: four corners


def test_golden_possibilities():
    """Ma, Hu & Zhou 2022, example 1: D = min over the other non-dominated costs."""
    costs = {"1-3-4-5": (8, 13, 29), "1-4-5": (5, 13, 35), "1-2-5": (6, 19, 32), "1-3-5": (18, 22, 27)}
    fuzzy = {k: T.from_lmu(*v) for k, v in costs.items()}
    degree = {k: min(possibility_leq(fuzzy[k], fuzzy[o]) for o in fuzzy if o != k) for k in fuzzy}
    assert degree["1-3-4-5"] == 1 and degree["1-4-5"] == 1
    assert degree["1-2-5"] == pytest.approx(23 / 29) and round(degree["1-2-5"], 4) == 0.7931
    assert degree["1-3-5"] == pytest.approx(0.55)


def _numbers(trapezoid: bool):
    ints = st.integers(0, 30)
    if trapezoid:
        return st.tuples(ints, ints, ints, ints).map(lambda c: Z.from_corners(*sorted(c)))
    return st.tuples(ints, ints, ints).map(lambda c: T.from_lmu(*sorted(c)))


@given(a=st.one_of(_numbers(False), _numbers(True)), b=st.one_of(_numbers(False), _numbers(True)))
def test_possibility_matches_numeric_sup_min(a, b):
    assert possibility_leq(a, b) == pytest.approx(numeric_possibility(a, b), abs=2e-3)


@given(a=_numbers(False), b=_numbers(False), k=st.integers(-5, 5))
def test_sum_and_scalar_are_component_wise(a, b, k):
    assert (a + b).components == tuple(x + y for x, y in zip(a.components, b.components))
    scaled = sorted(k * x for x in a.components)
    assert (a * k).components == pytest.approx(tuple(scaled))
    assert (a + b).gmir == pytest.approx(a.gmir + b.gmir)


@given(st.lists(st.one_of(_numbers(False), _numbers(True)), min_size=1, max_size=6))
def test_possibility_matrix_is_pairwise_possibility(numbers):
    matrix = possibility_matrix(numbers)
    assert matrix.tolist() == [[possibility_leq(a, b) for b in numbers] for a in numbers]


@given(st.floats(-1e6, 1e6), st.floats(0, 1e3), st.floats(0, 1e3), st.floats(0, 1e3))
def test_fuzzy_numbers_survive_pickling(m, alpha, beta, width):
    """Pickled as their fields (unpickling a city-scale network sends 400k of them to each worker)."""
    for number in (Triangular(m, alpha, beta), Trapezoidal(m, m + width, alpha, beta)):
        copy = pickle.loads(pickle.dumps(number, protocol=pickle.HIGHEST_PROTOCOL))
        assert type(copy) is type(number) and copy == number and hash(copy) == hash(number)
        assert copy.corners == number.corners
