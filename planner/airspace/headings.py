"""Heading-dependent layers: each layer carries only the airway arcs whose track heading lies in its sector.

The layered concept of TU Delft's Metropolis studies, best for uniform demand: with ``n`` layers the
compass is cut into ``n`` sectors of ``360 / n`` degrees from ``offset_deg`` (clockwise from north),
the ``i``-th layer of the scenario carrying the ``i``-th. The two directions of a street are then on
different layers, and so is most crossing traffic. A scenario asks for it with
``"layering": {"by": "heading", "offset_deg": 0}`` (docs/scenario.md); the default, ``"by": "drone"``,
copies every arc onto every layer and lets each drone keep its own (the paper's per-drone layers).

An arc's heading is that of the straight line from its tail node to its head node in a local metric
projection (:class:`~planner.airspace.geo.LocalProjection`): the track's mean direction, whatever its
street's curves. A drone whose next arc is on another layer changes layer on the spot at the node, so
:func:`heading_connectors` gives every node a connector between every two layers adjacent in altitude
(climbs and descents costed as the connector rule's, :func:`~planner.airspace.connectors.rule_connectors`):
at a turn from one sector into another, and where a drone's own layer does not carry its first or
last arc. So two ground nodes joined by a path are joined through the layers as well.
"""

from __future__ import annotations

from collections.abc import Hashable, Iterable, Sequence
from dataclasses import dataclass

import networkx as nx
import numpy as np

from planner.airspace.connectors import ConnectorRule, rule_connectors
from planner.airspace.geo import LocalProjection
from planner.airspace.network import Connector, Layer, UncertaintyModel

__all__ = ["LAYERINGS", "HeadingLayers", "arc_headings", "sector_layers", "heading_connectors"]

#: The scenario's ``layering.by``: every arc on every layer (each drone its own), or by heading.
LAYERINGS = ("drone", "heading")

GroundArc = tuple[Hashable, Hashable]


@dataclass(frozen=True, slots=True)
class HeadingLayers:
    """Sectors of ``360 / n`` degrees for ``n`` layers, the first from ``offset_deg`` clockwise from north."""

    offset_deg: float = 0.0

    def sector(self, heading_deg: float, sectors: int) -> int:
        """The index of the sector holding ``heading_deg`` (each sector closed at its start, open at its end)."""
        return min(int(((heading_deg - self.offset_deg) % 360.0) / (360.0 / sectors)), sectors - 1)


def arc_headings(ground: nx.DiGraph) -> dict[GroundArc, float]:
    """Every ground arc's heading, degrees clockwise from north in [0, 360), tail node to head node."""
    arcs = list(ground.edges)
    if not arcs:
        return {}
    projection = LocalProjection.around((data["lat"], data["lon"]) for _, data in ground.nodes(data=True))
    tails = projection.to_xy([(ground.nodes[u]["lat"], ground.nodes[u]["lon"]) for u, _ in arcs])
    heads = projection.to_xy([(ground.nodes[v]["lat"], ground.nodes[v]["lon"]) for _, v in arcs])
    east, north = (heads - tails).T
    return dict(zip(arcs, (np.degrees(np.arctan2(east, north)) % 360.0).tolist()))


def sector_layers(ground: nx.DiGraph, layers: Sequence[Layer], rule: HeadingLayers) -> dict[GroundArc, str]:
    """The one layer each ground arc is copied onto: the layer of its heading's sector."""
    names = [layer.name for layer in layers]
    return {arc: names[rule.sector(heading, len(names))] for arc, heading in arc_headings(ground).items()}


def heading_connectors(ground: nx.DiGraph, layers: Sequence[Layer], uncertainty: UncertaintyModel,
                       rates: ConnectorRule, given: Iterable[Connector] = ()) -> list[Connector]:
    """The connectors heading layers need and ``given`` lacks: at every node, one up and one down between
    every two layers adjacent in altitude, costed with ``rates``' climb and descent
    (:func:`~planner.airspace.connectors.rule_connectors`)."""
    have = {(c.node, c.from_layer, c.to_layer) for c in given} | {
        (c.node, c.to_layer, c.from_layer) for c in given if c.bidirectional}
    made = rule_connectors(ConnectorRule("all", rates.climb_m_per_m, rates.descent_m_per_m), ground, layers,
                           uncertainty)
    return [c for c in made if (c.node, c.from_layer, c.to_layer) not in have]
