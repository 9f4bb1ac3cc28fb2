"""An independent counter of intersecting ASTM F3548-21 operational intents: plain volume geometry.

It shares no code with the planner or the export: it reads the volumes as JSON (the intents, as a USS
or the DSS would receive them, or the volume features of the 4-D GeoJSON) and calls two volumes of
two different drones intersecting when, as F3548-21 defines intersecting operational intents, all
three overlap:

* their outline polygons, with positive area (``shapely``: the interiors meet; touching edges do not);
* their altitude ranges, with positive length;
* their time ranges, with positive length.

Candidate pairs come from a ``shapely`` STRtree over every outline; each is then checked exactly.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from datetime import datetime

from shapely import STRtree
from shapely.geometry import Polygon


@dataclass(frozen=True)
class Box:
    """One volume: whose it is, its index among the drone's, its outline (lon, lat), altitude and time ranges."""

    owner: str
    index: int
    outline: Polygon
    low: float
    high: float
    start: datetime
    end: datetime


def _moment(text: str) -> datetime:
    return datetime.fromisoformat(str(text).replace("Z", "+00:00"))


def intent_boxes(intents: Mapping[str, Mapping]) -> list[Box]:
    """Every ``Volume4D`` of every intent (``{id: intent as JSON}``)."""
    out = []
    for owner, intent in intents.items():
        for k, volume in enumerate(intent["details"]["volumes"]):
            shape = volume["volume"]
            outline = Polygon([(v["lng"], v["lat"]) for v in shape["outline_polygon"]["vertices"]])
            out.append(Box(owner, k, outline, float(shape["altitude_lower"]["value"]),
                           float(shape["altitude_upper"]["value"]), _moment(volume["time_start"]["value"]),
                           _moment(volume["time_end"]["value"])))
    return out


def geojson_boxes(document: Mapping) -> list[Box]:
    """Every volume feature (``kind`` ``"volume"``) of a 4-D GeoJSON FeatureCollection."""
    out, counts = [], {}
    for feature in document["features"]:
        p = feature["properties"]
        if p.get("kind") != "volume":
            continue
        index = counts[p["drone"]] = counts.get(p["drone"], -1) + 1
        out.append(Box(p["drone"], index, Polygon(feature["geometry"]["coordinates"][0]), float(p["altitude_lower_m"]),
                       float(p["altitude_upper_m"]), _moment(p["time_start"]), _moment(p["time_end"])))
    return out


def intersecting(a: Box, b: Box) -> bool:
    """Whether two volumes overlap in space (positive area and height) and in time (positive length)."""
    return (a.low < b.high and b.low < a.high and a.start < b.end and b.start < a.end
            and a.outline.relate_pattern(b.outline, "T********"))


def intersecting_pairs(boxes: list[Box]) -> set[tuple[tuple[str, int], tuple[str, int]]]:
    """The intersecting pairs of volumes of different drones, as ``((owner, index), (owner, index))``."""
    found: set[tuple[tuple[str, int], tuple[str, int]]] = set()
    if not boxes:
        return found
    tree = STRtree([box.outline for box in boxes])
    for i, j in zip(*tree.query([box.outline for box in boxes], predicate="intersects")):
        a, b = boxes[i], boxes[j]
        if i < j and a.owner != b.owner and intersecting(a, b):
            found.add(((a.owner, a.index), (b.owner, b.index)))
    return found


def intersecting_flights(pairs: Iterable[tuple[tuple[str, int], tuple[str, int]]]) -> set[frozenset[str]]:
    """The pairs of drones with at least one intersecting pair of volumes."""
    return {frozenset((a[0], b[0])) for a, b in pairs}


def vertex_counts(intents: Mapping[str, Mapping]) -> dict[str, int]:
    """Per intent, the vertices of all its volumes' outlines (F3548-21 allows 10,000 per intent)."""
    return {owner: sum(len(v["volume"]["outline_polygon"]["vertices"]) for v in intent["details"]["volumes"])
            for owner, intent in intents.items()}


def as_json(intents: Iterable) -> dict[str, dict]:
    """``operational_intents``' values (uas-standards objects) as plain JSON, keyed by id."""
    return {intent["id"]: json.loads(json.dumps(intent)) for intent in intents}
