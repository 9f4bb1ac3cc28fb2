"""The plan's flight times as PX4 flies the route's mission (:mod:`planner.flight.px4`).

PX4's trajectory carries its speed from one waypoint to the next (the navigator moves the triplet on
while the vehicle is still ``NAV_ACC_RAD`` short of the waypoint), so a leg's time depends on every leg
before it that did not end at rest (nor does a stop cut the mission exactly: the trajectory held there
ends within 0.1 mm and 0.1 mm/s of rest, not at it, and the next leg starts from that state and that
clock); :class:`Px4MissionTimes` therefore flies each route's whole mission
(:func:`planner.flight.px4.fly_path` over the waypoints ``missions.build`` writes,
:func:`planner.airspace.waypoints.flight_points_and_heads`) once, and gives each leg the time from the
previous leg's last waypoint reached to its own (the takeoff: from the ``MAV_CMD_MISSION_START`` that
arms the vehicle at its departure, :mod:`gateway.start`, so with PX4's ``COM_SPOOLUP_TIME`` spool-up
first, ``TakeoffHandling``, to the first waypoint, straight above the origin; the landing: to the
touchdown), shifted from the constant-speed model's modal time; the fuzzy spreads stay the
constant-speed model's (arc lengths, wind). Where the drone may hover after a leg, that waypoint is
flown both through and as a stop (held until the vehicle rests), and each leg gets the range of the
two flights.

No PX4 SITL has been flown against the plan (docs/calibration/px4.md), so there are no calibrated lags:
what the model does not see (the vehicle lagging its trajectory, the turns' paths) is not in the spreads.
"""

from __future__ import annotations

from collections.abc import Collection, Sequence

import numpy as np

from planner.airspace.geo import LocalProjection
from planner.airspace.legs import Leg
from planner.airspace.waypoints import flight_points_and_heads
from planner.flight.aircraft import Aircraft
from planner.flight.mission_base import AutopilotTimes
from planner.flight.px4 import PX4_DEFAULTS, Px4Parameters, fly_path
from planner.flight.vehicle import vehicle_parameters

__all__ = ["Px4MissionTimes", "HOVER_SETTLE_S"]

#: s, how long a possible hover is held in the stopping flight: enough for the trajectory to come to rest
#: (its approach to a stop decays with ``MPC_JERK_AUTO / (2 MPC_ACC_HOR)``, 0.67/s by default); the
#: hold itself is not counted in the leg.
HOVER_SETTLE_S = 30.0


class Px4MissionTimes(AutopilotTimes):
    """PX4's leg times for routes of one network, aircraft and waypoint tolerance.

    ``params`` are the vehicle's (default: PX4's), with the aircraft type's climb, descent and landing
    rates and landing height as ``MPC_Z_V_AUTO_UP``, ``MPC_Z_V_AUTO_DN`` (and ``MPC_Z_VEL_MAX_DN``),
    ``MPC_LAND_SPEED`` and ``MPC_LAND_ALT2`` (the constant-speed model's meaning of them), then the type's
    own ``autopilot`` parameters (:func:`~planner.flight.vehicle.vehicle_parameters`, which the upload sets on
    the vehicle); each leg's horizontal speed is its layer's cruise speed (the missions'
    ``DO_CHANGE_SPEED``), each waypoint's acceptance radius ``radius_m`` (the missions' ``param2``, which
    a multicopter flies by; ``None``: ``NAV_ACC_RAD``).
    """

    def __init__(self, network, aircraft: Aircraft, tolerance_m: float, params: Px4Parameters = PX4_DEFAULTS, *,
                 radius_m: float | None = None) -> None:
        super().__init__(network, aircraft, tolerance_m)
        self.radius_m = radius_m
        self.params = Px4Parameters.from_parameters(dict(vehicle_parameters(aircraft, "px4")), base=params)
        self._flown: dict[tuple, np.ndarray] = {}

    def shifts(self, legs: Sequence[Leg], hover_after: Collection[int] = (), stops: Collection[int] = ()
               ) -> np.ndarray:
        """Corners ``(n_legs, 4)``: each leg's time in the flights of the whole mission less its
        constant-speed modal time (fast corners from the faster flight, slow from the slower), held
        at ``stops`` in both."""
        always = tuple(sorted(k for k in stops if 0 <= k < len(legs) - 1))
        held = tuple(sorted(k for k in {*hover_after, *always} if 0 <= k < len(legs) - 1))
        through = self.leg_seconds(legs, always)
        stopped = self.leg_seconds(legs, held) if held != always else through
        constant = np.array([self.constant_s(leg) for leg in legs])
        fast, slow = np.minimum(through, stopped) - constant, np.maximum(through, stopped) - constant
        return np.column_stack([fast, fast, slow, slow])

    def leg_seconds(self, legs: Sequence[Leg], stops: tuple[int, ...] = ()) -> np.ndarray:
        """Each leg's time (s) as PX4 flies the route's mission, holding at the head of the legs ``stops``
        (the holds not counted)."""
        key = (tuple(legs), stops)
        if key not in self._flown:
            self._flown[key] = self._fly(legs, stops)
        return self._flown[key]

    def _fly(self, legs: Sequence[Leg], stops: tuple[int, ...]) -> np.ndarray:
        takeoff, *flown, landing = legs
        origin = takeoff.track[0]
        points, heads = flight_points_and_heads(flown, origin, takeoff.altitude_to_m, self.tolerance_m,
                                                self.network.volumes)
        xy = LocalProjection(*origin).to_xy([p[:2] for p in points])
        path = [(0.0, 0.0, takeoff.altitude_from_m), (0.0, 0.0, takeoff.altitude_to_m)]
        path += [(x, y, p[2]) for (x, y), p in zip(xy, points)] + [(*xy[-1], landing.altitude_to_m)]
        speeds = [self.aircraft.cruise_speed(flown[0].tail[0] if flown else takeoff.head[0])] * 2
        owner = np.searchsorted(heads, np.arange(1, len(points)))   # the leg each later point belongs to
        speeds += [self.aircraft.cruise_speed(flown[k].tail[0]) for k in owner] + speeds[-1:]
        ends = [2] + [2 + h for h in heads]              # the path index of each leg's last waypoint
        holds = [0.0] * len(path)
        for k in stops:
            holds[ends[k]] = HOVER_SETTLE_S
        flight = fly_path(path, speeds, params=self.params, holds_s=holds, radii_m=[self.radius_m] * len(path),
                          armed_s=0.0)                   # armed by its MISSION_START (module docstring)
        reached = [flight.reached_s[i] - holds[i] for i in ends] + [flight.touchdown_s]
        starts = [0.0] + [flight.reached_s[i] for i in ends]
        return np.array(reached) - np.array(starts)
