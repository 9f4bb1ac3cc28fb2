"""Issue 22: one mission flown end to end on the real ArduCopter SITL by ``scripts/fly_sitl.py``.

The shortest mission of simulation-2 (by the plan's modal flight time) is planned, uploaded with
``zsp upload`` and flown with the script's own functions; every mission item must be reached, in
order, and the vehicle must land and disarm. Skipped, as tests/test_real_arducopter.py is, where
there is no SITL binary or no private network namespace can be made.
"""

from __future__ import annotations

import pytest

from _real_sitl import fly_sitl_script, require_sitl

pytestmark = [pytest.mark.sitl, pytest.mark.timeout(300)]

require_sitl()


def test_the_shortest_mission_of_simulation_2_is_flown_item_by_item_and_lands():
    fly_sitl = fly_sitl_script()
    flights, errors = fly_sitl.plan_flights("simulation-2")
    assert not errors, errors
    shortest = min(flights, key=lambda f: f.duration_s[1])
    record = fly_sitl.fly(shortest, speedup=10)
    assert record["status"] == "ok", record["error"]
    reached = record["reached"]
    assert [item["seq"] for item in reached] == [item.seq for item in shortest.items]
    times = [item["reached_s"] for item in reached]
    assert None not in times, reached
    assert times == sorted(times), reached                     # in the mission's order
    assert record["reached_in_order"]
    events = record["events_s"]
    assert 0 < events["liftoff"] < events["touchdown"] <= events["on_ground"] <= events["disarmed"]
    assert record["modes"][-1][1] == "AUTO"                     # never left the mission
    assert record["track"]["points"][-1][3] < 0.5               # on the ground at the end
    # the flight took what the plan says (issue 22): inside the support, within 5 % of the modal time
    plan = record["plan"]["duration_s"]
    assert plan["low"] <= record["flown_s"] <= plan["high"], (record["flown_s"], plan)
    assert 0.95 <= record["flown_s"] / plan["modal"] <= 1.05, (record["flown_s"], plan)
