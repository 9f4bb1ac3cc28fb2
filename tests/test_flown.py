"""The plan's times as ArduCopter flies the mission (planner.flight.flown), against two oracles.

1. ``planner.flight.autopilot.fly_path`` flying the mission's whole waypoint list at once (the points
   ``missions.build`` writes): the per-arc and per-corner decomposition gives the same reach time at
   every leg's end (to a millisecond: each arc is measured in a projection at its tail, the mission
   in one at its origin), with and without a hold where the drone may hover.
2. The real ArduCopter SITL (docs/calibration): the calibrated lags cover what the 35 calibration
   flights measured, and those flights and 35 more flown after the plan took the lags (validation/)
   lie in the plan's times as issue 22 asks: flown / modal within [0.95, 1.05] and inside the
   support, and at least 95 % of the waypoints reached inside their leg's α = 0.1 entry-exit window.
"""

from __future__ import annotations

import json
import math
import statistics
from pathlib import Path

import pytest

from missions.build import route_to_mission
from missions.items import Command, Flavour
from planner.airspace.geo import LocalProjection
from planner.airspace.legs import route_legs
from planner.airspace.waypoints import flight_points
from planner.flight.autopilot import DEFAULTS, fly_path, spool_up_time
from planner.flight.flown import LAGS_S, mission_times
from planner.flight.model import Wind, leg_times
from planner.fuzzy import Triangular
from zsp.jobs import plan_routes
from zsp.scenario import load_scenario

CALIBRATION = Path(__file__).resolve().parent.parent / "docs" / "calibration"
ALPHA = 0.1


@pytest.fixture(scope="module")
def bundled():
    """``{scenario name: (scenario, {drone: DroneRoute})}`` of the calibration's scenarios, Dijkstra routes."""
    out = {}
    for name in ("simulation-2", "city"):
        scenario = load_scenario(name)
        out[name] = (scenario, {r.plan.drone.id: r for r in plan_routes(scenario, "dijkstra") if r.route is not None})
    return out


def _mission_path(scenario, legs):
    """fly_path's points for ``legs`` (ground, takeoff top, the mission's waypoints, landing point) and
    the index in it of each leg's last point."""
    takeoff, *flown, landing = legs
    tolerance = scenario.mission.geometry_tolerance_m
    points = flight_points(flown, takeoff.track[0], takeoff.altitude_to_m, tolerance, scenario.network.volumes)
    xy = LocalProjection(*takeoff.track[0]).to_xy([p[:2] for p in points])
    path = [(0.0, 0.0, takeoff.altitude_from_m), (0.0, 0.0, takeoff.altitude_to_m)]
    path += [(x, y, p[2]) for (x, y), p in zip(xy, points)] + [(*xy[-1], landing.altitude_to_m)]
    ends = [2] + [1 + len(flight_points(flown[:k + 1], takeoff.track[0], takeoff.altitude_to_m, tolerance,
                                        scenario.network.volumes)) for k in range(len(flown))]
    return path, ends


def _speeds(scenario, legs, aircraft):
    """fly_path's speed of each leg of the path: the layer's cruise speed of the leg a point belongs to."""
    owner = _owners(scenario, legs)
    into = [aircraft.cruise_speed(legs[max(k, 1)].tail[0]) for k in owner]
    return [into[0], into[0], *into[1:], into[-1]]


def _modal_ends(times, legs, hover_after=()):
    """Each leg's modal time less the lags (the model's own), and its upper core end less them."""
    shifts = times.shifts(legs, hover_after)
    constant = [leg_times(times.network, None, times.aircraft, legs=[leg])[0].duration for leg in legs]
    lags = [sum(LAGS_S[p][1] for p in ("takeoff", "first_waypoint"))] + [
        LAGS_S["waypoint"][1] * times._arc(leg).waypoints for leg in legs[1:-1]] + [LAGS_S["landing"][1]]
    low = [c.corners[1] + s[1] - lag for c, s, lag in zip(constant, shifts, lags)]
    high = [c.corners[2] + s[2] - lag for c, s, lag in zip(constant, shifts, lags)]
    return low, high


@pytest.mark.parametrize("name", ["simulation-2", "city"])
def test_leg_times_are_fly_path_over_the_missions_waypoints(bundled, name):
    scenario, routes = bundled[name]
    for drone_route in list(routes.values())[:12]:
        aircraft = scenario.aircraft_of(drone_route.plan.drone)
        times = mission_times(scenario.network, aircraft, scenario.airspace.flight)
        legs = route_legs(scenario.network, drone_route.route)
        path, ends = _mission_path(scenario, legs)
        flight = fly_path(path, _speeds(scenario, legs, aircraft), params=times.params)
        low, _ = _modal_ends(times, legs)
        reached = [flight.reached_s[i] for i in ends] + [flight.touchdown_s]
        assert sum(low[:1]) == pytest.approx(reached[0], abs=1e-9)
        for k in range(1, len(legs)):
            assert sum(low[:k + 1]) == pytest.approx(reached[k], abs=1e-3), (drone_route.plan.drone.id, k)


@pytest.mark.parametrize("name", ["simulation-2", "city"])
def test_px4_leg_times_are_the_px4_model_over_the_missions_waypoints(bundled, name):
    """flight.times px4: each leg's modal time (constant-speed modal + shift) ends where
    planner.flight.px4.fly_path, flying the mission's whole waypoint list with its 2 m param2 from the
    MISSION_START that arms it (COM_SPOOLUP_TIME first), reaches the leg's last waypoint (the landing: the
    touchdown)."""
    from dataclasses import replace
    from planner.flight import px4

    scenario, routes = bundled[name]
    flight = replace(scenario.airspace.flight, times="px4")
    for drone_route in list(routes.values())[:6]:
        aircraft = scenario.aircraft_of(drone_route.plan.drone)
        times = mission_times(scenario.network, aircraft, flight)
        legs = route_legs(scenario.network, drone_route.route)
        path, ends = _mission_path(scenario, legs)
        radius = scenario.mission.acceptance_radius_m
        flown = px4.fly_path(path, _speeds(scenario, legs, aircraft), params=times.params, radii_m=[radius] * len(path),
                             armed_s=0.0)
        modal = [times.constant_s(leg) + shift[1] for leg, shift in zip(legs, times.shifts(legs))]
        reached = [flown.reached_s[i] for i in ends] + [flown.touchdown_s]
        for k in range(len(legs)):
            assert sum(modal[:k + 1]) == pytest.approx(reached[k], abs=1e-6), (drone_route.plan.drone.id, k)
        assert times.params.MPC_Z_V_AUTO_UP == aircraft.climb_rate_m_s


def test_a_possible_hover_spans_flying_through_and_stopping(bundled):
    scenario, routes = bundled["simulation-2"]
    checked = 0
    for drone_route in routes.values():
        aircraft = scenario.aircraft_of(drone_route.plan.drone)
        times = mission_times(scenario.network, aircraft, scenario.airspace.flight)
        legs = route_legs(scenario.network, drone_route.route)
        if len(legs) < 5:
            continue
        k = len(legs) // 2                              # hover after this airway leg
        path, ends = _mission_path(scenario, legs)
        holds = [0.0] * len(path)
        holds[ends[k]] = 1e-9                           # a hold: the waypoint is a stop
        speeds = _speeds(scenario, legs, aircraft)
        stopped = fly_path(path, speeds, params=times.params, holds_s=holds)
        through = fly_path(path, speeds, params=times.params)
        low, high = _modal_ends(times, legs, hover_after=[k])
        assert sum(low) == pytest.approx(through.touchdown_s, abs=1e-3)
        assert sum(high) == pytest.approx(stopped.touchdown_s, abs=1e-3)
        assert stopped.touchdown_s > through.touchdown_s
        checked += 1
    assert checked >= 5


def test_a_definite_stop_is_timed_as_stopping_only(bundled):
    """A sync point (``stops``): the mission always stops there (a ``NAV_DELAY`` follows its waypoint),
    so the legs either side get the stopped flight's times at both ends of their cores, ArduCopter and
    PX4 alike, and the other legs keep their own range."""
    from dataclasses import replace

    scenario, routes = bundled["simulation-2"]
    checked = 0
    for drone_route in routes.values():
        aircraft = scenario.aircraft_of(drone_route.plan.drone)
        legs = route_legs(scenario.network, drone_route.route)
        if len(legs) < 5:
            continue
        k = len(legs) // 2
        times = mission_times(scenario.network, aircraft, scenario.airspace.flight)
        path, ends = _mission_path(scenario, legs)
        holds = [0.0] * len(path)
        holds[ends[k]] = 1e-9
        stopped = fly_path(path, _speeds(scenario, legs, aircraft), params=times.params, holds_s=holds)
        definite = times.shifts(legs, stops=[k])
        assert definite[:, 1] == pytest.approx(definite[:, 2], abs=1e-9)          # one time, to rounding
        low, high = _modal_ends(_Stopping(times, [k]), legs)
        assert sum(low) == pytest.approx(stopped.touchdown_s, abs=1e-3)
        assert sum(high) == pytest.approx(stopped.touchdown_s, abs=1e-3)
        px4 = mission_times(scenario.network, aircraft, replace(scenario.airspace.flight, times="px4"))
        held = px4.shifts(legs, stops=[k])
        assert held[:, 1] == pytest.approx(held[:, 2])
        assert held[:, 1] + [px4.constant_s(leg) for leg in legs] == pytest.approx(px4.leg_seconds(legs, (k,)))
        checked += 1
    assert checked >= 5


class _Stopping:
    """``times`` whose :meth:`shifts` always stop after the legs ``stops`` (what ``_modal_ends`` reads)."""

    def __init__(self, times, stops):
        self._times, self._stops = times, stops
        self.network, self.aircraft, self._arc = times.network, times.aircraft, times._arc

    def shifts(self, legs, hover_after=()):
        return self._times.shifts(legs, hover_after, self._stops)


def test_calibrated_lags_cover_every_measured_flight():
    doc = json.loads((CALIBRATION / "model-vs-sitl.json").read_text())
    phases = {"takeoff": [], "first_waypoint": [], "waypoint": [], "landing": []}
    for flight in doc["flights"]:
        p = flight["error_by_phase_s"]                  # the model flew each as armed (its path's armed_s)
        phases["takeoff"].append(-p["takeoff"])
        phases["first_waypoint"].append(-p["first_waypoint"])
        phases["waypoint"].append(-p["en_route"] / p["en_route_waypoints"])
        phases["landing"].append(-(flight["model_minus_flown_s"] - p["takeoff"] - p["first_waypoint"] - p["en_route"]))
    for phase, measured in phases.items():
        low, mean, high = LAGS_S[phase]
        assert low <= min(measured) and max(measured) <= high, phase
        assert mean == pytest.approx(statistics.fmean(measured), abs=0.01), phase


def _recorded():
    """``(scenario, drone, armed_s, flown_s, {seq: reached_s})`` of every real flight on record: the
    35 the lags were measured on (model-vs-sitl.json), and the flights flown after the plan took them
    (validation/arducopter-*.json, scripts/fly_sitl.py started as the gateway starts: armed 3 s before)."""
    doc = json.loads((CALIBRATION / "model-vs-sitl.json").read_text())
    flights = [("calibration", f["scenario"], f["id"], f["path"]["armed_s"], f["flown_s"],
                {i["seq"]: i["flown_s"] for i in f["per_item"]}) for f in doc["flights"]]
    for path in sorted((CALIBRATION / "validation").glob("arducopter-*.json")):
        record = json.loads(path.read_text())
        for f in record["drones"]:
            if f["status"] == "ok":
                armed = f["events_s"]["mission_start"] - f["events_s"]["armed"]
                flights.append(("validation", record["scenario"], f["id"], armed, f["flown_s"],
                                {i["seq"]: i["reached_s"] for i in f["reached"]}))
    return flights


@pytest.mark.parametrize("kind, expected", [("calibration", 35), ("validation", 35)])
def test_the_real_flights_lie_in_the_plans_times(bundled, kind, expected):
    """Issue 22's figures on the recorded flights: the plan's times are now the autopilot's."""
    inside, waypoints, ratios = 0, 0, []
    for _, name, drone, armed, flown, reached in (r for r in _recorded() if r[0] == kind):
        scenario, routes = bundled[name]
        route = routes[drone]
        aircraft = scenario.aircraft_of(route.plan.drone)
        times = mission_times(scenario.network, aircraft, scenario.airspace.flight)
        legs = route_legs(scenario.network, route.route)
        planned = leg_times(scenario.network, route.route, aircraft, winds=scenario.winds, legs=legs, times=times)
        # a vehicle armed shortly before MISSION_START lifts off later (the arming delay, the motors'
        # idle ramp); the plan's start arms it long before
        late = spool_up_time(times.params, armed) - spool_up_time(times.params, math.inf)
        total = planned[-1].exit
        assert total.corners[0] <= flown - late <= total.corners[3], (name, drone, flown - late, total)
        ratios.append((flown - late) / (0.5 * (total.corners[1] + total.corners[2])))
        mission = route_to_mission(scenario.network, route.route, flavour=Flavour.ARDUPILOT, settings=scenario.mission)
        seqs = [i.seq for i in mission.items if i.command == Command.NAV_WAYPOINT and i.seq > 0]
        owner = _owners(scenario, legs)
        assert len(seqs) == len(owner)
        for seq, k in zip(seqs, owner):
            entry, leave = planned[k].entry.corners, planned[k].exit.corners
            lo = entry[1] - (1 - ALPHA) * (entry[1] - entry[0])
            hi = leave[2] + (1 - ALPHA) * (leave[3] - leave[2])
            waypoints += 1
            inside += lo <= reached[seq] - late <= hi
    assert len(ratios) == expected
    assert 0.95 <= min(ratios) and max(ratios) <= 1.05, (min(ratios), max(ratios))
    assert inside >= 0.95 * waypoints, (inside, waypoints)


def _owners(scenario, legs):
    """The leg each NAV_WAYPOINT of the mission belongs to: the first (above the origin) the takeoff's."""
    takeoff, *flown, _ = legs
    tolerance = scenario.mission.geometry_tolerance_m
    counts = [len(flight_points(flown[:k], takeoff.track[0], takeoff.altitude_to_m, tolerance,
                                scenario.network.volumes)) for k in range(len(flown) + 1)]
    return [0] + [k + 1 for k in range(len(flown)) for _ in range(counts[k + 1] - counts[k])]


def _golden_with(aircraft: dict):
    data = json.loads((Path(__file__).parent / "data" / "golden.json").read_text())
    data["aircraft"] = {"mine": {"base": "iris-plus", **aircraft}}
    data["drones"][0]["aircraft"] = "mine"
    return data


def test_a_vehicles_own_parameters_time_its_plan():
    plain = load_scenario(_golden_with({})).airspace
    quick = load_scenario(_golden_with({"autopilot": {"WPNAV_ACCEL": 500, "WPNAV_JERK": 2}})).airspace
    assert dict(quick.aircraft["mine"].autopilot) == {"WPNAV_ACCEL": 500.0, "WPNAV_JERK": 2.0}
    nodes = [("low", i) for i in (1, 3, 4, 5)]
    slow_t, quick_t = (mission_times(a.network, a.aircraft["mine"], a.flight) for a in (plain, quick))
    assert quick_t.params.WPNAV_ACCEL == 500.0 and slow_t.params.WPNAV_ACCEL == DEFAULTS.WPNAV_ACCEL
    legs = route_legs(plain.network, nodes)
    faster = [q - s for q, s in zip(quick_t.shifts(legs)[:, 1], slow_t.shifts(legs)[:, 1])]
    assert faster[-1] == 0.0                                      # the landing's column does not use them
    assert all(d < 0 for d in faster[1:-1])                       # every airway leg accelerates sooner
    assert faster[0] < 0                                          # the first waypoint blends into the first arc


@pytest.mark.parametrize("autopilot, message", [
    ({"WPNAV_ACCELX": 250}, "aircraft.mine.autopilot.WPNAV_ACCELX: not a parameter the autopilot model reads"),
    ({"WPNAV_ACCEL": "fast"}, "aircraft.mine.autopilot.WPNAV_ACCEL"),
    ({"WPNAV_ACCEL": -1}, "WPNAV_ACCEL"),
    ([1, 2], "aircraft.mine.autopilot"),
])
def test_bad_autopilot_parameters_are_refused_naming_the_field(autopilot, message):
    from planner.errors import ScenarioError

    with pytest.raises(ScenarioError, match=message.replace(".", r"\.")):
        load_scenario(_golden_with({"autopilot": autopilot}))


def test_flight_times_constant_speed_keeps_the_old_model():
    data = json.loads((Path(__file__).parent / "data" / "golden.json").read_text())
    data["flight"] = {"times": "constant-speed"}
    airspace = load_scenario(data).airspace
    assert mission_times(airspace.network, airspace.aircraft["iris-plus"], airspace.flight) is None
    data["flight"] = {"times": "inav"}
    from planner.errors import ScenarioError
    with pytest.raises(ScenarioError, match=r"flight\.times: expected one of \['autopilot', 'arducopter', 'px4', "
                                            r"'constant-speed'\], got 'inav'"):
        load_scenario(data)


def test_the_longer_flight_costs_its_extra_time_at_the_holding_power(bundled):
    from planner.flight.hover import holding_power_w
    from planner.flight.model import route_flight

    scenario, routes = bundled["simulation-2"]
    route = next(iter(routes.values()))
    aircraft = scenario.aircraft_of(route.plan.drone)
    times = mission_times(scenario.network, aircraft, scenario.airspace.flight)
    legs = route_legs(scenario.network, route.route)
    constant = route_flight(scenario.network, route.route, aircraft, winds=scenario.winds)
    flown = route_flight(scenario.network, route.route, aircraft, winds=scenario.winds, times=times)
    extra_s = sum(max(shift[1], 0.0) for shift in times.shifts(legs))
    power = holding_power_w(aircraft, scenario.winds.get(legs[1].tail[0]) or Wind(Triangular(0.0))).corners[1]
    assert extra_s > 20.0                                         # corners and stops: tens of seconds
    assert flown.energy_wh.corners[1] - constant.energy_wh.corners[1] == pytest.approx(extra_s * power / 3600)
