"""The altitude profile of an AMSL network takes off from and lands on the ground, over a ground line.

A hilly version of the golden network (Ma, Hu & Zhou 2022) with a fast high-layer shortcut: every
node has its ground elevation, the layers are AMSL. Checked on the figure's artists.
"""

from __future__ import annotations

import numpy as np
import pytest

from missions.build import route_to_mission
from planner.planning import plan
from zsp import plot
from zsp.scenario import load_scenario

_POSITIONS = {"1": (21.8700, -102.3000), "2": (21.8740, -102.2950), "3": (21.8680, -102.2950),
              "4": (21.8650, -102.2920), "5": (21.8700, -102.2880), "6": (21.8760, -102.2990)}
ELEVATIONS = {"1": 1870.0, "2": 1905.0, "3": 1885.0, "4": 1895.0, "5": 1920.0, "6": 1880.0}
_EDGES = {("1", "2"): (3, 10, 20), ("1", "3"): (4, 5, 7), ("1", "4"): (3, 10, 19), ("2", "3"): (5, 9, 20),
          ("2", "5"): (3, 9, 12), ("3", "4"): (2, 5, 6), ("3", "5"): (14, 17, 20), ("4", "5"): (2, 3, 16),
          ("2", "6"): (1, 2, 3)}


def hilly(reference="amsl", low=1980, high=2040):
    arcs = [{"from": u, "to": v, "cost": [m, m - lo, hi - m], "bidirectional": True}
            for (u, v), (lo, m, hi) in _EDGES.items()]
    arcs.append({"from": "1", "to": "5", "cost": [6, 1, 4], "layer": "high"})
    return {
        "name": f"hilly golden network ({reference})", "altitude_reference": reference,
        "layers": [{"name": "low", "altitude_m": low}, {"name": "high", "altitude_m": high}],
        "network": {"nodes": [{"id": k, "lat": lat, "lon": lon, "elevation_m": ELEVATIONS[k]}
                              for k, (lat, lon) in _POSITIONS.items()], "arcs": arcs},
        "connectors": [{"node": n, "from_layer": "low", "to_layer": "high", "cost": [2, 0, 1]} for n in ("1", "5")],
        "drones": [{"id": "d1", "system_id": 1, "origin": "1", "destination": "5", "layer": "low"},
                   {"id": "d2", "system_id": 2, "origin": "4", "destination": "2", "layer": "low",
                    "flavour": "px4"}],
    }


@pytest.fixture(scope="module")
def amsl():
    scenario = load_scenario(hilly())
    plans = plan(scenario)
    assert all(p.error is None for p in plans)
    return scenario, plans


def _line(figure, gid):
    (line,) = [a for ax in figure.axes for a in ax.get_lines() if a.get_gid() == gid]
    return line


def _node_at(lat, lon):
    """The ground id at a flown position (missions keep 1e-7°), or None between nodes."""
    for gid, (node_lat, node_lon) in _POSITIONS.items():
        if abs(lat - node_lat) < 1e-6 and abs(lon - node_lon) < 1e-6:
            return gid
    return None


def test_the_mission_profile_takes_off_from_and_lands_on_the_ground_elevation(amsl):
    scenario, plans = amsl
    d1 = plans[0]
    missions = plot.route_missions(scenario, [d1])["d1"]
    figure = plot.altitude_profile(scenario.network, d1, missions=missions, aircraft=scenario.aircraft_of(d1.drone))
    origin, destination = d1.drone.origin, d1.drone.destination
    for label in missions:
        altitude = _line(figure, f"profile:d1:{label}").get_ydata()
        assert altitude[0] == ELEVATIONS[origin] and altitude[-1] == ELEVATIONS[destination]
        assert min(altitude) == ELEVATIONS[origin]               # never below the ground, never at sea level
    # Take-off and landing are no layer changes: the climb at node 1 and the descent at node 5 are.
    changes = [a for a in figure.axes[0].collections if a.get_gid() == "layer-changes:dijkstra"]
    assert len(changes) == 1 and len(changes[0].get_offsets()) == 2
    assert "AMSL" in figure.axes[0].get_ylabel() and "AMSL" in figure.axes[1].get_ylabel()
    # The time panel starts and ends on the ground as well.
    _, timed = _line(figure, "time-profile:d1").get_data()
    assert timed[0] == ELEVATIONS[origin] and timed[-1] == ELEVATIONS[destination]


def test_a_ground_line_runs_under_the_route_at_each_nodes_elevation(amsl):
    scenario, plans = amsl
    d1 = plans[0]
    missions = plot.route_missions(scenario, [d1])["d1"]
    figure = plot.altitude_profile(scenario.network, d1, missions=missions)
    for gid, label in [("ground:d1", "dijkstra"),
                       *((f"ground-alternative:d1:pareto:{r.rank}", f"pareto:{r.rank}")
                         for r in d1.pareto if r.nodes != d1.dijkstra.nodes)]:
        ground = _line(figure, gid)
        profile = _line(figure, f"profile:d1:{label}")
        np.testing.assert_array_equal(ground.get_xdata(), profile.get_xdata())
        level = ground.get_ydata()
        assert level[0] == ELEVATIONS[d1.drone.origin] and level[-1] == ELEVATIONS[d1.drone.destination]
        points = plot.mission_flight(missions[label])
        over = [(i, _node_at(lat, lon)) for i, (lat, lon, _) in enumerate(points)]
        assert len({node for _, node in over if node}) >= 2
        for i, node in over:
            if node is not None:
                assert level[i] == pytest.approx(ELEVATIONS[node])
        assert np.all(profile.get_ydata() >= level - 1e-9)      # the drone is never below the ground
    (ax,) = figure.axes
    bottom, top = ax.get_ylim()
    low = min(ELEVATIONS.values())
    assert low - 0.5 * (2040 - low) < bottom <= ELEVATIONS[d1.drone.origin]   # the axis starts near the ground
    assert top >= 2040
    labels = [t.get_text() for t in figure.legends[0].get_texts()]
    assert "ground under the route (elevation AMSL)" in labels


def test_the_profile_without_missions_runs_from_ground_to_ground(amsl):
    scenario, plans = amsl
    d2 = plans[1]
    figure = plot.altitude_profile(scenario.network, d2)
    points = plot.route_geometry(scenario.network, d2.dijkstra.nodes)
    expected = [ELEVATIONS[d2.drone.origin], *(p[2] for p in points), ELEVATIONS[d2.drone.destination]]
    assert list(_line(figure, "profile:d2:dijkstra").get_ydata()) == expected
    level = _line(figure, "ground:d2").get_ydata()
    distance = _line(figure, "ground:d2").get_xdata()
    # Over every node of the route the line is at its ground elevation (4 → 5 → 2).
    node_distances = plot.distance_along([(*p[:2], 0) for p in points])
    for (_, gid), at in zip([n for n in d2.dijkstra.nodes], node_distances):
        assert np.interp(at, distance, level) == pytest.approx(ELEVATIONS[gid])


def test_mission_flight_of_an_amsl_mission_starts_at_home_and_lands_on_the_ground(amsl):
    scenario, plans = amsl
    d2 = plans[1]
    landing = route_to_mission(scenario.network, d2.dijkstra, flavour="px4", settings=scenario.mission)
    points = plot.mission_flight(landing)
    assert points[0] == (landing.home.lat, landing.home.lon, ELEVATIONS["4"])
    assert points[-1][2] == ELEVATIONS["2"] and points[-2][2] == 1980
    rtl = route_to_mission(scenario.network, d2.dijkstra, flavour="px4", settings=scenario.mission, end="rtl")
    points = plot.mission_flight(rtl)
    assert points[0] == points[-1] == (rtl.home.lat, rtl.home.lon, ELEVATIONS["4"])


def test_above_take_off_the_ground_line_is_at_0_and_the_axis_says_so():
    scenario = load_scenario(hilly("home", low=60, high=120))
    d1 = plan(scenario)[0]
    figure = plot.altitude_profile(scenario.network, d1, missions=plot.route_missions(scenario, [d1])["d1"])
    assert set(_line(figure, "ground:d1").get_ydata()) == {0.0}
    altitude = _line(figure, "profile:d1:dijkstra").get_ydata()
    assert altitude[0] == altitude[-1] == 0.0
    assert figure.axes[0].get_ylabel() == "altitude above take-off (m)"
    assert figure.axes[0].get_ylim()[0] < 0 < 120 < figure.axes[0].get_ylim()[1]
