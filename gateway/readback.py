"""The rules of verification by meaning: how each autopilot returns what it stored.

An autopilot does not keep the ``MISSION_ITEM_INT`` bytes it was sent. ArduPilot
packs each item into a 15-byte ``AP_Mission::Mission_Command`` (altitude in
centimetres, a 16-bit ``p1``, flags) and PX4 into a ``mission_item_s`` (yaw in
radians, booleans); a download converts those back. So a byte-for-byte
read-back fails on every real vehicle although the vehicle will fly exactly what
was planned. :data:`RULES` says, per flavour and per field, how a stored field
comes back, each with the firmware function that does it
(``docs/verification.md`` is the table); :func:`same_meaning` applies them to one
field and :func:`gateway.verify.compare` to whole plans: a field that the
firmware returns as it stores it is equal; anything else (a waypoint moved by
1e-7°, another altitude, command, parameter, order or count) is a mismatch.

Fields no rule covers are compared exactly (as float32, the wire's width; NaN
equals NaN). ``current`` is never compared: on read-back it marks the vehicle's
active item. The GENERIC flavour (the MAVLink spec; MAVSDK's ``MissionRawServer``
stores items verbatim) has no rules beyond that.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass
from typing import Callable

from gateway.dialect import mavlink
from missions.items import Command, Flavour, Frame, MissionItem, MissionType

#: The fields compared, in message order.
FIELDS = ("seq", "frame", "command", "autocontinue", "param1", "param2", "param3", "param4",
          "x", "y", "z", "mission_type")
#: FLT_EPSILON: ArduPilot's ``is_negative(x)`` is ``x <= -FLT_EPSILON``.
FLT_EPSILON = 2.0 ** -23

#: ``AP_Mission::stored_in_location``: the commands whose x/y/z ArduPilot keeps (as a Location).
ARDUPILOT_LOCATION_COMMANDS = frozenset({
    Command.NAV_WAYPOINT, mavlink.MAV_CMD_NAV_LOITER_UNLIM, mavlink.MAV_CMD_NAV_LOITER_TURNS,
    mavlink.MAV_CMD_NAV_LOITER_TIME, Command.NAV_LAND, Command.NAV_TAKEOFF,
    mavlink.MAV_CMD_NAV_CONTINUE_AND_CHANGE_ALT, Command.NAV_LOITER_TO_ALT, mavlink.MAV_CMD_NAV_SPLINE_WAYPOINT,
    mavlink.MAV_CMD_NAV_GUIDED_ENABLE, mavlink.MAV_CMD_DO_SET_HOME, mavlink.MAV_CMD_DO_LAND_START,
    mavlink.MAV_CMD_DO_GO_AROUND, mavlink.MAV_CMD_DO_SET_ROI, mavlink.MAV_CMD_NAV_VTOL_TAKEOFF,
    mavlink.MAV_CMD_NAV_VTOL_LAND, mavlink.MAV_CMD_NAV_PAYLOAD_PLACE,
})
_FENCE_VERTEX = frozenset({Command.NAV_FENCE_POLYGON_VERTEX_INCLUSION, Command.NAV_FENCE_POLYGON_VERTEX_EXCLUSION})

_AP_MISSION = "ArduPilot libraries/AP_Mission/AP_Mission.cpp"
_AP_PROTOCOL = "ArduPilot libraries/GCS_MAVLink/MissionItemProtocol"
_PX4_MISSION = "PX4 src/modules/mavlink/mavlink_mission.cpp"


def float32(value: float) -> float:
    """``value`` as the float32 it travels as."""
    return struct.unpack("<f", struct.pack("<f", value))[0] if math.isfinite(value) else value


def same(sent: float, read: float) -> bool:
    """Equal as float32, NaN equal to NaN."""
    if sent == read:                   # the usual field read back: equal numbers are equal as float32 too
        return True
    if isinstance(sent, int) and isinstance(read, int):
        return False
    if math.isnan(sent) or math.isnan(read):
        return math.isnan(sent) and math.isnan(read)
    return float32(sent) == float32(read)


# --- how a stored field comes back: (sent value, read value) -> equal in meaning ----------------

Check = Callable[[float, float], bool]


def returned_as(value: float) -> Check:
    """Not stored: read back as ``value`` (or, on a build that keeps it, as sent)."""
    return lambda sent, read: same(read, value) or same(sent, read)


def _whole_number(sent: float, read: float) -> bool:
    """Stored in an unsigned integer (C conversion: truncated toward zero)."""
    return math.isfinite(sent) and math.isfinite(read) and sent >= 0 and math.trunc(float32(sent)) == read


def _signed_whole_number(sent: float, read: float) -> bool:
    """``fabsf(p)`` in an unsigned integer plus ``p < 0`` as a flag (-0.0 comes back for -0.5)."""
    read_negative = read < 0 or (read == 0 and math.copysign(1.0, read) < 0)
    return _whole_number(abs(sent), abs(read)) and read_negative == (sent < 0)


def _sign_only(sent: float, read: float) -> bool:
    """Only ``is_negative(p)`` kept (``loiter_ccw``), NaN leaves it clear: -1 or 1 comes back."""
    negative = not math.isnan(sent) and sent <= -FLT_EPSILON
    return read == (-1.0 if negative else 1.0)


def _positive_only(sent: float, read: float) -> bool:
    """Only ``p > 0`` kept (a bool): 1 or 0 comes back."""
    return read == (1.0 if sent > 0 else 0.0)


def _rounded_whole_number(sent: float, read: float) -> bool:
    """PX4's ``(uint16_t)(param1 + 0.5f)``."""
    return math.isfinite(sent) and sent >= 0 and math.trunc(float32(float32(sent) + 0.5)) == read


def _yaw(sent: float, read: float) -> bool:
    """PX4 keeps yaw in radians wrapped to [0, 2π) (NaN kept): equal modulo 360° to float32 precision."""
    if math.isnan(sent) or math.isnan(read):
        return math.isnan(sent) and math.isnan(read)
    turn = (read - sent) % 360.0
    return min(turn, 360.0 - turn) <= 4 * FLT_EPSILON * max(abs(sent), 360.0)


def _centimetres(sent: float, read: float) -> bool:
    """``alt = z * 100.0f`` into an integer (truncated), returned as ``alt / 100.0f``."""
    if not (math.isfinite(sent) and math.isfinite(read)):
        return False
    return math.trunc(float32(float32(sent) * 100.0)) == round(read * 100.0)


def _float32_integer(sent: float, read: float) -> bool:
    """An int32 kept in a float32 slot and rounded back (PX4's ``params[4]`` for x, y)."""
    return round(float32(float(sent))) == read


_ALTITUDE_REFERENCE = {Frame.GLOBAL: "amsl", Frame.GLOBAL_INT: "amsl", Frame.GLOBAL_RELATIVE_ALT: "home",
                       Frame.GLOBAL_RELATIVE_ALT_INT: "home", Frame.GLOBAL_TERRAIN_ALT: "terrain",
                       Frame.GLOBAL_TERRAIN_ALT_INT: "terrain"}
_AP_REFERENCE = {**_ALTITUDE_REFERENCE, Frame.MISSION: "amsl"}


def _reference(table: dict) -> Check:
    """Same altitude reference: the INT and float forms of a frame are one frame."""
    return lambda sent, read: table.get(sent, sent) == table.get(read, read)


def _any_global(sent: float, read: float) -> bool:
    """Any global frame comes back as the one the firmware reports (the stored one is not returned)."""
    return sent in _ALTITUDE_REFERENCE and read in (Frame.GLOBAL, Frame.GLOBAL_INT)


@dataclass(frozen=True)
class Rule:
    """How one autopilot returns some fields of some items, and where its firmware does it."""

    name: str
    flavour: Flavour
    fields: tuple[str, ...]
    check: Check
    says: str
    source: str
    mission_types: frozenset[MissionType] = frozenset({MissionType.MISSION})
    #: The commands the rule covers (None: all), less ``except_commands``.
    commands: frozenset[int] | None = None
    except_commands: frozenset[int] = frozenset()
    #: Only for items sent in these frames (None: any).
    frames: frozenset[int] | None = None
    #: Only for item 0 (ArduPilot's home slot).
    item0: bool = False

    def covers(self, flavour: Flavour, mission_type: int, item: MissionItem, field: str) -> bool:
        return (flavour is self.flavour and field in self.fields and mission_type in self.mission_types
                and (not self.item0 or item.seq == 0)
                and (self.commands is None or item.command in self.commands)
                and item.command not in self.except_commands
                and (self.frames is None or item.frame in self.frames))


_AP, _PX4 = Flavour.ARDUPILOT, Flavour.PX4
_WP, _TAKEOFF, _LAND = Command.NAV_WAYPOINT, Command.NAV_TAKEOFF, Command.NAV_LAND
_GLOBAL = frozenset(_ALTITUDE_REFERENCE)

#: Every rule; the first that covers a field decides it (anything uncovered is compared exactly).
RULES: tuple[Rule, ...] = (
    # --- ArduPilot, mission items ---------------------------------------------------------------
    Rule("ap-home", _AP, FIELDS, lambda s, r: True,
         "item 0 is the vehicle's own home (frame 0, AMSL; 0, 0, 0 before it has a position), "
         "whatever was sent there",
         f"{_AP_MISSION} read_cmd_from_storage (index 0 from AHRS home); {_AP_PROTOCOL}_Waypoints.cpp get_item",
         item0=True),
    Rule("ap-autocontinue", _AP, ("autocontinue",), returned_as(1.0),
         "autocontinue is not stored; always read back as 1",
         f"{_AP_PROTOCOL}_Waypoints.cpp get_item; {_AP_MISSION} mission_cmd_to_mavlink_int"),
    Rule("ap-frame-int", _AP, ("frame",), _reference(_AP_REFERENCE),
         "positions keep only their altitude reference (relative_alt, terrain_alt): 6 reads back 3, "
         "5 reads back 0, 11 reads back 10; a positional command sent in MAV_FRAME_MISSION is stored AMSL",
         f"{_AP_MISSION} mavlink_int_to_mission_cmd (frame switch), mission_cmd_to_mavlink_int",
         commands=ARDUPILOT_LOCATION_COMMANDS),
    Rule("ap-no-position", _AP, ("frame", "x", "y", "z"), returned_as(0.0),
         "a command without a position (DO_CHANGE_SPEED, RTL, ...) stores no frame, x, y or z: frame 0 "
         "and zeros come back (DO_CHANGE_SPEED sent in frame 2 reads back in frame 0)",
         f"{_AP_MISSION} stored_in_location, mission_cmd_to_mavlink_int (packet.frame = 0)",
         except_commands=ARDUPILOT_LOCATION_COMMANDS),
    Rule("ap-altitude-cm", _AP, ("z",), _centimetres,
         "altitude kept in whole centimetres (float32 z * 100.0f truncated into a 24-bit integer), "
         "returned as alt / 100.0f",
         f"{_AP_MISSION} mavlink_int_to_mission_cmd (location.alt = packet.z * 100.0f), "
         "mission_cmd_to_mavlink_int", commands=ARDUPILOT_LOCATION_COMMANDS),
    Rule("ap-hold-seconds", _AP, ("param1",), _whole_number,
         "NAV_WAYPOINT hold time, NAV_TAKEOFF pitch and NAV_LAND abort altitude go into the 16-bit "
         "integer p1 (truncated)", f"{_AP_MISSION} mavlink_int_to_mission_cmd (cmd.p1 = packet.param1)",
         commands=frozenset({_WP, _TAKEOFF, _LAND})),
    Rule("ap-waypoint-params", _AP, ("param2", "param3", "param4"), returned_as(0.0),
         "Copter stores no acceptance radius (param2), pass radius (param3) or yaw (param4) of a "
         "NAV_WAYPOINT: 0 comes back (NaN yaw too)",
         f"{_AP_MISSION} mavlink_int_to_mission_cmd / mission_cmd_to_mavlink_int (MAV_CMD_NAV_WAYPOINT, "
         "non-Plane branch)", commands=frozenset({_WP})),
    Rule("ap-takeoff-params", _AP, ("param2", "param3", "param4"), returned_as(0.0),
         "NAV_TAKEOFF keeps only param1: 0 comes back for the rest (NaN yaw too)",
         f"{_AP_MISSION} mavlink_int_to_mission_cmd (MAV_CMD_NAV_TAKEOFF)", commands=frozenset({_TAKEOFF})),
    Rule("ap-land-params", _AP, ("param2", "param3"), returned_as(0.0),
         "NAV_LAND keeps no param2 or param3", f"{_AP_MISSION} mavlink_int_to_mission_cmd (MAV_CMD_NAV_LAND)",
         commands=frozenset({_LAND})),
    Rule("ap-land-yaw", _AP, ("param4",), _sign_only,
         "NAV_LAND param4 keeps only its sign (loiter_ccw = is_negative(param4), skipped for NaN): "
         "-1 or 1 comes back, so NaN yaw reads back 1.0",
         f"{_AP_MISSION} mavlink_int_to_mission_cmd (loiter_ccw), mission_cmd_to_mavlink_int "
         "(param4 = loiter_ccw ? -1 : 1)", commands=frozenset({_LAND})),
    Rule("ap-loiter-to-alt", _AP, ("param1", "param3"), returned_as(0.0),
         "NAV_LOITER_TO_ALT keeps no param1 or param3", f"{_AP_MISSION} mavlink_int_to_mission_cmd",
         commands=frozenset({Command.NAV_LOITER_TO_ALT})),
    Rule("ap-loiter-to-alt-radius", _AP, ("param2",), _signed_whole_number,
         "NAV_LOITER_TO_ALT radius kept as a 16-bit integer and a direction flag",
         f"{_AP_MISSION} mavlink_int_to_mission_cmd (p1 = fabsf(param2), loiter_ccw)",
         commands=frozenset({Command.NAV_LOITER_TO_ALT})),
    Rule("ap-loiter-to-alt-xtrack", _AP, ("param4",), _positive_only,
         "NAV_LOITER_TO_ALT param4 kept as a flag (loiter_xtrack = param4 > 0)",
         f"{_AP_MISSION} mavlink_int_to_mission_cmd", commands=frozenset({Command.NAV_LOITER_TO_ALT})),
    Rule("ap-change-speed-type", _AP, ("param1",), _whole_number,
         "DO_CHANGE_SPEED speed type kept in a uint8", f"{_AP_MISSION} mavlink_int_to_mission_cmd "
         "(content.speed.speed_type)", commands=frozenset({Command.DO_CHANGE_SPEED})),
    Rule("ap-rtl-params", _AP, ("param1", "param2", "param3", "param4"), returned_as(0.0),
         "NAV_RETURN_TO_LAUNCH keeps no parameter: 0 comes back",
         f"{_AP_MISSION} mission_cmd_to_mavlink_int (params default to 0)",
         commands=frozenset({Command.NAV_RETURN_TO_LAUNCH})),
    Rule("ap-change-speed-param4", _AP, ("param4",), returned_as(0.0),
         "DO_CHANGE_SPEED keeps speed type, speed and throttle, not param4",
         f"{_AP_MISSION} mavlink_int_to_mission_cmd (content.speed)", commands=frozenset({Command.DO_CHANGE_SPEED})),
    # --- ArduPilot, fence ---------------------------------------------------------------------------
    Rule("ap-fence-frame", _AP, ("frame",), _any_global,
         "fence items keep no frame (AC_PolyFenceItem): frame 0 comes back for any global frame",
         f"{_AP_PROTOCOL}_Fence.cpp convert_MISSION_ITEM_INT_to_AC_PolyFenceItem, get_item_as_mission_item",
         mission_types=frozenset({MissionType.FENCE})),
    Rule("ap-fence-unstored", _AP, ("autocontinue", "param2", "param3", "param4", "z"), returned_as(0.0),
         "fence items keep only type, vertex count or radius, lat and lon: the rest reads back 0",
         f"{_AP_PROTOCOL}_Fence.cpp get_item_as_mission_item", mission_types=frozenset({MissionType.FENCE})),
    Rule("ap-fence-vertex-count", _AP, ("param1",), _whole_number,
         "a polygon's vertex count is kept in a uint8", f"{_AP_PROTOCOL}_Fence.cpp "
         "convert_MISSION_ITEM_INT_to_AC_PolyFenceItem (vertex_count = param1)",
         mission_types=frozenset({MissionType.FENCE}), commands=_FENCE_VERTEX),
    # --- ArduPilot, rally points ----------------------------------------------------------------------
    Rule("ap-rally-frame", _AP, ("frame",), _reference(_ALTITUDE_REFERENCE),
         "rally points are relative to home only (frame 3 or 6 accepted) and come back in frame 3",
         f"{_AP_PROTOCOL}_Rally.cpp convert_MISSION_ITEM_INT_to_RallyLocation, get_item",
         mission_types=frozenset({MissionType.RALLY})),
    Rule("ap-rally-altitude-m", _AP, ("z",), lambda s, r: math.isfinite(s) and math.trunc(s) == r,
         "a rally point's altitude is kept in whole metres (int16 RallyLocation.alt = z, truncated)",
         f"{_AP_PROTOCOL}_Rally.cpp convert_MISSION_ITEM_INT_to_RallyLocation (ret.alt = cmd.z)",
         mission_types=frozenset({MissionType.RALLY})),
    Rule("ap-rally-unstored", _AP, ("autocontinue", "param1", "param2", "param3", "param4"), returned_as(0.0),
         "a rally point keeps only its position: parameters and autocontinue read back 0",
         f"{_AP_PROTOCOL}_Rally.cpp get_item", mission_types=frozenset({MissionType.RALLY})),
    # --- PX4, mission items -----------------------------------------------------------------------------
    Rule("px4-frame-int", _PX4, ("frame",), _reference(_ALTITUDE_REFERENCE),
         "a position keeps only altitude_is_relative and comes back in the INT form of its frame "
         "(0 reads back 5, 3 reads back 6 in int mode)",
         f"{_PX4_MISSION} parse_mavlink_mission_item, format_mavlink_mission_item", frames=_GLOBAL),
    Rule("px4-yaw", _PX4, ("param4",), _yaw,
         "yaw (param4) kept in radians wrapped to [0, 2π) (wrap_2pi(radians(p4)), NaN kept) and returned "
         "as degrees: -90 reads back 270, to float32 precision",
         f"{_PX4_MISSION} parse_mavlink_mission_item / format_mavlink_mission_item",
         commands=frozenset({_WP, _TAKEOFF, _LAND}), frames=_GLOBAL),
    Rule("px4-waypoint-pass-radius", _PX4, ("param3",), returned_as(0.0),
         "NAV_WAYPOINT keeps time_inside (param1), acceptance_radius (param2) and yaw, not param3",
         f"{_PX4_MISSION} format_mavlink_mission_item (NAV_CMD_WAYPOINT)", commands=frozenset({_WP}), frames=_GLOBAL),
    Rule("px4-takeoff-params", _PX4, ("param1", "param2", "param3"), returned_as(0.0),
         "NAV_TAKEOFF returns only yaw (pitch in param1 is parsed but not formatted back)",
         f"{_PX4_MISSION} format_mavlink_mission_item (NAV_CMD_TAKEOFF)", commands=frozenset({_TAKEOFF}),
         frames=_GLOBAL),
    Rule("px4-land-params", _PX4, ("param1", "param3"), returned_as(0.0),
         "NAV_LAND returns land_precision (param2) and yaw only (abort altitude is a TODO)",
         f"{_PX4_MISSION} format_mavlink_mission_item (NAV_CMD_LAND)", commands=frozenset({_LAND}), frames=_GLOBAL),
    Rule("px4-loiter-to-alt-flags", _PX4, ("param1", "param4"), _positive_only,
         "NAV_LOITER_TO_ALT heading (param1) and xtrack (param4) kept as booleans",
         f"{_PX4_MISSION} parse_mavlink_mission_item (force_heading, loiter_exit_xtrack)",
         commands=frozenset({Command.NAV_LOITER_TO_ALT}), frames=_GLOBAL),
    Rule("px4-loiter-to-alt-param3", _PX4, ("param3",), returned_as(0.0),
         "NAV_LOITER_TO_ALT keeps no param3", f"{_PX4_MISSION} format_mavlink_mission_item",
         commands=frozenset({Command.NAV_LOITER_TO_ALT}), frames=_GLOBAL),
    Rule("px4-mission-frame-xy", _PX4, ("x", "y"), _float32_integer,
         "an item in MAV_FRAME_MISSION keeps x and y in float32 params[4..5] (round() on the way back)",
         f"{_PX4_MISSION} parse_mavlink_mission_item (params[4] = item_int->x), format_mavlink_mission_item",
         frames=frozenset({Frame.MISSION})),
    # --- PX4, fence and rally ------------------------------------------------------------------------------
    Rule("px4-fence-rally-frame", _PX4, ("frame",), _any_global,
         "fence vertices and rally points come back as GLOBAL_INT whatever frame was sent "
         "(send_mission_item does not set altitude_is_relative from the stored frame)",
         f"{_PX4_MISSION} send_mission_item (MAV_MISSION_TYPE_FENCE / _RALLY), format_mavlink_mission_item",
         mission_types=frozenset({MissionType.FENCE, MissionType.RALLY})),
    Rule("px4-fence-rally-unstored", _PX4, ("autocontinue", "param2", "param3", "param4"), returned_as(0.0),
         "fence and rally items keep only command, frame, position, vertex count or radius",
         f"{_PX4_MISSION} send_mission_item (mission_fence_point_s, mission_safe_point_s)",
         mission_types=frozenset({MissionType.FENCE, MissionType.RALLY})),
    Rule("px4-rally-param1", _PX4, ("param1",), returned_as(0.0), "rally points keep no param1",
         f"{_PX4_MISSION} send_mission_item (mission_safe_point_s)", mission_types=frozenset({MissionType.RALLY})),
    Rule("px4-fence-vertex-count", _PX4, ("param1",), _rounded_whole_number,
         "a polygon's vertex count is stored as (uint16_t)(param1 + 0.5f)",
         f"{_PX4_MISSION} parse_mavlink_mission_item (vertex_count)", mission_types=frozenset({MissionType.FENCE}),
         commands=_FENCE_VERTEX),
)

RULES_BY_NAME = {rule.name: rule for rule in RULES}


def rule_for(flavour: Flavour, mission_type: int, item: MissionItem, field: str) -> Rule | None:
    """The rule deciding ``field`` of a sent ``item``, or None (compared exactly)."""
    return next((r for r in RULES if r.covers(flavour, mission_type, item, field)), None)


def same_meaning(flavour: Flavour, mission_type: int, field: str, sent: MissionItem, read: MissionItem) -> bool:
    """Whether ``field`` of ``read`` says what it says in ``sent`` under ``flavour``'s rules.

    A field read back exactly as sent always does (a build that keeps more than the rule says).
    """
    a, b = getattr(sent, field), getattr(read, field)
    if same(a, b):
        return True
    rule = rule_for(flavour, mission_type, sent, field)
    return rule is not None and rule.check(a, b)
