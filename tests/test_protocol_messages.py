"""gateway.messages and gateway.dialect: round trips through real MAVLink 2 bytes, and
wire compatibility with pymavlink's stock ``common`` dialect (an independent decoder)."""

from __future__ import annotations

import inspect
import math

import pytest
from hypothesis import given, strategies as st
from pymavlink.dialects.v20 import common as stock

from gateway import dialect, messages as M
from gateway.errors import MalformedMessage
from missions.items import Frame, MissionItem

u8, u16, u32 = (st.integers(0, 2**bits - 1) for bits in (8, 16, 32))
i32 = st.integers(-(2**31), 2**31 - 1)
f32 = st.floats(width=32, allow_nan=False)

items = st.builds(
    MissionItem, seq=u16, frame=st.sampled_from(list(Frame)), command=u16,
    current=st.integers(0, 1), autocontinue=st.integers(0, 1), param1=f32, param2=f32,
    param3=f32, param4=f32, x=i32, y=i32, z=f32, mission_type=st.sampled_from([0, 1, 2]))

int_messages = st.one_of(
    st.builds(M.MissionCount, u8, u8, u16, u8, u32),
    st.builds(M.MissionRequestList, u8, u8, u8),
    st.builds(M.MissionRequest, u8, u8, u16, u8),
    st.builds(M.MissionRequestInt, u8, u8, u16, u8),
    st.builds(M.MissionItemInt, u8, u8, items),
    st.builds(M.MissionAck, u8, u8, u8, u8, u32),
    st.builds(M.MissionClearAll, u8, u8, u8),
    st.builds(M.MissionSetCurrent, u8, u8, u16),
    st.builds(M.MissionCurrent, u16, u16, u8, u8, u32, u32, u32),
    st.builds(M.MissionItemReached, u16),
    st.builds(M.Heartbeat, u8, u8, u8, u32, u8, u8),
    st.builds(M.StatusText, u8, st.text(st.characters(codec="ascii", min_codepoint=32), max_size=50), u16, u8),
    st.builds(M.ParamRequestRead, u8, u8, names := st.text(st.characters(codec="ascii", min_codepoint=32),
                                                             max_size=16), st.integers(-1, 2**15 - 1)),
    st.builds(M.ParamRequestList, u8, u8),
    st.builds(M.ParamSet, u8, u8, names, u32, u8),
    st.builds(M.ParamValue, names, u32, u8, u16, u16),
    st.builds(M.ParamErrorMessage, u8, u8, names, st.integers(-1, 2**15 - 1), u8),
    st.builds(M.CommandLong, u8, u8, u16, u8, *[f32] * 7),
    st.builds(M.CommandAck, u16, u8, u8, i32, u8, u8),
    st.builds(M.SystemTime, st.integers(0, 2**64 - 1), u32),
    st.builds(M.Timesync, *[st.integers(-(2**63), 2**63 - 1)] * 2),
    st.builds(M.HomePosition, lat := st.integers(-900_000_000, 900_000_000),
              lon := st.integers(-1_800_000_000, 1_800_000_000), i32),
    st.builds(M.GlobalPositionInt, u32, lat, lon, i32, i32, *[st.integers(-(2**15), 2**15 - 1)] * 3, u16),
    st.builds(M.ExtendedSysState, u8, u8),
)


def _wire(msg, src=(7, 1)):
    mav = dialect.new_mav(*src)
    return bytes(M.encode(msg, mav).pack(mav))


def _roundtrip(msg, src=(7, 1)):
    return M.decode(dialect.new_mav().decode(bytearray(_wire(msg, src))))


@given(int_messages)
def test_every_message_survives_the_wire(msg):
    assert _roundtrip(msg, (9, 42)) == (M.Address(9, 42), msg)


@given(st.builds(M.MissionItemFloat, u8, u8, items.filter(lambda i: i.frame in (Frame.GLOBAL_INT, Frame.GLOBAL_RELATIVE_ALT_INT))))
def test_legacy_float_items_keep_positions_to_float32_precision(msg):
    source, back = _roundtrip(msg)
    assert isinstance(back, M.MissionItemFloat)
    for name in ("x", "y"):  # float32 degrees: 24-bit mantissa, ~2 m at 180 degrees
        assert abs(getattr(back.item, name) - getattr(msg.item, name)) <= abs(getattr(msg.item, name)) * 2**-23 + 1


def test_dialect_adds_plan_ids_that_stock_pymavlink_lacks():
    assert "opaque_id" not in inspect.signature(stock.MAVLink.mission_ack_encode).parameters
    for name in ("mission_ack_encode", "mission_count_encode"):
        assert "opaque_id" in inspect.signature(getattr(dialect.mavlink.MAVLink, name)).parameters
    assert {"mission_id", "fence_id", "rally_points_id"} <= set(
        inspect.signature(dialect.mavlink.MAVLink.mission_current_encode).parameters)


@pytest.mark.parametrize("name", ["MISSION_COUNT", "MISSION_ACK", "MISSION_CURRENT", "MISSION_ITEM_INT"])
def test_crc_extra_is_unchanged(name):
    ours = dialect.mavlink.mavlink_map[getattr(dialect.mavlink, f"MAVLINK_MSG_ID_{name}")]
    theirs = stock.mavlink_map[getattr(stock, f"MAVLINK_MSG_ID_{name}")]
    assert ours.crc_extra == theirs.crc_extra


def test_stock_pymavlink_reads_our_ack_and_we_read_its_ack():
    theirs = stock.MAVLink(None)
    decoded = theirs.decode(bytearray(_wire(M.MissionAck(255, 190, 4, 1, 0xDEADBEEF))))
    assert (decoded.type, decoded.mission_type) == (4, 1)  # the CRC checked, the id ignored
    sender = stock.MAVLink(None, srcSystem=3, srcComponent=1)
    raw = bytearray(sender.mission_count_encode(255, 190, 12, 2).pack(sender))
    assert M.decode(dialect.new_mav().decode(raw)) == (M.Address(3, 1), M.MissionCount(255, 190, 12, 2, 0))


def test_messages_we_do_not_model_decode_to_none():
    mav = dialect.new_mav()
    assert M.decode(mav.decode(bytearray(mav.attitude_encode(1, 0, 0, 0, 0, 0, 0).pack(mav)))) is None


@pytest.mark.parametrize("build", [
    lambda: M.MissionCount(1, 1, 65536),
    lambda: M.MissionAck(1, 256, 0),
    lambda: M.MissionRequestInt(1, 1, -1),
    lambda: M.MissionCount(1, 1, True),
    lambda: M.StatusText(6, "x" * 51),
    lambda: M.MissionItemInt(1, 1, "not an item"),
    lambda: M.ParamRequestRead(1, 1, "X" * 17),
    lambda: M.ParamRequestRead(1, 1, "FENCE", -2),
    lambda: M.ParamValue("GRÜN", 0, 9, 1, 0),
    lambda: M.ParamSet(1, 1, "A", 2**32, 9),
])
def test_invalid_messages_never_exist(build):
    with pytest.raises(MalformedMessage):
        build()


def test_a_received_item_that_cannot_exist_is_malformed():
    mav = dialect.new_mav(5, 1)
    raw = mav.mission_item_int_encode(255, 190, 0, 6, 16, 2, 1, 0, 0, 0, 0, 1, 2, 3.0, 0).pack(mav)
    with pytest.raises(MalformedMessage, match="system 5.*current"):
        M.decode(dialect.new_mav().decode(bytearray(raw)))


def test_ack_result_names_known_codes_and_keeps_unknown_ones():
    assert M.MissionAck(1, 1, 4).result is M.MissionResult.NO_SPACE
    assert M.MissionAck(1, 1, 99).result == 99


@pytest.mark.parametrize("bits", [0xFFB3B4C0, 0x7F800001, 0x7FC00001, 0x3F800000, 0])
def test_parameter_values_travel_as_their_exact_bytes(bits):
    """-5 000 000 as PX4 packs an INT32 (0xFFB3B4C0) is a signalling NaN as a float: a Python float
    would quiet it (0xFFF3B4C0); the raw bits survive every path, and stock pymavlink sees the same bytes."""
    msg = M.ParamValue("MY_INT", bits, M.ParamType.INT32, 3, 1)
    assert _roundtrip(msg)[1] == msg
    mav = dialect.new_mav(7, 1)
    assert M.decode_frame(M.frame(msg, mav))[1] == msg
    wire = _wire(M.ParamSet(1, 1, "MY_INT", bits, M.ParamType.INT32))
    stock_message = stock.MAVLink(None).decode(bytearray(wire))
    assert bytes(stock_message.get_msgbuf())[10:14].ljust(4, b"\0") == bits.to_bytes(4, "little")
    assert stock_message.param_id == "MY_INT"


def test_nan_params_travel():
    item = MissionItem(0, Frame.GLOBAL_RELATIVE_ALT_INT, 16, current=1, param4=math.nan)
    _, back = _roundtrip(M.MissionItemInt(1, 1, item))
    assert math.isnan(back.item.param4)


# --- the lean frame codec against pymavlink's own packer and parser ------------------------

float_items = st.builds(M.MissionItemFloat, u8, u8, items)


@given(st.lists(st.one_of(int_messages, float_items), min_size=1, max_size=4))
def test_frame_writes_the_bytes_pymavlink_packs(msgs):
    ours, theirs = dialect.new_mav(9, 42), dialect.new_mav(9, 42)
    ours.seq = theirs.seq = 254  # the sequence number wraps the same way
    for msg in msgs:
        packed = M.encode(msg, theirs)
        expected = bytes(packed.pack(theirs))
        theirs.seq = (theirs.seq + 1) % 256
        assert M.frame(msg, ours) == expected and M.one_unsigned_frame(expected)
        assert M.name_of(msg) == packed.get_type()
    assert ours.seq == theirs.seq


def test_one_unsigned_frame_is_a_whole_unsigned_mavlink2_frame_alone():
    mav = dialect.new_mav(9, 42)
    wire = M.frame(M.MissionRequestInt(255, 190, 3, 0), mav)
    assert M.one_unsigned_frame(wire)
    assert not M.one_unsigned_frame(wire + M.frame(M.MissionRequestInt(255, 190, 4, 0), mav))  # two frames
    assert not M.one_unsigned_frame(wire[:-1]) and not M.one_unsigned_frame(b"") and not M.one_unsigned_frame(b"\xfd")
    signed = bytearray(wire)
    signed[2] = 1                                                       # incompat_flags: signed
    assert not M.one_unsigned_frame(bytes(signed) + bytes(13))
    legacy = stock.MAVLink(None, srcSystem=9, srcComponent=42)
    legacy.WIRE_PROTOCOL_VERSION = "1.0"
    assert not M.one_unsigned_frame(bytes(legacy.mission_request_int_encode(255, 190, 3).pack(legacy, force_mavlink1=True)))


KEY = bytes(range(32))


@given(st.lists(st.tuples(st.one_of(int_messages, float_items), st.sampled_from(["unsigned", "signed", "mavlink1"])),
                min_size=1, max_size=3), st.one_of(st.just(0), st.just(13), st.integers(1, 14)))
def test_one_unsigned_frame_is_what_pymavlink_reads_as_one_whole_unsigned_mavlink2_message(packets, cut):
    """Frames packed by pymavlink, signed or not or MAVLink 1, one or several, the last cut short by
    ``cut`` bytes (13: a signed frame without its signature): the datagram is one unsigned frame exactly
    when pymavlink's parser reads one unsigned MAVLink 2 message from it and nothing is left over."""
    mav = dialect.new_mav(9, 42)
    mav.signing.secret_key, mav.signing.link_id, mav.signing.timestamp = KEY, 1, 1000
    data = b""
    for msg, kind in packets:
        mav.signing.sign_outgoing = kind == "signed"
        packed = M.encode(msg, mav)          # MAVLink 1 for a message whose id fits its one byte only
        data += bytes(packed.pack(mav, force_mavlink1=kind == "mavlink1" and packed.get_msgId() < 256))
    data = data[:len(data) - cut]
    parser = dialect.new_mav()
    parser.signing.secret_key = KEY
    read = parser.parse_buffer(data) or []
    expected = (len(read) == 1 and parser.buf_len() == 0 and read[0].get_msgbuf()[0] == M.MAVLINK2_MAGIC
                and not read[0]._signed)
    assert M.one_unsigned_frame(data) is expected


@given(st.one_of(int_messages, float_items))
def test_decode_frame_reads_what_pymavlink_reads(msg):
    wire = _wire(msg, (9, 42))
    assert M.decode_frame(wire) == M.decode(dialect.new_mav().decode(bytearray(wire)))


def test_decode_frame_drops_a_bad_checksum_and_types_we_do_not_model():
    wire = bytearray(_wire(M.MissionRequestInt(255, 190, 3, 0)))
    wire[10] ^= 1  # the payload changed in flight: the checksum no longer matches
    with pytest.raises(dialect.mavlink.MAVError, match="CRC"):
        dialect.new_mav().decode(bytearray(wire))
    assert M.decode_frame(bytes(wire)) is None
    mav = dialect.new_mav(1, 1)
    assert M.decode_frame(bytes(mav.attitude_encode(1, 0, 0, 0, 0, 0, 0).pack(mav))) is None


def test_decode_frame_zero_fills_a_peer_without_plan_ids():
    mav = stock.MAVLink(None, srcSystem=3, srcComponent=1)
    wire = bytes(mav.mission_ack_encode(255, 190, 0, 1).pack(mav))  # no opaque_id: a shorter payload
    assert M.decode_frame(wire) == (M.Address(3, 1), M.MissionAck(255, 190, 0, 1, 0))


def test_decode_frame_refuses_an_item_that_cannot_exist():
    mav = dialect.new_mav(5, 1)
    raw = bytes(mav.mission_item_int_encode(255, 190, 0, 6, 16, 2, 1, 0, 0, 0, 0, 1, 2, 3.0, 0).pack(mav))
    with pytest.raises(MalformedMessage, match="MISSION_ITEM_INT from system 5.*current"):
        M.decode_frame(raw)


@pytest.mark.parametrize("build", [lambda: M.HomePosition(900_000_001, 0), lambda: M.HomePosition(0, -1_800_000_001),
                                   lambda: M.GlobalPositionInt(0, 0, 2_000_000_000), lambda: M.HomePosition(0.5, 0)])
def test_a_position_off_the_earth_cannot_exist(build):
    with pytest.raises(MalformedMessage, match="is not degrees × 1e7 within"):
        build()


def test_home_position_reads_the_same_with_its_quaternion_between_the_fields():
    """HOME_POSITION's q[4] sits between the fields read and the timestamp: the lean decoder skips it."""
    stock_mav = stock.MAVLink(None, srcSystem=1, srcComponent=1)
    wire = bytes(stock_mav.home_position_encode(218745209, -1022766932, 1880090, 1.0, 2.0, 3.0, [0.5, 0.5, 0.5, 0.5],
                                                4.0, 5.0, 6.0, 123456).pack(stock_mav))
    assert M.decode_frame(wire) == (M.Address(1, 1), M.HomePosition(218745209, -1022766932, 1880090))
