"""Holding position: the power a multirotor draws to stay over one point of a layer, in its wind.

To stay over the ground in a wind of speed ``s`` the aircraft flies into it at airspeed ``s``, so it
draws the level forward-flight power of Liu et al. (2017) at that airspeed
(:func:`planner.flight.power.forward_power`); in calm air that is the hover power ``(c1 + c2)
W^(3/2)`` exactly (:func:`planner.flight.power.hover_power`), and the wind's direction does not
matter. At every α of :data:`planner.flight.model.LEVELS` the power over the wind speed's α-cut is
bounded exactly (:func:`planner.flight.power.forward_power_range`) and the bounds are folded into
the trapezoid that encloses them, as the airway legs' energies are (:mod:`planner.flight.model`):
every crisp hover whose wind lies in its α-cut draws a power in the result's α-cut. Holding
position costs more than a calm hover once the wind is strong (the IRIS+: 133 W at 10 m/s, 188 W at
15 m/s, against 139 W).
"""

from __future__ import annotations

import numpy as np

from planner.errors import FlightModelError
from planner.flight.aircraft import Aircraft
from planner.flight.model import CALM, LEVELS, Wind, _fold, fuzzy_from_corners
from planner.flight.power import forward_power_range
from planner.fuzzy import Fuzzy

__all__ = ["holding_power_w"]


def holding_power_w(aircraft: Aircraft, wind: Wind = CALM) -> Fuzzy:
    """The fuzzy power (W) ``aircraft`` draws holding its position in ``wind`` (see the module docstring).

    A wind that may reach the aircraft's maximum airspeed cannot be held against: a
    :class:`~planner.errors.FlightModelError`.
    """
    low, modal, high = wind.speed_m_s.components
    if high >= aircraft.max_speed_m_s:
        raise FlightModelError(f"aircraft {aircraft.name!r} cannot hold its position: wind up to {high:g} m/s is not "
                               f"below its maximum airspeed {aircraft.max_speed_m_s:g} m/s")
    rest = 1.0 - LEVELS[None, :]
    slowest, fastest = modal - rest * (modal - low), modal + rest * (high - modal)
    p_lo, p_hi = forward_power_range(aircraft.weight_n, slowest, fastest, aircraft.power)
    ones = np.ones_like(p_lo)
    return fuzzy_from_corners(*_fold(p_lo, ones, p_hi, ones)[0].tolist())
