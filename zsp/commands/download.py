"""``zsp download URL --out FILE.plan|FILE.waypoints``: read a vehicle's mission (and, for ``.plan``, its
fence and rally points) into a file, atomically."""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
from pathlib import Path

import numpy as np

from gateway.errors import GatewayInputError
from gateway.fleet import MISSION_TYPE_ORDER
from gateway.protocol import Download
from missions.items import GLOBAL_FRAMES, Flavour, Home, Mission, MissionItem, MissionType
from zsp import console
from zsp.console import plural
from zsp.commands._vehicle import on_vehicle, outcome

OUT_SUFFIXES = (".plan", ".waypoints")
#: The fields of MISSION_ITEM_INT that travel as float32.
_FLOAT_FIELDS = ("param1", "param2", "param3", "param4", "z")


def run(args: argparse.Namespace) -> int:
    suffix = args.out.suffix.lower()
    if suffix not in OUT_SUFFIXES:
        raise GatewayInputError(f"{args.out}: the file must end in .plan or .waypoints, not {suffix or 'nothing'!r}")
    _check_writable_dir(args.out)
    types = MISSION_TYPE_ORDER if suffix == ".plan" else (MissionType.MISSION,)
    done = on_vehicle(args, lambda link, common: {t: outcome(link, Download(t, **common)).items
                                                    for t in types})
    if done is None:
        return console.EXIT_FAILED
    info, plans = done
    mission = mission_from_vehicle(plans, info.flavour, name=args.out.stem)
    if suffix == ".plan":
        from missions.qgc_plan import write_qgc_plan as write
    else:
        from missions.wpl import write_wpl as write
    path = write(mission, args.out)
    print(f"zsp download: system {info.address.system} ({info.flavour.value}): {_counts(plans, info.flavour)} "
          f"-> {path}")
    return console.EXIT_OK


def _check_writable_dir(out: Path) -> None:
    """Refuse an ``--out`` that is a directory, or whose directory is missing or read-only, before connecting."""
    folder = out.parent
    if out.is_dir():
        raise GatewayInputError(f"{out}: is a directory, not a file")
    if not folder.is_dir():
        raise GatewayInputError(f"{out}: directory {str(folder)!r} does not exist")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise GatewayInputError(f"{out}: directory {str(folder)!r} is not writable")


def _counts(plans: dict, flavour: Flavour) -> str:
    """``12 mission items and home, 4 fence items``: what was read, an ArduPilot's home (item 0) apart."""
    counts = []
    for mission_type, items in plans.items():
        home = mission_type is MissionType.MISSION and flavour.home_is_item0 and bool(items)
        counts.append(plural(len(items) - home, f"{mission_type.name.lower()} item") + (" and home" if home else ""))
    return ", ".join(counts)


def _shortest(item: MissionItem) -> MissionItem:
    """``item`` with each float32 field as the shortest decimal of the same float32 (59.45, not
    59.45000076293945): what was sent, as the file should say it."""
    return dataclasses.replace(item, **{name: float(np.format_float_positional(np.float32(value), unique=True, trim="-"))
                                        for name in _FLOAT_FIELDS if math.isfinite(value := getattr(item, name))})


def mission_from_vehicle(plans: dict, flavour: Flavour, *, name: str = "") -> Mission:
    """A :class:`Mission` from downloaded plans; home is ArduPilot's item 0, else the first position.
    Float fields read back as float32 are written as their shortest decimals."""
    plans = {mission_type: [_shortest(item) for item in items] for mission_type, items in plans.items()}
    items = plans.get(MissionType.MISSION, ())
    real = items[1:] if flavour.home_is_item0 and items else items
    home = Home(0.0, 0.0, 0.0)
    if flavour.home_is_item0 and items:
        home = Home(items[0].lat, items[0].lon, items[0].z)
    else:
        first = next((i for i in real if i.frame in GLOBAL_FRAMES and (i.x or i.y)), None)
        if first is not None:
            home = Home(first.lat, first.lon, 0.0)
    return Mission.assemble(real, home=home, flavour=flavour, name=name,
                            fence=tuple(plans.get(MissionType.FENCE, ())),
                            rally=tuple(plans.get(MissionType.RALLY, ())))
