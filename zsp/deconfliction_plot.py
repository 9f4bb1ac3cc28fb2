"""Pictures of a deconflicted plan: a time–space diagram per busy street and the delay distribution.

A time–space diagram puts time across and distance along one street (one level, both directions)
up; each drone's α-cut reservation is a band from its entry interval at one end to its exit interval
at the other (directions slope opposite ways), its modal trajectory a line inside. Bands of drones
in the same direction may lean on each other only with the headway between them; opposite bands never
cross: what the planner guarantees, seen.
"""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Polygon

from planner.deconflict.airspace import is_vertical

__all__ = ["render_deconfliction"]


def _street_uses(result, airspace) -> dict:
    uses = defaultdict(list)
    for p in result.placed:
        times = p.times()
        for k, leg in enumerate(p.chosen.legs):
            if is_vertical(leg):
                continue
            piece, direction = airspace.street(leg)
            entry = p.departure_s + p.footprint.entry[k]
            exit_ = p.departure_s + p.footprint.exit[k]
            uses[piece].append((p.request.id, direction, leg.horizontal_m, entry, exit_,
                                times[k][0].modal, times[k][1].modal))
    return uses


def _save(figure: Figure, path: Path) -> Path:
    FigureCanvasAgg(figure)
    figure.savefig(path, dpi=110)
    return path


def render_deconfliction(result, airspace, out_dir, *, streets: int = 3) -> list[Path]:
    """Write ``time-space-N.png`` for the ``streets`` busiest streets (most reservations × length) and
    ``delays.png``; the paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    uses = _street_uses(result, airspace)
    # Busiest by reservations times length: a short link between two junctions shows no traffic.
    busiest = sorted(uses, key=lambda piece: (-len(uses[piece]) * max(use[2] for use in uses[piece]), piece))[:streets]
    for number, piece in enumerate(busiest, 1):
        _, level, a, b = airspace.keys[piece]
        figure = Figure(figsize=(9, 4.5))
        axes = figure.add_subplot()
        length = max(use[2] for use in uses[piece])
        colours = {}
        for drone, direction, _, entry, exit_, modal_in, modal_out in uses[piece]:
            start, end = (0.0, length) if direction == 0 else (length, 0.0)
            colour = colours.setdefault(drone, f"C{len(colours) % 10}")
            axes.add_patch(Polygon([(entry[0], start), (exit_[0], end), (exit_[1], end), (entry[1], start)],
                                   closed=True, alpha=0.35, color=colour, linewidth=0))
            axes.plot([modal_in, modal_out], [start, end], color=colour, linewidth=1)
            axes.annotate(drone, (modal_in, start), fontsize=6, color=colour)
        axes.autoscale_view()
        axes.set_xlabel("time (s from the start)")
        axes.set_ylabel(f"distance from {a} (m)")
        axes.set_title(f"street {a}–{b}, level {level}: {len(uses[piece])} reservations (α-cut bands, modal lines)")
        written.append(_save(figure, out / f"time-space-{number}.png"))
    delays = np.array([p.delay_s for p in result.placed])
    figure = Figure(figsize=(7, 4))
    axes = figure.add_subplot()
    axes.hist(delays, bins=min(30, max(5, len(delays) // 3)) if len(delays) else 5, color="C0")
    refused = len(result.placements) - len(result.placed)
    axes.set_xlabel("ground delay and hovering (s)")
    axes.set_ylabel("flights")
    axes.set_title(f"delays of {len(delays)} placed flights ({refused} refused); mean "
                   f"{delays.mean() if len(delays) else 0:.1f} s")
    written.append(_save(figure, out / "delays.png"))
    return written
