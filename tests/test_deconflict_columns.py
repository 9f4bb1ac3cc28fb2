"""Vertical legs hold only the airspace they are in, when they are in it: a through-flight on the 100 m
layer passes a node where a drone climbs to 250 m once the climber is above 130 m (the vertical minimum
above the layer), and not while it may be within 30 m of 100 m; two drones taking off at one node are
held apart by altitude, not by the whole column. The times come from the independent counter's own
segments (tests/_conflict_counter.py, exact), and the counter agrees with every placement."""

from __future__ import annotations

from fractions import Fraction as F

from _conflict_counter import count_conflicts, segments
from _deconflict_fixtures import climb_under_traffic, counter_flights, grid_scenario, request
from planner.deconflict import DeconflictSettings, Separation, deconflict

SEP = Separation(horizontal_m=50.0, vertical_m=30.0)
ALPHA = 0.1


def _counted(flights):
    return count_conflicts(flights, SEP.horizontal_m, SEP.vertical_m, ALPHA)


def _at(vertical, altitude: float, *, latest: bool) -> F:
    """When a vertical segment of the counter may first reach (``latest``: may last be at) ``altitude``."""
    _, _, z0, z1, e_lo, e_hi, x_lo, x_hi = vertical
    f = (F(altitude) - z0) / (z1 - z0)
    return (1 - f) * e_hi + f * x_hi if latest else (1 - f) * e_lo + f * x_lo


def _flight(r, departure):
    return r.id, r.candidates[0].legs, r.candidates[0].durations, departure, ()


def _passage(r, node) -> tuple[F, F, F]:
    """When the through-flight, departing at 0, is within the horizontal minimum of ``node`` (the counter's
    node passage), and its clearance time (the counter's: the minimum at its slowest speed)."""
    segs = segments(_flight(r, 0), SEP.horizontal_m, SEP.vertical_m, ALPHA)
    [(_, _, _, start, end)] = [s for s in segs if s[0] == "node" and s[1] == node]
    return start, end, next(s[8] for s in segs if s[0] == "leg")


def test_a_through_flight_passes_a_climbing_node_once_the_climber_is_above_the_vertical_minimum():
    network, (climber, through) = climb_under_traffic(0.0)
    [takeoff] = [s for s in segments(_flight(climber, 0), SEP.horizontal_m, SEP.vertical_m, ALPHA)
                 if s[0] == "vertical" and s[1] == "0-1"][:1]
    enters, leaves = _at(takeoff, 70.0, latest=False), _at(takeoff, 130.0, latest=True)
    start, end, clear = _passage(through, "0-1")
    # requested so that it would pass 0-1 just as the climber may reach 70 m: inside the layer's minimum
    wanted = float(enters - start)
    _, requests = climb_under_traffic(wanted)
    result = deconflict(requests, network.layers, DeconflictSettings(separation=SEP, conflict_possibility=ALPHA))
    assert len(result.placed) == 2 and result.placements[0].departure_s == 0
    departure = F(result.placements[1].departure_s)
    assert _counted(counter_flights(result))["total"] == 0
    # it passes once the climber is surely above 130 m, as soon as that (the planner's clearance is over the
    # reach, 2 % beyond the minimum: it holds the node that much earlier) ...
    assert leaves <= departure + start <= leaves + F(2, 100) * clear + F(1, 1000)
    # ... while the climber may still be climbing to 250 m there (the whole column held it off until then)
    assert departure + start < takeoff[7] and takeoff[7] - (departure + start) > 20
    # the counter agrees: a second earlier, or as requested, the two may be within both minima at once
    for early in (departure - 1, F(wanted)):
        counts = _counted([_flight(requests[0], 0), _flight(requests[1], early)])
        assert counts["vertical"] > 0 and counts["total"] == counts["vertical"]


def test_a_through_flight_may_pass_before_the_climber_reaches_70_m():
    network, requests = climb_under_traffic(0.0, window_s=0.0)
    climber, through = requests
    [takeoff] = [s for s in segments(_flight(climber, 0), SEP.horizontal_m, SEP.vertical_m, ALPHA)
                 if s[0] == "vertical" and s[1] == "0-1"][:1]
    start, end, clear = _passage(through, "0-1")
    enters = _at(takeoff, 70.0, latest=False)
    departure = float(enters - end - F(2, 100) * clear) - 0.01     # past 0-1 just before the climber may be at 70 m
    _, requests = climb_under_traffic(departure, window_s=0.0)
    result = deconflict(requests, network.layers, DeconflictSettings(separation=SEP, conflict_possibility=ALPHA))
    assert [p.departure_s for p in result.placements] == [0.0, departure]
    assert _counted(counter_flights(result))["total"] == 0
    late = _counted([_flight(requests[0], 0), _flight(requests[1], F(departure) + 1)])
    assert late["vertical"] > 0


def test_two_takeoffs_at_one_node_are_held_apart_by_altitude_not_by_the_whole_column():
    """b takes off to 100 m at the node a climbs to 250 m from: it leaves once a is surely 30 m above
    the altitudes they share (within a band of the column), long before a may have reached 250 m."""
    network = grid_scenario(2, 3, (("low", 100.0), ("high", 250.0))).network
    requests = [request(network, "a", "0-1", "1-1", 0, window=0.0, layer="high", k=1),
                request(network, "b", "0-1", "0-0", 0, window=600.0, k=1)]
    result = deconflict(requests, network.layers, DeconflictSettings(separation=SEP, conflict_possibility=ALPHA))
    a, b = result.placements
    assert a.departure_s == 0 and b.error is None
    assert _counted(counter_flights(result))["total"] == 0
    segs = segments(_flight(requests[0], 0), SEP.horizontal_m, SEP.vertical_m, ALPHA)
    [climb] = [s for s in segs if s[0] == "vertical"][:1]
    assert F(b.departure_s) < climb[7] - 20                          # before a may have reached 250 m
    assert _counted([_flight(requests[0], 0), _flight(requests[1], F(b.departure_s) - 15)])["vertical"] > 0
