"""New departures for drones that have not left yet: what a re-plan tells the gateway, and the start that heeds them.

The ground posts a move on :class:`Departures` (a drone's new departure and the mission built for it, or its
cancellation: it stays on the ground) from anywhere in the driver's thread, e.g. a watch's transition callback.
A drone's start at its departure runs as a :class:`MovableStart`: while its :class:`~gateway.start.StartMission`
still waits for the departure (nothing armed, no ``MISSION_START`` sent) a posted move ends it at once, and
:func:`gateway.fleet.transfer_script` uploads the new mission (an ArduPilot's ``NAV_DELAY`` items hold the
new time, written for the vehicle's clock again), verifies it and starts that, or clears the mission of a
cancelled one. Once the start has begun to arm, a move stops it (:meth:`gateway.start.StartMission.stop`:
disarmed when it may be armed) and the drone stays on the ground, its mission cleared: a vehicle armed and
started is not started again at another time (an ArduCopter disarmed in AUTO keeps its mission running from
its first item, ``AP_Arming_Copter::disarm``'s ``mission.reset()``). A move posted once the start is over is
the watch's to carry out (:meth:`gateway.watch.Watch.stop`); :meth:`Departures.unheeded` says which were not.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from datetime import datetime
from typing import Callable

from gateway.messages import Address, Message
from gateway.start import StartMission, StartResult
from missions.items import Flavour, Mission

__all__ = ["Move", "Departures", "MovableStart"]


@dataclass(frozen=True)
class Move:
    """A drone's new departure (UTC) and its mission for it (a builder by flavour, as a target's); or, with
    ``departure`` None, the drone stays on the ground for ``reason``."""

    departure: datetime | None
    mission: Mission | Callable[[Flavour], Mission] | None = None
    reason: str = ""


class Departures:
    """The moves posted for drones not yet started (module docstring). Not thread-safe: the driver's thread."""

    def __init__(self) -> None:
        self._posted: dict[str, Move] = {}
        self.heeded: list[tuple[str, Move]] = []

    def move(self, drone: str, departure: datetime, mission) -> None:
        self._posted[drone] = Move(departure, mission)

    def cancel(self, drone: str, reason: str) -> None:
        self._posted[drone] = Move(None, reason=reason)

    def pending(self, drone: str) -> bool:
        return drone in self._posted

    def reason(self, drone: str) -> str:
        """Why the drone's posted move keeps it on the ground (a re-time after its start began: that)."""
        move = self._posted[drone]
        return move.reason if move.departure is None else "re-timed once its start had begun"

    def take(self, drone: str) -> Move:
        move = self._posted.pop(drone)
        self.heeded.append((drone, move))
        return move

    def unheeded(self) -> list[str]:
        """The drones whose moves were posted too late to be carried out."""
        return list(self._posted)


class MovableStart:
    """A :class:`~gateway.start.StartMission` that ends early, :attr:`moved`, when a move is posted for its
    drone: at once while it still waits for the departure, after stopping it once it has begun to arm
    (module docstring)."""

    def __init__(self, start: StartMission, departures: Departures, drone: str) -> None:
        self.start_mission, self.departures, self.drone = start, departures, drone
        self.moved: Move | None = None
        self._stopping = False

    @property
    def outcome(self):
        return self.start_mission.outcome

    @property
    def done(self) -> bool:
        return self.moved is not None or self.start_mission.done

    @property
    def phase(self) -> str:
        return self.start_mission.phase

    @property
    def step_shown(self) -> bool:
        return self.start_mission.step_shown

    @property
    def asking(self) -> bool:
        return self.start_mission.asking

    def _posted(self) -> bool:
        return self.departures.pending(self.drone) and not self.start_mission.done and not self._stopping

    def start(self, now: float) -> list[Message]:
        if self.departures.pending(self.drone):
            self.moved = self.departures.take(self.drone)
            return []
        return self.start_mission.start(now)

    def next_deadline(self) -> float | None:
        if self.done:
            return None
        return -math.inf if self._posted() else self.start_mission.next_deadline()

    def receive(self, source: Address, msg: Message, now: float) -> list[Message]:
        return [] if self.done else self._stopped(self.start_mission.receive(source, msg, now))

    def on_timeout(self, now: float) -> list[Message]:
        if self.done:
            return []
        if self._posted() and not self.start_mission.step_shown:
            self.moved = self.departures.take(self.drone)
            return []
        if self._posted():
            self._stopping = True
            return self._stopped(self.start_mission.stop(now, self.departures.reason(self.drone)))
        return self._stopped(self.start_mission.on_timeout(now))

    def _stopped(self, out: list[Message]) -> list[Message]:
        """Once a stopped start is over with the vehicle disarmed (or never armed), the move is heeded: it
        stays on the ground."""
        outcome = self.start_mission.outcome
        if self._stopping and self.moved is None and outcome is not None and outcome.result is StartResult.STOPPED \
                and outcome.disarmed is not False:
            self.moved = Move(None, reason=self.departures.reason(self.drone))
            self.departures.take(self.drone)
        return out
