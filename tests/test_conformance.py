"""missions.conformance, the sans-IO F3548 state machine, on a plan made here: each rule and each transition
at its threshold (just below: nothing; just above: the move, dated at the threshold), with F3548-21's
constants read from uas_standards, and properties over generated flights (hypothesis).

The plan is a straight 2 km corridor east of home, 1000 s long; positions are placed with pyproj's
geodesic from home (the plan's azimuthal-equidistant frame keeps distance and bearing from home exact)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from pyproj import Geod
from uas_standards.astm.f3548.v21.constants import (MaxRecoverableTimeInNonconformingStateSeconds,
                                                    OiMaxDurationPerExcursionSeconds, OiMinConformancePercent)

from missions.conformance import STALE_S, Conformance, State
from missions.plan4d import LegWindow, PlannedFlight, Volume

GEOD = Geod(ellps="WGS84")
HOME = (47.0, 8.0)
DEPARTURE, ARRIVAL = 1000.0, 2000.0
RADIUS = 10.0
#: A tiny step past a threshold.
EPS = 1e-3
#: Energy (modal, α-cut high) Wh, battery Wh.
ENERGY, BATTERY = (50.0, 60.0), 200.0

TAKEOFF = LegWindow(0, "takeoff", (1000.0, 1000.0), (1005.0, 1015.0), 1010.0, 1)
AIRWAY = LegWindow(1, "airway", (1005.0, 1015.0), (1900.0, 1950.0), 1925.0, 2)
LANDING = LegWindow(2, "landing", (1900.0, 1950.0), (1990.0, 2040.0), 2000.0, 3)
VOLUMES = (Volume(0, "takeoff", np.array([[0.0, 0.0]]), RADIUS, 0.0, 60.0, 1000.0, 1015.0),
           Volume(1, "airway", np.array([[0.0, 0.0], [2000.0, 0.0]]), RADIUS, 40.0, 80.0, 1005.0, 1950.0),
           Volume(2, "landing", np.array([[2000.0, 0.0]]), RADIUS, 0.0, 60.0, 1900.0, 2040.0))
PLAN = PlannedFlight("d", HOME, DEPARTURE, ARRIVAL, VOLUMES, (TAKEOFF, AIRWAY, LANDING), ENERGY, 150.0, BATTERY)
BUDGET = (1 - OiMinConformancePercent / 100) * (ARRIVAL - DEPARTURE)


def at(east: float, north: float = 0.0) -> tuple[float, float]:
    """``(lat, lon)`` ``east``, ``north`` metres of home (geodesic from home)."""
    lon, lat, _ = GEOD.fwd(HOME[1], HOME[0], math.degrees(math.atan2(east, north)), math.hypot(east, north))
    return lat, lon


def departed(t_last: float = 1010.0, *, reach_takeoff: float | None = 1010.0) -> Conformance:
    """A flight seen from before its departure, armed, over home at 50 m every 0.2 s until ``t_last``, its
    takeoff reached at ``reach_takeoff``."""
    c = Conformance(PLAN)
    assert c.tick(DEPARTURE - 1) == [] and c.state is State.PLANNED
    c.armed(DEPARTURE, True)
    for k in range(round((t_last - DEPARTURE) / 0.2) + 1):
        t = DEPARTURE + round(k * 0.2, 6)
        c.position(t, *at(0.0), 50.0)
        if reach_takeoff is not None and t >= reach_takeoff and c.leg_timings()[0].reached_s is None:
            c.reached(t, TAKEOFF.seq)
    return c


def moves(transitions) -> list[tuple[float, str]]:
    return [(round(m.t, 6), m.new.value) for m in transitions]


def test_the_constants_are_f3548s():
    from missions.conformance import MAX_EXCURSION_S, MAX_NONCONFORMING_S, MIN_CONFORMANCE
    assert (MAX_EXCURSION_S, MAX_NONCONFORMING_S, MIN_CONFORMANCE) == (
        OiMaxDurationPerExcursionSeconds, MaxRecoverableTimeInNonconformingStateSeconds, OiMinConformancePercent / 100)


def test_it_is_activated_at_its_departure():
    c = Conformance(PLAN)
    assert c.tick(DEPARTURE - EPS) == [] and c.state is State.PLANNED
    [move] = c.tick(DEPARTURE + EPS)
    assert (move.t, move.old, move.new) == (DEPARTURE, State.PLANNED, State.CONFORMING)


def test_a_position_seen_before_the_departure_is_judged_in_the_volumes_open_from_it():
    """Watched from before its arming: on the ground at home, outside every volume until the takeoff's opens
    at the departure; no excursion then, and none while it stays there for less than the stale time."""
    c = Conformance(PLAN)
    c.position(DEPARTURE - 0.1, *at(0.0), 0.0)
    assert c.state is State.PLANNED and c.watched_from == DEPARTURE - 0.1
    assert moves(c.tick(DEPARTURE + EPS)) == [(DEPARTURE, "conforming")]
    c.tick(DEPARTURE - 0.1 + STALE_S - EPS)
    assert c.excursions == []
    c.position(DEPARTURE + 0.5, *at(30.0), 0.0)              # 20 m off the takeoff's volume: out from then
    assert [(e.rule, e.start) for e in c.excursions] == [("volume", DEPARTURE + 0.5)]


def test_no_position_for_longer_than_stale_is_an_excursion_dated_from_the_last_position():
    c = departed(1010.0)
    c.tick(1010.0 + STALE_S - EPS)
    assert c.excursions == []
    c.tick(1010.0 + STALE_S + EPS)
    [e] = c.excursions
    assert (e.rule, e.start, e.end) == ("no position", 1010.0, None)


def test_an_excursion_longer_than_f3548s_limit_makes_it_nonconforming_at_the_limit():
    c = departed(1010.0)
    limit = 1010.0 + OiMaxDurationPerExcursionSeconds
    assert c.tick(limit - EPS) == [] and c.state is State.CONFORMING
    assert moves(c.tick(limit + EPS)) == [(limit, "nonconforming")]
    assert "for more than" in c.transitions[-1].cause


def test_back_in_its_volumes_it_conforms_again_and_the_excursion_is_closed():
    c = departed(1010.0)
    c.tick(1025.0)
    assert c.state is State.NONCONFORMING
    assert moves(c.position(1026.0, *at(10.0), 50.0)) == [(1026.0, "conforming")]
    assert (c.excursions[0].start, c.excursions[0].end) == (1010.0, 1026.0)
    assert c.out_s(1030.0) == pytest.approx(16.0)


def test_nonconforming_longer_than_f3548s_limit_makes_it_contingent_for_good():
    c = departed(1010.0)
    c.tick(1025.0)
    since = 1010.0 + OiMaxDurationPerExcursionSeconds
    limit = since + MaxRecoverableTimeInNonconformingStateSeconds
    for t in np.arange(1025.0, limit - EPS, 0.5):
        assert c.tick(float(t)) == []
    assert c.tick(limit - EPS) == [] and c.state is State.NONCONFORMING
    assert moves(c.tick(limit + EPS)) == [(limit, "contingent")]
    assert c.position(limit + 1, *at(100.0), 50.0) == [] and c.state is State.CONTINGENT    # back inside: still


def test_a_leg_not_left_by_its_latest_exit_is_late_from_that_moment():
    c = departed(TAKEOFF.exit[1] + 1, reach_takeoff=None)
    [e] = c.excursions
    assert (e.rule, e.start) == ("late", TAKEOFF.exit[1])
    c2 = departed(TAKEOFF.exit[1], reach_takeoff=None)
    assert c2.excursions == []                                # at the latest exit itself: not yet late


def test_a_leg_left_before_its_earliest_exit_is_early_until_then():
    """Evaluated at its deadlines (as a driver does) besides each sample: the excursion ends at the earliest
    exit itself, not at the next sample after it."""
    c = departed(1001.0, reach_takeoff=1001.0)
    for t in np.arange(1001.3, 1007.0, 0.3):
        while (due := c.next_deadline()) < t:
            c.tick(due)
        c.position(float(t), *at(0.0), 50.0)
    [e] = c.excursions
    assert (e.rule, e.start, e.end) == ("early", 1001.0, TAKEOFF.exit[0])


@pytest.mark.parametrize("north, out", [(RADIUS - 0.01, False), (RADIUS + 0.01, True)])
def test_a_position_outside_every_open_volume_is_an_excursion(north, out):
    c = departed(1010.0)
    c.position(1010.2, *at(500.0, north), 50.0)
    assert bool(c.excursions) is out
    if out:
        assert (c.excursions[0].rule, c.excursions[0].start) == ("volume", 1010.2)


@pytest.mark.parametrize("alt, out", [(40.0 - 0.01, True), (40.0 + 0.01, False), (80.0 - 0.01, False),
                                      (80.0 + 0.01, True)])
def test_a_position_below_or_above_the_open_volumes_is_an_excursion(alt, out):
    c = departed(1016.0)                                     # the takeoff volume closed: the airway's alone
    c.position(1016.2, *at(500.0), alt)
    assert bool(c.excursions) is out


def test_out_time_beyond_what_the_conformance_percentage_leaves_makes_it_nonconforming():
    """Excursions each shorter than F3548's limit, in all more than (100 - OiMinConformancePercent) % of
    the planned flight."""
    length = OiMaxDurationPerExcursionSeconds * 0.8
    c, t, spent = departed(1010.0), 1010.0, 0.0
    while spent + length <= BUDGET:
        c.position(t, *at(0.0, 2 * RADIUS), 50.0)        # out ...
        c.position(t + length, *at(0.0), 50.0)           # ... and back
        assert c.state is State.CONFORMING
        spent, t = spent + length, t + length + 1.0
    c.position(t, *at(0.0, 2 * RADIUS), 50.0)
    limit = t + BUDGET - spent
    c.position(limit - EPS, *at(0.0, 2 * RADIUS), 50.0)
    assert c.state is State.CONFORMING and c.out_s(limit - EPS) == pytest.approx(BUDGET - EPS)
    assert moves(c.position(limit + EPS, *at(0.0, 2 * RADIUS), 50.0)) == [(round(limit, 6), "nonconforming")]
    assert "conforming less than" in c.transitions[-1].cause


def _allowed_wh(t: float) -> float:
    """What the plan allows drawn by ``t``: the α-cut high energy in proportion to the planned time flown,
    plus one SYS_STATUS report's resolution (1 %) of the pack."""
    return ENERGY[1] * (t - DEPARTURE) / (ARRIVAL - DEPARTURE) + 0.01 * BATTERY


@pytest.mark.parametrize("over", [False, True])
def test_a_battery_drawing_more_than_the_plan_allows_is_nonconforming_at_once_and_for_good(over):
    c = departed(1010.0)
    c.battery(1000.0, 100)
    t = 1500.0
    for s in np.arange(1010.2, t, 0.2):
        c.position(float(s), *at(0.0), 50.0)
    within = min(p for p in range(101) if (100 - p) / 100 * BATTERY <= _allowed_wh(t))   # the lowest still allowed
    pct = within - 1 if over else within
    got = c.battery(t, pct)
    if not over:
        assert got == [] and c.battery_fault is None
        return
    assert moves(got) == [(t, "nonconforming")] and c.battery_fault.startswith("battery: drawn")
    assert c.battery(t + 1, 100) == [] and c.state is State.NONCONFORMING        # a battery does not come back
    assert moves(c.tick(t + MaxRecoverableTimeInNonconformingStateSeconds + EPS)) == [
        (t + MaxRecoverableTimeInNonconformingStateSeconds, "contingent")]


def test_landed_and_disarmed_it_ends_and_its_landing_leg_is_done():
    c = departed(1010.0)
    c.landed(1010.0, False)
    c.reached(1925.0, AIRWAY.seq)
    c.landed(2000.0, True)
    assert moves(c.armed(2001.0, False)) == [(2001.0, "ended")]
    assert [leg.reached_s for leg in c.leg_timings()] == [1010.0, 1925.0, 2000.0]
    assert c.next_deadline() is None and c.tick(2100.0) == []


# --- properties ------------------------------------------------------------------------------------------

ALLOWED = {(State.PLANNED, State.CONFORMING), (State.CONFORMING, State.NONCONFORMING),
           (State.NONCONFORMING, State.CONFORMING), (State.NONCONFORMING, State.CONTINGENT)} | \
          {(s, State.ENDED) for s in State if s is not State.ENDED}


@st.composite
def conforming_flights(draw):
    """Samples ``(t, kind, value)`` of a flight inside its volumes and windows throughout: armed and in the
    air at its departure, over home until its takeoff is reached, along the corridor (up to 9 m aside) until its airway leg is reached, then down
    at its end until it touches down within its landing window, disarmed half a second later; positions at
    most STALE_S apart."""
    takeoff = draw(st.floats(TAKEOFF.exit[0], TAKEOFF.exit[1]))
    airway = draw(st.floats(AIRWAY.exit[0], AIRWAY.exit[1]))
    landing = draw(st.floats(LANDING.exit[0], LANDING.exit[1]))
    aside = draw(st.floats(-0.9 * RADIUS, 0.9 * RADIUS))
    gaps = draw(st.lists(st.floats(0.2, STALE_S * 0.99), min_size=20, max_size=20))
    samples = [(DEPARTURE - 5, "tick", None), (DEPARTURE, "armed", True), (DEPARTURE + 0.5, "landed", False)]
    t, k = DEPARTURE, 0
    while t <= landing + 0.5:
        if t < takeoff:
            where = (0.0, 0.0, 50.0)
        elif t < airway:
            where = (2000.0 * (t - takeoff) / (airway - takeoff), aside * min(1.0, (t - takeoff) / 5.0), 50.0)
        else:
            where = (2000.0, 0.0, 50.0 * max(landing - t, 0.0) / (landing - airway))
        samples.append((t, "position", where))
        t += gaps[k % len(gaps)]
        k += 1
    samples += [(takeoff, "reached", TAKEOFF.seq), (airway, "reached", AIRWAY.seq), (landing, "landed", True),
                (landing + 0.5, "armed", False)]
    return sorted(samples, key=lambda s: s[0])


def feed(c: Conformance, sample) -> list:
    t, kind, value = sample
    if kind == "position":
        east, north, up = value
        return c.position(t, *at(east, north), up)
    if kind == "reached":
        return c.reached(t, value)
    if kind == "landed":
        return c.landed(t, value)
    if kind == "armed":
        return c.armed(t, value)
    return c.tick(t)


@settings(max_examples=15, deadline=None)
@given(conforming_flights())
def test_a_flight_inside_its_volumes_and_windows_throughout_stays_conforming(samples):
    c = Conformance(PLAN)
    for sample in samples:
        feed(c, sample)
    assert [(m.old, m.new) for m in c.transitions] == [(State.PLANNED, State.CONFORMING),
                                                       (State.CONFORMING, State.ENDED)]
    assert c.excursions == [] and all(leg.in_window for leg in c.leg_timings())


@st.composite
def any_flights(draw):
    """Anything in time order: positions in or out, reached items, battery, landed and armed flags, ticks."""
    n = draw(st.integers(1, 80))
    times = sorted(draw(st.lists(st.floats(DEPARTURE - 20, ARRIVAL + 60), min_size=n, max_size=n)))
    samples = []
    for t in times:
        kind = draw(st.sampled_from(["position", "position", "tick", "reached", "battery", "landed", "armed"]))
        value = {"position": lambda: (draw(st.floats(-50, 2050)), draw(st.floats(-30, 30)), draw(st.floats(0, 100))),
                 "tick": lambda: None, "reached": lambda: draw(st.integers(0, 4)),
                 "battery": lambda: draw(st.integers(0, 100)), "landed": lambda: draw(st.booleans()),
                 "armed": lambda: draw(st.booleans())}[kind]()
        samples.append((t, kind, value))
    return samples


@settings(max_examples=60, deadline=None)
@given(any_flights())
def test_time_in_states_sums_to_the_time_watched_and_excursions_are_consistent(samples):
    c = Conformance(PLAN)
    for sample in samples:
        t, kind, value = sample
        if kind == "battery":
            c.battery(t, value)
        else:
            feed(c, sample)
    elapsed = samples[-1][0] - samples[0][0]
    assert sum(c.seconds_in(s) for s in State) == pytest.approx(elapsed, abs=1e-6)
    assert all((m.old, m.new) in ALLOWED for m in c.transitions)
    assert [m.t for m in c.transitions] == sorted(m.t for m in c.transitions)
    now = samples[-1][0]
    for e, following in zip(c.excursions, [*c.excursions[1:], None]):
        assert e.length_s(now) == pytest.approx((e.end if e.end is not None else now) - e.start)
        assert e.length_s(now) >= 0
        if following is not None:
            assert e.end is not None and e.end <= following.start
    assert c.out_s(now) == pytest.approx(sum(e.length_s(now) for e in c.excursions))


# --- a re-plan's prediction followed ----------------------------------------------------------------------

def _later(late: float) -> PlannedFlight:
    """PLAN from its airway on ``late`` s later: the windows, volumes and arrival of a re-plan's prediction."""
    def moved(w: LegWindow) -> LegWindow:
        return LegWindow(w.leg, w.kind, (w.entry[0] + late, w.entry[1] + late), (w.exit[0] + late, w.exit[1] + late),
                         w.exit_modal + late, w.seq)
    volumes = VOLUMES[:1] + tuple(Volume(v.leg, v.kind, v.xy, v.radius_m, v.floor_m, v.ceiling_m, v.start_s + late,
                                         v.end_s + late) for v in VOLUMES[1:])
    return PlannedFlight("d", HOME, DEPARTURE, ARRIVAL + late, volumes, (TAKEOFF, moved(AIRWAY), moved(LANDING)),
                         ENERGY, 150.0, BATTERY)


def _late_on_the_airway(until: float) -> Conformance:
    """A flight on its airway's track at 60 m from its takeoff to ``until``, that has not left it (a position
    every 10 s and the no-position rule 20 s: the rules that matter here are the windows and the volumes)."""
    c = Conformance(PLAN, stale_s=20.0)
    c.armed(DEPARTURE, True)
    c.position(DEPARTURE, *at(0.0), 50.0)
    c.reached(TAKEOFF.exit_modal, TAKEOFF.seq)
    c.landed(TAKEOFF.exit_modal, False)
    on_track = at(1000.0)
    for t in [*np.arange(TAKEOFF.exit_modal, until, 10.0), until]:
        c.position(float(t), *on_track, 60.0)
    return c


@settings(max_examples=30, deadline=None)
@given(beyond=st.floats(0.0, 340.0), after=st.floats(0.0, 5.0))
def test_a_late_flight_that_follows_its_re_plan_conforms_to_it_from_then_on(beyond, after):
    """Late on its airway, it falls out 10 s after its latest exit; from the re-plan on (``after`` s later) it is
    judged against the prediction: conforming at once, its old excursion closed then, and flying the predicted
    times it stays conforming to its end. The prediction has it leave the airway after the re-plan (at least
    one 10 s position later, ``beyond`` more), as ``replan.predict`` makes it: a drone seen on its leg at the
    re-plan has not left it by then (a shift that dated the exit before it contradicted the positions)."""
    change = AIRWAY.exit[1] + MAX_EXCURSION_S + EPS + after
    late = change + 10.0 - AIRWAY.exit_modal + beyond
    c = _late_on_the_airway(change)
    assert c.state is State.NONCONFORMING
    assert moves(c.follow(_later(late), change, "re-planned")) == [(pytest.approx(change), "conforming")]
    assert c.transitions[-1].cause == "back in the volumes and windows of its re-plan"
    assert [(p.t, p.cause) for p in c.plans] == [(pytest.approx(change), "re-planned")]
    assert c.excursions[-1].end == pytest.approx(change) and c.excursions[-1].rule == "late"
    on_track = at(1000.0)
    for t in np.arange(change + 10.0, AIRWAY.exit_modal + late, 10.0):
        c.position(float(t), *on_track, 60.0)
    c.reached(AIRWAY.exit_modal + late, AIRWAY.seq)
    over_the_end = at(2000.0)
    for t in np.arange(AIRWAY.exit_modal + late, LANDING.exit_modal + late, 10.0):
        c.position(float(t), *over_the_end, 30.0)
    c.landed(LANDING.exit_modal + late, True)
    c.armed(LANDING.exit_modal + late + 1, False)
    assert [m.new for m in c.transitions] == [State.CONFORMING, State.NONCONFORMING, State.CONFORMING, State.ENDED]
    assert len(c.excursions) == 1
    assert [leg.lateness_s for leg in c.leg_timings()][1:] == [pytest.approx(0.0), pytest.approx(0.0)]


MAX_EXCURSION_S = OiMaxDurationPerExcursionSeconds


@pytest.mark.parametrize("over", [-0.01, 0.01])
def test_the_conformance_share_of_a_re_plan_counts_from_it(over):
    """After the change the out time allowed is 5 % of the time the new plan still plans, the out time
    before not in it: an excursion just within that stays conforming, just beyond it falls out then."""
    late, change = 100.0, AIRWAY.exit[1] + MAX_EXCURSION_S + EPS
    c = _late_on_the_airway(change)
    c.follow(_later(late), change, "re-planned")
    budget = (1 - OiMinConformancePercent / 100) * (ARRIVAL + late - change)
    assert budget < MAX_EXCURSION_S and c.out_s(change) > budget      # the old out time alone is over it
    start = change + 0.5
    on_track, off = at(1000.0), at(1000.0, north=RADIUS + 5.0)
    c.position(start - 0.2, *on_track, 60.0)
    for t in np.arange(start, start + budget + over, 0.1):
        c.position(float(t), *off, 60.0)
    c.position(start + budget + over, *on_track, 60.0)
    fell = [m.t for m in c.transitions if m.new is State.NONCONFORMING and m.t > change]
    assert fell == ([] if over < 0 else [pytest.approx(start + budget, abs=1e-6)])
