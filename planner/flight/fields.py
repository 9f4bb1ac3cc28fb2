"""The scenario's flight fields: aircraft types, layer winds, ground elevations and the flight settings.

Read by :mod:`planner.scenario` with its :class:`~planner.fields.FieldReader`, so a problem names
the file, the field and the value (``city.json: aircraft.courier.battery_wh: must be > 0, got 0.0``).
Every number is checked against its physical bounds; the format is in docs/scenario.md.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import math
from collections.abc import Hashable, Mapping
from dataclasses import dataclass
from pathlib import Path

import networkx as nx

from planner.flight.aircraft import BUNDLED, DEFAULT_AIRCRAFT, Aircraft
from planner.flight.autopilot import NavParameters
from planner.flight.px4 import Px4Parameters
from planner.errors import FlightModelError
from planner.fields import FieldReader, is_number, join, show
from planner.flight.model import Wind
from planner.fuzzy import Triangular
from planner.flight.options import FIRMWARES, OBJECTIVES, TIME_MODELS
from planner.flight.power import PowerCoefficients

__all__ = ["FlightSettings", "OBJECTIVES", "parse_aircraft", "parse_wind", "parse_flight_settings",
           "read_elevations", "check_elevation", "ELEVATION_RANGE_M"]

#: Ground elevations accepted, metres AMSL (the Dead Sea shore to above Everest).
ELEVATION_RANGE_M = (-500.0, 9000.0)
#: Bounds of the small multirotors the power model describes (14 CFR 107: a small UAS is under 25 kg).
_BOUNDS = {
    "empty_mass_kg": (0.0, 25.0), "payload_kg": (0.0, 25.0), "max_takeoff_mass_kg": (0.0, 25.0),
    "battery_wh": (0.0, 10_000.0), "reserve_fraction": (0.0, 1.0), "max_speed_m_s": (0.0, 60.0),
    "climb_rate_m_s": (0.0, 30.0), "descent_rate_m_s": (0.0, 30.0), "land_speed_m_s": (0.0, 10.0),
    "land_alt_low_m": (0.0, 1000.0), "rotor_radius_m": (0.0, 2.0), "cruise_speed_m_s": (0.0, 60.0),
}
_NUMBERS = tuple(_BOUNDS)
_AIRCRAFT_FIELDS = {"base", "rotors", "power", "autopilot", "firmware", *_NUMBERS}
#: Each firmware's parameters, whose names an aircraft's ``autopilot`` may give.
_FIRMWARE_PARAMETERS = {"arducopter": NavParameters, "px4": Px4Parameters}
_POWER_FIELDS = {"k1", "k2", "c2", "c4", "c5", "angle_of_attack_deg"}
_REQUIRED = ("empty_mass_kg", "battery_wh", "max_speed_m_s", "climb_rate_m_s", "descent_rate_m_s", "power")
#: Strongest wind accepted, m/s (hurricane force is 33).
_MAX_WIND_M_S = 60.0


@dataclass(frozen=True, slots=True)
class FlightSettings:
    """The scenario's ``flight`` section.

    ``min_energy_necessity``: a route is flown only if ``Nec(E <= C)`` reaches it; the default 1 sends
    a drone only where even the pessimistic energy (the support's upper end) fits the usable battery.
    ``objective``: what Dijkstra minimises. ``default_aircraft``: the type of a drone naming none.
    ``times``: the flight times of the plan, ``"autopilot"`` (as each aircraft type's ``firmware`` flies
    the mission, :mod:`planner.flight.flown`), ``"arducopter"`` or ``"px4"`` (as that firmware flies
    every drone's) or ``"constant-speed"`` (:mod:`planner.flight.model` alone).
    ``waypoint_tolerance_m``: the missions' Douglas–Peucker tolerance (their ``geometry_tolerance_m``,
    which the application sets), so that the times are those of the waypoints flown;
    ``acceptance_radius_m`` the radius their waypoints carry (``param2``, which PX4 flies by; the
    application sets it, ``None``: the vehicle's ``NAV_ACC_RAD``).
    """

    min_energy_necessity: float = 1.0
    objective: str = "length"
    default_aircraft: str = DEFAULT_AIRCRAFT
    times: str = "autopilot"
    waypoint_tolerance_m: float = 1.0
    acceptance_radius_m: float | None = None


def parse_flight_settings(r: FieldReader, obj: dict | None, aircraft: Mapping[str, Aircraft]) -> FlightSettings:
    if obj is None:
        return FlightSettings()
    obj = r.obj(obj, "flight", {"min_energy_necessity", "objective", "default_aircraft", "times"})
    defaults = FlightSettings()
    necessity = r.get(obj, "min_energy_necessity", "flight", "number", defaults.min_energy_necessity)
    if not 0 <= necessity <= 1:
        raise r.error("flight.min_energy_necessity", f"a necessity degree is in [0, 1], got {necessity!r}")
    objective = r.get(obj, "objective", "flight", "string", defaults.objective)
    if objective not in OBJECTIVES:
        raise r.error("flight.objective", f"expected one of {list(OBJECTIVES)}, got {objective!r}")
    default = r.get(obj, "default_aircraft", "flight", "string", defaults.default_aircraft)
    if default not in aircraft:
        raise r.error("flight.default_aircraft", f"unknown aircraft {default!r}; types are {sorted(aircraft)}")
    times = r.get(obj, "times", "flight", "string", defaults.times)
    if times not in TIME_MODELS:
        raise r.error("flight.times", f"expected one of {list(TIME_MODELS)}, got {times!r}")
    return FlightSettings(necessity, objective, default, times)


def parse_aircraft(r: FieldReader, obj: dict | None, layer_names: list[str]) -> dict[str, Aircraft]:
    """The bundled types plus the scenario's ``aircraft`` section (name → type)."""
    types = dict(BUNDLED)
    for name, item in (r.check(obj, "aircraft", "object") if obj is not None else {}).items():
        where = join("aircraft", name)
        if not name.strip():
            raise r.error(where, f"an aircraft type needs a name, got {name!r}")
        if name in BUNDLED:
            raise r.error(where, f"{name!r} is a bundled type; name yours differently (\"base\": {name!r} starts "
                                 f"from it)")
        types[name] = _one_aircraft(r, r.obj(item, where, _AIRCRAFT_FIELDS), where, name, layer_names)
    return types


def _one_aircraft(r: FieldReader, obj: dict, where: str, name: str, layer_names: list[str]) -> Aircraft:
    base_name = r.get(obj, "base", where, "string", None)
    if base_name is not None and base_name not in BUNDLED:
        raise r.error(join(where, "base"), f"unknown bundled type {base_name!r}; bundled are {sorted(BUNDLED)}")
    base = BUNDLED.get(base_name)
    if base is None:
        for key in _REQUIRED:
            if key not in obj:
                raise r.error(join(where, key), "missing field (or give \"base\": a bundled type)")
    values: dict = {}
    for key in _NUMBERS:
        if key not in obj or key == "cruise_speed_m_s":
            continue
        values[key] = _bounded(r, obj[key], join(where, key), key)
    if "cruise_speed_m_s" in obj:
        values.update(_cruise(r, obj["cruise_speed_m_s"], join(where, "cruise_speed_m_s"), layer_names))
    if "rotors" in obj:
        values["rotors"] = r.get(obj, "rotors", where, "integer")
    if "power" in obj:
        values["power"] = _power(r, obj["power"], join(where, "power"), base.power if base else None)
    firmware = r.get(obj, "firmware", where, "string", base.firmware if base else "arducopter")
    if firmware not in FIRMWARES:
        raise r.error(join(where, "firmware"), f"expected one of {list(FIRMWARES)}, got {firmware!r}")
    values["firmware"] = firmware
    if "autopilot" in obj:
        values["autopilot"] = _autopilot(r, obj["autopilot"], join(where, "autopilot"), firmware)
    try:
        if base is not None:
            return dataclasses.replace(base, name=name, **values)
        return Aircraft(name=name, **values)
    except FlightModelError as exc:
        raise r.error(where, str(exc).split(": ", 1)[-1]) from None


def _autopilot(r: FieldReader, value: object, where: str, firmware: str) -> tuple[tuple[str, float], ...]:
    """``{"WPNAV_ACCEL": 250, ...}``: the ``firmware``'s parameters its model reads, in their units."""
    parameters = _FIRMWARE_PARAMETERS[firmware]
    known = {item.name for item in dataclasses.fields(parameters)}
    for name, number in r.check(value, where, "object").items():
        if name not in known:
            raise r.error(join(where, name), f"not a parameter the autopilot model reads for firmware "
                                             f"{firmware!r}; it reads {sorted(known)}")
        r.check(number, join(where, name), "number")
    try:
        parameters.from_parameters(value)
    except FlightModelError as exc:
        raise r.error(where, str(exc)) from None
    return tuple(sorted((name, float(number)) for name, number in value.items()))


def _bounded(r: FieldReader, value: object, where: str, key: str) -> float:
    number = r.check(value, where, "number")
    low, high = _BOUNDS[key]
    if not low <= number <= high:
        raise r.error(where, f"must be in [{low:g}, {high:g}], got {number!r}")
    return number


def _cruise(r: FieldReader, value: object, where: str, layer_names: list[str]) -> dict:
    """One ground speed, or ``{"default"?: speed, layer: speed, ...}`` per layer."""
    if not isinstance(value, dict):
        return {"cruise_speed_m_s": _bounded(r, value, where, "cruise_speed_m_s")}
    if not value:
        raise r.error(where, 'give one ground speed, or {"default": speed, layer: speed, ...} with at least one')
    result: dict = {}
    speeds = {}
    for key, speed in value.items():
        if key == "default":
            result["cruise_speed_m_s"] = _bounded(r, speed, join(where, key), "cruise_speed_m_s")
        elif key in layer_names:
            speeds[key] = _bounded(r, speed, join(where, key), "cruise_speed_m_s")
        else:
            raise r.error(join(where, key), f"unknown layer {key!r}; layers are {layer_names} (or \"default\")")
    result["layer_speeds_m_s"] = speeds
    return result


def _power(r: FieldReader, value: object, where: str, base: PowerCoefficients | None) -> PowerCoefficients:
    obj = r.obj(value, where, _POWER_FIELDS)
    values = {}
    for key in sorted(_POWER_FIELDS):
        if key in obj:
            values[key] = r.check(obj[key], join(where, key), "number")
        elif base is None and key != "angle_of_attack_deg":
            raise r.error(join(where, key), "missing field")
    for key, number in values.items():
        if number < 0 or (key in ("k1", "k2") and number == 0):
            raise r.error(join(where, key), f"must be {'> 0' if key in ('k1', 'k2') else '>= 0'}, got {number!r}")
    if not 0 <= values.get("angle_of_attack_deg", 0.0) < 90:
        raise r.error(join(where, "angle_of_attack_deg"), f"must be in [0, 90), got {values['angle_of_attack_deg']!r}")
    return dataclasses.replace(base, **values) if base is not None else PowerCoefficients(**values)


def parse_wind(r: FieldReader, value: object, where: str) -> Wind:
    """``{"speed_m_s": s or [m, alpha, beta], "from_deg"?: d or [m, alpha, beta]}``."""
    obj = r.obj(value, where, {"speed_m_s", "from_deg"})
    if "speed_m_s" not in obj:
        raise r.error(join(where, "speed_m_s"), "missing field")
    speed = _triangle(r, obj["speed_m_s"], join(where, "speed_m_s"))
    if speed.lower < 0 or speed.upper > _MAX_WIND_M_S:
        raise r.error(join(where, "speed_m_s"), f"a wind speed is in [0, {_MAX_WIND_M_S:g}] m/s, got "
                                                f"{show(obj['speed_m_s'])} (from {speed.lower:g} to {speed.upper:g})")
    direction = None
    if "from_deg" in obj:
        direction = _triangle(r, obj["from_deg"], join(where, "from_deg"))
        if not 0 <= direction.m < 360 or direction.alpha > 180 or direction.beta > 180:
            raise r.error(join(where, "from_deg"), f"a direction is [m, alpha, beta] degrees with 0 <= m < 360 and "
                                                   f"spreads <= 180, got {show(obj['from_deg'])}")
    return Wind(speed, direction)


def _triangle(r: FieldReader, value: object, where: str) -> Triangular:
    if is_number(value):
        return Triangular(float(value))
    cost = r.cost(value, where) if isinstance(value, list) and len(value) == 3 else None
    if not isinstance(cost, Triangular):
        raise r.error(where, f"expected a number or [m, alpha, beta], got {show(value)}")
    return cost


def read_elevations(r: FieldReader, value: object, where: str, ground: nx.DiGraph,
                    path: Path) -> dict[Hashable, float]:
    """Ground elevations (m AMSL) from a CSV (``id,elevation_m``) or JSON (``{id: m}``) file: per
    intersection (a ground node), and per shape point of an arc (its ``shape_ids``), which become the
    arc's ``ground_max_m``, the highest ground under it. Other ids (street-data nodes the import left
    out, as a DEM sample of every OSM node has) are passed over; an id given twice is refused."""
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise r.error(where, f"cannot read elevations file {str(path)!r}: {exc}") from None
    rows: list[tuple[str, object, str]]
    if path.suffix.lower() == ".json":
        try:
            data = json.loads(text, object_pairs_hook=_Pairs)        # a key given twice is kept twice
        except json.JSONDecodeError as exc:
            raise r.error(where, f"{path.name}:{exc.lineno}:{exc.colno}: invalid JSON: {exc.msg}") from None
        if not isinstance(data, _Pairs):
            raise r.error(where, f"{path.name}: expected an object of node id -> elevation_m, got {show(data)}")
        rows = [(key, number, f"{path.name}: {key}") for key, number in data]
    else:
        reader = csv.reader(io.StringIO(text))
        header = next(reader, None)
        if header is None or [h.strip() for h in header] != ["id", "elevation_m"]:
            raise r.error(where, f"{path.name}:1: expected the header 'id,elevation_m', got {show(header)}")
        rows = []
        for line, row in enumerate(reader, start=2):
            if len(row) != 2:
                raise r.error(where, f"{path.name}:{line}: expected 'id,elevation_m', got {show(row)}")
            try:
                number: object = float(row[1])
            except ValueError:
                number = row[1]
            rows.append((row[0].strip(), number, f"{path.name}:{line}"))
    shape_arcs: dict[str, list[tuple]] = {}
    for u, v, ids in ground.edges(data="shape_ids"):
        for shape_id in (ids or ())[1:-1]:
            shape_arcs.setdefault(str(shape_id), []).append((u, v))
    elevations: dict[Hashable, float] = {}
    seen: dict[str, str] = {}
    for key, number, place in rows:
        if key in seen:
            raise r.error(where, f"{place}: node {key!r} is given twice (first at {seen[key]})")
        seen[key] = place
        elevation = _elevation(r, number, where, place)
        gid = _ground_id(key, ground)
        if gid is not None:
            elevations[gid] = elevation
        for u, v in shape_arcs.get(key, ()):
            data = ground.edges[u, v]
            data["ground_max_m"] = max(data.get("ground_max_m", -math.inf), elevation)
    if rows and not elevations:
        raise r.error(where, f"{path.name}: none of its {len(rows)} ids is a node of the network")
    return elevations


class _Pairs(list):
    """A JSON object as its ``(key, value)`` pairs, in order, repeats kept."""


def check_elevation(r: FieldReader, value: object, where: str) -> float:
    """An inline ``elevation_m``: a number within :data:`ELEVATION_RANGE_M`."""
    return _elevation(r, r.check(value, where, "number"), where, None)


def _elevation(r: FieldReader, value: object, where: str, place: str | None) -> float:
    low, high = ELEVATION_RANGE_M
    prefix = f"{place}: " if place else ""
    if not is_number(value) or not low <= float(value) <= high:
        raise r.error(where, f"{prefix}an elevation is a number of metres AMSL in [{low:g}, {high:g}], got {show(value)}")
    return float(value)


def _ground_id(key: str, ground: nx.DiGraph) -> Hashable | None:
    """The ground id a file names: the string itself, or the integer it spells (inline integer ids)."""
    if key in ground:
        return key
    try:
        number = int(key)
    except ValueError:
        return None
    return number if number in ground else None
