"""A synced fleet flown on simulated ArduPilots over loopback UDP: a drone that reaches its sync late is
released to its next waypoint by the watch (gateway.release), one that reaches it in time is left alone.

``deconfliction.resync`` holds both drones of tests/_watched.py at their first node until a UTC time;
drone ``a`` (system 1) makes only 70 % of its speeds and reaches it after that time, where ArduCopter
would hold it until the same time the next day (AP_RTC::get_time_utc). What the vehicles said and what
the ground sent are read back from the tlogs with pymavlink, independently of the watch's own record.
"""

from __future__ import annotations

import pytest

from _watched import fly_watched
from gateway.dialect import mavlink
from gateway.release import TOLERANCE_S
from sitl_stubs.faults import FaultScript

#: s: how much later than the tlog's stamp of a message the watch may date what it read in it (the tlog
#: stamps each message as it reads it, the driver dates what it read after the reads, never before:
#: gateway.driver._pump; a loaded machine's milliseconds), and the rounding of a UTC float that allows
#: as "never before".
STAMP_SKEW_S, ROUNDING_S = 0.05, 1e-6


def _current_changes(flown, drone: str) -> list[tuple[float, int]]:
    """(UTC, seq) of each change of the vehicle's MISSION_CURRENT in the tlog."""
    system = flown.drone(drone)["system_id"]
    changes = []
    for t, m in flown.messages(drone, "MISSION_CURRENT"):
        if m.get_srcSystem() == system and (not changes or changes[-1][1] != m.seq):
            changes.append((t, m.seq))
    return changes


def test_a_drone_late_at_its_sync_is_released_and_flies_on_the_one_in_time_is_left_alone():
    flown = fly_watched({1: FaultScript(speed_factor=0.7)}, response="alert", resync={"spread_s": 5})
    [(drone, released)] = flown.released
    assert drone == "a" and released.result.value == "released"
    [record] = flown.drone("a")["releases"]
    sync = released.sync
    assert record["seq"] == sync.seq and record["result"] == "released"
    # the item is the sync's NAV_DELAY until a UTC second, as uploaded (and read back)
    items = {(m.command, m.param1) for _, m in flown.messages("a", "MISSION_ITEM_INT")
             if m.seq == sync.seq and m.mission_type == mavlink.MAV_MISSION_TYPE_MISSION}
    assert items == {(mavlink.MAV_CMD_NAV_DELAY, -1)}
    # the vehicle reached it after its time (arrival from its own MISSION_CURRENT), and was late as reported
    changes = _current_changes(flown, "a")
    arrived = next(t for t, seq in changes if seq == sync.seq)
    assert arrived > sync.utc_s and -ROUNDING_S <= released.arrived_utc - arrived <= STAMP_SKEW_S
    assert released.late_s == pytest.approx(arrived - sync.utc_s, abs=STAMP_SKEW_S)
    # the ground commanded the item after the sync's delays once TOLERANCE_S past its time, and once
    sent = [(t, m) for t, m in flown.messages("a", "COMMAND_LONG")
            if m.command == mavlink.MAV_CMD_DO_SET_MISSION_CURRENT and m.target_system == 1]
    [(commanded, command)] = sent
    assert command.param1 == sync.resume_seq and command.param2 == 0
    assert commanded >= max(arrived, sync.utc_s + TOLERANCE_S)
    acks = [t for t, m in flown.messages("a", "COMMAND_ACK") if m.get_srcSystem() == 1
            and m.command == mavlink.MAV_CMD_DO_SET_MISSION_CURRENT and m.result == mavlink.MAV_RESULT_ACCEPTED]
    assert len(acks) == 1 and acks[0] >= commanded
    # then it flew on: its MISSION_CURRENT went from the sync straight to the next waypoint, and it landed
    k = next(i for i, (_, seq) in enumerate(changes) if seq == sync.seq)
    assert changes[k + 1][1] == sync.resume_seq and changes[k + 1][0] >= commanded
    reached = {m.seq for t, m in flown.messages("a", "MISSION_ITEM_REACHED") if m.get_srcSystem() == 1}
    assert sync.seq not in reached and sync.resume_seq in reached
    assert flown.drone("a")["state"] == "ended"                     # landed and disarmed
    assert released.line().startswith(f"released from sync 1: late by {released.late_s:.1f} s")
    # drone b reached its sync in time and left it at its time on its own
    assert flown.drone("b")["releases"] == [] and flown.drone("b")["state"] == "ended"
    assert not [m for _, m in flown.messages("b", "COMMAND_LONG") if m.command == mavlink.MAV_CMD_DO_SET_MISSION_CURRENT]
