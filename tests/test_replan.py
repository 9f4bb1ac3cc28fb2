"""Re-planning after a flight is late (planner.deconflict.replan): the independent counter finds no conflict
from the re-plan's moment on, and every flight it did not have to move keeps its placement, the very object."""

from __future__ import annotations

import dataclasses
import functools

import pytest
from hypothesis import given, settings, strategies as st

from _conflict_counter import count_conflicts
from _deconflict_fixtures import grid_scenario, request
from planner.deconflict import Airspace, DeconflictSettings, Separation, deconflict
from planner.deconflict.planner import count_conflicts as own_count
from planner.deconflict.replan import Action, predict, replan
from planner.deconflict.proximity import REACH
from planner.deconflict.trajectory import KIND_NEAR
from planner.airspace.geo import LocalProjection
from shapely.geometry import LineString, Point
from shapely.ops import unary_union

SEP = Separation(horizontal_m=50.0, vertical_m=30.0)
ALPHA = 0.1
HOVER_NODES = frozenset({"1-1", "0-1", "1-0"})
#: s before its departure a flight can still be given a new one (its vehicle told).
COMMIT_S = 5.0
#: Trips on a 3 x 3 grid (two layers), a few seconds apart: crossing, following, head-on, layer changes.
TRIPS = [("0-0", "0-2", 0), ("0-2", "0-0", 4), ("0-0", "2-2", 8), ("2-0", "0-2", 12), ("0-1", "2-1", 16),
         ("1-0", "1-2", 20), ("0-0", "0-2", 24), ("2-2", "0-0", 28)]


@functools.cache
def plan():
    network = grid_scenario().network
    requests = [request(network, f"f{i}", a, b, t, window=900.0) for i, (a, b, t) in enumerate(TRIPS)]
    deconfliction = DeconflictSettings(separation=SEP, conflict_possibility=ALPHA, hover_nodes=HOVER_NODES)
    airspace = Airspace(network.layers, SEP)
    result = deconflict(requests, network.layers, deconfliction, airspace=airspace)
    assert len(result.placed) == len(TRIPS)
    return network, result, airspace


def late_flight(p, leg: int, pace: float) -> tuple[dict, float]:
    """When a flight flying at ``pace`` times its modal times left its first ``leg`` legs, and a moment
    just after the last of them (the monitor's view when it falls out)."""
    times = p.times()
    reached = {j: p.departure_s + (times[j][1].modal - p.departure_s) * pace for j in range(leg)}
    return reached, (reached[leg - 1] if leg else p.departure_s) + 0.5


def placed(*trips):
    """A grid plan of one-route flights ``(id, origin, destination)`` all requested at 0: its network, the
    airspace it was placed in, its result."""
    network = grid_scenario().network
    airspace = Airspace(network.layers, SEP)
    requests = [request(network, name, a, b, 0, k=1) for name, a, b in trips]
    return network, airspace, deconflict(requests, network.layers,
                                         DeconflictSettings(separation=SEP, conflict_possibility=ALPHA),
                                         airspace=airspace)


def counted(replanned, now_s, named=None):
    """The independent count, from ``now_s`` on, over what every flight will fly after the re-plan."""
    flights = [(f.id, f.future.legs, f.future.durations, f.future.departure_s, f.future.hovers)
               for f in replanned.flights if f.future.legs]
    return count_conflicts(flights, SEP.horizontal_m, SEP.vertical_m, ALPHA, after=now_s, named=named)


@settings(max_examples=40, deadline=None)
@given(which=st.integers(0, len(TRIPS) - 1), leg=st.integers(1, 3), pace=st.floats(1.0, 1.8))
def test_a_late_flight_is_reserved_as_it_will_fly_and_the_flights_it_meets_are_moved(which, leg, pace):
    network, result, airspace = plan()
    placed = result.placements
    late = placed[which]
    leg = min(leg, len(late.chosen.legs) - 1)
    reached, now = late_flight(late, leg, pace)
    out = replan(placed, airspace, result.settings, network.layers, late=late.request.id, now_s=now,
                 reached={late.request.id: reached}, policy="alert", commit_s=COMMIT_S)
    named = set()
    assert counted(out, now, named)["total"] == 0 or named <= {
        tuple(sorted((f.id, other))) for f in out.flights for other in f.conflicts_with}
    before = {p.request.id: p for p in placed}
    for flight in out.flights:
        if flight.action is Action.KEPT:
            assert flight.placement is before[flight.id]
        elif flight.action is Action.RETIMED:
            old = before[flight.id]
            assert old.departure_s > now + COMMIT_S and flight.placement.departure_s >= now + COMMIT_S
            assert flight.placement.chosen is old.chosen and flight.placement.departure_s <= old.request.latest_s
        elif flight.action is Action.HELD:
            assert flight.placement.departure_s == before[flight.id].departure_s
        elif flight.action is Action.UNRESOLVED:
            assert before[flight.id].departure_s <= now + COMMIT_S and flight.conflicts_with
    predicted = out[late.request.id]
    assert predicted.action is Action.PREDICTED and predicted.future.legs == late.chosen.legs[leg:]
    # the conflicts the re-plan reports are the ones the counter finds, and those of the planner's nearby
    # pieces, which the counter does not know: two routes that come within the reach of each other
    reported = {tuple(sorted((f.id, other))) for f in out.flights for other in f.conflicts_with}
    assert named <= reported
    for pair in reported - named:
        assert _closest_m(*(out[d].future.legs or out[d].placement.chosen.legs for d in pair)) < SEP.horizontal_m * REACH


def _closest_m(legs_a, legs_b) -> float:
    """How near two routes' ground tracks come (m), in one local frame."""
    frame = LocalProjection(*legs_a[0].track[0])
    a, b = (unary_union([LineString(frame.to_xy(leg.track)) if leg.horizontal_m > 0 else Point(frame.to_xy(leg.track[:1])[0])
                         for leg in legs]) for legs in (legs_a, legs_b))
    return a.distance(b)


def test_a_slow_flight_moves_the_follower_that_has_not_left_yet():
    """f0 flies 0-0 to 0-2; f1 follows it on the same street as soon as the headway allows. f0 30 % slow
    in its takeoff: f1, not yet left, leaves later, and nothing else changes."""
    network, airspace, result = placed(("f0", "0-0", "0-2"), ("f1", "0-0", "0-2"), ("other", "2-0", "2-2"))
    f0, f1, other = result.placements
    reached, now = late_flight(f0, 1, 1.3)
    assert f1.departure_s > now + COMMIT_S
    out = replan(result.placements, airspace, result.settings, network.layers, late="f0",
                 now_s=now, reached={"f0": reached}, policy="alert", commit_s=COMMIT_S)
    assert out["f1"].action is Action.RETIMED and out["f1"].placement.departure_s > f1.departure_s
    assert out["other"].action is Action.KEPT and out["other"].placement is other
    assert out.clear and counted(out, now)["total"] == 0
    # the old departure would have met f0 as it now flies
    stale = [(f.id, f.future.legs, f.future.durations, f.future.departure_s, f.future.hovers)
             for f in (out["f0"],)] + [("f1", f1.chosen.legs, f1.chosen.durations, f1.departure_s, f1.hovers)]
    assert count_conflicts(stale, SEP.horizontal_m, SEP.vertical_m, ALPHA, after=now)["total"] > 0


@pytest.mark.parametrize("policy", ["hold", "land", "return"])
def test_a_response_is_reserved_and_the_flights_it_would_meet_move_or_stay_on_the_ground(policy):
    """f0 falls out on its second street and is held, landed or returned there; f1, on the ground, flies the
    same streets the other way: it is moved exactly when its plan meets the response (by the planner's own
    count), and behind a hold that never ends it stays on the ground."""
    network, airspace, result = placed(("f0", "0-0", "0-2"), ("f1", "0-2", "0-0"))
    f0, f1 = result.placements
    reached, now = late_flight(f0, 2, 1.2)
    out = replan(result.placements, airspace, result.settings, network.layers, late="f0", now_s=now,
                 reached={"f0": reached}, policy=policy, commit_s=COMMIT_S)
    assert out.clear
    response = out["f0"].future
    meets = own_count([(response.footprint, response.departure_s), (f1.footprint, f1.departure_s)])["total"] > 0
    assert (out["f1"].action is not Action.KEPT) == meets
    first, last = response.footprint.lo.min() + response.departure_s, response.footprint.hi.max() + response.departure_s
    if policy == "land":                         # from when it came onto its street (less the zones' clearance) ...
        pace = (reached[1] - f0.departure_s) / (f0.times()[1][1].modal - f0.departure_s)
        descent = f0.chosen.durations[-1] * pace
        assert first == pytest.approx(reached[1] - f0.footprint.clearance_s)
        assert last == pytest.approx(now + descent.m + (1 - ALPHA) * descent.beta)   # ... until its descent is over
    if policy == "hold":                         # ... or for ever
        assert first == pytest.approx(reached[1] - f0.footprint.clearance_s) and last == float("inf")
        assert out["f1"].action is Action.RESPONSE and out["f1"].future.footprint is None
    elif meets:
        moved = out["f1"].placement
        assert out["f1"].action is Action.RETIMED and moved.departure_s > f1.departure_s
        assert own_count([(response.footprint, response.departure_s), (moved.footprint, moved.departure_s)])[
            "total"] == 0
    if policy == "return":
        back = response.legs
        assert [leg.tail[1] for leg in back[:-1]] == ["0-2", "0-1"] and back[-1].head == f0.chosen.legs[0].tail


def test_the_prediction_is_the_remaining_legs_at_the_pace_flown():
    network, airspace, result = placed(("f0", "0-0", "0-2"))
    (f0,) = result.placements
    reached, now = late_flight(f0, 2, 1.5)
    future = predict(f0, reached, now, "alert", airspace, network.layers, ALPHA)
    assert future.departure_s == pytest.approx(reached[1])
    for mine, planned in zip(future.durations, f0.chosen.durations[2:]):
        assert mine.modal == pytest.approx(1.5 * planned.modal)
        assert mine.upper == pytest.approx(1.5 * planned.upper)


def test_a_flight_that_cannot_be_told_flies_on_reported_and_one_with_no_window_left_stays_down():
    """f1 follows f0 on its street, already in the air when f0 falls out 60 % slow: with committed flights
    told nothing it flies on, the pair named; f2, on the ground, with no departure left in its window
    (latest = requested) behind the slow f0, stays there."""
    network, airspace, result = placed(("f0", "0-0", "0-2"), ("f1", "0-0", "0-2"), ("f2", "0-2", "0-0"))
    f0, f1, f2 = result.placements
    f2 = dataclasses.replace(f2, request=dataclasses.replace(f2.request, latest_s=f2.departure_s))
    reached, now = late_flight(f0, 2, 1.6)
    assert f1.departure_s < now < f2.departure_s - COMMIT_S
    out = replan((f0, f1, f2), airspace, result.settings, network.layers, late="f0", now_s=now,
                 reached={"f0": reached}, policy="hold", commit_s=COMMIT_S, command_committed=False)
    assert out["f1"].action is Action.UNRESOLVED and out["f1"].conflicts_with == ("f0",)
    assert out["f2"].action is Action.RESPONSE and out["f2"].response == "stay" and out["f2"].future.footprint is None
    assert not out.clear


def test_a_hold_keeps_the_nearby_pieces_of_its_street_too():
    """Streets 44 m apart (closer than the horizontal minimum): f0 held on row 0 holds its street's nearby
    pieces for ever, so f1, due on row 1 beside it, stays on the ground; without the hold it would fly."""
    network = grid_scenario(spacing_deg=0.0004).network
    airspace = Airspace.of_network(network, SEP)
    requests = [request(network, "f0", "0-0", "0-2", 0, k=1), request(network, "f1", "1-0", "1-2", 60, k=1)]
    result = deconflict(requests, network.layers, DeconflictSettings(separation=SEP, conflict_possibility=ALPHA),
                        airspace=airspace)
    f0, f1 = result.placements
    reached, now = late_flight(f0, 2, 1.2)
    assert f1.departure_s > now + COMMIT_S
    alert, hold = (replan(result.placements, airspace, result.settings, network.layers, late="f0", now_s=now,
                          reached={"f0": reached}, policy=policy, commit_s=COMMIT_S) for policy in ("alert", "hold"))
    assert (hold["f0"].future.footprint.kind == KIND_NEAR).any()
    assert hold["f1"].action is Action.RESPONSE and hold["f1"].response == "stay" and hold.clear
    assert alert["f1"].action in (Action.KEPT, Action.RETIMED) and alert.clear


def test_a_committed_flight_that_cannot_be_given_hovers_in_the_air_is_given_the_response():
    """As above, f1 in the air behind f0, 60 % slow: without new hovers in the air (zsp fly's re-plan) f1
    is given the scenario's response, reserved as it flies it (held on its leg), and nothing meets any more
    by the independent counter."""
    network, airspace, result = placed(("f0", "0-0", "0-2"), ("f1", "0-0", "0-2"))
    f0, f1 = result.placements
    reached, now = late_flight(f0, 2, 1.6)
    assert f1.departure_s < now
    out = replan((f0, f1), airspace, result.settings, network.layers, late="f0", now_s=now,
                 reached={"f0": reached}, policy="hold", commit_s=COMMIT_S, hovers_in_air=False)
    assert out["f1"].action is Action.RESPONSE and out["f1"].response == "hold"
    assert out["f1"].future.footprint is not None and out["f1"].placement is f1
    assert out.clear and counted(out, now)["total"] == 0
    told = replan((f0, f1), airspace, result.settings, network.layers, late="f0", now_s=now,
                  reached={"f0": reached}, policy="hold", commit_s=COMMIT_S)
    assert told["f1"].action in (Action.HELD, Action.RESPONSE)        # with hovers in the air: those first


def test_a_committed_flight_on_the_ground_is_stopped_and_if_it_left_after_all_its_response_is_reserved_again():
    """f0 falls out on its second street and holds there; f1, committed (a commit time longer than the plan)
    but on the ground, would meet it: it is stopped there and holds nothing. Its disarm refused (it lifted off
    at its departure meanwhile), it is re-planned as the flight that fell out: reserved as its response flies
    (held on its first leg), f0's hold kept, and the two holds, which no re-plan moves any more, reported
    as meeting exactly when they do."""
    network, airspace, result = placed(("f0", "0-0", "0-2"), ("f1", "0-2", "0-0"), ("f2", "1-2", "1-0"))
    f0, f1, f2 = result.placements
    reached, now = late_flight(f0, 2, 1.2)
    first = replan(result.placements, airspace, result.settings, network.layers, late="f0", now_s=now,
                   reached={"f0": reached}, policy="hold", commit_s=1000.0, hovers_in_air=False,
                   on_ground={"f1", "f2"})
    assert first["f1"].action is Action.STOPPED and first["f1"].future.footprint is None and first.clear
    left = f1.departure_s + 1.0
    fixed = {f.id: f.future for f in first.flights if f.action in (Action.PREDICTED, Action.RESPONSE, Action.STOPPED)}
    again = replan(result.placements, airspace, result.settings, network.layers, late="f1", now_s=left,
                   reached={"f0": reached}, policy="hold", commit_s=1000.0, hovers_in_air=False, fixed=fixed,
                   on_ground={"f2"} if f2.departure_s > left else ())
    assert again["f1"].action is Action.PREDICTED and again["f1"].response == "hold"
    assert again["f1"].future.footprint is not None and again["f0"].future is first["f0"].future
    held = [(again[i].future.footprint, again[i].future.departure_s) for i in ("f0", "f1")]
    meets = own_count(held)["total"] > 0                              # two holds for ever: the planner's own count
    assert ("f0" in again["f1"].conflicts_with) == meets and ("f1" in again["f0"].conflicts_with) == meets
    assert again.clear == (not meets)
