"""gateway.recovery on a fake clock: a failed upload never silently leaves a vehicle with half a plan.

The ground side's own script (``deliver``) meets the sitl_stubs vehicle in memory
(:mod:`_memory_link`), with the vehicle's seeded on-board faults: a NACK on item k, a
crash after item k for a while or for good, a reboot that loses storage, and refusals
while booting. After each, the vehicle holds the new plan or the one it had before, and
the delivery says which.
"""

from __future__ import annotations

from dataclasses import replace

import pytest

from gateway.messages import Address, MissionResult
from gateway.protocol import Download, Result, Upload
from gateway.recovery import Holding, Recovery, atomic, deliver
from gateway.verify import compare
from missions.items import Flavour, MissionType
from sitl_stubs.behaviours import behaviour_for
from sitl_stubs.faults import FaultScript
from sitl_stubs.vehicle import Vehicle
from _gateway_fixtures import mission
from _memory_link import LossyPair

VEHICLE = Address(1, 1)
QUICK = Recovery(comeback_s=5.0, refusal_s=6.0)


def plans(flavour: Flavour):
    """A previous plan (3 real items, 10 m higher) and a new one (10 real items) that differ in every item."""
    old = mission(flavour, 3).items
    old = tuple(replace(i, z=i.z + 10.0) if i.z else i for i in old)
    return old, mission(flavour, 10).items


def vehicle_holding(flavour: Flavour, items, faults: FaultScript = FaultScript()) -> tuple[Vehicle, LossyPair]:
    vehicle = Vehicle(behaviour_for(flavour.value), faults=faults)
    pair = LossyPair(vehicle, 0, FaultScript(), heartbeat_s=1.0)
    if items:
        assert pair.run(Upload(items, MissionType.MISSION, vehicle=VEHICLE)).result.ok
    return vehicle, pair


def run(pair: LossyPair, items, flavour: Flavour, recovery: Recovery = QUICK):
    return pair.run_script(deliver(items, MissionType.MISSION, flavour=flavour, recovery=recovery,
                                   vehicle=VEHICLE, drone="d1"))


def holds(vehicle: Vehicle, items, flavour: Flavour) -> bool:
    return compare(items, vehicle.stored(), flavour=flavour) is None


def test_only_px4_and_ardupilot_fences_are_atomic():
    assert atomic(Flavour.PX4, MissionType.MISSION) and atomic(Flavour.ARDUPILOT, MissionType.FENCE)
    assert not atomic(Flavour.ARDUPILOT, MissionType.MISSION) and not atomic(Flavour.ARDUPILOT, MissionType.RALLY)
    assert not atomic(Flavour.GENERIC, MissionType.MISSION)


def test_a_rejected_item_on_ardupilot_leaves_a_partial_mission_that_is_restored():
    old, new = plans(Flavour.ARDUPILOT)
    vehicle, pair = vehicle_holding(Flavour.ARDUPILOT, old, FaultScript(nack_item=(4, MissionResult.INVALID_PARAM7)))
    delivery = run(pair, new, Flavour.ARDUPILOT)
    assert delivery.outcome.result is Result.INVALID_PARAM7 and delivery.holds is Holding.PREVIOUS
    assert holds(vehicle, old, Flavour.ARDUPILOT)
    assert [type(m) for m in pair.machines[1:] if not hasattr(m, "then")] == [Download, Upload, Upload]
    assert delivery.message.endswith("restored the previous mission (4 items); the vehicle holds its previous mission")


def test_keep_partial_leaves_what_ardupilot_accepted_and_says_so():
    old, new = plans(Flavour.ARDUPILOT)
    vehicle, pair = vehicle_holding(Flavour.ARDUPILOT, old, FaultScript(nack_item=(4, MissionResult.INVALID_PARAM7)))
    delivery = run(pair, new, Flavour.ARDUPILOT, replace(QUICK, keep_partial=True))
    assert delivery.holds is Holding.PARTIAL and "now holds a PARTIAL mission" in delivery.message
    stored = vehicle.stored()
    # ArduPilot truncated its mission to the new count and overwrote items 0..3: neither old nor new.
    assert not holds(vehicle, old, Flavour.ARDUPILOT) and not holds(vehicle, new, Flavour.ARDUPILOT)
    assert compare(new[:4], stored[:4], flavour=Flavour.ARDUPILOT) is None


def test_a_vehicle_that_had_no_mission_is_cleared_again():
    _, new = plans(Flavour.ARDUPILOT)
    vehicle, pair = vehicle_holding(Flavour.ARDUPILOT, (), FaultScript(nack_item=(4, MissionResult.INVALID_PARAM7)))
    delivery = run(pair, new, Flavour.ARDUPILOT)
    assert delivery.holds is Holding.NONE and vehicle.stored() == ()   # its home with the rest, as ArduCopter's
    assert "cleared the mission (it had none before)" in delivery.message


def test_px4_swaps_atomically_so_nothing_is_read_or_restored():
    old, new = plans(Flavour.PX4)
    vehicle, pair = vehicle_holding(Flavour.PX4, old, FaultScript(nack_item=(4, MissionResult.INVALID_PARAM7)))
    delivery = run(pair, new, Flavour.PX4)
    assert delivery.outcome.result is Result.INVALID_PARAM7 and delivery.holds is Holding.PREVIOUS
    assert holds(vehicle, old, Flavour.PX4)
    assert [type(m) for m in pair.machines[1:] if not hasattr(m, "then")] == [Upload]


@pytest.mark.parametrize("flavour", [Flavour.ARDUPILOT, Flavour.PX4])
@pytest.mark.parametrize("empty", [False, True])
def test_a_vehicle_that_restarts_mid_upload_gets_the_whole_upload_again(flavour, empty):
    old, new = plans(flavour)
    faults = FaultScript(crash_after_item=5, crash_for_s=3.0, come_back_empty=empty)
    vehicle, pair = vehicle_holding(flavour, old, faults)
    delivery = run(pair, new, flavour)
    assert delivery.ok and delivery.holds is Holding.NEW and delivery.restarts == 1
    assert holds(vehicle, new, flavour)
    assert any("started again after the vehicle came back (1 of 3)" in n for n in delivery.notes)


@pytest.mark.parametrize(("flavour", "left"), [(Flavour.ARDUPILOT, Holding.PARTIAL), (Flavour.PX4, Holding.PREVIOUS)])
def test_a_vehicle_that_never_comes_back_is_reported_with_what_it_may_hold(flavour, left):
    old, new = plans(flavour)
    vehicle, pair = vehicle_holding(flavour, old, FaultScript(crash_after_item=5))
    start = pair.now
    delivery = run(pair, new, flavour, replace(QUICK, comeback_s=4.0))
    assert not delivery.ok and delivery.holds is left and delivery.restarts == 0
    assert "sent no HEARTBEAT for 4 s after the upload failed" in delivery.message
    assert pair.now - start < 30.0   # the spec's retries, one linger, the 4 s wait


def test_the_restart_budget_is_bounded():
    old, new = plans(Flavour.ARDUPILOT)
    vehicle, pair = vehicle_holding(Flavour.ARDUPILOT, old, FaultScript(crash_after_item=5, crash_for_s=2.0))
    delivery = run(pair, new, Flavour.ARDUPILOT, replace(QUICK, restarts=0))
    assert not delivery.ok and delivery.restarts == 0 and delivery.holds is Holding.PREVIOUS
    assert holds(vehicle, old, Flavour.ARDUPILOT)     # restored once the vehicle answered again


def booting(boot_refusal_s: float = 3.0) -> tuple[Vehicle, LossyPair]:
    """An ArduPilot just powered on: it refuses uploads with NO_SPACE ("Only 0 items are supported")."""
    vehicle = Vehicle(replace(behaviour_for("ardupilot"), boot_refusal_s=boot_refusal_s), booted_at=0.0)
    return vehicle, LossyPair(vehicle, 0, FaultScript(), heartbeat_s=1.0)


def test_a_vehicle_refusing_while_it_boots_is_asked_again_until_it_is_ready():
    _, new = plans(Flavour.ARDUPILOT)
    vehicle, pair = booting()
    delivery = run(pair, new, Flavour.ARDUPILOT)
    assert delivery.ok and delivery.holds is Holding.NEW and holds(vehicle, new, Flavour.ARDUPILOT)
    assert delivery.notes == ["asked again 3 times while the vehicle refused (booting or busy)"]
    assert 3.0 <= pair.now < 4.5


def test_refusals_are_asked_again_for_a_bounded_time_only():
    _, new = plans(Flavour.ARDUPILOT)
    vehicle, pair = booting(boot_refusal_s=1e9)
    delivery = run(pair, new, Flavour.ARDUPILOT)
    assert delivery.outcome.result is Result.NO_SPACE and delivery.holds is Holding.NONE
    assert "asked again for 6 s" in delivery.message and "room for 0 items" in delivery.message
    assert 6.0 <= pair.now <= 9.0


def test_a_mission_too_large_is_final_at_once():
    vehicle = Vehicle(behaviour_for("ardupilot"))
    pair = LossyPair(vehicle, 0, FaultScript(), heartbeat_s=1.0)
    delivery = run(pair, mission(Flavour.ARDUPILOT, 700).items, Flavour.ARDUPILOT)
    assert delivery.outcome.result is Result.NO_SPACE and "room for 650 items" in delivery.message
    assert delivery.holds is Holding.NONE and pair.now < 1.0


def test_under_loss_the_vehicle_holds_exactly_what_the_delivery_says():
    """10 % loss both ways and a NACK on item 6 (once): when the NACK itself is lost, the vehicle
    answers the next copy of the item as a stranger (ERROR), which reads as a restart, and the
    upload is done again; either way the vehicle ends with the new or the previous mission."""
    old, new = plans(Flavour.ARDUPILOT)
    seen = []
    for seed in range(20):
        vehicle, _ = vehicle_holding(Flavour.ARDUPILOT, old, FaultScript(nack_item=(6, MissionResult.DENIED)))
        pair = LossyPair(vehicle, seed, heartbeat_s=1.0)
        delivery = run(pair, new, Flavour.ARDUPILOT)
        expected = {Holding.PREVIOUS: old, Holding.NEW: new, Holding.UNKNOWN: new}[delivery.holds]
        assert holds(vehicle, expected, Flavour.ARDUPILOT), f"seed {seed}"
        assert delivery.ok is (delivery.holds is Holding.NEW)
        assert delivery.holds is not Holding.UNKNOWN or delivery.outcome.result is Result.NO_FINAL_ACK
        seen.append(delivery.holds)
    assert seen.count(Holding.PREVIOUS) >= 10


def test_recovery_options_are_checked():
    for bad in ({"restarts": -1}, {"keep_partial": "yes"}, {"refusal_s": -1.0}, {"comeback_s": True}):
        with pytest.raises(ValueError):
            Recovery(**bad)
