"""The parameters a vehicle must hold for the plan's mission times to be what it flies.

The mission times (:mod:`planner.flight.flown` for ArduCopter, :mod:`planner.flight.flown_px4` for PX4)
fly the aircraft type's climb, descent and landing rates and landing height as the firmware's own
parameters, then the type's ``autopilot`` ones; a vehicle holding other values flies other times
(a PX4 on its defaults climbs at 3 m/s and lands at 0.7 m/s from 5 m: 5-15 s off a plan for the
IRIS+). :func:`vehicle_parameters` is that list, in the firmware's names and units, in the order a
ground station sets them: PX4's ``MulticopterPositionControl::parameters_update`` lowers
``MPC_Z_V_AUTO_DN`` to ``MPC_Z_VEL_MAX_DN`` on every parameter change, so the limit goes first.
"""

from __future__ import annotations

from planner.errors import FlightModelError
from planner.flight.aircraft import Aircraft

__all__ = ["vehicle_parameters"]


def vehicle_parameters(aircraft: Aircraft, firmware: str | None = None) -> tuple[tuple[str, float], ...]:
    """``(name, value)`` pairs a vehicle on ``firmware`` (default: the aircraft's; ``arducopter`` or
    ``px4``) must hold to fly ``aircraft``'s plan as timed (module docstring): the rates, then the type's
    ``autopilot`` parameters where they are in that firmware's names (they replace a rate they name)."""
    firmware = aircraft.firmware if firmware is None else firmware
    if firmware == "px4":
        rates = {"MPC_Z_VEL_MAX_DN": aircraft.descent_rate_m_s, "MPC_Z_V_AUTO_UP": aircraft.climb_rate_m_s,
                 "MPC_Z_V_AUTO_DN": aircraft.descent_rate_m_s, "MPC_LAND_SPEED": aircraft.land_speed_m_s,
                 "MPC_LAND_ALT2": aircraft.land_alt_low_m}
    elif firmware == "arducopter":                  # cm and cm/s, to the micrometre (100 * 0.55 is not 55)
        rates = {name: round(100.0 * value, 6) for name, value in (
            ("WPNAV_SPEED_UP", aircraft.climb_rate_m_s), ("WPNAV_SPEED_DN", aircraft.descent_rate_m_s),
            ("LAND_SPEED", aircraft.land_speed_m_s), ("LAND_ALT_LOW", aircraft.land_alt_low_m))}
    else:
        raise FlightModelError(f"firmware {firmware!r}: no mission times to hold (arducopter or px4)")
    own = dict(aircraft.autopilot) if firmware == aircraft.firmware else {}
    return tuple((rates | own).items())
