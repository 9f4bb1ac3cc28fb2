"""planner.flight.autopilot: what ArduCopter's AUTO mode flies, against oracles, limits and the SITL.

Issue 22 ("Flown as planned"): the real ArduCopter V4.7.0-dev SITL took 1.10-1.29x the plan's modal
time. The oracles here are written independently of the model: a fixed-step integration of a point
mass driven by a raised-cosine jerk law (the S-curve's own limits and length), a fixed-step
jerk-limited point mass that accelerates flat out and brakes as late as it can (no S-curve can beat
it), and the firmware's corner loop stepped at its main loop rate.
"""

from __future__ import annotations

import contextlib
import io
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from planner.errors import FlightModelError
from planner.flight.autopilot import (
    DEFAULTS, GRAVITY, LAND_DETECTOR_TRIGGER_SEC, SITL_DEFAULTS, NavParameters, SCurve, climb_time,
    corner_overlap, descent_time, fly_home, fly_path, kinematic_limit, leg_scurve, liftoff_time, spool_up_time,
)

V, A, J = 10.0, 2.5, 1.0                       # WPNAV_SPEED, WPNAV_ACCEL (m/s, m/s/s), WPNAV_JERK
TJ = J * math.pi / (2 * DEFAULTS.scurve_snap)  # the raised-cosine ramp of the jerk, 0.3 s


# --- parameters -------------------------------------------------------------------------------

def test_defaults_are_the_firmwares():
    p = DEFAULTS
    assert (p.WPNAV_SPEED, p.WPNAV_RADIUS, p.WPNAV_SPEED_UP, p.WPNAV_SPEED_DN) == (1000, 200, 250, 150)
    assert (p.WPNAV_ACCEL, p.WPNAV_ACCEL_Z, p.WPNAV_ACCEL_C, p.WPNAV_JERK) == (250, 100, 0, 1.0)
    assert (p.PSC_JERK_XY, p.PSC_JERK_Z, p.LAND_SPEED, p.LAND_ALT_LOW) == (5.0, 5.0, 50, 1000)
    assert (p.speed_xy, p.radius, p.speed_up, p.speed_down, p.accel_xy, p.accel_z) == (10, 2, 2.5, 1.5, 2.5, 1)
    assert p.accel_corner == 5.0                                    # WPNAV_ACCEL_C 0: twice WPNAV_ACCEL
    assert p.scurve_jerk == 1.0
    assert p.scurve_snap == pytest.approx(0.5 * math.pi / 0.3)      # 1 m/s^3 * pi / (2 * 0.15 s), halved
    assert TJ == pytest.approx(0.3)
    assert p.jerk_z == 5.0                                          # PSC_JERK_Z under the 20 Hz filter cap
    assert p.land_speed_high == 1.5 and p.land_alt_low == 10.0 and p.spool_down == 0.5
    assert SITL_DEFAULTS.MOT_THST_HOVER == 0.39                     # copter.parm


def test_parameters_read_from_a_vehicle_keep_known_names_and_ignore_the_rest():
    params = NavParameters.from_parameters({"WPNAV_SPEED": 500.0, "WPNAV_ACCEL": 100, "FENCE_RADIUS": 150,
                                            "SYSID_THISMAV": 3, "LAND_SPEED_HIGH": 0.0})
    assert params.WPNAV_SPEED == 500.0 and params.speed_xy == 5.0 and params.accel_xy == 1.0
    assert params.WPNAV_RADIUS == DEFAULTS.WPNAV_RADIUS
    on_sitl = NavParameters.from_parameters({"WPNAV_RADIUS": 100}, base=SITL_DEFAULTS)
    assert on_sitl.MOT_THST_HOVER == 0.39 and on_sitl.radius == 1.0


@pytest.mark.parametrize("name, value", [("WPNAV_SPEED", 0), ("WPNAV_SPEED", -100.0), ("LAND_SPEED", math.nan),
                                         ("WPNAV_RADIUS", "200"), ("WPNAV_JERK", True), ("WPNAV_ACCEL_C", -1.0),
                                         ("MOT_SPOOL_TIME", math.inf), ("MOT_THST_HOVER", 1.2)])
def test_a_bad_parameter_value_is_refused_by_name_and_value(name, value):
    with pytest.raises(FlightModelError) as info:
        NavParameters.from_parameters({name: value})
    assert name in str(info.value) and repr(value) in str(info.value)


def test_zero_keeps_the_firmwares_meaning():
    p = NavParameters(WPNAV_ACCEL=0.0, WPNAV_JERK=0.0, LAND_SPEED_HIGH=0.0, MOT_SPOOL_TIM_DN=0.0)
    assert p.accel_xy == 2.5 and p.scurve_jerk == 2.5 and p.land_speed_high == 1.5 and p.spool_down == 0.5
    with pytest.raises(FlightModelError, match="MOT_SPIN_ARM"):
        NavParameters(MOT_SPIN_ARM=0.2, MOT_SPIN_MIN=0.15)


def test_attitude_limits_lower_the_s_curve_jerk_and_snap():
    slow = NavParameters(ATC_RATE_R_MAX=3.0, ATC_RATE_P_MAX=5.0)       # deg/s
    assert slow.scurve_jerk == pytest.approx(math.radians(3.0) * GRAVITY)
    assert slow.scurve_snap == pytest.approx(0.5 * slow.scurve_jerk * math.pi / 0.3)
    assert NavParameters(ATC_ACCEL_R_MAX=1000.0).scurve_snap == pytest.approx(0.5 * math.radians(10.0) * GRAVITY)


def test_kinematic_limit_projects_the_horizontal_and_vertical_limits():
    assert kinematic_limit((3, 4, 0), 10, 2.5, 1.5) == 10
    assert kinematic_limit((0, 0, 7), 10, 2.5, 1.5) == 2.5
    assert kinematic_limit((0, 0, -7), 10, 2.5, 1.5) == 1.5
    assert kinematic_limit((1, 0, 1), 10, 2.5, 1.5) == pytest.approx(2.5 * math.sqrt(2))   # vertical part binds
    assert kinematic_limit((100, 0, 1), 10, 2.5, 1.5) == pytest.approx(10 * math.hypot(100, 1) / 100)


# --- one leg against the oracles --------------------------------------------------------------

def _jerk_law(leg: SCurve):
    """The S-curve's jerk as a function of time, written from its segment durations alone."""
    jm, tj, t2, t4, t6 = leg.jm, leg.tj, leg.t2, leg.t4, leg.t6
    bump_up = lambda x: 0.5 * (1 - math.cos(math.pi * x / tj))        # noqa: E731
    bump_down = lambda x: 0.5 * (1 + math.cos(math.pi * x / tj))      # noqa: E731
    pulse = [(tj, bump_up), (None, lambda x: 1.0), (tj, bump_down)]

    def pulse_pieces(sign, flat):
        return [(span if span is not None else flat, sign, shape) for span, shape in pulse]

    pieces = (pulse_pieces(+jm, t2) + [(t4, 0.0, lambda x: 0.0)] + pulse_pieces(-jm, t6)
              + [(leg.cruise_time, 0.0, lambda x: 0.0)]
              + pulse_pieces(-jm, t6) + [(t4, 0.0, lambda x: 0.0)] + pulse_pieces(+jm, t2))

    def jerk(t):
        for span, sign, shape in pieces:
            if t < span:
                return sign * shape(t)
            t -= span
        return 0.0
    return jerk


def _integrate(jerk, duration, dt=2e-4):
    """Fixed-step (midpoint) integration of jerk into acceleration, speed and distance."""
    n = int(math.ceil(duration / dt))
    dt = duration / n
    a = v = p = 0.0
    out = np.zeros((n + 1, 5))
    for k in range(n):
        j = jerk((k + 0.5) * dt)
        p += v * dt + 0.5 * a * dt * dt + j * dt ** 3 / 6
        v += a * dt + 0.5 * j * dt * dt
        a += j * dt
        out[k + 1] = ((k + 1) * dt, p, v, a, j)
    return out


@pytest.mark.parametrize("delta", [(0.05, 0, 0), (0.3, 0, 0), (1, 0, 0), (10, 0, 0), (20, 0, 0), (40, 0, 0),
                                   (68, 0, 0), (150, 0, 0), (0, 0, 40), (0, 0, -30), (60, 0, 3)])
def test_an_s_curve_integrates_to_its_length_inside_its_limits(delta):
    leg = leg_scurve(delta, V, DEFAULTS)
    run = _integrate(_jerk_law(leg), leg.duration)
    t, p, v, a, j = run.T
    assert p[-1] == pytest.approx(leg.length, rel=1e-6, abs=1e-9)
    assert abs(v[-1]) < 1e-9 * max(1, leg.peak_speed) + 1e-9 and abs(a[-1]) < 1e-9
    assert v.max() == pytest.approx(leg.peak_speed, rel=1e-6)
    assert v.max() <= leg.vel_max * (1 + 1e-9)
    assert np.abs(a).max() <= leg.accel_max * (1 + 1e-9)
    assert np.abs(j).max() <= DEFAULTS.scurve_jerk * (1 + 1e-9)
    snap = np.abs(np.diff(j) / np.diff(t)).max()
    assert snap <= DEFAULTS.scurve_snap * 1.01
    # the closed forms the model evaluates agree with the integration through the acceleration
    s = np.linspace(0, leg.accel_time, 25)
    dist, speed, acc = leg.accel_state(s)
    k = np.minimum(np.searchsorted(t, s), len(t) - 1)
    assert dist == pytest.approx(p[k], abs=1e-3 * max(1.0, leg.peak_speed))
    assert speed == pytest.approx(v[k], abs=2e-3 * max(1.0, leg.accel_max))


def _jerk_limited_time(length, v_max, a_max, j_max, dt=1e-4):
    """A point mass with the same speed, acceleration and jerk limits (no snap limit), stepped at
    ``dt``: accelerate flat out, and brake (jerk-limited, time-optimal) as late as it can."""
    def stopping(v, a):
        tau = a / j_max
        dist, v1 = v * tau + a ** 3 / (3 * j_max ** 2), v + a * a / (2 * j_max)
        if v1 >= a_max ** 2 / j_max:
            return dist + v1 * (v1 / a_max + a_max / j_max) / 2, tau + v1 / a_max + a_max / j_max
        return dist + v1 * math.sqrt(v1 / j_max), tau + 2 * math.sqrt(v1 / j_max)

    p = v = a = t = 0.0
    while True:
        j = -j_max if v + a * a / (2 * j_max) >= v_max else (j_max if a < a_max else 0.0)
        a2 = min(a_max, max(0.0, a + j * dt))
        jj = (a2 - a) / dt
        p2, v2 = p + v * dt + a * dt * dt / 2 + jj * dt ** 3 / 6, v + a * dt + jj * dt * dt / 2
        if p2 + stopping(v2, a2)[0] >= length:
            return t + stopping(v, a)[1]
        p, v, a, t = p2, v2, a2, t + dt


@pytest.mark.parametrize("length", [0.05, 0.3, 1.0, 3.0, 10.0, 20.0, 40.0, 68.0, 100.0, 300.0])
def test_no_jerk_limited_point_mass_beats_the_s_curve_and_the_snap_costs_under_two_ramps(length):
    leg = leg_scurve((length, 0, 0), V, DEFAULTS)
    best = _jerk_limited_time(length, V, A, J)
    assert best - 1e-3 <= leg.duration <= best + 2 * TJ


def test_a_long_straight_leg_is_its_length_at_cruise_plus_the_acceleration_penalty():
    for length in (100.0, 300.0, 1000.0):
        leg = leg_scurve((length, 0, 0), V, DEFAULTS)
        assert leg.peak_speed == pytest.approx(V)
        assert leg.duration - length / V == pytest.approx(V / A + A / J + TJ)       # 6.8 s
    flight = fly_path([(0, 0, 0), (0, 0, 100), (300, 0, 100), (300, 0, 0)], V)    # from the takeoff top
    assert flight.reached_s[2] - flight.takeoff_s == pytest.approx(300 / V + V / A + A / J + TJ)


def test_the_first_waypoint_above_home_is_a_short_climb_from_where_the_takeoff_completed():
    """ModeAuto::wp_start starts the waypoint controller at the takeoff's completion point, within its
    stopping distance below the altitude: the takeoff point again is not reached at once."""
    flight = fly_path([(0, 0, 0), (0, 0, 100), (0, 0, 100), (300, 0, 100), (300, 0, 0)], V)
    below = 100.0 - flight.track.position(flight.takeoff_s)[2]
    assert 0 < below <= 0.5 * (0.1 * 2.5) ** 2 / 1.0                     # a tenth of the climb speed, stopped
    climb = leg_scurve((0, 0, below), V, DEFAULTS)
    assert flight.reached_s[2] - flight.takeoff_s == pytest.approx(climb.duration - 0.5 * flight.overlap_s[2])
    assert 0.5 < flight.reached_s[2] - flight.takeoff_s < 1.5


def test_a_10_m_leg_never_reaches_cruise_speed():
    leg = leg_scurve((10, 0, 0), V, DEFAULTS)
    assert leg.peak_speed < 0.3 * V and leg.cruise_time < 1e-9
    assert leg.duration > 7 * (10 / V)
    assert leg.duration == pytest.approx(7.264, abs=1e-3)


@given(st.floats(0.01, 500), st.floats(1.0, 2.0), st.sampled_from([(1, 0, 0), (0, 0, 1), (0, 0, -1), (3, 0, 1)]))
@settings(max_examples=200, deadline=None)
def test_a_leg_takes_longer_the_longer_it_is(length, factor, direction):
    u = np.array(direction, float) / np.linalg.norm(direction)
    short, long = leg_scurve(u * length, V, DEFAULTS), leg_scurve(u * length * factor, V, DEFAULTS)
    assert long.duration >= short.duration - 1e-9
    assert long.accel_time >= short.accel_time - 1e-9


# --- corners ---------------------------------------------------------------------------------

def _firmware_corner(first: SCurve, u, second: SCurve, w, params=DEFAULTS):
    """SCurve::advance_target_along_track stepped at the main loop rate: when the second leg
    starts and when the waypoint is passed, in seconds from the first leg's start."""
    dt = params.dt
    u, w = np.asarray(u, float) / np.linalg.norm(u), np.asarray(w, float) / np.linalg.norm(w)
    t, start = 0.0, None
    while True:
        t += dt
        remaining = first.duration - t
        if start is None:
            if remaining <= 0:
                return first.duration, first.duration
            if t >= first.duration - first.accel_time and remaining <= second.accel_time:
                d1, v1, a1 = (x[0] for x in first.accel_state(remaining / 2))
                d2, v2, a2 = (x[0] for x in second.accel_state(remaining / 2))
                pos, vel, acc = -d1 * u + d2 * w, v1 * u + v2 * w, -a1 * u + a2 * w
                if (np.linalg.norm(pos) < params.radius and np.linalg.norm(vel) < min(first.vel_max, second.vel_max)
                        and math.hypot(acc[0], acc[1]) < params.accel_corner and abs(acc[2]) < params.accel_z):
                    start = t
        elif t - start >= remaining:
            return start, t


CORNERS = [((10, 0, 0), (10, 0, 0)), ((100, 0, 0), (100, 0, 0)), ((100, 0, 0), (0, 10, 0)),
           ((10, 0, 0), (0, 100, 0)), ((15, 0, 0), (-40, 0, 0)), ((100, 0, 0), (-100, 0, 0)),
           ((80, 0, 0), (40, 40, 0)), ((100, 0, 0), (-60, 60, 0)), ((50, 0, 0), (0, 0, 40)), ((0, 0, 40), (50, 0, 0))]


@pytest.mark.parametrize("first, second", CORNERS)
def test_the_corner_blend_is_the_firmwares_loop(first, second):
    a, b = leg_scurve(first, V, DEFAULTS), leg_scurve(second, V, DEFAULTS)
    r = corner_overlap(a, first, b, second, DEFAULTS)
    start, passed = _firmware_corner(a, first, b, second)
    assert a.duration - r == pytest.approx(start, abs=2 * DEFAULTS.dt)
    assert a.duration - r / 2 == pytest.approx(passed, abs=2 * DEFAULTS.dt)


@pytest.mark.parametrize("first, second", CORNERS)
def test_the_blended_target_keeps_within_the_radius_and_the_speed(first, second):
    a, b = leg_scurve(first, V, DEFAULTS), leg_scurve(second, V, DEFAULTS)
    u, w = np.asarray(first, float) / a.length, np.asarray(second, float) / b.length
    r = corner_overlap(a, first, b, second, DEFAULTS)
    assert 0 < r <= min(a.accel_time, b.accel_time) + 1e-12
    d1, v1, _ = (x[0] for x in a.accel_state(r / 2))
    d2, v2, _ = (x[0] for x in b.accel_state(r / 2))
    assert np.linalg.norm(-d1 * u + d2 * w) <= DEFAULTS.radius
    assert np.linalg.norm(v1 * u + v2 * w) <= min(a.vel_max, b.vel_max)
    s = np.linspace(0, r, 200)                     # through the blend, the superposed speed stays bounded
    _, va, _ = a.accel_state(r - s)
    _, vb, _ = b.accel_state(s)
    assert np.linalg.norm(va[:, None] * u + vb[:, None] * w, axis=1).max() <= max(a.vel_max, b.vel_max) + 1e-9


def _square(lengths, turn_deg):
    """A level path at 100 m: one leg per length, turning ``turn_deg`` at every waypoint."""
    pts, x, y, heading = [(0, 0, 0), (0, 0, 100), (0, 0, 100)], 0.0, 0.0, 0.0
    for length in lengths:
        x, y = x + length * math.cos(heading), y + length * math.sin(heading)
        pts.append((x, y, 100))
        heading += math.radians(turn_deg)
    return pts + [(x, y, 0)]


def _pass_speed(length, turn_deg):
    """The target's speed when it passes the waypoint between two ``length`` m legs."""
    leg = leg_scurve((length, 0, 0), V, DEFAULTS)
    turn = math.radians(turn_deg)
    r = corner_overlap(leg, (1, 0, 0), leg, (math.cos(turn), math.sin(turn), 0), DEFAULTS)
    _, speed, _ = leg.accel_state(r / 2)
    return float(np.hypot(speed[0] * (1 + math.cos(turn)), speed[0] * math.sin(turn)))


@pytest.mark.parametrize("length, slower", [(10.0, False), (15.0, False), (40.0, True), (100.0, True)])
def test_a_90_degree_corner_is_slower_than_a_straight_continuation(length, slower):
    straight, corner = fly_path(_square([length, length], 0)), fly_path(_square([length, length], 90))
    assert _pass_speed(length, 90) < _pass_speed(length, 0)          # it always passes the corner slower
    assert corner.overlap_s[3] <= straight.overlap_s[3]
    if slower:                 # and takes longer once the legs are fast enough for the radius to bind
        assert corner.landed_s > straight.landed_s + 0.5
    else:                      # short legs blend over their whole acceleration either way
        assert corner.landed_s == pytest.approx(straight.landed_s)


def test_a_straight_continuation_of_long_legs_flies_as_one_leg():
    two, one = fly_path(_square([120, 80], 0)), fly_path(_square([200], 0))
    assert two.descent_start_s == pytest.approx(one.descent_start_s, abs=1e-6)
    assert two.overlap_s[3] == pytest.approx(V / A + A / J + TJ, abs=1e-6)


def test_stops_at_a_delay_a_repeated_point_and_before_the_landing():
    pts = _square([30, 30, 30], 90)
    fast = fly_path(pts)
    assert fast.overlap_s[3] > 0 and fast.overlap_s[4] > 0 and fast.overlap_s[5] == 0      # the last one stops
    held = fly_path(pts, holds_s=[0, 0, 0, 5, 0, 0, 0])
    assert held.overlap_s[3] == 0
    assert held.reached_s[3] == pytest.approx(fast.latest_s[3] + 5)                     # stopped, then held 5 s
    assert held.landed_s > fast.landed_s + 5
    repeated = fly_path(pts[:4] + [pts[3]] + pts[4:])
    assert repeated.overlap_s[3] == 0 and repeated.reached_s[4] == pytest.approx(repeated.reached_s[3])


def test_a_connector_flies_at_the_vertical_limits():
    pts = [(0, 0, 0), (0, 0, 100), (0, 0, 100), (60, 0, 100), (60, 0, 140), (120, 0, 140), (120, 0, 0)]
    flight = fly_path(pts)
    connector = leg_scurve((0, 0, 40), V, DEFAULTS)
    assert connector.vel_max == 2.5 and connector.accel_max == 1.0
    assert flight.leg_s[3] == pytest.approx(connector.duration)
    assert flight.overlap_s[3] > 0 and flight.overlap_s[4] > 0                     # blended at both corners


# --- takeoff and landing ------------------------------------------------------------------------

def test_the_takeoff_climb_cruises_at_the_climb_speed_and_no_point_mass_climbs_faster():
    assert climb_time(100) - climb_time(50) == pytest.approx(50 / 2.5)
    for height in (3.0, 20.0, 100.0):
        best = _jerk_limited_time(height, 2.5, 1.0, DEFAULTS.jerk_z)
        assert best - 1e-3 <= climb_time(height) <= best + 2.5 / 1.0     # it brakes at half WPNAV_ACCEL_Z
    penalty = climb_time(100) - 100 / 2.5
    assert 2.5 / (2 * 1.0) <= penalty <= 2.5 / (2 * 1.0) + 2.5 / 1.0 + 1.0 / DEFAULTS.jerk_z


def test_the_landing_descends_in_two_speeds():
    assert descent_time(250) - descent_time(100) == pytest.approx(150 / 1.5)
    for height in (20.0, 100.0, 250.0):
        columns = (height - 10) / 1.5 + 10 / 0.5                       # the constant-rate model
        assert columns <= descent_time(height) <= columns + 3.0
    assert descent_time(5) == pytest.approx(5 / 0.5, abs=1.0)          # below LAND_ALT_LOW: LAND_SPEED only


def test_spool_up_liftoff_and_the_land_detector():
    assert spool_up_time(DEFAULTS) == pytest.approx(0.5 * (1 - 0.10 / 0.15))   # from ground idle
    assert spool_up_time(DEFAULTS, armed_s=0.0) == pytest.approx(2.0 + 0.5)   # armed just now: ARMING_DELAY_SEC
    assert spool_up_time(DEFAULTS, armed_s=1.5) == pytest.approx(0.5 + 0.5)   # then from shut down
    assert spool_up_time(DEFAULTS, armed_s=2.2) == pytest.approx(0.5 - 0.2)   # the ground idle ramp under way
    assert liftoff_time(SITL_DEFAULTS) == pytest.approx(0.39 * (1 + 0.5 / GRAVITY) * 2.0)
    flight = fly_path(_square([50], 0), params=SITL_DEFAULTS)
    assert flight.liftoff_s == pytest.approx(spool_up_time(SITL_DEFAULTS) + liftoff_time(SITL_DEFAULTS))
    assert flight.takeoff_s == pytest.approx(flight.liftoff_s + climb_time(100, SITL_DEFAULTS))
    assert flight.landed_s - flight.touchdown_s == LAND_DETECTOR_TRIGGER_SEC
    assert flight.disarmed_s - flight.landed_s == pytest.approx(0.5)
    assert flight.reached_s[-1] == flight.landed_s == flight.duration_s


def test_the_landing_point_is_flown_to_before_the_descent():
    here, there = fly_path(_square([50], 0)), fly_path(_square([50], 0)[:-1] + [(80, 0, 0)])
    approach = leg_scurve((30, 0, 0), V, DEFAULTS)
    assert there.descent_start_s - here.descent_start_s == pytest.approx(approach.duration)


@pytest.mark.parametrize("points, speeds, holds, message", [
    ([(0, 0, 0), (5, 0, 100), (0, 0, 0)], None, None, "straight above"),
    ([(0, 0, 0), (0, 0, 100), (10, 0, 100), (10, 0, 120)], None, None, "below the last waypoint"),
    ([(0, 0, 0), (0, 0, 100)], None, None, "at least 3 points"),
    ([(0, 0, 0), (0, 0, math.nan), (0, 0, 0)], None, None, "finite"),
    ([(0, 0, 0), (0, 0, 100), (10, 0, 100), (10, 0, 0)], [None, 5.0], None, "3 legs"),
    ([(0, 0, 0), (0, 0, 100), (10, 0, 100), (10, 0, 0)], [None, -5.0, None], None, "speed of leg 1"),
    ([(0, 0, 0), (0, 0, 100), (10, 0, 100), (10, 0, 0)], None, [0, 3, 0, 0], "only waypoints"),
])
def test_a_path_the_mission_cannot_be_is_refused(points, speeds, holds, message):
    with pytest.raises(FlightModelError, match=message):
        fly_path(points, speeds, holds_s=holds)


# --- monotone in every leg length (the planner's fuzzy bounds come from alpha-cut ends) ---------

def _path(legs):
    """Level legs ``(length, heading)`` at 100 m, each optionally after a connector to 140 m and back."""
    pts, x, y, z = [(0.0, 0.0, 0.0), (0.0, 0.0, 100.0), (0.0, 0.0, 100.0)], 0.0, 0.0, 100.0
    ends = []
    for length, heading, connector in legs:
        if connector:
            z = 140.0 if z == 100.0 else 100.0
            pts.append((x, y, z))
        x, y = x + length * math.cos(heading), y + length * math.sin(heading)
        pts.append((x, y, z))
        ends.append(len(pts) - 1)
    return pts + [(x, y, 0.0)], ends


LEGS = st.lists(st.tuples(st.floats(0.2, 200), st.floats(-math.pi, math.pi), st.sampled_from([False, False, True])),
                min_size=1, max_size=5)


@given(LEGS, st.data())
@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
def test_times_do_not_decrease_when_a_leg_gets_longer(legs, data):
    k = data.draw(st.integers(0, len(legs) - 1))
    factor = data.draw(st.floats(1.0, 1.5))
    longer = list(legs)
    longer[k] = (legs[k][0] * factor, *legs[k][1:])
    (pts, ends), (pts2, _) = _path(legs), _path(longer)
    a, b = fly_path(pts), fly_path(pts2)
    tol = 1e-7
    for name in ("landed_s", "touchdown_s", "disarmed_s", "descent_start_s"):
        assert getattr(b, name) >= getattr(a, name) - tol, name
    assert all(y >= x - tol for x, y in zip(a.latest_s, b.latest_s))
    assert all(y >= x - tol for x, y in zip(a.earliest_s, b.earliest_s))
    assert all(e - tol <= r <= late + tol for e, r, late in zip(a.earliest_s, a.reached_s, a.latest_s))
    # MISSION_ITEM_REACHED of the longer leg's own waypoint and of every later one
    assert all(y >= x - tol for x, y in zip(a.reached_s[ends[k]:], b.reached_s[ends[k]:]))


def test_a_longer_next_leg_can_pass_the_waypoint_before_it_earlier():
    """The one exception, the firmware's: a longer next leg accelerates longer, so the blend starts sooner."""
    short, long = fly_path(_square([100, 10], 90)), fly_path(_square([100, 12], 90))
    assert long.reached_s[3] < short.reached_s[3]
    assert long.earliest_s[3] == short.earliest_s[3] and long.latest_s[3] == short.latest_s[3]
    assert long.landed_s > short.landed_s


# --- the measured SITL flights of simulation-2 (issue 22) -----------------------------------------

MEASURED = {   # drone: (takeoff, airways, last waypoint to landed) in seconds, ArduCopter V4.7.0-dev SITL
    "drone-001": (46.1, 70.0, 85.4),
    "drone-012": (106.1, 88.0, 185.0),
}


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    from zsp.cli import main
    out = tmp_path_factory.mktemp("plans")
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        assert main(["export", "simulation-2", "--format", "plan", "--out", str(out)]) == 0
    return out


def _mission_path(plan):
    """The mission's points in local metres from home, and each leg's commanded speed."""
    from missions.items import Command
    from missions.qgc_plan import read_qgc_plan
    from planner.airspace.geo import LocalProjection
    mission = read_qgc_plan(plan)
    projection = LocalProjection(mission.home.lat, mission.home.lon)
    points, speeds, speed = [(0.0, 0.0, 0.0)], [], None
    for item in mission.real_items:
        if item.command == Command.DO_CHANGE_SPEED:
            speed = item.param2
            continue
        x, y = projection.to_xy([(item.x / 1e7, item.y / 1e7)])[0]
        if item.command == Command.NAV_TAKEOFF:
            x = y = 0.0                                  # ModeAuto::takeoff_start climbs on the spot
        assert item.command in (Command.NAV_TAKEOFF, Command.NAV_WAYPOINT, Command.NAV_LAND)
        speeds.append(speed)
        points.append((x, y, item.z))
    return points, speeds


@pytest.mark.parametrize("drone", sorted(MEASURED))
def test_the_model_flies_the_measured_sitl_missions_of_simulation_2(exported, drone):
    points, speeds = _mission_path(exported / f"{drone}.plan")
    flight = fly_path(points, speeds, params=SITL_DEFAULTS)
    takeoff, airways, landing = MEASURED[drone]
    model = (flight.takeoff_s, flight.reached_s[-2] - flight.takeoff_s, flight.landed_s - flight.reached_s[-2])
    height = points[1][2]
    airway_m = sum(math.dist(p, q) for p, q in zip(points[2:-2], points[3:-1]))
    constant_rate = (height / 2.5, airway_m / V, (height - 10) / 1.5 + 10 / 0.5)     # planner.flight.model
    for measured, ours, old in zip(MEASURED[drone], model, constant_rate):
        assert ours == pytest.approx(measured, rel=0.05)                # within 5 % of the real autopilot
        assert abs(ours - measured) < abs(old - measured)               # closer than constant speed
    assert sum(model) == pytest.approx(sum(MEASURED[drone]), rel=0.04)


# --- where the target is between reach times (the simulated vehicles fly this) -----------------

@pytest.mark.parametrize("delta", [(0.3, 0, 0), (10, 0, 0), (68, 0, 0), (150, 0, 0), (0, 0, 40)])
def test_along_a_leg_is_the_integrated_jerk_law_through_the_deceleration(delta):
    leg = leg_scurve(delta, V, DEFAULTS)
    t, p, v, _, _ = _integrate(_jerk_law(leg), leg.duration).T
    for s in np.linspace(0, leg.duration, 41):
        k = min(int(np.searchsorted(t, s)), len(t) - 1)
        dist, speed = leg.along(float(t[k]))
        assert dist == pytest.approx(p[k], abs=1e-3 * max(1.0, leg.peak_speed))
        assert speed == pytest.approx(v[k], abs=2e-3 * max(1.0, leg.accel_max))
    assert leg.along(-1.0) == (0.0, 0.0) and leg.along(leg.duration + 1.0) == (leg.length, 0.0)


def _finite_difference_speed(track, t, h=1e-3):
    return (track.position(t + h) - track.position(t - h)) / (2 * h)


@given(LEGS)
@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
def test_the_track_passes_each_waypoint_within_its_radius_and_moves_as_its_velocity_says(legs):
    pts, _ = _path(legs)
    flight = fly_path(pts)
    track = flight.track
    for k in range(2, len(pts) - 1):                    # each waypoint, when it is reported reached
        position = track.position(flight.reached_s[k])
        limit = DEFAULTS.radius if flight.overlap_s[k] > 0 else 1e-6
        assert np.linalg.norm(position - pts[k]) <= limit + 1e-6
    assert np.allclose(track.position(flight.landed_s), pts[-1]) and np.allclose(track.position(0.0), pts[0])
    assert track.position(flight.takeoff_s)[2] == pytest.approx(pts[1][2], abs=0.05)   # within its stopping distance
    times = np.linspace(0.0, flight.disarmed_s, 400)
    top = max(max(p[2] for p in pts), 0.0)
    for t in times:
        if min(abs(t - flight.takeoff_s), abs(t - flight.touchdown_s)) < 2e-3:
            continue                 # the climb ends a few cm short of the takeoff point; touching down stops it
        position, velocity, _ = track.at(t)
        assert -1e-9 <= position[2] <= top + 1e-6
        assert velocity == pytest.approx(_finite_difference_speed(track, t), abs=2e-2)
        assert np.linalg.norm(velocity) <= V + 1e-6


def test_the_track_climbs_cruises_and_descends_as_the_columns_are_timed():
    flight = fly_path(_square([300], 0), params=SITL_DEFAULTS)
    track = flight.track
    assert track.at(flight.liftoff_s - 0.1)[0][2] == 0.0                          # on the ground until liftoff
    climb = [track.position(t)[2] for t in np.linspace(flight.liftoff_s, flight.takeoff_s, 200)]
    assert climb == sorted(climb) and climb[-1] == pytest.approx(100.0, abs=0.05)
    assert track.at(flight.liftoff_s + 20.0)[1][2] == pytest.approx(2.5)          # WPNAV_SPEED_UP
    cruise = 0.5 * (flight.takeoff_s + flight.descent_start_s)
    _, velocity, heading = track.at(cruise)
    assert velocity == pytest.approx([V, 0.0, 0.0]) and heading == pytest.approx(90.0)   # east: +x
    descent = [track.position(t)[2] for t in np.linspace(flight.descent_start_s, flight.touchdown_s, 200)]
    assert descent == sorted(descent, reverse=True) and descent[0] == 100.0
    assert track.at(flight.descent_start_s + 20.0)[1][2] == pytest.approx(-1.5)   # WPNAV_SPEED_DN
    assert track.at(flight.touchdown_s - 1.0)[1][2] == pytest.approx(-0.5, abs=1e-6)       # LAND_SPEED
    assert track.position(flight.touchdown_s)[2] == 0.0


def test_fly_home_flies_its_points_blended_and_lands_after_the_last():
    here = fly_home([(0, 0, 100)], params=SITL_DEFAULTS)                         # a landing where it hovers
    assert here.touchdown_s == pytest.approx(descent_time(100, SITL_DEFAULTS))
    assert here.landed_s - here.touchdown_s == LAND_DETECTOR_TRIGGER_SEC and here.disarmed_s > here.landed_s
    back = fly_home([(0, 0, 100), (200, 0, 100), (200, 150, 100), (0, 0, 2)], holds_s=[0, 0, 0, 5])
    assert back.reached_s[1] < back.reached_s[2] < back.reached_s[3]
    assert np.linalg.norm(back.track.position(back.reached_s[1]) - (200, 0, 100)) <= DEFAULTS.radius   # blended
    assert back.descent_start_s == pytest.approx(back.reached_s[3])                 # held 5 s, then down
    assert back.touchdown_s - back.descent_start_s == pytest.approx(descent_time(2))
    assert np.allclose(back.track.position(back.landed_s), (0, 0, 0))
    straight = fly_home([(0, 0, 100), (100, 0, 100), (200, 0, 100)])
    assert straight.descent_start_s == pytest.approx(fly_home([(0, 0, 100), (200, 0, 100)]).descent_start_s)
    with pytest.raises(FlightModelError, match="above the ground"):
        fly_home([(0, 0, 0)])
