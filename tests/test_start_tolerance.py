"""The plan holds for late starts: every flight of a deconflicted plan may start up to
START_TOLERANCE_S after its departure (the gateway's and ArduPilot's start, docs/deconfliction.md),
checked by the independent counter with the flights' physical takeoff times and shifted departures."""

from __future__ import annotations

import random

import pytest

from _conflict_counter import count_conflicts
from _deconflict_fixtures import counter_flights
from planner.fuzzy import Trapezoidal, Triangular
from zsp.deconfliction import START_TOLERANCE_S, deconflict_scenario, later_takeoff
from zsp.scenario import load_scenario


def _scenario():
    nodes = [{"id": f"{r}-{c}", "lat": 21.88 + r * 0.004, "lon": -102.29 + c * 0.004} for r in range(3) for c in range(3)]
    arcs = [{"from": f"{r}-{c}", "to": f"{r}-{c + 1}", "bidirectional": True} for r in range(3) for c in range(2)]
    arcs += [{"from": f"{r}-{c}", "to": f"{r + 1}-{c}", "bidirectional": True} for r in range(2) for c in range(3)]
    trips = [("0-0", "0-2"), ("0-2", "0-0"), ("0-0", "2-2"), ("2-2", "0-0"), ("2-0", "0-2"), ("0-1", "2-1"),
             ("2-1", "0-1"), ("1-0", "1-2"), ("1-2", "1-0"), ("0-0", "0-2")]
    drones = [{"id": f"d{i}", "system_id": i + 1, "origin": a, "destination": b, "departure_s": 3.0 * i}
              for i, (a, b) in enumerate(trips)]
    return load_scenario({
        "name": "grid", "layers": [{"name": "low", "altitude_m": 100}, {"name": "high", "altitude_m": 175}],
        "network": {"nodes": nodes, "arcs": arcs},
        "connectors": [{"node": n["id"], "from_layer": "low", "to_layer": "high", "cost": [75, 0, 0]} for n in nodes],
        "uncertainty": {"model": "proportional", "alpha": 0.1, "beta": 0.2}, "drones": drones,
        "deconfliction": {"start_time": "2026-12-16T17:00:00Z"}})


def test_later_takeoff_moves_every_cut_upper_end_by_the_tolerance_only():
    for duration in (Triangular(10.0, 1.0, 2.0), Trapezoidal(10.0, 11.0, 1.0, 2.0)):
        [wide] = later_takeoff([duration], 0.5)
        for level in (0.0, 0.1, 0.5, 1.0):
            spread = 1.0 - level
            m1, m2 = (duration.m, duration.m) if isinstance(duration, Triangular) else (duration.m1, duration.m2)
            assert wide.m1 - spread * wide.alpha == pytest.approx(m1 - spread * duration.alpha)
            assert wide.m2 + spread * wide.beta == pytest.approx(m2 + spread * duration.beta + 0.5)


def _physical(durations):
    """The takeoff as the flight model gives it: the tolerance taken off again."""
    first = durations[0]
    a1, a2, a3, a4 = first.corners
    return (Trapezoidal.from_corners(a1, a2, a3 - START_TOLERANCE_S, a4 - START_TOLERANCE_S), *durations[1:])


def test_every_start_up_to_the_tolerance_late_keeps_the_plan_conflict_free():
    result, _ = deconflict_scenario(_scenario())
    assert len(result.placed) == 10
    sep, level = result.settings.separation, result.settings.conflict_possibility
    flights = counter_flights(result)
    exact = [(i, legs, _physical(durations), t0, hovers) for i, legs, durations, t0, hovers, _ in flights]
    assert count_conflicts(exact, sep.horizontal_m, sep.vertical_m, level)["total"] == 0
    rng = random.Random(13)
    for shifts in ([START_TOLERANCE_S] * len(exact), [rng.uniform(0, START_TOLERANCE_S) for _ in exact],
                   [rng.choice((0.0, START_TOLERANCE_S)) for _ in exact]):
        late = [(i, legs, durations, t0 + shift, hovers)
                for (i, legs, durations, t0, hovers), shift in zip(exact, shifts)]
        assert count_conflicts(late, sep.horizontal_m, sep.vertical_m, level)["total"] == 0
    # and the counter sees a start later than that: the tolerance is what the plan holds, no more
    beyond = [count_conflicts([(i, legs, durations, t0 + (START_TOLERANCE_S + 0.1 if k == j else 0.0), hovers)
                               for k, (i, legs, durations, t0, hovers) in enumerate(exact)],
                              sep.horizontal_m, sep.vertical_m, level)["total"] for j in range(len(exact))]
    assert any(beyond)
