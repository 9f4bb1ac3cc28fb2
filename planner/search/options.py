"""The searches' names and the Pareto search's default limits: plain constants, cheap to import.

The command line's parser offers and shows them without loading the compiled kernels
(:mod:`planner.search.pareto` and :mod:`planner.planning` take them from here).
"""

__all__ = ["ALGORITHMS", "DEFAULT_MAX_PATHS", "DEFAULT_LABEL_BUDGET", "DEFAULT_TIME_BUDGET"]

#: The planners :func:`planner.planning.plan` runs, in the order of its results.
ALGORITHMS = ("dijkstra", "pareto", "crisp")
#: How many routes a search returns at most unless told otherwise (None: all of them).
DEFAULT_MAX_PATHS: int | None = None
#: Final labels one search may set unless told otherwise (about 0.3 GB of search state at most).
DEFAULT_LABEL_BUDGET: int | None = 3_000_000
#: Seconds one search may take unless told otherwise.
DEFAULT_TIME_BUDGET: float | None = 5.0
