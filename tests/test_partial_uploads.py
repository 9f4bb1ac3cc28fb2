"""Partial missions over real loopback sockets: ``upload_fleet`` against sitl_stubs peers with seeded
on-board faults (a NACK on item k, a crash after item k, a reboot that lost storage). After each,
the vehicle holds the new mission or the one it had before, and the drone's report says which."""

from __future__ import annotations

import pytest

from gateway.fleet import Target, upload_fleet
from gateway.messages import MissionResult
from gateway.protocol import Result
from gateway.recovery import Holding, Recovery
from gateway.verify import compare
from missions.items import Command, Flavour, Frame, Mission, MissionItem, MissionType
from sitl_stubs.faults import FaultScript
from _gateway_fixtures import HOME, mission, waypoints

BEAT = 0.2


def previous(flavour: Flavour) -> Mission:
    """A 4-item mission elsewhere: every item differs from :func:`mission`'s."""
    takeoff = MissionItem(0, Frame.GLOBAL_RELATIVE_ALT_INT, Command.NAV_TAKEOFF, x=218_900_000,
                          y=-1_022_900_000, z=45.0)
    return Mission.assemble([takeoff, *waypoints(3, start=200)], home=HOME, flavour=flavour)


def upload(peer, plan: Mission, **options):
    return upload_fleet([Target("d1", peer.url, 1, plan)], **options)[0]


def holds(peer, plan: Mission) -> bool:
    return compare(plan.items, peer.stored(), flavour=plan.flavour) is None


@pytest.mark.parametrize("flavour", [Flavour.ARDUPILOT, Flavour.PX4])
def test_a_rejected_item_leaves_the_vehicle_with_its_previous_mission(sitl_peer, flavour):
    peer = sitl_peer(flavour.value, heartbeat_period_s=BEAT,
                     faults=FaultScript(nack_item=(6, MissionResult.INVALID_PARAM7)))
    old, new = previous(flavour), mission(flavour, 10)
    assert upload(peer, old).ok
    report = upload(peer, new)
    assert report.result is Result.INVALID_PARAM7 and report.holds == {MissionType.MISSION: Holding.PREVIOUS}
    assert holds(peer, old)
    restored = "restored the previous mission" in report.error
    assert restored is (flavour is Flavour.ARDUPILOT)     # PX4 never changed it: its upload is atomic
    assert report.error.endswith("the vehicle holds its previous mission")


def test_keep_partial_keeps_what_ardupilot_took(sitl_peer):
    peer = sitl_peer("ardupilot", heartbeat_period_s=BEAT,
                     faults=FaultScript(nack_item=(6, MissionResult.INVALID_PARAM7)))
    old, new = previous(Flavour.ARDUPILOT), mission(Flavour.ARDUPILOT, 10)
    assert upload(peer, old).ok
    report = upload(peer, new, recovery=Recovery(keep_partial=True))
    assert report.holds == {MissionType.MISSION: Holding.PARTIAL} and "PARTIAL mission" in report.error
    assert not holds(peer, old) and not holds(peer, new)
    assert compare(new.items[:6], peer.stored()[:6], flavour=Flavour.ARDUPILOT) is None


@pytest.mark.parametrize("flavour", [Flavour.ARDUPILOT, Flavour.PX4])
@pytest.mark.parametrize("empty", [False, True])
def test_a_vehicle_restarting_mid_upload_gets_the_whole_upload_again(sitl_peer, flavour, empty):
    peer = sitl_peer(flavour.value, heartbeat_period_s=BEAT,
                     faults=FaultScript(crash_after_item=6, crash_for_s=1.5, come_back_empty=empty))
    old, new = previous(flavour), mission(flavour, 10)
    assert upload(peer, old).ok
    report = upload(peer, new)
    assert report.ok and report.verified and report.holds == {MissionType.MISSION: Holding.NEW}
    assert holds(peer, new)
    assert report.notes[0] == "mission: the upload was started again after the vehicle came back (1 of 3)"
    booted = [n for n in report.notes[1:] if "while the vehicle refused (booting or busy)" in n]
    assert len(booted) == (1 if flavour is Flavour.ARDUPILOT else 0) == len(report.notes) - 1  # ArduPilot reboots


def test_a_vehicle_that_stays_silent_is_reported_partial(sitl_peer):
    peer = sitl_peer("ardupilot", heartbeat_period_s=BEAT, faults=FaultScript(crash_after_item=6))
    old, new = previous(Flavour.ARDUPILOT), mission(Flavour.ARDUPILOT, 10)
    assert upload(peer, old).ok
    report = upload(peer, new, recovery=Recovery(comeback_s=1.0))
    assert report.result is Result.TIMEOUT and report.holds == {MissionType.MISSION: Holding.PARTIAL}
    assert "sent no HEARTBEAT for 1 s after the upload failed" in report.error
    assert not holds(peer, old) and not holds(peer, new)


def test_a_vehicle_just_powered_on_is_asked_again_until_it_takes_the_upload(sitl_peer):
    from dataclasses import replace

    from sitl_stubs.behaviours import ARDUPILOT

    peer = sitl_peer(replace(ARDUPILOT, boot_refusal_s=1.5), cold_start=True, heartbeat_period_s=BEAT)
    new = mission(Flavour.ARDUPILOT, 10)
    report = upload(peer, new)
    assert report.ok and report.verified and report.holds == {MissionType.MISSION: Holding.NEW}
    assert holds(peer, new)
    assert len(report.notes) == 1 and report.notes[0].startswith("mission: asked again ")



@pytest.mark.parametrize("flavour", [Flavour.ARDUPILOT, Flavour.PX4])
def test_ctrl_c_mid_upload_leaves_the_vehicle_with_its_previous_mission(sitl_peer, flavour):
    """Interrupted (Ctrl-C) with half the items sent: the interrupt goes on up once the vehicle holds its previous
    mission again (ArduPilot had written the half it took), not half of the new one."""
    peer = sitl_peer(flavour.value, heartbeat_period_s=BEAT)
    old, new = previous(flavour), mission(flavour, 10)
    assert upload(peer, old).ok
    pressed = []

    def interrupt(report):
        if report.phase == "uploading mission" and report.in_flight >= 5 and not pressed:
            pressed.append(report.in_flight)
            raise KeyboardInterrupt
    with pytest.raises(KeyboardInterrupt, match="d1: mission upload interrupted") as said:
        upload(peer, new, on_change=interrupt)
    assert holds(peer, old), peer.stored()
    assert str(said.value).endswith("the vehicle holds its previous mission")
