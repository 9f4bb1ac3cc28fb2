"""Layered airway networks: a ground network copied onto altitude layers and joined by connectors.

:func:`build_airway_network` turns a ground network (a ``networkx.DiGraph`` keyed by ground id with
node attrs ``lat``, ``lon`` and arc attrs ``length_m``, ``geometry`` and optionally ``cost``) plus
layers, connectors, closures and an uncertainty model into an :class:`AirwayNetwork`, whose graph is
keyed by ``(layer_name, ground_id)`` as docs/ARCHITECTURE.md fixes.

An arc whose ground arc has no ``cost`` gets one from the uncertainty model: its length is the modal
value and the spreads are drawn (``RandomSpreads``, seeded) or proportional to it
(``ProportionalSpreads``). A drawn spread depends on the seed and the arc's identity only (its
layer, tail and head ids: :func:`arc_uniforms`), never on the order in which a file lists nodes or
arcs, so one network read from OSM, GeoJSON or GraphML, in any order, gets the same fuzzy costs.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable, Collection, Hashable, Iterable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Protocol, TypeVar

import networkx as nx
import numpy as np

from planner.errors import PlannerError, ScenarioError
from planner.fuzzy import Fuzzy, Triangular
from planner.limits import GROUND_CLEARANCE_M

__all__ = [
    "ALTITUDE_REFERENCES",
    "Layer",
    "Connector",
    "LayerArc",
    "Closures",
    "RandomSpreads",
    "ProportionalSpreads",
    "UncertaintyModel",
    "AirwayNetwork",
    "build_airway_network",
    "arc_uniforms",
    "check_elevations",
]

GroundId = Hashable
NodeKey = tuple[str, GroundId]
T = TypeVar("T")


@dataclass(frozen=True, slots=True)
class Layer:
    """An altitude layer: its name and its altitude in metres (above the takeoff ground, or AMSL)."""

    name: str
    altitude_m: float


@dataclass(frozen=True, slots=True)
class Connector:
    """A vertical transition at ground node ``node`` between two layers, both ways unless told."""

    node: GroundId
    from_layer: str
    to_layer: str
    cost: Fuzzy
    bidirectional: bool = True


@dataclass(frozen=True, slots=True)
class LayerArc:
    """An arc that exists on one layer only; it replaces an every-layer arc with the same ends there."""

    layer: str
    tail: GroundId
    head: GroundId
    length_m: float
    geometry: tuple[tuple[float, float], ...]
    cost: Fuzzy | None = None


@dataclass(frozen=True, slots=True)
class Closures:
    """Closed (private or no-fly) nodes, arcs, connectors and columns; ``layer`` ``None`` means every layer.

    ``nodes`` holds ``(layer, ground_id)``, ``arcs`` holds ``(layer, tail, head)``, ``connectors``
    ``(ground_id, from_layer, to_layer)``. An arc is closed when it is listed or when either of its
    ends is closed; closed parts are never routed over. ``columns`` holds ``(layer, ground_id,
    volume_name)``: the vertical column from the ground to that node crosses the named no-fly
    volume, so no route may take off or land there (the node's ``column_closed_by``).
    """

    nodes: frozenset[tuple[str | None, GroundId]] = frozenset()
    arcs: frozenset[tuple[str | None, GroundId, GroundId]] = frozenset()
    connectors: frozenset[tuple[GroundId, str, str]] = frozenset()
    columns: frozenset[tuple[str, GroundId, str]] = frozenset()

    def __or__(self, other: Closures) -> Closures:
        return Closures(self.nodes | other.nodes, self.arcs | other.arcs, self.connectors | other.connectors,
                        self.columns | other.columns)

    def node_closed(self, layer: str, ground_id: GroundId) -> bool:
        return (None, ground_id) in self.nodes or (layer, ground_id) in self.nodes

    def arc_closed(self, layer: str, tail: GroundId, head: GroundId) -> bool:
        return (None, tail, head) in self.arcs or (layer, tail, head) in self.arcs


def arc_uniforms(seed: int, keys: Sequence[Hashable]) -> np.ndarray:
    """Two independent uniform numbers in [0, 1) per key, a function of ``seed`` and the key alone.

    Counter-based, like a hash-seeded stream: BLAKE2b of the seed and the key's text gives 128
    bits, read as two 53-bit fractions. A key is an arc identity such as ``("airway", layer, tail,
    head)``; ids are taken as text, so ``7`` and ``"7"`` (GraphML and GeoJSON spell ids as text)
    draw the same.
    """
    digests = b"".join(
        hashlib.blake2b("\x1f".join(map(str, (seed, *key))).encode(), digest_size=16).digest() for key in keys)
    words = np.frombuffer(digests, dtype="<u8").reshape(len(keys), 2)
    return (words >> np.uint64(11)).astype(float) * 2.0 ** -53


@dataclass(frozen=True, slots=True)
class RandomSpreads:
    """The paper's random spreads: ``alpha = L * U(*alpha)``, ``beta = L * U(*beta)`` for length ``L``.

    Each arc's two uniforms come from ``seed`` and the arc's identity (:func:`arc_uniforms`).
    """

    seed: int = 0
    alpha: tuple[float, float] = (0.0, 0.3)
    beta: tuple[float, float] = (0.0, 0.6)

    def costs(self, lengths: np.ndarray, keys: Sequence[Hashable]) -> list[Triangular]:
        u = arc_uniforms(self.seed, keys)
        alpha = lengths * (self.alpha[0] + (self.alpha[1] - self.alpha[0]) * u[:, 0]) if len(keys) else lengths
        beta = lengths * (self.beta[0] + (self.beta[1] - self.beta[0]) * u[:, 1]) if len(keys) else lengths
        return [Triangular(m, a, b) for m, a, b in zip(lengths.tolist(), alpha.tolist(), beta.tolist())]


@dataclass(frozen=True, slots=True)
class ProportionalSpreads:
    """Spreads proportional to length: ``alpha = L * alpha``, ``beta = L * beta`` (0, 0 is crisp).

    It draws nothing; ``seed`` is there because every uncertainty model has one.
    """

    alpha: float = 0.1
    beta: float = 0.2
    seed: int = 0

    def costs(self, lengths: np.ndarray, keys: Sequence[Hashable]) -> list[Triangular]:
        return [Triangular(m, m * self.alpha, m * self.beta) for m in lengths.tolist()]


class UncertaintyModel(Protocol):
    """What turns crisp lengths into fuzzy costs, arc by arc: ``keys`` are the arcs' identities
    (whatever it draws must depend on ``seed`` and the identity only, never on the order)."""

    seed: int

    def costs(self, lengths: np.ndarray, keys: Sequence[Hashable]) -> list[Triangular]: ...


#: How layer altitudes are measured: above each drone's takeoff ground (home), or above mean sea level.
ALTITUDE_REFERENCES = ("home", "amsl")


class AirwayNetwork:
    """A layered fuzzy airway network; treat it as immutable once built (planners cache arrays).

    ``volumes`` are the no-fly volumes (:class:`planner.airspace.areas.Area`) whose closures the graph
    already holds; whoever turns routes into flight paths checks those paths against them too.
    ``altitude_reference`` says what layer altitudes are measured from: ``"home"`` (the takeoff
    ground, the ground being 0 everywhere) or ``"amsl"`` (mean sea level; nodes then carry their
    ground elevation ``elevation_m``, AMSL, and every drone flies a layer at the same height).
    ``by_heading`` says the layers carry the arcs of their heading sectors (:mod:`planner.airspace.headings`),
    not every arc each: a drone's layer is then only where its route search starts.
    """

    def __init__(self, graph: nx.DiGraph, layers: Sequence[Layer], altitude_reference: str = "home",
                 volumes: Sequence[object] = (), by_heading: bool = False) -> None:
        if altitude_reference not in ALTITUDE_REFERENCES:
            raise ScenarioError(f"altitude reference must be one of {list(ALTITUDE_REFERENCES)}, "
                                f"got {altitude_reference!r}")
        self.graph = graph
        self.layers = tuple(layers)
        self.altitude_reference = altitude_reference
        self.volumes = tuple(volumes)
        self.by_heading = by_heading
        self._altitudes = {layer.name: layer.altitude_m for layer in self.layers}
        self._derived: dict[Hashable, object] = {}
        self._noted: list[set] = []                      # the key sets of open noting_derived() blocks

    def derived(self, key: Hashable, build: Callable[[], T]) -> T:
        """What ``build()`` computes from this network, built on the first call for ``key`` and kept.

        The planners keep their arrays here, so that every search on one network shares them;
        that is why the network must not change once built.
        """
        for noted in self._noted:
            noted.add(key)
        try:
            return self._derived[key]
        except KeyError:
            value = self._derived[key] = build()
            return value

    @contextmanager
    def noting_derived(self) -> Iterator[set]:
        """The keys :meth:`derived` is asked for inside the block, built or found (what a batch's
        tasks will need: :meth:`without_graph`)."""
        noted: set = set()
        self._noted.append(noted)
        try:
            yield noted
        finally:
            self._noted.remove(noted)

    def without_graph(self, keys: Collection[Hashable]) -> AirwayNetwork:
        """A copy of this network without its networkx graph: its layers, volumes and what it has
        derived under ``keys`` (:meth:`derived`), in the order it derived them.

        It is what a Dask worker gets: the planners' searches run on the arrays alone once they are
        built (:func:`planner.planning.plan_batch` builds them first and names them). Delaware as
        three layers pickles to 38 MB instead of 79 MB, and unpickles in a tenth of a second instead
        of two. What is derived on the copy stays on it; asking it for its graph raises a
        :class:`~planner.errors.PlannerError`.
        """
        copy = object.__new__(AirwayNetwork)
        copy.__dict__.update(self.__dict__)
        copy.graph = _GraphLeftBehind(self.graph.number_of_nodes(), self.graph.number_of_edges())
        copy._derived = {key: value for key, value in self._derived.items() if key in keys}
        copy._noted = []
        return copy

    def altitude(self, layer_name: str) -> float:
        """The altitude of a layer in metres, in the network's altitude reference."""
        try:
            return self._altitudes[layer_name]
        except KeyError:
            raise ScenarioError(f"unknown layer {layer_name!r}; layers are {list(self._altitudes)}") from None

    def ground(self, node: NodeKey) -> float:
        """The ground under ``node`` in the network's altitude reference: 0 (home) or its elevation (AMSL)."""
        if self.altitude_reference == "home":
            return 0.0
        return float(self.graph.nodes[node]["elevation_m"])

    def __repr__(self) -> str:
        return (
            f"AirwayNetwork(layers={[layer.name for layer in self.layers]}, "
            f"nodes={self.graph.number_of_nodes()}, arcs={self.graph.number_of_edges()})"
        )


class _GraphLeftBehind:
    """Stands for the graph of :meth:`AirwayNetwork.without_graph`: it counts, and refuses the rest."""

    def __init__(self, nodes: int, arcs: int) -> None:
        self._counts = (nodes, arcs)

    def number_of_nodes(self) -> int:
        return self._counts[0]

    def number_of_edges(self) -> int:
        return self._counts[1]

    def __getattr__(self, name: str):
        if name.startswith("__"):                          # what pickle and copy probe for
            raise AttributeError(name)
        raise _left_behind(name)

    def __contains__(self, node) -> bool:
        raise _left_behind("in")

    def __iter__(self):
        raise _left_behind("iter")

    def __len__(self) -> int:
        raise _left_behind("len")

    def __getitem__(self, node):
        raise _left_behind("[]")


def _left_behind(asked: str) -> PlannerError:
    return PlannerError(f"this copy of the network was sent without its graph (asked for {asked!r}); "
                        "build what the task needs on the network before sending it")


def build_airway_network(
    ground: nx.DiGraph,
    layers: Sequence[Layer],
    *,
    connectors: Iterable[Connector] = (),
    layer_arcs: Iterable[LayerArc] = (),
    arc_layers: Mapping[tuple[GroundId, GroundId], str] | None = None,
    closures: Closures = Closures(),
    uncertainty: UncertaintyModel = RandomSpreads(),
    volumes: Sequence[object] = (),
    altitude_reference: str = "home",
) -> AirwayNetwork:
    """Copy ``ground`` onto every layer, add layer-only arcs and connectors, mark closures.

    With ``arc_layers`` (ground arc ``(tail, head)`` -> layer name, as heading layers make them:
    :mod:`planner.airspace.headings`) a ground arc listed there is copied onto that layer only.

    Nodes are added layer by layer in scenario order and in ground order within a layer, so node
    order (which the planners' tie-breaks use) follows the scenario. With ``altitude_reference``
    ``"amsl"`` every ground node needs ``elevation_m`` (metres AMSL) below every layer. The graph keeps
    ``ground``'s own attributes (a street import's, :func:`planner.airspace.streets.read_streets`).
    """
    layers = tuple(layers)
    names = [layer.name for layer in layers]
    if len(set(names)) != len(names):
        raise ScenarioError(f"layer names must be unique, got {names}")
    only = arc_layers or {}
    for (tail, head), name in only.items():
        if name not in names:
            raise ScenarioError(f"arc {tail!r}->{head!r}: unknown layer {name!r}; layers are {names}")
    if altitude_reference == "amsl":
        check_elevations(ground, layers)
    overrides: dict[str, dict[tuple[GroundId, GroundId], LayerArc]] = {name: {} for name in names}
    for arc in layer_arcs:
        if arc.layer not in overrides:
            raise ScenarioError(f"arc {arc.tail!r}->{arc.head!r}: unknown layer {arc.layer!r}; layers are {names}")
        overrides[arc.layer][(arc.tail, arc.head)] = arc

    graph = nx.DiGraph(**ground.graph)                      # a street import's source, format, dropped nodes
    columns = {(layer, gid): name for layer, gid, name in closures.columns}
    for layer in layers:
        for gid, data in ground.nodes(data=True):
            graph.add_node(
                (layer.name, gid),
                lat=data["lat"], lon=data["lon"], layer=layer.name, ground_id=gid,
                closed=closures.node_closed(layer.name, gid),
                **({"column_closed_by": columns[layer.name, gid]} if (layer.name, gid) in columns else {}),
                **({"elevation_m": data["elevation_m"]} if "elevation_m" in data else {}),
            )
        own = overrides[layer.name]
        arcs = [(u, v, d["length_m"], d["geometry"], d.get("cost")) for u, v, d in ground.edges(data=True)
                if (u, v) not in own and only.get((u, v), layer.name) == layer.name]
        arcs += [(a.tail, a.head, a.length_m, a.geometry, a.cost) for a in own.values()]
        _add_layer_arcs(graph, layer.name, arcs, closures, uncertainty)

    for connector in connectors:
        pairs = [(connector.from_layer, connector.to_layer)]
        if connector.bidirectional:
            pairs.append((connector.to_layer, connector.from_layer))
        for a, b in pairs:
            for end in ((a, connector.node), (b, connector.node)):
                if end not in graph:
                    raise ScenarioError(f"connector at {connector.node!r}: no node {end!r} in the network")
            tail, head = (a, connector.node), (b, connector.node)
            position = (graph.nodes[tail]["lat"], graph.nodes[tail]["lon"])
            graph.add_edge(tail, head, cost=connector.cost, kind="connector", geometry=(position, position),
                           closed=graph.nodes[tail]["closed"] or graph.nodes[head]["closed"]
                           or (connector.node, a, b) in closures.connectors)
    return AirwayNetwork(graph, layers, altitude_reference, volumes, by_heading=arc_layers is not None)


def check_elevations(ground: nx.DiGraph, layers: Sequence[Layer]) -> None:
    """Every node has a finite ground elevation (``elevation_m``), and every layer flies at least
    :data:`~planner.limits.GROUND_CLEARANCE_M` above the highest ground: at every intersection and,
    where the elevations give it, under every arc (``ground_max_m``, its shape points')."""
    highest: tuple[float, str] | None = None
    for gid, elevation in ground.nodes(data="elevation_m"):
        if elevation is None or not np.isfinite(elevation):
            raise ScenarioError(f"node {gid!r}: an AMSL altitude reference needs its elevation_m, got {elevation!r}")
        if highest is None or elevation > highest[0]:
            highest = (float(elevation), f"node {gid!r}")
    for u, v, elevation in ground.edges(data="ground_max_m"):
        if elevation is not None and (highest is None or elevation > highest[0]):
            highest = (float(elevation), f"a shape point of the street {u!r} -> {v!r}")
    for layer in layers:
        if highest is not None and layer.altitude_m < highest[0] + GROUND_CLEARANCE_M:
            raise ScenarioError(f"layer {layer.name!r}: {layer.altitude_m:g} m AMSL is less than "
                                f"{GROUND_CLEARANCE_M:g} m above the ground at {highest[1]} ({highest[0]:g} m AMSL)")


def _add_layer_arcs(graph, layer, arcs, closures, uncertainty) -> None:
    """Add one layer's airway arcs, the missing costs from the uncertainty model by arc identity."""
    missing = [(u, v, length) for u, v, length, _, cost in arcs if cost is None]
    drawn = iter(uncertainty.costs(np.array([length for *_, length in missing], dtype=float),
                                   [("airway", layer, u, v) for u, v, _ in missing]))
    closed_nodes = {gid for (name, gid), closed in graph.nodes(data="closed") if closed and name == layer}
    graph.add_edges_from(
        ((layer, u), (layer, v), {
            "cost": next(drawn) if cost is None else cost, "kind": "airway", "geometry": geometry,
            "closed": u in closed_nodes or v in closed_nodes or closures.arc_closed(layer, u, v),
        })
        for u, v, _, geometry, cost in arcs
    )
