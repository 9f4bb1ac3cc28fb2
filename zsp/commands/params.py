"""``zsp params URL [NAME ...] [--set NAME=VALUE ...]``: read and set a vehicle's parameters.

Without a NAME or ``--set`` it reads the whole list (``PARAM_REQUEST_LIST``; indices still
missing once the stream stalls are asked for again); each NAME reads that parameter; each
``--set NAME=VALUE`` reads the parameter (its type), sets it and reads it back. The values go
to stdout as a table. Exit 0 when all of it succeeded, 1 when the vehicle or the link failed
any of it (one line each on stderr), 2 on bad input (one line naming the value).

Once the vehicle's flavour is known, and before any parameter message, every ``--set`` value is
checked against the range or values the firmware documents (:mod:`gateway.param_ranges`): a
value outside them is refused (exit 2, nothing sent) unless ``--force`` sends it with a warning;
a parameter the documentation gives no range is sent with a warning.
"""

from __future__ import annotations

import argparse
import sys

from rich.table import Table

from gateway import param_ranges
from gateway.driver import transfer, wait_vehicle
from gateway.errors import GatewayError, GatewayInputError
from gateway.link import Link, resolve_url
from gateway.params import Encoding, Parameter, ParamTiming, ReadAll, ReadParam, SetParam
from missions.items import Flavour
from zsp import console
from zsp.commands._vehicle import signing


def run(args: argparse.Namespace) -> int:
    names = [name for name, _ in args.settings]
    twice = next((name for i, name in enumerate(names) if name in names[:i]), None)
    if twice is not None:
        raise GatewayInputError(f"--set {twice}: the parameter is set twice")
    timing = ParamTiming(reply=args.reply_timeout, stall=args.stall_timeout, retries=args.retries)
    rows: list[tuple[Parameter, Parameter | None]] = []
    failures: list[str] = []
    try:
        resolve_url(args.url)
        with Link(args.url, signing=signing(args)) as link:
            info = wait_vehicle(link, args.system, timeout=args.discovery_timeout)
            _check_settings(args.settings, info.flavour, force=args.force)
            common = dict(vehicle=info.address, own=link.own, encoding=Encoding.for_flavour(info.flavour),
                          timing=timing)
            machines = [SetParam(name, value, **common) for name, value in args.settings]
            if args.names or not machines:
                machines += [ReadParam(name, **common) for name in args.names] or [ReadAll(**common)]
            for machine in machines:
                outcome = transfer(link, machine)
                rows += [(p, getattr(machine, "previous", None)) for p in outcome.parameters]
                if not outcome.result.ok:
                    failures.append(outcome.message)
    except GatewayError as exc:
        if isinstance(exc, GatewayInputError):
            raise
        print(f"zsp params: {exc}", file=sys.stderr)
        return console.EXIT_FAILED
    console.print_table(_table(rows, f"system {info.address.system} ({info.flavour.value}): parameters"))
    for failure in failures:
        print(f"zsp params: {failure}", file=sys.stderr)
    return console.exit_code(len(failures))


def _check_settings(settings: list[tuple[str, int | float]], flavour: Flavour, *, force: bool) -> None:
    """Refuse (:class:`GatewayInputError`, one line naming every refused value) the values outside
    what the firmware documents, unless ``force``; else warn on stderr, one line each, of the
    parameters nothing is documented to check against and of the values ``force`` sends."""
    refused, warnings = [], []
    for name, value in settings:
        problem = param_ranges.check(flavour, name, value)
        if problem is None:
            why = param_ranges.unchecked(flavour, name)
            if why is not None:
                warnings.append(f"--set {name}: {why}")
        elif force:
            warnings.append(f"--set {problem}; sent anyway (--force)")
        else:
            refused.append(f"--set {problem}")
    if refused:
        raise GatewayInputError("; ".join(refused) + "; nothing was sent (--force sends it anyway)")
    for warning in warnings:
        print(f"zsp params: warning: {warning}", file=sys.stderr)


def _table(rows: list[tuple[Parameter, Parameter | None]], title: str) -> Table:
    table = Table(title=title, title_justify="left")
    for name, justify in (("index", "right"), ("name", "left"), ("value", "right"), ("type", "left"),
                          ("was", "right")):
        table.add_column(name, justify=justify)
    for parameter, previous in rows:
        table.add_row("-" if parameter.index is None else str(parameter.index), parameter.name,
                      _shown(parameter.value), parameter.type.name,
                      "" if previous is None else _shown(previous.value))
    return table


def _shown(value: int | float) -> str:
    return str(value) if isinstance(value, int) else f"{value:.7g}"
