"""The flight model's choices the command line offers: plain constants, cheap to import
(:mod:`planner.flight.fields` takes them from here)."""

__all__ = ["OBJECTIVES", "TIME_MODELS", "FIRMWARES"]

#: What GMIR Dijkstra minimises: the fuzzy length of the arcs, or the fuzzy energy of flying them.
OBJECTIVES = ("length", "energy")

#: The autopilot firmware an aircraft type flies (its ``firmware``), whose flight model times its missions.
FIRMWARES = ("arducopter", "px4")

#: ``flight.times`` of a scenario: as each aircraft type's own firmware flies the mission (``autopilot``),
#: as one firmware flies every drone's, or the constant-speed model alone.
TIME_MODELS = ("autopilot", *FIRMWARES, "constant-speed")
