"""zsp.plot_flown: the picture of planned against flown times shows each leg's exit window, modal exit and
reach time where the plan and the report put them, coloured by whether the leg was left in its window."""

from __future__ import annotations

import matplotlib.colors as mcolors
import pytest
from matplotlib.image import imread

from _live import START, planned_fleet
from zsp.plot import save_figure
from zsp.plot_flown import IN_WINDOW, OUT_OF_WINDOW, flown_times_figure


def _report(plans) -> dict:
    """Drone a leaves each leg at its modal exit, but its last late (after its window); b leaves its first
    leg and no other."""
    a, b = plans["a"], plans["b"]
    legs_a = [{"leg": leg.leg, "reached_utc": leg.exit_modal} for leg in a.legs[:-1]]
    legs_a.append({"leg": a.legs[-1].leg, "reached_utc": a.legs[-1].exit[1] + 5.0})
    legs_b = [{"leg": leg.leg, "reached_utc": leg.exit_modal if leg.leg == 0 else None} for leg in b.legs]
    return {"drones": [{"drone": "a", "legs": legs_a}, {"drone": "b", "legs": legs_b}]}


def _by_gid(figure) -> dict:
    ax = figure.axes[0]
    return {artist.get_gid(): artist for artist in [*ax.patches, *ax.lines] if artist.get_gid()}


def test_the_windows_and_reach_times_are_where_the_plan_and_the_report_say():
    _, plans = planned_fleet()
    report, t0 = _report(plans), START.timestamp()
    shown = _by_gid(flown_times_figure(plans, report, start_utc=t0, name="grid"))
    for row, drone in enumerate(("a", "b")):
        reached = {leg["leg"]: leg["reached_utc"] for leg in report["drones"][row]["legs"]}
        for leg in plans[drone].legs:
            bar = shown[f"window:{drone}:{leg.leg}"]
            assert (bar.get_x(), bar.get_x() + bar.get_width()) == pytest.approx((leg.exit[0] - t0, leg.exit[1] - t0))
            assert bar.get_y() + bar.get_height() / 2 == pytest.approx(row)
            assert list(shown[f"modal:{drone}:{leg.leg}"].get_xdata()) == pytest.approx([leg.exit_modal - t0])
            dot = shown.get(f"flown:{drone}:{leg.leg}")
            if reached[leg.leg] is None:
                assert dot is None
                continue
            assert list(dot.get_xdata()) == pytest.approx([reached[leg.leg] - t0])
            inside = leg.exit[0] <= reached[leg.leg] <= leg.exit[1]
            assert mcolors.same_color(dot.get_color(), IN_WINDOW if inside else OUT_OF_WINDOW)
    assert mcolors.same_color(shown[f"flown:a:{plans['a'].legs[-1].leg}"].get_color(), OUT_OF_WINDOW)
    texts = [t.get_text() for t in flown_times_figure(plans, report, start_utc=t0).axes[0].texts]
    assert texts == [f"not left: leg {', '.join(str(leg.leg) for leg in plans['b'].legs[1:])}"]


def test_it_is_written_as_a_png(tmp_path):
    _, plans = planned_fleet()
    path = save_figure(flown_times_figure(plans, _report(plans), start_utc=START.timestamp()), tmp_path / "p.png")
    height, width, _ = imread(path).shape
    assert width > height > 0
