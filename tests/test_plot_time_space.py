"""Time–space diagrams of busy streets stay readable: checked on the figures' artists, not on pixels.

Every text a diagram draws (the flight labels, the title, the axis labels, the table of flights)
lies inside the figure once it is drawn, the flight labels inside the axes and none over another;
every reservation is named in the table; and the layout the labels were placed in is the one saved.
"""

from __future__ import annotations

import io
import itertools

import numpy as np
import pytest
from matplotlib.patches import Polygon

from _deconflict_fixtures import grid_scenario, request
from planner.deconflict import Airspace, DeconflictSettings, Separation, deconflict
from zsp import deconfliction_plot


@pytest.fixture(scope="module")
def busy_street():
    """48 flights over one 400 m street, a third of them the other way, deconflicted."""
    network = grid_scenario(1, 2, spacing_deg=0.004).network
    requests = [request(network, f"flight-{i:03d}", *(("0-0", "0-1") if i % 3 else ("0-1", "0-0")), i * 20.0,
                        window=36_000.0, k=1) for i in range(48)]
    settings = DeconflictSettings(separation=Separation(50.0, 30.0))
    result = deconflict(requests, network.layers, settings)
    assert len(result.placed) == 48
    return result, Airspace(network.layers, settings.separation)


def _rendered(result, airspace, tmp_path, monkeypatch):
    """The figures render_deconfliction saves, by file name."""
    figures = {}
    save = deconfliction_plot._save

    def keep(figure, path):
        figures[path.name] = figure
        return save(figure, path)

    monkeypatch.setattr(deconfliction_plot, "_save", keep)
    deconfliction_plot.render_deconfliction(result, airspace, tmp_path, streets=1)
    return figures


def _inside(box, frame, slack=0.5):
    return (frame.x0 - slack <= box.x0 and box.x1 <= frame.x1 + slack
            and frame.y0 - slack <= box.y0 and box.y1 <= frame.y1 + slack)


def _texts(figure):
    """Every text the figure shows: on the axes, its title and axis labels, the figure's own, the legends'."""
    (axes,) = figure.axes
    on_axes = [t for t in axes.texts if t.get_visible() and t.get_text()]
    around = [t for t in (axes.title, axes.xaxis.label, axes.yaxis.label, *figure.texts) if t.get_text()]
    return on_axes, around + list(figure.legends)


def assert_readable(figure):
    figure.canvas.draw()
    renderer = figure.canvas.get_renderer()
    (axes,) = figure.axes
    frame, page = axes.get_window_extent(renderer), figure.bbox
    labels, others = _texts(figure)
    boxes = [label.get_window_extent(renderer) for label in labels]
    for label, box in zip(labels, boxes):
        assert _inside(box, frame), f"{label.get_text()!r} is cut off by the axes"
        assert label.get_fontsize() >= 6
    for (a, box_a), (b, box_b) in itertools.combinations(zip(labels, boxes), 2):
        assert not box_a.overlaps(box_b), f"{a.get_text()!r} overlaps {b.get_text()!r}"
    for artist in others:
        assert _inside(artist.get_window_extent(renderer), page), f"{artist} is cut off by the figure"
    for legend in figure.legends:
        assert not legend.get_window_extent(renderer).overlaps(frame), "the table covers the diagram"
    return labels


def test_a_busy_street_names_its_flights_without_overlaps_or_clipping(busy_street, tmp_path, monkeypatch):
    result, airspace = busy_street
    figure = _rendered(result, airspace, tmp_path, monkeypatch)["time-space-1.png"]
    (axes,) = figure.axes
    bands = [p for p in axes.patches if isinstance(p, Polygon)]
    assert len(bands) == 48                                     # one α-cut band per reservation
    labels = assert_readable(figure)
    ids = {p.request.id for p in result.placed}
    assert labels and {label.get_text() for label in labels} <= ids
    # Every flight is named: on the diagram where its label fits, in the table in any case.
    (table,) = figure.legends
    rows = [t.get_text() for t in table.get_texts()]
    assert sorted(row.split()[0] for row in rows) == sorted(ids)
    title = " ".join(t.get_text() for t in figure.texts)
    assert f"{len(labels)} of 48" in title and "48 reservations" in title


def test_the_labels_are_checked_in_the_layout_that_is_saved(busy_street, tmp_path, monkeypatch):
    result, airspace = busy_street
    figure = _rendered(result, airspace, tmp_path, monkeypatch)["time-space-1.png"]
    figure.canvas.draw()
    renderer = figure.canvas.get_renderer()
    before = [t.get_window_extent(renderer).bounds for t in figure.axes[0].texts]
    figure.savefig(io.BytesIO(), format="png", dpi="figure")
    figure.canvas.draw()
    after = [t.get_window_extent(renderer).bounds for t in figure.axes[0].texts]
    assert before and np.allclose(after, before)
    assert (tmp_path / "time-space-1.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def _uses(count, spacing_s, length_m=300.0, name="flight-{:03d}"):
    uses = []
    for i in range(count):
        t = i * spacing_s
        forward = i % 4 != 0
        uses.append(deconfliction_plot.StreetUse(name.format(i), 0 if forward else 1, length_m, (t - 3, t + 4),
                                                 (t + 27, t + 40), t, t + 32))
    return uses


@pytest.mark.parametrize("count, spacing_s", [(200, 12.0), (200, 0.5), (48, 3.0), (1, 1.0)])
def test_the_diagram_is_readable_at_200_flights(count, spacing_s):
    figure = deconfliction_plot.time_space_figure(_uses(count, spacing_s), start="930264226", end="930264327",
                                                  level=0)
    labels = assert_readable(figure)
    assert labels, "at least one flight is labelled on the diagram"
    (table,) = figure.legends
    assert len(table.get_texts()) == count
    width, height = figure.get_size_inches()
    assert width <= 16 and height <= 10
    if spacing_s < 1:                                           # too crowded: only what fits is labelled
        assert len(labels) < count
        assert f"{len(labels)} of {count}" in " ".join(t.get_text() for t in figure.texts)


def test_long_ids_are_shortened_and_long_street_names_wrap():
    uses = _uses(30, 10.0, name="a-drone-id-much-longer-than-any-column-{:03d}")
    figure = deconfliction_plot.time_space_figure(uses, start="a street node with a very long name " * 3,
                                                  end="another " * 10, level=2)
    labels = assert_readable(figure)
    assert all(len(label.get_text()) <= deconfliction_plot.MAX_ID_CHARS for label in labels)
