"""Issue 22: the simulated ArduCopter (sitl_stubs) against the real one, the same mission flown on both.

The shortest mission of simulation-2 is flown on the real ArduCopter SITL by ``scripts/fly_sitl.py``
(as tests/test_fly_sitl.py flies it), then on a ``sitl_stubs`` ArduPilot peer at the same home,
armed as long before MISSION_START as the real one was, and timed the same way
(tests/_flying.py). Every item must be reached within 5 % of its elapsed time on the real vehicle,
neither vehicle reports its NAV_TAKEOFF (the DO_CHANGE_SPEED after it overwrites it) or its
NAV_LAND, and both land and disarm. Skipped, as tests/test_real_arducopter.py is, where there is
no SITL binary or no private network namespace can be made.
"""

from __future__ import annotations

import pytest

from _flying import fly_missions
from _real_sitl import fly_sitl_script, require_sitl, shortest_flight
from missions.items import Home
from sitl_stubs.peer import Peer

pytestmark = [pytest.mark.sitl, pytest.mark.timeout(400)]

require_sitl()


def test_the_simulated_arducopter_reaches_every_item_of_a_mission_within_5_percent_of_the_real_one():
    shortest = shortest_flight()
    real = fly_sitl_script().fly(shortest, speedup=10)
    assert real["status"] == "ok", real["error"]
    items = list(shortest.mission.items)
    with Peer("ardupilot", system_id=shortest.system_id, home=Home(*shortest.home), speedup=20.0) as peer:
        stub = fly_missions(peer, [(shortest.system_id, items, -real["events_s"]["arm_command"], real["flown_s"])])
    timed = stub[shortest.system_id]
    times = timed.item_times(items)
    compared = [(item["seq"], item["command"], times.get(item["seq"]), item["reached_s"]) for item in real["reached"]]
    print("seq, command, stub s, real s:", compared)
    assert all(ours is not None and abs(ours - theirs) <= 0.05 * theirs for _, _, ours, theirs in compared), compared
    real_reported = {item["seq"] for item in real["reached"] if item["source"] == "MISSION_ITEM_REACHED"}
    assert set(timed.reached) == real_reported                     # the same items reported, the same left out
    assert timed.disarmed_ms is not None and real["events_s"]["disarmed"] > real["events_s"]["on_ground"]
