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
firmware's step there changes nothing but the distance). The loop runs compiled
(:mod:`planner.flight._px4_kernel`, numba): a mission of a few thousand steps takes milliseconds.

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
from planner.flight import _px4_kernel as kernel
from planner.flight._px4_kernel import RESET_DOWN_SPEED, max_speed_from_distance, max_speed_in_waypoint
from planner.flight.autopilot import AutopilotFlight, Track, check_holds, check_path, leg_speeds
from planner.flight.parameters import ParameterSet

__all__ = ["Px4Parameters", "PX4_DEFAULTS", "max_speed_from_distance", "max_speed_in_waypoint",
           "fly_path", "RESET_DOWN_SPEED"]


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
        return kernel.land_speed(self.MPC_LAND_ALT2, self.land_alt1, self.MPC_LAND_SPEED, self.MPC_Z_VEL_MAX_DN,
                                 float(height))

    def as_array(self) -> np.ndarray:
        """The parameters as :func:`planner.flight._px4_kernel.fly_mission` takes them."""
        return np.array([*(getattr(self, name) for name in kernel.PARAMETERS), self.dt, self.land_alt1])


#: PX4's own defaults.
PX4_DEFAULTS = Px4Parameters()


# --- the trajectory's samples ---------------------------------------------------------------------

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


# --- a mission ------------------------------------------------------------------------------------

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
    start = max(params.COM_SPOOLUP_TIME - max(armed_s, 0.0), 0.0)
    flown, liftoff, takeoff, descent_start, touchdown, samples = kernel.fly_mission(
        params.as_array(), pts - origin, np.array([params.cruise(speed) for speed in speeds]),
        np.array([params.NAV_ACC_RAD if r is None else float(r) for r in radii]), np.array(holds), float(start))
    reached = [0.0, takeoff, *(float(flown[k]) + holds[k] for k in range(2, n - 1))]
    landed = touchdown + params.LNDMC_TRIG_TIME
    reached.append(landed)
    track = Track([(0.0, _Sampled(samples[:, 0], samples[:, 1:4] + origin, samples[:, 4:7], samples[:, 7]))])
    legs = (takeoff - liftoff, *(b - a for a, b in zip(reached[1:-2], reached[2:-1])), touchdown - descent_start)
    zeros = (0.0,) * len(reached)
    return AutopilotFlight(tuple(reached), tuple(reached), tuple(reached), zeros, legs, liftoff, takeoff,
                           descent_start, touchdown, landed, landed + params.COM_DISARM_LAND, track)
