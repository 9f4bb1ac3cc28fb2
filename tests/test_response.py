"""gateway.response, the sans-IO planned response, per flavour: the DO_SET_MODE it sends (checked against
pymavlink's tables of ArduCopter's and PX4's modes), its confirmation from HEARTBEAT and position, and its
re-sends, refusals and timeouts (a silent link not counted)."""

from __future__ import annotations

import pytest
from pymavlink import mavutil

from gateway.dialect import mavlink
from gateway.errors import GatewayInputError
from gateway.messages import Address, CommandAck, CommandLong
from gateway.response import HOLD_SPEED_M_S, SENDS, Policy, Response, ResponseResult
from gateway.telemetry import Landed, Mode, Position
from missions.items import Flavour

VEHICLE = Address(3, 1)
REPLY_S = 0.5
#: pymavlink's names of the modes each policy asks for.
ARDUCOPTER = {Policy.HOLD: "LOITER", Policy.RETURN: "SMART_RTL", Policy.LAND: "LAND"}
PX4 = {Policy.HOLD: "LOITER", Policy.RETURN: "RTL", Policy.LAND: "LAND"}
MOVING = (Policy.HOLD, Policy.RETURN, Policy.LAND)


def commanded_mode(command: CommandLong, flavour: Flavour) -> tuple[str, int]:
    """The mode a DO_SET_MODE asks for, by pymavlink's name, and the HEARTBEAT custom_mode it gives."""
    assert command.command == mavlink.MAV_CMD_DO_SET_MODE
    assert int(command.param1) & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    if flavour is Flavour.ARDUPILOT:
        number = int(command.param2)
        return mavutil.mode_mapping_acm[number], number
    main, sub = int(command.param2), int(command.param3)
    [name] = [n for n, (_, m, s) in mavutil.px4_map.items() if (m, s) == (main, sub)]
    return name, main << 16 | sub << 24


def ack(result=mavlink.MAV_RESULT_ACCEPTED, command=mavlink.MAV_CMD_DO_SET_MODE) -> CommandAck:
    return CommandAck(command, result, target_system=255, target_component=190)


def started(policy: Policy, flavour: Flavour = Flavour.ARDUPILOT, now: float = 10.0) -> tuple[Response, CommandLong]:
    response = Response(policy, VEHICLE, flavour, reply_s=REPLY_S)
    [command] = response.start(now)
    return response, command


@pytest.mark.parametrize("flavour, names", [(Flavour.ARDUPILOT, ARDUCOPTER), (Flavour.PX4, PX4)])
@pytest.mark.parametrize("policy", MOVING)
def test_each_policy_commands_its_firmwares_mode(flavour, names, policy):
    response, command = started(policy, flavour)
    assert (command.target_system, command.target_component, command.confirmation) == (3, 1, 0)
    name, custom_mode = commanded_mode(command, flavour)
    assert name == names[policy]
    assert response.outcome.mode == custom_mode and response.outcome.result is ResponseResult.SENT
    if flavour is Flavour.PX4:
        assert mavutil.interpret_px4_mode(mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, custom_mode) == names[policy]


def test_alert_sends_nothing_and_is_done():
    response = Response(Policy.ALERT, VEHICLE, Flavour.PX4)
    assert response.start(5.0) == [] and response.done
    assert response.outcome.result is ResponseResult.ALERTED and response.next_deadline() is None


def test_a_flavour_without_the_mode_is_refused():
    with pytest.raises(GatewayInputError, match="no flight mode"):
        Response(Policy.HOLD, VEHICLE, Flavour.GENERIC)
    assert Response(Policy.ALERT, VEHICLE, Flavour.GENERIC).start(0.0) == []


def test_the_command_is_sent_again_each_reply_s_with_its_confirmation_counting_up_until_acked():
    response, first = started(Policy.HOLD)
    sends = [first]
    now = 10.0
    while True:
        assert response.next_deadline() == pytest.approx(now + REPLY_S)
        now += REPLY_S - 1e-3
        assert response.on_timeout(now, heard_at=now) == []                    # not yet due
        now += 1e-3
        out = response.on_timeout(now, heard_at=now)
        if not out:
            break
        sends += out
    assert [c.confirmation for c in sends] == list(range(SENDS))
    assert response.outcome.result is ResponseResult.NO_ANSWER and response.done
    assert response.outcome.message == f"no answer to DO_SET_MODE after {SENDS} sends"


def test_sends_into_a_silent_link_are_not_counted():
    """Not counted against SENDS, but each still a transmission: its confirmation counts up (a command
    resent into a loaded machine's silence was still sent again, as the vehicle may see)."""
    response, first = started(Policy.LAND)
    now, heard, sends = 10.0, 10.0, [first]
    for _ in range(3 * SENDS):                          # nothing heard from the vehicle all along
        now += REPLY_S
        sends += response.on_timeout(now, heard_at=heard)
    assert len(sends) == 3 * SENDS + 1 and not response.done
    assert [c.confirmation for c in sends] == list(range(len(sends)))
    for _ in range(SENDS):                              # heard again: now they count
        now += REPLY_S
        response.on_timeout(now, heard_at=now)
    assert response.outcome.result is ResponseResult.NO_ANSWER


def test_an_ack_stops_the_sends_and_a_refusal_ends_it():
    response, _ = started(Policy.RETURN)
    assert response.receive(VEHICLE, ack(mavlink.MAV_RESULT_IN_PROGRESS), 10.1) == []
    assert response.next_deadline() is not None                                  # in progress: still waiting
    response.receive(VEHICLE, ack(command=mavlink.MAV_CMD_SET_MESSAGE_INTERVAL), 10.1)
    response.receive(Address(4, 1), ack(), 10.1)                                 # another vehicle's
    assert response.outcome.acked_at is None
    response.receive(VEHICLE, ack(), 10.2)
    assert response.outcome.acked_at == 10.2 and response.next_deadline() is None
    refused, _ = started(Policy.RETURN)
    refused.receive(VEHICLE, ack(mavlink.MAV_RESULT_FAILED), 10.3)
    assert refused.outcome.result is ResponseResult.REFUSED and refused.done
    assert refused.outcome.message == f"DO_SET_MODE refused (MAV_RESULT {mavlink.MAV_RESULT_FAILED})"


def _position(t: float, speed: float) -> Position:
    return Position(t, 21.88, -102.29, 50.0, speed, 0.0, 0.0, int(t * 1000))


def test_a_hold_is_confirmed_by_its_mode_then_settled_once_slower_than_hold_speed():
    response, command = started(Policy.HOLD)
    _, custom = commanded_mode(command, Flavour.ARDUPILOT)
    response.sample(_position(10.5, 0.1))                         # slow, but not yet in its mode: nothing
    response.sample(Mode(10.6, 3, True))                          # still AUTO
    assert response.outcome.result is ResponseResult.SENT
    response.sample(Mode(11.0, custom, True))
    assert (response.outcome.result, response.outcome.mode_at) == (ResponseResult.CONFIRMED, 11.0)
    assert response.next_deadline() is None                       # its mode is proof enough of the command
    response.sample(_position(11.2, HOLD_SPEED_M_S + 0.01))
    assert response.outcome.result is ResponseResult.CONFIRMED
    response.sample(_position(12.0, HOLD_SPEED_M_S - 0.01))
    assert (response.outcome.result, response.outcome.settled_at) == (ResponseResult.SETTLED, 12.0) and response.done


@pytest.mark.parametrize("flavour", [Flavour.ARDUPILOT, Flavour.PX4])
@pytest.mark.parametrize("policy", [Policy.RETURN, Policy.LAND])
def test_a_return_or_landing_is_settled_once_on_the_ground_and_disarmed(flavour, policy):
    response, command = started(policy, flavour)
    _, custom = commanded_mode(command, flavour)
    response.sample(Mode(11.0, custom, True))
    response.sample(_position(11.5, 0.0))                         # stopped in the air: not settled
    response.sample(Landed(20.0, mavlink.MAV_LANDED_STATE_ON_GROUND))   # down but armed
    assert response.outcome.result is ResponseResult.CONFIRMED
    response.sample(Mode(21.0, custom, False))
    assert (response.outcome.result, response.outcome.settled_at) == (ResponseResult.SETTLED, 21.0)


def test_a_heartbeat_names_the_commanded_mode_as_pymavlink_reads_it():
    """The custom_mode the response waits for is what pymavlink reads as that mode in a HEARTBEAT."""
    for flavour, autopilot, names in ((Flavour.ARDUPILOT, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, ARDUCOPTER),
                                      (Flavour.PX4, mavlink.MAV_AUTOPILOT_PX4, PX4)):
        for policy in MOVING:
            response, _ = started(policy, flavour)
            heartbeat = mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_QUADROTOR, autopilot,
                                                          mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                                                          response.outcome.mode, mavlink.MAV_STATE_ACTIVE, 3)
            assert mavutil.mode_string_v10(heartbeat) == names[policy]
