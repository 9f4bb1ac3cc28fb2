"""``zsp fly``'s watch judges a flight by the mission its vehicle holds: an ArduPilot whose clock is off gets
its NAV_DELAY written for that clock (gateway.fleet), with one more item when the departure then falls between
whole seconds, and every later item numbered one on; the legs must end at those seqs, which its
MISSION_CURRENT and MISSION_ITEM_REACHED name, not at the target's."""

from __future__ import annotations

from datetime import datetime, timedelta, timezone

from _watched import scenario_document
from gateway.dialect import mavlink
from gateway.fleet import DroneReport, Target
from gateway.messages import Address
from gateway.response import Policy
from gateway.waits import VehicleInfo
from gateway.watch import FleetWatch
from missions.items import Command, Flavour
from missions.start import retimed
from zsp.deconfliction import deconflict_scenario, departure_times
from zsp.flying import watch_flights
from zsp.jobs import mission_builder
from zsp.scenario import load_scenario


def test_the_legs_end_at_the_seqs_of_the_mission_as_uploaded():
    scenario = load_scenario(scenario_document())
    result, _ = deconflict_scenario(scenario)
    placements = {p.request.id: p for p in result.placed}
    start = datetime(2026, 12, 16, 17, 0, 0, tzinfo=timezone.utc)
    departures, _ = departure_times(result, start, {d.id: Flavour.ARDUPILOT for d in scenario.drones})
    drone = scenario.drones[0]
    built = mission_builder(scenario, drone, placements[drone.id].chosen.route, departure=departures[drone.id])
    target = Target(drone.id, "udpout:localhost:14550", 1, built, departure=departures[drone.id])
    ours = built(Flavour.ARDUPILOT)
    theirs = retimed(ours, departures[drone.id] + timedelta(seconds=0.012))   # a vehicle clock 12 ms ahead
    takeoff = [i.seq for m in (ours, theirs) for i in m.items if i.command == Command.NAV_TAKEOFF]
    assert takeoff[1] == takeoff[0] + 1                                        # one more NAV_DELAY before it
    report = DroneReport(drone.id, target.url, 1, mission=theirs)
    info = VehicleInfo(Address(1, 1), mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, mavlink.MAV_TYPE_QUADROTOR)
    then = watch_flights(scenario, start, placements, FleetWatch(), policy=Policy("alert"), rate_hz=5.0)
    [watch] = list(then(target, info, report, 0.0))
    waypoints = [i.seq for i in theirs.items if i.command in (Command.NAV_WAYPOINT, Command.NAV_LAND)]
    legs = [leg.seq for leg in watch.plan.legs]
    above = min(seq for seq in waypoints if seq > takeoff[1])                  # the takeoff leg ends on top
    assert legs[0] == above and set(legs[1:]) <= set(waypoints) and None not in legs, (legs, waypoints)
