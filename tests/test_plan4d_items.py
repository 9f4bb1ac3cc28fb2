"""A 4-D plan as the monitor checks it (missions.plan4d): which mission item ends each leg, and what is inside a volume.

Which item: the one at the leg's head, in altitude too; for the takeoff, the waypoint straight above the
origin that follows it.

A connector climbs on the spot: its foot and its head have the same latitude and longitude, so the
waypoint at its foot (the end of the leg before) must not be taken for its end. Taken for it, the
connector "ended" as it began, a whole climb before its window, and the monitor called the flight
early (seen in ``zsp demo``: a PX4 flight whose first leg after the takeoff was a connector).
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from missions.items import Command, Flavour, Frame, Home, Mission, MissionItem, degrees_to_e7
from missions.plan4d import Volume, _leg_items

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
    # the takeoff ends at the waypoint on top of its climb (its flight time runs to it), the connector at the
    # waypoint on top of its own
    assert _leg_items(legs, mission) == [1, 2, 3, 4]


def test_the_takeoff_ends_at_the_waypoint_above_the_origin_after_it_or_at_itself_without_one():
    """planner.flight.flown times the takeoff leg to the first waypoint straight above the origin: NAV_TAKEOFF
    completes a few centimetres short, and ArduCopter reports it with the DO_CHANGE_SPEED after it, a second
    before that waypoint (seen in zsp demo: three ArduPilot flights "early" by 13-17 ms as the takeoff ended)."""
    legs = [_leg("takeoff", [ORIGIN], 0.0, 100.0), _leg("airway", [ORIGIN, EAST], 100.0, 100.0),
            _leg("landing", [EAST], 100.0, 0.0)]
    speed = MissionItem(seq=1, frame=Frame.MISSION, command=Command.DO_CHANGE_SPEED, param2=10.0)
    items = (_item(0, Command.NAV_TAKEOFF, ORIGIN, 100.0), speed, _item(2, Command.NAV_WAYPOINT, ORIGIN, 100.0),
             _item(3, Command.NAV_WAYPOINT, EAST, 100.0), _item(4, Command.NAV_LAND, EAST, 0.0))
    assert _leg_items(legs, Mission(items, Home(*ORIGIN, 1880.0), Flavour.ARDUPILOT)) == [2, 3, 4]
    straight = (items[0], speed, *(item.with_seq(item.seq - 1) for item in items[3:]))   # none above the origin
    assert _leg_items(legs, Mission(straight, Home(*ORIGIN, 1880.0), Flavour.ARDUPILOT)) == [0, 2, 3]


def test_a_vehicle_on_the_ground_is_inside_a_volume_whose_floor_is_the_ground():
    """ArduCopter SITL reported -18 to -36 mm above home once landed: no floor on the ground to be under."""
    column = Volume(3, "landing", np.array([[0.0, 0.0]]), 25.0, 0.0, 45.0, 0.0, 100.0)
    assert column.outside_by_m(0.0, 0.0, -0.036) == 0.0
    assert column.outside_by_m(0.0, 0.0, 46.0) == 1.0                   # its ceiling still bounds it
    airway = Volume(1, "airway", np.array([[0.0, 0.0], [100.0, 0.0]]), 25.0, 15.0, 45.0, 0.0, 100.0)
    assert airway.outside_by_m(50.0, 0.0, 14.0) == 1.0                  # a floor in the air does
