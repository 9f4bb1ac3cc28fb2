"""``zsp download``: a vehicle's connection and the file its mission goes to."""

from __future__ import annotations

from pathlib import Path

from zsp.parsers._link import add_link_options


def register(subparsers) -> None:
    """Add ``zsp download`` to the ``zsp`` parser."""
    download = subparsers.add_parser(
        "download", help="read a vehicle's mission into a .plan or .waypoints file",
        description="Download the mission (and for .plan files the fence and rally points) of one vehicle.",
        epilog="Example: zsp download udpin:0.0.0.0:14550 --out drone7.plan")
    download.add_argument("url", help="the vehicle's connection")
    download.add_argument("--out", type=Path, required=True, metavar="FILE.plan|FILE.waypoints",
                          help="the file to write (atomically); its suffix picks the format")
    add_link_options(download, with_system=True)
