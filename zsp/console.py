"""Exit codes and terminal output, the same for every ``zsp`` command.

Exit codes (:mod:`zsp.exits`): 0 success, 1 some drone (or vehicle) failed while the others were
done, 2 bad input (one line naming the file, field and value), 130 interrupted. Results go to stdout: on a terminal
as wide as it is; in a pipe or a file text wraps at :data:`PIPE_WIDTH` columns and a table is
printed as wide as it needs, so no column is ever cut.
"""

from __future__ import annotations

import re
import sys
from collections.abc import Mapping, Sequence

from rich.console import Console
from rich.measure import Measurement
from rich.progress import BarColumn, MofNCompleteColumn, Progress, SpinnerColumn, TextColumn, TimeElapsedColumn
from rich.table import Table

from zsp.exits import EXIT_BAD_INPUT, EXIT_FAILED, EXIT_INTERRUPTED, EXIT_OK

__all__ = ["plural", "progress", "EXIT_OK", "EXIT_FAILED", "EXIT_BAD_INPUT", "EXIT_INTERRUPTED", "PIPE_WIDTH",
           "stdout", "print_table", "stderr", "exit_code", "print_warnings", "warning_lines", "flight_cells", "flight_text"]

#: Columns of text when the output is not a terminal (rich would use 80).
PIPE_WIDTH = 120
_UNBOUNDED = 100_000


class _Results(Console):
    """A console whose closed pipe is the reader having gone, not a failure (rich exits 1 there)."""

    def on_broken_pipe(self) -> None:
        self.quiet = True
        raise BrokenPipeError("the reader of the output went away")  # zsp.cli ends with exit 0


def stdout() -> Console:
    """The console for results (summaries); tables go through :func:`print_table`."""
    return _Results(soft_wrap=False, width=None if sys.stdout.isatty() else PIPE_WIDTH)


def print_table(table: Table, out: Console | None = None) -> None:
    """Print ``table`` on ``out`` (default :func:`stdout`); off a terminal, at its natural width, uncut."""
    out = out or stdout()
    if not out.is_terminal:
        width = Measurement.get(Console(width=_UNBOUNDED), Console(width=_UNBOUNDED).options, table).maximum
        out = _Results(soft_wrap=False, width=max(width, 1), file=out.file)
    out.print(table)


def stderr() -> Console:
    """The console for progress bars and spinners: on stderr, so stdout stays the result."""
    return Console(stderr=True)


def progress() -> Progress:
    """A progress bar on stderr for long work, shown only on a terminal (silent in a pipe or file)."""
    err = stderr()
    return Progress(SpinnerColumn(), TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                    TimeElapsedColumn(), console=err, transient=True, disable=not err.is_terminal)


def plural(count: int, noun: str) -> str:
    """``1 drone``, ``2 drones``."""
    return f"{count} {noun}{'' if count == 1 else 's'}"


#: Drone ids a summarised warning names before "and N more".
WARNING_IDS_SHOWN = 3
#: What differs between two drones' warnings of one kind: numbers and quoted names.
_PARTICULARS = re.compile(r"'[^']*'(?:, '[^']*')*|-?[0-9]+(?:\.[0-9]+)?")


def warning_lines(command: str, by_drone: Mapping[str, Sequence[str]], *, verbose: bool = False) -> list[str]:
    """The warning lines of ``by_drone`` (drone id → its warnings): one per drone and warning when
    ``verbose``, else one per kind of warning (the text with its numbers and quoted names left out),
    with the first drone's text, how many drones it concerns and their first ids."""
    if verbose:
        return [f"{command}: warning: drone {drone!r}: {text}" for drone, texts in by_drone.items() for text in texts]
    kinds: dict[str, list[tuple[str, str]]] = {}
    for drone, texts in by_drone.items():
        for text in texts:
            kinds.setdefault(_PARTICULARS.sub("…", text), []).append((drone, text))
    lines = []
    for concerned in kinds.values():
        (first, text), others = concerned[0], [drone for drone, _ in concerned[1:]]
        if not others:
            lines.append(f"{command}: warning: drone {first!r}: {text}")
            continue
        named = ", ".join(map(repr, others[:WARNING_IDS_SHOWN - 1]))
        more = len(others) - (WARNING_IDS_SHOWN - 1)
        also = f"{named} and {more} more" if more > 0 else named
        lines.append(f"{command}: warning: {len(concerned)} drones, e.g. {first!r}: {text} "
                     f"(also {also}; --verbose prints each)")
    return lines


def print_warnings(command: str, by_drone: Mapping[str, Sequence[str]], *, verbose: bool = False) -> None:
    """Print :func:`warning_lines` on stderr."""
    for line in warning_lines(command, by_drone, verbose=verbose):
        print(line, file=sys.stderr)


def exit_code(failed: int) -> int:
    """``EXIT_FAILED`` when ``failed`` drones failed, else ``EXIT_OK``."""
    return EXIT_FAILED if failed else EXIT_OK


def flight_cells(flight) -> tuple[str, str, str]:
    """A route's flight (a :class:`planner.flight.model.FlightEstimate`) as table cells: ETA ``m:ss
    (earliest–latest)``, energy in Wh ``most possible (least–most)`` and ``Nec(E ≤ C)``, marked
    ``short`` below the threshold; ``cannot fly`` for None."""
    if flight is None:
        return ("", "[red]cannot fly[/red]", "")
    return flight_text(flight.duration_s.corners, flight.energy_wh.corners, flight.necessity, flight.battery_ok)


def flight_text(duration_corners, energy_corners, necessity: float, ok: bool) -> tuple[str, str, str]:
    """:func:`flight_cells` from the corners of the fuzzy duration and energy."""
    return (_span(duration_corners, _clock), _span(energy_corners, lambda x: f"{x:.1f}"),
            f"{necessity:.2f}" if ok else f"[red]{necessity:.2f} short[/red]")


def _span(corners, text) -> str:
    a1, a2, a3, a4 = corners
    core = text(a2) if a2 == a3 else f"{text(a2)}–{text(a3)}"
    return f"{core} ({text(a1)}–{text(a4)})"


def _clock(seconds: float) -> str:
    whole = round(seconds)
    return f"{whole // 60}:{whole % 60:02d}"
