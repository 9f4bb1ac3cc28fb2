"""Fuzzy flight time and energy of 3-D routes, and whether the battery makes it.

Every leg of a route (:mod:`planner.airspace.legs`) gets a fuzzy duration in seconds and a fuzzy energy in
watt-hours; a route's are their fuzzy sums. The fuzzy numbers *bound the crisp model*: every flight
whose arc lengths, wind speeds and wind directions lie in the α-cuts of theirs lasts and uses
energy within the α-cuts of the result, for every α (tests/test_flight.py samples it).

The crisp model
---------------
* Airway legs are flown at the layer's commanded ground speed ``V`` (:meth:`Aircraft.cruise_speed`,
  what ``DO_CHANGE_SPEED`` sets). A wind of speed ``s`` whose component along the track is
  ``s cos(x)`` needs the airspeed ``sqrt(V^2 - 2 V s cos(x) + s^2)``; where that exceeds the
  aircraft's ``max_speed_m_s`` the aircraft flies at its maximum airspeed and slows over ground to
  ``s cos(x) + sqrt(Vmax^2 - s^2 sin(x)^2)``. Power is the forward-flight power at that airspeed
  (:mod:`planner.flight.power`, Liu et al. 2017); the length flown is the arc's fuzzy cost in metres.
* Connectors and the takeoff and landing columns are flown vertically at the aircraft's climb or
  descent rate (landing: at ``land_speed_m_s`` for the last ``land_alt_low_m``, as ArduCopter's
  LAND does), with the vertical-flight power. Their durations and energies are crisp.
* :class:`Wind` per layer: a fuzzy speed and, optionally, a fuzzy direction it blows from; without
  one the wind may blow from anywhere.

From the model to fuzzy numbers
-------------------------------
At each α of a grid (:data:`LEVELS`) interval arithmetic gives, exactly, the lowest and highest
airspeed and the lowest ground speed over the α-cuts (the required airspeed squared is linear in
``cos(x)`` and convex in ``s``; the saturated ground speed rises with ``cos(x)`` and is concave in
``s``), then the power range (:func:`planner.flight.power.forward_power_range`). Duration and energy are
``length x factor`` with factors monotone in α, so on ``[α_k, α_k+1]`` the lower bound is at least
``factor(α_k) x lower length(α)``, a line; the trapezoid's sides are the tightest lines through the
exact supports that stay outside these pieces. In calm air the factors are constant and the result
is exact: the duration of a leg of cost ``(l, m, u)`` at 10 m/s is ``(l, m, u) / 10``.

Battery
-------
For a crisp usable capacity ``C``, :func:`energy_possibility` is ``Poss(E <= C) = sup over u <= C of
mu_E(u)`` and :func:`energy_necessity` is ``Nec(E <= C) = 1 - Poss(E > C)``, in closed form: the
possibility degree of the papers (:func:`planner.fuzzy.possibility_leq`) against a crisp number.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from planner.flight.aircraft import Aircraft
from planner.errors import FlightModelError
from planner.fuzzy import Fuzzy, Trapezoidal, Triangular
from planner.airspace.legs import Leg, LegKind, route_legs
from planner.flight.power import forward_power_range, vertical_power

__all__ = ["Wind", "CALM", "LEVELS", "LegTime", "FlightEstimate", "leg_flights", "leg_times", "route_flight",
           "energy_possibility", "energy_necessity", "fuzzy_from_corners", "fuzzy_numbers", "unflyable_error",
           "bearing_ranges"]

#: The α levels at which the cuts are computed (0 and 1 included).
LEVELS = np.linspace(0.0, 1.0, 9)
_J_PER_WH = 3600.0


@dataclass(frozen=True, slots=True)
class Wind:
    """The wind on a layer: fuzzy ``speed_m_s`` and the direction it blows from, degrees true.

    ``from_deg`` ``None`` means any direction. A direction's spreads above 180° together cover the
    circle and also mean any direction.
    """

    speed_m_s: Triangular = Triangular(0.0)
    from_deg: Triangular | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.speed_m_s, Triangular) or self.speed_m_s.lower < 0:
            raise FlightModelError(f"wind speed must be a triangular number >= 0, got {self.speed_m_s!r}")
        if self.from_deg is not None and not isinstance(self.from_deg, Triangular):
            raise FlightModelError(f"wind direction must be a triangular number of degrees, got {self.from_deg!r}")


CALM = Wind()


@dataclass(frozen=True, slots=True)
class LegTime:
    """When a leg is flown: fuzzy ``entry`` and ``exit`` times in seconds from departure, and its energy."""

    leg: Leg
    entry: Fuzzy
    exit: Fuzzy
    duration: Fuzzy
    energy_wh: Fuzzy


@dataclass(frozen=True, slots=True)
class FlightEstimate:
    """A route's fuzzy ``duration_s`` and ``energy_wh``, the usable battery ``capacity_wh`` and the
    ``min_necessity`` the route must reach to be flown (``battery_ok``)."""

    duration_s: Fuzzy
    energy_wh: Fuzzy
    capacity_wh: float
    min_necessity: float = 1.0

    @property
    def battery_ok(self) -> bool:
        """Whether ``Nec(E <= C)`` reaches the threshold: the route may be flown."""
        return self.necessity >= self.min_necessity

    @property
    def possibility(self) -> float:
        """``Poss(E <= C)``: how possible it is that the battery suffices."""
        return energy_possibility(self.energy_wh, self.capacity_wh)

    @property
    def necessity(self) -> float:
        """``Nec(E <= C)``: how certain it is that the battery suffices."""
        return energy_necessity(self.energy_wh, self.capacity_wh)


def energy_possibility(energy: Fuzzy, capacity: float) -> float:
    """``Poss(E <= C)``: 1 when the core starts at or below ``C``, 0 at or below the support, else ``mu_E(C)``."""
    a1, a2, _, _ = energy.corners
    if a2 <= capacity:
        return 1.0
    if capacity <= a1:
        return 0.0
    return (capacity - a1) / (a2 - a1)


def energy_necessity(energy: Fuzzy, capacity: float) -> float:
    """``Nec(E <= C) = 1 - sup over u > C of mu_E(u)``: 1 at or above the support's end, 0 below the core's end."""
    _, _, a3, a4 = energy.corners
    if capacity >= a4:
        return 1.0
    if capacity < a3:
        return 0.0
    return (capacity - a3) / (a4 - a3)


def fuzzy_from_corners(a1: float, a2: float, a3: float, a4: float) -> Fuzzy:
    """A triangle when the core is a point (to rounding, 1e-12 relative), else a trapezoid."""
    if a3 - a2 <= 1e-12 * max(1.0, abs(a3)):
        m = (a2 + a3) / 2.0
        return Triangular(m, max(m - a1, 0.0), max(a4 - m, 0.0))
    return Trapezoidal(a2, a3, a2 - a1, a4 - a3)


def fuzzy_numbers(corners: np.ndarray) -> list[Fuzzy]:
    """:func:`fuzzy_from_corners` of every row of ``corners`` ``(n, 4)`` (NaN is read as 0: callers
    replace those rows)."""
    a1, a2, a3, a4 = np.nan_to_num(corners).T
    point = a3 - a2 <= 1e-12 * np.maximum(1.0, np.abs(a3))
    m = np.where(point, (a2 + a3) / 2.0, a2)
    left = np.maximum(m - a1, 0.0).tolist()
    right = np.maximum(a4 - np.where(point, m, a3), 0.0).tolist()
    return [Triangular(lo, a, b) if single else Trapezoidal(lo, hi, a, b)
            for single, lo, hi, a, b in zip(point.tolist(), m.tolist(), a3.tolist(), left, right)]


def leg_flights(legs: Sequence, aircraft: Aircraft, winds: Mapping[str, Wind] | None = None
                ) -> tuple[list[Fuzzy], list[Fuzzy]]:
    """The fuzzy durations (s) and energies (Wh) of ``legs`` (:class:`planner.airspace.legs.Leg`), in order."""
    winds = winds or {}
    arcs = [i for i, leg in enumerate(legs) if leg.cost is not None]
    columns = [i for i, leg in enumerate(legs) if leg.cost is None]
    durations = np.zeros((len(legs), 4))
    energies = np.zeros((len(legs), 4))
    if arcs:
        chosen = [legs[i] for i in arcs]
        corners = np.array([leg.cost.corners for leg in chosen], dtype=float)
        layers = [leg.tail[0] for leg in chosen]
        vertical_arcs = np.array([leg.kind is LegKind.CONNECTOR for leg in chosen])
        durations[arcs], energies[arcs] = _arc_corners(
            corners, layers, bearing_ranges([leg.track for leg in chosen]), vertical_arcs,
            np.array([leg.altitude_to_m - leg.altitude_from_m for leg in chosen]), aircraft, winds)
    if columns:
        chosen = [legs[i] for i in columns]
        t, e = _column(np.array([leg.altitude_to_m - leg.altitude_from_m for leg in chosen]),
                       np.array([leg.kind is LegKind.LANDING for leg in chosen]), aircraft)
        durations[columns] = t[:, None]
        energies[columns] = e[:, None]
    unflyable = np.isnan(durations).any(axis=1)
    if unflyable.any():
        raise unflyable_error(aircraft, legs[int(np.argmax(unflyable))], winds)
    return fuzzy_numbers(durations), fuzzy_numbers(energies)


def unflyable_error(aircraft: Aircraft, leg: Leg, winds: Mapping[str, Wind]) -> FlightModelError:
    """The error for a leg whose wind may reach the aircraft's maximum airspeed."""
    layer = leg.tail[0]
    return FlightModelError(f"aircraft {aircraft.name!r} cannot fly layer {layer!r}: wind up to "
                            f"{winds[layer].speed_m_s.upper:g} m/s is not below its maximum airspeed "
                            f"{aircraft.max_speed_m_s:g} m/s")


def leg_times(network, route, aircraft: Aircraft, *, departure_s: float = 0.0,
              winds: Mapping[str, Wind] | None = None, legs: Sequence | None = None, times=None
              ) -> tuple[LegTime, ...]:
    """The fuzzy entry and exit time of every leg of ``route``, in seconds from departure.

    The legs are :func:`planner.airspace.legs.route_legs` of the route (takeoff column, every arc, landing
    column) unless ``legs`` gives them. Leg ``k`` is entered at ``departure_s`` plus the fuzzy sum of
    the durations of legs ``0..k-1`` and left at its entry plus its own duration, so both bound every
    crisp flight of the model (see the module docstring). Times are triangles, or trapezoids where a
    wind of unknown direction makes the most possible time an interval. With ``times`` (a
    :class:`planner.flight.flown.MissionTimes`) the durations and energies are the autopilot's.
    """
    if legs is None:
        legs = route_legs(network, route)
    durations, energies = leg_flights(legs, aircraft, winds)
    if times is not None:
        shifts = times.shifts(legs)
        durations = [fuzzy_from_corners(*(np.array(d.corners) + shift).tolist()) for d, shift in zip(durations, shifts)]
        energies = [fuzzy_from_corners(*(np.array(e.corners) + extra).tolist())
                    for e, extra in zip(energies, times.energy_shifts(legs, shifts, winds))]
    entry: Fuzzy = Triangular(float(departure_s))
    times = []
    for leg, duration, energy in zip(legs, durations, energies):
        leave = entry + duration
        times.append(LegTime(leg, entry, leave, duration, energy))
        entry = leave
    return tuple(times)


def route_flight(network, route, aircraft: Aircraft, *, winds: Mapping[str, Wind] | None = None,
                 legs: Sequence | None = None, times=None) -> FlightEstimate:
    """The fuzzy duration and energy of flying ``route`` (takeoff to touchdown) with ``aircraft``."""
    flown = leg_times(network, route, aircraft, winds=winds, legs=legs, times=times)
    energy = flown[0].energy_wh
    for time in flown[1:]:
        energy = energy + time.energy_wh
    return FlightEstimate(flown[-1].exit, energy, aircraft.usable_wh)


def bearing_ranges(tracks: Sequence[Sequence[tuple[float, float]]]) -> np.ndarray:
    """``(n, 2)``: per track, ``(low, high)`` degrees covering the initial great-circle bearing of
    every segment, ``high - low < 360`` measured from the first segment's; NaN for a track that
    never moves (a vertical leg)."""
    counts = np.fromiter(map(len, tracks), dtype=np.int64, count=len(tracks))
    result = np.full((len(tracks), 2), np.nan)
    if not counts.size or counts.sum() == 0:
        return result
    points = np.radians(np.array([p for track in tracks for p in track], dtype=float).reshape(-1, 2))
    owner = np.repeat(np.arange(len(tracks)), counts)
    (lat1, lon1), (lat2, lon2) = points[:-1].T, points[1:].T
    moving = (owner[:-1] == owner[1:]) & ((lat1 != lat2) | (lon1 != lon2))
    if not moving.any():
        return result
    lat1, lon1, lat2, lon2, owner = lat1[moving], lon1[moving], lat2[moving], lon2[moving], owner[:-1][moving]
    y = np.sin(lon2 - lon1) * np.cos(lat2)
    x = np.cos(lat1) * np.sin(lat2) - np.sin(lat1) * np.cos(lat2) * np.cos(lon2 - lon1)
    bearing = np.degrees(np.arctan2(y, x)) % 360.0
    starts = np.flatnonzero(np.r_[True, owner[1:] != owner[:-1]])
    first = np.repeat(bearing[starts], np.diff(np.r_[starts, owner.size]))
    offset = (bearing - first + 180.0) % 360.0 - 180.0
    tracks_moving = owner[starts]
    result[tracks_moving, 0] = bearing[starts] + np.minimum.reduceat(offset, starts)
    result[tracks_moving, 1] = bearing[starts] + np.maximum.reduceat(offset, starts)
    return result


def _arc_corners(corners: np.ndarray, layers: Sequence[str], bearings: np.ndarray, vertical: np.ndarray,
                 rise_m: np.ndarray, aircraft: Aircraft, winds: Mapping[str, Wind]):
    """Duration and energy corners ``(n, 4)`` of arcs: airways by the wind model, connectors by the column.

    ``layers`` names each arc's (tail) layer, ``bearings`` is :func:`bearing_ranges` of their tracks.
    """
    durations = np.zeros((len(layers), 4))
    energies = np.zeros((len(layers), 4))
    if vertical.any():
        t, e = _column(rise_m[vertical], np.zeros(int(vertical.sum()), dtype=bool), aircraft)
        durations[vertical], energies[vertical] = t[:, None], e[:, None]
    flat = ~vertical
    if flat.any():
        names = list(dict.fromkeys(layers))
        layer = np.fromiter(map({name: i for i, name in enumerate(names)}.__getitem__, layers), dtype=np.int64,
                            count=len(layers))[flat]
        wind = [winds.get(name, CALM) for name in names]
        speed = np.array([w.speed_m_s.components for w in wind], dtype=float)
        direction = np.array([(np.nan,) * 3 if w.from_deg is None else w.from_deg.components for w in wind])
        cruise = np.array([aircraft.cruise_speed(name) for name in names])
        durations[flat], energies[flat] = _airway_corners(
            corners[flat], cruise[layer], speed[layer], direction[layer], bearings[flat], aircraft)
    return durations, energies


def _column(rise_m: np.ndarray, landing: np.ndarray, aircraft: Aircraft) -> tuple[np.ndarray, np.ndarray]:
    """Crisp duration (s) and energy (Wh) of vertical legs rising ``rise_m`` (negative: descending)."""
    climb = np.maximum(rise_m, 0.0)
    down = np.maximum(-rise_m, 0.0)
    slow = np.where(landing, np.minimum(down, aircraft.land_alt_low_m), 0.0)
    fast = down - slow
    t_climb = climb / aircraft.climb_rate_m_s
    t_fast = fast / aircraft.descent_rate_m_s
    t_slow = slow / aircraft.land_speed_m_s
    w, k = aircraft.weight_n, aircraft.power
    energy = (t_climb * vertical_power(w, aircraft.climb_rate_m_s, k)
              + t_fast * vertical_power(w, -aircraft.descent_rate_m_s, k)
              + t_slow * vertical_power(w, -aircraft.land_speed_m_s, k))
    return t_climb + t_fast + t_slow, energy / _J_PER_WH


def _airway_corners(length: np.ndarray, speed: np.ndarray, wind: np.ndarray, wind_from: np.ndarray,
                    bearings: np.ndarray, aircraft: Aircraft) -> tuple[np.ndarray, np.ndarray]:
    """Duration and energy corners of level legs: ``length`` corners ``(n, 4)``, commanded ``speed`` ``(n,)``.

    ``wind`` holds ``(l, m, u)`` of the wind speed, ``wind_from`` of its direction (NaN: any),
    ``bearings`` the track's bearing range.
    """
    alpha = LEVELS[None, :]
    rest = 1.0 - alpha
    l_lo = length[:, :1] + alpha * (length[:, 1:2] - length[:, :1])
    l_hi = length[:, 3:4] - alpha * (length[:, 3:4] - length[:, 2:3])
    s_lo = wind[:, 1:2] - rest * (wind[:, 1:2] - wind[:, :1])
    s_hi = wind[:, 1:2] + rest * (wind[:, 2:3] - wind[:, 1:2])
    vmax = aircraft.max_speed_m_s
    s_hi = np.where(s_hi[:, :1] < vmax, s_hi, np.nan)          # too strong to fly against: NaN corners
    c_lo, c_hi = _tail_range(wind_from, bearings, alpha)
    v = speed[:, None]

    def required2(s, c):
        return s * s - 2.0 * v * s * c + v * v

    a2_hi = np.maximum.reduce([required2(s, c) for s in (s_lo, s_hi) for c in (c_lo, c_hi)])
    a2_lo = np.minimum(required2(np.clip(v * c_lo, s_lo, s_hi), c_lo), required2(np.clip(v * c_hi, s_lo, s_hi), c_hi))
    air_lo = np.minimum(np.sqrt(np.maximum(a2_lo, 0.0)), vmax)
    air_hi = np.minimum(np.sqrt(a2_hi), vmax)

    def saturated(s):
        return s * c_lo + np.sqrt(vmax * vmax - s * s * (1.0 - c_lo * c_lo))

    ground_lo = np.minimum(v, np.minimum(saturated(s_lo), saturated(s_hi)))
    p_lo, p_hi = forward_power_range(aircraft.weight_n, air_lo, air_hi, aircraft.power)
    durations = _fold(np.broadcast_to(1.0 / v, l_lo.shape), l_lo, 1.0 / ground_lo, l_hi)
    energies = _fold(p_lo / v / _J_PER_WH, l_lo, p_hi / ground_lo / _J_PER_WH, l_hi)
    return durations, energies


def _tail_range(wind_from: np.ndarray, bearings: np.ndarray, alpha: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The range of ``cos(x)``, ``x`` the angle between where the wind blows to and the track, per α."""
    shape = (wind_from.shape[0], alpha.shape[1])
    c_lo, c_hi = np.full(shape, -1.0), np.ones(shape)
    known = ~np.isnan(wind_from[:, 1]) & ~np.isnan(bearings[:, 0])
    if not known.any():
        return c_lo, c_hi
    rest = 1.0 - alpha
    d = wind_from[known]
    to_lo = d[:, 1:2] - rest * (d[:, 1:2] - d[:, :1]) + 180.0
    to_hi = d[:, 1:2] + rest * (d[:, 2:3] - d[:, 1:2]) + 180.0
    x0 = np.radians(to_lo - bearings[known, 1:2])
    x1 = np.radians(to_hi - bearings[known, 0:1])
    two_pi = 2.0 * np.pi
    has_zero = np.floor(x1 / two_pi) >= np.ceil(x0 / two_pi)
    has_pi = np.floor((x1 - np.pi) / two_pi) >= np.ceil((x0 - np.pi) / two_pi)
    ends_lo = np.minimum(np.cos(x0), np.cos(x1))
    ends_hi = np.maximum(np.cos(x0), np.cos(x1))
    c_lo[known] = np.where(has_pi, -1.0, ends_lo)
    c_hi[known] = np.where(has_zero, 1.0, ends_hi)
    return c_lo, c_hi


def _fold(f_lo: np.ndarray, l_lo: np.ndarray, f_hi: np.ndarray, l_hi: np.ndarray) -> np.ndarray:
    """Trapezoid corners ``(n, 4)`` enclosing the cuts ``[f_lo l_lo, f_hi l_hi]`` at every α.

    ``f_lo`` is non-decreasing and ``f_hi`` non-increasing along :data:`LEVELS`; ``l_lo`` and ``l_hi``
    are linear in α. On ``[α_k, α_k+1]`` the lower bound is at least the line ``f_lo[k] l_lo(α)``, so a
    side below it at both ends of every such interval is below it everywhere: the points
    ``(α_k+1, f_lo[k] l_lo(α_k+1))`` and ``(0, f_lo[0] l_lo(0))``. The side joins the first and the
    last point, lowered until it clears them all (the upper side likewise, raised); with constant
    factors (calm air) every point is on it and the result is exact.
    """
    x = np.concatenate([[0.0], LEVELS[1:]])[None, :]

    def side(y: np.ndarray, lowest: bool) -> tuple[np.ndarray, np.ndarray]:
        slope = y[:, -1] - y[:, 0]
        offsets = y - slope[:, None] * x
        start = offsets.min(axis=1) if lowest else offsets.max(axis=1)
        return start, start + slope

    a1, a2 = side(np.concatenate([f_lo[:, :1] * l_lo[:, :1], f_lo[:, :-1] * l_lo[:, 1:]], axis=1), True)
    a4, a3 = side(np.concatenate([f_hi[:, :1] * l_hi[:, :1], f_hi[:, :-1] * l_hi[:, 1:]], axis=1), False)
    a2 = np.minimum(a2, a3)                                   # rounding never turns a corner around
    return np.stack([np.minimum(a1, a2), a2, a3, np.maximum(a4, a3)], axis=1)
