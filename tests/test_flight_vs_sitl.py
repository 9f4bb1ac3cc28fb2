"""The simulated ArduCopter flies the missions the real one flew, and reaches every item when it did (issue 22).

The 35 calibration flights of the real ArduCopter V4.7.0-dev SITL (docs/calibration/: all 15 drones of
simulation-2 and the first 20 of city) are flown again on ``sitl_stubs`` over loopback UDP, all at
once, behind one peer at a speed-up. Each flight's mission is rebuilt from the inputs
``scripts/model_vs_sitl.py`` recorded for it (model-vs-sitl.json: the flown item positions in local
metres from home, each DO_CHANGE_SPEED's speed, how long the vehicle was armed before
MISSION_START) and the flown item list; the positions become latitudes and longitudes through
``planner.airspace.geo.LocalProjection`` (pyproj), not through the stub's own flat-earth arithmetic.

Each vehicle is uploaded, asked for GLOBAL_POSITION_INT, EXTENDED_SYS_STATE and MISSION_CURRENT (an
ArduCopter sends none unasked), armed, started as long after arming as the real one was, and timed
as scripts/fly_sitl.py timed the real one: on the vehicle's clock (``time_boot_ms`` of the newest
GLOBAL_POSITION_INT before the event) from MISSION_START accepted, an item at its
MISSION_ITEM_REACHED, the NAV_TAKEOFF (whose report the DO_CHANGE_SPEED done in the same instant
overwrites, on the real vehicle too) when the next item is reached or MISSION_CURRENT steps past it,
the NAV_LAND when EXTENDED_SYS_STATE says on the ground. Every item must be reached within 5 % of its
elapsed time on the real vehicle, and no NAV_TAKEOFF or NAV_LAND reported, as the real one did not.
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import pytest

from _flying import RATES, collector_spared, fly_missions
from gateway.dialect import mavlink
from missions.items import Command, Frame, Home, MissionItem, home_item
from planner.airspace.geo import LocalProjection
from sitl_stubs.peer import Peer

CALIBRATION = Path(__file__).resolve().parent.parent / "docs" / "calibration"
#: The real vehicles' reach times, as the stub must meet them: a share of the elapsed time.
WITHIN = 0.05
SPEEDUP = 20.0
#: Where every simulated flight starts (any place: the flights are in metres from home).
HOME = Home(21.8758652, -102.2748765, 1880.0)
COMMANDS = {"NAV_TAKEOFF": Command.NAV_TAKEOFF, "NAV_WAYPOINT": Command.NAV_WAYPOINT, "NAV_LAND": Command.NAV_LAND}


def _flights() -> list[dict]:
    return json.loads((CALIBRATION / "model-vs-sitl.json").read_text())["flights"]


def mission_items(flight: dict) -> list[MissionItem]:
    """The flight's mission as uploaded: home, then each flown item at its recorded point."""
    path = flight["path"]
    projection = LocalProjection(HOME.lat, HOME.lon)
    items = [replace(home_item(HOME), current=1)]
    for seq, (item, point) in enumerate(zip(flight["per_item"], path["point_of_item"]), start=1):
        if item["command"] == "DO_CHANGE_SPEED":                     # ground speed, the next leg's
            items.append(MissionItem(seq=seq, frame=Frame.MISSION, command=Command.DO_CHANGE_SPEED, param1=1.0,
                                     param2=path["speeds_m_s"][point], param3=-1.0))
            continue
        x, y, z = path["points"][point]
        lat, lon = projection.to_latlon([(x, y)])[0]
        items.append(MissionItem(seq=seq, frame=Frame.GLOBAL_RELATIVE_ALT_INT, command=COMMANDS[item["command"]],
                                 x=round(lat * 1e7), y=round(lon * 1e7), z=z))
    return items


@pytest.fixture(scope="module")
def flown():
    """Every calibration flight flown on the stub: ``[(flight, items, Timed)]``."""
    flights = _flights()
    missions = [mission_items(f) for f in flights]
    systems = tuple(range(1, len(flights) + 1))
    with collector_spared(), Peer("ardupilot", system_id=systems, home=HOME, speedup=SPEEDUP) as peer:
        timed = fly_missions(peer, [(s, items, f["path"]["armed_s"], f["flown_s"])
                                    for s, items, f in zip(systems, missions, flights)], RATES)
    return [(f, items, timed[s]) for f, items, s in zip(flights, missions, systems)]


def test_every_item_of_the_35_flights_is_reached_within_5_percent_of_when_the_real_arducopter_reached_it(flown):
    misses = []
    for flight, items, timed in flown:
        assert timed.start_ms is not None and timed.disarmed_ms is not None, flight["id"]
        times = timed.item_times(items)
        for item in flight["per_item"]:
            ours, real = times.get(item["seq"]), item["flown_s"]
            if ours is None or abs(ours - real) > WITHIN * real:
                misses.append((flight["scenario"], flight["id"], item["seq"], item["command"], ours, real))
    assert misses == []
    print(f"35 flights, {sum(len(f['per_item']) for f, _, _ in flown)} items: largest |stub - real| / real "
          f"{max(_errors(flown)):.2%}")


def _errors(flown):
    for flight, items, timed in flown:
        times = timed.item_times(items)
        yield from (abs(times[i["seq"]] - i["flown_s"]) / i["flown_s"] for i in flight["per_item"])


def test_the_takeoff_and_the_landing_go_unreported_as_on_the_real_arducopter(flown):
    """The DO_CHANGE_SPEED overwrites the NAV_TAKEOFF's MISSION_ITEM_REACHED (one pending index per link);
    NAV_LAND is never reported (ModeAuto::verify_land disarms instead): both as the real flights."""
    for flight, items, timed in flown:
        takeoff, land = items[1].seq, items[-1].seq
        assert takeoff not in timed.reached and land not in timed.reached, flight["id"]
        assert sorted(timed.reached) == [i.seq for i in items[2:-1]], flight["id"]
        (landing, began), (last, _) = timed.landed[-2:]                  # sampled at 1 Hz, as asked
        assert (landing, last) == (mavlink.MAV_LANDED_STATE_LANDING, mavlink.MAV_LANDED_STATE_ON_GROUND)
        assert timed.disarmed_ms > began
