"""Pictures of a deconflicted plan: a time–space diagram per busy street and the delay distribution.

A time–space diagram puts time across and distance along one street (one level, both directions)
up; each drone's α-cut reservation is a band from its entry interval at one end to its exit interval
at the other (directions slope opposite ways), its modal trajectory a line inside. Bands of drones
in the same direction may lean on each other only with the headway between them; opposite bands never
cross: what the planner guarantees, seen.

A busy street carries dozens of flights, so the diagram names them in two ways: a table beside it
(every reservation, in the order the flights enter the street, with its direction and modal entry
and exit times) and, on the diagram, the flight's id written along its modal line wherever it fits:
a label is placed at the first of several points along its line where it overlaps no other label and
stays inside the axes, and is left out where none does (the table still lists it, and the title
says how many are labelled). The figure's layout is fixed before the labels are placed, so what was
checked is what is saved. Artists carry a ``gid`` (``band:<flight>``, ``modal:<flight>``,
``label:<flight>``, ``flights-table``, ``title``) for the tests.
"""

from __future__ import annotations

import math
import textwrap
from collections import defaultdict
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib import patheffects
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Patch, Polygon

from planner.deconflict.airspace import is_vertical

__all__ = ["StreetUse", "render_deconfliction", "street_uses", "time_space_figure", "delays_figure"]

#: Pixels per inch of the pictures (the layout the labels are placed in is the one saved).
DPI = 110
#: Rows of the flights table per column; more flights add columns, then make the figure taller.
TABLE_ROWS = 30
#: At most this many columns in the flights table.
TABLE_COLUMNS = 4
#: Where along its modal line (from its entry) a label may sit, tried in this order.
LABEL_POSITIONS = (0.5, 0.35, 0.65, 0.2, 0.8, 0.1, 0.9)
#: Flight ids longer than this are cut (with an ellipsis) in the table and on the diagram.
MAX_ID_CHARS = 24
LABEL_FONT_PT = 6.5
TABLE_FONT_PT = 6.5


@dataclass(frozen=True)
class StreetUse:
    """One flight's reservation of one street: its direction (0 from the street's first node), the
    street's length, the α-cut entry and exit intervals and the modal entry and exit times (s)."""

    flight: str
    direction: int
    length_m: float
    entry: tuple[float, float]
    exit: tuple[float, float]
    modal_in: float
    modal_out: float


def street_uses(result, airspace) -> dict[int, list[StreetUse]]:
    """Every street piece's reservations by the placed flights of ``result``."""
    uses = defaultdict(list)
    for p in result.placed:
        times = p.times()
        for k, leg in enumerate(p.chosen.legs):
            if is_vertical(leg):
                continue
            piece, direction = airspace.street(leg)
            entry = p.departure_s + p.footprint.entry[k]
            exit_ = p.departure_s + p.footprint.exit[k]
            uses[piece].append(StreetUse(str(p.request.id), int(direction), float(leg.horizontal_m),
                                         (float(entry[0]), float(entry[1])), (float(exit_[0]), float(exit_[1])),
                                         float(times[k][0].modal), float(times[k][1].modal)))
    return uses


def _short(text: str) -> str:
    return text if len(text) <= MAX_ID_CHARS else text[:MAX_ID_CHARS - 1] + "…"


def _table_shape(count: int) -> tuple[int, int]:
    """``(columns, rows)`` of the flights table for ``count`` reservations."""
    columns = min(max(math.ceil(count / TABLE_ROWS), 1), TABLE_COLUMNS)
    return columns, max(math.ceil(count / columns), 1)


def time_space_figure(uses: Sequence[StreetUse], *, start: str, end: str, level: int) -> Figure:
    """The time–space diagram of one street from ``start`` to ``end`` on ``level``, laid out and labelled.

    The figure grows with the table of flights (wider with each column, taller past
    :data:`TABLE_ROWS` rows a column) so that nothing is ever cut off.
    """
    ordered = sorted(uses, key=lambda use: (use.modal_in, use.flight))
    columns, rows = _table_shape(len(ordered))
    width = 8.0 + 1.75 * columns
    height = max(4.8, 1.4 + rows * 0.122)
    figure = Figure(figsize=(width, height), dpi=DPI, layout="constrained")
    FigureCanvasAgg(figure)
    axes = figure.add_subplot()
    length = max((use.length_m for use in ordered), default=1.0) or 1.0
    colours: dict[str, str] = {}
    handles, lines = [], []
    for use in ordered:
        bottom, top = (0.0, length) if use.direction == 0 else (length, 0.0)
        colour = colours.setdefault(use.flight, f"C{len(colours) % 10}")
        axes.add_patch(Polygon([(use.entry[0], bottom), (use.exit[0], top), (use.exit[1], top), (use.entry[1], bottom)],
                               closed=True, alpha=0.35, facecolor=colour, linewidth=0, gid=f"band:{use.flight}"))
        (line,) = axes.plot([use.modal_in, use.modal_out], [bottom, top], color=colour, linewidth=1,
                            gid=f"modal:{use.flight}")
        lines.append((use, line))
        arrow = "↑" if use.direction == 0 else "↓"
        handles.append(Patch(facecolor=colour, alpha=0.6, linewidth=0,
                             label=f"{_short(use.flight)} {arrow} {use.modal_in:,.0f}–{use.modal_out:,.0f} s"))
    if ordered:
        first = min(min(use.entry[0], use.exit[0]) for use in ordered)
        last = max(max(use.entry[1], use.exit[1]) for use in ordered)
        pad = max((last - first) * 0.02, 1.0)
        axes.set_xlim(first - pad, last + pad)
    axes.set_ylim(-0.03 * length, 1.03 * length)
    axes.set_xlabel("time (s from the start)")
    axes.set_ylabel(textwrap.fill(f"distance from {start} (m)", 40))
    axes.grid(alpha=0.2)
    key = f"flights by entry time\n(modal entry–exit;\n↑ {_short(start)} → {_short(end)}, ↓ back)"
    table = figure.legend(handles=handles, loc="outside right upper", ncols=columns, fontsize=TABLE_FONT_PT,
                          frameon=False, handlelength=1.2, handletextpad=0.4, columnspacing=1.0,
                          labelspacing=0.25, title_fontproperties={"size": TABLE_FONT_PT + 0.5},
                          title=key)
    table.set_gid("flights-table")
    heading = textwrap.fill(f"street {start} – {end}, level {level}: {len(ordered)} "
                            f"reservation{'' if len(ordered) == 1 else 's'} (α-cut bands, modal lines)", 100)
    # Laid out with every flight counted as labelled: the true count is as wide or narrower.
    note = "flight ids on the diagram where they fit: {} of " + f"{len(ordered)}, the table lists all"
    title = figure.suptitle(f"{heading}\n{note.format(len(ordered))}", x=0.01, ha="left", fontsize=10, gid="title")
    # Lay the figure out once and keep it so: the labels are placed in the layout that is saved.
    figure.draw_without_rendering()
    figure.set_layout_engine("none")
    labelled = _place_labels(figure, axes, lines)
    title.set_text(f"{heading}\n{note.format(labelled)}")
    return figure


def _inside(box, frame) -> bool:
    return frame.x0 <= box.x0 and box.x1 <= frame.x1 and frame.y0 <= box.y0 and box.y1 <= frame.y1


def _place_labels(figure: Figure, axes, lines) -> int:
    """Write each flight's id along its modal line where it fits (see the module docstring); how many fit."""
    renderer = figure.canvas.get_renderer()
    frame = axes.get_window_extent(renderer)
    placed = []
    for use, line in lines:
        (x0, y0), (x1, y1) = axes.transData.transform(np.column_stack(line.get_data()))
        angle = math.degrees(math.atan2(y1 - y0, x1 - x0))
        if angle > 90:
            angle -= 180
        elif angle < -90:
            angle += 180
        label = axes.text(0, 0, _short(use.flight), rotation=angle, rotation_mode="anchor", ha="center",
                          va="center", fontsize=LABEL_FONT_PT, color=line.get_color(), gid=f"label:{use.flight}",
                          clip_on=False, zorder=5,
                          path_effects=[patheffects.withStroke(linewidth=2.0, foreground="white")])
        # The label's box has one shape wherever it sits on its line: measured once, moved to each point.
        points = [(x0 + (x1 - x0) * fraction, y0 + (y1 - y0) * fraction) for fraction in LABEL_POSITIONS]
        label.set_position(axes.transData.inverted().transform(points[0]))
        shape = label.get_window_extent(renderer).expanded(1.06, 1.06)
        for x, y in points:
            box = shape.translated(x - points[0][0], y - points[0][1])
            if _inside(box, frame) and not any(box.overlaps(other) for other in placed):
                label.set_position(axes.transData.inverted().transform((x, y)))
                placed.append(box)
                break
        else:
            label.remove()
    return len(placed)


def delays_figure(result) -> Figure:
    """The histogram of the placed flights' delays (ground delay and hovering)."""
    delays = np.array([p.delay_s for p in result.placed])
    figure = Figure(figsize=(7, 4), dpi=DPI, layout="constrained")
    FigureCanvasAgg(figure)
    axes = figure.add_subplot()
    axes.hist(delays, bins=min(30, max(5, len(delays) // 3)) if len(delays) else 5, color="C0")
    refused = len(result.placements) - len(result.placed)
    axes.set_xlabel("ground delay and hovering (s)")
    axes.set_ylabel("flights")
    axes.set_title(f"delays of {len(delays)} placed flights ({refused} refused); mean "
                   f"{delays.mean() if len(delays) else 0:.1f} s")
    return figure


def _save(figure: Figure, path: Path) -> Path:
    figure.savefig(path, dpi="figure")
    return path


def render_deconfliction(result, airspace, out_dir, *, streets: int = 3) -> list[Path]:
    """Write ``time-space-N.png`` for the ``streets`` busiest streets (most reservations × length) and
    ``delays.png``; the paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    uses = street_uses(result, airspace)
    # Busiest by reservations times length: a short link between two junctions shows no traffic.
    busiest = sorted(uses, key=lambda piece: (-len(uses[piece]) * max(use.length_m for use in uses[piece]),
                                              piece))[:streets]
    for number, piece in enumerate(busiest, 1):
        _, level, a, b = airspace.keys[piece]
        figure = time_space_figure(uses[piece], start=str(a), end=str(b), level=level)
        written.append(_save(figure, out / f"time-space-{number}.png"))
    written.append(_save(delays_figure(result), out / "delays.png"))
    return written
