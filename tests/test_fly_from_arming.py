"""The watch over a flight begins before its start arms the vehicle: its telemetry is asked for and read from
then, so that the conformance sees the takeoff from its first instant (ArduPilot is armed by
``COMPONENT_ARM_DISARM`` ``arm_lead_s`` before the departure, its NAV_DELAY holding it; PX4 arms on the
departure's ``MISSION_START``). On simulated vehicles over loopback UDP, the tlog of each (pymavlink) the
oracle: when the ground sent the command that arms, and what the vehicle had sent it before
(:meth:`_watched.Flown.watched_before_arming`)."""

from __future__ import annotations

import pytest

from _watched import DRONES, fly_watched


@pytest.mark.parametrize("flavour", ["ardupilot", "px4"])
def test_each_vehicle_is_watched_from_before_it_arms(flavour):
    flown = fly_watched({}, drones=[{**d, "flavour": flavour} for d in DRONES], flavour=flavour)
    for drone in ("a", "b"):
        flown.watched_before_arming(drone, flavour)
        # and it flew its plan: conforming from its departure until it landed and disarmed
        assert [(t["to"], t["cause"]) for t in flown.drone(drone)["transitions"]] == [
            ("conforming", "departed: its intent is active"), ("ended", "landed and disarmed")], flown.drone(drone)
        # its flight computed ahead (sitl_stubs.flight.prepare): it streams through its start
        assert [e for e in flown.drone(drone)["excursions"] if e["rule"] == "no position"] == []
