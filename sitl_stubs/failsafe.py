"""What a simulated ArduCopter does when it leaves its fence, without I/O: the breach and the return.

The fence (``libraries/AC_Fence/AC_Fence.cpp``, ``AC_Fence::check``; checked at 25 Hz,
``Copter::fence_check`` in ArduCopter/Copter.cpp's scheduler) is enabled by ``FENCE_ENABLE`` and
made of the ``FENCE_TYPE`` bits: ``ALT_MAX`` (1, above ``FENCE_ALT_MAX`` m over home), ``CIRCLE`` (2,
farther than ``FENCE_RADIUS`` m from home) and ``POLYGON`` (4: outside an inclusion polygon or
circle of the uploaded fence, or inside an exclusion one; ``AC_PolyFence_loader::breached``, the
polygon test ``Polygon_outside`` on 1e-7 degrees). A new breach while flying is announced as the
firmware words it (``AC_Fence::print_fence_message``: "Polygon breached", severity NOTICE) and
answered by ``FENCE_ACTION`` (ArduCopter/fence.cpp, ``Copter::fence_check``): 0 reports only;
1 RTL (else Land); 2 Land; 3 SmartRTL (else RTL, else Land); 5 SmartRTL (else Land); 4 (Brake) and
the GUIDED actions are not simulated (reported only). The stub checks once per flight: the first
breach (the firmware goes on checking; a later breach in the mode it is already in changes nothing).

Every return begins as the firmware's modes begin: the position target jumps to the stopping point
(``AC_PosControl::get_stopping_point_NE_cm``: :func:`~planner.flight.autopilot.stopping_distance`
along the velocity, ``PSC_POSXY_P`` 1 and ``WPNAV_ACCEL``), which the vehicle closes at the position
controller's square-root rate (:func:`~planner.flight.autopilot.sqrt_controller`) while the new
legs start from it (:func:`~planner.flight.autopilot.fly_home`: ArduCopter's own S-curves):

* **SmartRTL** (mode 21, ``ArduCopter/mode_smart_rtl.cpp``, ``libraries/AP_SmartRTL/AP_SmartRTL.cpp``):
  the path is recorded from arming (``AP_SmartRTL::set_home``: the first point is where the vehicle
  armed) at 3 Hz (``ModeSmartRTL::save_position``), a point once ``SRTL_ACCURACY`` m from the last
  (``AP_SmartRTL::add_point``), at most ``SRTL_POINTS``; every 50 new points are simplified
  (``routine_cleanup``: Ramer-Douglas-Peucker within ``SRTL_ACCURACY`` / 2, ``detect_simplifications``),
  and all of them again on entry (``request_thorough_cleanup``). The points are flown back from the
  last, each blended into the next (``path_follow_run``), the first one (home) 2 m up
  (``pre_land_position_run``), then the landing (``RTL_ALT_FINAL`` 0). Not simulated: the loop
  pruning (``detect_loops``: a path crossing itself within ``SRTL_ACCURACY`` would be cut there) and
  the cleanup's own time (a few main loop steps); a path that does not fit ``SRTL_POINTS`` deactivates
  SmartRTL ("buffer full"), and the action falls back.
* **RTL** (mode 6, ``ArduCopter/mode_rtl.cpp``): up to ``RTL_ALT`` where lower, straight home at that
  altitude (``RTL_SPEED`` 0: ``WPNAV_SPEED``), ``RTL_LOIT_TIME`` (5 s) above home, then the landing.
* **Land** (mode 9, ``ArduCopter/mode_land.cpp``): the landing where the vehicle stops.

Each lands as ``NAV_LAND`` does and disarms once landed and spooled down. A ground station may switch a
flying vehicle to these modes, or to LOITER (a hold at the stopping point), itself (:func:`plan_mode`). The vertical stopping
distance is not simulated (a breach in a climb or descent stops at the altitude it had).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from missions.items import Command, MissionItem
from planner.flight.autopilot import LandingFlight, NavParameters, fly_home, sqrt_controller, stopping_distance
from sitl_stubs.location import north_east, polygon_outside

#: ``FENCE_TYPE`` bits (``AC_Fence.h``) and the names the firmware reports them by.
ALT_MAX, CIRCLE, POLYGON = 1, 2, 4
FENCE_NAMES = {ALT_MAX: "Max Alt", CIRCLE: "Circle", POLYGON: "Polygon"}
#: ``FENCE_ACTION`` values (``AC_Fence::Action``).
REPORT_ONLY, RTL_AND_LAND, ALWAYS_LAND, SMART_RTL, SMART_RTL_OR_LAND = 0, 1, 2, 3, 5
#: ArduCopter flight modes (``ArduCopter/mode.h``, ``Mode::Number``).
AUTO, LOITER, RTL, LAND, SMART_RTL_MODE = 3, 5, 6, 9, 21
#: s, how long a commanded LOITER holds here: a day (the battery failsafe that would end it is not simulated).
HOLD_S = 86400.0
#: s, how often the fence is checked (25 Hz) and the SmartRTL path saved (3 Hz).
FENCE_CHECK_S, SRTL_SAVE_S = 1 / 25, 1 / 3
#: ``AP_SmartRTL``: new points that trigger a simplification (``SMARTRTL_CLEANUP_POINT_TRIGGER``).
SRTL_CLEANUP_TRIGGER = 50
#: ``PSC_POSXY_P`` (AC_PosControl.cpp ``POSCONTROL_POS_XY_P``) and ``RTL_LOIT_TIME`` (ms, Parameters.cpp).
POSXY_P, RTL_LOIT_TIME_MS = 1.0, 5000
#: SmartRTL's last point is flown to this high above home before the landing (``path_follow_run``).
SRTL_PRELAND_M = 2.0


@dataclass(frozen=True)
class Fence:
    """The enabled fence of one vehicle in local metres east, north, up from home: ``FENCE_TYPE``'s
    bits, ``FENCE_ALT_MAX``, ``FENCE_RADIUS``, the uploaded polygons (1e-7 degrees) and circles."""

    types: int
    alt_max_m: float
    radius_m: float
    inclusions: tuple[tuple[tuple[int, int], ...], ...] = ()
    exclusions: tuple[tuple[tuple[int, int], ...], ...] = ()
    circles: tuple[tuple[tuple[int, int], float, bool], ...] = ()      # (centre, radius m, inclusion)

    @classmethod
    def from_items(cls, types: int, alt_max_m: float, radius_m: float, items: Sequence[MissionItem]) -> Fence:
        """The fence of the stored FENCE plan: polygons as runs of vertices (``param1`` of each, the
        vertex count), circles with their radius (``param1``)."""
        inclusions, exclusions, circles, k = [], [], [], 0
        while k < len(items):
            item = items[k]
            if item.command in (Command.NAV_FENCE_POLYGON_VERTEX_INCLUSION, Command.NAV_FENCE_POLYGON_VERTEX_EXCLUSION):
                count = max(int(item.param1), 1)
                polygon = tuple((i.x, i.y) for i in items[k:k + count])
                (inclusions if item.command == Command.NAV_FENCE_POLYGON_VERTEX_INCLUSION else exclusions).append(polygon)
                k += count
                continue
            if item.command in (Command.NAV_FENCE_CIRCLE_INCLUSION, Command.NAV_FENCE_CIRCLE_EXCLUSION):
                circles.append(((item.x, item.y), float(item.param1),
                                item.command == Command.NAV_FENCE_CIRCLE_INCLUSION))
            k += 1
        return cls(types, alt_max_m, radius_m, tuple(inclusions), tuple(exclusions), tuple(circles))

    def breaches(self, home: tuple[int, int], lat: int, lon: int, up_m: float) -> int:
        """The ``FENCE_TYPE`` bits breached at this position (``up_m`` above home)."""
        breached = 0
        if self.types & ALT_MAX and up_m > self.alt_max_m:
            breached |= ALT_MAX
        if self.types & CIRCLE and math.hypot(*north_east(home, lat, lon)) > self.radius_m:
            breached |= CIRCLE
        if self.types & POLYGON and self._outside(lat, lon):
            breached |= POLYGON
        return breached

    def _outside(self, lat: int, lon: int) -> bool:
        if any(not polygon_outside((lat, lon), polygon) for polygon in self.exclusions):
            return True
        for centre, radius, inclusion in self.circles:
            inside = math.hypot(*north_east(centre, lat, lon)) <= radius
            if inside != inclusion:
                return True
        return any(polygon_outside((lat, lon), polygon) for polygon in self.inclusions)


def breach_text(bits: int) -> str:
    """``AC_Fence::print_fence_message("breached", bits)``: "Polygon breached", "Max Alt and Polygon breached"."""
    names = [name for bit, name in FENCE_NAMES.items() if bits & bit]
    listed = names[0] if len(names) == 1 else ", ".join(names[:-1]) + " and " + names[-1]
    return f"{listed} breached"


# --- the SmartRTL path ----------------------------------------------------------------------------

def smartrtl_path(positions: Sequence[np.ndarray], accuracy_m: float, max_points: int) -> list[np.ndarray] | None:
    """The path SmartRTL retraces from the positions saved at 3 Hz since arming (the first is home),
    simplified as the firmware simplifies it; None when SmartRTL is off or its path overflowed."""
    if max_points <= 0 or accuracy_m <= 0 or not positions:
        return None                                  # AP_SmartRTL::init allocated nothing
    path: list[np.ndarray] = []
    simplified = 0                                   # points already simplified (path_points_completed)
    for position in positions:
        if path and np.linalg.norm(position - path[-1]) < accuracy_m:
            continue
        if len(path) >= max_points:
            return None                              # full for good: "SmartRTL deactivated: buffer full"
        path.append(np.asarray(position, dtype=float))
        if len(path) - simplified >= SRTL_CLEANUP_TRIGGER:
            path = _simplified(path, max(simplified - 1, 0), 0.5 * accuracy_m)
            simplified = len(path)
    return _simplified(path, 0, 0.5 * accuracy_m)


def _simplified(path: list[np.ndarray], start: int, epsilon: float) -> list[np.ndarray]:
    """``detect_simplifications`` and ``remove_points_by_simplify_bitmask``: Ramer-Douglas-Peucker
    over ``path[start:]`` (3-D distances to the segment), keeping what lies beyond ``epsilon``."""
    keep = [True] * len(path)
    stack = [(start, len(path) - 1)] if len(path) - start >= 3 else []
    while stack:
        first, last = stack.pop()
        if last - first < 2:
            continue
        distances = [_distance_to_segment(path[i], path[first], path[last]) for i in range(first + 1, last)]
        farthest = int(np.argmax(distances))
        if distances[farthest] > epsilon:
            split = first + 1 + farthest
            stack += [(first, split), (split, last)]
        else:
            for i in range(first + 1, last):
                keep[i] = False
    return [p for p, kept in zip(path, keep) if kept]


def _distance_to_segment(point: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    """``Vector3::distance_to_segment``."""
    ab = b - a
    length2 = float(ab @ ab)
    t = 0.0 if length2 == 0 else min(max(float((point - a) @ ab) / length2, 0.0), 1.0)
    return float(np.linalg.norm(point - (a + t * ab)))


# --- the returns ------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Return:
    """A return flown from ``start`` (peer clock): its flight mode, its flight from the stopping point
    (:class:`~planner.flight.autopilot.LandingFlight`, times from ``start``), and how the vehicle
    closes on that point (``brake``, the distance still to close every loop step along ``towards``)."""

    mode: int
    start: float
    flight: LandingFlight
    towards: np.ndarray
    brake: np.ndarray
    dt: float

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray, float]:
        position, velocity, heading = self.flight.track.at(t - self.start)
        k = (t - self.start) / self.dt
        if k < len(self.brake) - 1:
            i = max(int(k), 0)
            left = self.brake[i] + (self.brake[i + 1] - self.brake[i]) * (k - i)
            position = position - self.towards * left
            velocity = velocity + self.towards * (self.brake[i] - self.brake[i + 1]) / self.dt
        return position, velocity, heading


def plan_return(action: int, start: float, position: np.ndarray, velocity: np.ndarray, heading: float,
                params: NavParameters, param: Callable[[str, float], float],
                saved: Callable[[], Sequence[np.ndarray]]) -> Return | None:
    """The return ``FENCE_ACTION`` flies from a breach at ``start`` (module docstring), or None when it
    only reports. ``param(name, default)`` reads the vehicle's parameters; ``saved()`` gives the
    positions SmartRTL saved since arming (only called for SmartRTL)."""
    if action not in (RTL_AND_LAND, ALWAYS_LAND, SMART_RTL, SMART_RTL_OR_LAND):
        return None
    stop, towards = _stopping_point(position, velocity, params)
    points, holds, mode = [stop], [0.0], LAND
    if action in (SMART_RTL, SMART_RTL_OR_LAND):
        path = smartrtl_path(saved(), param("SRTL_ACCURACY", 2.0), int(param("SRTL_POINTS", 300)))
        if path is not None:
            home = path[0] + (0.0, 0.0, SRTL_PRELAND_M)
            points, holds, mode = [stop, *path[:0:-1], home], [0.0] * (len(path) + 1), SMART_RTL_MODE
    if mode == LAND and action in (RTL_AND_LAND, SMART_RTL):
        altitude = max(float(stop[2]), param("RTL_ALT", 1500.0) * 0.01)
        points = [stop, np.array([stop[0], stop[1], altitude]), np.array([0.0, 0.0, altitude])]
        holds, mode = [0.0, 0.0, RTL_LOIT_TIME_MS / 1000.0], RTL
    flight = fly_home(points, params=params, holds_s=holds, heading=heading)
    return Return(mode, start, flight, towards, _brake(np.linalg.norm(stop - position), params), params.dt)


def plan_mode(mode: int, start: float, position: np.ndarray, velocity: np.ndarray, heading: float,
              params: NavParameters, param: Callable[[str, float], float],
              saved: Callable[[], Sequence[np.ndarray]]) -> Return | None:
    """The flight of the mode a ground station switches a flying ArduCopter to at ``start``
    (``MAV_CMD_DO_SET_MODE``, ``Copter::set_mode``), or None when the firmware refuses it: LOITER holds
    at the stopping point (``AC_Loiter::init_target``: ``get_stopping_point``) for :data:`HOLD_S`; SMART_RTL,
    RTL and LAND fly as the fence's actions fly them (:func:`plan_return`), SMART_RTL refused without a
    path (``ModeSmartRTL::init``: ``g2.smart_rtl.is_active()``); other modes are not simulated (refused)."""
    if mode == LOITER:
        stop, towards = _stopping_point(position, velocity, params)
        flight = fly_home([stop], params=params, holds_s=[HOLD_S], heading=heading)
        return Return(LOITER, start, flight, towards, _brake(np.linalg.norm(stop - position), params), params.dt)
    action = {SMART_RTL_MODE: SMART_RTL_OR_LAND, RTL: RTL_AND_LAND, LAND: ALWAYS_LAND}.get(mode)
    back = None if action is None else plan_return(action, start, position, velocity, heading, params, param, saved)
    return back if back is not None and back.mode == mode else None


def _stopping_point(position: np.ndarray, velocity: np.ndarray, params: NavParameters) -> tuple[np.ndarray, np.ndarray]:
    """Where a new mode's position target jumps to (``AC_PosControl::get_stopping_point_NE_cm``) and the
    unit direction it lies in from ``position``."""
    speed = float(np.hypot(velocity[0], velocity[1]))
    towards = np.array([velocity[0], velocity[1], 0.0]) / speed if speed > 0 else np.zeros(3)
    return position + towards * stopping_distance(speed, POSXY_P, params.accel_xy), towards


def _brake(distance: float, params: NavParameters) -> np.ndarray:
    """The distance still to the stopping point every loop step, closed at the position controller's
    rate (``sqrt_controller`` with ``PSC_POSXY_P`` and ``WPNAV_ACCEL``), until within a millimetre."""
    left, dt = [distance], params.dt
    while left[-1] > 1e-3 and len(left) < 60.0 / dt:
        left.append(left[-1] - sqrt_controller(left[-1], POSXY_P, params.accel_xy, dt) * dt)
    return np.array(left + [0.0])
