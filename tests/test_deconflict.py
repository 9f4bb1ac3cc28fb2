"""Strategic deconfliction: every deconflicted plan has no conflict by the independent counter."""

from __future__ import annotations

import random

import pytest
from hypothesis import HealthCheck, given, settings

from _conflict_counter import count_conflicts, count_conflicts_indexed
from _deconflict_fixtures import counter_flights, grid_demands, grid_scenario, request, undeconflicted
from planner.deconflict import Airspace, DeconflictSettings, Separation, deconflict
from planner.fuzzy import Triangular

SEP = Separation(horizontal_m=50.0, vertical_m=30.0)


@pytest.fixture(scope="module")
def grid():
    return grid_scenario().network


def run(network, requests, alpha=0.1, **options):
    settings_ = DeconflictSettings(separation=SEP, conflict_possibility=alpha, **options)
    return deconflict(requests, network.layers, settings_)


def counted(flights, alpha=0.1):
    return count_conflicts(flights, SEP.horizontal_m, SEP.vertical_m, alpha)


def test_head_on_drones_on_one_street_are_separated_in_time(grid):
    requests = [request(grid, "east", "0-0", "0-2", 0, k=1), request(grid, "west", "0-2", "0-0", 0, k=1)]
    assert counted(undeconflicted(requests))["head-on"] > 0
    result = run(grid, requests)
    assert counted(counter_flights(result))["total"] == 0
    east, west = result.placements
    assert east.delay_s == 0 and west.delay_s > 0
    assert result.summary(Airspace(grid.layers, SEP))["conflicts_before"]["head-on"] > 0


def test_a_delayed_flight_names_the_flights_it_waited_for(grid):
    requests = [request(grid, "east", "0-0", "0-2", 0, k=1), request(grid, "west", "0-2", "0-0", 0, k=1),
                request(grid, "free", "2-0", "2-1", 0, k=1)]
    east, west, free = run(grid, requests).placements
    assert east.waited_for == () and free.waited_for == ()
    assert west.delay_s > 0 and west.waited_for == (("east", "head-on"),)
    # The independent counter agrees: at its earliest departure, west meets east head-on.
    early = [(p.request.id, p.chosen.legs, p.chosen.durations, t0, ()) for p, t0 in ((east, east.departure_s),
                                                                                     (west, west.request.earliest_s))]
    assert counted(early)["head-on"] > 0


def test_same_direction_followers_keep_the_headway_and_share_the_street(grid):
    requests = [request(grid, "lead", "0-0", "0-2", 0, k=1), request(grid, "follow", "0-0", "0-2", 1, k=1)]
    assert counted(undeconflicted(requests))["total"] > 0
    result = run(grid, requests)
    assert counted(counter_flights(result))["total"] == 0
    lead, follow = result.placements
    assert follow.candidate == 0
    # It follows on the same street: it departs before the leader has landed.
    assert follow.departure_s < lead.departure_s + lead.chosen.modal_s


def test_crossing_at_a_node_and_vertical_conflicts_are_resolved(grid):
    requests = [request(grid, "ns", "0-1", "2-1", 0, k=1), request(grid, "we", "1-0", "1-2", 0, k=1),
                request(grid, "same-pad", "0-1", "0-2", 0, k=1)]
    before = counted(undeconflicted(requests))
    assert before["crossing"] > 0 and before["vertical"] > 0
    assert counted(counter_flights(run(grid, requests)))["total"] == 0


def test_priority_goes_before_first_come(grid):
    requests = [request(grid, "delivery", "0-0", "0-2", 0, k=1),
                request(grid, "emergency", "0-2", "0-0", 5, k=1, priority=0)]
    requests[0] = request(grid, "delivery", "0-0", "0-2", 0, k=1, priority=2)
    result = run(grid, requests)
    delivery, emergency = result.placements
    assert emergency.delay_s == 0 and delivery.delay_s > 0


def test_an_alternative_route_beats_waiting(grid):
    # The second flight would wait for the first on the direct street; a parallel street is quicker.
    requests = [request(grid, "a", "0-0", "0-2", 0, k=1), request(grid, "b", "0-2", "0-0", 0, k=3)]
    result = run(grid, requests)
    assert result.placements[1].candidate != 0 and result.placements[1].delay_s == 0
    assert counted(counter_flights(result))["total"] == 0


def test_a_flight_that_cannot_fit_is_refused_naming_the_blocking_flight(grid):
    requests = [request(grid, "first", "0-0", "0-2", 0, k=1), request(grid, "second", "0-2", "0-0", 0, window=5, k=1)]
    result = run(grid, requests)
    second = result.placements[1]
    assert second.error is not None and "first" in second.error and "head-on" in second.error
    assert result.placements[0].error is None


def test_hovering_where_allowed_is_used_and_stays_conflict_free(grid):
    requests = [request(grid, "a", "0-0", "2-2", 0, k=1), request(grid, "b", "1-0", "1-2", 0, k=1, window=0)]
    refused = run(grid, requests)
    assert refused.placements[1].error is not None           # no ground delay allowed, no hovering
    hovering = run(grid, requests, hover_nodes=frozenset({"1-0", "1-1"}), max_hover_s=300.0)
    b = hovering.placements[1]
    if b.error is None:
        assert sum(b.hovers) > 0
    assert counted(counter_flights(hovering))["total"] == 0


@pytest.mark.parametrize("alpha", [0.0, 0.1, 0.5, 1.0])
def test_crisp_flights_inside_the_alpha_cuts_never_conflict(grid, alpha):
    """The guarantee: every flight whose leg durations lie in their α-cuts is conflict-free."""
    rng = random.Random(7)
    nodes = [f"{r}-{c}" for r in range(3) for c in range(3)]
    requests = [request(grid, f"f{i}", *rng.sample(nodes, 2), rng.uniform(0, 60)) for i in range(12)]
    result = run(grid, requests, alpha=alpha)
    for _ in range(20):
        crisp = []
        for fid, legs, durations, t0, hovers, _ in counter_flights(result):
            sampled = []
            for d in durations:
                lo, hi = d.m - (1 - alpha) * d.alpha, d.m + (1 - alpha) * d.beta
                sampled.append(Triangular(rng.uniform(lo, hi)))
            crisp.append((fid, legs, sampled, t0, hovers))
        assert counted(crisp, alpha=1.0)["total"] == 0


def test_alpha_one_reserves_less_than_alpha_zero(grid):
    rng = random.Random(3)
    nodes = [f"{r}-{c}" for r in range(3) for c in range(3)]
    requests = [request(grid, f"f{i}", *rng.sample(nodes, 2), rng.uniform(0, 30)) for i in range(10)]
    modal = run(grid, requests, alpha=1.0).summary(Airspace(grid.layers, SEP))
    support = run(grid, requests, alpha=0.0).summary(Airspace(grid.layers, SEP))
    assert modal["delay_total_s"] < support["delay_total_s"]


def demands():
    return grid_demands([(("low", 100.0),), (("low", 100.0), ("high", 175.0)), (("low", 100.0), ("near", 120.0))])


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(demands())
def test_every_deconflicted_plan_of_a_random_demand_passes_the_counter(case):
    rows, cols, layers, _, flights, alpha, hover = case
    network = grid_scenario(rows, cols, layers).network
    requests = [request(network, f"f{i}", o, d, t, window=w, layer=layer, priority=p, k=2)
                for i, (o, d, t, w, p, layer) in enumerate(flights)]
    result = run(network, requests, alpha=alpha, hover_nodes=frozenset(hover), max_hover_s=60.0)
    assert counted(counter_flights(result), alpha)["total"] == 0
    alone = undeconflicted(requests)
    assert count_conflicts_indexed(alone, SEP.horizontal_m, SEP.vertical_m, alpha) == counted(alone, alpha)
    for placement in result.placements:
        if placement.error is None:
            assert placement.request.earliest_s <= placement.departure_s <= placement.request.latest_s
            assert all(h == int(h) <= 60.0 for h in placement.hovers)        # whole seconds, what missions hold
        else:
            assert "conflicts with" in placement.error


def test_a_planned_scenario_with_the_flight_model_times_deconflicts(grid):
    """The whole path: planner routes, other layers, the flight model's leg durations, the counter."""
    from planner.flight.aircraft import BUNDLED, DEFAULT_AIRCRAFT
    from planner.deconflict.requests import Window, flight_requests
    from planner.flight.model import Wind, leg_flights
    from planner.fuzzy import Triangular as T
    from planner.planning import plan
    from planner.scenario import Drone, Scenario

    pairs = [("0-0", "2-2"), ("2-2", "0-0"), ("0-2", "2-0"), ("2-0", "0-2"), ("1-0", "1-2"), ("0-1", "2-1")]
    drones = tuple(Drone(f"d{i}", o, d, "low") for i, (o, d) in enumerate(pairs))
    scenario = Scenario("grid", grid, drones, "<test>")
    plans = plan(scenario, algorithms=("dijkstra", "pareto"))
    winds = {"low": Wind(T(3.0, 1.0, 2.0)), "high": Wind(T(5.0, 2.0, 2.0), T(90.0, 20.0, 20.0))}
    durations = lambda legs: leg_flights(legs, BUNDLED[DEFAULT_AIRCRAFT], winds)[0]  # noqa: E731
    windows = {d.id: Window(5.0 * i, 5.0 * i + 900.0, priority=i % 2) for i, d in enumerate(drones)}
    requests = flight_requests(grid, plans, windows, durations)
    assert all(any(c.legs[1].tail[0] == "high" for c in r.candidates) for r in requests)
    result = run(grid, requests)
    assert not result.summary(Airspace(grid.layers, SEP))["refused"]
    assert counted(counter_flights(result))["total"] == 0
    assert counted(undeconflicted(requests))["total"] > 0


def test_the_fuzzy_times_of_a_placement_have_the_reserved_alpha_cuts(grid):
    from planner.deconflict import alpha_cut

    requests = [request(grid, "a", "0-0", "2-2", 0), request(grid, "b", "2-2", "0-0", 0)]
    for placement in run(grid, requests, alpha=0.3).placements:
        for k, (entry, exit_) in enumerate(placement.times()):
            assert alpha_cut(entry, 0.3) == pytest.approx(tuple(placement.departure_s + placement.footprint.entry[k]))
            assert alpha_cut(exit_, 0.3) == pytest.approx(tuple(placement.departure_s + placement.footprint.exit[k]))


def test_the_whole_graph_search_places_a_flight_whose_candidates_are_blocked(grid):
    from planner.flight.aircraft import BUNDLED, DEFAULT_AIRCRAFT
    from planner.deconflict.graph_sipp import GraphSIPP

    requests = [request(grid, "first", "0-0", "0-2", 0, k=1), request(grid, "second", "0-2", "0-0", 0, window=5, k=1)]
    assert run(grid, requests).placements[1].error is not None
    settings_ = DeconflictSettings(separation=SEP, conflict_possibility=0.1)
    airspace = Airspace(grid.layers, SEP)
    graph = GraphSIPP(grid, airspace, BUNDLED[DEFAULT_AIRCRAFT], 0.1)
    result = deconflict(requests, grid.layers, settings_, airspace=airspace, graph=graph)
    second = result.placements[1]
    assert second.error is None and second.chosen.label.startswith("sipp@")
    assert second.chosen.route.nodes[0] == ("low", "0-2") and second.chosen.route.nodes[-1] == ("low", "0-0")
    assert counted(counter_flights(result))["total"] == 0


def test_the_whole_graph_search_places_its_routes_with_their_timed_durations(grid):
    """``timed`` (here a takeoff that may end 10 s later) gives the durations a route is placed with."""
    from planner.deconflict.graph_sipp import GraphSIPP
    from planner.deconflict.requests import flight_model_durations
    from planner.flight.aircraft import BUNDLED, DEFAULT_AIRCRAFT
    from zsp.deconfliction import later_takeoff, start_tolerant

    requests = [request(grid, "first", "0-0", "0-2", 0, k=1), request(grid, "second", "0-2", "0-0", 0, window=60, k=1)]
    settings_ = DeconflictSettings(separation=SEP, conflict_possibility=0.1)
    airspace = Airspace(grid.layers, SEP)
    placed = {}
    aircraft = BUNDLED[DEFAULT_AIRCRAFT]
    model = flight_model_durations(grid, aircraft)
    for name, durations in (("plain", None), ("timed", start_tolerant(model, 10.0))):
        graph = GraphSIPP(grid, airspace, aircraft, 0.1, durations=durations)
        result = deconflict(requests, grid.layers, settings_, airspace=airspace, graph=graph)
        placed[name] = result.placements[1]
        assert placed[name].error is None and counted(counter_flights(result))["total"] == 0
    plain, timed = (placed[name].chosen.durations[0].corners for name in ("plain", "timed"))
    assert timed == pytest.approx((plain[0], plain[1], plain[2] + 10.0, plain[3] + 10.0))
    tried = []                                       # the first route found does not fit: the search goes on

    def misfit_first(legs):
        tried.append(legs)
        return later_takeoff(model(legs), 1000.0) if len(tried) == 1 else model(legs)
    graph = GraphSIPP(grid, airspace, aircraft, 0.1, durations=misfit_first)
    result = deconflict(requests, grid.layers, settings_, airspace=airspace, graph=graph)
    assert len(tried) > 1 and result.placements[1].error is None
    assert counted(counter_flights(result))["total"] == 0


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(demands())
def test_random_demands_with_the_whole_graph_search_pass_the_counter(case):
    from planner.flight.aircraft import BUNDLED, DEFAULT_AIRCRAFT
    from planner.deconflict.graph_sipp import GraphSIPP

    rows, cols, layers, _, flights, alpha, hover = case
    network = grid_scenario(rows, cols, layers).network
    requests = [request(network, f"f{i}", o, d, t, window=w // 4, layer=layer, priority=p, k=1)
                for i, (o, d, t, w, p, layer) in enumerate(flights)]
    settings_ = DeconflictSettings(separation=SEP, conflict_possibility=alpha, hover_nodes=frozenset(hover))
    airspace = Airspace(network.layers, SEP)
    graph = GraphSIPP(network, airspace, BUNDLED[DEFAULT_AIRCRAFT], alpha)
    result = deconflict(requests, network.layers, settings_, airspace=airspace, graph=graph)
    assert counted(counter_flights(result), alpha)["total"] == 0


def test_the_fleet_durations_are_the_flight_models_leg_by_leg(grid):
    from planner.flight.aircraft import BUNDLED, DEFAULT_AIRCRAFT
    from planner.deconflict.requests import flight_model_durations
    from planner.flight.model import Wind, leg_flights
    from planner.fuzzy import Triangular as T

    aircraft = BUNDLED[DEFAULT_AIRCRAFT]
    winds = {"low": Wind(T(3.0, 1.0, 2.0)), "high": Wind(T(5.0, 2.0, 2.0), T(90.0, 20.0, 20.0))}
    table = flight_model_durations(grid, aircraft, winds)
    for origin, destination in [("0-0", "2-2"), ("2-0", "0-2")]:
        for candidate in request(grid, "x", origin, destination, 0, k=3).candidates:
            expected = leg_flights(candidate.legs, aircraft, winds)[0]
            for got, want in zip(table(candidate.legs), expected):
                assert got.corners == pytest.approx(want.corners)


def test_the_whole_graph_search_can_be_kept_for_the_urgent_classes(grid):
    from planner.flight.aircraft import BUNDLED, DEFAULT_AIRCRAFT
    from planner.deconflict.graph_sipp import GraphSIPP

    airspace = Airspace(grid.layers, SEP)
    graph = GraphSIPP(grid, airspace, BUNDLED[DEFAULT_AIRCRAFT], 0.1)
    settings_ = DeconflictSettings(separation=SEP)
    for priority, searched in ((1, True), (2, False)):
        requests = [request(grid, "first", "0-0", "0-2", 0, k=1),
                    request(grid, "second", "0-2", "0-0", 0, window=5, priority=priority, k=1)]
        kept = deconflict(requests, grid.layers, settings_, airspace=airspace, graph=graph, graph_below=2)
        everyone = deconflict(requests, grid.layers, settings_, airspace=airspace, graph=graph)
        assert everyone.placements[1].chosen.label.startswith("sipp@")
        second = kept.placements[1]
        assert (second.error is None) is searched
        if searched:
            assert second.departure_s == everyone.placements[1].departure_s
            assert second.chosen.route.nodes == everyone.placements[1].chosen.route.nodes
        assert counted(counter_flights(kept))["total"] == 0
