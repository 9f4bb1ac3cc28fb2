"""Scenario loading: paths, dicts, bundled names, defaults, node ids, layers and closures."""

import copy
from dataclasses import replace
import json
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planner.errors import ScenarioError
from planner.fuzzy import Trapezoidal, Triangular
from planner.airspace.network import RandomSpreads
from missions.settings import MissionSettings
from planner.scenario import Drone
from missions.items import Flavour
from zsp.scenario import Vehicle, load_scenario

GOLDEN = str(Path(__file__).parent / "data" / "golden.json")


def _base(**changes):
    data = {
        "name": "small",
        "layers": [{"name": "low", "altitude_m": 30}, {"name": "high", "altitude_m": 60}],
        "network": {
            "nodes": [{"id": "A", "lat": 52.0, "lon": 21.0}, {"id": 7, "lat": 52.001, "lon": 21.0},
                      {"id": "C", "lat": 52.002, "lon": 21.001}],
            "arcs": [{"from": "A", "to": 7, "cost": [100, 10, 20], "bidirectional": True},
                     {"from": 7, "to": "C", "length_m": 150},
                     {"from": 7, "to": "C", "cost": [90, 95, 2, 3], "layer": "high"},
                     {"from": "C", "to": "A"}],
        },
        "connectors": [{"node": 7, "from_layer": "low", "to_layer": "high", "cost": [30, 5, 10]}],
        "closed": {"nodes": [{"id": "C", "layer": "high"}], "arcs": [{"from": "C", "to": "A", "layer": "low"}]},
        "uncertainty": {"model": "proportional", "alpha": 0.1, "beta": 0.2},
        "drones": [{"id": "d1", "system_id": 3, "origin": "A", "destination": "C"},
                   {"id": "d2", "system_id": 4, "origin": 7, "destination": "A", "layer": "high",
                    "link": "udpout:127.0.0.1:14550", "flavour": "px4"}],
        "mission": {"cruise_speed_m_s": 12, "end": "rtl"},
    }
    data.update(changes)
    return data


def test_a_dict_scenario_builds_the_documented_network():
    scenario = load_scenario(_base())
    graph = scenario.network.graph
    assert scenario.name == "small" and scenario.source == "<scenario>"
    assert [layer.name for layer in scenario.network.layers] == ["low", "high"]
    assert graph.edges[("low", "A"), ("low", 7)]["cost"] == Triangular(100, 10, 20)
    assert graph.edges[("high", 7), ("high", "A")]["cost"] == Triangular(100, 10, 20)      # bidirectional
    assert graph.edges[("low", 7), ("low", "C")]["cost"] == Triangular(150, 15, 30)        # from length_m
    assert graph.edges[("high", 7), ("high", "C")]["cost"] == Trapezoidal(90, 95, 2, 3)     # layer override
    geodesic = graph.edges[("low", "C"), ("low", "A")]["cost"].m                            # no cost, no length
    assert geodesic == pytest.approx((222.6 ** 2 + 68.6 ** 2) ** 0.5, abs=0.5)   # 0.002 deg N, 0.001 deg E
    assert graph.edges[("low", "C"), ("low", "A")]["closed"] and not graph.edges[("low", "A"), ("low", 7)]["closed"]
    assert graph.nodes["high", "C"]["closed"] and not graph.nodes["low", "C"]["closed"]
    assert graph.edges[("high", 7), ("low", 7)]["kind"] == "connector"
    assert scenario.drones == (
        Drone("d1", "A", "C", "low"),
        Drone("d2", 7, "A", "high", aircraft="iris-plus@px4"),     # its PX4 vehicle times it (flight.times)
    )
    assert scenario.vehicles == {"d1": Vehicle(3, None, Flavour.ARDUPILOT),
                                 "d2": Vehicle(4, "udpout:127.0.0.1:14550", Flavour.PX4)}
    px4 = scenario.aircraft["iris-plus@px4"]
    assert px4.firmware == "px4" and px4 == replace(scenario.aircraft["iris-plus"], name="iris-plus@px4", firmware="px4")
    assert scenario.mission == MissionSettings(cruise_speed_m_s=12.0, end="rtl")


def test_node_ids_keep_their_type():
    graph = load_scenario(_base()).network.graph
    assert ("low", 7) in graph and ("low", "7") not in graph
    assert graph.nodes["low", 7]["ground_id"] == 7


def test_a_file_and_its_errors_name_the_file(tmp_path):
    path = tmp_path / "s.json"
    path.write_text(json.dumps(_base()))
    assert load_scenario(path).source == str(path) and load_scenario(str(path)).name == "small"
    path.write_text('{"name": "x",\n  "layers": [}')
    with pytest.raises(ScenarioError, match=r"s\.json:2:14: invalid JSON"):
        load_scenario(path)


def test_defaults():
    data = _base()
    for key in ("connectors", "closed", "uncertainty", "mission"):
        del data[key]
    scenario = load_scenario(data)
    assert scenario.mission == MissionSettings()
    random_cost = scenario.network.graph.edges[("low", 7), ("low", "C")]["cost"]
    assert random_cost.m == 150 and 0 <= random_cost.alpha <= 45 and 0 <= random_cost.beta <= 90
    assert load_scenario(data).network.graph.edges[("low", 7), ("low", "C")]["cost"] == random_cost
    assert RandomSpreads().seed == 0


def test_random_uncertainty_seed_changes_the_draws():
    one = load_scenario(_base(uncertainty={"model": "random", "seed": 1})).network.graph
    two = load_scenario(_base(uncertainty={"model": "random", "seed": 2})).network.graph
    arc = (("low", 7), ("low", "C"))
    assert one.edges[arc]["cost"] != two.edges[arc]["cost"]


def test_bundled_scenarios_load_by_name():
    from planner.catalog import scenario_names

    name = scenario_names()[0]
    assert load_scenario(name).source.endswith(f"{name}.json")
    with pytest.raises(ScenarioError, match="no-such-scenario: no such scenario file"):
        load_scenario("no-such-scenario")


def test_golden_fixture():
    scenario = load_scenario(GOLDEN)
    assert scenario.network.graph.number_of_edges() == 16 and len(scenario.drones) == 1


def test_the_documented_example_loads_and_plans():
    from planner import plan

    text = open(Path(__file__).parent.parent / "docs" / "scenario.md", encoding="utf-8").read()
    example = json.loads(text.split("```json\n", 1)[1].split("```", 1)[0])
    (drone_plan,) = plan(load_scenario(example))
    assert drone_plan.error is None
    assert [g for _, g in drone_plan.route("dijkstra").nodes] == ["A", 7, "C"]


_json_values = st.recursive(
    st.none() | st.booleans() | st.integers(-5, 300) | st.floats(allow_nan=False, allow_infinity=False)
    | st.text(max_size=5) | st.sampled_from(["low", "high", "A", "C", 7, [1, 0, 0], [5, 6, 1], "random"]),
    lambda children: st.lists(children, max_size=4) | st.dictionaries(
        st.sampled_from(["id", "from", "to", "cost", "layer", "model", "nodes", "arcs", "name", "x"]), children,
        max_size=3),
    max_leaves=8,
)


def _paths(value, prefix=()):
    """Every place inside a JSON document where a value can be put."""
    yield prefix
    if isinstance(value, dict):
        for key, item in value.items():
            yield from _paths(item, prefix + (key,))
    elif isinstance(value, list):
        for i, item in enumerate(value):
            yield from _paths(item, prefix + (i,))


_PLACES = [p for p in _paths(_base()) if p]


@settings(max_examples=300, deadline=None)
@given(place=st.sampled_from(_PLACES), value=_json_values)
def test_any_wrong_value_anywhere_raises_only_scenario_errors(place, value):
    data = copy.deepcopy(_base())
    target = data
    for key in place[:-1]:
        target = target[key]
    target[place[-1]] = value
    try:
        load_scenario(data)
    except ScenarioError as exc:
        assert str(exc).startswith("<scenario>: ") and "\n" not in str(exc)
