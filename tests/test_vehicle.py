"""The sans-IO vehicle mission service, driven message by message with a fake clock."""

from __future__ import annotations

import math
import struct
import zlib
from dataclasses import replace

import pytest
from hypothesis import given
from hypothesis import strategies as st

from gateway.messages import (Address, MissionAck, MissionClearAll, MissionCount, MissionCurrent,
                              MissionItemFloat, MissionItemInt, MissionRequest, MissionRequestInt,
                              MissionRequestList, MissionResult, MissionSetCurrent, StatusText)
from missions.items import Frame, Home, MissionItem, MissionType, home_item
from sitl_stubs.behaviours import ARDUPILOT, PX4, behaviour_for
from sitl_stubs.errors import SimInputError
from sitl_stubs.faults import FaultScript
from sitl_stubs.vehicle import MOVES, Ending, Operation, State, Vehicle, plan_id

GCS = Address(255, 190)
OTHER = Address(254, 190)
HOME = Home(47.397742, 8.545594, 488.0)
BOTH = pytest.mark.parametrize("behaviour", [ARDUPILOT, PX4], ids=["ardupilot", "px4"])


def wp(seq: int, *, lat: float = 47.3977, lon: float = 8.5456, alt: float = 10.0, frame: int = 6,
       command: int = 16, mission_type: int = 0, current: int | None = None) -> MissionItem:
    return MissionItem(seq=seq, frame=frame, command=command,
                       current=int(seq == 0) if current is None else current,
                       x=int(round((lat + seq * 1e-4) * 1e7)), y=int(round(lon * 1e7)), z=alt,
                       mission_type=mission_type)


def plan(n: int, mission_type: int = 0, alt: float = 10.0) -> list[MissionItem]:
    """n items of one plan type (a fence is one polygon of n vertices)."""
    command = {0: 16, 1: 5001, 2: 5100}[mission_type]
    items = [wp(i, command=command, mission_type=mission_type, alt=alt,
                current=int(i == 0 and mission_type == 0)) for i in range(n)]
    return [replace(i, param1=float(n)) for i in items] if mission_type == 1 else items


def kept(behaviour, items) -> tuple[MissionItem, ...]:
    """The items as the behaviour's firmware stores and reports them (sitl_stubs.storage)."""
    return tuple(behaviour.storage[MissionType(i.mission_type)].keep(i) for i in items)


def of(messages, cls):
    return [m for m in messages if isinstance(m, cls)]


def upload(vehicle: Vehicle, items, *, now: float = 0.0, source: Address = GCS, mission_type: int = 0):
    """Drive a whole upload in order, up to the vehicle's ack; returns every message the vehicle sent."""
    sent = vehicle.receive(source, MissionCount(1, 1, len(items), mission_type), now)
    for item in items:
        if of(sent, MissionAck) or not vehicle.alive:
            break
        sent += vehicle.receive(source, MissionItemInt(1, 1, item), now)
    return sent


def request_type(behaviour):
    return MissionRequestInt if behaviour.request_int else MissionRequest


# --- upload --------------------------------------------------------------------------------------------

def test_px4_upload_is_acked_with_the_crc32_plan_id_and_stored_as_sent():
    vehicle = Vehicle(PX4)
    items = plan(4)
    sent = upload(vehicle, items)
    requests = of(sent, MissionRequestInt)
    assert [r.seq for r in requests] == [0, 1, 2, 3]
    assert all((r.target_system, r.target_component) == GCS for r in requests)
    ack = of(sent, MissionAck)[-1]
    assert ack.type == MissionResult.ACCEPTED and ack.opaque_id == plan_id(tuple(items)) != 0
    assert vehicle.stored() == tuple(items)
    current = vehicle.mission_current()
    assert (current.total, current.mission_id, current.mission_state) == (4, ack.opaque_id, 2)
    assert vehicle.history[-1].ending is Ending.ACCEPTED


def test_ardupilot_asks_with_legacy_requests_overwrites_home_and_sends_no_plan_id():
    vehicle = Vehicle(ARDUPILOT, home=HOME)
    items = plan(3)
    sent = upload(vehicle, items)
    assert [r.seq for r in of(sent, MissionRequest)] == [0, 1, 2] and not of(sent, MissionRequestInt)
    assert of(sent, MissionAck)[-1] == MissionAck(255, 190, int(MissionResult.ACCEPTED), 0, 0)
    assert StatusText(6, "Flight plan received") in sent
    stored = vehicle.stored()
    assert stored[0] == replace(home_item(HOME), current=1)
    assert stored[1:] == kept(ARDUPILOT, items[1:])
    assert [i.frame for i in stored[1:]] == [Frame.GLOBAL_RELATIVE_ALT] * 2  # sent 6, kept as relative_alt
    assert vehicle.mission_current().total == 2  # home is not counted


def test_ardupilot_reads_back_autocontinue_1_and_centimetre_altitudes():
    vehicle = Vehicle(ARDUPILOT)
    items = [wp(0), replace(wp(1, current=0), autocontinue=0, z=10.123456), wp(2, current=0)]
    upload(vehicle, items)
    stored = vehicle.stored()[1]
    assert stored.autocontinue == 1 and stored.z == pytest.approx(10.12, abs=1e-6)
    assert vehicle.stored()[2].z == items[2].z  # whole centimetres survive exactly
    px4 = Vehicle(PX4)
    upload(px4, items)
    assert px4.stored() == kept(PX4, items) and px4.stored()[1].z == struct.unpack("<f", struct.pack("<f", 10.123456))[0]


def test_ardupilot_returns_what_its_storage_keeps():
    """Frame 6 as 3, DO_CHANGE_SPEED sent in frame 2 as frame 0, NaN yaw as 0, no acceptance radius,
    NAV_LAND's NaN yaw as 1 (AP_Mission::mavlink_int_to_mission_cmd / mission_cmd_to_mavlink_int)."""
    vehicle = Vehicle(ARDUPILOT, home=HOME)
    speed = MissionItem(seq=2, frame=Frame.MISSION, command=178, param1=1.0, param2=8.0, param3=-1.0)
    items = [wp(0), replace(wp(1, current=0), param2=2.0, param4=math.nan), speed,
             replace(wp(3, current=0), command=21, param4=math.nan, z=0.0)]
    upload(vehicle, items)
    _, waypoint, change_speed, land = vehicle.stored()
    assert (waypoint.frame, waypoint.param2, waypoint.param4) == (Frame.GLOBAL_RELATIVE_ALT, 0.0, 0.0)
    assert (change_speed.frame, change_speed.param2) == (Frame.GLOBAL, 8.0)
    assert land.param4 == 1.0


def test_ardupilot_refuses_nan_where_its_firmware_does():
    vehicle = Vehicle(ARDUPILOT)
    sent = upload(vehicle, [wp(0), replace(wp(1, current=0), param1=math.nan)])
    assert of(sent, MissionAck)[-1].type == MissionResult.INVALID_PARAM1


def test_ardupilot_refuses_uploads_while_it_boots():
    """MissionItemProtocol::handle_mission_count: count > max_items() → NO_SPACE, and the storage
    capacity is 0 until AP_Mission is initialised; after a restart the same."""
    vehicle = Vehicle(ARDUPILOT, booted_at=10.0)
    refused = vehicle.receive(GCS, MissionCount(1, 1, 2), 10.5)
    assert of(refused, MissionAck)[0].type == MissionResult.NO_SPACE
    assert StatusText(4, "Only 0 items are supported") in refused
    assert of(upload(vehicle, plan(2), now=10.0 + ARDUPILOT.boot_refusal_s), MissionAck)[-1].type == 0
    assert Vehicle(PX4, booted_at=10.0).receive(GCS, MissionCount(1, 1, 2), 10.0) == [MissionRequestInt(255, 190, 0, 0)]


def test_ardupilot_request_int_option():
    vehicle = Vehicle(replace(ARDUPILOT, request_int=True))
    sent = upload(vehicle, plan(2))
    assert [r.seq for r in of(sent, MissionRequestInt)] == [0, 1] and not of(sent, MissionRequest)


def test_legacy_float_items_are_accepted():
    vehicle = Vehicle(PX4)
    items = plan(2)
    vehicle.receive(GCS, MissionCount(1, 1, 2), 0.0)
    for item in items:
        sent = vehicle.receive(GCS, MissionItemFloat(1, 1, item), 0.0)
    assert of(sent, MissionAck)[0].type == MissionResult.ACCEPTED
    assert vehicle.stored() == tuple(items)


def test_count_zero_clears_the_plan():
    vehicle = Vehicle(PX4)
    upload(vehicle, plan(3))
    sent = vehicle.receive(GCS, MissionCount(1, 1, 0), 1.0)
    assert sent == [MissionAck(255, 190, int(MissionResult.ACCEPTED), 0, 0)]
    assert vehicle.stored() == () and vehicle.mission_current().total == 0xFFFF


@BOTH
@pytest.mark.parametrize("mission_type", [MissionType.FENCE, MissionType.RALLY])
def test_fence_and_rally_are_stored_separately(behaviour, mission_type):
    vehicle = Vehicle(behaviour)
    upload(vehicle, plan(2))
    fence = plan(3, mission_type)
    sent = upload(vehicle, fence, mission_type=mission_type)
    ack = of(sent, MissionAck)[-1]
    assert (ack.type, ack.mission_type) == (MissionResult.ACCEPTED, mission_type)
    assert vehicle.stored(mission_type) == kept(behaviour, fence)
    assert len(vehicle.stored(MissionType.MISSION)) == 2


# --- out of sequence, re-requests and timeouts ------------------------------------------------------------

def test_ardupilot_nacks_an_unexpected_item_with_invalid_sequence_and_keeps_receiving():
    vehicle = Vehicle(ARDUPILOT)
    items = plan(3)
    vehicle.receive(GCS, MissionCount(1, 1, 3), 0.0)
    assert vehicle.receive(GCS, MissionItemInt(1, 1, items[1]), 0.1) == [
        MissionAck(255, 190, int(MissionResult.INVALID_SEQUENCE), 0)]
    assert vehicle.state is State.RECEIVING
    assert vehicle.receive(GCS, MissionItemInt(1, 1, items[0]), 0.2) == [MissionRequest(255, 190, 1, 0)]


def test_px4_drops_an_unexpected_item_and_re_requests_after_250_ms():
    vehicle = Vehicle(PX4)
    items = plan(3)
    vehicle.receive(GCS, MissionCount(1, 1, 3), 0.0)
    assert vehicle.receive(GCS, MissionItemInt(1, 1, items[2]), 0.01) == []
    assert vehicle.next_deadline() == pytest.approx(PX4.rerequest_s)
    assert vehicle.on_timeout(0.2) == []
    assert vehicle.on_timeout(0.26) == [MissionRequestInt(255, 190, 0, 0)]
    assert vehicle.next_deadline() == pytest.approx(0.26 + 0.25)


@BOTH
def test_rerequest_period_comes_from_the_behaviour(behaviour):
    vehicle = Vehicle(behaviour)
    vehicle.receive(GCS, MissionCount(1, 1, 2), 0.0)
    period = behaviour.rerequest_s
    assert vehicle.on_timeout(period * 0.9) == []
    assert vehicle.on_timeout(period * 1.1) == [request_type(behaviour)(255, 190, 0, 0)]


def test_ardupilot_cancels_an_upload_after_8_s_of_silence_and_keeps_the_partial_mix():
    vehicle = Vehicle(ARDUPILOT, home=HOME)
    old = plan(4, alt=50.0)
    upload(vehicle, old)
    new = plan(4, alt=20.0)
    vehicle.receive(GCS, MissionCount(1, 1, 4), 100.0)
    vehicle.receive(GCS, MissionItemInt(1, 1, new[0]), 100.0)
    vehicle.receive(GCS, MissionItemInt(1, 1, new[1]), 100.0)
    resent = [m for t in (101.1, 102.2, 103.3) for m in vehicle.on_timeout(t)]
    assert resent == [MissionRequest(255, 190, 2, 0)] * 3
    assert vehicle.on_timeout(100.0 + 8.0 * 0.99) == [MissionRequest(255, 190, 2, 0)]  # still asking
    assert vehicle.state is State.RECEIVING
    sent = vehicle.on_timeout(100.0 + 8.0 * 1.01)
    assert MissionAck(255, 190, int(MissionResult.OPERATION_CANCELLED), 0) in sent
    assert StatusText(2, "Mission upload timeout") in sent
    assert vehicle.state is State.IDLE and vehicle.next_deadline() is None
    assert vehicle.history[-1].ending is Ending.TIMED_OUT
    # not atomic: home, the new item 1, then the old items 2 and 3
    assert vehicle.stored()[1:] == kept(ARDUPILOT, (new[1], old[2], old[3]))


@pytest.mark.parametrize("behaviour, gives_up_at", [(ARDUPILOT, 8.0), (PX4, 7.0 + 5.0)], ids=["ardupilot", "px4"])
def test_what_counts_as_activity_for_the_upload_timeout(behaviour, gives_up_at):
    """ArduPilot times out from the last accepted item; PX4 from the last item of any seq."""
    vehicle = Vehicle(behaviour)
    vehicle.receive(GCS, MissionCount(1, 1, 3), 0.0)
    vehicle.receive(GCS, MissionItemInt(1, 1, plan(3)[2]), 7.0)  # out of sequence
    t = 7.0
    while vehicle.state is State.RECEIVING:
        t = vehicle.next_deadline()
        vehicle.on_timeout(t)
    assert t == pytest.approx(gives_up_at)


def test_px4_drops_a_silent_upload_after_5_s_without_an_ack_and_keeps_the_old_plan():
    vehicle = Vehicle(PX4)
    old = plan(3, alt=50.0)
    upload(vehicle, old)
    vehicle.receive(GCS, MissionCount(1, 1, 3), 10.0)
    vehicle.receive(GCS, MissionItemInt(1, 1, plan(3)[0]), 10.0)
    t, sent = 10.0, []
    while vehicle.state is State.RECEIVING:
        t = vehicle.next_deadline()
        sent += vehicle.on_timeout(t)
    assert t == pytest.approx(15.0)
    assert of(sent, MissionAck) == [] and StatusText(2, "Operation timeout") in sent
    assert len(of(sent, MissionRequestInt)) == pytest.approx(5 / 0.25, abs=1)
    assert vehicle.stored() == tuple(old)


# --- competing uploaders, restarts, duplicates ------------------------------------------------------------

@pytest.mark.parametrize("behaviour, code", [(ARDUPILOT, MissionResult.DENIED), (PX4, MissionResult.ERROR)],
                         ids=["ardupilot", "px4"])
def test_a_second_uploader_is_refused(behaviour, code):
    vehicle = Vehicle(behaviour)
    vehicle.receive(GCS, MissionCount(1, 1, 3), 0.0)
    assert vehicle.receive(OTHER, MissionCount(1, 1, 2), 0.1) == [MissionAck(254, 190, int(code), 0)]
    assert vehicle.state is State.RECEIVING


def test_ardupilot_lets_the_same_uploader_restart():
    vehicle = Vehicle(ARDUPILOT)
    items = plan(3)
    vehicle.receive(GCS, MissionCount(1, 1, 3), 0.0)
    vehicle.receive(GCS, MissionItemInt(1, 1, items[0]), 0.0)
    assert vehicle.receive(GCS, MissionCount(1, 1, 2), 0.1) == [MissionRequest(255, 190, 0, 0)]
    assert vehicle.history[-1].ending is Ending.CANCELLED


def test_px4_repeats_its_first_request_for_a_repeated_count_but_refuses_one_mid_upload():
    vehicle = Vehicle(PX4)
    items = plan(3)
    vehicle.receive(GCS, MissionCount(1, 1, 3), 0.0)
    assert vehicle.receive(GCS, MissionCount(1, 1, 3), 0.05) == [MissionRequestInt(255, 190, 0, 0)]
    vehicle.receive(GCS, MissionItemInt(1, 1, items[0]), 0.1)
    assert of(vehicle.receive(GCS, MissionCount(1, 1, 3), 0.2), MissionAck) == [
        MissionAck(255, 190, int(MissionResult.ERROR), 0)]
    assert vehicle.state is State.RECEIVING


def test_px4_re_acks_a_duplicate_last_item_and_ardupilot_answers_error():
    px4, ardupilot = Vehicle(PX4), Vehicle(ARDUPILOT)
    items = plan(3)
    ack = of(upload(px4, items), MissionAck)[-1]
    upload(ardupilot, items)
    error = MissionAck(255, 190, int(MissionResult.ERROR), 0)
    assert px4.receive(GCS, MissionItemInt(1, 1, items[-1]), 1.0) == [ack]
    assert ardupilot.receive(GCS, MissionItemInt(1, 1, items[-1]), 1.0) == [error]
    # an item of no upload at all is an error on both
    for vehicle in (px4, ardupilot):
        assert vehicle.receive(GCS, MissionItemInt(1, 1, items[0]), 1.0) == [error]


@pytest.mark.parametrize("behaviour, code", [(ARDUPILOT, MissionResult.UNSUPPORTED), (PX4, MissionResult.INVALID)],
                         ids=["ardupilot", "px4"])
def test_an_unknown_plan_type(behaviour, code):
    assert Vehicle(behaviour).receive(GCS, MissionCount(1, 1, 2, 7), 0.0) == [MissionAck(255, 190, int(code), 7)]


def test_px4_honours_a_cancel_and_ardupilot_does_not():
    for behaviour, expected in ((PX4, State.IDLE), (ARDUPILOT, State.RECEIVING)):
        vehicle = Vehicle(behaviour)
        vehicle.receive(GCS, MissionCount(1, 1, 3), 0.0)
        vehicle.receive(GCS, MissionAck(1, 1, int(MissionResult.OPERATION_CANCELLED), 0), 0.1)
        assert vehicle.state is expected, behaviour.name


def test_items_from_someone_else_are_refused_by_ardupilot_and_ignored_by_px4():
    items = plan(2)
    ardupilot, px4 = Vehicle(ARDUPILOT), Vehicle(PX4)
    for vehicle in (ardupilot, px4):
        vehicle.receive(GCS, MissionCount(1, 1, 2), 0.0)
    assert ardupilot.receive(OTHER, MissionItemInt(1, 1, items[0]), 0.1) == [
        MissionAck(254, 190, int(MissionResult.DENIED), 0)]
    assert of(px4.receive(OTHER, MissionItemInt(1, 1, items[0]), 0.1), MissionAck) == []
    assert ardupilot.state is px4.state is State.RECEIVING


# --- atomic vs not --------------------------------------------------------------------------------------

def test_a_failed_upload_leaves_px4_unchanged_and_ardupilot_half_written():
    old, new = plan(4, alt=50.0), plan(4, alt=20.0)
    new[2] = replace(new[2], x=91 * 10**7)  # latitude out of range
    for behaviour in (PX4, ARDUPILOT):
        vehicle = Vehicle(behaviour, home=HOME)
        upload(vehicle, old)
        before = vehicle.stored()
        sent = upload(vehicle, new)
        assert of(sent, MissionAck)[-1].type == MissionResult.INVALID_PARAM5_X
        if behaviour is PX4:
            assert vehicle.stored() == before
        else:
            assert vehicle.stored()[1:] == kept(ARDUPILOT, (new[1], old[2], old[3]))
        assert vehicle.history[-1].ending is Ending.REJECTED


def test_ardupilot_fence_is_atomic():
    vehicle = Vehicle(ARDUPILOT)
    old = plan(3, MissionType.FENCE)
    upload(vehicle, old, mission_type=1)
    vehicle.receive(GCS, MissionCount(1, 1, 3, 1), 1.0)
    vehicle.receive(GCS, MissionItemInt(1, 1, replace(old[0], x=old[0].x + 1)), 1.0)
    assert vehicle.stored(MissionType.FENCE) == kept(ARDUPILOT, old)


# --- validation -----------------------------------------------------------------------------------------

def _bad(field: str):
    item = wp(1, current=0)
    return {
        "lat": replace(item, x=900_000_001),
        "lon": replace(item, y=-1_800_000_001),
        "nan-alt": replace(item, z=math.nan),
        "command": replace(item, command=9999),
        "frame": replace(item, frame=1),  # MAV_FRAME_LOCAL_NED
    }[field]


@BOTH
@pytest.mark.parametrize("field, code", [
    ("lat", MissionResult.INVALID_PARAM5_X), ("lon", MissionResult.INVALID_PARAM6_Y),
    ("nan-alt", MissionResult.INVALID_PARAM7), ("command", MissionResult.UNSUPPORTED),
    ("frame", MissionResult.UNSUPPORTED_FRAME),
])
def test_invalid_items_get_the_autopilots_nack(behaviour, field, code):
    vehicle = Vehicle(behaviour)
    sent = upload(vehicle, [wp(0), _bad(field), wp(2, current=0)])
    assert of(sent, MissionAck) == [MissionAck(255, 190, int(code), 0)]
    assert vehicle.state is State.IDLE


@BOTH
@pytest.mark.parametrize("mission_type", [MissionType.MISSION, MissionType.FENCE, MissionType.RALLY])
def test_more_items_than_capacity_is_no_space(behaviour, mission_type):
    vehicle = Vehicle(behaviour)
    capacity = behaviour.capacity[mission_type]
    sent = vehicle.receive(GCS, MissionCount(1, 1, capacity + 1, mission_type), 0.0)
    assert of(sent, MissionAck) == [MissionAck(255, 190, int(MissionResult.NO_SPACE), mission_type)]
    assert of(sent, StatusText)[0].text == f"Only {capacity} items are supported"
    assert of(vehicle.receive(GCS, MissionCount(1, 1, capacity, mission_type), 0.0), request_type(behaviour))


def test_px4_specific_frame_rules():
    terrain = wp(0, frame=Frame.GLOBAL_TERRAIN_ALT_INT)
    rtl_global = MissionItem(seq=0, frame=6, command=20, current=1)
    rtl_mission = MissionItem(seq=0, frame=2, command=20, current=1)
    waypoint_mission_frame = MissionItem(seq=0, frame=2, command=16, current=1)
    for item, px4_code in ((terrain, MissionResult.UNSUPPORTED_FRAME), (rtl_global, MissionResult.UNSUPPORTED),
                           (rtl_mission, MissionResult.ACCEPTED),
                           (waypoint_mission_frame, MissionResult.UNSUPPORTED)):
        assert of(upload(Vehicle(PX4), [item]), MissionAck)[0].type == px4_code, item
        assert of(upload(Vehicle(ARDUPILOT), [item]), MissionAck)[0].type == MissionResult.ACCEPTED, item


@pytest.mark.parametrize("behaviour, code", [(ARDUPILOT, MissionResult.UNSUPPORTED), (PX4, MissionResult.ERROR)],
                         ids=["ardupilot", "px4"])
def test_a_fence_command_in_a_mission_upload(behaviour, code):
    fence_vertex = MissionItem(seq=0, frame=6, command=5001, current=1, param1=4.0, x=473977418, y=85455939)
    assert of(upload(Vehicle(behaviour), [fence_vertex]), MissionAck)[0].type == code


@pytest.mark.parametrize("behaviour, vertices, code", [
    (PX4, 2.0, MissionResult.ERROR), (PX4, 3.0, MissionResult.ACCEPTED), (PX4, 300.0, MissionResult.ACCEPTED),
    (ARDUPILOT, 2.0, MissionResult.ACCEPTED), (ARDUPILOT, 300.0, MissionResult.INVALID_PARAM1),
    (ARDUPILOT, math.nan, MissionResult.INVALID_PARAM1),
], ids=lambda v: getattr(v, "name", str(v)))
def test_fence_polygon_vertex_counts(behaviour, vertices, code):
    vertex = MissionItem(seq=0, frame=5, command=5001, param1=vertices, x=473977418, y=85455939, mission_type=1)
    assert of(upload(Vehicle(behaviour), [vertex], mission_type=1), MissionAck)[0].type == code


# --- download ---------------------------------------------------------------------------------------------

def test_px4_download_is_a_session_with_the_plan_id_in_the_count():
    vehicle = Vehicle(PX4)
    items = plan(3)
    ack = of(upload(vehicle, items), MissionAck)[-1]
    assert vehicle.receive(GCS, MissionRequestList(1, 1), 1.0) == [MissionCount(255, 190, 3, 0, ack.opaque_id)]
    assert vehicle.state is State.SENDING
    got = [vehicle.receive(GCS, MissionRequestInt(1, 1, s), 1.0)[0] for s in (0, 1, 1, 2)]
    assert [m.item for m in got] == [items[0], items[1], items[1], items[2]]
    assert vehicle.receive(GCS, MissionAck(1, 1, 0), 1.1) == []
    assert vehicle.state is State.IDLE and vehicle.history[-1].operation is Operation.DOWNLOAD
    assert vehicle.history[-1].ending is Ending.ACCEPTED
    # outside a session PX4 ignores item requests
    assert vehicle.receive(GCS, MissionRequestInt(1, 1, 0), 2.0) == []


def test_px4_download_sessions_exclude_others_until_every_item_went_out():
    vehicle = Vehicle(PX4)
    upload(vehicle, plan(2))
    vehicle.receive(GCS, MissionRequestList(1, 1), 1.0)
    vehicle.receive(GCS, MissionRequestInt(1, 1, 0), 1.0)
    assert of(vehicle.receive(OTHER, MissionRequestList(1, 1), 1.1), MissionCount) == []
    vehicle.receive(GCS, MissionRequestInt(1, 1, 1), 1.2)  # the last item; its ack never comes
    assert vehicle.receive(OTHER, MissionRequestList(1, 1), 1.3) == [MissionCount(254, 190, 2, 0, vehicle.plan_id())]
    assert vehicle.history[-1].ending is Ending.ACCEPTED


def test_px4_download_aborts_on_a_skipped_request_and_times_out():
    vehicle = Vehicle(PX4)
    upload(vehicle, plan(3))
    vehicle.receive(GCS, MissionRequestList(1, 1), 1.0)
    assert of(vehicle.receive(GCS, MissionRequestInt(1, 1, 2), 1.0), MissionAck)[0].type == MissionResult.ERROR
    assert vehicle.state is State.IDLE
    vehicle.receive(GCS, MissionRequestList(1, 1), 2.0)
    assert vehicle.next_deadline() == pytest.approx(2.0 + PX4.transfer_timeout_s)
    vehicle.on_timeout(2.0 + PX4.transfer_timeout_s)
    assert vehicle.state is State.IDLE and vehicle.history[-1].ending is Ending.TIMED_OUT



def test_a_download_restarted_after_px4_aborts_on_a_late_duplicate_request_completes():
    """PX4 serves seq k or k - 1 only (mavlink_mission.cpp, handle_mission_request_both): a late
    copy of the request for seq 0 once seq 1 went out aborts the download with ERROR; the ground
    side (gateway.protocol.Download) restarts it from MISSION_REQUEST_LIST, which PX4 answers
    from seq 0 again (handle_mission_request_list), and reads the whole plan."""
    from gateway.protocol import Download, Step

    vehicle, items = Vehicle(PX4), plan(3)
    upload(vehicle, items)
    down = Download(MissionType.MISSION, vehicle=Address(1, 1), own=GCS)
    to_vehicle, now = down.start(0.0), 1.0
    while to_vehicle:
        message = to_vehicle.pop(0)
        replies = vehicle.receive(GCS, message, now)
        if isinstance(message, MissionRequestInt) and message.seq == 1 and down.retries == 0:
            replies += vehicle.receive(GCS, MissionRequestInt(1, 1, 0), now)   # the link's late duplicate
        for reply in replies:
            to_vehicle += down.receive(Address(1, 1), reply, now)
    assert down.outcome.result.ok and down.outcome.items == kept(PX4, items)
    assert down.retries == 1 and down.outcome.step is Step.REQUEST_ITEMS
    assert [h.ending for h in vehicle.history[-2:]] == [Ending.REJECTED, Ending.ACCEPTED]

def test_ardupilot_serves_any_item_and_answers_a_legacy_request_with_a_float_item():
    vehicle = Vehicle(ARDUPILOT, home=HOME)
    items = plan(3)
    upload(vehicle, items)
    assert vehicle.receive(GCS, MissionRequestList(1, 1), 1.0) == [MissionCount(255, 190, 3, 0, 0)]
    assert vehicle.state is State.IDLE
    assert vehicle.receive(GCS, MissionRequestInt(1, 1, 2), 1.0) == [MissionItemInt(255, 190, kept(ARDUPILOT, items)[2])]
    assert vehicle.receive(GCS, MissionRequest(1, 1, 0), 1.0) == [
        MissionItemFloat(255, 190, replace(home_item(HOME), current=1))]
    sent = vehicle.receive(GCS, MissionRequestInt(1, 1, 3), 1.0)
    assert sent == [MissionCount(255, 190, 3, 0, 0), MissionAck(255, 190, int(MissionResult.ERROR), 0)]


def test_an_empty_ardupilot_mission_still_holds_home():
    vehicle = Vehicle(ARDUPILOT, home=HOME)
    assert vehicle.stored() == (home_item(HOME),)
    assert vehicle.receive(GCS, MissionRequestList(1, 1), 0.0)[0].count == 1
    assert (vehicle.mission_current().total, vehicle.mission_current().mission_state) == (0, 1)


@pytest.mark.parametrize("behaviour, expected", [(ARDUPILOT, [MissionAck(255, 190, int(MissionResult.DENIED), 0)]),
                                                 (PX4, [])], ids=["ardupilot", "px4"])
def test_download_during_an_upload(behaviour, expected):
    vehicle = Vehicle(behaviour)
    vehicle.receive(GCS, MissionCount(1, 1, 2), 0.0)
    assert of(vehicle.receive(OTHER, MissionRequestList(1, 1), 0.1), MissionAck) == [
        replace(m, target_system=254) for m in expected]


# --- clear, set current ---------------------------------------------------------------------------------

@BOTH
def test_clear_all_types(behaviour):
    vehicle = Vehicle(behaviour)
    upload(vehicle, plan(2))
    upload(vehicle, plan(3, 1), mission_type=1)
    assert vehicle.receive(GCS, MissionClearAll(1, 1, 1), 1.0) == [MissionAck(255, 190, 0, 1)]
    assert vehicle.stored(MissionType.FENCE) == () and vehicle.stored(MissionType.MISSION)
    assert vehicle.receive(GCS, MissionClearAll(1, 1, 0), 1.0) == [MissionAck(255, 190, 0, 0)]
    assert vehicle.stored() == ()                                # an ArduPilot's home goes with the rest
    assert vehicle.plan_id() == 0


def test_clear_of_every_type_at_once_is_px4s_only():
    # ArduPilot's GCS_MAVLINK::handle_mission_clear_all has no protocol for MAV_MISSION_TYPE_ALL: it acks
    # MAV_MISSION_UNSUPPORTED and keeps every plan (seen on ArduCopter V4.7.0-dev SITL); PX4 clears the three
    for behaviour, ack, left in ((ARDUPILOT, int(MissionResult.UNSUPPORTED), (3, 3)), (PX4, 0, (0, 0))):
        vehicle = Vehicle(behaviour)
        upload(vehicle, plan(3))
        upload(vehicle, plan(3, 1), mission_type=1)
        assert vehicle.receive(GCS, MissionClearAll(1, 1, 255), 1.0) == [MissionAck(255, 190, ack, 255)]
        assert (len(vehicle.stored()), len(vehicle.stored(MissionType.FENCE))) == left, behaviour.name


@pytest.mark.parametrize("behaviour, expected", [(ARDUPILOT, [MissionAck(255, 190, int(MissionResult.ERROR), 0)]),
                                                 (PX4, [])], ids=["ardupilot", "px4"])
def test_clear_during_an_upload(behaviour, expected):
    vehicle = Vehicle(behaviour)
    vehicle.receive(GCS, MissionCount(1, 1, 2), 0.0)
    assert of(vehicle.receive(GCS, MissionClearAll(1, 1, 0), 0.1), MissionAck) == expected


@BOTH
def test_set_current(behaviour):
    vehicle = Vehicle(behaviour)
    upload(vehicle, plan(4))
    sent = vehicle.receive(GCS, MissionSetCurrent(1, 1, 2), 1.0)
    assert of(sent, MissionCurrent)[0].seq == 2 and vehicle.current_seq == 2
    assert [i.current for i in vehicle.stored()] == [0, 0, 1, 0]
    refused = vehicle.receive(GCS, MissionSetCurrent(1, 1, 9), 1.0)
    assert refused == ([StatusText(2, behaviour.set_current_refused_text)] if behaviour is PX4 else [])
    assert vehicle.current_seq == 2
    vehicle.receive(GCS, MissionCount(1, 1, 2), 2.0)
    assert not vehicle.set_current(1) and vehicle.current_seq == 2  # busy receiving


# --- on-board faults --------------------------------------------------------------------------------------

def test_scripted_nack_on_item_k_once():
    vehicle = Vehicle(PX4, faults=FaultScript(nack_item=(2, MissionResult.INVALID_PARAM4)))
    first = upload(vehicle, plan(4))
    assert of(first, MissionAck) == [MissionAck(255, 190, int(MissionResult.INVALID_PARAM4), 0)]
    assert of(first, MissionRequestInt)[-1].seq == 2
    assert of(upload(vehicle, plan(4)), MissionAck)[-1].type == MissionResult.ACCEPTED


def test_scripted_nack_every_time():
    vehicle = Vehicle(PX4, faults=FaultScript(nack_item=(0, MissionResult.DENIED), nack_count=None))
    for _ in range(3):
        assert of(upload(vehicle, plan(2)), MissionAck)[0].type == MissionResult.DENIED


@pytest.mark.parametrize("empty", [False, True])
def test_crash_after_item_k_goes_silent_then_comes_back(empty):
    faults = FaultScript(crash_after_item=1, crash_for_s=3.0, come_back_empty=empty)
    vehicle = Vehicle(PX4, faults=faults)
    old = plan(1, alt=50.0)  # one item: the crash waits for item 1 of a later upload
    upload(vehicle, old)
    sent = upload(vehicle, plan(3), now=10.0)
    assert [m.seq for m in of(sent, MissionRequestInt)] == [0, 1]  # nothing after item 1 arrived
    assert not vehicle.alive and vehicle.state is State.CRASHED
    assert vehicle.receive(GCS, MissionRequestList(1, 1), 11.0) == []
    assert vehicle.next_deadline() == pytest.approx(13.0)
    vehicle.on_timeout(13.0)
    assert vehicle.alive and vehicle.state is State.IDLE
    assert vehicle.stored() == (() if empty else tuple(old))
    assert of(upload(vehicle, plan(3), now=14.0), MissionAck)[-1].type == MissionResult.ACCEPTED


def test_crash_for_good():
    vehicle = Vehicle(PX4, faults=FaultScript(crash_after_item=0))
    upload(vehicle, plan(2))
    assert vehicle.state is State.CRASHED and vehicle.next_deadline() is None


# --- plan ids, addressing, tables ---------------------------------------------------------------------------

def test_plan_id_is_the_chained_crc32_of_the_items():
    items = tuple(plan(2))
    crc = 0
    for i in items:
        crc = zlib.crc32(struct.pack("<BHB4fiif", i.frame, i.command, i.autocontinue, *i.params, i.x, i.y, i.z),
                         crc)
    assert plan_id(items) == crc and plan_id(()) == 0


_ITEM = st.builds(
    MissionItem, seq=st.just(0), frame=st.sampled_from([0, 2, 3, 5, 6]), command=st.integers(0, 65535),
    autocontinue=st.integers(0, 1), param1=st.floats(-1e6, 1e6, width=32), x=st.integers(-2**31, 2**31 - 1),
    y=st.integers(-2**31, 2**31 - 1), z=st.floats(-1e4, 1e4, width=32))


@given(_ITEM, st.sampled_from(["frame", "command", "param1", "x", "y", "z"]), st.integers(1, 2**16 - 1))
def test_plan_id_changes_with_any_single_field(item, name, delta):
    """CRC32 detects every error burst of up to 32 bits, so changing one field always changes the id."""
    value = getattr(item, name)
    if name == "frame":
        changed = (value + 1) % 256
    elif name == "command":
        changed = (value + delta) % 65536
    elif name in ("x", "y"):
        changed = value + delta if value + delta < 2**31 else value - delta
    else:
        changed = float(struct.unpack("<f", struct.pack("<f", value + 1.0))[0])
        if changed == value:
            return
    assert plan_id((replace(item, **{name: changed}),)) != plan_id((item,))


def test_addressing_accepts_own_ids_broadcast_and_the_mission_planner_component():
    vehicle = Vehicle(PX4, system_id=7, component_id=1)
    assert vehicle.addressed_to_me(7, 1) and vehicle.addressed_to_me(0, 0) and vehicle.addressed_to_me(7, 190)
    assert not vehicle.addressed_to_me(8, 1) and not vehicle.addressed_to_me(7, 2)


def test_moves_table_names_only_real_states_and_messages():
    for (state, message_type), handler in MOVES.items():
        assert isinstance(state, State) and callable(handler)
        assert message_type.__module__ == "gateway.messages"
    assert (State.CRASHED, MissionCount) not in MOVES


def test_behaviour_lookup_and_validation():
    assert behaviour_for("ArduPilot") is ARDUPILOT and behaviour_for("px4") is PX4
    with pytest.raises(SimInputError, match="flavour: 'inav'"):
        behaviour_for("inav")
    with pytest.raises(SimInputError, match="rerequest_s: 0"):
        replace(PX4, rerequest_s=0)
    with pytest.raises(SimInputError, match=r"capacity\[MISSION\]: 70000"):
        replace(PX4, capacity={**PX4.capacity, MissionType.MISSION: 70000})


# --- any message sequence ------------------------------------------------------------------------------------

_SOURCES = st.sampled_from([GCS, OTHER])
_TYPES = st.sampled_from([0, 1, 2])
_ANY_ITEM = st.builds(
    lambda seq, mission_type, command, frame, x, z: MissionItem(
        seq=seq, frame=frame, command=command, x=x, y=85455939, z=z, mission_type=mission_type,
        param1=4.0, current=int(seq == 0)),
    st.integers(0, 6), _TYPES, st.sampled_from([16, 20, 5001, 5100, 9999]), st.sampled_from([0, 2, 5, 6, 11]),
    st.sampled_from([473977418, 950_000_000]), st.sampled_from([10.0, math.nan]))
_MESSAGES = st.one_of(
    st.builds(lambda n, t: MissionCount(1, 1, n, t), st.integers(0, 6), st.sampled_from([0, 1, 2, 7])),
    st.builds(lambda item: MissionItemInt(1, 1, item), _ANY_ITEM),
    st.builds(lambda item: MissionItemFloat(1, 1, item), _ANY_ITEM),
    st.builds(lambda t: MissionRequestList(1, 1, t), _TYPES),
    st.builds(lambda s, t: MissionRequestInt(1, 1, s, t), st.integers(0, 7), _TYPES),
    st.builds(lambda s, t: MissionRequest(1, 1, s, t), st.integers(0, 7), _TYPES),
    st.builds(lambda r, t: MissionAck(1, 1, r, t), st.sampled_from([0, 1, 13, 15]), _TYPES),
    st.builds(lambda t: MissionClearAll(1, 1, t), st.sampled_from([0, 1, 2, 255])),
    st.builds(lambda s: MissionSetCurrent(1, 1, s), st.integers(0, 7)),
)
#: An upload in order, cut short after ``k`` items (the rest may follow in later steps, or never).
_UPLOAD_BURST = st.builds(
    lambda n, t, k: [MissionCount(1, 1, n, t), *(MissionItemInt(1, 1, i) for i in plan(n, t)[:k])],
    st.integers(1, 4), _TYPES, st.integers(0, 4))
_STEPS = st.lists(st.tuples(st.one_of(_MESSAGES.map(lambda m: [m]), _UPLOAD_BURST), _SOURCES,
                            st.floats(0.0, 3.0)), max_size=30)


def _shape(items):
    """A plan without its current flags (set-current changes those without an upload)."""
    return tuple(replace(i, current=0) for i in items)


@BOTH
@given(steps=_STEPS)
def test_any_message_sequence_keeps_the_vehicle_consistent(behaviour, steps):
    vehicle = Vehicle(behaviour, home=HOME)
    now = 0.0
    for burst, source, pause in steps:
        now += pause
        before = {t: _shape(vehicle.stored(t)) for t in MissionType if t != MissionType.ALL}
        sent = vehicle.on_timeout(now)
        for message in burst:
            sent += vehicle.receive(source, message, now)
        for out in sent:
            target = getattr(out, "target_system", None)
            assert target in (None, GCS.system, OTHER.system), out
        for mission_type, items in ((t, vehicle.stored(t)) for t in before):
            assert [i.seq for i in items] == list(range(len(items)))
            assert all(i.mission_type == mission_type for i in items)
            assert len(items) <= behaviour.capacity[mission_type] + behaviour.home_is_item0
            if behaviour.home_is_item0 and mission_type == MissionType.MISSION and items:   # a clear takes home too
                assert _shape(items[:1]) == (home_item(HOME),)
            if mission_type in behaviour.atomic_types and _shape(items) != before[mission_type]:
                # an atomic plan changes only with an ACCEPTED ack of its type (or of a clear-all)
                assert any(isinstance(m, MissionAck) and m.type == 0 and m.mission_type in (mission_type, 255)
                           for m in sent), (burst, sent)
        assert (vehicle.state is State.IDLE) == (vehicle.next_deadline() is None)
    # whatever happened, once the timers have run out a clean download reads back what is stored
    now += behaviour.transfer_timeout_s + 1
    vehicle.on_timeout(now)
    reader = Address(200, 190)
    for mission_type in (MissionType.MISSION, MissionType.FENCE, MissionType.RALLY):
        count = of(vehicle.receive(reader, MissionRequestList(1, 1, mission_type), now), MissionCount)[0]
        got = [vehicle.receive(reader, MissionRequestInt(1, 1, s, mission_type), now)[0].item
               for s in range(count.count)]
        vehicle.receive(reader, MissionAck(1, 1, 0, mission_type), now)
        assert tuple(got) == vehicle.stored(mission_type) and count.opaque_id == vehicle.plan_id(mission_type)
