"""``zsp clear URL [--type mission|fence|rally|all]``: delete plans on a vehicle."""

from __future__ import annotations

import argparse

from gateway.protocol import Clear
from missions.items import MissionType
from zsp import console
from zsp.commands._vehicle import on_vehicle, outcome


def run(args: argparse.Namespace) -> int:
    mission_type = MissionType[args.type.upper()]
    done = on_vehicle(args, lambda link, common: outcome(link, Clear(mission_type, **common)))
    if done is None:
        return console.EXIT_FAILED
    info, _ = done
    print(f"zsp clear: system {info.address.system}: {args.type} cleared")
    return console.EXIT_OK
