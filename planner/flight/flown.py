"""The plan's flight times as ArduCopter flies the route's mission, not at constant speed.

:mod:`planner.flight.model` flies every airway at the commanded speed and every column at a constant
rate; a real ArduCopter took 1.10-1.29 times as long (docs/calibration). :class:`MissionTimes` gives
each leg of a route the time :func:`planner.flight.autopilot.fly_path` takes over the waypoints the
mission flies (:mod:`planner.airspace.waypoints`, the points ``missions.build`` writes), and the
constant-speed model's fuzzy spreads (arc lengths, wind) around it:

* **Airway and connector legs.** In ``fly_path`` the vehicle reports waypoint ``i`` reached
  ``r_i / 2`` before its leg's profile ends, ``r_i`` the overlap of the corner there
  (:func:`~planner.flight.autopilot.corner_overlap`, 0 at a stop), and the next leg starts ``r_i``
  before that end; so from one waypoint reached to the next takes ``T_i - (r_{i-1} + r_i) / 2``,
  ``T_i`` the leg's own S-curve duration. An arc's time is the sum over its waypoint legs: a part of
  its own (its legs and inner corners) and half of each corner at its two nodes, which depends on the
  arc before and after. Both are cached (per arc, per pair of arcs), so a route costs a few lookups.
  The mission stops (``r = 0``) after the takeoff (the first leg starts from rest), before the
  landing, and at a waypoint with a hold (``stops``: a hold until a time, always there); where the
  drone *may* hover (``hover_after``), the leg before and after get the range of both.
* **Takeoff**: spool-up from ground idle (the vehicle is armed before its departure), liftoff, the
  shaped climb, and the first waypoint straight above the origin: ``NAV_TAKEOFF`` completes a few
  centimetres short of its altitude and the first waypoint leg starts there from rest, a short
  climb whose corner into the first arc is blended as any other; **landing**: the shaped descent to
  the touchdown (the land detector's verdict comes a second later, on the ground).
* **What the model does not see** (the vehicle lagging its target: a controller, not a point
  mass) was measured on 35 flights of the real ArduCopter SITL (docs/calibration/model-vs-sitl.json,
  model minus flown per phase: the takeoff and the first waypoint, straight above the origin, go to
  the takeoff leg; each later waypoint to its arc; the
  landing, to the touchdown, to the landing leg): each phase's lag is a triangular fuzzy number from
  its smallest, mean and largest measured value, widened by the record's 0.1 s clock resolution
  (tests/test_flown.py recomputes them from the record).

A leg's fuzzy duration is then the constant-speed one shifted by the autopilot's time less the
constant-speed modal time, plus its lag: the modal time is the autopilot's, and the spreads stay
those of the fuzzy arc lengths and winds. Its energy gains the extra time at the power of holding
position (:meth:`MissionTimes.energy_shifts`).
"""

from __future__ import annotations

import math
from collections.abc import Collection, Sequence
from dataclasses import dataclass

import numpy as np

from planner.airspace.geo import LocalProjection
from planner.airspace.legs import Leg, LegKind
from planner.airspace.waypoints import leg_waypoints, same_waypoint
from planner.flight.aircraft import Aircraft
from planner.flight.fields import FlightSettings
from planner.flight.autopilot import (DEFAULTS, NavParameters, SCurve, climb_time, corner_overlap, descent_time,
                                      leg_scurve, liftoff_time, spool_up_time, takeoff_completed_height)
from planner.flight.flown_px4 import Px4MissionTimes
from planner.flight.mission_base import AutopilotTimes
from planner.flight.vehicle import vehicle_parameters

__all__ = ["MissionTimes", "mission_times", "LAGS_S"]

#: The calibrated lags (s): ``(smallest, mean, largest)`` of the real SITL's lateness behind the model
#: per phase (docs/calibration/model-vs-sitl.json, ``error_by_phase_s`` negated), the ends widened by
#: the flown times' 0.1 s resolution. ``waypoint`` is per waypoint after the first (whose lag,
#: straight above the origin after the climb, is ``first_waypoint``).
LAGS_S = {
    "takeoff": (-0.26, -0.10, 0.22),
    "first_waypoint": (-0.91, -0.25, 0.19),
    "waypoint": (0.0, 0.081, 0.26),
    "landing": (1.01, 1.29, 1.61),
}


@dataclass(frozen=True, slots=True)
class _Arc:
    """An arc as the mission flies it: its own time and its first and last waypoint legs (or the
    takeoff's climb to the first waypoint, a leg of its own)."""

    own_s: float                               # sum of its legs' S-curves less its inner corners
    first: tuple[SCurve, np.ndarray] | None     # (S-curve, direction) of its first waypoint leg
    last: tuple[SCurve, np.ndarray] | None
    waypoints: int
    constant_s: float                          # the constant-speed model's modal time


class MissionTimes(AutopilotTimes):
    """ArduCopter's leg times for routes of one network, aircraft, waypoint tolerance and parameters.

    ``params`` are the vehicle's navigation parameters (default: the firmware's), with the aircraft
    type's climb, descent and landing rates and landing height as its ``WPNAV_SPEED_UP``,
    ``WPNAV_SPEED_DN``, ``LAND_SPEED`` and ``LAND_ALT_LOW`` (the constant-speed model's meaning of
    them), then the type's own ``autopilot`` parameters (a vehicle's, read with ``zsp params``): what
    :func:`~planner.flight.vehicle.vehicle_parameters` lists and the upload sets on the vehicle; the
    horizontal speed of each leg is its layer's cruise speed (the missions' ``DO_CHANGE_SPEED``).
    """

    def __init__(self, network, aircraft: Aircraft, tolerance_m: float, params: NavParameters = DEFAULTS) -> None:
        params = NavParameters.from_parameters(dict(vehicle_parameters(aircraft, "arducopter")), base=params)
        super().__init__(network, aircraft, tolerance_m)
        self.params = params
        self._arcs: dict[tuple, _Arc] = {}
        self._corners: dict[tuple, float] = {}
        self._columns: dict[tuple, tuple[float, float]] = {}
        self._climbs: dict[float, _Arc] = {}
        self._takeoff_start = spool_up_time(params, math.inf) + liftoff_time(params)

    def shifts(self, legs: Sequence[Leg], hover_after: Collection[int] = (), stops: Collection[int] = ()
               ) -> np.ndarray:
        """Corners ``(n_legs, 4)`` to add to the constant-speed durations of a route's ``legs``
        (takeoff, airways and connectors, landing), where ``hover_after`` are the legs after which
        the drone may hover (a stop, or not) and ``stops`` those after which it always stops:
        ArduCopter's time less the constant-speed modal, plus the calibrated lag."""
        out = np.zeros((len(legs), 4))
        always = set(stops)
        may = always | set(hover_after)
        previous = None
        for k, leg in enumerate(legs):
            following = self._arc(legs[k + 1]) if k + 1 < len(legs) and legs[k + 1].cost is not None else None
            if leg.cost is None:
                autopilot, constant = self._column(leg)
                if leg.kind is LegKind.LANDING:
                    out[k] = autopilot - constant + _lag("landing")
                    previous = None
                    continue
                previous = arc = self._climb(leg)       # the takeoff: its column and the first waypoint's climb
                into, lag = 0.0, _lag("takeoff") + _lag("first_waypoint")
            else:
                arc = self._arc(leg)
                into = self._corner(previous, arc) if previous is not None else 0.0
                constant, lag = arc.constant_s, _lag("waypoint") * arc.waypoints
                autopilot = 0.0
            out_of = self._corner(arc, following) if following is not None else 0.0
            fast = autopilot + arc.own_s - 0.5 * (
                (0.0 if k - 1 in always else into) + (0.0 if k in always else out_of)) - constant
            slow = autopilot + arc.own_s - constant - 0.5 * (
                (0.0 if k - 1 in may else into) + (0.0 if k in may else out_of))
            out[k] = np.array([fast, fast, slow, slow]) + lag
            previous = arc
        return out

    def _column(self, leg: Leg) -> tuple[float, float]:
        """The autopilot's and the constant-speed model's time of a takeoff or landing column."""
        key = (leg.kind, leg.altitude_from_m, leg.altitude_to_m)
        if key not in self._columns:
            height = abs(leg.altitude_to_m - leg.altitude_from_m)
            autopilot = (self._takeoff_start + climb_time(height, self.params) if leg.kind is LegKind.TAKEOFF
                         else descent_time(height, self.params))
            self._columns[key] = (autopilot, self.constant_s(leg))
        return self._columns[key]

    def _climb(self, takeoff: Leg) -> _Arc:
        """The first waypoint leg, from where ``NAV_TAKEOFF`` completed up to the first waypoint above it."""
        height = takeoff.altitude_to_m - takeoff.altitude_from_m
        if height not in self._climbs:
            up = np.array([0.0, 0.0, height - takeoff_completed_height(height, self.params)])
            curve = leg_scurve(up, self.aircraft.cruise_speed(takeoff.head[0]), self.params)
            self._climbs[height] = _Arc(curve.duration, (curve, up), (curve, up), 1, 0.0)
        return self._climbs[height]

    def _arc(self, leg: Leg) -> _Arc:
        key = (leg.tail, leg.head)
        if key not in self._arcs:
            self._arcs[key] = self._flown(leg)
        return self._arcs[key]

    def _flown(self, leg: Leg) -> _Arc:
        tail = (*leg.track[0], leg.altitude_from_m)
        points = [tail, *leg_waypoints(leg, self.tolerance_m, self.network.volumes)]
        local = LocalProjection(*leg.track[0])
        xyz = np.column_stack([local.to_xy([p[:2] for p in points]), [p[2] for p in points]])
        speed = self.aircraft.cruise_speed(leg.tail[0])
        legs = [(leg_scurve(b - a, speed, self.params), b - a)
                for a, b, pa, pb in zip(xyz, xyz[1:], points, points[1:]) if not same_waypoint(pa, pb)]
        constant = self.constant_s(leg)
        if not legs:                                    # an arc between two nodes at one place
            return _Arc(0.0, None, None, len(points) - 1, constant)
        own = sum(curve.duration for curve, _ in legs) - sum(
            corner_overlap(c1, d1, c2, d2, self.params) for (c1, d1), (c2, d2) in zip(legs, legs[1:]))
        return _Arc(own, legs[0], legs[-1], len(points) - 1, constant)

    def _corner(self, before: _Arc, after: _Arc | None) -> float:
        if after is None or before.last is None or after.first is None:
            return 0.0
        key = (id(before), id(after))
        if key not in self._corners:
            (c1, d1), (c2, d2) = before.last, after.first
            self._corners[key] = corner_overlap(c1, d1, c2, d2, self.params)
        return self._corners[key]


def mission_times(network, aircraft: Aircraft, flight: FlightSettings, params: NavParameters = DEFAULTS
                  ) -> AutopilotTimes | None:
    """The mission times of ``network`` for ``aircraft`` that the scenario's ``flight`` settings ask for
    (``None``: constant-speed times): ArduCopter's (:class:`MissionTimes`, with ``params`` under the
    aircraft's own) or PX4's (:class:`~planner.flight.flown_px4.Px4MissionTimes`), by ``flight.times``
    or, for ``autopilot``, by the aircraft's ``firmware``; one per network and arguments."""
    if flight.times == "constant-speed":
        return None
    firmware = aircraft.firmware if flight.times == "autopilot" else flight.times
    tolerance = float(flight.waypoint_tolerance_m)
    if firmware == "px4":
        radius = flight.acceptance_radius_m
        return network.derived(("px4_mission_times", aircraft, tolerance, radius),
                               lambda: Px4MissionTimes(network, aircraft, tolerance, radius_m=radius))
    return network.derived(("mission_times", aircraft, tolerance, params),
                           lambda: MissionTimes(network, aircraft, tolerance, params))


def _lag(phase: str) -> np.ndarray:
    """A phase's lag as the corners of its triangle."""
    low, mean, high = LAGS_S[phase]
    return np.array([low, mean, mean, high])
