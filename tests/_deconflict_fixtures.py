"""Fixtures for the deconfliction tests: small grid networks, 3-D legs, constructed fuzzy leg times.

The leg durations here are test data made up for the tests (length over a fuzzy speed, climb at a
fixed rate), not a flight model: the deconflictor takes whatever per-leg fuzzy durations it is given.
"""

from __future__ import annotations

import networkx as nx
from hypothesis import strategies as st

from planner.deconflict import Candidate, DeconflictSettings, FlightRequest, deconflict
from planner.deconflict.resync import sync_points
from planner.fuzzy import Triangular
from planner.airspace.legs import route_legs
from planner.scenario import load_scenario


def grid_data(rows: int = 3, cols: int = 3, *, layers=(("low", 100.0), ("high", 175.0)), spacing_deg=0.002,
              connector_m=75.0, beta=0.3, elevation_m=None, drones=()) -> dict:
    """A scenario document: a ``rows x cols`` street grid near Aguascalientes, both directions (ground
    ids ``"r-c"``, each at ``elevation_m`` when given), ``layers`` as ``(name, altitude)`` with a
    connector of ``connector_m`` at every node between each two in order, proportional uncertainty
    (alpha 0.1, ``beta``) and ``drones``."""
    nodes = [{"id": f"{r}-{c}", "lat": 21.88 + r * spacing_deg, "lon": -102.29 + c * spacing_deg,
              **({} if elevation_m is None else {"elevation_m": elevation_m})}
             for r in range(rows) for c in range(cols)]
    arcs = []
    for r in range(rows):
        for c in range(cols):
            if c + 1 < cols:
                arcs.append({"from": f"{r}-{c}", "to": f"{r}-{c + 1}", "bidirectional": True})
            if r + 1 < rows:
                arcs.append({"from": f"{r}-{c}", "to": f"{r + 1}-{c}", "bidirectional": True})
    names = [name for name, _ in layers]
    connectors = [{"node": n["id"], "from_layer": a, "to_layer": b, "cost": [connector_m, 0.0, 0.0]}
                  for n in nodes for a, b in zip(names, names[1:])]
    return {"name": "grid", "layers": [{"name": n, "altitude_m": a} for n, a in layers],
            "network": {"nodes": nodes, "arcs": arcs}, "connectors": connectors,
            "uncertainty": {"model": "proportional", "alpha": 0.1, "beta": beta}, "drones": list(drones)}


def grid_scenario(rows: int = 3, cols: int = 3, layers=(("low", 100.0), ("high", 175.0)), spacing_deg=0.002):
    """The planner's scenario of :func:`grid_data` without drones."""
    return load_scenario(grid_data(rows, cols, layers=layers, spacing_deg=spacing_deg))


#: The layer :func:`hover_crossing` flies (m above home).
HOVER_ALTITUDE_M = 100.0


def hover_crossing(**deconfliction) -> dict:
    """A scenario where flights must hover: on a 4 x 4 grid a (emergency) flies west to east along row 2
    at 48 s; b (ArduPilot) and c (PX4) fly north to south down columns 1 and 2 at 0 s and 41 s with no
    ground delay allowed, and would meet a at 2-1 and 2-2: each hovers at row 1 (29 s and 37 s with
    the IRIS+ flight model). ``deconfliction`` adds to or changes its deconfliction fields."""
    drones = [{"id": "a", "system_id": 1, "origin": "2-0", "destination": "2-3", "departure_s": 48,
               "priority": "emergency"},
              {"id": "b", "system_id": 2, "origin": "0-1", "destination": "3-1", "flavour": "ardupilot"},
              {"id": "c", "system_id": 3, "origin": "0-2", "destination": "3-2", "flavour": "px4", "departure_s": 41}]
    return {**grid_data(4, 4, layers=(("low", HOVER_ALTITUDE_M),), spacing_deg=0.004, beta=0.2, drones=drones),
            "deconfliction": {"start_time": "2026-12-16T17:00:00Z", "hover_nodes": ["1-1", "1-2"],
                              "max_hover_s": 200, "max_delay_s": 0, **deconfliction}}


def durations_of(legs, speed=(8.0, 10.0, 12.0), climb_m_s=(2.0, 2.5, 3.0)) -> tuple[Triangular, ...]:
    """Fuzzy durations: horizontal length over a fuzzy speed, vertical distance over a fuzzy climb rate."""
    out = []
    for leg in legs:
        if leg.horizontal_m > 0:
            distance, (slow, modal, fast) = leg.horizontal_m, speed
        else:
            distance, (slow, modal, fast) = abs(leg.altitude_to_m - leg.altitude_from_m), climb_m_s
        out.append(Triangular.from_lmu(distance / fast, distance / modal, distance / slow))
    return tuple(out)


def candidates(network, layer: str, origin, destination, k: int = 2, resync=None, **speeds) -> tuple[Candidate, ...]:
    """The ``k`` shortest simple airway paths on ``layer`` (modal lengths), as deconfliction candidates
    (with ``resync``, holding until a time at their sync points; these made-up times know no stops)."""
    graph = network.graph.subgraph([n for n in network.graph if n[0] == layer])
    paths = nx.shortest_simple_paths(graph, (layer, origin), (layer, destination),
                                     weight=lambda u, v, d: d["cost"].m)
    out = []
    for i, path in zip(range(k), paths):
        legs = route_legs(network, path)
        times = durations_of(legs, **speeds)
        out.append(Candidate(legs, times, label=f"path-{i + 1}",
                             syncs=sync_points(legs, times, resync) if resync is not None else ()))
    return tuple(out)


def request(network, flight_id, origin, destination, earliest, window=600.0, layer="low", priority=0, k=2,
            resync=None):
    return FlightRequest(flight_id, candidates(network, layer, origin, destination, k, resync), float(earliest),
                         float(earliest) + window, priority)


def counter_flights(result):
    """The placed flights of a :class:`Deconfliction` in the counter's form."""
    return [(p.request.id, p.chosen.legs, p.chosen.durations, p.departure_s, p.hovers, p.syncs) for p in result.placed]


def undeconflicted(requests):
    """Every flight on its first candidate at its requested departure, in the counter's form."""
    return [(r.id, r.candidates[0].legs, r.candidates[0].durations, r.earliest_s, ()) for r in requests]


@st.composite
def grid_demands(draw, layer_choices, spacings=(0.002,), max_flights: int = 8):
    """A random demand on a random grid: ``(rows, cols, layers, spacing_deg, flights, alpha, hover
    nodes)``, each flight ``(origin, destination, earliest s, window s, priority, layer)``."""
    rows, cols = draw(st.integers(2, 3)), draw(st.integers(2, 4))
    layers = draw(st.sampled_from(layer_choices))
    spacing = draw(st.sampled_from(spacings))
    nodes = [f"{r}-{c}" for r in range(rows) for c in range(cols)]
    flights = draw(st.lists(st.tuples(st.sampled_from(nodes), st.sampled_from(nodes), st.integers(0, 120),
                                      st.integers(0, 600), st.integers(0, 2), st.sampled_from([l[0] for l in layers])),
                            min_size=2, max_size=max_flights).filter(lambda fs: all(o != d for o, d, *_ in fs)))
    alpha = draw(st.sampled_from([0.0, 0.1, 0.6, 1.0]))
    hover = draw(st.sets(st.sampled_from(nodes), max_size=2))
    return rows, cols, layers, spacing, flights, alpha, hover


def deconflicted_demand(case, separation, resync=None):
    """A :func:`grid_demands` case deconflicted at ``separation`` (hovers up to 60 s at its hover nodes;
    with ``resync``, holding until a time): ``(network, result)``."""
    rows, cols, layers, spacing, flights, alpha, hover = case
    network = grid_scenario(rows, cols, layers, spacing_deg=spacing).network
    requests = [request(network, f"f{i}", o, d, t, window=w, layer=layer, priority=p, k=2, resync=resync)
                for i, (o, d, t, w, p, layer) in enumerate(flights)]
    settings = DeconflictSettings(separation, alpha, hover_nodes=frozenset(hover), max_hover_s=60.0, resync=resync)
    return network, deconflict(requests, network.layers, settings)


def climb_under_traffic(through_earliest_s: float, window_s: float = 600.0, climbers=("0-1",)):
    """A drone climbing to 250 m at each of ``climbers`` from time 0 (no ground delay), then flying to the
    next row, and one flying 0-0 to 0-2 on the 100 m layer under them, requested at ``through_earliest_s``
    (placed after them):
    the network (2 x 3 grid, 200 m apart, layers at 100 m and 250 m) and the requests, climbers first."""
    network = grid_scenario(2, 3, (("low", 100.0), ("high", 250.0))).network
    requests = [request(network, f"climber-{node}", node, f"1-{node[-1]}", 0, window=0.0, layer="high", k=1)
                for node in climbers]
    return network, requests + [request(network, "through", "0-0", "0-2", through_earliest_s, window=window_s,
                                        priority=1, k=1)]
