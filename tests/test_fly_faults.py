"""Faults on the flying simulated fleet, watched by ``zsp fly``'s monitor (issue 25): each detected within a
second of its rule's threshold, answered as the policy says, the other drone undisturbed.

Two ArduPilot drones fly a deconflicted plan over loopback UDP at a speed-up of 20 (tests/_watched.py);
drone ``a`` (system 1) has the fault. Every threshold is worked out here from the plan and from what the
vehicle said, read back from the tlog with pymavlink, not from the monitor's own reckoning."""

from __future__ import annotations

import math

import pytest
from shapely.geometry import LineString, Point

from _watched import fly_watched
from uas_standards.astm.f3548.v21.constants import OiMaxDurationPerExcursionSeconds, OiMinConformancePercent

from missions.conformance import MAX_EXCURSION_S, STALE_S
from sitl_stubs.failsafe import LAND, LOITER, SMART_RTL_MODE
from sitl_stubs.faults import FaultScript, Outage, Push

#: s of the vehicles' clock: how soon after its threshold a fault must be detected.
WITHIN_S = 1.0
#: s of the vehicles' clock between two samples of the monitor (positions at 5 Hz), and a little more.
SAMPLE_S = 0.25
#: s: how much earlier than a time worked out from the tlog's stamps the monitor's may be: none, but for
#: rounding. The tlog stamps each message as it reads it and the driver dates what it read after the reads
#: (gateway.driver._pump), never before, however long a loaded machine kept it from the CPU in between;
#: a stamp is whole microseconds, a UTC float good to a fraction of one.
ROUNDING_S = 1e-6
#: s: the same for the report's excursions, whose start and length are each rounded to the millisecond.
REPORT_ROUNDING_S = 0.001
#: s of the vehicles' clock by which a gap between two positions may differ between the tlog's stamps and the
#: monitor's dates: the tlog stamps each datagram as it reads it, the driver dates a turn's messages once it
#: has read them all (gateway.driver._pump), a few milliseconds of a loaded machine later at most, 20 times
#: that here. A gap that close to STALE_S may or may not be an excursion; one farther from it must match.
DATING_S = 0.1


def _undisturbed(flown, drone="b"):
    """The other drone flew its plan: conforming from its departure until it landed and disarmed, never
    answered, its airway legs left inside their windows, and out only when and as long as its tlog shows
    (a takeoff left a fraction of a second early, a sample late under load: :func:`_spells_before`)."""
    report = flown.drone(drone)
    assert [(t["to"], t["cause"]) for t in report["transitions"]] == [
        ("conforming", "departed: its intent is active"), ("ended", "landed and disarmed")], report
    assert report["response"] is None
    _reported_as_shown(flown, drone, math.inf)
    assert all(leg["in_window"] for leg in report["legs"] if leg["kind"] == "airway")


def _detected_once(flown, drone, state, threshold):
    """The drone's first move into ``state`` is dated ``threshold`` and was seen within :data:`WITHIN_S` of it."""
    (moved, detected), *_ = flown.detections(drone, state)
    assert moved == pytest.approx(threshold, abs=0.05)
    assert -ROUNDING_S <= detected - threshold <= WITHIN_S, (detected, threshold)


def _rule(flown, drone) -> str:
    """The rule of the excursion that made the drone nonconforming first."""
    (moved, _), *_ = flown.detections(drone, "nonconforming")
    return [e for e in flown.drone(drone)["excursions"] if e["start_utc"] <= moved][-1]["rule"]


def _reach_times(flown, drone):
    """Per leg with an end item, when the tlog first shows it done (reached, or the mission past it)."""
    plan = flown.plans[drone]
    reached = {}
    for t, m in flown.tlogs[drone]:
        kind = m.get_type()
        for leg in plan.legs:
            if leg.seq is None or leg.leg in reached:
                continue
            if (kind == "MISSION_ITEM_REACHED" and m.seq >= leg.seq) or (kind == "MISSION_CURRENT" and m.seq > leg.seq
                                                                         and t >= plan.departure_s):
                reached[leg.leg] = t
    return reached


def _spells_before(flown, drone, first: float, stale_s: float = STALE_S) -> list[tuple[float, float]]:
    """The spells out of conformance the tlog shows before ``first`` besides the fault's, merged: a leg left
    before its earliest exit (until then), and no position for longer than ``stale_s`` (from the last one to the
    next), from the departure on; at a speed-up of 20 a tenth of a second's stall of this loaded machine is
    two seconds of the vehicles' time."""
    plan, reached = flown.plans[drone], _reach_times(flown, drone)
    spells = [(reached[leg.leg], leg.exit[0]) for leg in plan.legs
              if leg.leg in reached and reached[leg.leg] < leg.exit[0]]
    positions = [t for t, _ in flown.messages(drone, "GLOBAL_POSITION_INT")]
    spells += [(max(a, plan.departure_s), b) for a, b in zip(positions, positions[1:])
               if b - a > stale_s and b > plan.departure_s]
    merged: list[list[float]] = []
    for start, end in sorted((start, min(end, first)) for start, end in spells if start < first):
        if merged and start <= merged[-1][1]:
            merged[-1][1] = max(merged[-1][1], end)
        else:
            merged.append([start, end])
    return [(start, end) for start, end in merged]


def _reported_as_shown(flown, drone, first: float) -> list[tuple[float, float]]:
    """The monitor's excursions of ``drone`` that began before ``first`` are the tlog's spells (each begun
    when it shows, ended by the first sample after: within one at 5 Hz, and never before the tlog's stamp
    of the sample that ended it, but for :data:`REPORT_ROUNDING_S`): every spell the tlog surely shows was
    reported, and every one reported is one it may show (a gap within :data:`DATING_S` of STALE_S); returns
    the spells reported."""
    sure, may = (_spells_before(flown, drone, first, STALE_S + d) for d in (DATING_S, -DATING_S))
    reported = [(e["start_utc"], e["start_utc"] + e["length_s"]) for e in flown.drone(drone)["excursions"]
                if e["start_utc"] < first - 0.01]                     # the report's times are to the millisecond

    def shows(excursion, spell):
        (start, end), (shown_start, shown_end) = excursion, spell
        return start == pytest.approx(shown_start, abs=0.05) and -REPORT_ROUNDING_S <= end - shown_end <= SAMPLE_S

    assert all(any(shows(r, s) for r in reported) for s in sure), (reported, sure)
    assert all(any(shows(r, s) for s in may) for r in reported), (reported, may)
    return [s for s in may if any(shows(r, s) for r in reported)]


def _threshold(flown, drone, spells) -> float:
    """When the first of F3548's two excursion rules is broken by the fault's out-of-conformance ``spells``
    (start, end), worked out here, after the others the tlog shows before them (:func:`_spells_before`, which
    the monitor must have reported as such): one longer than OiMaxDurationPerExcursionSeconds, or all of them
    beyond what OiMinConformancePercent leaves of the planned flight."""
    plan, first = flown.plans[drone], min(start for start, _ in spells)
    spells = _reported_as_shown(flown, drone, first) + list(spells)
    budget, spent = (1 - OiMinConformancePercent / 100) * plan.duration_s, 0.0
    for start, end in sorted(spells):
        limit = start + min(OiMaxDurationPerExcursionSeconds, budget - spent)
        if end > limit:
            return limit
        spent += end - start
    raise AssertionError(f"no rule broken by {spells}")


def test_a_drone_20_percent_slow_is_late_and_only_alerted():
    flown = fly_watched({1: FaultScript(speed_factor=0.8)}, response="alert")
    plan, reached = flown.plans["a"], _reach_times(flown, "a")
    spells = [(leg.exit[1], reached.get(leg.leg, 1e12)) for leg in plan.legs
              if leg.seq is not None and reached.get(leg.leg, 1e12) > leg.exit[1]]
    _detected_once(flown, "a", "nonconforming", _threshold(flown, "a", spells))
    report = flown.drone("a")
    assert _rule(flown, "a") == "late" and report["response"]["result"] == "alert only"
    assert report["state"] == "ended"                               # it flew on, landed and disarmed
    _undisturbed(flown)


def test_a_gust_out_of_the_corridor_is_held():
    """The fence parameters are off, so that the monitor, not the vehicle's own fence, answers the push."""
    flown = fly_watched({1: FaultScript(push=Push(after_s=70.0, north_m=60.0, east_m=0.0, over_s=20.0))},
                        response="hold", enable_fence=False, until_s=250.0)
    plan = flown.plans["a"]
    spells, out_since = [], None
    for t, m in flown.messages("a", "GLOBAL_POSITION_INT"):
        if t < plan.departure_s:
            continue
        x, y = plan.local(m.lat / 1e7, m.lon / 1e7)
        up = m.relative_alt / 1000
        inside = [v for v in plan.volumes if v.active(t) and v.floor_m <= up <= v.ceiling_m
                  and (Point(x, y).distance(LineString(v.xy) if len(v.xy) > 1 else Point(v.xy[0])) <= v.radius_m)]
        if not inside and out_since is None:
            out_since = t
        elif inside and out_since is not None:
            spells.append((out_since, t))
            out_since = None
    spells += [(out_since, t)] if out_since is not None else []
    _detected_once(flown, "a", "nonconforming", _threshold(flown, "a", spells))
    report = flown.drone("a")
    assert _rule(flown, "a") == "volume"
    assert report["response"]["result"] == "confirmed by its mode and position" and flown.modes[1] == LOITER
    _undisturbed(flown)


def test_a_link_silent_for_15_s_is_detected_and_returned_once_heard_again():
    flown = fly_watched({1: FaultScript(outage=Outage(after_s=80.0, for_s=15.0))}, response="return")
    positions = [t for t, _ in flown.messages("a", "GLOBAL_POSITION_INT")]
    gap = max(range(len(positions) - 1), key=lambda k: positions[k + 1] - positions[k])
    assert positions[gap + 1] - positions[gap] == pytest.approx(15.0, abs=0.5)
    _detected_once(flown, "a", "nonconforming", _threshold(flown, "a", [(positions[gap], positions[gap + 1])]))
    report = flown.drone("a")
    assert _rule(flown, "a") == "no position" and STALE_S < MAX_EXCURSION_S
    assert report["response"]["mode"] == SMART_RTL_MODE and report["response"]["mode_utc"] > positions[gap + 1]
    assert report["state"] == "ended" and report["response"]["result"] == "confirmed by its mode and position"
    _undisturbed(flown)


def test_a_drone_that_never_takes_off_is_landed():
    flown = fly_watched({1: FaultScript(no_takeoff=True)}, response="land", until_s=200.0)
    plan = flown.plans["a"]
    _detected_once(flown, "a", "nonconforming", _threshold(flown, "a", [(plan.legs[0].exit[1], plan.end_s)]))
    report = flown.drone("a")
    assert _rule(flown, "a") == "late" and flown.modes[1] == LAND
    assert report["state"] == "ended" and report["transitions"][-1]["cause"] == "disarmed on the ground"
    _undisturbed(flown)


def test_a_battery_draining_faster_than_planned_is_landed():
    flown = fly_watched({1: FaultScript(battery_drain=1.6)}, response="land")
    plan = flown.plans["a"]
    first, threshold = None, None
    for t, m in flown.messages("a", "SYS_STATUS"):
        if t < plan.departure_s:
            continue
        first = m.battery_remaining if first is None else first
        used = (first - m.battery_remaining) / 100 * plan.battery_wh
        share = min(max((t - plan.departure_s) / plan.duration_s, 0.0), 1.0)
        if used > plan.energy_wh[1] * share + 0.01 * plan.battery_wh:
            threshold = t
            break
    assert threshold is not None
    _detected_once(flown, "a", "nonconforming", threshold)
    report = flown.drone("a")
    assert report["battery_fault"].startswith("battery: drawn") and flown.modes[1] == LAND
    assert report["state"] == "ended"
    _undisturbed(flown)
