"""Re-planning after a flight falls out of conformance: its remaining reservations replaced by what it will
now fly, the later flights it would meet re-timed, every other flight kept as it was.

:func:`replan` takes the placed plan, the flight that fell out (``late``), the time ``now_s`` (seconds of the
plan) and when each started flight left its legs (the monitor's ``MISSION_ITEM_REACHED``), and:

1. **predicts** what the late flight will fly (:func:`predict`): with the policy ``alert`` its remaining
   legs, entered when it left the last one, each leg's fuzzy duration scaled by the pace it has flown at
   so far and its remaining hovers as planned, shifted later when even so it would have left its current
   leg before ``now_s``; with ``hold`` it stays on its current leg, with ``land`` it descends there (the
   levels below it too), with ``return`` it flies its legs back and lands at its origin;
2. finds the flights whose reservations *from now on* (rows ending, with the clearance time, after
   ``now_s``) conflict with it under the table's own rule (:mod:`planner.deconflict.reservations`), and
   takes them earliest departure first. One that departs after ``now_s + commit_s`` is **re-timed** on its
   own route (departure and hovers: :func:`planner.deconflict.planner.place_flight`, from ``now_s +
   commit_s`` to its latest departure) or, when nothing fits, **stays on the ground**; one committed but
   still on the ground (``on_ground``: its vehicle arming, or armed and waiting for its takeoff) is
   **stopped** there and holds nothing; one committed and airborne gets **new hovers** at the hover
   nodes of the legs it has not begun and will not begin before ``now_s + commit_s`` (an autopilot reads a
   waypoint's hold when it starts for it: ArduCopter's ``ModeAuto::do_nav_wp``), its departure fixed, failing that the **response**: the policy's own prediction for it (which may in turn
   displace others: they are taken again); with ``alert``, or when committed flights cannot be told
   anything (``command_committed``), it flies on as planned and the pair is reported unresolved;
3. every other flight keeps its placement, the very object.

The result holds, for every flight, what it reserves from now on; the guarantee is in
docs/deconfliction.md, "Re-planning".
"""

from __future__ import annotations

import dataclasses
import enum
import math
from collections.abc import Collection, Mapping, Sequence
from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np

from planner.airspace.legs import LegKind
from planner.deconflict.airspace import Airspace
from planner.deconflict.planner import DeconflictSettings, FlightRequest, Placement, hover_points, hovering_for, \
    place_flight
from planner.deconflict.reservations import ReservationTable
from planner.deconflict.search import place
from planner.deconflict.trajectory import KIND_NEAR, KIND_STREET, KIND_ZONE, Footprint, alpha_cut, footprint, fuzzy_times
from planner.errors import RoutingError
from planner.fuzzy import Fuzzy, Trapezoidal

__all__ = ["RESPONSES", "Action", "Future", "Replanned", "Replan", "predict", "replan"]

#: The policies a re-plan predicts (``gateway.response.Policy`` values).
RESPONSES = ("alert", "hold", "return", "land")


class Action(enum.Enum):
    KEPT = "kept what it reserved"
    PREDICTED = "fell out: reserved as it will now fly"
    RETIMED = "re-timed"
    HELD = "given hovers"
    RESPONSE = "given the response"
    STOPPED = "stopped on the ground"
    UNRESOLVED = "flies on in conflict"


@dataclass(frozen=True, eq=False)
class Future:
    """What one flight reserves from now on: ``footprint`` departing ``departure_s`` (None: nothing), and when
    it is made of legs, those legs with their fuzzy durations and hovers (None: a hold or a landing in place)."""

    footprint: Footprint | None
    departure_s: float
    legs: tuple | None = None
    durations: tuple | None = None
    hovers: tuple = ()

    def times(self) -> list[tuple[Fuzzy, Fuzzy]]:
        """The fuzzy entry and exit time of each of its legs (plan seconds)."""
        return fuzzy_times(self.durations, self.departure_s, self.hovers or None)


@dataclass(frozen=True, eq=False)
class Replanned:
    """One flight after a re-plan: what happened to it, its placement (re-timed: the new departure and
    hovers; else the old one, the same object), what it reserves from now on, the response it was given,
    and the flights whose reservations from now on it still meets (an alert-only response's, or a
    response's that met one given its own)."""

    id: str
    action: Action
    placement: Placement
    future: Future
    response: str | None = None
    conflicts_with: tuple[str, ...] = ()


@dataclass(frozen=True)
class Replan:
    """Every placed flight after a re-plan at ``now_s``, in the order of the placements."""

    now_s: float
    late: str
    flights: tuple[Replanned, ...]

    def __getitem__(self, flight_id: str) -> Replanned:
        return next(f for f in self.flights if f.id == flight_id)

    @property
    def changed(self) -> list[Replanned]:
        return [f for f in self.flights if f.action is not Action.KEPT]

    @property
    def clear(self) -> bool:
        """Whether no two flights' reservations from now on conflict."""
        return not any(f.conflicts_with for f in self.flights)


def _scaled(duration: Fuzzy, pace: float, extra_s: float = 0.0) -> Fuzzy:
    """``duration`` times ``pace``, its core's and support's upper ends ``extra_s`` later."""
    d = duration * pace
    if not extra_s:
        return d
    a1, a2, a3, a4 = d.corners
    return Trapezoidal.from_corners(a1, a2, a3 + extra_s, a4 + extra_s)


def _progress(p: Placement, reached: Mapping[int, float] | None, now_s: float) -> tuple[int, float, float]:
    """``(leg flown, when it was entered, pace)``: the leg after the last one ``reached`` says was left (a
    flight not watched, None: by the plan's modal times), when that one was left (the departure for the
    first leg), and the flown time over the plan's modal time to there (1 before any leg was left; a leg
    followed by a hover is reported left once the hover is over, so its modal time counts the hover)."""
    times = p.times()
    if reached is None:
        k = next((j for j, (_, exit_) in enumerate(times) if exit_.modal > now_s), len(times))
        return k, (p.departure_s if k == 0 else float(times[k - 1][1].modal)), 1.0
    if not reached:
        return 0, p.departure_s, 1.0
    k = max(reached) + 1
    left = float(reached[k - 1])
    planned = float(times[k - 1][1].modal) + (p.hovers[k - 1] if p.hovers else 0.0) - p.departure_s
    return k, left, (left - p.departure_s) / planned if planned > 0 else 1.0


def _rows(rows: list[tuple], clearance_s: float) -> Footprint:
    """A footprint of explicit rows ``(piece, kind, direction, vertical, lo, hi)`` (a street's entry and exit
    intervals both ``(lo, hi)``: no follower gets past it)."""
    f = np.array([r[4:] for r in rows], dtype=float).reshape(-1, 2)
    i = np.array([r[:4] for r in rows], dtype=np.int64).reshape(-1, 4)
    return Footprint(piece=i[:, 0], kind=i[:, 1].astype(np.int8), direction=i[:, 2].astype(np.int8),
                     vertical=i[:, 3].astype(bool), lo=f[:, 0], hi=f[:, 1], in_lo=f[:, 0], in_hi=f[:, 1],
                     out_lo=f[:, 0], out_hi=f[:, 1], clearance_s=clearance_s, entry=np.zeros((0, 2)),
                     exit=np.zeros((0, 2)), segment=np.zeros(len(rows), dtype=np.int64))


def _in_place(leg, airspace: Airspace, layers: Sequence, until: float, h: float,
              ground_m: float | None = None) -> Footprint:
    """A drone that stays on ``leg`` from the footprint's departure for ``until`` seconds (a hold), or that
    descends there to ``ground_m`` within them: the leg's pieces (its nearby ones whole), and for a descent
    those of every level at or below it on the same ground."""
    entered = 0.0
    down = ground_m is not None
    vertical, *_, tail_zone, head_zone = airspace.leg_pieces(leg)
    if vertical:
        column = SimpleNamespace(tail=leg.tail, head=leg.tail, altitude_from_m=leg.ceiling_m,
                                 altitude_to_m=min(ground_m, leg.floor_m) if down else leg.floor_m, horizontal_m=0.0)
        return _rows([(p, kind, d, 1, entered, until) for p, kind, d, *_ in airspace.vertical_rows(column)], h)
    below = [layer for layer in layers if layer.altitude_m < leg.ceiling_m + airspace.separation.held_vertical_m] \
        if down else []
    arcs = [SimpleNamespace(tail=(layer.name, leg.tail[1]), head=(layer.name, leg.head[1]), altitude_from_m=layer.altitude_m,
                            altitude_to_m=layer.altitude_m, horizontal_m=leg.horizontal_m) for layer in below] or [leg]
    streets = [airspace.street(arc) for arc in arcs]
    zones = {tail_zone, head_zone} | {airspace.zone((layer.name, end[1])) for layer in below
                                      for end in (leg.tail, leg.head)}
    near = dict.fromkeys((p, d) for arc in arcs for p, d, *_ in airspace.near_rows(arc))
    rows = [(s, KIND_STREET, d, int(down), entered, until) for s, d in dict.fromkeys(streets)]
    rows += [(z, KIND_ZONE, -1, int(down), entered - h, until) for z in sorted(zones)]
    rows += [(p, KIND_NEAR, d, int(down), entered, until) for p, d in near]
    return _rows(rows, h)


def _back(legs: Sequence, durations: Sequence[Fuzzy], k: int) -> tuple[list, list[Fuzzy]]:
    """The way a ``return`` flies from leg ``k``: its legs back to the origin (leg ``k`` from its head, taking
    anything from no time to its whole duration: the drone is somewhere on it) and the landing there, with
    the forward legs' durations; the landing takes the route's own descent over the origin's height."""
    back, times = [], []
    for leg, duration in zip(reversed(legs[1:k + 1]), reversed(durations[1:k + 1])):
        back.append(dataclasses.replace(leg, tail=leg.head, head=leg.tail, track=tuple(reversed(leg.track)),
                                        altitude_from_m=leg.altitude_to_m, altitude_to_m=leg.altitude_from_m))
        times.append(duration if times else Trapezoidal.from_corners(0.0, 0.0, *duration.corners[2:]))
    takeoff, landing = legs[0], legs[-1]
    back.append(dataclasses.replace(takeoff, kind=LegKind.LANDING, altitude_from_m=takeoff.altitude_to_m,
                                    altitude_to_m=takeoff.altitude_from_m))
    ratio = takeoff.vertical_m / landing.vertical_m if landing.vertical_m > 0 else 1.0
    times.append(durations[-1] * ratio)
    return back, times


def predict(p: Placement, reached: Mapping[int, float] | None, now_s: float, policy: str, airspace: Airspace,
            layers: Sequence, level: float) -> Future:
    """What placed flight ``p`` will fly from ``now_s`` on, under ``policy`` (module docstring, step 1)."""
    if policy not in RESPONSES:
        raise RoutingError(f"response {policy!r}: expected one of {', '.join(RESPONSES)}")
    legs, durations = p.chosen.legs, p.chosen.durations
    hovers = p.hovers or (0.0,) * len(legs)
    k, entered, pace = _progress(p, reached, now_s)
    if k >= len(legs):
        return Future(None, now_s)
    # the hover after the leg left: the item is reported when it is reached or when its hold is over
    waited = hovers[k - 1] if k > 0 else 0.0
    times = [_scaled(d, pace) for d in durations[k:]]
    times[0] = _scaled(durations[k], pace, waited)
    entered += max(0.0, now_s - (entered + times[0].modal))          # it has not left its leg by now
    h = p.footprint.clearance_s
    if policy == "hold":
        return Future(_in_place(legs[k], airspace, layers, math.inf, h), entered)
    if policy == "land":
        ground = legs[-1].altitude_to_m
        ratio = (legs[k].ceiling_m - ground) / legs[-1].vertical_m if legs[-1].vertical_m > 0 else 1.0
        until = now_s + alpha_cut(durations[-1] * (ratio * pace), level)[1]
        return Future(_in_place(legs[k], airspace, layers, until - entered, h, ground), entered)
    if policy == "return" and legs[k].kind is not LegKind.LANDING:
        back, back_times = _back(legs, [d * pace for d in durations], k)
        fp = footprint(back, back_times, airspace, level)
        return Future(fp, now_s, tuple(back), tuple(back_times))
    rest = tuple(hovers[k:]) if any(hovers[k:]) else ()
    return Future(footprint(legs[k:], times, airspace, level, hovers=rest or None), entered, tuple(legs[k:]),
                  tuple(times), rest)


def _ahead(future: Future, now_s: float) -> Footprint | None:
    """The rows of ``future`` that can still take part in a conflict after ``now_s`` (None: none)."""
    fp = future.footprint
    if fp is None:
        return None
    keep = fp.hi + future.departure_s + fp.clearance_s > now_s
    return fp.rows(keep) if keep.any() else None


def _table(futures: Mapping[int, Future], now_s: float, without: int) -> ReservationTable:
    table = ReservationTable()
    for number, future in futures.items():
        rows = _ahead(future, now_s) if number != without else None
        if rows is not None:
            table.add(rows, future.departure_s, number)
    return table


def _conflicting(table: ReservationTable, future: Future, now_s: float, own: int = -1) -> list[int]:
    """The flights of ``table`` (but ``own``) whose reservations ``future`` meets after ``now_s``."""
    rows = _ahead(future, now_s)
    if rows is None:
        return []
    t0 = future.departure_s
    forbidden = table.forbidden(rows, margin_s=0.0, t_min=t0, t_max=t0)
    met = forbidden.flight[forbidden.covering(t0)]
    return sorted(set(met[met != own].tolist()))


def _planned(p: Placement) -> Future:
    return Future(p.footprint, p.departure_s, p.chosen.legs, p.chosen.durations, p.hovers)


def _rehover(p: Placement, table: ReservationTable, airspace: Airspace, settings: DeconflictSettings,
             reached: Mapping[int, float] | None, now_s: float, commit_s: float) -> Placement | None:
    """A committed flight's new hovers at the hover nodes ending the legs after the one it flies that it enters
    after ``now_s + commit_s`` (module docstring, step 2), its departure and the hovers before them as planned
    (None: none clear)."""
    candidate, level = p.chosen, settings.conflict_possibility
    legs, times = candidate.legs, p.times()
    k, _, _ = _progress(p, reached, now_s)
    points = [j for j in hover_points(legs, settings.hover_nodes) if j > k and times[j][0].lower > now_s + commit_s]
    if not points:
        return None
    hovers = list(p.hovers or (0.0,) * len(legs))
    fixed = [0.0 if j >= points[0] else w for j, w in enumerate(hovers)]
    hovering = hovering_for(p.request.battery, candidate, points, settings)
    if hovering is None:
        return None
    battery = p.request.battery
    if battery is not None and candidate.energy_wh is not None and any(fixed):
        spent = battery.hover_energy_wh(legs, fixed)
        hovering = dataclasses.replace(hovering, budget_wh=max(hovering.budget_wh - spent.upper, 0.0))
    fp = footprint(legs, candidate.durations, airspace, level, hovers=fixed if any(fixed) else None, hover_after=points)
    ahead = _ahead(Future(fp, p.departure_s), now_s)
    if ahead is None:
        return None
    slot = place(ahead, table, p.departure_s, p.departure_s, hovering)
    if slot is None:
        return None
    for j, wait in zip(points, slot.hovers):
        fixed[j] = wait
    new = tuple(fixed) if any(fixed) else ()
    return dataclasses.replace(p, hovers=new, footprint=footprint(legs, candidate.durations, airspace, level,
                                                                  hovers=new or None))


def _retime(p: Placement, number: int, table: ReservationTable, airspace: Airspace, settings: DeconflictSettings,
            requests: Sequence[FlightRequest], earliest_s: float) -> Placement | None:
    """A flight on the ground re-placed on its own route from ``earliest_s`` (None: not before its latest)."""
    request = p.request
    if earliest_s > request.latest_s:
        return None
    own = dataclasses.replace(request, candidates=(p.chosen,), earliest_s=max(request.earliest_s, earliest_s))
    found = place_flight(own, number, table, airspace, settings, "sipp", requests, None)
    if found.error is not None:
        return None
    return dataclasses.replace(found, request=request, candidate=p.candidate)


def replan(placements: Sequence[Placement], airspace: Airspace, settings: DeconflictSettings, layers: Sequence, *,
           late: str, now_s: float, reached: Mapping[str, Mapping[int, float]], policy: str,
           commit_s: float, command_committed: bool = True, hovers_in_air: bool | Collection[str] = True,
           fixed: Mapping[str, Future] | None = None, on_ground: Collection[str] = ()) -> Replan:
    """Re-plan ``placements`` after flight ``late`` fell out of conformance at ``now_s`` (module docstring),
    in the ``airspace`` they were placed in (its piece numbers are the footprints').

    ``reached`` is per watched flight when it left each of its legs (plan seconds; a flight without an
    entry is taken to fly its plan's modal times); ``fixed`` what earlier re-plans reserved for flights
    they predicted or gave a response (kept as they are, unless it is ``late`` again); ``policy`` is the scenario's response
    (:data:`RESPONSES`); ``commit_s`` how long before its departure a flight can still be given a new one
    (the time to tell its vehicle); ``command_committed`` whether committed flights can be told new hovers
    or the response (else one that would meet a re-planned flight flies on, reported unresolved), and
    ``hovers_in_air`` whether new hovers (else a committed one that would meet it is given the response): all
    of them, or only the flights it names (the others get the response; e.g. those whose autopilot can have
    the holds ahead rewritten in flight, :mod:`gateway.rehover`);
    ``on_ground`` the flights whose vehicles have not left the ground (a committed one among them that would
    meet it is stopped there, whatever the policy: it reserves nothing from now on).
    """
    level = settings.conflict_possibility
    hovering = (lambda flight: hovers_in_air) if isinstance(hovers_in_air, bool) else hovers_in_air.__contains__
    requests = [p.request for p in placements]
    number = {p.request.id: i for i, p in enumerate(placements)}
    if late not in number or placements[number[late]].error is not None:
        raise RoutingError(f"flight {late!r} is not a placed flight of the plan")
    fixed = fixed or {}
    futures = {i: fixed.get(p.request.id) or _planned(p) for i, p in enumerate(placements) if p.error is None}
    outcome: dict[int, Replanned] = {i: Replanned(p.request.id, Action.KEPT, p, futures[i])
                                     for i, p in enumerate(placements) if p.error is None}
    x = number[late]
    futures[x] = predict(placements[x], reached.get(late), now_s, policy, airspace, layers, level)
    outcome[x] = Replanned(late, Action.PREDICTED, placements[x], futures[x], policy)
    given = {x} | {number[i] for i in fixed}       # flights whose future no re-plan changes any more
    pending = [i for i in _conflicting(_table(futures, now_s, x), futures[x], now_s) if i not in given]
    while pending:
        pending.sort(key=lambda i: placements[i].departure_s)
        y = pending.pop(0)
        table = _table(futures, now_s, y)
        if not _conflicting(table, futures[y], now_s):
            continue
        p = outcome[y].placement
        committed = p.departure_s <= now_s + commit_s
        if committed and command_committed and p.request.id in on_ground:
            given.add(y)
            futures[y] = Future(None, now_s)
            outcome[y] = Replanned(p.request.id, Action.STOPPED, p, futures[y])
            continue
        if not committed:
            new, action = _retime(p, y, table, airspace, settings, requests, now_s + commit_s), Action.RETIMED
        elif command_committed and hovering(p.request.id):
            new, action = _rehover(p, table, airspace, settings, reached.get(p.request.id), now_s, commit_s), \
                Action.HELD
        else:
            new = None
        if new is not None:
            futures[y] = _planned(new)
            outcome[y] = Replanned(p.request.id, action, new, futures[y])
            continue
        given.add(y)
        if committed and (policy == "alert" or not command_committed):
            outcome[y] = Replanned(p.request.id, Action.UNRESOLVED, p, futures[y], policy if command_committed else None)
            continue
        futures[y] = predict(p, reached.get(p.request.id), now_s, policy, airspace, layers, level) \
            if committed else Future(None, now_s)
        outcome[y] = Replanned(p.request.id, Action.RESPONSE, p, futures[y], policy if committed else "stay")
        met = _conflicting(_table(futures, now_s, y), futures[y], now_s)
        pending += [i for i in met if i not in given and i not in pending]
    everything = _table(futures, now_s, -1)
    for i, flight in outcome.items():               # what still meets what, whatever the cause
        met = _conflicting(everything, futures[i], now_s, i)
        if met:
            outcome[i] = dataclasses.replace(flight, conflicts_with=tuple(placements[j].request.id for j in met))
    return Replan(now_s, late, tuple(outcome[i] for i in sorted(outcome)))
