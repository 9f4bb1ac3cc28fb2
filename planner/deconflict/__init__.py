"""Strategic deconfliction: 4-D trajectories, shared airspace pieces, α-cut reservations, prioritized SIPP.

See docs/deconfliction.md for the model and the guarantee. It may import the flight model
(``planner.flight``), the searches, the airspace and the shared modules, never the top level that
plans a scenario.
"""

import importlib

#: Each public name and the module that holds it, imported on first use (PEP 562): the command
#: line reads :mod:`planner.deconflict.options` without loading the compiled kernels.
_HOMES = {
    "Airspace": "airspace", "Separation": "airspace",
    "STRATEGIES": "options",
    "Candidate": "planner", "Deconfliction": "planner", "DeconflictSettings": "planner", "FlightRequest": "planner",
    "Placement": "planner", "count_conflicts": "planner", "deconflict": "planner",
    "Footprint": "trajectory", "alpha_cut": "trajectory", "footprint": "trajectory", "fuzzy_times": "trajectory",
}
__all__ = list(_HOMES)


def __getattr__(name: str):
    if name not in _HOMES:
        raise AttributeError(f"module 'planner.deconflict' has no attribute {name!r}")
    return getattr(importlib.import_module(f"planner.deconflict.{_HOMES[name]}"), name)


def __dir__() -> list[str]:
    return sorted(__all__)
