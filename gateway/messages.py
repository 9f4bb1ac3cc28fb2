"""The mission- and parameter-protocol messages as frozen dataclasses, and their pymavlink encoding.

Both ends of a mission transfer speak these: the ground side (:mod:`gateway.protocol`)
and the vehicle side (:mod:`sitl_stubs`). Messages validate their fields when built,
so a message that cannot exist on the wire never exists here. Items travel as
:class:`missions.items.MissionItem` — the one item model of the code base.

``encode(msg, mav)`` turns a message into a pymavlink message of the
:mod:`gateway.dialect` (which carries the plan-id fields); ``decode(m)`` turns a
received pymavlink message into ``(source, message)`` where ``source`` is the
sender's :class:`Address`, or ``None`` for a message type this module does not
model. Both are pure: no I/O. A message whose fields cannot exist raises
:class:`MalformedMessage` (from :mod:`gateway.errors`, importable from here by the
vehicle side, which may use only this module and :mod:`gateway.dialect`).

``PARAM_VALUE`` and ``PARAM_SET`` carry their ``param_value`` as its four raw bytes
(``value_bits``, a little-endian ``uint32``), never as a Python float: PX4 packs an
``INT32`` parameter's bytes into that float field (byte-wise encoding), and a Python
float quiets a signalling NaN, so an integer such as -5 000 000 (``0xFFB3B4C0``) would
not survive the trip. :mod:`gateway.params` turns the bits into values per flavour.
"""

from __future__ import annotations

import collections
import enum
import functools
import itertools
import math
import re
import operator
import struct
from dataclasses import dataclass, fields
from typing import Any, Callable, NamedTuple, Union

from gateway import dialect
from gateway.errors import MalformedMessage
from missions.errors import MissionValueError
from missions.items import GLOBAL_FRAMES, INT32_MAX, INT32_MIN, Frame, MissionItem

#: Integer field widths: ``(lowest, highest)``.
_LIMITS = {"u8": (0, 0xFF), "u16": (0, 0xFFFF), "u32": (0, 0xFFFFFFFF), "i8": (-2**7, 2**7 - 1),
           "i16": (-2**15, 2**15 - 1), "i32": (-2**31, 2**31 - 1)}


class Address(NamedTuple):
    """A MAVLink endpoint: system id and component id."""

    system: int
    component: int


class MissionResult(enum.IntEnum):
    """``MAV_MISSION_RESULT``: the ``type`` of a ``MISSION_ACK``."""

    ACCEPTED = 0
    ERROR = 1
    UNSUPPORTED_FRAME = 2
    UNSUPPORTED = 3
    NO_SPACE = 4
    INVALID = 5
    INVALID_PARAM1 = 6
    INVALID_PARAM2 = 7
    INVALID_PARAM3 = 8
    INVALID_PARAM4 = 9
    INVALID_PARAM5_X = 10
    INVALID_PARAM6_Y = 11
    INVALID_PARAM7 = 12
    INVALID_SEQUENCE = 13
    DENIED = 14
    OPERATION_CANCELLED = 15


class MavType(enum.IntEnum):
    """The ``MAV_TYPE`` values we send or look for in heartbeats."""

    GENERIC = 0
    FIXED_WING = 1
    QUADROTOR = 2
    GCS = 6


class ParamType(enum.IntEnum):
    """``MAV_PARAM_TYPE``: the real type of a parameter value carried in a float field."""

    UINT8 = 1
    INT8 = 2
    UINT16 = 3
    INT16 = 4
    UINT32 = 5
    INT32 = 6
    UINT64 = 7
    INT64 = 8
    REAL32 = 9
    REAL64 = 10


class ParamError(enum.IntEnum):
    """``MAV_PARAM_ERROR``: the ``error`` of a ``PARAM_ERROR`` (PX4 sends ``DOES_NOT_EXIST``)."""

    NO_ERROR = 0
    DOES_NOT_EXIST = 1
    VALUE_OUT_OF_RANGE = 2
    PERMISSION_DENIED = 3
    COMPONENT_NOT_FOUND = 4
    READ_ONLY = 5


#: Longest parameter name: 16 characters (``char[16]``, no NUL when it is exactly 16).
PARAM_ID_LEN = 16


def _check_uint(msg: Any, name: str, kind: str) -> None:
    value = getattr(msg, name)
    low, high = _LIMITS[kind]
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        sign = "an unsigned" if kind[0] == "u" else "a signed"
        raise MalformedMessage(f"{type(msg).__name__}.{name}: {value!r} is not {sign} {kind[1:]}-bit integer")


def _validated(spec: dict[str, str], also: Callable[[Any], None] | None = None) -> Callable[[type], type]:
    """Class decorator (under ``@dataclass``): check integer fields against their wire width (then ``also``)."""
    checks = tuple((name, *_LIMITS[kind], kind) for name, kind in spec.items())

    def decorate(cls: type) -> type:
        def __post_init__(self: Any) -> None:
            for name, low, high, kind in checks:
                value = getattr(self, name)
                if type(value) is not int or not low <= value <= high:  # noqa: E721 - the fast path
                    _check_uint(self, name, kind)
            if also is not None:
                also(self)

        cls.__post_init__ = __post_init__
        return cls

    return decorate


_TARGETS = {"target_system": "u8", "target_component": "u8"}


@dataclass(frozen=True, slots=True)
@_validated({**_TARGETS, "count": "u16", "mission_type": "u8", "opaque_id": "u32"})
class MissionCount:
    """``MISSION_COUNT`` (44): starts an upload, or answers a ``MISSION_REQUEST_LIST``."""

    target_system: int
    target_component: int
    count: int
    mission_type: int = 0
    opaque_id: int = 0


@dataclass(frozen=True, slots=True)
@_validated({**_TARGETS, "mission_type": "u8"})
class MissionRequestList:
    """``MISSION_REQUEST_LIST`` (43): starts a download."""

    target_system: int
    target_component: int
    mission_type: int = 0


@dataclass(frozen=True, slots=True)
@_validated({**_TARGETS, "seq": "u16", "mission_type": "u8"})
class MissionRequest:
    """``MISSION_REQUEST`` (40, deprecated): a request answered as if it were ``_INT``."""

    target_system: int
    target_component: int
    seq: int
    mission_type: int = 0


@dataclass(frozen=True, slots=True)
@_validated({**_TARGETS, "seq": "u16", "mission_type": "u8"})
class MissionRequestInt:
    """``MISSION_REQUEST_INT`` (51): asks for item ``seq``."""

    target_system: int
    target_component: int
    seq: int
    mission_type: int = 0


@dataclass(frozen=True, slots=True)
class _ItemMessage:
    """The two item messages: targets plus one :class:`MissionItem` (which holds seq and type)."""

    target_system: int
    target_component: int
    item: MissionItem

    def __post_init__(self) -> None:
        if type(self.target_system) is not int or not 0 <= self.target_system <= 0xFF:  # noqa: E721
            _check_uint(self, "target_system", "u8")
        if type(self.target_component) is not int or not 0 <= self.target_component <= 0xFF:  # noqa: E721
            _check_uint(self, "target_component", "u8")
        if not isinstance(self.item, MissionItem):
            raise MalformedMessage(f"{type(self).__name__}.item: expected a MissionItem, got {self.item!r}")
        if self.item.frame > 0xFF or self.item.mission_type > 0xFF or self.item.autocontinue > 0xFF:
            raise MalformedMessage(f"{type(self).__name__}: item {self.item.seq} has a field wider than 8 bits")

    @property
    def seq(self) -> int:
        return self.item.seq

    @property
    def mission_type(self) -> int:
        return self.item.mission_type


@dataclass(frozen=True, slots=True)
class MissionItemInt(_ItemMessage):
    """``MISSION_ITEM_INT`` (73): one item, positions as integers."""


@dataclass(frozen=True, slots=True)
class MissionItemFloat(_ItemMessage):
    """``MISSION_ITEM`` (39, deprecated): the float form, converted to/from a :class:`MissionItem`.

    Global frames carry degrees (float) on the wire, local frames metres (the
    ``MISSION_ITEM_INT`` form is metres × 1e4), ``MAV_FRAME_MISSION`` unscaled values.
    """


@dataclass(frozen=True, slots=True)
@_validated({**_TARGETS, "type": "u8", "mission_type": "u8", "opaque_id": "u32"})
class MissionAck:
    """``MISSION_ACK`` (47): ends a transfer; ``type`` is a :class:`MissionResult` value."""

    target_system: int
    target_component: int
    type: int
    mission_type: int = 0
    opaque_id: int = 0

    @property
    def result(self) -> MissionResult | int:
        """``type`` as a :class:`MissionResult` when it is a known value, else the raw int."""
        try:
            return MissionResult(self.type)
        except ValueError:
            return self.type


@dataclass(frozen=True, slots=True)
@_validated({**_TARGETS, "start_index": "i16", "end_index": "i16", "mission_type": "u8"})
class MissionWritePartialList:
    """``MISSION_WRITE_PARTIAL_LIST`` (38): replaces items ``start_index`` to ``end_index`` of a stored plan
    (ArduPilot only, :mod:`gateway.rehover`); the vehicle then requests them as in an upload."""

    target_system: int
    target_component: int
    start_index: int
    end_index: int
    mission_type: int = 0


@dataclass(frozen=True, slots=True)
@_validated({**_TARGETS, "mission_type": "u8"})
class MissionClearAll:
    """``MISSION_CLEAR_ALL`` (45): deletes one plan type (255 = all)."""

    target_system: int
    target_component: int
    mission_type: int = 0


@dataclass(frozen=True, slots=True)
@_validated({**_TARGETS, "seq": "u16"})
class MissionSetCurrent:
    """``MISSION_SET_CURRENT`` (41, deprecated for ``MAV_CMD_DO_SET_MISSION_CURRENT``)."""

    target_system: int
    target_component: int
    seq: int


@dataclass(frozen=True, slots=True)
@_validated({"seq": "u16", "total": "u16", "mission_state": "u8", "mission_mode": "u8",
             "mission_id": "u32", "fence_id": "u32", "rally_points_id": "u32"})
class MissionCurrent:
    """``MISSION_CURRENT`` (42): streamed by the vehicle, with the on-vehicle plan ids."""

    seq: int
    total: int = 0
    mission_state: int = 0
    mission_mode: int = 0
    mission_id: int = 0
    fence_id: int = 0
    rally_points_id: int = 0


@dataclass(frozen=True, slots=True)
@_validated({"seq": "u16"})
class MissionItemReached:
    """``MISSION_ITEM_REACHED`` (46)."""

    seq: int


def _check_param_id(msg: Any) -> None:
    value = msg.param_id
    if not isinstance(value, str) or not value.isascii() or len(value) > PARAM_ID_LEN or "\0" in value:
        raise MalformedMessage(f"{type(msg).__name__}.param_id: {value!r} is not a parameter name of at most "
                               f"{PARAM_ID_LEN} ASCII characters")


def _check_index(msg: Any) -> None:
    value = msg.param_index
    if isinstance(value, bool) or not isinstance(value, int) or not -1 <= value <= 0x7FFF:
        raise MalformedMessage(f"{type(msg).__name__}.param_index: {value!r} is not -1 or an index in 0..32767")


@dataclass(frozen=True, slots=True)
class ParamRequestRead:
    """``PARAM_REQUEST_READ`` (20): one parameter by name (``param_index`` -1) or by index."""

    target_system: int
    target_component: int
    param_id: str
    param_index: int = -1

    def __post_init__(self) -> None:
        _check_uint(self, "target_system", "u8")
        _check_uint(self, "target_component", "u8")
        _check_param_id(self)
        _check_index(self)


@dataclass(frozen=True, slots=True)
@_validated(_TARGETS)
class ParamRequestList:
    """``PARAM_REQUEST_LIST`` (21): every parameter, streamed as ``PARAM_VALUE``."""

    target_system: int
    target_component: int


@dataclass(frozen=True, slots=True)
class ParamSet:
    """``PARAM_SET`` (23): ``value_bits`` are the raw bytes of ``param_value`` (see the module docstring)."""

    target_system: int
    target_component: int
    param_id: str
    value_bits: int
    param_type: int

    def __post_init__(self) -> None:
        _check_uint(self, "target_system", "u8")
        _check_uint(self, "target_component", "u8")
        _check_param_id(self)
        _check_uint(self, "value_bits", "u32")
        _check_uint(self, "param_type", "u8")


@dataclass(frozen=True, slots=True)
class ParamValue:
    """``PARAM_VALUE`` (22): one parameter; ``param_index`` 65535 is -1 (not an answer by index)."""

    param_id: str
    value_bits: int
    param_type: int
    param_count: int
    param_index: int

    def __post_init__(self) -> None:
        _check_param_id(self)
        _check_uint(self, "value_bits", "u32")
        _check_uint(self, "param_type", "u8")
        _check_uint(self, "param_count", "u16")
        _check_uint(self, "param_index", "u16")


@dataclass(frozen=True, slots=True)
class ParamErrorMessage:
    """``PARAM_ERROR`` (345): PX4's answer to a read or set of a parameter it does not have."""

    target_system: int
    target_component: int
    param_id: str
    param_index: int
    error: int

    def __post_init__(self) -> None:
        _check_uint(self, "target_system", "u8")
        _check_uint(self, "target_component", "u8")
        _check_param_id(self)
        _check_index(self)
        _check_uint(self, "error", "u8")


@dataclass(frozen=True, slots=True)
@_validated({"type": "u8", "autopilot": "u8", "base_mode": "u8", "custom_mode": "u32",
             "system_status": "u8", "mavlink_version": "u8"})
class Heartbeat:
    """``HEARTBEAT`` (0): ``type`` is ``MAV_TYPE``, ``autopilot`` is ``MAV_AUTOPILOT``."""

    type: int
    autopilot: int
    base_mode: int = 0
    custom_mode: int = 0
    system_status: int = 0
    mavlink_version: int = 3


@dataclass(frozen=True, slots=True)
@_validated({**_TARGETS, "command": "u16", "confirmation": "u8"})
class CommandLong:
    """``COMMAND_LONG`` (76): a ``MAV_CMD`` with seven float parameters; ``confirmation`` counts resends."""

    target_system: int
    target_component: int
    command: int
    confirmation: int = 0
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    param5: float = 0.0
    param6: float = 0.0
    param7: float = 0.0


@dataclass(frozen=True, slots=True)
@_validated({"command": "u16", "result": "u8", "target_system": "u8", "target_component": "u8"})
class CommandAck:
    """``COMMAND_ACK`` (77): ``result`` is ``MAV_RESULT`` (0 accepted, 1 temporarily rejected, 2 denied,
    3 unsupported, 4 failed, 5 in progress)."""

    command: int
    result: int
    progress: int = 0
    result_param2: int = 0
    target_system: int = 0
    target_component: int = 0


@dataclass(frozen=True, slots=True)
class SystemTime:
    """``SYSTEM_TIME`` (2): the vehicle's UTC clock (``time_unix_usec``, 0 when it has none) and its boot time."""

    time_unix_usec: int
    time_boot_ms: int = 0


_INT64 = (-2**63, 2**63 - 1)


@dataclass(frozen=True, slots=True)
class Timesync:
    """``TIMESYNC`` (111): ``tc1`` 0 is a request stamped ``ts1`` by its sender; an answer echoes ``ts1`` and
    carries the answerer's clock in ``tc1`` (nanoseconds; ArduPilot and PX4 use their boot clock)."""

    tc1: int
    ts1: int

    def __post_init__(self) -> None:
        for name in ("tc1", "ts1"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or not _INT64[0] <= value <= _INT64[1]:
                raise MalformedMessage(f"Timesync.{name}: {value!r} is not a signed 64-bit integer")


#: The largest latitude and longitude in degrees × 1e7 (the unit of MAVLink's int32 positions).
_LAT_E7, _LON_E7 = 900_000_000, 1_800_000_000


def _check_position(msg: Any, lat: str, lon: str) -> None:
    for name, limit in ((lat, _LAT_E7), (lon, _LON_E7)):
        value = getattr(msg, name)
        if isinstance(value, bool) or not isinstance(value, int) or not -limit <= value <= limit:
            raise MalformedMessage(f"{type(msg).__name__}.{name}: {value!r} is not degrees × 1e7 within "
                                   f"±{limit // 10**7}")


@dataclass(frozen=True, slots=True)
class HomePosition:
    """``HOME_POSITION`` (242): the vehicle's home, degrees × 1e7 and millimetres AMSL (the fields read;
    the local position and approach vector are sent as zeros)."""

    latitude: int
    longitude: int
    altitude: int = 0

    def __post_init__(self) -> None:
        _check_position(self, "latitude", "longitude")


@dataclass(frozen=True, slots=True)
@_validated({"time_boot_ms": "u32", "lat": "i32", "lon": "i32", "alt": "i32", "relative_alt": "i32",
             "vx": "i16", "vy": "i16", "vz": "i16", "hdg": "u16"}, lambda m: _check_position(m, "lat", "lon"))
class GlobalPositionInt:
    """``GLOBAL_POSITION_INT`` (33): position (1e-7 degrees; altitude above sea level and above home,
    mm), velocity north, east, down (cm/s) and heading (cdeg, 65535 unknown) at ``time_boot_ms``."""

    time_boot_ms: int
    lat: int
    lon: int
    alt: int = 0
    relative_alt: int = 0
    vx: int = 0
    vy: int = 0
    vz: int = 0
    hdg: int = 0xFFFF


@dataclass(frozen=True, slots=True)
@_validated({"vtol_state": "u8", "landed_state": "u8"})
class ExtendedSysState:
    """``EXTENDED_SYS_STATE`` (245): ``landed_state`` is ``MAV_LANDED_STATE`` (1 on the ground, 2 in the
    air, 3 taking off, 4 landing)."""

    vtol_state: int
    landed_state: int


@dataclass(frozen=True, slots=True)
@_validated({"voltage_battery": "u16", "current_battery": "i16", "battery_remaining": "i8"})
class SysStatus:
    """``SYS_STATUS`` (1), its battery fields: voltage (mV, UINT16_MAX unknown), current (cA, -1 unknown) and
    the remaining charge (%, -1 unknown); the sensor bits and link counters are sent as zeros."""

    voltage_battery: int = 0xFFFF
    current_battery: int = -1
    battery_remaining: int = -1


#: Longest STATUSTEXT text: 50 bytes of UTF-8 in one message.
STATUSTEXT_MAX = 50


@dataclass(frozen=True, slots=True)
class StatusText:
    """``STATUSTEXT`` (253): ``severity`` is ``MAV_SEVERITY`` (0 emergency .. 7 debug)."""

    severity: int
    text: str
    id: int = 0
    chunk_seq: int = 0

    def __post_init__(self) -> None:
        _check_uint(self, "severity", "u8")
        _check_uint(self, "id", "u16")
        _check_uint(self, "chunk_seq", "u8")
        if not isinstance(self.text, str) or len(self.text.encode("utf-8")) > STATUSTEXT_MAX:
            raise MalformedMessage(f"StatusText.text: {self.text!r} is not a string of at most "
                                   f"{STATUSTEXT_MAX} UTF-8 bytes")


Message = Union[MissionCount, MissionRequestList, MissionRequest, MissionRequestInt, MissionItemInt,
                MissionItemFloat, MissionAck, MissionWritePartialList, MissionClearAll, MissionSetCurrent,
                MissionCurrent, MissionItemReached, Heartbeat, StatusText, ParamRequestRead, ParamRequestList, ParamSet,
                ParamValue, ParamErrorMessage, CommandLong, CommandAck, SystemTime, Timesync, HomePosition,
                GlobalPositionInt, ExtendedSysState, SysStatus]

#: Messages that carry a ``mission_type`` (the ground side checks it on every one).
TYPED_MESSAGES = (MissionCount, MissionRequestList, MissionRequest, MissionRequestInt,
                  MissionItemInt, MissionItemFloat, MissionAck, MissionWritePartialList, MissionClearAll)


# --- MISSION_ITEM (float) <-> MissionItem ---------------------------------------------------

def _float_xy_scale(frame: int) -> float:
    """Factor from MISSION_ITEM's float x/y to MISSION_ITEM_INT's integer x/y for a frame."""
    if frame in GLOBAL_FRAMES:
        return 1e7
    if frame == Frame.MISSION:
        return 1.0
    return 1e4


def _item_from_float(m: Any) -> MissionItem:
    scale = _float_xy_scale(m.frame)
    x, y = (0 if not math.isfinite(v) else min(max(int(round(v * scale)), INT32_MIN), INT32_MAX)
            for v in (m.x, m.y))
    return MissionItem(seq=m.seq, frame=m.frame, command=m.command, current=m.current,
                       autocontinue=m.autocontinue, param1=m.param1, param2=m.param2,
                       param3=m.param3, param4=m.param4, x=x, y=y, z=m.z,
                       mission_type=getattr(m, "mission_type", 0))


def _item_args(item: MissionItem) -> tuple:
    return (item.seq, item.frame, item.command, item.current, item.autocontinue,
            item.param1, item.param2, item.param3, item.param4)


# --- encode ----------------------------------------------------------------------------------

def encode(msg: Message, mav: Any) -> Any:
    """The pymavlink message for ``msg``; ``mav`` is a :func:`gateway.dialect.new_mav` instance."""
    wire = _wire_of(msg)
    args = wire.args(msg)
    if wire.bits_at is None:
        return wire.cls(*args)
    # pymavlink would pack param_value through a Python float: give it the exact payload instead.
    payload = wire.packer.pack(*wire.order(args))
    values = list(args)
    values[wire.bits_at] = bits_to_float(args[wire.bits_at])
    pm = wire.cls(*values)
    pm.pack = functools.partial(_pack_payload, pm, payload)
    return pm


def _pack_payload(pm: Any, payload: bytes, mav: Any, force_mavlink1: bool = False) -> bytes:
    return pm._pack(mav, pm.crc_extra, payload, force_mavlink1=force_mavlink1)


def bits_to_float(bits: int) -> float:
    """The float32 whose bytes are ``bits`` (a signalling NaN comes back quieted: display only)."""
    return struct.unpack("<f", bits.to_bytes(4, "little"))[0]


def frame(msg: Message, mav: Any) -> bytes:
    """``msg`` as one unsigned MAVLink 2 frame from ``mav`` (its next sequence number, which it
    takes): the bytes pymavlink's ``mav.send(encode(msg, mav))`` writes, without building a
    pymavlink message (the per-message cost of a transfer). Signing needs ``mav.send``."""
    wire = _wire_of(msg)
    payload = wire.packer.pack(*wire.order(wire.args(msg))).rstrip(b"\0") or b"\0"
    seq = mav.seq
    mav.seq = (seq + 1) & 0xFF
    return dialect.frame(wire.cls, payload, seq, mav.srcSystem, mav.srcComponent)


def name_of(msg: Message) -> str:
    """The MAVLink name of ``msg``'s type (``MISSION_ITEM_INT``), as pymavlink's ``get_type()`` says it."""
    return _wire_of(msg).cls.msgname


class _Wire(NamedTuple):
    """How one message class goes on the wire: its pymavlink class, its field values in the
    class's declared order, the permutation to the payload's (size-sorted) order, the struct
    that packs the payload, and which declared field (if any) travels as raw float bits."""

    cls: type
    args: Callable[[Any], tuple]
    order: Callable[[tuple], tuple]
    packer: struct.Struct
    bits_at: int | None


def _wire_of(msg: Message) -> _Wire:
    try:
        return _WIRE[type(msg)]
    except KeyError:
        raise TypeError(f"encode: {type(msg).__name__} is not a gateway message") from None


def _item_int_args(m: _ItemMessage) -> tuple:
    item = m.item
    return (m.target_system, m.target_component, *_item_args(item), item.x, item.y, item.z, item.mission_type)


def _item_float_args(m: MissionItemFloat) -> tuple:
    item, scale = m.item, _float_xy_scale(m.item.frame)
    return (m.target_system, m.target_component, *_item_args(item),
            item.x / scale, item.y / scale, item.z, item.mission_type)


#: The float field that travels as raw bits (see the module docstring).
_BITS_FIELD = "param_value"


def _wire(name: str, args: Callable[[Any], tuple]) -> _Wire:
    cls = dialect.mavlink.mavlink_map[getattr(dialect.mavlink, f"MAVLINK_MSG_ID_{name}")]
    order = [cls.fieldnames.index(field) for field in cls.ordered_fieldnames]
    packer, bits_at = _bits_packer(cls)
    pick = operator.itemgetter(*order) if len(order) > 1 else tuple
    if sum(cls.lengths) != len(cls.lengths):   # an array field (HOME_POSITION's q): its values go in one by one
        return _Wire(cls, args, lambda values: tuple(itertools.chain.from_iterable(
            v if isinstance(v, tuple) else (v,) for v in pick(values))), packer, bits_at)
    return _Wire(cls, args, pick, packer, bits_at)


def _bits_packer(cls: type) -> tuple[struct.Struct, int | None]:
    """The payload struct of ``cls``, with ``uint32`` in place of its ``param_value`` float (same
    bytes, no float conversion), and that field's declared position; else pymavlink's own."""
    if _BITS_FIELD not in cls.fieldnames:
        return cls.unpacker, None
    tokens = re.findall(r"\d*[a-zA-Z?]", cls.unpacker.format.lstrip("<"))
    at = cls.ordered_fieldnames.index(_BITS_FIELD)
    if tokens[at] != "f":  # pragma: no cover - the dialect's PARAM_VALUE / PARAM_SET carry a float
        raise RuntimeError(f"{cls.msgname}.{_BITS_FIELD} is not a float")
    tokens[at] = "I"
    return struct.Struct("<" + "".join(tokens)), cls.fieldnames.index(_BITS_FIELD)


#: HOME_POSITION's attitude quaternion when none is told (ArduPilot GCS_MAVLINK::send_home_position), and
#: GLOBAL_POSITION_INT's heading when unknown (UINT16_MAX, common.xml).
_NO_ROTATION = (1.0, 0.0, 0.0, 0.0)


def _ascii(text: str) -> bytes:
    return text.encode("ascii")


_WIRE: dict[type, _Wire] = {
    MissionCount: _wire("MISSION_COUNT", lambda m: (
        m.target_system, m.target_component, m.count, m.mission_type, m.opaque_id)),
    MissionRequestList: _wire("MISSION_REQUEST_LIST", lambda m: (
        m.target_system, m.target_component, m.mission_type)),
    MissionRequest: _wire("MISSION_REQUEST", lambda m: (
        m.target_system, m.target_component, m.seq, m.mission_type)),
    MissionRequestInt: _wire("MISSION_REQUEST_INT", lambda m: (
        m.target_system, m.target_component, m.seq, m.mission_type)),
    MissionItemInt: _wire("MISSION_ITEM_INT", _item_int_args),
    MissionItemFloat: _wire("MISSION_ITEM", _item_float_args),
    MissionAck: _wire("MISSION_ACK", lambda m: (
        m.target_system, m.target_component, m.type, m.mission_type, m.opaque_id)),
    MissionWritePartialList: _wire("MISSION_WRITE_PARTIAL_LIST", lambda m: (
        m.target_system, m.target_component, m.start_index, m.end_index, m.mission_type)),
    MissionClearAll: _wire("MISSION_CLEAR_ALL", lambda m: (
        m.target_system, m.target_component, m.mission_type)),
    MissionSetCurrent: _wire("MISSION_SET_CURRENT", lambda m: (m.target_system, m.target_component, m.seq)),
    MissionCurrent: _wire("MISSION_CURRENT", lambda m: (
        m.seq, m.total, m.mission_state, m.mission_mode, m.mission_id, m.fence_id, m.rally_points_id)),
    MissionItemReached: _wire("MISSION_ITEM_REACHED", lambda m: (m.seq,)),
    Heartbeat: _wire("HEARTBEAT", lambda m: (
        m.type, m.autopilot, m.base_mode, m.custom_mode, m.system_status, m.mavlink_version)),
    StatusText: _wire("STATUSTEXT", lambda m: (m.severity, m.text.encode("utf-8"), m.id, m.chunk_seq)),
    ParamRequestRead: _wire("PARAM_REQUEST_READ", lambda m: (
        m.target_system, m.target_component, _ascii(m.param_id), m.param_index)),
    ParamRequestList: _wire("PARAM_REQUEST_LIST", lambda m: (m.target_system, m.target_component)),
    ParamSet: _wire("PARAM_SET", lambda m: (
        m.target_system, m.target_component, _ascii(m.param_id), m.value_bits, m.param_type)),
    ParamValue: _wire("PARAM_VALUE", lambda m: (
        _ascii(m.param_id), m.value_bits, m.param_type, m.param_count, m.param_index)),
    ParamErrorMessage: _wire("PARAM_ERROR", lambda m: (
        m.target_system, m.target_component, _ascii(m.param_id), m.param_index, m.error)),
    CommandLong: _wire("COMMAND_LONG", lambda m: (
        m.target_system, m.target_component, m.command, m.confirmation, m.param1, m.param2, m.param3, m.param4,
        m.param5, m.param6, m.param7)),
    CommandAck: _wire("COMMAND_ACK", lambda m: (
        m.command, m.result, m.progress, m.result_param2, m.target_system, m.target_component)),
    SystemTime: _wire("SYSTEM_TIME", lambda m: (m.time_unix_usec, m.time_boot_ms)),
    Timesync: _wire("TIMESYNC", lambda m: (m.tc1, m.ts1)),
    HomePosition: _wire("HOME_POSITION", lambda m: (
        m.latitude, m.longitude, m.altitude, 0.0, 0.0, 0.0, _NO_ROTATION, 0.0, 0.0, 0.0, 0)),
    GlobalPositionInt: _wire("GLOBAL_POSITION_INT", lambda m: (
        m.time_boot_ms, m.lat, m.lon, m.alt, m.relative_alt, m.vx, m.vy, m.vz, m.hdg)),
    ExtendedSysState: _wire("EXTENDED_SYS_STATE", lambda m: (m.vtol_state, m.landed_state)),
    SysStatus: _wire("SYS_STATUS", lambda m: (
        0, 0, 0, 0, m.voltage_battery, m.current_battery, m.battery_remaining, 0, 0, 0, 0, 0, 0, 0, 0, 0)),
}


# --- decode ----------------------------------------------------------------------------------

def _by_fields(cls: type) -> Callable[[Any], Any]:
    """Decoder that copies the dataclass's fields by name (absent extensions default to 0)."""
    names = [f.name for f in fields(cls)]
    every_field = operator.attrgetter(*names) if len(names) > 1 else (lambda m: (getattr(m, names[0]),))

    def decoder(m: Any) -> Any:
        try:
            return cls(*every_field(m))
        except AttributeError:  # a message of an older dialect, without the extensions
            return cls(*(getattr(m, name, 0) for name in names))
    decoder.message_class = cls  # type: ignore[attr-defined]  # lets decode_frame copy by position
    return decoder


def _item_int(m: Any) -> MissionItem:
    return MissionItem(seq=m.seq, frame=m.frame, command=m.command, current=m.current,
                       autocontinue=m.autocontinue, param1=m.param1, param2=m.param2,
                       param3=m.param3, param4=m.param4, x=m.x, y=m.y, z=m.z,
                       mission_type=getattr(m, "mission_type", 0))


def _statustext(m: Any) -> StatusText:
    text = m.text if isinstance(m.text, str) else bytes(m.text).decode("utf-8", "replace")
    return StatusText(m.severity, text.rstrip("\x00")[:STATUSTEXT_MAX],
                      getattr(m, "id", 0), getattr(m, "chunk_seq", 0))


def _text16(value: str | bytes) -> str:
    """A ``char[16]`` parameter name as pymavlink or a raw unpack gives it, up to its first NUL."""
    if isinstance(value, (bytes, bytearray)):
        value = bytes(value).split(b"\0", 1)[0].decode("ascii", "replace")
    return value.split("\0", 1)[0]


def _payload_bits(m: Any) -> int:
    """The raw bytes of the first payload field (``param_value``, a float, sorts first) of a
    message pymavlink parsed, read from its frame (pymavlink's float may have quieted a NaN)."""
    frame_bytes = bytes(m.get_msgbuf())
    header = 10 if frame_bytes[0] == MAVLINK2_MAGIC else 6
    payload = frame_bytes[header:header + frame_bytes[1]]
    return int.from_bytes(payload[:4].ljust(4, b"\0"), "little")


def _param_value(m: Any) -> ParamValue:
    return ParamValue(_text16(m.param_id), _payload_bits(m), m.param_type, m.param_count, m.param_index)


def _param_set(m: Any) -> ParamSet:
    return ParamSet(m.target_system, m.target_component, _text16(m.param_id), _payload_bits(m), m.param_type)


MAVLINK2_MAGIC = 0xFD
#: What a MAVLink 2 frame holds beyond its payload: a 10-byte header and a 2-byte checksum (unsigned).
MAVLINK2_FRAME_OVERHEAD = 12


def one_unsigned_frame(data: bytes) -> bool:
    """Whether a datagram is exactly one whole unsigned MAVLink 2 frame, which :func:`decode_frame`
    reads without pymavlink's stream parser (the usual datagram of a link without signing)."""
    return (len(data) > 2 and data[0] == MAVLINK2_MAGIC and not data[2]
            and len(data) == MAVLINK2_FRAME_OVERHEAD + data[1])

#: Builders from a raw unpack (the bits packer's tuple, in payload order) for decode_frame.
_RAW_BUILDERS: dict[str, Callable[[tuple], Any]] = {
    "PARAM_VALUE": lambda t: ParamValue(_text16(t[3]), t[0], t[4], t[1], t[2]),
    "PARAM_SET": lambda t: ParamSet(t[1], t[2], _text16(t[3]), t[0], t[4]),
}

_DECODERS: dict[str, Callable[[Any], Any]] = {
    "MISSION_COUNT": _by_fields(MissionCount),
    "MISSION_REQUEST_LIST": _by_fields(MissionRequestList),
    "MISSION_REQUEST": _by_fields(MissionRequest),
    "MISSION_REQUEST_INT": _by_fields(MissionRequestInt),
    "MISSION_ITEM_INT": lambda m: MissionItemInt(m.target_system, m.target_component, _item_int(m)),
    "MISSION_ITEM": lambda m: MissionItemFloat(m.target_system, m.target_component, _item_from_float(m)),
    "MISSION_ACK": _by_fields(MissionAck),
    "MISSION_WRITE_PARTIAL_LIST": _by_fields(MissionWritePartialList),
    "MISSION_CLEAR_ALL": _by_fields(MissionClearAll),
    "MISSION_SET_CURRENT": _by_fields(MissionSetCurrent),
    "MISSION_CURRENT": _by_fields(MissionCurrent),
    "MISSION_ITEM_REACHED": _by_fields(MissionItemReached),
    "HEARTBEAT": _by_fields(Heartbeat),
    "STATUSTEXT": _statustext,
    "PARAM_REQUEST_READ": lambda m: ParamRequestRead(m.target_system, m.target_component, _text16(m.param_id),
                                                     m.param_index),
    "PARAM_REQUEST_LIST": _by_fields(ParamRequestList),
    "PARAM_SET": _param_set,
    "PARAM_VALUE": _param_value,
    "COMMAND_LONG": _by_fields(CommandLong),
    "COMMAND_ACK": _by_fields(CommandAck),
    "SYSTEM_TIME": _by_fields(SystemTime),
    "TIMESYNC": _by_fields(Timesync),
    "HOME_POSITION": _by_fields(HomePosition),
    "GLOBAL_POSITION_INT": _by_fields(GlobalPositionInt),
    "EXTENDED_SYS_STATE": _by_fields(ExtendedSysState),
    "SYS_STATUS": _by_fields(SysStatus),
    "PARAM_ERROR": lambda m: ParamErrorMessage(m.target_system, m.target_component, _text16(m.param_id),
                                               m.param_index, m.error),
}


def decode(m: Any) -> tuple[Address, Message] | None:
    """``(source, message)`` for a received pymavlink message, ``None`` for one we do not model.

    Raises :class:`~gateway.errors.MalformedMessage` when the message's fields cannot
    exist (e.g. an item with ``current=2``); the caller drops it or answers with an error.
    """
    decoder = _DECODERS.get(m.get_type())
    if decoder is None:
        return None
    return _decoded(decoder, m, m.get_type(), Address(m.get_srcSystem(), m.get_srcComponent()))


def decode_frame(data: bytes) -> tuple[Address, Message] | None:
    """``(source, message)`` for one whole unsigned MAVLink 2 frame, as :func:`decode` gives for
    pymavlink's reading of it; ``None`` for a type we do not model or a bad CRC. The lean path
    for the few types a transfer receives: no pymavlink message is built."""
    source = _FRAME_SOURCE.unpack_from(data, 5)
    msg_id = data[7] | data[8] << 8 | data[9] << 16
    wire = _FRAME_DECODERS.get(msg_id)
    if wire is None:
        return None
    name, cls, unpacker, build = wire
    end = 10 + data[1]
    if dialect.crc(data, end, cls.crc_extra) != data[end] | data[end + 1] << 8:
        return None
    size = unpacker.size
    payload = data[10:end]
    if len(payload) != size:
        payload = payload[:size].ljust(size, b"\0")
    return _decoded(build, unpacker.unpack(payload), name, Address(*source))


def _decoded(decoder: Callable[[Any], Any], m: Any, name: str, source: Address) -> tuple[Address, Message]:
    try:
        return source, decoder(m)
    except MissionValueError as exc:
        raise MalformedMessage(f"{name} from system {source.system}: {exc}") from exc


_FRAME_SOURCE = struct.Struct("<BB")


def _frame_decoders() -> dict[int, tuple]:
    """Per message id we model: its name, its pymavlink class, and what builds our message
    from the unpacked payload (plain fields by position, the rest through a view for the decoder)."""
    table = {}
    for name, decoder in _DECODERS.items():
        cls = dialect.mavlink.mavlink_map[getattr(dialect.mavlink, f"MAVLINK_MSG_ID_{name}")]
        raw = _RAW_BUILDERS.get(name)
        unpacker = _bits_packer(cls)[0]
        table[cls.id] = (name, cls, unpacker, raw or _builder(cls, decoder))
    return table


def _builder(cls: type, decoder: Callable[[Any], Any]) -> Callable[[tuple], Any]:
    message_class = getattr(decoder, "message_class", None)
    if message_class is None:
        if sum(cls.lengths) != len(cls.lengths):  # pragma: no cover - no arrays in the types viewed whole
            raise RuntimeError(f"{cls.msgname}: array fields need pymavlink's decoder")
        view = _fields_view(cls)
        return lambda t: decoder(view(t))
    # where each field starts in the unpacked payload: an array field takes one place per value
    starts = dict(zip(cls.ordered_fieldnames, itertools.accumulate(cls.lengths, initial=0)))
    if any(cls.lengths[cls.ordered_fieldnames.index(f.name)] > 1 for f in fields(message_class)):
        raise RuntimeError(f"{cls.msgname}: array fields need pymavlink's decoder")  # pragma: no cover
    where = [starts[f.name] for f in fields(message_class)]
    positional = operator.itemgetter(*where) if len(where) > 1 else (lambda t: (t[where[0]],))
    return lambda t: message_class(*positional(t))


def _fields_view(cls: type) -> Callable[[tuple], Any]:
    """What a decoder reads a payload's unpacked fields through: a named tuple of them, or for
    a type with text (STATUSTEXT) the pymavlink message itself, which decodes text its own way."""
    if "s" not in cls.unpacker.format:
        return collections.namedtuple(f"{cls.msgname}_fields", cls.ordered_fieldnames)._make
    declared = [cls.ordered_fieldnames.index(name) for name in cls.fieldnames]
    return lambda t: cls(*(t[i].rstrip(b"\0") if isinstance(t[i], bytes) else t[i] for i in declared))


_FRAME_DECODERS = _frame_decoders()
