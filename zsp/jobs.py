"""The jobs every command shares: plan a scenario, pick each drone's route, build its mission.

``zsp export``, ``zsp upload``, ``zsp plot`` and ``zsp demo`` all go scenario → plans → the route a
spec names (``dijkstra``, ``pareto:K``, ``crisp``) → a mission for an autopilot flavour; this module
is that path, written once. A drone that cannot be planned, has no such route or whose route cannot
become a mission carries its error; the others go on. A mission that comes back (``end`` ``"rtl"``)
flies the planned way back of :attr:`planner.planning.DronePlan.back` and lands at its origin.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from datetime import datetime
from functools import partial
from typing import Callable

from gateway.options import HOME_OFFSET_M
from missions.build import route_to_mission
from missions.errors import MissionError
from missions.geojson import write_geojson
from missions.items import Flavour, Mission
from missions.qgc_plan import write_qgc_plan
from missions.wpl import write_wpl
from planner.flight.aircraft import Aircraft
from planner.flight.vehicle import vehicle_parameters
from planner.errors import RoutingError
from planner.planning import DronePlan, algorithm_of, plan
from planner.search.routes import Route
from planner.scenario import Drone
from zsp.scenario import Scenario, firmware_of

__all__ = ["FORMATS", "DroneRoute", "DroneMission", "plan_routes", "build_missions", "mission_builder", "plans_to_json",
           "comes_back"]


#: Format name → (file suffix, writer).
FORMATS = {
    "plan": (".plan", lambda mission, path, route: write_qgc_plan(mission, path)),
    "wpl": (".waypoints", lambda mission, path, route: write_wpl(mission, path)),
    "geojson": (".geojson", lambda mission, path, route: write_geojson(mission, path, route=route)),
}


@dataclass(frozen=True, slots=True)
class DroneRoute:
    """One drone's plan and the route the spec picks from it (``route`` None with an ``error``)."""

    plan: DronePlan
    route: Route | None
    error: str | None

    @property
    def drone(self) -> Drone:
        return self.plan.drone


@dataclass(frozen=True, slots=True)
class DroneMission:
    """A :class:`DroneRoute` built into a mission for ``flavour`` (``mission`` None with an ``error``)."""

    plan: DronePlan
    route: Route | None
    flavour: Flavour
    mission: Mission | None
    error: str | None

    @property
    def drone(self) -> Drone:
        return self.plan.drone


def comes_back(scenario: Scenario, end: str | None = None) -> bool:
    """Whether missions end back home (``end``, else the scenario's ``mission.end``, is ``"rtl"``)."""
    return (end or scenario.mission.end) == "rtl"


def home_offset_m(scenario: Scenario, given: float | None = None) -> float:
    """How far a vehicle may stand from its mission's takeoff point (:mod:`gateway.home`): ``given``
    (``--allow-home-offset``), else :data:`gateway.options.HOME_OFFSET_M` or half the scenario's corridor
    half-width when that is less (a vehicle that far off still takes off inside its corridor fence)."""
    return given if given is not None else min(HOME_OFFSET_M, scenario.mission.corridor_half_width_m / 2)


def plan_routes(scenario: Scenario, spec: str, plans: Sequence[DronePlan] | None = None, *,
                end: str | None = None) -> list[DroneRoute]:
    """Each drone's route named by ``spec``; plans only the algorithm ``spec`` needs (and the ways
    back when the missions come back) unless ``plans`` are given."""
    if plans is None:
        plans = plan(scenario.airspace, algorithms=(algorithm_of(spec),), returns=comes_back(scenario, end))
    routes = []
    for drone_plan in plans:
        try:
            routes.append(DroneRoute(drone_plan, drone_plan.route(spec), None))
        except RoutingError as exc:
            routes.append(DroneRoute(drone_plan, None, str(exc)))
    return routes


def mission_builder(scenario: Scenario, drone: Drone, route: Route, *, end: str | None = None,
                    fence_altitude_margin_m: float | None = None,
                    back: Route | None = None, departure: datetime | None = None,
                    holds_s: Sequence[float | datetime] | None = None) -> Callable[[Flavour], Mission]:
    """``build(flavour) -> Mission``: the drone's mission for the flavour its autopilot turns out to be; a
    timed one (a ``departure`` or ``holds_s``) only for the flavour the plan timed it for (its vehicle's), else
    a :class:`~missions.errors.MissionError`: that drone is not uploaded.

    ``back`` is the drone's planned way back, flown when the mission comes back; ``departure`` the
    UTC time the mission starts (an ArduPilot mission waits for it, :mod:`missions.start`);
    ``holds_s`` the planned hover after each leg of the route (a deconflicted plan's), held at the
    waypoint there (:func:`missions.build.check_holds`), or a UTC time the drone holds there until (a
    sync: ``holds_until`` of :func:`missions.build.route_to_mission`). The mission carries the parameters
    the vehicle must hold to fly the plan's times (``Mission.parameters``: the aircraft type's rates in the
    firmware's names; none for a generic vehicle), which the upload sets.
    """
    return partial(_build, scenario, drone, route, end=end, fence_altitude_margin_m=fence_altitude_margin_m,
                   back=back if comes_back(scenario, end) else None, departure=departure, holds_s=holds_s or None)


def _build(scenario: Scenario, drone: Drone, route: Route, flavour: Flavour, *, end: str | None,
           fence_altitude_margin_m: float | None, back: Route | None, departure: datetime | None,
           holds_s: Sequence[float | datetime] | None) -> Mission:
    aircraft = scenario.aircraft_of(drone)
    planned = scenario.vehicle(drone).flavour
    if flavour is not planned and (departure is not None or holds_s):
        # a timed plan (a departure, hovers, syncs) reserved what the planned autopilot flies, not this one
        raise MissionError(f"the vehicle is {flavour.value}, the plan timed the drone as {planned.value} flies "
                           f"({aircraft.name}): its reservation would not hold; give it \"flavour\": "
                           f"\"{flavour.value}\" and plan again")
    speeds = {layer.name: aircraft.cruise_speed(layer.name) for layer in scenario.network.layers}
    seconds = None if holds_s is None else [0.0 if isinstance(h, datetime) else h for h in holds_s]
    until = {k: h for k, h in enumerate(holds_s or ()) if isinstance(h, datetime)}
    mission = route_to_mission(scenario.network, route, flavour=flavour, settings=scenario.mission, drone=drone,
                               end=end, fence_altitude_margin_m=fence_altitude_margin_m, layer_speeds_m_s=speeds,
                               back=back, departure=departure, holds_s=seconds, holds_until=until)
    firmware = firmware_of(flavour)
    return mission if firmware is None else replace(mission, parameters=vehicle_parameters(aircraft, firmware))


def build_missions(scenario: Scenario, routes: Sequence[DroneRoute], *,
                   flavours: Mapping[str, Flavour] | None = None, end: str | None = None,
                   fence_altitude_margin_m: float | None = None,
                   per_drone_errors: bool = False,
                   departures: Mapping[str, datetime] | None = None,
                   holds: Mapping[str, Sequence[float]] | None = None) -> list[DroneMission]:
    """Each routed drone's mission, for its flavour in ``flavours`` or else its vehicle's, starting at
    its time in ``departures`` (UTC, by drone id) and holding its ``holds`` (per leg, by drone id) when given.

    A route that cannot become a mission raises its :class:`~missions.errors.MissionError`, or with
    ``per_drone_errors`` is that drone's error.
    """
    missions = []
    for routed in routes:
        drone = routed.drone
        flavour = (flavours or {}).get(drone.id, scenario.vehicle(drone).flavour)
        if routed.route is None:
            missions.append(DroneMission(routed.plan, None, flavour, None, routed.error))
            continue
        build = mission_builder(scenario, drone, routed.route, end=end,
                                fence_altitude_margin_m=fence_altitude_margin_m, back=routed.plan.back,
                                departure=(departures or {}).get(drone.id), holds_s=(holds or {}).get(drone.id))
        try:
            missions.append(DroneMission(routed.plan, routed.route, flavour, build(flavour), None))
        except MissionError as exc:
            if not per_drone_errors:
                raise
            missions.append(DroneMission(routed.plan, routed.route, flavour, None, str(exc)))
    return missions


def plans_to_json(plans: Sequence[DronePlan], aircraft: Mapping[str, Aircraft]) -> dict:
    """The ``zsp plan --json`` document: ``{"drones": [...]}`` as docs/scenario.md describes.

    ``aircraft`` are the scenario's types by name (each drone's ``aircraft`` and ``battery_wh``).
    """
    return {"drones": [
        {
            "id": p.drone.id,
            "origin": p.drone.origin,
            "destination": p.drone.destination,
            "error": p.error,
            "aircraft": p.drone.aircraft,
            "battery_wh": round(aircraft[p.drone.aircraft].battery_wh, 9),   # 56.61, not 11.1 * 5.1 = 56.60999999999999
            "usable_wh": round(aircraft[p.drone.aircraft].usable_wh, 9),
            "dijkstra": _route_json(p.dijkstra),
            "pareto": [{**_route_json(route), "possibility": route.possibility} for route in p.pareto],
            "pareto_complete": None if p.error or not (p.pareto or p.pareto_stopped_by) else p.pareto_stopped_by is None,
            "pareto_stopped_by": p.pareto_stopped_by,
            "pareto_limit": p.pareto_limit,
            "crisp": None if p.crisp is None else {"nodes": _nodes_json(p.crisp), "cost": p.crisp.crisp_cost,
                                                   **_flight_json(p.crisp)},
        }
        for p in plans
    ]}


def _flight_json(route: Route) -> dict:
    """A route's fuzzy flight time and energy and the battery's chances (all ``None`` if it cannot be flown)."""
    flight = route.flight
    if flight is None:
        return {"duration_s": None, "energy_wh": None, "energy_possibility": None, "energy_necessity": None,
                "battery_ok": None}
    return {"duration_s": flight.duration_s.as_list(), "energy_wh": flight.energy_wh.as_list(),
            "energy_possibility": flight.possibility, "energy_necessity": flight.necessity,
            "battery_ok": flight.battery_ok}


def _nodes_json(route: Route) -> list[list]:
    return [[layer, ground_id] for layer, ground_id in route.nodes]


def _route_json(route: Route | None) -> dict | None:
    if route is None:
        return None
    return {"nodes": _nodes_json(route), "cost": route.cost.as_list(), "gmir": route.gmir, **_flight_json(route)}
