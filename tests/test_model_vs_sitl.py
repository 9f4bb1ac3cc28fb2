"""planner.flight.autopilot against the 35 missions flown on the real ArduCopter SITL (issue 22).

No SITL needed: the flights are the committed records of ``scripts/fly_sitl.py``
(``docs/calibration/arducopter-*.json``: every item's reach time on the vehicle clock from
MISSION_START accepted) and the mission inputs ``scripts/model_vs_sitl.py`` rebuilt for each
(``docs/calibration/model-vs-sitl.json``: points in local metres from home, DO_CHANGE_SPEED speeds,
holds, how long the vehicle had been armed). Each flight is flown again by the model here.

The tolerances come from the figures of all 35 flights (model minus flown; see
docs/calibration/README.md, "The autopilot model against the flights"). With ArduCopter's 2 s
``ARMING_DELAY_SEC`` and the first waypoint's climb from where the takeoff completed in the model,
the takeoff is within -0.12..+0.16 s and the items within -4.49..+0.87 s (-1.6 %..+1.9 % of their
elapsed time), early for what the model still leaves out: the few centimetres of the NAV_LAND
approach (about 1.3 s of the landing's 1.71-2.11 s), the vehicle's lag behind its target (0.07 s a
waypoint) and the land detector's wait for the throttle (0.6 s). So an item may be at most 1 s late
(the clock's 0.1 s and a margin) and at most 1.5 s + 1 % of its elapsed time early (the 35 flights
need 0.98 s + 1 %); the total (touchdown) within 0.96-1.005 x flown (flown: 0.988-0.997; the
constant-speed plan 0.72-0.92). Sharper, per phase, about 0.5 s beyond the figures: the takeoff error
in [-0.6, +0.6] s, the landing's in [-2.6, +0.5] s, and over the 35 flights the error gathered per
waypoint en route within [-0.15, +0.10] s (flown: -0.070 s over 722 waypoints; a waypoint costs
2.75 s more than length / speed, so a broken S-curve or corner blend moves it by seconds).
"""

from __future__ import annotations

import json
import math
import statistics
from pathlib import Path

import pytest

from planner.airspace.geo import LocalProjection
from planner.flight.autopilot import SITL_DEFAULTS, fly_path

CALIBRATION = Path(__file__).resolve().parent.parent / "docs" / "calibration"
TOUCHDOWN_WITHIN_M = 0.15                  # scripts/fly_sitl.py: the touchdown is within 0.15 m of rest
LATE_S = 1.0                               # an item may be this late
EARLY_S, EARLY_FRACTION = 1.5, 0.01        # and this early (plus the fraction of its elapsed time)
TOTAL_RATIO = (0.96, 1.005)
TAKEOFF_S, LANDING_S = (-0.6, 0.6), (-2.6, 0.5)
PER_WAYPOINT_S = (-0.15, 0.10)

#: A few flights: the shortest, connectors up and down, the high layer, the most items, the longest
#: wait between arming and MISSION_START.
CHOSEN = [("simulation-2", "drone-004"), ("simulation-2", "drone-009"), ("simulation-2", "drone-012"),
          ("city", "drone-018"), ("city", "drone-006")]


@pytest.fixture(scope="module")
def recorded():
    """``{(scenario, drone): flight record}`` of the fly_sitl.py files, and the model-vs-sitl document."""
    flights = {}
    for path in sorted(CALIBRATION.glob("arducopter-*.json")):
        doc = json.loads(path.read_text())
        for record in doc.get("drones", ()):
            flights[doc["scenario"], record["id"]] = record
    comparison = json.loads((CALIBRATION / "model-vs-sitl.json").read_text())
    return flights, comparison


@pytest.fixture(scope="module")
def models(recorded):
    """``{(scenario, drone): (item times, total)}``: every recorded flight flown by the model once."""
    flights, comparison = recorded
    return {(f["scenario"], f["id"]): _fly(flights[f["scenario"], f["id"]], f["path"])[1:]
            for f in comparison["flights"]}


def _inputs(comparison, scenario, drone):
    return next(f for f in comparison["flights"] if (f["scenario"], f["id"]) == (scenario, drone))["path"]


def _fly(record, path):
    """The model's reach time of every mission item and its total, as fly_sitl.py defines them."""
    flight = fly_path(path["points"], path["speeds_m_s"], params=SITL_DEFAULTS, holds_s=path["holds_s"],
                      armed_s=path["armed_s"])
    times = [flight.reached_s[k] for k in path["point_of_item"]]
    assert len(times) == len(record["reached"])
    return flight, times, flight.touchdown_s - TOUCHDOWN_WITHIN_M / SITL_DEFAULTS.land_speed


def _phases(record, times):
    """The error (model minus flown) at the takeoff, its growth from the first to the last waypoint,
    and its growth over the landing; the number of waypoints en route."""
    errors = [m - item["reached_s"] for m, item in zip(times, record["reached"])]
    commands = [item["command"] for item in record["reached"]]
    waypoints = [k for k, c in enumerate(commands) if c == "NAV_WAYPOINT"]
    land = commands.index("NAV_LAND")
    return (errors[commands.index("NAV_TAKEOFF")], errors[waypoints[-1]] - errors[waypoints[0]],
            errors[land] - errors[waypoints[-1]], len(waypoints) - 1)


@pytest.mark.parametrize("scenario, drone", CHOSEN)
def test_the_recorded_inputs_are_the_flown_mission(recorded, scenario, drone):
    """The committed points are the flight record's positions in local metres from home, the takeoff
    straight above it, and every item is timed at its own point (a DO_ item at the NAV item before)."""
    flights, comparison = recorded
    record, path = flights[scenario, drone], _inputs(comparison, scenario, drone)
    projection = LocalProjection(*record["home"][:2])
    nav = [item for item in record["reached"] if item["position"] is not None]
    assert len(path["points"]) == len(nav) + 1 and path["points"][0] == [0.0, 0.0, 0.0]
    for item, point in zip(nav, path["points"][1:]):
        lat, lon, alt = item["position"]
        x, y = (0.0, 0.0) if item["command"] == "NAV_TAKEOFF" else projection.to_xy([(lat, lon)])[0]
        assert point == pytest.approx([x, y, alt], abs=2e-3)
    assert path["point_of_item"][0] == 1 and path["point_of_item"][-1] == len(path["points"]) - 1
    assert path["point_of_item"] == sorted(path["point_of_item"])
    assert all(s is None or s == 10.0 for s in path["speeds_m_s"])       # the missions' DO_CHANGE_SPEED 10 m/s
    assert path["holds_s"] == [0.0] * len(path["points"])
    assert path["armed_s"] == pytest.approx(-record["events_s"]["arm_command"])


@pytest.mark.parametrize("scenario, drone", CHOSEN)
def test_the_model_flies_the_recorded_flight_item_by_item(recorded, models, scenario, drone):
    flights, _ = recorded
    record = flights[scenario, drone]
    assert record["status"] == "ok"
    times, total = models[scenario, drone]
    for model, item in zip(times, record["reached"]):
        flown = item["reached_s"]
        assert -(EARLY_S + EARLY_FRACTION * flown) <= model - flown <= LATE_S, (item["seq"], item["command"], model, flown)
    assert TOTAL_RATIO[0] <= total / record["flown_s"] <= TOTAL_RATIO[1], (total, record["flown_s"])
    takeoff, _, landing, _ = _phases(record, times)
    assert TAKEOFF_S[0] <= takeoff <= TAKEOFF_S[1]
    assert LANDING_S[0] <= landing <= LANDING_S[1]
    # far closer than the constant-speed plan, on the total and on every item on average
    modal = record["plan"]["duration_s"]["modal"]
    assert abs(total - record["flown_s"]) < 0.5 * abs(modal - record["flown_s"])
    ours = statistics.fmean(abs(m - i["reached_s"]) for m, i in zip(times, record["reached"]))
    plan = statistics.fmean(abs(i["planned_s"][1] - i["reached_s"]) for i in record["reached"])
    assert ours < 0.5 * plan


def test_over_all_35_flights_the_waypoints_cost_what_arducopter_flew(recorded, models):
    flights, comparison = recorded
    assert len(comparison["flights"]) == len(flights) == 35
    errors, en_route, waypoints = [], 0.0, 0
    for entry in comparison["flights"]:
        record = flights[entry["scenario"], entry["id"]]
        times, total = models[entry["scenario"], entry["id"]]
        errors += [m - i["reached_s"] for m, i in zip(times, record["reached"])]
        assert TOTAL_RATIO[0] <= total / record["flown_s"] <= TOTAL_RATIO[1], entry["id"]
        _, growth, _, count = _phases(record, times)
        en_route += growth
        waypoints += count
    assert waypoints > 700
    assert PER_WAYPOINT_S[0] <= en_route / waypoints <= PER_WAYPOINT_S[1]
    assert statistics.fmean(abs(e) for e in errors) < 1.2                # 0.85 s over the 862 items
    assert max(abs(e) for e in errors) < 5.0                             # 4.49 s


def test_the_committed_figures_are_this_models(recorded, models):
    """model-vs-sitl.json (and the README's figures from it) must be the current model's."""
    _, comparison = recorded
    for entry in comparison["flights"]:
        times, total = models[entry["scenario"], entry["id"]]
        stale = (not math.isclose(total, entry["model_s"], abs_tol=0.01)
                 or any(not math.isclose(t, i["model_s"], abs_tol=0.01) for t, i in zip(times, entry["per_item"])))
        assert not stale, (f"{entry['scenario']} {entry['id']}: the model changed; run "
                           "python scripts/model_vs_sitl.py and update docs/calibration/README.md")
