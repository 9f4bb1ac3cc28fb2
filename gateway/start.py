"""Sans-IO mission start at the planned departure: :class:`StartMission`, and the vehicle's clock:
:class:`VehicleClock`.

A deconflicted flight must leave at its planned time (its reservations hold that time only). The
way differs per flavour (:mod:`missions.start` has the firmware sources):

* **ArduPilot** missions hold their own start: a first ``NAV_DELAY`` until the departure's UTC
  second, run on the vehicle's clock (``AP_RTC``, GPS time by default). That clock is not ours: an
  ArduCopter SITL's ran 0.7–0.9 s behind this machine's. So the vehicle's clock is measured against
  ours before the upload (:class:`VehicleClock`) and the ``NAV_DELAY`` is written in the vehicle's
  time (:func:`missions.start.retimed`, done by :mod:`gateway.fleet`) for the *latest* its clock may be
  (:func:`planned_offset`: the measured offset plus its uncertainty and ``clock_margin_s``), so that it
  leaves at or after the departure, never before: the plan reserves the airspace for a start in
  ``[departure, departure + START_TOLERANCE_S]`` only (``zsp.deconfliction``). The firmware adds no
  earliness of its own (:mod:`missions.start`: its hold ends after the time on its clock, by up to 3 ms
  and the main loop's step). The start is told that offset (``clock_offset_s``) and measures the clock again
  before it arms.
  ``arm_lead_s`` before the departure it arms (``MAV_CMD_COMPONENT_ARM_DISARM``) and sends
  ``MAV_CMD_MISSION_START`` (ArduCopter switches to AUTO and runs the mission; the NAV_DELAY holds
  the takeoff). A vehicle whose heartbeat says it is in a mode that refuses a ground station's arm is
  first switched to GUIDED (``MAV_CMD_DO_SET_MODE``, acked once the mode is set): ArduCopter stays in AUTO
  after a mission has landed or been stopped on the ground, and ``AP_Arming_Copter::arm`` refuses an arm
  in a mode whose ``allows_arming`` is false ("Arm: AUTO mode not armable": ArduCopter/mode.h, AUTO only
  with an ``AUTO_OPTIONS`` bit, off by default; RTL, LAND, SMART_RTL never), where GUIDED always allows a
  ground station's (``ModeGuided::allows_arming``). The lead must stay below the vehicle's
  ``DISARM_DELAY`` (10 s by default): a landed ArduCopter with zero throttle disarms after it
  (``Copter::auto_disarm_check``). The departure is seen when ``MISSION_ITEM_REACHED`` names the last delay
  item (ArduCopter/mode_auto.cpp
  ``ModeAuto::verify_command`` ends with ``gcs().send_mission_item_reached_message(cmd.index)`` for
  every item it completes, to every link, asked or not) or ``MISSION_CURRENT`` moves past it.
* **PX4** and **generic**: at the departure the machine sends ``MAV_CMD_MISSION_START`` (PX4's
  Commander switches to AUTO_MISSION and arms); ``ACCEPTED``, or ``MISSION_CURRENT`` reporting the
  mission active, is the departure. The vehicle's clock plays no part.

Asking for what it needs. ArduPilot sends a ground station only what it asked for: a
``SYSTEM_TIME`` and a ``MISSION_CURRENT`` come in the ``EXTRA3`` and ``EXT_STAT`` streams at the
``SRn_*`` rates, or per message at the interval of ``MAV_CMD_SET_MESSAGE_INTERVAL``
(libraries/GCS_MAVLink/GCS_Common.cpp ``GCS_MAVLINK::handle_command_set_message_interval`` /
``set_message_interval``: param1 the message id, param2 the interval in µs, param3 not 0 ``DENIED``;
ArduCopter/GCS_MAVLink_Copter.cpp ``STREAM_EXTRA3_msgs`` holds ``MSG_SYSTEM_TIME``); a ground
station that asks for nothing gets HEARTBEAT, STATUSTEXT, a few PARAM_VALUEs, the vehicle's own
TIMESYNC requests and acks, and no SYSTEM_TIME or MISSION_CURRENT ever (seen on ArduCopter
V4.7.0-dev SITL). ``MAV_CMD_REQUEST_MESSAGE`` sends one at once
(``handle_command_request_message``: ``send_message(id)``, ``ACCEPTED``). PX4's ``set_message_interval``
(src/modules/mavlink/mavlink_receiver.cpp) works the same way; its normal-mode link streams no
SYSTEM_TIME by default (mavlink_main.cpp ``configure_streams_to_default``). Interval acks do not say
which message they answer, so the requests go one at a time.

Measuring the clock. ``TIMESYNC`` (tc1 = 0, ts1 = our stamp) is answered with ts1 echoed and tc1 the
vehicle's boot clock in ns when it received it (ArduPilot ``GCS_MAVLINK::handle_timesync``:
``timesync_receive_timestamp_ns``, micros64 × 1000; PX4 ``MavlinkTimesync::handle_message``:
``hrt_absolute_time() * 1000``), so the boot clock is pinned to ours within half the round trip;
``SYSTEM_TIME`` carries ``time_unix_usec`` and ``time_boot_ms`` read together (ArduPilot
``GCS_MAVLINK::send_system_time``: ``AP_RTC::get_utc_usec``, then ``AP_HAL::millis()``; PX4
streams/SYSTEM_TIME.hpp: ``CLOCK_REALTIME`` and ``hrt_absolute_time() / 1000``), so its UTC is
pinned to its boot clock within a millisecond, whatever the latency. Together: the vehicle's UTC
against ours, known to the best TIMESYNC round trip's half plus a millisecond (:class:`ClockReading`).
A vehicle that does not answer TIMESYNC is read from SYSTEM_TIME's arrival (its UTC less our time
then is a lower bound; half a command's round trip is added) with a whole round trip as the
uncertainty. ArduPilot also sends TIMESYNC requests of its own (tc1 0, every 10 s): they
are not answers and are ignored. ``time_unix_usec`` 0 is "no time source" (``AP_RTC`` not set: no GPS
time yet); PX4 sends no SYSTEM_TIME before 2001.

The clock checks, at the arming moment (ArduPilot): no UTC time from the vehicle by then is
``NO_VEHICLE_TIME`` (its NAV_DELAY would not wait: ``get_time_utc`` returns 0); an offset beyond
``max_clock_offset_s`` is ``CLOCK_OFFSET`` (one of the clocks is wrong: a plan shared in UTC cannot be
flown on it); a clock that may now be ahead of the one the mission was written for (its offset plus
its uncertainty above it: the vehicle could leave early) or that far behind it that the vehicle could
leave more than ``clock_tolerance_s`` late is ``CLOCK_OFFSET`` too (upload it again). The reading judged
is the newest of the measurements made from ``_RESYNC_LEAD_S`` before the arming moment (or from the
start's beginning, when that is later): one that is too uncertain to judge (the written offset still
within it: a round trip longer than usual) is followed by another while it still ends by that moment, so
a short slowdown of the link costs no start, and the arm goes out at its time (on a loaded link its reply and MISSION_START's need what is left). ArduPilot's clock
only ever moves forward (``AP_RTC::set_utc_usec``: "can't allow time to go backwards"), and while
disarmed it may take a newer GPS time; the ``clock_margin_s`` written into the hold lets a measurement
at arming of a clock that did not move (its new uncertainty up to half the margin) pass. A start that
begins late, with no SYSTEM_TIME heard at all, looks again every ``_TIME_POLL_S`` while it is still time.

Never early: an ArduPilot seen leaving before its departure ends ``EARLY`` (its hold was written for
a clock behind the vehicle's); a PX4's ``MISSION_START`` never goes out before it.

Never late: a start that cannot be made by the departure plus ``late_s`` (ArduPilot: before the
departure's whole second on the vehicle's clock, less the clock tolerance and a reply) is not made
(``MISSED``: the flight must be planned again), and a command is never re-sent after that. Commands are
re-sent every ``reply_s`` with ``confirmation`` counting up (MAVLink command protocol) while it is still
time; one ``TEMPORARILY_REJECTED`` ("retrying later should work", MAVLink ``MAV_RESULT``) is sent anew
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
``TIMESYNC``, ``MISSION_CURRENT``, heartbeats and acks from another component of its system (a
companion computer sends ``SYSTEM_TIME`` too: MAVROS) are ignored.
The machines do no I/O and read no clock: ``now`` is the driver's clock, and ``utc_offset_s`` turns
it into UTC (``utc = now + utc_offset_s``).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, replace
from datetime import datetime, timedelta

from gateway.asks import Asks
from gateway.dialect import mavlink
from gateway.errors import GatewayInputError, TransferFailed
from gateway.messages import (
    Address, CommandAck, CommandLong, Heartbeat, Message, MissionCurrent, MissionItemReached, StatusText, SystemTime,
    Timesync,
)
from gateway.protocol import GCS_ADDRESS
from missions.errors import MissionError
from missions.items import Flavour, Mission
from missions.start import retimed, shifted

__all__ = ["StartResult", "StartTiming", "StartOutcome", "StartMission", "ClockReading", "VehicleClock",
           "planned_offset", "on_vehicle_clock"]

_ARM, _START = mavlink.MAV_CMD_COMPONENT_ARM_DISARM, mavlink.MAV_CMD_MISSION_START
_SET_MODE, _GUIDED = mavlink.MAV_CMD_DO_SET_MODE, 4                   # ArduCopter Mode::Number::GUIDED
#: ArduCopter modes (``Mode::Number``) that refuse a ground station's arm (module docstring): AUTO, RTL, LAND,
#: SMART_RTL, and AUTO_RTL (AUTO flying a DO_LAND_START sequence reports it).
_NOT_ARMABLE = frozenset({3, 6, 9, 21, 27})
_SET_INTERVAL, _REQUEST = mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink.MAV_CMD_REQUEST_MESSAGE
_SYSTEM_TIME, _MISSION_CURRENT = mavlink.MAVLINK_MSG_ID_SYSTEM_TIME, mavlink.MAVLINK_MSG_ID_MISSION_CURRENT
#: The interval the start asks its messages at, in µs (1 Hz: what it reads them at).
STREAM_INTERVAL_US = 1_000_000
#: How often the start looks again for a first SYSTEM_TIME when it is due to arm without one.
_TIME_POLL_S = 0.25
#: TIMESYNC requests in one measurement, and their spacing (s): the best round trip of them is used.
_SYNC_BURST, _SYNC_GAP_S = 5, 0.1
#: How long before the arming moment the start measures the vehicle's clock again: room for two
#: measurements whose answers are slow (:meth:`_ClockWatch.burst_s`), the second after the first was too uncertain.
_RESYNC_LEAD_S = 2.0
#: Sends of one unanswered message-interval or message request before the start goes on without it.
_ASK_SENDS = 3
#: SYSTEM_TIME's time_boot_ms is whole milliseconds (``AP_HAL::millis``): its UTC is its boot clock's to 1 ms.
_BOOT_MS_S = 0.001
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
    STOPPED = "stopped before it left"

    @property
    def ok(self) -> bool:
        return self is StartResult.STARTED


@dataclass(frozen=True)
class StartTiming:
    """The start's timing, in seconds (see the module docstring)."""

    arm_lead_s: float = 3.0
    reply_s: float = 0.5
    late_s: float = 0.5
    #: How much later than its departure an ArduPilot may leave: the vehicle's clock may be, at the arming
    #: moment, this far behind the one its NAV_DELAY was written for (measurement uncertainty included),
    #: never ahead of it. Not above the plan's start tolerance (``zsp.deconfliction.START_TOLERANCE_S``).
    clock_tolerance_s: float = 0.5
    #: How much later than the latest the vehicle's clock may be (its measured offset plus uncertainty) an
    #: ArduPilot's NAV_DELAY is written for: room for the measurement again at arming (a clock that did not
    #: move passes it while its uncertainty is at most half of this; a round trip up to about this).
    clock_margin_s: float = 0.1
    #: How long after the departure the vehicle may take to report that it left (its MISSION_CURRENT
    #: stream, about 1 Hz, and the link).
    report_s: float = 2.5
    #: The largest vehicle clock offset planned around: beyond it one of the clocks is wrong (GPS time
    #: is UTC to well under a millisecond; ArduPilot applies the leap seconds, AP_GPS) and a plan shared in
    #: UTC cannot be flown on it.
    max_clock_offset_s: float = 5.0
    #: How long the fleet waits, before an ArduPilot upload, for the vehicle's UTC time (:class:`VehicleClock`).
    clock_wait_s: float = 3.0

    def __post_init__(self) -> None:
        for name in ("arm_lead_s", "reply_s", "late_s", "clock_tolerance_s", "clock_margin_s", "report_s",
                     "max_clock_offset_s", "clock_wait_s"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
                    or value <= 0:
                raise GatewayInputError(f"start timing {name}: must be a positive number of seconds, got {value!r}")
        if self.arm_lead_s >= 10.0:
            raise GatewayInputError(f"start timing arm_lead_s: {self.arm_lead_s:g} s is not below ArduCopter's "
                                    "default DISARM_DELAY (10 s): a landed copter would disarm before it leaves")


@dataclass(frozen=True)
class ClockReading:
    """The vehicle's UTC clock against ours: ``offset_s`` = vehicle UTC − our UTC at one instant, known
    to ``uncertainty_s`` (None: the vehicle told no UTC time; ``heard_time``: it sent a SYSTEM_TIME at all)."""

    offset_s: float | None = None
    uncertainty_s: float = math.inf
    #: The round trip of the TIMESYNC used (None: none answered; the offset comes from SYSTEM_TIME's arrival).
    round_trip_s: float | None = None
    heard_time: bool = False
    #: The message requests the vehicle refused or left unanswered, as readable text.
    refused: tuple[str, ...] = ()

    @property
    def has_utc(self) -> bool:
        return self.offset_s is not None

    def describe(self) -> str:
        if self.offset_s is None:
            return "no UTC time from the vehicle" + ("" if self.heard_time else " (no SYSTEM_TIME)")
        how = "TIMESYNC" if self.round_trip_s is not None else "SYSTEM_TIME arrival"
        return f"vehicle clock {self.offset_s:+.3f} s from ours (±{self.uncertainty_s:.3f} s, {how})"


def planned_offset(reading: ClockReading, timing: StartTiming = StartTiming()) -> float:
    """The offset an ArduPilot's NAV_DELAY is written for: the latest the vehicle's clock may be on ours,
    the measured offset plus its uncertainty (0, our clock, when it has told no UTC time yet), and
    ``clock_margin_s`` more (module docstring). Held until the departure plus that on its clock, the
    vehicle leaves at or after the departure on ours. An offset beyond ``max_clock_offset_s`` raises
    :class:`GatewayInputError`."""
    if reading.offset_s is None:
        return timing.clock_margin_s
    if abs(reading.offset_s) > timing.max_clock_offset_s:
        raise GatewayInputError(f"{reading.describe()}: beyond {timing.max_clock_offset_s:g} s, one of the clocks "
                                "is wrong")
    return reading.offset_s + reading.uncertainty_s + timing.clock_margin_s


def on_vehicle_clock(drone: str, mission: Mission, departure: datetime | None, reading: ClockReading,
                     timing: StartTiming = StartTiming()) -> tuple[Mission, float, str]:
    """An ArduPilot mission held until ``departure`` (our UTC; None: the time its start items say)
    written for the vehicle's clock as ``reading`` found it: ``(mission, the offset it is written for, a
    note for the report)`` (:func:`missions.start.retimed`, :func:`planned_offset`). A vehicle without
    a UTC time yet is written for our clock (a start checks the clock again before it arms); an offset beyond
    ``max_clock_offset_s`` fails the drone before its upload (``CLOCK_OFFSET``)."""
    try:
        offset = planned_offset(reading, timing)
        mission = retimed(mission, departure + timedelta(seconds=offset)) if departure is not None \
            else shifted(mission, offset)
    except (GatewayInputError, MissionError) as exc:
        raise TransferFailed(drone, StartResult.CLOCK_OFFSET, f"{drone}: {exc}; not uploaded") from exc
    clock = "our clock" if reading.offset_s is None else "its clock"
    note = f"{reading.describe()}{' yet' if reading.offset_s is None else ''}: its NAV_DELAY is written on " \
        f"{clock}, for {offset:+.3f} s (the latest it may be, and {timing.clock_margin_s:g} s)"
    return mission, offset, note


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
    #: The vehicle's clock as measured at the arming moment (ArduPilot), or None.
    clock: ClockReading | None = None
    #: The clock offset its NAV_DELAY was written for (ArduPilot: :func:`planned_offset`; 0 for the others).
    clock_offset_s: float = 0.0

    @property
    def late_s(self) -> float | None:
        """How long after its departure the vehicle was seen leaving (None when it did not leave)."""
        return None if self.departed_utc is None else self.departed_utc - self.departure_utc


class _ClockWatch:
    """Asks a vehicle for the messages a start reads and measures its clock; shared by both machines.

    Not a machine itself: its owner forwards messages and timeouts and merges what it sends.
    """

    def __init__(self, vehicle: Address, *, utc_offset_s: float, reply_s: float,
                 streams: tuple[int, ...] = (_SYSTEM_TIME,)) -> None:
        self.vehicle, self.offset, self.reply_s = vehicle, utc_offset_s, reply_s
        # one request at a time: an interval ack does not say which message it answers
        self._asks = Asks(reply_s=reply_s, sends=_ASK_SENDS)
        self._asks.queue = [CommandLong(vehicle.system, vehicle.component, _REQUEST, 0, float(_SYSTEM_TIME))]
        self._asks.queue += [CommandLong(vehicle.system, vehicle.component, _SET_INTERVAL, 0, float(m),
                                         float(STREAM_INTERVAL_US)) for m in streams]
        self.command_rtt: float | None = None
        self.refused: list[str] = []
        self.acked: list[CommandLong] = []
        self._pending: dict[int, float] = {}                # ts1 -> sent at (driver clock)
        self._samples: list[tuple[float, float]] = []      # (round trip, vehicle boot - driver clock) of this burst
        self._best: tuple[float, float] | None = None        # the best sample of the latest burst with answers
        self._burst_left = 0
        self._unanswered: set[int] = set()                  # this burst's requests not answered yet
        self._sync_deadline: float | None = None
        self._utc_minus_boot: float | None = None           # the latest SYSTEM_TIME with a UTC time
        self._arrival: float | None = None                  # the best (largest) vehicle UTC - our UTC at arrival
        self.heard_time = False
        self._stamp = 0

    # --- what it sends ---------------------------------------------------------------------------

    def begin(self, now: float) -> list[Message]:
        return self._asks.next(now) + self.burst(now)

    def burst(self, now: float) -> list[Message]:
        """Measure the boot clock again: a new round of TIMESYNC requests."""
        self._samples, self._burst_left, self._unanswered = [], _SYNC_BURST, set()
        return self._sync(now)

    @property
    def burst_s(self) -> float:
        """The longest a burst takes: its requests' spacing, then ``reply_s`` for the last answers."""
        return (_SYNC_BURST - 1) * _SYNC_GAP_S + self.reply_s

    def _sync(self, now: float) -> list[Message]:
        self._burst_left -= 1
        self._stamp = max(self._stamp + 1, int(now * 1e9))
        self._pending[self._stamp] = now
        self._unanswered.add(self._stamp)
        # the next request, or the end of the burst: every answer in, or reply_s after the last request
        self._sync_deadline = now + (_SYNC_GAP_S if self._burst_left > 0 else self.reply_s)
        return [Timesync(0, self._stamp)]

    def deadline(self) -> float | None:
        return min((d for d in (self._asks.deadline, self._sync_deadline) if d is not None), default=None)

    def on_timeout(self, now: float) -> list[Message]:
        out, given_up = self._asks.on_timeout(now)
        if given_up is not None:
            self.refused.append(f"{self._ask_name(given_up)}: no answer")
        if self._sync_deadline is not None and now >= self._sync_deadline:
            if self._burst_left > 0:
                out += self._sync(now)
            else:
                self._sync_deadline = None                  # the burst is over
        return out

    # --- what it hears ---------------------------------------------------------------------------

    def receive(self, msg: Message, now: float, own_system: int) -> tuple[bool, list[Message]]:
        """``(taken, messages to send)``: whether ``msg`` was this watch's, and what follows it."""
        if isinstance(msg, SystemTime):
            self.heard_time = True
            if msg.time_unix_usec:
                self._utc_minus_boot = msg.time_unix_usec / 1e6 - msg.time_boot_ms / 1e3 - _BOOT_MS_S / 2
                arrival = msg.time_unix_usec / 1e6 - (now + self.offset)
                self._arrival = arrival if self._arrival is None else max(self._arrival, arrival)
            return True, []
        if isinstance(msg, Timesync):
            sent = self._pending.pop(msg.ts1, None) if msg.tc1 != 0 else None
            if sent is not None:                           # an answer to one of ours (not the vehicle's own request)
                rtt = now - sent
                self._samples.append((rtt, msg.tc1 / 1e9 - (sent + now) / 2))
                self._best = min(self._samples)
                self._unanswered.discard(msg.ts1)
                if self._burst_left <= 0 and not self._unanswered:
                    self._sync_deadline = None              # the burst is over: every answer is in
            return True, []
        asks = self._asks
        if isinstance(msg, CommandAck) and asks.asking is not None and msg.command == asks.asking.command \
                and msg.target_system in (0, own_system):
            if msg.result == mavlink.MAV_RESULT_IN_PROGRESS:
                return True, []
            if msg.result == mavlink.MAV_RESULT_TEMPORARILY_REJECTED and asks.sends < _ASK_SENDS:
                asks.deadline = now + self.reply_s          # asked again at the deadline
                return True, []
            if asks.sends == 1:                              # Karn: a round trip only from a message sent once
                self.command_rtt = now - asks.sent_at
            if msg.result == mavlink.MAV_RESULT_ACCEPTED:
                self.acked.append(asks.asking)
            else:
                self.refused.append(f"{self._ask_name(asks.asking)}: "
                                    f"{_RESULT_NAMES.get(msg.result, f'result {msg.result}')}")
            return True, asks.next(now)
        return False, []

    @staticmethod
    def _ask_name(command: CommandLong) -> str:
        name = {_SYSTEM_TIME: "SYSTEM_TIME", _MISSION_CURRENT: "MISSION_CURRENT"}.get(int(command.param1),
                                                                                       f"message {command.param1:g}")
        return f"{'REQUEST_MESSAGE' if command.command == _REQUEST else 'SET_MESSAGE_INTERVAL'} {name}"

    @property
    def asking(self) -> bool:
        return self._asks.asking is not None

    @property
    def measured(self) -> bool:
        """Whether the burst is over (every TIMESYNC sent and answered, or ``reply_s`` given to the last one's
        answer): an answer that comes later still counts, in the next burst."""
        return self._burst_left <= 0 and self._sync_deadline is None

    def reading(self) -> ClockReading:
        refused = tuple(self.refused)
        if self._utc_minus_boot is None:
            return ClockReading(None, heard_time=self.heard_time, refused=refused)
        if self._best is not None:
            rtt, boot_minus_driver = self._best
            return ClockReading(self._utc_minus_boot + boot_minus_driver - self.offset, rtt / 2 + _BOOT_MS_S, rtt,
                                True, refused)
        # no TIMESYNC answer: a SYSTEM_TIME arrives one latency after it was stamped (so its UTC less
        # our arrival time is a lower bound); taken as half a command's round trip, to within the whole
        rtt = self.command_rtt if self.command_rtt is not None else self.reply_s
        return ClockReading(self._arrival + rtt / 2, rtt + _BOOT_MS_S, None, True, refused)


class VehicleClock:
    """Sans-IO: read a vehicle's UTC clock against ours (see the module docstring), for at most
    ``timing.clock_wait_s``: ``outcome`` is the :class:`ClockReading`.

    It ends as soon as the vehicle has told a UTC time and the TIMESYNC burst is over; a vehicle
    without a UTC time keeps it waiting to the end (its SYSTEM_TIME is asked for at 1 Hz).
    """

    def __init__(self, *, vehicle: Address, own: Address = GCS_ADDRESS, utc_offset_s: float = 0.0,
                 start_timing: StartTiming = StartTiming(), drone: str | None = None,
                 streams: tuple[int, ...] = (_SYSTEM_TIME,)) -> None:
        self.vehicle, self.own, self.start_timing = Address(*vehicle), Address(*own), start_timing
        self.drone = drone or f"system {self.vehicle.system}"
        self._watch = _ClockWatch(self.vehicle, utc_offset_s=utc_offset_s, reply_s=start_timing.reply_s,
                                  streams=streams)
        self.outcome: ClockReading | None = None
        self._until: float | None = None

    @property
    def done(self) -> bool:
        return self.outcome is not None

    @property
    def phase(self) -> str:
        return "reading the vehicle's clock"

    def start(self, now: float) -> list[Message]:
        self._until = now + self.start_timing.clock_wait_s
        return self._watch.begin(now)

    def next_deadline(self) -> float | None:
        if self.done:
            return None
        return min(d for d in (self._until, self._watch.deadline()) if d is not None)

    def receive(self, source: Address, msg: Message, now: float) -> list[Message]:
        if self.done or source.system != self.vehicle.system or self.vehicle.component not in (0, source.component):
            return []
        taken, out = self._watch.receive(msg, now, self.own.system)
        if taken:
            self._finish_if_read()
        return out

    def on_timeout(self, now: float) -> list[Message]:
        if self.done:
            return []
        out = self._watch.on_timeout(now) if (d := self._watch.deadline()) is not None and now >= d else []
        if now >= self._until:
            self.outcome = self._watch.reading()
            return out
        self._finish_if_read()
        return out

    def _finish_if_read(self) -> None:
        reading = self._watch.reading()
        if reading.has_utc and self._watch.measured and not self._watch.asking:
            self.outcome = reading


def _stage(command: int) -> str:
    """The start's step a command is, as its messages name it."""
    return {_ARM: "arm", _SET_MODE: "the switch to GUIDED"}.get(command, "MISSION_START")


class _Step(enum.Enum):
    WAIT = "waiting for the departure"
    GUIDED = "switching to GUIDED to arm"
    ARMING = "arming"
    STARTING = "starting the mission"
    HOLDING = "holding until the departure"
    CONFIRMING = "looking for the mission running"
    LISTENING = "listening for why it was refused"
    DISARMING = "disarming"


class StartMission:
    """Start one vehicle's mission at ``departure_utc`` (UTC seconds); see the module docstring.

    ``delay_seq`` is the seq of the ArduPilot mission's last start item, the ``NAV_DELAY`` whose end
    is the departure (required for ArduPilot, which holds its own start; None for the others), and
    ``clock_offset_s`` the vehicle clock's offset (vehicle UTC − ours) its NAV_DELAY was written for:
    it waits until ``departure_utc + clock_offset_s`` on the vehicle's clock (:func:`planned_offset`).
    """

    def __init__(self, departure_utc: float, *, vehicle: Address, flavour: Flavour, delay_seq: int | None = None,
                 utc_offset_s: float = 0.0, own: Address = GCS_ADDRESS, timing: StartTiming = StartTiming(),
                 drone: str | None = None, clock_offset_s: float = 0.0) -> None:
        if not (isinstance(departure_utc, (int, float)) and math.isfinite(departure_utc)):
            raise GatewayInputError(f"departure: {departure_utc!r} is not a UTC time in seconds")
        if not (isinstance(clock_offset_s, (int, float)) and math.isfinite(clock_offset_s)):
            raise GatewayInputError(f"clock offset: {clock_offset_s!r} is not a number of seconds")
        self.holds_own_start = flavour is Flavour.ARDUPILOT
        if self.holds_own_start and delay_seq is None:
            raise GatewayInputError("an ArduPilot mission holds its own start: it needs a first NAV_DELAY (delay_seq)")
        self.departure_utc, self.vehicle, self.flavour = float(departure_utc), Address(*vehicle), flavour
        self.delay_seq, self.offset, self.own, self.timing = delay_seq, utc_offset_s, Address(*own), timing
        self.clock_offset_s = float(clock_offset_s) if self.holds_own_start else 0.0
        self.drone = drone or f"system {self.vehicle.system}"
        self.outcome: StartOutcome | None = None
        self.step: _Step | None = None
        self._departure = self.departure_utc - utc_offset_s     # the departure on the driver's clock
        # The last moment a command may go out (driver's clock). ArduPilot's first NAV_DELAY waits
        # until the departure's whole UTC second on its own clock, and for a second already past until
        # the next day (AP_RTC::get_time_utc): MISSION_START must reach it before that second on its clock.
        vehicle_second = math.floor(self.departure_utc + self.clock_offset_s) - self.clock_offset_s
        self._last_send = (vehicle_second - utc_offset_s - timing.clock_tolerance_s - timing.reply_s
                           if self.holds_own_start else self._departure + timing.late_s)
        self._arm_at = self._departure - (timing.arm_lead_s if self.holds_own_start else 0.0)
        # ArduPilot: SYSTEM_TIME and MISSION_CURRENT asked for, the clock measured (again just before arming)
        self._watch = _ClockWatch(self.vehicle, utc_offset_s=utc_offset_s, reply_s=timing.reply_s,
                                  streams=(_SYSTEM_TIME, _MISSION_CURRENT)) if self.holds_own_start else None
        self._resync_at: float | None = None
        self._resyncing = False                                    # a measurement before arming is under way
        self._clock: ClockReading | None = None                    # as read at the arming moment
        self._deadline: float | None = None
        self._command: CommandLong | None = None
        self._retries = 0
        self._rejected = False                                     # the command was temporarily rejected
        self._may_be_armed = False
        self._failure: tuple[StartResult, str] | None = None      # what a disarm follows
        self._disarms = 0
        self._texts: list[str] = []
        self._texts_at_send = 0                                    # how many it had said when the last command went out
        self._mode: int | None = None                              # the vehicle's flight mode, by its heartbeat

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

    @property
    def asking(self) -> bool:
        """Whether a message request of its own awaits its ack (ArduPilot's SYSTEM_TIME and MISSION_CURRENT):
        a machine beside it asks nothing until then (:mod:`gateway.beside`)."""
        return self._watch is not None and self._watch.asking

    def start(self, now: float) -> list[Message]:
        self.step = _Step.WAIT
        if now > self._last_send:
            if now < self._departure:
                when = (f"its departure is {self._departure - now:.1f} s away, less than the "
                        f"{self._departure - self._last_send:.1f} s it takes to arm and start")
            else:
                when = f"its departure passed {now - self._departure:.1f} s ago"
            return self._end(StartResult.MISSED, f"{self.drone}: {when}: too late to start it on time; plan it again")
        self._deadline = self._arm_at
        out: list[Message] = []
        if self._watch is not None:
            out += self._watch.begin(now)
            resync = self._arm_at - _RESYNC_LEAD_S
            if resync > now + self._watch.burst_s:                # measured again just before it arms
                self._resync_at = resync
            else:                                                 # begun late: this is that measurement
                self._resyncing = True
        return out + (self.on_timeout(now) if now >= self._deadline else [])

    def next_deadline(self) -> float | None:
        if self.done:
            return None
        watch = self._watch.deadline() if self._watch is not None else None
        return min((d for d in (self._deadline, self._resync_at, watch) if d is not None), default=None)

    def receive(self, source: Address, msg: Message, now: float) -> list[Message]:
        if self.done or source.system != self.vehicle.system or self.vehicle.component not in (0, source.component):
            return []
        if self._watch is not None:
            taken, out = self._watch.receive(msg, now, self.own.system)
            if taken:
                return out + self._measured_before_arming(now)
        if isinstance(msg, StatusText):
            self._texts.append(msg.text)
            return self._told() if self.step is _Step.LISTENING else []
        if isinstance(msg, CommandAck) and self._command is not None and msg.command == self._command.command \
                and msg.target_system in (0, self.own.system):
            return self._acked(msg, now)
        if isinstance(msg, MissionCurrent) and self.step in (_Step.STARTING, _Step.HOLDING, _Step.CONFIRMING):
            return self._progress(msg, now)
        if isinstance(msg, MissionItemReached) and self.holds_own_start and msg.seq >= self.delay_seq \
                and self.step in (_Step.STARTING, _Step.HOLDING, _Step.CONFIRMING):
            return self._departed(now)                      # its last NAV_DELAY is over: the takeoff begins
        if isinstance(msg, Heartbeat):
            self._mode = msg.custom_mode
            if self.step is _Step.DISARMING and not msg.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED:
                failure, message = self._failure
                return self._end(failure, f"{message}; it is disarmed", disarmed=True)
        return []

    def on_timeout(self, now: float) -> list[Message]:
        if self.done:
            return []
        out: list[Message] = []
        if self._watch is not None and (due := self._watch.deadline()) is not None and now >= due:
            out += self._watch.on_timeout(now)
        if self._resync_at is not None and now >= self._resync_at:
            self._resync_at, self._resyncing = None, True
            out += self._watch.burst(now)
        out += self._measured_before_arming(now)
        if self._deadline is not None and now >= self._deadline:
            out += self._step_timeout(now)
        return out

    def _measured_before_arming(self, now: float) -> list[Message]:
        """At the end of a measurement before the arming moment: measure again when this one is too
        uncertain to judge the clock (:meth:`_inconclusive`) and another still ends by that moment, so that
        the arm goes out at its time, judged on the newest measurement."""
        if not self._resyncing or not self._watch.measured:
            return []
        self._resyncing = False
        reading = self._watch.reading()
        if self._clock_problem(reading) is None or not self._inconclusive(reading) \
                or now + self._watch.burst_s > self._arm_at:
            return []
        self._resyncing = True
        return self._watch.burst(now)

    def _step_timeout(self, now: float) -> list[Message]:
        if self.step is _Step.WAIT:
            return self._begin(now)
        if self.step is _Step.HOLDING:
            return self._fail(StartResult.NOT_DEPARTED, f"{self.drone}: the mission did not move past its NAV_DELAY "
                              f"by {self.timing.late_s + self.timing.report_s:g} s after the departure", now)
        if self.step is _Step.DISARMING:
            if self._disarms >= _DISARM_SENDS:
                return self._not_disarmed(None)
            return self._send_disarm(now)
        if self.step is _Step.LISTENING:
            return self._told()
        stage = _stage(self._command.command)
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

    def stop(self, now: float, reason: str) -> list[Message]:
        """Stop the start before the vehicle leaves (a re-plan keeps it on the ground): nothing more is
        sent of it, and a vehicle that may be armed is disarmed first (module docstring, "Never left armed");
        it ends ``STOPPED`` with ``reason``."""
        if self.done or self.step is _Step.DISARMING:
            return []
        return self._fail(StartResult.STOPPED, f"{self.drone}: stopped on the ground: {reason}", now)

    # --- steps --------------------------------------------------------------------------------------------

    def _begin(self, now: float) -> list[Message]:
        if not self.holds_own_start:
            self.step = _Step.STARTING
            return self._send(self._mission_start(), now)
        reading = self._watch.reading()
        unread = not reading.heard_time or (reading.has_utc and not self._watch.measured)
        if unread and now + _TIME_POLL_S < self._last_send - _TIME_POLL_S:
            self._deadline = now + _TIME_POLL_S      # started late: give the SYSTEM_TIME asked for a moment
            return []
        self._clock = reading
        if (problem := self._clock_problem(reading)) is not None:
            return self._end(*problem)
        if self._mode in _NOT_ARMABLE:
            self.step = _Step.GUIDED
            return self._send(CommandLong(self.vehicle.system, self.vehicle.component, _SET_MODE, 0,
                                          float(mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), float(_GUIDED)), now)
        return self._arm(now)

    def _arm(self, now: float) -> list[Message]:
        self.step = _Step.ARMING
        return self._send(CommandLong(self.vehicle.system, self.vehicle.component, _ARM, 0, 1.0), now)

    def _clock_problem(self, reading: ClockReading) -> tuple[StartResult, str] | None:
        """Why the ArduPilot's NAV_DELAY would not hold it until its departure, or None."""
        if not reading.has_utc:
            why = "its SYSTEM_TIME says 0: no GPS time yet" if reading.heard_time else \
                "no SYSTEM_TIME, though asked for" + (f" ({'; '.join(reading.refused)})" if reading.refused else "")
            return (StartResult.NO_VEHICLE_TIME, f"{self.drone}: no UTC time from the vehicle by its arming moment "
                    f"({why}): its NAV_DELAY would not wait; not armed")
        if abs(reading.offset_s) > self.timing.max_clock_offset_s:
            return (StartResult.CLOCK_OFFSET, f"{self.drone}: {reading.describe()}, beyond "
                    f"{self.timing.max_clock_offset_s:g} s: one of the clocks is wrong; not armed")
        # it leaves at the departure plus (written offset - its offset), on our clock: never before, and
        # no later than the tolerance, wherever its offset lies in what was measured
        early = reading.offset_s + reading.uncertainty_s - self.clock_offset_s
        late = self.clock_offset_s - (reading.offset_s - reading.uncertainty_s)
        if early > 0:
            why = f"it could leave up to {early:.3f} s before its departure"
        elif late > self.timing.clock_tolerance_s:
            why = f"it could leave up to {late:.2f} s late (more than {self.timing.clock_tolerance_s:g} s)"
        else:
            return None
        return (StartResult.CLOCK_OFFSET, f"{self.drone}: {reading.describe()}; its NAV_DELAY was written for "
                f"{self.clock_offset_s:+.3f} s: {why}; not armed: upload the mission again")

    def _inconclusive(self, reading: ClockReading) -> bool:
        """Whether a clock problem is the measurement's: a clock that did not move since the NAV_DELAY was
        written is still within what was measured (a round trip longer than usual, a link's jitter), so
        a new measurement may pass where this one was too uncertain; a clock shown to have moved is not."""
        if not reading.has_utc or abs(reading.offset_s) > self.timing.max_clock_offset_s:
            return False
        return reading.offset_s - reading.uncertainty_s <= self.clock_offset_s \
            and self.clock_offset_s - (reading.offset_s + reading.uncertainty_s) <= self.timing.clock_tolerance_s

    def _mission_start(self) -> CommandLong:
        # param1 first item, param2 last item: 0, 0 is "the whole mission" on both autopilots
        return CommandLong(self.vehicle.system, self.vehicle.component, _START, 0, 0.0, 0.0)

    def _arms(self, command: CommandLong) -> bool:
        """Whether ``command`` arms the vehicle: the arm, or PX4's and generic MISSION_START."""
        return command.param1 == 1.0 if command.command == _ARM else not self.holds_own_start

    def _send(self, command: CommandLong, now: float, confirmation: int = 0) -> list[Message]:
        self._may_be_armed |= self._arms(command)
        self._rejected = False
        self._texts_at_send = len(self._texts)
        self._command = replace(command, confirmation=confirmation)
        self._deadline = now + self.timing.reply_s
        return [self._command]

    def _acked(self, ack: CommandAck, now: float) -> list[Message]:
        if ack.result == mavlink.MAV_RESULT_IN_PROGRESS:
            return []
        if self.step is _Step.DISARMING:                    # an ACCEPTED may be the arm's: the heartbeat tells
            return [] if ack.result == mavlink.MAV_RESULT_ACCEPTED else self._not_disarmed(ack.result)
        name = _stage(ack.command)
        if ack.result != mavlink.MAV_RESULT_ACCEPTED and self._arms(self._command):
            self._may_be_armed = False                      # refused: it did not arm
        if ack.result == mavlink.MAV_RESULT_TEMPORARILY_REJECTED and now + self.timing.reply_s <= self._last_send:
            self._rejected = True                           # sent anew at the deadline, still in time
            self._deadline = now + self.timing.reply_s
            return []
        if ack.result != mavlink.MAV_RESULT_ACCEPTED:
            return self._refused(f"{self.drone}: {name} {_RESULT_NAMES.get(ack.result, f'result {ack.result}')}", now)
        if ack.command == _SET_MODE:
            self._mode = _GUIDED
            return self._arm(now)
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
        early = self.departure_utc - utc                    # seen after it left: earlier still if positive
        if self.holds_own_start and early > 0:
            return self._end(StartResult.EARLY, f"{self.drone}: left {early:.3f} s before its departure", utc)
        return self._end(StartResult.STARTED, "", utc)

    def _said(self) -> str:
        return f" ({'; '.join(self._texts[-2:])})" if self._texts else ""

    def _refused(self, message: str, now: float) -> list[Message]:
        """A command refused. Why comes after the ack (ArduPilot queues its STATUSTEXT, "Arm: ..." or "PreArm:
        ...", and sends it from its next update, ``GCS::service_statustext_queue``; it may also come first): a vehicle
        that may be armed is disarmed at once, one that has said something since the command went out is taken at
        its word, and any other is listened to for a reply's time, or until it says something, so that the failure
        says why."""
        if self._may_be_armed or len(self._texts) > self._texts_at_send:
            return self._fail(StartResult.REFUSED, message + self._said(), now)
        self.step, self._failure = _Step.LISTENING, (StartResult.REFUSED, message)
        self._command, self._deadline = None, now + self.timing.reply_s
        return []

    def _told(self) -> list[Message]:
        """End a refusal with the vehicle's last words (:meth:`_said`)."""
        failure, message = self._failure
        return self._end(failure, message + self._said())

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
        self.outcome = StartOutcome(result, message, self.departure_utc, departed, self._retries, disarmed,
                                    self._clock, self.clock_offset_s)
        self._deadline = None
        return []
