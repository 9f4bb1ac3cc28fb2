"""Layered fuzzy airway networks and the fuzzy planners (GMIR Dijkstra, Okada–Soper Pareto, crisp).

Rooms, top to bottom (each imports only those below it; docs/ARCHITECTURE.md): this top level plans a
scenario (``planning``, ``scenario``, ``batch``, ``demand``, ``catalog``); ``deconflict`` places
flights in 4-D; ``flight`` is the flight model; ``search`` holds the searches; ``airspace`` the streets,
the layered network, no-fly areas and 3-D legs; ``fuzzy``, ``fields``, ``limits`` and ``errors`` are
shared by every room. The planner imports nothing of the other packages.

``planner.plan(scenario)`` plans every drone of a scenario (see :mod:`planner.planning`); it is
imported on first use so that ``import planner.fuzzy`` stays light.
"""

__all__ = ["plan"]


def __getattr__(name: str):
    if name == "plan":
        from planner.planning import plan

        return plan
    raise AttributeError(f"module 'planner' has no attribute {name!r}")
