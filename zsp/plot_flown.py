"""The picture of a fleet's planned against flown times, that ``zsp fly`` writes beside conformance.json.

:func:`flown_times_figure` draws one row per drone against the time since the plan's time 0: each leg's
α-cut exit window (:class:`missions.plan4d.LegWindow`, the times its reservation allows it to leave the
leg) as a bar, its modal exit as a tick, and when the flight was seen to leave it (the conformance
report's ``reached_utc``) as a dot, green inside the window and red outside; a leg never left is named
at the row's end. Built without pyplot like :mod:`zsp.plot`'s pictures, its artists carry a ``gid``
(``window:<drone>:<leg>``, ``modal:<drone>:<leg>``, ``flown:<drone>:<leg>``) so that a test can read it.
"""

from __future__ import annotations

from collections.abc import Mapping

from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from missions.plan4d import PlannedFlight
from zsp.plot import _new_figure, _titles

__all__ = ["flown_times_figure", "FILE_NAME"]

#: The picture's file name in ``zsp fly --out``.
FILE_NAME = "planned-vs-flown.png"
WINDOW_COLOURS = ("#9ecae1", "#c6dbef")          # alternate legs, so that touching windows stay apart
IN_WINDOW, OUT_OF_WINDOW = "#238b45", "#cb181d"
BAR_HEIGHT = 0.5


def flown_times_figure(plans: Mapping[str, PlannedFlight], report: dict, *, start_utc: float,
                       name: str | None = None) -> Figure:
    """Per drone of ``report`` (:func:`zsp.flying.conformance_report`) with a plan in ``plans``, its legs'
    exit windows and reach times, in seconds after ``start_utc`` (module docstring)."""
    drones = [d for d in report["drones"] if d["drone"] in plans]
    figure = _new_figure(10.0, 1.2 + 0.6 * max(len(drones), 1))
    ax = figure.add_subplot()
    for row, drone in enumerate(drones):
        plan, reached = plans[drone["drone"]], {leg["leg"]: leg for leg in drone["legs"]}
        for leg in plan.legs:
            gid = f"{drone['drone']}:{leg.leg}"
            low, high = leg.exit[0] - start_utc, leg.exit[1] - start_utc
            ax.barh(row, high - low, left=low, height=BAR_HEIGHT, color=WINDOW_COLOURS[leg.leg % 2],
                    edgecolor="#4292c6", linewidth=0.5, gid=f"window:{gid}")
            ax.plot([leg.exit_modal - start_utc], [row], marker="|", markersize=12, color="#08519c",
                    linestyle="none", gid=f"modal:{gid}")
            flown = reached.get(leg.leg, {}).get("reached_utc")
            if flown is not None:
                inside = leg.exit[0] <= flown <= leg.exit[1]
                ax.plot([flown - start_utc], [row], marker="o", markersize=5, linestyle="none",
                        color=IN_WINDOW if inside else OUT_OF_WINDOW, gid=f"flown:{gid}")
        missing = [leg.leg for leg in plan.legs if reached.get(leg.leg, {}).get("reached_utc") is None]
        if missing:
            ax.annotate(f"not left: leg {', '.join(map(str, missing))}", (plan.legs[-1].exit[1] - start_utc, row),
                        xytext=(6, 0), textcoords="offset points", va="center", fontsize=7, color=OUT_OF_WINDOW)
    ax.set_yticks(range(len(drones)), [d["drone"] for d in drones])
    ax.set_ylim(len(drones) - 0.5, -0.5)
    ax.set_xlabel("seconds after the plan's time 0")
    ax.grid(axis="x", color="#f0f0f0")
    ax.legend(handles=[Patch(facecolor=WINDOW_COLOURS[0], edgecolor="#4292c6", label="exit window (α-cut)"),
                       Line2D([], [], marker="|", markersize=10, color="#08519c", linestyle="none", label="modal exit"),
                       Line2D([], [], marker="o", color=IN_WINDOW, linestyle="none", label="left, in its window"),
                       Line2D([], [], marker="o", color=OUT_OF_WINDOW, linestyle="none", label="left, outside it")],
              loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=7, frameon=False)
    _titles(figure, "Planned against flown: when each leg was left", name)
    return figure
