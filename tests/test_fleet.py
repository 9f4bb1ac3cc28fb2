"""gateway.fleet: concurrent uploads where one drone's failure never stops the others."""

from __future__ import annotations

import io
from datetime import datetime
from dataclasses import replace

import pytest
from rich.console import Console

from gateway.errors import GatewayInputError, TransferFailed
from gateway.fleet import DroneReport, FleetProgress, Target, Verdict, check_read_back, report_table, upload_fleet
from gateway.messages import MissionResult
from gateway.protocol import Result, Timing
from missions.errors import RouteError
from missions.items import Flavour, MissionType
from sitl_stubs.faults import Direction, DropRule, FaultScript
from _gateway_fixtures import free_udp_port, mission

BEAT = 0.05


def build(flavour: Flavour):
    return mission(flavour, 25, fence=6, rally=2)


def test_failures_stay_with_their_drone(sitl_peer):
    good = sitl_peer("px4", system_id=[1, 2], heartbeat_period_s=BEAT)
    nacking = sitl_peer("ardupilot", system_id=5, faults=FaultScript(nack_item=(3, int(MissionResult.DENIED))),
                        heartbeat_period_s=BEAT)
    dead_port = free_udp_port()
    targets = [Target("ok-1", good.url, 1, build), Target("nack", nacking.url, 5, build),
               Target("ghost", good.url, 9, build), Target("ok-2", good.url, 2, build),
               Target("silent", f"udpout:127.0.0.1:{dead_port}", 3, build),
               Target("refused", f"tcp:127.0.0.1:{dead_port}", 4, build)]
    seen = []
    reports = upload_fleet(targets, discovery_timeout=0.5, on_change=lambda r: seen.append((r.drone, r.phase)))
    by_id = {r.drone: r for r in reports}
    assert [r.drone for r in reports] == [t.drone for t in targets]
    for ok in ("ok-1", "ok-2"):
        assert by_id[ok].ok and by_id[ok].verified and by_id[ok].counts == {
            MissionType.MISSION: 25, MissionType.FENCE: 6, MissionType.RALLY: 2}
        assert by_id[ok].plan_ids[MissionType.MISSION] == good.plan_id(system_id=int(ok[-1]))
    assert by_id["nack"].result is Result.DENIED and "(MAV_MISSION_DENIED)" in by_id["nack"].error
    assert by_id["ghost"].result is Verdict.NOT_FOUND and "vehicles heard: 1, 2" in by_id["ghost"].error
    assert by_id["silent"].result is Verdict.NOT_FOUND
    assert by_id["refused"].result is Verdict.LINK_ERROR and "cannot open" in by_id["refused"].error
    assert ("ok-1", "verifying rally") in seen and ("ok-1", "done") in seen


def test_without_verify_nothing_is_read_back(sitl_peer):
    peer = sitl_peer("px4", heartbeat_period_s=BEAT)
    (report,) = upload_fleet([Target("d", peer.url, 1, build)], check=False)
    assert report.ok and report.verified is None
    assert [r.operation.value for r in peer.history()] == ["upload", "upload", "upload"]


def test_lost_final_ack_fails_without_verify_and_is_confirmed_with_it(sitl_peer):
    drop = FaultScript(drops=(DropRule("MISSION_ACK", Direction.OUTBOUND, 1),))
    quick = Timing(reply=0.2)
    peer = sitl_peer("ardupilot", faults=drop, heartbeat_period_s=BEAT)
    (unchecked,) = upload_fleet([Target("d", peer.url, 1, mission(Flavour.ARDUPILOT, 5))], check=False, timing=quick)
    assert unchecked.result is Result.NO_FINAL_ACK
    peer = sitl_peer("ardupilot", faults=drop, heartbeat_period_s=BEAT)
    (checked,) = upload_fleet([Target("d", peer.url, 1, mission(Flavour.ARDUPILOT, 5))], timing=quick)
    assert checked.ok and checked.verified and checked.notes == ["mission: final ack lost, confirmed by read-back"]


def test_a_fixed_mission_for_another_autopilot_is_refused(sitl_peer):
    peer = sitl_peer("ardupilot", heartbeat_period_s=BEAT)
    (report,) = upload_fleet([Target("d", peer.url, 1, mission(Flavour.PX4, 5))])
    assert report.result is Verdict.WRONG_FLAVOUR
    assert report.error == "d: the mission was built for px4, the HEARTBEAT says ardupilot (autopilot 3)"
    assert peer.history() == []


def test_a_mission_that_cannot_be_built_fails_only_its_drone(sitl_peer):
    peer = sitl_peer("px4", system_id=[1, 2], heartbeat_period_s=BEAT)

    def unbuildable(flavour: Flavour):
        raise RouteError("route of 'bad': node ('low', 7) has no position")

    bad, good = upload_fleet([Target("bad", peer.url, 1, unbuildable), Target("good", peer.url, 2, build)])
    assert (bad.result, bad.error) == (Verdict.NO_MISSION, "bad: route of 'bad': node ('low', 7) has no position")
    assert good.ok and good.verified and len(peer.stored(MissionType.MISSION, system_id=2)) == 25


def test_mission_builder_gets_the_heartbeat_flavour(sitl_peer):
    peer = sitl_peer("ardupilot", heartbeat_period_s=BEAT)
    asked = []
    (report,) = upload_fleet([Target("d", peer.url, None, lambda f: asked.append(f) or mission(f, 4))])
    assert report.ok and asked == [Flavour.ARDUPILOT] and report.system == 1


@pytest.mark.parametrize(("targets", "match"), [
    ([Target("a", "udpout:127.0.0.1:5", 1, build), Target("a", "udpout:127.0.0.1:6", 1, build)], "listed twice"),
    ([Target("a", "udpout:127.0.0.1:5", 1, build), Target("b", "udpout:127.0.0.1:5", 1, build)],
     "both use system 1"),
    ([Target("a", "udpout:127.0.0.1:5", None, build), Target("b", "udpout:127.0.0.1:5", 2, build)],
     "carries 2 drones: give drone 'a' its system id"),
    ([Target("a", "udpout:127.0.0.1:5", 1, build, departure=datetime(2026, 12, 16, 17, 4))],
     "drone 'a': departure datetime.datetime.2026, 12, 16, 17, 4. is not a date and time with its time zone"),
    ([Target("a", "udpout:127.0.0.1:5", 1, build, departure=1_800_000_000.0)], "departure 1800000000.0 is not"),
])
def test_bad_fleets_are_refused(targets, match):
    with pytest.raises(GatewayInputError, match=match):
        upload_fleet(targets)


def test_read_back_check_skips_ardupilot_home_and_names_the_difference():
    sent = mission(Flavour.ARDUPILOT, 4).items
    read = (replace(sent[0], x=1), *sent[1:])        # ArduPilot's own home in item 0
    check_read_back("d", Flavour.ARDUPILOT, sent, read)
    with pytest.raises(TransferFailed, match="item 2 field z") as caught:
        check_read_back("d", Flavour.PX4, sent, (*sent[:2], replace(sent[2], z=99.0), *sent[3:]))
    assert caught.value.result is Verdict.VERIFY_MISMATCH and caught.value.drone == "d"
    with pytest.raises(TransferFailed, match="read back has 3 items, 5 were sent"):
        check_read_back("d", Flavour.PX4, sent, sent[:3])


def test_progress_and_table_render():
    reports = [DroneReport("a", "udpout:127.0.0.1:1", 1, result=Result.SUCCESS, counts={MissionType.MISSION: 30,
                                                                                    MissionType.FENCE: 8},
                           plan_ids={MissionType.MISSION: 0xC0FFEE}, retries=3, verified=True, seconds=1.25),
               DroneReport("b", "udpout:127.0.0.1:2", None, result=Verdict.NOT_FOUND, error="no HEARTBEAT",
                           retries=None)]
    out = io.StringIO()
    console = Console(file=out, width=200, force_terminal=False)
    with FleetProgress([Target(r.drone, r.url, r.system, build) for r in reports], console=console) as progress:
        for report in reports:
            progress.update(report)
    console.print(report_table(reports))
    text = out.getvalue()
    assert "30 +8 fence" in text and "1.25 s" in text and "0x00c0ffee" in text and "no HEARTBEAT" in text
    assert "drone not found" in text


def test_a_vehicle_breaking_the_protocol_is_a_remote_protocol_error():
    from gateway.errors import RemoteProtocolError, VehicleProtocolError

    error = TransferFailed("d", Result.PROTOCOL_ERROR, "d accepted the mission before 2 items (of 3) were sent")
    assert isinstance(error, VehicleProtocolError) and isinstance(error, RemoteProtocolError)
    assert not isinstance(TransferFailed("d", Result.DENIED, "denied"), RemoteProtocolError)
