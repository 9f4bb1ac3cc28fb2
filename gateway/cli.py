"""The ``zsp`` command line: one entry point, one subcommand per job.

Each package registers its own subcommands (``register(subparsers)`` in its
``commands`` module); this module only builds the parser, runs the chosen
command and turns errors into exit codes: 0 success, 1 some drone failed,
2 bad input (one readable line on stderr, the traceback only with ``--debug``).
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2

#: Modules with a ``register(subparsers)`` function, in the order of ``zsp --help``.
COMMAND_MODULES = (
    "planner.commands",
    "missions.commands",
    "gateway.commands",
    "sitl_stubs.commands",
    "gateway.demo",
)


def _bad_input_errors() -> tuple[type[BaseException], ...]:
    """The base classes that mean "bad input": exit 2 with one line."""
    from gateway.errors import GatewayInputError
    from missions.errors import MissionError
    from planner.errors import PlannerError
    from sitl_stubs.errors import SimInputError

    return (PlannerError, MissionError, GatewayInputError, SimInputError, OSError)


class _Parser(argparse.ArgumentParser):
    """argparse that exits 2 with one line naming the problem (its default is 2 as well)."""

    def error(self, message: str) -> None:  # noqa: D401 - argparse API
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="zsp",
        description="Plan fuzzy airway routes for a drone fleet and send each drone its mission over MAVLink.",
        epilog="Example: zsp plan simulation-2 --algorithm all",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--debug", action="store_true", help="show the traceback of an error")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name in COMMAND_MODULES:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name != name:
                raise
            continue
        module.register(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``zsp``; returns (and exits with) the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return EXIT_BAD_INPUT
    try:
        code = args.func(args)
    except KeyboardInterrupt:
        print("zsp: interrupted", file=sys.stderr)
        return 130
    except _bad_input_errors() as exc:
        if args.debug:
            raise
        print(f"zsp {args.command}: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    return EXIT_OK if code is None else int(code)


def _one_line(exc: BaseException) -> str:
    text = str(exc) or type(exc).__name__
    if isinstance(exc, OSError) and exc.filename is not None and exc.strerror:
        text = f"{exc.filename}: {exc.strerror}"
    return " ".join(text.split())


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
