"""The searches: which path is shortest when arc costs are fuzzy.

Holds the network's CSR arrays and the shortest-path-tree kernel (``arrays``), the one-origin search
GMIR Dijkstra and the crisp baseline share (``trees``), the public planners (``dijkstra``,
``pareto`` with its compiled T-MDA engine ``mda``, ``crisp``) and the route they return
(``routes``). It runs on any network that has the airway network's shape, and may import the
shared modules (``planner.errors``, ``planner.fuzzy``) and nothing else of the planner
(``routes`` names ``planner.flight``'s estimate for type checkers only).
"""
