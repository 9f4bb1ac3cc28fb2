"""What ``zsp upload``, ``zsp download`` and ``zsp clear`` share: the timing and signing their link options
say, and one vehicle's session (the options themselves are in :mod:`zsp.parsers._link`)."""

from __future__ import annotations

import argparse
import sys
from typing import Any, Callable

from gateway.errors import GatewayError, GatewayInputError, TransferFailed
from gateway.driver import transfer, vehicles_on, wait_vehicle
from gateway.link import Link, resolve_url
from gateway.protocol import Timing
from gateway.signing import Signing

__all__ = ["timing", "signing", "on_vehicle", "outcome"]


def timing(args: argparse.Namespace) -> Timing:
    return Timing(reply=args.reply_timeout, item=args.item_timeout, retries=args.retries, adaptive=args.adaptive)


def signing(args: argparse.Namespace) -> Signing | None:
    if args.signing_key is None:
        if args.allow_unsigned:
            raise GatewayInputError("--allow-unsigned needs --signing-key")
        return None
    return Signing.from_spec(args.signing_key, allow_unsigned=args.allow_unsigned)


def on_vehicle(args: argparse.Namespace, work: Callable[[Link, dict], Any]):
    """``work(link, common)`` on the vehicle of ``args``, over a link closed afterwards.

    ``common`` holds the machine arguments for that vehicle. Returns ``(info, value)``, or
    ``None`` once a failed link or transfer is printed as one line (exit 1); bad input raises.
    """
    try:
        resolve_url(args.url)
        with Link(args.url, timing=timing(args), signing=signing(args)) as link:
            info = wait_vehicle(link, args.system, timeout=args.discovery_timeout)
            if args.system is None:
                _only_vehicle(link, info, args.url)
            common = dict(vehicle=info.address, own=link.own, timing=link.timing,
                          rtt=link.round_trip(info.address.system))
            return info, work(link, common)
    except GatewayError as exc:
        if isinstance(exc, GatewayInputError):
            raise
        print(f"zsp {args.command}: {exc}", file=sys.stderr)
        return None


def _only_vehicle(link: Link, info, url: str) -> None:
    """Refuse to guess when several vehicles share the link and ``--system`` names none of them."""
    systems = sorted(vehicles_on(link, info))
    if len(systems) > 1:
        raise GatewayInputError(f"{url}: {len(systems)} vehicles answer (systems {', '.join(map(str, systems))}): "
                                f"name one with --system N")


def outcome(link: Link, machine):
    """The outcome of one machine run on ``link``; :class:`TransferFailed` unless it succeeded."""
    outcome = transfer(link, machine)
    if not outcome.result.ok:
        raise TransferFailed(machine.drone, outcome.result, outcome.message)
    return outcome
