"""gateway.telemetry: what it asks for and how (one interval request at a time, re-sent, re-asked when a
stream stops), the samples it makes, and over loopback UDP the rates a simulated vehicle then sends."""

from __future__ import annotations

import time

import pytest

from gateway.dialect import mavlink
from gateway.driver import Job, drive
from gateway.link import Link
from gateway.messages import (Address, CommandAck, CommandLong, GlobalPositionInt, Heartbeat, MissionItemReached,
                              SysStatus)
from gateway.telemetry import (ASK_SENDS, REASK_S, STALL_MIN_S, Battery, Mode, Position, Reached, Telemetry)
from missions.items import Home
from sitl_stubs.peer import Peer

VEHICLE = Address(7, 1)
INTERVAL = mavlink.MAV_CMD_SET_MESSAGE_INTERVAL
POSITION, CURRENT = mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, mavlink.MAVLINK_MSG_ID_MISSION_CURRENT
LANDED, STATUS = mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, mavlink.MAVLINK_MSG_ID_SYS_STATUS


def ack(result=mavlink.MAV_RESULT_ACCEPTED) -> CommandAck:
    return CommandAck(INTERVAL, result, target_system=255, target_component=190)


def asked(messages) -> list[tuple[int, float]]:
    return [(int(m.param1), m.param2) for m in messages if isinstance(m, CommandLong) and m.command == INTERVAL]


def test_every_stream_is_asked_one_at_a_time_at_its_rate():
    telemetry = Telemetry(VEHICLE, rate_hz=5.0)
    seen = asked(telemetry.start(0.0))
    for k in range(3):
        out, sample = telemetry.receive(VEHICLE, ack(), 0.01 * (k + 1))
        assert sample is None
        seen += asked(out)
    assert seen == [(POSITION, 200_000.0), (CURRENT, 200_000.0), (LANDED, 1e6), (STATUS, 1e6)]
    assert asked(telemetry.receive(VEHICLE, ack(), 0.05)[0]) == []


def test_an_unanswered_request_is_sent_again_then_given_up_and_a_refusal_is_kept():
    telemetry = Telemetry(VEHICLE, reply_s=0.5)
    first = telemetry.start(0.0)
    sends, now = [first[0]], 0.0
    while len(sends) < ASK_SENDS:
        now = telemetry.next_deadline()
        sends += telemetry.on_timeout(now)
    assert [m.confirmation for m in sends] == list(range(ASK_SENDS))
    now = telemetry.next_deadline()
    assert asked(telemetry.on_timeout(now)) == [(CURRENT, 200_000.0)]       # the next stream
    assert telemetry.refused == ["GLOBAL_POSITION_INT interval: no answer"]
    out, _ = telemetry.receive(VEHICLE, ack(mavlink.MAV_RESULT_DENIED), now + 0.1)
    assert telemetry.refused[-1] == "MISSION_CURRENT interval: denied" and asked(out) == [(LANDED, 1e6)]


def test_a_stream_that_stops_is_asked_for_again():
    telemetry = Telemetry(VEHICLE, rate_hz=5.0)
    telemetry.start(0.0)
    for k in range(4):
        telemetry.receive(VEHICLE, ack(), 0.01 * (k + 1))
    position = GlobalPositionInt(1000, 100_000_000, 200_000_000, relative_alt=30_000)
    telemetry.receive(VEHICLE, position, 0.2)
    now = telemetry.next_deadline()
    assert now == pytest.approx(0.0 + STALL_MIN_S)                           # the streams that never came
    out = telemetry.on_timeout(now)
    assert asked(out)[0][0] == CURRENT
    for _ in range(3):
        out = telemetry.receive(VEHICLE, ack(), now)[0]
    # position came at 0.2: asked again only after STALL_MIN_S of silence, then every REASK_S
    assert telemetry._check_at[POSITION] == pytest.approx(0.2 + STALL_MIN_S)
    telemetry.on_timeout(0.2 + STALL_MIN_S)
    assert telemetry._check_at[POSITION] == pytest.approx(0.2 + STALL_MIN_S + REASK_S)


def test_messages_become_samples_stamped_on_arrival():
    telemetry = Telemetry(VEHICLE)
    _, position = telemetry.receive(VEHICLE, GlobalPositionInt(4321, 218_800_000, -1_022_900_000, 1_900_000, 100_500,
                                                              300, -400, 50), 3.5)
    assert position == Position(3.5, 21.88, -102.29, 100.5, 3.0, -4.0, 0.5, 4321)
    assert position.ground_speed == pytest.approx(5.0)
    assert telemetry.receive(VEHICLE, GlobalPositionInt(10, 0, 0), 3.6)[1] is None       # no fix yet
    assert telemetry.receive(VEHICLE, MissionItemReached(4), 4.0)[1] == Reached(4.0, 4)
    heartbeat = Heartbeat(2, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, mavlink.MAV_MODE_FLAG_SAFETY_ARMED, 21)
    assert telemetry.receive(VEHICLE, heartbeat, 4.1)[1] == Mode(4.1, 21, True)
    assert telemetry.receive(VEHICLE, SysStatus(11_800, 1250, 64), 4.2)[1] == Battery(4.2, 64, 11.8, 12.5)
    assert telemetry.receive(VEHICLE, SysStatus(), 4.3)[1] == Battery(4.3, None, None, None)
    assert telemetry.receive(Address(8, 1), MissionItemReached(5), 4.4)[1] is None     # another vehicle
    assert telemetry.last_heard == 4.3


@pytest.mark.parametrize("flavour", ["ardupilot", "px4"])
def test_a_simulated_vehicle_sends_what_was_asked_at_the_rate_asked(flavour):
    """Over loopback UDP, as its firmware: nothing of it before the requests (ArduPilot), then 5 Hz positions."""
    with Peer(flavour, system_id=VEHICLE.system, speedup=10.0, home=Home(21.88, -102.29, 1880.0)) as peer, \
            Link(peer.url) as link:
        telemetry = Telemetry(VEHICLE, rate_hz=5.0)
        samples: list = []

        class Listen:
            outcome = None
            done = False

            def start(self, now):
                self.until = now + 3.0
                return telemetry.start(now)

            def receive(self, source, msg, now):
                out, sample = telemetry.receive(source, msg, now)
                if sample is not None:
                    samples.append(sample)
                return out

            def next_deadline(self):
                return min(self.until, telemetry.next_deadline())

            def on_timeout(self, now):
                if now >= self.until:
                    self.done = True
                    self.outcome = True
                return telemetry.on_timeout(now)

        def script():
            yield Listen()
        started = time.monotonic()
        drive([Job(link, VEHICLE.system, script())])
        wall = time.monotonic() - started
    positions = [s.boot_ms for s in samples if isinstance(s, Position)]
    vehicle_s = (positions[-1] - positions[0]) / 1000
    assert telemetry.refused == []
    assert vehicle_s == pytest.approx(wall * peer.speedup, rel=0.35)
    assert len(positions) - 1 == pytest.approx(5.0 * vehicle_s, abs=2)      # 5 Hz of the vehicle's clock
    assert any(isinstance(s, Battery) and s.remaining_pct == 100 for s in samples)
