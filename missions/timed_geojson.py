"""GeoJSON of a fleet plan with times: one LineString per leg, each vertex with its time.

Coordinates are ``[lon, lat, altitude above the ground]``. Each feature carries the drone, the leg's
kind and nodes, the fuzzy entry and exit times in seconds from the plan's start (``[m, alpha, beta]``),
the α-cut reservation as RFC 3339 (``reserved_from`` / ``reserved_until``), and ``coordTimes``: the
modal time at every vertex (RFC 3339), interpolated along the track by distance, the convention of
GPX-derived GeoJSON (togeojson) that GIS tools animate.
"""

from __future__ import annotations

import json
import os
from datetime import datetime
from pathlib import Path

import numpy as np

from missions._files import write_atomically
from missions.intents import rfc3339
from planner.airspace.geo import geodesic_distances

__all__ = ["timed_geojson", "write_timed_geojson"]


def _vertex_fractions(track) -> np.ndarray:
    if len(track) < 3:
        return np.linspace(0.0, 1.0, len(track))
    steps = geodesic_distances(track)
    total = float(np.sum(steps))
    return np.r_[0.0, np.cumsum(steps) / total] if total > 0 else np.linspace(0.0, 1.0, len(track))


def timed_geojson(deconfliction, start: datetime) -> dict:
    """The FeatureCollection of every placed drone's legs with their times."""
    features = []
    for placement in deconfliction.placed:
        fp, t0 = placement.footprint, placement.departure_s
        for k, (leg, (entry, exit_)) in enumerate(zip(placement.chosen.legs, placement.times())):
            fractions = _vertex_fractions(leg.track)
            altitudes = leg.altitude_from_m + fractions * (leg.altitude_to_m - leg.altitude_from_m)
            times = entry.modal + fractions * (exit_.modal - entry.modal)
            features.append({
                "type": "Feature",
                "geometry": {"type": "LineString",
                             "coordinates": [[lon, lat, float(alt)] for (lat, lon), alt in zip(leg.track, altitudes)]},
                "properties": {
                    "drone": placement.request.id, "leg": k, "kind": getattr(leg.kind, "value", leg.kind),
                    "tail": list(leg.tail), "head": list(leg.head),
                    "entry_s": entry.as_list(), "exit_s": exit_.as_list(),
                    "reserved_from": rfc3339(start, t0 + fp.entry[k][0]),
                    "reserved_until": rfc3339(start, t0 + fp.exit[k][1]),
                    "coordTimes": [rfc3339(start, t) for t in times.tolist()],
                    "altitude_reference": "metres above the ground",
                },
            })
    return {"type": "FeatureCollection", "features": features}


def write_timed_geojson(deconfliction, start: datetime, path: str | os.PathLike[str]) -> Path:
    """Write :func:`timed_geojson` to ``path`` atomically."""
    return write_atomically(path, json.dumps(timed_geojson(deconfliction, start), indent=1, allow_nan=False) + "\n")
