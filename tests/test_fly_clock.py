"""A flight watched on a vehicle whose clock is off ours: its mission is written for its clock, and watched as written.

An ArduPilot mission that waits for its departure is rewritten for the vehicle's clock before its upload
(gateway.start.on_vehicle_clock): a departure off the whole second takes a second ``NAV_DELAY``, so every
item after it has another seq than in the mission first built. The monitor must time the legs by the
items the vehicle holds, or it takes the takeoff for done as it begins (seen on the real ArduCopter SITL,
whose clock runs 0.7-0.9 s behind this machine's: every flight "early" at its departure). The takeoff leg
ends at the waypoint straight above the origin that follows the takeoff (missions.plan4d).
"""

from __future__ import annotations

from _watched import fly_watched
from missions.items import Command


def test_a_vehicle_0_8_s_behind_flies_conforming_and_its_legs_end_at_the_items_it_holds():
    flown = fly_watched({}, clock_off_s=-0.8)
    for drone in ("a", "b"):
        report = flown.drone(drone)
        assert [t["to"] for t in report["transitions"]] == ["conforming", "ended"], report["transitions"]
        sent = [m for _, m in flown.tlogs[drone] if m.get_type() == "MISSION_ITEM_INT" and m.get_srcSystem() == 255]
        delays = {m.seq for m in sent if m.command == Command.NAV_DELAY}        # an item asked for again is sent again
        takeoff = next(m.seq for m in sent if m.command == Command.NAV_TAKEOFF)
        # the second NAV_DELAY: its clock; the takeoff leg ends at the waypoint above the origin after the takeoff
        above = min(m.seq for m in sent if m.seq > takeoff and m.command == Command.NAV_WAYPOINT)
        assert len(delays) == 2 and flown.plans[drone].legs[0].seq == above
