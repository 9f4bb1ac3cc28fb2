"""Which mission item ends each leg of a 4-D plan (missions.plan4d): the one at the leg's head, in altitude too.

A connector climbs on the spot: its foot and its head have the same latitude and longitude, so the
waypoint at its foot (the end of the leg before) must not be taken for its end. Taken for it, the
connector "ended" as it began, a whole climb before its window, and the monitor called the flight
early (seen in ``zsp demo``: a PX4 flight whose first leg after the takeoff was a connector).
"""

from __future__ import annotations

from types import SimpleNamespace

from missions.items import Command, Flavour, Frame, Home, Mission, MissionItem, degrees_to_e7
from missions.plan4d import _leg_items

ORIGIN, EAST = (21.88, -102.29), (21.88, -102.288)


def _leg(kind: str, track, altitude_from_m: float, altitude_to_m: float):
    return SimpleNamespace(kind=kind, track=track, altitude_from_m=altitude_from_m, altitude_to_m=altitude_to_m)


def _item(seq: int, command: Command, where, z: float) -> MissionItem:
    return MissionItem(seq=seq, frame=Frame.GLOBAL_RELATIVE_ALT_INT, command=command, current=int(seq == 0),
                       x=degrees_to_e7(where[0]), y=degrees_to_e7(where[1]), z=z)


def test_a_connector_at_the_origin_ends_at_the_waypoint_on_top_not_at_its_foot():
    legs = [_leg("takeoff", [ORIGIN], 0.0, 100.0), _leg("connector", [ORIGIN, ORIGIN], 100.0, 250.0),
            _leg("airway", [ORIGIN, EAST], 250.0, 250.0), _leg("landing", [EAST], 250.0, 0.0)]
    items = (_item(0, Command.NAV_TAKEOFF, ORIGIN, 100.0), _item(1, Command.NAV_WAYPOINT, ORIGIN, 100.0),
             _item(2, Command.NAV_WAYPOINT, ORIGIN, 250.0), _item(3, Command.NAV_WAYPOINT, EAST, 250.0),
             _item(4, Command.NAV_LAND, EAST, 0.0))
    mission = Mission(items, Home(*ORIGIN, 1880.0), Flavour.PX4)
    assert _leg_items(legs, mission) == [0, 2, 3, 4]
