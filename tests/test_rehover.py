"""New holds in a flying ArduPilot or PX4 mission (gateway.rehover), sans-IO against the simulated autopilot's
mission service (sitl_stubs.vehicle) over a seeded lossy memory link on a fake clock (tests/_memory_link.py).

The vehicle's MISSION_CURRENT goes out with its heartbeat here (its item made current with ``set_current``, as
its flight would); what it stores after each write is the oracle, read from the vehicle itself.
"""

from __future__ import annotations

import dataclasses

import pytest

from _memory_link import LOSSY, LossyPair
from gateway import messages as M
from gateway.errors import GatewayInputError
from gateway.protocol import PartialWrite, ReadItems, Result, Step, Timing, Upload
from gateway.rehover import Rehover, RehoverResult, held_items, px4_items
from missions.items import Command, Flavour, Frame, Home, Mission, MissionItem, MissionType
from sitl_stubs.behaviours import behaviour_for
from sitl_stubs.faults import Direction, DropRule, FaultScript
from sitl_stubs.vehicle import Vehicle

HOME = Home(47.397742, 8.545594, 488.0)
DRONE = M.Address(1, 1)
#: No adaptive resends: every timeout is the spec's, the retries countable.
SPEC = Timing(adaptive=False)


def _mission(flavour: Flavour = Flavour.ARDUPILOT) -> Mission:
    """Takeoff, four waypoints (the third holding 5 s), landing: seqs 1..6 after ArduPilot's home 0, 0..5 on PX4."""
    def item(command, x=0, y=0, z=30.0, param1=0.0):
        return MissionItem(seq=0, frame=Frame.GLOBAL_RELATIVE_ALT_INT, command=command, param1=param1,
                           x=x, y=y, z=z)
    base_x, base_y = round(HOME.lat * 1e7), round(HOME.lon * 1e7)
    waypoints = [item(Command.NAV_WAYPOINT, base_x + 4000 * k, base_y, param1=5.0 if k == 3 else 0.0)
                 for k in range(1, 5)]
    return Mission.assemble([item(Command.NAV_TAKEOFF), *waypoints, item(Command.NAV_LAND, base_x + 16000, base_y, 0.0)],
                            home=HOME, flavour=flavour)


MISSION, PX4_MISSION = _mission(), _mission(Flavour.PX4)
#: Per leg (takeoff, four airway legs, landing) the item at its end, as a 4-D plan names them.
SEQS = (1, 2, 3, 4, 5, 6)


class Flying(LossyPair):
    """The pair, with the vehicle's MISSION_CURRENT sent with every heartbeat (its ``set_current`` item)."""

    def _beat(self) -> None:
        if self.now >= self._next_beat and self.vehicle.alive:
            self._push(self.to_ground, self.air, [self.vehicle.mission_current()])
        super()._beat()


def flying(flavour: str = "ardupilot", seed: int = 1, faults: FaultScript | None = None, current: int = 2) -> Flying:
    """A vehicle holding :data:`MISSION` (uploaded on a clean link) at item ``current``, on a link with ``faults``."""
    vehicle = Vehicle(behaviour_for(flavour), system_id=1, home=HOME)
    items = MISSION.items if flavour == "ardupilot" else MISSION.real_items
    upload = Upload([dataclasses.replace(i, seq=k) for k, i in enumerate(items)], 0, vehicle=DRONE)
    assert LossyPair(vehicle, seed, FaultScript()).run(upload).result is Result.SUCCESS
    assert vehicle.set_current(current)
    return Flying(vehicle, seed, faults or FaultScript(seed=seed), heartbeat_s=0.2)


def holds(stored) -> list[float]:
    return [i.param1 for i in stored if i.command == Command.NAV_WAYPOINT and i.seq > 0]


# --- which items change ------------------------------------------------------------------------------

def test_held_items_are_the_span_from_the_first_to_the_last_changed_hold():
    items = held_items(MISSION, SEQS, [0, 0, 7, 5, 12, 0])
    assert [i.seq for i in items] == [3, 4, 5]
    assert [i.param1 for i in items] == [7.0, 5.0, 12.0]
    assert items[1] == MISSION.items[4]                         # unchanged between them: as stored
    assert held_items(MISSION, SEQS, [0, 0, 0, 5, 0, 0]) == ()


@pytest.mark.parametrize(("holds_s", "says"), [
    ([0, 0, 7.5, 5, 0, 0], "whole seconds"),                    # AP_Mission's 16-bit p1
    ([3, 0, 0, 5, 0, 0], "takeoff"),
    ([0, 0, 5], "3 holds for a plan of 6 legs"),
])
def test_a_hold_the_waypoint_cannot_hold_is_refused(holds_s, says):
    with pytest.raises(GatewayInputError, match=says):
        held_items(MISSION, SEQS, holds_s)


def test_a_hold_after_a_leg_with_no_waypoint_is_refused():
    with pytest.raises(GatewayInputError, match="leg 2 ends at no waypoint"):
        held_items(MISSION, (1, 2, None, 4, 5, 6), [0, 0, 7, 5, 0, 0])


# --- the partial write and its read-back, against the simulated ArduPilot ---------------------------

def test_a_partial_write_replaces_its_items_and_keeps_every_other():
    pair = flying()
    items = held_items(MISSION, SEQS, [0, 0, 7, 5, 12, 0])
    outcome = pair.run(PartialWrite(items, vehicle=DRONE))
    assert outcome.result is Result.SUCCESS
    stored = pair.vehicle.stored()
    assert len(stored) == len(MISSION.items) and holds(stored) == [0.0, 7.0, 5.0, 12.0]
    assert stored[6].command == Command.NAV_LAND and pair.vehicle.current_seq == 2
    read = pair.run(ReadItems(3, 3, vehicle=DRONE))
    assert read.result is Result.SUCCESS and [i.param1 for i in read.items] == [7.0, 5.0, 12.0]


def test_a_range_beyond_the_mission_is_refused_as_ardupilot_does():
    pair = flying()
    beyond = dataclasses.replace(MISSION.items[-1], seq=9)
    outcome = pair.run(PartialWrite([beyond], vehicle=DRONE, drone="drone 1"))
    assert outcome.result is Result.ERROR and "Flight plan update rejected" in outcome.message
    assert holds(pair.vehicle.stored()) == [0.0, 0.0, 5.0, 0.0]


@pytest.mark.parametrize("seed", range(6))
def test_on_a_lossy_link_the_new_holds_are_written_read_back_and_confirmed(seed):
    pair = flying(seed=seed, faults=FaultScript(seed=seed, inbound=LOSSY, outbound=LOSSY))
    items = held_items(MISSION, SEQS, [0, 0, 7, 5, 12, 0])
    outcome = pair.run(Rehover(items, DRONE, current=2))
    assert outcome.result is RehoverResult.WRITTEN, outcome
    assert holds(pair.vehicle.stored()) == [0.0, 7.0, 5.0, 12.0]


@pytest.mark.parametrize("drop", [
    DropRule("MISSION_WRITE_PARTIAL_LIST", Direction.INBOUND),
    DropRule("MISSION_REQUEST", Direction.OUTBOUND),            # ArduPilot asks with the legacy request
    DropRule("MISSION_ITEM_INT", Direction.INBOUND, 1, 1),
    DropRule("MISSION_ACK", Direction.OUTBOUND),                # the final ack: the read-back decides
    DropRule("MISSION_ITEM_INT", Direction.OUTBOUND),           # the read-back's first answer
], ids=["write-list", "request", "item", "final-ack", "read-item"])
def test_a_lost_message_is_sent_again_and_the_holds_still_written(drop):
    pair = flying(faults=FaultScript(drops=(drop,)))
    items = held_items(MISSION, SEQS, [0, 0, 7, 5, 12, 0])
    rehover = Rehover(items, DRONE, current=2, timing=SPEC)
    outcome = pair.run(rehover)
    assert outcome.result is RehoverResult.WRITTEN, outcome
    assert holds(pair.vehicle.stored()) == [0.0, 7.0, 5.0, 12.0]


def test_the_current_waypoint_is_refused_before_anything_is_sent():
    pair = flying(current=3)
    items = held_items(MISSION, SEQS, [0, 0, 7, 5, 0, 0])
    rehover = Rehover(items, DRONE, current=3)
    assert rehover.start(pair.now) == [] and rehover.done
    assert rehover.outcome.result is RehoverResult.TOO_LATE and "item 3 current" in rehover.outcome.message
    assert holds(pair.vehicle.stored()) == [0.0, 0.0, 5.0, 0.0]


def test_a_waypoint_made_current_during_the_write_is_too_late():
    """The vehicle reaches the first waypoint to change while its item is being written: its old hold may be
    flown (ArduCopter read p1 when it became current), so the write is not taken as done."""
    pair = flying(current=2)
    items = held_items(MISSION, SEQS, [0, 0, 7, 5, 0, 0])
    rehover = Rehover(items, DRONE, current=2, timing=SPEC)
    pair.vehicle.set_current(3)                      # its next MISSION_CURRENT says so
    outcome = pair.run(rehover)
    assert outcome.result is RehoverResult.TOO_LATE


def test_the_next_mission_current_is_waited_for_when_none_was_heard():
    pair = flying(current=2)
    rehover = Rehover(held_items(MISSION, SEQS, [0, 0, 7, 5, 0, 0]), DRONE)
    assert rehover.start(pair.now) == [] and rehover.next_deadline() == pytest.approx(pair.now + 9.0)
    assert pair.run(rehover).result is RehoverResult.WRITTEN


def test_no_mission_current_at_all_fails_after_the_spec_wait():
    vehicle = Vehicle(behaviour_for("ardupilot"), system_id=1, home=HOME)
    pair = LossyPair(vehicle, 1, FaultScript())                # no MISSION_CURRENT sent
    pair.run(Upload(MISSION.items, 0, vehicle=DRONE))
    rehover = Rehover(held_items(MISSION, SEQS, [0, 0, 7, 5, 0, 0]), DRONE, timing=SPEC)
    outcome = pair.run(rehover)
    assert outcome.result is RehoverResult.FAILED and "no MISSION_CURRENT in 9 s" in outcome.message


def test_a_px4_says_nothing_and_the_write_times_out():
    """PX4 has no partial write (mavlink_mission.cpp ``handle_message`` has no case for it): an ArduPilot's
    machine gives up after the spec's retries (so a PX4 is sent its whole mission, below)."""
    pair = flying("px4")
    items = tuple(dataclasses.replace(i, seq=i.seq - 1) for i in held_items(MISSION, SEQS, [0, 0, 7, 5, 0, 0]))
    outcome = pair.run(Rehover(items, DRONE, current=1, timing=SPEC))
    assert outcome.result is RehoverResult.FAILED
    assert "timed out waiting for the first MISSION_REQUEST after MISSION_WRITE_PARTIAL_LIST" in outcome.message
    assert pair.now == pytest.approx(6 * 1.5, abs=0.3)            # the opening sent 1 + 5 times, 1.5 s apart


def test_a_read_back_that_differs_is_reported():
    class Stale(Flying):
        """Answers every read-back with the item as it was before the write."""

        def _push(self, pipe, endpoint, messages):
            messages = [M.MissionItemInt(m.target_system, m.target_component, MISSION.items[m.seq])
                        if isinstance(m, M.MissionItemInt) and pipe is self.to_ground else m for m in messages]
            super()._push(pipe, endpoint, messages)

    vehicle = Vehicle(behaviour_for("ardupilot"), system_id=1, home=HOME)
    pair = Stale(vehicle, 1, FaultScript(), heartbeat_s=0.2)
    pair.run(Upload(MISSION.items, 0, vehicle=DRONE))
    vehicle.set_current(2)
    outcome = pair.run(Rehover(held_items(MISSION, SEQS, [0, 0, 7, 5, 0, 0]), DRONE, current=2))
    assert outcome.result is RehoverResult.DIFFERS
    assert outcome.message == "system 1: mission item 3 field param1: sent 7.0, read back 0.0"


def test_the_partial_write_machine_checks_its_items():
    with pytest.raises(GatewayInputError, match="one or more MissionItems"):
        PartialWrite([], vehicle=DRONE)
    gap = [MISSION.items[2], MISSION.items[4]]
    with pytest.raises(GatewayInputError, match="seq is 4, expected 3"):
        PartialWrite(gap, vehicle=DRONE)
    write = PartialWrite(MISSION.items[2:4], vehicle=DRONE)
    assert write.start(0.0) == [M.MissionWritePartialList(1, 1, 2, 3, 0)] and write.step is Step.SEND_RANGE
    assert write.receive(DRONE, M.MissionRequest(255, 190, 5, 0), 0.1) == \
        [M.MissionAck(1, 1, M.MissionResult.OPERATION_CANCELLED, 0)]
    assert write.outcome.result is Result.PROTOCOL_ERROR
    assert write.outcome.message == "system 1 requested item 5, the partial write is of items 2 to 3"
    assert MissionType(write.mission_type) is MissionType.MISSION


# --- PX4: the whole mission again, no item current -------------------------------------------------

def px4_rehover(holds_s, *, current: int | None = 1, **kwargs) -> Rehover:
    changed = held_items(PX4_MISSION, PX4_SEQS, holds_s)
    return Rehover(px4_items(PX4_MISSION, changed), DRONE, flavour=Flavour.PX4, first=changed[0].seq,
                   current=current, **kwargs)


#: Per leg the PX4 mission's item at its end.
PX4_SEQS = (0, 1, 2, 3, 4, 5)


@pytest.mark.parametrize("seed", range(6))
def test_a_px4_is_sent_its_whole_mission_and_keeps_flying_its_current_item(seed):
    """The upload flags no item (mavlink_mission.cpp: ``current_seq`` -1), so the vehicle keeps its own
    (``MissionBase::updateMavlinkMission``): stored with the new holds, item 1 still current."""
    pair = flying("px4", seed=seed, faults=FaultScript(seed=seed, inbound=LOSSY, outbound=LOSSY), current=1)
    outcome = pair.run(px4_rehover([0, 0, 0, 5, 9, 0]))
    assert outcome.result is RehoverResult.WRITTEN, outcome
    stored = pair.vehicle.stored()
    assert [i.param1 for i in stored if i.command == Command.NAV_WAYPOINT] == [0.0, 0.0, 5.0, 9.0]
    assert pair.vehicle.uploaded_current is None and pair.vehicle.current_seq == 1
    assert [i.command for i in stored] == [i.command for i in PX4_MISSION.items]


def test_px4_items_are_the_mission_with_the_changed_items_and_no_current_flag():
    changed = held_items(PX4_MISSION, PX4_SEQS, [0, 0, 7, 5, 0, 0])
    items = px4_items(PX4_MISSION, changed)
    assert [i.seq for i in items] == list(range(len(PX4_MISSION.items))) and not any(i.current for i in items)
    assert items[2].param1 == 7.0 and items[3] == dataclasses.replace(PX4_MISSION.items[3], current=0)
    with pytest.raises(GatewayInputError, match="no item current"):
        Rehover(PX4_MISSION.items, DRONE, flavour=Flavour.PX4, first=2)
    with pytest.raises(GatewayInputError, match="first item to change"):
        Rehover(items, DRONE, flavour=Flavour.PX4)
    with pytest.raises(GatewayInputError, match="no holds can be written into a flying generic mission"):
        Rehover(changed, DRONE, flavour=Flavour.GENERIC)


def test_a_px4_lost_final_ack_is_left_to_the_read_back():
    pair = flying("px4", faults=FaultScript(drops=(DropRule("MISSION_ACK", Direction.OUTBOUND),)), current=1)
    outcome = pair.run(px4_rehover([0, 0, 0, 5, 9, 0], timing=SPEC))
    assert outcome.result is RehoverResult.WRITTEN, outcome
    assert pair.vehicle.stored()[4].param1 == 9.0


def test_a_px4_at_a_waypoint_that_holds_is_too_late_before_anything_is_sent():
    """PX4 restarts its current item when its mission is replaced (``Mission::setActiveMissionItems``:
    ``reset_mission_item_reached``): at waypoint 3, which holds 5 s, its hold would begin again."""
    pair = flying("px4", current=3)
    rehover = px4_rehover([0, 0, 0, 5, 9, 0], current=3)
    assert rehover.start(pair.now) == [] and rehover.done
    assert rehover.outcome.result is RehoverResult.TOO_LATE
    assert rehover.outcome.message == ("system 1 reported item 3 current (a hold of 5 s): a PX4 given a new "
                                       "mission restarts its current item")
    assert pair.vehicle.stored()[4].param1 == 0.0


def test_a_px4_reaching_a_waypoint_that_holds_during_the_write_is_too_late():
    """Before the first item to change, but its MISSION_CURRENT after the write says it reached waypoint 3: the
    new mission may have come while it held there, and that hold begun again."""
    pair = flying("px4", current=2)
    rehover = px4_rehover([0, 0, 0, 5, 9, 0], current=2, timing=SPEC)
    pair.vehicle.set_current(3)
    assert pair.run(rehover).result is RehoverResult.TOO_LATE


def test_a_px4_mission_current_that_names_no_item_is_not_taken_for_one():
    """Between a mission's swap and the navigator's next report PX4 may stream ``_current_seq`` -1, as 65535
    (``update_active_mission``, ``send_mission_current``): no item, so neither too late nor a report."""
    rehover = px4_rehover([0, 0, 0, 5, 9, 0], current=None)
    assert rehover.start(0.0) == []
    assert rehover.receive(DRONE, M.MissionCurrent(0xFFFF, total=6), 0.1) == [] and not rehover.done
    [count] = rehover.receive(DRONE, M.MissionCurrent(1, total=6), 0.2)
    assert isinstance(count, M.MissionCount) and count.count == 6


def test_a_px4_taking_off_is_too_late():
    """Its current item the NAV_TAKEOFF, which PX4 would restart in the air as a waypoint (``Mission::
    handleTakeoff``): refused, whatever is ahead."""
    rehover = px4_rehover([0, 0, 0, 5, 9, 0], current=0)
    assert rehover.start(0.0) == [] and rehover.outcome.result is RehoverResult.TOO_LATE
    assert f"item 0 current (command {int(Command.NAV_TAKEOFF)})" in rehover.outcome.message
