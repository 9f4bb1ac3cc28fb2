"""Fault scripts: the sans-IO pipe with a fake clock, then scripted faults on a real socket."""

from __future__ import annotations

import math
import time
from dataclasses import replace

import pytest
from hypothesis import given
from hypothesis import strategies as st

from gateway.dialect import mavlink
from gateway.messages import (CommandLong, Heartbeat, MissionAck, MissionCount, MissionItemInt, MissionRequest,
                              MissionRequestInt, MissionRequestList, MissionResult)
from missions.items import MissionItem
from sitl_stubs.behaviours import PX4
from sitl_stubs.errors import FaultScriptError
from sitl_stubs.faults import REORDER_HOLD_S, Direction, DropRule, Fate, FaultScript, LinkFaults
from sitl_stubs.peer import Peer
from sitl_stubs.vehicle import plan_id

NAMES = ("HEARTBEAT", "MISSION_ITEM_INT", "MISSION_REQUEST_INT", "MISSION_ACK")
LOSSY = frozenset({"MISSION_COUNT", "MISSION_REQUEST_INT", "MISSION_ITEM_INT"})


def run_pipe(script: FaultScript, n: int = 400, names=NAMES, spacing: float = 0.01):
    """Push n messages (payload = index) at a fixed spacing, drain the pipe; returns (log, delivered)."""
    pipe = script.pipe(Direction.OUTBOUND)
    delivered = []
    for i in range(n):
        now = i * spacing
        delivered += pipe.due(now)
        pipe.push(names[i % len(names)], i, now)
    while pipe.next_deadline() is not None:
        delivered += pipe.due(pipe.next_deadline())
    return pipe.log, delivered


# --- the pipe, sans IO ---------------------------------------------------------------------------------

def test_same_seed_same_run_and_another_seed_another_run():
    script = FaultScript(seed=11, outbound=LinkFaults(loss=0.3, duplicate=0.2, reorder_window=3, jitter_s=0.05))
    assert run_pipe(script) == run_pipe(script)
    other = FaultScript(seed=12, outbound=script.outbound)
    assert run_pipe(other) != run_pipe(script)


def test_the_fate_of_a_message_does_not_depend_on_other_message_types():
    script = FaultScript(seed=3, outbound=LinkFaults(loss=0.4))
    items_only, _ = run_pipe(script, n=100, names=("MISSION_ITEM_INT",))
    mixed, _ = run_pipe(script, n=400, names=NAMES)
    assert [e for e in mixed if e.name == "MISSION_ITEM_INT"] == items_only


def test_loss_and_duplication_rates_follow_the_script():
    n = 4000
    log, delivered = run_pipe(FaultScript(seed=5, outbound=LinkFaults(loss=0.25, duplicate=0.1)), n=n)
    lost = sum(e.fate is Fate.LOST for e in log)
    duplicated = sum(e.fate is Fate.DUPLICATED for e in log)
    assert abs(lost - 0.25 * n) < 5 * math.sqrt(n * 0.25 * 0.75)
    assert abs(duplicated - 0.75 * 0.1 * n) < 5 * math.sqrt(n * 0.075)
    assert len(delivered) == n - lost + duplicated


def test_duplicates_follow_their_original():
    _, delivered = run_pipe(FaultScript(outbound=LinkFaults(duplicate=1.0)), n=20)
    assert delivered == [i for i in range(20) for _ in range(2)]


def test_latency_delays_and_jitter_keeps_order_without_a_reorder_window():
    pipe = FaultScript(seed=1, outbound=LinkFaults(latency_s=0.2, jitter_s=0.5)).pipe(Direction.OUTBOUND)
    for i in range(50):
        pipe.push("MISSION_ITEM_INT", i, 0.001 * i)
    assert pipe.due(0.19) == []
    assert 0.2 <= pipe.next_deadline() <= 0.2 + 0.5  # the first message: latency plus at most the jitter
    delivered = pipe.due(10.0)
    assert delivered == list(range(50))


def test_reordering_stays_within_the_window():
    window = 4
    _, delivered = run_pipe(FaultScript(seed=2, outbound=LinkFaults(reorder_window=window)), n=200)
    assert sorted(delivered) == list(range(200)) and delivered != list(range(200))
    assert all(abs(pos - value) < window for pos, value in enumerate(delivered))


def test_a_partial_reorder_window_is_released_after_the_hold_time():
    pipe = FaultScript(outbound=LinkFaults(reorder_window=8)).pipe(Direction.OUTBOUND)
    pipe.push("MISSION_ACK", "only", 1.0)
    assert pipe.due(1.0) == [] and pipe.next_deadline() == pytest.approx(1.0 + REORDER_HOLD_S)
    assert pipe.due(1.0 + REORDER_HOLD_S) == ["only"]


def test_drop_rules_drop_the_chosen_messages_only():
    script = FaultScript(drops=(DropRule("MISSION_ACK", count=2), DropRule("HEARTBEAT", count=1, skip=3)))
    log, _ = run_pipe(script, n=40)
    acks = [e.fate for e in log if e.name == "MISSION_ACK"]
    beats = [e.fate for e in log if e.name == "HEARTBEAT"]
    assert acks[:3] == [Fate.DROPPED, Fate.DROPPED, Fate.PASSED] and Fate.DROPPED not in acks[2:]
    assert [i for i, f in enumerate(beats) if f is Fate.DROPPED] == [3]
    inbound_rule = FaultScript(drops=(DropRule("MISSION_ACK", Direction.INBOUND),))
    assert all(e.fate is Fate.PASSED for e in run_pipe(inbound_rule, n=40)[0])


def test_only_limits_random_faults_to_the_named_messages():
    log, _ = run_pipe(FaultScript(outbound=LinkFaults(loss=1.0), only=frozenset({"MISSION_ITEM_INT"})), n=40)
    assert {e.fate for e in log if e.name == "MISSION_ITEM_INT"} == {Fate.LOST}
    assert {e.fate for e in log if e.name != "MISSION_ITEM_INT"} == {Fate.PASSED}


@pytest.mark.parametrize("kwargs, message", [
    ({"inbound": LinkFaults(loss=1.5)}, r"inbound\.loss: 1\.5 is not a probability"),
    ({"outbound": LinkFaults(duplicate=-0.1)}, r"outbound\.duplicate: -0\.1"),
    ({"outbound": LinkFaults(reorder_window=-1)}, r"outbound\.reorder_window: -1"),
    ({"inbound": LinkFaults(latency_s=math.nan)}, r"inbound\.latency_s: nan"),
    ({"inbound": LinkFaults(jitter_s=-1.0)}, r"inbound\.jitter_s: -1\.0"),
    ({"drops": (DropRule("MISSION_ACK", count=0),)}, r"drops\[0\]\.count: 0"),
    ({"drops": (DropRule("mission_ack"),)}, r"drops\[0\]\.message: 'mission_ack'"),
    ({"nack_item": (1,)}, r"nack_item: \(1,\)"),
    ({"nack_item": (1, 0)}, r"nack_item\[1\]: 0"),
    ({"nack_count": 0}, r"nack_count: 0"),
    ({"crash_after_item": -2}, r"crash_after_item: -2"),
    ({"crash_for_s": math.inf}, r"crash_for_s: inf"),
    ({"seed": -1}, r"seed: -1"),
])
def test_bad_fault_scripts_name_the_field_and_value(kwargs, message):
    with pytest.raises(FaultScriptError, match=message):
        FaultScript(**kwargs)


_LINKS = st.builds(LinkFaults, loss=st.floats(0, 1), duplicate=st.floats(0, 1), reorder_window=st.integers(0, 5),
                   latency_s=st.floats(0, 0.5), jitter_s=st.floats(0, 0.5))


@given(link=_LINKS, seed=st.integers(0, 2**32), gaps=st.lists(st.floats(0, 0.2), max_size=60))
def test_a_pipe_delivers_each_message_at_most_twice_never_early_and_loses_only_what_it_logs(link, seed, gaps):
    pipe = FaultScript(seed=seed, outbound=link).pipe(Direction.OUTBOUND)
    pushed_at, delivered, now = {}, [], 0.0
    for i, gap in enumerate(gaps):
        now += gap
        delivered += [(p, now) for p in pipe.due(now)]
        pipe.push(NAMES[i % len(NAMES)], i, now)
        pushed_at[i] = now
    while (deadline := pipe.next_deadline()) is not None:
        delivered += [(p, deadline) for p in pipe.due(deadline)]
    copies = {i: sum(p == i for p, _ in delivered) for i in pushed_at}
    fates = {e.index * len(NAMES) + NAMES.index(e.name): e.fate for e in pipe.log}
    expected = {Fate.LOST: 0, Fate.DROPPED: 0, Fate.PASSED: 1, Fate.DUPLICATED: 2}
    assert all(copies[i] == expected[fates[i]] for i in pushed_at)
    assert all(at >= pushed_at[p] + link.latency_s - 1e-9 for p, at in delivered)


# --- on a real socket --------------------------------------------------------------------------------------

def items(n: int) -> list[MissionItem]:
    return [MissionItem(seq=i, frame=6, command=16, current=int(i == 0), x=473977418 + 1000 * i, y=85455939,
                        z=10.0 + i) for i in range(n)]


def reactive_upload(link, plan, *, count_retry_s: float = 1.3, deadline_s: float = 30.0) -> MissionAck:
    """Answer the vehicle's requests; re-send MISSION_COUNT only until the first request (so the
    vehicle's own re-request timer drives recovery and the run is repeatable)."""
    link.send(MissionCount(1, 1, len(plan)))
    started, deadline = False, time.monotonic() + deadline_s
    while time.monotonic() < deadline:
        reply = link.recv(MissionRequestInt, MissionAck, timeout=count_retry_s)
        if isinstance(reply, MissionAck):
            return reply
        if reply is None:
            if not started:
                link.send(MissionCount(1, 1, len(plan)))
            continue
        started = True
        link.send(MissionItemInt(1, 1, plan[reply.seq]))
    raise AssertionError("upload did not finish")


def lossy_run(sitl_peer, ground, seed: int):
    faults = FaultScript(seed=seed, inbound=LinkFaults(loss=0.25), outbound=LinkFaults(loss=0.25), only=LOSSY)
    # A re-request period far above any scheduling delay keeps the run's message sequence
    # independent of timing (and away from the client's own MISSION_COUNT retry).
    peer = sitl_peer(replace(PX4, rerequest_s=0.5), faults=faults)
    link = ground(peer)
    plan = items(6)
    ack = reactive_upload(link, plan)
    assert ack.type == MissionResult.ACCEPTED and peer.stored() == tuple(plan)
    logs = [[e for e in peer.fault_log(d) if e.name in LOSSY] for d in Direction]
    peer.stop()
    return logs


def test_a_seeded_lossy_upload_repeats_exactly_on_a_real_socket(sitl_peer, ground):
    first = lossy_run(sitl_peer, ground, seed=7)
    assert any(e.fate is Fate.LOST for log in first for e in log)
    assert lossy_run(sitl_peer, ground, seed=7) == first
    assert lossy_run(sitl_peer, ground, seed=8) != first


def test_dropping_the_first_two_acks_makes_px4_re_ack_the_repeated_last_item(sitl_peer, ground):
    peer = sitl_peer("px4", faults=FaultScript(drops=(DropRule("MISSION_ACK", count=2),)))
    link = ground(peer)
    plan = items(2)
    link.send(MissionCount(1, 1, 2))
    for seq in (0, 1):
        assert link.expect(MissionRequestInt).seq == seq
        link.send(MissionItemInt(1, 1, plan[seq]))
    tries = 1
    while (ack := link.recv(MissionAck, timeout=0.3)) is None:
        link.send(MissionItemInt(1, 1, plan[1]))  # our final item "was lost": send it again
        tries += 1
        assert tries < 10
    assert tries == 3 and ack.opaque_id == plan_id(tuple(plan))
    assert [e.fate for e in peer.fault_log(Direction.OUTBOUND) if e.name == "MISSION_ACK"] == [
        Fate.DROPPED, Fate.DROPPED, Fate.PASSED]


def test_scripted_nack_on_the_wire(sitl_peer, ground):
    peer = sitl_peer("ardupilot", faults=FaultScript(nack_item=(1, MissionResult.NO_SPACE)))
    link = ground(peer)
    link.send(MissionCount(1, 1, 3))
    plan = items(3)
    for seq in (0, 1):
        assert link.expect(MissionRequest).seq == seq  # ArduPilot asks with the legacy request
        link.send(MissionItemInt(1, 1, plan[seq]))
    assert link.expect(MissionAck).type == MissionResult.NO_SPACE
    assert peer.history()[-1].result == MissionResult.NO_SPACE


def test_crash_after_item_goes_silent_and_comes_back_empty(sitl_peer, ground):
    faults = FaultScript(crash_after_item=1, crash_for_s=0.6, come_back_empty=True)
    peer = sitl_peer("px4", faults=faults, heartbeat_period_s=0.05)
    link = ground(peer)
    link.send(Heartbeat(6, 8))
    link.expect(Heartbeat)
    plan = items(3)
    link.send(MissionCount(1, 1, 3))
    assert link.expect(MissionRequestInt).seq == 0
    link.send(MissionItemInt(1, 1, plan[0]))
    assert link.expect(MissionRequestInt).seq == 1
    link.send(MissionItemInt(1, 1, plan[1]))
    link.drain(0.1)  # what was in flight before the crash
    link.quiet(Heartbeat, MissionRequestInt, MissionAck, window=0.3)
    assert link.expect(Heartbeat, timeout=3.0)  # rebooted
    link.send(MissionRequestList(1, 1))
    assert link.expect(MissionCount).count == 0


def test_latency_and_duplication_on_the_wire(sitl_peer, ground):
    peer = sitl_peer("px4", faults=FaultScript(outbound=LinkFaults(latency_s=0.2, duplicate=1.0),
                                               only=frozenset({"MISSION_COUNT"})))
    link = ground(peer)
    sent_at = time.monotonic()
    link.send(MissionRequestList(1, 1))
    first = link.expect(MissionCount)
    assert time.monotonic() - sent_at >= 0.2
    assert link.expect(MissionCount, timeout=1.0) == first


def test_a_crashed_vehicle_sends_nothing_from_its_launch_and_does_not_keep_the_pump_awake(monkeypatch):
    """Its armed-on-the-ground auto-disarm falls due while it is crashed: nothing goes out for it
    (a crashed autopilot says nothing), and the pump does not spin on the timer it cannot serve."""
    clock = [100.0]
    peer = Peer("px4", clock=lambda: clock[0])               # not started: driven by hand on a fake clock
    sent = []
    monkeypatch.setattr(peer, "_send", lambda vehicle, messages, now: sent.extend(messages))
    peer.launch().command(CommandLong(1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1.0), clock[0])
    assert peer.launch().next_deadline() == 110.0
    peer.vehicle()._crash(clock[0])
    clock[0] = 111.0
    peer._next_beat = {system: math.inf for system in peer._next_beat}   # leave the heartbeats out
    peer._tick(clock[0])
    assert sent == [] and peer.launch().armed                     # its timer waits for it to come back
    assert peer._sleep_time() > 0.0
