"""missions.items.MissionItem checks its fields when built: the rules read independently from its
docstring and the MAVLink field types (integers in range and no bool; numbers for the parameters and z,
an integer made a float, every NaN kept as the one ``math.nan``) against what is built, for usual
items and odd ones alike."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, strategies as st

from missions.errors import MissionValueError
from missions.items import Command, Frame, MissionItem, MissionType

INT32 = (-(2**31), 2**31 - 1)
#: The integer fields and the values each may hold (None: any integer).
INT_RANGES = {"seq": (0, 0xFFFF), "frame": None, "command": (0, 0xFFFF), "current": (0, 1),
              "autocontinue": None, "x": INT32, "y": INT32, "mission_type": None}
FLOAT_FIELDS = ("param1", "param2", "param3", "param4", "z")

enums = st.sampled_from([*Frame, *Command, *MissionType])
#: Usual values: what each field holds in an item read from the wire or built by missions.build.
usual = {"seq": st.integers(0, 0xFFFF), "frame": st.one_of(st.sampled_from(list(Frame)), st.integers(0, 255)),
         "command": st.one_of(st.sampled_from(list(Command)), st.integers(0, 0xFFFF)), "current": st.integers(0, 1),
         "autocontinue": st.integers(0, 1), "x": st.integers(*INT32), "y": st.integers(*INT32),
         "mission_type": st.one_of(st.sampled_from(list(MissionType)), st.integers(0, 2)),
         **{name: st.one_of(st.floats(width=32), st.just(math.nan)) for name in FLOAT_FIELDS}}
#: Odd values, one of which may replace a usual one: out of range, of another type, a NaN of its own.
odd_ints = st.one_of(st.integers(-2**40, 2**40), st.integers(-2, 3), st.just(0x10000), st.just(2**31),
                     st.just(-(2**31) - 1), enums, st.booleans(), st.floats(), st.just("7"), st.none())
odd_floats = st.one_of(st.floats(), st.just(float("nan")), st.integers(-10**9, 10**9), st.booleans(), st.just("1"),
                       st.none())


@st.composite
def item_fields(draw, odd: str | None) -> dict:
    """A usual item's fields, the field ``odd`` (if any) maybe given an odd value."""
    fields = {name: draw(strategy) for name, strategy in usual.items()}
    if odd is not None:
        fields[odd] = draw(st.one_of(usual[odd], odd_floats if odd in FLOAT_FIELDS else odd_ints))
    return fields


def _oracle(fields: dict) -> dict | None:
    """What the item holds after building, or None when it must be refused."""
    kept = {}
    for name, allowed in INT_RANGES.items():
        value = fields[name]
        if isinstance(value, bool) or not isinstance(value, int):
            return None
        if allowed is not None and not allowed[0] <= value <= allowed[1]:
            return None
        kept[name] = value
    for name in FLOAT_FIELDS:
        value = fields[name]
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return None
        kept[name] = math.nan if math.isnan(value) else float(value)
    return kept


@pytest.mark.parametrize("odd", [None, *usual])
@given(data=st.data())
def test_an_item_is_built_exactly_when_its_fields_can_exist(odd, data):
    fields = data.draw(item_fields(odd))
    expected = _oracle(fields)
    if expected is None:
        with pytest.raises(MissionValueError):
            MissionItem(**fields)
        return
    item = MissionItem(**fields)
    for name, value in expected.items():
        held = getattr(item, name)
        assert type(held) is type(value), name
        assert held is math.nan if value is math.nan else held == value, name


@given(st.builds(MissionItem, seq=st.integers(0, 0xFFFF), frame=st.sampled_from(list(Frame)),
                 command=st.integers(0, 0xFFFF), current=st.integers(0, 1), x=st.integers(*INT32),
                 y=st.integers(*INT32), **{name: st.floats(width=32) for name in FLOAT_FIELDS}))
def test_an_item_built_again_from_its_fields_is_the_same_item(item):
    again = MissionItem(item.seq, item.frame, item.command, item.current, item.autocontinue, *item.params,
                        item.x, item.y, item.z, item.mission_type)
    assert again == item and all(getattr(again, n) is math.nan for n in FLOAT_FIELDS if math.isnan(getattr(item, n)))
