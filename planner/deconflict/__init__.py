"""Strategic deconfliction: 4-D trajectories, shared airspace pieces, α-cut reservations, prioritized SIPP.

See docs/deconfliction.md for the model and the guarantee. It may import the flight model
(``planner.flight``), the searches, the airspace and the shared modules, never the top level that
plans a scenario.
"""

from planner.deconflict.airspace import Airspace, Separation
from planner.deconflict.planner import (
    STRATEGIES,
    Candidate,
    Deconfliction,
    DeconflictSettings,
    FlightRequest,
    Placement,
    count_conflicts,
    deconflict,
)
from planner.deconflict.trajectory import Footprint, alpha_cut, footprint, fuzzy_times

__all__ = ["Airspace", "Separation", "STRATEGIES", "Candidate", "Deconfliction", "DeconflictSettings",
           "FlightRequest", "Placement", "count_conflicts", "deconflict", "Footprint", "alpha_cut", "footprint",
           "fuzzy_times"]
