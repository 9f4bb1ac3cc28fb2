"""The application's choices the command line offers: plain constants, cheap to import
(:mod:`zsp.jobs`, :mod:`zsp.demo` and the commands take them from here)."""

__all__ = ["MISSION_FORMATS", "PLAN_FORMATS", "DEMO_SCENARIO", "DEMO_FLIGHTS", "DEMO_SPEEDUP", "DEMAND_MIN_DISTANCE_M", "GRAPH_SEARCHES"]

#: One mission file per drone: QGC .plan, QGC WPL 110, GeoJSON (:data:`zsp.jobs.FORMATS` writes them).
MISSION_FORMATS = ("plan", "wpl", "geojson")
#: The fleet's 4-D plan: ASTM F3548 operational intents, a BlueSky scenario.
PLAN_FORMATS = ("intents", "bluesky")
#: The scenario ``zsp demo`` plans unless told otherwise.
DEMO_SCENARIO = "simulation-2"
#: Flights of the denser demand ``zsp demo`` deconflicts unless told otherwise.
DEMO_FLIGHTS = 24
#: How much faster than the wall clock ``zsp demo`` flies its deconflicted flights unless told otherwise.
DEMO_SPEEDUP = 10.0
#: Least distance between a drawn flight's origin and destination unless told otherwise (``zsp demand``).
DEMAND_MIN_DISTANCE_M = 1000.0
#: The deconfliction's whole-graph search policies (:data:`zsp.deconfliction.GRAPH_FOR_ALL` says ``auto``).
GRAPH_SEARCHES = ("auto", "all", "urgent", "off")
