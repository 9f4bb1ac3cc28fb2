"""ASTM F3548-21 operational intents of a deconflicted fleet plan, as JSON (``uas-standards`` types).

One intent per placed drone, one ``Volume4D`` per slice of its flight (:mod:`missions.slices`:
each horizontal leg cut into pieces along its track, each with the times the drone may be in it at
the plan's α; circles around the node for a vertical leg's parts in altitude, or a hover), so that the intents of a
deconflicted plan do not intersect by F3548-21's test (outlines overlapping with positive area,
altitude ranges and time ranges overlapping: docs/deconfliction.md, "Operational intents"). Times
are RFC 3339 UTC to the microsecond, starts rounded down and ends up. Every intent says how many
outline vertices it has (``vertices``). A flight over F3548-21's ``OiMaxVertices`` (10,000: about 13 km of
straight street at a 50 m minimum, 5.5-7 km of a real city's, whose bends cut shorter pieces) has its
adjacent volumes joined wherever the joined volume meets no other drone's (:mod:`missions.coarsen`) until
it is within the limit; one that cannot be is refused.

F3548 altitudes are WGS84 ellipsoid heights (``W84``, its only reference), so the network's altitudes
(AMSL, or above each drone's home) become W84 through ``heights``
(:func:`missions.heights.intent_heights`: the ground elevations and the EGM2008 geoid); without it,
or without the elevations a home-referenced plan needs, nothing is written. Each volume's floor takes
the lowest undulation over its outline and its ceiling the highest, rounded outwards to the
centimetre; the slack the slices leave between levels (:data:`missions.slices.VERTICAL_SLACK_M`)
holds that as long as the undulation changes by at most :data:`GEOID_SPREAD_M` over one outline,
which an export checks (it is millimetres over a street).
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Collection
from datetime import datetime, timedelta, timezone
from pathlib import Path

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
from uas_standards.astm.f3548.v21.constants import OiMaxVertices

from missions._files import write_atomically
from missions.coarsen import IntentVolume, coarsened, vertex_count
from missions.errors import IntentRefused, MissionFileError
from missions.heights import IntentHeights
from missions.slices import VERTICAL_SLACK_M, flight_slices, joined, widening_m

__all__ = ["operational_intents", "write_intents", "rfc3339", "rfc3339_outwards",
           "OiMaxVertices", "GEOID_SPREAD_M"]

#: The largest change of the geoid undulation over one volume's outline (m): two overlapping outlines on
#: adjacent levels then stay apart, ``2 x VERTICAL_SLACK_M`` covering both changes, the centimetre
#: rounding of both bounds and as much again for the undulation between an outline's vertices.
GEOID_SPREAD_M = (2 * VERTICAL_SLACK_M - 0.02) / 4


def rfc3339(start: datetime, seconds: float) -> str:
    """``start + seconds`` as an RFC 3339 UTC timestamp with milliseconds."""
    moment = (start + timedelta(seconds=float(seconds))).astimezone(timezone.utc)
    return moment.strftime("%Y-%m-%dT%H:%M:%S.") + f"{moment.microsecond // 1000:03d}Z"


def rfc3339_outwards(start: datetime, seconds: float, *, up: bool) -> str:
    """``start + seconds`` as an RFC 3339 UTC timestamp to the microsecond, rounded down (``up``: up)."""
    micro = (math.ceil if up else math.floor)(float(seconds) * 1e6)
    moment = (start + timedelta(microseconds=micro)).astimezone(timezone.utc)
    return moment.strftime("%Y-%m-%dT%H:%M:%S.%fZ")


def _volume4d(volume: IntentVolume, start: datetime) -> Volume4D:
    outline = volume.slice.outline
    return Volume4D(
        volume=Volume3D(
            outline_polygon=Polygon(vertices=[LatLngPoint(lat=lat, lng=lon) for lat, lon in outline]),
            altitude_lower=Altitude(value=volume.lower, reference="W84", units="M"),
            altitude_upper=Altitude(value=volume.upper, reference="W84", units="M"),
        ),
        time_start=Time(value=rfc3339_outwards(start, volume.slice.begin_s, up=False), format="RFC3339"),
        time_end=Time(value=rfc3339_outwards(start, volume.slice.end_s, up=True), format="RFC3339"),
    )


def operational_intents(deconfliction, start: datetime, *, heights: IntentHeights | None = None,
                        refused: dict[str, str] | None = None, drones: Collection[str] | None = None,
                        max_vertices: int = OiMaxVertices) -> dict[str, dict]:
    """Per placed drone id (of ``drones``, default all), its intent: ``{"id", "state", "time_start", "time_end",
    "details", "vertices", ...}``; the other drones' volumes are still what a join must not meet, so that a
    drone's intent is the same whichever others are made with it.

    ``heights`` (:func:`missions.heights.intent_heights` of the plan's network) makes the altitudes W84.
    An intent of more than ``max_vertices`` (F3548-21's ``OiMaxVertices``; a USS may take fewer) has its
    volumes joined where no other drone's volume meets them (:mod:`missions.coarsen`).
    ``refused``: a dict that takes, per drone whose own intent cannot be made (:class:`IntentRefused`: the
    last two reasons below), why, leaving it out, so that one drone's intent does not stop the others';
    without it that raises.

    Raises
    ------
    MissionFileError : a start time without a zone, no ``heights``, a drone's home or landing node
        without the ground elevation a home-referenced plan needs; :class:`IntentRefused`, a geoid that
        changes by more than :data:`GEOID_SPREAD_M` over one volume, or an intent of more than
        ``max_vertices`` vertices even so.
    """
    if start.tzinfo is None:
        raise MissionFileError(f"intents: the start time {start.isoformat()} needs a time zone (UTC)")
    if heights is None:
        raise MissionFileError("intents: F3548 heights are WGS84 ellipsoid heights (W84): the export needs the "
                               "network's ground elevations and a geoid (missions.heights.intent_heights)")
    settings = deconfliction.settings
    widening = widening_m(settings.separation)
    wanted = {p.request.id for p in deconfliction.placed} if drones is None else set(drones)
    volumes, why = _volumes(deconfliction, heights, widening, wanted, wanted)
    if any(vertex_count(v) > max_vertices for v in volumes.values()):   # a join must keep out of every drone's
        others, _ = _volumes(deconfliction, heights, widening, wanted,
                             {p.request.id for p in deconfliction.placed} - wanted)
        every = {**volumes, **others}
        volumes = coarsened({p.request.id: every[p.request.id] for p in deconfliction.placed if p.request.id in every},
                            _joiner(heights, widening, settings.separation.horizontal_m / 2), max_vertices)
    top = max((p.request.priority for p in deconfliction.placed), default=0)   # ranks among the whole plan
    intents = {}
    for placement in deconfliction.placed:
        drone = placement.request.id
        if drone not in wanted:
            continue
        try:
            if drone in why:
                raise why[drone]
            intents[drone] = _intent(placement, volumes[drone], start, top - placement.request.priority,
                                     settings.conflict_possibility, heights, max_vertices)
        except IntentRefused as exc:
            if refused is None:
                raise
            refused[drone] = str(exc)
    return intents


def _volumes(deconfliction, heights: IntentHeights, widening: float, wanted: set[str], among: set[str]
             ) -> tuple[dict[str, list[IntentVolume]], dict[str, MissionFileError]]:
    """The volumes of the placed drones ``among`` (their slices', in one geoid read), and why a drone has
    none; a drone not ``wanted`` that cannot have volumes has no intent either: none to keep out of."""
    placed = [p for p in deconfliction.placed if p.request.id in among]
    slices = {p.request.id: flight_slices(p, deconfliction) for p in placed}
    ranges = iter(heights.undulation_ranges([s.outline for pieces in slices.values() for s in pieces]))
    volumes, why = {}, {}
    for placement in placed:
        drone, home = placement.request.id, placement.chosen.legs[0].tail[1]   # what a home altitude is above
        undulations = [next(ranges) for _ in slices[drone]]
        try:
            volumes[drone] = []
            for piece, undulation in zip(slices[drone], undulations):
                if _too_steep(undulation):
                    raise IntentRefused(f"intents: drone {drone!r}: the geoid changes by "
                                        f"{undulation[1] - undulation[0]:.3f} m over one volume, more than the "
                                        f"{GEOID_SPREAD_M:g} m its heights allow")
                amsl = heights.amsl(piece.leg, home, piece.altitudes)
                volumes[drone].append(IntentVolume(piece, *heights.w84(amsl, undulation, widening, widening), amsl))
        except MissionFileError as exc:
            del volumes[drone]
            if drone in wanted and not isinstance(exc, IntentRefused):
                raise
            why[drone] = exc
    return volumes, why


def _too_steep(undulation: tuple[float, float]) -> bool:
    """Whether the geoid changes over one outline by more than its heights allow (:data:`GEOID_SPREAD_M`)."""
    return undulation[1] - undulation[0] > GEOID_SPREAD_M


def _joiner(heights: IntentHeights, widening: float, radius: float):
    """What joins two adjacent volumes of a drone (:func:`missions.slices.joined`), with W84 bounds that hold
    both parts' and the joined outline's geoid; None where they cannot be one volume."""
    def join(a: IntentVolume, b: IntentVolume) -> IntentVolume | None:
        both = joined(a.slice, b.slice, radius)
        if both is None:
            return None
        undulation = heights.undulation_ranges([both.outline])[0]
        if _too_steep(undulation):
            return None
        amsl = IntentHeights.spanning(a.amsl, b.amsl)
        lower, upper = heights.w84(amsl, undulation, widening, widening)
        return IntentVolume(both, min(lower, a.lower, b.lower), max(upper, a.upper, b.upper), amsl)
    return join


def _intent(placement, volumes: list[IntentVolume], start: datetime, priority: int, possibility: float,
            heights: IntentHeights, max_vertices: int) -> dict:
    """One placed drone's intent (:func:`operational_intents`) of its volumes."""
    drone = placement.request.id
    details = OperationalIntentDetails(volumes=[_volume4d(v, start) for v in volumes], off_nominal_volumes=[],
                                       priority=priority)
    intent = {
        "id": drone, "state": OperationalIntentState.Accepted.value,
        "time_start": details.volumes[0].time_start, "time_end": details.volumes[-1].time_end,   # takeoff, landing
        "conflict_possibility": possibility, "heights": heights.description, "details": details,
    }
    intent["vertices"] = vertex_count(volumes)
    if intent["vertices"] > max_vertices:
        limit = f"F3548-21's {max_vertices:,}" if max_vertices == OiMaxVertices else f"the {max_vertices:,}"
        raise IntentRefused(f"intents: drone {drone!r}: {intent['vertices']:,} vertices with its volumes joined "
                            f"wherever no other drone's meets them, more than {limit} per operational intent")
    return intent


def write_intents(intents: dict[str, dict], out_dir: str | os.PathLike[str]) -> list[Path]:
    """Write :func:`operational_intents`' intents, ``DRONE.intent.json`` each, into ``out_dir`` (which must
    exist), atomically; every intent is built before the first file is written, so a refusal writes nothing."""
    out = Path(out_dir)
    return [write_atomically(out / f"{drone}.intent.json", json.dumps(intent, indent=2, allow_nan=False) + "\n")
            for drone, intent in intents.items()]
