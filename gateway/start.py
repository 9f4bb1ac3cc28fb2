"""Sans-IO mission start at the planned departure: :class:`StartMission`.

A deconflicted flight must leave at its planned time (its reservations hold that time only). The
way differs per flavour (:mod:`missions.start` has the firmware sources):

* **ArduPilot** missions hold their own start: a first ``NAV_DELAY`` until the departure's UTC
  second, run on the vehicle's clock. Before it arms, the machine checks that clock from the
  vehicle's ``SYSTEM_TIME`` (``AP_RTC``: no time source makes the delay 0, the mission would leave
  at once; a clock off by more than ``clock_tolerance_s`` would leave off time). ``arm_lead_s``
  before the departure it arms (``MAV_CMD_COMPONENT_ARM_DISARM``) and sends
  ``MAV_CMD_MISSION_START`` (ArduCopter switches to AUTO and runs the mission; the NAV_DELAY holds
  the takeoff). The lead must stay below the vehicle's ``DISARM_DELAY`` (10 s by default): a landed
  ArduCopter with zero throttle disarms after it (``Copter::auto_disarm_check``). The departure is
  seen when ``MISSION_CURRENT`` moves past the delay item.
* **PX4** and **generic**: at the departure the machine sends ``MAV_CMD_MISSION_START`` (PX4's
  Commander switches to AUTO_MISSION and arms); ``ACCEPTED``, or ``MISSION_CURRENT`` reporting the
  mission active, is the departure.

Never late: a start that cannot be made by the departure plus ``late_s`` (ArduPilot: before the
departure's whole second on the vehicle's clock, less a reply) is not made (``MISSED``:
the flight must be planned again), and a command is never re-sent after that. Commands are re-sent
every ``reply_s`` with ``confirmation`` counting up (MAVLink command protocol) while it is still time;
one ``TEMPORARILY_REJECTED`` ("retrying later should work", MAVLink ``MAV_RESULT``) is sent anew
after ``reply_s`` while it is still time.

Never left armed: a start that fails once the vehicle may be armed (ArduPilot: after an arm was sent
and not refused; PX4 and generic: an unanswered ``MISSION_START``, which arms there, once
``report_s`` more has shown no ``MISSION_CURRENT`` of the mission running) sends a disarm, not
forced, up to three times ``reply_s`` apart, so that the vehicle does what the result says. The
firmware refuses it in flight (``AP_Arming_Copter::disarm`` needs ``land_complete``: ``FAILED``; PX4
``Commander::disarm`` "Disarming denied: not landed": ``TEMPORARILY_REJECTED``); a landed ArduCopter
also resets its mission. Only a ``HEARTBEAT`` without the armed flag confirms it (an ack of
``COMPONENT_ARM_DISARM`` may be a late one of the arm), within ``report_s`` of the last send;
``StartOutcome.disarmed`` says how it went.

Only the vehicle's own component counts (unless its address has component 0): ``SYSTEM_TIME``,
``MISSION_CURRENT``, heartbeats and acks from another component of its system (a companion computer
sends ``SYSTEM_TIME`` too: MAVROS) are ignored.
The machine does no I/O and reads no clock: ``now`` is the driver's clock, and ``utc_offset_s`` turns
it into UTC (``utc = now + utc_offset_s``).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, replace

from gateway.dialect import mavlink
from gateway.errors import GatewayInputError
from gateway.messages import (
    Address, CommandAck, CommandLong, Heartbeat, Message, MissionCurrent, StatusText, SystemTime,
)
from gateway.protocol import GCS_ADDRESS
from missions.items import Flavour

__all__ = ["StartResult", "StartTiming", "StartOutcome", "StartMission"]

_ARM, _START = mavlink.MAV_CMD_COMPONENT_ARM_DISARM, mavlink.MAV_CMD_MISSION_START
#: How often the start looks again for a first SYSTEM_TIME when it is due to arm without one.
_TIME_POLL_S = 0.25
#: How many times a disarm is sent, ``reply_s`` apart, before the start ends without its answer.
_DISARM_SENDS = 3
_RESULT_NAMES = {mavlink.MAV_RESULT_TEMPORARILY_REJECTED: "temporarily rejected", mavlink.MAV_RESULT_DENIED: "denied",
                 mavlink.MAV_RESULT_UNSUPPORTED: "unsupported", mavlink.MAV_RESULT_FAILED: "failed"}


class StartResult(enum.Enum):
    """How a start ended."""

    STARTED = "started"
    MISSED = "missed its departure"
    EARLY = "left before its departure"
    NO_VEHICLE_TIME = "vehicle has no UTC time"
    CLOCK_OFFSET = "vehicle clock is off"
    REFUSED = "start refused"
    NO_ANSWER = "no answer"
    NOT_DEPARTED = "did not leave at its departure"

    @property
    def ok(self) -> bool:
        return self is StartResult.STARTED


@dataclass(frozen=True)
class StartTiming:
    """The start's timing, in seconds (see the module docstring)."""

    arm_lead_s: float = 3.0
    reply_s: float = 0.5
    late_s: float = 0.5
    clock_tolerance_s: float = 0.5
    #: How long after the departure the vehicle may take to report that it left (its MISSION_CURRENT
    #: stream, about 1 Hz, and the link).
    report_s: float = 2.5

    def __post_init__(self) -> None:
        for name in ("arm_lead_s", "reply_s", "late_s", "clock_tolerance_s", "report_s"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
                    or value <= 0:
                raise GatewayInputError(f"start timing {name}: must be a positive number of seconds, got {value!r}")
        if self.arm_lead_s >= 10.0:
            raise GatewayInputError(f"start timing arm_lead_s: {self.arm_lead_s:g} s is not below ArduCopter's "
                                    "default DISARM_DELAY (10 s): a landed copter would disarm before it leaves")


@dataclass(frozen=True)
class StartOutcome:
    """The end of a start: ``result``, a readable ``message``, and when the vehicle left (UTC s)."""

    result: StartResult
    message: str = ""
    departure_utc: float = math.nan
    departed_utc: float | None = None
    retries: int = 0
    #: After a failure once the vehicle may have been armed: whether a heartbeat showed it disarmed (None: none sent).
    disarmed: bool | None = None

    @property
    def late_s(self) -> float | None:
        """How long after its departure the vehicle was seen leaving (None when it did not leave)."""
        return None if self.departed_utc is None else self.departed_utc - self.departure_utc


class _Step(enum.Enum):
    WAIT = "waiting for the departure"
    ARMING = "arming"
    STARTING = "starting the mission"
    HOLDING = "holding until the departure"
    CONFIRMING = "looking for the mission running"
    DISARMING = "disarming"


class StartMission:
    """Start one vehicle's mission at ``departure_utc`` (UTC seconds); see the module docstring.

    ``delay_seq`` is the seq of the ArduPilot mission's last start item, the ``NAV_DELAY`` whose end
    is the departure (required for ArduPilot, which holds its own start; None for the others).
    """

    def __init__(self, departure_utc: float, *, vehicle: Address, flavour: Flavour, delay_seq: int | None = None,
                 utc_offset_s: float = 0.0, own: Address = GCS_ADDRESS, timing: StartTiming = StartTiming(),
                 drone: str | None = None) -> None:
        if not (isinstance(departure_utc, (int, float)) and math.isfinite(departure_utc)):
            raise GatewayInputError(f"departure: {departure_utc!r} is not a UTC time in seconds")
        self.holds_own_start = flavour is Flavour.ARDUPILOT
        if self.holds_own_start and delay_seq is None:
            raise GatewayInputError("an ArduPilot mission holds its own start: it needs a first NAV_DELAY (delay_seq)")
        self.departure_utc, self.vehicle, self.flavour = float(departure_utc), Address(*vehicle), flavour
        self.delay_seq, self.offset, self.own, self.timing = delay_seq, utc_offset_s, Address(*own), timing
        self.drone = drone or f"system {self.vehicle.system}"
        self.outcome: StartOutcome | None = None
        self.step: _Step | None = None
        self._departure = self.departure_utc - utc_offset_s     # the departure on the driver's clock
        # The last moment a command may go out (driver's clock). ArduPilot's first NAV_DELAY waits
        # until the departure's whole UTC second, and for a second already past until the next day
        # (AP_RTC::get_time_utc): MISSION_START must reach it before that second on its clock.
        self._last_send = (math.floor(self.departure_utc) - utc_offset_s - timing.clock_tolerance_s - timing.reply_s
                           if self.holds_own_start else self._departure + timing.late_s)
        self._deadline: float | None = None
        self._command: CommandLong | None = None
        self._retries = 0
        self._rejected = False                                     # the command was temporarily rejected
        self._may_be_armed = False
        self._failure: tuple[StartResult, str] | None = None      # what a disarm follows
        self._disarms = 0
        self._vehicle_utc: tuple[float, float] | None = None     # (vehicle UTC, our UTC) at the last SYSTEM_TIME
        self._heard_time = False                                   # any SYSTEM_TIME yet (UTC or 0)
        self._texts: list[str] = []

    # --- the machine interface (gateway.protocol.Machine) -----------------------------------------------

    @property
    def done(self) -> bool:
        return self.outcome is not None

    @property
    def phase(self) -> str:
        return self.step.value if self.step is not None else "not started"

    @property
    def step_shown(self) -> bool:
        """Whether the machine has got past waiting for the departure (what a progress display shows)."""
        return self.step not in (None, _Step.WAIT)

    def start(self, now: float) -> list[Message]:
        self.step = _Step.WAIT
        if now > self._last_send:
            return self._end(StartResult.MISSED, f"{self.drone}: it is {now - self._departure:+.1f} s from its "
                             "departure, too late to start it on time; plan it again")
        self._deadline = self._departure - (self.timing.arm_lead_s if self.holds_own_start else 0.0)
        return self.on_timeout(now) if now >= self._deadline else []

    def next_deadline(self) -> float | None:
        return None if self.done else self._deadline

    def receive(self, source: Address, msg: Message, now: float) -> list[Message]:
        if self.done or source.system != self.vehicle.system or self.vehicle.component not in (0, source.component):
            return []
        if isinstance(msg, SystemTime):
            self._heard_time = True
            if msg.time_unix_usec:
                self._vehicle_utc = (msg.time_unix_usec / 1e6, now + self.offset)
            else:
                self._vehicle_utc = None
            return []
        if isinstance(msg, StatusText):
            self._texts.append(msg.text)
            return []
        if isinstance(msg, CommandAck) and self._command is not None and msg.command == self._command.command \
                and msg.target_system in (0, self.own.system):
            return self._acked(msg, now)
        if isinstance(msg, MissionCurrent) and self.step in (_Step.STARTING, _Step.HOLDING, _Step.CONFIRMING):
            return self._progress(msg, now)
        if isinstance(msg, Heartbeat) and self.step is _Step.DISARMING \
                and not msg.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED:
            failure, message = self._failure
            return self._end(failure, f"{message}; it is disarmed", disarmed=True)
        return []

    def on_timeout(self, now: float) -> list[Message]:
        if self.done or self._deadline is None or now < self._deadline:
            return []
        if self.step is _Step.WAIT:
            return self._begin(now)
        if self.step is _Step.HOLDING:
            return self._fail(StartResult.NOT_DEPARTED, f"{self.drone}: the mission did not move past its NAV_DELAY "
                              f"by {self.timing.late_s + self.timing.report_s:g} s after the departure", now)
        if self.step is _Step.DISARMING:
            if self._disarms >= _DISARM_SENDS:
                return self._not_disarmed(None)
            return self._send_disarm(now)
        stage = "arm" if self._command.command == _ARM else "MISSION_START"
        no_answer = (StartResult.NO_ANSWER, f"{self.drone}: no answer to {stage} in time; the vehicle may still "
                     "have taken the command: check it before planning it again")
        if self.step is _Step.CONFIRMING:
            return self._fail(*no_answer, now)
        if now > self._last_send:
            if self._rejected:
                return self._fail(StartResult.REFUSED, f"{self.drone}: {stage} temporarily rejected until too late"
                                  f"{self._said()}", now)
            if not self.holds_own_start:                    # it may be flying: look for the mission first
                self.step, self._deadline = _Step.CONFIRMING, now + self.timing.report_s
                return []
            return self._fail(*no_answer, now)
        self._retries += 1
        confirmation = 0 if self._rejected else min(self._command.confirmation + 1, 255)   # a new command
        return self._send(self._command, now, confirmation=confirmation)

    # --- steps --------------------------------------------------------------------------------------------

    def _begin(self, now: float) -> list[Message]:
        if not self.holds_own_start:
            self.step = _Step.STARTING
            return self._send(self._mission_start(), now)
        if not self._heard_time and now + _TIME_POLL_S < self._last_send - _TIME_POLL_S:
            self._deadline = now + _TIME_POLL_S      # started late: give its 1 Hz SYSTEM_TIME a moment
            return []
        problem = self._clock_problem()
        if problem is not None:
            return self._end(*problem)
        self.step = _Step.ARMING
        return self._send(CommandLong(self.vehicle.system, self.vehicle.component, _ARM, 0, 1.0), now)

    def _clock_problem(self) -> tuple[StartResult, str] | None:
        """Why the ArduPilot's NAV_DELAY would not hold it until its departure, or None."""
        if self._vehicle_utc is None:
            return (StartResult.NO_VEHICLE_TIME, f"{self.drone}: no SYSTEM_TIME with a UTC time from the vehicle "
                    "(no GPS time): its NAV_DELAY would not wait; not armed")
        vehicle, ours = self._vehicle_utc
        if abs(vehicle - ours) > self.timing.clock_tolerance_s:
            return (StartResult.CLOCK_OFFSET, f"{self.drone}: the vehicle's clock is {vehicle - ours:+.2f} s from "
                    f"ours (more than {self.timing.clock_tolerance_s:g} s): it would leave off its time; not armed")
        return None

    def _mission_start(self) -> CommandLong:
        # param1 first item, param2 last item: 0, 0 is "the whole mission" on both autopilots
        return CommandLong(self.vehicle.system, self.vehicle.component, _START, 0, 0.0, 0.0)

    def _arms(self, command: CommandLong) -> bool:
        """Whether ``command`` arms the vehicle: the arm, or PX4's and generic MISSION_START."""
        return command.param1 == 1.0 if command.command == _ARM else not self.holds_own_start

    def _send(self, command: CommandLong, now: float, confirmation: int = 0) -> list[Message]:
        self._may_be_armed |= self._arms(command)
        self._rejected = False
        self._command = replace(command, confirmation=confirmation)
        self._deadline = now + self.timing.reply_s
        return [self._command]

    def _acked(self, ack: CommandAck, now: float) -> list[Message]:
        if ack.result == mavlink.MAV_RESULT_IN_PROGRESS:
            return []
        if self.step is _Step.DISARMING:                    # an ACCEPTED may be the arm's: the heartbeat tells
            return [] if ack.result == mavlink.MAV_RESULT_ACCEPTED else self._not_disarmed(ack.result)
        name = "arm" if ack.command == _ARM else "MISSION_START"
        if ack.result != mavlink.MAV_RESULT_ACCEPTED and self._arms(self._command):
            self._may_be_armed = False                      # refused: it did not arm
        if ack.result == mavlink.MAV_RESULT_TEMPORARILY_REJECTED and now + self.timing.reply_s <= self._last_send:
            self._rejected = True                           # sent anew at the deadline, still in time
            self._deadline = now + self.timing.reply_s
            return []
        if ack.result != mavlink.MAV_RESULT_ACCEPTED:
            return self._fail(StartResult.REFUSED, f"{self.drone}: {name} "
                              f"{_RESULT_NAMES.get(ack.result, f'result {ack.result}')}{self._said()}", now)
        if ack.command == _ARM:
            if now > self._last_send:
                return self._fail(StartResult.MISSED, f"{self.drone}: armed too late to start its mission on time; "
                                  "not started", now)
            self.step = _Step.STARTING
            return self._send(self._mission_start(), now)
        if not self.holds_own_start:
            return self._departed(now)
        return self._holding()

    def _holding(self) -> list[Message]:
        self.step, self._command = _Step.HOLDING, None
        self._deadline = self._departure + self.timing.late_s + self.timing.report_s
        return []

    def _progress(self, current: MissionCurrent, now: float) -> list[Message]:
        if current.mission_state != mavlink.MISSION_STATE_ACTIVE:
            return []
        if not self.holds_own_start or current.seq > self.delay_seq:
            return self._departed(now)
        if self.step is _Step.STARTING:                     # running its hold: MISSION_START was taken, its ack lost
            return self._holding()
        return []

    def _departed(self, now: float) -> list[Message]:
        utc = now + self.offset
        early = self.departure_utc - utc
        if self.holds_own_start and early > self.timing.clock_tolerance_s:
            return self._end(StartResult.EARLY, f"{self.drone}: left {early:.1f} s before its departure", utc)
        return self._end(StartResult.STARTED, "", utc)

    def _said(self) -> str:
        return f" ({'; '.join(self._texts[-2:])})" if self._texts else ""

    def _fail(self, result: StartResult, message: str, now: float) -> list[Message]:
        """End with ``result``, after a disarm when the vehicle may be armed (see the module docstring)."""
        if not self._may_be_armed:
            return self._end(result, message)
        self.step, self._failure = _Step.DISARMING, (result, message)
        return self._send_disarm(now)

    def _send_disarm(self, now: float) -> list[Message]:
        self._disarms += 1
        sent = self._send(CommandLong(self.vehicle.system, self.vehicle.component, _ARM, 0, 0.0), now,
                          confirmation=self._disarms - 1)
        if self._disarms == _DISARM_SENDS:                  # the last: a heartbeat's time to confirm it
            self._deadline = now + self.timing.report_s
        return sent

    def _not_disarmed(self, result: int | None) -> list[Message]:
        """End after a disarm refused with ``result``, or that no heartbeat confirmed in time (None)."""
        failure, message = self._failure
        said = "no heartbeat showed it disarmed" if result is None else \
            f"disarm {_RESULT_NAMES.get(result, f'result {result}')}{self._said()}"
        return self._end(failure, f"{message}; {said}: it may be armed or flying, check it", disarmed=False)

    def _end(self, result: StartResult, message: str, departed: float | None = None, *,
             disarmed: bool | None = None) -> list[Message]:
        self.outcome = StartOutcome(result, message, self.departure_utc, departed, self._retries, disarmed)
        self._deadline = None
        return []
