"""planner.flight.px4 (PX4's AUTO mission flight) against independent oracles.

1. The firmware's loop itself, every step on three axes (tests/_px4_oracle.py, re-implemented from
   PX4's C++: per-axis smoothing with time synchronisation, the L1 point in turns, the off-track
   re-targeting, the navigator's acceptance): the model, one axis along each leg, reaches every item
   and touches down within 1 s of it with the missions' 2 m acceptance radius (measured: within
   0.72 s, at the 90-degree corner, where the firmware flies back to the track), within 2 s with
   NAV_ACC_RAD's 10 m (measured 1.9 s early after a zig-zag of 20 m legs, whose acceptance circles
   overlap: the firmware's path through them is longer than the model's straight cuts).
2. Closed forms: VelocitySmoothing from rest to a constant setpoint is one jerk-acceleration-jerk
   profile; the landing's descent below MPC_LAND_ALT2 is MPC_LAND_SPEED.
3. Properties: a longer leg or a slower speed never lands sooner (by more than one 10 ms loop step:
   the firmware's reach times are whole steps too).
"""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings, strategies as st

from _px4_oracle import Px4Oracle
from planner.errors import FlightModelError, ScenarioError
from planner.flight._px4_kernel import smoother_step
from planner.flight.px4 import PX4_DEFAULTS, Px4Parameters, fly_path, max_speed_from_distance

ALT = 30.0


def _turn(degrees: float, leg: float = 60.0) -> list[tuple[float, float, float]]:
    a = math.radians(degrees)
    corner = (leg + leg * math.cos(a), leg * math.sin(a))
    return [(0, 0, 0), (0, 0, ALT), (0, 0, ALT), (leg, 0, ALT), (*corner, ALT), (*corner, 0)]


MISSIONS = {
    "straight": [(0, 0, 0), (0, 0, ALT), (0, 0, ALT), (200, 0, ALT), (200, 0, 0)],
    "diagonal": [(0, 0, 0), (0, 0, ALT), (0, 0, ALT), (100, 100, ALT), (100, 100, 0)],
    "turn 30": _turn(30), "turn 90": _turn(90), "turn 150": _turn(150),
    "zig-zag and a connector": [(0, 0, 0), (0, 0, ALT), (0, 0, ALT), (20, 0, ALT), (40, 5, ALT), (60, 0, ALT),
                                (80, 10, ALT), (80, 10, ALT + 20), (120, 10, ALT + 20), (120, 10, 0)],
}


@pytest.mark.parametrize(("radius", "tolerance"), [(2.0, 1.0), (10.0, 2.0)])
@pytest.mark.parametrize("name", sorted(MISSIONS))
def test_the_model_reaches_every_item_when_the_firmware_loop_does(name, radius, tolerance):
    points, speed = MISSIONS[name], 10.0
    model = fly_path(points, speed, radii_m=[radius] * len(points))
    reached, touchdown = Px4Oracle(PX4_DEFAULTS, points, [speed] * len(points), radius).fly()
    assert len(reached) == len(model.reached_s)
    for k, (mine, firmware) in enumerate(zip(model.reached_s, reached)):
        assert mine == pytest.approx(firmware, abs=tolerance), (name, k)
    assert model.touchdown_s == pytest.approx(touchdown, abs=tolerance)
    assert model.landed_s - model.touchdown_s == pytest.approx(PX4_DEFAULTS.LNDMC_TRIG_TIME)


def test_a_constant_setpoint_is_one_jerk_limited_profile():
    """From rest to v under a and j: jerk for a/j, then a for v/a - a/j, then jerk back (v >= a^2/j)."""
    p, v = PX4_DEFAULTS, 10.0
    a, j, dt = p.MPC_ACC_HOR, p.MPC_JERK_AUTO, p.dt
    acc = speed = x = t = 0.0
    while abs(speed - v) > 1e-9:
        acc, speed, x = smoother_step(acc, speed, x, j, a, math.inf, v, dt)
        t += dt
        assert acc <= a + 1e-9
    total = v / a + a / j
    assert t == pytest.approx(total, abs=dt)
    assert x == pytest.approx(0.5 * v * total + v * (t - total), abs=1e-6)   # symmetric: mean speed v / 2


def test_the_braking_curve_stops_at_the_distance_it_was_given():
    p = PX4_DEFAULTS
    b = 4 * p.MPC_ACC_HOR ** 2 / p.MPC_JERK_AUTO
    for distance in (0.5, 5.0, 50.0):
        v = max_speed_from_distance(p.MPC_JERK_AUTO, p.MPC_ACC_HOR, distance, 0.0)
        assert v * v + b * v == pytest.approx(2 * p.MPC_ACC_HOR * distance)  # v^2 = 2 a (d - v 2a/j)


def test_the_landing_ends_at_the_landing_speed():
    flight = fly_path(MISSIONS["straight"], 10.0)
    below = [flight.track.at(flight.touchdown_s - s)[1][2] for s in (0.5, 1.0, 2.0)]
    assert below == pytest.approx([-PX4_DEFAULTS.MPC_LAND_SPEED] * 3, abs=1e-6)
    assert flight.track.at(flight.touchdown_s + 1)[0][2] == 0


def test_the_spool_up_waits_only_for_a_vehicle_armed_just_now():
    path = MISSIONS["straight"]
    long_armed, just_armed = fly_path(path), fly_path(path, armed_s=0.0)
    assert just_armed.takeoff_s - long_armed.takeoff_s == pytest.approx(PX4_DEFAULTS.COM_SPOOLUP_TIME, abs=0.011)


def test_a_hold_stops_at_the_waypoint_and_waits():
    path = _turn(30)
    through = fly_path(path, 10.0)
    held = fly_path(path, 10.0, holds_s=[0, 0, 0, 10.0, 0, 0], radii_m=[2.0] * len(path))
    assert held.reached_s[3] - through.reached_s[3] > 10.0                # braked to a stop, then held
    position, velocity, _ = held.track.at(held.reached_s[3] - 0.1)
    assert math.dist(position[:2], path[3][:2]) < 0.1 and math.hypot(*velocity[:2]) < 0.1


@settings(max_examples=40, deadline=None)
# Legs at least twice NAV_ACC_RAD (10 m): PX4 takes a waypoint as reached wherever the vehicle is within its
# acceptance radius (mission_block.cpp is_mission_item_reached: dist_xy <= acceptance radius), so where a leg is
# shorter than two radii the vehicle may switch to the next waypoint before the turn and a longer or slower path
# land sooner in the firmware itself (legs [(5, 0), (12, 121)] at 3 m/s land 60 ms sooner in tests/_px4_oracle.py
# with the first leg 1 m longer; in this model [(12, 0), (12, 149), (12, -140)] at 3 m/s 90 ms sooner with the
# second 1 m longer, and up to 0.49 s over turns of 100-150 deg with 12 m legs, 0.29 s with 15 m ones, never
# with 20-30 m ones).
@given(legs=st.lists(st.tuples(st.floats(20, 120), st.floats(-150, 150)), min_size=1, max_size=5),
       longer=st.floats(0.5, 50), which=st.integers(0, 4), speed=st.floats(3, 12), slower=st.floats(0.5, 2.5))
def test_a_longer_leg_or_a_slower_speed_never_lands_sooner(legs, longer, which, speed, slower):
    def path(lengths):
        points, heading, x, y = [(0, 0, 0), (0, 0, ALT), (0, 0, ALT)], 0.0, 0.0, 0.0
        for length, turn in lengths:
            heading += math.radians(turn)
            x, y = x + length * math.cos(heading), y + length * math.sin(heading)
            points.append((x, y, ALT))
        return [*points, (x, y, 0)]

    k = which % len(legs)
    stretched = [(length + (longer if i == k else 0.0), turn) for i, (length, turn) in enumerate(legs)]
    # the firmware's loop decides each switch (a waypoint reached, a landing stage) on a 10 ms step, so
    # a longer or slower leg may move each switch a step earlier, which the later legs carry on: one
    # step per item (e.g. legs [(5, 0), (12, 115)] land 20 ms sooner at 2 m/s than at 3 m/s)
    base = fly_path(path(legs), speed).landed_s
    slack = PX4_DEFAULTS.dt * len(path(legs)) + 1e-9
    assert fly_path(path(stretched), speed).landed_s >= base - slack
    assert fly_path(path(legs), max(speed - slower, 0.5)).landed_s >= base - slack


def test_parameters_are_px4_s_and_bad_ones_are_refused_by_name():
    assert (PX4_DEFAULTS.MPC_XY_CRUISE, PX4_DEFAULTS.MPC_ACC_HOR, PX4_DEFAULTS.MPC_JERK_AUTO, PX4_DEFAULTS.NAV_ACC_RAD,
            PX4_DEFAULTS.MPC_LAND_SPEED) == (5.0, 3.0, 4.0, 10.0, 0.7)
    assert Px4Parameters.from_parameters({"NAV_ACC_RAD": 2, "WPNAV_SPEED": 500}).NAV_ACC_RAD == 2.0
    with pytest.raises(FlightModelError, match="parameter MPC_ACC_HOR: must be a finite number > 0"):
        Px4Parameters.from_parameters({"MPC_ACC_HOR": 0})
    assert PX4_DEFAULTS.land_speed(7.5) == pytest.approx(0.5 * (0.7 + 1.5))  # between MPC_LAND_ALT2 and ALT1


def test_an_aircraft_firmware_and_its_parameters_are_checked_naming_the_field():
    from zsp.scenario import load_scenario
    import json
    from pathlib import Path

    data = json.loads((Path(__file__).parent / "data" / "golden.json").read_text())
    data["aircraft"] = {"mine": {"base": "iris-plus", "firmware": "inav"}}
    with pytest.raises(ScenarioError, match=r"aircraft\.mine\.firmware: expected one of \['arducopter', 'px4'\], "
                                            r"got 'inav'"):
        load_scenario(data)
    data["aircraft"] = {"mine": {"base": "iris-plus", "firmware": "px4", "autopilot": {"WPNAV_SPEED": 500}}}
    with pytest.raises(ScenarioError, match=r"aircraft\.mine\.autopilot\.WPNAV_SPEED: not a parameter the autopilot "
                                            r"model reads for firmware 'px4'"):
        load_scenario(data)
    data["aircraft"] = {"mine": {"base": "iris-plus", "firmware": "px4", "autopilot": {"NAV_ACC_RAD": 2}}}
    assert load_scenario(data).aircraft["mine"].autopilot == (("NAV_ACC_RAD", 2.0),)
