"""Mission items and missions, mirroring MAVLink ``MISSION_ITEM_INT``.

A :class:`MissionItem` is exactly what travels in one ``MISSION_ITEM_INT``:
positions are degrees × 1e7 integers in ``x``/``y`` (for global frames) and
metres in ``z``. A :class:`Mission` is what one vehicle flies: its mission items,
its geofence and rally items, the home position and the vehicle flavour.
Both are frozen and validate when built, so an invalid item never exists.
"""

from __future__ import annotations

import enum
import functools
import math
from dataclasses import dataclass, field, replace

from missions.errors import MissionValueError

INT32_MIN, INT32_MAX = -(2**31), 2**31 - 1


class MissionType(enum.IntEnum):
    """``MAV_MISSION_TYPE``: the three plans a vehicle stores separately."""

    MISSION = 0
    FENCE = 1
    RALLY = 2
    ALL = 255  # only for MISSION_CLEAR_ALL


class Frame(enum.IntEnum):
    """The ``MAV_FRAME`` values missions use."""

    GLOBAL = 0
    MISSION = 2
    GLOBAL_RELATIVE_ALT = 3
    GLOBAL_INT = 5
    GLOBAL_RELATIVE_ALT_INT = 6
    GLOBAL_TERRAIN_ALT = 10
    GLOBAL_TERRAIN_ALT_INT = 11


#: Frames whose x/y are latitude/longitude (degrees × 1e7 in ``MISSION_ITEM_INT``).
GLOBAL_FRAMES = frozenset(
    {Frame.GLOBAL, Frame.GLOBAL_RELATIVE_ALT, Frame.GLOBAL_INT,
     Frame.GLOBAL_RELATIVE_ALT_INT, Frame.GLOBAL_TERRAIN_ALT, Frame.GLOBAL_TERRAIN_ALT_INT}
)


class Command(enum.IntEnum):
    """The ``MAV_CMD`` values this project emits (others are kept as raw ints)."""

    NAV_WAYPOINT = 16
    NAV_LOITER_UNLIM = 17
    NAV_LOITER_TIME = 19
    NAV_RETURN_TO_LAUNCH = 20
    NAV_LAND = 21
    NAV_TAKEOFF = 22
    NAV_LOITER_TO_ALT = 31
    NAV_DELAY = 93
    DO_CHANGE_SPEED = 178
    NAV_FENCE_POLYGON_VERTEX_INCLUSION = 5001
    NAV_FENCE_POLYGON_VERTEX_EXCLUSION = 5002
    NAV_FENCE_CIRCLE_INCLUSION = 5003
    NAV_FENCE_CIRCLE_EXCLUSION = 5004
    NAV_RALLY_POINT = 5100


class Flavour(enum.Enum):
    """Vehicle flavour: decides whether item 0 is home and the ``.plan`` firmware type."""

    ARDUPILOT = "ardupilot"  # item 0 is home, the first real item is seq 1
    PX4 = "px4"              # the first real item is seq 0
    GENERIC = "generic"      # as PX4 and the MAVLink spec

    @property
    def home_is_item0(self) -> bool:
        return self is Flavour.ARDUPILOT

    @property
    def mav_autopilot(self) -> int:
        """``MAV_AUTOPILOT`` value: 3 ArduPilotMega, 12 PX4, 0 generic."""
        return {Flavour.ARDUPILOT: 3, Flavour.PX4: 12, Flavour.GENERIC: 0}[self]

    @classmethod
    def from_autopilot(cls, autopilot: int) -> "Flavour":
        return {3: cls.ARDUPILOT, 12: cls.PX4}.get(autopilot, cls.GENERIC)


@functools.cache
def _known_commands() -> frozenset[int]:
    from pymavlink.dialects.v20 import ardupilotmega

    return frozenset(ardupilotmega.enums["MAV_CMD"])


def is_known_command(command: int) -> bool:
    """Whether ``MAV_CMD`` ``command`` exists in MAVLink's common or ArduPilot dialect (pymavlink's)."""
    return command in _known_commands()


#: The integer types a mission item keeps as they are (bool, also an int, is refused).
_PLAIN_INTS = frozenset({int, MissionType, Frame, Command})


def degrees_to_e7(value: float) -> int:
    """Degrees to the int32 degrees × 1e7 that ``MISSION_ITEM_INT`` carries."""
    return int(round(value * 1e7))


@dataclass(frozen=True, slots=True)
class MissionItem:
    """One ``MISSION_ITEM_INT``. ``x``/``y`` are degrees × 1e7 in global frames.

    A NaN parameter ("use the default") is stored as the one ``math.nan`` object, so items
    compare and hash equal when their NaNs came from different sources.
    """

    seq: int
    frame: int
    command: int
    current: int = 0
    autocontinue: int = 1
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    x: int = 0
    y: int = 0
    z: float = 0.0
    mission_type: int = MissionType.MISSION

    def __post_init__(self) -> None:
        if self._as_checked():
            return
        for name in ("seq", "frame", "command", "current", "autocontinue", "x", "y", "mission_type"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int):
                raise MissionValueError(f"mission item field {name}: expected an integer, got {value!r}")
        if not 0 <= self.seq <= 0xFFFF:
            raise MissionValueError(f"mission item field seq: {self.seq} is not in 0..65535")
        if not 0 <= self.command <= 0xFFFF:
            raise MissionValueError(f"mission item {self.seq} field command: {self.command} is not in 0..65535")
        if self.current not in (0, 1):
            raise MissionValueError(f"mission item {self.seq} field current: {self.current} is not 0 or 1")
        for name in ("x", "y"):
            value = getattr(self, name)
            if not INT32_MIN <= value <= INT32_MAX:
                raise MissionValueError(f"mission item {self.seq} field {name}: {value} does not fit int32")
        for name in ("param1", "param2", "param3", "param4", "z"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise MissionValueError(f"mission item {self.seq} field {name}: expected a number, got {value!r}")
            if isinstance(value, int) or math.isnan(value):
                object.__setattr__(self, name, math.nan if math.isnan(value) else float(value))

    def _as_checked(self) -> bool:
        """Whether the fields already are what the checks of ``__post_init__`` leave unchanged: plain
        integers in range, floats, NaN as ``math.nan`` (an item read from the wire or built here). One
        comparison chain spares every decoded item the field-by-field checks."""
        ints, nan = _PLAIN_INTS, math.nan
        p1, p2, p3, p4, z = self.param1, self.param2, self.param3, self.param4, self.z
        return (type(self.seq) in ints and type(self.frame) in ints and type(self.command) in ints
                and type(self.current) in ints and type(self.autocontinue) in ints and type(self.x) in ints
                and type(self.y) in ints and type(self.mission_type) in ints
                and 0 <= self.seq <= 0xFFFF and 0 <= self.command <= 0xFFFF and self.current in (0, 1)
                and INT32_MIN <= self.x <= INT32_MAX and INT32_MIN <= self.y <= INT32_MAX
                and type(p1) is float and type(p2) is float and type(p3) is float and type(p4) is float
                and type(z) is float and (p1 == p1 or p1 is nan) and (p2 == p2 or p2 is nan)
                and (p3 == p3 or p3 is nan) and (p4 == p4 or p4 is nan) and (z == z or z is nan))

    @property
    def is_global(self) -> bool:
        return self.frame in GLOBAL_FRAMES

    @property
    def lat(self) -> float:
        """Latitude in degrees (global frames only)."""
        return self.x / 1e7

    @property
    def lon(self) -> float:
        """Longitude in degrees (global frames only)."""
        return self.y / 1e7

    @property
    def params(self) -> tuple[float, float, float, float]:
        return (self.param1, self.param2, self.param3, self.param4)

    def with_seq(self, seq: int, *, current: int | None = None) -> "MissionItem":
        return replace(self, seq=seq, current=self.current if current is None else current)


def home_item(home: "Home") -> MissionItem:
    """ArduPilot's item 0: the home position, ``MAV_FRAME_GLOBAL`` (AMSL), as ArduPilot reports it."""
    return MissionItem(seq=0, frame=Frame.GLOBAL, command=Command.NAV_WAYPOINT,
                       x=degrees_to_e7(home.lat), y=degrees_to_e7(home.lon), z=float(home.alt))


@dataclass(frozen=True, slots=True)
class Home:
    """Home position: WGS84 degrees and altitude in metres (AMSL where known, else 0)."""

    lat: float
    lon: float
    alt: float = 0.0

    def __post_init__(self) -> None:
        for name, limit in (("lat", 90.0), ("lon", 180.0)):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and -limit <= value <= limit):
                raise MissionValueError(f"home {name}: {value!r} is not a valid {name}")
        if not (isinstance(self.alt, (int, float)) and math.isfinite(self.alt)):
            raise MissionValueError(f"home alt: {self.alt!r} is not a finite number")

    @classmethod
    def on_grid(cls, lat: float, lon: float, alt: float = 0.0) -> Home:
        """A home on the 1e-7 degree grid ``MISSION_ITEM_INT`` carries, so every file gives it back exactly."""
        return cls(degrees_to_e7(lat) / 1e7, degrees_to_e7(lon) / 1e7, alt)


@dataclass(frozen=True, slots=True)
class Mission:
    """What one vehicle flies: mission items, geofence, rally points, home, flavour.

    ``items`` are the MISSION-type items *as the vehicle stores them*: for
    ArduPilot item 0 is the home position, for PX4 and generic item 0 is the
    first real item. Fence and rally items are numbered from 0 on every flavour.
    """

    items: tuple[MissionItem, ...]
    home: Home
    flavour: Flavour = Flavour.GENERIC
    cruise_speed: float | None = None
    hover_speed: float | None = None
    fence: tuple[MissionItem, ...] = ()
    rally: tuple[MissionItem, ...] = ()
    name: str = ""
    warnings: tuple[str, ...] = field(default=(), compare=False)
    #: ``(floor, ceiling)`` in metres above home that the geofence should also enforce (the
    #: autopilot's altitude-fence parameters; fence items carry no altitude), or ``None``.
    fence_altitude: tuple[float, float] | None = None
    #: ``(name, value)`` pairs of the vehicle parameters the mission's times assume (the aircraft's climb,
    #: descent and landing rates in the firmware's names, :func:`planner.flight.vehicle.vehicle_parameters`),
    #: set and read back on the vehicle after the fence (:mod:`gateway.fleet`), in this order.
    parameters: tuple[tuple[str, float], ...] = ()

    def __post_init__(self) -> None:
        for kind, items, mtype in (("items", self.items, MissionType.MISSION),
                                   ("fence", self.fence, MissionType.FENCE),
                                   ("rally", self.rally, MissionType.RALLY)):
            for i, item in enumerate(items):
                if item.seq != i:
                    raise MissionValueError(f"mission {kind}[{i}]: seq is {item.seq}, expected {i}")
                if item.mission_type != mtype:
                    raise MissionValueError(
                        f"mission {kind}[{i}]: mission_type is {item.mission_type}, expected {int(mtype)}")
        for name in ("cruise_speed", "hover_speed"):
            speed = getattr(self, name)
            if speed is not None and not (isinstance(speed, (int, float)) and not isinstance(speed, bool)
                                          and math.isfinite(speed) and speed > 0):
                raise MissionValueError(f"mission {name}: {speed!r} is not a positive number of m/s")
        if self.fence_altitude is not None:
            bounds = self.fence_altitude
            if not (isinstance(bounds, tuple) and len(bounds) == 2
                    and all(isinstance(b, (int, float)) and not isinstance(b, bool) and math.isfinite(b)
                            for b in bounds)
                    and bounds[0] < bounds[1]):
                raise MissionValueError(f"mission fence_altitude: {bounds!r} is not a floor below a ceiling")
        for i, pair in enumerate(self.parameters):
            if not (isinstance(pair, tuple) and len(pair) == 2 and isinstance(pair[0], str) and pair[0]
                    and isinstance(pair[1], (int, float)) and not isinstance(pair[1], bool) and math.isfinite(pair[1])):
                raise MissionValueError(f"mission parameters[{i}]: {pair!r} is not a (name, finite number) pair")
        if self.items and sum(item.current for item in self.items) != 1:
            raise MissionValueError(
                f"mission: exactly one item must have current=1, found "
                f"{sum(item.current for item in self.items)}")

    @classmethod
    def assemble(cls, real_items, *, home: Home, flavour: Flavour, **fields) -> "Mission":
        """A mission from its real items (no home item): numbered as ``flavour`` stores them.

        ArduPilot gets :func:`home_item` as item 0; ``current`` is set on the first real item
        (on the home item when there is none) and cleared elsewhere. The builder and the file
        readers all number items here, so a mission read back from a file equals the mission
        written.
        """
        first = [home_item(home)] if flavour.home_is_item0 else []
        everything = [*first, *real_items]
        current = len(first) if len(everything) > len(first) else 0
        items = tuple(item.with_seq(seq, current=int(seq == current)) for seq, item in enumerate(everything))
        return cls(items=items, home=home, flavour=flavour, **fields)

    @property
    def real_items(self) -> tuple[MissionItem, ...]:
        """The mission items without ArduPilot's home item 0."""
        return self.items[1:] if self.flavour.home_is_item0 else self.items

    def of_type(self, mission_type: MissionType) -> tuple[MissionItem, ...]:
        """The items of one mission type, as they are uploaded."""
        return {MissionType.MISSION: self.items, MissionType.FENCE: self.fence,
                MissionType.RALLY: self.rally}[MissionType(mission_type)]
