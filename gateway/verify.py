"""Verification: does the plan read back from a vehicle hold what was uploaded?

:func:`compare` answers by meaning, for one plan type and the vehicle's flavour:
each field is judged by the rules of :mod:`gateway.readback`, which say how that
firmware stores and returns it (ArduPilot returns frame 6 as 3, a NaN yaw as 0,
item 0 as its own home; PX4 a yaw of -90 as 270; ``docs/verification.md``).
:func:`compare_items` is the exact, byte-for-byte comparison (float32 equality,
NaN equals NaN) that a vehicle storing items verbatim passes (MAVSDK's
``MissionRawServer``, the MAVLink spec). Both return ``None`` when the plans
agree, else the first :class:`Mismatch`, which names the item and field.
``current`` is never compared: on read-back it is the vehicle's active item.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

from gateway.readback import FIELDS, same_meaning
from missions.items import Flavour, MissionItem, MissionType

#: The MissionItem fields compared, in the order they are checked.
COMPARED_FIELDS = FIELDS

_KINDS = {MissionType.MISSION: "mission", MissionType.FENCE: "fence", MissionType.RALLY: "rally"}


@dataclass(frozen=True, slots=True)
class Mismatch:
    """The first difference between a plan sent and the plan read back.

    ``seq`` and ``field`` name the item and field (``seq`` None and ``field``
    ``"count"`` when the read-back has another number of items); ``sent`` and
    ``received`` are the two values.
    """

    mission_type: int
    seq: int | None
    field: str
    sent: Any
    received: Any

    @property
    def kind(self) -> str:
        return _KINDS.get(self.mission_type, f"type {self.mission_type}")

    def __str__(self) -> str:
        if self.seq is None:
            return f"the {self.kind} read back has {self.received} items, {self.sent} were sent"
        return f"{self.kind} item {self.seq} field {self.field}: sent {self.sent!r}, read back {self.received!r}"


def compare(sent: Sequence[MissionItem], received: Sequence[MissionItem], *,
            flavour: Flavour) -> Mismatch | None:
    """The first way ``received`` (read back from a ``flavour`` vehicle) differs in meaning from ``sent``.

    Both are the items of one plan type as they travel (ArduPilot: mission item 0 is home).
    """
    mission_type = _type_of(sent, received)
    if len(sent) != len(received):
        return Mismatch(mission_type, None, "count", len(sent), len(received))
    for a, b in zip(sent, received):
        if a == b:                     # read back as sent (the usual item): every field the same
            continue
        for name in COMPARED_FIELDS:
            if not same_meaning(flavour, mission_type, name, a, b):
                return Mismatch(mission_type, a.seq, name, getattr(a, name), getattr(b, name))
    return None


def compare_items(sent: Sequence[MissionItem], received: Sequence[MissionItem]) -> Mismatch | None:
    """Byte-for-byte: every field equal as float32 (NaN equals NaN), or the first that is not."""
    return compare(sent, received, flavour=Flavour.GENERIC)


def _type_of(sent: Sequence[MissionItem], received: Sequence[MissionItem]) -> int:
    first = next(iter(sent or received), None)
    return first.mission_type if first is not None else MissionType.MISSION
