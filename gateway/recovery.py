"""Delivering one plan so that a failed upload never silently leaves a vehicle with half of it.

:func:`deliver` is a sans-IO script (a generator of machines, like the fleet's) around
one :class:`~gateway.protocol.Upload`. It knows three things real autopilots do:

* **Non-atomic uploads.** ArduPilot writes a mission as it arrives:
  ``MissionItemProtocol::handle_mission_count`` truncates the stored mission to the new
  count (``MissionItemProtocol_Waypoints::truncate`` → ``AP_Mission::truncate``) before
  it asks for item 0, and ``handle_mission_item`` stores each accepted item at once
  (``replace_item``/``append_item`` → ``AP_Mission::replace_cmd``/``add_cmd`` →
  ``write_cmd_to_storage``); a rejected item ends the upload with nothing rolled back.
  Rally points go the same way (``MissionItemProtocol_Rally`` → ``AP_Rally``); only the
  fence is written whole, in ``MissionItemProtocol_Fence::complete``. PX4 writes an
  upload to the inactive dataman slot and swaps it in on the last item
  (``MavlinkMissionManager::handle_mission_count``: "use inactive storage for
  transmission"; ``update_active_mission``), so a failed upload leaves the previous
  plan. On a non-atomic plan :func:`deliver` reads the vehicle's plan first and, when
  the upload fails after the vehicle took the count, uploads it back (or clears the
  plan when there was none), unless :attr:`Recovery.keep_partial` asks to keep what is
  there.
* **Restarts.** A vehicle that goes silent mid-upload (a timeout), or that answers as
  if it had never heard of the upload (a generic ``MAV_MISSION_ERROR`` while items
  flow: ArduPilot's ``GCS_Common`` answers an item arriving outside an upload with
  ``MAV_MISSION_ERROR``), gets the whole upload again once a HEARTBEAT sent after the
  failure arrives, at most :attr:`Recovery.restarts` times.
* **Refusals for now.** ArduPilot refuses uploads with ``NO_SPACE`` for its first seconds
  after boot (seen on a real ArduCopter SITL; the project's MAVLink reference notes). A
  mission really too large gets ``NO_SPACE`` with the room it has ("Only N items are
  supported", ``handle_mission_count``), so a ``NO_SPACE`` naming no room, or room for
  0 items, is taken for a boot refusal. A vehicle busy with another transfer answers the
  count ``DENIED``
  (ArduPilot) or ``MAV_MISSION_ERROR`` (PX4) until it ends — ArduPilot's own upload
  timeout is 8 s (``MissionItemProtocol::upload_timeout_ms``). Such a refusal of the
  count is asked again once per HEARTBEAT for up to :attr:`Recovery.refusal_s`, as is
  the read before the upload, which a receiving ArduPilot answers ``DENIED``. A
  ``NO_SPACE`` naming a room above 0 is a mission too large, and final at once.

The :class:`Delivery` it returns says which plan the vehicle holds (:class:`Holding`).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import Any, Callable, Generator

from gateway.errors import GatewayInputError
from gateway.options import UPLOAD_RESTARTS
from gateway.protocol import Clear, Download, Outcome, Result, Step, Upload
from gateway.verify import compare
from gateway.waits import WaitHeartbeat
from missions.items import Flavour, MissionItem, MissionType

#: Plan types each flavour replaces only when the upload completed (see the module docstring).
ATOMIC_UPLOADS = {
    Flavour.PX4: frozenset({MissionType.MISSION, MissionType.FENCE, MissionType.RALLY}),
    Flavour.ARDUPILOT: frozenset({MissionType.FENCE}),
    Flavour.GENERIC: frozenset(),  # unknown firmware: assume the worst
}

#: Upload endings that mean the vehicle vanished or forgot the upload (a restart).
_LOST = frozenset({Result.TIMEOUT, Result.ERROR})
#: Refusals of MISSION_COUNT that last only a while (booting, busy with another transfer).
_FOR_NOW = frozenset({Result.NO_SPACE, Result.DENIED, Result.ERROR})


class Holding(enum.Enum):
    """Which plan a vehicle holds after :func:`deliver`."""

    NEW = "new"            # the plan just uploaded
    PREVIOUS = "previous"  # the plan it held before (untouched, or restored)
    NONE = "none"          # no plan (it had none, or it was cleared after a failed upload)
    PARTIAL = "partial"    # a mix: the items accepted before the upload failed
    UNKNOWN = "unknown"    # every item went out but the final ack never came; only a read-back can tell


@dataclass(frozen=True, slots=True)
class Recovery:
    """What :func:`deliver` does when an upload fails.

    ``keep_partial``: leave a non-atomic vehicle with what it accepted instead of restoring
    the previous plan. ``restarts``: whole uploads again after the vehicle restarted.
    ``comeback_s``: how long to wait for its HEARTBEAT after it went silent. ``refusal_s``:
    how long to keep asking a vehicle that refuses the count while it boots or is busy.
    """

    keep_partial: bool = False
    restarts: int = UPLOAD_RESTARTS
    comeback_s: float = 30.0
    refusal_s: float = 30.0

    def __post_init__(self) -> None:
        if not isinstance(self.keep_partial, bool):
            raise GatewayInputError(f"recovery keep_partial: {self.keep_partial!r} is not true or false")
        if isinstance(self.restarts, bool) or not isinstance(self.restarts, int) or self.restarts < 0:
            raise GatewayInputError(f"recovery restarts: {self.restarts!r} is not a non-negative integer")
        for name in ("comeback_s", "refusal_s"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not value >= 0:
                raise GatewayInputError(f"recovery {name}: {value!r} is not a non-negative number of seconds")


@dataclass
class Delivery:
    """How one plan's delivery ended: the last upload's outcome and the plan the vehicle holds."""

    mission_type: MissionType
    outcome: Outcome
    holds: Holding
    retries: int = 0
    restarts: int = 0
    notes: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return self.outcome.result.ok

    @property
    def message(self) -> str:
        """The upload's failure followed by what the vehicle holds now and how it came to."""
        holds = _HOLDS_TEXT[self.holds].format(kind=_KINDS[self.mission_type])
        return "; ".join([self.outcome.message, *self.notes, holds])


_KINDS = {MissionType.MISSION: "mission", MissionType.FENCE: "fence", MissionType.RALLY: "rally points"}
_HOLDS_TEXT = {
    Holding.NEW: "the vehicle holds the new {kind}",
    Holding.PREVIOUS: "the vehicle holds its previous {kind}",
    Holding.NONE: "the vehicle holds no {kind}",
    Holding.PARTIAL: "the vehicle now holds a PARTIAL {kind}",
    Holding.UNKNOWN: "only a read-back can tell whether the vehicle holds the new {kind}",
}


def atomic(flavour: Flavour, mission_type: MissionType) -> bool:
    """Whether a ``flavour`` vehicle keeps its previous plan of this type when an upload fails."""
    return MissionType(mission_type) in ATOMIC_UPLOADS[flavour]


def is_empty(items: tuple[MissionItem, ...], flavour: Flavour, mission_type: MissionType) -> bool:
    """Whether a plan read from a vehicle holds nothing (ArduPilot's mission keeps home as item 0)."""
    home = 1 if flavour.home_is_item0 and mission_type == MissionType.MISSION else 0
    return len(items) <= home


Script = Generator[Any, Any, Delivery]


def deliver(items: tuple[MissionItem, ...], mission_type: MissionType, *, flavour: Flavour,
            recovery: Recovery = Recovery(), **common: Any) -> Script:
    """Upload one plan, with the recovery of the module docstring; returns a :class:`Delivery`.

    ``common`` are the machines' keyword arguments (``vehicle``, ``own``, ``timing``, ``rtt``,
    ``drone``). Yields :class:`Download`, :class:`Upload`, :class:`Clear` and
    :class:`WaitHeartbeat` machines and is sent each one back when it has finished.
    """
    mission_type = MissionType(mission_type)
    run = _Run(common["vehicle"][0], recovery)
    restarts = 0
    restorable = not atomic(flavour, mission_type) and not recovery.keep_partial
    previous: tuple[MissionItem, ...] | None = None
    if restorable:
        before = yield from run.patiently(lambda: Download(mission_type, **common), _busy)
        if before.outcome.result.ok:
            previous = before.outcome.items
        else:
            run.notes.append(f"its {_KINDS[mission_type]} could not be read before the upload "
                             f"({before.outcome.message})")

    def upload(plan: tuple[MissionItem, ...]) -> Upload:
        return Upload(plan, mission_type, reacks_last=flavour is not Flavour.ARDUPILOT, **common)

    def ending(holds: Holding) -> Delivery:
        return Delivery(mission_type, outcome, holds, run.retries, restarts, run.notes)

    touched = False       # whether a failed attempt may have changed the vehicle's plan
    while True:
        up = yield from run.patiently(lambda: upload(items), _refused_for_now)
        outcome, result = up.outcome, up.outcome.result
        if result.ok:
            return ending(Holding.NEW)
        if result is Result.NO_FINAL_ACK:
            return ending(Holding.UNKNOWN)
        touched = touched or not _refused_count(up)
        if _refused_count(up) or result not in _LOST or restarts >= recovery.restarts:
            break
        wait = yield WaitHeartbeat(run.system, recovery.comeback_s, fresh=True, optional=True)
        if not wait.outcome.result.ok:
            run.notes.append(f"it sent no HEARTBEAT for {recovery.comeback_s:g} s after the upload failed")
            return ending(Holding.PREVIOUS if atomic(flavour, mission_type) else Holding.PARTIAL)
        restarts += 1
        run.notes.append(f"the upload was started again after the vehicle came back ({restarts} of "
                         f"{recovery.restarts})")
    if atomic(flavour, mission_type) or not touched:
        return ending(Holding.NONE if previous is not None and is_empty(previous, flavour, mission_type)
                      else Holding.PREVIOUS)
    if recovery.keep_partial:
        run.notes.append("kept as asked")
        return ending(Holding.PARTIAL)
    if previous is None:
        return ending(Holding.PARTIAL)
    kind = _KINDS[mission_type]
    if is_empty(previous, flavour, mission_type):
        undo = yield from run.patiently(lambda: Clear(mission_type, **common), _busy)
        holds, what = Holding.NONE, f"cleared the {kind} (it had none before)"
    else:
        undo = yield from run.patiently(lambda: upload(previous), _refused_for_now)
        holds, what = Holding.PREVIOUS, f"restored the previous {kind} ({len(previous)} items)"
    done = undo.outcome
    if done.result is Result.NO_FINAL_ACK:   # ArduPilot lost the final ack: read it back to be sure
        check = yield from run.patiently(lambda: Download(mission_type, **common), _busy)
        if check.outcome.result.ok and compare(previous, check.outcome.items, flavour=flavour) is None:
            done = check.outcome
    if done.result.ok:
        run.notes.append(what)
        return ending(holds)
    run.notes.append(f"restoring the previous {kind} failed: {done.message}")
    return ending(Holding.PARTIAL)


class _Run:
    """One delivery's running tally (retries, notes) and its patience with a refusing vehicle."""

    def __init__(self, system: int, recovery: Recovery) -> None:
        self.system, self.recovery = system, recovery
        self.retries = 0
        self.notes: list[str] = []
        self._refused_since: float | None = None

    def patiently(self, make: Callable[[], Any], refused: Callable[[Any], bool]) -> Generator[Any, Any, Any]:
        """Run ``make()``'s machine; while ``refused`` says the vehicle refuses for now, wait for its
        next HEARTBEAT and run a new one — up to ``refusal_s`` after the first refusal of this
        delivery. Returns the last machine."""
        limit, refusals = self.recovery.refusal_s, 0
        while True:
            machine = yield make()
            self.retries += machine.outcome.retries
            if not refused(machine):
                if refusals:
                    self.notes.append(f"asked again {refusals} {'time' if refusals == 1 else 'times'} "
                                      f"while the vehicle refused (booting or busy)")
                return machine
            refusals += 1
            wait = yield WaitHeartbeat(self.system, limit, fresh=True, optional=True)
            self._refused_since = wait.started_at if self._refused_since is None else self._refused_since
            if not (wait.outcome.result.ok and wait.heard_at - self._refused_since < limit):
                self.notes.append(f"asked again for {limit:g} s")
                return machine


def _busy(machine: Download | Clear) -> bool:
    """A read or clear refused because the vehicle is receiving an upload (ArduPilot: ``DENIED``;
    ``MissionItemProtocol::handle_mission_clear_all`` answers ``MAV_MISSION_ERROR`` while receiving)."""
    busy = (Result.DENIED, Result.ERROR) if isinstance(machine, Clear) else (Result.DENIED,)
    return machine.outcome.result in busy


def _refused_for_now(up: Upload) -> bool:
    """The count refused by a vehicle that is booting or busy (not a mission too large for it)."""
    result = up.outcome.result
    return _refused_count(up) and result in _FOR_NOW and (result is not Result.NO_SPACE or not up.room)


def _refused_count(up: Upload) -> bool:
    """Whether the vehicle refused the MISSION_COUNT itself (then it changed nothing)."""
    return up.outcome.step is Step.SEND_COUNT and up.outcome.result is not Result.TIMEOUT \
        and up.progress[0] == 0
