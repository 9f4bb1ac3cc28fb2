"""Sans-IO watch over flying vehicles: telemetry, conformance and the planned response, per vehicle and per fleet.

A :class:`Watch` is the machine (:class:`gateway.protocol.Machine`) a drone's job runs beside its start
(:mod:`gateway.beside`, from before it arms) and on until the flight ends: it asks the vehicle for its telemetry (:class:`gateway.telemetry.Telemetry`), feeds each
sample and the clock to the flight's conformance (:class:`missions.conformance.Conformance`, on UTC:
the driver's clock plus ``utc_offset_s``), and when the flight first becomes nonconforming carries out
the scenario's policy (:class:`gateway.response.Response`); a re-plan may hand it the plan it is judged
against from then on (:meth:`Watch.follow`), new hovers for an ArduPilot or PX4 flight (:meth:`Watch.rehover`:
written into the mission the vehicle holds and read back, :class:`gateway.rehover.Rehover`, then followed;
failing that, the response), or stop a flight that has not left the ground (:meth:`Watch.stop`: disarmed
there, or given the policy's response when the firmware says it has left). Given the mission's syncs, it
releases a vehicle that reached one late (:class:`gateway.release.Release`: an ArduCopter would wait there
for the same time the next day). It ends when the flight has ended (landed and disarmed, or stopped on the
ground) or at ``until`` (driver clock).

A :class:`FleetWatch` holds every drone's watch and, once a second of the driver's clock and at once
when a drone's watch ends, hands its subscribers :meth:`FleetWatch.snapshot`: plain data a web page or
a table can show (the time in UTC; per vehicle its position, conformance state, lateness, battery,
current leg and flight mode by name; a new trail point each second), the last one showing every drone
that has ended as ended.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Callable, Sequence

from pymavlink import mavutil

from gateway.errors import GatewayInputError
from gateway.messages import Address, Message
from gateway.protocol import GCS_ADDRESS, Outcome, Result
from gateway.rehover import Outcome as RehoverOutcome, Rehover, RehoverResult, held_items, px4_items
from gateway.release import Release, Released, Sync
from gateway.response import Outcome as ResponseOutcome, Policy, Response, ResponseResult
from gateway.telemetry import DEFAULT_RATE_HZ, Battery, Landed, Mode, Position, Progress, Reached, Telemetry
from missions.conformance import Conformance, State, Transition
from missions.items import Flavour, Mission
from missions.plan4d import PlannedFlight

__all__ = ["Watch", "FleetWatch", "mode_name", "GROUND_M"]

#: m above home: a vehicle whose last position is higher has left the ground, whatever its landed state says.
GROUND_M = 1.0
#: The autopilots whose flying mission can take new holds (:mod:`gateway.rehover`).
_REHOVERED = frozenset({Flavour.ARDUPILOT, Flavour.PX4})


class Watch:
    """One vehicle's watch (module docstring). ``mission`` is the mission the vehicle holds (its items' seqs
    those the plan's legs name): without it, or on another autopilot than ArduPilot or PX4, no new hovers can be
    given (:attr:`can_rehover`)."""

    def __init__(self, plan: PlannedFlight, vehicle: Address, flavour: Flavour, policy: Policy, *,
                 utc_offset_s: float, rate_hz: float = DEFAULT_RATE_HZ, until: float | None = None,
                 own: Address = GCS_ADDRESS, reply_s: float = 0.5, fleet: FleetWatch | None = None,
                 on_transition: Callable[[str, Transition], None] | None = None, syncs: Sequence[Sync] = (),
                 on_release: Callable[[str, Released], None] | None = None, mission: Mission | None = None) -> None:
        self.plan, self.vehicle, self.flavour, self.policy = plan, Address(*vehicle), flavour, policy
        self.mission = mission
        self.offset, self.until, self.own, self.reply_s = utc_offset_s, until, own, reply_s
        self.telemetry = Telemetry(self.vehicle, rate_hz=rate_hz, own=own, reply_s=reply_s)
        self.conformance = Conformance(plan)
        self.response: Response | None = None
        self.outcome: Outcome | None = None
        self.position: Position | None = None
        self.battery: Battery | None = None
        self.mode: Mode | None = None
        self.landed: Landed | None = None
        self._fleet, self._on_transition = fleet, on_transition
        self._followed: tuple[PlannedFlight, str] | None = None
        self._told: str | None = None           # a response asked for from outside, not yet started
        told = None if on_release is None else (lambda released: on_release(self.drone, released))
        self.release = Release(self.vehicle, syncs, utc_offset_s=utc_offset_s, own=own, reply_s=reply_s,
                               on_release=told) if syncs else None
        self._stop: str | None = None           # a stop on the ground asked for, carried out once alone
        self._on_left: Callable[[float], None] | None = None   # told when the stop finds it has left the ground
        self._alone = False                     # its start is over: the vehicle is this watch's
        self.response_cause: str | None = None
        self.current_seq: int | None = None     # the item the vehicle last reported current (MISSION_CURRENT)
        self._hovers: tuple | None = None       # new hovers posted, not yet begun: (holds, plan, cause, on_end)
        self._rehover: tuple[Rehover, PlannedFlight, str, Callable | None] | None = None
        self.rehovers: list[RehoverOutcome] = []
        if fleet is not None:
            fleet.add(self)

    @property
    def drone(self) -> str:
        return self.plan.drone

    @property
    def done(self) -> bool:
        return self.outcome is not None

    @property
    def phase(self) -> str:
        return "flying: watched"

    def cancel(self) -> None:
        """Its flight never left (its start failed, or a move replaced it): it leaves the fleet."""
        if self._fleet is not None:
            self._fleet.remove(self)

    def start(self, now: float) -> list[Message]:
        return self.telemetry.start(now) + self._after(self.conformance.tick(now + self.offset), now)

    def follow(self, plan: PlannedFlight, cause: str) -> None:
        """Judge the flight against ``plan`` from the next turn or message on, whichever comes first
        (:meth:`missions.conformance.Conformance.follow`): a re-plan's prediction, posted from anywhere in the
        driver's thread (a transition callback). The messages read with the one that made the flight fall
        out, or while the re-plan was computed, are judged against it, not against the plan it replaces."""
        self._followed = (plan, cause)

    def respond(self, cause: str) -> None:
        """Carry out the policy's response from the next turn on, though the flight may conform: a re-plan
        found it would meet another that fell out (posted from anywhere in the driver's thread)."""
        if self.response is None:
            self._told = cause

    def stop(self, cause: str, on_left: Callable[[float], None] | None = None) -> None:
        """Stop the flight on the ground (a re-plan found it would meet one that fell out) once its start is
        over (:meth:`alone`; until then the start is stopped, :mod:`gateway.retime`): disarmed when it has not
        left the ground, else given the policy's response, and then ``on_left`` is called with the UTC time
        (the re-plan that judged it on the ground must reserve what it now flies). Posted from anywhere in
        the driver's thread."""
        if self.response is None:
            self._stop, self._on_left = cause, on_left

    def alone(self) -> None:
        """Its start is over: a stop asked for is this watch's to carry out from now on."""
        self._alone = True

    @property
    def on_ground(self) -> bool:
        """Whether the vehicle has not left the ground, by what it has said: no landed state off the ground
        since its departure, the last one on the ground, the last position within :data:`GROUND_M` of home."""
        return not self.conformance.left_ground and (self.landed is None or self.landed.on_ground) \
            and (self.position is None or self.position.alt_m < GROUND_M)

    @property
    def stopped_on_ground(self) -> bool:
        """Whether it was stopped on the ground, its disarm seen."""
        outcome = None if self.response is None else self.response.outcome
        return outcome is not None and outcome.on_ground and outcome.result is ResponseResult.SETTLED

    @property
    def can_rehover(self) -> bool:
        """Whether new hovers can be written into the flight's mission: an ArduPilot's or a PX4's
        (:mod:`gateway.rehover`) whose mission is known, not yet given a response nor new hovers being written."""
        return self.flavour in _REHOVERED and self.mission is not None and self.response is None \
            and self._told is None and self._stop is None and self._hovers is None and self._rehover is None \
            and not self.done

    def rehover(self, hovers, plan: PlannedFlight, cause: str,
                on_end: Callable[[str, RehoverOutcome], None] | None = None) -> None:
        """Give the flight ``hovers`` (seconds after each leg of its plan) from the next turn on: written into the
        mission it holds and read back (:class:`gateway.rehover.Rehover`), then judged against ``plan``; failing
        that (too late, refused, lost), the policy's response is carried out, ``cause`` and why in its cause.
        ``on_end(drone, outcome)`` is told how it went. Posted from anywhere in the driver's thread."""
        if not self.can_rehover:
            raise GatewayInputError(f"{self.drone}: no new hovers can be written into its flight now")
        self._hovers = (tuple(hovers), plan, cause, on_end)

    def next_deadline(self) -> float | None:
        if self.done:
            return None
        if self._followed is not None or self._told is not None or self._hovers is not None \
                or (self._stop is not None and self._alone):
            return -math.inf
        due = [self.telemetry.next_deadline()]
        if self._rehover is not None:
            due.append(self._rehover[0].next_deadline())
        conformance = self.conformance.next_deadline()
        if conformance is not None:
            due.append(conformance - self.offset)
        for part in (self.response, self.release):
            if part is not None and (deadline := part.next_deadline()) is not None:
                due.append(deadline)
        if self.until is not None:
            due.append(self.until)
        return min(d for d in due if d is not None)

    def receive(self, source: Address, msg: Message, now: float) -> list[Message]:
        if self.done:
            return []
        out = self._take_followed(now)
        if self.done:
            return out
        more, sample = self.telemetry.receive(source, msg, now)
        out += more
        if self.response is not None:
            out += self.response.receive(source, msg, now) + self._refused(now)
        if self.release is not None:
            out += self.release.receive(source, msg, now)
        if self._rehover is not None:
            out += self._rehover[0].receive(source, msg, now) + self._rehovered()
        if sample is None:
            return out
        if self.response is not None:
            self.response.sample(sample)
        t, c = now + self.offset, self.conformance
        if isinstance(sample, Position):
            self.position = sample
            moves = c.position(t, sample.lat, sample.lon, sample.alt_m)
        elif isinstance(sample, Reached):
            moves = c.reached(t, sample.seq)
        elif isinstance(sample, Progress):
            self.current_seq = sample.seq
            moves = c.progress(t, sample.seq)
        elif isinstance(sample, Landed):
            self.landed = sample
            moves = c.landed(t, sample.on_ground)
        elif isinstance(sample, Mode):
            self.mode = sample
            moves = c.armed(t, sample.armed)
        else:
            self.battery = sample
            moves = c.battery(t, sample.remaining_pct)
        return out + self._after(moves, now)

    def on_timeout(self, now: float) -> list[Message]:
        if self.done:
            return []
        if self._followed is not None:
            return self._take_followed(now)
        if self._told is not None:
            cause, self._told = self._told, None
            return self._respond(cause, now)
        if self._stop is not None and self._alone:
            cause, self._stop = self._stop, None
            if self.on_ground:
                return self._respond(cause, now, on_ground=True)
            return self._respond(f"{cause}; not stopped on the ground: it has left it", now) + self._left(now)
        if self._hovers is not None:
            return self._write_hovers(now)
        out = self.telemetry.on_timeout(now)
        if self._rehover is not None and (deadline := self._rehover[0].next_deadline()) is not None \
                and now >= deadline:
            out += self._rehover[0].on_timeout(now) + self._rehovered()
        if self.response is not None:
            out += self.response.on_timeout(now, self.telemetry.last_heard) + self._refused(now)
        if self.release is not None:
            out += self.release.on_timeout(now)
        return out + self._after(self.conformance.tick(now + self.offset), now)

    def _take_followed(self, now: float) -> list[Message]:
        """The plan posted by :meth:`follow`, judged against from ``now`` on."""
        if self._followed is None:
            return []
        (self.plan, cause), self._followed = self._followed, None
        return self._after(self.conformance.follow(self.plan, now + self.offset, cause), now)

    def _write_hovers(self, now: float) -> list[Message]:
        """Begin writing the posted hovers (:meth:`rehover`); none changed: the plan is followed at once."""
        (hovers, plan, cause, on_end), self._hovers = self._hovers, None
        try:
            items = held_items(self.mission, [w.seq for w in self.plan.legs], hovers)
        except GatewayInputError as exc:
            self._told = f"{cause}; its new hovers cannot be written: {exc}"
            return []
        if not items:
            self.follow(plan, cause)
            if on_end is not None:
                on_end(self.drone, RehoverOutcome(RehoverResult.WRITTEN))
            return []
        sent = px4_items(self.mission, items) if self.flavour is Flavour.PX4 else items
        rehover = Rehover(sent, self.vehicle, flavour=self.flavour, first=items[0].seq, current=self.current_seq,
                          own=self.own, drone=self.drone)
        self._rehover = (rehover, plan, cause, on_end)
        return rehover.start(now) + self._rehovered()

    def _rehovered(self) -> list[Message]:
        """Once the write has ended: follow the new plan, or carry out the response."""
        rehover, plan, cause, on_end = self._rehover
        if not rehover.done:
            return []
        self._rehover = None
        outcome = rehover.outcome
        self.rehovers.append(outcome)
        if outcome.ok:                          # the stored items, the vehicle's current flag kept as it was
            written = {i.seq: i for i in rehover.items}
            self.mission = dataclasses.replace(self.mission, items=tuple(
                dataclasses.replace(written.get(i.seq, i), current=i.current) for i in self.mission.items))
            self.follow(plan, f"{cause}: new hovers written")
        else:
            self._told = f"{cause}; its new hovers were not written: {outcome.message}"
        if on_end is not None:
            on_end(self.drone, outcome)
        return []

    def _respond(self, cause: str, now: float, *, on_ground: bool = False) -> list[Message]:
        if self.response is not None:
            return []
        self.response, self.response_cause = Response(self.policy, self.vehicle, self.flavour, own=self.own,
                                                      reply_s=self.reply_s, on_ground=on_ground), cause
        return self.response.start(now)

    def _refused(self, now: float) -> list[Message]:
        """A stop on the ground that the vehicle refused (it has left the ground) or never answered: the
        policy's response instead."""
        outcome = self.response.outcome
        if not outcome.on_ground or outcome.result not in (ResponseResult.REFUSED, ResponseResult.NO_ANSWER):
            return []
        cause, self.response = f"{self.response_cause}; not stopped on the ground: {outcome.message}", None
        return self._respond(cause, now) + self._left(now)

    def _left(self, now: float) -> list[Message]:
        """Tell whoever asked for the stop that the flight has left the ground after all (:meth:`stop`)."""
        told, self._on_left = self._on_left, None
        if told is not None:
            told(now + self.offset)
        return []

    def _after(self, moves: list[Transition], now: float) -> list[Message]:
        """Log the transitions, answer the first fall out of conformance, end when the flight has or time is up."""
        out: list[Message] = []
        for move in moves:
            if self._on_transition is not None:
                self._on_transition(self.drone, move)
            if move.new is State.NONCONFORMING and self.response is None:
                out += self._respond(move.cause, now)
        if self.conformance.state is State.ENDED or self.stopped_on_ground \
                or (self.until is not None and now >= self.until):
            self.outcome = Outcome(Result.SUCCESS)
        if self._fleet is not None:
            self._fleet.tick(now)
        return out

    # --- what it shows ---------------------------------------------------------------------------------

    def snapshot(self, now: float) -> dict:
        """This vehicle now, as plain data (module docstring)."""
        t, c, p = now + self.offset, self.conformance, self.position
        lateness = c.lateness_s(t)
        return {
            "drone": self.drone, "system_id": self.vehicle.system, "state": c.state.value,
            "position": None if p is None else {"lat": p.lat, "lon": p.lon, "alt_m": round(p.alt_m, 2),
                                                "ground_speed_m_s": round(p.ground_speed, 2),
                                                "age_s": round(now - p.t, 2)},
            "leg": c.current_leg, "lateness_s": None if lateness is None else round(lateness, 2),
            "battery_pct": None if self.battery is None else self.battery.remaining_pct,
            "mode": None if self.mode is None else self.mode.custom_mode,
            "mode_name": None if self.mode is None else mode_name(self.flavour, self.mode.custom_mode),
            "armed": None if self.mode is None else self.mode.armed,
            "excursion": next((e.cause for e in c.excursions[-1:] if e.end is None), None),
            "response": None if self.response is None else self.response.outcome.result.value,
        }

    def report(self, now: float) -> dict:
        """The flight's conformance for the report (UTC seconds; lengths in seconds)."""
        t, c = now + self.offset, self.conformance
        flown = sum(c.seconds_in(s) for s in (State.CONFORMING, State.NONCONFORMING, State.CONTINGENT))
        response = None if self.response is None else {**_response_json(self.response.outcome, self.offset),
                                                       "cause": self.response_cause}
        return {
            "drone": self.drone, "system_id": self.vehicle.system, "state": c.state.value,
            "watched_from_utc": _rounded(c.watched_from),
            "seconds": {s.value: round(c.seconds_in(s), 3) for s in State if s is not State.ENDED},
            "conforming_share": None if flown == 0 else round(c.seconds_in(State.CONFORMING) / flown, 4),
            "out_s": round(c.out_s(t), 3),
            "excursions": [{"start_utc": round(e.start, 3), "length_s": round(e.length_s(t), 3), "rule": e.rule,
                            "cause": e.cause, "open": e.end is None} for e in c.excursions],
            "transitions": [{"t_utc": round(m.t, 3), "from": m.old.value, "to": m.new.value, "cause": m.cause}
                            for m in c.transitions],
            "plans": [{"t_utc": round(change.t, 3), "cause": change.cause} for change in c.plans],
            "legs": [{"leg": leg.leg, "kind": leg.kind, "reached_utc": _rounded(leg.reached_s),
                      "lateness_s": _rounded(leg.lateness_s), "in_window": leg.in_window}
                     for leg in c.leg_timings()],
            "battery_fault": c.battery_fault, "response": response, "telemetry_refused": list(self.telemetry.refused),
            "releases": [] if self.release is None else [r.json() for r in self.release.releases],
        }


def _rounded(value: float | None) -> float | None:
    return None if value is None else round(value, 3)


def _response_json(outcome: ResponseOutcome, offset: float) -> dict:
    def utc(t: float | None) -> float | None:
        return None if t is None else round(t + offset, 3)
    return {"policy": outcome.policy.value, "result": outcome.result.value, "mode": outcome.mode,
            "commanded_utc": utc(outcome.started_at), "acked_utc": utc(outcome.acked_at),
            "mode_utc": utc(outcome.mode_at), "settled_utc": utc(outcome.settled_at), "message": outcome.message,
            "on_ground": outcome.on_ground}


def mode_name(flavour: Flavour, custom_mode: int) -> str:
    """A HEARTBEAT's ``custom_mode`` as its autopilot names it (pymavlink's tables of ArduCopter's modes and
    PX4's main and sub modes; the number itself when unknown)."""
    if flavour is Flavour.ARDUPILOT:
        return mavutil.mode_mapping_acm.get(custom_mode, str(custom_mode))
    return mavutil.interpret_px4_mode(mavutil.mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, custom_mode)


class FleetWatch:
    """Every drone's watch, and a snapshot of them all once a second of the driver's clock and when a watch
    ends (module docstring). Its watches share one UTC offset (:func:`gateway.fleet.upload_fleet`'s)."""

    def __init__(self) -> None:
        self.watches: dict[str, Watch] = {}
        self._subscribers: list[Callable[[dict], None]] = []
        self._second = -math.inf
        self._ended = 0

    def add(self, watch: Watch) -> None:
        self.watches[watch.drone] = watch

    def remove(self, watch: Watch) -> None:
        """Drop ``watch`` (not one that has replaced it since)."""
        if self.watches.get(watch.drone) is watch:
            del self.watches[watch.drone]

    def subscribe(self, callback: Callable[[dict], None]) -> None:
        """Call ``callback(snapshot)`` once a second, and when a watch ends, from now on."""
        self._subscribers.append(callback)

    @property
    def done(self) -> bool:
        """Whether every watch so far has ended (a drone not yet started has none)."""
        return all(w.done for w in self.watches.values())

    def snapshot(self, now: float) -> dict:
        """``{"t": driver clock, "utc": UTC s (None: no watch yet), "done": every watch ended, "vehicles":
        [per vehicle, Watch.snapshot]}``."""
        offset = next((w.offset for w in self.watches.values()), None)
        return {"t": now, "utc": None if offset is None else now + offset, "done": self.done,
                "vehicles": [w.snapshot(now) for w in self.watches.values()]}

    def tick(self, now: float) -> None:
        second, ended = math.floor(now), sum(w.done for w in self.watches.values())
        if (second > self._second or ended != self._ended) and self._subscribers:
            self._second, self._ended = second, ended
            snapshot = self.snapshot(now)
            for callback in self._subscribers:
                callback(snapshot)
