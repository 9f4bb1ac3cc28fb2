"""bench/flight.py end to end at a tiny size: 50 drones, 5 routes compared leg by leg, one timing each."""

import json

import pytest

from _planner_oracles import bench_module

DRONES = 50


def test_flight_bench_runs_at_a_tiny_size_and_the_table_agrees_with_the_leg_by_leg_model(capsys):
    bench = bench_module("flight")
    code = bench.main(["--drones", str(DRONES), "--sample", "5", "--repeats", "1"])
    report = json.loads(capsys.readouterr().out.splitlines()[-1])
    assert {"bench", "network", "drones", "routes", "legs", "plan_s", "annotate_worst_cold_s",
            "annotate_worst_cold_cpu_s", "target_s", "met", "met_cpu", "annotate_over_plan", "cases", "all_same",
            "note"} <= set(report)
    assert code == (0 if report["met"] and report["all_same"] else 1)     # "met" is wall clock: not asserted
    assert report["bench"] == "flight" and report["network"] == "city"
    assert report["drones"] == DRONES and report["routes"] == DRONES      # the city's low airway is connected
    assert report["legs"] > 2 * report["routes"]                          # arcs plus two columns per route
    assert set(report["cases"]) == {f"{aircraft.name}/{wind}" for aircraft in (bench.IRIS_PLUS, bench.M210)
                                    for wind in ("calm", "wind")}
    assert report["all_same"] is True
    for case in report["cases"].values():
        assert case["same_as_leg_by_leg"] is True
        assert 0 <= case["routes_surely_flyable"] <= report["routes"]
    assert "best of 1" in report["note"]


def test_without_tables_is_the_same_network_and_annotates_as_the_original():
    bench = bench_module("flight")
    network = bench.load_scenario("city").network
    routes = bench.plan_routes(network, 5, seed=1)
    warm = bench.annotate_routes(network, routes, bench.IRIS_PLUS)
    fresh = bench.without_tables(network)
    assert fresh is not network and fresh.graph is network.graph and fresh.layers == network.layers
    assert fresh.altitude_reference == network.altitude_reference and fresh.volumes == network.volumes
    cold = bench.annotate_routes(fresh, routes, bench.IRIS_PLUS)
    assert (cold.durations == warm.durations).all() and (cold.energies == warm.energies).all()


@pytest.mark.parametrize("option", ["--drones", "--sample", "--repeats"])
def test_counts_below_one_are_refused_by_name(option, capsys):
    with pytest.raises(SystemExit) as stop:
        bench_module("flight").main([option, "0"])
    assert stop.value.code == 2 and f"{option} must be at least 1, got 0" in capsys.readouterr().err
