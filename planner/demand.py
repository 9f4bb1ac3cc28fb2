"""Random flight demand over a network, in the spirit of the Metropolis 2 scenarios.

:func:`generate_demand` draws ``n`` flights: origin and destination open nodes of one layer, at least
``min_distance_m`` apart (geodesic) and joined by an open path through the network, connectors and
other layers included, as heading layers need (origins with no such destination are never drawn);
departures a Poisson process over the window (given ``n`` arrivals, their times are ``n`` sorted
uniform draws, which is exactly a Poisson process conditioned on its count); priorities drawn from
class shares. The same seed and network give the same demand.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import networkx as nx
import numpy as np

from planner.errors import ScenarioError
from planner.airspace.geo import pair_distances
from planner.limits import DEMAND_FLIGHTS_MAX, PLAN_TIME

__all__ = ["DemandFlight", "generate_demand", "DEFAULT_CLASSES"]

#: Priority classes, most urgent first, with their share of the flights.
DEFAULT_CLASSES: Mapping[str, float] = {"emergency": 0.01, "medical": 0.09, "delivery": 0.90}


@dataclass(frozen=True, slots=True)
class DemandFlight:
    """One requested flight: ground ids on ``layer``, departure window in seconds from the start, class."""

    id: str
    origin: object
    destination: object
    layer: str
    earliest_s: float
    latest_s: float
    priority: str


def _check(value, name: str, low: float, *, integer: bool = False, strict: bool = True) -> None:
    ok_type = isinstance(value, int) if integer else isinstance(value, (int, float))
    if isinstance(value, bool) or not ok_type or not math.isfinite(value) or value < low or (strict and value == low):
        raise ScenarioError(f"demand: {name} must be {'an integer' if integer else 'a number'} "
                            f"{'>' if strict else '>='} {low:g}, got {value!r}")


def generate_demand(network, n: int, window_s: float, *, seed: int = 0, min_distance_m: float = 1000.0,
                    max_delay_s: float = 900.0, layer: str | None = None,
                    classes: Mapping[str, float] = DEFAULT_CLASSES) -> list[DemandFlight]:
    """``n`` random flights over ``window_s`` seconds on ``layer`` (default the first layer)."""
    _check(n, "flights", 1, integer=True, strict=False)
    if n > DEMAND_FLIGHTS_MAX:
        raise ScenarioError(f"demand: flights must be at most {DEMAND_FLIGHTS_MAX:,} (what a deconfliction can hold "
                            f"in memory), got {n!r}")
    _check(window_s, "window", 0)
    _check(seed, "seed", 0, integer=True, strict=False)
    _check(min_distance_m, "min_distance_m", 0, strict=False)
    _check(max_delay_s, "max_delay_s", 0, strict=False)
    if window_s + max_delay_s > PLAN_TIME.high:
        raise ScenarioError(f"demand: the window ({window_s / 60:g} min) and the largest delay ({max_delay_s:g} s) "
                            f"must end within {PLAN_TIME.high / 86400:g} days of the plan's time 0, a plan's times")
    if not classes or any(not isinstance(s, (int, float)) or s < 0 for s in classes.values()) \
            or sum(classes.values()) <= 0:
        raise ScenarioError(f"demand: priority class shares must be >= 0 with a positive sum, got {dict(classes)!r}")
    layer = layer or network.layers[0].name
    network.altitude(layer)                                   # an unknown layer is a ScenarioError
    graph = network.graph
    open_graph = nx.DiGraph(
        (u, v) for u, v, d in graph.edges(data=True)
        if not d.get("closed") and not graph.nodes[u].get("closed") and not graph.nodes[v].get("closed"))
    components = [[node for node in part if node[0] == layer] for part in nx.strongly_connected_components(open_graph)]
    component = sorted(max(components, key=len, default=[]), key=str)
    if len(component) < 2:
        raise ScenarioError(f"demand: layer {layer!r} has fewer than two open nodes joined by a path")
    lat = np.array([graph.nodes[node]["lat"] for node in component])
    lon = np.array([graph.nodes[node]["lon"] for node in component])
    rng = np.random.default_rng(seed)
    flights = []
    names = list(classes)
    shares = np.array([classes[name] for name in names], dtype=float)
    priorities = rng.choice(len(names), size=n, p=shares / shares.sum())
    departures = np.sort(rng.uniform(0.0, window_s, size=n))
    width = len(str(n))
    reachable: dict[int, np.ndarray] = {}                    # per origin: the nodes far enough away
    origins = np.arange(len(component))                        # origins that have a far node (pruned lazily)
    farthest = 0.0                                             # the longest distance from an origin tried
    for i in range(n):
        while True:
            if not origins.size:                               # every origin tried: farthest is the component's
                raise ScenarioError(f"demand: no two open nodes of layer {layer!r} are {min_distance_m:g} m "
                                    f"apart and joined by a path (the farthest two are {farthest:.0f} m apart); "
                                    "lower min_distance_m")
            origin = int(origins[rng.integers(origins.size)])
            if origin not in reachable:
                distance = pair_distances(np.full(lat.size, lat[origin]), np.full(lon.size, lon[origin]), lat, lon)
                reachable[origin] = np.flatnonzero(distance >= max(min_distance_m, 1e-9))
                farthest = max(farthest, float(distance.max()))
            far = reachable[origin]
            if far.size:
                break
            origins = origins[origins != origin]
        destination = int(far[rng.integers(far.size)])
        flights.append(DemandFlight(
            id=f"flight-{i + 1:0{width}d}", origin=component[origin][1], destination=component[destination][1],
            layer=layer, earliest_s=float(round(departures[i], 3)),
            latest_s=float(round(departures[i] + max_delay_s, 3)), priority=names[int(priorities[i])]))
    return flights
