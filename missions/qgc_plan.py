"""QGroundControl ``.plan`` files: write a mission, read one back.

The file is the one QGroundControl's plan.md documents and that MAVSDK's ``mission_import.cpp``
and QGC's ``MissionController`` read: ``fileType "Plan"``, ``version 1``, ``mission`` version 2
(``firmwareType`` 3 ArduPilot / 12 PX4 / 0 generic, ``vehicleType`` 2 quadrotor,
``plannedHomePosition`` ``[lat, lon, AMSL alt]``, ``items`` as ``SimpleItem``\\s), ``geoFence``
version 2 and ``rallyPoints`` version 2 (MAVSDK accepts no other rally version).

Home is only in ``plannedHomePosition``: ArduPilot's item 0 is not written as an item, and the
reader puts it back from there, as QGC and MAVSDK do. ``params`` hold latitude and longitude in
degrees for global frames (``x / 1e7``, exact to 1e-7 on the way back) and the raw integers for
``MAV_FRAME_MISSION``; NaN is written as ``null``, as QGC writes it. The reader is liberal where
real files differ (rally version 3, a missing geoFence or rallyPoints, unknown commands, a
survey's ``TransectStyleComplexItem``) and strict elsewhere: any problem raises
:class:`~missions.errors.MissionFileError` naming the file and the field.

Items keep their ``MISSION_ITEM_INT`` frames (6 for positions). QGroundControl loads and uploads
them unchanged but offers its friendly editor only for frames 0, 3 and 10
(``SimpleMissionItem::friendlyEditAllowed``), so it shows them in raw-edit mode.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any

from missions._files import read_text, write_atomically
from missions.errors import MissionError, MissionFileError
from missions.fence import FenceCircle, FencePolygon, fence_items, fence_shapes
from missions.items import (
    GLOBAL_FRAMES,
    INT32_MAX,
    INT32_MIN,
    Command,
    Flavour,
    Frame,
    Home,
    Mission,
    MissionItem,
    MissionType,
    degrees_to_e7,
    is_known_command,
)

__all__ = ["write_qgc_plan", "read_qgc_plan", "plan_document", "parse_plan", "GROUND_STATION", "MAV_TYPE_QUADROTOR"]

GROUND_STATION = "zsp-gateway"
MAV_TYPE_QUADROTOR = 2
#: Our extension key in ``geoFence``: ``[floor, ceiling]`` metres above home (QGC and MAVSDK ignore it).
ALTITUDE_BOUNDS_KEY = "zspAltitudeBounds"
#: QGC's ``AltitudeMode`` (QGroundControlQmlGlobal::AltMode) for each global frame.
_ALTITUDE_MODES = {Frame.GLOBAL_RELATIVE_ALT: 1, Frame.GLOBAL_RELATIVE_ALT_INT: 1,
                   Frame.GLOBAL: 2, Frame.GLOBAL_INT: 2,
                   Frame.GLOBAL_TERRAIN_ALT: 4, Frame.GLOBAL_TERRAIN_ALT_INT: 4}
_RALLY_FRAMES_V3 = {Frame.GLOBAL_RELATIVE_ALT, Frame.GLOBAL, Frame.GLOBAL_TERRAIN_ALT}


def write_qgc_plan(mission: Mission, path: str | os.PathLike[str]) -> Path:
    """Write ``mission`` as a QGC ``.plan`` file, atomically."""
    text = json.dumps(plan_document(mission), indent=4, allow_nan=False) + "\n"
    return write_atomically(path, text)


def read_qgc_plan(path: str | os.PathLike[str], *, flavour: Flavour | None = None) -> Mission:
    """Read a ``.plan`` file; ``flavour`` defaults to the file's ``firmwareType``."""
    path = Path(path)
    text = read_text(path)
    try:
        document = json.loads(text)
    except json.JSONDecodeError as exc:
        raise MissionFileError(f"{path}:{exc.lineno}:{exc.colno}: not JSON: {exc.msg}") from exc
    return parse_plan(document, source=str(path), flavour=flavour, name=path.stem)


# ---------------------------------------------------------------------------------------- writing

def plan_document(mission: Mission) -> dict[str, Any]:
    """The ``.plan`` JSON document of ``mission``."""
    body: dict[str, Any] = {
        "version": 2,
        "firmwareType": mission.flavour.mav_autopilot,
        "vehicleType": MAV_TYPE_QUADROTOR,
        "globalPlanAltitudeMode": 1,
    }
    if mission.cruise_speed is not None:
        body["cruiseSpeed"] = mission.cruise_speed
    if mission.hover_speed is not None:
        body["hoverSpeed"] = mission.hover_speed
    body["items"] = [_simple_item(item, jump_id) for jump_id, item in enumerate(mission.real_items, start=1)]
    body["plannedHomePosition"] = [mission.home.lat, mission.home.lon, mission.home.alt]
    return {
        "fileType": "Plan",
        "version": 1,
        "groundStation": GROUND_STATION,
        "mission": body,
        "geoFence": _geofence(mission),
        "rallyPoints": {"version": 2, "points": [_rally_point(item) for item in mission.rally]},
    }


def _simple_item(item: MissionItem, jump_id: int) -> dict[str, Any]:
    if item.is_global:
        x, y = item.x / 1e7, item.y / 1e7
    else:
        x, y = item.x, item.y
    params = [_json_number(v, item, name) for v, name in
              ((item.param1, "param1"), (item.param2, "param2"), (item.param3, "param3"),
               (item.param4, "param4"), (x, "x"), (y, "y"), (item.z, "z"))]
    entry: dict[str, Any] = {
        "type": "SimpleItem",
        "command": int(item.command),
        "frame": int(item.frame),
        "params": params,
        "autoContinue": bool(item.autocontinue),
        "doJumpId": jump_id,
    }
    if item.is_global and params[6] is not None:  # QGC requires a number in Altitude when the keys are there
        entry.update({"AMSLAltAboveTerrain": None, "Altitude": params[6], "AltitudeMode": _ALTITUDE_MODES[item.frame]})
    return entry


def _json_number(value: float | int, item: MissionItem, name: str) -> float | int | None:
    if isinstance(value, float) and math.isnan(value):
        return None
    if isinstance(value, float) and math.isinf(value):
        raise MissionFileError(f"mission item {item.seq} field {name}: {value!r} cannot be written to a .plan")
    return value


def _geofence(mission: Mission) -> dict[str, Any]:
    try:
        shapes = fence_shapes(mission.fence)
    except MissionError as exc:
        raise MissionFileError(f"geoFence: {exc}") from exc
    fence: dict[str, Any] = {
        "version": 2,
        "circles": [{"circle": {"center": list(s.center), "radius": s.radius_m}, "inclusion": s.inclusion,
                     "version": 1} for s in shapes if isinstance(s, FenceCircle)],
        "polygons": [{"polygon": [list(v) for v in s.vertices], "inclusion": s.inclusion, "version": 1}
                     for s in shapes if isinstance(s, FencePolygon)],
    }
    if mission.fence_altitude is not None:
        fence[ALTITUDE_BOUNDS_KEY] = list(mission.fence_altitude)
    return fence


def _rally_point(item: MissionItem) -> list[float]:
    if item.command != Command.NAV_RALLY_POINT or item.frame not in (Frame.GLOBAL_RELATIVE_ALT,
                                                                     Frame.GLOBAL_RELATIVE_ALT_INT):
        raise MissionFileError(
            f"rally item {item.seq}: only rally points relative to home (command 5100, frame 3 or 6) fit "
            f"rallyPoints version 2, got command {item.command} frame {item.frame}")
    if not math.isfinite(item.z):
        raise MissionFileError(f"rally item {item.seq}: altitude {item.z!r} cannot be written to a .plan")
    return [item.lat, item.lon, item.z]


# ---------------------------------------------------------------------------------------- reading

class _Fields:
    """Typed access to a decoded document; failures name ``source: field.path: problem, got value``."""

    def __init__(self, source: str) -> None:
        self.source = source
        self.warnings: list[str] = []

    def error(self, where: str, problem: str, value: object = None, *, show: bool = True) -> MissionFileError:
        shown = f", got {_show(value)}" if show else ""
        return MissionFileError(f"{self.source}: {where}: {problem}{shown}")

    def warn(self, where: str, message: str) -> None:
        self.warnings.append(f"{self.source}: {where}: {message}")

    def get(self, obj: dict, key: str, where: str, kind: type | tuple, *, required: bool = True) -> Any:
        path = f"{where}.{key}" if where else key
        if key not in obj:
            if required:
                raise self.error(path, "missing", show=False)
            return None
        return self.check(obj[key], path, kind)

    def check(self, value: object, where: str, kind: type | tuple) -> Any:
        kinds = kind if isinstance(kind, tuple) else (kind,)
        if float in kinds and not isinstance(value, bool) and isinstance(value, (int, float)):
            if not math.isfinite(value):  # Python's json reads NaN and Infinity; a .plan writes NaN as null
                raise self.error(where, "expected a finite number", value)
            return value
        if int in kinds and not isinstance(value, bool) and isinstance(value, (int, float)) \
                and float(value).is_integer():
            return int(value)  # liberal: 16.0 is the integer 16
        if any(k not in (int, float) and isinstance(value, k) for k in kinds):
            return value
        names = {dict: "an object", list: "an array", str: "a string", bool: "true or false",
                 int: "an integer", float: "a number", type(None): "null"}
        raise self.error(where, f"expected {' or '.join(names[k] for k in kinds)}", value)

    def version(self, obj: dict, where: str, supported: tuple[int, ...]) -> int:
        version = self.get(obj, "version", where, int)
        if version not in supported:
            path = f"{where}.version" if where else "version"
            raise self.error(path, f"version {version} is not supported (supported: {list(supported)})", show=False)
        return version


def _show(value: object) -> str:
    text = json.dumps(value) if isinstance(value, (dict, list, str, int, float, bool, type(None))) else repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def parse_plan(document: object, *, source: str = "<plan>", flavour: Flavour | None = None,
               name: str = "") -> Mission:
    """The mission of a decoded ``.plan`` document (see :func:`read_qgc_plan`)."""
    f = _Fields(source)
    top = f.check(document, "(top level)", dict)
    file_type = f.get(top, "fileType", "", str)
    if file_type != "Plan":
        raise f.error("fileType", 'expected "Plan"', file_type)
    f.version(top, "", (1,))
    mission = f.get(top, "mission", "", dict)
    f.version(mission, "mission", (2,))
    firmware = f.get(mission, "firmwareType", "mission", int)
    if flavour is None:
        flavour = Flavour.from_autopilot(firmware)
    home = _home(f, f.get(mission, "plannedHomePosition", "mission", list))
    speeds = {key: _positive_or_none(f, mission, key) for key in ("cruiseSpeed", "hoverSpeed")}
    real = []
    for i, entry in enumerate(f.get(mission, "items", "mission", list)):
        real.extend(_items(f, entry, f"mission.items[{i}]"))
    fence, fence_altitude = _read_geofence(f, top)
    rally = _read_rally(f, top)
    try:
        return Mission.assemble(real, home=home, flavour=flavour, cruise_speed=speeds["cruiseSpeed"],
                                hover_speed=speeds["hoverSpeed"], fence=fence, rally=rally, name=name,
                                fence_altitude=fence_altitude, warnings=tuple(f.warnings))
    except MissionError as exc:
        raise MissionFileError(f"{source}: {exc}") from exc


def _home(f: _Fields, value: list) -> Home:
    lat, lon, alt = _point(f, value, "mission.plannedHomePosition", with_altitude=True)
    return Home(lat, lon, alt)


def _point(f: _Fields, value: object, where: str, *, with_altitude: bool = False) -> tuple[float, ...]:
    """A ``[lat, lon]`` (or ``[lat, lon, alt]``) array, range-checked."""
    shape = "[latitude, longitude, altitude]" if with_altitude else "[latitude, longitude]"
    value = f.check(value, where, list)
    if len(value) != (3 if with_altitude else 2):
        raise f.error(where, f"expected {shape}", value)
    numbers = [float(f.check(v, f"{where}[{k}]", float)) for k, v in enumerate(value)]
    _check_latlon(f, numbers[0], f"{where}[0]", numbers[1], f"{where}[1]")
    return tuple(numbers)


def _check_latlon(f: _Fields, lat: float, lat_where: str, lon: float, lon_where: str) -> None:
    if not -90 <= lat <= 90:
        raise f.error(lat_where, "latitude is not in [-90, 90]", lat)
    if not -180 <= lon <= 180:
        raise f.error(lon_where, "longitude is not in [-180, 180]", lon)


def _positive_or_none(f: _Fields, obj: dict, key: str) -> float | None:
    value = f.get(obj, key, "mission", (float, type(None)), required=False)
    if value is not None and not value > 0:
        raise f.error(f"mission.{key}", "must be above 0", value)
    return None if value is None else float(value)


def _items(f: _Fields, entry: object, where: str) -> list[MissionItem]:
    entry = f.check(entry, where, dict)
    kind = f.get(entry, "type", where, str)
    if kind == "SimpleItem":
        return [_simple(f, entry, where)]
    if kind == "ComplexItem":
        complex_type = entry.get("complexItemType")
        transect = entry.get("TransectStyleComplexItem")
        simple = transect.get("Items") if isinstance(transect, dict) else None
        if not isinstance(simple, list):
            raise f.error(where, f"ComplexItem {complex_type!r} has no TransectStyleComplexItem.Items to keep",
                          show=False)
        items = [_simple(f, e, f"{where}.TransectStyleComplexItem.Items[{j}]") for j, e in enumerate(simple)]
        f.warn(where, f"ComplexItem {complex_type!r} kept as its {len(items)} raw items")
        return items
    raise f.error(f"{where}.type", 'expected "SimpleItem" or "ComplexItem"', kind)


def _simple(f: _Fields, entry: object, where: str) -> MissionItem:
    entry = f.check(entry, where, dict)
    if entry.get("type", "SimpleItem") != "SimpleItem":
        raise f.error(f"{where}.type", 'expected "SimpleItem"', entry.get("type"))
    command = f.get(entry, "command", where, int)
    if not 0 <= command <= 0xFFFF:
        raise f.error(f"{where}.command", "is not in 0..65535", command)
    frame = f.get(entry, "frame", where, int)
    if not 0 <= frame <= 0xFF:
        raise f.error(f"{where}.frame", "is not in 0..255", frame)
    params = f.get(entry, "params", where, list)
    if len(params) != 7:
        raise f.error(f"{where}.params", f"expected 7 values, got {len(params)}", show=False)
    values = [f.check(v, f"{where}.params[{i}]", (float, type(None))) for i, v in enumerate(params)]
    p1, p2, p3, p4, z = (math.nan if v is None else float(v) for v in (*values[:4], values[6]))
    x, y = (_coordinate(f, values[i], i, frame, f"{where}.params[{i}]") for i in (4, 5))
    autocontinue = f.get(entry, "autoContinue", where, bool)
    if not is_known_command(command):
        f.warn(where, f"command {command} is not a MAVLink command pymavlink knows; kept as a raw item")
    return MissionItem(seq=0, frame=frame, command=command, autocontinue=int(autocontinue),
                       param1=p1, param2=p2, param3=p3, param4=p4, x=x, y=y, z=z)


def _coordinate(f: _Fields, value: float | None, index: int, frame: int, where: str) -> int:
    """``params[4]``/``[5]``: degrees for global frames, the raw int32 otherwise; null is 0."""
    if value is None:
        return 0
    if frame in GLOBAL_FRAMES:
        limit, what = (90.0, "latitude") if index == 4 else (180.0, "longitude")
        if not (math.isfinite(value) and -limit <= value <= limit):
            raise f.error(where, f"{what} is not in [-{limit:g}, {limit:g}]", value)
        return degrees_to_e7(value)
    if not (math.isfinite(value) and value == int(value) and INT32_MIN <= value <= INT32_MAX):
        raise f.error(where, f"frame {frame} carries an int32 here", value)
    return int(value)


def _read_geofence(f: _Fields, top: dict) -> tuple[tuple[MissionItem, ...], tuple[float, float] | None]:
    fence = f.get(top, "geoFence", "", dict, required=False)
    if fence is None:
        f.warn("geoFence", "missing; read as no fence")
        return (), None
    f.version(fence, "geoFence", (2,))
    shapes = []
    for i, entry in enumerate(f.get(fence, "polygons", "geoFence", list, required=False) or []):
        where = f"geoFence.polygons[{i}]"
        entry = f.check(entry, where, dict)
        vertices = [_point(f, vertex, f"{where}.polygon[{j}]")
                    for j, vertex in enumerate(f.get(entry, "polygon", where, list))]
        if len(vertices) < 3:
            raise f.error(f"{where}.polygon", f"needs at least 3 vertices, got {len(vertices)}", show=False)
        inclusion = f.get(entry, "inclusion", where, bool, required=False)
        shapes.append(FencePolygon(tuple(vertices), True if inclusion is None else inclusion))
    for i, entry in enumerate(f.get(fence, "circles", "geoFence", list, required=False) or []):
        where = f"geoFence.circles[{i}]"
        entry = f.check(entry, where, dict)
        if entry.get("homeCentered"):
            f.warn(where, "home-centred circle has no fixed centre; not read")
            continue
        circle = f.get(entry, "circle", where, dict)
        center = _point(f, f.get(circle, "center", f"{where}.circle", list), f"{where}.circle.center")
        radius = f.get(circle, "radius", f"{where}.circle", float)
        if not radius > 0:
            raise f.error(f"{where}.circle.radius", "must be above 0", radius)
        shapes.append(FenceCircle(center, float(radius), f.get(entry, "inclusion", where, bool)))
    bounds = f.get(fence, ALTITUDE_BOUNDS_KEY, "geoFence", list, required=False)
    if bounds is not None:
        where = f"geoFence.{ALTITUDE_BOUNDS_KEY}"
        values = [f.check(v, f"{where}[{k}]", float) for k, v in enumerate(bounds)]
        if len(values) != 2 or not values[0] < values[1]:
            raise f.error(where, "expected [floor, ceiling] with floor below ceiling", bounds)
        bounds = (float(values[0]), float(values[1]))
    return fence_items(shapes), bounds


def _read_rally(f: _Fields, top: dict) -> tuple[MissionItem, ...]:
    rally = f.get(top, "rallyPoints", "", dict, required=False)
    if rally is None:
        f.warn("rallyPoints", "missing; read as no rally points")
        return ()
    version = f.version(rally, "rallyPoints", (2, 3))
    items = []
    for i, entry in enumerate(f.get(rally, "points", "rallyPoints", list, required=False) or []):
        where = f"rallyPoints.points[{i}]"
        frame = Frame.GLOBAL_RELATIVE_ALT
        if version == 3:
            entry = f.check(entry, where, dict)
            frame = f.get(entry, "frame", where, int)
            if frame not in _RALLY_FRAMES_V3:
                raise f.error(f"{where}.frame", "expected 3, 0 or 10", frame)
            entry, where = f.get(entry, "coordinate", where, list), f"{where}.coordinate"
        lat, lon, alt = _point(f, entry, where, with_altitude=True)
        items.append(MissionItem(seq=len(items), frame=frame, command=Command.NAV_RALLY_POINT, autocontinue=0,
                                 x=degrees_to_e7(lat), y=degrees_to_e7(lon), z=alt,
                                 mission_type=MissionType.RALLY))
    return tuple(items)
