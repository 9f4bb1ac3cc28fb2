"""The deconfliction's choices the command line offers: plain constants, cheap to import
(:mod:`planner.deconflict.planner` takes them from here)."""

__all__ = ["STRATEGIES"]

#: Safe-interval search over the candidate routes, or the ground-delay-only baseline.
STRATEGIES = ("sipp", "ground-delay")
