"""gateway.asks: commands asked one at a time, each re-sent with its confirmation counting up, then given up."""

from __future__ import annotations

from gateway.asks import Asks
from gateway.dialect import mavlink
from gateway.messages import CommandLong

INTERVAL = mavlink.MAV_CMD_SET_MESSAGE_INTERVAL


def interval(msg_id: int) -> CommandLong:
    return CommandLong(1, 1, INTERVAL, 0, float(msg_id), 1e6)


def test_one_at_a_time_resent_then_given_up_for_the_next():
    asks = Asks(reply_s=0.5, sends=3)
    asks.queue = [interval(33), interval(42)]
    [first] = asks.next(10.0)
    assert (first.param1, first.confirmation, asks.deadline) == (33.0, 0, 10.5)
    assert asks.waiting(33.0) and asks.waiting(42.0) and not asks.waiting(1.0)
    assert asks.on_timeout(10.49) == ([], None)
    sent = [asks.on_timeout(10.5)[0][0], asks.on_timeout(11.0)[0][0]]
    assert [(c.param1, c.confirmation) for c in sent] == [(33.0, 1), (33.0, 2)] and asks.sent_at == 11.0
    out, given_up = asks.on_timeout(11.5)
    assert given_up.param1 == 33.0 and [(c.param1, c.confirmation) for c in out] == [(42.0, 0)]
    assert not asks.waiting(33.0)
    assert asks.next(11.6) == [] and asks.asking is None and asks.deadline is None
