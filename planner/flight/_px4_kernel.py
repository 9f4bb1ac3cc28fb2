"""PX4's AUTO mission loop (:mod:`planner.flight.px4`), compiled with numba: arrays in, arrays out.

:func:`fly_mission` flies a whole mission at the flight task's rate: the takeoff, each waypoint leg
(planned from where the last one was reached, ``computeXYSpeedFromWaypoints`` / ``_getMaxZSpeed``) and the
landing, recording the trajectory's samples. Its arithmetic is the pure-Python model's, operation for
operation (dot products summed in order, Python's ``math.hypot`` where it used that and the C
library's where it used numpy's, ``t ** 3.0`` as C's ``pow``), so its times are those of that model
to floating-point precision (tests/test_px4_kernel.py checks them against flights frozen from it).
The firmware sources cited are those of :mod:`planner.flight.px4`'s docstring.

The parameters come as one array in :data:`PARAMETERS` order (then ``dt`` and ``land_alt1``); the
trajectory's state as one array (time, position, velocity, acceleration, heading) that the legs carry on.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["PARAMETERS", "SAMPLE_COLUMNS", "fly_mission", "smoother_step", "max_speed_from_distance",
           "max_speed_in_waypoint", "land_speed", "py_hypot", "RESET_DOWN_SPEED"]

#: The :class:`~planner.flight.px4.Px4Parameters` fields in the order of the kernel's parameter array,
#: which ends with the derived ``dt`` and ``land_alt1``.
PARAMETERS = ("MPC_XY_CRUISE", "MPC_XY_VEL_MAX", "MPC_ACC_HOR", "MPC_JERK_AUTO", "MPC_XY_TRAJ_P", "MPC_Z_V_AUTO_UP",
              "MPC_Z_V_AUTO_DN", "MPC_Z_VEL_MAX_DN", "MPC_ACC_UP_MAX", "MPC_ACC_DOWN_MAX", "MPC_TKO_SPEED",
              "MPC_TKO_RAMP_T", "MPC_LAND_SPEED", "MPC_LAND_ALT1", "MPC_LAND_ALT2", "NAV_ACC_RAD", "NAV_MC_ALT_RAD",
              "COM_SPOOLUP_TIME", "COM_DISARM_LAND", "LNDMC_TRIG_TIME", "EKF2_PREDICT_US")
(_XY_CRUISE, _XY_VEL_MAX, _ACC_HOR, _JERK, _XY_TRAJ_P, _Z_UP, _Z_DN, _Z_VEL_MAX_DN, _ACC_UP, _ACC_DOWN, _TKO_SPEED,
 _TKO_RAMP_T, _LAND_SPEED, _LAND_ALT1, _LAND_ALT2, _NAV_ACC_RAD, _ALT_RAD, _SPOOLUP, _DISARM, _TRIG, _PREDICT,
 _DT, _LAND_ALT1_KEPT) = range(len(PARAMETERS) + 2)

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
#: The state array: time, position, velocity and acceleration (along the last leg flown, as vectors), heading.
_T, _POS, _VEL, _ACC, _HEADING = 0, 1, 4, 7, 10
#: The columns of a recorded sample: time, position, velocity, heading.
SAMPLE_COLUMNS = 8


# --- TrajMath.hpp -------------------------------------------------------------------------------

@njit(cache=True)
def max_speed_from_distance(jerk, accel, distance, final_speed):
    """``computeMaxSpeedFromDistance``: the speed from which a constant deceleration ``accel``, after a
    delay of ``2 accel / jerk``, ends at ``final_speed`` within ``distance``."""
    b = 4.0 * accel * accel / jerk
    c = -2.0 * accel * distance - final_speed * final_speed
    return 0.5 * (-b + math.sqrt(max(b * b - 4.0 * c, 0.0)))


@njit(cache=True)
def max_speed_in_waypoint(alpha, accel, radius):
    """``computeMaxSpeedInWaypoint``: the speed on the circle tangent to two legs meeting at ``alpha``
    at ``radius`` from their corner, under the lateral acceleration ``accel``."""
    return math.sqrt(max(accel * radius * math.tan(alpha / 2.0), 0.0))


@njit(cache=True)
def land_speed(low, high, slow, fast, height):
    """m/s, the landing's descent setpoint ``height`` m above the ground (``_prepareLandSetpoints``):
    ``fast`` (``MPC_Z_VEL_MAX_DN``) above ``high`` (``MPC_LAND_ALT1``), ``slow`` (``MPC_LAND_SPEED``) below
    ``low`` (``MPC_LAND_ALT2``), linear between (``math::interpolate``)."""
    if height <= low or high <= low:
        return slow if height <= high else fast
    if height >= high:
        return fast
    return slow + (height - low) / (high - low) * (fast - slow)


# --- VelocitySmoothing.cpp, one axis ------------------------------------------------------------

@njit(cache=True)
def _sign(value):
    return int(value > 0) - int(value < 0)


@njit(cache=True)
def _compute_t1(a0, v3, j_max, a_max):
    """``VelocitySmoothing::computeT1`` (minimum total time) with ``saturateT1ForAccel``."""
    delta = 2.0 * a0 * a0 + 4.0 * j_max * v3
    if delta < 0:
        return 0.0
    root = math.sqrt(delta)
    t1 = 0.0
    first = (-a0 + 0.5 * root) / j_max
    second = (-a0 - 0.5 * root) / j_max
    if first >= 0 and a0 / j_max + first >= 0:
        t1 = first
    elif second >= 0 and a0 / j_max + second >= 0:
        t1 = second
    reached = a0 + j_max * t1
    if reached > a_max:
        t1 = (a_max - a0) / j_max
    elif reached < -a_max:
        t1 = (-a_max - a0) / j_max
    return max(t1, 0.0)


@njit(cache=True)
def _poly(j, a0, v0, x0, t):
    """``VelocitySmoothing::evaluatePoly``: acceleration, speed and position ``t`` after a constant jerk.
    ``t ** 3.0`` is C's ``pow``, as Python's was; where ``t`` or ``j`` is zero its product with ``j`` is that
    zero whatever the cube, so the cube is not computed there (most phases of most steps)."""
    cube = t if t == 0.0 or j == 0.0 else t ** 3.0
    return a0 + j * t, v0 + a0 * t + 0.5 * j * t * t, x0 + v0 * t + 0.5 * a0 * t * t + j * cube / 6.0


@njit(cache=True)
def smoother_step(a0, v0, x0, jerk, accel, vel, setpoint, dt):
    """PX4's ``VelocitySmoothing`` on one axis from state ``(a0, v0, x0)``: re-plan towards a velocity
    ``setpoint`` (``updateDurations``, the quickest profile under ``jerk`` and ``accel``, the setpoint kept
    within ``vel``) and integrate ``dt`` of it (``updateTraj``); the new ``(a, v, x)``."""
    j_max, a_max = jerk, accel
    target = max(-vel, min(vel, setpoint))
    # computeDirection: towards the setpoint from the speed reached once the acceleration is cancelled
    at_zero = v0
    if abs(a0) > _FLT_EPSILON:
        j_zero = -math.copysign(j_max, a0)
        t_zero = -a0 / j_zero
        at_zero = v0 + a0 * t_zero + 0.5 * j_zero * t_zero * t_zero
    direction = _sign(target - at_zero)
    if direction == 0:
        direction = _sign(a0)
    t1 = t2 = t3 = 0.0
    if direction != 0:
        jd = direction * j_max
        dv = target - v0
        t1 = _compute_t1(a0, dv, jd, a_max)
        t3 = max(a0 / jd + t1, 0.0)
        den = a0 + jd * t1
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
    return a, v, x


# --- the samples ----------------------------------------------------------------------------------

@njit(cache=True, inline="always")      # inlined: a call per loop step would cost a third of it
def _record(rows, count, st, px, py, pz, vx, vy, vz):
    """Append a sample at the state's time and heading (``rows`` doubled when full); the rows to use next."""
    n = count[0]
    if n == rows.shape[0]:
        bigger = np.empty((2 * n, SAMPLE_COLUMNS))
        bigger[:n] = rows
        rows = bigger
    rows[n, 0] = st[_T]
    rows[n, 1], rows[n, 2], rows[n, 3] = px, py, pz
    rows[n, 4], rows[n, 5], rows[n, 6] = vx, vy, vz
    rows[n, 7] = st[_HEADING]
    count[0] = n + 1
    return rows


@njit(cache=True, inline="always")      # inlined: a call per loop step would cost a third of it
def _record_on_leg(rows, count, st, start, unit, x, v):
    """A sample ``x`` m along a leg from ``start`` in direction ``unit``, at ``v`` m/s along it."""
    return _record(rows, count, st, start[0] + unit[0] * x, start[1] + unit[1] * x, start[2] + unit[2] * x,
                   unit[0] * v, unit[1] * v, unit[2] * v)


# --- a leg along its line -------------------------------------------------------------------------

@njit(cache=True)
def _dot(a, b):
    """``a @ b``, summed in numpy's order."""
    total = a[0] * b[0]
    for i in range(1, a.size):
        total = total + a[i] * b[i]
    return total


#: Veltkamp's splitting constant, 2 ** 27 + 1.
_T27 = 134217729.0


@njit(cache=True)
def _add_exact(csum, frac, x):
    """``csum + x`` and ``frac`` plus what that sum rounded off."""
    total = csum + x
    return total, frac + ((csum - total) + x)


@njit(cache=True)
def py_hypot(x, y):
    """Python's ``math.hypot(x, y)``, which the model's floats were computed with: CPython 3.11's
    ``vector_norm`` (Modules/mathmodule.c: the squares split by Veltkamp, summed with their rounding
    errors, one differential correction of the root), not the C library's ``hypot``, which differs from
    it in the last bit about once in 170 pairs."""
    x, y = abs(x), abs(y)
    top = 0.0                                          # the largest, NaN never (math_hypot's loop)
    if x > top:
        top = x
    if y > top:
        top = y
    if math.isinf(top):
        return top
    if math.isnan(x) or math.isnan(y):
        return math.nan
    if top == 0.0:
        return top
    _, top_e = math.frexp(top)
    csum, frac1, frac2, frac3 = 1.0, 0.0, 0.0, 0.0
    if top_e < -1023:                                  # ldexp(1, -top_e) would overflow: divide by the largest
        for value in (x, y):
            csum, frac1 = _add_exact(csum, frac1, (value / top) * (value / top))
        return top * math.sqrt(csum - 1.0 + frac1)
    scale = math.ldexp(1.0, -top_e)
    for value in (x, y):
        value *= scale
        t = value * _T27
        hi = t - (t - value)
        lo = value - hi
        csum, frac1 = _add_exact(csum, frac1, hi * hi)
        csum, frac2 = _add_exact(csum, frac2, 2.0 * hi * lo)
        frac3 += lo * lo
    h = math.sqrt(csum - 1.0 + (frac1 + frac2 + frac3))
    t = h * _T27
    hi = t - (t - h)
    lo = h - hi
    csum, frac1 = _add_exact(csum, frac1, -hi * hi)
    csum, frac2 = _add_exact(csum, frac2, -2.0 * hi * lo)
    csum, frac3 = _add_exact(csum, frac3, -lo * lo)
    return (h + (csum - 1.0 + (frac1 + frac2 + frac3)) / (2.0 * h)) / scale


@njit(cache=True)
def _components(delta):
    """Length, unit direction, and its horizontal and vertical parts (absolute)."""
    length = math.sqrt(_dot(delta, delta))
    unit = delta / length if length > 0 else np.zeros(3)
    return length, unit, py_hypot(unit[0], unit[1]), abs(unit[2])


@njit(cache=True)
def _clamped(speed, part, limit):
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


@njit(cache=True)
def _acceptance(unit_xy, unit_z, radius, alt_radius):
    """How far before its target (m along the leg) the navigator takes it as reached."""
    return min(radius / unit_xy if unit_xy > 1e-9 else math.inf, alt_radius / unit_z if unit_z > 1e-9 else math.inf)


@njit(cache=True)
def _z_limits(P, up):
    """The vertical speed and acceleration of a leg up or down (``_updateTrajConstraints``)."""
    return (P[_Z_UP], P[_ACC_UP]) if up else (P[_Z_DN], P[_ACC_DOWN])


@njit(cache=True)
def _setpoint(P, left, uxy, uz, cruise, final_xy, final_z, vz_max, az_max):
    """The speed along the leg of ``_generateVelocitySetpoint`` with ``left`` m to the target."""
    ahead = max(left, 0.0)
    xy_speed = min(cruise, max_speed_from_distance(P[_JERK], P[_ACC_HOR], ahead * uxy, final_xy))
    z_speed = min(vz_max, max_speed_from_distance(P[_JERK], az_max, ahead * uz, final_z))
    speed = _clamped(_clamped(py_hypot(xy_speed, z_speed), uxy, xy_speed), uz, z_speed)
    return speed if left > 0 else 0.0


@njit(cache=True)
def _cruising(cruise, uxy, uz, vz_max):
    """The setpoint far from the target: the cruise speeds alone."""
    if uxy > 1e-9:
        return min(cruise / uxy, vz_max / uz) if uz > 1e-9 else cruise / uxy
    return vz_max / uz if uz > 1e-9 else 0.0


@njit(cache=True)
def _fly(P, st, rows, count, start, target, cruise, accept, final_xy, final_z, hold):
    """Fly the leg from ``start`` to ``target`` from the current state until it is reached (and held
    ``hold`` s), recording; the rows and the reach time. Where the setpoint stays at the cruise speed
    the state is advanced in one go (the firmware's step there changes nothing but the distance)."""
    dt = P[_DT]
    length, unit, uxy, uz = _components(target - start)
    if uxy > 1e-9:
        st[_HEADING] = math.degrees(math.atan2(unit[0], unit[1])) % 360.0
    v = _dot(st[_VEL:_VEL + 3], unit)
    a = _dot(st[_ACC:_ACC + 3], unit)
    x = 0.0
    vz_max, az_max = _z_limits(P, unit[2] >= 0)
    axis = max(abs(unit[0]), abs(unit[1]), 1e-12)
    accel = P[_ACC_HOR]
    if uxy > 1e-9:
        accel = min(P[_ACC_HOR] / axis, az_max / uz) if uz > 1e-9 else P[_ACC_HOR] / axis
    elif uz > 1e-9:
        accel = az_max / uz
    jerk = P[_JERK] / max(abs(unit[0]), abs(unit[1]), uz, 1e-12)
    cruising = _cruising(cruise, uxy, uz, vz_max)
    reached, end = False, math.inf
    reached_at = 0.0
    while True:
        left = length - x
        if not reached and left <= accept:
            reached, reached_at, end = True, st[_T], st[_T] + hold
        if st[_T] >= end - 1e-12:
            break
        if reached and max(abs(v), abs(a), length - x) < _AT_REST:
            st[_T] = end                                 # holding at rest: nothing moves until the hold ends
            rows = _record_on_leg(rows, count, st, start, unit, x, v)
            break
        setpoint = _setpoint(P, left, uxy, uz, cruise, final_xy, final_z, vz_max, az_max)
        if not reached and setpoint == cruising and abs(a) < 1e-9 and abs(v - cruising) < 1e-9:
            a, v = 0.0, cruising
            x = _cruise(P, st, length, x, v, jerk, accel, accept, uxy, uz, cruise, final_xy, final_z, vz_max,
                        az_max)
            rows = _record_on_leg(rows, count, st, start, unit, x, v)
            continue
        a, v, x = smoother_step(a, v, x, jerk, accel, math.inf, setpoint, dt)
        st[_T] += dt
        rows = _record_on_leg(rows, count, st, start, unit, x, v)
    for i in range(3):
        st[_POS + i] = start[i] + unit[i] * x
        st[_VEL + i] = unit[i] * v
        st[_ACC + i] = unit[i] * a
    return rows, reached_at


@njit(cache=True)
def _cruise(P, st, length, x, v, jerk, accel, accept, uxy, uz, cruise, final_xy, final_z, vz_max, az_max):
    """Advance at a constant cruise ``v`` while the setpoint stays there and the leg is not reached: the
    new position along the leg (the clock advanced)."""
    dt = P[_DT]
    lo, hi = 0, max(int((length - x) / (v * dt)), 0)
    while lo < hi:                                     # the last step count still cruising, not yet reached
        mid = (lo + hi + 1) // 2
        left = length - x - mid * v * dt
        if left > accept and _setpoint(P, left, uxy, uz, cruise, final_xy, final_z, vz_max, az_max) >= v:
            lo = mid
        else:
            hi = mid - 1
    steps = max(lo - 1, 0)
    if steps == 0:
        _, _, x = smoother_step(0.0, v, x, jerk, accel, math.inf, v, dt)
        steps = 1
    else:
        x += steps * v * dt
    st[_T] += steps * dt
    return x


@njit(cache=True)
def _z_arrival(P, position, target, nxt):
    """``_getMaxZSpeed``'s arrival speed: the angle between the legs in the firmware's plane of distance
    from the local origin and altitude, the turn at ``NAV_MC_ALT_RAD`` with the vertical acceleration of
    the leg flown, at most its vertical speed."""
    vel, accel = _z_limits(P, target[2] >= position[2])
    a = np.array([np.hypot(target[0], target[1]) - np.hypot(position[0], position[1]), target[2] - position[2]])
    b = np.array([np.hypot(target[0], target[1]) - np.hypot(nxt[0], nxt[1]), target[2] - nxt[2]])
    na, nb = math.sqrt(_dot(a, a)), math.sqrt(_dot(b, b))
    cos_alpha = _dot(a, b) / (na * nb) if na > 0 and nb > 0 else 0.0
    alpha = min(max(math.acos(max(-1.0, min(1.0, cos_alpha))), 0.0), math.pi - _FLT_EPSILON)
    return min(max_speed_in_waypoint(alpha, accel, P[_ALT_RAD]), vel)


@njit(cache=True)
def _fly_to(P, st, rows, count, target, nxt, cruise, radius, hold, before_land):
    """Plan the leg from the current position to ``target`` with ``nxt`` after it
    (``computeXYSpeedFromWaypoints``, ``_getMaxZSpeed``: a stop before a hold or the landing, whose land
    point is the same place) and fly it; the rows and the reach time."""
    position = st[_POS:_POS + 3].copy()
    _, unit, uxy, uz = _components(target - position)
    accept = _acceptance(uxy, uz, radius, P[_ALT_RAD])
    final_xy = final_z = 0.0
    if not hold > 0 and not before_land:
        to_next = np.hypot(target[0] - nxt[0], target[1] - nxt[1])
        exit_speed = min(cruise, max_speed_from_distance(P[_JERK], P[_ACC_HOR], to_next, 0.0))
        if to_next > _SAME_PLACE and to_next >= radius and uxy > 1e-9:
            across = np.hypot(unit[0], unit[1])
            inbound = np.array([unit[0] / across, unit[1] / across])
            outbound = np.array([(target[0] - nxt[0]) / to_next, (target[1] - nxt[1]) / to_next])
            alpha = math.acos(max(-1.0, min(1.0, _dot(inbound, outbound))))
            alpha = min(max(alpha, 0.0), math.pi - _FLT_EPSILON)
            turn = max_speed_in_waypoint(alpha, P[_XY_TRAJ_P] * P[_ACC_HOR], radius)
            final_xy = min(turn, exit_speed, cruise)
        if abs(target[2] - nxt[2]) > _SAME_PLACE:
            final_z = _z_arrival(P, position, target, nxt)
    return _fly(P, st, rows, count, position, target, cruise, accept, final_xy, final_z, hold)


# --- takeoff and landing ---------------------------------------------------------------------------

@njit(cache=True)
def _takeoff(P, st, rows, count, height, first, start):
    """The climb from the ground to ``NAV_TAKEOFF`` at ``height`` m (next waypoint at ``first`` m), from
    ``start`` s: the rows, its liftoff and reach times. Below ``MPC_LAND_ALT1`` with the takeoff's limits
    (``MPC_TKO_SPEED``, the ramp ``MPC_TKO_SPEED / MPC_TKO_RAMP_T``, the height held at the vehicle's on the
    ground, from ``FlightTaskAuto::reActivate``'s 0.7 m/s down), stepped here; above, a vertical leg with
    the climb's."""
    dt = P[_DT]
    st[_T] = start
    rows = _record(rows, count, st, st[_POS], st[_POS + 1], st[_POS + 2], 0.0, 0.0, 0.0)
    accept = 0.5 * height if height < P[_ALT_RAD] else P[_ALT_RAD]
    top = np.array([0.0, 0.0, height])
    final = 0.0
    if abs(first - height) > _SAME_PLACE:
        final = _z_arrival(P, np.zeros(3), top, np.array([0.0, 0.0, first]))
    ramp = min(P[_ACC_UP], P[_TKO_SPEED] / P[_TKO_RAMP_T]) if P[_TKO_RAMP_T] > 0 else P[_ACC_UP]
    a, v, z = 0.0, -RESET_DOWN_SPEED, 0.0
    liftoff, lifted = 0.0, False
    while z <= height - accept and z < P[_LAND_ALT1_KEPT]:
        setpoint = min(P[_TKO_SPEED], max_speed_from_distance(P[_JERK], ramp, height - z, final))
        a, v, z = smoother_step(a, v, z, P[_JERK], ramp, math.inf, setpoint, dt)
        z = max(z, 0.0)                            # the height held at the vehicle's, on the ground
        st[_T] += dt
        if not lifted and z > 0:
            liftoff, lifted = st[_T] - dt, True
        rows = _record(rows, count, st, 0.0, 0.0, z, 0.0, 0.0, v)
    st[_POS:_POS + 3] = np.array([0.0, 0.0, z])
    st[_VEL:_VEL + 3] = np.array([0.0, 0.0, v])
    st[_ACC:_ACC + 3] = np.array([0.0, 0.0, a])
    if z <= height - accept:
        rows, _ = _fly(P, st, rows, count, np.array([0.0, 0.0, z]), top, P[_XY_CRUISE], accept, 0.0, final, 0.0)
    return rows, (liftoff if lifted else st[_T]), st[_T]


@njit(cache=True)
def _land(P, st, rows, count, ground, cruise):
    """From the current state to touchdown at ``ground`` (the land point): the rows and the touchdown time.
    The horizontal part closes to the land point as a stop leg while the descent runs at
    ``_prepareLandSetpoints``'s speed (:func:`land_speed`), smoothed with ``MPC_ACC_DOWN_MAX``."""
    dt = P[_DT]
    dx, dy = ground[0] - st[_POS], ground[1] - st[_POS + 1]
    length = np.hypot(dx, dy)
    unit = np.array([dx / length, dy / length, 0.0]) if length > 0 else np.zeros(3)
    axis = max(abs(unit[0]), abs(unit[1]), 1e-12)
    xy_a, xy_v, xy_x = _dot(st[_ACC:_ACC + 3], unit), _dot(st[_VEL:_VEL + 3], unit), 0.0
    xy_jerk, xy_accel = P[_JERK] / axis, P[_ACC_HOR] / axis
    settled = False
    z_a, z_v, z = st[_ACC + 2], st[_VEL + 2], st[_POS + 2] - ground[2]
    origin = st[_POS:_POS + 3].copy()
    while z > 0:
        left = length - xy_x
        if not settled and abs(left) < _SETTLED and abs(xy_v) < _SETTLED:
            xy_a, xy_v, xy_x, settled = 0.0, 0.0, length, True        # there: the last cm at once
        elif not settled:
            setpoint = min(cruise, max_speed_from_distance(P[_JERK], P[_ACC_HOR], max(left, 0.0), 0.0)) \
                if left > 0 else 0.0
            xy_a, xy_v, xy_x = smoother_step(xy_a, xy_v, xy_x, xy_jerk, xy_accel, math.inf, setpoint, dt)
        setpoint = -min(land_speed(P[_LAND_ALT2], P[_LAND_ALT1_KEPT], P[_LAND_SPEED], P[_Z_VEL_MAX_DN], z), P[_Z_DN])
        if settled and abs(z_a) < 1e-9 and abs(z_v - setpoint) < 1e-9 and z > P[_LAND_ALT1_KEPT]:
            steps = max(int((z - P[_LAND_ALT1_KEPT]) / (-setpoint * dt)) - 1, 1)   # steady above MPC_LAND_ALT1
            z_a, z_v = 0.0, setpoint
            z += steps * setpoint * dt
            st[_T] += steps * dt
        else:
            z_a, z_v, z = smoother_step(z_a, z_v, z, P[_JERK], P[_ACC_DOWN], P[_Z_DN], setpoint, dt)
            st[_T] += dt
        rows = _record(rows, count, st, origin[0] + unit[0] * xy_x, origin[1] + unit[1] * xy_x,
                       ground[2] + max(z, 0.0), unit[0] * xy_v, unit[1] * xy_v, z_v)
    return rows, st[_T]


# --- a mission ------------------------------------------------------------------------------------

@njit(cache=True)
def fly_mission(P, local, cruise, radius, holds, start):
    """The mission through ``local`` (``(n, 3)`` metres from the takeoff point, z up: ground, takeoff top,
    waypoints, land point), ``cruise`` per leg and ``radius`` and ``holds`` per point, the takeoff's
    spool-up ending at ``start`` s. Returns ``(reached, liftoff, takeoff, descent_start, touchdown,
    samples)``: ``reached[k]`` when waypoint ``k`` (2 to ``n - 2``) was reached, before its hold; the
    samples ``(m, 8)`` time, position, velocity and heading."""
    n = local.shape[0]
    st = np.zeros(11)
    rows = np.empty((1024, SAMPLE_COLUMNS))
    count = np.zeros(1, dtype=np.int64)
    rows, liftoff, takeoff = _takeoff(P, st, rows, count, local[1, 2], local[2, 2], start)
    reached = np.zeros(n)
    for k in range(2, n - 1):
        rows, reached[k] = _fly_to(P, st, rows, count, local[k], local[k + 1], cruise[k - 1], radius[k], holds[k],
                                   k + 1 == n - 1)
    descent_start = st[_T]
    rows, touchdown = _land(P, st, rows, count, local[n - 1], cruise[n - 2])
    return reached, liftoff, takeoff, descent_start, touchdown, rows[:count[0]].copy()
