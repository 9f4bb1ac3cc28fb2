"""sitl_stubs.clock.VehicleClock: sped up, paced as ArduPilot's SITL paces its time (a process held off the
CPU loses the time, its vehicles do not jump ahead), on a fake clock, across threads, and on a real peer
in a process stopped with SIGSTOP, its vehicle's own ``time_boot_ms`` read over UDP."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from types import SimpleNamespace

import pytest

from _flying import Ground
from gateway.dialect import mavlink
from gateway.messages import CommandLong, GlobalPositionInt, Heartbeat
from sitl_stubs.clock import CATCH_UP_S, VehicleClock
from sitl_stubs.errors import SimInputError
from sitl_stubs.peer import Peer

ROOT = Path(__file__).resolve().parent.parent


def test_reads_closer_than_the_catch_up_count_speedup_times_the_time_between_them():
    base = [100.0]
    clock = VehicleClock(20.0, lambda: base[0], catch_up_s=0.02)
    start = clock()
    for _ in range(50):
        base[0] += 0.01
        clock()
    assert clock() - start == pytest.approx(50 * 0.01 * 20.0)


def test_a_read_after_a_stall_counts_only_the_catch_up_and_the_clock_goes_on_from_there():
    base = [100.0]
    clock = VehicleClock(20.0, lambda: base[0], catch_up_s=0.02)
    start = clock()
    base[0] += 1.5                                                   # held off the CPU for 1.5 s
    assert clock() - start == pytest.approx(0.02 * 20.0)
    base[0] += 0.005
    assert clock() - start == pytest.approx((0.02 + 0.005) * 20.0)
    base[0] -= 1.0                                                   # a base that stepped back: no time, never back
    assert clock() - start == pytest.approx((0.02 + 0.005) * 20.0)


def test_without_a_catch_up_it_is_the_plain_product():
    base = [5.0]
    clock = VehicleClock(10.0, lambda: base[0], catch_up_s=None)
    start = clock()
    base[0] += 3.0
    assert clock() - start == pytest.approx(30.0)


def test_it_never_goes_back_when_threads_share_it():
    clock = VehicleClock(50.0)
    seen: list[list[float]] = [[] for _ in range(4)]

    def read(out):
        for _ in range(2000):
            out.append(clock())

    threads = [threading.Thread(target=read, args=(out,)) for out in seen]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert all(a <= b for out in seen for a, b in zip(out, out[1:]))


def test_while_a_thread_drives_it_another_reader_sees_at_most_the_catch_up_past_the_drivers_last_read():
    base = [100.0]
    clock = VehicleClock(20.0, lambda: base[0], catch_up_s=0.02)
    driven, go_on, done = threading.Event(), threading.Event(), threading.Event()
    read: list[float] = []

    def drive():
        with clock.driving():
            read.append(clock())
            driven.set()
            go_on.wait(5)
            base[0] += 0.01
            read.append(clock())                                   # the driver's read moves it on
        done.set()

    threading.Thread(target=drive).start()
    driven.wait(5)
    base[0] += 0.005
    assert clock() == pytest.approx(read[0] + 0.005 * 20.0)        # seen past the driver's read, not moved on
    base[0] += 1.5                                                 # the driver held off the CPU for 1.5 s
    assert clock() == clock() == pytest.approx(read[0] + 0.02 * 20.0)
    go_on.set()
    done.wait(5)
    assert read[1] == pytest.approx(read[0] + 0.02 * 20.0)         # its read after the stall: the catch-up only
    base[0] += 0.01                                                # no driver: every read moves it on again
    assert clock() == pytest.approx(read[1] + 0.01 * 20.0) and clock() == pytest.approx(read[1] + 0.01 * 20.0)


def test_a_ground_thread_sees_the_vehicles_time_stop_while_their_pump_is_held_off():
    """A peer's pump drives its clock: held off (here: by the lock its turn takes) for 0.5 s of wall time,
    10 s of its vehicles' time at 20x, it does not make their time run on for a ground station reading
    the same clock in another thread, which sees it move by at most the catch-up."""
    with Peer("ardupilot", speedup=20.0) as peer:
        time.sleep(0.1)
        with peer._lock:                                           # the pump's next turn waits for it
            held = until = peer.now()
            end = time.monotonic() + 0.5
            while time.monotonic() < end:                            # a ground station's turns, every 5 ms
                until = peer.now()
                time.sleep(0.005)
            assert until - held <= (CATCH_UP_S + 0.01) * 20.0        # and the pump's last sleep
        time.sleep(0.1)
        assert peer.now() - held > 0.05 * 20.0                      # it runs on with its pump


def test_a_peer_shares_the_clock_it_is_given_and_refuses_one_of_another_speedup():
    base = [100.0]
    clock = VehicleClock(20.0, lambda: base[0], catch_up_s=None)
    peer = Peer("ardupilot", clock=clock, speedup=20.0)
    base[0] += 1.0                                     # 20 s of the shared clock; a clock of its own would differ
    assert peer.now() == clock() == pytest.approx(100.0 + 20.0)
    with pytest.raises(SimInputError, match="clock: runs 20 times as fast, not the speedup 10"):
        Peer("ardupilot", clock=clock, speedup=10.0)


PEER = """
import sys, time
from sitl_stubs.peer import Peer
with Peer("ardupilot", speedup=20.0) as peer:
    print(peer.port, flush=True)
    time.sleep(60)
"""


@pytest.mark.skipif(not hasattr(signal, "SIGSTOP"), reason="needs SIGSTOP")
def test_a_peer_process_stopped_for_half_a_second_finds_its_vehicle_at_most_the_catch_up_ahead():
    """At 20x a 0.5 s stop is 10 s of the vehicle's time unpaced: its positions (5 Hz of its clock) would
    jump 10 s; paced, the gap is one interval and the catch-up at most."""
    peer = subprocess.Popen([sys.executable, "-c", PEER], stdout=subprocess.PIPE, text=True, cwd=ROOT,
                            env={**os.environ, "PYTHONPATH": str(ROOT)})
    ground = None
    try:
        port = int(peer.stdout.readline())
        ground = Ground(SimpleNamespace(port=port))
        ground.send(Heartbeat(6, 8))
        ground.send(CommandLong(1, 1, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0,
                                mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, 200_000))
        times: list[int] = []

        def listen(wall_s: float) -> None:
            until = time.monotonic() + wall_s
            while time.monotonic() < until:
                times.extend(m.time_boot_ms for _, m in ground.receive() if isinstance(m, GlobalPositionInt))

        listen(1.0)
        before = len(times)
        assert before > 20, times                                   # streaming: 5 Hz × 20
        os.kill(peer.pid, signal.SIGSTOP)
        time.sleep(0.5)
        os.kill(peer.pid, signal.SIGCONT)
        listen(1.0)
        gaps = [b - a for a, b in zip(times, times[1:])]
        assert max(gaps) <= 200 + 1000 * CATCH_UP_S * 20.0 + 50, gaps
        assert len(times) - before > 20                              # and it streams on at its speed
    finally:
        if ground is not None:
            ground.sock.close()
        peer.kill()
        peer.wait()
        peer.stdout.close()
