"""A placed flight's energy: its route's, plus its hovers' at the power of holding position, against its battery.

A flight's energy is the fuzzy sum of its route's (the flight model's, takeoff to touchdown) and of
every hover ``w_k`` after leg ``k`` at the power of holding position on that leg's layer, in its
wind (:func:`planner.flight.hover.holding_power_w`): ``E = E_route + Σ w_k P_k / 3600`` Wh. A
placement must keep ``Nec(E <= C) >= min_necessity``, the threshold plain ``zsp plan`` sends a route
with (``flight.min_energy_necessity``; :func:`planner.flight.model.energy_necessity`). Since
``Nec(E <= C) = (C - a3) / (a4 - a3)`` between the core's and the support's upper ends, and the hovers
add ``Σ w_k p3_k`` and ``Σ w_k p4_k`` to those ends, the condition is linear in the hovers:

    Σ w_k (p3_k + n (p4_k - p3_k)) / 3600  <=  C - a3 - n (a4 - a3)        (n = min_necessity > 0)

:meth:`Battery.hover_limits` gives the two sides to the search. With ``n = 0`` every energy passes, as
it does for a plain plan. Waiting on the ground before the departure costs nothing here: the vehicle
waits there disarmed (the gateway arms an ArduPilot ``arm_lead_s``, 3 s, before its departure, at
idle on the ground, as it does for any mission: the plain plan does not count it either).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

from planner.flight.aircraft import Aircraft
from planner.flight.hover import holding_power_w
from planner.flight.flown import MissionTimes
from planner.flight.model import CALM, Wind, energy_necessity, energy_possibility, route_flight
from planner.flight.table import annotate_routes
from planner.errors import FlightModelError
from planner.fuzzy import Fuzzy, Triangular

__all__ = ["Battery", "J_PER_WH"]

J_PER_WH = 3600.0
#: Wh kept back from the hover budget, so that rounding in the sums can never let the energy's
#: necessity fall below the threshold that exact arithmetic keeps.
_ROUNDING_WH = 1e-9


@dataclass(frozen=True, eq=False)
class Battery:
    """One aircraft type's battery in the scenario's ``winds``, and the ``min_necessity`` of
    ``Nec(E <= C)`` a placement must reach (``C`` its usable energy, :attr:`Aircraft.usable_wh`)."""

    aircraft: Aircraft
    min_necessity: float = 1.0
    winds: Mapping[str, Wind] = field(default_factory=dict)
    times: MissionTimes | None = None          # the autopilot's times and energies (planner.flight.flown)
    _powers: dict = field(default_factory=dict, init=False, repr=False)

    @property
    def usable_wh(self) -> float:
        return self.aircraft.usable_wh

    def holding_power_w(self, layer: str) -> Fuzzy:
        """The fuzzy power of holding position on ``layer`` (W), computed once per layer."""
        if layer not in self._powers:
            self._powers[layer] = holding_power_w(self.aircraft, self.winds.get(layer, CALM))
        return self._powers[layer]

    def route_energies(self, network, routes: Sequence) -> list[Fuzzy | None]:
        """Each route's fuzzy energy (Wh, takeoff to touchdown), ``None`` for one the aircraft cannot fly."""
        flights = annotate_routes(network, routes, self.aircraft, self.winds, times=self.times)
        return [None if isinstance(flight, FlightModelError) else flight.energy_wh for flight in flights]

    def legs_energy(self, legs: Sequence) -> Fuzzy:
        """The fuzzy energy (Wh) of a whole route's ``legs``, as :meth:`route_energies` gives it."""
        return route_flight(None, None, self.aircraft, winds=self.winds, legs=legs, times=self.times).energy_wh

    def hover_energy_wh(self, legs: Sequence, hovers: Sequence[float]) -> Fuzzy:
        """The fuzzy energy (Wh) of ``hovers`` (seconds after each of ``legs``), each at its layer's power."""
        energy: Fuzzy = Triangular(0.0)
        for leg, wait in zip(legs, hovers):
            if wait:
                energy = energy + self.holding_power_w(leg.head[0]) * (float(wait) / J_PER_WH)
        return energy

    def possibility(self, energy: Fuzzy) -> float:
        """``Poss(E <= C)``."""
        return energy_possibility(energy, self.usable_wh)

    def necessity(self, energy: Fuzzy) -> float:
        """``Nec(E <= C)``."""
        return energy_necessity(energy, self.usable_wh)

    def within(self, energy: Fuzzy) -> bool:
        """Whether ``energy`` may be flown: ``Nec(E <= C)`` reaches the threshold."""
        return self.necessity(energy) >= self.min_necessity

    def hover_limits(self, route_energy: Fuzzy, legs: Sequence, points: Sequence[int]) -> tuple[float, tuple[float, ...]]:
        """``(budget_wh, wh_per_s)``: what the hovers after the legs ``points`` may spend together, and what
        a second of each costs against it (the module docstring's inequality); the budget is negative
        when the route alone does not pass, infinite when the threshold is 0."""
        n = self.min_necessity
        if n <= 0:
            return math.inf, tuple(0.0 for _ in points)
        _, _, a3, a4 = route_energy.corners
        rates = []
        for k in points:
            _, _, p3, p4 = self.holding_power_w(legs[k].head[0]).corners
            rates.append((p3 + n * (p4 - p3)) / J_PER_WH)
        return self.usable_wh - a3 - n * (a4 - a3) - _ROUNDING_WH, tuple(rates)

    def shortfall(self, label: str, energy: Fuzzy) -> str:
        """Why ``energy`` (of the route ``label``) may not be flown, as the plain plan says it."""
        return (f"{label} needs {energy.lower:.1f} to {energy.upper:.1f} Wh, Nec(E <= C) = {self.necessity(energy):.2f} "
                f"< {self.min_necessity:g}, and aircraft {self.aircraft.name!r} has {self.usable_wh:.1f} Wh usable")
