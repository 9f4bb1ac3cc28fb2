"""``zsp clear``: a vehicle's connection and the mission type to delete."""

from __future__ import annotations


from zsp.parsers._link import add_link_options

#: The mission types ``--type`` names (MissionType's names).
TYPES = ("mission", "fence", "rally", "all")


def register(subparsers) -> None:
    """Add ``zsp clear`` to the ``zsp`` parser."""
    clear = subparsers.add_parser(
        "clear", help="delete a vehicle's mission, fence, rally points or all of them",
        description="Send MISSION_CLEAR_ALL for one plan type and wait for the vehicle's ack.",
        epilog="Example: zsp clear udpout:127.0.0.1:14550 --type all")
    clear.add_argument("url", help="the vehicle's connection")
    clear.add_argument("--type", choices=TYPES, default="mission", help="what to delete (default: mission)")
    add_link_options(clear, with_system=True)
