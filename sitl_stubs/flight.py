"""What a started mission flies, without I/O: the simulated vehicle moves along its stored mission.

From the moment its ``NAV_TAKEOFF`` starts, a :class:`Flight` knows, on the peer's clock, where the
vehicle is (:meth:`Flight.at`, what ``GLOBAL_POSITION_INT`` reports), whether it is on the ground,
taking off, in the air or landing (``EXTENDED_SYS_STATE``), and what it reports when (:class:`Event`:
the item made current, the item reached, the mode it switches to, its texts, the disarm). The
kinematics are the firmware's own: an ArduPilot vehicle flies :func:`planner.flight.autopilot.fly_path`
with its parameters (spool-up, throttle ramp, climb, S-curve legs blended at fast waypoints, the
``NAV_LAND`` approach, descent and land detector), a PX4 vehicle :func:`planner.flight.px4.fly_path`
(PX4's trajectory generator and navigator acceptance, with its ``MPC_*`` / ``NAV_*`` parameters), positions
between reach times from the same profiles (``AutopilotFlight.track``). The ArduCopter model agrees with
the real ArduCopter V4.7.0-dev SITL within about 2 % on 35 flights (docs/calibration/);
tests/test_flight_vs_sitl.py flies those missions here. The PX4 model has not been checked against a
real PX4 (docs/calibration/px4.md).

What the mission flies (ArduCopter/mode_auto.cpp, libraries/AP_Mission/AP_Mission.cpp):

* The route is the stored mission from its ``NAV_TAKEOFF`` (altitude above home; the climb on the
  spot, ``ModeAuto::takeoff_start``) through its ``NAV_WAYPOINT`` items (``param1`` the hold in
  seconds; a latitude and longitude of 0 is where the vehicle is) to its ``NAV_LAND`` (flown to at
  the last altitude, then landed: the ground is flat at home). ``DO_CHANGE_SPEED`` with a ground or
  air speed (``param1`` 0 or 1, ``param2`` > 0 m/s) sets the speed of the legs after it
  (``ModeAuto::do_change_speed``); climb and descent speeds, and every other ``DO_`` and
  ``CONDITION_`` item, change nothing here. Altitudes are above home (``GLOBAL`` frames: less
  home's altitude; terrain frames as above home, the terrain being flat).
* A ``NAV_DELAY`` after a waypoint (a hold until a time mid-mission, :mod:`missions.build`) holds the
  vehicle there: ``ModeAuto::set_next_wp`` blends the waypoint into the next only when the next
  navigation command is a waypoint or a loiter (any other, "for unsupported commands it is safer to
  stop"), so it stops at the waypoint; ``ModeAuto::do_nav_delay`` changes no submode, so the
  waypoint controller keeps it there, and the delay runs from that moment as the launch's does
  (relative seconds, or until a UTC time of day on the vehicle's clock, :mod:`sitl_stubs.launch`);
  ``verify_nav_delay`` completes it, then the next waypoint starts from rest. PX4 vehicles fly no
  such delay (their ``NAV_DELAY`` is relative, and the missions here give them none).
* A mission that ends without ``NAV_LAND`` (its items run out, or come to a navigation command the
  model does not fly: loiters, splines, ...) stops at its last waypoint and hovers there
  (``ModeAuto::exit_mission``: loiter); a ``NAV_RETURN_TO_LAUNCH`` is flown as the RTL mode flies
  (:mod:`sitl_stubs.failsafe`), reached once landed (``ModeAuto::verify_RTL``), then the disarm.
* ``AP_Mission::update`` completes a navigation command and, in the same call, starts the next one
  and runs the ``DO_`` command after it, which completes at once; the one after that starts on the
  next main loop step and completes on the one after. Each completion is reported
  (``ModeAuto::verify_command``: ``GCS::send_mission_item_reached_message``), but each link keeps one
  pending ``MISSION_ITEM_REACHED`` index (``mission_item_reached_index``, sent once per loop), so of
  items completed at one instant only the last is sent: the ``NAV_TAKEOFF`` is never reported when a
  ``DO_CHANGE_SPEED`` follows it (what the real SITL did, docs/calibration/README.md). ``NAV_LAND``
  is never reported: ``ModeAuto::verify_land`` disarms once landed and spooled down to ground idle
  and returns false; the disarm resets the mission (``AP_Arming_Copter::disarm``:
  ``mission.reset()``), which restarts from its first item while disarmed (the SITL says "Mission: 1
  Takeoff" after "Disarming motors").
* The flight starts with the takeoff command, armed as long before as the vehicle was (the model's
  ``armed_s``: ``ARMING_DELAY_SEC``, then the motors' spool-up).

A ground station may switch the flying vehicle to a hold, a return or a landing (:meth:`Flight.switch`), and
make another item current (``MAV_CMD_DO_SET_MISSION_CURRENT``, ``MISSION_SET_CURRENT``: :meth:`Flight.release`):
``AP_Mission::set_current_cmd`` (libraries/AP_Mission/AP_Mission.cpp), with the mission running, hands the
index to ``advance_current_nav_cmd``, which starts that item at once; the command it interrupts is never
reported reached. Flown here while the vehicle is held at a point by its ``NAV_DELAY`` items, to a later one
of them or the navigation item after them (a release from a sync reached late, :mod:`gateway.release`):
the delays before it are dropped and the rest run from then, then the next waypoint from rest, as after a
delay that ended. A jump anywhere else in flight is not simulated. A ground station may also
give an ArduPilot's waypoints not yet current new holds by a partial write, or a PX4's by its whole mission
with no item current (:meth:`Flight.rehold`: the flight from the write on is the model of the mission holding
them, ``ModeAuto::do_nav_wp`` reading ``p1`` when a waypoint becomes current; a PX4's current waypoint takes its
new hold too, begun again when it was holding there). A
vehicle that makes only part of its commanded speeds (``FaultScript.speed_factor``: a headwind it cannot
beat, worn motors) flies every leg, climb and descent that much slower. A lateral push
(:class:`sitl_stubs.faults.Push`) carries the vehicle off its track and back; the
fence is checked on the way (:mod:`sitl_stubs.failsafe`: the firmware's 25 Hz while pushed, once a
second otherwise, the stub's saving) and a breach switches to the return ``FENCE_ACTION`` says.

PX4 vehicles fly PX4's model (``COM_SPOOLUP_TIME`` after arming before the climb): every item reached is
reported once (``MavlinkMissionManager::send`` repeats the last one up to 10 times at 1 Hz, not
simulated), ``NAV_LAND`` once landed, and the vehicle disarms ``COM_DISARM_LAND`` after; its fence and
its Return mode are not simulated (a mission's ``NAV_RETURN_TO_LAUNCH`` flies ArduCopter's RTL). The PX4
model of a long mission takes a fifth of a second to compute, the ArduCopter model tens of milliseconds:
seconds, or a good part of one, of a sped-up vehicle's clock in which a real PX4 has long answered
``MISSION_START`` and a real ArduCopter climbs from its ``NAV_DELAY``, both streaming. So the next flight is
computed ahead, off the peer's pump thread (:func:`prepare`, :func:`flight_model`), keyed on all it depends
on: once the mission and parameters are quiet, and again once a command has armed or started the vehicle
(an ArduPilot's start, the end of its first ``NAV_DELAY``, and its arming time are known then, and with
them the holds of its mid-mission ``NAV_DELAY`` items).
"""

from __future__ import annotations

import bisect
import enum
import functools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

import numpy as np

from gateway.dialect import mavlink
from missions.items import Command, Flavour, Frame, Home, MissionItem
from planner.flight import autopilot, px4
from planner.flight.autopilot import NavParameters, spool_up_time
from planner.errors import FlightModelError
from planner.flight.px4 import Px4Parameters
from sitl_stubs.failsafe import (FENCE_CHECK_S, RTL_AND_LAND, SRTL_SAVE_S, Fence, Return, breach_text, plan_mode,
                                 plan_return)
from sitl_stubs.faults import Push
from sitl_stubs.location import north_east, offset

#: s, the hold that makes a waypoint a stop in ``fly_path`` when its ``NAV_DELAY`` waits nothing.
_STOP_S = 1e-9
#: s, how much of the flight the fence is checked ahead at a time, and how often off a push.
FENCE_CHUNK_S, FENCE_CHECK_IDLE_S = 5.0, 1.0
#: ``DO_CHANGE_SPEED`` speed types that set the horizontal speed (``SPEED_TYPE_AIRSPEED``, ``_GROUNDSPEED``).
_HORIZONTAL_SPEEDS = (0, 1)
_AMSL_FRAMES = frozenset({Frame.GLOBAL, Frame.GLOBAL_INT})
ON_GROUND, IN_AIR, TAKEOFF, LANDING = (mavlink.MAV_LANDED_STATE_ON_GROUND, mavlink.MAV_LANDED_STATE_IN_AIR,
                                       mavlink.MAV_LANDED_STATE_TAKEOFF, mavlink.MAV_LANDED_STATE_LANDING)


class Kind(enum.Enum):
    """What a flight :class:`Event` says."""

    CURRENT = "current"      # value: the seq of the item now current
    REACHED = "reached"      # value: the seq of the item completed (MISSION_ITEM_REACHED)
    MODE = "mode"            # value: the flight mode switched to (the mission stops)
    TEXT = "text"            # value: (severity, text)
    DISARM = "disarm"        # value: whether the mission restarts from its first item (else it is complete)


@dataclass(frozen=True)
class Event:
    """What the vehicle does or says ``at`` (peer clock): a :class:`Kind` and its value."""

    at: float
    kind: Kind
    value: object = None


@dataclass(frozen=True)
class Route:
    """The part of a stored mission the model flies (module docstring): ``fly_path``'s points (local
    metres east, north, up from home), speeds, holds and acceptance radii (a waypoint's ``param2``,
    ``None`` where it gives none: PX4 flies by them, ArduCopter not); ``done[k]``, the seqs completed when point
    ``k`` is reached (its navigation item, then the ``DO_`` items after it); ``end``, the item the
    route ends at (``NAV_LAND``, ``NAV_RETURN_TO_LAUNCH``, another it cannot fly, or None: the mission
    ran out); ``delays[k]``, the ``NAV_DELAY`` items that hold the vehicle at point ``k``, in order."""

    points: tuple[tuple[float, float, float], ...]
    speeds: tuple[float | None, ...]
    holds: tuple[float, ...]
    done: tuple[tuple[int, ...], ...]
    end: MissionItem | None
    radii: tuple[float | None, ...] = ()
    delays: tuple[tuple[MissionItem, ...], ...] = ()

    @property
    def lands(self) -> bool:
        return self.end is not None and self.end.command == Command.NAV_LAND


def mission_route(items: Sequence[MissionItem], takeoff: int, home: Home) -> Route:
    """The route of ``items`` (the real items) flown from ``items[takeoff]``, a ``NAV_TAKEOFF``."""
    origin = home_e7(home)
    speed = next((i.param2 for i in reversed(items[:takeoff]) if _sets_speed(i)), None)
    points, speeds, holds, done, radii, delays = [(0.0, 0.0, 0.0)], [], [0.0], [()], [None], [()]
    end = None
    for item in items[takeoff:]:
        if item.command > mavlink.MAV_CMD_NAV_LAST:                   # DO_ and CONDITION_ items
            done[-1] = (*done[-1], item.seq)
            speed = item.param2 if _sets_speed(item) else speed
            continue
        if item.command == Command.NAV_DELAY and len(points) > 1:     # held at the point before it
            delays[-1] = (*delays[-1], item)
            continue
        x, y = points[-1][:2]
        if item.x or item.y:
            y, x = north_east(origin, item.x, item.y)
        radius = None
        if item.command == Command.NAV_TAKEOFF and len(points) == 1:
            point, hold = (0.0, 0.0, _altitude(item, home)), 0.0
        elif item.command == Command.NAV_WAYPOINT and len(points) > 1:
            point, hold = (x, y, _altitude(item, home)), max(float(item.param1), 0.0)
            radius = float(item.param2) if math.isfinite(item.param2) and item.param2 > 0 else None
        else:
            end = item
            if item.command == Command.NAV_LAND:
                points.append((x, y, 0.0))
                speeds.append(speed)
                holds.append(0.0)
                done.append((item.seq,))
                radii.append(None)
            break
        points.append(point)
        speeds.append(speed)
        holds.append(hold)
        done.append((item.seq,))
        radii.append(radius)
        delays.append(())
    return Route(tuple(points), tuple(speeds), tuple(holds), tuple(done), end, tuple(radii),
                 tuple(delays) + ((),) * (len(points) - len(delays)))


def _shape(route: Route) -> tuple:
    """What a route flies but its holds: points, speeds, radii, the items completed at each point, its
    mid-mission delays and its end (compared by seq: an item read back may differ in a field never flown)."""
    end = None if route.end is None else (route.end.seq, route.end.command)
    return (route.points, route.speeds, route.radii, route.done,
            tuple(tuple(i.seq for i in d) for d in route.delays), end)


def _sets_speed(item: MissionItem) -> bool:
    return item.command == Command.DO_CHANGE_SPEED and int(item.param1) in _HORIZONTAL_SPEEDS and item.param2 > 0


def _altitude(item: MissionItem, home: Home) -> float:
    return float(item.z) - (home.alt if item.frame in _AMSL_FRAMES else 0.0)


@dataclass(frozen=True)
class FlightSetup:
    """What a vehicle flies with, read when a flight starts: its flavour, home, ArduCopter navigation
    parameters (its mission on ArduPilot, and the returns), a parameter reader (``param(name, default)``),
    its enabled fence (None: off) and ``FENCE_ACTION``, the push its fault script holds, and PX4's
    parameters (a PX4 vehicle's mission)."""

    flavour: Flavour
    home: Home
    params: NavParameters
    param: Callable[[str, float], float]
    fence: Fence | None = None
    fence_action: int = 0
    push: Push | None = None
    px4: Px4Parameters = px4.PX4_DEFAULTS
    #: The share of its commanded speeds the vehicle makes (:attr:`sitl_stubs.faults.FaultScript.speed_factor`).
    speed_factor: float = 1.0
    #: Whether it never leaves the ground (:attr:`sitl_stubs.faults.FaultScript.no_takeoff`).
    grounded: bool = False


class Flight:
    """One flight of a started mission from its takeoff command at ``start`` (peer clock), armed at
    ``armed_at`` (module docstring); ``nav_delay(item, at)`` is what a ``NAV_DELAY`` started at peer time
    ``at`` waits (the launch's, on the vehicle's clock): its wait in ms, as it says it, and how long it
    holds the vehicle in s. Not thread-safe; its owner
    (:mod:`sitl_stubs.launch`) asks it for :meth:`next_deadline` and takes the :meth:`due` events."""

    def __init__(self, route: Route, setup: FlightSetup, *, start: float, armed_at: float,
                 nav_delay: Callable[[MissionItem, float], tuple[int, float]] | None = None) -> None:
        self.route, self.setup = route, setup
        self.ardupilot = setup.flavour is Flavour.ARDUPILOT
        self.start, self.armed_at = start, armed_at
        self._nav_delay = nav_delay
        #: per point with delays, its arrival, and when its delays start and each one's wait (ms) and end
        inputs, self._arrived, self._delays = flight_inputs(route, setup, start - armed_at, start, nav_delay)
        self._halted: float | None = None
        #: whether a mode (a ground station's, a fence breach's return) took over from the mission
        self._taken = False
        #: False once it disarmed (or was disarmed): a new takeoff flies a new flight
        self.active = True
        self._plan(inputs)
        self._events = list(self._timeline)
        #: the fence is checked up to here, until the vehicle is at rest for good
        self._checked = start if self.ardupilot and setup.fence is not None else math.inf

    def _plan(self, inputs: tuple) -> None:
        """The mission flown with the model's ``inputs``: its model, timeline and when it is at rest for good."""
        self.model = flight_model(*inputs)
        #: hovering at its last waypoint from then on (a route that does not land), else None
        self._hover_from = None if self.route.lands else self.start + self.model.reached_s[len(self.route.points) - 1]
        self._return: Return | None = None
        self._timeline = self._mission_events()
        rest = self.start + self.model.landed_s
        if self._return is not None:                            # a NAV_RETURN_TO_LAUNCH flies home first
            rest = self._return.start + self._return.flight.landed_s
        elif self._hover_from is not None:
            rest = self._hover_from
        push = self.setup.push
        self._rest_from = max(rest, self.start + push.end_s) if push is not None else rest

    # --- the timeline ---------------------------------------------------------------------------------

    def _mission_events(self) -> list[Event]:
        route, model, t0, dt = self.route, self.model, self.start, self.setup.params.dt
        events = []
        last = len(route.points) - 1
        for k in range(1, last + (0 if route.lands else 1)):
            at = self._arrived.get(k, t0 + model.reached_s[k])
            nav, *dos = route.done[k]
            events.append(Event(at, Kind.REACHED, nav))
            events += [Event(at + 2 * j * dt, Kind.REACHED, seq) for j, seq in enumerate(dos)]
            if k in self._delays:
                at, run = self._delays[k]
                for item, wait_ms, end in run:
                    events += [Event(at, Kind.CURRENT, item.seq), Event(end, Kind.REACHED, item.seq),
                               Event(at, Kind.TEXT, (mavlink.MAV_SEVERITY_INFO, f"Delaying {wait_ms // 1000} sec"))]
                    at = end
            if k < last:
                events.append(Event(at, Kind.CURRENT, route.done[k + 1][0]))
        if route.lands:
            landed, disarmed = t0 + model.landed_s, t0 + model.disarmed_s
            if self.ardupilot:
                events.append(Event(disarmed, Kind.DISARM, True))
            else:
                events += [Event(landed, Kind.REACHED, route.done[last][0]),
                           Event(disarmed, Kind.DISARM, False)]
        elif route.end is not None:
            events.append(Event(self._hover_from, Kind.CURRENT, route.end.seq))
            if route.end.command == Command.NAV_RETURN_TO_LAUNCH:     # ModeAuto::do_RTL: the RTL mode's flight
                events += self._returning(plan_return(RTL_AND_LAND, self._hover_from,
                                                      *self._mission_at(self._hover_from), self.setup.params,
                                                      self.setup.param, lambda: ()), reached=route.end.seq)
        return sorted(events, key=lambda e: e.at)

    def _returning(self, back: Return, *, reached: int | None = None) -> list[Event]:
        """Fly ``back`` from its start: the events of its landing (``reached``: the mission item it
        completes, once landed and spooled down; then the disarm)."""
        self._return = back
        done = back.start + back.flight.disarmed_s
        events = [Event(done, Kind.REACHED, reached)] if reached is not None else []
        return [*events, Event(done, Kind.DISARM, False)]

    def next_deadline(self) -> float | None:
        times = [self._events[0].at] if self._events else []
        if self._checked < math.inf:
            times.append(self._checked)
        return min(times, default=None)

    def due(self, now: float) -> list[Event]:
        """The events up to ``now``, in order (the fence checked first, which may change what follows)."""
        while self._checked <= now:
            self._check_fence()
        k = bisect.bisect_right([e.at for e in self._events], now)
        due, self._events = self._events[:k], self._events[k:]
        self.active = self.active and not any(e.kind is Kind.DISARM for e in due)
        return due

    def switch(self, mode: int, now: float) -> bool:
        """Switched to flight ``mode`` by a ground station at ``now`` (:func:`sitl_stubs.failsafe.plan_mode`):
        the mission stops and the mode's flight replaces what follows (no more fence checks: the stub checks
        the fence once per flight); False, nothing changed, when the firmware refuses the mode."""
        position, velocity, heading = self.at(now)
        back = plan_mode(mode, now, position, velocity, heading, self.setup.params, self.setup.param,
                         lambda: self._saved(now))
        if back is None:
            return False
        self._checked, self._taken = math.inf, True
        self._events = [e for e in self._events if e.at <= now] + self._returning(back)
        return True

    def release(self, seq: int, now: float) -> bool:
        """Item ``seq`` made current by a ground station at ``now`` (module docstring), the events up to ``now``
        taken (:meth:`due`): while held at a point by its ``NAV_DELAY`` items, to a later one of them or the
        navigation item after the point, flown from ``now``; False, nothing changed, otherwise (not simulated)."""
        route, delays = self.route, self._delays
        held = next((k for k, (begin, run) in delays.items() if run and begin <= now < run[-1][2]), None)
        if self._taken or self._halted is not None or held is None:
            return False
        items = route.delays[held]
        current = next(item for item, _, end in delays[held][1] if now < end)
        later = [item.seq for item in items[items.index(current) + 1:]]
        after = route.done[held + 1][0] if held + 1 < len(route.points) else None
        if seq not in later and seq != after:
            return False
        first = later.index(seq) + items.index(current) + 1 if seq in later else len(items)
        inputs, self._arrived, self._delays = flight_inputs(route, self.setup, self.start - self.armed_at, self.start,
                                                            self._nav_delay, released=(held, now, first))
        planned = set(self._timeline)
        told, extra = {e for e in planned if e.at <= now}, [e for e in self._events if e not in planned]
        self._plan(inputs)                                   # extra: a fence breach only reported, ahead
        self._events = sorted([*(e for e in self._timeline if e.at >= now and e not in told), *extra],
                              key=lambda e: e.at)
        return True

    def rehold(self, route: Route, now: float) -> Flight:
        """This flight once its mission's stored items are ``route`` at ``now``: where ``route`` differs from the
        flight's own route in holds only, each waypoint not yet current at ``now`` holds ``route``'s time, those
        passed what they held. The current one: on ArduPilot (a partial write) what it held
        (``AP_Mission::replace_cmd``: a replaced active command has no effect until it is restarted;
        ``ModeAuto::do_nav_wp`` reads ``p1`` when the waypoint becomes current); on PX4 (a whole mission with no
        item current, which it flies on from its own) ``route``'s time, begun again when it was holding there:
        ``MissionBase::onMissionUpdate`` sets the current item again from the new mission and
        ``Mission::setActiveMissionItems`` ends with ``reset_mission_item_reached``, so the hold's timer starts
        anew (navigator/mission_base.cpp @b199c2c, mission.cpp). The new flight is the model of the whole
        flight with those holds; it flies as this one did until the first of them becomes current (a hold
        changes the legs from the approach to its waypoint on: the model blends or stops there,
        :func:`planner.flight.autopilot.fly_path`), so what is due from ``now`` on is taken from it. Itself when
        nothing it flies changes: another route (a new mission uploaded in flight is not flown here), or a
        flight switched to another mode or halted."""
        old = self.route
        if self._return is not None or self._halted is not None or _shape(route) != _shape(old):
            return self
        if self.ardupilot:
            ahead = {e.value for e in self._events if e.kind is Kind.CURRENT and e.at > now}
            holds = tuple(new if done and done[0] in ahead else kept
                          for new, kept, done in zip(route.holds, old.holds, old.done))
        else:
            holds = self._px4_holds(route.holds, now)
        if holds == old.holds:
            return self
        flight = Flight(replace(old, holds=holds), self.setup, start=self.start, armed_at=self.armed_at,
                        nav_delay=self._nav_delay)
        flight._events = [e for e in self._events if e.at <= now] + [e for e in flight._events if e.at > now]
        flight._checked, flight.active = self._checked, self.active
        return flight

    def _px4_holds(self, new: tuple[float, ...], now: float) -> tuple[float, ...]:
        """The holds a PX4 flies once its mission holds ``new`` at ``now`` (:meth:`rehold`): the current point
        (the first whose hold has not ended, ``reached_s`` counting it) takes its new time, plus what it has
        held already when it is in its hold; the points after it take theirs, those before keep theirs."""
        old, reached = self.route.holds, self.model.reached_s
        current = next((k for k in range(1, len(old)) if self.start + reached[k] > now), len(old))
        holds = list(old[:current]) + list(new[current:])
        if current < len(old):
            arrived = self.start + reached[current] - old[current]
            holds[current] += max(now - arrived, 0.0)
        return tuple(holds)

    def halt(self, now: float) -> None:
        """Disarmed by force at ``now``: nothing more happens, and the vehicle falls to the ground below
        where it was (its fall is not simulated)."""
        self._events, self._checked, self._halted, self.active = [], math.inf, now, False

    # --- where it is -----------------------------------------------------------------------------------

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray, float]:
        """Position (m east, north, up from home), velocity (m/s) and heading (degrees) at ``t``."""
        if self._halted is not None and t >= self._halted:
            position, _, heading = self.at(self._halted - 1e-9)
            return position * (1.0, 1.0, 0.0), np.zeros(3), heading
        if self._return is not None and t >= self._return.start:
            return self._return.at(t)
        return self._mission_at(t)

    def _mission_at(self, t: float) -> tuple[np.ndarray, np.ndarray, float]:
        if self._hover_from is not None:
            t = min(t, self._hover_from)
        position, velocity, heading = self.model.track.at(t - self.start)
        push = self.setup.push
        if push is not None:
            carried, speed = push.offset(t - self.start)
            position, velocity = position + carried, velocity + speed
        return position, velocity, heading

    def landed_state(self, t: float) -> int:
        """``MAV_LANDED_STATE`` (``GCS_MAVLINK_Copter::landed_state``): on the ground until liftoff and
        once the land detector says so, taking off until the takeoff completes, landing in the descent."""
        if self._halted is not None and t >= self._halted:
            return ON_GROUND
        back = self._return
        if back is not None and t >= back.start:
            s = t - back.start
            return ON_GROUND if s >= back.flight.landed_s else LANDING if s >= back.flight.descent_start_s \
                else IN_AIR
        s, model = t - self.start, self.model
        if s < model.liftoff_s or (self.route.lands and s >= model.landed_s):
            return ON_GROUND
        if s < model.takeoff_s:
            return TAKEOFF
        return LANDING if self.route.lands and s >= model.descent_start_s else IN_AIR

    def in_air(self, t: float) -> bool:
        return self.landed_state(t) != ON_GROUND

    # --- the fence --------------------------------------------------------------------------------------

    def _check_fence(self) -> None:
        """Check the next stretch of the flight against the fence (at 25 Hz while pushed) and, at the
        first breach, fly the return ``FENCE_ACTION`` says instead of what follows."""
        fence, push, origin = self.setup.fence, self.setup.push, home_e7(self.setup.home)
        start, end = self._checked, self._checked + FENCE_CHUNK_S
        self._checked = end if start <= self._rest_from else math.inf
        t = start
        while t < end:
            if self.in_air(t):
                position, velocity, heading = self.at(t)
                bits = fence.breaches(origin, *offset(origin, float(position[1]), float(position[0])),
                                      float(position[2]))
                if bits:
                    self._breach(t, bits, position, velocity, heading)
                    return
            t += FENCE_CHECK_S if push is not None and push.active(t - self.start) else FENCE_CHECK_IDLE_S

    def _breach(self, t: float, bits: int, position: np.ndarray, velocity: np.ndarray, heading: float) -> None:
        self._checked = math.inf
        back = plan_return(self.setup.fence_action, t, position, velocity, heading, self.setup.params,
                           self.setup.param, lambda: self._saved(t))
        text = Event(t, Kind.TEXT, (mavlink.MAV_SEVERITY_NOTICE, breach_text(bits)))
        if back is None:                                           # reported only: the mission goes on
            self._events = sorted([*self._events, text], key=lambda e: e.at)
            return
        self._taken = True
        self._events = [e for e in self._events if e.at < t] + [text, Event(t, Kind.MODE, back.mode),
                                                               *self._returning(back)]

    def _saved(self, until: float) -> list[np.ndarray]:
        """The positions ``ModeSmartRTL::save_position`` saw, at 3 Hz from arming to ``until``."""
        times = np.arange(self.armed_at, until, SRTL_SAVE_S)
        return [self._mission_at(t)[0] if t >= self.start else np.zeros(3) for t in times]


#: The speed parameters a slowed vehicle makes only a share of, per firmware: horizontal (also each
#: ``DO_CHANGE_SPEED``), climb, descent and landing.
_ARDUPILOT_SPEEDS = ("WPNAV_SPEED", "WPNAV_SPEED_UP", "WPNAV_SPEED_DN", "LAND_SPEED", "LAND_SPEED_HIGH")
_PX4_SPEEDS = ("MPC_XY_CRUISE", "MPC_XY_VEL_MAX", "MPC_Z_V_AUTO_UP", "MPC_Z_V_AUTO_DN", "MPC_Z_VEL_MAX_DN",
               "MPC_TKO_SPEED", "MPC_LAND_SPEED")


@functools.lru_cache(maxsize=64)
def flight_model(ardupilot: bool, points: tuple, speeds: tuple, holds: tuple, radii: tuple, params, armed_s: float):
    """The firmware's model of one flight (:func:`planner.flight.autopilot.fly_path` or
    :func:`planner.flight.px4.fly_path`), kept for the same inputs: a flight computed ahead
    (:func:`prepare`) is taken as it is when the vehicle starts it. Read-only once made."""
    if ardupilot:
        return autopilot.fly_path(list(points), list(speeds), params=params, holds_s=list(holds), armed_s=armed_s)
    return px4.fly_path(list(points), list(speeds), params=params, holds_s=list(holds), armed_s=armed_s,
                        radii_m=list(radii))


def prepare(route: Route, setup: FlightSetup, armed_s: float, start: float | None = None,
            nav_delay: Callable[[MissionItem, float], tuple[int, float]] | None = None) -> None:
    """Compute ahead the flight the vehicle's next takeoff flies (:meth:`sitl_stubs.launch.Launch.upcoming`:
    ``route`` with ``setup``, armed ``armed_s`` before it, from peer time ``start`` with the launch's
    ``nav_delay``, which only the holds at mid-mission ``NAV_DELAY`` items need), so that the takeoff takes
    it as it is: the firmware goes on at once, where the model takes tens of milliseconds of this machine's
    time or more, a good part of a second of a sped-up vehicle's clock during which it would say nothing
    (:class:`sitl_stubs.peer.Peer` calls this off its pump thread)."""
    if not setup.grounded:
        try:
            flight_model(*flight_inputs(route, setup, armed_s, start, nav_delay)[0])
        except FlightModelError:
            pass                                     # the start finds it cannot be flown (Launch._fly)


def flight_inputs(route: Route, setup: FlightSetup, armed_s: float, start: float | None,
                  nav_delay: Callable[[MissionItem, float], tuple[int, float]] | None,
                  released: tuple[int, float, int] | None = None) -> tuple[tuple, dict, dict]:
    """:func:`flight_model`'s arguments for ``route`` flown with ``setup`` from peer time ``start``, armed
    ``armed_s`` before, ``nav_delay(item, at)`` what a ``NAV_DELAY`` started at ``at`` waits (:class:`Flight`); and, per
    point an ArduPilot's ``NAV_DELAY`` items hold it at (none without ``nav_delay``), its arrival, and when
    its delays start and each one's wait (ms) and end: the point a stop there, held as long as its delays wait
    one after another from the arrival (module docstring). ``released``, ``(k, at, first)``: at point ``k`` a
    ground station made its ``first`` delay (or, past them, the next item) current at ``at``: the delays before
    it dropped, the rest run from ``at``."""
    inputs = _model_inputs(route, setup, armed_s)
    arrived: dict[int, float] = {}
    runs: dict[int, tuple[float, list[tuple[MissionItem, int, float]]]] = {}
    if setup.flavour is not Flavour.ARDUPILOT or nav_delay is None or not any(route.delays):
        return inputs, arrived, runs
    holds = list(inputs[3])
    for k, delays in enumerate(route.delays):
        if delays:
            holds[k] = _STOP_S
            reached = flight_model(*inputs[:3], tuple(holds), *inputs[4:]).reached_s[k]
            at = arrived[k] = start + reached - _STOP_S              # fly_path's reach ends a hold
            if released is not None and released[0] == k:
                at, delays = released[1], delays[released[2]:]
            run = []
            runs[k] = at, run
            for item in delays:
                wait_ms, held_s = nav_delay(item, at)
                at += held_s
                run.append((item, wait_ms, at))
            holds[k] = max(at - arrived[k], _STOP_S)
    return (*inputs[:3], tuple(holds), *inputs[4:]), arrived, runs


def _model_inputs(route: Route, setup: FlightSetup, armed_s: float) -> tuple:
    """:func:`flight_model`'s arguments for ``route`` flown with ``setup``, armed ``armed_s`` before: a route
    that does not land is flown as if it landed below its last waypoint, up to that waypoint. An arming so
    long before that the takeoff no longer depends on it (ArduCopter's motors at ground idle after
    ``ARMING_DELAY_SEC``, PX4's ``COM_SPOOLUP_TIME`` over) is given as ``inf``: one model for all of them, the
    one computed ahead (:func:`prepare`) whenever the vehicle is armed."""
    extra = [] if route.lands else [(*route.points[-1][:2], 0.0)]
    speeds = _slowed_speeds([*route.speeds, *(route.speeds[-1:] if extra else [])], setup.speed_factor)
    ardupilot = setup.flavour is Flavour.ARDUPILOT
    if ardupilot:
        params = _slowed(setup.params, _ARDUPILOT_SPEEDS, setup.speed_factor)
        settled = spool_up_time(params, armed_s) == spool_up_time(params, math.inf)
    else:
        params = _slowed(setup.px4, _PX4_SPEEDS, setup.speed_factor)
        settled = armed_s >= params.COM_SPOOLUP_TIME
    return (ardupilot, (*route.points, *extra), tuple(speeds), (*route.holds, *([0.0] if extra else [])),
            (*route.radii, *([None] if extra else [])), params, math.inf if settled else armed_s)


def _slowed(params, names: tuple[str, ...], factor: float):
    """``params`` (a firmware's navigation parameters) of a vehicle making ``factor`` of each speed ``names``
    commands (:attr:`sitl_stubs.faults.FaultScript.speed_factor`); unchanged at 1."""
    return params if factor == 1 else replace(params, **{n: getattr(params, n) * factor for n in names})


def _slowed_speeds(speeds: list[float | None], factor: float) -> list[float | None]:
    """Each leg's commanded speed (``None``: the parameter's) as a vehicle making ``factor`` of it flies it."""
    return speeds if factor == 1 else [None if v is None else v * factor for v in speeds]


def home_e7(home: Home) -> tuple[int, int]:
    """Home's latitude and longitude in 1e-7 degrees, as the vehicle holds it."""
    return round(home.lat * 1e7), round(home.lon * 1e7)
