"""gateway.fence: which parameters switch an uploaded fence on and set the failsafe return, per flavour,
in which order, and how the fleet sets the ones it must read first."""

from __future__ import annotations

import pytest
from hypothesis import given, strategies as st

from gateway.errors import GatewayInputError
from gateway.fence import (FAILSAFE_ACTION_STRAIGHT_RETURNS, FS_GCS_STRAIGHT_RETURNS, FS_THR_STRAIGHT_RETURNS,
                           AtLeast, AtMost, ConditionalSetting, ReplaceReturn, Setting, fence_parameters)
from gateway.fleet import Target, upload_fleet
from gateway.params import ParamTiming
from missions.build import smartrtl_points_needed
from missions.items import Flavour, Mission
from sitl_stubs.params import ARDUPILOT_TABLE, PX4_TABLE
from _gateway_fixtures import mission

#: The ArduCopter failsafe returns, in their order (gateway.fence.ARDUPILOT_FAILSAFE_RETURNS).
FAILSAFES = (("FS_THR_ENABLE", 5), ("FS_GCS_ENABLE", 4), ("FS_DR_ENABLE", 4), ("BATT_FS_LOW_ACT", 4),
             ("BATT_FS_CRT_ACT", 4))
TIMING = ParamTiming(reply=0.3, stall=0.3, retries=8)


def fenced(flavour, fence_altitude=None, fence=4, n=4) -> Mission:
    base = mission(flavour, n, fence=fence)
    return Mission(items=base.items, home=base.home, flavour=flavour, fence=base.fence, fence_altitude=fence_altitude)


def smartrtl(m: Mission) -> tuple:
    return ("SRTL_POINTS", smartrtl_points_needed(m.real_items)), ("SRTL_ACCURACY", 2.0)


def test_ardupilot_polygon_ceiling_and_floor_smartrtl_failsafes_then_action_and_enable_last():
    m = fenced(Flavour.ARDUPILOT, (20.0, 120.0))
    params, notes = fence_parameters(m, Flavour.ARDUPILOT)
    assert params == (("FENCE_TYPE", 1 | 4 | 8), ("FENCE_ALT_MAX", 120.0), ("FENCE_ALT_MIN", 20.0), *smartrtl(m),
                      *FAILSAFES, ("FENCE_ACTION", 5), ("FENCE_ENABLE", 1))
    assert notes == ()
    kinds = [type(p) for p in params]
    assert kinds[3:10] == [AtLeast, AtMost] + [ReplaceReturn] * 5
    assert kinds[:3] == [Setting] * 3 and kinds[10:] == [Setting] * 2


def test_ardupilot_without_a_floor_or_without_altitudes_has_no_altitude_fence_bits():
    m = fenced(Flavour.ARDUPILOT, (0.0, 120.0))
    no_floor, _ = fence_parameters(m, Flavour.ARDUPILOT)
    assert no_floor[0] == ("FENCE_TYPE", 1 | 4) and "FENCE_ALT_MIN" not in dict(no_floor)
    m = fenced(Flavour.ARDUPILOT)
    polygon_only, _ = fence_parameters(m, Flavour.ARDUPILOT)
    assert polygon_only == (("FENCE_TYPE", 4), *smartrtl(m), *FAILSAFES, ("FENCE_ACTION", 5), ("FENCE_ENABLE", 1))


def test_px4_mission_path_return_ceiling_then_action_and_a_note_for_the_floor_it_cannot_enforce():
    params, notes = fence_parameters(fenced(Flavour.PX4, (20.0, 120.0)), Flavour.PX4)
    assert params == (("RTL_TYPE", 2), ("GF_MAX_VER_DIST", 120.0), ("GF_ACTION", 3))
    assert not any(isinstance(p, ConditionalSetting) for p in params)
    assert notes == ("PX4 has no geofence floor parameter: the 20 m floor is not enforced",)
    assert fence_parameters(fenced(Flavour.PX4), Flavour.PX4) == ((("RTL_TYPE", 2), ("GF_ACTION", 3)), ())


def test_no_fence_no_parameters_and_a_generic_autopilot_gets_a_note():
    assert fence_parameters(fenced(Flavour.ARDUPILOT, (20.0, 120.0), fence=0), Flavour.ARDUPILOT) == ((), ())
    assert fence_parameters(fenced(Flavour.PX4, fence=0), Flavour.PX4) == ((), ())
    params, notes = fence_parameters(fenced(Flavour.GENERIC, (20.0, 120.0)), Flavour.GENERIC)
    assert params == () and "not switched on" in notes[0]


@pytest.mark.parametrize("flavour, bounds, match", [
    (Flavour.ARDUPILOT, (20.0, 1001.0), "FENCE_ALT_MAX would be 1001 m, outside its range 10..1000 m"),
    (Flavour.ARDUPILOT, (0.0, 5.0), "FENCE_ALT_MAX would be 5 m"),
    (Flavour.ARDUPILOT, (150.0, 300.0), "FENCE_ALT_MIN would be 150 m, outside its range -100..100 m"),
    (Flavour.PX4, (0.0, 10500.0), "GF_MAX_VER_DIST would be 10500 m"),
])
def test_altitudes_outside_a_parameters_range_are_refused(flavour, bounds, match):
    with pytest.raises(GatewayInputError, match=match):
        fence_parameters(fenced(flavour, bounds), flavour)


@given(floor=st.floats(0, 100), height=st.floats(1, 900), flavour=st.sampled_from([Flavour.ARDUPILOT, Flavour.PX4]))
def test_every_parameter_exists_in_the_firmware_table_with_a_value_its_type_holds_and_enabling_comes_last(
        floor, height, flavour):
    ceiling = max(floor + height, 10.0)
    params, _ = fence_parameters(fenced(flavour, (floor, ceiling)), flavour)
    table = {spec.name: spec for spec in (ARDUPILOT_TABLE if flavour is Flavour.ARDUPILOT else PX4_TABLE)}
    assert {name for name, _ in params} <= set(table)
    assert all(isinstance(value, float) == (table[name].type.name == "REAL32") for name, value in params)
    assert len({name for name, _ in params}) == len(params)                       # each once
    assert params[-1][0] == ("FENCE_ENABLE" if flavour is Flavour.ARDUPILOT else "GF_ACTION")
    assert dict(params).get("FENCE_ALT_MAX", dict(params).get("GF_MAX_VER_DIST")) == ceiling


# --- the decisions of the parameters read first -----------------------------------------------

@pytest.mark.parametrize("name, target, straight", [
    ("FS_THR_ENABLE", 5, FS_THR_STRAIGHT_RETURNS), ("FS_GCS_ENABLE", 4, FS_GCS_STRAIGHT_RETURNS),
    ("FS_DR_ENABLE", 4, FAILSAFE_ACTION_STRAIGHT_RETURNS), ("BATT_FS_LOW_ACT", 4, FAILSAFE_ACTION_STRAIGHT_RETURNS),
    ("BATT_FS_CRT_ACT", 4, FAILSAFE_ACTION_STRAIGHT_RETURNS)])
def test_a_failsafe_is_replaced_only_where_it_flies_the_straight_rtl(name, target, straight):
    setting = dict((s.name, s) for s in fence_parameters(fenced(Flavour.ARDUPILOT), Flavour.ARDUPILOT)[0])[name]
    assert setting == (name, target)
    for value in range(8):
        apply, why = setting.decide(float(value))           # ArduPilot's C cast: integers arrive as floats
        assert apply == (value in straight)
        assert (why is None) == apply and (apply or f"{name}={value} kept" in why)
    assert setting.decide(target) == (False, f"{name}={target} kept (no straight-line return)")


def test_the_straight_returns_are_the_firmwares():
    """ArduCopter/defines.h FS_THR_ENABLED_* / FS_GCS_ENABLED_* and Copter.h FailsafeAction: RTL, the
    removed 'continue' (flown as RTL), SmartRTL-or-RTL and Auto-DO_LAND_START-or-RTL; never off, Land,
    SmartRTL-or-Land, Brake-or-Land or Terminate."""
    assert FS_THR_STRAIGHT_RETURNS == {1, 2, 4, 6}          # 0 off, 3 Land, 5 SmartRTL or Land, 7 Brake or Land
    assert FS_GCS_STRAIGHT_RETURNS == {1, 2, 3, 6}          # 0 off, 4 SmartRTL or Land, 5 Land, 7 Brake or Land
    assert FAILSAFE_ACTION_STRAIGHT_RETURNS == {2, 3, 6}    # 0 none, 1 Land, 4 SmartRTL or Land, 5 Terminate, 7


def test_smartrtl_points_are_only_read_and_accuracy_only_lowered():
    points, accuracy = AtLeast("SRTL_POINTS", 101), AtMost("SRTL_ACCURACY", 2.0)
    assert points.decide(300) == (False, None) and points.decide(101) == (False, None)
    assert points.decide(100)[0] is False and "below the 101 points" in points.decide(100)[1]
    assert points.decide(0)[0] is False and "SmartRTL is off" in points.decide(0)[1]
    assert accuracy.decide(2.0) == (False, None) and accuracy.decide(1.0) == (False, None)
    assert accuracy.decide(5.0) == (True, None)
    assert accuracy.decide(0.0)[0] is False and "until a reboot" in accuracy.decide(0.0)[1]


def test_the_points_estimate_counts_position_items():
    m = fenced(Flavour.ARDUPILOT, n=10)                     # a takeoff and 9 waypoints
    assert smartrtl_points_needed(m.real_items) == 3 * 10 + 2


# --- the fleet, against the simulated vehicles ------------------------------------------------

def test_the_fleet_sets_the_return_on_both_flavours_and_reads_every_parameter_back(sitl_peer):
    ardupilot = sitl_peer("ardupilot", system_id=1, heartbeat_period_s=0.1)
    px4 = sitl_peer("px4", system_id=2, heartbeat_period_s=0.1)
    reports = upload_fleet([Target("a", ardupilot.url, 1, lambda f: fenced(f, (20.0, 120.0))),
                            Target("p", px4.url, 2, lambda f: fenced(f, (20.0, 120.0)))], param_timing=TIMING)
    assert [(r.drone, r.error) for r in reports if not r.ok] == []
    # The stub holds ArduCopter's defaults: radio failsafe RTL (1) and dead reckoning RTL (2) are
    # replaced; the ground-station failsafe (0, off) and the battery actions (0, warn only) are kept.
    assert reports[0].parameters == {"FENCE_TYPE": 13, "FENCE_ALT_MAX": 120.0, "FENCE_ALT_MIN": 20.0,
                                     "FS_THR_ENABLE": 5, "FS_DR_ENABLE": 4, "FENCE_ACTION": 5, "FENCE_ENABLE": 1}
    assert [ardupilot.param(n) for n in ("FS_THR_ENABLE", "FS_GCS_ENABLE", "FS_DR_ENABLE", "BATT_FS_LOW_ACT",
                                         "BATT_FS_CRT_ACT", "FENCE_ACTION", "FENCE_ENABLE", "SRTL_ACCURACY")] == \
        [5, 0, 4, 0, 0, 5, 1, 2.0]
    assert "failsafe: FS_GCS_ENABLE=0 kept (no straight-line return); BATT_FS_LOW_ACT=0 kept " \
           "(no straight-line return); BATT_FS_CRT_ACT=0 kept (no straight-line return)" in reports[0].notes
    assert reports[1].parameters == {"RTL_TYPE": 2, "GF_MAX_VER_DIST": 120.0, "GF_ACTION": 3}
    assert (px4.param("RTL_TYPE"), px4.param("GF_ACTION")) == (2, 3)


def test_an_operators_failsafe_choice_that_is_no_straight_return_is_left_and_said(sitl_peer):
    peer = sitl_peer("ardupilot", heartbeat_period_s=0.1)
    for name, value in (("FS_THR_ENABLE", 0), ("FS_GCS_ENABLE", 3), ("BATT_FS_LOW_ACT", 1), ("BATT_FS_CRT_ACT", 6),
                        ("SRTL_POINTS", 10), ("SRTL_ACCURACY", 5.0)):
        peer.set_param(name, value)
    (report,) = upload_fleet([Target("a", peer.url, 1, lambda f: fenced(f))], param_timing=TIMING)
    assert report.ok, report.error
    # Off (no radio) and Land stay; SmartRTL-or-RTL and Auto-or-RTL become SmartRTL or Land.
    assert [peer.param(n) for n in ("FS_THR_ENABLE", "FS_GCS_ENABLE", "BATT_FS_LOW_ACT", "BATT_FS_CRT_ACT")] == \
        [0, 4, 1, 4]
    assert peer.param("SRTL_POINTS") == 10 and peer.param("SRTL_ACCURACY") == 2.0
    (note,) = [n for n in report.notes if n.startswith("failsafe: ")]
    assert "FS_THR_ENABLE=0 kept" in note and "BATT_FS_LOW_ACT=1 kept" in note
    assert f"SRTL_POINTS=10 is below the {smartrtl_points_needed(fenced(Flavour.ARDUPILOT).real_items)} points" in note


def test_skipping_the_fence_parameters_leaves_the_failsafes_alone_too(sitl_peer):
    peer = sitl_peer("ardupilot", heartbeat_period_s=0.1)
    (report,) = upload_fleet([Target("a", peer.url, 1, lambda f: fenced(f))], enable_fence=False)
    assert report.ok and report.parameters == {}
    assert (peer.param("FENCE_ACTION"), peer.param("FS_THR_ENABLE"), peer.param("FS_DR_ENABLE")) == (1, 1, 2)
