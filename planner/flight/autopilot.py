"""What ArduCopter's AUTO mode flies: crisp waypoint, takeoff and landing times from its own code.

The flight model of :mod:`planner.flight.model` flies every airway at the commanded speed and every
column at a constant rate. A real ArduCopter (issue 22: V4.7.0-dev SITL, ArduPilot master of 2 May
2025) accelerates, blends corners, stops before a landing and waits for its land detector, and takes
1.10-1.29x as long. This module is a crisp model of that autopilot, derived from the firmware's
navigation code and default parameters (files relative to the ArduPilot repository; names of the
2025 tree, where ``_NED_m`` / ``_cm`` suffixes differ between versions the older spelling is noted):

Waypoint legs (``libraries/AC_WPNav/AC_WPNav.cpp``, ``libraries/AP_Math/SCurve.cpp``)
------------------------------------------------------------------------------------
* Every leg between two mission waypoints is an :class:`SCurve` built by
  ``SCurve::calculate_track`` (called from ``AC_WPNav::set_wp_destination`` and, for the leg after
  it, ``AC_WPNav::set_wp_destination_next``): the target starts and ends the leg at rest
  (``SCurve::add_segments``: 7 jerk segments accelerating, a constant-speed segment, 7 mirrored ones
  decelerating), the jerk of each ramp a raised cosine (``SCurve::calc_javp_for_segment_incr_jerk``),
  the segment times from ``SCurve::calculate_path`` (ported here line by line, :func:`calculate_path`)
  on half the leg's length.
* Limits along a leg: speed and acceleration are ``kinematic_limit`` (``libraries/AP_Math/control.cpp``)
  of the leg's direction with the horizontal and vertical limits: ``WPNAV_SPEED`` (or the mission's
  ``DO_CHANGE_SPEED``), ``WPNAV_SPEED_UP`` / ``WPNAV_SPEED_DN``, ``WPNAV_ACCEL`` / ``WPNAV_ACCEL_Z``.
  Jerk is ``WPNAV_JERK`` (not ``PSC_JERK_XY``), lowered to ``min(ATC_RATE_R_MAX, ATC_RATE_P_MAX) * g``
  where those are set; snap is ``WPNAV_JERK * pi / (2 * max(ATC_INPUT_TC, 0.1))``, lowered to
  ``min(ATC_ACCEL_R_MAX, ATC_ACCEL_P_MAX) * g``, then halved (``AC_WPNav::calc_scurve_jerk_and_snap``).
  With the defaults: 1 m/s^3 and 5.24 m/s^4, so every ramp of acceleration starts and ends over
  ``tj = 0.3 s`` and a leg needs 68 m to reach 10 m/s (6.8 s from rest): a 10 m leg peaks at 2.75 m/s
  and takes 7.26 s alone.
* Corners (``SCurve::advance_target_along_track``): when the next item is a waypoint without delay
  (``ModeAuto::set_next_wp``, mode_auto.cpp) the waypoint is "fast" and the next leg may start
  while this one decelerates: at the first moment this leg is decelerating, its remaining time ``r``
  is at most the next leg's acceleration time, and at the "turn mid point" (this leg ``r/2`` before
  its end plus the next leg ``r/2`` after its start) the superposed target is within ``WPNAV_RADIUS``
  of the waypoint, slower than the lower of the two legs' speed limits (``SCurve::get_speed_along_track``
  is the leg's ``vel_max``), its horizontal acceleration below ``WPNAV_ACCEL_C`` (0: twice
  ``WPNAV_ACCEL``, ``AC_WPNav::get_corner_acceleration_mss``) and its vertical one below
  ``WPNAV_ACCEL_Z``. The two profiles then run superposed for ``r``; the waypoint is passed
  (``MISSION_ITEM_REACHED``, ``ModeAuto::verify_nav_wp``) when the next leg has run as long as this
  one still has to, ``r/2`` before this leg's end. A straight continuation merges into constant speed;
  a sharp corner between long legs overlaps less (position or speed bound), so its speed at the
  corner is lower. :func:`corner_overlap` finds ``r`` by scanning as the firmware does, one main loop
  step (``SCHED_LOOP_RATE``) at a time, and refines the step by bisection.
* Stops: the last waypoint before ``NAV_LAND`` (``ModeAuto::set_next_wp`` stops for land, takeoff, RTL
  and unknown commands), a waypoint with a delay (``param1``: ``ModeAuto::verify_nav_wp`` waits
  ``loiter_time_max`` seconds after reaching it) and the first waypoint after the takeoff (the waypoint
  controller is started from rest, ``ModeAuto::wp_start`` -> ``AC_WPNav::wp_and_spline_init``). A
  stop is reached when the leg's profile ends (and the vehicle is within ``WPNAV_RADIUS``,
  ``AC_WPNav::advance_wp_target_along_track``). A zero-length leg (a repeated waypoint) ends at once
  but blends with nothing (its ``vel_max`` is 0), so it is a stop too. The waypoint's own acceptance
  radius (``param2``) is not used by Copter.
* ``DO_CHANGE_SPEED``: ``AP_Mission::advance_current_nav_cmd`` starts the DO command between two
  NAV commands when the first completes, before the next starts; ``ModeAuto::do_change_speed`` ->
  ``AC_WPNav::set_speed_NE_ms`` (``set_speed_xy``) sets the horizontal limit and re-plans the current
  and next legs (``update_track_with_speed_accel_limits`` -> ``SCurve::set_speed_max``); a speed sent
  during the takeoff is cached and applied when the waypoint controller starts
  (``desired_speed_override`` in ``ModeAuto::wp_start``, ArduPilot PR #25654). Here every leg flies
  the speed the caller gives it (``speeds_m_s``), as if the leg had been planned at that speed.

Takeoff (``ArduCopter/takeoff.cpp``, ``_AutoTakeoff::run``; ``Mode::auto_takeoff_run`` before)
--------------------------------------------------------------------------------------------
* Arming delay: for ``ARMING_DELAY_SEC`` (2 s, ArduCopter/config.h) after arming the motors have
  no interlock (``Copter::motors_output``: ``ap.in_arming_delay``, set by ``AP_Arming_Copter::arm``),
  so ``AP_MotorsMulticopter::output_logic`` holds them SHUT_DOWN, spin-up ratio 0.
* Spool-up: then ``output_logic`` ramps the spin-up ratio to 1 at ``1 / MOT_SPOOL_TIME`` per second
  from where it is; armed on the ground it sits at ``MOT_SPIN_ARM / MOT_SPIN_MIN`` (GROUND_IDLE),
  reached ``MOT_SPOOL_TIME`` times that after the arming delay. SPOOLING_UP then ends at once (the
  throttle demand was relaxed to 0).
* Liftoff: the vehicle stays landed while the throttle rises by ``1 / TKOFF_SLEW_TIME`` per second
  from 0, until its vertical acceleration reaches half ``WPNAV_ACCEL_Z`` (or the throttle 0.9). With
  thrust proportional to the (linearised) throttle that is ``MOT_THST_HOVER * (1 + 0.5 a_z / g)``.
* Climb: ``AC_PosControl::input_pos_vel_accel_z`` shapes the altitude target with
  ``shape_pos_vel_accel`` (control.cpp): a square-root position controller braking at half the
  acceleration (``accel_tc_max = 0.5 * accel``, ``KPv = 0.5 * jerk / accel``) feeding a jerk-limited
  velocity shaper, limits ``WPNAV_SPEED_UP``, ``WPNAV_ACCEL_Z`` and ``PSC_JERK_Z`` (lowered to
  ``min(g, a_z) * 2 pi * PSC_ACCZ_FLTE / 5``, ``AC_PosControl::set_max_speed_accel_z``). The takeoff
  is complete (``NAV_TAKEOFF`` reached) when the target is within the stopping distance of a tenth of
  the climb speed below the altitude and climbs slower than a tenth of ``WPNAV_SPEED_UP`` (older
  trees: 90 % of the climb and that speed; 0.05 s sooner). These shapers are stepped here at the
  main loop rate, as the firmware runs them (:func:`climb_time`), the climb starting from rest.
* The first waypoint leg starts where the takeoff completed, a few centimetres below its altitude
  (``ModeAuto::wp_start``: ``auto_takeoff.get_completion_pos`` is the waypoint controller's origin),
  so a first waypoint straight above home (the takeoff point again) is a short climb from rest, not
  reached at once.

Landing (``ModeAuto::do_land``, ``Mode::land_run_vertical_control`` in mode.cpp, land_detector.cpp)
-----------------------------------------------------------------------------------------------
* ``NAV_LAND`` with a position first flies there at the current altitude (a stop leg), then
  descends: the demanded climb rate is ``sqrt_controller(max(LAND_ALT_LOW, 1 m) - height,
  PSC_POSZ_P, WPNAV_ACCEL_Z)`` held between ``LAND_SPEED_HIGH`` (0: ``WPNAV_SPEED_DN``) and
  ``LAND_SPEED``, shaped by ``AC_PosControl::input_vel_accel_z`` (``shape_vel_accel``, ``PSC_JERK_Z``);
  stepped at the loop rate to the ground (:func:`descent_time`): 1.5 m/s down to about 11.6 m, then
  0.5 m/s from 10.5 m.
* Landed: ``Copter::update_land_detector`` needs its conditions for ``LAND_DETECTOR_TRIGGER_SEC``
  (1 s, ArduCopter/config.h) after touchdown; then ``ModeAuto::verify_land`` waits for the motors to
  spool down to GROUND_IDLE (``MOT_SPOOL_TIM_DN``, 0: ``MOT_SPOOL_TIME``) and disarms.

Where the target is (:class:`Track`, ``AutopilotFlight.track``)
---------------------------------------------------------------
Between the reach times the position target moves as the same profiles move it: each leg's S-curve
(``SCurve.along``, the acceleration mirrored for the deceleration) from its start, two legs superposed
during a blend, the takeoff's and the landing's vertical shapers as stepped at the loop rate. The
simulated vehicles of ``sitl_stubs`` fly this; :func:`fly_home` is the same from a hover through
waypoints to a landing (the failsafe returns).

Not modelled: the vehicle is taken to follow its position target exactly (the firmware slows the
target when the vehicle lags: ``_track_dt_scalar`` in ``advance_wp_target_along_track``); the time
after touchdown until the throttle reaches its lower limit (the land detector's first condition);
the few centimetres the ``NAV_LAND`` approach leg climbs or sinks to the altitude the vehicle
actually has (``ModeAuto::shift_alt_to_current_alt``: 1-3 cm take 1.1-1.5 s); wind; terrain
following; a ``DO_CHANGE_SPEED`` that lands while the next leg has already begun (it is re-planned
mid-way by ``SCurve::set_speed_max``); and float32 rounding where a condition compares a value that
sits exactly on its limit (an acceleration plateau against ``WPNAV_ACCEL_Z``), taken here as failing
the strict comparison.

Monotonicity: the landing time, and ``latest_s`` / ``earliest_s`` of every waypoint, do not decrease
when any leg gets longer, so fuzzy bounds may be taken at α-cut ends. The ``MISSION_ITEM_REACHED``
time itself (``reached_s``) lies between them, but it can come *earlier* when the leg after the
waypoint gets longer: a longer next leg accelerates longer, so the blend may start sooner.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from numbers import Real
from typing import ClassVar

import numpy as np

from planner.errors import FlightModelError
from planner.flight._scurve_kernels import CONST, DEC, INC, accel_states, corner_start, segment_state
from planner.flight.parameters import ParameterSet

__all__ = ["NavParameters", "DEFAULTS", "SITL_DEFAULTS", "SCurve", "calculate_path", "kinematic_limit", "leg_scurve",
           "corner_overlap", "sqrt_controller", "stopping_distance", "climb_time", "takeoff_completed_height",
           "descent_time", "spool_up_time", "liftoff_time", "AutopilotFlight", "LandingFlight", "Track", "fly_path",
           "fly_home", "check_path", "check_holds", "leg_speeds", "GRAVITY", "LAND_DETECTOR_TRIGGER_SEC", "ARMING_DELAY_SEC"]

#: m/s^2, ``GRAVITY_MSS`` of libraries/AP_Math/definitions.h.
GRAVITY = 9.80665
#: s, ArduCopter/config.h: how long the land detector's conditions must hold.
LAND_DETECTOR_TRIGGER_SEC = 1.0
#: s, ArduCopter/config.h: how long after arming the motors stay shut down (``Copter::motors_output``).
ARMING_DELAY_SEC = 2.0
#: ``WPNAV_ACCELERATION_MS`` (AC_WPNav.h), used when ``WPNAV_ACCEL`` is not positive.
_WPNAV_ACCELERATION_DEFAULT = 2.5
#: ``SCurve::calculate_path`` ramps jerk over at least this (``MAX(ATC_INPUT_TC, 0.1)``).
_INPUT_TC_MIN = 0.1
#: takeoff.cpp: the liftoff throttle cap, and the fraction of the climb speed that completes it.
_TAKEOFF_THROTTLE_MAX = 0.9
_TAKEOFF_VEL_FRACTION = 0.1
#: relative tolerance of comparisons that stand for the firmware's float equality tests.
_EPS = 1e-9


@dataclass(frozen=True, slots=True)
class NavParameters(ParameterSet):
    """The parameters AUTO's timing depends on, by their ArduCopter names and in their units.

    Defaults are the firmware's (``var_info`` tables: AC_WPNav.cpp, AC_PosControl.cpp,
    AC_AttitudeControl.cpp, AP_MotorsMulticopter.cpp, ArduCopter/Parameters.cpp); the SITL's
    ``copter.parm`` changes only ``MOT_THST_HOVER`` of these (:data:`SITL_DEFAULTS`). Zero keeps the
    firmware's meaning where it has one: ``WPNAV_ACCEL`` 0 is 250 cm/s/s, ``WPNAV_ACCEL_C`` 0 twice
    ``WPNAV_ACCEL``, ``WPNAV_JERK`` 0 ``WPNAV_ACCEL``, ``LAND_SPEED_HIGH`` 0 ``WPNAV_SPEED_DN``,
    ``MOT_SPOOL_TIM_DN`` 0 ``MOT_SPOOL_TIME``, the ``ATC_*_MAX`` and ``PSC_ACCZ_FLT*`` 0 no limit.
    """

    WPNAV_SPEED: float = 1000.0        # cm/s, horizontal speed between waypoints
    WPNAV_RADIUS: float = 200.0        # cm, waypoint radius
    WPNAV_SPEED_UP: float = 250.0      # cm/s, climb speed (also the takeoff's)
    WPNAV_SPEED_DN: float = 150.0      # cm/s, descent speed (also the landing's first stage)
    WPNAV_ACCEL: float = 250.0         # cm/s/s, horizontal acceleration
    WPNAV_ACCEL_Z: float = 100.0       # cm/s/s, vertical acceleration
    WPNAV_ACCEL_C: float = 0.0         # cm/s/s, corner acceleration (0: 2 x WPNAV_ACCEL)
    WPNAV_JERK: float = 1.0            # m/s/s/s, S-curve jerk
    PSC_JERK_XY: float = 5.0           # m/s/s/s, horizontal shaping jerk (not used by waypoint legs)
    PSC_JERK_Z: float = 5.0            # m/s/s/s, vertical shaping jerk (takeoff, landing)
    PSC_POSZ_P: float = 1.0            # 1/s, vertical position gain (landing's sqrt controller)
    PSC_ACCZ_FLTE: float = 20.0        # Hz, vertical accel error filter (caps the vertical jerk)
    PSC_ACCZ_FLTT: float = 0.0         # Hz, vertical accel target filter (caps the vertical jerk)
    ATC_INPUT_TC: float = 0.15         # s, attitude input time constant (S-curve snap)
    ATC_RATE_R_MAX: float = 0.0        # deg/s, roll rate limit (0: none; caps the S-curve jerk)
    ATC_RATE_P_MAX: float = 0.0        # deg/s, pitch rate limit
    ATC_ACCEL_R_MAX: float = 110000.0  # cdeg/s/s, roll acceleration limit (caps the S-curve snap)
    ATC_ACCEL_P_MAX: float = 110000.0  # cdeg/s/s, pitch acceleration limit
    LAND_SPEED: float = 50.0           # cm/s, final landing speed
    LAND_SPEED_HIGH: float = 0.0       # cm/s, first-stage landing speed (0: WPNAV_SPEED_DN)
    LAND_ALT_LOW: float = 1000.0       # cm, height of the switch to LAND_SPEED
    MOT_SPOOL_TIME: float = 0.5        # s, spool-up time
    MOT_SPOOL_TIM_DN: float = 0.0      # s, spool-down time (0: MOT_SPOOL_TIME)
    MOT_SPIN_ARM: float = 0.10         # throttle ratio spun when armed
    MOT_SPIN_MIN: float = 0.15         # throttle ratio of the minimum thrust
    MOT_THST_HOVER: float = 0.35       # thrust to hover (learnt in flight; copter.parm: 0.39)
    TKOFF_SLEW_TIME: float = 2.0       # s, takeoff throttle slew from 0 to 1
    SCHED_LOOP_RATE: float = 400.0     # Hz, main loop rate

    ZERO_ALLOWED: ClassVar[frozenset[str]] = frozenset({
        "WPNAV_ACCEL", "WPNAV_ACCEL_C", "WPNAV_JERK", "PSC_ACCZ_FLTE", "PSC_ACCZ_FLTT", "ATC_RATE_R_MAX",
        "ATC_RATE_P_MAX", "ATC_ACCEL_R_MAX", "ATC_ACCEL_P_MAX", "LAND_SPEED_HIGH", "LAND_ALT_LOW", "MOT_SPOOL_TIM_DN",
        "MOT_SPIN_ARM"})

    def __post_init__(self) -> None:
        self.check_fields()
        if self.MOT_SPIN_ARM > self.MOT_SPIN_MIN:
            raise FlightModelError(f"MOT_SPIN_ARM {self.MOT_SPIN_ARM!r} is above MOT_SPIN_MIN {self.MOT_SPIN_MIN!r} "
                                   "(ArduCopter refuses to arm)")
        for name in ("MOT_SPIN_ARM", "MOT_SPIN_MIN", "MOT_THST_HOVER"):
            if getattr(self, name) >= 1.0:
                raise FlightModelError(f"{name} must be below 1, got {getattr(self, name)!r}")

    # --- the firmware's derived limits, SI units ---------------------------------------------
    @property
    def speed_xy(self) -> float:
        """m/s, ``AC_WPNav::get_default_speed_NE_ms``."""
        return self.WPNAV_SPEED * 0.01

    @property
    def radius(self) -> float:
        """m, ``WPNAV_RADIUS`` (at least 5 cm, ``AC_WPNav::wp_and_spline_init``)."""
        return max(self.WPNAV_RADIUS, 5.0) * 0.01

    @property
    def speed_up(self) -> float:
        return self.WPNAV_SPEED_UP * 0.01

    @property
    def speed_down(self) -> float:
        return self.WPNAV_SPEED_DN * 0.01

    @property
    def accel_xy(self) -> float:
        """m/s/s, ``AC_WPNav::get_wp_acceleration_mss``."""
        return self.WPNAV_ACCEL * 0.01 if self.WPNAV_ACCEL > 0 else _WPNAV_ACCELERATION_DEFAULT

    @property
    def accel_z(self) -> float:
        return self.WPNAV_ACCEL_Z * 0.01

    @property
    def accel_corner(self) -> float:
        """m/s/s, ``AC_WPNav::get_corner_acceleration_mss``."""
        return self.WPNAV_ACCEL_C * 0.01 if self.WPNAV_ACCEL_C > 0 else 2.0 * self.accel_xy

    @property
    def scurve_jerk(self) -> float:
        """m/s^3, ``AC_WPNav::calc_scurve_jerk_and_snap`` (``WPNAV_JERK`` 0 is ``WPNAV_ACCEL``)."""
        wp_jerk = self.WPNAV_JERK if self.WPNAV_JERK > 0 else self.accel_xy
        rate = min(self.ATC_RATE_R_MAX, self.ATC_RATE_P_MAX)
        return wp_jerk if rate <= 0 else min(math.radians(rate) * GRAVITY, wp_jerk)

    @property
    def scurve_snap(self) -> float:
        """m/s^4, ``AC_WPNav::calc_scurve_jerk_and_snap``."""
        snap = self.scurve_jerk * math.pi / (2.0 * max(self.ATC_INPUT_TC, _INPUT_TC_MIN))
        accel = min(self.ATC_ACCEL_R_MAX, self.ATC_ACCEL_P_MAX)
        if accel > 0:
            snap = min(snap, math.radians(accel * 0.01) * GRAVITY)
        return 0.5 * snap

    @property
    def jerk_z(self) -> float:
        """m/s^3, the vertical shaping jerk of ``AC_PosControl::set_max_speed_accel_z``."""
        jerk = self.PSC_JERK_Z
        for hz in (self.PSC_ACCZ_FLTT, self.PSC_ACCZ_FLTE):
            if hz > 0:
                jerk = min(jerk, min(GRAVITY, self.accel_z) * 2.0 * math.pi * hz / 5.0)
        return jerk

    @property
    def land_speed(self) -> float:
        return self.LAND_SPEED * 0.01

    @property
    def land_speed_high(self) -> float:
        """m/s, the first stage: ``LAND_SPEED_HIGH`` or ``WPNAV_SPEED_DN``, never below ``LAND_SPEED``."""
        high = self.LAND_SPEED_HIGH * 0.01 if self.LAND_SPEED_HIGH > 0 else self.speed_down
        return max(high, self.land_speed)

    @property
    def land_alt_low(self) -> float:
        """m, ``MAX(LAND_ALT_LOW, 100 cm)`` of ``Mode::land_run_vertical_control``."""
        return max(self.LAND_ALT_LOW, 100.0) * 0.01

    @property
    def spool_down(self) -> float:
        return self.MOT_SPOOL_TIM_DN if self.MOT_SPOOL_TIM_DN > 0 else max(self.MOT_SPOOL_TIME, 0.05)

    @property
    def dt(self) -> float:
        """s, one main loop step (``G_Dt``)."""
        return 1.0 / self.SCHED_LOOP_RATE


#: ArduCopter's own defaults.
DEFAULTS = NavParameters()
#: The defaults with what the SITL's copter.parm (/work/shared/sitl) changes: ``MOT_THST_HOVER 0.39``.
SITL_DEFAULTS = NavParameters(MOT_THST_HOVER=0.39)


# --- the S-curve ------------------------------------------------------------------------------

def kinematic_limit(direction: Sequence[float], max_xy: float, max_up: float, max_down: float) -> float:
    """The largest speed (or acceleration) along ``direction`` whose horizontal part stays within
    ``max_xy`` and vertical part within ``max_up`` / ``max_down`` (``kinematic_limit``, control.cpp)."""
    x, y, z = (float(c) for c in direction)
    norm = math.sqrt(x * x + y * y + z * z)
    if norm == 0 or max_xy == 0 or max_up == 0 or max_down == 0:
        return 0.0
    xy = math.hypot(x, y) / norm
    z /= norm
    if xy == 0:
        return max_up if z > 0 else max_down
    if z == 0:
        return max_xy
    limit = max_up if z > 0 else max_down
    if abs(z / xy) < limit / max_xy:
        return max_xy / xy
    return abs(limit / z)


def calculate_path(snap: float, jerk: float, v0: float, accel: float, vel: float, length: float
                   ) -> tuple[float, float, float, float, float]:
    """``SCurve::calculate_path``: ``(Jm, tj, t2, t4, t6)`` of the jerk profile that goes from speed
    ``v0`` towards ``vel`` within ``length`` under the snap, jerk and acceleration limits (zeros when
    there is no speed change), branch by branch as the firmware computes them."""
    zero = (0.0, 0.0, 0.0, 0.0, 0.0)
    if not (snap > 0 and jerk > 0 and accel > 0 and vel > 0 and length > 0) or v0 >= vel:
        return zero
    sm, jm, am, vm, length_ = snap, jerk, accel, vel, length
    tj = jm * math.pi / (2.0 * sm)
    at = min(am, (vm - v0) / (2.0 * tj), (length_ - 4.0 * v0 * tj) / (4.0 * tj * tj))
    if at <= 0:
        return zero

    def t4_of(am: float, jm: float, tj: float) -> float:
        root = _safe_sqrt(am ** 4 / 4 + jm * jm * v0 * v0 + am * am * jm * jm * tj * tj / 4 + am * jm * jm * length_ * 2
                          - am * am * jm * v0 + am ** 3 * jm * tj / 2 - am * jm * jm * v0 * tj)
        base = -1.5 * am * am - jm * v0 - 1.5 * am * jm * tj
        t4 = min(-(v0 - vm + am * tj + am * am / jm) / am, max((base + root) / (am * jm), (base - root) / (am * jm)))
        return max(t4, 0.0)

    if abs(at) < jm * tj:
        if v0 == 0:
            tj = min(tj, (length_ * math.pi / (8.0 * sm)) ** 0.25, (vm * math.pi / (4.0 * sm)) ** (1.0 / 3.0),
                     _safe_sqrt(am * math.pi / (2.0 * sm)))
            jm = 2.0 * sm * tj / math.pi
            am = jm * tj
        else:
            am = at
            jm = am / tj
        if vm <= v0 + 2.0 * am * tj or length_ <= 4.0 * v0 * tj + 4.0 * am * tj * tj:
            t2 = t4 = t6 = 0.0
        else:
            t2, t4, t6 = 0.0, t4_of(am, jm, tj), 0.0
    else:
        if (vm < v0 + am * tj + am * am / jm
                or length_ < (am ** 3 + am * jm * (2.0 * v0 + 2.0 * am * tj)) / (jm * jm) + 2.0 * v0 * tj + am * tj * tj):
            s = _safe_sqrt((4.0 * (vm - v0) + jm * tj * tj) / jm)
            by_speed = max(-0.5 * jm * (tj + s), -0.5 * jm * (tj - s))
            q = (-(jm * jm) * length_ / 2 + jm ** 3 * tj ** 3 * 8 / 27 - jm * tj * (jm * jm * tj * tj + 2 * jm * v0) / 3
                 + jm * jm * v0 * tj)
            p = jm * jm * tj * tj / 9 - jm * v0 * 2 / 3
            c = _safe_sqrt(q * q - p ** 3) - q
            cube = c ** (1.0 / 3.0) if c > 0 else 0.0
            by_length = -2.0 / 3.0 * jm * tj + (p / cube if cube > 0 else 0.0) + cube
            am = min(am, by_speed, by_length)
            t2, t4 = am / jm - tj, 0.0
            t6 = t2
        else:
            t2 = am / jm - tj
            t4 = t4_of(am, jm, tj)
            t6 = t2
    out = (jm, tj, t2, t4, t6)
    if not all(math.isfinite(v) and v >= 0 for v in out):
        return zero
    return out


def _safe_sqrt(x: float) -> float:
    return math.sqrt(x) if x > 0 else 0.0


class SCurve:
    """One leg of ``SCurve::calculate_track`` from rest to rest: ``length`` m at most ``vel_max``,
    ``accel_max``, ``jerk`` and ``snap`` (the accelerations and jerks already projected by
    :func:`kinematic_limit` where the leg is not horizontal).

    ``accel_time`` (``time_accel_end``) is the acceleration phase, mirrored by the deceleration
    (``time_decel_start`` is ``duration - accel_time``); ``peak_speed`` is the speed between them.
    :meth:`accel_state` gives distance, speed and acceleration ``s`` seconds after the start, which
    are also those ``s`` seconds before the end (distance to go, speed, deceleration).
    """

    __slots__ = ("length", "vel_max", "accel_max", "jm", "tj", "t2", "t4", "t6", "accel_time", "cruise_time",
                 "duration", "peak_speed", "accel_distance", "_kinds", "_spans", "_jerks", "_starts")

    def __init__(self, length: float, vel_max: float, accel_max: float, jerk: float, snap: float) -> None:
        self.length, self.vel_max, self.accel_max = float(length), float(vel_max), float(accel_max)
        if self.length <= 0 or vel_max <= 0 or accel_max <= 0:     # a zero-length track: SCurve::init
            self.jm = self.tj = self.t2 = self.t4 = self.t6 = 0.0
            self.accel_time = self.cruise_time = self.duration = self.peak_speed = self.accel_distance = 0.0
            self.vel_max = 0.0 if self.length <= 0 else self.vel_max
            self._kinds, self._spans, self._jerks = np.zeros(0, np.int64), np.zeros(0), np.zeros(0)
            self._starts = np.zeros((1, 4))
            return
        jm, tj, t2, t4, t6 = calculate_path(snap, jerk, 0.0, accel_max, vel_max, 0.5 * self.length)
        if jm <= 0:
            raise FlightModelError(f"S-curve of a {length:g} m leg has no solution (speed {vel_max:g}, "
                                   f"acceleration {accel_max:g}, jerk {jerk:g}, snap {snap:g})")
        self.jm, self.tj, self.t2, self.t4, self.t6 = jm, tj, t2, t4, t6
        self._kinds = np.array([INC, CONST, DEC, CONST, INC, CONST, DEC])
        self._spans = np.array([tj, t2, tj, t4, tj, t6, tj])
        self._jerks = np.array([jm, jm, jm, 0.0, -jm, -jm, -jm])
        starts = [(0.0, 0.0, 0.0, 0.0)]                         # (time, accel, speed, distance)
        for kind, span, j in zip(self._kinds.tolist(), self._spans.tolist(), self._jerks.tolist()):
            starts.append(_segment_end(starts[-1], kind, span, j))
        self._starts = np.array(starts)
        self.accel_time, _, self.peak_speed, self.accel_distance = starts[-1]
        # SCurve::add_segments: the constant-speed segment fills what the two phases leave
        self.cruise_time = max(0.0, (self.length - 2.0 * self.accel_distance) / self.peak_speed)
        self.duration = 2.0 * self.accel_time + self.cruise_time

    def accel_state(self, s: np.ndarray | float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Distance, speed and acceleration ``s`` seconds into the leg (clipped to the acceleration
        phase's end, after which it cruises)."""
        return accel_states(np.atleast_1d(np.asarray(s, dtype=float)), *self.arrays)

    @property
    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Its segments as :mod:`planner.flight._scurve_kernels` takes them: kinds, spans, jerks, starts."""
        return self._kinds, self._spans, self._jerks, self._starts

    def along(self, s: float) -> tuple[float, float]:
        """Distance along the leg and speed ``s`` seconds after its start, anywhere on the leg: the
        acceleration, the cruise, and the deceleration (the acceleration mirrored); before the start
        at rest at 0, after the end at rest at ``length``."""
        if s >= self.duration:
            return self.length, 0.0
        if s <= 0:
            return 0.0, 0.0
        mirrored = s > self.duration - self.accel_time
        dist, speed, _ = self.accel_state(self.duration - s if mirrored else s)
        return (self.length - float(dist[0]) if mirrored else float(dist[0])), float(speed[0])


def _segment_end(start: tuple[float, float, float, float], kind: int, span: float, j: float
                 ) -> tuple[float, float, float, float]:
    """The state at the end of one segment: ``SCurve::add_segment_const_jerk`` / ``_incr_jerk`` / ``_decr_jerk``."""
    t, a, v, p = start
    if span <= 0:
        return start
    d, vv, aa = segment_state(kind, span, j, a, v, p, span)
    return t + span, float(aa), float(vv), float(d)


def leg_scurve(delta: Sequence[float], speed_xy: float, params: NavParameters) -> SCurve:
    """The :class:`SCurve` of a leg ``delta`` (m, x y z) commanded at ``speed_xy`` (``SCurve::generate_path``)."""
    length = math.sqrt(sum(float(c) ** 2 for c in delta))
    vel = kinematic_limit(delta, speed_xy, params.speed_up, params.speed_down)
    acc = kinematic_limit(delta, params.accel_xy, params.accel_z, params.accel_z)
    return SCurve(length, vel, acc, params.scurve_jerk, params.scurve_snap)


def corner_overlap(this: SCurve, this_dir: Sequence[float], nxt: SCurve, next_dir: Sequence[float],
                   params: NavParameters = DEFAULTS) -> float:
    """How long (s) the next leg runs superposed on this one's deceleration at a fast waypoint.

    ``SCurve::advance_target_along_track``: at every main loop step once this leg decelerates and
    its remaining time ``r`` is at most the next leg's acceleration time, the turn mid point (this
    leg ``r/2`` before its end, the next ``r/2`` after its start) is checked; the first ``r`` that
    passes (the largest) starts the next leg. ``this_dir`` and ``next_dir`` are the legs' directions.
    """
    if this.duration <= 0 or nxt.duration <= 0:
        return 0.0
    below = 1.0 - _EPS                       # strict: a value exactly on its limit fails
    limits = np.array([params.radius * below, min(this.vel_max, nxt.vel_max) * below, params.accel_corner * below,
                       params.accel_z * below])
    return corner_start(min(this.accel_time, nxt.accel_time), params.dt, this.arrays, nxt.arrays, _unit(this_dir),
                        _unit(next_dir), limits)


def _unit(v: Sequence[float]) -> np.ndarray:
    arr = np.asarray(v, dtype=float)
    norm = float(np.linalg.norm(arr))
    return arr / norm if norm > 0 else arr


# --- the vertical controller's shapers (control.cpp), stepped at the loop rate ------------------

def sqrt_controller(error: float, p: float, second_ord_lim: float, dt: float) -> float:
    """``sqrt_controller`` of control.cpp: the rate that closes ``error`` with gain ``p``, limited so
    that it can be stopped at ``second_ord_lim`` (square root beyond the linear region), and so that
    one step ``dt`` does not overshoot (0: no such limit)."""
    if second_ord_lim <= 0:
        rate = error * p
    elif p == 0:
        rate = math.copysign(math.sqrt(2.0 * second_ord_lim * abs(error)), error) if error else 0.0
    else:
        linear = second_ord_lim / (p * p)
        if error > linear:
            rate = math.sqrt(2.0 * second_ord_lim * (error - 0.5 * linear))
        elif error < -linear:
            rate = -math.sqrt(2.0 * second_ord_lim * (-error - 0.5 * linear))
        else:
            rate = error * p
    if dt > 0:
        bound = abs(error) / dt
        rate = max(-bound, min(bound, rate))
    return rate


def stopping_distance(velocity: float, p: float, accel_max: float) -> float:
    """``stopping_distance`` of control.cpp (``AC_PosControl::get_stopping_point_NE``): how far a target
    moving at ``velocity`` comes to rest under :func:`sqrt_controller` with ``p`` and ``accel_max``."""
    if accel_max > 0 and p == 0:
        return velocity * velocity / (2.0 * accel_max)
    if accel_max <= 0 and p != 0:
        return velocity / p
    if accel_max <= 0 and p == 0:
        return 0.0
    linear_velocity = accel_max / p
    if velocity < linear_velocity:
        return velocity / p
    return max(0.5 * accel_max / (p * p) + velocity * velocity / (2.0 * accel_max), 0.0)


def _shape_vel_accel(vel_in: float, vel: float, accel: float, accel_min: float, accel_max: float,
                     jerk: float, dt: float) -> float:
    """``shape_vel_accel`` (control.cpp, no input acceleration, total limited): the next acceleration."""
    error = vel_in - vel
    kpa = jerk / accel_max if error > 0 else jerk / -accel_min
    target = max(accel_min, min(accel_max, sqrt_controller(error, kpa, jerk, dt)))
    return accel + max(-jerk * dt, min(jerk * dt, target - accel))


def _shape_pos_vel_accel(pos_in: float, pos: float, vel: float, accel: float, vel_min: float, vel_max: float,
                         accel_min: float, accel_max: float, jerk: float, dt: float) -> float:
    """``shape_pos_vel_accel`` (control.cpp, no input velocity, total limited): the next acceleration."""
    error = pos_in - pos
    if error > 0:
        accel_tc, kpv = -0.5 * accel_min, 0.5 * jerk / -accel_min
    else:
        accel_tc, kpv = 0.5 * accel_max, 0.5 * jerk / accel_max
    vel_target = max(vel_min, min(vel_max, sqrt_controller(error, kpv, accel_tc, dt)))
    return _shape_vel_accel(vel_target, vel, accel, accel_min, accel_max, jerk, dt)


class _Profile:
    """A vertical target as the firmware steps it: heights ``z`` (m) and vertical speeds ``v`` (m/s) at
    times ``t`` (s from its start), linear between samples and held after the last."""

    __slots__ = ("t", "z", "v")

    def __init__(self, t: np.ndarray, z: np.ndarray, v: np.ndarray) -> None:
        self.t, self.z, self.v = t, z, v

    @classmethod
    def stepped(cls, first: tuple[float, float], trace: Sequence[tuple[float, float]], dt: float) -> _Profile:
        """From the state at the start, then one ``(z, v)`` per loop step ``dt``."""
        samples = np.array([first, *trace], dtype=float)
        return cls(np.arange(len(samples)) * dt, samples[:, 0], samples[:, 1])

    def shifted(self, dz: float) -> _Profile:
        return _Profile(self.t, self.z + dz, self.v)

    def then(self, other: _Profile, at: float, dz: float) -> _Profile:
        """This profile, then ``other`` raised by ``dz`` from ``at`` s (constant speed between them)."""
        return _Profile(np.concatenate([self.t, other.t + at]), np.concatenate([self.z, other.z + dz]),
                        np.concatenate([self.v, other.v]))

    def at(self, s: float) -> tuple[float, float]:
        return float(np.interp(s, self.t, self.z)), float(np.interp(s, self.t, self.v))


def _climb_run(height: float, params: NavParameters, pos: float = 0.0, vel: float = 0.0, accel: float = 0.0,
               limit_s: float | None = None, trace: list | None = None) -> tuple[float, float, float, float]:
    """Step the takeoff's altitude target towards ``height`` from ``(pos, vel, accel)``: the time it
    completes, or the state after ``limit_s`` seconds (``(t, pos, vel, accel)``); ``trace`` gets
    ``(pos, vel)`` after every step."""
    dt, up, down, a, j = params.dt, params.speed_up, params.speed_down, params.accel_z, params.jerk_z
    stop = 0.5 * (_TAKEOFF_VEL_FRACTION * up) ** 2 / a
    steps = 0
    while True:
        # AC_PosControl::input_pos_vel_accel_z: advance the target, then shape its acceleration
        pos += vel * dt + 0.5 * accel * dt * dt
        vel += accel * dt
        accel = _shape_pos_vel_accel(height, pos, vel, accel, -down, up, -a, a, j, dt)
        steps += 1
        if trace is not None:
            trace.append((pos, vel))
        if limit_s is not None:
            if steps * dt >= limit_s - 0.5 * dt:
                return steps * dt, pos, vel, accel
        elif pos >= height - stop and vel < _TAKEOFF_VEL_FRACTION * up:     # _AutoTakeoff::run: complete
            return steps * dt, pos, vel, accel


@lru_cache(maxsize=64)
def _climb_pieces(params: NavParameters) -> tuple[float, float, float, float, _Profile, _Profile]:
    """The climb cut where the target cruises at ``WPNAV_SPEED_UP``: ``(t_accel, height_accel,
    t_brake, height_brake)``, the acceleration from rest and the braking from cruise, and the two
    profiles (the braking's heights from where it starts)."""
    up = params.speed_up
    a, j = params.accel_z, params.jerk_z
    accel_s = 4.0 * (up / a + a / j) + 2.0              # ample for the velocity shaper's exponential tail
    accel_trace, brake_trace = [], []
    t_acc, h_acc, _, _ = _climb_run(1e9, params, limit_s=accel_s, trace=accel_trace)
    kpv, accel_tc = 0.5 * j / a, 0.5 * a
    brake = up * up / (2.0 * accel_tc) + 0.5 * accel_tc / (kpv * kpv) + up   # a second of margin
    t_brake, _, _, _ = _climb_run(brake, params, vel=up, trace=brake_trace)
    return (t_acc, h_acc, t_brake, brake, _Profile.stepped((0.0, 0.0), accel_trace, params.dt),
            _Profile.stepped((0.0, up), brake_trace, params.dt))


def climb_time(height: float, params: NavParameters = DEFAULTS) -> float:
    """Seconds from liftoff until ``NAV_TAKEOFF`` is complete, climbing ``height`` m.

    The firmware's shapers stepped at the loop rate (module docstring); a climb long enough to
    cruise is the acceleration from rest, the cruise, and the braking from cruise.
    """
    if height <= 0:
        return 0.0
    t_acc, h_acc, t_brake, brake, _, _ = _climb_pieces(params)
    cruise = height - h_acc - brake
    if cruise >= 0:
        return t_acc + cruise / params.speed_up + t_brake
    return _climb_run(height, params)[0]


def _climb_profile(height: float, params: NavParameters) -> _Profile:
    """The takeoff's altitude target above the ground, from liftoff to ``NAV_TAKEOFF`` complete, as
    :func:`climb_time` composes it."""
    t_acc, h_acc, _, brake, accel, braking = _climb_pieces(params)
    cruise = height - h_acc - brake
    if cruise >= 0:
        return accel.then(braking, t_acc + cruise / params.speed_up, height - brake)
    trace: list = []
    _climb_run(height, params, trace=trace)
    return _Profile.stepped((0.0, 0.0), trace, params.dt)


def takeoff_completed_height(height: float, params: NavParameters = DEFAULTS) -> float:
    """Where ``NAV_TAKEOFF`` to ``height`` m completes (m above the ground; its altitude target then, a
    few centimetres short: :func:`climb_time`'s end): the first waypoint leg's origin
    (``ModeAuto::wp_start``, ``auto_takeoff.get_completion_pos``)."""
    return float(_climb_profile(height, params).z[-1]) if height > 0 else 0.0


def _descent_run(params: NavParameters, pos: float, vel: float = 0.0, accel: float = 0.0,
                 limit_s: float | None = None, trace: list | None = None) -> tuple[float, float, float, float]:
    """Step the landing's altitude target from ``pos`` m above the ground to the ground, or for
    ``limit_s`` seconds: ``(t, pos, vel, accel)``; ``trace`` gets ``(pos, vel)`` after every step."""
    dt, a, j = params.dt, params.accel_z, params.jerk_z
    low, slow, fast = params.land_alt_low, params.land_speed, params.land_speed_high
    steps = 0
    while True:
        # Mode::land_run_vertical_control: the demanded climb rate from the height above ground
        rate = sqrt_controller(low - pos, params.PSC_POSZ_P, a, dt)
        rate = max(-fast, min(-slow, rate))
        # AC_PosControl::input_vel_accel_z (D_set_pos_target_from_climb_rate)
        pos += vel * dt + 0.5 * accel * dt * dt
        vel += accel * dt
        accel = _shape_vel_accel(rate, vel, accel, -a, a, j, dt)
        steps += 1
        if trace is not None:
            trace.append((pos, vel))
        if limit_s is not None:
            if steps * dt >= limit_s - 0.5 * dt:
                return steps * dt, pos, vel, accel
        elif pos <= 0.0:
            return steps * dt, pos, vel, accel


@lru_cache(maxsize=64)
def _descent_pieces(params: NavParameters) -> tuple[float, float, float, float, _Profile, _Profile]:
    """``(t_accel, drop_accel, t_final, height_final)``: the descent from rest to the first stage's
    speed, and the final descent from that speed at ``height_final`` m to the ground; and the two
    profiles (the first one's heights from where it starts, the final one's above the ground)."""
    fast, a, j = params.land_speed_high, params.accel_z, params.jerk_z
    accel_s = 4.0 * (fast / a + a / j) + 2.0
    start = 1e6
    accel_trace, final_trace = [], []
    t_acc, pos, _, _ = _descent_run(params, start, limit_s=accel_s, trace=accel_trace)
    # the first stage ends where the sqrt controller asks less than `fast`
    final = params.land_alt_low + 0.5 * a / params.PSC_POSZ_P ** 2 + fast * fast / (2.0 * a) + fast
    t_final, _, _, _ = _descent_run(params, final, vel=-fast, trace=final_trace)
    accel = _Profile.stepped((start, 0.0), accel_trace, params.dt)
    return (t_acc, start - pos, t_final, final, accel.shifted(-start),
            _Profile.stepped((final, -fast), final_trace, params.dt))


def descent_time(height: float, params: NavParameters = DEFAULTS) -> float:
    """Seconds from the start of ``NAV_LAND``'s descent, ``height`` m above the ground, to touchdown."""
    if height <= 0:
        return 0.0
    t_acc, drop, t_final, final, _, _ = _descent_pieces(params)
    cruise = height - drop - final
    if cruise >= 0:
        return t_acc + cruise / params.land_speed_high + t_final
    return _descent_run(params, float(height))[0]


def _descent_profile(height: float, params: NavParameters) -> _Profile:
    """The landing's altitude target above the ground, from ``height`` to touchdown, as
    :func:`descent_time` composes it."""
    t_acc, drop, _, final, accel, final_stage = _descent_pieces(params)
    cruise = height - drop - final
    if cruise >= 0:
        return accel.shifted(height).then(final_stage, t_acc + cruise / params.land_speed_high, 0.0)
    trace: list = []
    _descent_run(params, float(height), trace=trace)
    return _Profile.stepped((float(height), 0.0), trace, params.dt)


def spool_up_time(params: NavParameters = DEFAULTS, armed_s: float = math.inf) -> float:
    """Seconds from the takeoff command until the motors are THROTTLE_UNLIMITED, armed ``armed_s``
    before it: the rest of the arming delay (:data:`ARMING_DELAY_SEC`, motors shut down), then
    ``AP_MotorsMulticopter::output_logic``'s ramp (the spin-up ratio rises to
    ``MOT_SPIN_ARM / MOT_SPIN_MIN`` on the ground, then to 1, at ``1 / MOT_SPOOL_TIME`` per second)."""
    spool = max(params.MOT_SPOOL_TIME, 0.05)
    idle = params.MOT_SPIN_ARM / params.MOT_SPIN_MIN
    delay = max(ARMING_DELAY_SEC - max(armed_s, 0.0), 0.0)
    ratio = min(idle, max(armed_s - ARMING_DELAY_SEC, 0.0) / spool)
    return delay + (1.0 - ratio) * spool


def liftoff_time(params: NavParameters = DEFAULTS) -> float:
    """Seconds of the takeoff's throttle ramp until the vehicle accelerates up at half
    ``WPNAV_ACCEL_Z`` (takeoff.cpp), thrust taken as proportional to the throttle."""
    throttle = min(params.MOT_THST_HOVER * (1.0 + 0.5 * params.accel_z / GRAVITY), _TAKEOFF_THROTTLE_MAX)
    return throttle * params.TKOFF_SLEW_TIME


# --- where the target is ------------------------------------------------------------------------

class _Still:
    """At rest at ``position``, facing ``heading`` (degrees from north)."""

    __slots__ = ("position", "heading")

    def __init__(self, position: np.ndarray, heading: float) -> None:
        self.position, self.heading = np.asarray(position, dtype=float), heading

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray, float]:
        return self.position.copy(), np.zeros(3), self.heading


class _Column:
    """A climb or descent on the spot: ``profile`` from ``start`` s, its heights above ``base``."""

    __slots__ = ("base", "profile", "start", "heading")

    def __init__(self, base: np.ndarray, profile: _Profile, start: float, heading: float) -> None:
        self.base, self.profile, self.start, self.heading = np.asarray(base, dtype=float), profile, start, heading

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray, float]:
        z, v = self.profile.at(t - self.start)
        return self.base + (0.0, 0.0, max(z, 0.0)), np.array([0.0, 0.0, v]), self.heading


class _Legs:
    """Waypoint legs from ``origin``, leg ``k`` started at ``starts[k]``: each leg moves the target along
    its direction by its S-curve's distance (``SCurve::advance_target_along_track``: during a blend the
    next leg's position is added to this one's, so two legs at most run at once). The target faces
    the leg it flies (``WP_YAW_BEHAVIOR`` 2, the default: towards the next waypoint), a vertical leg
    keeping the heading before it."""

    __slots__ = ("legs", "units", "starts", "corners", "headings", "before")

    def __init__(self, origin: np.ndarray, legs: Sequence[SCurve], dirs: Sequence[np.ndarray],
                 starts: Sequence[float], heading: float) -> None:
        self.legs, self.starts = tuple(legs), tuple(starts)
        self.units = tuple(_unit(d) for d in dirs)
        corners = [np.asarray(origin, dtype=float)]
        headings, self.before = [], heading
        for leg, unit, d in zip(self.legs, self.units, dirs):
            corners.append(corners[-1] + unit * leg.length)
            if math.hypot(d[0], d[1]) > 1e-6:
                heading = math.degrees(math.atan2(d[0], d[1])) % 360.0
            headings.append(heading)
        self.corners, self.headings = tuple(corners), tuple(headings)

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray, float]:
        k = bisect.bisect_right(self.starts, t) - 1
        if k < 0:
            return self.corners[0].copy(), np.zeros(3), self.before
        first = max(k - 1, 0)
        position, velocity = self.corners[first].copy(), np.zeros(3)
        for i in range(first, k + 1):
            dist, speed = self.legs[i].along(t - self.starts[i])
            position += self.units[i] * dist
            velocity += self.units[i] * speed
        return position, velocity, self.headings[k]


class Track:
    """Where ArduCopter's position target is during a flight, ``t`` seconds from its start (the vehicle
    taken to follow its target exactly, as the times are): :meth:`at` gives the position (local
    metres ``x, y, z``, z up, as the path's points), the velocity (m/s) and the heading (degrees,
    clockwise from ``+y``). Between reach times the target moves as the legs' S-curves, the takeoff's
    climb and the landing's descent move it; before the start and after the end it rests."""

    __slots__ = ("_starts", "_pieces")

    def __init__(self, pieces: Sequence[tuple[float, object]]) -> None:
        self._starts = tuple(start for start, _ in pieces)
        self._pieces = tuple(piece for _, piece in pieces)

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray, float]:
        k = max(bisect.bisect_right(self._starts, t) - 1, 0)
        return self._pieces[k].at(t)

    def position(self, t: float) -> np.ndarray:
        return self.at(t)[0]


# --- a whole flight ---------------------------------------------------------------------------

@dataclass(frozen=True, slots=True)
class AutopilotFlight:
    """When ArduCopter flies a path, in seconds from the takeoff command (``MISSION_START``).

    Per point of the path: ``reached_s``, when the vehicle reports it reached (``MISSION_ITEM_REACHED``;
    the ground start is 0, the takeoff top when ``NAV_TAKEOFF`` completes, the landing point when
    the land detector says landed), bounded by ``earliest_s <= reached_s <= latest_s``, both
    non-decreasing in every leg length (at a fast waypoint: the end of the incoming leg's own profile
    and that less half its deceleration; elsewhere equal to ``reached_s``); ``overlap_s``, how long
    the legs on either side ran superposed (0 at a stop). ``leg_s`` is every airborne leg's own
    profile duration (the takeoff and descent columns included, each from its start). ``track`` is
    where the vehicle is at any time (:class:`Track`).
    """

    reached_s: tuple[float, ...]
    earliest_s: tuple[float, ...]
    latest_s: tuple[float, ...]
    overlap_s: tuple[float, ...]
    leg_s: tuple[float, ...]
    liftoff_s: float
    takeoff_s: float
    descent_start_s: float
    touchdown_s: float
    landed_s: float
    disarmed_s: float
    track: Track = field(compare=False, repr=False)

    @property
    def duration_s(self) -> float:
        """Takeoff command to landed (land detector)."""
        return self.landed_s


@dataclass(frozen=True, slots=True)
class LandingFlight:
    """When ArduCopter flies waypoints from a hover and lands after the last (:func:`fly_home`), in
    seconds from the first leg's start: ``reached_s`` per point (the first 0), the descent's start,
    the touchdown, the land detector's verdict, the disarm, and the :class:`Track`."""

    reached_s: tuple[float, ...]
    descent_start_s: float
    touchdown_s: float
    landed_s: float
    disarmed_s: float
    track: Track = field(compare=False, repr=False)


class _Legged:
    """Legs flown from rest at ``points[0]`` through ``points[1:]`` from ``start`` s: a leg ends blended
    into the next where ``fast[k]`` (and it holds nothing), else stopped and held ``holds[k]`` s. Per
    leg end: ``reached``, ``earliest``, ``latest`` and ``overlap`` (as :class:`AutopilotFlight`'s);
    ``legs``, their ``starts`` and ``end`` (when the last leg and its hold are over)."""

    def __init__(self, points: Sequence[np.ndarray], speeds: Sequence[float], holds: Sequence[float],
                 fast: Sequence[bool], params: NavParameters, start: float) -> None:
        origins, targets = points[:-1], points[1:]
        self.dirs = [np.asarray(b, dtype=float) - a for a, b in zip(origins, targets)]
        self.legs = [leg_scurve(d, speed, params) for d, speed in zip(self.dirs, speeds)]
        self.starts, self.reached, self.earliest, self.latest, self.overlap = [], [], [], [], []
        for k, leg in enumerate(self.legs):
            self.starts.append(start)
            end = start + leg.duration
            blend = fast[k] and k + 1 < len(self.legs) and holds[k] == 0
            r = corner_overlap(leg, self.dirs[k], self.legs[k + 1], self.dirs[k + 1], params) if blend else 0.0
            if r > 0:
                self.reached.append(end - 0.5 * r)
                self.earliest.append(end - 0.5 * leg.accel_time)
                self.latest.append(end)
                start = end - r
            else:
                self.reached.append(end + holds[k])
                self.earliest.append(end + holds[k])
                self.latest.append(end + holds[k])
                start = end + holds[k]
            self.overlap.append(r)
        self.end = start
        self.origin = np.asarray(points[0], dtype=float)

    def piece(self, heading: float) -> _Legs:
        return _Legs(self.origin, self.legs, self.dirs, self.starts, heading)


def fly_path(points: Sequence[Sequence[float]], speeds_m_s: float | Sequence[float | None] | None = None, *,
             params: NavParameters = DEFAULTS, holds_s: Sequence[float] | None = None,
             armed_s: float = math.inf) -> AutopilotFlight:
    """The times of ArduCopter's AUTO mission through ``points`` (local metres ``x, y, z``, z up).

    ``points[0]`` is on the ground where the vehicle stands; ``points[1]`` straight above it, the
    ``NAV_TAKEOFF`` altitude; ``points[2:-1]`` the ``NAV_WAYPOINT`` items (a connector is a waypoint
    above the previous one; a repeated point is a stop); ``points[-1]`` the ``NAV_LAND`` point on the
    ground (flown to at the last waypoint's altitude, then descended). ``speeds_m_s`` is the
    horizontal speed commanded on each leg ``points[k] -> points[k+1]`` (one number for all, or one
    per leg, ``None`` for ``WPNAV_SPEED``; the columns ignore it). ``holds_s`` is each point's
    ``NAV_WAYPOINT`` delay (``param1``; only waypoints may have one). ``armed_s`` is how long the
    vehicle has been armed when the mission starts (the motors' ground idle ramp). ``params`` are
    the vehicle's (:data:`DEFAULTS`, the firmware's; :data:`SITL_DEFAULTS` for the SITL of issue 22).

    Raises :class:`~planner.errors.FlightModelError` for a path the mission cannot be.
    """
    pts = check_path(points)
    n = len(pts)
    speeds = _speeds(speeds_m_s, n, params)
    holds = check_holds(holds_s, n)

    liftoff = spool_up_time(params, armed_s) + liftoff_time(params)
    height = pts[1, 2] - pts[0, 2]
    takeoff = liftoff + climb_time(height, params)
    climb = _climb_profile(height, params)

    # the waypoint legs from where the takeoff completed, then NAV_LAND's approach at the last
    # waypoint's altitude; a waypoint is fast when the next item is a waypoint too (the last one
    # stops for the landing)
    completed = pts[0] + (0.0, 0.0, climb.z[-1])
    approach = np.array([pts[-1, 0], pts[-1, 1], pts[-2, 2]])
    waypoints = _Legged([completed, *pts[2:-1], approach], speeds[1:], [*holds[2:-1], 0.0],
                        [k + 1 < n - 3 for k in range(n - 2)], params, takeoff)
    descent_start = waypoints.end
    descent = _descent_profile(pts[-2, 2] - pts[-1, 2], params)
    touchdown = descent_start + descent_time(pts[-2, 2] - pts[-1, 2], params)
    landed = touchdown + LAND_DETECTOR_TRIGGER_SEC
    legs = waypoints.piece(0.0)
    track = Track([(0.0, _Still(pts[0], 0.0)), (liftoff, _Column(pts[0], climb, liftoff, 0.0)),
                   (takeoff, legs), (descent_start, _Column(pts[-1], descent, descent_start, legs.headings[-1])),
                   (touchdown, _Still(pts[-1], legs.headings[-1]))])
    ends = slice(0, -1)                                      # the approach ends NAV_LAND's first stage
    return AutopilotFlight((0.0, takeoff, *waypoints.reached[ends], landed),
                           (0.0, takeoff, *waypoints.earliest[ends], landed),
                           (0.0, takeoff, *waypoints.latest[ends], landed),
                           (0.0, 0.0, *waypoints.overlap[ends], 0.0),
                           (takeoff - liftoff, *(leg.duration for leg in waypoints.legs), touchdown - descent_start),
                           liftoff, takeoff, descent_start, touchdown, landed, landed + params.spool_down, track)


def fly_home(points: Sequence[Sequence[float]], speeds_m_s: float | Sequence[float | None] | None = None, *,
             params: NavParameters = DEFAULTS, holds_s: Sequence[float] | None = None,
             ground_z: float = 0.0, heading: float = 0.0) -> LandingFlight:
    """The times of ArduCopter flying waypoints from a hover at ``points[0]`` through ``points[1:]``,
    blending every corner (each next point given as ``set_wp_destination_next``), stopping at the
    last, holding there ``holds_s[-1]`` s, and landing: the descent to ``ground_z`` below the last
    point and the land detector, as ``NAV_LAND``'s (``Mode::land_run_vertical_control``). A return
    flies so (``ModeSmartRTL::path_follow_run``, then ``pre_land_position_run`` and ``land_run``);
    one point alone is a landing where the vehicle is. ``speeds_m_s`` per leg as :func:`fly_path`'s,
    ``holds_s`` per point (a held point stops), ``heading`` the one faced before the first leg.
    """
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) < 1 or not np.isfinite(pts).all():
        raise FlightModelError(f"path: expected one or more finite (x, y, z) points, got {points!r}")
    if pts[-1, 2] <= ground_z:
        raise FlightModelError(f"path: the last point {_fmt(pts[-1])} must be above the ground at {ground_z:g} m")
    n = len(pts)
    speeds = _speeds(speeds_m_s, n, params) if n > 1 else []
    holds = [0.0] * n if holds_s is None else [float(h) for h in holds_s]
    if len(holds) != n or not all(math.isfinite(h) and h >= 0 for h in holds):
        raise FlightModelError(f"path: {n} points need {n} holds >= 0 s, got {holds_s!r}")
    waypoints = _Legged(list(pts), speeds, holds[1:], [True] * (n - 1), params, 0.0)
    descent_start = waypoints.end if n > 1 else holds[0]
    descent = _descent_profile(pts[-1, 2] - ground_z, params)
    touchdown = descent_start + descent_time(pts[-1, 2] - ground_z, params)
    landed = touchdown + LAND_DETECTOR_TRIGGER_SEC
    legs = waypoints.piece(heading)
    ground = np.array([pts[-1, 0], pts[-1, 1], ground_z])
    last = legs.headings[-1] if legs.headings else heading
    track = Track([(0.0, legs), (descent_start, _Column(ground, descent, descent_start, last)),
                   (touchdown, _Still(ground, last))])
    return LandingFlight((0.0, *waypoints.reached), descent_start, touchdown, landed, landed + params.spool_down,
                         track)


def check_path(points: Sequence[Sequence[float]]) -> np.ndarray:
    try:
        pts = np.asarray(points, dtype=float)
    except (TypeError, ValueError):
        raise FlightModelError(f"path: expected a sequence of (x, y, z) points, got {points!r}") from None
    if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) < 3:
        raise FlightModelError(f"path: needs at least 3 points of (x, y, z) (ground, takeoff top, landing), "
                               f"got shape {pts.shape}")
    if not np.isfinite(pts).all():
        raise FlightModelError("path: every coordinate must be finite")
    if np.hypot(*(pts[1, :2] - pts[0, :2])) > 1e-6 or pts[1, 2] <= pts[0, 2]:
        raise FlightModelError(f"path: the takeoff climbs on the spot (ModeAuto::takeoff_start), so points[1] "
                               f"{_fmt(pts[1])} must be straight above points[0] {_fmt(pts[0])}")
    if pts[-1, 2] >= pts[-2, 2]:
        raise FlightModelError(f"path: the landing point {_fmt(pts[-1])} must be below the last waypoint "
                               f"{_fmt(pts[-2])}")
    return pts


def _fmt(point: np.ndarray) -> str:
    return "(" + ", ".join(f"{float(c):g}" for c in point) + ")"


def _speeds(speeds: float | Sequence[float | None] | None, n: int, params: NavParameters) -> list[float]:
    return [params.speed_xy if speed is None else speed for speed in leg_speeds(speeds, n)]


def leg_speeds(speeds: float | Sequence[float | None] | None, n: int) -> list[float | None]:
    """The horizontal speed of each of the ``n - 1`` legs of ``n`` points, checked: one number for all,
    or one per leg, ``None`` where the firmware's default speed flies it."""
    if speeds is None or isinstance(speeds, Real):
        speeds = [speeds] * (n - 1)                          # type: ignore[list-item]
    speeds = list(speeds)                                    # type: ignore[arg-type]
    if len(speeds) != n - 1:
        raise FlightModelError(f"path: {n} points have {n - 1} legs, got {len(speeds)} speeds")
    for k, speed in enumerate(speeds):
        if speed is None:
            continue
        if not isinstance(speed, Real) or isinstance(speed, bool) or not math.isfinite(speed) or speed <= 0:
            raise FlightModelError(f"path: speed of leg {k} must be a number > 0 m/s or None, got {speed!r}")
    return [None if speed is None else float(speed) for speed in speeds]


def check_holds(holds: Sequence[float] | None, n: int) -> list[float]:
    if holds is None:
        return [0.0] * n
    holds = list(holds)
    if len(holds) != n:
        raise FlightModelError(f"path: {n} points need {n} holds, got {len(holds)}")
    for k, hold in enumerate(holds):
        if not isinstance(hold, Real) or isinstance(hold, bool) or not math.isfinite(hold) or hold < 0:
            raise FlightModelError(f"path: hold of point {k} must be a number >= 0 s, got {hold!r}")
        if hold and not 2 <= k < n - 1:
            raise FlightModelError(f"path: only waypoints (points[2:-1]) can hold, point {k} holds {hold!r} s")
    return [float(h) for h in holds]
