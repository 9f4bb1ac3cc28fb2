"""Sans-IO telemetry of one flying vehicle: ask for what a monitor reads, and turn it into samples.

A :class:`Telemetry` asks one vehicle for the messages a conformance monitor needs, at a stated
rate, keeps asking while a stream stays silent, and turns what arrives into timestamped samples
(:class:`Position`, :class:`Progress`, :class:`Reached`, :class:`Mode`, :class:`Landed`,
:class:`Battery`), each stamped with the driver's clock at its arrival (``t``). Like the machines of
:mod:`gateway.protocol` it does no I/O and reads no clock.

What is asked for, and how each firmware expects it:

* ``GLOBAL_POSITION_INT`` (position above home, velocity) and ``MISSION_CURRENT`` (mission progress)
  at ``rate_hz`` (default 5 Hz), ``EXTENDED_SYS_STATE`` (landed state) and ``SYS_STATUS`` (battery)
  at 1 Hz, one ``MAV_CMD_SET_MESSAGE_INTERVAL`` each (param1 the message id, param2 the interval in
  µs). ArduPilot sends a ground station only what it asked for: none of these is streamed unless
  asked (``SRn_*`` default 0 on Copter; seen on ArduCopter V4.7.0-dev SITL); it takes the request in
  ``GCS_MAVLINK::handle_command_set_message_interval`` (libraries/GCS_MAVLink/GCS_Common.cpp:
  param3 not 0 ``DENIED``, a message it has no ``ap_message`` for ``DENIED``, the interval kept per
  link by ``set_ap_message_interval``). ArduPilot also honours the older ``REQUEST_DATA_STREAM``
  (``GCS_MAVLINK::handle_request_data_stream``), which sets whole ``SRn_`` groups (``EXT_STAT``
  carries SYS_STATUS, MISSION_CURRENT and a dozen more): not used, as it asks for far more than the
  monitor reads and PX4 ignores it. PX4 takes the same command in
  ``MavlinkReceiver::set_message_interval`` (src/modules/mavlink/mavlink_receiver.cpp: a stream it
  lacks ``FAILED``) and streams most of these unasked on a normal link (mavlink_main.cpp
  ``configure_streams_to_default``), at rates of its own: asking makes them the rate stated.
* ``HEARTBEAT`` (mode and armed flag, 1 Hz) and ``MISSION_ITEM_REACHED`` come unasked from both
  (ArduCopter ``ModeAuto::verify_command`` sends every completed item to every link).

Interval acks do not say which message they answer, so the requests go one at a time, each sent up
to three times ``reply_s`` apart (:class:`gateway.asks.Asks`). A stream from which nothing has come for ``STALL_PERIODS`` of its
intervals (at least ``STALL_MIN_S``) is asked for again, at most every ``REASK_S``: a vehicle that
rebooted, or a link that came back, gets the request again. A refusal is kept in :attr:`refused`
(readable text) and the stream asked for again only after ``REASK_S``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Union

from gateway.asks import Asks
from gateway.dialect import mavlink
from gateway.errors import GatewayInputError
from gateway.messages import (Address, CommandAck, CommandLong, ExtendedSysState, GlobalPositionInt, Heartbeat,
                              Message, MissionCurrent, MissionItemReached, SysStatus)
from gateway.protocol import GCS_ADDRESS
from gateway.waits import vehicle_of

__all__ = ["Telemetry", "Position", "Progress", "Reached", "Mode", "Landed", "Battery", "Sample",
           "DEFAULT_RATE_HZ", "STATUS_RATE_HZ"]

#: The rate position and mission progress are asked at (Hz), and that of the landed state and battery.
DEFAULT_RATE_HZ, STATUS_RATE_HZ = 5.0, 1.0
#: A stream is asked for again after this many of its intervals without a message (at least STALL_MIN_S),
#: and not more often than every REASK_S.
STALL_PERIODS, STALL_MIN_S, REASK_S = 5, 1.0, 2.0
#: Sends of one unanswered interval request before the next is asked.
ASK_SENDS = 3
_SET_INTERVAL = mavlink.MAV_CMD_SET_MESSAGE_INTERVAL
_POSITION, _CURRENT = mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, mavlink.MAVLINK_MSG_ID_MISSION_CURRENT
_LANDED, _STATUS = mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, mavlink.MAVLINK_MSG_ID_SYS_STATUS
_NAMES = {_POSITION: "GLOBAL_POSITION_INT", _CURRENT: "MISSION_CURRENT", _LANDED: "EXTENDED_SYS_STATE",
          _STATUS: "SYS_STATUS"}
_STREAM_OF = {GlobalPositionInt: _POSITION, MissionCurrent: _CURRENT, ExtendedSysState: _LANDED, SysStatus: _STATUS}
_RESULTS = {mavlink.MAV_RESULT_DENIED: "denied", mavlink.MAV_RESULT_FAILED: "failed",
            mavlink.MAV_RESULT_UNSUPPORTED: "unsupported", mavlink.MAV_RESULT_TEMPORARILY_REJECTED: "rejected"}


@dataclass(frozen=True, slots=True)
class Position:
    """Where the vehicle is at ``t``: degrees, metres above home, velocity north, east, down (m/s), and its
    own clock (``time_boot_ms``)."""

    t: float
    lat: float
    lon: float
    alt_m: float
    vn: float
    ve: float
    vd: float
    boot_ms: int

    @property
    def ground_speed(self) -> float:
        return math.hypot(self.vn, self.ve)


@dataclass(frozen=True, slots=True)
class Progress:
    """``MISSION_CURRENT``: the item the mission flies to, and ``MISSION_STATE``."""

    t: float
    seq: int
    state: int


@dataclass(frozen=True, slots=True)
class Reached:
    """``MISSION_ITEM_REACHED``: an item completed."""

    t: float
    seq: int


@dataclass(frozen=True, slots=True)
class Mode:
    """The autopilot's ``HEARTBEAT``: its custom mode and whether it is armed."""

    t: float
    custom_mode: int
    armed: bool


@dataclass(frozen=True, slots=True)
class Landed:
    """``EXTENDED_SYS_STATE``: ``MAV_LANDED_STATE`` (1 on the ground, 2 in the air, 3 taking off, 4 landing)."""

    t: float
    state: int

    @property
    def on_ground(self) -> bool:
        return self.state == mavlink.MAV_LANDED_STATE_ON_GROUND


@dataclass(frozen=True, slots=True)
class Battery:
    """``SYS_STATUS``'s battery: remaining charge (%, None unknown), volts and amps (None unknown)."""

    t: float
    remaining_pct: int | None
    voltage_v: float | None
    current_a: float | None


Sample = Union[Position, Progress, Reached, Mode, Landed, Battery]


class Telemetry:
    """The telemetry of one vehicle (module docstring). Not thread-safe."""

    def __init__(self, vehicle: Address, *, rate_hz: float = DEFAULT_RATE_HZ, own: Address = GCS_ADDRESS,
                 reply_s: float = 0.5) -> None:
        for name, value in (("rate_hz", rate_hz), ("reply_s", reply_s)):
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not (math.isfinite(value) and value > 0):
                raise GatewayInputError(f"telemetry {name}: {value!r} is not a positive number")
        self.vehicle, self.own, self.reply_s = Address(*vehicle), Address(*own), float(reply_s)
        #: Per message id, the rate asked (Hz).
        self.rates = {_POSITION: float(rate_hz), _CURRENT: float(rate_hz), _LANDED: STATUS_RATE_HZ,
                      _STATUS: STATUS_RATE_HZ}
        #: The requests the vehicle refused or left unanswered, as readable text.
        self.refused: list[str] = []
        #: When anything last came from the vehicle (driver clock), None before.
        self.last_heard: float | None = None
        self._asks = Asks(reply_s=self.reply_s, sends=ASK_SENDS)
        self._check_at: dict[int, float] = {}

    # --- what it sends ---------------------------------------------------------------------------------

    def start(self, now: float) -> list[Message]:
        """Ask for every stream, one after the other."""
        self._asks.queue = [self._interval(msg_id) for msg_id in self.rates]
        for msg_id in self.rates:
            self._check_at[msg_id] = now + self._stall_s(msg_id)
        return self._asks.next(now)

    def next_deadline(self) -> float | None:
        return min([*((self._asks.deadline,) if self._asks.deadline is not None else ()), *self._check_at.values()])

    def on_timeout(self, now: float) -> list[Message]:
        out, given_up = self._asks.on_timeout(now)
        if given_up is not None:
            self.refused.append(f"{_NAMES[int(given_up.param1)]} interval: no answer")
        for msg_id, at in self._check_at.items():
            if now >= at:                                   # silent for too long: ask again
                self._check_at[msg_id] = now + max(self._stall_s(msg_id), REASK_S)
                if not self._asks.waiting(float(msg_id)):
                    self._asks.queue.append(self._interval(msg_id))
        if self._asks.asking is None and self._asks.queue:
            out += self._asks.next(now)
        return out

    def _stall_s(self, msg_id: int) -> float:
        return max(STALL_PERIODS / self.rates[msg_id], STALL_MIN_S)

    def _interval(self, msg_id: int) -> CommandLong:
        return CommandLong(self.vehicle.system, self.vehicle.component, _SET_INTERVAL, 0, float(msg_id),
                           1e6 / self.rates[msg_id])

    # --- what it reads ---------------------------------------------------------------------------------

    def receive(self, source: Address, msg: Message, now: float) -> tuple[list[Message], Sample | None]:
        """Feed one message; returns what to send and the sample it makes (None: none)."""
        if source.system != self.vehicle.system or self.vehicle.component not in (0, source.component):
            return [], None
        self.last_heard = now
        stream = _STREAM_OF.get(type(msg))
        if stream is not None:
            self._check_at[stream] = now + self._stall_s(stream)
        if isinstance(msg, CommandAck):
            return self._acked(msg, now), None
        return [], _sample(msg, now)

    def _acked(self, ack: CommandAck, now: float) -> list[Message]:
        if self._asks.asking is None or ack.command != _SET_INTERVAL or ack.result == mavlink.MAV_RESULT_IN_PROGRESS \
                or ack.target_system not in (0, self.own.system):
            return []
        if ack.result != mavlink.MAV_RESULT_ACCEPTED:
            msg_id = int(self._asks.asking.param1)
            self.refused.append(f"{_NAMES[msg_id]} interval: {_RESULTS.get(ack.result, f'result {ack.result}')}")
            self._check_at[msg_id] = now + REASK_S
        return self._asks.next(now)


def _sample(msg: Message, now: float) -> Sample | None:
    """The sample a message makes, or None (a position before the vehicle's first fix: lat and lon 0)."""
    if isinstance(msg, GlobalPositionInt):
        if msg.lat == 0 and msg.lon == 0:
            return None
        return Position(now, msg.lat / 1e7, msg.lon / 1e7, msg.relative_alt / 1000.0, msg.vx / 100.0,
                        msg.vy / 100.0, msg.vz / 100.0, msg.time_boot_ms)
    if isinstance(msg, MissionCurrent):
        return Progress(now, msg.seq, msg.mission_state)
    if isinstance(msg, MissionItemReached):
        return Reached(now, msg.seq)
    if isinstance(msg, ExtendedSysState):
        return Landed(now, msg.landed_state)
    if isinstance(msg, SysStatus):
        return Battery(now, None if msg.battery_remaining < 0 else msg.battery_remaining,
                       None if msg.voltage_battery == 0xFFFF else msg.voltage_battery / 1000.0,
                       None if msg.current_battery < 0 else msg.current_battery / 100.0)
    if isinstance(msg, Heartbeat) and vehicle_of(Address(0, 0), msg) is not None:
        return Mode(now, msg.custom_mode, bool(msg.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED))
    return None
