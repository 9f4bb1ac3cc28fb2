"""Sans-IO: one machine run with another beside it on the same vehicle, the second going on after the first.

A drone's job runs one machine at a time (:class:`gateway.driver.Job`); the watch over a flight
(:class:`gateway.watch.Watch`) must begin before the start that arms it (:class:`gateway.start.StartMission`)
so that the takeoff is watched from its first instant. :class:`Beside` runs the ``main`` machine (the
start) with a ``companion`` (the watch) that gets every message and timeout too; it is done, with
``main``'s outcome, when ``main`` is, and :meth:`Beside.rest` is the companion going on alone.

A ``COMMAND_ACK`` names the command, not the message it was about (:mod:`gateway.asks`): were the two
asking for message intervals at once, each would take the other's ack. So the companion begins only
once ``main`` asks nothing of its own (its ``asking``; a machine without one asks nothing): the start
asks for its few messages at once, the watch for its streams then, long before the arming.
"""

from __future__ import annotations

from gateway.messages import Address, Message
from gateway.protocol import Machine

__all__ = ["Beside"]


class Beside:
    """``main`` with ``companion`` beside it (module docstring)."""

    def __init__(self, main: Machine, companion: Machine) -> None:
        self.main, self.companion = main, companion
        self.begun = False

    # --- what the job and the fleet read of the main machine ----------------------------------------

    @property
    def outcome(self):
        return self.main.outcome

    @property
    def done(self) -> bool:
        return self.main.done

    def __getattr__(self, name: str):
        """Everything else is ``main``'s (its phase, its ``moved``, ...)."""
        return getattr(self.main, name)

    def rest(self) -> Machine:
        """The companion going on alone once ``main`` is done."""
        return _Going(self.companion) if self.begun else self.companion

    # --- the machine interface ------------------------------------------------------------------------

    def start(self, now: float) -> list[Message]:
        return self.main.start(now) + self._begin(now)

    def next_deadline(self) -> float | None:
        if self.done:
            return None
        due = [self.main.next_deadline(), self.companion.next_deadline() if self.begun else None]
        return min((d for d in due if d is not None), default=None)

    def receive(self, source: Address, msg: Message, now: float) -> list[Message]:
        if self.done:
            return []
        out = self.main.receive(source, msg, now)
        if self.begun:
            out += self.companion.receive(source, msg, now)
        return out + self._begin(now)

    def on_timeout(self, now: float) -> list[Message]:
        if self.done:
            return []
        out = []
        for machine in (self.main, self.companion) if self.begun else (self.main,):
            deadline = machine.next_deadline()
            if deadline is not None and now >= deadline:
                out += machine.on_timeout(now)
        return out + self._begin(now)

    def _begin(self, now: float) -> list[Message]:
        if self.begun or self.main.done or getattr(self.main, "asking", False):
            return []
        self.begun = True
        return self.companion.start(now)


class _Going:
    """A machine already started, handed on as it is (its ``start`` sends nothing; no
    :class:`gateway.waits.Linger` before it: it has taken every message so far, none is stale to it)."""

    already_started = True

    def __init__(self, machine: Machine) -> None:
        self.machine = machine

    def __getattr__(self, name: str):
        return getattr(self.machine, name)

    def start(self, now: float) -> list[Message]:
        return []
