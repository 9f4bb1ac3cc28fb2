"""Sans-IO: new holds at the waypoints ahead of a flying mission, written into the vehicle and read back.

A re-plan may give a flight already committed (arming, or in the air) new hovers at hover nodes still ahead
of it (:func:`planner.deconflict.replan.replan`, ``Action.HELD``). Each is the hold of the ``NAV_WAYPOINT`` at
that node (``param1``: :func:`missions.build.check_holds`); :func:`held_items` says which items change, and a
:class:`Rehover` changes them on the vehicle:

1. it knows where the mission is: the vehicle's ``MISSION_CURRENT`` (the last its watch heard, or the next
   one) must be before the first item to change, else it is **too late**;
2. it writes the items and reads them back, compared by meaning (:func:`gateway.verify.compare`); a final ack
   lost is the read-back's to decide, as in an upload. ArduPilot: the changed range alone
   (:class:`gateway.protocol.PartialWrite`: ``MISSION_WRITE_PARTIAL_LIST`` from the first to the last changed
   item, the vehicle's ``MISSION_REQUEST_INT`` for each answered, its ``MISSION_ACK``; read back item by item,
   :class:`gateway.protocol.ReadItems`). PX4: the whole mission again (:class:`gateway.protocol.Upload`, every
   item's ``current`` 0: :func:`px4_items`; read back by a download, :class:`gateway.protocol.Download`);
3. a ``MISSION_CURRENT`` heard after the write must still be before the first changed item: were one heard
   at or past it since step 1, that waypoint may have become current before its new hold was stored. On PX4
   every item reported current since step 1 must moreover be one whose restart changes nothing (below).

Why the current waypoint and those passed are refused (ArduPilot): ``MissionItemProtocol::
handle_mission_write_partial_list`` (libraries/GCS_MAVLink/MissionItemProtocol.cpp) takes any range within the
stored mission and ``MissionItemProtocol_Waypoints::replace_item`` stores each item as it comes
(``AP_Mission::replace_cmd``: "replacing the current active command will have no effect until the command is
restarted"); ``ModeAuto::do_nav_wp`` (ArduCopter/mode_auto.cpp) reads the hold, ``loiter_time_max = cmd.p1``,
once, when the waypoint becomes the current navigation command, and ``ModeAuto::set_next_wp`` reads only the
next waypoint's position. So a waypoint not yet current holds its new time; the current one and those passed
never do.

PX4 has no partial write (``MavlinkMissionManager::handle_message``, src/modules/mavlink/mavlink_mission.cpp,
has no case for ``MISSION_WRITE_PARTIAL_LIST``), but it takes a whole mission in flight and flies it on from
the item it was flying (PX4-Autopilot, ``mavlink_mission.cpp`` @002f10c, ``navigator/mission_base.cpp``
@b199c2c, ``navigator/mission.cpp`` of the same MissionBase era; docs/deconfliction.md has the details):

* ``handle_mission_count`` refuses an upload only while another transfer runs or when it has no room: nothing
  looks at the flight. The items go to the inactive dataman slot, and only the last one's arrival swaps the
  mission (``handle_mission_item_both``: ``update_active_mission``, when the plan's CRC changed);
* the mission's ``current_seq`` is the seq of the item uploaded with ``current`` 1, -1 when none is
  (``_transfer_current_seq``); ``MissionBase::updateMavlinkMission`` keeps its own index for -1 (clamped to
  the new count) and takes any other: an upload flagging item 0, as a ground station's usually does, sends a
  flying vehicle back to its takeoff. Hence every item goes with ``current`` 0;
* ``MissionBase::onMissionUpdate`` (the mission changed while active) invalidates the item cache and sets the
  current item again (``set_mission_items``), so the waypoints not yet current are read from the new mission
  when they become current and hold its times; but ``Mission::setActiveMissionItems`` ends with
  ``reset_mission_item_reached``: the current item is **restarted**, a hold it was in begins again (and a
  takeoff in the air is flown as a waypoint, ``Mission::handleTakeoff``). So every item that may have been
  current when the new mission arrived must be a waypoint that does not hold, or a speed change (issued again,
  the same);
* ``MISSION_CURRENT`` reports the index kept (``MavlinkMissionManager::send`` on the navigator's
  ``mission_result.seq_current``); between the swap and that report its stream may carry -1, sent as
  65535 (``send_mission_current``), which is no item: ignored.

Like the transfers it runs, the machine does no I/O and reads no clock; it takes every message of the vehicle
(its watch hands them on) and ends with a :class:`Outcome`.
"""

from __future__ import annotations

import enum
from collections.abc import Sequence
from dataclasses import dataclass, replace

from gateway.errors import GatewayInputError
from gateway.messages import Address, Message, MissionCurrent
from gateway.protocol import GCS_ADDRESS, Download, PartialWrite, ReadItems, Result, RoundTrip, Timing, Upload
from gateway.verify import compare
from missions.build import check_holds
from missions.errors import RouteError
from missions.items import Command, Flavour, Mission, MissionItem, MissionType

__all__ = ["held_items", "px4_items", "Rehover", "RehoverResult", "Outcome"]


def held_items(mission: Mission, seqs: Sequence[int | None], holds: Sequence[float]) -> tuple[MissionItem, ...]:
    """The items of ``mission`` (as the vehicle holds it) from the first to the last waypoint whose hold
    ``holds`` changes, those changed: ``seqs`` and ``holds`` are per leg the mission item at its end
    (:attr:`missions.plan4d.LegWindow.seq`) and the hover after it. Empty when no hold changes. A hold the
    flavour's waypoint cannot hold (:func:`missions.build.check_holds`) or one after a leg that ends at no
    waypoint raises :class:`~gateway.errors.GatewayInputError`."""
    if len(seqs) != len(holds):
        raise GatewayInputError(f"held items: {len(holds)} holds for a plan of {len(seqs)} legs")
    try:
        checked = check_holds(holds, len(seqs), mission.flavour)
    except RouteError as exc:
        raise GatewayInputError(f"held items: {exc}") from None
    items = list(mission.items)
    changed = []
    for leg, (seq, hold) in enumerate(zip(seqs, checked)):
        item = None if seq is None else items[seq]
        if item is None or item.command != Command.NAV_WAYPOINT:
            if hold:
                raise GatewayInputError(f"held items: leg {leg} ends at no waypoint to hold {hold:g} s at")
            continue
        if item.param1 != hold:
            items[seq] = replace(item, param1=float(hold))
            changed.append(seq)
    return tuple(items[min(changed):max(changed) + 1]) if changed else ()


def px4_items(mission: Mission, changed: Sequence[MissionItem]) -> tuple[MissionItem, ...]:
    """The whole of ``mission`` with the ``changed`` items (:func:`held_items`) in their places, every ``current``
    0: what a PX4 in flight is sent, which then keeps flying the item it flies (module docstring)."""
    new = {item.seq: item for item in changed}
    return tuple(replace(new.get(item.seq, item), current=0) for item in mission.items)


def _restarts_unchanged(item: MissionItem) -> bool:
    """Whether PX4 restarting ``item`` as the current one (a new mission in flight) changes nothing of the
    flight: a waypoint that does not hold, or a speed change issued again."""
    return item.command == Command.DO_CHANGE_SPEED or (item.command == Command.NAV_WAYPOINT and item.param1 == 0)


class RehoverResult(enum.Enum):
    WRITTEN = "written, read back and not yet current"
    TOO_LATE = "too late: the vehicle is at or past the first waypoint to change"
    FAILED = "the transfer failed"
    DIFFERS = "read back other than written"


@dataclass(frozen=True)
class Outcome:
    """How a :class:`Rehover` ended: its result, a readable message (empty when written) and the retries spent."""

    result: RehoverResult
    message: str = ""
    retries: int = 0

    @property
    def ok(self) -> bool:
        return self.result is RehoverResult.WRITTEN


class _Phase(enum.Enum):
    CURRENT = "waiting for MISSION_CURRENT"
    WRITE = "writing"
    READ = "reading back"
    CONFIRM = "waiting for MISSION_CURRENT after the write"


class Rehover:
    """Write ``items`` into a flying mission (module docstring). ArduPilot: the consecutive items to change
    (:func:`held_items`). PX4: the whole mission as it is to be stored (:func:`px4_items`: seq 0 on, no
    ``current`` flag), ``first`` the first item that changes. ``current`` is the item the vehicle last reported
    current (``MISSION_CURRENT.seq``; None: wait for its next report, at most ``timing.reply * (timing.retries +
    1)`` s, as long again for the one after the write)."""

    def __init__(self, items: Sequence[MissionItem], vehicle: Address, *, flavour: Flavour = Flavour.ARDUPILOT,
                 first: int | None = None, current: int | None = None, own: Address = GCS_ADDRESS,
                 timing: Timing = Timing(), rtt: RoundTrip | None = None, drone: str | None = None) -> None:
        self.items = tuple(items)
        if not self.items or any(i.mission_type != MissionType.MISSION for i in self.items):
            raise GatewayInputError("rehover: expected one or more mission items")
        self.flavour = flavour
        if flavour is Flavour.PX4:
            if [i.seq for i in self.items] != list(range(len(self.items))) or any(i.current for i in self.items):
                raise GatewayInputError("rehover: a PX4 is sent its whole mission, seq 0 on, no item current "
                                        "(it would fly that item next)")
            if first is None or not 0 <= first < len(self.items):
                raise GatewayInputError(f"rehover: the first item to change must be one of the mission's, got {first!r}")
        elif flavour is Flavour.ARDUPILOT:
            if first not in (None, self.items[0].seq):
                raise GatewayInputError(f"rehover: an ArduPilot is written the items from the first to change "
                                        f"({first}) on, got them from {self.items[0].seq}")
        else:
            raise GatewayInputError(f"rehover: no holds can be written into a flying {flavour.value} mission")
        self.vehicle, self.own, self.timing = Address(*vehicle), Address(*own), timing
        self.rtt = rtt if rtt is not None else RoundTrip()
        self.drone = drone or f"system {self.vehicle.system}"
        self.first = self.items[0].seq if first is None else first
        self.outcome: Outcome | None = None
        self._lowest = current                  # the first item reported current since the start
        self._highest = current                 # the furthest item reported current since the start
        self._after_write = False               # a MISSION_CURRENT heard since the write ended
        self._phase = _Phase.CURRENT
        self._machine: Upload | Download | None = None
        self._deadline: float | None = None
        self._retries = 0

    @property
    def done(self) -> bool:
        return self.outcome is not None

    @property
    def phase(self) -> str:
        return f"rehover: {self._phase.value}"

    def _wait_s(self) -> float:
        return self.timing.reply * (self.timing.retries + 1)

    def start(self, now: float) -> list[Message]:
        if self._highest is None:
            self._deadline = now + self._wait_s()
            return []
        return self._write(now)

    def next_deadline(self) -> float | None:
        if self.done:
            return None
        return self._machine.next_deadline() if self._machine is not None else self._deadline

    def receive(self, source: Address, msg: Message, now: float) -> list[Message]:
        if self.done:
            return []
        if isinstance(msg, MissionCurrent) and source.system == self.vehicle.system:
            if self.flavour is Flavour.PX4 and msg.seq >= msg.total:
                return []                       # PX4's -1 between a mission's swap and the navigator's report
            self._highest = msg.seq if self._highest is None else max(self._highest, msg.seq)
            self._lowest = msg.seq if self._lowest is None else self._lowest
            if self._phase is _Phase.CURRENT:
                return self._write(now)
            if self._phase is not _Phase.WRITE:
                self._after_write = True
            if self._phase is _Phase.CONFIRM:
                return self._confirm()
            return []
        return self._step(now, self._machine.receive(source, msg, now)) if self._machine is not None else []

    def on_timeout(self, now: float) -> list[Message]:
        if self.done:
            return []
        if self._machine is not None:
            return self._step(now, self._machine.on_timeout(now))
        if self._deadline is not None and now >= self._deadline:
            self._end(RehoverResult.FAILED, f"{self.drone}: no MISSION_CURRENT in {self._wait_s():g} s "
                                            f"({self._phase.value})")
        return []

    # --- the steps ---------------------------------------------------------------------------------------

    def _too_late(self) -> bool:
        if self._highest is None:
            return False
        if self._highest >= self.first:
            self._end(RehoverResult.TOO_LATE, f"{self.drone} reported item {self._highest} current, the first to "
                                              f"change is {self.first}: its hold would not be flown")
            return True
        if self.flavour is Flavour.PX4:
            restarted = next((i for i in self.items[self._lowest:self._highest + 1] if not _restarts_unchanged(i)),
                             None)
            if restarted is not None:
                what = f"a hold of {restarted.param1:g} s" if restarted.command == Command.NAV_WAYPOINT \
                    else f"command {restarted.command}"
                self._end(RehoverResult.TOO_LATE, f"{self.drone} reported item {restarted.seq} current ({what}): "
                                                  "a PX4 given a new mission restarts its current item")
                return True
        return False

    def _link(self) -> dict:
        """What each transfer is given: the vehicle, ourselves, the timing and round trip, the drone's name."""
        return dict(vehicle=self.vehicle, own=self.own, timing=self.timing, rtt=self.rtt, drone=self.drone)

    def _write(self, now: float) -> list[Message]:
        if self._too_late():
            return []
        self._phase = _Phase.WRITE
        self._machine = Upload(self.items, MissionType.MISSION, **self._link()) if self.flavour is Flavour.PX4 \
            else PartialWrite(self.items, **self._link())
        return self._machine.start(now)

    def _step(self, now: float, out: list[Message]) -> list[Message]:
        """After the running transfer moved: on to the next step when it has ended."""
        machine = self._machine
        if not machine.done:
            return out
        self._retries += machine.outcome.retries
        if self._phase is _Phase.WRITE:
            if machine.outcome.result not in (Result.SUCCESS, Result.NO_FINAL_ACK):   # a lost final ack: read back
                self._end(RehoverResult.FAILED, machine.outcome.message)
                return out
            self._phase = _Phase.READ
            self._machine = Download(MissionType.MISSION, **self._link()) if self.flavour is Flavour.PX4 \
                else ReadItems(self.items[0].seq, len(self.items), **self._link())
            return out + self._machine.start(now)
        if not machine.outcome.result.ok:
            self._end(RehoverResult.FAILED, machine.outcome.message)
            return out
        mismatch = compare(self.items, machine.outcome.items, flavour=self.flavour)
        if mismatch is not None:
            self._end(RehoverResult.DIFFERS, f"{self.drone}: {mismatch}")
            return out
        self._phase, self._machine = _Phase.CONFIRM, None
        self._deadline = now + self._wait_s()
        return out + self._confirm()

    def _confirm(self) -> list[Message]:
        if self._too_late() or not self._after_write:
            return []
        self._end(RehoverResult.WRITTEN)
        return []

    def _end(self, result: RehoverResult, message: str = "") -> None:
        self.outcome = Outcome(result, message, self._retries)
        self._machine = self._deadline = None
