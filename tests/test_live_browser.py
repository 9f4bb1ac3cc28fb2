"""The live map in a real headless browser (issue 25): Debian's chromium, driven by Playwright, loads the
page, the test pushes snapshots of the grid fleet, and the page's table, its markers and its pixels are
checked: each vehicle a disc of its state's colour exactly where Web Mercator (worked out here, from
one anchor the page gives) puts its position, trails drawn behind, the current leg's volume highlighted,
and nothing else on the map changed between two screenshots.

Skipped, with a line saying why, where chromium or playwright is missing (``make test`` installs
chromium with apt-get when it can)."""

from __future__ import annotations

import io
import math
import shutil
from datetime import timedelta

import numpy as np
import pytest

from _live import START, planned_fleet, planned_map
from planner.airspace.geo import LocalProjection

CHROMIUM = shutil.which("chromium")
if CHROMIUM is None:
    pytest.skip("no chromium on this machine (Debian's package chromium; `make test` installs it as root)",
                allow_module_level=True)
sync_api = pytest.importorskip("playwright.sync_api", reason="playwright is not installed (pip install -e '.[test]')")
Image = pytest.importorskip("PIL.Image")

#: The flags a root, offline machine needs (no sandbox, no GPU, no calls home), and a fresh profile each run.
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync"]
#: The page's colours (zsp/live/static/live.js): the states, the reservations' fill and its two opacities.
GREEN, AMBER, RED = (0x1A, 0x98, 0x50), (0xFF, 0xA5, 0x00), (0xD7, 0x19, 0x1C)
RESERVED_FILL, CURRENT_OPACITY, RESERVED_OPACITY = (0x31, 0x82, 0xBD), 0.28, 0.06
#: Streets of the grid run along these (tests/_watched.py: drone a on row 0, b on row 2, west to east).
ROW_A, ROW_B, WEST = 21.88, 21.888, -102.29
#: px: a marker's radius (8, its 2 px outline half inside) and how far its label and outline reach.
DISC_PX, MARKER_REACH_PX = 7.0, 36.0


@pytest.fixture(scope="module")
def fleet():
    return planned_fleet()


@pytest.fixture(scope="module")
def browser(tmp_path_factory):
    with sync_api.sync_playwright() as playwright:
        chromium = playwright.chromium.launch(executable_path=CHROMIUM, args=FLAGS)
        yield chromium
        chromium.close()


@pytest.fixture
def live():
    with planned_map() as live:
        yield live


def open_page(browser, live):
    page = browser.new_page(viewport={"width": 1200, "height": 700})
    errors = []
    page.on("pageerror", lambda exc: errors.append(str(exc)))
    page.on("console", lambda message: errors.append(message.text) if message.type == "error" else None)
    page.on("requestfailed", lambda request: errors.append(f"{request.url}: {request.failure}"))
    page.goto(live.url)
    page.wait_for_selector("body[data-ready=true]")
    return page, errors


def vehicle(drone, system_id, state, lat, lon, leg, *, lateness=2.5, battery=87):
    """One vehicle of a snapshot (gateway.watch.Watch.snapshot), as zsp.live.fleet stamps it."""
    return {"drone": drone, "system_id": system_id, "state": state, "leg": leg, "lateness_s": lateness,
            "battery_pct": battery, "mode": 3, "mode_name": "AUTO", "armed": True, "excursion": None, "response": None,
            "position": {"lat": lat, "lon": lon, "alt_m": 60.0, "ground_speed_m_s": 8.0, "age_s": 0.2}}


def push(live, page, count, t, *vehicles):
    live.publish({"t": 1000.0 + t, "utc": (START + timedelta(seconds=t)).timestamp(), "vehicles": list(vehicles)})
    page.wait_for_selector(f"body[data-snapshots='{count}']")   # a selector: the page's CSP allows no eval


def shot(page) -> np.ndarray:
    """The map (only) as an RGB array, in the map's own pixels."""
    return np.asarray(Image.open(io.BytesIO(page.locator("#map").screenshot())).convert("RGB")).astype(int)


class Pixels:
    """Where the page must draw a position: Web Mercator at the page's zoom, from one anchor it places."""

    def __init__(self, page) -> None:
        self.zoom = page.evaluate("zspLive.map.getZoom()")
        anchor = page.evaluate(f"zspLive.map.latLngToContainerPoint([{ROW_A}, {WEST}])")
        self.anchor = np.array([anchor["x"], anchor["y"]]) - self._world(ROW_A, WEST)

    def _world(self, lat, lon) -> np.ndarray:
        scale = 256 * 2 ** self.zoom
        phi = math.radians(lat)
        return scale * np.array([(lon + 180) / 360, (1 - math.log(math.tan(phi) + 1 / math.cos(phi)) / math.pi) / 2])

    def __call__(self, lat, lon) -> np.ndarray:
        """``(x, y)`` in the map's pixels (Leaflet rounds each point to a whole pixel: within 0.71 of this)."""
        return self.anchor + self._world(lat, lon)


def coloured(image, colour, tolerance=12) -> np.ndarray:
    """``(x, y)`` of the centre of every pixel of ``colour`` (pixel ``(i, j)`` covers ``[i, i + 1) x [j, j + 1)``)."""
    ys, xs = np.nonzero(np.all(np.abs(image - np.array(colour)) <= tolerance, axis=2))
    return np.column_stack([xs, ys]) + 0.5


def assert_discs(image, colour, centres):
    """The pixels of ``colour`` on the map are exactly one disc of a marker's size about each of ``centres``."""
    found = coloured(image, colour)
    for centre in centres:
        near = found[np.hypot(*(found - centre).T) <= 2 * DISC_PX]
        assert math.pi * (DISC_PX - 1.5) ** 2 <= len(near) <= math.pi * (DISC_PX + 1) ** 2, (colour, centre, len(near))
        assert np.hypot(*(near.mean(axis=0) - centre)) <= 1.0, (colour, centre, near.mean(axis=0))
    assert len(found) == sum(np.count_nonzero(np.hypot(*(found - c).T) <= 2 * DISC_PX) for c in centres), colour


def blend(opacity):
    return np.array([255 - opacity * (255 - c) for c in RESERVED_FILL])


def inside_leg(plan, leg, pixels):
    """A point well inside the leg's volume, off its airway and its trail: the track's middle, 60 % of its
    radius north."""
    volume = next(v for v in plan.volumes if v.leg == leg and v.kind == "airway")
    x, y = volume.xy.mean(axis=0)
    lat, lon = LocalProjection(*plan.home).to_latlon([(x, y + 0.6 * volume.radius_m)])[0]
    return pixels(lat, lon)


def at(image, xy) -> np.ndarray:
    x, y = np.round(xy).astype(int)
    return image[y, x]


def off_capsules(shape, segments, radius):
    """A mask of the pixels farther than ``radius`` from every segment ``(p, q)``."""
    ys, xs = np.mgrid[: shape[0], : shape[1]]
    points = np.stack([xs, ys], axis=-1).astype(float)
    far = np.ones(shape[:2], bool)
    for p, q in segments:
        d = q - p
        share = np.clip(((points - p) @ d) / max(d @ d, 1e-9), 0, 1)
        far &= np.hypot(*np.moveaxis(points - (p + share[..., None] * d), -1, 0)) > radius
    return far


def test_the_page_shows_each_vehicle_its_trail_its_state_and_its_reservation(browser, live, fleet, tmp_path):
    _, plans = fleet
    page, errors = open_page(browser, live)
    pixels = Pixels(page)
    a1, b1, a2, b2, a3 = (ROW_A, WEST + 0.0005), (ROW_B, WEST + 0.0007), (ROW_A, WEST + 0.0015), \
        (ROW_B, WEST + 0.0025), (ROW_A, WEST + 0.0055)
    push(live, page, 1, 30, vehicle("a", 1, "conforming", *a1, 1), vehicle("b", 2, "conforming", *b1, 1))
    first = shot(page)
    assert_discs(first, GREEN, [pixels(*a1), pixels(*b1)])
    assert_discs(first, AMBER, [])

    push(live, page, 2, 32, vehicle("a", 1, "conforming", *a2, 1, battery=80),
         vehicle("b", 2, "nonconforming", *b2, 1, lateness=31.04))
    second = shot(page)
    Image.fromarray(second.astype(np.uint8)).save(tmp_path / "second.png")
    assert page.text_content("#clock") == "17:00:32 UTC"
    rows = page.eval_on_selector_all("#fleet tbody tr", "rows => rows.map(r => [...r.cells].map(c => c.textContent))")
    assert rows == [["a", "conforming", "1", "+2.5", "80 %", "AUTO", "0.2"],
                    ["b", "nonconforming", "1", "+31.0", "87 %", "AUTO", "0.2"]]
    fills = page.eval_on_selector_all("path.vehicle", "ps => ps.map(p => [p.dataset.drone, p.dataset.state, "
                                                      "p.getAttribute('fill')])")
    assert fills == [["a", "conforming", "#1a9850"], ["b", "nonconforming", "#ffa500"]]
    assert_discs(second, GREEN, [pixels(*a2)])
    assert_discs(second, AMBER, [pixels(*b2)])
    for p, q in ((a1, a2), (b1, b2)):                  # the trail now runs where the vehicle was
        middle = (pixels(*p) + pixels(*q)) / 2
        assert (at(second, middle) < 120).all() and (at(first, middle) > 150).any(), (at(first, middle), at(second, middle))
    # the screenshots differ only about where the vehicles moved (their markers, labels and trails)
    moved = [(pixels(*a1), pixels(*a2)), (pixels(*b1), pixels(*b2))]
    still = off_capsules(first.shape, moved, MARKER_REACH_PX)
    assert still.mean() > 0.8 and (first[still] == second[still]).all()
    # the volume of the leg a drone is on is highlighted, its other legs faint
    leg1, leg2 = inside_leg(plans["a"], 1, pixels), inside_leg(plans["a"], 2, pixels)
    assert np.abs(at(second, leg1) - blend(CURRENT_OPACITY)).max() <= 3, at(second, leg1)
    assert np.abs(at(second, leg2) - blend(RESERVED_OPACITY)).max() <= 3, at(second, leg2)

    push(live, page, 3, 33, vehicle("a", 1, "contingent", *a3, 2), vehicle("b", 2, "nonconforming", *b2, 1))
    third = shot(page)
    Image.fromarray(third.astype(np.uint8)).save(tmp_path / "third.png")
    assert_discs(third, RED, [pixels(*a3)])
    assert_discs(third, GREEN, [])
    assert np.abs(at(third, leg1) - blend(RESERVED_OPACITY)).max() <= 3, at(third, leg1)
    assert np.abs(at(third, leg2) - blend(CURRENT_OPACITY)).max() <= 3, at(third, leg2)
    assert errors == []

    # a page opened now has the trails so far and the last snapshot
    late, errors = open_page(browser, live)
    late.wait_for_selector("body[data-snapshots='1']")
    image, pixels = shot(late), Pixels(late)
    assert_discs(image, RED, [pixels(*a3)])
    assert_discs(image, AMBER, [pixels(*b2)])
    for p, q in ((a1, a2), (a2, a3), (b1, b2)):
        assert (at(image, (pixels(*p) + pixels(*q)) / 2) < 120).all()
    assert errors == []
