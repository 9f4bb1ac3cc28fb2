"""Sans-IO queue of commands asked one at a time: what :mod:`gateway.telemetry` and :mod:`gateway.start`
ask a vehicle for (``MAV_CMD_SET_MESSAGE_INTERVAL``, ``MAV_CMD_REQUEST_MESSAGE``).

A ``COMMAND_ACK`` names the command, not the message it was about: two interval requests in flight
could not be told apart. So an :class:`Asks` sends one command at a time, each up to ``sends`` times
``reply_s`` apart (``confirmation`` counting up, the MAVLink command protocol), and the next once the
owner has its answer (:meth:`Asks.next`) or it has gone unanswered (:meth:`Asks.on_timeout`). It does
no I/O, reads no clock and judges no answer: its owner reads the acks.
"""

from __future__ import annotations

from dataclasses import replace

from gateway.messages import CommandLong, Message

__all__ = ["Asks"]


class Asks:
    """Commands asked one at a time (module docstring). Not thread-safe."""

    def __init__(self, *, reply_s: float, sends: int) -> None:
        self.reply_s, self.max_sends = reply_s, sends
        #: Commands still to ask, in order.
        self.queue: list[CommandLong] = []
        #: The command asked now (None: none).
        self.asking: CommandLong | None = None
        #: How many times it has been sent, and when last.
        self.sends, self.sent_at = 0, 0.0
        #: When it is due again (None: nothing awaited).
        self.deadline: float | None = None

    def next(self, now: float) -> list[Message]:
        """The current command is done with: ask the next one, if any."""
        self.asking, self.deadline = None, None
        if not self.queue:
            return []
        self.asking, self.sends = self.queue.pop(0), 0
        return self.send(now)

    def send(self, now: float) -> list[Message]:
        """Send the current command (again)."""
        self.sends += 1
        self.sent_at, self.deadline = now, now + self.reply_s
        return [replace(self.asking, confirmation=self.sends - 1)]

    def on_timeout(self, now: float) -> tuple[list[Message], CommandLong | None]:
        """When due: the current command again, or, sent ``sends`` times unanswered, the next one; returns
        what to send and the command given up (None: none)."""
        if self.deadline is None or now < self.deadline:
            return [], None
        if self.sends < self.max_sends:
            return self.send(now), None
        given_up = self.asking
        return self.next(now), given_up

    def waiting(self, param1: float) -> bool:
        """Whether a command about ``param1`` (its message id) is asked now or queued."""
        return any(c.param1 == param1 for c in (*self.queue, *((self.asking,) if self.asking is not None else ())))
