"""The airspace: streets, the layered airway network built on them, and the areas drones must avoid.

Holds street import (``streets``), the airway network and its uncertainty model (``network``),
connector rules (``connectors``), no-fly volumes and their closures (``areas``), the one geodesy of
the project (``geo``) and a route as the 3-D legs a drone flies (``legs``). It may import the
planner's shared modules (``planner.errors``, ``planner.fuzzy``, ``planner.fields``,
``planner.limits``) and no other room.
"""
