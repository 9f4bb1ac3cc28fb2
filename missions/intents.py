"""ASTM F3548-21 operational intents of a deconflicted fleet plan, as JSON (``uas-standards`` types).

One intent per placed drone, one ``Volume4D`` per leg of its route: the outline polygon is the leg's
ground track buffered by half the horizontal minimum (a circle of that radius for a vertical leg), so
two drones in volumes that do not intersect are at least the horizontal minimum apart; the altitude
bounds are the leg's floor and ceiling widened by half the vertical minimum (the floor not below the
ground); the times are the α-cut reservation of the leg, earliest entry to latest exit, RFC 3339 UTC.
A planned hover after a leg is one more ``Volume4D`` after the leg's: a circle of that radius around
the node it hovers at, the leg's altitude bounds, from the leg's earliest exit (the hover starts when
the drone arrives) to the next leg's latest entry (it ends the hover later).

F3548 altitudes are WGS84 ellipsoid heights (``W84``, its only reference), so the network's altitudes
(AMSL, or above each drone's home) become W84 through ``heights``
(:func:`missions.heights.intent_heights`: the ground elevations and the EGM2008 geoid); without it,
or without the elevations a home-referenced plan needs, nothing is written.
"""

from __future__ import annotations

import json
import os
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
from missions.errors import MissionFileError
from missions.heights import IntentHeights
from planner.airspace.geo import LocalProjection

__all__ = ["operational_intents", "write_intents", "rfc3339"]


def rfc3339(start: datetime, seconds: float) -> str:
    """``start + seconds`` as an RFC 3339 UTC timestamp with milliseconds."""
    moment = (start + timedelta(seconds=float(seconds))).astimezone(timezone.utc)
    return moment.strftime("%Y-%m-%dT%H:%M:%S.") + f"{moment.microsecond // 1000:03d}Z"


def _time(start: datetime, seconds: float) -> Time:
    return Time(value=rfc3339(start, seconds), format="RFC3339")


def _outline(leg, radius_m: float) -> list[tuple[float, float]]:
    """The ``(lat, lon)`` vertices of the leg's track buffered by ``radius_m``."""
    if leg.horizontal_m == 0:
        return _disc(leg.track[0], radius_m)
    projection = LocalProjection(*leg.track[0])
    return _vertices(projection, LineString(projection.to_xy(leg.track)).buffer(radius_m, 4))


def _disc(position: tuple[float, float], radius_m: float) -> list[tuple[float, float]]:
    """The ``(lat, lon)`` vertices of a circle of ``radius_m`` around ``position``."""
    projection = LocalProjection(*position)
    return _vertices(projection, Point(projection.to_xy([position])[0]).buffer(radius_m, 8))


def _vertices(projection: LocalProjection, shape) -> list[tuple[float, float]]:
    return [(float(lat), float(lon)) for lat, lon in projection.to_latlon(shape.exterior.coords[:-1])]


def _volume(outline, lower: float, upper: float, start: datetime, begin_s: float, end_s: float) -> Volume4D:
    return Volume4D(
        volume=Volume3D(
            outline_polygon=Polygon(vertices=[LatLngPoint(lat=lat, lng=lon) for lat, lon in outline]),
            altitude_lower=Altitude(value=lower, reference="W84", units="M"),
            altitude_upper=Altitude(value=upper, reference="W84", units="M"),
        ),
        time_start=_time(start, begin_s),
        time_end=_time(start, end_s),
    )


def operational_intents(deconfliction, start: datetime, *, heights: IntentHeights | None = None) -> dict[str, dict]:
    """Per placed drone id, its intent: ``{"id", "state", "time_start", "time_end", "details", ...}``.

    ``heights`` (:func:`missions.heights.intent_heights` of the plan's network) makes the altitudes W84.

    Raises
    ------
    MissionFileError : a start time without a zone, no ``heights``, or a drone's home or landing node
        without the ground elevation a home-referenced plan needs.
    """
    if start.tzinfo is None:
        raise MissionFileError(f"intents: the start time {start.isoformat()} needs a time zone (UTC)")
    if heights is None:
        raise MissionFileError("intents: F3548 heights are WGS84 ellipsoid heights (W84): the export needs the "
                               "network's ground elevations and a geoid (missions.heights.intent_heights)")
    settings = deconfliction.settings
    half_h = settings.separation.horizontal_m / 2
    half_v = settings.separation.vertical_m / 2
    ranks = [p.request.priority for p in deconfliction.placed]
    top = max(ranks, default=0)
    outlines = {p.request.id: [outline for leg, hover in zip(p.chosen.legs, _hovers(p))
                               for outline in (_outline(leg, half_h), *([_disc(leg.track[-1], half_h)] if hover else []))]
                for p in deconfliction.placed}
    ranges = iter(heights.undulation_ranges([o for drone in outlines.values() for o in drone]))
    intents = {}
    for placement in deconfliction.placed:
        fp, t0 = placement.footprint, placement.departure_s
        legs = placement.chosen.legs
        home = legs[0].tail[1]                       # the takeoff node: what a home-referenced altitude is above
        shapes = iter(outlines[placement.request.id])
        volumes = []
        for k, (leg, hover) in enumerate(zip(legs, _hovers(placement))):
            lower, upper = heights.bounds(leg, home, next(ranges), half_v, half_v)
            volumes.append(_volume(next(shapes), lower, upper, start, t0 + fp.entry[k][0], t0 + fp.exit[k][1]))
            if hover:
                lower, upper = heights.bounds(leg, home, next(ranges), half_v, half_v)
                volumes.append(_volume(next(shapes), lower, upper, start, t0 + fp.exit[k][0], t0 + fp.entry[k + 1][1]))
        details = OperationalIntentDetails(volumes=volumes, off_nominal_volumes=[],
                                           priority=top - placement.request.priority)
        intents[placement.request.id] = {
            "id": placement.request.id, "state": OperationalIntentState.Accepted.value,
            "time_start": volumes[0].time_start, "time_end": volumes[-1].time_end,
            "conflict_possibility": settings.conflict_possibility, "heights": heights.description,
            "details": details,
        }
    return intents


def _hovers(placement) -> tuple[float, ...]:
    return placement.hovers or (0.0,) * len(placement.chosen.legs)


def write_intents(deconfliction, start: datetime, out_dir: str | os.PathLike[str], *,
                  heights: IntentHeights | None = None) -> list[Path]:
    """Write ``DRONE.intent.json`` per placed drone into ``out_dir`` (which must exist), atomically; every
    intent is built before the first file is written, so a refusal writes nothing."""
    out = Path(out_dir)
    return [write_atomically(out / f"{drone}.intent.json", json.dumps(intent, indent=2, allow_nan=False) + "\n")
            for drone, intent in operational_intents(deconfliction, start, heights=heights).items()]
