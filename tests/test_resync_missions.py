"""Time resynchronisation in the missions: an ArduPilot waypoint followed by NAV_DELAY until a UTC time."""

from __future__ import annotations

import json
from datetime import datetime, timedelta, timezone

import pytest

from _deconflict_fixtures import grid_scenario, hover_crossing
from missions.build import route_to_mission
from missions.errors import RouteError
from missions.items import Command
from missions.start import retimed
from missions.settings import MissionSettings
from planner.airspace.legs import route_legs
from planner.deconflict.resync import Resync
from planner.search.routes import route_from_nodes
from zsp.cli import main
from zsp.deconfliction import deconflict_scenario, given_routes, planned_holds
from zsp.jobs import build_missions
from zsp.scenario import load_scenario

START = datetime(2026, 12, 16, 17, 0, tzinfo=timezone.utc)


@pytest.fixture(scope="module")
def route():
    network = grid_scenario(3, 3).network
    path = [("low", "0-0"), ("low", "0-1"), ("low", "0-2"), ("low", "1-2")]
    return network, route_from_nodes(network.graph, "dijkstra", path)


def synced_mission(route, after_s: float):
    """The ArduPilot mission of ``route`` leaving at START, holding at node 0-2 until ``after_s`` later."""
    network, found = route
    sync = next(k for k, leg in enumerate(route_legs(network, found)) if leg.head[1] == "0-2")
    return route_to_mission(network, found, flavour="ardupilot", settings=MissionSettings(), departure=START,
                            holds_until={sync: START + timedelta(seconds=after_s)})


def test_an_ardupilot_mission_holds_at_the_sync_node_until_its_utc_time(route):
    network, _ = route
    real = synced_mission(route, 97.25).real_items
    delays = [i for i, item in enumerate(real) if item.command == Command.NAV_DELAY]
    assert delays[0] == 0 and len(delays) == 3                     # the departure's, then the sync's two
    first, fraction = real[delays[1]], real[delays[2]]
    waypoint = real[delays[1] - 1]
    assert waypoint.command == Command.NAV_WAYPOINT and waypoint.param1 == 0
    node = network.graph.nodes[("low", "0-2")]
    assert (waypoint.x / 1e7, waypoint.y / 1e7) == pytest.approx((node["lat"], node["lon"]), abs=1e-6)
    assert (first.param1, first.param2, first.param3, first.param4) == (-1.0, 17.0, 1.0, 37.0)
    assert int(fraction.param1 * 1000) == 250 and delays[2] == delays[1] + 1
    assert real[delays[2] + 1].command == Command.NAV_WAYPOINT


def test_a_hold_until_a_time_is_refused_where_nav_delay_is_relative(route):
    network, found = route
    with pytest.raises(RouteError, match="relative"):
        route_to_mission(network, found, flavour="px4", settings=MissionSettings(), holds_until={2: START})
    with pytest.raises(RouteError, match="between the takeoff"):
        route_to_mission(network, found, flavour="ardupilot", settings=MissionSettings(), holds_until={0: START})


def test_a_mission_retimed_for_a_vehicle_clock_moves_its_syncs_by_as_much(route):
    """gateway.fleet retimes a mission for the vehicle clock's offset: its hold until a time mid-mission
    is on that clock too, so it moves by the same offset (here 0.75 s: the fraction item appears)."""
    mission = synced_mission(route, 97.0)
    moved = retimed(mission, START + timedelta(seconds=0.75))
    delays = [item for item in moved.real_items if item.command == Command.NAV_DELAY]
    assert [(d.param1, d.param2, d.param3, d.param4) for d in delays[::2]] == [(-1.0, 17.0, 0.0, 0.0),
                                                                           (-1.0, 17.0, 1.0, 37.0)]
    assert [int(d.param1 * 1000) for d in delays[1::2]] == [750, 750]
    assert [i.seq for i in moved.items] == list(range(len(moved.items)))
    assert [i.command for i in moved.real_items if i.command != Command.NAV_DELAY] == \
        [i.command for i in mission.real_items if i.command != Command.NAV_DELAY]


def test_a_scenario_with_resync_holds_its_ardupilot_drones_at_their_syncs_and_never_a_px4_one(tmp_path, capsys):
    """``deconfliction.resync``: the ArduPilot drone's route stops at its sync points and its exported
    mission holds each until its UTC time (the plan's start plus the sync's time); the PX4 drone is not
    synced (its NAV_DELAY is relative); a bad spread is refused naming the field, exit 2."""
    data = hover_crossing(resync={"spread_s": 5}, max_delay_s=900, hover_nodes=[])
    scenario = load_scenario(data)
    assert scenario.deconfliction.settings.resync == Resync(spread_s=5.0)
    result, _ = deconflict_scenario(scenario, graph_search="off")
    placed = {p.request.id: p for p in result.placed}
    assert placed["b"].syncs and not placed["c"].syncs
    holds = planned_holds(result, START)
    built = {m.plan.drone.id: m for m in build_missions(scenario, [given_routes(scenario, result)[d] for d in placed],
                                                        holds=holds, departures={d: START for d in placed})}
    real = built["b"].mission.real_items
    untils = [i for i, item in enumerate(real) if item.command == Command.NAV_DELAY and item.param1 <= 0][1:]
    assert len(untils) == len(placed["b"].syncs)
    for index, (_, until, _) in zip(untils, placed["b"].syncs):
        when = START + timedelta(seconds=until)
        assert real[index - 1].command == Command.NAV_WAYPOINT and real[index - 1].param1 == 0
        assert (real[index].param2, real[index].param3, real[index].param4) == (when.hour, when.minute, when.second)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(hover_crossing(resync={"spread_s": 0.25})))
    assert main(["plan", str(path), "--deconflict"]) == 2
    assert "deconfliction.resync.spread_s" in capsys.readouterr().err
