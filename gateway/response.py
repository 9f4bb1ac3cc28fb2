"""Sans-IO planned response to a nonconforming flight: command it, and confirm it from the vehicle.

A :class:`Response` carries out one :class:`Policy` on one vehicle: ``ALERT`` sends nothing (the
monitor only reports); ``HOLD`` stops it where it is; ``RETURN`` sends it home on the way it came, the
failsafe :mod:`gateway.fence` configures; ``LAND`` lands it where it is. Each is one
``MAV_CMD_DO_SET_MODE`` (COMMAND_LONG), as each firmware takes it:

* **ArduPilot** (Copter): param1 ``MAV_MODE_FLAG_CUSTOM_MODE_ENABLED``, param2 the mode number
  (ArduCopter/mode.h ``Mode::Number``: LOITER 5, SMART_RTL 21, LAND 9); ``GCS_MAVLINK::_set_mode_common``
  (libraries/GCS_MAVLink/GCS_Common.cpp) answers ``ACCEPTED``, or ``FAILED`` when ``Copter::set_mode``
  refuses (SmartRTL without a recorded path: ``ModeSmartRTL::init``). LOITER holds at the stopping
  point (``AC_Loiter::init_target``); SmartRTL retraces the flown path, the airways
  (``FENCE_ACTION`` 5's return, :mod:`gateway.fence`).
* **PX4**: param1 the same flag, param2 the main mode AUTO (4), param3 the sub mode (px4_custom_mode.h:
  LOITER 3, RTL 5, LAND 6), handled by ``Commander::handle_command`` (``VEHICLE_CMD_DO_SET_MODE``);
  Return follows the mission path back with ``RTL_TYPE`` 2, which :mod:`gateway.fence` sets.

A command is sent again every ``reply_s`` (``confirmation`` counting up, the MAVLink command protocol)
until acked, at most ``sends`` times while the vehicle is heard (a send into a silent link, nothing heard
from the vehicle for ``reply_s``, does not count: the command goes on until the link is back); a refusal
ends the response ``REFUSED``. Then it is *confirmed*
from the vehicle: its HEARTBEAT's ``custom_mode`` is the mode commanded (:attr:`Outcome.mode_at`), and
its position shows the mode flown (:attr:`Outcome.settled_at`): a hold once its ground speed is below
``HOLD_SPEED_M_S``, a return or a landing once it is on the ground and disarmed. The machine does no
I/O and reads no clock.

A flight that has not left the ground is not flown into a mode: ``on_ground`` stops it there instead,
whatever the policy, with ``MAV_CMD_COMPONENT_ARM_DISARM`` param1 0, not forced (param2 0), sent and
acked as above and settled by a ``HEARTBEAT`` without the armed flag. The firmware takes it only on the
ground: ArduCopter's ``AP_Arming_Copter::disarm`` refuses a MAVLink disarm unless ``land_complete``
(``FAILED``), PX4's ``Commander::disarm`` answers "Disarming denied: not landed"
(``TEMPORARILY_REJECTED``); a refusal ends it ``REFUSED``: the vehicle has left the ground.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, replace

from gateway.dialect import mavlink
from gateway.errors import GatewayInputError
from gateway.messages import Address, CommandAck, CommandLong, Message
from gateway.protocol import GCS_ADDRESS
from gateway.telemetry import Landed, Mode, Position, Sample
from missions.items import Flavour

__all__ = ["Policy", "ResponseResult", "Outcome", "Response", "HOLD_SPEED_M_S"]

#: m/s: a hold is confirmed once the ground speed is below this.
HOLD_SPEED_M_S = 0.5
#: Sends of one command before the response gives up on its ack.
SENDS = 5
_DO_SET_MODE, _CUSTOM = mavlink.MAV_CMD_DO_SET_MODE, float(mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED)
_ARM_DISARM = mavlink.MAV_CMD_COMPONENT_ARM_DISARM
_NAMES = {_DO_SET_MODE: "DO_SET_MODE", _ARM_DISARM: "the disarm"}
_PX4_AUTO = 4


class Policy(enum.Enum):
    """What to do with a flight that falls out of conformance (a scenario's ``monitor.response``)."""

    ALERT = "alert"
    HOLD = "hold"
    RETURN = "return"
    LAND = "land"


#: Per policy and flavour, the DO_SET_MODE parameters (param2, param3) and the HEARTBEAT custom_mode they give.
_MODES = {
    (Policy.HOLD, Flavour.ARDUPILOT): (5.0, 0.0, 5), (Policy.RETURN, Flavour.ARDUPILOT): (21.0, 0.0, 21),
    (Policy.LAND, Flavour.ARDUPILOT): (9.0, 0.0, 9),
    (Policy.HOLD, Flavour.PX4): (_PX4_AUTO, 3.0, _PX4_AUTO << 16 | 3 << 24),
    (Policy.RETURN, Flavour.PX4): (_PX4_AUTO, 5.0, _PX4_AUTO << 16 | 5 << 24),
    (Policy.LAND, Flavour.PX4): (_PX4_AUTO, 6.0, _PX4_AUTO << 16 | 6 << 24),
}


class ResponseResult(enum.Enum):
    SENT = "commanded, not yet confirmed"
    CONFIRMED = "confirmed by its mode"
    SETTLED = "confirmed by its mode and position"
    REFUSED = "refused"
    NO_ANSWER = "no answer"
    ALERTED = "alert only"


@dataclass(frozen=True)
class Outcome:
    """How a response went: when it was commanded, acked, its mode seen and its position settled (driver clock)."""

    policy: Policy
    result: ResponseResult
    started_at: float
    mode: int | None = None
    acked_at: float | None = None
    mode_at: float | None = None
    settled_at: float | None = None
    message: str = ""
    #: Stopped on the ground (disarmed) rather than flown into the policy's mode.
    on_ground: bool = False


class Response:
    """One policy carried out on one vehicle (module docstring). Not thread-safe."""

    def __init__(self, policy: Policy, vehicle: Address, flavour: Flavour, *, own: Address = GCS_ADDRESS,
                 reply_s: float = 0.5, sends: int = SENDS, on_ground: bool = False) -> None:
        if not on_ground and policy is not Policy.ALERT and (policy, flavour) not in _MODES:
            raise GatewayInputError(f"response {policy.value}: no flight mode for a {flavour.value} vehicle")
        self.policy, self.vehicle, self.flavour, self.own = policy, Address(*vehicle), flavour, Address(*own)
        self.reply_s, self.sends, self.on_ground = reply_s, sends, on_ground
        self.outcome: Outcome | None = None
        self._command: CommandLong | None = None
        self._sent = 0                                     # sends counted against ``sends``
        self._transmissions = 0                            # every send, for its confirmation
        self._deadline: float | None = None
        self._armed = True

    @property
    def done(self) -> bool:
        """Whether nothing more is sent or awaited."""
        return self.outcome is not None and self.outcome.result not in (ResponseResult.SENT, ResponseResult.CONFIRMED)

    def start(self, now: float) -> list[Message]:
        if self.on_ground:
            self.outcome = Outcome(self.policy, ResponseResult.SENT, now, on_ground=True)
            self._command = CommandLong(self.vehicle.system, self.vehicle.component, _ARM_DISARM, 0, 0.0, 0.0)
            return self._send(now)
        if self.policy is Policy.ALERT:
            self.outcome = Outcome(self.policy, ResponseResult.ALERTED, now)
            return []
        param2, param3, mode = _MODES[(self.policy, self.flavour)]
        self.outcome = Outcome(self.policy, ResponseResult.SENT, now, mode)
        self._command = CommandLong(self.vehicle.system, self.vehicle.component, _DO_SET_MODE, 0, _CUSTOM, param2,
                                    param3)
        return self._send(now)

    def _send(self, now: float) -> list[Message]:
        self._sent += 1
        self._transmissions += 1
        self._deadline = now + self.reply_s
        return [replace(self._command, confirmation=min(self._transmissions - 1, 255))]

    def next_deadline(self) -> float | None:
        return None if self.done else self._deadline

    def on_timeout(self, now: float, heard_at: float | None = None) -> list[Message]:
        """Send the command again when due; ``heard_at`` is when anything last came from the vehicle."""
        if self._deadline is None or now < self._deadline or self.done:
            return []
        if heard_at is None or now - heard_at > self.reply_s:
            self._sent -= 1                                # into a silent link: not counted
        if self._sent < self.sends:
            return self._send(now)
        self._deadline = None
        if self.outcome.mode_at is None:
            self.outcome = replace(self.outcome, result=ResponseResult.NO_ANSWER,
                                   message=f"no answer to {_NAMES[self._command.command]} after {self._sent} sends")
        return []

    def receive(self, source: Address, msg: Message, now: float) -> list[Message]:
        """An ack of the command (its other messages come as samples, :meth:`sample`)."""
        if self.done or self._command is None or source.system != self.vehicle.system \
                or not isinstance(msg, CommandAck) or msg.command != self._command.command \
                or msg.result == mavlink.MAV_RESULT_IN_PROGRESS or msg.target_system not in (0, self.own.system):
            return []
        self._deadline = None
        if msg.result != mavlink.MAV_RESULT_ACCEPTED:
            self.outcome = replace(self.outcome, result=ResponseResult.REFUSED, acked_at=now,
                                   message=f"{_NAMES[msg.command]} refused (MAV_RESULT {msg.result})")
        elif self.outcome.acked_at is None:
            self.outcome = replace(self.outcome, acked_at=now)
        return []

    def sample(self, sample: Sample) -> None:
        """Confirm the response from the vehicle's telemetry (module docstring)."""
        outcome = self.outcome
        if outcome is not None and outcome.on_ground and not self.done:
            if isinstance(sample, Mode) and not sample.armed:      # disarmed: on the ground (the firmware's word)
                self._deadline = None
                self.outcome = replace(outcome, result=ResponseResult.SETTLED, mode_at=sample.t, settled_at=sample.t,
                                       message="stopped on the ground: disarmed")
            return
        if outcome is None or outcome.mode is None or self.done:
            return
        if isinstance(sample, Mode):
            self._armed = sample.armed
            if sample.custom_mode == outcome.mode and outcome.mode_at is None:
                self._deadline = None
                self.outcome = outcome = replace(outcome, result=ResponseResult.CONFIRMED, mode_at=sample.t)
        if outcome.mode_at is None:
            return
        if self.policy is Policy.HOLD and isinstance(sample, Position) and sample.ground_speed < HOLD_SPEED_M_S:
            self.outcome = replace(outcome, result=ResponseResult.SETTLED, settled_at=sample.t)
        elif self.policy in (Policy.RETURN, Policy.LAND) and isinstance(sample, (Mode, Landed)) \
                and not self._armed and (not isinstance(sample, Landed) or sample.on_ground):
            self.outcome = replace(outcome, result=ResponseResult.SETTLED, settled_at=sample.t)
