"""Layered fuzzy airway networks and the fuzzy planners (GMIR Dijkstra, Okada–Soper Pareto, crisp).

``planner.plan(scenario)`` plans every drone of a scenario (see :mod:`planner.planning`); it is
imported on first use so that ``import planner.fuzzy`` stays light.
"""

__all__ = ["plan"]


def __getattr__(name: str):
    if name == "plan":
        from planner.planning import plan

        return plan
    raise AttributeError(f"module 'planner' has no attribute {name!r}")
