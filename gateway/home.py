"""Does the vehicle stand where its mission starts? :class:`ReadHome` asks it, :func:`judge` decides.

A mission is planned from its drone's origin (its takeoff point, ``Mission.home``); a vehicle standing
elsewhere flies the whole route displaced, outside its corridor. Before anything is uploaded the
vehicle's home and position are read and each compared with that point; beyond
:attr:`HomeCheck.limit_m` (``zsp upload --allow-home-offset``) the drone is refused and nothing else
is sent to it.

Why both, and not one as a fallback for the other (firmware sources):

* The takeoff climbs where the vehicle stands: ArduCopter's ``ModeAuto::takeoff_start``
  (ArduCopter/mode_auto.cpp) sets the takeoff's horizontal target to ``current_loc``. So the position
  (``GLOBAL_POSITION_INT``) says where the mission really starts.
* The home is where a return goes (a mission ending in ``RETURN_TO_LAUNCH``, an RTL), and ArduPilot's
  relative altitudes are above it. ArduCopter sets it once its EKF has an origin and a position
  (ArduCopter/commands.cpp ``Copter::update_home_from_EKF`` → ``set_home_to_current_location``) and
  again at arming to where it stands, unless a ground station locked it (AP_Arming_Copter.cpp
  ``AP_Arming_Copter::arm``). So before arming an ArduCopter's home is where it got its fix, which a
  vehicle carried since then has left. PX4 moves its home with the vehicle while disarmed, whenever it
  is more than twice its position error (at least 1 m) away (src/modules/commander/HomePosition.cpp
  ``HomePosition::update``, ``hasMovedFromCurrentHomeLocation``).
* A home is also the sign of a position worth reading: ArduPilot sends ``GLOBAL_POSITION_INT`` with
  zeros before its first position (libraries/GCS_MAVLink/GCS_Common.cpp ``send_global_position_int``:
  "we send stale data"), and sets home only from a position. So a position counts only when it came
  after the home; a vehicle with no home is refused (``NO_HOME``): it has no GPS fix yet, so there is
  nothing to compare, and it could not fly the mission either. One that does not tell its position is
  judged on its home alone, and the note says so.

Asking as the firmware expects: ``MAV_CMD_REQUEST_MESSAGE`` with param1 the message id.

* ArduPilot (GCS_Common.cpp ``handle_command_request_message``): ``send_message(id)`` and ``ACCEPTED``
  for any message it knows; ``send_home_position`` then sends nothing while ``!home_is_set()``. So an
  accepted request may bring no ``HOME_POSITION``. When its home is set, ``AP_AHRS::set_home`` sends one
  to every link unasked (``GCS_SEND_MESSAGE(MSG_HOME)``). Seen on ArduCopter V4.7.0-dev SITL: requests
  ACCEPTED with nothing for 20 s after power-on, then ``HOME_POSITION`` unasked with the EKF origin.
* PX4 (src/modules/mavlink/mavlink_receiver.cpp ``handle_request_message_command``): the stream's
  ``request_message`` → ``send()``, ``ACCEPTED`` when it sent one, else ``DENIED``;
  streams/HOME_POSITION.hpp sends only a home with ``valid_hpos``. A normal link also streams
  ``HOME_POSITION`` at 0.5 Hz and ``GLOBAL_POSITION_INT`` at 5 Hz unasked (mavlink_main.cpp
  ``configure_streams_to_default``).

So :class:`ReadHome` asks for ``HOME_POSITION`` every ``reply_s`` until one comes (asked or not) or
``wait_s`` has passed (a vehicle getting its fix meanwhile is read), then for ``GLOBAL_POSITION_INT``
up to :data:`POSITION_ASKS` times. One request is out at a time: a ``COMMAND_ACK`` does not say
which message it answers. Only the vehicle's own component counts (unless its address has component
0). Distances are geodesic on WGS84 (:func:`planner.airspace.geo.pair_distances`), horizontal only.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, replace

from gateway.dialect import mavlink
from gateway.errors import GatewayInputError
from gateway.messages import Address, CommandAck, CommandLong, GlobalPositionInt, HomePosition, Message
from gateway.options import HOME_OFFSET_M, HOME_WAIT_S
from gateway.protocol import GCS_ADDRESS
from missions.items import Home
from planner.airspace.geo import pair_distances

__all__ = ["HomeCheck", "HomeResult", "HomeReading", "HomeOutcome", "ReadHome", "judge", "POSITION_ASKS"]

_REQUEST = mavlink.MAV_CMD_REQUEST_MESSAGE
_HOME, _POSITION = mavlink.MAVLINK_MSG_ID_HOME_POSITION, mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT
_NAMES = {_HOME: "HOME_POSITION", _POSITION: "GLOBAL_POSITION_INT"}
#: Requests for GLOBAL_POSITION_INT, once the home is known, before the vehicle is judged on its home alone.
POSITION_ASKS = 3
_RESULT_NAMES = {mavlink.MAV_RESULT_ACCEPTED: "accepted", mavlink.MAV_RESULT_TEMPORARILY_REJECTED:
                 "temporarily rejected", mavlink.MAV_RESULT_DENIED: "denied", mavlink.MAV_RESULT_UNSUPPORTED:
                 "unsupported", mavlink.MAV_RESULT_FAILED: "failed"}


@dataclass(frozen=True)
class HomeCheck:
    """How far a vehicle may stand from its mission's takeoff point (``limit_m``, metres), how long its
    home is waited for (``wait_s``) and how long each request is given (``reply_s``)."""

    limit_m: float = HOME_OFFSET_M
    wait_s: float = HOME_WAIT_S
    reply_s: float = 0.5

    def __post_init__(self) -> None:
        for name in ("limit_m", "wait_s", "reply_s"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
                    or value <= 0:
                raise GatewayInputError(f"home check {name}: must be a positive number, got {value!r}")


class HomeResult(enum.Enum):
    """How the check ended."""

    AT_TAKEOFF = "at its takeoff point"
    TOO_FAR = "not at its takeoff point"
    NO_HOME = "no home position"

    @property
    def ok(self) -> bool:
        return self is HomeResult.AT_TAKEOFF


@dataclass(frozen=True)
class HomeReading:
    """What the vehicle told: its home and its position as ``(lat, lon)`` degrees (None: not told), and
    how its last request for the missing one was answered (readable, "" when nothing was missing)."""

    home: tuple[float, float] | None = None
    position: tuple[float, float] | None = None
    asked: str = ""


@dataclass(frozen=True)
class HomeOutcome:
    """The verdict: ``result``, a readable ``message`` (the note of a drone that passed), the distances
    from the takeoff point (metres; None: not told) and the limit."""

    result: HomeResult
    message: str
    home_m: float | None = None
    position_m: float | None = None
    limit_m: float = HOME_OFFSET_M

    @property
    def offset_m(self) -> float | None:
        """The larger of the two distances told (what was judged)."""
        told = [d for d in (self.home_m, self.position_m) if d is not None]
        return max(told) if told else None


def judge(drone: str, reading: HomeReading, takeoff: Home, check: HomeCheck) -> HomeOutcome:
    """The verdict on ``reading`` for a mission whose takeoff point is ``takeoff``: the home and the
    position told are each compared with it, the farther decides; no home is ``NO_HOME``."""
    at = f"{takeoff.lat:.7f}, {takeoff.lon:.7f}"
    if reading.home is None:
        return HomeOutcome(HomeResult.NO_HOME, f"{drone}: no home position from the vehicle in {check.wait_s:g} s"
                           f"{f' ({reading.asked})' if reading.asked else ''}: no GPS fix yet, or it does not tell "
                           f"it; cannot check that it stands at its takeoff point {at}; not uploaded",
                           limit_m=check.limit_m)
    told = [p for p in (reading.home, reading.position) if p is not None]
    lat, lon = zip(*told)
    distances = [float(d) for d in pair_distances(lat, lon, [takeoff.lat] * len(told), [takeoff.lon] * len(told))]
    home_m, position_m = distances[0], distances[1] if len(distances) > 1 else None
    away = ", ".join(([f"position {position_m:.1f} m"] if position_m is not None else []) + [f"home {home_m:.1f} m"])
    outcome = HomeOutcome(HomeResult.AT_TAKEOFF, "", home_m, position_m, check.limit_m)
    if outcome.offset_m > check.limit_m:
        return replace(outcome, result=HomeResult.TOO_FAR, message=f"{drone}: not at its takeoff point {at}: {away} "
                       f"from it, more than the {check.limit_m:g} m allowed; not uploaded")
    unknown = "" if position_m is not None else f"; its position was not told ({reading.asked})"
    return replace(outcome, message=f"at its takeoff point: {away} from it (limit {check.limit_m:g} m){unknown}")


class ReadHome:
    """Sans-IO: read a vehicle's home and position (see the module docstring) and judge them against
    ``takeoff``; ``outcome`` is the :class:`HomeOutcome` (``reading`` what was told)."""

    phase = "reading its home"

    def __init__(self, takeoff: Home, *, vehicle: Address, own: Address = GCS_ADDRESS,
                 check: HomeCheck = HomeCheck(), drone: str | None = None) -> None:
        self.takeoff, self.vehicle, self.own, self.check = takeoff, Address(*vehicle), Address(*own), check
        self.drone = drone or f"system {self.vehicle.system}"
        self.outcome: HomeOutcome | None = None
        self.reading: HomeReading | None = None
        self._home: tuple[float, float] | None = None
        self._position: tuple[float, float] | None = None
        self._asking: int | None = None          # the message id of the request out
        self._sends: dict[int, int] = {_HOME: 0, _POSITION: 0}
        self._answers: dict[int, str] = {}        # message id -> how its last request was answered
        self._unsupported: set[int] = set()
        self._ask_deadline: float | None = None
        self._until: float | None = None

    @property
    def done(self) -> bool:
        return self.outcome is not None

    def start(self, now: float) -> list[Message]:
        self._until = now + self.check.wait_s
        return self._ask(_HOME, now)

    def next_deadline(self) -> float | None:
        if self.done:
            return None
        return min(d for d in (self._until, self._ask_deadline) if d is not None)

    def receive(self, source: Address, msg: Message, now: float) -> list[Message]:
        if self.done or source.system != self.vehicle.system or self.vehicle.component not in (0, source.component):
            return []
        if isinstance(msg, HomePosition):
            first = self._home is None
            self._home = (msg.latitude / 1e7, msg.longitude / 1e7)
            return self._ask(_POSITION, now) if first else []
        if isinstance(msg, GlobalPositionInt) and self._home is not None:
            self._position = (msg.lat / 1e7, msg.lon / 1e7)
            return self._end()
        if isinstance(msg, CommandAck) and msg.command == _REQUEST and self._asking is not None \
                and msg.target_system in (0, self.own.system) and msg.result != mavlink.MAV_RESULT_IN_PROGRESS:
            self._answers[self._asking] = _RESULT_NAMES.get(msg.result, f"result {msg.result}")
            if msg.result == mavlink.MAV_RESULT_UNSUPPORTED:
                self._unsupported.add(self._asking)      # asked no more; a message may still come unasked
        return []

    def on_timeout(self, now: float) -> list[Message]:
        if self.done:
            return []
        if now >= self._until:
            return self._end()
        if self._ask_deadline is not None and now >= self._ask_deadline:
            if self._home is None:
                return self._ask(_HOME, now)
            if self._sends[_POSITION] >= POSITION_ASKS or _POSITION in self._unsupported:
                return self._end()
            return self._ask(_POSITION, now)
        return []

    def _ask(self, msg_id: int, now: float) -> list[Message]:
        self._ask_deadline = now + self.check.reply_s
        if msg_id in self._unsupported:
            self._asking = None
            return []
        self._asking = msg_id
        self._sends[msg_id] += 1
        return [CommandLong(self.vehicle.system, self.vehicle.component, _REQUEST, min(self._sends[msg_id] - 1, 255),
                            float(msg_id))]

    def _end(self) -> list[Message]:
        missing = _HOME if self._home is None else _POSITION if self._position is None else None
        asked = "" if missing is None else self._asked(missing)
        self.reading = HomeReading(self._home, self._position, asked)
        self.outcome = judge(self.drone, self.reading, self.takeoff, self.check)
        self._ask_deadline = None
        return []

    def _asked(self, msg_id: int) -> str:
        sends, answer = self._sends[msg_id], self._answers.get(msg_id)
        said = "no answer" if answer is None else f"{answer}, none sent" if answer == "accepted" else answer
        return f"{_NAMES[msg_id]} asked {sends} time{'s' if sends != 1 else ''}: {said}"
