"""Layered fuzzy airway networks and the fuzzy planners (GMIR Dijkstra, Okada–Soper Pareto, crisp)."""
