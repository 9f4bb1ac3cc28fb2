"""Verification by meaning (gateway.readback rules, gateway.verify.compare): every rule both ways, on worked firmware examples and
on random items.

"Normalised: equal": what ArduPilot or PX4 returns for an item (tests/_firmware_examples.py, read off
the firmware source) is equal to what was sent, although a byte-for-byte comparison fails.
"Changed: mismatch": a real difference in a field the firmware keeps (a position by 1e-7°, the
altitude by its resolution, a parameter, the frame's altitude reference, the command, the order,
the count) is still a mismatch that names the item and field.
"""

from __future__ import annotations

import math
import re
from dataclasses import replace
from pathlib import Path

import numpy
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from gateway.readback import FIELDS, RULES, RULES_BY_NAME, float32, same
from gateway.verify import compare, compare_items
from missions.items import Command, Flavour, Frame, MissionItem, MissionType
from tests._firmware_examples import AP, EXAMPLES, PX4, SPEED, WAYPOINT

DOCS = Path(__file__).resolve().parents[1] / "docs" / "verification.md"


def differences(sent, read, *, flavour: Flavour, mission_type=None) -> str | None:
    """``compare`` as text (the plan type comes from the items)."""
    mismatch = compare(sent, read, flavour=flavour)
    return None if mismatch is None else str(mismatch)


@pytest.mark.parametrize("example", EXAMPLES, ids=lambda e: e.id)
def test_the_firmware_read_back_is_equal_in_meaning(example):
    assert differences([example.sent], [example.read], flavour=example.flavour,
                       mission_type=example.mission_type) is None


@pytest.mark.parametrize("example", [e for e in EXAMPLES if e.read != e.sent], ids=lambda e: e.id)
def test_the_same_read_back_fails_byte_for_byte(example):
    assert compare_items([example.sent], [example.read]) is not None


def test_every_rule_has_a_worked_example_and_a_line_in_the_docs():
    assert {e.rule for e in EXAMPLES} == set(RULES_BY_NAME)
    table = DOCS.read_text()
    for rule in RULES:
        assert re.search(rf"\|\s*`{re.escape(rule.name)}`\s*\|", table), rule.name
        assert rule.source.split()[1] in table, rule.name


# --- changed: a real difference is still a mismatch ------------------------------------------------

def _changed(example, field: str, value) -> str | None:
    read = replace(example.read, **{field: value})
    return differences([example.sent], [read], flavour=example.flavour)


@pytest.mark.parametrize("example", [e for e in EXAMPLES if e.rule != "ap-home"], ids=lambda e: e.id)
def test_another_command_or_sequence_is_a_mismatch(example):
    for field, value in (("command", example.read.command + 1), ("seq", example.read.seq + 1)):
        message = _changed(example, field, value)
        assert message is not None and f"item {example.sent.seq} field {field}:" in message


POSITIONED = [e for e in EXAMPLES if e.read.frame != Frame.MISSION and (e.read.x or e.read.y)
              and e.rule != "ap-home"]


@pytest.mark.parametrize("example", POSITIONED, ids=lambda e: e.id)
@pytest.mark.parametrize("field", ["x", "y"])
@pytest.mark.parametrize("step", [1, -1, 1000])
def test_a_position_moved_by_1e_7_degrees_is_a_mismatch(example, field, step):
    message = _changed(example, field, getattr(example.read, field) + step)
    assert message is not None and f"field {field}:" in message


ALTITUDES = [e for e in EXAMPLES if e.read.frame != Frame.MISSION and e.mission_type != MissionType.FENCE
             and e.rule not in ("ap-home", "ap-no-position")]


@pytest.mark.parametrize("example", ALTITUDES, ids=lambda e: e.id)
def test_another_altitude_is_a_mismatch(example):
    resolution = 0.01 if example.flavour is AP else 1e-3
    for delta in (resolution, -resolution, 10.0):
        message = _changed(example, "z", float32(example.read.z + delta))
        assert message is not None and "field z:" in message


@pytest.mark.parametrize("example", [e for e in EXAMPLES if e.read.frame in (Frame.GLOBAL_RELATIVE_ALT,
                                                                              Frame.GLOBAL_RELATIVE_ALT_INT)],
                         ids=lambda e: e.id)
def test_another_altitude_reference_is_a_mismatch(example):
    for frame in (Frame.GLOBAL, Frame.GLOBAL_INT, Frame.GLOBAL_TERRAIN_ALT):
        message = _changed(example, "frame", frame)
        assert message is not None and "field frame:" in message


#: Parameters each firmware keeps, per command: a changed value must be a mismatch.
KEPT = {
    (AP, Command.NAV_WAYPOINT): ("param1",), (AP, Command.NAV_TAKEOFF): ("param1",),
    (AP, Command.NAV_LAND): ("param1", "param4"), (AP, Command.DO_CHANGE_SPEED): ("param1", "param2", "param3"),
    (AP, Command.NAV_LOITER_TO_ALT): ("param2", "param4"),
    (AP, Command.NAV_FENCE_POLYGON_VERTEX_INCLUSION): ("param1",),
    (PX4, Command.NAV_WAYPOINT): ("param1", "param2", "param4"), (PX4, Command.NAV_TAKEOFF): ("param4",),
    (PX4, Command.NAV_LAND): ("param2", "param4"), (PX4, Command.NAV_LOITER_TO_ALT): ("param1", "param2", "param4"),
    (PX4, Command.DO_CHANGE_SPEED): ("param1", "param2", "param3", "param4"),
    (PX4, Command.NAV_FENCE_POLYGON_VERTEX_INCLUSION): ("param1",),
}


@pytest.mark.parametrize("example", [e for e in EXAMPLES if (e.flavour, e.sent.command) in KEPT
                                     and e.rule != "ap-home"], ids=lambda e: e.id)
def test_a_changed_kept_parameter_is_a_mismatch(example):
    for field in KEPT[(example.flavour, example.sent.command)]:
        now = getattr(example.read, field)
        new = 5.0 if math.isnan(now) else now + 1.0 if abs(now) < 1 else -now
        message = _changed(example, field, new)
        assert message is not None and f"field {field}:" in message, (field, new)


def test_a_dropped_parameter_that_comes_back_as_something_else_is_a_mismatch():
    """A parameter the firmware does not store comes back 0 (or as sent); any other value is not its doing."""
    sent = replace(WAYPOINT, param2=2.0)
    for flavour, field in ((AP, "param2"), (PX4, "param3")):
        read = replace(sent, frame=Frame.GLOBAL_RELATIVE_ALT if flavour is AP else sent.frame, param4=0.0
                       if flavour is AP else sent.param4, **{field: 7.0})
        assert "field " + field in differences([sent], [read], flavour=flavour)


def test_count_and_order_are_compared():
    items = [replace(WAYPOINT, seq=i, x=WAYPOINT.x + i) for i in range(3)]
    assert differences(items, items[:2], flavour=PX4) == "the mission read back has 2 items, 3 were sent"
    swapped = [items[0], replace(items[2], seq=1), replace(items[1], seq=2)]
    assert "item 1 field x" in differences(items, swapped, flavour=PX4)


def test_the_mismatch_names_the_plan_item_field_and_values():
    assert str(compare([SPEED], [replace(SPEED, param2=9.0)], flavour=PX4)) == (
        "mission item 3 field param2: sent 8.5, read back 9.0")


# --- the rules on random items (hypothesis) ---------------------------------------------------------

_F32_PARAM = st.floats(-1e4, 1e4, width=32)
_LAT = st.integers(-900_000_000, 900_000_000)
_LON = st.integers(-1_800_000_000, 1_800_000_000)


@st.composite
def _ap_round_trips(draw):
    """An item and ArduPilot's read-back of it, derived here from the rules' wording."""
    command = draw(st.sampled_from([Command.NAV_WAYPOINT, Command.NAV_TAKEOFF, Command.NAV_LAND]))
    frame = draw(st.sampled_from([Frame.GLOBAL_INT, Frame.GLOBAL_RELATIVE_ALT_INT, Frame.GLOBAL_RELATIVE_ALT,
                                  Frame.GLOBAL, Frame.GLOBAL_TERRAIN_ALT_INT]))
    p1 = draw(st.floats(0, 600, width=32))
    p2, p3 = draw(_F32_PARAM), draw(_F32_PARAM)
    p4 = draw(st.one_of(st.just(math.nan), _F32_PARAM))
    z = draw(st.floats(-500, 8000, width=32))
    sent = MissionItem(seq=draw(st.integers(1, 600)), frame=frame, command=command, param1=p1, param2=p2,
                       param3=p3, param4=p4, x=draw(_LAT), y=draw(_LON), z=z)
    back = {Frame.GLOBAL_INT: Frame.GLOBAL, Frame.GLOBAL_RELATIVE_ALT_INT: Frame.GLOBAL_RELATIVE_ALT,
            Frame.GLOBAL_TERRAIN_ALT_INT: Frame.GLOBAL_TERRAIN_ALT}.get(frame, frame)
    cm = math.trunc(float32(z * 100.0))
    yaw = (-1.0 if p4 <= -2.0 ** -23 else 1.0) if command == Command.NAV_LAND else 0.0
    read = replace(sent, frame=back, param1=float(math.trunc(p1)), param2=0.0, param3=0.0, param4=yaw,
                   z=float32(cm / 100.0))
    return sent, read


@settings(max_examples=300, deadline=None)
@given(_ap_round_trips(), st.sampled_from(["x", "y", "z", "param1", "frame", "command"]), st.integers(1, 10**6))
def test_ardupilot_rules_on_random_items(pair, field, step):
    sent, read = pair
    assert differences([sent], [read], flavour=AP) is None
    change = {"x": read.x + (step if read.x < 0 else -step), "y": read.y + (step if read.y < 0 else -step),
              "z": float32(read.z + 0.01 * step), "param1": read.param1 + step,
              "frame": Frame.GLOBAL if read.frame != Frame.GLOBAL else Frame.GLOBAL_RELATIVE_ALT,
              "command": Command.NAV_LOITER_TO_ALT}[field]
    assume(change != getattr(sent, field))   # a read-back equal to what was sent is no mismatch (z at a cm edge)
    message = differences([sent], [replace(read, **{field: change})], flavour=AP)
    assert message is not None and f"field {field}:" in message


@settings(max_examples=300, deadline=None)
@given(st.one_of(st.just(math.nan), st.floats(-720, 720, width=32)), st.floats(0.5, 359, width=32))
def test_px4_yaw_is_compared_modulo_360(yaw, turn):
    sent = replace(WAYPOINT, param4=yaw)
    wrapped = yaw if math.isnan(yaw) else float32(yaw % 360.0)
    assert differences([sent], [replace(sent, param4=wrapped)], flavour=PX4) is None
    if not math.isnan(yaw):
        message = differences([sent], [replace(sent, param4=float32(wrapped + turn))], flavour=PX4)
        assert message is not None and "field param4" in message
        assert "field param4" in differences([sent], [replace(sent, param4=math.nan)], flavour=PX4)


@settings(max_examples=200, deadline=None)
@given(st.sampled_from(FIELDS[4:8]), _F32_PARAM, st.sampled_from([Flavour.GENERIC, PX4]))
def test_fields_without_a_rule_are_compared_exactly(field, value, flavour):
    sent = replace(SPEED, **{field: value})
    assert differences([sent], [sent], flavour=flavour) is None
    other = float32(value + max(1.0, abs(value) * 0.01))
    assert "field " + field in differences([sent], [replace(sent, **{field: other})], flavour=flavour)


values = st.one_of(st.floats(width=32), st.integers(-2**40, 2**40), st.just(math.nan))


@given(values, values)
def test_same_is_equality_as_float32_with_nan_equal_to_nan(a, b):
    """Against numpy's float32 (integers compared as integers, as the item fields that hold them)."""
    if isinstance(a, int) and isinstance(b, int):
        expected = a == b
    elif math.isnan(a) or math.isnan(b):
        expected = math.isnan(a) and math.isnan(b)
    else:
        expected = bool(numpy.float32(a) == numpy.float32(b))
    assert same(a, b) is expected
