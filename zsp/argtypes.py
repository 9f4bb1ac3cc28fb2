"""Argument types shared by every ``zsp`` subcommand.

Each is an argparse ``type=`` that converts the text and checks its range, and on failure raises
``argparse.ArgumentTypeError`` naming what was expected and the value given, which argparse turns
into one line and exit code 2 (``zsp demo: error: argument --loss: expected ..., got '1.5'``).
"""

from __future__ import annotations

import argparse
import math
import re
from collections.abc import Callable
from typing import TYPE_CHECKING, TypeVar

from sitl_stubs.options import SPEEDUPS

if TYPE_CHECKING:
    from planner.fields import Bound

T = TypeVar("T")

__all__ = ["add_drone_option", "bounded", "value_type", "positive_int", "non_negative_int", "positive_number",
           "non_negative_number", "probability", "port", "system_id", "retry_count", "dask_address", "ROUTE_SPEC", "route_spec", "param_name",
           "param_setting"]


def value_type(convert: Callable[[str], T], expected: str,
               accept: Callable[[T], bool] = lambda value: True) -> Callable[[str], T]:
    """An argparse type: ``convert(text)``, refused unless ``accept(value)``; ``expected`` names the range."""

    def parse(text: str) -> T:
        try:
            value = convert(text)
        except ValueError:
            value = None
        if value is None or not accept(value):
            raise argparse.ArgumentTypeError(f"expected {expected}, got {text!r}")
        return value

    parse.__name__ = expected
    return parse


positive_int = value_type(int, "a positive integer", lambda v: v >= 1)
non_negative_int = value_type(int, "a non-negative integer", lambda v: v >= 0)
positive_number = value_type(float, "a positive finite number", lambda v: 0 < v < math.inf)
non_negative_number = value_type(float, "a non-negative finite number", lambda v: 0 <= v < math.inf)
probability = value_type(float, "a probability in 0..1", lambda v: 0 <= v <= 1)
port = value_type(int, "a port in 0..65535", lambda v: 0 <= v <= 65535)
system_id = value_type(int, "a system id in 1..255", lambda v: 1 <= v <= 255)
retry_count = value_type(int, "a retry count in 0..100", lambda v: 0 <= v <= 100)
#: A simulated vehicle's speed-up (``zsp sim --speedup``, ``zsp demo --speedup``).
speedup = value_type(float, f"a speed-up from {SPEEDUPS[0]:g} to {SPEEDUPS[1]:g}", lambda v: SPEEDUPS[0] <= v <= SPEEDUPS[1])

def bounded(bound: Callable[[], Bound]) -> Callable[[str], float]:
    """An argparse type for a number within the :class:`planner.fields.Bound` that ``bound()`` returns
    (its unit in the message), asked for once a value is parsed: the bound's module stays unloaded
    for ``--help``."""

    def parse(text: str) -> float:
        limits = bound()
        return value_type(float, f"a number within {limits}", limits.admits)(text)

    return parse


def add_drone_option(parser: argparse.ArgumentParser) -> None:
    """``--drone ID`` (repeatable): only these drones of the scenario."""
    parser.add_argument("--drone", action="append", default=None, metavar="ID",
                        help="only this drone (repeat for more; default: every drone)")


#: The route names :meth:`planner.planning.DronePlan.route` picks: ``dijkstra``, ``crisp``, ``pareto``, ``pareto:K``.
ROUTE_SPEC = re.compile(r"dijkstra|crisp|pareto(:[1-9][0-9]*)?")
route_spec = value_type(str, "dijkstra, crisp, pareto or pareto:K with K >= 1",
                        lambda v: ROUTE_SPEC.fullmatch(v) is not None)


#: A Dask scheduler's address: ``[SCHEME://]HOST:PORT`` (distributed's tcp, tls, ucx, ws, wss).
DASK_ADDRESS = re.compile(r"(?:(?:tcp|tls|ucx|wss?)://)?(?:\[[0-9A-Fa-f:.]+\]|[^\s:/\[\]]+):([0-9]{1,5})")
dask_address = value_type(str, "a Dask scheduler address [SCHEME://]HOST:PORT, e.g. tcp://10.0.0.5:8786",
                          lambda v: (m := DASK_ADDRESS.fullmatch(v)) is not None and 1 <= int(m[1]) <= 65535)

_INTEGER = re.compile(r"[+-]?[0-9]+")


def param_name(text: str) -> str:
    """A MAVLink parameter name: 1 to 16 printable ASCII characters."""
    from gateway.errors import GatewayInputError
    from gateway.params import check_name  # the protocol's own check, loaded once a name is parsed

    try:
        return check_name(text)
    except GatewayInputError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def param_setting(text: str) -> tuple[str, int | float]:
    """``NAME=VALUE``: the value an integer when written as one, else a finite number (the
    vehicle's parameter type decides what it may hold; that is checked once it is read)."""
    name, sep, value = text.partition("=")
    if not sep:
        raise argparse.ArgumentTypeError(f"expected NAME=VALUE, got {text!r}")
    name, value = param_name(name.strip()), value.strip()
    if _INTEGER.fullmatch(value):
        return name, int(value)
    try:
        number = float(value)
    except ValueError:
        number = math.nan
    if not math.isfinite(number):
        raise argparse.ArgumentTypeError(f"{name}={value}: {value!r} is not a finite number")
    return name, number
