"""The physical bounds of every number the planner reads, and what a drone id may be.

docs/scenario.md lists them with their reasons; a value outside is a ``ScenarioError`` naming the
file, the field and the value, raised while the scenario is read, before anything is planned,
written or sent.
"""

from __future__ import annotations

import re

from planner.fields import COST_MAX, Bound

__all__ = ["LAYER_ALTITUDE", "LAYER_SEPARATION_M", "ARC_LENGTH", "COST_MAX", "RATE", "SPREAD_ALPHA",
           "SPREAD_BETA", "SEED_MAX", "HEADING_OFFSET", "VOLUME_ALTITUDE", "GROUND_CLEARANCE_M", "PLAN_TIME", "START_YEARS",
           "START_TOLERANCE", "DEMAND_FLIGHTS_MAX", "DRONE_ID", "drone_id_problem"]

#: A layer's altitude (above home, or AMSL with ``altitude_reference: amsl``): above the ground,
#: below the highest ground on Earth plus a small drone's ceiling.
LAYER_ALTITUDE = Bound(0.0, 9000.0, "m", low_open=True)
#: Two layers closer than this are one layer (GPS altitude error is a few metres, barometers drift).
LAYER_SEPARATION_M = 10.0
#: An arc's length: a street segment is not longer than a thousand kilometres.
ARC_LENGTH = Bound(0.0, 1e6, "m", low_open=True)
#: Climb and descent cost rates, metres of level flight per metre of climb or descent.
RATE = Bound(0.0, 1000.0, "m per m")
#: Spread factors of the uncertainty models (alpha above 1 gives negative lower bounds).
SPREAD_ALPHA = Bound(0.0, 1.0, "of the length")
SPREAD_BETA = Bound(0.0, 10.0, "of the length")
#: Where heading layers' first sector starts, clockwise from north (360 is north again).
HEADING_OFFSET = Bound(0.0, 360.0, "degrees")
#: numpy seeds take any integer; a JSON integer above 2**63 - 1 is not portable.
SEED_MAX = 2**63 - 1
#: A no-fly volume's floor and ceiling above home.
VOLUME_ALTITUDE = Bound(0.0, 20000.0, "m above home")
#: How far above the highest ground under its streets an AMSL layer must fly: the trees, masts and
#: low buildings that line a street (taller obstacles are no-fly volumes), and the metres of GNSS and
#: barometric altitude error.
GROUND_CLEARANCE_M = 30.0
#: Seconds after a deconflicted plan's time 0 (departures, their windows, the largest delay, a hover):
#: a strategic plan covers days, not years (30 days), so every time it holds is a date.
PLAN_TIME = Bound(0.0, 30 * 86400.0, "s")
#: The most flights a random demand draws (``zsp demand --flights``): the deconfliction holds every flight's
#: candidates and reservations in memory, about a quarter of a megabyte a flight on a city (10,000: 2.4 GB),
#: so ten times the city benchmark's demand is what a 24 GB machine can still plan.
DEMAND_FLIGHTS_MAX = 100_000
#: How late after its departure a deconflicted mission may start (``deconfliction.start_tolerance_s``): at
#: least what an ArduPilot's start on a LAN adds (the clock margin and twice a measurement's uncertainty,
#: gateway.start), at most a second, inside the 2 s a sync's release waits for a clock that far off.
START_TOLERANCE = Bound(0.2, 1.0, "s")
#: The years a plan's time 0 may fall in (``deconfliction.start_time``, ``--start``): vehicles' UTC
#: clocks come from GNSS, and a plan is made for the coming days.
START_YEARS = (2000, 2099)
#: A drone id names its files (``<id>.plan``) on every file system: letters, digits, ``.``, ``_``, ``-``.
DRONE_ID = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,63}")
_DEVICE_NAMES = frozenset({"con", "prn", "aux", "nul", *(f"com{i}" for i in range(1, 10)),
                           *(f"lpt{i}" for i in range(1, 10))})


def drone_id_problem(drone_id: str) -> str | None:
    """Why ``drone_id`` cannot name a file on every system, or ``None`` when it can."""
    if not DRONE_ID.fullmatch(drone_id):
        return ("a drone id names its files: 1 to 64 letters, digits, '.', '_' or '-', starting with a "
                "letter or digit")
    if drone_id.split(".")[0].lower() in _DEVICE_NAMES:
        return "a drone id names its files, and this is a reserved device name on Windows"
    return None
