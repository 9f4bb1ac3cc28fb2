"""A route as the 3-D segments a drone flies: takeoff column, airway and connector arcs, landing column.

Everything that judges a route in space (no-fly volumes, fences, conflicts, time and energy) and
everything that turns it into a mission works on these legs, so every metre flown is one of them:

- ``TAKEOFF``: the column at the first node, from the ground (``network.ground(node)``: 0 when layer
  altitudes are home-relative, the node's elevation when they are AMSL) straight up to its layer;
- ``AIRWAY``: one airway arc on its layer, along the arc's street geometry;
- ``CONNECTOR``: a connector arc, a vertical change of layer on the spot;
- ``LANDING``: the column at the last node, from its layer down to the ground.

A track's endpoints are the tail and head nodes' own positions (so every node waypoint sits exactly
on its node even where street geometry ends a little off it); a vertical leg's track is its one
position twice. Lengths are geodesic on WGS84 (:mod:`planner.airspace.geo`).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from enum import Enum
from typing import Any

import numpy as np

from planner.errors import RoutingError
from planner.fuzzy import Fuzzy
from planner.airspace.geo import pair_distances
from planner.airspace.network import NodeKey

__all__ = ["LegKind", "Leg", "route_legs", "LegBuilder"]

#: The ground in the home altitude reference (layer altitudes are above the takeoff point).
GROUND_M = 0.0

Position = tuple[float, float]


class LegKind(str, Enum):
    """What a leg is: a vertical column at either end, an airway arc or a connector arc."""

    TAKEOFF = "takeoff"
    AIRWAY = "airway"
    CONNECTOR = "connector"
    LANDING = "landing"


@dataclass(frozen=True, slots=True)
class Leg:
    """One 3-D segment of a route: its ground track and the altitudes at its two ends.

    ``tail`` and ``head`` are airway nodes ``(layer, ground_id)`` (the same node for takeoff and
    landing); ``cost`` is the network arc's fuzzy cost, ``None`` for takeoff and landing.
    """

    kind: LegKind
    tail: NodeKey
    head: NodeKey
    track: tuple[Position, ...]
    altitude_from_m: float
    altitude_to_m: float
    horizontal_m: float
    cost: Fuzzy | None

    @property
    def vertical_m(self) -> float:
        """The height climbed or descended, in metres."""
        return abs(self.altitude_to_m - self.altitude_from_m)

    @property
    def floor_m(self) -> float:
        """The lowest altitude of the leg."""
        return min(self.altitude_from_m, self.altitude_to_m)

    @property
    def ceiling_m(self) -> float:
        """The highest altitude of the leg."""
        return max(self.altitude_from_m, self.altitude_to_m)


def route_legs(network: Any, route_or_nodes: Any, *, takeoff: bool = True, landing: bool = True) -> tuple[Leg, ...]:
    """The legs of a route (a :class:`~planner.search.routes.Route` or a node sequence) through ``network``.

    Every node, arc, position, geometry and layer altitude is checked; a closed arc is refused.

    Raises
    ------
    RoutingError : naming the node or arc and the value.
    """
    nodes = tuple(getattr(route_or_nodes, "nodes", route_or_nodes))
    if not nodes:
        raise RoutingError("route: has no nodes")
    graph = network.graph
    for node in nodes:
        if node not in graph:
            raise RoutingError(f"route: node {node!r} is not in the airway network")
    parts: list[tuple[LegKind, NodeKey, NodeKey, tuple[Position, ...], Fuzzy | None]] = []
    if takeoff:
        parts.append(_column(LegKind.TAKEOFF, network, nodes[0]))
    parts += [_arc(network, tail, head) for tail, head in zip(nodes, nodes[1:])]
    if landing:
        parts.append(_column(LegKind.LANDING, network, nodes[-1]))
    return _legs(network, parts)


def _arc(network: Any, tail: NodeKey, head: NodeKey) -> tuple:
    """An arc's leg but its altitudes and length, checked: its kind, ends, track and cost."""
    graph = network.graph
    if not graph.has_edge(tail, head):
        raise RoutingError(f"route: no arc {tail!r} -> {head!r} in the airway network")
    data = graph.edges[tail, head]
    if data.get("closed", False):
        raise RoutingError(f"route: arc {tail!r} -> {head!r} is closed")
    raw = data.get("geometry")
    interior = _checked_geometry(raw, tail, head)[1:-1] if raw else ()
    track = (_position(network, tail), *interior, _position(network, head))
    kind = LegKind(data.get("kind", LegKind.AIRWAY if tail[0] == head[0] else LegKind.CONNECTOR))
    return kind, tail, head, track, data.get("cost")


def _legs(network: Any, parts: Sequence[tuple]) -> tuple[Leg, ...]:
    """The legs of :func:`_arc` and :func:`_column` parts: each node's layer altitude (a column's ground end
    the ground), every track's length in one geodesic call."""
    altitude, ground = {}, {}
    for kind, tail, head, _, _ in parts:
        for node, end in ((tail, LegKind.TAKEOFF), (head, LegKind.LANDING)):
            if kind is end:
                ground.setdefault(node, _ground(network, node))
            if node not in altitude:
                altitude[node] = _altitude(network, node)
    lengths = _track_lengths([track for _, _, _, track, _ in parts])
    return tuple(
        Leg(kind, tail, head, track,
            ground[tail] if kind is LegKind.TAKEOFF else altitude[tail],
            ground[head] if kind is LegKind.LANDING else altitude[head],
            length, cost)
        for (kind, tail, head, track, cost), length in zip(parts, lengths)
    )


class LegBuilder:
    """:func:`route_legs` for many routes over one network: each arc's leg and each node's columns are
    built (and checked) once, then shared; the legs are equal to those of :func:`route_legs`."""

    def __init__(self, network: Any) -> None:
        self.network = network
        self._arcs: dict[tuple, Leg] = {}
        self._columns: dict[NodeKey, tuple[Leg, ...]] = {}

    def __call__(self, route_or_nodes: Any, *, takeoff: bool = True, landing: bool = True) -> tuple[Leg, ...]:
        nodes = tuple(getattr(route_or_nodes, "nodes", route_or_nodes))
        if len(nodes) < 2 and not (nodes and takeoff and landing):
            return route_legs(self.network, nodes, takeoff=takeoff, landing=landing)
        legs = [self._column(nodes[0])[0]] if takeoff else []
        for arc in zip(nodes, nodes[1:]):
            leg = self._arcs.get(arc)
            if leg is None:
                leg = self._arcs[arc] = route_legs(self.network, arc, takeoff=False, landing=False)[0]
            legs.append(leg)
        if landing:
            legs.append(self._column(nodes[-1])[1])
        return tuple(legs)

    def arcs(self, arcs: Iterable[tuple[NodeKey, NodeKey]]) -> list[Leg]:
        """The leg of each arc ``(tail, head)``, those not built yet built together (a whole network's arcs
        in one geodesic call)."""
        arcs = list(arcs)
        missing = [arc for arc in dict.fromkeys(arcs) if arc not in self._arcs]
        self._arcs.update(zip(missing, _legs(self.network, [_arc(self.network, *arc) for arc in missing])))
        return [self._arcs[arc] for arc in arcs]

    def _column(self, node: NodeKey) -> tuple[Leg, ...]:
        found = self._columns.get(node)
        if found is None:
            found = self._columns[node] = route_legs(self.network, (node,))
        return found


def _column(kind: LegKind, network: Any, node: NodeKey) -> tuple:
    """A vertical leg at ``node``: its position twice, no cost."""
    position = _position(network, node)
    return kind, node, node, (position, position), None


def _track_lengths(tracks: Sequence[tuple[Position, ...]]) -> list[float]:
    """Geodesic length of every track, in one vectorised pyproj call over all their segments."""
    starts, ends, owners = [], [], []
    for index, track in enumerate(tracks):
        starts += track[:-1]
        ends += track[1:]
        owners += [index] * (len(track) - 1)
    if not starts:
        return [0.0] * len(tracks)
    (lat1, lon1), (lat2, lon2) = np.asarray(starts, dtype=float).T, np.asarray(ends, dtype=float).T
    steps = pair_distances(lat1, lon1, lat2, lon2)
    lengths = np.bincount(np.asarray(owners), weights=steps, minlength=len(tracks))
    return lengths.tolist()


def _checked_geometry(geometry: object, tail: NodeKey, head: NodeKey) -> tuple[Position, ...]:
    try:
        points = tuple((float(lat), float(lon)) for lat, lon in geometry)  # type: ignore[union-attr]
    except (TypeError, ValueError):
        raise RoutingError(f"arc {tail!r} -> {head!r}: geometry {geometry!r} is not a sequence of (lat, lon)") from None
    if len(points) < 2:
        raise RoutingError(f"arc {tail!r} -> {head!r}: geometry needs its two endpoints, got {len(points)} point(s)")
    for lat, lon in points:
        if not _valid_position(lat, lon):
            raise RoutingError(f"arc {tail!r} -> {head!r}: geometry point ({lat!r}, {lon!r}) is not a valid position")
    return points


def _position(network: Any, node: NodeKey) -> Position:
    data = network.graph.nodes[node]
    try:
        lat, lon = float(data["lat"]), float(data["lon"])
    except (KeyError, TypeError, ValueError):
        raise RoutingError(f"node {node!r}: needs numeric lat and lon, got {dict(data)!r}") from None
    if not _valid_position(lat, lon):
        raise RoutingError(f"node {node!r}: ({lat!r}, {lon!r}) is not a valid position")
    return lat, lon


def _valid_position(lat: float, lon: float) -> bool:
    return math.isfinite(lat) and math.isfinite(lon) and -90 <= lat <= 90 and -180 <= lon <= 180


def _ground(network: Any, node: NodeKey) -> float:
    """The ground under ``node``: ``network.ground(node)`` where the network has one, else 0 (home)."""
    ground = getattr(network, "ground", None)
    return GROUND_M if ground is None else float(ground(node))


def _altitude(network: Any, node: NodeKey) -> float:
    altitude = float(network.altitude(node[0]))
    ground = _ground(network, node)
    if not (math.isfinite(altitude) and altitude > ground):
        where = "the takeoff point" if ground == GROUND_M else f"the ground at node {node[1]!r} ({ground:g} m)"
        raise RoutingError(f"layer {node[0]!r}: altitude {altitude!r} m is not above {where}")
    return altitude
