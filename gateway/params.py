"""Sans-IO ground side of the MAVLink parameter protocol: read one, read all, set with read-back.

The machines have the shape of :mod:`gateway.protocol`'s: ``start(now)``,
``receive(source, msg, now)`` and ``on_timeout(now)`` return the messages to send,
``next_deadline()`` says when to call ``on_timeout``, and ``outcome`` (a
:class:`ParamOutcome`) is set when the machine is done. They do no I/O and read no
clock, so :func:`gateway.link.drive` runs them next to the mission transfers and the
tests drive them with a fake clock.

The protocol (mavlink.io, "Parameter Protocol") leaves timeouts and retries to the
ground station; :class:`ParamTiming` takes them from the two reference clients:

* :class:`ReadParam`: ``PARAM_REQUEST_READ`` by name or index, re-sent after ``reply``
  seconds up to ``retries`` times (QGroundControl ``ParameterManager::_waitingParamTimeout``,
  ``_maxReadWriteRetry`` 5; MAVSDK ``MavlinkParameterClient::receive_timeout``,
  ``retries_to_do`` 5). ArduPilot answers nothing for a name it does not have
  (``GCS_MAVLINK::param_io_timer``); PX4 answers ``PARAM_ERROR`` ``DOES_NOT_EXIST``
  (``MavlinkParametersManager::handle_message``), which ends the read at once.
* :class:`ReadAll`: ``PARAM_REQUEST_LIST`` (re-sent while no ``PARAM_VALUE`` comes), then the
  stream; once it has been silent for ``stall`` seconds every index still missing is
  asked for by ``PARAM_REQUEST_READ``, ``batch`` at a time, the next one as each arrives, each
  index at most ``retries`` times (QGroundControl ``_fillIndexBatchQueue``, batches of 10,
  ``_maxInitialLoadRetrySingleParam`` 5; MAVSDK re-requests ``next_missing_index`` after its
  timeout). ``PARAM_VALUE`` with index 65535 (-1) is not part of the list: PX4's
  ``_HASH_CHECK`` and ArduPilot's unrequested updates, which QGroundControl skips too.
* :class:`SetParam`: reads the parameter first to learn its type (PX4 ignores a ``PARAM_SET``
  whose ``param_type`` differs from the stored one; MAVSDK reads first for the same reason),
  sends ``PARAM_SET`` until the vehicle's ``PARAM_VALUE`` shows the new value (another value is
  a stale answer or a refusal: MAVSDK sends again, and so do we, within the retries), then reads
  it back once more.

Values travel per flavour (:class:`Encoding`): the spec and PX4 copy an integer's bytes
into the float field (``MavlinkParametersManager::send_param`` ``memcpy``s an ``INT32``),
ArduPilot converts it to a float (``GCS_MAVLINK::queued_param_send`` sends
``AP_Param::cast_to_float``; ``handle_param_set`` reads the float back through
``AP_Param::set_float``), as MAVSDK's ``ParamValue::Conversion::Cast`` / ``Bitwise`` do.
"""

from __future__ import annotations

import enum
import math
import struct
from dataclasses import dataclass
from typing import ClassVar, Union

from gateway.errors import GatewayInputError, LocalProtocolError
from gateway.messages import (PARAM_ID_LEN, Address, Message, ParamError, ParamErrorMessage,
                              ParamRequestList, ParamRequestRead, ParamSet, ParamType, ParamValue)
from gateway.options import PARAM_REPLY_S, PARAM_RETRIES, PARAM_STALL_S
from gateway.protocol import GCS_ADDRESS
from missions.items import Flavour

Value = Union[int, float]

#: ``param_index`` of a ``PARAM_VALUE`` that is not an answer by index (-1 as uint16).
NO_INDEX = 0xFFFF

_INT_FORMATS = {ParamType.UINT8: "<B", ParamType.INT8: "<b", ParamType.UINT16: "<H",
                ParamType.INT16: "<h", ParamType.UINT32: "<I", ParamType.INT32: "<i"}
_FLOAT32_MAX = 3.4028234663852886e38
#: Largest integer a float32 holds exactly (ArduPilot's C cast is exact up to here).
_FLOAT32_EXACT = 2**24


class Encoding(enum.Enum):
    """How an integer parameter travels in the float ``param_value`` field."""

    BYTEWISE = "byte-wise"  # the spec, PX4 (MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE)
    C_CAST = "C cast"       # ArduPilot (MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST)

    @classmethod
    def for_flavour(cls, flavour: Flavour) -> "Encoding":
        """ArduPilot casts, everybody else copies bytes (MAVSDK decides by autopilot the same way)."""
        return cls.C_CAST if flavour is Flavour.ARDUPILOT else cls.BYTEWISE


def value_type(value: int) -> ParamType:
    """A ``MAV_PARAM_TYPE`` that fits in ``param_value`` (4 bytes), or :class:`GatewayInputError`."""
    try:
        kind = ParamType(value)
    except ValueError:
        raise GatewayInputError(f"parameter type {value!r} is not a MAV_PARAM_TYPE") from None
    if kind not in _INT_FORMATS and kind is not ParamType.REAL32:
        raise GatewayInputError(f"parameter type {kind.name} does not fit PARAM_VALUE's 4 bytes")
    return kind


def check_name(name: object) -> str:
    """A parameter name: 1 to 16 ASCII characters (``char[16]``)."""
    if not (isinstance(name, str) and 0 < len(name) <= PARAM_ID_LEN and name.isascii()
            and name.isprintable() and name.strip() == name):
        raise GatewayInputError(f"parameter name {name!r} is not 1 to {PARAM_ID_LEN} printable ASCII characters")
    return name


def encode_value(name: str, value: Value, kind: int, encoding: Encoding) -> int:
    """The raw ``param_value`` bits for ``value`` of type ``kind``; refuses a value the type cannot hold."""
    kind = value_type(kind)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise GatewayInputError(f"parameter {name}: {value!r} is not a finite number")
    if kind is ParamType.REAL32:
        if abs(value) > _FLOAT32_MAX:
            raise GatewayInputError(f"parameter {name}: {value!r} is beyond float32")
        return _float_bits(value)
    if not float(value).is_integer():
        raise GatewayInputError(f"parameter {name}: {kind.name} holds integers, not {value!r}")
    fmt = _INT_FORMATS[kind]
    size = struct.calcsize(fmt)
    low, high = (0, 2 ** (8 * size) - 1) if fmt[1].isupper() else (-(2 ** (8 * size - 1)), 2 ** (8 * size - 1) - 1)
    number = int(value)
    if not low <= number <= high:
        raise GatewayInputError(f"parameter {name}: {number} is outside {kind.name} ({low}..{high})")
    if encoding is Encoding.C_CAST:
        if abs(number) > _FLOAT32_EXACT:
            raise GatewayInputError(f"parameter {name}: {number} cannot travel exactly as the float ArduPilot "
                                    f"reads (beyond ±{_FLOAT32_EXACT})")
        return _float_bits(number)
    return int.from_bytes(struct.pack(fmt, number).ljust(4, b"\0"), "little")


def decode_value(bits: int, kind: int, encoding: Encoding) -> Value:
    """The value of ``param_value`` bits: an int for integer types (a float if a C-cast value is not
    whole, so a comparison shows it), a float for ``REAL32``. Raises for types wider than 4 bytes."""
    kind = value_type(kind)
    raw = bits.to_bytes(4, "little")
    if kind is ParamType.REAL32:
        return struct.unpack("<f", raw)[0]
    if encoding is Encoding.C_CAST:
        number = struct.unpack("<f", raw)[0]
        return int(number) if math.isfinite(number) and number.is_integer() else number
    fmt = _INT_FORMATS[kind]
    return struct.unpack(fmt, raw[:struct.calcsize(fmt)])[0]


def same_value(a: Value, b: Value, kind: int) -> bool:
    """Whether two values are the same parameter value: float32 equality for ``REAL32``."""
    if value_type(kind) is ParamType.REAL32:
        x, y = _float32(a), _float32(b)
        return x == y or (math.isnan(x) and math.isnan(y))
    return a == b


def _float_bits(value: float) -> int:
    return int.from_bytes(struct.pack("<f", value), "little")


def _float32(value: float) -> float:
    return struct.unpack("<f", struct.pack("<f", value))[0]


@dataclass(frozen=True, slots=True)
class Parameter:
    """One parameter as the vehicle reported it; ``index`` is None when it did not say (65535)."""

    name: str
    value: Value
    type: ParamType
    index: int | None = None
    count: int | None = None


class ParamResult(enum.Enum):
    """How a parameter operation ended."""

    SUCCESS = "success"
    TIMEOUT = "timeout"
    NOT_FOUND = "no such parameter"
    REFUSED = "the vehicle kept another value"
    INVALID = "value not valid for the parameter's type"
    INCOMPLETE = "parameters missing from the list"
    ERROR = "PARAM_ERROR"

    @property
    def ok(self) -> bool:
        return self is ParamResult.SUCCESS


@dataclass(frozen=True, slots=True)
class ParamOutcome:
    """The end of one operation: ``result``, a readable ``message`` (empty on success), what was read."""

    result: ParamResult
    message: str = ""
    parameters: tuple[Parameter, ...] = ()
    retries: int = 0
    missing: tuple[int, ...] = ()

    @property
    def parameter(self) -> Parameter | None:
        """The one parameter of a read or set (None when there was none)."""
        return self.parameters[0] if len(self.parameters) == 1 else None


@dataclass(frozen=True, slots=True)
class ParamTiming:
    """Timeouts (seconds) and retries of the parameter protocol on one link (see the module docstring).

    ``reply`` waits for the answer to a request (MAVSDK: 0.5 s, 1.5 s for the list; QGroundControl
    3 s, 5 s for the list); ``stall`` is the silence that ends the list stream (MAVSDK 1.5 s,
    QGroundControl 3 s); ``retries`` per request and per missing index (both: 5); ``batch`` missing
    indices asked for at a time (QGroundControl: 10).
    """

    reply: float = PARAM_REPLY_S
    stall: float = PARAM_STALL_S
    retries: int = PARAM_RETRIES
    batch: int = 10

    def __post_init__(self) -> None:
        for name in ("reply", "stall"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0:
                raise GatewayInputError(f"parameter timing {name}: {value!r} is not a positive number of seconds")
        for name, least in (("retries", 0), ("batch", 1)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < least:
                raise GatewayInputError(f"parameter timing {name}: {value!r} is not an integer of at least {least}")


def _plural(n: int, word: str, words: str) -> str:
    return f"{n} {word if n == 1 else words}"


class _ParamMachine:
    """Addressing, one timer, retries and the outcome; subclasses handle ``PARAM_VALUE``/``PARAM_ERROR``."""

    OPERATION: ClassVar[str] = ""

    def __init__(self, *, vehicle: Address, own: Address = GCS_ADDRESS, encoding: Encoding = Encoding.BYTEWISE,
                 timing: ParamTiming = ParamTiming(), drone: str | None = None) -> None:
        if not isinstance(encoding, Encoding):
            raise GatewayInputError(f"parameter encoding {encoding!r} is not an Encoding")
        self.vehicle, self.own, self.encoding, self.timing = Address(*vehicle), Address(*own), encoding, timing
        self.drone = drone or f"system {self.vehicle.system}"
        self.outcome: ParamOutcome | None = None
        self.retries = 0
        self._tries = 0
        self._started = False
        self._deadline: float | None = None

    @property
    def done(self) -> bool:
        return self.outcome is not None

    def start(self, now: float) -> list[Message]:
        if self._started:
            raise LocalProtocolError(f"{self.OPERATION} of {self.drone} already started")
        self._started = True
        return self._first(now)

    def receive(self, source: Address, msg: Message, now: float) -> list[Message]:
        if not self._started:
            raise LocalProtocolError(f"receive: the {self.OPERATION} of {self.drone} has not started")
        if self.done or source != self.vehicle:
            return []
        if isinstance(msg, ParamValue):
            return self._on_value(msg, now)
        if isinstance(msg, ParamErrorMessage) and msg.target_system in (0, self.own.system) \
                and msg.target_component in (0, self.own.component):
            return self._on_error(msg, now)
        return []

    def next_deadline(self) -> float | None:
        return None if self.done else self._deadline

    def on_timeout(self, now: float) -> list[Message]:
        if not self._started:
            raise LocalProtocolError(f"on_timeout: the {self.OPERATION} of {self.drone} has not started")
        if self.done or self._deadline is None or now < self._deadline:
            return []
        return self._expired(now)

    # --- helpers -----------------------------------------------------------------------------

    def _arm(self, now: float, seconds: float, *, new_step: bool = False) -> None:
        if new_step:
            self._tries = 0
        self._deadline = now + seconds

    def _again(self, now: float, send: list[Message]) -> list[Message] | None:
        """Spend one retry and send ``send`` again; None when the retries are spent."""
        if self._tries >= self.timing.retries:
            return None
        self._tries += 1
        self.retries += 1
        self._arm(now, self.timing.reply)
        return send

    def _finish(self, result: ParamResult, message: str = "", parameters: tuple[Parameter, ...] = (),
                missing: tuple[int, ...] = ()) -> list[Message]:
        self.outcome = ParamOutcome(result, message, parameters, self.retries, missing)
        self._deadline = None
        return []

    def _parameter(self, msg: ParamValue) -> Parameter | None:
        """The reported parameter, or None for a type no 4-byte field carries (not one we asked for)."""
        try:
            value = decode_value(msg.value_bits, msg.param_type, self.encoding)
        except GatewayInputError:
            return None
        index = None if msg.param_index == NO_INDEX else msg.param_index
        return Parameter(msg.param_id, value, ParamType(msg.param_type), index, msg.param_count)

    def _read(self, name: str | None, index: int | None = None) -> ParamRequestRead:
        return ParamRequestRead(self.vehicle.system, self.vehicle.component, name or "",
                                -1 if index is None else index)

    def _timed_out(self, what: str, why: str = "") -> list[Message]:
        spent = _plural(self._tries, "retry", "retries")
        return self._finish(ParamResult.TIMEOUT, f"{self.drone}: {what} ({spent}, {self.timing.reply:g} s each)"
                                                 f"{why}")

    def _error(self, msg: ParamErrorMessage, what: str) -> list[Message]:
        try:
            code = ParamError(msg.error)
        except ValueError:
            return self._finish(ParamResult.ERROR, f"{self.drone}: {what}: PARAM_ERROR {msg.error}")
        if code is ParamError.DOES_NOT_EXIST:
            return self._finish(ParamResult.NOT_FOUND, f"{self.drone} has no parameter {what}")
        return self._finish(ParamResult.ERROR, f"{self.drone}: {what}: MAV_PARAM_ERROR_{code.name}")

    def _first(self, now: float) -> list[Message]:  # pragma: no cover - abstract
        raise NotImplementedError

    def _expired(self, now: float) -> list[Message]:  # pragma: no cover - abstract
        raise NotImplementedError

    def _on_value(self, msg: ParamValue, now: float) -> list[Message]:  # pragma: no cover - abstract
        raise NotImplementedError

    def _on_error(self, msg: ParamErrorMessage, now: float) -> list[Message]:
        return []


_NO_ANSWER = ": the vehicle has no such parameter (ArduPilot does not answer one), or the link lost every answer"


class ReadParam(_ParamMachine):
    """Read one parameter by ``name``, or by ``index``; ``outcome.parameter`` holds it."""

    OPERATION = "parameter read"

    def __init__(self, name: str | None = None, *, index: int | None = None, **kwargs) -> None:
        super().__init__(**kwargs)
        if (name is None) == (index is None):
            raise GatewayInputError("parameter read: give a name or an index")
        if index is not None and (isinstance(index, bool) or not isinstance(index, int) or not 0 <= index <= 0x7FFF):
            raise GatewayInputError(f"parameter index {index!r} is not in 0..32767")
        self.name = None if name is None else check_name(name)
        self.index = index
        self._what = name if name is not None else f"parameter #{index}"

    def _first(self, now: float) -> list[Message]:
        self._arm(now, self.timing.reply)
        return [self._read(self.name, self.index)]

    def _expired(self, now: float) -> list[Message]:
        again = self._again(now, [self._read(self.name, self.index)])
        return again if again is not None else self._timed_out(f"no PARAM_VALUE for {self._what}", _NO_ANSWER)

    def _on_value(self, msg: ParamValue, now: float) -> list[Message]:
        wanted = msg.param_id == self.name if self.name is not None else msg.param_index == self.index
        parameter = self._parameter(msg) if wanted else None
        return [] if parameter is None else self._finish(ParamResult.SUCCESS, parameters=(parameter,))

    def _on_error(self, msg: ParamErrorMessage, now: float) -> list[Message]:
        wanted = msg.param_id == self.name if self.name is not None else msg.param_index == self.index
        return self._error(msg, self._what) if wanted else []


class SetParam(_ParamMachine):
    """Set parameter ``name`` to ``value`` and confirm it: read (type, unless ``param_type`` is
    given), ``PARAM_SET`` until the echo shows the value, read back (unless ``read_back=False``).
    ``outcome.parameter`` is the value read back; ``previous`` the one read first."""

    OPERATION = "parameter set"

    class Step(enum.Enum):
        READ = "reading it"
        SET = "setting it"
        READ_BACK = "reading it back"

    def __init__(self, name: str, value: Value, *, param_type: int | None = None, read_back: bool = True,
                 **kwargs) -> None:
        super().__init__(**kwargs)
        self.name, self.value, self.read_back = check_name(name), value, read_back
        self.type = None if param_type is None else value_type(param_type)
        self._bits = None if self.type is None else encode_value(name, value, self.type, self.encoding)
        self.previous: Parameter | None = None
        self.step: SetParam.Step | None = None

    def _first(self, now: float) -> list[Message]:
        return self._enter(self.Step.READ if self.type is None else self.Step.SET, now)

    def _enter(self, step: "SetParam.Step", now: float) -> list[Message]:
        self.step = step
        self._arm(now, self.timing.reply, new_step=True)
        return [self._request()]

    def _request(self) -> Message:
        if self.step is self.Step.SET:
            return ParamSet(self.vehicle.system, self.vehicle.component, self.name, self._bits, int(self.type))
        return self._read(self.name)

    def _expired(self, now: float) -> list[Message]:
        again = self._again(now, [self._request()])
        if again is not None:
            return again
        if self.step is self.Step.READ:
            return self._timed_out(f"no PARAM_VALUE for {self.name}", _NO_ANSWER)
        return self._timed_out(f"{self.name} = {self.value!r}: no PARAM_VALUE while {self.step.value}")

    def _on_value(self, msg: ParamValue, now: float) -> list[Message]:
        parameter = self._parameter(msg) if msg.param_id == self.name else None
        if parameter is None:
            return []
        if self.step is self.Step.READ:
            self.previous = parameter
            self.type = parameter.type
            try:
                self._bits = encode_value(self.name, self.value, self.type, self.encoding)
            except GatewayInputError as exc:
                return self._finish(ParamResult.INVALID, f"{self.drone}: {exc} (the vehicle's {self.name} is "
                                                         f"{self.type.name})", (parameter,))
            return self._enter(self.Step.SET, now)
        if same_value(parameter.value, self.value, self.type):
            if self.step is self.Step.SET and self.read_back:
                return self._enter(self.Step.READ_BACK, now)
            return self._finish(ParamResult.SUCCESS, parameters=(parameter,))
        # Another value: a late answer to an earlier request, or the vehicle refused. Ask again.
        again = self._again(now, [self._request()])
        if again is not None:
            return again
        return self._finish(ParamResult.REFUSED, f"{self.drone} kept {self.name} = {parameter.value!r} "
                                                 f"(set {self.value!r}) while {self.step.value}", (parameter,))

    def _on_error(self, msg: ParamErrorMessage, now: float) -> list[Message]:
        return self._error(msg, self.name) if msg.param_id == self.name else []


class ReadAll(_ParamMachine):
    """Read every parameter: ``outcome.parameters`` in index order; ``INCOMPLETE`` names what never came."""

    OPERATION = "parameter list"

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        self.count: int | None = None
        self.received: dict[int, Parameter] = {}
        self._asked: dict[int, int] = {}      # missing index -> times asked for
        self._given_up: set[int] = set()
        self._streaming = True                # still in the PARAM_REQUEST_LIST stream
        self._restarts = 0
        self._old_counts: set[int] = set()    # counts of a table that changed: their values are stale

    @property
    def progress(self) -> tuple[int, int]:
        return len(self.received), self.count or 0

    def _list(self) -> ParamRequestList:
        return ParamRequestList(self.vehicle.system, self.vehicle.component)

    def _first(self, now: float) -> list[Message]:
        self._arm(now, self.timing.reply)
        return [self._list()]

    def _expired(self, now: float) -> list[Message]:
        if self.count is None:
            again = self._again(now, [self._list()])
            return again if again is not None else self._timed_out("no PARAM_VALUE after PARAM_REQUEST_LIST")
        self._streaming = False
        for index in list(self._asked):       # asked, not answered: again, or give up on it
            if self._asked[index] > self.timing.retries:
                del self._asked[index]
                self._given_up.add(index)
        send = [self._read(None, index) for index in self._asked]
        for index in self._asked:
            self._asked[index] += 1
        self.retries += len(send)
        send += self._ask_more()
        if not self._asked:
            return self._incomplete()
        self._arm(now, self.timing.reply)
        return send

    def _ask_more(self) -> list[Message]:
        """Ask for missing indices not yet asked for, up to ``batch`` outstanding."""
        send = []
        for index in range(self.count):
            if len(self._asked) >= self.timing.batch:
                break
            if index not in self.received and index not in self._asked and index not in self._given_up:
                self._asked[index] = 1
                send.append(self._read(None, index))
        return send

    def _incomplete(self) -> list[Message]:
        missing = tuple(sorted(self._given_up))
        shown = ", ".join(map(str, missing[:10])) + (", ..." if len(missing) > 10 else "")
        return self._finish(ParamResult.INCOMPLETE,
                            f"{self.drone}: {len(missing)} of {self.count} parameters never came (index {shown}; "
                            f"{self.timing.retries} retries each)", self._sorted(), missing)

    def _sorted(self) -> tuple[Parameter, ...]:
        return tuple(self.received[i] for i in sorted(self.received))

    def _on_value(self, msg: ParamValue, now: float) -> list[Message]:
        parameter = self._parameter(msg)
        if parameter is None or parameter.index is None or msg.param_count in self._old_counts:
            return []  # PX4's _HASH_CHECK, ArduPilot's unrequested updates, a stream of the old table
        send = []
        if self.count is not None and msg.param_count != self.count:
            send = self._table_changed(msg, now)
            if self.done:
                return send
        self.count = msg.param_count
        if parameter.index >= self.count:
            return send
        self.received[parameter.index] = parameter
        if len(self.received) == self.count:
            return self._finish(ParamResult.SUCCESS, parameters=self._sorted())
        if self._streaming:
            self._arm(now, self.timing.stall, new_step=not send)
            return send
        self._asked.pop(parameter.index, None)
        self._arm(now, self.timing.reply)
        return self._ask_more()

    def _table_changed(self, msg: ParamValue, now: float) -> list[Message]:
        """The vehicle's table changed size mid-read (the spec forbids it; ArduPilot does it when a
        subsystem is enabled): indices no longer mean what they did, so read the list again."""
        if self._restarts >= self.timing.retries:
            return self._finish(ParamResult.ERROR, f"{self.drone}: the parameter count kept changing "
                                                   f"({self.count}, then {msg.param_count})")
        self._restarts += 1
        self.retries += 1
        self._old_counts.add(self.count)
        self.count, self._streaming = msg.param_count, True
        self.received.clear()
        self._asked.clear()
        self._given_up.clear()
        self._tries = 0
        return [self._list()]
