"""The pictures show what they claim: checked on the figures' artists, not on pixels.

The bundled scenarios give the real-street maps; a small inline scenario (the golden network of
Ma, Hu & Zhou 2022 with a fast high-layer shortcut, a closed node and a no-fly square) gives a drone
with several non-dominated routes and a layer change, which the bundled drones may not have.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from matplotlib.collections import LineCollection, PathCollection
from matplotlib.lines import Line2D
from matplotlib.patches import PathPatch
from mpl_toolkits.axes_grid1.anchored_artists import AnchoredSizeBar
from PIL import Image
from pyproj import Geod

from zsp.cli import build_parser, main
from missions.build import route_to_mission
from zsp import plot
from planner.planning import plan
from zsp.scenario import load_scenario

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"

_POSITIONS = {"1": (21.8700, -102.3000), "2": (21.8740, -102.2950), "3": (21.8680, -102.2950),
              "4": (21.8650, -102.2920), "5": (21.8700, -102.2880), "6": (21.8760, -102.2990)}
#: Golden case edges (l, m, u); written as [m, alpha, beta].
_EDGES = {("1", "2"): (3, 10, 20), ("1", "3"): (4, 5, 7), ("1", "4"): (3, 10, 19), ("2", "3"): (5, 9, 20),
          ("2", "5"): (3, 9, 12), ("3", "4"): (2, 5, 6), ("3", "5"): (14, 17, 20), ("4", "5"): (2, 3, 16),
          ("2", "6"): (1, 2, 3)}
#: A square around the middle of arc 3-5 (lon, lat): it closes 3-5 both ways and nothing else.
_NO_FLY = [[-102.2918, 21.8689], [-102.2912, 21.8689], [-102.2912, 21.8695], [-102.2918, 21.8695],
           [-102.2918, 21.8689]]


@pytest.fixture(scope="module")
def golden_file(tmp_path_factory):
    """The inline scenario as a file, with its no-fly area in a GeoJSON file next to it."""
    folder = tmp_path_factory.mktemp("golden")
    (folder / "no-fly.geojson").write_text(json.dumps({"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {"name": "square"},
         "geometry": {"type": "Polygon", "coordinates": [_NO_FLY]}}]}))
    arcs = [{"from": u, "to": v, "cost": [m, m - l, h - m], "bidirectional": True}
            for (u, v), (l, m, h) in _EDGES.items()]
    arcs.append({"from": "1", "to": "5", "cost": [6, 1, 4], "layer": "high"})
    scenario = {
        "name": "golden network with a high shortcut",
        "layers": [{"name": "low", "altitude_m": 60}, {"name": "high", "altitude_m": 120}],
        "network": {"nodes": [{"id": k, "lat": lat, "lon": lon} for k, (lat, lon) in _POSITIONS.items()],
                    "arcs": arcs},
        "connectors": [{"node": n, "from_layer": "low", "to_layer": "high", "cost": [2, 0, 1]} for n in ("1", "5")],
        "closed": {"nodes": ["6"]},
        "no_fly": "no-fly.geojson",
        "drones": [{"id": "d1", "system_id": 1, "origin": "1", "destination": "5", "layer": "low"},
                   {"id": "d2", "system_id": 2, "origin": "4", "destination": "2", "layer": "low",
                    "flavour": "px4"},
                   {"id": "lost", "system_id": 3, "origin": "1", "destination": "6", "layer": "low"}],
    }
    path = folder / "golden.json"
    path.write_text(json.dumps(scenario))
    return path


@pytest.fixture(scope="module")
def golden(golden_file):
    scenario = load_scenario(golden_file)
    plans = plan(scenario)
    d1 = plans[0]
    # What the scenario is built to give (the pictures' claims are checked against it below).
    assert len(d1.pareto) >= 3 and any(layer == "high" for layer, _ in d1.dijkstra.nodes)
    assert plans[2].error is not None
    return scenario, plans


@pytest.fixture(scope="module")
def simulation_2():
    scenario = load_scenario("simulation-2")
    return scenario, plan(scenario)


def _gid_artists(figure, prefix):
    artists = [*figure.texts, *(a for ax in figure.axes for a in ax.get_children())]
    return [a for a in artists if (a.get_gid() or "").startswith(prefix)]


def _one(figure, gid):
    found = _gid_artists(figure, gid)
    assert [a.get_gid() for a in found] == [gid]
    return found[0]


def _projected(projection, network, nodes):
    return projection.to_xy([p[:2] for p in plot.route_geometry(network, nodes)])


# ------------------------------------------------------------------------------ the airway map


@pytest.mark.parametrize("fixture", ["simulation_2", "golden"])
def test_map_has_one_solid_line_per_route_and_one_dashed_line_per_alternative(request, fixture):
    scenario, plans = request.getfixturevalue(fixture)
    network = scenario.network
    figure = plot.airway_map(network, plans)
    projection = plot.map_projection(network)
    planned = [p for p in plans if p.error is None]
    assert len(_gid_artists(figure, "route:")) == len(planned)
    for p in planned:
        line = _one(figure, f"route:{p.drone.id}")
        assert isinstance(line, Line2D) and line.get_linestyle() == "-"
        np.testing.assert_allclose(line.get_xydata(), _projected(projection, network, p.dijkstra.nodes))
        others = [r for r in p.pareto if r.nodes != p.dijkstra.nodes]
        dashed = _gid_artists(figure, f"alternative:{p.drone.id}:")
        assert sorted(a.get_gid() for a in dashed) == sorted(f"alternative:{p.drone.id}:{r.rank}" for r in others)
        for route in others:
            line = _one(figure, f"alternative:{p.drone.id}:{route.rank}")
            assert line.get_linestyle() == "--"
            np.testing.assert_allclose(line.get_xydata(), _projected(projection, network, route.nodes))


@pytest.mark.parametrize("fixture", ["simulation_2", "golden"])
def test_map_marks_every_origin_and_destination(request, fixture):
    scenario, plans = request.getfixturevalue(fixture)
    network = scenario.network
    figure = plot.airway_map(network, plans)
    projection = plot.map_projection(network)
    planned = [p for p in plans if p.error is None]
    for gid, end in (("origins", "origin"), ("destinations", "destination")):
        markers = _one(figure, gid)
        assert isinstance(markers, PathCollection)
        expected = projection.to_xy([(network.graph.nodes[(p.drone.layer, getattr(p.drone, end))]["lat"],
                                   network.graph.nodes[(p.drone.layer, getattr(p.drone, end))]["lon"])
                                  for p in planned])
        np.testing.assert_allclose(markers.get_offsets(), expected, atol=1e-6)


def test_map_draws_each_layer_connectors_closed_arcs_and_no_fly(golden, golden_file):
    scenario, plans = golden
    network, graph = scenario.network, scenario.network.graph
    figure = plot.airway_map(network, plans, no_fly=scenario.no_fly)
    airway_arcs = [(u, v, d) for u, v, d in graph.edges(data=True) if d["kind"] == "airway"]
    for layer in network.layers:
        lines = _one(figure, f"airway:{layer.name}")
        assert isinstance(lines, LineCollection)
        assert len(lines.get_segments()) == sum(1 for u, _, d in airway_arcs if u[0] == layer.name and not d["closed"])
    closed = [(u, v) for u, v, d in airway_arcs if d["closed"]]
    # 3-5 both ways (the no-fly square) and 2-6 both ways (node 6 closed), on both layers.
    assert {(u[1], v[1]) for u, v in closed} == {("3", "5"), ("5", "3"), ("2", "6"), ("6", "2")}
    # Each closed street drawn once: its two directions and its layers, each dotted from its own tail,
    # would fill each other's gaps into a solid red line, which reads as a drone's route.
    drawn = [tuple(map(tuple, np.round(segment, 6))) for segment in _one(figure, "closed-arcs").get_segments()]
    assert len({min(line, line[::-1]) for line in drawn}) == len(drawn) == 2
    assert len(_one(figure, "closed-nodes").get_offsets()) == 1
    connector_nodes = {u[1] for u, _, d in graph.edges(data=True) if d["kind"] == "connector"}
    assert len(_one(figure, "connectors").get_offsets()) == len(connector_nodes) == 2
    patch = _one(figure, "no-fly")
    assert isinstance(patch, PathPatch) and patch.get_hatch()
    projection = plot.map_projection(network)
    np.testing.assert_allclose(patch.get_path().vertices[:4], projection.to_xy([(lat, lon) for lon, lat in _NO_FLY[:4]]))
    streets = _one(figure, "streets")
    assert len(streets.get_segments()) == len(_EDGES) + 1  # every street once, the high shortcut included


def test_map_has_a_true_scale_bar_north_arrow_equal_aspect_and_legend(simulation_2):
    scenario, plans = simulation_2
    figure = plot.airway_map(scenario.network, plans, no_fly=scenario.no_fly, name=scenario.name,
                             credit=plot.data_credit(scenario))
    (ax,) = figure.axes
    assert _one(figure, "credit").get_text() == "Street data © OpenStreetMap contributors, ODbL"
    assert ax.get_aspect() == 1.0
    bar = _one(figure, "scale-bar")
    assert isinstance(bar, AnchoredSizeBar)
    label = bar.txt_label.get_text()
    metres = float(label.split()[0]) * (1000 if label.endswith("km") else 1)
    (rectangle,) = bar.size_bar.get_children()
    assert rectangle.get_width() == pytest.approx(metres)
    # The map's metres are metres: a route's projected length equals its geodesic length.
    p = plans[0]
    xy = _projected(plot.map_projection(scenario.network), scenario.network, p.dijkstra.nodes)
    points = np.array([q[:2] for q in plot.route_geometry(scenario.network, p.dijkstra.nodes)])
    geodesic = Geod(ellps="WGS84").line_length(points[:, 1], points[:, 0])
    assert np.hypot(*np.diff(xy, axis=0).T).sum() == pytest.approx(geodesic, rel=2e-3)
    assert _one(figure, "north-arrow").get_text() == "N"
    labels = [t.get_text() for t in figure.legends[0].get_texts()]
    for expected in ("airway layer low, 100 m", "airway layer high, 250 m", "no-fly area", "origin", "destination",
                     "other non-dominated route", "connector (layer change)", "closed arc"):
        assert expected in labels
    assert _one(figure, "caption").get_text().replace("\n", " ") == scenario.name
    assert _one(figure, "title").get_text() == "Airway map"
    # The low-altitude restriction (ceiling 150 m) is drawn apart from the no-fly square, at its own vertices.
    assert "no-fly 0–150 m (closes what flies within)" in labels
    restricted, no_fly = _one(figure, "restricted"), _one(figure, "no-fly")
    assert restricted.get_hatch() != no_fly.get_hatch() and restricted.get_facecolor() != no_fly.get_facecolor()
    (area,) = [a for a in scenario.no_fly if a.ceiling_m == 150]
    projection = plot.map_projection(scenario.network)
    np.testing.assert_allclose(restricted.get_path().vertices[:4],
                               projection.to_xy([(lat, lon) for lon, lat in area.shape.exterior.coords[:4]]))


@pytest.mark.parametrize("fixture", ["simulation_2", "golden"])
def test_map_keeps_every_label_and_the_legend_inside_the_picture(request, fixture):
    scenario, plans = request.getfixturevalue(fixture)
    figure = plot.airway_map(scenario.network, plans, name=scenario.name)
    figure.canvas.draw()
    renderer = figure.canvas.get_renderer()
    (ax,) = figure.axes
    for artist in (ax.yaxis.label, ax.xaxis.label, _one(figure, "caption"), _one(figure, "title"), *figure.legends):
        box = artist.get_window_extent(renderer)
        assert 0 <= box.x0 and box.x1 <= figure.bbox.width and 0 <= box.y0 and box.y1 <= figure.bbox.height


# ------------------------------------------------------------------------------ uncertainty


@pytest.mark.parametrize("fixture", ["simulation_2", "golden"])
def test_uncertainty_has_one_triangle_per_non_dominated_route(request, fixture):
    _, plans = request.getfixturevalue(fixture)
    figure = plot.uncertainty_figure(plans)
    several = [p for p in plans if p.error is None and len(p.pareto) > 1]
    assert several, "the scenario should have a drone with several non-dominated routes"
    assert len([ax for ax in figure.axes if ax.axison]) == len(several)
    assert len(_gid_artists(figure, "triangle:")) == sum(len(p.pareto) for p in several)
    for p in several:
        for route in p.pareto:
            line = _one(figure, f"triangle:{p.drone.id}:{route.rank}")
            np.testing.assert_allclose(line.get_xdata(), route.cost.corners)
            np.testing.assert_allclose(line.get_ydata(), [0, 1, 1, 0])
            assert f"D={route.possibility:.3f}" in line.get_label()
            assert ("(the Dijkstra route)" in line.get_label()) == (route.nodes == p.dijkstra.nodes)
            label = _one(figure, f"possibility:{p.drone.id}:{route.rank}")
            assert label.get_text() == f"D={route.possibility:.2f}"
        crisp = _one(figure, f"crisp:{p.drone.id}")
        np.testing.assert_allclose(crisp.get_xdata(), [p.crisp.crisp_cost] * 2)


def test_uncertainty_with_single_routes_says_so(golden):
    _, plans = golden
    figure = plot.uncertainty_figure([p for p in plans if len(p.pareto) <= 1])
    assert not _gid_artists(figure, "triangle:")
    assert "single non-dominated route" in figure.axes[0].texts[0].get_text()


# ------------------------------------------------------------------------------ altitude profiles


def test_profile_from_the_mission_steps_vertically_at_layer_changes(golden):
    scenario, plans = golden
    d1 = plans[0]
    missions = plot.route_missions(scenario, [d1])["d1"]
    assert set(missions) == {"dijkstra"} | {f"pareto:{r.rank}" for r in d1.pareto if r.nodes != d1.dijkstra.nodes}
    figure = plot.altitude_profile(scenario.network, d1, missions=missions)
    line = _one(figure, "profile:d1:dijkstra")
    distance, altitude = line.get_xdata(), line.get_ydata()
    mission = missions["dijkstra"]
    # Home on the ground, one point per positional item, and the landing's descent.
    positional = [i for i in mission.real_items if i.command in (16, 21, 22)]
    assert len(distance) == len(positional) + 2
    assert altitude[0] == altitude[-1] == 0
    assert set(altitude[1:-1]) <= {0.0, 60.0, 120.0} and {60.0, 120.0} <= set(altitude)
    steps = np.flatnonzero(np.diff(altitude))
    assert np.all(np.diff(distance)[steps] == 0), "altitude changes only on the spot"
    changes = _one(figure, "layer-changes:dijkstra")
    assert len(changes.get_offsets()) == 2  # climb at node 1, descent at node 5
    total = Geod(ellps="WGS84").line_length(*np.array([(i.lon, i.lat) for i in positional]).T)
    assert distance[-1] == pytest.approx(total)
    for route in d1.pareto:
        if route.nodes != d1.dijkstra.nodes:
            assert _one(figure, f"profile:d1:pareto:{route.rank}").get_linestyle() == "--"
    assert {f"layer:{layer.name}" for layer in scenario.network.layers} <= {
        a.get_gid() for a in figure.axes[0].get_lines()}


def test_profile_without_missions_follows_the_route(golden):
    scenario, plans = golden
    d2 = plans[1]
    figure = plot.altitude_profile(scenario.network, d2)
    line = _one(figure, "profile:d2:dijkstra")
    points = plot.route_geometry(scenario.network, d2.dijkstra.nodes)
    assert list(line.get_ydata()) == [0.0, *(p[2] for p in points), 0.0]


def test_mission_flight_returns_home_after_rtl(golden):
    scenario, plans = golden
    d2 = plans[1]
    mission = route_to_mission(scenario.network, d2.dijkstra, flavour="px4", settings=scenario.mission, end="rtl")
    points = plot.mission_flight(mission)
    assert points[0] == points[-1] == (mission.home.lat, mission.home.lon, 0.0)
    assert points[-2] == (mission.home.lat, mission.home.lon, 60.0)


# ------------------------------------------------------------------------------ files and command


def test_render_all_writes_valid_pngs_atomically(simulation_2, tmp_path):
    scenario, plans = simulation_2
    seen = []
    written = plot.render_all(plans, scenario.network, tmp_path / "pictures", name=scenario.name,
                              no_fly=scenario.no_fly,
                              progress=lambda done, total, path: seen.append((done, total, path.name)))
    names = ["airways.png", "uncertainty.png", "energy.png"] + [f"profile-{p.drone.id}.png" for p in plans
                                                               if p.error is None]
    assert [path.name for path in written] == names
    assert [s[2] for s in seen] == names and seen[-1][:2] == (len(names), len(names))
    assert sorted(f.name for f in (tmp_path / "pictures").iterdir()) == sorted(names)  # no temporary files
    for path in written:
        assert path.stat().st_mode & 0o777 == 0o644  # readable like any other output, not mkstemp's 0600
        assert path.read_bytes()[:8] == PNG_SIGNATURE
        with Image.open(path) as image:
            image.verify()
        with Image.open(path) as image:
            assert image.format == "PNG" and min(image.size) > 300


def test_zsp_plot_draws_the_scenario_with_its_missions(golden_file, tmp_path, capsys):
    assert main(["plot", str(golden_file), "--out", str(tmp_path)]) == 1  # drone 'lost'
    captured = capsys.readouterr()
    assert captured.out.split() == [str(tmp_path / n) for n in ("airways.png", "uncertainty.png", "energy.png",
                                                                "profile-d1.png", "profile-d2.png")]
    assert captured.err.strip() == "zsp plot: drone 'lost' is left out: destination node '6' is closed on layer 'low'"


def test_zsp_plot_of_a_bundled_scenario_exits_0(tmp_path, capsys):
    assert build_parser().parse_args(["plot", "simulation-1"]).out == "zsp-out/pictures"
    assert main(["plot", "simulation-1", "--out", str(tmp_path)]) == 0
    assert len(capsys.readouterr().out.split()) == 3 + 10


@pytest.mark.parametrize("argv, message", [
    (["no-such-city"], "no-such-city"),
    (["simulation-1", "--route", "pareto:0"], "--route: expected dijkstra, crisp, pareto or pareto:K"),
])
def test_zsp_plot_bad_input_is_one_line_and_exit_2(tmp_path, capsys, argv, message):
    try:
        code = main(["plot", *argv, "--out", str(tmp_path)])
    except SystemExit as exc:  # argparse errors exit from inside the parser
        code = exc.code
    err = capsys.readouterr().err
    assert code == 2
    assert message in err and err.count("\n") == 1 and "Traceback" not in err
    assert not list(tmp_path.iterdir())


def test_safe_file_name_keeps_ids_readable():
    assert plot.safe_file_name("drone-001") == "drone-001"
    assert plot.safe_file_name("a/b c") == "a_b_c"


def test_map_of_a_pareto_rank_draws_only_the_drones_that_have_it(golden):
    scenario, plans = golden
    figure = plot.airway_map(scenario.network, plans, route="pareto:3")
    assert [a.get_gid() for a in _gid_artists(figure, "route:")] == ["route:d1"]  # d2 has two Pareto routes
    projection = plot.map_projection(scenario.network)
    np.testing.assert_allclose(_one(figure, "route:d1").get_xydata(),
                               _projected(projection, scenario.network, plans[0].pareto[2].nodes))
    assert len(_one(figure, "origins").get_offsets()) == 1


@pytest.mark.parametrize("spec", ["fastest", "pareto:0", "pareto:x", "dijkstra:1"])
def test_plot_refuses_an_unknown_route_spec(spec, capsys):
    with pytest.raises(SystemExit):
        build_parser().parse_args(["plot", "simulation-2", "--route", spec])
    assert "expected dijkstra, crisp, pareto or pareto:K" in capsys.readouterr().err


def test_uncertainty_draws_trapezoids_with_their_flat_top():
    scenario = load_scenario({
        "name": "trapezoids",
        "layers": [{"name": "low", "altitude_m": 50}],
        "network": {"nodes": [{"id": n, "lat": 21.87 + i * 0.001, "lon": -102.29 + (i % 2) * 0.001}
                              for i, n in enumerate("abcd")],
                    "arcs": [{"from": u, "to": v, "cost": cost} for u, v, cost in (
                        ("a", "b", [10, 12, 2, 2]), ("b", "d", [10, 12, 2, 2]),
                        ("a", "c", [5, 6, 1, 20]), ("c", "d", [5, 6, 1, 20]))]},
        "drones": [{"id": "t", "system_id": 1, "origin": "a", "destination": "d"}],
    })
    (p,) = plan(scenario)
    assert len(p.pareto) == 2
    figure = plot.uncertainty_figure([p])
    for route in p.pareto:
        line = _one(figure, f"triangle:t:{route.rank}")
        a1, a2, a3, a4 = route.cost.corners
        assert a2 < a3
        np.testing.assert_allclose(line.get_xdata(), [a1, a2, a3, a4])


def test_only_bundled_scenarios_carry_the_openstreetmap_credit(golden, simulation_2):
    assert plot.data_credit(simulation_2[0]) == plot.OSM_CREDIT
    assert plot.data_credit(golden[0]) is None
    assert not _gid_artists(plot.airway_map(golden[0].network, golden[1]), "credit")


@given(st.floats(min_value=1.0, max_value=1e7, allow_nan=False))
def test_scale_bar_length_is_a_round_fifth_of_the_map_or_less(span):
    length = plot._nice_length(span)
    mantissa = length / 10 ** math.floor(math.log10(length))
    assert round(mantissa, 9) in (1.0, 2.0, 5.0)
    assert max(span / 5, 1.0) / 2.5 - 1e-9 <= length <= max(span / 5, 1.0) + 1e-9


def test_map_marks_where_a_chosen_route_flies_above_the_lowest_airway(simulation_2):
    scenario, plans = simulation_2
    network = scenario.network
    figure = plot.airway_map(network, plans, no_fly=scenario.no_fly)
    projection = plot.map_projection(network)
    marked = {a.get_gid().split(":", 1)[1]: a for a in _gid_artists(figure, "upper:")}
    for p in plans:
        high = [(u, v) for u, v in zip(p.dijkstra.nodes, p.dijkstra.nodes[1:]) if u[0] == v[0] == "high"]
        if not high:
            assert p.drone.id not in marked
            continue
        # Every street segment of every high-layer arc, in map metres, and nothing else.
        expected = [projection.to_xy([a, b]) for u, v in high
                    for a, b in zip(network.graph.edges[u, v]["geometry"], network.graph.edges[u, v]["geometry"][1:])]
        segments = marked.pop(p.drone.id).get_segments()
        assert len(segments) == len(expected)
        for got, want in zip(segments, expected):
            np.testing.assert_allclose(got, want, atol=1e-6)
    assert not marked
    labels = [t.get_text() for t in figure.legends[0].get_texts()]
    assert "chosen route above the lowest airway" in labels


# ------------------------------------------------------------------------------ energy and time


def test_energy_figure_draws_each_routes_energy_against_the_capacity(golden_file):
    scenario = load_scenario(golden_file)
    plans = plan(scenario.airspace)
    figure = plot.energy_figure(plans)
    lines = {line.get_gid(): line for ax in figure.axes for line in ax.get_lines() if line.get_gid()}
    several = [p for p in plans if len(plot._flown_routes(p)) > 1]
    assert several
    for p in several:
        for label, route in plot._flown_routes(p):
            xs, mu = lines[f"energy:{p.drone.id}:{label}"].get_data()
            assert list(xs) == list(route.flight.energy_wh.corners) and list(mu) == [0.0, 1.0, 1.0, 0.0]
        capacity = lines[f"capacity:{p.drone.id}"].get_xdata()
        assert capacity[0] == pytest.approx(scenario.aircraft_of(p.drone).usable_wh)


def test_the_altitude_profile_gains_a_time_axis(golden_file):
    from planner.flight.flown import mission_times
    from planner.flight.model import leg_times

    scenario = load_scenario(golden_file)
    plans = plan(scenario.airspace)
    p = next(p for p in plans if p.error is None)
    aircraft = scenario.aircraft_of(p.drone)
    figure = plot.altitude_profile(scenario.network, p, aircraft=aircraft, winds=scenario.winds,
                                   flight=scenario.airspace.flight)
    assert len(figure.axes) == 2
    lines = {line.get_gid(): line for line in figure.axes[1].get_lines()}
    times = leg_times(scenario.network, p.dijkstra, aircraft,
                      times=mission_times(scenario.network, aircraft, scenario.airspace.flight))
    assert times[-1].exit.corners == pytest.approx(p.dijkstra.flight.duration_s.corners)   # the plan's own time
    minutes, altitude = lines[f"time-profile:{p.drone.id}"].get_data()
    assert minutes[-1] == pytest.approx(times[-1].exit.corners[1] / 60) and altitude[0] == altitude[-1] == 0.0
    earliest = lines[f"time-earliest:{p.drone.id}"].get_xdata()
    latest = lines[f"time-latest:{p.drone.id}"].get_xdata()
    assert all(a <= m <= b for a, m, b in zip(earliest, minutes, latest))
    assert len(plot.altitude_profile(scenario.network, p).axes) == 1          # without an aircraft: distance only
