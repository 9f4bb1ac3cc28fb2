"""The vehicle side of the MAVLink mission protocol, without I/O.

A :class:`Vehicle` stores mission, fence and rally plans and serves uploads,
downloads, clears and set-current the way the autopilot named by its
:class:`~sitl_stubs.behaviours.Behaviour` does. It takes decoded messages
(:mod:`gateway.messages`) and ``now`` and returns the messages to send;
``next_deadline()`` says when to call ``on_timeout(now)``. Which handler runs is
a lookup in :data:`MOVES`, keyed by ``(state, message type)``; a message with
no entry is ignored, as autopilots ignore what they do not expect.

Each item is kept as the firmware stores it (``Behaviour.storage``, see
:mod:`sitl_stubs.storage`) the moment it is accepted, and downloads serve that:
an ArduPilot returns frame 6 as 3, a NaN yaw as 0, its own home as item 0. A
vehicle just powered on (``booted_at``) or back from a crash refuses uploads
for ``Behaviour.boot_refusal_s``.

The plan id is a CRC32 of the stored plan (PX4's ``crc32_for_mission_item``
chain over frame, command, autocontinue, params, x, y, z), 0 for an empty plan.
"""

from __future__ import annotations

import enum
import math
import struct
import zlib
from dataclasses import dataclass, replace
from typing import Callable

from gateway.dialect import mavlink
from gateway.messages import (Address, MissionAck, MissionClearAll, MissionCount, MissionCurrent,
                              MissionItemFloat, MissionItemInt, MissionRequest, MissionRequestInt,
                              MissionRequestList, MissionResult, MissionSetCurrent, MissionWritePartialList,
                              StatusText)
from missions.items import GLOBAL_FRAMES, Command, Flavour, Frame, Home, MissionItem, MissionType, home_item
from sitl_stubs.behaviours import Behaviour, Download, LateItem, OutOfSequence
from sitl_stubs.faults import NO_FAULTS, FaultScript

PLAN_TYPES = (MissionType.MISSION, MissionType.FENCE, MissionType.RALLY)
#: MAV_SEVERITY values used in STATUSTEXT.
SEVERITY_CRITICAL, SEVERITY_WARNING, SEVERITY_INFO = (mavlink.MAV_SEVERITY_CRITICAL, mavlink.MAV_SEVERITY_WARNING,
                                                      mavlink.MAV_SEVERITY_INFO)
#: The polygon vertex commands: param1 is the polygon's vertex count.
POLYGON_VERTEX_COMMANDS = frozenset({Command.NAV_FENCE_POLYGON_VERTEX_INCLUSION,
                                     Command.NAV_FENCE_POLYGON_VERTEX_EXCLUSION})


class State(enum.Enum):
    """What the vehicle's mission service is doing."""

    IDLE = "idle"
    RECEIVING = "receiving"  # an upload is running
    SENDING = "sending"      # a stateful (PX4) download is running
    CRASHED = "crashed"      # silent: the fault script crashed it


class Operation(enum.Enum):
    """Which operation a :class:`TransferRecord` describes."""

    UPLOAD = "upload"
    DOWNLOAD = "download"
    CLEAR = "clear"


class Ending(enum.Enum):
    """How one transfer ended, seen from the vehicle (see :attr:`Vehicle.history`)."""

    ACCEPTED = "accepted"
    REJECTED = "rejected"    # the vehicle sent an error ack
    TIMED_OUT = "timed-out"
    CANCELLED = "cancelled"  # the partner cancelled
    CRASHED = "crashed"      # the vehicle went silent mid-transfer


@dataclass(frozen=True)
class TransferRecord:
    """One finished transfer, for assertions."""

    operation: Operation
    mission_type: MissionType
    partner: Address
    ending: Ending
    result: MissionResult | None = None


def plan_id(items: tuple[MissionItem, ...]) -> int:
    """CRC32 of a plan, chained item by item as PX4 does; 0 for an empty plan."""
    crc = 0
    for item in items:
        crc = zlib.crc32(struct.pack("<BHB4fiif", item.frame, item.command, item.autocontinue,
                                     *item.params, item.x, item.y, item.z), crc)
    return crc


@dataclass
class _Upload:
    mission_type: MissionType
    partner: Address
    count: int                   # the seq after the last item to come
    items: list[MissionItem]
    expected: int = 0
    last_heard: float = 0.0
    last_request: float = 0.0
    partial: bool = False        # a MISSION_WRITE_PARTIAL_LIST: the items after ``count`` are kept


@dataclass
class _Download:
    mission_type: MissionType
    partner: Address
    count: int
    next_seq: int = 0
    last_heard: float = 0.0


@dataclass(frozen=True)
class _LastUpload:
    mission_type: MissionType
    partner: Address
    count: int
    plan_id: int


Handler = Callable[["Vehicle", object, Address, float], list]


class Vehicle:
    """One autopilot's mission service. Not thread-safe: one owner drives it."""

    def __init__(self, behaviour: Behaviour, *, system_id: int = 1, component_id: int = 1,
                 home: Home | None = None, faults: FaultScript = NO_FAULTS, booted_at: float | None = None) -> None:
        self.behaviour = behaviour
        self.address = Address(system_id, component_id)
        self.home = home or Home(0.0, 0.0, 0.0)
        self.faults = faults
        self.state = State.IDLE
        self.history: list[TransferRecord] = []
        self._plans: dict[MissionType, tuple[MissionItem, ...]] = {}
        self._ids: dict[MissionType, int] = {t: 0 for t in PLAN_TYPES}
        self._current: int | None = None
        #: The item the last whole mission upload marked ``current`` (None: none, or no upload yet).
        self.uploaded_current: int | None = None
        self._upload: _Upload | None = None
        self._download: _Download | None = None
        self._last_upload: _LastUpload | None = None
        self._nacks_left = self._initial_nacks()
        self._crash_pending = faults.crash_after_item is not None
        self._crashed_until: float | None = None
        #: Uploads are refused until then (the behaviour's boot refusal after ``booted_at`` or a restart).
        self._booting_until = None if booted_at is None else booted_at + behaviour.boot_refusal_s
        #: Whether its mission runs with the vehicle armed (its launch's, :mod:`sitl_stubs.launch`): an ArduPilot
        #: then refuses to clear it (:meth:`_on_clear`).
        self.armed_and_running: Callable[[], bool] = lambda: False
        self._reset_plans()

    # --- public API -----------------------------------------------------------------------

    def stored(self, mission_type: MissionType = MissionType.MISSION) -> tuple[MissionItem, ...]:
        """The plan of one type as the vehicle holds it (ArduPilot's item 0 is home)."""
        return self._plans[MissionType(mission_type)]

    def plan_id(self, mission_type: MissionType = MissionType.MISSION) -> int:
        """The plan id the vehicle reports (0 when plan ids are off or the plan is empty)."""
        return self._ids[MissionType(mission_type)] if self.behaviour.plan_ids else 0

    @property
    def current_seq(self) -> int | None:
        return self._current

    def addressed_to_me(self, target_system: int, target_component: int) -> bool:
        """Whether a message with these targets is for this vehicle (its own or a broadcast id;
        PX4 takes mission messages addressed to ``MAV_COMP_ID_MISSIONPLANNER`` as well)."""
        return (target_system in (0, self.address.system)
                and target_component in (0, self.address.component, mavlink.MAV_COMP_ID_MISSIONPLANNER))

    @property
    def alive(self) -> bool:
        """False while crashed: the owner sends nothing for it (no heartbeat either)."""
        return self.state is not State.CRASHED

    def receive(self, source: Address, message: object, now: float) -> list:
        """Handle one decoded message from ``source``; returns the messages to send."""
        if self.state is State.CRASHED:
            return []
        handler = MOVES.get((self.state, type(message)))
        if handler is None:
            return []
        return handler(self, message, source, now)

    def next_deadline(self) -> float | None:
        """When :meth:`on_timeout` has something to do, or None."""
        if self.state is State.CRASHED:
            return self._crashed_until if self._crashed_until is not None and math.isfinite(self._crashed_until) \
                else None
        if self._upload is not None:
            up = self._upload
            return min(up.last_request + self.behaviour.rerequest_s,
                       up.last_heard + self.behaviour.transfer_timeout_s)
        if self._download is not None:
            return self._download.last_heard + self.behaviour.transfer_timeout_s
        return None

    def on_timeout(self, now: float) -> list:
        """Run whatever timer has expired by ``now``: re-request, give up, or come back from a crash."""
        if self.state is State.CRASHED:
            if self._crashed_until is not None and now >= self._crashed_until:
                self._reboot(now)
            return []
        if self._upload is not None:
            up = self._upload
            if now >= up.last_heard + self.behaviour.transfer_timeout_s:
                return self._upload_timed_out(up)
            if now >= up.last_request + self.behaviour.rerequest_s:
                return [self._request(up, now)]
        elif self._download is not None and now >= self._download.last_heard + self.behaviour.transfer_timeout_s:
            down, self._download = self._download, None
            self.state = State.IDLE
            self._record(Operation.DOWNLOAD, down.mission_type, down.partner, Ending.TIMED_OUT)
            return self._text(self.behaviour.timeout_text, SEVERITY_CRITICAL)
        return []

    def mission_current(self) -> MissionCurrent:
        """The MISSION_CURRENT the vehicle streams."""
        count = len(self._plans[MissionType.MISSION]) - (1 if self.behaviour.home_is_item0 else 0)
        return MissionCurrent(
            seq=self._current or 0,
            total=count if count > 0 else self.behaviour.no_mission_total,
            mission_state=mavlink.MISSION_STATE_NOT_STARTED if count > 0 else mavlink.MISSION_STATE_NO_MISSION,
            mission_id=self.plan_id(MissionType.MISSION),
            fence_id=self.plan_id(MissionType.FENCE),
            rally_points_id=self.plan_id(MissionType.RALLY),
        )

    # --- plumbing ---------------------------------------------------------------------------

    def _initial_nacks(self) -> int | None:
        if self.faults.nack_item is None:
            return 0
        return self.faults.nack_count

    def _reset_plans(self) -> None:
        for mission_type in PLAN_TYPES:
            self._commit(mission_type, [])
        self._current = None

    def _commit(self, mission_type: MissionType, items: list[MissionItem]) -> None:
        """Store a plan of items already kept as the firmware keeps them (:meth:`_kept`); ArduPilot's
        item 0 is its own home (``AP_Mission::read_cmd_from_storage``)."""
        if mission_type is MissionType.MISSION and self.behaviour.home_is_item0:
            current = items[0].current if items else 0
            items = [replace(self._kept(home_item(self.home)), current=current), *items[1:]]
        self._plans[mission_type] = tuple(items)
        self._ids[mission_type] = plan_id(self._plans[mission_type])

    def _empty(self, mission_type: MissionType) -> None:
        """Delete a plan (a clear, an upload of no item): none is left, an ArduPilot's home with the rest
        (``AP_Mission::clear`` and ``MissionItemProtocol::handle_mission_count`` truncate the mission to 0 items;
        home is written back to item 0 only when it is set again, ``AP_Mission::write_home_to_storage``), so a
        MISSION_REQUEST_LIST counts none (after a clear: seen on ArduCopter V4.7.0-dev SITL)."""
        self._plans[mission_type] = ()
        self._ids[mission_type] = plan_id(())

    def _kept(self, item: MissionItem) -> MissionItem:
        """``item`` as the firmware stores it and will report it (:mod:`sitl_stubs.storage`)."""
        return self.behaviour.storage[MissionType(item.mission_type)].keep(item)

    def _record(self, operation: Operation, mission_type: int, partner: Address, ending: Ending,
                result: MissionResult | None = None) -> None:
        self.history.append(TransferRecord(operation, MissionType(mission_type), partner, ending, result))

    def _ack(self, to: Address, mission_type: int, result: MissionResult, opaque_id: int = 0) -> MissionAck:
        return MissionAck(to.system, to.component, int(result), int(mission_type), opaque_id)

    @staticmethod
    def _text(text: str, severity: int = SEVERITY_INFO) -> list:
        return [StatusText(severity, text)] if text else []

    def _request(self, up: _Upload, now: float):
        up.last_request = now
        cls = MissionRequestInt if self.behaviour.request_int else MissionRequest
        return cls(up.partner.system, up.partner.component, up.expected, int(up.mission_type))

    @staticmethod
    def _plan_type(value: int) -> MissionType | None:
        try:
            mission_type = MissionType(value)
        except ValueError:
            return None
        return mission_type if mission_type in PLAN_TYPES else None

    # --- upload -------------------------------------------------------------------------------

    def _on_count(self, msg: MissionCount, source: Address, now: float) -> list:
        mission_type = self._plan_type(msg.mission_type)
        if mission_type is None:
            return [self._ack(source, msg.mission_type, MissionResult(self.behaviour.unknown_type_ack))]
        up = self._upload
        if up is not None:
            if source != up.partner:
                return [self._ack(source, msg.mission_type, MissionResult(self.behaviour.busy_ack))]
            if not self.behaviour.same_partner_restart:
                up.last_heard = now
                if up.expected == 0:  # our first request was lost: ask again
                    return [self._request(up, now)]
                return [*self._text("WPM: REJ. CMD: Busy", SEVERITY_CRITICAL),
                        self._ack(source, msg.mission_type, MissionResult(self.behaviour.busy_ack))]
            self._end_upload(Ending.CANCELLED)
        if (mission_type is MissionType.MISSION and self._booting_until is not None
                and now < self._booting_until):
            return [*self._text(self.behaviour.boot_refusal_text, SEVERITY_WARNING),
                    self._ack(source, mission_type, MissionResult(self.behaviour.boot_refusal_ack))]
        if msg.count > self.behaviour.capacity[mission_type]:
            return [*self._text(f"Only {self.behaviour.capacity[mission_type]} items are supported",
                                SEVERITY_WARNING),
                    self._ack(source, mission_type, MissionResult.NO_SPACE)]
        atomic = mission_type in self.behaviour.atomic_types
        items = [] if atomic else list(self.stored(mission_type)[:msg.count])
        if not atomic:  # ArduPilot truncates the stored plan to the new count right away
            self._commit(mission_type, items)
        if msg.count == 0:
            self._empty(mission_type)
            if mission_type is MissionType.MISSION:
                self._current = None
            self._finish_upload_record(mission_type, source, msg.count)
            return [self._ack(source, mission_type, MissionResult.ACCEPTED, self.plan_id(mission_type))]
        self._upload = _Upload(mission_type, source, msg.count, items, last_heard=now)
        self.state = State.RECEIVING
        return [self._request(self._upload, now)]

    def _on_item(self, msg: MissionItemInt | MissionItemFloat, source: Address, now: float) -> list:
        up = self._upload
        assert up is not None
        item = msg.item
        if item.mission_type != up.mission_type:
            return self._not_for_this_upload(msg, source)
        if item.seq != up.expected:
            if source == up.partner and self.behaviour.unexpected_item_is_activity:
                up.last_heard = now
            if self.behaviour.out_of_sequence is OutOfSequence.NACK:
                return [self._ack(source, up.mission_type, MissionResult.INVALID_SEQUENCE)]
            return []
        if source != up.partner:
            if self.behaviour.foreign_item_ack is None:
                return self._text("REJ. MIS ITEM: partner id mismatch", SEVERITY_CRITICAL)
            return [self._ack(source, up.mission_type, MissionResult(self.behaviour.foreign_item_ack))]
        if self._crash_pending and item.seq == self.faults.crash_after_item:
            self._crash(now)
            return []
        up.last_heard = now
        result = self._check_item(item, up.mission_type)
        if result is not None:
            self._end_upload(Ending.REJECTED, result)
            return [self._ack(source, up.mission_type, result)]
        item = self._kept(item)
        if item.seq < len(up.items):
            up.items[item.seq] = item
        else:
            up.items.append(item)
        if up.mission_type not in self.behaviour.atomic_types:
            self._commit(up.mission_type, up.items)
        up.expected += 1
        if up.expected < up.count:
            return [self._request(up, now)]
        return self._complete_upload(up)

    def _complete_upload(self, up: _Upload) -> list:
        self._commit(up.mission_type, up.items if up.partial else up.items[:up.count])
        if up.mission_type is MissionType.MISSION:
            if not up.partial:                  # a partial write leaves the current item as it was
                flagged = self.uploaded_current = next((i.seq for i in up.items if i.current), None)
                kept = self.behaviour.keeps_unflagged_current and self._current is not None and up.count > 0
                self._current = min(self._current, up.count - 1) if flagged is None and kept else flagged
            self._plans[MissionType.MISSION] = self._with_current_flags(self._plans[MissionType.MISSION])
        self._upload = None
        self.state = State.IDLE
        self._finish_upload_record(up.mission_type, up.partner, up.count)
        ack = self._ack(up.partner, up.mission_type, MissionResult.ACCEPTED, self.plan_id(up.mission_type))
        return [ack, *self._text(self.behaviour.upload_done_text)]

    def _on_write_partial(self, msg: MissionWritePartialList, source: Address, now: float) -> list:
        """``MISSION_WRITE_PARTIAL_LIST`` (``Behaviour.partial_write``; ArduPilot's
        ``MissionItemProtocol::handle_mission_write_partial_list``, libraries/GCS_MAVLink/MissionItemProtocol.cpp):
        a range beyond the stored mission (``start_index`` or ``end_index`` above its count, or ``end_index``
        below ``start_index``) is refused ``MAV_MISSION_ERROR`` with "Flight plan update rejected"; else the items
        ``start_index`` to ``end_index`` are requested as in an upload, from anyone, ending one that runs
        (``init_send_requests``), each stored as it comes (``replace_item``: ``AP_Mission::replace_cmd``; one at
        the count is appended), the last acked ``ACCEPTED`` with "Flight plan received"; the items after them
        are kept. Fence and rally partial writes are not simulated (ignored)."""
        if not self.behaviour.partial_write or msg.mission_type != MissionType.MISSION:
            return []
        count = len(self.stored(MissionType.MISSION))
        if msg.start_index > count or msg.end_index > count or msg.end_index < msg.start_index \
                or msg.start_index < 0:
            return [*self._text("Flight plan update rejected", SEVERITY_WARNING),
                    self._ack(source, MissionType.MISSION, MissionResult.ERROR)]
        if self._upload is not None:
            self._end_upload(Ending.CANCELLED)
        self._upload = _Upload(MissionType.MISSION, source, msg.end_index + 1, list(self.stored(MissionType.MISSION)),
                               expected=msg.start_index, last_heard=now, partial=True)
        self.state = State.RECEIVING
        return [self._request(self._upload, now)]

    def _finish_upload_record(self, mission_type: MissionType, partner: Address, count: int) -> None:
        self._last_upload = _LastUpload(mission_type, partner, count, self.plan_id(mission_type))
        self._record(Operation.UPLOAD, mission_type, partner, Ending.ACCEPTED, MissionResult.ACCEPTED)

    def _end_upload(self, ending: Ending, result: MissionResult | None = None) -> None:
        up, self._upload = self._upload, None
        self.state = State.IDLE
        if up is not None:
            self._last_upload = None
            self._record(Operation.UPLOAD, up.mission_type, up.partner, ending, result)

    def _upload_timed_out(self, up: _Upload) -> list:
        self._end_upload(Ending.TIMED_OUT)
        out = self._text(self.behaviour.timeout_text, SEVERITY_CRITICAL)
        if self.behaviour.timeout_ack is not None:
            out.append(self._ack(up.partner, up.mission_type, MissionResult(self.behaviour.timeout_ack)))
        return out

    def _on_upload_ack(self, msg: MissionAck, source: Address, now: float) -> list:
        up = self._upload
        assert up is not None
        if (self.behaviour.honours_cancel and source == up.partner
                and msg.type == MissionResult.OPERATION_CANCELLED and msg.mission_type == up.mission_type):
            self._end_upload(Ending.CANCELLED, MissionResult.OPERATION_CANCELLED)
        return []

    def _not_for_this_upload(self, msg: MissionItemInt | MissionItemFloat, source: Address) -> list:
        """An item of another mission type, or one arriving when no upload runs: an error,
        except that PX4 re-acks a repeated final item (its ack was lost)."""
        last = self._last_upload
        if (self.behaviour.late_item is LateItem.REACK_LAST and self._upload is None and last is not None
                and source == last.partner and msg.item.mission_type == last.mission_type
                and msg.item.seq == last.count - 1):
            return [self._ack(source, last.mission_type, MissionResult.ACCEPTED, last.plan_id)]
        return [self._ack(source, msg.item.mission_type, MissionResult.ERROR)]

    def _on_late_item(self, msg: MissionItemInt | MissionItemFloat, source: Address, now: float) -> list:
        return self._not_for_this_upload(msg, source)

    def _check_item(self, item: MissionItem, mission_type: MissionType) -> MissionResult | None:
        """Why the autopilot would refuse this item, or None."""
        b = self.behaviour
        if self._nacks_left != 0 and item.seq == self.faults.nack_item[0]:
            if self._nacks_left is not None:
                self._nacks_left -= 1
            return MissionResult(self.faults.nack_item[1])
        if item.frame not in b.frames[mission_type]:
            return MissionResult.UNSUPPORTED_FRAME
        if item.command not in b.commands[mission_type]:
            foreign = any(item.command in b.commands[t] for t in PLAN_TYPES if t != mission_type)
            return MissionResult(b.other_plan_command_ack) if foreign else MissionResult.UNSUPPORTED
        refusal = b.storage[mission_type].refusal(item)
        if refusal is not None:
            return refusal
        if item.command in POLYGON_VERTEX_COMMANDS:
            low, high = b.vertex_count_range
            if not (math.isfinite(item.param1) and low <= item.param1 <= high):
                return MissionResult(b.vertex_count_ack)
        if item.frame == Frame.MISSION and item.command in b.global_frame_only:
            return MissionResult.UNSUPPORTED
        if item.frame in GLOBAL_FRAMES:
            if item.command in b.mission_frame_only:
                return MissionResult.UNSUPPORTED
            if not -900_000_000 <= item.x <= 900_000_000:
                return MissionResult.INVALID_PARAM5_X
            if not -1_800_000_000 <= item.y <= 1_800_000_000:
                return MissionResult.INVALID_PARAM6_Y
            if not math.isfinite(item.z) or abs(item.z) >= b.max_abs_altitude_m:
                return MissionResult.INVALID_PARAM7
        return None

    # --- download -------------------------------------------------------------------------------

    def _on_request_list(self, msg: MissionRequestList, source: Address, now: float) -> list:
        mission_type = self._plan_type(msg.mission_type)
        if mission_type is None:
            return [self._ack(source, msg.mission_type, MissionResult(self.behaviour.unknown_type_ack))]
        down = self._download
        if down is not None and down.next_seq == down.count:
            # every item went out and the final ack was lost: PX4 lets a new download start
            self._download = None
            self._record(Operation.DOWNLOAD, down.mission_type, down.partner, Ending.ACCEPTED)
        elif down is not None and (source != down.partner or mission_type != down.mission_type):
            return self._text("Mission download request ignored, already active")
        count = len(self.stored(mission_type))
        if self.behaviour.download is Download.STATEFUL:
            self._download = _Download(mission_type, source, count, last_heard=now)
            self.state = State.SENDING
        return [MissionCount(source.system, source.component, count, int(mission_type), self.plan_id(mission_type))]

    def _on_item_request(self, msg: MissionRequestInt | MissionRequest, source: Address, now: float) -> list:
        mission_type = self._plan_type(msg.mission_type)
        if mission_type is None:
            return [self._ack(source, msg.mission_type, MissionResult(self.behaviour.unknown_type_ack))]
        down = self._download
        if self.behaviour.download is Download.STATEFUL:
            if down is None:
                return []  # PX4 silently ignores requests outside a download
            if source != down.partner:
                return self._text("WPM: REJ. CMD: partner id mismatch", SEVERITY_CRITICAL)
            if mission_type != down.mission_type:
                return []
            down.last_heard = now
            if msg.seq == down.next_seq and msg.seq < down.count:
                down.next_seq += 1
            elif msg.seq != down.next_seq - 1 or msg.seq >= down.count:
                self._download = None
                self.state = State.IDLE
                self._record(Operation.DOWNLOAD, mission_type, source, Ending.REJECTED, MissionResult.ERROR)
                return [self._ack(source, mission_type, MissionResult.ERROR),
                        *self._text("WPM: REJ. CMD: Req. WP was unexpected", SEVERITY_CRITICAL)]
        items = self.stored(mission_type)
        if msg.seq >= len(items):
            count = MissionCount(source.system, source.component, len(items), int(mission_type),
                                 self.plan_id(mission_type))
            return [count, self._ack(source, mission_type, MissionResult.ERROR)]
        cls = MissionItemInt if isinstance(msg, MissionRequestInt) else MissionItemFloat
        return [cls(source.system, source.component, items[msg.seq])]

    def _on_download_ack(self, msg: MissionAck, source: Address, now: float) -> list:
        down = self._download
        assert down is not None
        if source != down.partner or msg.mission_type != down.mission_type:
            return []
        self._download = None
        self.state = State.IDLE
        done = msg.type == MissionResult.ACCEPTED and down.next_seq == down.count
        ending = Ending.ACCEPTED if done else (
            Ending.CANCELLED if msg.type == MissionResult.OPERATION_CANCELLED else Ending.REJECTED)
        result = msg.result if isinstance(msg.result, MissionResult) else None
        self._record(Operation.DOWNLOAD, down.mission_type, source, ending, result)
        return []

    def _refuse_download(self, msg: object, source: Address, now: float) -> list:
        code = self.behaviour.download_while_receiving_ack
        if code is None:
            return self._text("Mission download request ignored, already active")
        return [self._ack(source, getattr(msg, "mission_type", 0), MissionResult(code))]

    # --- clear, set current -----------------------------------------------------------------------

    def _on_clear(self, msg: MissionClearAll, source: Address, now: float) -> list:
        if msg.mission_type == MissionType.ALL and self.behaviour.clears_all_types:
            types = PLAN_TYPES
        else:
            mission_type = self._plan_type(msg.mission_type)
            if mission_type is None:
                return [self._ack(source, msg.mission_type, MissionResult(self.behaviour.unknown_type_ack))]
            types = (mission_type,)
        if MissionType.MISSION in types and self.behaviour.flavour is Flavour.ARDUPILOT and self.armed_and_running():
            # AP_Mission::clear: "do not allow clearing the mission while it is running unless disarmed" (armed
            # and MISSION_RUNNING; disarmed it clears, since ArduPilot PR #23301), so MissionItemProtocol::
            # handle_mission_clear_all acks MAV_MISSION_ERROR (seen on ArduCopter V4.7.0-dev SITL)
            return [self._ack(source, msg.mission_type, MissionResult.ERROR)]
        for mission_type in types:
            self._empty(mission_type)
            self._record(Operation.CLEAR, mission_type, source, Ending.ACCEPTED, MissionResult.ACCEPTED)
        if MissionType.MISSION in types:
            self._current = None
        self._last_upload = None
        return [self._ack(source, msg.mission_type, MissionResult.ACCEPTED)]

    def _clear_while_busy(self, msg: MissionClearAll, source: Address, now: float) -> list:
        code = self.behaviour.clear_while_busy_ack
        if code is None:
            return self._text("WPM: IGN CLEAR CMD: Busy", SEVERITY_CRITICAL)
        return [self._ack(source, msg.mission_type, MissionResult(code))]

    def set_current(self, seq: int) -> bool:
        """Make mission item ``seq`` current (MISSION_SET_CURRENT, MAV_CMD_DO_SET_MISSION_CURRENT).

        False when no transfer may be disturbed (one is running) or ``seq`` is not in the mission.
        """
        items = self._plans[MissionType.MISSION]
        if self.state is not State.IDLE or not 0 <= seq < len(items):
            return False
        self._current = seq
        self._plans[MissionType.MISSION] = self._with_current_flags(items)
        return True

    def _on_set_current(self, msg: MissionSetCurrent, source: Address, now: float) -> list:
        if not self.set_current(msg.seq):
            return self._text(self.behaviour.set_current_refused_text, SEVERITY_CRITICAL)
        return [self.mission_current()]

    def _set_current_while_busy(self, msg: MissionSetCurrent, source: Address, now: float) -> list:
        return self._text("WPM: IGN WP CURR CMD: Busy", SEVERITY_CRITICAL)

    def _with_current_flags(self, items: tuple[MissionItem, ...]) -> tuple[MissionItem, ...]:
        """The items with the current one flagged and no other (an item already right is kept)."""
        return tuple(i if i.current == (i.seq == self._current) else replace(i, current=int(i.seq == self._current))
                     for i in items)

    def _busy(self, msg: object, source: Address, now: float) -> list:
        """An upload message while a download runs (PX4): refused as busy."""
        return [self._ack(source, getattr(msg, "mission_type", 0), MissionResult.ERROR)]

    # --- crash ---------------------------------------------------------------------------------------

    def _crash(self, now: float) -> None:
        self._crash_pending = False
        up = self._upload
        self._upload = self._download = None
        if up is not None:
            self._record(Operation.UPLOAD, up.mission_type, up.partner, Ending.CRASHED)
        self.state = State.CRASHED
        duration = self.faults.crash_for_s
        self._crashed_until = math.inf if duration is None else now + duration

    def _reboot(self, now: float) -> None:
        self.state = State.IDLE
        self._crashed_until = None
        self._booting_until = now + self.behaviour.boot_refusal_s
        self._last_upload = None
        if self.faults.come_back_empty:
            self._reset_plans()


_ITEMS = (MissionItemInt, MissionItemFloat)
_REQUESTS = (MissionRequestInt, MissionRequest)

#: The vehicle's moves: (state, message type) → handler. Anything else is ignored.
MOVES: dict[tuple[State, type], Handler] = {
    (State.IDLE, MissionCount): Vehicle._on_count,
    (State.RECEIVING, MissionCount): Vehicle._on_count,
    (State.SENDING, MissionCount): Vehicle._busy,
    **{(State.RECEIVING, t): Vehicle._on_item for t in _ITEMS},
    **{(State.IDLE, t): Vehicle._on_late_item for t in _ITEMS},
    **{(State.SENDING, t): Vehicle._busy for t in _ITEMS},
    (State.RECEIVING, MissionAck): Vehicle._on_upload_ack,
    (State.IDLE, MissionRequestList): Vehicle._on_request_list,
    (State.SENDING, MissionRequestList): Vehicle._on_request_list,
    (State.RECEIVING, MissionRequestList): Vehicle._refuse_download,
    **{(State.IDLE, t): Vehicle._on_item_request for t in _REQUESTS},
    **{(State.SENDING, t): Vehicle._on_item_request for t in _REQUESTS},
    **{(State.RECEIVING, t): Vehicle._refuse_download for t in _REQUESTS},
    (State.SENDING, MissionAck): Vehicle._on_download_ack,
    (State.IDLE, MissionWritePartialList): Vehicle._on_write_partial,
    (State.RECEIVING, MissionWritePartialList): Vehicle._on_write_partial,
    (State.IDLE, MissionClearAll): Vehicle._on_clear,
    (State.RECEIVING, MissionClearAll): Vehicle._clear_while_busy,
    (State.SENDING, MissionClearAll): Vehicle._clear_while_busy,
    (State.IDLE, MissionSetCurrent): Vehicle._on_set_current,
    (State.RECEIVING, MissionSetCurrent): Vehicle._set_current_while_busy,
    (State.SENDING, MissionSetCurrent): Vehicle._set_current_while_busy,
}
