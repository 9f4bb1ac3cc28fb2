"""The ``zsp`` command line: one entry point; per subcommand, a parser and a command.

This module builds the parser from :mod:`zsp.parsers` (what each subcommand takes: light to import,
so that ``--help`` answers at once), imports the chosen command's module of :mod:`zsp.commands`
(the work, with the planner, the gateway and their compiled kernels) only to run it, and turns
errors into the exit codes of :mod:`zsp.exits`: 0 success, 1 some drone failed, 2 bad input (one
readable line on stderr, the traceback only with ``--debug``).
"""

from __future__ import annotations

import argparse
import importlib
import io
import os
import sys
from collections.abc import Sequence

from gateway.errors import GatewayInputError
from missions.errors import MissionError
from planner.errors import PlannerError
from sitl_stubs.errors import SimInputError
from zsp.errors import AppInputError
from zsp.exits import EXIT_BAD_INPUT, EXIT_INTERRUPTED, EXIT_OK
from zsp.parsers import clear, demand, demo, download, export, fly, params, plan, plot, scenarios, sim, streets, upload

#: The subcommands, in the order of ``zsp --help``.
COMMANDS = (plan, demand, scenarios, streets, plot, export, upload, fly, download, clear, params, sim, demo)
#: The errors that mean "bad input": exit 2 with one line.
BAD_INPUT = (PlannerError, MissionError, GatewayInputError, SimInputError, AppInputError, OSError)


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
    for command in COMMANDS:
        command.register(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``zsp``; returns (and exits with) the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return EXIT_BAD_INPUT
    try:
        code = importlib.import_module(f"zsp.commands.{args.command}").run(args)
    except KeyboardInterrupt as exc:
        print(f"zsp: interrupted: {exc}" if str(exc) else "zsp: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:  # the reader went away (`zsp plan ... | head`): nothing more to say
        _silence_stdout()
        return EXIT_OK
    except BAD_INPUT as exc:
        if args.debug:
            raise
        print(f"zsp {args.command}: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    return EXIT_OK if code is None else int(code)


def _silence_stdout() -> None:
    """Point stdout at the null device, so the interpreter's last flush cannot fail again."""
    try:
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    except (OSError, ValueError, io.UnsupportedOperation):
        pass  # not a real file (a test's capture): nothing will be flushed to a closed pipe


def _one_line(exc: BaseException) -> str:
    text = str(exc) or type(exc).__name__
    if isinstance(exc, OSError) and exc.filename is not None and exc.strerror:
        text = f"{exc.filename}: {exc.strerror}"
    return " ".join(text.split())


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
