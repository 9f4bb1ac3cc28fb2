"""The parameters a mission's times assume: what planner.flight.vehicle lists, what the plan is timed with, and
the upload setting and reading each back on simulated ArduPilot and PX4 vehicles over loopback, which fly them."""

from __future__ import annotations

from dataclasses import replace

import pytest

from gateway.fleet import Target, Verdict, upload_fleet
from gateway.params import ParamTiming
from missions.items import Flavour, Mission
from planner.flight.aircraft import IRIS_PLUS, M210
from planner.flight.flown import MissionTimes
from planner.flight.flown_px4 import Px4MissionTimes
from planner.flight.vehicle import vehicle_parameters
from planner.planning import plan
from sitl_stubs.faults import FaultScript, LinkFaults
from sitl_stubs.peer import px4_flown
from zsp.jobs import mission_builder
from zsp.scenario import load_scenario
from _gateway_fixtures import mission

TIMING = ParamTiming(reply=0.3, stall=0.3, retries=8)
PARAMS_ONLY = frozenset({"PARAM_REQUEST_LIST", "PARAM_REQUEST_READ", "PARAM_SET", "PARAM_VALUE"})


def test_the_rates_in_each_firmwares_names_and_units():
    assert dict(vehicle_parameters(IRIS_PLUS, "arducopter")) == {
        "WPNAV_SPEED_UP": 250.0, "WPNAV_SPEED_DN": 150.0, "LAND_SPEED": 50.0, "LAND_ALT_LOW": 1000.0}
    px4 = vehicle_parameters(M210, "px4")
    assert dict(px4) == {"MPC_Z_VEL_MAX_DN": 2.0, "MPC_Z_V_AUTO_UP": 3.0, "MPC_Z_V_AUTO_DN": 2.0,
                         "MPC_LAND_SPEED": 0.5, "MPC_LAND_ALT2": 10.0}
    names = [n for n, _ in px4]      # the limit before the speed PX4 keeps within it
    assert names.index("MPC_Z_VEL_MAX_DN") < names.index("MPC_Z_V_AUTO_DN")


def test_the_types_own_parameters_replace_a_rate_and_stay_out_of_the_other_firmware():
    tuned = replace(IRIS_PLUS, firmware="px4", autopilot={"MPC_LAND_SPEED": 0.9, "MPC_ACC_HOR": 2.0})
    assert dict(vehicle_parameters(tuned))["MPC_LAND_SPEED"] == 0.9
    assert dict(vehicle_parameters(tuned))["MPC_ACC_HOR"] == 2.0
    assert "MPC_ACC_HOR" not in dict(vehicle_parameters(tuned, "arducopter"))
    assert dict(vehicle_parameters(replace(IRIS_PLUS, land_speed_m_s=0.55), "arducopter"))["LAND_SPEED"] == 55.0


def test_the_plan_is_timed_with_exactly_those_values():
    """What the times model flies is what the vehicle is told to hold (each its own field, not the list)."""
    network = load_scenario("city").network
    for aircraft in (IRIS_PLUS, M210):
        px4 = Px4MissionTimes(network, aircraft, 1.0).params
        assert (px4.MPC_Z_V_AUTO_UP, px4.MPC_Z_V_AUTO_DN, px4.MPC_Z_VEL_MAX_DN, px4.MPC_LAND_SPEED,
                px4.MPC_LAND_ALT2) == (aircraft.climb_rate_m_s, aircraft.descent_rate_m_s, aircraft.descent_rate_m_s,
                                       aircraft.land_speed_m_s, aircraft.land_alt_low_m)
        ardu = MissionTimes(network, aircraft, 1.0).params
        assert (ardu.WPNAV_SPEED_UP, ardu.WPNAV_SPEED_DN, ardu.LAND_SPEED, ardu.LAND_ALT_LOW) == pytest.approx(
            (100 * aircraft.climb_rate_m_s, 100 * aircraft.descent_rate_m_s, 100 * aircraft.land_speed_m_s,
             100 * aircraft.land_alt_low_m))


def test_a_scenarios_missions_carry_them_for_the_flavour_they_are_built_for():
    scenario = load_scenario("city")
    drone_plan = next(p for p in plan(scenario.airspace, algorithms=("dijkstra",)) if p.dijkstra is not None)
    build = mission_builder(scenario, drone_plan.drone, drone_plan.dijkstra)
    aircraft = scenario.aircraft_of(drone_plan.drone)
    assert build(Flavour.PX4).parameters == vehicle_parameters(aircraft, "px4")
    assert build(Flavour.ARDUPILOT).parameters == vehicle_parameters(aircraft, "arducopter")
    assert build(Flavour.GENERIC).parameters == ()


def test_px4_flies_a_speed_within_its_limit():
    """MulticopterPositionControl::parameters_update: an ascent above MPC_Z_VEL_MAX_UP is flown at the limit."""
    flown = px4_flown({"MPC_Z_V_AUTO_UP": 3.5, "MPC_Z_VEL_MAX_UP": 3.0, "MPC_LAND_SPEED": 0.7, "MPC_Z_VEL_MAX_DN": 0.5,
                       "MPC_XY_CRUISE": 5.0, "MPC_XY_VEL_MAX": 12.0})
    assert (flown["MPC_Z_V_AUTO_UP"], flown["MPC_LAND_SPEED"], flown["MPC_XY_CRUISE"]) == (3.0, 0.5, 5.0)


def timed(flavour: Flavour, parameters) -> Mission:
    return replace(mission(flavour, 6), parameters=tuple(parameters))


@pytest.mark.parametrize("seed", [8, 9])
def test_the_upload_sets_and_reads_back_each_through_loss(sitl_peer, seed):
    lossy = lambda s: FaultScript(seed=s, inbound=LinkFaults(loss=0.2), outbound=LinkFaults(loss=0.2),  # noqa: E731
                                  only=PARAMS_ONLY)
    ardupilot = sitl_peer("ardupilot", system_id=1, faults=lossy(seed), heartbeat_period_s=0.1)
    px4 = sitl_peer("px4", system_id=2, faults=lossy(seed + 10), heartbeat_period_s=0.1)
    assert (ardupilot.param("LAND_SPEED"), px4.param("MPC_LAND_SPEED")) == (50, pytest.approx(0.7))   # defaults
    tuned = replace(IRIS_PLUS, land_speed_m_s=0.8, climb_rate_m_s=2.0)
    reports = upload_fleet([Target("a", ardupilot.url, 1, lambda f: timed(f, vehicle_parameters(tuned, "arducopter"))),
                            Target("p", px4.url, 2, lambda f: timed(f, vehicle_parameters(tuned, "px4")))],
                           param_timing=TIMING)
    assert [(r.drone, r.error) for r in reports if not r.ok] == []
    assert reports[0].parameters == {"WPNAV_SPEED_UP": 200.0, "WPNAV_SPEED_DN": 150.0, "LAND_SPEED": 80,
                                     "LAND_ALT_LOW": 1000}
    assert reports[1].parameters == pytest.approx({"MPC_Z_VEL_MAX_DN": 1.5, "MPC_Z_V_AUTO_UP": 2.0,
                                                   "MPC_Z_V_AUTO_DN": 1.5, "MPC_LAND_SPEED": 0.8, "MPC_LAND_ALT2": 10.0})
    assert [ardupilot.param(n) for n in ("WPNAV_SPEED_UP", "LAND_SPEED")] == [200.0, 80]
    assert [px4.param(n) for n in ("MPC_Z_V_AUTO_UP", "MPC_LAND_SPEED", "MPC_LAND_ALT2")] == pytest.approx([2.0, 0.8, 10.0])
    assert any(note.startswith("flies as planned with: MPC_Z_VEL_MAX_DN=1.5") for note in reports[1].notes)


def test_a_vehicle_without_one_fails_that_drone_naming_it_and_the_others_go_on(sitl_peer):
    """An aircraft type naming a parameter this PX4 does not have: PX4 answers PARAM_ERROR, the drone fails
    PARAMETERS_NOT_SET with the name, and the other drone gets its parameters."""
    odd = replace(IRIS_PLUS, firmware="px4", autopilot={"MPC_NO_SUCH": 1.0})
    broken = sitl_peer("px4", system_id=1, heartbeat_period_s=0.1)
    fine = sitl_peer("px4", system_id=2, heartbeat_period_s=0.1)
    reports = upload_fleet([Target("a", broken.url, 1, lambda f: timed(f, vehicle_parameters(odd))),
                            Target("b", fine.url, 2, lambda f: timed(f, vehicle_parameters(IRIS_PLUS, "px4")))],
                           param_timing=TIMING)
    assert reports[0].result is Verdict.PARAMETERS_NOT_SET
    assert reports[0].error == "flight parameters not set: a has no parameter MPC_NO_SUCH"
    assert broken.param("MPC_LAND_SPEED") == pytest.approx(0.5)          # the ones before it were set
    assert reports[1].ok and fine.param("MPC_LAND_SPEED") == pytest.approx(0.5)
