"""Power model and bundled aircraft: hand-computed values, published figures, monotonicity."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from planner.flight.aircraft import BUNDLED, DEFAULT_AIRCRAFT, IRIS_PLUS, M210, Aircraft
from planner.errors import FlightModelError
from planner.flight.model import Wind, leg_flights
from planner.fuzzy import Triangular
from planner.airspace.legs import LegKind
from planner.flight.power import (
    LIU_2017_IRIS_PLUS,
    forward_power,
    forward_power_range,
    hover_power,
    momentum_hover_power,
    vertical_power,
)
from tests.test_flight import LEGS, leg

IRIS_WEIGHT = 1.282 * 9.80665      # 12.57213 N


def test_hover_power_by_hand():
    # W^1.5 = 12.57213 * 3.545720 = 44.5773; c1 + c2 = 0.8554 / 0.3051 + 0.3177 = 3.121371
    assert float(hover_power(IRIS_WEIGHT, LIU_2017_IRIS_PLUS)) == pytest.approx(139.142, abs=0.01)


def test_climb_power_by_hand():
    # W / k2^2 = 135.0593; sqrt(1.25^2 + 135.0593) = 11.68853; k1 W = 10.75420;
    # 10.75420 * (1.25 + 11.68853) + 0.3177 * 44.5773 = 139.1434 + 14.1622
    assert float(vertical_power(IRIS_WEIGHT, 2.5, LIU_2017_IRIS_PLUS)) == pytest.approx(153.306, abs=0.01)


def test_forward_power_by_hand():
    # lift 0.0279 * 100 * cos(10 deg)^2 = 2.705871, drag 0.0296 * 100 = 2.96;
    # T = sqrt((12.57213 - 2.705871)^2 + 2.96^2) = 10.30072; 3.121371 * T^1.5 + 0.0296 * 10^3 = 103.192 + 29.6
    assert float(forward_power(IRIS_WEIGHT, 10.0, LIU_2017_IRIS_PLUS)) == pytest.approx(132.79, abs=0.01)
    assert float(forward_power(IRIS_WEIGHT, 0.0, LIU_2017_IRIS_PLUS)) == pytest.approx(139.142, abs=0.01)


def test_momentum_theory_hover_power_by_hand_and_against_liu():
    # Dorling et al. (2017): (m g)^1.5 / sqrt(2 rho n pi r^2), r = 9.5 in / 2 = 0.12065 m:
    # 2 * 1.225 * 4 * pi * 0.12065^2 = 0.448150; 44.5773 / sqrt(0.448150) = 66.589 W
    ideal = float(momentum_hover_power(1.282, 4, IRIS_PLUS.rotor_radius_m))
    assert ideal == pytest.approx(66.589, abs=0.01)
    for aircraft in BUNDLED.values():
        k, w = aircraft.power, aircraft.weight_n
        induced = float(hover_power(w, k)) - k.c2 * w ** 1.5
        figure_of_merit = float(momentum_hover_power(aircraft.mass_kg, aircraft.rotors, aircraft.rotor_radius_m)) / induced
        assert 0.4 <= figure_of_merit <= 0.8, (aircraft.name, figure_of_merit)   # small rotors: 0.4-0.8


@pytest.mark.parametrize("payload, published_min", [(0.0, 38.0), (6.14 - 4.57, 24.0)])
def test_m210_hover_endurance_is_within_ten_percent_of_djis(payload, published_min):
    aircraft = dataclasses.replace(M210, payload_kg=payload)
    minutes = aircraft.battery_wh / float(hover_power(aircraft.weight_n, aircraft.power)) * 60
    assert minutes == pytest.approx(published_min, rel=0.10)


def test_power_range_encloses_a_fine_sweep():
    for lo, hi in [(0.0, 20.0), (6.0, 9.0), (12.6, 13.4), (3.0, 3.0)]:
        sweep = forward_power(IRIS_WEIGHT, np.linspace(lo, hi, 2001), LIU_2017_IRIS_PLUS)
        p_lo, p_hi = forward_power_range(IRIS_WEIGHT, lo, hi, LIU_2017_IRIS_PLUS)
        assert p_lo <= sweep.min() + 1e-9 and sweep.max() <= p_hi + 1e-9


def gmir_totals(aircraft, legs, winds=None):
    durations, energies = leg_flights(legs, aircraft, winds)
    return sum(d.gmir for d in durations), sum(e.gmir for e in energies), energies


def test_more_payload_more_energy_same_time():
    results = [gmir_totals(dataclasses.replace(IRIS_PLUS, payload_kg=p), LEGS) for p in (0.0, 0.2, 0.4)]
    assert results[0][0] == pytest.approx(results[1][0]) == pytest.approx(results[2][0])
    assert results[0][1] < results[1][1] < results[2][1]


def test_more_headwind_more_energy_and_never_less_time():
    airway = [leg(LegKind.AIRWAY, "low", ((52.0, 21.0), (52.01, 21.0)), (30.0, 30.0), Triangular(1112.0, 50.0, 100.0))]
    north = Triangular(0.0, 5.0, 5.0)                     # blowing from the north: a headwind going north
    results = [gmir_totals(IRIS_PLUS, airway, {"low": Wind(Triangular(s, 1.0, 1.0), north)}) for s in (1, 4, 8, 12, 15)]
    times = [r[0] for r in results]
    energies = [r[1] for r in results]
    assert all(a < b for a, b in zip(energies, energies[1:])), energies
    assert all(a <= b + 1e-9 for a, b in zip(times, times[1:])), times
    assert times[-1] > times[0] * 1.05                     # past 10 m/s of headwind the IRIS+ slows over ground
    upper = [r[2][0].upper for r in results]
    assert all(a < b for a, b in zip(upper, upper[1:]))


def test_higher_climb_more_energy_and_time():
    results = []
    for top in (40.0, 60.0, 100.0):
        legs = list(LEGS)
        legs[2] = leg(LegKind.CONNECTOR, "low", legs[2].track, (30.0, top), legs[2].cost, head_layer="high")
        legs[3] = leg(LegKind.AIRWAY, "high", legs[3].track, (top, top), legs[3].cost)
        legs[4] = leg(LegKind.LANDING, "high", legs[4].track, (top, 0.0))
        results.append(gmir_totals(IRIS_PLUS, legs))
    assert results[0][0] < results[1][0] < results[2][0]
    assert results[0][1] < results[1][1] < results[2][1]


def test_bundled_types_and_default():
    assert DEFAULT_AIRCRAFT in BUNDLED
    assert IRIS_PLUS.battery_wh == pytest.approx(56.61)
    assert IRIS_PLUS.usable_wh == pytest.approx(56.61 * 0.8)
    assert M210.battery_wh == pytest.approx(349.2)
    assert 4.0 <= M210.mass_kg <= 5.0 and 0.9 <= IRIS_PLUS.mass_kg <= 1.5


@pytest.mark.parametrize("change, message", [
    ({"empty_mass_kg": 0.0}, "empty_mass_kg must be a number > 0, got 0.0"),
    ({"payload_kg": 1.0}, "exceeds the maximum takeoff mass 1.682 kg"),
    ({"reserve_fraction": 1.0}, "reserve_fraction must be below 1"),
    ({"cruise_speed_m_s": 25.0}, "cruise_speed_m_s 25 m/s is above max_speed_m_s 20 m/s"),
    ({"layer_speeds_m_s": {"high": -1.0}}, "layer_speeds_m_s['high'] must be a number > 0"),
    ({"battery_wh": float("nan")}, "battery_wh must be a number > 0, got nan"),
])
def test_aircraft_validation_names_the_field_and_value(change, message):
    with pytest.raises(FlightModelError, match=message.replace("[", r"\[").replace("]", r"\]")):
        dataclasses.replace(IRIS_PLUS, **change)


def test_layer_speeds():
    aircraft = dataclasses.replace(IRIS_PLUS, layer_speeds_m_s={"high": 14.0})
    assert aircraft.cruise_speed("high") == 14.0 and aircraft.cruise_speed("low") == 10.0
    assert hash(aircraft) == hash(dataclasses.replace(IRIS_PLUS, layer_speeds_m_s=(("high", 14.0),)))
    assert isinstance(aircraft, Aircraft)
