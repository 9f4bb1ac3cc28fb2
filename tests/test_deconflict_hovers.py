"""Issue 23 (1, 2): every planned hover is in the mission, held as long as planned, and in the energy.

Scenarios of our own: a 4 x 4 street grid where an emergency flight crosses two others that may not
wait on the ground, so each hovers at the node before the crossing (``hover_crossing``), and a random
demand (``zsp demand``, every node a hover node, 30 s windows). The oracles share no code with what
they check: mission files are read with pymavlink's WPL loader and as plain JSON (QGC's schema), a
hold is matched to its node by the scenario's own coordinates, conflicts are counted by
tests/_conflict_counter.py, energies by the leg-by-leg flight model and Liu's hover power.
"""

from __future__ import annotations

import dataclasses
import json
import re
import math
import time
from datetime import datetime, timezone

import pytest
from hypothesis import given, settings, strategies as st
from pymavlink import mavwp

from _conflict_counter import count_conflicts
from _deconflict_fixtures import HOVER_ALTITUDE_M as ALTITUDE_M
from _deconflict_fixtures import grid_data, grid_scenario, hover_crossing, request
from _gateway_fixtures import takeoffs
from missions.build import check_holds
from missions.errors import RouteError
from missions.items import Command, Flavour
from planner.deconflict import DeconflictSettings, Separation, deconflict
from planner.flight.aircraft import IRIS_PLUS
from planner.flight.hover import holding_power_w
from planner.flight.flown import mission_times
from planner.flight.model import Wind, route_flight
from planner.flight.power import forward_power, hover_power
from planner.fuzzy import Triangular
from sitl_stubs.fleet import Fleet
from sitl_stubs.peer import Peer
from zsp.cli import main
from zsp.deconfliction import deconflict_scenario
from zsp.scenario import load_scenario

START = "2026-12-16T17:00:00Z"
SEP = Separation()                                   # the scenario's default minima


def demand(tmp_path) -> dict:
    """20 random flights over 2 minutes on a 5 x 5 grid, each within 30 s of its time, hovering anywhere."""
    base = grid_data(5, 5, layers=(("low", ALTITUDE_M),), spacing_deg=0.004, beta=0.2)
    base["deconfliction"] = {"start_time": START, "hover_nodes": [n["id"] for n in base["network"]["nodes"]]}
    (tmp_path / "base.json").write_text(json.dumps(base))
    assert main(["demand", str(tmp_path / "base.json"), "--flights", "20", "--window", "2", "--seed", "1",
                 "--min-distance", "800", "--out", str(tmp_path / "demand.json")]) == 0
    data = json.loads((tmp_path / "demand.json").read_text())
    for i, drone in enumerate(data["drones"]):
        drone["departure_s"] = [drone["departure_s"][0], drone["departure_s"][0] + 30]
        drone["flavour"] = ("ardupilot", "px4")[i % 2]
    return data


def _write(tmp_path, data) -> str:
    path = tmp_path / "s.json"
    path.write_text(json.dumps(data))
    return str(path)


def _plan(path: str, capsys) -> dict:
    capsys.readouterr()
    main(["plan", path, "--deconflict", "--json"])
    return {d["id"]: d for d in json.loads(capsys.readouterr().out)["drones"]}


def _planned_holds(data: dict, plan: dict) -> dict[str, list[tuple]]:
    """Per drone, ``(lat, lon, altitude, seconds)`` of every planned hover, at its node by the scenario's coordinates."""
    where = {n["id"]: (n["lat"], n["lon"]) for n in data["network"]["nodes"]}
    return {drone: [(*where[leg["head"][1]], ALTITUDE_M, hover) for leg, hover in zip(entry["legs"], entry["hovers_s"])
                    if hover]
            for drone, entry in plan.items() if "error" not in entry}


def _mission_rows(path, fmt: str) -> list[tuple]:
    """``(command, param1, lat, lon, alt)`` of every mission item of a written file, read independently."""
    if fmt == "wpl":
        loader = mavwp.MAVWPLoader()
        loader.load(str(path))
        return [(w.command, w.param1, w.x, w.y, w.z) for w in (loader.wp(i) for i in range(1, loader.count()))]
    items = json.loads(path.read_text())["mission"]["items"]
    return [(i["command"], i["params"][0], i["params"][4], i["params"][5], i["params"][6]) for i in items]


def _holds(rows) -> list[tuple]:
    return [(lat, lon, alt, p1) for command, p1, lat, lon, alt in rows if command == Command.NAV_WAYPOINT and p1]


def _same(found: list[tuple], expected: list[tuple]) -> bool:
    return len(found) == len(expected) and all(
        math.isclose(a[0], b[0], abs_tol=1e-7) and math.isclose(a[1], b[1], abs_tol=1e-7) and a[2:] == b[2:]
        for a, b in zip(sorted(found), sorted(expected)))


def _flown(result, holds: dict[str, list[tuple]], data: dict) -> list[tuple]:
    """The placed flights in the counter's form, each hovering what its mission holds (none: no hover)."""
    where = {n["id"]: (n["lat"], n["lon"]) for n in data["network"]["nodes"]}
    flights = []
    for p in result.placed:
        held = {(round(lat, 7), round(lon, 7)): seconds for lat, lon, _, seconds in holds.get(p.request.id, [])}
        hovers = tuple(held.get(tuple(round(x, 7) for x in where[leg.head[1]]), 0.0) if leg.horizontal_m else 0.0
                       for leg in p.chosen.legs)
        flights.append((p.request.id, p.chosen.legs, p.chosen.durations, p.departure_s, hovers))
    return flights


@pytest.mark.parametrize("scenario", ["crossing", "demand"])
@pytest.mark.parametrize("fmt", ["plan", "wpl"])
def test_every_planned_hover_is_a_hold_at_its_node_and_flown_as_exported_it_has_no_conflict(scenario, fmt, tmp_path,
                                                                                            capsys):
    data = hover_crossing() if scenario == "crossing" else demand(tmp_path)
    path = _write(tmp_path, data)
    plan = _plan(path, capsys)
    expected = _planned_holds(data, plan)
    hovering = [drone for drone, holds in expected.items() if holds]
    flavours = {d["id"]: d.get("flavour", "ardupilot") for d in data["drones"]}
    assert len(hovering) >= 2 and (scenario == "demand" or {flavours[d] for d in hovering} == {"ardupilot", "px4"})
    assert all(h == int(h) for holds in expected.values() for *_, h in holds)          # whole seconds
    out = tmp_path / "out"
    assert main(["export", path, "--deconflict", "--format", fmt, "--out", str(out)]) == (0 if all(
        "error" not in entry for entry in plan.values()) else 1)
    suffix = {"plan": ".plan", "wpl": ".waypoints"}[fmt]
    found = {drone: _holds(_mission_rows(out / f"{drone}{suffix}", fmt)) for drone in expected}
    for drone in expected:
        assert _same(found[drone], expected[drone]), (drone, found[drone], expected[drone])
    result, _ = deconflict_scenario(load_scenario(path))
    assert {p.request.id: list(p.hovers) for p in result.placed} == {d: plan[d]["hovers_s"] for d in expected}
    assert count_conflicts(_flown(result, found, data), SEP.horizontal_m, SEP.vertical_m, 0.1)["total"] == 0
    # what the missions flew before: no hold, the rest of the flight as planned
    assert count_conflicts(_flown(result, {}, data), SEP.horizontal_m, SEP.vertical_m, 0.1)["total"] > 0


def test_zsp_upload_deconflict_leaves_every_hover_on_the_vehicles(tmp_path, capsys):
    """The simulated ArduPilot keeps the hold in its 16-bit p1 and the PX4 as its float time_inside
    (sitl_stubs.behaviours), and both read back verified."""
    data = hover_crossing()
    plan = _plan(_write(tmp_path, data), capsys)
    expected = _planned_holds(data, plan)
    flavours = [Flavour(d.get("flavour", "ardupilot")) for d in data["drones"]]
    at = takeoffs(data)                                          # each vehicle stands at its takeoff point
    with Fleet([Peer(flavour, system_id=d["system_id"], home=at) for flavour, d in zip(flavours, data["drones"])]) as fleet:
        for drone, peer in zip(data["drones"], fleet.peers):
            drone["link"] = peer.url
        path = _write(tmp_path, data)
        start = datetime.fromtimestamp(math.ceil(time.time() + 600), timezone.utc)
        code = main(["upload", path, "--deconflict", "--start", start.isoformat()])
        out = capsys.readouterr().out
        stored = {d["id"]: peer.stored() for d, peer in zip(data["drones"], fleet.peers)}
    assert code == 0, out
    for drone in ("b", "c"):
        rows = [(i.command, i.param1, i.x / 1e7, i.y / 1e7, i.z) for i in stored[drone]]
        assert expected[drone] and _same(_holds(rows), expected[drone]), (drone, rows)


def test_a_hold_is_refused_where_the_flavour_would_not_fly_it():
    assert check_holds(None, 4, Flavour.ARDUPILOT) == [0.0] * 4
    assert check_holds([0, 29, 0, 0], 4, Flavour.ARDUPILOT) == [0.0, 29.0, 0.0, 0.0]
    assert check_holds([0, 2.5, 0, 0], 4, Flavour.PX4) == [0.0, 2.5, 0.0, 0.0]        # float32 time_inside
    for holds, flavour, says in [([0, 2.5, 0, 0], Flavour.ARDUPILOT, "whole seconds up to 65535"),
                                 ([0, 65536, 0, 0], Flavour.ARDUPILOT, "whole seconds up to 65535"),
                                 ([3, 0, 0, 0], Flavour.PX4, "leg 0 is the takeoff"),
                                 ([0, 0, 0, 3], Flavour.PX4, "leg 3 is the landing"),
                                 ([0, -1, 0, 0], Flavour.PX4, "seconds >= 0"),
                                 ([0, math.nan, 0, 0], Flavour.PX4, "seconds >= 0"),
                                 ([0, 1, 0], Flavour.PX4, "4 legs, got 3 holds")]:
        with pytest.raises(RouteError, match=says):
            check_holds(holds, 4, flavour)


def test_hovers_are_whole_seconds_unless_the_step_is_zero():
    network = grid_scenario(4, 4, layers=(("low", ALTITUDE_M),), spacing_deg=0.004).network
    requests = [request(network, "a", "2-0", "2-3", 42, k=1, window=0),            # the crossing's, planner alone
                request(network, "b", "0-1", "3-1", 0, k=1, window=0, priority=1)]
    hovers = {}
    for step in (1.0, 0.0):
        settings_ = DeconflictSettings(separation=SEP, hover_nodes=frozenset({"1-1"}), max_hover_s=300.0,
                                       hover_step_s=step)
        result = deconflict(requests, network.layers, settings_)
        b = result.placements[1]
        assert b.error is None and sum(b.hovers) > 0
        hovers[step] = [h for h in b.hovers if h]
        flights = [(p.request.id, p.chosen.legs, p.chosen.durations, p.departure_s, p.hovers) for p in result.placed]
        assert count_conflicts(flights, SEP.horizontal_m, SEP.vertical_m, 0.1)["total"] == 0
    assert all(h == int(h) for h in hovers[1.0]) and any(h != int(h) for h in hovers[0.0])
    assert sum(hovers[1.0]) >= sum(hovers[0.0])          # never shorter than the hover it rounds up


# --- energy ------------------------------------------------------------------------------------------------

def small_battery(usable_wh: float, **deconfliction) -> dict:
    """The hover crossing with b and c on an IRIS+ whose usable battery is ``usable_wh``."""
    data = hover_crossing(**deconfliction)
    data["aircraft"] = {"small": {"base": "iris-plus", "battery_wh": usable_wh / (1 - IRIS_PLUS.reserve_fraction)}}
    for drone in data["drones"][1:]:
        drone["aircraft"] = "small"
    return data


def test_every_placed_flight_reports_its_energy_with_its_hovers(tmp_path, capsys):
    path = _write(tmp_path, hover_crossing())
    plan = _plan(path, capsys)
    scenario = load_scenario(path)
    hover_w = float(hover_power(IRIS_PLUS.weight_n, IRIS_PLUS.power))           # calm air: Liu's hover power
    for drone in scenario.drones:
        entry = plan[drone.id]
        route = next(p for p in deconflict_scenario(scenario)[0].placed if p.request.id == drone.id).chosen.route
        aircraft = scenario.aircraft_of(drone)                                   # c flies PX4: iris-plus@px4
        flown = route_flight(scenario.network, route, aircraft,                 # the leg-by-leg model
                             times=mission_times(scenario.network, aircraft, scenario.airspace.flight)).energy_wh
        hovered = sum(entry["hovers_s"]) * hover_w / 3600
        m, alpha, beta = entry["energy_wh"]
        assert m == pytest.approx(flown.m + hovered) and (alpha, beta) == pytest.approx((flown.alpha, flown.beta))
        assert entry["hover_energy_wh"] == pytest.approx([hovered, 0.0, 0.0])
        assert (entry["energy_possibility"], entry["energy_necessity"], entry["usable_wh"]) == (1.0, 1.0, 45.288)
    assert plan["b"]["hover_energy_wh"][0] > 1.0                                # about 30 s at 139 W


def _route_wh(tmp_path, capsys, drone: str = "b") -> float:
    """A drone's route's pessimistic energy (Wh, its hover apart) on the IRIS+, from the plan with no
    battery limit (b flies ArduPilot, c PX4: each timed by its own firmware's model)."""
    entry = _plan(_write(tmp_path, hover_crossing()), capsys)[drone]
    m, _, beta = entry["energy_wh"]
    return m + beta - entry["hover_energy_wh"][0]


def test_a_hover_beyond_the_battery_is_not_planned_and_the_refusal_says_so(tmp_path, capsys):
    """b's route fits its battery with 0.47 Wh to spare (12 s at 139 W), c's (PX4, a shorter flight) with
    a little more; their hovers of about 30 s would need more."""
    routes = {drone: _route_wh(tmp_path, capsys, drone) for drone in ("b", "c")}
    usable = routes["b"] + 0.47
    code = main(["plan", _write(tmp_path, small_battery(usable)), "--deconflict", "--json"])
    drones = {d["id"]: d for d in json.loads(capsys.readouterr().out)["drones"]}
    assert code == 1
    hover_w = float(hover_power(IRIS_PLUS.weight_n, IRIS_PLUS.power))
    for drone in ("b", "c"):
        assert "hovers_s" not in drones[drone]
        found = re.search(r"its battery leaves ([0-9.]+) Wh for hovering, ([0-9]+) s at most", drones[drone]["error"])
        assert found, drones[drone]["error"]
        spare = usable - routes[drone]
        assert float(found[1]) == pytest.approx(spare, abs=0.006)
        assert abs(int(found[2]) - spare * 3600 / hover_w) <= 1 and int(found[2]) < 30     # whole seconds
    assert "12 s at most" in drones["b"]["error"]
    assert drones["a"]["energy_necessity"] == 1.0


def test_a_flight_the_battery_keeps_from_hovering_waits_on_the_ground_instead(tmp_path, capsys):
    usable = _route_wh(tmp_path, capsys) + 0.47
    plan = _plan(_write(tmp_path, small_battery(usable, max_delay_s=120)), capsys)
    for drone in ("b", "c"):
        entry = plan[drone]
        assert "error" not in entry and entry["delay_s"] > 0, entry
        m, _, beta = entry["energy_wh"]
        assert m + beta <= usable and entry["energy_necessity"] == 1.0
    unlimited = _plan(_write(tmp_path, hover_crossing(max_delay_s=120)), capsys)
    assert unlimited["b"]["delay_s"] == 0 and sum(unlimited["b"]["hovers_s"]) > 0      # hovering arrives as early


def test_a_route_the_battery_cannot_fly_is_no_candidate_even_on_the_whole_graph(tmp_path, capsys):
    code = main(["plan", _write(tmp_path, small_battery(5.0)), "--deconflict", "--json"])
    drones = {d["id"]: d for d in json.loads(capsys.readouterr().out)["drones"]}
    assert code == 1 and "error" not in drones["a"]
    for drone in ("b", "c"):
        assert "no route is within its battery" in drones[drone]["error"]


def test_the_whole_graph_search_takes_no_route_beyond_the_battery():
    from planner.deconflict import Airspace
    from planner.deconflict.energy import Battery
    from planner.deconflict.graph_sipp import GraphSIPP
    from planner.deconflict.reservations import ReservationTable

    network = grid_scenario().network
    graph = GraphSIPP(network, Airspace(network.layers, SEP), IRIS_PLUS, 0.1)
    ends = (ReservationTable(), ("low", "0-0"), ("low", "2-2"), 0.0, 60.0)
    found = graph.place(*ends)
    assert found is not None
    energy = found[1].energy_wh
    assert energy.corners == pytest.approx(route_flight(network, found[1].route, IRIS_PLUS).energy_wh.corners)
    short = dataclasses.replace(IRIS_PLUS, battery_wh=(energy.upper - 0.01) / (1 - IRIS_PLUS.reserve_fraction))
    assert graph.place(*ends, battery=Battery(short, 1.0)) is None
    half = Battery(short, 0.5)                                   # the necessity asked for decides
    again = graph.place(*ends, battery=half)
    assert again is not None and half.necessity(again[1].energy_wh) >= 0.5


@settings(max_examples=60, deadline=None)
@given(st.floats(0.0, 14.0), st.floats(0.0, 4.0), st.floats(0.0, 4.0), st.floats(0.0, 1.0), st.floats(0.0, 1.0))
def test_the_power_of_holding_position_bounds_every_wind_in_its_cut(modal, alpha, beta, level, where):
    """Holding position in a wind of speed s is flying at airspeed s: forward_power(W, s) at every s of
    the wind's α-cut lies in the fuzzy power's α-cut."""
    wind = Triangular(modal, min(alpha, modal), beta)
    if wind.upper >= IRIS_PLUS.max_speed_m_s:
        return
    power = holding_power_w(IRIS_PLUS, Wind(wind))
    low, high = wind.m - (1 - level) * wind.alpha, wind.m + (1 - level) * wind.beta
    speed = low + where * (high - low)
    a1, a2, a3, a4 = power.corners
    cut = (a1 + level * (a2 - a1), a4 - level * (a4 - a3))
    assert cut[0] - 1e-9 <= float(forward_power(IRIS_PLUS.weight_n, speed, IRIS_PLUS.power)) <= cut[1] + 1e-9


def test_the_simulated_vehicles_keep_a_hold_as_their_firmware_does():
    """Why the plan's hovers are whole seconds: ArduPilot keeps a waypoint's hold in the 16-bit p1."""
    import numpy as np

    from missions.items import Frame, MissionItem
    from sitl_stubs.behaviours import ARDUPILOT_MISSION_STORAGE, PX4_MISSION_STORAGE

    item = MissionItem(seq=1, frame=Frame.GLOBAL_RELATIVE_ALT_INT, command=Command.NAV_WAYPOINT, param1=29.7,
                       param2=2.0, param4=math.nan, x=218840000, y=-1022860000, z=ALTITUDE_M)
    assert ARDUPILOT_MISSION_STORAGE.keep(item).param1 == 29.0            # the fraction is not flown
    assert PX4_MISSION_STORAGE.keep(item).param1 == float(np.float32(29.7))
    assert ARDUPILOT_MISSION_STORAGE.keep(dataclasses.replace(item, param1=29.0)).param1 == 29.0


def test_the_mission_geojson_shows_each_hold_at_its_node(tmp_path, capsys):
    data = hover_crossing()
    path = _write(tmp_path, data)
    expected = _planned_holds(data, _plan(path, capsys))
    assert main(["export", path, "--deconflict", "--format", "geojson", "--out", str(tmp_path / "out")]) == 0
    for drone in ("b", "c"):
        features = json.loads((tmp_path / "out" / f"{drone}.geojson").read_text())["features"]
        holds = [(*reversed(f["geometry"]["coordinates"][:2]), f["geometry"]["coordinates"][2], f["properties"]["hold_s"])
                 for f in features if f["properties"]["feature"] == "hold"]
        assert _same(holds, expected[drone])
