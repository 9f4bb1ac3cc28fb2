"""A placed flight's 4-D plan as a monitor checks it: its volumes, its legs' time windows, its energy.

:func:`planned_flight` turns one placement of a deconflicted plan (``planner.deconflict``) and the
mission built from it into a :class:`PlannedFlight`, plain data in the vehicle's own frame:

* **Volumes**, the envelope of each leg's part of its ASTM F3548-21 operational intent: one per leg,
  the leg's ground track buffered by half the horizontal separation minimum, its floor and ceiling
  widened by half the vertical one (the floor not below the ground), from the leg's earliest entry to
  its latest exit (the α-cut at the plan's ``conflict_possibility``); one more after a planned hover.
  :mod:`missions.intents` exports each leg finer, sliced along its track (a vertical leg in altitude) and in time
  (:mod:`missions.slices`), and every slice lies in its leg's volume here: the monitor checks the
  leg's envelope, not each slice's time (the slices are timed at constant speed between the leg's
  α-cuts, which an ArduCopter accelerating out of a stop does not fly). They are kept in metres about
  the vehicle's home and in altitude above home, what ``GLOBAL_POSITION_INT`` reports
  (``relative_alt``), so no geoid is needed to check them.
* **Legs**: per leg its α-cut entry and exit windows and modal exit (UTC seconds), and the mission
  item at its end (:attr:`LegWindow.seq`: the takeoff's, the waypoint straight above the origin that
  follows ``NAV_TAKEOFF``, as the flight times time it; the waypoint at its head node; the landing),
  whose ``MISSION_ITEM_REACHED`` says when the vehicle left it. A waypoint that holds (a planned hover,
  its ``param1``) is reported reached once its hold is over (ArduCopter ``ModeAuto::verify_nav_wp``
  completes it after ``loiter_time_max`` s at the waypoint; PX4 ``MissionBlock::is_mission_item_reached_or_completed``
  after ``time_inside``): its leg's exit window is the arrival's moved on by the hover, the next leg's
  entry. A sync hold (a ``NAV_DELAY`` after the waypoint) is not: the waypoint is reported on arrival.
* **Energy**: the flight's fuzzy energy (its route's and its hovers', Wh) as its modal value and the
  upper end of its α-cut, over its modal duration.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from datetime import datetime

import numpy as np

from missions.items import Command, Mission, MissionItem
from planner.airspace.geo import LocalProjection

__all__ = ["Volume", "LegWindow", "Shape", "PlannedFlight", "planned_flight", "replanned_flight"]

#: m: how near a mission item must lie to a leg's head (horizontally, and in altitude) to be that leg's end.
ITEM_MATCH_M = 1.0


@dataclass(frozen=True, eq=False)
class Volume:
    """One 4-D volume: within ``radius_m`` of the polyline ``xy`` (metres east, north of home; one point
    for a vertical leg), between ``floor_m`` and ``ceiling_m`` above home, from ``start_s`` to ``end_s``
    (UTC seconds). ``leg`` is the leg it belongs to, ``kind`` the leg's kind or ``"hover"``."""

    leg: int
    kind: str
    xy: np.ndarray
    radius_m: float
    floor_m: float
    ceiling_m: float
    start_s: float
    end_s: float

    def active(self, t: float) -> bool:
        return self.start_s <= t <= self.end_s

    def distance_m(self, x: float, y: float) -> float:
        """Horizontal distance from ``(x, y)`` to the volume's track."""
        p, a = np.array([x, y]), self.xy[:-1] if len(self.xy) > 1 else self.xy
        b = self.xy[1:] if len(self.xy) > 1 else self.xy
        ab = b - a
        length2 = np.einsum("ij,ij->i", ab, ab)
        share = np.clip(np.einsum("ij,ij->i", p - a, ab) / np.where(length2 > 0, length2, 1.0), 0.0, 1.0)
        return float(np.min(np.hypot(*(a + share[:, None] * ab - p).T)))

    def outside_by_m(self, x: float, y: float, up: float) -> float:
        """How far the point lies outside the volume's space (0 inside): the larger of its horizontal and
        vertical overshoot. A floor on the ground bounds nothing: a vehicle on the ground reports its
        altitude above home a few centimetres either side of 0 (-18 to -36 mm on ArduCopter SITL once
        landed, until it disarms)."""
        below = self.floor_m - up if self.floor_m > 0 else 0.0
        vertical = max(below, up - self.ceiling_m, 0.0)
        return max(self.distance_m(x, y) - self.radius_m, vertical, 0.0)


@dataclass(frozen=True)
class LegWindow:
    """One leg's times (UTC seconds): its α-cut ``entry`` and ``exit`` windows and modal exit, and the seq
    of the mission item at its end (None: no item there, it is not timed)."""

    leg: int
    kind: str
    entry: tuple[float, float]
    exit: tuple[float, float]
    exit_modal: float
    seq: int | None


@dataclass(frozen=True)
class Shape:
    """How a plan's volumes are drawn from its legs: half the separation minima about each leg
    (``horizontal_m``, ``vertical_m``), the α of its windows (``level``) and what the network's altitudes
    are above home by (``home_altitude_m``). A re-plan's prediction is drawn alike."""

    horizontal_m: float
    vertical_m: float
    level: float
    home_altitude_m: float = 0.0


@dataclass(frozen=True, eq=False)
class PlannedFlight:
    """A drone's 4-D plan (module docstring): ``departure_s`` and ``arrival_s`` are the modal takeoff and
    touchdown (UTC seconds), ``energy_wh`` its (modal, α-cut upper end) energy, ``usable_wh`` its battery's
    usable capacity and ``battery_wh`` its whole capacity; ``shape`` how its volumes were drawn (None: given
    as they are)."""

    drone: str
    home: tuple[float, float]
    departure_s: float
    arrival_s: float
    volumes: tuple[Volume, ...]
    legs: tuple[LegWindow, ...]
    energy_wh: tuple[float, float] | None
    usable_wh: float | None
    battery_wh: float | None
    shape: Shape | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "_projection", LocalProjection(*self.home))

    def local(self, lat: float, lon: float) -> tuple[float, float]:
        """Metres east and north of home."""
        x, y = self._projection.to_xy([(lat, lon)])[0]
        return float(x), float(y)

    @property
    def duration_s(self) -> float:
        return self.arrival_s - self.departure_s

    @property
    def end_s(self) -> float:
        """When its last volume closes."""
        return max(v.end_s for v in self.volumes)


def planned_flight(placement, start: datetime, mission: Mission, *, horizontal_m: float, vertical_m: float,
                   level: float, home_altitude_m: float = 0.0, battery_wh: float | None = None) -> PlannedFlight:
    """The 4-D plan of one placed flight (``placement``: a ``planner.deconflict.Placement``) that departs
    ``placement.departure_s`` after ``start``, flown as ``mission``. ``horizontal_m`` and ``vertical_m``
    are the separation minima, ``level`` the α of the reservations; ``home_altitude_m`` is what the
    network's altitudes are above home by (a home-referenced network: 0; an AMSL one: home's AMSL
    altitude); ``battery_wh`` the pack's whole capacity."""
    shape = Shape(horizontal_m, vertical_m, level, home_altitude_m)
    legs, times = placement.chosen.legs, placement.times()
    home = (mission.home.lat, mission.home.lon)
    volumes, windows = _drawn(legs, placement.footprint, placement.holds_s(), times,    # hovers and sync holds
                              start.timestamp() + placement.departure_s,
                              start, LocalProjection(*home), _leg_items(legs, mission), 0, shape, placement.hovers)
    energy = placement.energy_wh
    if energy is not None:
        low, modal, high = _cut(energy, level)
        energy = (modal, high)
    battery = placement.request.battery
    usable = None if battery is None else float(battery.usable_wh)
    departure = start.timestamp() + times[0][0].modal
    return PlannedFlight(placement.request.id, home, departure, start.timestamp() + times[-1][1].modal,
                         tuple(volumes), tuple(windows), energy, usable, battery_wh, shape)


def replanned_flight(plan: PlannedFlight, start: datetime, future, first_leg: int) -> PlannedFlight:
    """``plan`` from its leg ``first_leg`` on as a re-plan now predicts it: ``future`` (a
    ``planner.deconflict.replan.Future`` made of legs: the route's legs from ``first_leg``, their fuzzy
    durations and hovers, its footprint from its ``departure_s`` after ``start``) gives those legs' windows
    and volumes, drawn as ``plan``'s were (its :class:`Shape`); the legs before keep theirs (flown). Its
    energy is the plan's drawn over the longer (or shorter) time, what a drone drawing the planned power
    spends: ``arrival_s`` moves to the prediction's modal touchdown."""
    if plan.shape is None:
        raise ValueError(f"{plan.drone}: a plan given as volumes cannot be re-drawn from a prediction")
    if not 0 <= first_leg < len(plan.legs) or len(future.legs) != len(plan.legs) - first_leg:
        raise ValueError(f"{plan.drone}: a prediction of {len(future.legs)} legs from leg {first_leg} does not "
                         f"fit a plan of {len(plan.legs)}")
    times = future.times()
    volumes, windows = _drawn(future.legs, future.footprint, future.hovers, times,
                              start.timestamp() + future.departure_s, start, LocalProjection(*plan.home),
                              [w.seq for w in plan.legs[first_leg:]], first_leg, plan.shape, future.hovers)
    arrival = start.timestamp() + times[-1][1].modal
    stretch = (arrival - plan.departure_s) / plan.duration_s if plan.duration_s > 0 else 1.0
    energy = None if plan.energy_wh is None else (plan.energy_wh[0] * stretch, plan.energy_wh[1] * stretch)
    kept = tuple(v for v in plan.volumes if v.leg < first_leg)
    return dataclasses.replace(plan, arrival_s=arrival, volumes=kept + tuple(volumes),
                               legs=plan.legs[:first_leg] + tuple(windows), energy_wh=energy)


def _drawn(legs, fp, hovers, times, t0: float, start: datetime, projection: LocalProjection, seqs, first: int,
           shape: Shape, held=()) -> tuple[list[Volume], list[LegWindow]]:
    """The volumes and windows of ``legs`` (numbered from ``first``) flown from ``t0`` (UTC s) with footprint
    ``fp`` (offsets from ``t0``), ``hovers`` after them and fuzzy ``times`` (plan seconds after ``start``),
    ending at the mission items ``seqs``, of which those after a leg ``held`` holds (its waypoint's own hold)
    are reported once it is over (module docstring)."""
    hovers = hovers or (0.0,) * len(legs)
    held = held or (0.0,) * len(legs)
    volumes, windows = [], []
    for k, (leg, hover, wait) in enumerate(zip(legs, hovers, held)):
        low = min(leg.altitude_from_m, leg.altitude_to_m) - shape.home_altitude_m
        high = max(leg.altitude_from_m, leg.altitude_to_m) - shape.home_altitude_m
        floor, ceiling = max(low - shape.vertical_m / 2, 0.0), high + shape.vertical_m / 2
        track = leg.track if leg.horizontal_m > 0 else leg.track[:1]
        xy = projection.to_xy(track)
        kind = getattr(leg.kind, "value", leg.kind)
        entry, exit_ = (t0 + float(fp.entry[k][0]), t0 + float(fp.entry[k][1])), \
            (t0 + float(fp.exit[k][0]), t0 + float(fp.exit[k][1]))
        radius = shape.horizontal_m / 2
        volumes.append(Volume(first + k, kind, xy, radius, floor, ceiling, entry[0], exit_[1]))
        if hover:
            volumes.append(Volume(first + k, "hover", xy[-1:], radius, floor, ceiling, exit_[0],
                                  t0 + float(fp.entry[k + 1][1])))
        reported = (exit_[0] + wait, exit_[1] + wait)
        windows.append(LegWindow(first + k, kind, entry, reported, start.timestamp() + float(times[k][1].modal) + wait,
                                 seqs[k]))
    return volumes, windows


def _cut(number, level: float) -> tuple[float, float, float]:
    """The α-cut of a fuzzy number at ``level`` and its modal value: (low, modal, high)."""
    low, core_low, core_high, high = number.corners
    spread = 1.0 - level
    return core_low - spread * (core_low - low), (core_low + core_high) / 2, core_high + spread * (high - core_high)


def _leg_items(legs, mission: Mission) -> list[int | None]:
    """Per leg, the seq of the mission item at its end: for the first (the takeoff) the waypoint straight
    above the origin that follows the takeoff item (the flight times run the takeoff leg to it,
    :mod:`planner.flight.flown` and :mod:`planner.flight.flown_px4`: ``NAV_TAKEOFF`` completes a few
    centimetres short and that waypoint's short climb follows), or the takeoff item itself when the
    mission has none; the landing for a last ``landing`` leg; else the first waypoint after the previous
    leg's item lying at the leg's head, in altitude too (the mission's altitudes are the network's, as
    :func:`missions.build.route_to_mission` writes them, in either frame)."""
    items = [i for i in mission.items if i.command in (Command.NAV_TAKEOFF, Command.NAV_WAYPOINT, Command.NAV_LAND)]
    projection = LocalProjection(mission.home.lat, mission.home.lon)

    def at_head(item: MissionItem, leg) -> bool:
        head = projection.to_xy([leg.track[-1]])[0]
        x, y = projection.to_xy([(item.x / 1e7, item.y / 1e7)])[0]
        # the altitude too: a connector's foot and head lie one above the other
        return math.hypot(x - head[0], y - head[1]) <= ITEM_MATCH_M and abs(item.z - leg.altitude_to_m) <= ITEM_MATCH_M

    seqs: list[int | None] = []
    after = -1
    for k, leg in enumerate(legs):
        kind = getattr(leg.kind, "value", leg.kind)
        wanted = {"takeoff": (Command.NAV_TAKEOFF,), "landing": (Command.NAV_LAND,)}.get(kind, (Command.NAV_WAYPOINT,))
        found = None
        for n, item in enumerate(items):
            if item.seq <= after or item.command not in wanted:
                continue
            if kind == "takeoff":
                above = items[n + 1] if n + 1 < len(items) else None
                found = above.seq if above is not None and above.command == Command.NAV_WAYPOINT \
                    and at_head(above, leg) else item.seq
                break
            if kind == "landing" or at_head(item, leg):
                found = item.seq
                break
        seqs.append(found)
        after = found if found is not None else after
    return seqs
