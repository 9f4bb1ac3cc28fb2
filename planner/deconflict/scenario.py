"""The scenario's deconfliction fields, read by the planner (docs/scenario.md, "Deconfliction").

Top level ``deconfliction`` (every field optional)::

    "deconfliction": {
      "start_time": "2026-12-16T17:00:00Z",       # what departure_s 0 means (RFC 3339, UTC)
      "separation": {"horizontal_m": 50, "vertical_m": 30},
      "conflict_possibility": 0.1,                 # α: reserve α-cuts, conflicts have possibility <= α
      "priorities": ["emergency", "medical", "delivery"],   # most urgent first
      "max_delay_s": 900,                          # latest departure = requested + this, unless given
      "hover_nodes": ["A", "B"], "max_hover_s": 120,        # where drones may wait in the air
      "resync": {"spread_s": 20}                   # hold until a crisp time once times spread 20 s (absent: never)
    }

Per drone: ``"departure_s"`` (the requested departure, or ``[earliest, latest]``, seconds from the
start; default 0) and ``"priority"`` (a class of ``priorities``; default the last, least urgent).
The leg times are the flight model's for each drone's own ``aircraft`` (issue 12); an ``aircraft``
here is refused, naming the fields that say it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from datetime import datetime, timezone

from planner.deconflict.airspace import Separation
from planner.deconflict.planner import DeconflictSettings
from planner.deconflict.requests import Window
from planner.deconflict.resync import Resync
from planner.fields import FieldReader, is_number, join, show
from planner.limits import PLAN_TIME, START_TOLERANCE, START_YEARS

__all__ = ["SECTION", "FLIGHT_FIELDS", "DEFAULT_PRIORITIES", "START_TOLERANCE_S", "DeconflictionSpec", "home_spread_m",
           "parse_deconfliction", "utc_time"]

SECTION = "deconfliction"
FLIGHT_FIELDS = frozenset({"departure_s", "priority"})
DEFAULT_PRIORITIES = ("emergency", "medical", "delivery")
_FIELDS = {"start_time", "separation", "conflict_possibility", "priorities", "max_delay_s", "hover_nodes",
           "max_hover_s", "resync", "start_tolerance_s"}
#: The default of ``start_tolerance_s``: how late after its departure a mission may start and stay inside its
#: reservations (the gateway starts it no later, and a sync's hold ends no later after its time).
START_TOLERANCE_S = 0.5


@dataclass(frozen=True)
class DeconflictionSpec:
    """What the scenario says about deconfliction: settings, each drone's window, the start, the classes."""

    settings: DeconflictSettings = field(default_factory=DeconflictSettings)
    windows: dict = field(default_factory=dict)
    start_time: datetime | None = None
    priorities: tuple[str, ...] = DEFAULT_PRIORITIES
    start_tolerance_s: float = START_TOLERANCE_S


def utc_time(text: str) -> datetime:
    """The RFC 3339 time ``text`` (with its zone, e.g. ``Z``) in UTC, in the years of
    :data:`planner.limits.START_YEARS`; a ValueError says what is wrong."""
    try:
        moment = datetime.fromisoformat(text.replace("Z", "+00:00"))
    except ValueError:
        raise ValueError("not an RFC 3339 time") from None
    if moment.tzinfo is None:
        raise ValueError("needs a time zone (e.g. Z)")
    try:
        moment = moment.astimezone(timezone.utc)
    except OverflowError:                                  # 0001-01-01 in a zone east of UTC
        moment = None
    first, last = START_YEARS
    if moment is None or not first <= moment.year <= last:
        raise ValueError(f"a plan's time 0 is a time in the years {first} to {last} UTC")
    return moment


def _start_time(r: FieldReader, value: object) -> datetime:
    text = r.check(value, "deconfliction.start_time", "string")
    try:
        return utc_time(text)
    except ValueError as exc:
        raise r.error("deconfliction.start_time", f"{exc}, got {show(text)}") from None


def _resync(r: FieldReader, obj: dict, tolerance_s: float) -> Resync | None:
    """The ``resync`` object (absent: no time resynchronisation); a sync leaves within ``tolerance_s`` of its time."""
    if "resync" not in obj:
        return None
    where = join(SECTION, "resync")
    spec = r.obj(r.get(obj, "resync", SECTION, "object", {}), where, {"spread_s"})
    spread = r.bounded(spec, "spread_s", where, PLAN_TIME, Resync().spread_s)
    if spread <= tolerance_s:
        raise r.error(join(where, "spread_s"), f"must exceed the {tolerance_s:g} s a sync leaves the times wide "
                                               f"(start_tolerance_s), got {show(spread)}")
    return Resync(spread_s=spread, tolerance_s=tolerance_s)


def home_spread_m(airspace) -> float:
    """How much the heights of two drones at one altitude above their homes differ at most: the spread of
    the drones' homes' ground elevations (the ones known) when the network's altitudes are above home,
    else 0. Two drones on layers the vertical minimum apart may otherwise fly closer than it in height
    (the intents, whose heights are W84 from each home's ground, would intersect)."""
    network = airspace.network
    if getattr(network, "altitude_reference", "home") != "home":
        return 0.0
    homes = [network.graph.nodes[node].get("elevation_m") for node in
             ((d.layer, d.origin) for d in airspace.drones) if node in network.graph]
    known = [float(e) for e in homes if e is not None]
    return max(known) - min(known) if known else 0.0


def parse_deconfliction(data: dict, source: str, airspace) -> DeconflictionSpec:
    """Read the deconfliction section and the drones' departure windows and priorities of ``data``."""
    r = FieldReader(source)
    where = SECTION
    section = r.get(data, SECTION, "", "object", {})
    if "aircraft" in section:
        raise r.error(join(where, "aircraft"), "the leg times use each drone's own aircraft: set drones[].aircraft "
                                               "or flight.default_aircraft instead")
    obj = r.obj(section, SECTION, _FIELDS)
    sep = r.obj(r.get(obj, "separation", where, "object", {}), join(where, "separation"), {"horizontal_m", "vertical_m"})
    defaults = Separation()
    separation = Separation(r.positive(sep, "horizontal_m", join(where, "separation"), defaults.horizontal_m),
                            r.positive(sep, "vertical_m", join(where, "separation"), defaults.vertical_m),
                            height_spread_m=home_spread_m(airspace))
    alpha = r.get(obj, "conflict_possibility", where, "number", 0.1)
    if not 0 <= alpha <= 1:
        raise r.error(join(where, "conflict_possibility"), f"a possibility is in [0, 1], got {alpha!r}")
    priorities = r.get(obj, "priorities", where, "array", list(DEFAULT_PRIORITIES))
    for i, name in enumerate(priorities):
        r.check(name, join(join(where, "priorities"), i), "string")
    if not priorities or len(set(priorities)) != len(priorities):
        raise r.error(join(where, "priorities"), f"need distinct class names, got {show(priorities)}")
    max_delay = r.bounded(obj, "max_delay_s", where, PLAN_TIME, 900.0)
    ground = {gid for _, gid in airspace.network.graph.nodes}
    hover_nodes = frozenset(r.get(obj, "hover_nodes", where, "array", []))
    for i, node in enumerate(r.get(obj, "hover_nodes", where, "array", [])):
        r.check(node, join(join(where, "hover_nodes"), i), "node_id")
        if node not in ground:
            raise r.error(join(join(where, "hover_nodes"), i), f"node {node!r} not in network")
    tolerance = float(r.bounded(obj, "start_tolerance_s", where, START_TOLERANCE, START_TOLERANCE_S))
    settings = DeconflictSettings(separation=separation, conflict_possibility=alpha, hover_nodes=hover_nodes,
                                  max_hover_s=r.bounded(obj, "max_hover_s", where, PLAN_TIME, 120.0),
                                  resync=_resync(r, obj, tolerance))
    windows = {}
    for i, drone in enumerate(data.get("drones", [])):
        at = join("drones", i)
        departure = drone.get("departure_s", 0.0)
        if is_number(departure):
            earliest, latest = float(departure), float(departure) + max_delay
        elif (isinstance(departure, list) and len(departure) == 2 and all(is_number(x) for x in departure)
              and 0 <= departure[0] <= departure[1]):
            earliest, latest = float(departure[0]), float(departure[1])
        else:
            raise r.error(join(at, "departure_s"), f"a departure is seconds >= 0 or [earliest, latest], got "
                                                   f"{show(departure)}")
        if not (PLAN_TIME.admits(earliest) and PLAN_TIME.admits(latest)):
            raise r.error(join(at, "departure_s"), f"a departure and its latest ({latest:g} s) are within "
                                                   f"{PLAN_TIME.high / 86400:g} days of the plan's time 0, got "
                                                   f"{show(departure)}")
        priority = drone.get("priority", priorities[-1])
        if priority not in priorities:
            raise r.error(join(at, "priority"), f"unknown priority {show(priority)}; classes are {priorities}")
        windows[drone["id"]] = Window(earliest, latest, priorities.index(priority))
    start = _start_time(r, obj["start_time"]) if "start_time" in obj else None
    return DeconflictionSpec(settings, windows, start, tuple(priorities), tolerance)
