"""What PX4's AUTO mission flies: crisp takeoff, waypoint and landing times from its own code.

A multicopter on PX4 flies a mission as its navigator hands the flight task a triplet (previous,
current, next waypoint) and the flight task's trajectory generator moves a jerk-limited setpoint
towards the current one, slowing for what comes after it. This module is a model of that, read from
PX4-Autopilot's source (files relative to the repository, as stored in the reference index in 2026:
``FlightTaskAuto.cpp`` at 00a9e4c7, ``PositionSmoothing.cpp`` 07c95a59, ``VelocitySmoothing.cpp``
03a7b10b, ``TrajectoryConstraints.hpp`` 0e61b5ce, ``TrajMath.hpp`` 0c480272, ``mission_block.cpp``
0033384b, ``Takeoff.cpp`` 164e5334, ``MulticopterLandDetector.cpp`` and the parameter files named at
:class:`Px4Parameters`). No PX4 SITL was flown to check it (docs/calibration/px4.md).

The trajectory (``src/lib/motion_planning``)
--------------------------------------------
* Every loop step (``FlightModeManager`` runs the task on each ``vehicle_local_position``, every
  ``EKF2_PREDICT_US``, 10 ms) ``PositionSmoothing::_generateVelocitySetpoint`` points a velocity
  setpoint from the trajectory's position at the target, its horizontal size ``_getMaxXYSpeed``
  (``computeXYSpeedFromWaypoints<3>`` of TrajectoryConstraints.hpp over the position, target and next
  waypoint: the most that can still slow to the speed allowed at the target, ``computeMaxSpeedFromDistance``
  of TrajMath.hpp, "constant deceleration ``MPC_ACC_HOR`` after a delay of ``2 a / j``") and its
  vertical one ``_getMaxZSpeed`` likewise; one 3-D direction scaled to fit both (``clampToXYNorm``,
  ``clampToZNorm``).
* The speed allowed at the target (``computeStartXYSpeedFromWaypoints``): 0 when the next waypoint is
  the same place horizontally or within the acceptance radius of it; else the lowest of the cruise
  speed, the speed from which the leg after could still stop at its end, and the speed on a circle
  tangent to both legs at the acceptance radius ``R`` under ``MPC_XY_TRAJ_P * MPC_ACC_HOR`` of lateral
  acceleration, ``sqrt(a R tan(alpha / 2))`` (``computeMaxSpeedInWaypoint``; ``alpha`` the angle at the
  waypoint between the two legs: pi straight on, 0 turning back).
* ``VelocitySmoothing`` (one per axis x, y, z) re-plans, every step, the quickest jerk-limited change
  from its state to the setpoint (``updateDurations``: up to three phases of ``MPC_JERK_AUTO``, the
  acceleration ``MPC_ACC_HOR`` on each horizontal axis, ``MPC_ACC_UP_MAX`` / ``MPC_ACC_DOWN_MAX``
  vertically) and integrates one step of it (``updateTraj``); ``timeSynchronization`` stretches the
  shorter axes to the longest. The cruise speed is the mission's ``DO_CHANGE_SPEED`` (the triplet's
  ``cruising_speed``) or ``MPC_XY_CRUISE``, at most ``MPC_XY_VEL_MAX`` (``FlightTaskAuto::_evaluateTriplets``);
  the climb and descent speeds ``MPC_Z_V_AUTO_UP`` / ``_DN`` (``_updateTrajConstraints``).

This model flies that along each leg's line, one axis: the trajectory's state along the leg (distance,
speed, acceleration) is stepped with the firmware's ``VelocitySmoothing`` at the loop rate, towards the
firmware's velocity setpoint computed from the distance left; the acceleration and jerk along the
leg are those of the axis that limits it (the per-axis limits divided by the leg direction's largest
component: a diagonal leg accelerates up to sqrt(2) times as hard, as the firmware's per-axis
smoothing does). Where the setpoint stays at the cruise speed the state is advanced in one go (the
firmware's step there changes nothing but the distance).

Waypoints (``src/modules/navigator/mission_block.cpp``, ``MissionBlock::is_mission_item_reached``)
--------------------------------------------------------------------------------------------------
* A multicopter reaches a waypoint when the vehicle is within the acceptance radius horizontally (the
  item's ``param2`` where set, else ``NAV_ACC_RAD``, 10 m) and within ``NAV_MC_ALT_RAD`` (0.8 m)
  vertically; after its ``param1`` hold (``time_inside``) the navigator moves the triplet on. The
  flight task keeps its trajectory state (position, velocity, acceleration) and aims at the next
  waypoint from where it is. Here the next leg starts at that point, towards the next waypoint, with
  the velocity and acceleration projected on its direction (the part across it decays in parallel,
  not timed); a leg already within the radius at its start is reached at once. A held waypoint is a
  stop (the trajectory keeps aiming at it and stops there during the hold).
* ``NAV_TAKEOFF``: reached once above its altitude less ``NAV_MC_ALT_RAD`` (half the altitude when
  that is smaller); the first waypoint straight above then follows without stopping.

Takeoff (``src/modules/mc_pos_control/Takeoff/Takeoff.cpp``, ``FlightModeManager.cpp``)
--------------------------------------------------------------------------------------
* ``TakeoffHandling`` spools up for ``COM_SPOOLUP_TIME`` (1 s) after arming; until its ramp starts
  ``FlightModeManager`` re-activates the task every step, which resets the trajectory on the ground with
  0.7 m/s downwards (``FlightTaskAuto::reActivate``), so the climb starts from that state.
* Below ``MPC_LAND_ALT1`` the takeoff climbs at most at ``MPC_TKO_SPEED`` with the acceleration limited to
  ``MPC_TKO_SPEED / MPC_TKO_RAMP_T`` ("to emulate the motor ramp") and the trajectory's height held at
  the vehicle's (on the ground while the trajectory still points down), above it at
  ``MPC_Z_V_AUTO_UP`` and ``MPC_ACC_UP_MAX`` (``FlightTaskAuto::_updateTrajConstraints``).

Landing (``FlightTaskAuto::_prepareLandSetpoints``, ``MulticopterLandDetector.cpp``)
---------------------------------------------------------------------------------
* ``NAV_LAND`` starts when the waypoint before it is reached (a stop: the land point is the same place
  horizontally); the trajectory then closes the horizontal distance to the land point while the
  vertical setpoint is ``MPC_Z_VEL_MAX_DN`` above ``MPC_LAND_ALT1``, ``MPC_LAND_SPEED`` below
  ``MPC_LAND_ALT2`` and linear between (``math::interpolate`` of the height above home, the ground
  taken flat), smoothed with ``MPC_ACC_DOWN_MAX`` and at most ``MPC_Z_V_AUTO_DN``.
* Landed: the land detector's three stages (ground contact, maybe landed, landed) each hold
  ``LNDMC_TRIG_TIME / 3`` (``_set_hysteresis_factor``, factor 1 without a distance sensor), so the vehicle
  reports landed ``LNDMC_TRIG_TIME`` after touchdown; ``NAV_LAND`` is then reached and the commander
  disarms ``COM_DISARM_LAND`` later.

Not modelled: the vehicle is taken to follow its trajectory exactly (``MPC_XY_ERR_MAX`` stretches the
trajectory's time when it lags; ``TakeoffHandling``'s velocity ramp limits the controller, not the
trajectory); the turn itself (``_isTurning``, the L1 point of ``_getL1Point``, the locked
``_max_speed_previous``): the path after a waypoint is taken straight from where it was reached, so
corners are cut by up to ``NAV_ACC_RAD``; the yaw (``MPC_YAW_MODE``, the waypoint's yaw acceptance:
the mission's items have none); the distance sensor's crawl below ``MPC_LAND_ALT3``; float32
rounding; ``MIS_TAKEOFF_ALT`` (the missions take off far higher); wind.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from planner.errors import FlightModelError
from planner.flight.autopilot import AutopilotFlight, Track, check_holds, check_path, leg_speeds
from planner.flight.parameters import ParameterSet

__all__ = ["Px4Parameters", "PX4_DEFAULTS", "Smoother", "max_speed_from_distance", "max_speed_in_waypoint",
           "fly_path", "RESET_DOWN_SPEED"]

#: m/s, the downward speed ``FlightTaskAuto::reActivate`` gives the trajectory on the ground.
RESET_DOWN_SPEED = 0.7
#: TrajectoryConstraints.hpp: waypoints closer than this (m) are one place.
_SAME_PLACE = 0.001
_FLT_EPSILON = 1.1920929e-07
#: m/s, the ``accuracy`` of PositionSmoothing's clamps.
_CLAMP_ACCURACY = 0.5
#: m and m/s: the landing's horizontal approach within this of the land point ends there (a step).
_SETTLED = 0.01
#: m/s, m/s^2 and m: a holding vehicle this close to rest at its target stays there until the hold ends (its
#: speed decays at about 0.67/s there: what is left of its motion is below 0.2 mm).
_AT_REST = 1e-4


@dataclass(frozen=True, slots=True)
class Px4Parameters(ParameterSet):
    """The parameters PX4's AUTO timing depends on, by their PX4 names and in their units (m, m/s, s).

    Defaults are the firmware's parameter definitions: ``multicopter_autonomous_params.yaml``
    (``MPC_XY_CRUISE``, ``MPC_Z_V_AUTO_*``, ``MPC_ACC_HOR``, ``MPC_JERK_AUTO``, ``MPC_XY_TRAJ_P``),
    ``multicopter_position_control_limits_params.yaml`` (``MPC_XY_VEL_MAX``, ``MPC_Z_VEL_MAX_DN``),
    ``mc_pos_control_params.c`` (``MPC_ACC_UP_MAX``, ``MPC_ACC_DOWN_MAX``),
    ``multicopter_takeoff_land_params.yaml`` (``MPC_TKO_*``, ``MPC_LAND_*``), navigator_params.c
    (``NAV_ACC_RAD``, ``NAV_MC_ALT_RAD``), commander_params.c (``COM_SPOOLUP_TIME``, ``COM_DISARM_LAND``),
    land_detector_params_mc.c (``LNDMC_TRIG_TIME``), ekf2_params.c (``EKF2_PREDICT_US``).
    """

    MPC_XY_CRUISE: float = 5.0          # m/s, horizontal speed of a mission without DO_CHANGE_SPEED
    MPC_XY_VEL_MAX: float = 12.0        # m/s, highest horizontal speed
    MPC_ACC_HOR: float = 3.0            # m/s/s, horizontal acceleration (each axis)
    MPC_JERK_AUTO: float = 4.0          # m/s^3, jerk (each axis)
    MPC_XY_TRAJ_P: float = 0.5          # the share of MPC_ACC_HOR a corner is taken with
    MPC_Z_V_AUTO_UP: float = 3.0        # m/s, climb speed
    MPC_Z_V_AUTO_DN: float = 1.5        # m/s, descent speed
    MPC_Z_VEL_MAX_DN: float = 1.5       # m/s, the landing's speed above MPC_LAND_ALT1
    MPC_ACC_UP_MAX: float = 4.0         # m/s/s, upward acceleration
    MPC_ACC_DOWN_MAX: float = 3.0       # m/s/s, downward acceleration
    MPC_TKO_SPEED: float = 1.5          # m/s, takeoff climb speed below MPC_LAND_ALT1
    MPC_TKO_RAMP_T: float = 3.0         # s, takeoff ramp (0: none)
    MPC_LAND_SPEED: float = 0.7         # m/s, landing speed below MPC_LAND_ALT2
    MPC_LAND_ALT1: float = 10.0         # m, where the landing starts to slow
    MPC_LAND_ALT2: float = 5.0          # m, below which it lands at MPC_LAND_SPEED
    NAV_ACC_RAD: float = 10.0           # m, horizontal acceptance radius
    NAV_MC_ALT_RAD: float = 0.8         # m, vertical acceptance radius
    COM_SPOOLUP_TIME: float = 1.0       # s, spool-up after arming before a takeoff
    COM_DISARM_LAND: float = 2.0        # s, disarm after landing
    LNDMC_TRIG_TIME: float = 1.0        # s, land detector trigger time
    EKF2_PREDICT_US: float = 10000.0    # us, the estimator's (and the flight task's) period

    ZERO_ALLOWED: ClassVar[frozenset[str]] = frozenset({
        "MPC_TKO_RAMP_T", "MPC_LAND_ALT1", "MPC_LAND_ALT2", "COM_SPOOLUP_TIME", "COM_DISARM_LAND",
        "LNDMC_TRIG_TIME"})

    def __post_init__(self) -> None:
        self.check_fields()

    @property
    def dt(self) -> float:
        """s, one step of the flight task."""
        return self.EKF2_PREDICT_US * 1e-6

    @property
    def land_alt1(self) -> float:
        """m, ``MPC_LAND_ALT1`` kept at least ``MPC_LAND_ALT2`` (``FlightTaskAuto::updateParams``)."""
        return max(self.MPC_LAND_ALT1, self.MPC_LAND_ALT2)

    def cruise(self, speed: float | None) -> float:
        """m/s, a leg's horizontal speed: the mission's, or ``MPC_XY_CRUISE``, at most ``MPC_XY_VEL_MAX``."""
        return min(self.MPC_XY_CRUISE if speed is None else speed, self.MPC_XY_VEL_MAX)

    def land_speed(self, height: float) -> float:
        """m/s, the landing's descent setpoint ``height`` m above the ground (``_prepareLandSetpoints``)."""
        low, high = self.MPC_LAND_ALT2, self.land_alt1
        if height <= low or high <= low:
            return self.MPC_LAND_SPEED if height <= high else self.MPC_Z_VEL_MAX_DN
        if height >= high:
            return self.MPC_Z_VEL_MAX_DN
        return self.MPC_LAND_SPEED + (height - low) / (high - low) * (self.MPC_Z_VEL_MAX_DN - self.MPC_LAND_SPEED)


#: PX4's own defaults.
PX4_DEFAULTS = Px4Parameters()


# --- TrajMath.hpp -------------------------------------------------------------------------------

def max_speed_from_distance(jerk: float, accel: float, distance: float, final_speed: float) -> float:
    """``computeMaxSpeedFromDistance``: the speed from which a constant deceleration ``accel``, after a
    delay of ``2 accel / jerk``, ends at ``final_speed`` within ``distance``."""
    b = 4.0 * accel * accel / jerk
    c = -2.0 * accel * distance - final_speed * final_speed
    return 0.5 * (-b + math.sqrt(max(b * b - 4.0 * c, 0.0)))


def max_speed_in_waypoint(alpha: float, accel: float, radius: float) -> float:
    """``computeMaxSpeedInWaypoint``: the speed on the circle tangent to two legs meeting at ``alpha``
    at ``radius`` from their corner, under the lateral acceleration ``accel``."""
    return math.sqrt(max(accel * radius * math.tan(alpha / 2.0), 0.0))


# --- VelocitySmoothing.cpp, one axis ------------------------------------------------------------

class Smoother:
    """PX4's ``VelocitySmoothing`` on one axis: state ``(a, v, x)``; :meth:`step` re-plans towards a
    velocity setpoint (``updateDurations``, the quickest profile) and integrates ``dt`` of it
    (``updateTraj``), as the flight task does every step."""

    __slots__ = ("a", "v", "x", "jerk", "accel", "vel")

    def __init__(self, a: float, v: float, x: float, *, jerk: float, accel: float, vel: float) -> None:
        self.a, self.v, self.x = a, v, x
        self.jerk, self.accel, self.vel = jerk, accel, vel

    def step(self, setpoint: float, dt: float) -> None:
        j_max, a_max = self.jerk, self.accel
        target = max(-self.vel, min(self.vel, setpoint))
        a0, v0, x0 = self.a, self.v, self.x
        # computeDirection: towards the setpoint from the speed reached once the acceleration is cancelled
        at_zero = v0
        if abs(a0) > _FLT_EPSILON:
            j_zero = -math.copysign(j_max, a0)
            t_zero = -a0 / j_zero
            at_zero = v0 + a0 * t_zero + 0.5 * j_zero * t_zero * t_zero
        direction = _sign(target - at_zero) or _sign(a0)
        if direction == 0:
            t1 = t2 = t3 = 0.0
        else:
            jd = direction * j_max
            dv = target - v0
            t1 = _compute_t1(a0, dv, jd, a_max)
            t3 = max(a0 / jd + t1, 0.0)
            den = a0 + jd * t1
            t2 = 0.0
            if abs(den) > _FLT_EPSILON:
                t2 = (-0.5 * t1 * t1 * jd - t1 * t3 * jd - t1 * a0 + 0.5 * t3 * t3 * jd - t3 * a0 + dv) / den
            t2 = max(t2, 0.0)
        # updateTraj
        left = dt
        span = min(left, t1)
        a, v, x = _poly(direction * j_max, a0, v0, x0, span)
        left -= span
        if left > 0:
            span = min(left, t2)
            a, v, x = _poly(0.0, a, v, x, span)
            left -= span
        if left > 0:
            span = min(left, t3)
            a, v, x = _poly(-direction * j_max, a, v, x, span)
            left -= span
        if left > 0:
            a, v, x = _poly(0.0, 0.0, v, x, left)
        self.a, self.v, self.x = a, v, x


def _sign(value: float) -> int:
    return int(value > 0) - int(value < 0)


def _compute_t1(a0: float, v3: float, j_max: float, a_max: float) -> float:
    """``VelocitySmoothing::computeT1`` (minimum total time) with ``saturateT1ForAccel``."""
    delta = 2.0 * a0 * a0 + 4.0 * j_max * v3
    if delta < 0:
        return 0.0
    root = math.sqrt(delta)
    t1 = 0.0
    for candidate in ((-a0 + 0.5 * root) / j_max, (-a0 - 0.5 * root) / j_max):
        if candidate >= 0 and a0 / j_max + candidate >= 0:
            t1 = candidate
            break
    reached = a0 + j_max * t1
    if reached > a_max:
        t1 = (a_max - a0) / j_max
    elif reached < -a_max:
        t1 = (-a_max - a0) / j_max
    return max(t1, 0.0)


def _poly(j: float, a0: float, v0: float, x0: float, t: float) -> tuple[float, float, float]:
    """``VelocitySmoothing::evaluatePoly``: acceleration, speed and position ``t`` after a constant jerk."""
    return (a0 + j * t, v0 + a0 * t + 0.5 * j * t * t, x0 + v0 * t + 0.5 * a0 * t * t + j * t ** 3 / 6.0)


# --- a leg along its line -------------------------------------------------------------------------

class _Recorder:
    """The trajectory's samples (time, position, velocity, heading), for the :class:`Track`."""

    def __init__(self) -> None:
        self.t: list[float] = []
        self.p: list[np.ndarray] = []
        self.v: list[np.ndarray] = []
        self.h: list[float] = []

    def add(self, t: float, p: np.ndarray, v: np.ndarray, heading: float) -> None:
        self.t.append(t)
        self.p.append(p)
        self.v.append(v)
        self.h.append(heading)

    def piece(self) -> _Sampled:
        return _Sampled(np.array(self.t), np.array(self.p), np.array(self.v), np.array(self.h))


class _Sampled:
    """Where the trajectory is between samples: linear in position and velocity, the heading of the
    sample before; at rest at the first sample before it and at the last after it."""

    __slots__ = ("t", "p", "v", "h")

    def __init__(self, t: np.ndarray, p: np.ndarray, v: np.ndarray, h: np.ndarray) -> None:
        self.t, self.p, self.v, self.h = t, p, v, h

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray, float]:
        if t <= self.t[0]:
            return self.p[0].copy(), np.zeros(3), float(self.h[0])
        if t >= self.t[-1]:
            return self.p[-1].copy(), np.zeros(3), float(self.h[-1])
        k = int(np.searchsorted(self.t, t, side="right")) - 1
        w = (t - self.t[k]) / (self.t[k + 1] - self.t[k])
        return (self.p[k] + w * (self.p[k + 1] - self.p[k]), self.v[k] + w * (self.v[k + 1] - self.v[k]),
                float(self.h[k]))


@dataclass
class _Leg:
    """One leg's line: from ``start`` towards ``target``, reached within ``accept`` m along it (the
    horizontal radius and the vertical one, projected), aiming at ``final_xy`` / ``final_z`` m/s there."""

    start: np.ndarray
    target: np.ndarray
    cruise: float
    accept: float
    final_xy: float
    final_z: float

    @property
    def delta(self) -> np.ndarray:
        return self.target - self.start


def _components(delta: np.ndarray) -> tuple[float, np.ndarray, float, float]:
    """Length, unit direction, and its horizontal and vertical parts (absolute), as Python floats."""
    length = float(np.linalg.norm(delta))
    unit = delta / length if length > 0 else np.zeros(3)
    return length, unit, math.hypot(float(unit[0]), float(unit[1])), abs(float(unit[2]))


def _clamped(speed: float, part: float, limit: float) -> float:
    """``clampToXYNorm`` / ``clampToZNorm`` (accuracy 0.5) of a setpoint ``speed`` along the leg whose
    horizontal or vertical ``part`` must stay within ``limit``: the whole vector scaled, except where
    both that component and its limit are below the accuracy, when only the component is (the leg's
    progress, carried by the other, keeps its speed)."""
    component = part * speed
    if component <= _FLT_EPSILON or limit >= component:
        return speed
    if limit < _CLAMP_ACCURACY and component < _CLAMP_ACCURACY:
        return speed
    return limit / part


def _acceptance(unit_xy: float, unit_z: float, radius: float, alt_radius: float) -> float:
    """How far before its target (m along the leg) the navigator takes it as reached."""
    return min(radius / unit_xy if unit_xy > 1e-9 else math.inf, alt_radius / unit_z if unit_z > 1e-9 else math.inf)


class _Flyer:
    """Steps the trajectory along legs (module docstring), recording where it is."""

    def __init__(self, params: Px4Parameters, recorder: _Recorder) -> None:
        self.params, self.rec = params, recorder
        self.t = 0.0
        self.position = np.zeros(3)
        self.velocity = np.zeros(3)          # along the last leg flown, as a vector
        self.acceleration = np.zeros(3)
        self.heading = 0.0

    def _z_limits(self, up: bool) -> tuple[float, float]:
        p = self.params
        return (p.MPC_Z_V_AUTO_UP, p.MPC_ACC_UP_MAX) if up else (p.MPC_Z_V_AUTO_DN, p.MPC_ACC_DOWN_MAX)

    def fly(self, leg: _Leg, hold: float = 0.0) -> float:
        """Fly ``leg`` from the current state until it is reached (and held ``hold`` s): the reach time."""
        p, dt = self.params, self.params.dt
        length, unit, uxy, uz = _components(leg.delta)
        self.position = leg.start.copy()
        if uxy > 1e-9:
            self.heading = math.degrees(math.atan2(unit[0], unit[1])) % 360.0
        v0 = float(self.velocity @ unit)
        a0 = float(self.acceleration @ unit)
        vz_max, az_max = self._z_limits(unit[2] >= 0)
        axis = max(abs(unit[0]), abs(unit[1]), 1e-12)
        limits = [p.MPC_ACC_HOR / axis] if uxy > 1e-9 else []
        if uz > 1e-9:
            limits.append(az_max / uz)
        accel = min(limits) if limits else p.MPC_ACC_HOR
        jerk = p.MPC_JERK_AUTO / max(abs(unit[0]), abs(unit[1]), uz, 1e-12)
        smoother = Smoother(a0, v0, 0.0, jerk=jerk, accel=accel, vel=math.inf)
        reached, end = None, math.inf
        while True:
            left = length - smoother.x
            if reached is None and left <= leg.accept:
                reached, end = self.t, self.t + hold
            if self.t >= end - 1e-12:
                break
            if reached is not None and max(abs(smoother.v), abs(smoother.a), length - smoother.x) < _AT_REST:
                self.t = end                                 # holding at rest: nothing moves until the hold ends
                self._record(leg.start + unit * smoother.x, unit * smoother.v)
                break
            setpoint = self._setpoint(left, uxy, uz, leg, vz_max, az_max)
            cruising = self._cruising(leg, uxy, uz, vz_max)
            if reached is None and setpoint == cruising and abs(smoother.a) < 1e-9 and abs(smoother.v - cruising) < 1e-9:
                smoother.a, smoother.v = 0.0, cruising
                self._cruise(smoother, length, leg, uxy, uz, unit)
                continue
            smoother.step(setpoint, dt)
            self.t += dt
            self._record(leg.start + unit * smoother.x, unit * smoother.v)
        self.position = leg.start + unit * smoother.x
        self.velocity, self.acceleration = unit * smoother.v, unit * smoother.a
        return reached

    def _cruising(self, leg: _Leg, uxy: float, uz: float, vz_max: float) -> float:
        """The setpoint far from the target: the cruise speeds alone."""
        speeds = [leg.cruise / uxy] if uxy > 1e-9 else []
        if uz > 1e-9:
            speeds.append(vz_max / uz)
        return min(speeds) if speeds else 0.0

    def _setpoint(self, left: float, uxy: float, uz: float, leg: _Leg, vz_max: float, az_max: float) -> float:
        """The speed along the leg of ``_generateVelocitySetpoint`` with ``left`` m to the target."""
        p = self.params
        xy_speed = min(leg.cruise, max_speed_from_distance(p.MPC_JERK_AUTO, p.MPC_ACC_HOR, max(left, 0.0) * uxy,
                                                           leg.final_xy))
        z_speed = min(vz_max, max_speed_from_distance(p.MPC_JERK_AUTO, az_max, max(left, 0.0) * uz, leg.final_z))
        speed = _clamped(_clamped(math.hypot(xy_speed, z_speed), uxy, xy_speed), uz, z_speed)
        return speed if left > 0 else 0.0

    def _cruise(self, smoother: Smoother, length: float, leg: _Leg, uxy: float, uz: float, unit: np.ndarray) -> None:
        """Advance at a constant cruise while the setpoint stays there and the leg is not reached."""
        dt, v = self.params.dt, smoother.v
        steps = 0
        lo, hi = 0, max(int((length - smoother.x) / (v * dt)), 0)
        vz_max, az_max = self._z_limits(unit[2] >= 0)
        while lo < hi:                                     # the last step count still cruising, not yet reached
            mid = (lo + hi + 1) // 2
            left = length - smoother.x - mid * v * dt
            if left > leg.accept and self._setpoint(left, uxy, uz, leg, vz_max, az_max) >= v:
                lo = mid
            else:
                hi = mid - 1
        steps = max(lo - 1, 0)
        if steps == 0:
            smoother.step(v, dt)
            steps = 1
        else:
            smoother.x += steps * v * dt
        self.t += steps * dt
        self._record(leg.start + unit * smoother.x, unit * smoother.v)

    def _record(self, position: np.ndarray, velocity: np.ndarray) -> None:
        self.rec.add(self.t, position, velocity, self.heading)

    def takeoff(self, height: float, first: float, start: float) -> tuple[float, float]:
        """The climb from the ground to ``NAV_TAKEOFF`` at ``height`` m (next waypoint at ``first`` m), from
        ``start`` s: its liftoff and reach times. Below ``MPC_LAND_ALT1`` with the takeoff's limits, stepped
        here; above, a vertical leg with the climb's."""
        p, dt = self.params, self.params.dt
        self.t = start
        self._record(self.position.copy(), np.zeros(3))
        accept = 0.5 * height if height < p.NAV_MC_ALT_RAD else p.NAV_MC_ALT_RAD
        top = np.array([0.0, 0.0, height])
        final = _z_arrival(np.zeros(3), top, np.array([0.0, 0.0, first]), p) if abs(first - height) > _SAME_PLACE else 0.0
        ramp = min(p.MPC_ACC_UP_MAX, p.MPC_TKO_SPEED / p.MPC_TKO_RAMP_T) if p.MPC_TKO_RAMP_T > 0 else p.MPC_ACC_UP_MAX
        z = Smoother(0.0, -RESET_DOWN_SPEED, 0.0, jerk=p.MPC_JERK_AUTO, accel=ramp, vel=math.inf)
        liftoff = None
        while z.x <= height - accept and z.x < p.land_alt1:
            z.step(min(p.MPC_TKO_SPEED, max_speed_from_distance(p.MPC_JERK_AUTO, ramp, height - z.x, final)), dt)
            z.x = max(z.x, 0.0)                            # the height held at the vehicle's, on the ground
            self.t += dt
            if liftoff is None and z.x > 0:
                liftoff = self.t - dt
            self._record(np.array([0.0, 0.0, z.x]), np.array([0.0, 0.0, z.v]))
        self.position = np.array([0.0, 0.0, z.x])
        self.velocity, self.acceleration = np.array([0.0, 0.0, z.v]), np.array([0.0, 0.0, z.a])
        if z.x <= height - accept:
            self.fly(_Leg(self.position.copy(), top, p.MPC_XY_CRUISE, accept, 0.0, final))
        return (self.t if liftoff is None else liftoff), self.t

    def land(self, ground: np.ndarray, cruise: float) -> float:
        """From the current state to touchdown at ``ground`` (the land point): the touchdown time. The
        horizontal part closes to the land point as a stop leg while the descent runs."""
        p, dt = self.params, self.params.dt
        delta = ground[:2] - self.position[:2]
        length = float(np.hypot(*delta))
        unit = np.array([*(delta / length), 0.0]) if length > 0 else np.zeros(3)
        axis = max(abs(unit[0]), abs(unit[1]), 1e-12)
        xy = Smoother(float(self.acceleration @ unit), float(self.velocity @ unit), 0.0,
                      jerk=p.MPC_JERK_AUTO / axis, accel=p.MPC_ACC_HOR / axis, vel=math.inf)
        z = Smoother(float(self.acceleration[2]), float(self.velocity[2]), float(self.position[2] - ground[2]),
                     jerk=p.MPC_JERK_AUTO, accel=p.MPC_ACC_DOWN_MAX, vel=p.MPC_Z_V_AUTO_DN)
        origin = self.position.copy()
        while z.x > 0:
            left = length - xy.x
            if xy.jerk and abs(left) < _SETTLED and abs(xy.v) < _SETTLED:
                xy = Smoother(0.0, 0.0, length, jerk=0.0, accel=0.0, vel=0.0)        # there: the last cm at once
            elif xy.jerk:
                xy.step(min(cruise, max_speed_from_distance(p.MPC_JERK_AUTO, p.MPC_ACC_HOR, max(left, 0.0), 0.0))
                        if left > 0 else 0.0, dt)
            setpoint = -min(p.land_speed(z.x), p.MPC_Z_V_AUTO_DN)
            if not xy.jerk and abs(z.a) < 1e-9 and abs(z.v - setpoint) < 1e-9 and z.x > p.land_alt1:
                steps = max(int((z.x - p.land_alt1) / (-setpoint * dt)) - 1, 1)   # steady above MPC_LAND_ALT1
                z.a, z.v = 0.0, setpoint
                z.x += steps * setpoint * dt
                self.t += steps * dt
            else:
                z.step(setpoint, dt)
                self.t += dt
            self._record(np.array([*(origin[:2] + unit[:2] * xy.x), ground[2] + max(z.x, 0.0)]),
                         np.array([*(unit[:2] * xy.v), z.v]))
        return self.t


def fly_path(points: Sequence[Sequence[float]], speeds_m_s: float | Sequence[float | None] | None = None, *,
             params: Px4Parameters = PX4_DEFAULTS, holds_s: Sequence[float] | None = None,
             armed_s: float = math.inf, radii_m: Sequence[float | None] | None = None) -> AutopilotFlight:
    """The times of PX4's AUTO mission through ``points`` (local metres ``x, y, z`` from home, z up):
    :func:`planner.flight.autopilot.fly_path`'s path, speeds, holds and result, flown as PX4 flies it.

    ``points[0]`` is on the ground; ``points[1]`` straight above it, the ``NAV_TAKEOFF``;
    ``points[2:-1]`` the ``NAV_WAYPOINT`` items; ``points[-1]`` the ``NAV_LAND`` point on the ground below
    the last waypoint's altitude. ``speeds_m_s`` per leg (``None``: ``MPC_XY_CRUISE``), ``holds_s`` per
    point (waypoints only), ``armed_s`` how long the vehicle has been armed at the mission's start
    (``COM_SPOOLUP_TIME``), ``radii_m`` each waypoint's own acceptance radius (``param2``; ``None``:
    ``NAV_ACC_RAD``). ``earliest_s`` and ``latest_s`` equal ``reached_s`` and ``overlap_s`` is 0 (PX4's
    legs do not overlap); ``leg_s[k]`` is the time from point ``k``'s reach to point ``k + 1``'s.
    """
    pts = check_path(points)
    n = len(pts)
    speeds = leg_speeds(speeds_m_s, n)
    holds = check_holds(holds_s, n)
    radii = [None] * n if radii_m is None else list(radii_m)
    if len(radii) != n or any(r is not None and not (isinstance(r, (int, float)) and math.isfinite(r) and r > 0)
                              for r in radii):
        raise FlightModelError(f"path: {n} points need {n} acceptance radii > 0 m or None, got {radii_m!r}")
    origin = pts[0].copy()
    local = pts - origin                                   # the takeoff point as the origin
    recorder = _Recorder()
    flyer = _Flyer(params, recorder)
    start = max(params.COM_SPOOLUP_TIME - max(armed_s, 0.0), 0.0)
    liftoff, takeoff = flyer.takeoff(float(local[1, 2]), float(local[2, 2]), start)
    reached = [0.0, takeoff]
    for k in range(2, n - 1):
        target = local[k]
        nxt = local[k + 1] if k + 1 < n - 1 else local[n - 1]
        radius = params.NAV_ACC_RAD if radii[k] is None else float(radii[k])
        leg = _plan_leg(flyer.position, target, nxt, params.cruise(speeds[k - 1]), radius, holds[k] > 0,
                        k + 1 == n - 1, params)
        reached.append(flyer.fly(leg, holds[k]) + holds[k])
    descent_start = flyer.t
    touchdown = flyer.land(local[-1], params.cruise(speeds[-1]))
    landed = touchdown + params.LNDMC_TRIG_TIME
    reached.append(landed)
    track = Track([(0.0, _shifted(recorder.piece(), origin))])
    legs = (takeoff - liftoff, *(b - a for a, b in zip(reached[1:-2], reached[2:-1])), touchdown - descent_start)
    zeros = (0.0,) * len(reached)
    return AutopilotFlight(tuple(reached), tuple(reached), tuple(reached), zeros, legs, liftoff, takeoff,
                           descent_start, touchdown, landed, landed + params.COM_DISARM_LAND, track)


def _plan_leg(position: np.ndarray, target: np.ndarray, nxt: np.ndarray, cruise: float, radius: float, stop: bool,
              before_land: bool, params: Px4Parameters) -> _Leg:
    """The leg from ``position`` to ``target`` with ``nxt`` after it (``computeXYSpeedFromWaypoints``,
    ``_getMaxZSpeed``): a stop before a hold or the landing (the land point is the same place)."""
    delta = target - position
    _, unit, uxy, uz = _components(delta)
    accept = _acceptance(uxy, uz, radius, params.NAV_MC_ALT_RAD)
    final_xy = final_z = 0.0
    if not stop and not before_land:
        to_next = float(np.hypot(*(target[:2] - nxt[:2])))
        exit_speed = min(cruise, max_speed_from_distance(params.MPC_JERK_AUTO, params.MPC_ACC_HOR, to_next, 0.0))
        if to_next > _SAME_PLACE and to_next >= radius and uxy > 1e-9:
            inbound = unit[:2] / np.hypot(*unit[:2])
            outbound = (target[:2] - nxt[:2]) / to_next
            alpha = math.acos(max(-1.0, min(1.0, float(inbound @ outbound))))
            alpha = min(max(alpha, 0.0), math.pi - _FLT_EPSILON)
            turn = max_speed_in_waypoint(alpha, params.MPC_XY_TRAJ_P * params.MPC_ACC_HOR, radius)
            final_xy = min(turn, exit_speed, cruise)
        if abs(target[2] - nxt[2]) > _SAME_PLACE:
            final_z = _z_arrival(position, target, nxt, params)
    return _Leg(position.copy(), target.copy(), cruise, accept, final_xy, final_z)


def _z_arrival(position: np.ndarray, target: np.ndarray, nxt: np.ndarray, params: Px4Parameters) -> float:
    """``_getMaxZSpeed``'s arrival speed: the angle between the legs in the firmware's plane of distance
    from the local origin and altitude, the turn at ``NAV_MC_ALT_RAD`` with the vertical acceleration of
    the leg flown, at most its vertical speed."""
    up = target[2] >= position[2]
    accel, vel = (params.MPC_ACC_UP_MAX, params.MPC_Z_V_AUTO_UP) if up else (params.MPC_ACC_DOWN_MAX,
                                                                             params.MPC_Z_V_AUTO_DN)
    a = np.array([np.hypot(*target[:2]) - np.hypot(*position[:2]), target[2] - position[2]])
    b = np.array([np.hypot(*target[:2]) - np.hypot(*nxt[:2]), target[2] - nxt[2]])
    na, nb = np.linalg.norm(a), np.linalg.norm(b)
    cos_alpha = float(a @ b / (na * nb)) if na > 0 and nb > 0 else 0.0
    alpha = min(max(math.acos(max(-1.0, min(1.0, cos_alpha))), 0.0), math.pi - _FLT_EPSILON)
    return min(max_speed_in_waypoint(alpha, accel, params.NAV_MC_ALT_RAD), vel)


def _shifted(piece: _Sampled, origin: np.ndarray) -> _Sampled:
    return _Sampled(piece.t, piece.p + origin, piece.v, piece.h)
