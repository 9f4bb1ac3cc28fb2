"""BlueSky flies the exported .scn with its conflict detection at our minima (a real, independent simulator).

The same demand flies twice: deconflicted (no loss of separation at the modal speeds) and with every
drone on its first route at its requested time (losses). BlueSky runs headless in a child process.
"""

from __future__ import annotations

import dataclasses
import random

import pytest

from _bluesky_oracle import fly
from _deconflict_fixtures import grid_scenario, request
from missions.bluesky import bluesky_scenario, write_bluesky
from planner.deconflict import Airspace, DeconflictSettings, Separation, deconflict, footprint

pytest.importorskip("bluesky")
pytestmark = [pytest.mark.bluesky, pytest.mark.timeout(1800)]


def test_bluesky_sees_no_loss_of_separation_deconflicted_and_losses_without(tmp_path):
    network = grid_scenario(3, 4).network
    rng = random.Random(2)
    nodes = [f"{r}-{c}" for r in range(3) for c in range(4)]
    requests = [request(network, f"f{i}", *rng.sample(nodes, 2), rng.uniform(0, 60), k=2) for i in range(10)]
    settings = DeconflictSettings(separation=Separation(50.0, 30.0), conflict_possibility=0.1)
    planned = deconflict(requests, network.layers, settings)
    airspace = Airspace(network.layers, settings.separation)
    alone = dataclasses.replace(planned, placements=tuple(
        dataclasses.replace(p, candidate=0, departure_s=p.request.earliest_s, hovers=(),
                            footprint=footprint(p.request.candidates[0].legs, p.request.candidates[0].durations,
                                                airspace, 0.1))
        for p in planned.placements))
    end = max(p.arrival_modal_s for p in planned.placed) + 10
    write_bluesky(planned, tmp_path / "deconflicted.scn")
    write_bluesky(alone, tmp_path / "alone.scn")
    deconflicted = fly(tmp_path / "deconflicted.scn", end)
    undeconflicted = fly(tmp_path / "alone.scn", end)
    assert deconflicted["aircraft"] == undeconflicted["aircraft"] == len(planned.placed) == 10
    assert deconflicted["los_pairs"] == []
    assert len(undeconflicted["los_pairs"]) > 0


def test_the_scenario_sets_the_zone_after_the_detection_method():
    network = grid_scenario(2, 2).network
    planned = deconflict([request(network, "a", "0-0", "1-1", 0)], network.layers,
                         DeconflictSettings(separation=Separation(40.0, 20.0)))
    lines = bluesky_scenario(planned).splitlines()
    assert lines[0].endswith("CDMETHOD STATEBASED") and lines[2].endswith("ZONER 0.021598")
    assert lines[3].endswith("ZONEDH 65.617")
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
