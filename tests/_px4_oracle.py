"""An independent oracle of PX4's AUTO mission flight: the firmware's own loop, every step, three axes.

Re-implemented here from PX4-Autopilot's C++ (not from planner.flight.px4): ``VelocitySmoothing``
with both ``computeT1`` variants and ``timeSynchronization``; ``PositionSmoothing::_generateSetpoints``
with ``_isTurning``, ``_getL1Point``, ``_getMaxXYSpeed`` (``computeXYSpeedFromWaypoints<3>``),
``_getMaxZSpeed``, the 3-D scaling and clamps and ``_max_speed_previous``; ``FlightTaskAuto``'s
``_getCurrentState`` / ``_updateInternalWaypoints`` (target behind, previous in front, off track), its
constraints (takeoff below ``MPC_LAND_ALT1``, up, down) and ``_prepareLandSetpoints``;
``FlightModeManager``'s ``reActivate`` until the takeoff ramp; the navigator's acceptance
(``MissionBlock::is_mission_item_reached``). The vehicle follows the trajectory exactly (no time
stretch) and stands on flat ground at z = 0. Axes are x east, y north, z up (the firmware's NED
signs turned where it tests a direction).
"""

from __future__ import annotations

import math

import numpy as np

FLT_EPSILON = 1.1920929e-07


class Axis:
    """``VelocitySmoothing``: one axis."""

    def __init__(self, a=0.0, v=0.0, x=0.0):
        self.a, self.v, self.x, self.j = a, v, x, 0.0
        self.init = (a, v, x)
        self.max_jerk = self.max_accel = self.max_vel = 0.0
        self.t1 = self.t2 = self.t3 = 0.0
        self.direction = 0
        self.local_time = 0.0
        self.vel_sp = 0.0

    def reset(self, a, v, x):
        self.a, self.v, self.x, self.j = a, v, x, 0.0
        self.init = (a, v, x)

    def total(self):
        return self.t1 + self.t2 + self.t3

    def _t1_min(self, a0, v3, j, a_max):
        delta = 2 * a0 * a0 + 4 * j * v3
        if delta < 0:
            return 0.0
        sq = math.sqrt(delta)
        tp, tm = (-a0 + 0.5 * sq) / j, (-a0 - 0.5 * sq) / j
        t1 = tp if tp >= 0 and a0 / j + tp >= 0 else (tm if tm >= 0 and a0 / j + tm >= 0 else 0.0)
        return max(self._saturate(a0, j, t1, a_max), 0.0)

    def _t1_given(self, total, a0, v3, j, a_max):
        a, b = -j, j * total - a0
        delta = total * total * j * j + 2 * total * a0 * j - a0 * a0 - 4 * j * v3
        if delta < 0:
            return 0.0
        sq = math.sqrt(delta)
        inv = 1.0 / (2 * a)
        tp, tm = max((-b + sq) * inv, 0.0), max((-b - sq) * inv, 0.0)
        t3p, t3m = a0 / j + tp, a0 / j + tm
        t1 = 0.0
        if tp >= 0 and t3p >= 0 and tp + t3p <= total:
            t1 = tp
        elif tm >= 0 and t3m >= 0 and tm + t3m <= total:
            t1 = tm
        return self._saturate(a0, j, t1, a_max)

    @staticmethod
    def _saturate(a0, j, t1, a_max):
        reached = a0 + j * t1
        if reached > a_max:
            return (a_max - a0) / j
        if reached < -a_max:
            return (-a_max - a0) / j
        return t1

    def plan(self, vel_sp):
        """``updateDurations``."""
        self.vel_sp = max(-self.max_vel, min(self.max_vel, vel_sp))
        self.local_time = 0.0
        self.init = (self.a, self.v, self.x)
        zero = self.v
        if abs(self.a) > FLT_EPSILON:
            jz = -math.copysign(self.max_jerk, self.a)
            tz = -self.a / jz
            zero = self.v + self.a * tz + 0.5 * jz * tz * tz
        d = np.sign(self.vel_sp - zero) or np.sign(self.a)
        self.direction = int(d)
        if self.direction == 0:
            self.t1 = self.t2 = self.t3 = 0.0
            return
        j = self.direction * self.max_jerk
        dv = self.vel_sp - self.v
        self.t1 = self._t1_min(self.a, dv, j, self.max_accel)
        self.t3 = max(self.a / j + self.t1, 0.0)
        den = self.a + j * self.t1
        t2 = 0.0
        if abs(den) > FLT_EPSILON:
            t2 = (-0.5 * self.t1 ** 2 * j - self.t1 * self.t3 * j - self.t1 * self.a + 0.5 * self.t3 ** 2 * j
                  - self.t3 * self.a + dv) / den
        self.t2 = max(t2, 0.0)

    def plan_total(self, total):
        """``updateDurationsGivenTotalTime`` (an axis with no direction keeps its speed: the firmware's
        zero jerk makes its phases NaN, which ``math::max`` turns into a constant-speed one)."""
        if self.direction == 0:
            return
        j = self.direction * self.max_jerk
        dv = self.vel_sp - self.v
        self.t1 = self._t1_given(total, self.a, dv, j, self.max_accel)
        self.t3 = max(self.a / j + self.t1, 0.0)
        self.t2 = max(total - self.t1 - self.t3, 0.0)

    def integrate(self, dt):
        """``updateTraj`` (no time stretch)."""
        self.local_time += dt
        left = self.local_time
        a, v, x = self.init

        def poly(j, a, v, x, t):
            return a + j * t, v + a * t + 0.5 * j * t * t, x + v * t + 0.5 * a * t * t + j * t ** 3 / 6

        t = min(left, self.t1)
        a, v, x = poly(self.direction * self.max_jerk, a, v, x, t)
        left -= t
        if left > 0:
            t = min(left, self.t2)
            a, v, x = poly(0.0, a, v, x, t)
            left -= t
        if left > 0:
            t = min(left, self.t3)
            a, v, x = poly(-self.direction * self.max_jerk, a, v, x, t)
            left -= t
        if left > 0:
            a, v, x = poly(0.0, 0.0, v, x, left)
        self.a, self.v, self.x = a, v, x


def sync(axes):
    """``VelocitySmoothing::timeSynchronization``."""
    longest, desired = 0, 0.0
    for i, ax in enumerate(axes):
        if ax.total() > desired:
            desired, longest = ax.total(), i
    if desired > FLT_EPSILON:
        for i, ax in enumerate(axes):
            if i != longest and ax.total() < desired:
                ax.plan_total(desired)


def max_speed_from_distance(jerk, accel, distance, final):
    b = 4 * accel * accel / jerk
    c = -2 * accel * distance - final * final
    return 0.5 * (-b + math.sqrt(b * b - 4 * c))


def max_speed_in_waypoint(alpha, accel, d):
    return math.sqrt(accel * d * math.tan(alpha / 2))


def unit(v):
    n = np.linalg.norm(v)
    return v / n if n > FLT_EPSILON else np.zeros_like(v)


class Px4Oracle:
    """Fly ``points`` (fly_path's: ground, takeoff top, waypoints, land point; local metres, z up)."""

    def __init__(self, p, points, speeds, radius):
        self.p, self.pts = p, [np.asarray(q, float) - np.asarray(points[0], float) for q in points]
        self.speeds, self.radius = speeds, radius
        self.axes = [Axis(), Axis(), Axis()]
        self.max_prev = 0.0
        self.unsmoothed_vz = 0.0

    def _xy_speed(self, pos, wp1, wp2, cruise, accept):
        p = self.p
        pts = [pos, wp1, wp2]
        speed = 0.0
        for i in (1, 0):                      # computeXYSpeedFromWaypoints<3>, backwards
            start, target, nxt = pts[i], pts[i + 1], pts[min(i + 2, 2)]
            d_next = float(np.linalg.norm((target - nxt)[:2]))
            at_target = 0.0
            if d_next > 0.001 and not d_next < accept:
                cos = float(unit((target - start)[:2]) @ unit((target - nxt)[:2]))
                alpha = min(max(math.acos(max(-1.0, min(1.0, cos))), 0.0), math.pi - FLT_EPSILON)
                turn = max_speed_in_waypoint(alpha, p.MPC_XY_TRAJ_P * p.MPC_ACC_HOR, accept)
                at_target = min(turn, speed, cruise)
            d = float(np.linalg.norm((start - target)[:2]))
            speed = min(cruise, max_speed_from_distance(self.axes[0].max_jerk, p.MPC_ACC_HOR, d, at_target))
        return speed

    def _z_speed(self, pos, wp1, wp2):
        z = self.axes[2]
        arrival = 0.0
        if abs(wp1[2] - wp2[2]) > 0.001:
            a = np.array([np.linalg.norm(wp1[:2]) - np.linalg.norm(pos[:2]), wp1[2] - pos[2]])
            b = np.array([np.linalg.norm(wp1[:2]) - np.linalg.norm(wp2[:2]), wp1[2] - wp2[2]])
            cos = float(unit(a) @ unit(b))
            alpha = min(max(math.acos(max(-1.0, min(1.0, cos))), 0.0), math.pi - FLT_EPSILON)
            arrival = min(max_speed_in_waypoint(alpha, z.max_accel, self.p.NAV_MC_ALT_RAD), z.max_vel)
        return min(z.max_vel, max_speed_from_distance(z.max_jerk, z.max_accel, abs(wp1[2] - pos[2]), arrival))

    def fly(self, armed_s=math.inf):
        """Reach times: ``[0, takeoff, waypoints..., landed]``, and the touchdown."""
        p, dt = self.p, self.p.EKF2_PREDICT_US * 1e-6
        pts, n = self.pts, len(self.pts)
        t, spooled = 0.0, max(p.COM_SPOOLUP_TIME - armed_s, 0.0)
        current = 1                                  # the item: 1 takeoff, 2..n-2 waypoints, n-1 land
        prev_t, reached, touchdown = pts[0], [0.0], None
        for ax, v in zip(self.axes, (0.0, 0.0, -0.7)):   # as FlightModeManager left it on the ground
            ax.reset(0.0, v, 0.0)
        while True:
            pos = np.array([ax.x for ax in self.axes])
            kind = "takeoff" if current == 1 else ("land" if current == n - 1 else "position")
            cruise = min(self.speeds[max(current - 1, 0)] or p.MPC_XY_CRUISE, p.MPC_XY_VEL_MAX)
            target_t = pts[current] if kind != "land" else np.array([*pts[-1][:2], pts[-2][2]])
            next_t = pts[current + 1] if current + 1 < n - 1 else target_t
            if kind == "position" and current + 1 == n - 1:
                next_t = np.array([*pts[-1][:2], pts[-1][2]])
            accept = p.NAV_ACC_RAD if self.radius is None else self.radius
            # _getCurrentState / _updateInternalWaypoints
            prev, target, nxt = prev_t, target_t, next_t
            u = unit((target_t - prev_t)[:2])
            if np.linalg.norm(u) > FLT_EPSILON and kind != "land":
                to_target, from_prev = (target_t - pos)[:2], (pos - prev_t)[:2]
                closest = prev_t[:2] + u * float(from_prev @ u)
                if float(u @ to_target) < 0:
                    prev, target, nxt = pos, target_t, next_t
                elif float(u @ from_prev) < 0 and np.linalg.norm(from_prev) > accept:
                    prev, target, nxt = pos, prev_t, target_t
                elif np.linalg.norm(pos[:2] - closest) > accept:
                    prev, target, nxt = pos, np.array([*closest, target_t[2]]), target_t
            # _updateTrajConstraints
            for ax in self.axes[:2]:
                ax.max_accel, ax.max_vel, ax.max_jerk = p.MPC_ACC_HOR, p.MPC_XY_VEL_MAX, p.MPC_JERK_AUTO
            z = self.axes[2]
            z.max_jerk = p.MPC_JERK_AUTO
            if self.unsmoothed_vz > 0:
                z.max_accel, z.max_vel = p.MPC_ACC_UP_MAX, p.MPC_Z_V_AUTO_UP
                if kind == "takeoff" and pos[2] < max(p.MPC_LAND_ALT1, p.MPC_LAND_ALT2):
                    z.max_vel = p.MPC_TKO_SPEED
                    z.max_accel = min(z.max_accel, p.MPC_TKO_SPEED / p.MPC_TKO_RAMP_T)
                    z.x = max(z.x, 0.0)
            else:
                z.max_accel, z.max_vel = p.MPC_ACC_DOWN_MAX, p.MPC_Z_V_AUTO_DN
            pos_traj = np.array([ax.x for ax in self.axes])
            vel_traj = np.array([ax.v for ax in self.axes])
            turning = (np.linalg.norm(vel_traj[:2]) > 0.2 and float(unit(vel_traj[:2]) @ unit((target - pos_traj)[:2]))
                       < 0.98 and np.linalg.norm((target - pos_traj)[:2]) > accept)
            crossing = target
            if turning:
                leg = target - prev
                length = np.linalg.norm(leg)
                ul = leg / length if length > FLT_EPSILON else np.zeros(3)
                along = float((pos_traj - prev) @ ul)
                if along >= length:
                    crossing = target
                else:
                    closest = prev + ul * along
                    cross = np.linalg.norm(closest - pos_traj)
                    l1 = max(accept, 5.0)
                    crossing = closest + (math.sqrt(l1 * l1 - cross * cross) if l1 > cross else 0.0) * ul
            xy_speed = self._xy_speed(pos_traj, target, nxt, cruise, accept)
            if turning:
                xy_speed = min(self.max_prev, xy_speed)
            else:
                self.max_prev = xy_speed
            if kind == "land":
                d = unit((crossing - pos_traj)[:2])
                h = pos[2] - pts[-1][2]
                low, high = p.MPC_LAND_ALT2, max(p.MPC_LAND_ALT1, p.MPC_LAND_ALT2)
                vz = (p.MPC_LAND_SPEED if h <= low else p.MPC_Z_VEL_MAX_DN if h >= high else
                      p.MPC_LAND_SPEED + (h - low) / (high - low) * (p.MPC_Z_VEL_MAX_DN - p.MPC_LAND_SPEED))
                vel_sp = np.array([*(d * xy_speed), -vz])
            else:
                z_speed = self._z_speed(pos_traj, target, nxt)
                d = unit(crossing - pos_traj)
                vel_sp = d * math.hypot(xy_speed, z_speed)
                xyn = np.linalg.norm(vel_sp[:2])                 # clampToXYNorm(accuracy 0.5)
                scale = xy_speed / xyn if xyn > FLT_EPSILON else 1.0
                if scale < 1:
                    if xy_speed < 0.5 and xyn < 0.5:
                        vel_sp[:2] *= scale
                    else:
                        vel_sp = vel_sp * scale
                zn = abs(vel_sp[2])                               # clampToZNorm(accuracy 0.5)
                scale = z_speed / zn if zn > FLT_EPSILON else 1.0
                if scale < 1:
                    if z_speed < 0.5 and zn < 0.5:
                        vel_sp[2] *= scale
                    else:
                        vel_sp = vel_sp * scale
            self.unsmoothed_vz = float(vel_sp[2])
            for ax, v in zip(self.axes, vel_sp):
                ax.plan(float(v))
            sync(self.axes)
            for ax in self.axes:
                ax.integrate(dt)
            if self.axes[2].x < 0:
                self.axes[2].x = 0.0                  # the ground
            t += dt
            if t <= spooled + 1e-9:                   # FlightModeManager: reActivate before the ramp
                for ax, v in zip(self.axes, (0.0, 0.0, -0.7)):
                    ax.reset(0.0, v, ax.x)
            pos = np.array([ax.x for ax in self.axes])
            # the navigator
            if kind == "takeoff":
                height = pts[1][2]
                alt_rad = height / 2 if height < p.NAV_MC_ALT_RAD else p.NAV_MC_ALT_RAD
                if pos[2] > height - alt_rad:
                    reached.append(t)
                    prev_t, current = pts[1], 2
            elif kind == "position":
                if (np.linalg.norm((pos - target_t)[:2]) <= accept
                        and abs(pos[2] - target_t[2]) <= p.NAV_MC_ALT_RAD):
                    reached.append(t)
                    prev_t, current = target_t, current + 1
            elif touchdown is None and pos[2] <= pts[-1][2]:
                touchdown = t
                reached.append(t + p.LNDMC_TRIG_TIME)
                return reached, touchdown
