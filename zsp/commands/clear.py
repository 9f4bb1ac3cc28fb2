"""``zsp clear URL [--type mission|fence|rally|all]``: delete plans on a vehicle."""

from __future__ import annotations

import argparse

from gateway.errors import TransferFailed
from gateway.fleet import MISSION_TYPE_ORDER
from gateway.link import Link
from gateway.protocol import Clear, Result
from missions.items import MissionType
from zsp import console
from zsp.commands._vehicle import on_vehicle, outcome


def run(args: argparse.Namespace) -> int:
    mission_type = MissionType[args.type.upper()]
    done = on_vehicle(args, lambda link, common: clear(link, mission_type, common))
    if done is None:
        return console.EXIT_FAILED
    info, _ = done
    print(f"zsp clear: system {info.address.system}: {args.type} cleared")
    return console.EXIT_OK


def clear(link: Link, mission_type: MissionType, common: dict) -> None:
    """Delete one plan type, or all: one ``MISSION_CLEAR_ALL`` of ``MAV_MISSION_TYPE_ALL`` where the vehicle
    takes it (PX4), else one per plan type; ArduPilot acks ALL ``MAV_MISSION_UNSUPPORTED``
    (``GCS_MAVLINK::handle_mission_clear_all`` has no protocol for it) but clears each type on its own."""
    try:
        outcome(link, Clear(mission_type, **common))
    except TransferFailed as exc:
        if mission_type is not MissionType.ALL or exc.result is not Result.UNSUPPORTED:
            raise
        for each in MISSION_TYPE_ORDER:
            outcome(link, Clear(each, **common))
