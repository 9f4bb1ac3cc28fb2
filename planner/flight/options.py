"""The flight model's choices the command line offers: plain constants, cheap to import
(:mod:`planner.flight.fields` takes them from here)."""

__all__ = ["OBJECTIVES", "TIME_MODELS"]

#: What GMIR Dijkstra minimises: the fuzzy length of the arcs, or the fuzzy energy of flying them.
OBJECTIVES = ("length", "energy")

#: ``flight.times`` of a scenario: as ArduCopter flies the mission, or the constant-speed model alone.
TIME_MODELS = ("arducopter", "constant-speed")
