"""Shared airspace: which pieces of the layered network a 3-D leg occupies, under separation minima.

The pieces (docs/deconfliction.md) are

* a **street**: one ground arc on one *level*, both directions (so head-on traffic meets there);
* a **zone**: the neighbourhood of one ground node on one level, shared by every arc through it
  (crossing traffic meets there) and by every vertical leg at that node whose altitude band comes
  within the vertical minimum of the level;
* a **column**: the vertical line above one ground node, shared by every vertical leg there
  (takeoff, landing, connector, layer change).

* a **nearby** pair: two airway arcs or nodes (columns, hovers) on one level that come closer than
  the reach where no zone or street separates them, or an arc whose track folds back near itself
  (:mod:`planner.deconflict.proximity`), when the airspace is given the ground plan
  (:meth:`Airspace.of_network`).

A *level* is a set of layers closer together than the vertical minimum (one layer per level when the
layers are at least that far apart), so the vertical minimum holds between different levels by
construction. Pieces are interned to small integers for the reservation arrays.
"""

from __future__ import annotations

import math
from collections.abc import Hashable, Sequence
from dataclasses import dataclass

import numpy as np

from planner.deconflict.proximity import REACH, GroundPlan, Proximity, order_key
from planner.errors import ScenarioError

__all__ = ["Separation", "Airspace", "STREET", "ZONE", "COLUMN", "NEAR", "is_vertical"]

#: Piece kinds (the first field of a piece key).
STREET, ZONE, COLUMN, NEAR = "street", "zone", "column", "near"


@dataclass(frozen=True, slots=True)
class Separation:
    """Separation minima: no two drones closer than ``horizontal_m`` unless ``vertical_m`` apart in height."""

    horizontal_m: float = 50.0
    vertical_m: float = 30.0

    def __post_init__(self) -> None:
        for name in ("horizontal_m", "vertical_m"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
                raise ScenarioError(f"separation.{name} must be a number > 0, got {value!r}")


def is_vertical(leg) -> bool:
    """Whether a leg stays on one ground position (takeoff, landing, connector, layer change)."""
    return leg.tail[1] == leg.head[1] and leg.horizontal_m == 0.0


class Airspace:
    """The pieces of a layered network's airspace for one set of separation minima; with the ``ground``
    its drones fly (:class:`~planner.deconflict.proximity.GroundPlan`) its nearby pieces too."""

    def __init__(self, layers: Sequence, separation: Separation, ground: GroundPlan | None = None) -> None:
        self.separation = separation
        ordered = sorted(layers, key=lambda layer: layer.altitude_m)
        self._level: dict[str, int] = {}
        self._level_altitudes: list[list[float]] = []
        previous = None
        for layer in ordered:
            if previous is None or layer.altitude_m - previous >= separation.vertical_m:
                self._level_altitudes.append([])
            self._level_altitudes[-1].append(layer.altitude_m)
            self._level[layer.name] = len(self._level_altitudes) - 1
            previous = layer.altitude_m
        self._ids: dict[tuple, int] = {}
        self.keys: list[tuple] = []
        self._leg_rows: dict[tuple, tuple] = {}
        self._near_rows: dict[tuple, tuple] = {}
        self._near_tables: dict[tuple, tuple] = {}
        self.proximity = None if ground is None else Proximity(ground, self._level, self.reach_m)

    @classmethod
    def of_network(cls, network, separation: Separation) -> Airspace:
        """The airspace of an airway network, its nearby pairs from every open arc and node of it."""
        return cls(network.layers, separation, GroundPlan.of_network(network))

    @property
    def reach_m(self) -> float:
        """How far apart the deconfliction keeps drones that are not vertically separated: the horizontal
        minimum and the exported volumes' slack (:data:`planner.deconflict.proximity.REACH`)."""
        return self.separation.horizontal_m * REACH

    def level(self, layer_name: str) -> int:
        return self._level[layer_name]

    def piece(self, key: tuple) -> int:
        """The integer id of a piece key, allocated on first use."""
        found = self._ids.get(key)
        if found is None:
            found = self._ids[key] = len(self.keys)
            self.keys.append(key)
        return found

    def street(self, leg) -> tuple[int, int]:
        """The street piece of a horizontal leg and its direction (0 or 1) along the street."""
        u, v = leg.tail[1], leg.head[1]
        a, b = sorted((u, v), key=order_key)
        return self.piece((STREET, self._level[leg.tail[0]], a, b)), 0 if (u, v) == (a, b) else 1

    def zone(self, node) -> int:
        """The zone piece of an airway node ``(layer, ground_id)``."""
        return self.piece((ZONE, self._level[node[0]], node[1]))

    def column(self, ground_id: Hashable) -> int:
        return self.piece((COLUMN, ground_id))

    def leg_pieces(self, leg) -> tuple:
        """``(True, column, crossed zones, tail zone, head zone)`` for a vertical leg, ``(False, street,
        direction, tail zone, head zone)`` else; cached per leg."""
        key = (leg.tail, leg.head, leg.altitude_from_m, leg.altitude_to_m)
        found = self._leg_rows.get(key)
        if found is None:
            if is_vertical(leg):
                found = (True, self.column(leg.tail[1]), tuple(self.crossed_zones(leg)))
            else:
                found = (False, *self.street(leg))
            found = found + (self.zone(leg.tail), self.zone(leg.head))
            self._leg_rows[key] = found
        return found

    def crossed_zones(self, leg) -> list[int]:
        """The zones a vertical leg passes: every level with a layer within the vertical minimum of its band."""
        return [self.piece((ZONE, level, leg.tail[1])) for level in self.crossed_levels(leg)]

    def crossed_levels(self, leg) -> list[int]:
        """The levels with a layer within the vertical minimum of a vertical leg's band."""
        low, high = sorted((leg.altitude_from_m, leg.altitude_to_m))
        margin = self.separation.vertical_m
        return [level for level, altitudes in enumerate(self._level_altitudes)
                if any(low - margin < altitude < high + margin for altitude in altitudes)]

    def near_rows(self, leg) -> tuple[tuple[int, int, float, float], ...]:
        """``(piece, direction, start, end)`` of every nearby piece a leg occupies (none without a ground
        plan), held from when the drone may be at the fraction ``start`` of the leg to when it may be
        at ``end`` (:class:`~planner.deconflict.proximity.Proximity`'s span): a horizontal leg its arc's,
        with direction its side of the pair (0 or 1: two drones share a direction exactly when they fly
        the same arc, and keep the headway there as on the street), and on a folded arc the arc's own
        piece, direction -1, the whole leg; a vertical leg its node's on every level it crosses,
        direction -1, the whole leg. Cached per leg."""
        key = (leg.tail, leg.head, leg.altitude_from_m, leg.altitude_to_m)
        found = self._near_rows.get(key)
        if found is None:
            if self.proximity is None:
                found = ()
            elif is_vertical(leg):
                found = tuple((piece, -1, 0.0, 1.0) for level in self.crossed_levels(leg)
                              for piece in self.node_near(level, leg.tail[1]))
            else:
                arc, level = ("arc", leg.tail, leg.head), self._level[leg.tail[0]]
                found = tuple(self._near(level, arc)) + (
                    ((self.piece((NEAR, level, arc, arc)), -1, 0.0, 1.0),) if self.proximity.folded(arc) else ())
            self._near_rows[key] = found
        return found

    def near_table(self, leg) -> np.ndarray:
        """:meth:`near_rows` as one ``(n, 4)`` float array: piece, direction, start, end. Cached per leg."""
        key = (leg.tail, leg.head, leg.altitude_from_m, leg.altitude_to_m)
        found = self._near_tables.get(key)
        if found is None:
            found = self._near_tables[key] = np.array(self.near_rows(leg), dtype=float).reshape(-1, 4)
        return found

    def node_near(self, level: int, ground_id: Hashable) -> tuple[int, ...]:
        """The nearby pieces of a node on a level: what a column or a hover there occupies (whole)."""
        if self.proximity is None:
            return ()
        return tuple(piece for piece, *_ in self._near(level, ("node", ground_id)))

    def _near(self, level: int, element: tuple) -> list[tuple[int, int, float, float]]:
        """``(piece, side, start, end)`` of every nearby pair of ``element`` on ``level`` (the arcs of other
        levels are a node's pairs on theirs)."""
        out = []
        for pair, side, (start, end) in self.proximity.near(element):
            other = pair[1 - side]
            if other[0] == "arc" and self.proximity.level(other) != level:
                continue
            out.append((self.piece((NEAR, level, *pair)), side, start, end))
        return out
