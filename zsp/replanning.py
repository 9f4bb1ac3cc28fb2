"""``zsp fly``'s re-planning: when a watched drone falls out of conformance, the plan is re-planned and the
new departures reach the drones that have not left yet.

A :class:`Replanning` is told every transition of every watch (:func:`zsp.flying.watch_flights`). On a move
into NONCONFORMING it re-plans the fleet (:func:`planner.deconflict.replan.replan`: the drone reserved as
it will now fly under the scenario's response, the flights that would meet it moved, every other one
kept) with what the watches have seen of each flight (the legs each left, in UTC) and the current time
on the ground's UTC clock. Then, per flavour and per outcome:

* **re-timed** (not yet left): its new mission, built as the upload built the first (its route, the new
  departure, the new hovers), is posted to :class:`gateway.retime.Departures`; its job, still waiting
  for the old departure, uploads and verifies it (an ArduPilot's ``NAV_DELAY`` items then hold the new
  time) and starts it then (PX4 and generic: ``MISSION_START`` at the new time). Its watch, made when it
  starts, checks it against the new placement (the ``placements`` this class updates);
* **stays on the ground** (no departure left in its window): posted as a cancellation, its mission cleared;
* a flight already committed but still **on the ground** (its watch has seen no takeoff: landed state and
  altitude, :attr:`gateway.watch.Watch.on_ground`; or not watched yet) is **stopped there**: posted as a
  cancellation, its start stopped (disarmed if it may be armed) or, once its start is over, disarmed by
  its watch (:meth:`gateway.watch.Watch.stop`), its mission cleared; it reserves nothing. When the
  vehicle turns out to have left the ground after all (the disarm refused or unanswered: it lifted off
  between the re-plan and the disarm), its watch gives it the response instead and the fleet is
  re-planned at once with it as the flight that fell out: reserved as the response flies, the flights
  it would meet moved, what cannot be moved reported (docs/deconfliction.md);
* a flight already committed and in the air that would meet it is **given new hovers** at the hover
  nodes still ahead of it where its vehicle can take them: an ArduPilot's or a PX4's watch writes them into
  the mission it flies and reads them back (:meth:`gateway.watch.Watch.rehover`, :mod:`gateway.rehover`: the
  holds of the waypoints not yet current; an ArduPilot's by a partial write, a PX4's by the whole mission
  again with no item current, refused while it takes off or holds), then judges it against its new placement
  (:func:`missions.plan4d.replanned_flight`, as the late flight's prediction); when that fails (too late, a
  refusal, a lost link) its watch carries out the response instead and the fleet is re-planned at once
  with it as the flight that fell out (its reservation the response's prediction, the flights it would
  meet moved). A committed flight on a generic vehicle, or one whose new hovers
  cannot be placed, is **given the response** (hold, return, land: commanded by its watch,
  :meth:`gateway.watch.Watch.respond`, and confirmed from its mode and position, as for a drone that falls
  out), reserved as the response flies. With ``alert`` it flies on and the line names the pair still
  meeting. The drone that fell out gets its own watch's response, as before;
* the drone that fell out, with the response ``alert``, is watched from then on against what the re-plan
  predicts it flies (:func:`missions.plan4d.replanned_flight`, :meth:`gateway.watch.Watch.follow`), so at
  the pace it has flown it conforms again and is not re-planned at every leg.

A flight is committed from :data:`COMMIT_S` before its departure: what an ArduPilot needs to have its
mission uploaded, verified and started again (:class:`gateway.start.StartTiming`'s arm lead, its clock
measured again, the transfers) on a loaded link.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import partial
from datetime import datetime, timedelta, timezone

from gateway.rehover import Outcome as RehoverOutcome
from gateway.response import Policy
from gateway.retime import Departures
from gateway.watch import FleetWatch
from missions.conformance import State, Transition
from missions.plan4d import replanned_flight
from planner.deconflict.planner import Placement
from planner.deconflict.replan import Action, Replan, Replanned, replan

__all__ = ["Replanning", "COMMIT_S", "replan_line"]

#: s before its departure after which a flight keeps it: its vehicle could not be told a new one in time.
COMMIT_S = 15.0


class Replanning:
    """The fleet's re-planning during ``zsp fly`` (module docstring).

    ``placements`` (drone id -> placement, every drone of the plan in its order) is updated in place for
    the re-timed flights; ``build(drone, placement, departure)`` is a drone's mission for a placement
    leaving at ``departure`` (UTC), as the upload builds it; ``utc()`` the ground's UTC clock (s);
    ``log`` gets one line per re-plan.
    """

    def __init__(self, placements: dict, airspace, settings, layers, start: datetime, fleet: FleetWatch,
                 departures: Departures, policy: Policy, build: Callable, utc: Callable[[], float], *,
                 commit_s: float = COMMIT_S, log: Callable[[str], None] | None = None) -> None:
        self.placements, self.airspace, self.settings, self.layers = placements, airspace, settings, layers
        self.start, self.fleet, self.departures, self.policy = start, fleet, departures, policy
        self.build, self.utc, self.commit_s, self.log = build, utc, commit_s, log
        self.replans: list[Replan] = []
        self._fixed: dict = {}

    def __call__(self, drone: str, move: Transition) -> None:
        """A watch's transition (``on_transition``): re-plan on a move into NONCONFORMING."""
        if move.new is State.NONCONFORMING:
            self.replan(drone, max(move.t, self.utc()))

    def _reached(self) -> dict[str, dict[int, float]]:
        """Per watched drone, when it left each of its legs, in plan seconds."""
        t0 = self.start.timestamp()
        return {drone: {leg.leg: leg.reached_s - t0 for leg in watch.conformance.leg_timings()
                        if leg.reached_s is not None}
                for drone, watch in self.fleet.watches.items()}

    def _on_ground(self) -> set[str]:
        """The drones that have not left the ground: not watched yet, or their watch has seen no takeoff."""
        return {drone for drone in self.placements
                if (watch := self.fleet.watches.get(drone)) is None or watch.on_ground}

    def replan(self, drone: str, utc: float) -> Replan:
        """Re-plan the fleet after ``drone`` fell out at ``utc`` (UTC s) and tell the vehicles (module docstring)."""
        rehoverable = {d for d, watch in self.fleet.watches.items() if watch.can_rehover}
        out = replan(list(self.placements.values()), self.airspace, self.settings, self.layers, late=drone,
                     now_s=utc - self.start.timestamp(), reached=self._reached(), policy=self.policy.value,
                     commit_s=self.commit_s, hovers_in_air=rehoverable, fixed=self._fixed, on_ground=self._on_ground())
        for flight in out.changed:
            if flight.action is Action.HELD:
                self._hover(flight, drone)
            elif flight.action is Action.RETIMED:
                self.placements[flight.id] = placement = flight.placement
                departure = self.start + timedelta(seconds=placement.departure_s)
                self.departures.move(flight.id, departure, self.build(flight.id, placement, departure))
            elif flight.action is Action.RESPONSE and flight.future.footprint is None:
                self.departures.cancel(flight.id, f"no departure clear of {drone} in its window after the re-plan")
            elif flight.action is Action.STOPPED:
                self.departures.cancel(flight.id, f"re-plan after {drone}: it would meet it")
                if (watch := self.fleet.watches.get(flight.id)) is not None:
                    watch.stop(f"re-plan after {drone}: it would meet it", on_left=partial(self.replan, flight.id))
            elif flight.action is Action.RESPONSE and (watch := self.fleet.watches.get(flight.id)) is not None:
                watch.respond(f"re-plan after {drone}: it would meet it")
            if flight.action in (Action.PREDICTED, Action.RESPONSE, Action.STOPPED):
                self._fixed[flight.id] = flight.future
        self._follow(out[drone], utc)
        self.replans.append(out)
        if self.log is not None:
            self.log(replan_line(out, self.start))
        return out


    def _hover(self, flight: Replanned, late: str) -> None:
        """A committed flight's new hovers, to its watch (module docstring); its placement is the new one
        unless the write fails (:meth:`_not_hovered`)."""
        watch, old = self.fleet.watches[flight.id], self.placements[flight.id]
        self.placements[flight.id] = new = flight.placement
        hovers = new.hovers or (0.0,) * len(new.chosen.legs)

        def ended(drone: str, outcome: RehoverOutcome) -> None:
            if not outcome.ok:
                self._not_hovered(drone, old, outcome)

        watch.rehover(hovers, replanned_flight(watch.plan, self.start, flight.future, 0),
                      f"re-plan after {late}: new hovers clear of it", on_end=ended)

    def _not_hovered(self, drone: str, old: Placement, outcome: RehoverOutcome) -> None:
        """The new hovers were not written: the flight keeps its placement and, its watch carrying out the
        response, the fleet is re-planned at once with it as the flight that fell out (reserved as the
        response flies from now on, the flights that would meet it moved), as for a stop on the ground
        that finds the drone has left it."""
        self.placements[drone] = old
        if self.log is not None:
            self.log(f"{drone}: its new hovers were not written ({outcome.message}); given the response "
                     f"({self.policy.value}) instead")
        self.replan(drone, self.utc())

    def _follow(self, late: Replanned, utc: float) -> None:
        """The late drone's watch judges it from now on against what the re-plan predicts it flies on its
        route (``alert``: its remaining legs at its pace); a response's prediction (a hold, a landing, the
        way back) is the response's, which its watch carries out."""
        watch = self.fleet.watches.get(late.id)
        future = late.future
        if watch is None or late.response != Policy.ALERT.value or future.legs is None:
            return
        first = len(watch.plan.legs) - len(future.legs)
        when = datetime.fromtimestamp(utc, timezone.utc)
        watch.follow(replanned_flight(watch.plan, self.start, future, first),
                     f"re-planned at {when:%H:%M:%S.%f}"[:-5] + f" UTC: legs {first} on as it now flies them")


def replan_line(out: Replan, start: datetime) -> str:
    """One line for a re-plan: ``re-plan after a: a reserved as it now flies (alert); b re-timed to
    17:02:11.4 UTC (...); 3 kept``, and the pairs still meeting."""
    parts = []
    for flight in out.changed:
        if flight.action is Action.RETIMED:
            when = start + timedelta(seconds=flight.placement.departure_s)
            parts.append(f"{flight.id} re-timed to {when:%H:%M:%S.%f}"[:-5] + f" UTC ({flight.placement.delay_s:.1f} s "
                         "after its requested departure)")
        elif flight.action is Action.PREDICTED:
            parts.append(f"{flight.id} reserved as it now flies ({flight.response})")
        elif flight.action is Action.HELD:
            hovers = ", ".join(f"{h:g} s after leg {k}" for k, h in enumerate(flight.placement.hovers) if h)
            parts.append(f"{flight.id} given hovers ({hovers or 'none'})")
        else:
            parts.append(f"{flight.id} {flight.action.value}" + (f" ({flight.response})" if flight.response else ""))
    unresolved = sorted({tuple(sorted((f.id, o))) for f in out.flights for o in f.conflicts_with})
    tail = "; still meeting: " + ", ".join(f"{a}-{b}" for a, b in unresolved) if unresolved else ""
    kept = len(out.flights) - len(out.changed)
    return f"re-plan after {out.late}: " + "; ".join(parts) + f"; {kept} kept" + tail
