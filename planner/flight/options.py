"""The flight model's choices the command line offers: plain constants, cheap to import
(:mod:`planner.flight.fields` takes them from here)."""

__all__ = ["OBJECTIVES"]

#: What GMIR Dijkstra minimises: the fuzzy length of the arcs, or the fuzzy energy of flying them.
OBJECTIVES = ("length", "energy")
