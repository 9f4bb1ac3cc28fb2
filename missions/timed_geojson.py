"""GeoJSON of a fleet plan with times: one LineString per leg, each vertex with its time.

Coordinates are ``[lon, lat, altitude above the ground]``. Each feature carries the drone, the leg's
kind and nodes, the fuzzy entry and exit times in seconds from the plan's start (``[m, alpha, beta]``),
the α-cut reservation as RFC 3339 (``reserved_from`` / ``reserved_until``), and ``coordTimes``: the
modal time at every vertex (RFC 3339), interpolated along the track by distance, the convention of
GPX-derived GeoJSON (togeojson) that GIS tools animate. A planned hover after a leg is a feature of
its own after the leg's (``kind`` ``"hover"``, ``hover_s``): the node twice, from the modal arrival to
the modal departure, its times the arrival (the leg's exit) and the departure (the next leg's entry).

After a drone's legs come its volumes (:mod:`missions.slices`, the ``Volume4D``s of its operational
intent: :mod:`missions.intents`), a Polygon each (``kind`` ``"volume"``), with ``altitude_lower_m``
and ``altitude_upper_m`` in the plan's altitudes (the coordinates'; a takeoff or landing column's
floor its ground end) and ``time_start`` / ``time_end`` (RFC 3339 to the microsecond, rounded
outwards): the plan's volumes do not intersect, as its intents do not.
"""

from __future__ import annotations

import json
import math
import os
from datetime import datetime
from pathlib import Path

import numpy as np

from missions._files import write_atomically
from missions.intents import rfc3339, rfc3339_outwards
from missions.slices import flight_slices, widening_m
from planner.airspace.geo import geodesic_distances
from planner.airspace.legs import LegKind

__all__ = ["timed_geojson", "write_timed_geojson"]


def _vertex_fractions(track) -> np.ndarray:
    if len(track) < 3:
        return np.linspace(0.0, 1.0, len(track))
    steps = geodesic_distances(track)
    total = float(np.sum(steps))
    return np.r_[0.0, np.cumsum(steps) / total] if total > 0 else np.linspace(0.0, 1.0, len(track))


def timed_geojson(deconfliction, start: datetime) -> dict:
    """The FeatureCollection of every placed drone's legs with their times, then its volumes."""
    features = []
    separation = deconfliction.settings.separation
    for placement in deconfliction.placed:
        fp, t0 = placement.footprint, placement.departure_s
        times = placement.times()
        hovers = placement.holds_s()                     # hovers and sync holds (the longest)
        for k, (leg, (entry, exit_), hover) in enumerate(zip(placement.chosen.legs, times, hovers)):
            features.append(_feature(placement.request.id, k, getattr(leg.kind, "value", leg.kind), leg.tail, leg.head,
                                     leg.track, (leg.altitude_from_m, leg.altitude_to_m), (entry, exit_),
                                     (t0 + fp.entry[k][0], t0 + fp.exit[k][1]), start))
            if hover:
                features.append(_feature(placement.request.id, k, "hover", leg.head, leg.head, [leg.track[-1]] * 2,
                                         (leg.altitude_to_m,) * 2, (exit_, times[k + 1][0]),
                                         (t0 + fp.exit[k][0], t0 + fp.entry[k + 1][1]), start, hover_s=hover))
        features += [_volume(placement.request.id, piece, widening_m(separation), start)
                     for piece in flight_slices(placement, deconfliction)]
    return {"type": "FeatureCollection", "features": features}


def _volume(drone: str, piece, widening: float, start: datetime) -> dict:
    """One slice of a flight as a Polygon feature with its altitude and time ranges."""
    leg = piece.leg
    ground = leg.floor_m if leg.kind in (LegKind.TAKEOFF, LegKind.LANDING) else -math.inf    # not below it
    ring = [[lon, lat] for lat, lon in piece.outline]
    return {
        "type": "Feature",
        "geometry": {"type": "Polygon", "coordinates": [ring + ring[:1]]},
        "properties": {
            "drone": drone, "kind": "volume", "tail": list(leg.tail), "head": list(leg.head),
            "altitude_lower_m": max(piece.floor_m - widening, ground),
            "altitude_upper_m": piece.ceiling_m + widening,
            "time_start": rfc3339_outwards(start, piece.begin_s, up=False),
            "time_end": rfc3339_outwards(start, piece.end_s, up=True),
        },
    }


def _feature(drone: str, k: int, kind: str, tail, head, track, altitudes, times, reserved, start: datetime,
             **extra) -> dict:
    """One feature along ``track``, from the altitude ``altitudes[0]`` to ``altitudes[1]`` and the fuzzy
    time ``times[0]`` to ``times[1]``, its vertices timed by distance (modal); ``reserved`` (s) its α-cut."""
    entry, exit_ = times
    fractions = _vertex_fractions(track)
    heights = altitudes[0] + fractions * (altitudes[1] - altitudes[0])
    moments = entry.modal + fractions * (exit_.modal - entry.modal)
    return {
        "type": "Feature",
        "geometry": {"type": "LineString",
                     "coordinates": [[lon, lat, float(alt)] for (lat, lon), alt in zip(track, heights)]},
        "properties": {
            "drone": drone, "leg": k, "kind": kind, "tail": list(tail), "head": list(head),
            "entry_s": entry.as_list(), "exit_s": exit_.as_list(),
            "reserved_from": rfc3339(start, reserved[0]), "reserved_until": rfc3339(start, reserved[1]),
            "coordTimes": [rfc3339(start, t) for t in moments.tolist()], **extra,
            "altitude_reference": "metres above the ground",
        },
    }


def write_timed_geojson(deconfliction, start: datetime, path: str | os.PathLike[str]) -> Path:
    """Write :func:`timed_geojson` to ``path`` atomically."""
    return write_atomically(path, json.dumps(timed_geojson(deconfliction, start), indent=1, allow_nan=False) + "\n")
