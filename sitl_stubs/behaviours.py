"""How real autopilots run the server side of the mission protocol, as data.

A :class:`Behaviour` holds every quirk that differs between ArduPilot and PX4
(and every timeout), so :mod:`sitl_stubs.vehicle` has one state machine and no
``if flavour ==`` branches. :data:`ARDUPILOT` and :data:`PX4` are the two
presets; :func:`dataclasses.replace` derives variants (e.g. an ArduPilot that
sends ``MISSION_REQUEST_INT``, or one with plan ids).

Sources (see the project's MAVLink reference notes for the full list):

- ArduPilot ``libraries/GCS_MAVLink/MissionItemProtocol.cpp``: requests re-sent
  after 1 s, upload abandoned with ``OPERATION_CANCELLED`` after 8 s of silence
  (``upload_timeout_ms``), a second uploader ``DENIED``, an unexpected seq
  answered ``INVALID_SEQUENCE`` (not fatal), downloads refused with ``DENIED``
  while receiving, legacy ``MISSION_REQUEST`` sent in that version; items are
  written as they arrive (not atomic) except the fence, written in
  ``complete()``; ``AP_Mission``: item 0 is home; ``mavlink_int_to_mission_cmd``
  returns ``INVALID_PARAM5_X`` / ``_6_Y`` / ``INVALID_PARAM7``. No plan ids
  (ArduPilot PR #20834 was open when read): ``replace(ARDUPILOT, plan_ids=True)``
  for a build that has them. ``send_mission_current``: ``total`` is the command
  count less home, so 0 without a mission.
- ArduPilot ``MissionItemProtocol_Waypoints.cpp`` and ``AP_Mission``
  (``mavlink_int_to_mission_cmd`` / ``mission_cmd_to_mavlink_int``,
  ``sanity_check_params``, ``stored_in_location``): what each item keeps and how
  it comes back (:data:`ARDUPILOT_MISSION_STORAGE`); fence and rally in
  ``MissionItemProtocol_Fence.cpp`` / ``_Rally.cpp``. Uploads are refused with
  ``NO_SPACE`` ("Only 0 items are supported": ``handle_mission_count`` compares
  with ``max_items()``, 0 until the mission storage is up) for the first seconds
  after a boot (``boot_refusal_s``; 3 s is what a SITL showed).
- ArduPilot ``GCS_Common.cpp`` ``handle_mission_item``: an item for a plan type
  that is not receiving (a late duplicate, another type) gets ``MAV_MISSION_ERROR``;
  an unknown plan type ``UNSUPPORTED``.
- ArduPilot ``MissionItemProtocol_Fence.cpp``: a polygon vertex count (param1)
  outside 0..255 is ``INVALID_PARAM1``.
- PX4 ``src/modules/mavlink/mavlink_mission.cpp``: re-request after 250 ms
  (``MAVLINK_MISSION_RETRY_TIMEOUT_DEFAULT``), transfer dropped after 5 s
  (``MAVLINK_MISSION_PROTOCOL_TIMEOUT_DEFAULT``) with the text "Operation
  timeout" and no ack, out-of-order items ignored, a duplicate last item
  re-acked, uploads written to the inactive slot and swapped on success
  (atomic), another partner answered ``MAV_MISSION_ERROR``, fence or rally
  commands in a mission and polygons of fewer than 3 vertices ``MAV_MISSION_ERROR``,
  plan id = CRC32 of the plan, ``parse_mavlink_mission_item`` frame and command tables;
  ``parse_mavlink_mission_item`` / ``format_mavlink_mission_item`` and
  ``send_mission_item``: what each item keeps (:data:`PX4_MISSION_STORAGE`).

Every rule of the download normalisation is tabled in ``docs/verification.md``.

Capacities: PX4's NuttX limits (500 mission items since PR #18827, fence and
rally from ``dataman.h``); ArduPilot's depend on the board's storage: 650
mission items is what an ArduCopter SITL accepted, fence and rally are
representative and meant to be overridden.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Mapping

from gateway.dialect import mavlink as _mav
from missions.items import Command, Flavour, Frame, MissionType
from sitl_stubs.errors import SimInputError
from sitl_stubs.storage import VERBATIM, Altitude, Layout, Slot, Storage


class OutOfSequence(enum.Enum):
    """What the vehicle does with an item whose seq is not the one it asked for."""

    NACK = "nack"  # MISSION_ACK(INVALID_SEQUENCE), keep receiving (ArduPilot)
    DROP = "drop"  # ignore it; the retry timer asks again (PX4)


class LateItem(enum.Enum):
    """What the vehicle does with an item arriving when no upload is running."""

    REACK_LAST = "reack-last"  # the final item again: re-send ACCEPTED (lost final ack), else ERROR (PX4)
    ERROR = "error"            # always MAV_MISSION_ERROR (ArduPilot)


class Download(enum.Enum):
    """How the vehicle serves item requests of a download."""

    STATEFUL = "stateful"    # REQUEST_LIST opens a session; only the next (or the same) seq is served (PX4)
    STATELESS = "stateless"  # any seq in range is served at any time outside an upload (ArduPilot)


# MAV_CMD values the presets know beyond missions.items.Command, from the dialect.
_NAV_LOITER_UNLIM, _NAV_LOITER_TURNS, _NAV_LOITER_TIME = (_mav.MAV_CMD_NAV_LOITER_UNLIM, _mav.MAV_CMD_NAV_LOITER_TURNS,
                                                          _mav.MAV_CMD_NAV_LOITER_TIME)
_NAV_DELAY, _CONDITION_DELAY, _CONDITION_DISTANCE = (_mav.MAV_CMD_NAV_DELAY, _mav.MAV_CMD_CONDITION_DELAY,
                                                     _mav.MAV_CMD_CONDITION_DISTANCE)
_DO_JUMP, _DO_SET_HOME, _DO_LAND_START = _mav.MAV_CMD_DO_JUMP, _mav.MAV_CMD_DO_SET_HOME, _mav.MAV_CMD_DO_LAND_START
_DO_SET_ROI, _DO_SET_ROI_LOCATION = _mav.MAV_CMD_DO_SET_ROI, _mav.MAV_CMD_DO_SET_ROI_LOCATION
_NAV_VTOL_TAKEOFF, _NAV_VTOL_LAND = _mav.MAV_CMD_NAV_VTOL_TAKEOFF, _mav.MAV_CMD_NAV_VTOL_LAND
_WAYPOINT, _RTL, _LAND, _TAKEOFF, _LOITER_TO_ALT, _CHANGE_SPEED = (
    Command.NAV_WAYPOINT, Command.NAV_RETURN_TO_LAUNCH, Command.NAV_LAND, Command.NAV_TAKEOFF,
    Command.NAV_LOITER_TO_ALT, Command.DO_CHANGE_SPEED)

_FENCE_COMMANDS = frozenset({_mav.MAV_CMD_NAV_FENCE_RETURN_POINT, Command.NAV_FENCE_POLYGON_VERTEX_INCLUSION,
                             Command.NAV_FENCE_POLYGON_VERTEX_EXCLUSION, Command.NAV_FENCE_CIRCLE_INCLUSION,
                             Command.NAV_FENCE_CIRCLE_EXCLUSION})
_RALLY_COMMANDS = frozenset({Command.NAV_RALLY_POINT})
_GLOBAL_FRAMES_PLAIN = frozenset({Frame.GLOBAL, Frame.GLOBAL_RELATIVE_ALT, Frame.GLOBAL_INT,
                                  Frame.GLOBAL_RELATIVE_ALT_INT})
_GLOBAL_FRAMES_TERRAIN = _GLOBAL_FRAMES_PLAIN | {Frame.GLOBAL_TERRAIN_ALT, Frame.GLOBAL_TERRAIN_ALT_INT}


def _frozen(mapping: dict) -> Mapping:
    return MappingProxyType(dict(mapping))


_F, _DROP, _UINT, _SIGN, _FLAG = Slot.FLOAT, Slot.DROPPED, Slot.UINT, Slot.SIGN, Slot.FLAG
_POLYGON_VERTICES = (Command.NAV_FENCE_POLYGON_VERTEX_INCLUSION, Command.NAV_FENCE_POLYGON_VERTEX_EXCLUSION)
_CIRCLES = (Command.NAV_FENCE_CIRCLE_INCLUSION, Command.NAV_FENCE_CIRCLE_EXCLUSION)
#: ``AP_Mission::stored_in_location`` beyond the commands laid out one by one below.
_AP_OTHER_LOCATION_COMMANDS = (
    _NAV_LOITER_UNLIM, _NAV_LOITER_TURNS, _NAV_LOITER_TIME, _mav.MAV_CMD_NAV_CONTINUE_AND_CHANGE_ALT,
    _mav.MAV_CMD_NAV_SPLINE_WAYPOINT, _mav.MAV_CMD_NAV_GUIDED_ENABLE, _DO_SET_HOME, _DO_LAND_START,
    _mav.MAV_CMD_DO_GO_AROUND, _DO_SET_ROI, _NAV_VTOL_TAKEOFF, _NAV_VTOL_LAND, _mav.MAV_CMD_NAV_PAYLOAD_PLACE)

#: ArduPilot (Copter) mission items: ``AP_Mission::mavlink_int_to_mission_cmd`` packs an item into a
#: ``Mission_Command`` (16-bit ``p1`` plus a 12-byte ``Content`` union), ``mission_cmd_to_mavlink_int``
#: builds the download from it with every parameter defaulting to 0, frame 0 and autocontinue 1
#: (``MissionItemProtocol_Waypoints::get_item``). Only ``stored_in_location`` commands keep x/y/z, the
#: altitude as ``int32 alt = z * 100.0f`` and the frame as two flags (relative_alt, terrain_alt). NaN is
#: accepted only where ``sanity_check_params`` allows it; ±inf never.
ARDUPILOT_MISSION_STORAGE = Storage(
    layouts=_frozen({
        # cmd.p1 = param1, the hold in whole seconds (ModeAuto::verify_nav_wp holds it; no flight here);
        # Copter: no radius, no yaw
        _WAYPOINT: Layout((_UINT, _DROP, _DROP, _DROP)),
        _TAKEOFF: Layout((_UINT, _DROP, _DROP, _DROP)),   # cmd.p1 = param1 (minimum pitch)
        _LAND: Layout((_UINT, _DROP, _DROP, _SIGN)),      # cmd.p1 = param1; loiter_ccw = is_negative(param4)
        _RTL: Layout((_DROP,) * 4, position=False),       # nothing stored
        _LOITER_TO_ALT: Layout((_DROP, Slot.SIGNED_UINT, _DROP, _FLAG)),  # p1 = fabsf(param2), ccw, xtrack
        _CHANGE_SPEED: Layout((_UINT, _F, _F, _DROP), position=False),  # uint8 type, float speed, throttle
        _NAV_DELAY: Layout((_F, _UINT, _UINT, _UINT), position=False),  # float seconds; uint8 hour, min, sec (UTC)
        **{c: Layout() for c in _AP_OTHER_LOCATION_COMMANDS},          # the rest of stored_in_location
    }),
    default=Layout(position=False),
    altitude=Altitude.CENTIMETRES,
    frames_back=_frozen({Frame.GLOBAL: Frame.GLOBAL, Frame.GLOBAL_INT: Frame.GLOBAL, Frame.MISSION: Frame.GLOBAL,
                         Frame.GLOBAL_RELATIVE_ALT: Frame.GLOBAL_RELATIVE_ALT,
                         Frame.GLOBAL_RELATIVE_ALT_INT: Frame.GLOBAL_RELATIVE_ALT,
                         Frame.GLOBAL_TERRAIN_ALT: Frame.GLOBAL_TERRAIN_ALT,
                         Frame.GLOBAL_TERRAIN_ALT_INT: Frame.GLOBAL_TERRAIN_ALT}),
    no_position_frame=Frame.GLOBAL,
    autocontinue=1,
    nan_params=_frozen({_WAYPOINT: frozenset({4}), _LAND: frozenset({4}), _TAKEOFF: frozenset({4}),
                        _NAV_VTOL_TAKEOFF: frozenset({4}), _NAV_VTOL_LAND: frozenset({3, 4})}),
)
#: ArduPilot fence items: ``convert_MISSION_ITEM_INT_to_AC_PolyFenceItem`` keeps type, lat/lon and
#: ``vertex_count`` (uint8) or ``radius``; ``get_item_as_mission_item`` returns frame 0, z 0,
#: autocontinue 0 (MissionItemProtocol_Fence.cpp).
ARDUPILOT_FENCE_STORAGE = Storage(
    layouts=_frozen({**{c: Layout((_UINT, _DROP, _DROP, _DROP)) for c in _POLYGON_VERTICES},
                     **{c: Layout((_F, _DROP, _DROP, _DROP)) for c in _CIRCLES},
                     _mav.MAV_CMD_NAV_FENCE_RETURN_POINT: Layout((_DROP,) * 4)}),
    altitude=Altitude.DROPPED,
    frames_back=_frozen({f: Frame.GLOBAL for f in _GLOBAL_FRAMES_TERRAIN}),
    autocontinue=0,
)
#: ArduPilot rally points: ``convert_MISSION_ITEM_INT_to_RallyLocation`` keeps lat/lon and an int16
#: altitude in metres; ``get_item`` returns frame 3 and nothing else (MissionItemProtocol_Rally.cpp).
ARDUPILOT_RALLY_STORAGE = Storage(
    default=Layout((_DROP,) * 4),
    altitude=Altitude.METRES,
    frames_back=_frozen({Frame.GLOBAL_RELATIVE_ALT: Frame.GLOBAL_RELATIVE_ALT,
                         Frame.GLOBAL_RELATIVE_ALT_INT: Frame.GLOBAL_RELATIVE_ALT}),
    autocontinue=0,
)
_PX4_INT_FRAMES = _frozen({Frame.GLOBAL: Frame.GLOBAL_INT, Frame.GLOBAL_INT: Frame.GLOBAL_INT,
                           Frame.GLOBAL_RELATIVE_ALT: Frame.GLOBAL_RELATIVE_ALT_INT,
                           Frame.GLOBAL_RELATIVE_ALT_INT: Frame.GLOBAL_RELATIVE_ALT_INT})
#: PX4 mission items: ``parse_mavlink_mission_item`` fills a ``mission_item_s`` (lat/lon as double,
#: altitude float, altitude_is_relative, yaw = wrap_2pi(radians(param4))); ``format_mavlink_mission_item``
#: returns only the fields it knows per command (others 0) in the INT frames; MAV_FRAME_MISSION items
#: keep params[0..6] as floats (x, y rounded back).
PX4_MISSION_STORAGE = Storage(
    layouts=_frozen({
        # time_inside (float s: MissionBlock::is_mission_item_reached_or_completed holds it; no flight here),
        # acceptance_radius, yaw
        _WAYPOINT: Layout((_F, _F, _DROP, Slot.YAW)),
        _TAKEOFF: Layout((_DROP, _DROP, _DROP, Slot.YAW)),  # pitch parsed into params[0], not formatted back
        _LAND: Layout((_DROP, _F, _DROP, Slot.YAW)),       # land_precision, yaw ("TODO: abort alt param1")
        _LOITER_TO_ALT: Layout((_FLAG, _F, _DROP, _FLAG)),  # force_heading, loiter_radius, loiter_exit_xtrack
    }),
    mission_frame_layout=Layout(),
    mission_frame_xy_float32=True,
    frames_back=_PX4_INT_FRAMES,
)
#: PX4 fence and rally: ``send_mission_item`` rebuilds a ``mission_item_s`` from ``mission_fence_point_s``
#: / ``mission_safe_point_s`` without altitude_is_relative, so every point comes back GLOBAL_INT, with
#: only ``vertex_count`` (``(uint16_t)(param1 + 0.5f)``) or ``circle_radius`` in param1, autocontinue 0.
PX4_FENCE_STORAGE = Storage(
    layouts=_frozen({**{c: Layout((Slot.ROUNDED_UINT, _DROP, _DROP, _DROP)) for c in _POLYGON_VERTICES},
                     **{c: Layout((_F, _DROP, _DROP, _DROP)) for c in _CIRCLES},
                     _mav.MAV_CMD_NAV_FENCE_RETURN_POINT: Layout((_DROP,) * 4)}),
    frames_back=_frozen({f: Frame.GLOBAL_INT for f in _GLOBAL_FRAMES_PLAIN}),
    autocontinue=0,
)
PX4_RALLY_STORAGE = Storage(default=Layout((_DROP,) * 4),
                            frames_back=_frozen({f: Frame.GLOBAL_INT for f in _GLOBAL_FRAMES_PLAIN}), autocontinue=0)


@dataclass(frozen=True)
class Behaviour:
    """Every difference between autopilots' mission services, plus their timeouts (seconds)."""

    name: str
    flavour: Flavour
    #: Item 0 of the MISSION type is the vehicle's home: overwritten on upload, reported on download.
    home_is_item0: bool
    #: True: ask for items with MISSION_REQUEST_INT; False: with the legacy MISSION_REQUEST.
    request_int: bool
    out_of_sequence: OutOfSequence
    late_item: LateItem
    download: Download
    #: Re-send the current item request after this long without the item.
    rerequest_s: float
    #: Give up an upload (or a stateful download) after this long without a message from the partner.
    transfer_timeout_s: float
    #: Whether an out-of-sequence item restarts that silence clock (PX4: any item; ArduPilot: only progress).
    unexpected_item_is_activity: bool
    #: Ack sent when an upload times out (ArduPilot: OPERATION_CANCELLED), or None for none (PX4).
    timeout_ack: int | None
    #: Ack for a message naming a mission type the vehicle does not have (e.g. 7).
    unknown_type_ack: int
    #: Ack for a MISSION_COUNT from another partner while an upload runs.
    busy_ack: int
    #: Ack for a download request (REQUEST_LIST or an item request) while an upload runs; None: ignored.
    download_while_receiving_ack: int | None
    #: Ack for MISSION_CLEAR_ALL while a transfer runs; None: ignored.
    clear_while_busy_ack: int | None
    #: Whether MISSION_CLEAR_ALL takes ``MAV_MISSION_TYPE_ALL`` (PX4: ``MavlinkMissionManager::handle_message``
    #: clears the three plans); ArduPilot's ``GCS_MAVLINK::handle_mission_clear_all`` finds no
    #: ``MissionItemProtocol`` for it and acks ``unknown_type_ack`` (MAV_MISSION_UNSUPPORTED, seen on
    #: ArduCopter V4.7.0-dev SITL).
    clears_all_types: bool
    #: Whether the same partner may restart an upload with a new MISSION_COUNT after items have arrived.
    same_partner_restart: bool
    #: Ack for an upload item from someone other than the uploader; None: ignored (with a text).
    foreign_item_ack: int | None
    #: Whether MISSION_ACK(OPERATION_CANCELLED) from the uploader ends the upload (PX4; ArduPilot has no cancel).
    honours_cancel: bool
    #: Mission types whose upload replaces the stored plan only when it is complete.
    atomic_types: frozenset[MissionType]
    #: Most items each mission type can hold (MISSION_COUNT above it → NO_SPACE).
    capacity: Mapping[MissionType, int]
    #: Frames accepted per mission type (others → UNSUPPORTED_FRAME).
    frames: Mapping[MissionType, frozenset[int]]
    #: Commands accepted per mission type (others → UNSUPPORTED).
    commands: Mapping[MissionType, frozenset[int]]
    #: Ack for a command that belongs to another plan type (e.g. a fence vertex in a MISSION upload).
    other_plan_command_ack: int = _mav.MAV_MISSION_UNSUPPORTED
    #: Accepted vertex counts (param1) of a fence polygon vertex, and the ack for any other.
    vertex_count_range: tuple[float, float] = (0.0, 255.0)
    vertex_count_ack: int = _mav.MAV_MISSION_INVALID_PARAM1
    #: Commands accepted only with MAV_FRAME_MISSION (with a global frame → UNSUPPORTED); PX4.
    mission_frame_only: frozenset[int] = frozenset()
    #: Commands accepted only with a global frame (with MAV_FRAME_MISSION → UNSUPPORTED); PX4.
    global_frame_only: frozenset[int] = frozenset()
    #: Largest |altitude| accepted in global frames (ArduPilot LOCATION_ALT_MAX_M), else INVALID_PARAM7.
    max_abs_altitude_m: float = float("inf")
    #: MISSION_CURRENT.total without a mission (PX4: UINT16_MAX; ArduPilot: 0, its count less home).
    no_mission_total: int = 0xFFFF
    #: Whether the plan id (CRC32 of the plan) goes in the final MISSION_ACK, MISSION_COUNT and MISSION_CURRENT.
    plan_ids: bool = True
    #: Whether ``MISSION_WRITE_PARTIAL_LIST`` rewrites stored mission items in place (ArduPilot:
    #: ``MissionItemProtocol::handle_mission_write_partial_list``); PX4's ``MavlinkMissionManager::handle_message``
    #: (mavlink_mission.cpp) has no case for it and ignores it.
    partial_write: bool = False
    #: Whether a whole mission uploaded with no item ``current`` keeps the item current before it (clamped to
    #: the new count) rather than having none. PX4: the upload's ``current_seq`` is -1 then
    #: (mavlink_mission.cpp ``handle_mission_count``, ``_transfer_current_seq``) and
    #: ``MissionBase::updateMavlinkMission`` (navigator/mission_base.cpp) keeps its own index for -1 and takes any
    #: other. False: the flagged item, or none.
    keeps_unflagged_current: bool = False
    #: How each plan type is stored and returned on download (:mod:`sitl_stubs.storage`).
    storage: Mapping[MissionType, Storage] = field(default_factory=lambda: _frozen(
        {t: VERBATIM for t in (MissionType.MISSION, MissionType.FENCE, MissionType.RALLY)}))
    #: Uploads are refused (``boot_refusal_ack``, with ``boot_refusal_text``) for this long after a boot.
    boot_refusal_s: float = 0.0
    boot_refusal_ack: int = _mav.MAV_MISSION_NO_SPACE
    boot_refusal_text: str = ""
    #: Text sent (STATUSTEXT) when an upload completes, or "".
    upload_done_text: str = ""
    #: Text sent when a transfer times out.
    timeout_text: str = ""
    #: Text sent when MISSION_SET_CURRENT names no item (ArduPilot says nothing).
    set_current_refused_text: str = ""
    #: SYSTEM_TIME sent unasked every this many seconds; None: only at the interval a ground station
    #: sets (MAV_CMD_SET_MESSAGE_INTERVAL) or once on MAV_CMD_REQUEST_MESSAGE (:mod:`sitl_stubs.launch`).
    #: ArduPilot: SYSTEM_TIME is in the EXTRA3 stream (libraries/GCS_MAVLink/GCS_MAVLink_Parameters.cpp
    #: ``STREAM_EXTRA3_msgs``), sent at the SRn_EXTRA3 rate a ground station asks for (a V4.7.0-dev SITL
    #: sent none unasked); PX4: not in a normal link's streams (mavlink_main.cpp ``configure_streams_to_default``).
    system_time_interval_s: float | None = None
    #: Whether MISSION_CURRENT goes out unasked with every HEARTBEAT: PX4's mission manager sends it at
    #: 1 Hz (mavlink_mission.cpp, ``MavlinkMissionManager::send``, ``_slow_rate_limiter``); ArduPilot does
    #: not (MSG_CURRENT_WAYPOINT is in the EXT_STAT stream, SRn_EXT_STAT 0 on Copter: a V4.7.0-dev SITL
    #: sent none unasked) but after MISSION_SET_CURRENT and DO_SET_MISSION_CURRENT (GCS_Common.cpp).
    #: EXTENDED_SYS_STATE goes out only when asked here, on both: PX4 would stream it at 1 Hz on a normal
    #: link (``configure_streams_to_default``), which the stub leaves to the ground station to ask for (it
    #: sends less than PX4, never what a firmware would not); GLOBAL_POSITION_INT: ``position_intervals_s``.
    mission_current_unasked: bool = True
    #: HOME_POSITION and GLOBAL_POSITION_INT sent unasked every this many seconds once the vehicle has a fix
    #: (None: only when asked, :mod:`sitl_stubs.position`). PX4: 0.5 Hz and 5 Hz on a normal link
    #: (mavlink_main.cpp ``configure_streams_to_default``); ArduPilot: at the SRn_POSITION rate a ground
    #: station asks for, or per message at its interval.
    position_intervals_s: tuple[float | None, float | None] = (None, None)
    #: SYS_STATUS sent unasked every this many seconds (None: only when asked). PX4: 1 Hz on a normal link
    #: (mavlink_main.cpp ``configure_streams_to_default``); ArduPilot: in the EXT_STAT stream (SRn_EXT_STAT 0 on
    #: Copter), so at the rate a ground station asks for.
    sys_status_interval_s: float | None = None

    def __post_init__(self) -> None:
        for name in ("rerequest_s", "transfer_timeout_s"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and value > 0):
                raise SimInputError(f"behaviour {self.name}: {name}: {value!r} is not a positive number of seconds")
        for mission_type in (MissionType.MISSION, MissionType.FENCE, MissionType.RALLY):
            for table in ("capacity", "frames", "commands"):
                if mission_type not in getattr(self, table):
                    raise SimInputError(f"behaviour {self.name}: {table}: no entry for {mission_type.name}")
            cap = self.capacity[mission_type]
            if not (isinstance(cap, int) and 0 <= cap <= 0xFFFF):
                raise SimInputError(f"behaviour {self.name}: capacity[{mission_type.name}]: {cap!r} is not in 0..65535")

    @property
    def autopilot(self) -> int:
        """``MAV_AUTOPILOT`` value for the HEARTBEAT."""
        return self.flavour.mav_autopilot


#: ArduPilot (Copter 4.x): see the module docstring for the sources.
ARDUPILOT = Behaviour(
    name="ardupilot",
    flavour=Flavour.ARDUPILOT,
    home_is_item0=True,
    request_int=False,
    out_of_sequence=OutOfSequence.NACK,
    late_item=LateItem.ERROR,
    download=Download.STATELESS,
    rerequest_s=1.0,
    transfer_timeout_s=8.0,
    unexpected_item_is_activity=False,
    timeout_ack=_mav.MAV_MISSION_OPERATION_CANCELLED,
    unknown_type_ack=_mav.MAV_MISSION_UNSUPPORTED,
    busy_ack=_mav.MAV_MISSION_DENIED,
    download_while_receiving_ack=_mav.MAV_MISSION_DENIED,
    clear_while_busy_ack=_mav.MAV_MISSION_ERROR,
    clears_all_types=False,
    same_partner_restart=True,
    foreign_item_ack=_mav.MAV_MISSION_DENIED,
    honours_cancel=False,
    atomic_types=frozenset({MissionType.FENCE}),
    capacity=_frozen({MissionType.MISSION: 650, MissionType.FENCE: 70, MissionType.RALLY: 10}),
    frames=_frozen({
        MissionType.MISSION: _GLOBAL_FRAMES_TERRAIN | {Frame.MISSION},
        MissionType.FENCE: _GLOBAL_FRAMES_TERRAIN,
        MissionType.RALLY: frozenset({Frame.GLOBAL_RELATIVE_ALT, Frame.GLOBAL_RELATIVE_ALT_INT}),
    }),
    commands=_frozen({
        MissionType.MISSION: frozenset({
            _WAYPOINT, _RTL, _LAND, _TAKEOFF, _LOITER_TO_ALT, _NAV_LOITER_UNLIM, _NAV_LOITER_TURNS,
            _NAV_LOITER_TIME, _NAV_DELAY, _CONDITION_DELAY, _CONDITION_DISTANCE, _CHANGE_SPEED, _DO_JUMP,
            _DO_SET_HOME, _DO_LAND_START,
            _DO_SET_ROI, _DO_SET_ROI_LOCATION, _NAV_VTOL_TAKEOFF, _NAV_VTOL_LAND,
        }),
        MissionType.FENCE: _FENCE_COMMANDS,
        MissionType.RALLY: _RALLY_COMMANDS,
    }),
    max_abs_altitude_m=83000.0,
    storage=_frozen({MissionType.MISSION: ARDUPILOT_MISSION_STORAGE, MissionType.FENCE: ARDUPILOT_FENCE_STORAGE,
                     MissionType.RALLY: ARDUPILOT_RALLY_STORAGE}),
    boot_refusal_s=3.0,
    boot_refusal_text="Only 0 items are supported",
    no_mission_total=0,
    plan_ids=False,
    partial_write=True,
    upload_done_text="Flight plan received",
    timeout_text="Mission upload timeout",
    mission_current_unasked=False,
)

#: PX4 (v1.14+, with CRC32 plan ids): see the module docstring for the sources.
PX4 = Behaviour(
    name="px4",
    flavour=Flavour.PX4,
    home_is_item0=False,
    request_int=True,
    out_of_sequence=OutOfSequence.DROP,
    late_item=LateItem.REACK_LAST,
    download=Download.STATEFUL,
    rerequest_s=0.25,
    transfer_timeout_s=5.0,
    unexpected_item_is_activity=True,
    timeout_ack=None,
    unknown_type_ack=_mav.MAV_MISSION_INVALID,
    busy_ack=_mav.MAV_MISSION_ERROR,
    download_while_receiving_ack=None,
    clear_while_busy_ack=None,
    clears_all_types=True,
    same_partner_restart=False,
    foreign_item_ack=None,
    honours_cancel=True,
    atomic_types=frozenset({MissionType.MISSION, MissionType.FENCE, MissionType.RALLY}),
    capacity=_frozen({MissionType.MISSION: 500, MissionType.FENCE: 63, MissionType.RALLY: 7}),
    frames=_frozen({
        MissionType.MISSION: _GLOBAL_FRAMES_PLAIN | {Frame.MISSION},
        MissionType.FENCE: _GLOBAL_FRAMES_PLAIN,
        MissionType.RALLY: _GLOBAL_FRAMES_PLAIN,
    }),
    commands=_frozen({
        MissionType.MISSION: frozenset({
            _WAYPOINT, _RTL, _LAND, _TAKEOFF, _LOITER_TO_ALT, _NAV_LOITER_UNLIM, _NAV_LOITER_TIME, _NAV_DELAY,
            _CONDITION_DELAY, _CONDITION_DISTANCE, _CHANGE_SPEED, _DO_JUMP, _DO_SET_HOME, _DO_LAND_START, _DO_SET_ROI,
            _DO_SET_ROI_LOCATION, _NAV_VTOL_TAKEOFF, _NAV_VTOL_LAND,
        }),
        MissionType.FENCE: _FENCE_COMMANDS,
        MissionType.RALLY: _RALLY_COMMANDS,
    }),
    mission_frame_only=frozenset({_RTL, _NAV_DELAY, _CONDITION_DELAY, _CONDITION_DISTANCE, _CHANGE_SPEED, _DO_JUMP,
                                  _DO_SET_HOME, _DO_LAND_START}),
    global_frame_only=frozenset({_WAYPOINT, _LAND, _TAKEOFF, _LOITER_TO_ALT, _NAV_LOITER_UNLIM, _NAV_LOITER_TIME,
                                 _DO_SET_ROI_LOCATION, _NAV_VTOL_TAKEOFF, _NAV_VTOL_LAND})
    | _FENCE_COMMANDS | _RALLY_COMMANDS,
    other_plan_command_ack=_mav.MAV_MISSION_ERROR,
    vertex_count_range=(2.5, 65535.0),  # (uint16)(param1 + 0.5) >= 3
    vertex_count_ack=_mav.MAV_MISSION_ERROR,
    storage=_frozen({MissionType.MISSION: PX4_MISSION_STORAGE, MissionType.FENCE: PX4_FENCE_STORAGE,
                     MissionType.RALLY: PX4_RALLY_STORAGE}),
    plan_ids=True,
    timeout_text="Operation timeout",
    set_current_refused_text="WPM: WP CURR CMD: Not in list",
    keeps_unflagged_current=True,
    position_intervals_s=(2.0, 0.2),
    sys_status_interval_s=1.0,
)

PRESETS: Mapping[str, Behaviour] = _frozen({"ardupilot": ARDUPILOT, "px4": PX4})


def behaviour_for(flavour: str | Flavour) -> Behaviour:
    """The preset for a flavour name (``"ardupilot"``, ``"px4"``) or :class:`Flavour`."""
    key = flavour.value if isinstance(flavour, Flavour) else str(flavour).lower()
    try:
        return PRESETS[key]
    except KeyError:
        raise SimInputError(f"flavour: {flavour!r} is not one of {', '.join(PRESETS)}") from None
