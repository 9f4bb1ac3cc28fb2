"""Time resynchronisation: holds until a crisp time at sync points fixed per route, checked by the
independent counter (tests/_conflict_counter.py) and by sampling durations inside their α-cuts."""

from __future__ import annotations

import random

import pytest
from hypothesis import HealthCheck, given, settings

from _conflict_counter import count_conflicts
from _deconflict_fixtures import counter_flights, grid_demands, grid_scenario, request
from planner.deconflict import DeconflictSettings, Separation, deconflict
from planner.deconflict.airspace import is_vertical
from planner.deconflict.resync import Resync, sync_points
from planner.errors import RoutingError
from planner.fuzzy import Triangular

SEP = Separation(horizontal_m=50.0, vertical_m=30.0)
NODES = [f"{r}-{c}" for r in range(4) for c in range(4)]
SYNC = Resync(spread_s=3.0)


@pytest.fixture(scope="module")
def grid():
    return grid_scenario(4, 4).network


def run(network, requests, alpha=0.1, resync=SYNC, hover=(), **options):
    chosen = DeconflictSettings(separation=SEP, conflict_possibility=alpha, hover_nodes=frozenset(hover),
                                max_hover_s=60.0, resync=resync, **options)
    return deconflict(requests, network.layers, chosen)


def demand(network, seed, flights=20, window=300.0, resync=SYNC):
    rng = random.Random(seed)
    return [request(network, f"f{i}", *rng.sample(NODES, 2), rng.uniform(0, 60), window=window, resync=resync)
            for i in range(flights)]


def support_arrival(placement, leg):
    """The earliest and latest arrival at the head of ``leg`` for any duration of the model, summed
    here from the last sync before it (or the departure) with the durations' supports."""
    start, lo, hi = 0, placement.departure_s, placement.departure_s
    for k, leave_lo, leave_hi in placement.syncs:
        if k < leg:
            start, lo, hi = k + 1, leave_lo, leave_hi
    durations = placement.chosen.durations[start : leg + 1]
    return lo + sum(d.lower for d in durations), hi + sum(d.upper for d in durations)


def test_sync_points_are_where_the_support_has_spread_since_the_last():
    network = grid_scenario(1, 6, layers=(("low", 100.0),)).network
    legs = request(network, "a", "0-0", "0-5", 0, k=1).candidates[0].legs
    spreads = [2.0, 1.0, 1.5, 2.0, 0.5, 1.0, 3.0]      # takeoff, five streets, landing
    durations = [Triangular(10.0, w / 2, w / 2) for w in spreads]
    assert [is_vertical(leg) for leg in legs] == [True, False, False, False, False, False, True]
    # widths at the heads: 3 after leg 1 -> sync, then 0.5 + 1.5 + 2 = 4 after leg 3 -> sync, then
    # 0.5 + 0.5 = 1 after leg 4; leg 5 is the last horizontal one: no sync after it
    assert sync_points(legs, durations, Resync(spread_s=3.0)) == (1, 3)
    assert sync_points(legs, durations, Resync(spread_s=100.0)) == ()


def test_every_sync_holds_past_the_supports_latest_arrival_and_the_next_leg_starts_narrow(grid):
    result = run(grid, demand(grid, 1))
    synced = [p for p in result.placed if p.syncs]
    assert synced
    assert count_conflicts(counter_flights(result), SEP.horizontal_m, SEP.vertical_m, 0.1)["total"] == 0
    for p in synced:
        assert [k for k, _, _ in p.syncs] == list(p.chosen.syncs)      # every sync point of the route, always
        for k, leave_lo, leave_hi in p.syncs:
            assert support_arrival(p, k)[1] + SYNC.margin_s <= leave_lo + 1e-6
            assert leave_hi - leave_lo == SYNC.tolerance_s
            entry = p.footprint.entry[k + 1] + p.departure_s
            assert entry == pytest.approx([leave_lo, leave_hi])


def test_a_sync_resets_the_spread_of_the_times_after_it(grid):
    plain = run(grid, [request(grid, "long", "0-0", "3-3", 0, k=1)], resync=None).placements[0]
    synced = run(grid, [request(grid, "long", "0-0", "3-3", 0, k=1, resync=SYNC)]).placements[0]
    last = len(plain.chosen.legs) - 1
    width = lambda p: p.footprint.exit[last][1] - p.footprint.exit[last][0]  # noqa: E731
    assert synced.syncs and width(synced) < width(plain)


def test_the_counter_sees_a_sync_that_a_drone_may_reach_late(grid):
    placed = next(p for p in run(grid, demand(grid, 2)).placed if p.syncs)
    flight = counter_flights_of(placed)
    k, lo, hi = flight[5][0]
    modal = placed.times()[k][1].modal                             # inside every α-cut of the arrival
    early = (*flight[:5], ((k, modal - 1.0, modal - 0.5), *flight[5][1:]))
    assert count_conflicts([early], SEP.horizontal_m, SEP.vertical_m, 0.1)["late for a sync"] == 1
    assert "late for a sync" not in count_conflicts([flight], SEP.horizontal_m, SEP.vertical_m, 0.1)


def counter_flights_of(p):
    return p.request.id, p.chosen.legs, p.chosen.durations, p.departure_s, p.hovers, p.syncs


@pytest.mark.parametrize("alpha", [0.0, 0.1, 0.5])
def test_crisp_flights_inside_the_alpha_cuts_never_conflict_with_syncs(grid, alpha):
    """Part 1 of the guarantee with syncs: durations drawn in their α-cuts, the drone leaving each sync
    anywhere in its departure interval, counted crisp (α = 1): no conflict, none late."""
    rng = random.Random(5)
    result = run(grid, demand(grid, 3), alpha=alpha)
    assert any(p.syncs for p in result.placed)
    for _ in range(20):
        crisp = []
        for fid, legs, durations, t0, hovers, syncs in counter_flights(result):
            sampled = [Triangular(rng.uniform(d.m - (1 - alpha) * d.alpha, d.m + (1 - alpha) * d.beta))
                       for d in durations]
            left = tuple((k, t, t) for k, lo, hi in syncs for t in [rng.uniform(lo, hi)])
            crisp.append((fid, legs, sampled, t0, hovers, left))
        assert count_conflicts(crisp, SEP.horizontal_m, SEP.vertical_m, 1.0)["total"] == 0


def test_a_sync_waits_any_length_and_holds_its_node_for_the_whole_hold(grid):
    """b, down column 0 with no ground delay and placed after a, would pass 2-0 while a, 10 s behind it,
    still descends through the layer's window there (the counter says so): its sync at 1-0 holds
    beyond its minimum until a is below it; the counter (which holds the node from the arrival to the
    latest departure) finds no conflict."""
    requests = [request(grid, "a", "2-1", "2-0", 10, k=1, window=0.0),
                request(grid, "b", "0-0", "3-0", 0, k=1, window=0.0, priority=1, resync=Resync(spread_s=1.0))]
    unheld = run(grid, requests[1:], resync=Resync(spread_s=1.0))
    alone = unheld.placements[0]
    result = run(grid, requests, resync=Resync(spread_s=1.0))
    beside = counter_flights(result)[:1] + counter_flights(unheld)
    assert count_conflicts(beside, SEP.horizontal_m, SEP.vertical_m, 0.1)["vertical"] > 0
    assert len(result.placed) == 2
    b = result.placements[1]
    assert b.chosen.legs[b.syncs[0][0]].head[1] == "1-0"
    assert alone.syncs[0][1] == pytest.approx(support_arrival(alone, alone.syncs[0][0])[1] + SYNC.margin_s)
    assert b.syncs[0][1] > alone.syncs[0][1] + 1.0
    assert count_conflicts(counter_flights(result), SEP.horizontal_m, SEP.vertical_m, 0.1)["total"] == 0


def test_bad_resync_settings_are_refused():
    with pytest.raises(RoutingError, match="spread_s"):
        Resync(spread_s=-1.0)
    with pytest.raises(RoutingError, match="exceed tolerance_s"):
        Resync(spread_s=0.5)


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(grid_demands([(("low", 100.0),), (("low", 100.0), ("near", 120.0))]))
def test_random_demands_with_syncs_pass_the_counter(case):
    rows, cols, layers, _, flights, alpha, hover = case
    network = grid_scenario(rows, cols, layers).network
    resync = Resync(spread_s=1.0)
    requests = [request(network, f"f{i}", o, d, t, window=w, layer=layer, priority=p, k=2, resync=resync)
                for i, (o, d, t, w, p, layer) in enumerate(flights)]
    result = run(network, requests, alpha=alpha, resync=resync, hover=hover)
    assert count_conflicts(counter_flights(result), SEP.horizontal_m, SEP.vertical_m, alpha)["total"] == 0
    for p in result.placed:
        assert p.request.earliest_s <= p.departure_s <= p.request.latest_s
        assert tuple(k for k, _, _ in p.syncs) == p.chosen.syncs
