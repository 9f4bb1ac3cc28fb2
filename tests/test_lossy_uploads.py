"""Under 10 % loss in both directions, 200 uploads of 50-item missions all succeed and verify.

Most of it runs in memory, like h11's ``ConnectionPair``: our sans-IO ground machines
and the sitl_stubs vehicle machine (an independent implementation of the autopilot
side) meet through two seeded sitl_stubs fault pipes, on a fake clock, every message
really encoded to MAVLink 2 bytes and parsed back. The rest runs a concurrent fleet
over real UDP sockets against the sitl peer with the same loss.
"""

from __future__ import annotations

import pytest
from hypothesis import example, given, settings, strategies as st

from gateway.fleet import DroneReport, Target, transfer_script, upload_fleet
from gateway.messages import Address
from gateway.params import ParamTiming
from gateway.verify import compare
from gateway.waits import VehicleInfo
from missions.items import Flavour
from sitl_stubs.behaviours import behaviour_for
from sitl_stubs.faults import FaultScript, LinkFaults
from sitl_stubs.vehicle import Vehicle
from _gateway_fixtures import mission
from _memory_link import LossyPair


@pytest.mark.parametrize("flavour", [Flavour.PX4, Flavour.ARDUPILOT])
def test_200_lossy_uploads_all_succeed_and_verify_in_memory(flavour):
    """The fleet's own per-drone script (upload, then verify by download) on each of 100 seeds."""
    behaviour = behaviour_for(flavour.value)
    plan = mission(flavour, 50 - (1 if flavour.home_is_item0 else 0))
    assert len(plan.items) == 50
    info = VehicleInfo(Address(1, 1), flavour.mav_autopilot, 2)
    retries = notes = 0
    for seed in range(100):   # x 2 flavours = 200 uploads
        vehicle = Vehicle(behaviour, system_id=1)
        report = DroneReport("d1", "memory", 1)
        LossyPair(vehicle, seed).run_script(transfer_script(Target("d1", "memory", 1, plan), info, report))
        assert report.verified is True, f"seed {seed}"
        assert compare(plan.items, vehicle.stored(), flavour=flavour) is None
        retries += report.retries
        notes += len(report.notes)
    assert retries > 100   # the loss really happened (about 19 % of round trips fail)
    if flavour is Flavour.ARDUPILOT:
        assert notes > 0   # some final acks were lost and the read-back confirmed those uploads


def test_lossy_fleet_over_real_udp_sockets(sitl_peer):
    def lossy(seed):
        return FaultScript(seed=seed, inbound=LinkFaults(loss=0.10), outbound=LinkFaults(loss=0.10))

    px4 = sitl_peer("px4", system_id=list(range(1, 11)), faults=lossy(11), heartbeat_period_s=0.1)
    ardupilot = sitl_peer("ardupilot", system_id=list(range(11, 21)), faults=lossy(12), heartbeat_period_s=0.1)
    plans = {Flavour.PX4: mission(Flavour.PX4, 50), Flavour.ARDUPILOT: mission(Flavour.ARDUPILOT, 49)}
    targets = [Target(f"d{s}", peer.url, s, lambda flavour: plans[flavour])
               for peer in (px4, ardupilot) for s in peer.system_ids]
    reports = upload_fleet(targets)
    assert [(r.drone, r.error) for r in reports if not r.ok] == []
    assert all(r.verified for r in reports) and sum(r.retries for r in reports) > 0
    for peer, flavour in ((px4, Flavour.PX4), (ardupilot, Flavour.ARDUPILOT)):
        for system in peer.system_ids:
            stored = peer.stored(system_id=system)
            assert compare(plans[flavour].items, stored, flavour=flavour) is None


@settings(max_examples=60, deadline=None)
@example(seed=191, loss=0.25, duplicate=0.0, flavour=Flavour.ARDUPILOT, n=1, fence=1)   # 6 reads of a parameter lost
@given(seed=st.integers(0, 10_000), loss=st.floats(0.0, 0.25), duplicate=st.floats(0.0, 0.1),
       flavour=st.sampled_from([Flavour.PX4, Flavour.ARDUPILOT]), n=st.integers(1, 30),
       fence=st.integers(0, 6))
def test_any_loss_and_duplication_up_to_25_percent_ends_verified(seed, loss, duplicate, flavour, n, fence):
    link = LinkFaults(loss=loss, duplicate=duplicate, latency_s=0.001, jitter_s=0.002)
    plan = mission(flavour, n, fence=fence if fence >= 3 or fence == 0 else 3)
    vehicle = Vehicle(behaviour_for(flavour.value), system_id=1)
    pair = LossyPair(vehicle, seed, faults=FaultScript(seed=seed, inbound=link, outbound=link))
    report = DroneReport("d1", "memory", 1)
    # At 25 % loss each way a parameter request and its answer both arrive 56 % of the time: the
    # default 5 retries (QGroundControl's and MAVSDK's) leave 0.44^6 = 0.7 % of fence parameters
    # unread, a clear failure that hypothesis finds (seed 191, FENCE_ACTION). This property is
    # that every loss pattern ends right, so the parameters get 15 (0.44^16 = 2e-6).
    pair.run_script(transfer_script(Target("d1", "memory", 1, plan),
                                    VehicleInfo(Address(1, 1), flavour.mav_autopilot, 2), report,
                                    param_timing=ParamTiming(retries=15)))
    assert report.verified is True
    enabled, on, default = {Flavour.PX4: ("GF_ACTION", 3, 2), Flavour.ARDUPILOT: ("FENCE_ENABLE", 1, 0)}[flavour]
    assert pair.params.value(enabled) == (on if fence else default)   # the fence is switched on, lost or not
    assert report.parameters.get(enabled) == (on if fence else None)
