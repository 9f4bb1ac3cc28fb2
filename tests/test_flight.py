"""The flight model: fuzzy leg times and energies bound the crisp model; Poss/Nec against a grid.

The crisp model here is written again, scalar and straight from the formulas of planner/flight/power.py's
docstring (Liu et al. 2017), so that the vectorised interval code is checked against an independent
evaluation rather than against itself.
"""

from __future__ import annotations

import math
import random

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planner.flight.aircraft import IRIS_PLUS, M210, Aircraft
from planner.errors import FlightModelError
from planner.flight.model import (
    Wind,
    energy_necessity,
    energy_possibility,
    fuzzy_from_corners,
    leg_flights,
    leg_times,
    route_flight,
)
from planner.fuzzy import Trapezoidal, Triangular
from planner.airspace.legs import Leg, LegKind
from planner.flight.power import GRAVITY


def leg(kind, layer, track, altitudes, cost=None, head_layer=None):
    """A leg as planner.airspace.legs builds it; ``horizontal_m`` is not used by the flight model."""
    return Leg(kind, (layer, 0), (head_layer or layer, 1), tuple(track), altitudes[0], altitudes[1], 0.0, cost)


P, Q, R = (52.0, 21.0), (52.001, 21.0), (52.001, 21.0015)       # Q north of P, R east of Q
LEGS = [
    leg(LegKind.TAKEOFF, "low", (P, P), (0.0, 30.0)),
    leg(LegKind.AIRWAY, "low", (P, Q), (30.0, 30.0), Triangular(111.0, 10.0, 25.0)),
    leg(LegKind.CONNECTOR, "low", (Q, Q), (30.0, 60.0), Triangular(30.0, 3.0, 6.0), head_layer="high"),
    leg(LegKind.AIRWAY, "high", (Q, R), (60.0, 60.0), Trapezoidal(100.0, 104.0, 8.0, 20.0)),
    leg(LegKind.LANDING, "high", (R, R), (60.0, 0.0)),
]


# ---- the crisp model, scalar -------------------------------------------------------------------

def crisp_power_forward(aircraft: Aircraft, airspeed: float) -> float:
    k, w = aircraft.power, aircraft.weight_n
    lift = k.c5 * (airspeed * math.cos(math.radians(k.angle_of_attack_deg))) ** 2
    thrust = math.sqrt((w - lift) ** 2 + (k.c4 * airspeed ** 2) ** 2)
    return (k.k1 / k.k2 + k.c2) * thrust ** 1.5 + k.c4 * airspeed ** 3


def crisp_power_vertical(aircraft: Aircraft, climb: float) -> float:
    k, w = aircraft.power, aircraft.weight_n
    return k.k1 * w * (climb / 2 + math.sqrt((climb / 2) ** 2 + w / k.k2 ** 2)) + k.c2 * w ** 1.5


def crisp_airway(aircraft, layer, length, wind_speed, wind_to_deg, track_deg):
    """(seconds, Wh) of a level leg at the commanded ground speed, slowing when the airspeed saturates."""
    v, vmax = aircraft.cruise_speed(layer), aircraft.max_speed_m_s
    x = math.radians(wind_to_deg - track_deg)
    tail, cross = wind_speed * math.cos(x), wind_speed * math.sin(x)
    airspeed = math.hypot(v - tail, cross)
    ground = v
    if airspeed > vmax:
        airspeed, ground = vmax, tail + math.sqrt(vmax ** 2 - cross ** 2)
    t = length / ground
    return t, crisp_power_forward(aircraft, airspeed) * t / 3600


def crisp_column(aircraft, rise, landing=False):
    if rise >= 0:
        t = rise / aircraft.climb_rate_m_s
        return t, crisp_power_vertical(aircraft, aircraft.climb_rate_m_s) * t / 3600
    down = -rise
    slow = min(down, aircraft.land_alt_low_m) if landing else 0.0
    t_fast, t_slow = (down - slow) / aircraft.descent_rate_m_s, slow / aircraft.land_speed_m_s
    e = (crisp_power_vertical(aircraft, -aircraft.descent_rate_m_s) * t_fast
         + crisp_power_vertical(aircraft, -aircraft.land_speed_m_s) * t_slow)
    return t_fast + t_slow, e / 3600


def cut(number, alpha):
    a1, a2, a3, a4 = number.corners
    return a1 + alpha * (a2 - a1), a4 - alpha * (a4 - a3)


def inside(value, number, alpha, rtol=1e-9):
    lo, hi = cut(number, alpha)
    slack = rtol * max(1.0, abs(value))
    return lo - slack <= value <= hi + slack


# ---- tests ---------------------------------------------------------------------------------------

def test_calm_durations_are_the_fuzzy_length_over_the_ground_speed():
    durations, _ = leg_flights(LEGS, IRIS_PLUS)
    assert durations[0] == Triangular(12.0)                               # 30 m at 2.5 m/s
    assert durations[1].components == pytest.approx((10.1, 11.1, 13.6))  # (101, 111, 136) at 10 m/s
    assert durations[2] == Triangular(12.0)
    assert durations[3].corners == pytest.approx((9.2, 10.0, 10.4, 12.4))
    assert durations[4].m == pytest.approx(50 / 1.5 + 10 / 0.5)           # 50 m at 1.5, the last 10 at 0.5


def test_leg_times_chain_entry_and_exit():
    times = leg_times(None, None, IRIS_PLUS, departure_s=100.0, legs=LEGS)
    assert times[0].entry == Triangular(100.0)
    for before, after in zip(times, times[1:]):
        assert after.entry == before.exit
    for time in times:
        assert time.exit.corners == pytest.approx(tuple(a + b for a, b in zip(time.entry.corners, time.duration.corners)))
    flight = route_flight(None, None, IRIS_PLUS, legs=LEGS)
    assert flight.duration_s.corners == pytest.approx(tuple(c - 100 for c in times[-1].exit.corners))


WINDS = [
    {},
    {"low": Wind(Triangular(4.0, 4.0, 4.0)), "high": Wind(Triangular(6.0, 2.0, 5.0))},
    {"low": Wind(Triangular(3.0, 1.0, 2.0), Triangular(10.0, 20.0, 30.0)),
     "high": Wind(Triangular(8.0, 3.0, 6.0), Triangular(270.0, 15.0, 15.0))},
    {"low": Wind(Triangular(12.0, 2.0, 4.0), Triangular(0.0, 5.0, 5.0))},   # saturates the IRIS+ at 10 m/s
]


@pytest.mark.parametrize("winds", WINDS)
@pytest.mark.parametrize("aircraft", [IRIS_PLUS, M210])
def test_fuzzy_bounds_contain_monte_carlo_flights(winds, aircraft):
    rng = random.Random(12)
    durations, energies = leg_flights(LEGS, aircraft, winds)
    flight = route_flight(None, None, aircraft, winds=winds, legs=LEGS)
    bearings = {1: 0.0, 3: 90.0}
    for _ in range(3000):
        alpha = rng.choice([0.0, 1.0, rng.random()])
        total_t = total_e = 0.0
        for i, item in enumerate(LEGS):
            if item.kind in (LegKind.AIRWAY,):
                layer = item.tail[0]
                wind = winds.get(layer, Wind())
                length = rng.uniform(*cut(item.cost, alpha))
                speed = max(0.0, rng.uniform(*cut(wind.speed_m_s, alpha)))
                origin = rng.uniform(*cut(wind.from_deg, alpha)) if wind.from_deg else rng.uniform(0, 360)
                t, e = crisp_airway(aircraft, layer, length, speed, origin + 180.0, bearings[i])
            else:
                t, e = crisp_column(aircraft, item.altitude_to_m - item.altitude_from_m, item.kind is LegKind.LANDING)
            assert inside(t, durations[i], alpha), (i, alpha, t, durations[i])
            assert inside(e, energies[i], alpha), (i, alpha, e, energies[i])
            total_t, total_e = total_t + t, total_e + e
        assert inside(total_t, flight.duration_s, alpha)
        assert inside(total_e, flight.energy_wh, alpha)


def test_the_model_at_the_modal_values_is_the_crisp_flight():
    winds = {"low": Wind(Triangular(5.0, 2.0, 2.0), Triangular(180.0, 10.0, 10.0))}   # a tailwind on P -> Q
    durations, energies = leg_flights(LEGS[1:2], IRIS_PLUS, winds)
    t, e = crisp_airway(IRIS_PLUS, "low", 111.0, 5.0, 0.0, 0.0)
    assert inside(t, durations[0], 1.0) and inside(e, energies[0], 1.0)
    lo, hi = cut(energies[0], 1.0)
    assert hi - lo < 0.1 * e                                              # the core is tight


def test_wind_at_or_above_the_maximum_airspeed_is_refused():
    with pytest.raises(FlightModelError, match="cannot fly layer .low.: wind up to 20 m/s is not below its maximum airspeed 20"):
        leg_flights(LEGS, IRIS_PLUS, {"low": Wind(Triangular(18.0, 0.0, 2.0))})


def membership(number, x):
    """The membership function on an array, by interpolation between the corners."""
    a1, a2, a3, a4 = number.corners
    return np.interp(x, [a1, a2, a3, a4], [0.0, 1.0, 1.0, 0.0], left=0.0, right=0.0)


@settings(max_examples=300, deadline=None)
@given(st.floats(0, 100), st.floats(0, 50), st.floats(0.5, 50), st.floats(0.5, 50), st.floats(0, 250))
def test_possibility_and_necessity_against_a_sup_min_grid(start, core, left, right, capacity):
    energy = fuzzy_from_corners(start, start + left, start + left + core, start + left + core + right)
    grid = np.linspace(-10, 400, 82001)                                    # steps of 0.005
    mu = membership(energy, grid)
    below = grid <= capacity
    poss = mu[below].max(initial=0.0)                                     # sup over u <= C of min(mu_E(u), 1)
    nec = 1.0 - mu[~below].max(initial=0.0)                               # 1 - Poss(E > C)
    assert energy_possibility(energy, capacity) == pytest.approx(poss, abs=0.011)
    assert energy_necessity(energy, capacity) == pytest.approx(nec, abs=0.011)


def test_possibility_and_necessity_of_a_crisp_energy():
    assert energy_possibility(Triangular(5.0), 5.0) == 1.0 and energy_necessity(Triangular(5.0), 5.0) == 1.0
    assert energy_possibility(Triangular(5.0), 4.9) == 0.0 and energy_necessity(Triangular(5.0), 4.9) == 0.0


def test_weight_is_mass_times_gravity():
    assert IRIS_PLUS.weight_n == pytest.approx(1.282 * GRAVITY)
