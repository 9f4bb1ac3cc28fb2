"""Shared airspace: which pieces of the layered network a 3-D leg occupies, under separation minima.

The pieces (docs/deconfliction.md) are

* a **street**: one ground arc on one *level*, both directions (so head-on traffic meets there);
* a **zone**: the neighbourhood of one ground node on one level, shared by every arc through it
  (crossing traffic meets there) and by every vertical leg at that node while it is less than the
  vertical minimum from a layer of the level (in the level's *window*);
* a **column**: the vertical line above one ground node, shared by every vertical leg there
  (takeoff, landing, connector, layer change), held by altitude: in *windows* ``vertical_m +
  band_m`` tall, one starting at every multiple of :attr:`Airspace.band_m` (the vertical minimum over
  :data:`COLUMN_BANDS`), so that two drones less than the vertical minimum apart are both in one;
  two nodes closer than the reach share their columns' windows.

* a **nearby** pair: two airway arcs or nodes (columns, hovers) on one level that come closer than
  the reach where no zone or street separates them, or an arc whose track folds back near itself
  (:mod:`planner.deconflict.proximity`), when the airspace is given the ground plan
  (:meth:`Airspace.of_network`).

A *level* is a set of layers closer together than the vertical minimum (one layer per level when the
layers are at least that far apart), so the vertical minimum holds between different levels by
construction. A vertical leg holds each piece only over the part of its altitude range that needs it
(:meth:`Airspace.vertical_rows`): a level's zone and nearby pieces in the level's window, a column
window while it is in that window. Pieces are interned to small integers for the
reservation arrays.
"""

from __future__ import annotations

import math
from collections.abc import Hashable, Sequence
from dataclasses import dataclass

import numpy as np

from planner.deconflict._kernels import KIND_COLUMN, KIND_NEAR, KIND_ZONE, SHARED_BY_COLUMNS
from planner.deconflict.proximity import REACH, GroundPlan, Proximity, order_key
from planner.errors import ScenarioError

__all__ = ["Separation", "Airspace", "STREET", "ZONE", "COLUMN", "NEAR", "COLUMN_BANDS", "SHARED_BY_COLUMNS",
           "is_vertical"]

#: Piece kinds (the first field of a piece key).
STREET, ZONE, COLUMN, NEAR = "street", "zone", "column", "near"
#: Column bands per vertical minimum: a column window is ``COLUMN_BANDS + 1`` bands tall, and two
#: drones in one window may be up to ``(1 + 1 / COLUMN_BANDS)`` vertical minima apart.
COLUMN_BANDS = 3


@dataclass(frozen=True, slots=True)
class Separation:
    """Separation minima: no two drones closer than ``horizontal_m`` unless ``vertical_m`` apart in height.

    ``height_spread_m``: how much the heights of two drones at one altitude of the plan may differ, the
    spread of their homes' ground elevations when altitudes are above each drone's home (0 when they are
    AMSL): the airspace keeps altitudes :attr:`held_vertical_m` apart, so that the heights are ``vertical_m``.
    """

    horizontal_m: float = 50.0
    vertical_m: float = 30.0
    height_spread_m: float = 0.0

    def __post_init__(self) -> None:
        for name in ("horizontal_m", "vertical_m", "height_spread_m"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0 \
                    or (value == 0 and name != "height_spread_m"):
                raise ScenarioError(f"separation.{name} must be a number {'>= 0' if name == 'height_spread_m' else '> 0'}, "
                                    f"got {value!r}")

    @property
    def held_vertical_m(self) -> float:
        """How far apart in the plan's altitudes drones are vertically separated: levels, column bands and
        level windows are built on it."""
        return self.vertical_m + self.height_spread_m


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
        self._vertical_rows: dict[tuple, tuple] = {}
        self._vertical_tables: dict[tuple, tuple] = {}
        previous = None
        for layer in ordered:
            if previous is None or layer.altitude_m - previous >= separation.held_vertical_m:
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

    @property
    def band_m(self) -> float:
        """The height of a column band (m): the held vertical minimum over :data:`COLUMN_BANDS`."""
        return self.separation.held_vertical_m / COLUMN_BANDS

    @property
    def zone_windows_m(self) -> tuple[tuple[float, float], ...]:
        """Per level, the open altitude range ``(lowest layer - vertical_m, highest + vertical_m)`` in which a
        vertical leg holds the level's zone and nearby pieces: where it is less than the minimum from a layer."""
        margin = self.separation.held_vertical_m
        return tuple((min(altitudes) - margin, max(altitudes) + margin) for altitudes in self._level_altitudes)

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

    def leg_pieces(self, leg) -> tuple:
        """``(True, vertical rows, -1, tail zone, head zone)`` for a vertical leg (:meth:`vertical_rows`),
        ``(False, street, direction, tail zone, head zone)`` else; cached per leg."""
        key = (leg.tail, leg.head, leg.altitude_from_m, leg.altitude_to_m)
        found = self._leg_rows.get(key)
        if found is None:
            found = (True, self.vertical_rows(leg), -1) if is_vertical(leg) else (False, *self.street(leg))
            found = found + (self.zone(leg.tail), self.zone(leg.head))
            self._leg_rows[key] = found
        return found

    def vertical_rows(self, leg) -> tuple[tuple[int, int, int, float, float], ...]:
        """``(piece, kind, direction, start, end)`` of every piece a vertical leg holds, each from when the
        drone may be at the fraction ``start`` of the leg to when it may be at ``end`` (constant rate
        between the leg's α-cuts): every column window (:attr:`band_m`) its altitude range meets, its node's
        and those of the nodes closer than the reach (KIND_COLUMN, direction -1) over the part inside the
        window; every level's zone and its node's nearby pieces there (KIND_ZONE, KIND_NEAR, direction
        :data:`SHARED_BY_COLUMNS`) over the part within the vertical minimum of the level. Cached per leg."""
        key = (leg.tail[1], leg.altitude_from_m, leg.altitude_to_m)
        found = self._vertical_rows.get(key)
        if found is None:
            ground, low, high = leg.tail[1], *sorted((leg.altitude_from_m, leg.altitude_to_m))
            band, rows = self.band_m, []
            columns = [(COLUMN, ground)] + [(COLUMN, "near", pair) for pair in self._near_columns(ground)]
            for m in range(math.floor(low / band), math.floor(high / band) + COLUMN_BANDS + 1):
                span = _fractions(leg, max(low, (m - COLUMN_BANDS) * band), min(high, (m + 1) * band))
                rows += [(self.piece((*column, m)), KIND_COLUMN, -1, *span) for column in columns]
            for level, (bottom, top) in enumerate(self.zone_windows_m):
                if low < top and bottom < high:
                    span = _fractions(leg, max(low, bottom), min(high, top))
                    rows += [(piece, kind, SHARED_BY_COLUMNS, *span) for piece, kind in
                             ((self.piece((ZONE, level, ground)), KIND_ZONE),
                              *((p, KIND_NEAR) for p in self.node_near(level, ground)))]
            found = self._vertical_rows[key] = tuple(rows)
        return found

    def vertical_table(self, leg) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`vertical_rows` as arrays: ``(n, 3)`` int (piece, kind, direction), ``(n, 2)`` float (start,
        end). Cached per leg."""
        key = (leg.tail[1], leg.altitude_from_m, leg.altitude_to_m)
        found = self._vertical_tables.get(key)
        if found is None:
            rows = self.vertical_rows(leg)
            found = self._vertical_tables[key] = (np.array([r[:3] for r in rows], dtype=np.int64).reshape(-1, 3),
                                                  np.array([r[3:] for r in rows], dtype=float).reshape(-1, 2))
        return found

    def vertical_spec(self, leg, entry: tuple[float, float], exit_: tuple[float, float]) -> list[tuple]:
        """A vertical leg's rows as :meth:`~planner.deconflict.reservations.ReservationTable.windows_of` takes
        them, the leg entered in ``entry`` and left in ``exit_`` (offsets)."""
        out = []
        for piece, _, direction, a, b in self.vertical_rows(leg):
            lo, hi = (1 - a) * entry[0] + a * exit_[0], (1 - b) * entry[1] + b * exit_[1]
            out.append((piece, direction, True, lo, hi, lo, hi, lo, hi))
        return out

    def near_rows(self, leg) -> tuple[tuple[int, int, float, float], ...]:
        """``(piece, direction, start, end)`` of every nearby piece a leg occupies (none without a ground
        plan), held from when the drone may be at the fraction ``start`` of the leg to when it may be
        at ``end`` (:class:`~planner.deconflict.proximity.Proximity`'s span): a horizontal leg its arc's,
        with direction its side of the pair (0 or 1: two drones share a direction exactly when they fly
        the same arc, and keep the headway there as on the street), and on a folded arc the arc's own
        piece, direction -1, the whole leg; a vertical leg none here (its node's are among its
        :meth:`vertical_rows`). Cached per leg."""
        key = (leg.tail, leg.head, leg.altitude_from_m, leg.altitude_to_m)
        found = self._near_rows.get(key)
        if found is None:
            if self.proximity is None or is_vertical(leg):
                found = ()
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

    def _near_columns(self, ground_id: Hashable) -> tuple[tuple, ...]:
        """The nearby pairs of a node with another node (in the pair's own order): columns that share windows."""
        if self.proximity is None:
            return ()
        return tuple(pair for pair, side, _ in self.proximity.near(("node", ground_id)) if pair[1 - side][0] == "node")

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


def _fractions(leg, low: float, high: float) -> tuple[float, float]:
    """The fractions of a vertical leg (from its tail) at which it is at ``low`` and ``high``, in order."""
    z0, z1 = leg.altitude_from_m, leg.altitude_to_m
    if z1 == z0:
        return 0.0, 1.0
    a, b = (low - z0) / (z1 - z0), (high - z0) / (z1 - z0)
    return min(max(min(a, b), 0.0), 1.0), max(min(max(a, b), 1.0), 0.0)
