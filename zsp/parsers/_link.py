"""The link options ``zsp upload``, ``zsp download`` and ``zsp clear`` share (``zsp params`` shares
the vehicle and discovery ones, with its own protocol's timing)."""

from __future__ import annotations

import argparse

from gateway.options import DEFAULT_ITEM_TIMEOUT_S, DEFAULT_REPLY_TIMEOUT_S, DEFAULT_RETRIES, DISCOVERY_TIMEOUT_S
from zsp.argtypes import positive_number, retry_count, system_id

__all__ = ["add_link_options", "add_vehicle_options", "add_discovery_option"]


def add_link_options(parser: argparse.ArgumentParser, *, with_system: bool) -> None:
    """The options of one vehicle link: its system id (``with_system``), signing, the mission
    protocol's timing and retries, discovery."""
    add_vehicle_options(parser, with_system=with_system)
    parser.add_argument("--reply-timeout", type=positive_number, default=DEFAULT_REPLY_TIMEOUT_S, metavar="S",
                        help=f"seconds to wait for a reply (default: {DEFAULT_REPLY_TIMEOUT_S}, the spec's)")
    parser.add_argument("--item-timeout", type=positive_number, default=DEFAULT_ITEM_TIMEOUT_S, metavar="S",
                        help=f"seconds between item re-requests on download (default: {DEFAULT_ITEM_TIMEOUT_S})")
    parser.add_argument("--retries", type=retry_count, default=DEFAULT_RETRIES, metavar="N",
                        help=f"retries per step before giving up (default: {DEFAULT_RETRIES})")
    parser.add_argument("--no-fast-resend", dest="adaptive", action="store_false",
                        help="only resend on the spec timers, not after the measured round-trip timeout")
    add_discovery_option(parser)


def add_vehicle_options(parser: argparse.ArgumentParser, *, with_system: bool) -> None:
    """Which vehicle (``--system``, with ``with_system``) and how its messages are signed."""
    if with_system:
        parser.add_argument("--system", type=system_id, default=None, metavar="N",
                            help="the vehicle's system id (default: the first vehicle heard)")
    parser.add_argument("--signing-key", default=None, metavar="KEY",
                        help="MAVLink 2 signing key: 64 hex digits or a key file (32 bytes or 64 hex digits)")
    parser.add_argument("--allow-unsigned", action="store_true",
                        help="with a signing key, still accept unsigned messages from the vehicle")


def add_discovery_option(parser: argparse.ArgumentParser) -> None:
    """How long to wait for the vehicle's first HEARTBEAT."""
    parser.add_argument("--discovery-timeout", type=positive_number, default=DISCOVERY_TIMEOUT_S, metavar="S",
                        help=f"seconds to wait for a vehicle's HEARTBEAT (default: {DISCOVERY_TIMEOUT_S})")
