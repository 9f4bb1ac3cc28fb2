"""gateway.release: an ArduPilot that reached its sync late is released to the item after it, on a fake clock.

The vehicle's side is written here from the firmware's sources the module cites: ``MISSION_CURRENT``
names the item it flies to (``GCS_MAVLINK::send_mission_current``), a ``HEARTBEAT`` its mode (AUTO 3)
and armed flag, ``COMMAND_ACK`` answers ``DO_SET_MISSION_CURRENT`` (``handle_command_do_set_mission_current``).
"""

from __future__ import annotations

from datetime import datetime, timedelta, timezone

import pytest

from _deconflict_fixtures import grid_scenario
from gateway.dialect import mavlink
from gateway.errors import GatewayInputError
from gateway.messages import Address, CommandAck, CommandLong, Heartbeat, MissionCurrent
from gateway.release import Release, ReleaseResult, Sync, syncs_of
from missions.build import route_to_mission
from missions.items import Command
from missions.settings import MissionSettings
from missions.start import retimed
from planner.airspace.legs import route_legs
from planner.search.routes import route_from_nodes

VEHICLE = Address(3, 1)
OFFSET = 1_000_000.0                      # our UTC less the driver's clock
SYNC = Sync(1, 7, 9, OFFSET + 100.0)      # held at item 7 until driver time 100 (its fraction item 8)
ACTIVE, AUTO, LOITER = mavlink.MISSION_STATE_ACTIVE, 3, 5
START = datetime(2026, 12, 16, 17, 0, tzinfo=timezone.utc)


def beat(mode: int = AUTO, armed: bool = True) -> Heartbeat:
    return Heartbeat(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
                     base_mode=mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
                     | (mavlink.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0), custom_mode=mode)


def current(seq: int, state: int = ACTIVE) -> MissionCurrent:
    return MissionCurrent(seq, 12, state, 1)


def ack(result: int = mavlink.MAV_RESULT_ACCEPTED) -> CommandAck:
    return CommandAck(mavlink.MAV_CMD_DO_SET_MISSION_CURRENT, result, target_system=255, target_component=190)


def release(**options) -> tuple[Release, list]:
    told = []
    machine = Release(VEHICLE, [SYNC], utc_offset_s=OFFSET, on_release=told.append, **options)
    assert machine.receive(VEHICLE, beat(), 0.0) == []
    return machine, told


def test_a_drone_that_leaves_its_sync_in_time_is_never_commanded():
    machine, told = release()
    for t in (90.0, 95.0, 100.0, 101.9):                     # at the sync until its time (and the tolerance)
        assert machine.receive(VEHICLE, current(7), t) == []
    assert machine.receive(VEHICLE, current(9), 102.0) == [] and machine.next_deadline() is None
    assert told == [] and machine.done


def test_a_late_drone_is_released_to_the_item_after_its_delays_and_confirmed_by_its_mission_current():
    machine, told = release()
    assert machine.receive(VEHICLE, current(7), 101.5) == []     # arrived 1.5 s late: it waits a day, but
    assert machine.receive(VEHICLE, current(7), 101.9) == []     # it may be the clocks, within the tolerance
    [command] = machine.receive(VEHICLE, current(7), 102.1)
    assert command == CommandLong(3, 1, mavlink.MAV_CMD_DO_SET_MISSION_CURRENT, 0, 9.0, 0.0)
    assert machine.receive(VEHICLE, ack(), 102.2) == [] and told == []
    assert machine.receive(VEHICLE, current(9), 102.25) == []
    [done] = told
    assert done.result is ReleaseResult.RELEASED and done.late_s == pytest.approx(1.5)
    assert (done.commanded_utc, done.acked_utc, done.confirmed_utc) == pytest.approx(
        (OFFSET + 102.1, OFFSET + 102.2, OFFSET + 102.25))
    assert done.line() == "released from sync 1: late by 1.5 s"
    assert machine.done and machine.next_deadline() is None


def test_a_lost_ack_changes_nothing_once_mission_current_moved_on():
    machine, told = release()
    [_] = machine.receive(VEHICLE, current(7), 110.0)
    assert machine.receive(VEHICLE, current(9), 110.3) == []
    [done] = told
    assert done.result is ReleaseResult.RELEASED and done.acked_utc is None and done.late_s == pytest.approx(10.0)


def test_a_lost_command_is_sent_again_every_reply_until_the_sends_are_spent():
    machine, told = release(reply_s=0.5, sends=3)
    [first] = machine.receive(VEHICLE, current(7), 110.0)
    assert machine.next_deadline() == 110.5
    assert machine.on_timeout(110.4) == []                      # not due yet
    machine.receive(VEHICLE, current(7), 110.45)
    [second] = machine.on_timeout(110.5)
    machine.receive(VEHICLE, current(7), 110.9)
    [third] = machine.on_timeout(111.0)
    assert [c.confirmation for c in (first, second, third)] == [0, 1, 2]
    machine.receive(VEHICLE, current(7), 111.4)
    assert machine.on_timeout(111.5) == []
    [done] = told
    assert done.result is ReleaseResult.NO_ANSWER and "3 sends" in done.message


def test_sends_into_a_silent_link_do_not_count():
    machine, told = release(reply_s=0.5, sends=2)
    machine.receive(VEHICLE, current(7), 110.0)
    for k in range(1, 6):                                      # nothing heard for 2.5 s: sent on, not counted
        assert len(machine.on_timeout(110.0 + 0.5 * k)) == 1
    assert told == []
    machine.receive(VEHICLE, current(9), 112.6)
    assert told[0].result is ReleaseResult.RELEASED


def test_an_ack_whose_mission_current_still_shows_the_sync_is_sent_again():
    machine, told = release(reply_s=0.5)
    machine.receive(VEHICLE, current(7), 110.0)
    machine.receive(VEHICLE, ack(), 110.1)
    assert machine.next_deadline() == pytest.approx(110.6)
    machine.receive(VEHICLE, current(7), 110.3)
    [again] = machine.on_timeout(110.6)
    assert again.confirmation == 1 and told == []


def test_a_refusal_ends_the_release_without_sending_again():
    machine, told = release()
    machine.receive(VEHICLE, current(7), 110.0)
    assert machine.receive(VEHICLE, ack(mavlink.MAV_RESULT_FAILED), 110.1) == []
    assert machine.next_deadline() is None and machine.on_timeout(111.0) == []
    [done] = told
    assert done.result is ReleaseResult.REFUSED and "MAV_RESULT 4" in done.line()
    assert machine.receive(VEHICLE, current(7), 112.0) == []    # one release per sync


def test_a_vehicle_out_of_auto_is_not_released_and_one_taken_out_meanwhile_is_abandoned():
    machine, told = release()
    machine.receive(VEHICLE, beat(LOITER), 104.0)               # the planned response holds it
    assert machine.receive(VEHICLE, current(7), 110.0) == []
    machine.receive(VEHICLE, beat(AUTO), 111.0)
    assert len(machine.receive(VEHICLE, current(7), 111.2)) == 1
    machine.receive(VEHICLE, beat(LOITER), 111.3)
    assert told[0].result is ReleaseResult.ABANDONED and machine.next_deadline() is None


def test_other_systems_and_a_stopped_mission_are_ignored():
    machine, told = release()
    assert machine.receive(Address(4, 1), current(7), 110.0) == []
    assert machine.receive(VEHICLE, current(7, mavlink.MISSION_STATE_PAUSED), 110.0) == []
    assert machine.next_deadline() is None and told == []


def test_the_syncs_of_a_mission_written_for_a_vehicle_clock_are_on_ours():
    """route_to_mission holds at node 0-2 until START + 97.25 s; retimed for a vehicle clock 0.5 s ahead,
    its items say 17:01:37 and 0.75 s more, yet the sync is still at START + 97.25 s on our clock."""
    network = grid_scenario(3, 3).network
    found = route_from_nodes(network.graph, "dijkstra", [("low", "0-0"), ("low", "0-1"), ("low", "0-2"),
                                                         ("low", "1-2")])
    k = next(k for k, leg in enumerate(route_legs(network, found)) if leg.head[1] == "0-2")
    mission = route_to_mission(network, found, flavour="ardupilot", settings=MissionSettings(), departure=START,
                               holds_until={k: START + timedelta(seconds=97.25)})
    moved = retimed(mission, START + timedelta(seconds=0.5))
    [sync] = syncs_of(moved, START)
    items = {i.seq: i for i in moved.items}
    assert items[sync.seq].command == Command.NAV_DELAY and items[sync.seq].param1 == -1.0
    assert (items[sync.seq].param2, items[sync.seq].param3, items[sync.seq].param4) == (17.0, 1.0, 37.0)
    assert items[sync.seq - 1].command == Command.NAV_WAYPOINT
    assert int(items[sync.seq + 1].param1 * 1000) == 750 and sync.resume_seq == sync.seq + 2
    assert items[sync.resume_seq].command == Command.NAV_WAYPOINT
    assert (sync.number, sync.utc_s) == (1, pytest.approx(START.timestamp() + 97.25, abs=1e-3))
    assert syncs_of(route_to_mission(network, found, flavour="ardupilot", settings=MissionSettings(),
                                     departure=START), START) == ()
    unheld = route_to_mission(network, found, flavour="ardupilot", settings=MissionSettings(),
                              holds_until={k: START + timedelta(seconds=97.25)})
    with pytest.raises(GatewayInputError, match="no departure"):
        syncs_of(unheld, START)

