"""Conformance of one flight to its 4-D plan, as ASTM F3548-21 defines it: a pure state machine.

A :class:`Conformance` takes a drone's :class:`~missions.plan4d.PlannedFlight` and, in time order,
its telemetry (position, items reached, mission progress, battery, landed state, arming: plain
numbers stamped in UTC seconds) and the clock (:meth:`Conformance.tick`); it returns the state
transitions each causes, each with its cause, and keeps every excursion. It does no I/O and reads
no clock. It lives in ``missions`` because it needs only the exported 4-D plan (volumes, leg windows,
energy) and its F3548 constants, no gateway and no planner search.

States (F3548-21's operational intent states while the flight runs): ``PLANNED`` until its departure
(Accepted), ``CONFORMING`` from then on (Activated), ``NONCONFORMING``, ``CONTINGENT``, and ``ENDED``
once it has landed and disarmed.

Rules. At every moment the flight is *out* when any of these holds, and the first that holds is the
cause of the excursion that begins:

* **no position**: no position for ``stale_s`` (the excursion is dated from the last position: where the
  drone is then is not known to be conforming);
* **late**: a leg's end item not reached by its latest exit (the upper end of the leg's α-cut exit
  window), or **early**: the leg's end reached before its earliest exit, until that time;
* **outside its volumes**: the last position outside every volume of its intent active at its time
  (not once it is down again with every leg done: on the ground it holds no airspace, even if it
  disarms after its last volume has closed).

An excursion longer than ``OiMaxDurationPerExcursionSeconds`` (10 s), or out time beyond what
``OiMinConformancePercent`` (95 %) leaves of the flight's planned duration (5 % of it), makes the flight
NONCONFORMING; it is CONFORMING again when nothing holds. **Battery**: a battery that has drawn more
than the plan's energy allows by now (the upper end of its α-cut, in proportion to the planned time
flown, plus one report's resolution of 1 %) makes it NONCONFORMING at once and for good: a battery does
not come back. NONCONFORMING for longer than ``MaxRecoverableTimeInNonconformingStateSeconds`` (60 s)
makes it CONTINGENT, which it stays until it ends.

A re-plan's prediction replaces the plan it is judged against (:meth:`Conformance.follow`, logged as a
:class:`PlanChange`): the excursion judged against the old one ends, and the conformance share counts
again from the change.

Thresholds are checked when they fall due, not only at the next sample: :meth:`next_deadline` says
when (at the latest each second: the per-second evaluation).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

from uas_standards.astm.f3548.v21.constants import (MaxRecoverableTimeInNonconformingStateSeconds,
                                                    OiMaxDurationPerExcursionSeconds, OiMinConformancePercent)

from missions.plan4d import PlannedFlight

__all__ = ["State", "Transition", "PlanChange", "Excursion", "LegTiming", "Conformance", "STALE_S", "MAX_EXCURSION_S",
           "MAX_NONCONFORMING_S", "MIN_CONFORMANCE"]

#: s without a position after which where the drone is counts as unknown (five samples at 5 Hz).
STALE_S = 1.0
MAX_EXCURSION_S = float(OiMaxDurationPerExcursionSeconds)
MAX_NONCONFORMING_S = float(MaxRecoverableTimeInNonconformingStateSeconds)
MIN_CONFORMANCE = OiMinConformancePercent / 100.0
#: The share of the battery one SYS_STATUS report resolves (its whole percent).
REPORT_RESOLUTION = 0.01


class State(enum.Enum):
    PLANNED = "planned"
    CONFORMING = "conforming"
    NONCONFORMING = "nonconforming"
    CONTINGENT = "contingent"
    ENDED = "ended"


@dataclass(frozen=True)
class Transition:
    """The flight moved from ``old`` to ``new`` at ``t`` (UTC s) because of ``cause``."""

    t: float
    old: State
    new: State
    cause: str


@dataclass(frozen=True)
class PlanChange:
    """From ``t`` (UTC s) the flight is judged against a new plan (a re-plan's prediction), because of ``cause``."""

    t: float
    cause: str


@dataclass
class Excursion:
    """A time out of conformance: from ``start`` (UTC s) to ``end`` (None: still out), and why it began."""

    start: float
    cause: str
    rule: str
    end: float | None = None

    def length_s(self, now: float) -> float:
        return (self.end if self.end is not None else now) - self.start


@dataclass(frozen=True)
class LegTiming:
    """When a leg's end was reached (UTC s, None: not yet), how late against its modal exit, and whether
    inside its α-cut exit window."""

    leg: int
    kind: str
    reached_s: float | None
    lateness_s: float | None
    in_window: bool | None


@dataclass
class _Seen:
    position_t: float | None = None
    outside: str | None = None       # why the last position is out of the volumes, None: inside
    where: tuple[float, float, float] | None = None   # the last position (lat, lon, m above home)
    leg: int = 0                     # the leg flown (the first not yet reached)
    battery_first: int | None = None
    battery_pct: int | None = None
    airborne: bool = False
    down: bool = False               # on the ground again after being airborne
    armed_since_departure: bool = False
    reached: dict[int, float] = field(default_factory=dict)


class Conformance:
    """One flight's conformance (module docstring). Not thread-safe."""

    def __init__(self, plan: PlannedFlight, *, stale_s: float = STALE_S) -> None:
        self.plan, self.stale_s = plan, stale_s
        self.state = State.PLANNED
        self.transitions: list[Transition] = []
        self.excursions: list[Excursion] = []
        self.battery_fault: str | None = None
        self._seen = _Seen()
        self._since = -math.inf              # when the current state began
        self._out_s = 0.0                    # out time of the closed excursions
        self._seconds = {s: 0.0 for s in State}
        self._last_t: float | None = None
        self._watched_from: float | None = None   # the first moment it was evaluated: no position is judged before
        self._budget_s = (1.0 - MIN_CONFORMANCE) * plan.duration_s
        self._spent_s = 0.0                  # out time before the plan now judged against (not in its budget)
        self.plans: list[PlanChange] = []

    @property
    def left_ground(self) -> bool:
        """Whether its landed state has said, since its departure, that it left the ground."""
        return self._seen.airborne

    # --- inputs --------------------------------------------------------------------------------------------

    def position(self, t: float, lat: float, lon: float, alt_m: float) -> list[Transition]:
        seen = self._seen
        seen.position_t, seen.where = t, (lat, lon, alt_m)
        self._place(t)
        return self.tick(t)

    def reached(self, t: float, seq: int) -> list[Transition]:
        """``MISSION_ITEM_REACHED`` ``seq``: every leg ending at or before it is done."""
        self._mark(t, lambda s: s <= seq)
        return self.tick(t)

    def progress(self, t: float, seq: int) -> list[Transition]:
        """``MISSION_CURRENT`` ``seq``: every leg ending before it is done."""
        self._mark(t, lambda s: s < seq)
        return self.tick(t)

    def landed(self, t: float, on_ground: bool) -> list[Transition]:
        """The landed state: once airborne, back on the ground ends the last leg."""
        seen = self._seen
        if not on_ground and self.state is not State.PLANNED:
            seen.airborne, seen.down = True, False
        elif on_ground and seen.airborne:
            seen.down = True
            self._touchdown(t)
        return self.tick(t)

    def armed(self, t: float, armed: bool) -> list[Transition]:
        """The armed flag: disarmed after its departure, having been armed, the flight has ended."""
        seen, out = self._seen, self.tick(t)                  # departed by now?
        if armed and self.state is not State.PLANNED:
            seen.armed_since_departure = True
        if not armed and seen.armed_since_departure and self.state is not State.ENDED:
            if seen.airborne:
                self._touchdown(t)
            out += self._move(t, State.ENDED, "landed and disarmed" if seen.airborne else "disarmed on the ground")
        return out

    def battery(self, t: float, remaining_pct: int | None) -> list[Transition]:
        """The battery's remaining charge (%): against the plan's energy (module docstring)."""
        seen, plan = self._seen, self.plan
        if remaining_pct is None or self.state is State.PLANNED or plan.energy_wh is None or not plan.battery_wh:
            return self.tick(t)
        if seen.battery_first is None:
            seen.battery_first = remaining_pct
        seen.battery_pct = remaining_pct
        used = (seen.battery_first - remaining_pct) / 100.0 * plan.battery_wh
        share = min(max((t - plan.departure_s) / plan.duration_s, 0.0), 1.0) if plan.duration_s > 0 else 1.0
        allowed = plan.energy_wh[1] * share + REPORT_RESOLUTION * plan.battery_wh
        if self.battery_fault is None and used > allowed:
            self.battery_fault = f"battery: drawn {used:.1f} Wh, the plan allows {allowed:.1f} Wh by now"
        return self.tick(t)

    def follow(self, plan: PlannedFlight, t: float, cause: str) -> list[Transition]:
        """Judge the flight against ``plan`` from ``t`` on (a re-plan's prediction of what it now flies, its
        legs numbered as before and those already left as flown). An open excursion, judged against the old
        plan, ends at ``t``; the new plan's conformance share counts from ``t``: out time before it is not
        in its budget, which is what ``OiMinConformancePercent`` leaves of the time it still plans."""
        if plan.drone != self.plan.drone:
            raise ValueError(f"{self.plan.drone}: cannot follow {plan.drone}'s plan")
        t = max(t, self._last_t) if self._last_t is not None else t
        self._account(t)
        excursion = self.excursions[-1] if self.excursions and self.excursions[-1].end is None else None
        if excursion is not None:
            excursion.end = t
            self._out_s += excursion.length_s(t)
        self.plan, self._spent_s = plan, self._out_s
        seen = self._seen
        if seen.where is not None:                        # where it last was, judged against the new volumes
            self._place(seen.position_t)
        self._budget_s = (1.0 - MIN_CONFORMANCE) * max(plan.arrival_s - t, 0.0)
        self.plans.append(PlanChange(t, cause))
        return self.tick(t)

    # --- the clock ------------------------------------------------------------------------------------------

    def tick(self, t: float) -> list[Transition]:
        """Evaluate the rules at ``t`` (call at :meth:`next_deadline`, and after each input)."""
        if self._last_t is not None and t < self._last_t:
            t = self._last_t                                   # late input: judged at the newest time seen
        self._account(t)
        if self._watched_from is None:
            self._watched_from = t
        if self.state is State.ENDED:
            return []
        out: list[Transition] = []
        if self.state is State.PLANNED:
            if t < self.plan.departure_s:
                return []
            out += self._move(self.plan.departure_s, State.CONFORMING, "departed: its intent is active")
            self._place(self.plan.departure_s)       # a position seen before: judged in the volumes open now
        rule, cause, since = self._fault(t)
        excursion = self.excursions[-1] if self.excursions and self.excursions[-1].end is None else None
        if cause is not None and excursion is None:
            closed = self.excursions[-1].end if self.excursions else -math.inf
            excursion = Excursion(max(since, self.plan.departure_s, closed), cause, rule)
            self.excursions.append(excursion)
        elif cause is None and excursion is not None:
            excursion.end = t
            self._out_s += excursion.length_s(t)
            excursion = None
        out += self._judge(t, excursion)
        return out

    def _judge(self, t: float, excursion: Excursion | None) -> list[Transition]:
        if self.state is State.CONTINGENT:
            return []
        if self.battery_fault is not None and self.state is State.CONFORMING:
            return self._move(t, State.NONCONFORMING, self.battery_fault)
        if self.state is State.CONFORMING and excursion is not None:
            if excursion.length_s(t) > MAX_EXCURSION_S:
                return self._move(excursion.start + MAX_EXCURSION_S, State.NONCONFORMING,
                                  f"{excursion.cause} for more than {MAX_EXCURSION_S:g} s")
            spent = self._out_s - self._spent_s
            if spent + excursion.length_s(t) > self._budget_s:
                return self._move(excursion.start + self._budget_s - spent, State.NONCONFORMING,
                                  f"{excursion.cause}: conforming less than "
                                  f"{OiMinConformancePercent} % of its planned {self.plan.duration_s:.0f} s")
        if self.state is State.NONCONFORMING:
            if t - self._since > MAX_NONCONFORMING_S:
                return self._move(self._since + MAX_NONCONFORMING_S, State.CONTINGENT,
                                  f"nonconforming for more than {MAX_NONCONFORMING_S:g} s")
            if excursion is None and self.battery_fault is None:
                replanned = self.plans and self.plans[-1].t >= self._since
                return self._move(t, State.CONFORMING, "back in the volumes and windows of its re-plan" if replanned
                                  else "back in its volumes and windows")
        return []

    def next_deadline(self) -> float | None:
        """When the rules must be evaluated next (None once ended)."""
        if self.state is State.ENDED:
            return None
        now = self._last_t if self._last_t is not None else self.plan.departure_s
        due = [math.floor(now) + 1.0]
        if self.state is State.PLANNED:
            due.append(self.plan.departure_s)
        seen = self._seen
        if seen.position_t is not None:
            due.append(seen.position_t + self.stale_s)
        excursion = self.excursions[-1] if self.excursions and self.excursions[-1].end is None else None
        if excursion is not None and self.state is State.CONFORMING:
            due += [excursion.start + MAX_EXCURSION_S,
                    now + self._budget_s - (self._out_s - self._spent_s) - excursion.length_s(now)]
        if self.state is State.NONCONFORMING:
            due.append(self._since + MAX_NONCONFORMING_S)
        leg = self._current_leg()
        if leg is not None:
            due.append(leg.exit[1])
        due += [w.exit[0] for w in self.plan.legs if seen.reached.get(w.leg, math.inf) < w.exit[0]]   # early ends
        return min(d for d in due if d > now) if any(d > now for d in due) else now

    # --- what it reports ------------------------------------------------------------------------------------

    @property
    def watched_from(self) -> float | None:
        """When it was first evaluated (UTC s; None: not yet): no position is judged missing before."""
        return self._watched_from

    def leg_timings(self) -> list[LegTiming]:
        out = []
        for leg in self.plan.legs:
            reached = self._seen.reached.get(leg.leg)
            out.append(LegTiming(leg.leg, leg.kind, reached, None if reached is None else reached - leg.exit_modal,
                                 None if reached is None else bool(leg.exit[0] <= reached <= leg.exit[1])))
        return out

    def lateness_s(self, t: float) -> float | None:
        """How late the flight is now: the last leg's end reached against its modal exit, or the leg flown's
        modal exit passed; None before its departure."""
        if self.state is State.PLANNED:
            return None
        late = None
        for leg in self.plan.legs:
            reached = self._seen.reached.get(leg.leg)
            if reached is not None:
                late = reached - leg.exit_modal
            elif leg.seq is not None:
                return max(late or 0.0, t - leg.exit_modal) if t > leg.exit_modal else late
        return late

    @property
    def current_leg(self) -> int | None:
        leg = self._current_leg()
        return None if leg is None else leg.leg

    def seconds_in(self, state: State) -> float:
        return self._seconds[state]

    def out_s(self, t: float) -> float:
        excursion = self.excursions[-1] if self.excursions and self.excursions[-1].end is None else None
        return self._out_s + (excursion.length_s(t) if excursion is not None else 0.0)

    # --- helpers --------------------------------------------------------------------------------------------

    def _fault(self, t: float) -> tuple[str | None, str | None, float]:
        """The rule that holds at ``t``, its cause and since when it holds (an excursion's start: the last
        position for no position, the latest exit for late, the leg's end for early, the position for a
        volume); ``(None, None, t)`` when none does."""
        seen = self._seen
        last = seen.position_t if seen.position_t is not None else max(self._watched_from, self.plan.departure_s)
        if t - last > self.stale_s:
            return "no position", f"no position for {t - last:.1f} s", last
        leg = self._current_leg()
        if leg is not None and t > leg.exit[1]:
            return "late", f"late: leg {leg.leg} ({leg.kind}) not left by its latest exit", leg.exit[1]
        for window in self.plan.legs:
            reached = seen.reached.get(window.leg)
            if reached is not None and t < window.exit[0]:
                return "early", f"early: leg {window.leg} ({window.kind}) left before its earliest exit", reached
        if seen.outside is not None and not (seen.down and leg is None):
            return "volume", f"outside its volumes: {seen.outside}", seen.position_t
        return None, None, t

    def _place(self, t: float) -> None:
        """Judge the last position against the plan's volumes open at ``t``."""
        seen = self._seen
        if seen.where is None:
            return
        lat, lon, alt_m = seen.where
        x, y = self.plan.local(lat, lon)
        active = [v for v in self.plan.volumes if v.active(t)]
        if not active:
            seen.outside = "no volume of its intent is open now"
        else:
            off, volume = min(((v.outside_by_m(x, y, alt_m), v) for v in active), key=lambda pair: pair[0])
            seen.outside = None if off == 0 else f"{off:.1f} m outside leg {volume.leg} ({volume.kind})"

    def _current_leg(self):
        """The first timed leg whose end has not been reached (None: every one reached)."""
        for leg in self.plan.legs:
            if leg.leg not in self._seen.reached and leg.seq is not None:
                return leg
        return None

    def _mark(self, t: float, done) -> None:
        if self.state is State.PLANNED:
            return
        for leg in self.plan.legs:
            if leg.leg not in self._seen.reached and leg.seq is not None and done(leg.seq):
                self._seen.reached[leg.leg] = t

    def _touchdown(self, t: float) -> None:
        """On the ground again: the landing leg, if its item is the mission's last timed one, is done
        (ArduCopter never reports NAV_LAND reached: it disarms instead)."""
        last = self.plan.legs[-1]
        if last.kind == "landing" and last.seq is not None:
            self._mark(t, lambda s: s == last.seq)

    def _account(self, t: float) -> None:
        if self._last_t is not None and t > self._last_t:
            self._seconds[self.state] += t - self._last_t
        self._last_t = t if self._last_t is None else max(self._last_t, t)

    def _move(self, t: float, new: State, cause: str) -> list[Transition]:
        """Enter ``new`` at ``t``: a threshold dated back (an excursion that began before its rule could be
        judged) is never dated before the state it ends began."""
        if new is self.state:
            return []
        t = max(t, self._since)
        transition = Transition(t, self.state, new, cause)
        self.transitions.append(transition)
        self.state, self._since = new, t
        if new is State.ENDED:
            excursion = self.excursions[-1] if self.excursions and self.excursions[-1].end is None else None
            if excursion is not None:
                excursion.end = t
                self._out_s += excursion.length_s(t)
        return [transition]
