"""The loop that drives sans-IO machines over :class:`~gateway.link.Link` s.

:func:`drive` runs any number of :class:`Job` s — one drone's sequence of
machines (heartbeat wait, uploads, downloads) written as a generator — over any
number of links at once, in one thread: it reads every ready link, hands each
message to the jobs of the sending system, fires timeouts and sleeps in
``select`` until the next deadline. One job's failure ends only that job.
:func:`run`, :func:`transfer` and :func:`wait_vehicle` are blocking
conveniences for one job on one link.
"""

from __future__ import annotations

import select
import time
from dataclasses import replace
from typing import Any, Callable, Generator, Sequence

from gateway.errors import DroneNotFound, GatewayError, LinkError, TransferFailed
from gateway.link import Link
from gateway.messages import Address, Message
from gateway.protocol import Machine, Outcome, Result
from gateway.waits import DISCOVERY_TIMEOUT_S, Linger, VehicleInfo, WaitHeartbeat

#: How long :func:`vehicles_on` listens at most: a little more than the 1 Hz HEARTBEAT period.
SHARED_LINK_LISTEN_S = 1.5


#: A job's script: yields machines, is sent each finished machine back, returns the job's value.
Script = Generator[Machine, Machine, Any]


class Job:
    """One drone's work on one link: a script of machines, run by :func:`drive`.

    A script raising a :class:`GatewayError` (e.g. ``TransferFailed``) ends the job
    with ``.error``; a :class:`WaitHeartbeat` timing out ends it with ``DroneNotFound``
    (unless the wait is optional).
    """

    def __init__(self, link: Link, system: int | None, script: Script,
                 on_change: Callable[["Job"], None] | None = None) -> None:
        self.link, self.system, self._script, self.on_change = link, system, script, on_change
        self.machine: Machine | None = None
        self.value: Any = None
        self.error: GatewayError | None = None
        self.done = False
        self.started_at: float | None = None
        self.finished_at: float | None = None
        self.machine_started_at: float | None = None     # when the current machine started

    def begin(self, now: float) -> None:
        self.started_at = now
        self._advance(now, None)

    def feed(self, source: Address, msg: Message, now: float) -> None:
        if self.machine is not None:
            self._after(now, self.machine.receive(source, msg, now))

    def expire(self, now: float) -> None:
        if self.machine is not None:
            deadline = self.machine.next_deadline()
            if deadline is not None and now >= deadline:
                self._after(now, self.machine.on_timeout(now))

    def fail(self, error: GatewayError, now: float) -> None:
        self._script.close()
        self.started_at = now if self.started_at is None else self.started_at
        self._end(now, error=error)

    def interrupt(self, now: float, stop: Callable[[Machine], Sequence[Message]]) -> None:
        """Stop the current machine with ``stop`` (what it returns is sent) and go on from there, as when it
        ends by itself: the script may undo what it had begun."""
        self._after(now, stop(self.machine))

    def deadline(self) -> float | None:
        return self.machine.next_deadline() if self.machine is not None else None

    def _after(self, now: float, out: Sequence[Message]) -> None:
        self.link.send(out)
        if self.machine.done:
            self._advance(now, self.machine)
        elif self.on_change:
            self.on_change(self)

    def _advance(self, now: float, finished: Machine | None) -> None:
        while True:
            if isinstance(finished, WaitHeartbeat):
                if not finished.outcome.result.ok and not finished.optional:
                    self._script.close()
                    return self._end(now, error=DroneNotFound(finished.outcome.message))
                if finished.info is not None:
                    self.system = finished.info.address.system
            if isinstance(finished, Linger):
                machine = finished.then
            else:
                try:
                    machine = self._script.send(finished) if finished is not None else next(self._script)
                except StopIteration as stop:
                    return self._end(now, value=stop.value)
                except GatewayError as exc:
                    return self._end(now, error=exc)
                machine = Linger.between(finished, machine)
            self.machine, self.machine_started_at = machine, now
            self.link.send(machine.start(now))
            if not machine.done:
                if self.on_change:
                    self.on_change(self)
                return
            finished = machine

    def _end(self, now: float, value: Any = None, error: GatewayError | None = None) -> None:
        hint = self.link.heard.signing_hint(self.system) if isinstance(error, TransferFailed) \
            and error.result is Result.TIMEOUT else ""
        if hint:
            error = TransferFailed(error.drone, error.result, f"{error}; {hint}")
        self.machine, self.value, self.error, self.done, self.finished_at = None, value, error, True, now
        if self.on_change:
            self.on_change(self)


def drive(jobs: Sequence[Job], *, clock: Callable[[], float] = time.monotonic, speedup: float = 1.0) -> None:
    """Run every job to its end, concurrently, over all their links, in this thread. ``speedup``: how many
    seconds of ``clock`` pass per second of wall time (a clock that runs as a sped-up simulation's
    vehicles do, ``sitl_stubs`` ``--speedup``), which the waits between deadlines are divided by."""
    links = {id(job.link): job.link for job in jobs}
    groups = [(link, [job for job in jobs if job.link is link]) for link in links.values()]
    now = clock()
    for link, group in groups:
        link.heartbeat(now)
        _discard_stale(link, group, now)
    for job in jobs:
        if not job.done and job.started_at is None:          # a job driven on after an interrupt goes on
            job.begin(now)
    ready = set(links)
    # Each job's next deadline, worked out once a turn after its timers ran: nothing changes it while the
    # loop sleeps, so the next turn reads it instead of asking every job again.
    deadlines = {job: job.deadline() for job in jobs}
    while True:
        now = clock()
        live = []
        for link, group in groups:
            active = [job for job in group if not job.done]
            if active:
                # A reply that arrived while this thread was late (CPU load) is read before a due
                # timer fires, so no job re-sends a request its reply has already answered.
                due = any((deadline := deadlines[job]) is not None and now >= deadline for job in active)
                now = _pump(link, active, now, clock, readable=due or id(link) in ready)
                live.append((link, active))
        if not live:
            return
        for _, active in live:
            for job in active:
                deadline = job.deadline()
                if deadline is not None and now >= deadline:
                    job.expire(now)
                    deadline = job.deadline()
                deadlines[job] = deadline
        ready = _wait(live, deadlines, clock, speedup)


def _discard_stale(link: Link, jobs: Sequence[Job], now: float) -> None:
    """Drop what arrived before these jobs began (late replies to earlier transfers);
    the link still learns the vehicles' heartbeats from it."""
    try:
        link.receive()
    except LinkError as exc:
        for job in jobs:
            if job.link is link:
                job.fail(exc, now)


def _pump(link: Link, jobs: list[Job], now: float, clock: Callable[[], float], *, readable: bool) -> float:
    """Heartbeat if due; if the link is readable, hand each message to the jobs of its sender, dated when it
    had been read (``clock`` read after the reads), never before: a datagram may arrive after the turn read
    its clock, and a link's tap (:mod:`gateway.tlog`) stamps each as it reads it, so a message dated with
    the turn's time could be dated before its arrival by however long this thread was kept from the CPU
    in between. Returns the time the turn goes on with."""
    try:
        link.heartbeat(now)
        received = link.receive() if readable else []
    except LinkError as exc:
        for job in jobs:
            job.fail(exc, now)
        return now
    if not received:
        return now
    now = max(now, clock())
    by_system: dict[int | None, list[Job]] = {}
    for job in jobs:
        by_system.setdefault(job.system, []).append(job)
    anyone = by_system.get(None, [])
    for source, msg in received:
        for job in by_system.get(source.system, anyone) if not anyone else [*by_system.get(source.system, []),
                                                                              *anyone]:
            if not job.done:
                job.feed(source, msg, now)
    return now


def _wait(live: list[tuple[Link, list[Job]]], deadlines: dict[Job, float | None],
          clock: Callable[[], float], speedup: float = 1.0) -> set[int]:
    """Sleep until a link is readable or the next of the jobs' ``deadlines`` (on a clock ``speedup`` times
    faster than the wall's); returns the readable links' ids."""
    wake: list[float] = []
    fds: dict[int, int] = {}
    for link, jobs in live:
        pending = [deadlines[job] for job in jobs if not job.done]
        if pending:
            fds[link.fileno()] = id(link)
            wake.append(link.next_heartbeat)
            wake += [d for d in pending if d is not None]
    if not fds:
        return set()
    readable, _, _ = select.select(list(fds), [], [], max(0.0, min(wake) - clock()) / speedup)
    return {fds[fd] for fd in readable}


def run(link: Link, script: Script, system: int | None = None, *,
        clock: Callable[[], float] = time.monotonic) -> Any:
    """Run one job on one link to its end; returns its value or raises its error."""
    job = Job(link, system, script)
    drive([job], clock=clock)
    if job.error is not None:
        raise job.error
    return job.value


def wait_vehicle(link: Link, system: int | None = None, timeout: float = DISCOVERY_TIMEOUT_S) -> VehicleInfo:
    """The first vehicle (of ``system``, if given) whose HEARTBEAT arrives on ``link``."""
    def script():
        wait = yield WaitHeartbeat(system, timeout, heard=link.heard, where=link.url)
        return wait.info
    return run(link, script(), system)


def vehicles_on(link: Link, first: VehicleInfo, timeout: float = SHARED_LINK_LISTEN_S) -> dict[int, VehicleInfo]:
    """Every vehicle heard on ``link`` by the time ``first`` sends its next HEARTBEAT.

    Vehicles send a HEARTBEAT about once a second, so by ``first``'s next one every other vehicle
    sharing the link has been heard too; ``timeout`` bounds the wait for one that beats slower.
    """
    def script():
        yield WaitHeartbeat(first.address.system, timeout, heard=link.heard, where=link.url, fresh=True,
                            optional=True)
    run(link, script(), None)
    return dict(link.heard.vehicles)


def transfer(link: Link, machine: Machine) -> Outcome:
    """Run one machine on a link and return its outcome (never raises for a vehicle outcome).

    A timeout with a vehicle that signs while the link does not says so.
    """
    def script():
        yield machine
    system = getattr(getattr(machine, "vehicle", None), "system", None)
    run(link, script(), system)
    outcome = machine.outcome
    hint = link.heard.signing_hint(system) if outcome.result is Result.TIMEOUT else ""
    return replace(outcome, message=f"{outcome.message}; {hint}") if hint else outcome
