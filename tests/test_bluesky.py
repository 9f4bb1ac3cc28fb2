"""BlueSky flies the exported .scn with its conflict detection at our minima (a real, independent simulator).

The same demand flies twice: deconflicted (no loss of separation at the modal speeds) and with every
drone on its first route at its requested time (losses): a grid's 10 flights, and 200 of the city's
drawn by ``zsp demand`` and deconflicted as ``zsp export --deconflict`` does. BlueSky runs headless in
a child process.
"""

from __future__ import annotations

import dataclasses
import random

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from _bluesky_oracle import fly
from _deconflict_fixtures import grid_scenario, request
from missions.bluesky import bluesky_scenario, write_bluesky
from planner.airspace.geo import GEOD
from planner.deconflict import Airspace, DeconflictSettings, Separation, deconflict
from zsp.cli import main
from zsp.deconfliction import deconflict_scenario, independent
from zsp.scenario import load_scenario

bluesky = pytest.importorskip("bluesky")
pytestmark = [pytest.mark.bluesky, pytest.mark.timeout(1800)]


def _fly_both(planned, airspace, folder):
    """The plan and the same demand undeconflicted, each flown to 10 s after its last modal arrival."""
    flown = []
    for name, plan in (("deconflicted", planned), ("undeconflicted", independent(planned, airspace))):
        write_bluesky(plan, folder / f"{name}.scn")
        flown.append(fly(folder / f"{name}.scn", max(p.arrival_modal_s for p in plan.placed) + 10))
    return flown


def test_bluesky_sees_no_loss_of_separation_deconflicted_and_losses_without(tmp_path):
    network = grid_scenario(3, 4).network
    rng = random.Random(2)
    nodes = [f"{r}-{c}" for r in range(3) for c in range(4)]
    requests = [request(network, f"f{i}", *rng.sample(nodes, 2), rng.uniform(0, 60), k=2) for i in range(10)]
    settings = DeconflictSettings(separation=Separation(50.0, 30.0), conflict_possibility=0.1)
    planned = deconflict(requests, network.layers, settings)
    deconflicted, undeconflicted = _fly_both(planned, Airspace(network.layers, settings.separation), tmp_path)
    assert deconflicted["aircraft"] == undeconflicted["aircraft"] == len(planned.placed) == 10
    assert deconflicted["los_pairs"] == []
    assert len(undeconflicted["los_pairs"]) > 0


def test_bluesky_flies_200_city_flights_deconflicted_without_a_loss_of_separation(tmp_path, capsys):
    """Issue 24: ``zsp demand city --flights 200 --window 30``, deconflicted as ``zsp export
    --deconflict`` does: most placed, no pair losing separation in BlueSky, each drone stopped at its
    route's end when deleted (it lands there); the same 200 flown undeconflicted lose separation."""
    demand = tmp_path / "demand.json"
    assert main(["demand", "city", "--flights", "200", "--window", "30", "--seed", "1", "--out", str(demand)]) == 0
    planned, airspace = deconflict_scenario(load_scenario(demand))
    assert len(planned.placed) >= 100
    deconflicted, undeconflicted = _fly_both(planned, airspace, tmp_path)
    assert deconflicted["los_pairs"] == []
    assert len(undeconflicted["los_pairs"]) > 0
    assert deconflicted["aircraft"] == len(planned.placed)         # one layer each: one aircraft per flight
    for p in planned.placed:
        (lat, lon) = [leg for leg in p.chosen.legs if leg.horizontal_m > 0][-1].track[-1]
        last_lat, last_lon = deconflicted["last"][f"{p.request.id}-1".upper()]
        assert GEOD.inv(lon, lat, last_lon, last_lat)[2] < 5.0, p.request.id


def test_the_scenario_speeds_are_the_plans_ground_speeds_in_bluesky_s_atmosphere():
    """BlueSky takes CAS and flies TAS (its ISA): the speeds written fly each leg at its modal average."""
    from bluesky.tools.aero import kts, vcas2tas

    network = grid_scenario(2, 3, layers=(("high", 250.0),)).network
    planned = deconflict([request(network, "a", "0-0", "1-2", 0, layer="high", k=1)], network.layers,
                         DeconflictSettings(separation=Separation(50.0, 30.0)))
    [placement] = planned.placed
    times = placement.times()
    flown = [(leg.horizontal_m / (exit_.modal - entry.modal)) for leg, (entry, exit_) in
             zip(placement.chosen.legs, times) if leg.horizontal_m > 0]
    lines = bluesky_scenario(planned).splitlines()
    assert "00:00:00.00>CASMACHTHR 0" in lines                      # a drone's speeds are never Mach numbers
    created = next(line for line in lines if ">CRE A-1 " in line).split()
    waypoints = [line.split() for line in lines if ">ADDWPT A-1 " in line]
    speeds = [float(created[-1])] + [float(w[-1]) for w in waypoints if len(w) == 6]
    as_flown = [float(vcas2tas(kt * kts, 250.0)) for kt in speeds[:-1]]
    assert as_flown[0] == pytest.approx(flown[0], rel=1e-3)
    assert all(min(abs(v - f) for f in flown) < 0.01 for v in as_flown)
    assert all(min(abs(v - f) for v in as_flown) < 0.01 for f in flown)
    assert speeds[-1] < 0.1                                         # it stops at the end, and is stopped there
    assert any(line.endswith(f">A-1 AT A-1{len(waypoints):03d} DO SPD A-1 0") for line in lines)


def test_the_scenario_sets_the_zone_after_the_detection_method():
    network = grid_scenario(2, 2).network
    planned = deconflict([request(network, "a", "0-0", "1-1", 0)], network.layers,
                         DeconflictSettings(separation=Separation(40.0, 20.0)))
    lines = bluesky_scenario(planned).splitlines()
    assert lines[0].endswith("CDMETHOD STATEBASED") and lines[2].endswith("ZONER 0.021598")
    assert lines[3].endswith("ZONEDH 65.6165")         # 20 m = 65.61680 ft, less 2e-4 ft, rounded down
    assert any(">CRE A-1 M600 " in line for line in lines) and lines[-1].endswith("DEL A-1")


def test_bluesky_flies_a_hover_as_a_stationary_aircraft_and_sees_why_it_is_needed(tmp_path):
    """b hovers 45 s at 1-1 while a crosses its street at 2-1: no loss of separation; flown without the
    hover (b on at once, as a mission without its hold would), b meets a."""
    network = grid_scenario(4, 4, layers=(("low", 100.0),), spacing_deg=0.004).network
    requests = [request(network, "a", "2-0", "2-3", 42, k=1, window=0),
                request(network, "b", "0-1", "3-1", 0, k=1, window=0, priority=1)]
    settings = DeconflictSettings(separation=Separation(50.0, 30.0), conflict_possibility=0.1,
                                  hover_nodes=frozenset({"1-1"}), max_hover_s=300)
    planned = deconflict(requests, network.layers, settings)
    assert [h for h in planned.placements[1].hovers if h] == [45.0]
    text = bluesky_scenario(planned)
    [hover] = [line for line in text.splitlines() if ">CRE B-2 " in line]
    assert hover.endswith(" 0.00")                                  # at the node, speed 0, no route
    unheld = dataclasses.replace(planned, placements=(planned.placements[0],
                                                      dataclasses.replace(planned.placements[1], hovers=())))
    end = max(p.arrival_modal_s for p in planned.placed) + 10
    write_bluesky(planned, tmp_path / "hovering.scn")
    write_bluesky(unheld, tmp_path / "unheld.scn")
    assert fly(tmp_path / "hovering.scn", end)["los_pairs"] == []
    assert ["A-1", "B-1"] in fly(tmp_path / "unheld.scn", end)["los_pairs"]


def _written_altitudes_and_zone(text: str) -> tuple[dict[str, float], float]:
    """Each aircraft's created altitude and the vertical zone, in metres, read as BlueSky reads them (``CRE``'s
    altitude by ``tools/misc.py txt2alt``, ``ZONEDH`` in feet times ``ft``: ``traffic/asas/detection.py``)."""
    from bluesky.tools.aero import ft
    from bluesky.tools.misc import txt2alt

    lines = [line.split(">", 1)[1].split() for line in text.splitlines()]
    created = {words[1]: txt2alt(words[6]) for words in lines if words[0] == "CRE"}
    [zone] = [float(words[1]) * ft for words in lines if words[0] == "ZONEDH"]
    return created, zone


@settings(max_examples=60, deadline=None)
@given(low=st.floats(20.0, 300.0), vertical=st.floats(15.0, 100.0), extra=st.sampled_from([0.0, 1e-6, 0.01, 1.0]))
def test_layers_the_vertical_minimum_apart_are_apart_in_bluesky_and_closer_ones_are_not(low, vertical, extra):
    """Layers at least the vertical minimum apart are separate levels (docs/deconfliction.md): BlueSky,
    whose loss of separation is ``|dalt| < hpz`` (``statebased.py``), must not see one between drones on
    them, as written (100 and 130 m at a 30 m minimum once read as 29.99 m apart, under a zone of
    30.0001 m); layers a millimetre closer than the minimum are one level, and BlueSky must still see it."""
    for gap, apart in ((vertical + extra, True), (vertical - 1e-3, False)):
        network = grid_scenario(2, 2, layers=(("low", low), ("high", low + gap))).network
        planned = deconflict([request(network, "a", "0-0", "0-1", 0, k=1),
                              request(network, "b", "1-0", "1-1", 0, layer="high", k=1)], network.layers,
                             DeconflictSettings(separation=Separation(50.0, vertical)))
        created, zone = _written_altitudes_and_zone(bluesky_scenario(planned))
        assert (abs(created["B-1"] - created["A-1"]) >= zone) is apart, (created, zone)


def test_bluesky_sees_no_loss_of_separation_between_layers_exactly_the_vertical_minimum_apart(tmp_path):
    """Two drones cross at 1-1 at one moment, on the 100 m and 130 m layers at a 30 m minimum: separate
    levels, so both fly as requested, and BlueSky must see them apart."""
    network = grid_scenario(3, 3, layers=(("low", 100.0), ("high", 130.0))).network

    def to_centre(r):
        legs, durations = r.candidates[0].legs, r.candidates[0].durations
        return sum(d.m for d in durations[:next(k for k, leg in enumerate(legs) if leg.head[1] == "1-1") + 1])
    a, b = request(network, "a", "1-0", "1-2", 0, k=1), request(network, "b", "0-1", "2-1", 0, layer="high", k=1)
    requests = [request(network, "a", "1-0", "1-2", 60, k=1, window=0),
                request(network, "b", "0-1", "2-1", 60 + to_centre(a) - to_centre(b), layer="high", k=1, window=0)]
    planned = deconflict(requests, network.layers, DeconflictSettings(separation=Separation(50.0, 30.0)))
    assert all(p.error is None and p.delay_s == 0 for p in planned.placements)
    over = [p.times()[next(k for k, leg in enumerate(p.chosen.legs) if leg.head[1] == "1-1")][1].modal
            for p in planned.placements]
    assert abs(over[0] - over[1]) < 1e-6                              # over 1-1 together, 30 m apart in height
    write_bluesky(planned, tmp_path / "apart.scn")
    flown = fly(tmp_path / "apart.scn", max(p.arrival_modal_s for p in planned.placed) + 10)
    assert flown["aircraft"] == 2 and flown["los_pairs"] == []
