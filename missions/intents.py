"""ASTM F3548-21 operational intents of a deconflicted fleet plan, as JSON (``uas-standards`` types).

One intent per placed drone, one ``Volume4D`` per leg of its route: the outline polygon is the leg's
ground track buffered by half the horizontal minimum (a circle of that radius for a vertical leg), so
two drones in volumes that do not intersect are at least the horizontal minimum apart; the altitude
bounds are the leg's floor and ceiling widened by half the vertical minimum; the times are the α-cut
reservation of the leg, earliest entry to latest exit, RFC 3339 UTC. F3548 altitudes are WGS84
ellipsoid heights (``W84``): the network's altitudes are above the ground, so ``ground_height_m``
(the ground's ellipsoid height, one number for the whole area, or a function of the ground id) is
added; say it, or the heights are relative.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from datetime import datetime, timedelta, timezone
from pathlib import Path

from shapely.geometry import LineString, Point
from uas_standards.astm.f3548.v21.api import (
    Altitude,
    LatLngPoint,
    OperationalIntentDetails,
    OperationalIntentState,
    Polygon,
    Time,
    Volume3D,
    Volume4D,
)

from missions._files import write_atomically
from planner.airspace.geo import LocalProjection
from missions.errors import MissionFileError

__all__ = ["operational_intents", "write_intents", "rfc3339"]


def rfc3339(start: datetime, seconds: float) -> str:
    """``start + seconds`` as an RFC 3339 UTC timestamp with milliseconds."""
    moment = (start + timedelta(seconds=float(seconds))).astimezone(timezone.utc)
    return moment.strftime("%Y-%m-%dT%H:%M:%S.") + f"{moment.microsecond // 1000:03d}Z"


def _time(start: datetime, seconds: float) -> Time:
    return Time(value=rfc3339(start, seconds), format="RFC3339")


def _outline(leg, radius_m: float) -> Polygon:
    projection = LocalProjection(*leg.track[0])
    xy = projection.to_xy(leg.track)
    shape = Point(xy[0]).buffer(radius_m, 8) if leg.horizontal_m == 0 else LineString(xy).buffer(radius_m, 4)
    ring = projection.to_latlon(shape.exterior.coords[:-1])
    return Polygon(vertices=[LatLngPoint(lat=float(lat), lng=float(lon)) for lat, lon in ring])


def operational_intents(deconfliction, start: datetime, *,
                        ground_height_m: float | Callable[[object], float] = 0.0) -> dict[str, dict]:
    """Per placed drone id, its intent: ``{"id", "state", "time_start", "time_end", "details"}``."""
    if start.tzinfo is None:
        raise MissionFileError(f"intents: the start time {start.isoformat()} needs a time zone (UTC)")
    settings = deconfliction.settings
    half_h = settings.separation.horizontal_m / 2
    half_v = settings.separation.vertical_m / 2
    ranks = [p.request.priority for p in deconfliction.placed]
    top = max(ranks, default=0)
    intents = {}
    for placement in deconfliction.placed:
        fp, t0 = placement.footprint, placement.departure_s
        volumes = []
        for k, leg in enumerate(placement.chosen.legs):
            ground = ground_height_m(leg.tail[1]) if callable(ground_height_m) else float(ground_height_m)
            volumes.append(Volume4D(
                volume=Volume3D(
                    outline_polygon=_outline(leg, half_h),
                    altitude_lower=Altitude(value=ground + max(0.0, leg.floor_m - half_v), reference="W84", units="M"),
                    altitude_upper=Altitude(value=ground + leg.ceiling_m + half_v, reference="W84", units="M"),
                ),
                time_start=_time(start, t0 + fp.entry[k][0]),
                time_end=_time(start, t0 + fp.exit[k][1]),
            ))
        details = OperationalIntentDetails(volumes=volumes, off_nominal_volumes=[],
                                           priority=top - placement.request.priority)
        intents[placement.request.id] = {
            "id": placement.request.id, "state": OperationalIntentState.Accepted.value,
            "time_start": volumes[0].time_start, "time_end": volumes[-1].time_end,
            "conflict_possibility": settings.conflict_possibility, "details": details,
        }
    return intents


def write_intents(deconfliction, start: datetime, out_dir: str | os.PathLike[str], **options) -> list[Path]:
    """Write ``DRONE.intent.json`` per placed drone into ``out_dir`` (which must exist), atomically."""
    out = Path(out_dir)
    return [write_atomically(out / f"{drone}.intent.json", json.dumps(intent, indent=2, allow_nan=False) + "\n")
            for drone, intent in operational_intents(deconfliction, start, **options).items()]
