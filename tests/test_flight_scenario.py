"""The scenario's flight fields (aircraft, winds, altitude reference, elevations, flight settings) and plan()."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import pytest

from planner.flight.aircraft import IRIS_PLUS, M210
from planner.errors import ScenarioError
from planner.flight.flown import mission_times
from planner.flight.model import Wind, route_flight
from planner.flight.table import annotate_routes
from planner.fuzzy import Triangular
from planner.planning import plan
from zsp.scenario import load_scenario

GOLDEN = json.loads((Path(__file__).parent / "data" / "golden.json").read_text())


def scenario(**changes):
    data = copy.deepcopy(GOLDEN)
    data.update(changes)
    return data


def error_of(data) -> str:
    with pytest.raises(ScenarioError) as info:
        load_scenario(data)
    return str(info.value)


def test_defaults_fly_the_bundled_default_type_in_calm_air():
    loaded = load_scenario(scenario())
    assert loaded.drones[0].aircraft == "iris-plus" and loaded.aircraft_of(loaded.drones[0]) is IRIS_PLUS
    assert loaded.winds == {} and loaded.flight.min_energy_necessity == 1.0 and loaded.flight.objective == "length"
    assert loaded.network.altitude_reference == "home"


def test_aircraft_types_from_a_base_or_in_full():
    loaded = load_scenario(scenario(
        aircraft={
            "courier": {"base": "m210", "payload_kg": 1.2, "cruise_speed_m_s": {"default": 12, "low": 8}},
            "tiny": {"empty_mass_kg": 0.9, "battery_wh": 40, "max_speed_m_s": 15, "climb_rate_m_s": 2,
                     "descent_rate_m_s": 1, "cruise_speed_m_s": 9,
                     "power": {"k1": 0.8554, "k2": 0.3051, "c2": 0.3177, "c4": 0.0296, "c5": 0.0279}},
        },
        drones=[{"id": "a", "system_id": 1, "origin": 1, "destination": 5, "aircraft": "courier"},
                {"id": "b", "system_id": 2, "origin": 1, "destination": 5, "aircraft": "tiny"},
                {"id": "c", "system_id": 3, "origin": 1, "destination": 5}],
        flight={"default_aircraft": "m210", "min_energy_necessity": 0.5}))
    courier, tiny, default = (loaded.aircraft_of(d) for d in loaded.drones)
    assert courier.payload_kg == 1.2 and courier.battery_wh == M210.battery_wh and courier.name == "courier"
    assert courier.cruise_speed("low") == 8 and courier.cruise_speed("other") == 12
    assert tiny.power.c1 == pytest.approx(IRIS_PLUS.power.c1) and tiny.cruise_speed("low") == 9
    assert default is M210 and loaded.flight.min_energy_necessity == 0.5


@pytest.mark.parametrize("changes, message", [
    ({"aircraft": {"x": {"base": "m210", "battery_wh": 0}}}, "aircraft.x: battery_wh must be a number > 0, got 0.0"),
    ({"aircraft": {"x": {"base": "m210", "payload_kg": 30}}}, "aircraft.x.payload_kg: must be in [0, 25], got 30.0"),
    ({"aircraft": {"x": {"base": "m210", "payload_kg": 2}}}, "aircraft.x: empty mass 4.57 kg + payload 2 kg exceeds"),
    ({"aircraft": {"x": {"base": "m210", "lenght": 2}}}, "aircraft.x.lenght: unknown field"),
    ({"aircraft": {"x": {"base": "dji"}}}, "aircraft.x.base: unknown bundled type 'dji'"),
    ({"aircraft": {"m210": {"base": "m210"}}}, "aircraft.m210: 'm210' is a bundled type"),
    ({"aircraft": {"x": {"empty_mass_kg": 1}}}, "aircraft.x.battery_wh: missing field (or give \"base\""),
    ({"aircraft": {"x": {"base": "m210", "cruise_speed_m_s": {"mid": 5}}}}, "aircraft.x.cruise_speed_m_s.mid: unknown layer"),
    ({"aircraft": {"x": {"base": "m210", "cruise_speed_m_s": 30}}}, "cruise_speed_m_s 30 m/s is above max_speed_m_s 17"),
    ({"aircraft": {"x": {"base": "m210", "power": {"k2": -1}}}}, "aircraft.x.power.k2: must be > 0, got -1.0"),
    ({"aircraft": {"": {"base": "m210"}}}, "an aircraft type needs a name, got ''"),
    ({"aircraft": {" ": {"base": "m210"}}}, "an aircraft type needs a name, got ' '"),
    ({"aircraft": {"x": {"base": "m210", "cruise_speed_m_s": {}}}},
     "aircraft.x.cruise_speed_m_s: give one ground speed, or {\"default\": speed, layer: speed, ...} with at least one"),
    ({"drones": [{"id": "a", "system_id": 1, "origin": 1, "destination": 5, "aircraft": "zeppelin"}]},
     "drones[0].aircraft: unknown aircraft 'zeppelin'"),
    ({"flight": {"min_energy_necessity": 1.5}}, "flight.min_energy_necessity: a necessity degree is in [0, 1], got 1.5"),
    ({"flight": {"objective": "time"}}, "flight.objective: expected one of ['length', 'energy'], got 'time'"),
    ({"flight": {"default_aircraft": "x"}}, "flight.default_aircraft: unknown aircraft 'x'"),
    ({"layers": [{"name": "low", "altitude_m": 30, "wind": {"speed_m_s": [5, 6, 1]}}]},
     "layers[0].wind.speed_m_s: negative lower bound -1.0"),
    ({"layers": [{"name": "low", "altitude_m": 30, "wind": {"speed_m_s": 70}}]},
     "layers[0].wind.speed_m_s: a wind speed is in [0, 60] m/s, got 70"),
    ({"layers": [{"name": "low", "altitude_m": 30, "wind": {"speed_m_s": 5, "from_deg": [400, 0, 0]}}]},
     "layers[0].wind.from_deg: a direction is [m, alpha, beta] degrees with 0 <= m < 360"),
    ({"layers": [{"name": "low", "altitude_m": 30, "wind": {"from_deg": 10}}]}, "layers[0].wind.speed_m_s: missing field"),
    ({"altitude_reference": "agl"}, "altitude_reference: expected one of ['home', 'amsl'], got 'agl'"),
    ({"altitude_reference": "amsl"}, "altitude_reference: 'amsl': node 1: an AMSL altitude reference needs its elevation_m"),
])
def test_bad_flight_fields_name_the_field_and_the_value(changes, message):
    assert message in error_of(scenario(**changes))


def test_layer_winds():
    loaded = load_scenario(scenario(layers=[{"name": "low", "altitude_m": 30,
                                             "wind": {"speed_m_s": [6, 2, 4], "from_deg": [270, 20, 20]}}]))
    assert loaded.winds == {"low": Wind(Triangular(6, 2, 4), Triangular(270, 20, 20))}
    assert load_scenario(scenario(layers=[{"name": "low", "altitude_m": 30, "wind": {"speed_m_s": 3}}])).winds == {
        "low": Wind(Triangular(3.0))}


def amsl(tmp_path=None, elevations=None, altitude=1950):
    data = scenario(altitude_reference="amsl", layers=[{"name": "low", "altitude_m": altitude}])
    for i, node in enumerate(data["network"]["nodes"]):
        if elevations is None:
            node["elevation_m"] = 1880 + 5 * i
    if elevations is not None:
        data["network"]["elevations"] = elevations
    return data


def test_amsl_with_inline_elevations():
    loaded = load_scenario(amsl())
    network = loaded.network
    assert network.altitude_reference == "amsl" and network.ground(("low", 3)) == 1890.0
    assert ("altitude_reference: 'amsl': layer 'low': 1929 m AMSL is less than 30 m above the ground at node 5 "
            "(1900 m AMSL)" in error_of(amsl(altitude=1929)))
    bad = amsl()
    bad["network"]["nodes"][0]["elevation_m"] = 12000
    assert "network.nodes[0].elevation_m: an elevation is a number of metres AMSL in [-500, 9000], got 12000" in error_of(bad)


def test_amsl_with_an_elevations_file(tmp_path):
    csv_file = tmp_path / "elevations.csv"
    csv_file.write_text("id,elevation_m\n" + "".join(f"{i},{1800 + i}\n" for i in range(1, 6)))
    data = amsl(elevations="elevations.csv")
    path = tmp_path / "scenario.json"
    path.write_text(json.dumps(data))
    assert load_scenario(path).network.ground(("low", 4)) == 1804.0
    (tmp_path / "elevations.json").write_text(json.dumps({str(i): 1700 + i for i in range(1, 6)}))
    path.write_text(json.dumps(amsl(elevations="elevations.json")))
    assert load_scenario(path).network.ground(("low", 2)) == 1702.0
    csv_file.write_text("id,elevation_m\n" + "".join(f"{i},{1800 + i}\n" for i in range(1, 6)) + "9,1800\n")
    path.write_text(json.dumps(amsl(elevations="elevations.csv")))
    assert load_scenario(path).network.ground(("low", 4)) == 1804.0      # an id the network does not hold: passed over
    csv_file.write_text("id,elevation_m\n9,1800\n10,1800\n")
    with pytest.raises(ScenarioError, match=r"network.elevations: elevations.csv: none of its 2 ids is a node"):
        load_scenario(path)
    csv_file.write_text("id,elevation_m\n1,1800\n2,1800\n1,1801\n")
    with pytest.raises(ScenarioError, match=r"elevations.csv:4: node '1' is given twice \(first at elevations.csv:2\)"):
        load_scenario(path)
    (tmp_path / "twice.json").write_text('{"1": 1800, "2": 1800, "1": 1801}')
    path.write_text(json.dumps(amsl(elevations="twice.json")))
    with pytest.raises(ScenarioError, match=r"twice.json: 1: node '1' is given twice"):
        load_scenario(path)
    path.write_text(json.dumps(amsl(elevations="elevations.csv")))
    csv_file.write_text("id,height\n")
    with pytest.raises(ScenarioError, match=r"elevations.csv:1: expected the header 'id,elevation_m'"):
        load_scenario(path)
    csv_file.write_text("id,elevation_m\n1,high\n")
    with pytest.raises(ScenarioError, match=r"elevations.csv:2: an elevation is a number .* got \"high\""):
        load_scenario(path)


def test_every_route_gets_its_flight():
    loaded = load_scenario(scenario(layers=[{"name": "low", "altitude_m": 30, "wind": {"speed_m_s": [4, 2, 2]}}]))
    (drone_plan,) = plan(loaded)
    for route in (drone_plan.dijkstra, *drone_plan.pareto, drone_plan.crisp):
        expected = route_flight(loaded.network, route, IRIS_PLUS, winds=loaded.winds,
                                times=mission_times(loaded.network, IRIS_PLUS, loaded.flight))
        assert route.flight.energy_wh.corners == pytest.approx(expected.energy_wh.corners, rel=1e-12)
        assert route.flight.duration_s.corners == pytest.approx(expected.duration_s.corners, rel=1e-12)
        assert route.flight.battery_ok and route.flight.capacity_wh == IRIS_PLUS.usable_wh


def test_a_drone_whose_battery_flies_no_route_gets_an_error_naming_energy_and_capacity():
    data = scenario(aircraft={"weak": {"base": "iris-plus", "battery_wh": 2.0}},
                    drones=[{"id": "a", "system_id": 1, "origin": 1, "destination": 5, "aircraft": "weak"},
                            {"id": "b", "system_id": 2, "origin": 1, "destination": 5}])
    weak, strong = plan(load_scenario(data))
    assert strong.error is None
    assert weak.error.startswith("no route is within its battery: the most certain, ")
    assert "Nec(E <= C) = 0.00 < 1, and aircraft 'weak' has 1.6 Wh usable (2.0 Wh less 20% reserve)" in weak.error
    # the most certain route, of those equally certain the one needing least at worst
    best = max((weak.dijkstra, *weak.pareto, weak.crisp), key=lambda r: (r.flight.necessity, -r.flight.energy_wh.upper))
    assert f"needs {best.flight.energy_wh.lower:.1f} to {best.flight.energy_wh.upper:.1f} Wh" in weak.error
    assert weak.dijkstra is not None and not weak.dijkstra.flight.battery_ok      # routes kept, marked


def test_the_threshold_is_the_scenarios():
    reference = plan(load_scenario(scenario()))[0].dijkstra.flight.energy_wh
    capacity = (reference.corners[2] + reference.corners[3]) / 2           # between the core's end and the support's
    battery = capacity / 0.8
    data = scenario(aircraft={"just": {"base": "iris-plus", "battery_wh": battery}},
                    drones=[{"id": "a", "system_id": 1, "origin": 1, "destination": 5, "aircraft": "just"}])
    strict = plan(load_scenario(data))[0]
    assert not strict.dijkstra.flight.battery_ok and 0 < strict.dijkstra.flight.necessity < 1
    lenient = plan(load_scenario({**data, "flight": {"min_energy_necessity": 0.4}}))[0]
    assert lenient.dijkstra.flight.battery_ok and lenient.error is None


def test_the_energy_objective_minimises_the_energy_gmir():
    data = scenario(layers=[{"name": "low", "altitude_m": 30, "wind": {"speed_m_s": [8, 2, 2], "from_deg": 90}}],
                    flight={"objective": "energy"})
    loaded = load_scenario(data)
    (by_energy,) = plan(loaded)
    (by_length,) = plan(loaded, objective="length")
    # Dijkstra sums the arcs' constant-speed energies (the autopilot's extra, per corner, is no arc's)
    candidates = [by_length.dijkstra, *by_length.pareto, by_length.crisp]
    energies = annotate_routes(loaded.network, candidates, IRIS_PLUS, loaded.winds)
    (chosen,) = annotate_routes(loaded.network, [by_energy.dijkstra], IRIS_PLUS, loaded.winds)
    assert chosen.energy_wh.gmir <= min(e.energy_wh.gmir for e in energies) + 1e-12


def test_a_wind_too_strong_for_every_route_is_the_drones_error():
    data = scenario(layers=[{"name": "low", "altitude_m": 30, "wind": {"speed_m_s": [19, 1, 2]}}])
    (drone_plan,) = plan(load_scenario(data))
    assert drone_plan.error == ("aircraft 'iris-plus' cannot fly layer 'low': wind up to 21 m/s is not below its "
                                "maximum airspeed 20 m/s")


def test_the_mission_cruise_speed_is_the_speed_of_types_that_give_none():
    data = scenario(mission={"cruise_speed_m_s": 8.5},
                    aircraft={"fast": {"base": "m210", "cruise_speed_m_s": 14}},
                    drones=[{"id": "a", "system_id": 1, "origin": 1, "destination": 5},
                            {"id": "b", "system_id": 2, "origin": 1, "destination": 5, "aircraft": "fast"}])
    loaded = load_scenario(data)
    assert loaded.aircraft_of(loaded.drones[0]).cruise_speed("low") == 8.5
    assert loaded.aircraft_of(loaded.drones[1]).cruise_speed("low") == 14
    too_fast = scenario(mission={"cruise_speed_m_s": 25})
    assert ("mission.cruise_speed_m_s: for aircraft 'iris-plus': cruise_speed_m_s 25 m/s is above max_speed_m_s 20"
            in error_of(too_fast))


HILL_STREET = """<?xml version="1.0" encoding="UTF-8"?>
<osm version="0.6" generator="test">
  <node id="1" version="1" lat="21.880" lon="-102.290"/>
  <node id="2" version="1" lat="21.880" lon="-102.289"/>
  <node id="3" version="1" lat="21.880" lon="-102.288"/>
  <node id="4" version="1" lat="21.880" lon="-102.287"/>
  <node id="5" version="1" lat="21.881" lon="-102.287"/>
  <node id="6" version="1" lat="21.882" lon="-102.287"/>
  <node id="99" version="1" lat="21.890" lon="-102.290"/>
  <way id="1" version="1"><nd ref="1"/><nd ref="2"/><nd ref="3"/><nd ref="4"/><tag k="highway" v="primary"/></way>
  <way id="2" version="1"><nd ref="4"/><nd ref="5"/><nd ref="6"/><tag k="highway" v="primary"/></way>
  <way id="3" version="1"><nd ref="99"/><nd ref="1"/><tag k="highway" v="footway"/></way>
</osm>
"""


def test_an_elevation_sample_of_every_osm_node_gives_the_ground_under_the_streets(tmp_path):
    """A DEM sample lists every node of the file: intersections, shape points and nodes the import drops."""
    (tmp_path / "hill.osm").write_text(HILL_STREET)
    ground = {"1": 1880, "2": 1884, "3": 1931, "4": 1886, "5": 1887, "6": 1888, "99": 1870}      # 3: a hilltop
    (tmp_path / "dem.csv").write_text("id,elevation_m\n" + "".join(f"{k},{v}\n" for k, v in ground.items()))

    def load(altitude):
        data = {"name": "hill", "altitude_reference": "amsl", "layers": [{"name": "low", "altitude_m": altitude}],
                "network": {"file": "hill.osm", "elevations": "dem.csv"},
                "uncertainty": {"model": "proportional", "alpha": 0.1, "beta": 0.2},
                "drones": [{"id": "d", "system_id": 1, "origin": "1", "destination": "6"}]}
        (tmp_path / "s.json").write_text(json.dumps(data))
        return load_scenario(tmp_path / "s.json")

    assert load(1961).network.ground(("low", "6")) == 1888.0           # 30 m above the hilltop at shape point 3
    with pytest.raises(ScenarioError, match=r"1960 m AMSL is less than 30 m above the ground at a shape point of "
                                            r"the street '1' -> '6' \(1931 m AMSL\)"):
        load(1960)                                                      # 42 m above every intersection
