"""New holds written into a mission ArduPilot's own ArduCopter (SITL) holds: MISSION_WRITE_PARTIAL_LIST, read back.

A five-waypoint mission is uploaded; the vehicle is told its waypoint 3 is current
(``MAV_CMD_DO_SET_MISSION_CURRENT``, which a mission not running takes as its next navigation command:
``AP_Mission::set_current_cmd``) and streams MISSION_CURRENT. gateway.rehover then refuses, from the vehicle's
own MISSION_CURRENT, to change waypoint 3 (its hold would not be flown: ``ModeAuto::do_nav_wp`` has read it),
and writes new holds at waypoints 4 and 5 (``MissionItemProtocol::handle_mission_write_partial_list``), reads
them back and confirms them; a full download then holds exactly the mission with those holds, compared by
meaning, waypoint 3 as it was. A range beyond the mission is refused with "Flight plan update rejected".
Runs where the binary is and a network namespace can be made (as tests/test_real_arducopter.py).
"""

from __future__ import annotations

import dataclasses
import time

import pytest

from _real_sitl import real_copter, require_sitl
from gateway.dialect import mavlink
from gateway.driver import transfer, wait_vehicle
from gateway.link import Link
from gateway.protocol import Download, PartialWrite, Result, Upload
from gateway.rehover import Rehover, RehoverResult, held_items
from gateway.verify import compare
from missions.items import Command, Flavour, Frame, Home, Mission, MissionItem, MissionType
from sitl_stubs.ardupilot_telemetry import Monitor

pytestmark = [pytest.mark.sitl, pytest.mark.timeout(180)]

require_sitl()

HOME = Home(47.397742, 8.545594, 488.0)
SYSTEM_ID = 1


def _mission() -> Mission:
    """Takeoff, five waypoints 40 m apart (none holding), landing: seqs 1..7 after ArduPilot's home 0."""
    lat, lon = round(HOME.lat * 1e7), round(HOME.lon * 1e7)

    def item(command, k=0, z=20.0):
        return MissionItem(seq=0, frame=Frame.GLOBAL_RELATIVE_ALT_INT, command=command, x=lat + 3600 * k, y=lon, z=z)
    return Mission.assemble([item(Command.NAV_TAKEOFF), *(item(Command.NAV_WAYPOINT, k) for k in range(1, 6)),
                             item(Command.NAV_LAND, 5, 0.0)], home=HOME, flavour=Flavour.ARDUPILOT)


MISSION = _mission()
#: Per leg (takeoff, five airway legs, landing) the item at its end.
SEQS = tuple(range(1, 8))


def _upload(link, vehicle) -> None:
    """The mission, again while the booting vehicle refuses it ("Only 0 items are supported")."""
    deadline = time.monotonic() + 60
    while True:
        outcome = transfer(link, Upload(MISSION.items, MissionType.MISSION, vehicle=vehicle, reacks_last=False))
        if outcome.result is Result.SUCCESS or time.monotonic() > deadline:
            break
        time.sleep(1.0)
    assert outcome.result is Result.SUCCESS, outcome.message


def test_new_holds_ahead_are_written_and_read_back_and_the_current_waypoint_is_refused():
    with real_copter(home=(HOME.lat, HOME.lon, HOME.alt), sysid=SYSTEM_ID) as copter:
        monitor = Monitor(copter.url, SYSTEM_ID)
        try:
            assert monitor.wait(lambda: monitor.heard_heartbeat, wall_s=60)
            with Link(copter.url) as link:
                vehicle = wait_vehicle(link, SYSTEM_ID).address
                _upload(link, vehicle)
                monitor.set_rates({mavlink.MAVLINK_MSG_ID_MISSION_CURRENT: 5.0})
                assert monitor.command(mavlink.MAV_CMD_DO_SET_MISSION_CURRENT, 3) == mavlink.MAV_RESULT_ACCEPTED
                assert monitor.wait(lambda: monitor.mission_current == 3, wall_s=10)

                too_late = transfer(link, Rehover(held_items(MISSION, SEQS, [0, 0, 9, 0, 0, 0, 0]), vehicle))
                assert too_late.result is RehoverResult.TOO_LATE and "item 3 current" in too_late.message

                holds = [0, 0, 0, 7, 12, 0, 0]
                written = transfer(link, Rehover(held_items(MISSION, SEQS, holds), vehicle))
                assert written.result is RehoverResult.WRITTEN, written.message

                read = transfer(link, Download(MissionType.MISSION, vehicle=vehicle))
                assert read.result is Result.SUCCESS, read.message
                beyond = dataclasses.replace(MISSION.items[-1], seq=len(MISSION.items) + 2)
                rejected = transfer(link, PartialWrite([beyond], vehicle=vehicle))
        finally:
            monitor.close()
    wanted = tuple(dataclasses.replace(i, param1=float(holds[SEQS.index(i.seq)])) if i.command == Command.NAV_WAYPOINT
                   and i.seq > 0 else i for i in MISSION.items)
    assert compare(wanted, read.items, flavour=Flavour.ARDUPILOT) is None
    assert [i.param1 for i in read.items[2:7]] == [0.0, 0.0, 7.0, 12.0, 0.0]        # waypoint 3 as it was
    assert rejected.result is Result.ERROR and "Flight plan update rejected" in rejected.message
