"""Prioritized strategic deconfliction: flights placed one by one, each clear of all placed before it.

Flights are taken by priority (lower number first: emergency before medical before delivery), then by
requested departure (first come, first served, as ASTM F3548-21 accepts operational intents), then
in input order. Each flight tries its candidate routes (the fuzzy planner's non-dominated routes,
the same trip on other layers) with :func:`~planner.deconflict.search.place` and takes the one that
arrives first (modal time); it reserves that footprint. A flight with a battery
(:class:`~planner.deconflict.energy.Battery`) takes only a route, and hovers, whose energy it can
fly (:mod:`planner.deconflict.energy`). A flight that fits on no candidate within its departure
window is refused with the flights that block it (and what its battery rules out); the others are
still placed.

A candidate with sync points (:mod:`planner.deconflict.resync`) always stops and holds at each until a
crisp time the search chooses (its wait any length past the earliest the proof allows), and its times
after it start narrow again.

``strategy="ground-delay"`` is the simplest strategic deconfliction, the baseline: the first candidate
only, no hovering, the flight waits on the ground until its route is free.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Hashable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from planner.deconflict.airspace import Airspace, Separation, is_vertical
from planner.deconflict.energy import Battery
from planner.deconflict.options import STRATEGIES
from planner.deconflict.proximity import GroundPlan
from planner.deconflict.reservations import CONFLICT_KINDS, ReservationTable
from planner.deconflict.resync import Resync, resync_rows
from planner.deconflict.search import Hovering, Slot, blockers, place
from planner.deconflict.trajectory import Footprint, footprint, fuzzy_times, leg_cuts
from planner.errors import RoutingError
from planner.fuzzy import Fuzzy

__all__ = ["Candidate", "FlightRequest", "DeconflictSettings", "Placement", "Deconfliction", "deconflict",
           "count_conflicts", "place_flight", "hover_points", "hovering_for", "STRATEGIES"]



@dataclass(frozen=True, slots=True)
class Candidate:
    """One way to fly a flight: the 3-D legs, each leg's fuzzy duration (s), the route's fuzzy
    energy (Wh, takeoff to touchdown; ``None``: not known, not checked) and the legs after which the
    drone stops and holds until a crisp time (:mod:`planner.deconflict.resync`; the durations are
    those of a stop there)."""

    legs: tuple
    durations: tuple[Fuzzy, ...]
    label: str = ""
    route: object = None
    energy_wh: Fuzzy | None = None
    syncs: tuple[int, ...] = ()

    @property
    def modal_s(self) -> float:
        return float(sum(d.modal for d in self.durations))

    @property
    def length_m(self) -> float:
        return float(sum(leg.horizontal_m + abs(leg.altitude_to_m - leg.altitude_from_m) for leg in self.legs))


@dataclass(frozen=True, slots=True)
class FlightRequest:
    """A flight to place: its candidates (best first), its departure window in seconds, the name of
    the aircraft type whose leg times the candidates carry (the whole-graph search flies that type),
    for a flight without candidates why it has none (its refusal says so), and the battery its
    energy is checked against (``None``: not checked)."""

    id: str
    candidates: tuple[Candidate, ...]
    earliest_s: float
    latest_s: float
    priority: int = 0
    aircraft: str | None = None
    reason: str | None = None
    battery: Battery | None = None


@dataclass(frozen=True, slots=True)
class DeconflictSettings:
    """The scenario's deconfliction parameters.

    ``conflict_possibility`` is α: reservations are the α-cuts of the fuzzy times, so a conflict of
    the plan has possibility at most α (docs/deconfliction.md). Hovering is allowed only at the ground
    ids in ``hover_nodes`` (on any layer), for at most ``max_hover_s`` each time, in whole multiples
    of ``hover_step_s`` (0: any length): 1 s, what every flavour's mission holds exactly (an
    ArduPilot waypoint holds whole seconds: docs/deconfliction.md, "Hovers in the missions").
    ``resync`` says where the candidates hold until a crisp time (their ``syncs``, chosen with it by
    :func:`planner.deconflict.requests.flight_requests`) and how: ``None``, never.
    """

    separation: Separation = field(default_factory=Separation)
    conflict_possibility: float = 0.1
    hover_nodes: frozenset = frozenset()
    max_hover_s: float = 120.0
    hover_step_s: float = 1.0
    resync: Resync | None = None

    def __post_init__(self) -> None:
        alpha = self.conflict_possibility
        if isinstance(alpha, bool) or not isinstance(alpha, (int, float)) or not 0 <= alpha <= 1:
            raise RoutingError(f"conflict_possibility must be in [0, 1], got {alpha!r}")
        for name in ("max_hover_s", "hover_step_s"):
            value = getattr(self, name)
            if isinstance(value, bool) or not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise RoutingError(f"{name} must be a number >= 0, got {value!r}")


@dataclass(frozen=True, slots=True)
class Placement:
    """The outcome for one flight: where it flies and when, or why it cannot; for a flight that
    leaves after its earliest departure or hovers, ``waited_for`` names the flights (and conflict
    kinds) whose reservations kept it from flying its chosen route earlier, most first."""

    request: FlightRequest
    error: str | None = None
    candidate: int | None = None
    departure_s: float | None = None
    hovers: tuple[float, ...] = ()        # per leg: seconds hovered after it
    footprint: Footprint | None = None
    waited_for: tuple[tuple[str, str], ...] = ()
    syncs: tuple[tuple[int, float, float], ...] = ()   # (leg, hold until, latest departure) of each sync

    @property
    def chosen(self) -> Candidate | None:
        return None if self.candidate is None else self.request.candidates[self.candidate]

    @property
    def delay_s(self) -> float | None:
        return None if self.departure_s is None else self.departure_s - self.request.earliest_s

    @property
    def arrival_modal_s(self) -> float | None:
        if self.chosen is None:
            return None
        return self.times()[-1][1].modal if self.syncs else self.departure_s + sum(self.hovers) + self.chosen.modal_s

    def times(self) -> list[tuple[Fuzzy, Fuzzy]]:
        """The fuzzy entry and exit time of every leg of the chosen route."""
        return fuzzy_times(self.chosen.durations, self.departure_s, self.hovers, self.syncs)

    def holds_s(self) -> tuple[float, ...]:
        """Per leg the longest time the drone may hover after it: its planned hover, or at a sync the
        time it holds until less its earliest arrival (the support's)."""
        holds = list(self.hovers or (0.0,) * len(self.chosen.legs))
        times = self.times() if self.syncs else ()
        for k, until, _ in self.syncs:
            holds[k] = until - times[k][1].lower
        return tuple(holds)

    @property
    def hover_energy_wh(self) -> Fuzzy | None:
        """The fuzzy energy of the hovers and sync holds (Wh, each at its longest), ``None`` without a
        battery to hover on."""
        battery = self.request.battery
        return None if self.chosen is None or battery is None else battery.hover_energy_wh(self.chosen.legs,
                                                                                          self.holds_s())

    @property
    def energy_wh(self) -> Fuzzy | None:
        """The flight's fuzzy energy (Wh): its route's and its hovers', ``None`` where either is unknown."""
        hovering = self.hover_energy_wh
        return None if hovering is None or self.chosen.energy_wh is None else self.chosen.energy_wh + hovering


@dataclass(frozen=True)
class Deconfliction:
    """Every flight's placement, in request order, the settings that made them, and the airspace's zone
    windows (:attr:`~planner.deconflict.airspace.Airspace.zone_windows_m`: where its vertical legs held
    each level, which the exported volumes are cut at)."""

    placements: tuple[Placement, ...]
    settings: DeconflictSettings
    strategy: str
    zone_windows_m: tuple[tuple[float, float], ...]

    @property
    def placed(self) -> list[Placement]:
        return [p for p in self.placements if p.error is None]

    def summary(self, airspace: Airspace) -> dict:
        """Conflicts before (every flight on its first route at its requested time) and after, delays,
        refusals. The largest and mean delay and the route efficiency are None when nothing is placed."""
        placed = self.placed
        before = count_conflicts(
            [(footprint(p.request.candidates[0].legs, p.request.candidates[0].durations, airspace,
                        self.settings.conflict_possibility), p.request.earliest_s)
             for p in self.placements if p.request.candidates])
        after = count_conflicts([(p.footprint, p.departure_s) for p in placed])
        delays = np.array([p.delay_s for p in placed]) if placed else np.zeros(0)
        efficiency = [p.chosen.length_m / min(c.length_m for c in p.request.candidates) for p in placed]
        return {
            "flights": len(self.placements), "placed": len(placed),
            "refused": {p.request.id: p.error for p in self.placements if p.error is not None},
            "conflicts_before": before, "conflicts_after": after,
            "delay_total_s": float(delays.sum()), "delay_max_s": float(delays.max()) if placed else None,
            "delay_mean_s": float(delays.mean()) if placed else None,
            "route_efficiency_mean": float(np.mean(efficiency)) if placed else None,
            "conflict_possibility": self.settings.conflict_possibility, "strategy": self.strategy,
        }


def count_conflicts(footprints: Sequence[tuple[Footprint, float]]) -> dict[str, int]:
    """Conflicting pairs of occupancies among flights ``(footprint, departure)``, by kind (the planner's own count)."""
    table = ReservationTable()
    counts = dict.fromkeys(CONFLICT_KINDS, 0)
    for index, (fp, t0) in enumerate(footprints):
        forbidden = table.forbidden(fp, margin_s=0.0, t_min=t0, t_max=t0)     # the intervals covering t0
        for kind in forbidden.kind.tolist():
            counts[CONFLICT_KINDS[kind]] += 1
        table.add(fp, t0, index)
    counts["total"] = sum(counts.values())
    return counts


def hover_points(legs: Sequence, hover_nodes: frozenset[Hashable]) -> list[int]:
    """Legs after which the drone may hover: a horizontal leg ending at a hover node before the last leg."""
    return [k for k, leg in enumerate(legs[:-1]) if leg.head[1] in hover_nodes and not is_vertical(leg)]


def deconflict(requests: Sequence[FlightRequest], layers: Sequence, settings: DeconflictSettings = DeconflictSettings(),
               *, strategy: str = "sipp", airspace: Airspace | None = None, graph=None,
               graph_below: int | None = None,
               progress: Callable[[int, int], None] | None = None) -> Deconfliction:
    """Place every flight of ``requests`` (see the module docstring) over a network with ``layers``.

    ``graph`` (a :class:`~planner.deconflict.graph_sipp.GraphSIPP`, or a mapping from aircraft name to
    one, for each request's ``aircraft``) searches the whole layered graph for a flight none of whose
    candidates fits, before it is refused; with ``graph_below`` only for the requests more urgent than
    that priority rank (the search costs up to its budget for every flight it cannot place, so a
    service may keep it for the classes that need it most). ``progress(placed, total)`` is called
    after each flight. Without an ``airspace``, the nearby pairs are those of the candidates' legs; a
    whole-graph search needs the network's (:meth:`Airspace.of_network`), since it may fly any arc.
    """
    if strategy not in STRATEGIES:
        raise RoutingError(f"unknown strategy {strategy!r}; strategies are {list(STRATEGIES)}")
    airspace = airspace or Airspace(layers, settings.separation,
                                    GroundPlan.of_legs(leg for r in requests for c in r.candidates for leg in c.legs))
    order = sorted(range(len(requests)), key=lambda i: (requests[i].priority, requests[i].earliest_s, i))
    table = ReservationTable()
    placements: list[Placement | None] = [None] * len(requests)
    for index in order:
        request = requests[index]
        search = graph.get(request.aircraft) if isinstance(graph, Mapping) else graph
        if strategy != "sipp" or (graph_below is not None and request.priority >= graph_below):
            search = None
        placements[index] = place_flight(request, index, table, airspace, settings, strategy, requests, search)
        if progress is not None:
            progress(len(requests) - placements.count(None), len(requests))
    return Deconfliction(tuple(placements), settings, strategy, airspace.zone_windows_m)


def place_flight(request, index, table, airspace, settings, strategy, requests, graph) -> Placement:
    """Place one flight (number ``index`` of ``requests``) against ``table`` and reserve it there: its best
    candidate and hovers, else the whole-graph search ``graph`` (None: not tried), else its refusal."""
    alpha = settings.conflict_possibility
    if not request.candidates:
        return Placement(request, request.reason or "no route to fly")
    if not request.earliest_s <= request.latest_s:
        return Placement(request, f"latest departure {request.latest_s:g} s is before the earliest "
                                  f"{request.earliest_s:g} s")
    candidates = request.candidates[:1] if strategy == "ground-delay" else request.candidates
    hover_nodes = frozenset() if strategy == "ground-delay" else settings.hover_nodes
    best: tuple[float, int, Slot, list[int], Footprint] | None = None
    first, beyond = None, []
    resync = settings.resync or Resync()
    for number, candidate in enumerate(candidates):
        points = sorted({*hover_points(candidate.legs, hover_nodes), *candidate.syncs})
        hovering = hovering_for(request.battery, candidate, points, settings)
        if hovering is None:
            beyond.append(candidate)
            continue
        fp = footprint(candidate.legs, candidate.durations, airspace, alpha, hover_after=points,
                       syncs=dict.fromkeys(candidate.syncs), resync=resync)
        first = first or (fp, hovering, len(points))
        slot = place(fp, table, request.earliest_s, request.latest_s, hovering)
        if slot is None:
            continue
        arrival = _arrival(slot, fp, candidate)
        if best is None or arrival < best[0]:
            best = (arrival, number, slot, points, fp)
    if best is None and graph is not None:
        first_legs = request.candidates[0].legs
        found = graph.place(table, first_legs[0].tail, first_legs[-1].head, request.earliest_s, request.latest_s,
                            battery=request.battery)
        if found is not None:
            t0, candidate, fp = found
            request = dataclasses.replace(request, candidates=request.candidates + (candidate,))
            waited = _waited_for(request, table, fp, t0, (), requests)
            table.add(fp, t0, index)
            return Placement(request, None, len(request.candidates) - 1, t0, (), fp, waited)
    if best is None:
        return Placement(request, _refusal(request, table, first, requests, beyond))
    _, number, slot, points, fp = best
    candidate = request.candidates[number]
    hovers, syncs = _holds(slot, fp, len(candidate.legs))
    hovers_t = tuple(hovers) if any(hovers) else ()
    if points:                                   # the footprint with the hovers chosen, in one segment
        fp = footprint(candidate.legs, candidate.durations, airspace, alpha, hovers=hovers_t or None,
                       syncs=syncs, resync=resync)
    unhovered = footprint(candidate.legs, candidate.durations, airspace, alpha) if hovers_t or syncs else fp
    waited = _waited_for(request, table, unhovered, slot.departure_s, hovers_t or tuple(syncs), requests)
    table.add(fp, slot.departure_s, index)
    synced = tuple((k, slot.departure_s + offset, slot.departure_s + offset + resync.tolerance_s)
                   for k, offset in sorted(syncs.items()))
    return Placement(request, None, number, slot.departure_s, hovers_t, fp, waited, synced)


def _holds(slot: Slot, fp: Footprint, legs: int) -> tuple[list[float], dict[int, float]]:
    """A slot's plain hovers per leg and its syncs' hold-until offsets from the departure, by leg: a
    sync holds until its earliest offset plus every wait up to and including its own."""
    hovers, syncs, waited = [0.0] * legs, {}, 0.0
    for (leg, _, _, _, sync), wait in zip(fp.hover_points, slot.hovers):
        waited += wait
        if sync is None:
            hovers[leg] = wait
        else:
            syncs[leg] = sync + waited
    return hovers, syncs


def _arrival(slot: Slot, fp: Footprint, candidate: Candidate) -> float:
    """The modal arrival of ``candidate`` flown from ``slot``: after its last sync, that sync's time
    plus the modal durations and hovers after it."""
    hovers, syncs = _holds(slot, fp, len(candidate.legs))
    if not syncs:
        return slot.departure_s + sum(slot.hovers) + candidate.modal_s
    last = max(syncs)
    return (slot.departure_s + syncs[last] + sum(hovers[last + 1:])
            + float(sum(d.modal for d in candidate.durations[last + 1:])))


def hovering_for(battery: Battery | None, candidate: Candidate, points: list[int],
              settings: DeconflictSettings) -> Hovering | None:
    """What ``candidate`` may hover after the legs ``points``, or ``None`` when its battery cannot fly
    the route at all, or not with its syncs' holds (a candidate without an energy is not checked).
    Each sync first spends its longest hold without a wait (its earliest time less the support's
    earliest arrival), at its point's power; its wait beyond is spent as a hover's."""
    plain = Hovering(settings.max_hover_s, settings.hover_step_s)
    if battery is None or candidate.energy_wh is None:
        return plain
    if not battery.within(candidate.energy_wh):
        return None
    budget, rates = battery.hover_limits(candidate.energy_wh, candidate.legs, points)
    if candidate.syncs:
        _, holds = resync_rows(leg_cuts(candidate.durations, 0.0), np.zeros(len(candidate.legs)),
                               dict.fromkeys(candidate.syncs), settings.resync or Resync())
        budget -= sum(holds.get(k, 0.0) * rate for k, rate in zip(points, rates))
        if budget < 0:
            return None
    return dataclasses.replace(plain, wh_per_s=rates, budget_wh=max(budget, 0.0))


def _waited_for(request, table, fp: Footprint, departure_s: float, hovers, requests) -> tuple[tuple[str, str], ...]:
    """The placed flights whose reservations forbid flying ``fp`` (without hovers) at departures from
    the earliest to the one chosen: why the flight leaves late or hovers (nothing when it does neither)."""
    if departure_s <= request.earliest_s and not hovers:
        return ()
    latest = max(departure_s, request.earliest_s + 1e-6)
    named = blockers(table.forbidden(fp, t_min=request.earliest_s, t_max=latest), request.earliest_s, latest)
    return tuple((requests[flight].id, CONFLICT_KINDS[kind]) for flight, kind in named)


def _refusal(request, table, first: tuple[Footprint, Hovering, int] | None, requests,
             beyond: Sequence[Candidate] = ()) -> str:
    """Why a flight fits nowhere: the flights that block the most of its first candidate its battery
    can fly, how little hovering the battery leaves it, and the candidates the battery cannot fly."""
    count = len(request.candidates)
    if first is None:
        least = min(beyond, key=lambda c: c.energy_wh.upper)
        return (f"no candidate route is within its battery: the least demanding, "
                f"{request.battery.shortfall(least.label, least.energy_wh)}")
    fp, hovering, points = first
    forbidden = table.forbidden(fp, t_min=request.earliest_s, t_max=request.latest_s)
    named = blockers(forbidden, request.earliest_s, request.latest_s)
    window = f"[{request.earliest_s:g}, {request.latest_s:g}] s"
    who = ", ".join(f"{requests[flight].id} ({CONFLICT_KINDS[kind]})" for flight, kind in named)
    notes = []
    longest = max((hovering.room_s(i, 0.0) for i in range(points)), default=None)
    if longest is not None and longest < hovering.max_s:
        notes.append(f"its battery leaves {hovering.budget_wh:.2f} Wh for hovering, {longest:.0f} s at most")
    if beyond:
        notes.append(f"{len(beyond)} of its {count} candidate route(s) beyond its battery")
    return (f"no conflict-free departure in {window} on any of its {count} candidate "
            f"route(s); conflicts with {who or 'no placed flight (window too narrow)'}"
            + "".join(f"; {note}" for note in notes))
