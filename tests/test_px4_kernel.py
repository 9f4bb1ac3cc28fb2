"""planner.flight._px4_kernel (PX4's mission loop, compiled) flies as the pure-Python model did.

1. The oracle is frozen: tests/data/px4_reference.json holds 160 drawn missions and what the
   pure-Python model (main before the loop was compiled) flew for them, every time of the flight and
   the track at 3,963 instants (tests/_px4_reference.py drew them). The compiled model must give the same
   to floating-point precision (measured: bit for bit, on the machine the file was written on).
2. The one operation the port re-implements rather than calls: Python's ``math.hypot``, whose own
   rounding the model's floats carry (the C library's ``hypot`` differs from it in the last bit about
   once in 170 pairs, enough to move a waypoint's reach by a 10 ms step).
"""

from __future__ import annotations

import json
import math
import sys

import pytest
from hypothesis import given, settings, strategies as st

from _px4_reference import REFERENCE, fly
from planner.flight._px4_kernel import py_hypot

CASES = json.loads(REFERENCE.read_text())
TIMES = ("liftoff_s", "takeoff_s", "descent_start_s", "touchdown_s", "landed_s", "disarmed_s")


@pytest.mark.parametrize("case", CASES, ids=[f"mission-{k}" for k in range(len(CASES))])
def test_the_compiled_loop_flies_every_frozen_mission_as_the_python_model_did(case):
    frozen, flight = case["flown"], fly(case)
    assert flight.reached_s == pytest.approx(frozen["reached_s"], abs=1e-9, rel=0)
    assert flight.leg_s == pytest.approx(frozen["leg_s"], abs=1e-9, rel=0)
    assert [getattr(flight, name) for name in TIMES] == pytest.approx([frozen[name] for name in TIMES], abs=1e-9,
                                                                      rel=0)
    for t, (*position_velocity, heading) in zip(frozen["track_t"], frozen["track"]):
        position, velocity, flown_heading = flight.track.at(t)
        assert [*position, *velocity] == pytest.approx(position_velocity, abs=1e-9, rel=0), t
        assert flown_heading == pytest.approx(heading, abs=1e-9, rel=0), t


def test_the_frozen_missions_reach_what_the_loop_branches_on():
    """The draw is not degenerate: holds, columns, per-point radii, speeds above MPC_XY_VEL_MAX, other parameters."""
    assert len(CASES) == 160
    assert sum(any(h > 0 for h in case["holds"]) for case in CASES) > 40
    assert sum(case["params"] != {} for case in CASES) > 40
    assert sum(case["radii"] is not None for case in CASES) > 40
    fast = [case["speeds"] is not None and any(s is not None and s > 12 for s in case["speeds"]) for case in CASES]
    assert sum(fast) > 10
    columns = [any(p[:2] == q[:2] and p[2] != q[2] for p, q in zip(case["points"][2:-2], case["points"][3:-1]))
               for case in CASES]
    assert sum(columns) > 20


finite = st.floats(allow_nan=False, allow_infinity=False)


@settings(max_examples=2000, deadline=None)
@given(x=finite, y=finite | st.just(0.0) | st.floats(-1e-300, 1e-300))
def test_the_kernel_hypot_is_pythons(x, y):
    expected = math.hypot(x, y)
    if sys.version_info < (3, 12):                        # CPython 3.11's vector_norm, which the kernel ports
        assert py_hypot(x, y) == expected
    else:                                                 # 3.12 rewrote it with fma(): both within one ulp
        assert abs(py_hypot(x, y) - expected) <= math.ulp(expected)


def test_the_kernel_hypot_keeps_pythons_special_values():
    assert math.isinf(py_hypot(math.inf, math.nan)) and math.isinf(py_hypot(-1.0, -math.inf))
    assert math.isnan(py_hypot(math.nan, 1.0))
    assert py_hypot(0.0, -0.0) == 0.0 and py_hypot(5e-324, 5e-324) == math.hypot(5e-324, 5e-324)
