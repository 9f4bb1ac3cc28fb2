"""What the autopilots' mission times share (:mod:`planner.flight.flown` for ArduCopter,
:mod:`planner.flight.flown_px4` for PX4): a route's legs, the constant-speed model's modal time of each
(the shift's reference), the shifted fuzzy durations, and the energy of the time the autopilot adds."""

from __future__ import annotations

import math
from collections.abc import Collection, Mapping, Sequence

import numpy as np

from planner.airspace.legs import Leg, LegBuilder, LegKind
from planner.errors import FlightModelError
from planner.flight.aircraft import Aircraft
from planner.flight.hover import holding_power_w
from planner.flight.model import CALM, Wind, _column, fuzzy_from_corners, leg_flights
from planner.fuzzy import Fuzzy

__all__ = ["AutopilotTimes", "modal"]


class AutopilotTimes:
    """Leg times of routes over one ``network`` for one ``aircraft``, as an autopilot flies the missions
    (the subclass's :meth:`shifts`), with the waypoint ``tolerance_m`` the missions are built with."""

    def __init__(self, network, aircraft: Aircraft, tolerance_m: float) -> None:
        self.network, self.aircraft, self.tolerance_m = network, aircraft, float(tolerance_m)
        self._legs = LegBuilder(network)
        self._powers: dict[tuple, tuple[float, float, float, float]] = {}
        self._constants: dict[tuple, float] = {}

    def legs(self, route) -> tuple[Leg, ...]:
        """The legs of a route (a Route or its nodes), as :func:`planner.airspace.legs.route_legs` builds them."""
        return self._legs(route)

    def shifts(self, legs: Sequence[Leg], hover_after: Collection[int] = (), stops: Collection[int] = ()
               ) -> np.ndarray:
        """Corners ``(n_legs, 4)`` to add to the constant-speed durations of a route's ``legs``, where
        ``hover_after`` are the legs after which the drone may hover (a stop, or not) and ``stops``
        those after which it always stops."""
        raise NotImplementedError

    def shifted(self, legs: Sequence[Leg], durations: Sequence[Fuzzy], hover_after: Collection[int] = (),
                stops: Collection[int] = ()) -> list[Fuzzy]:
        """``durations`` (the constant-speed model's, per leg of a whole route) as the autopilot flies
        them: each shifted by :meth:`shifts`."""
        base = np.array([d.corners for d in durations], dtype=float)
        return [fuzzy_from_corners(*row) for row in (base + self.shifts(legs, hover_after, stops)).tolist()]

    def energy_shifts(self, legs: Sequence[Leg], shifts: np.ndarray, winds: Mapping[str, Wind] | None = None
                      ) -> np.ndarray:
        """Corners ``(n_legs, 4)`` (Wh) to add to the constant-speed energies of a route's ``legs``: the
        time the autopilot takes beyond the constant-speed model (its :meth:`shifts`, where positive)
        at the power of holding position on the leg's layer in its wind (:mod:`planner.flight.hover`).

        The extra time is spent accelerating out of stops, slowing into corners and settling, at
        speeds between hovering and cruising; for a multirotor's power curve, highest at the hover
        end, that charges it at the hover end (the power to accelerate itself is not counted). NaN
        on a layer whose wind the aircraft cannot hold against.
        """
        extra = np.clip(shifts, 0.0, None)
        power = np.array([self._holding(leg.tail[0], winds or {}) for leg in legs]).reshape(len(legs), 4)
        return extra * power / 3600.0

    def _holding(self, layer: str, winds: Mapping[str, Wind]) -> tuple[float, float, float, float]:
        wind = winds.get(layer, CALM)
        key = (layer, wind)
        if key not in self._powers:
            try:
                self._powers[key] = holding_power_w(self.aircraft, wind).corners
            except FlightModelError:
                self._powers[key] = (math.nan,) * 4
        return self._powers[key]

    def constant_s(self, leg: Leg) -> float:
        """The constant-speed model's modal time of a leg in calm air (:mod:`planner.flight.model`): a
        takeoff or landing column, a connector's column, or an arc's modal cost in metres at the layer's
        cruise speed."""
        key = (leg.kind, leg.tail, leg.head, leg.altitude_from_m, leg.altitude_to_m)
        if key not in self._constants:
            if leg.kind in (LegKind.TAKEOFF, LegKind.LANDING):
                value = modal(leg_flights([leg], self.aircraft)[0][0])
            elif leg.kind is LegKind.CONNECTOR:
                value = float(_column(np.array([leg.altitude_to_m - leg.altitude_from_m]), np.zeros(1, dtype=bool),
                                      self.aircraft)[0][0])
            else:
                a1, a2, a3, a4 = leg.cost.corners
                value = 0.5 * (a2 + a3) / self.aircraft.cruise_speed(leg.tail[0])
            self._constants[key] = value
        return self._constants[key]


def modal(value: Fuzzy) -> float:
    """The middle of a fuzzy number's core."""
    a1, a2, a3, a4 = value.corners
    return 0.5 * (a2 + a3)
