"""W84 heights of the F3548 intents (missions.heights): the EGM2008 geoid against published and
independent values, home- and AMSL-referenced plans near Oakland, and the refusals."""

from __future__ import annotations

import json
import math
import os
from datetime import datetime, timezone
from pathlib import Path

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

from _deconflict_fixtures import candidates
from missions.errors import MissionFileError
from missions.heights import Geoid, IntentHeights, egm2008, intent_heights
from missions.intents import operational_intents, write_intents
from missions.slices import flight_slices
from planner.deconflict import DeconflictSettings, FlightRequest, Separation, deconflict
from planner.scenario import load_scenario
from zsp.cli import main

START = datetime(2026, 12, 16, 17, 0, tzinfo=timezone.utc)
OAKLAND = (37.8, -122.3)

# Independent values of the geoid undulation N (m):
# - 82°20'N 16°15'E: EGM2008 by spherical-harmonic synthesis, 26.437499855 m (GeographicLib's
#   ``Gravity -n egm2008``, the test point of geographiclib/geographiclib develop/GeoidHeightTable.cpp);
#   a post of the 2.5' grid, so what the grid says there is the model itself.
EGM2008_AT_82N_16E = 26.437499855
# - Oakland (37.8 N, 122.3 W): EGM96, another model on another grid read by other code: NGA's 15'
#   grid as PROJ distributes it (egm96_15.gtx, Debian's proj-data 9.1.1) through pyproj 3.7 / PROJ 9.5
#   ``+proj=vgridshift +multiplier=1``: -32.088 m. EGM2008 and EGM96 differ around the Bay by 0.2 m
#   RMS and at most 0.5 m (500 random points between 37.3-38.2 N, 121.8-122.6 W).
EGM96_AT_OAKLAND = -32.088
# - Timbuktu (16°46'33"N 3°00'34"W): EGM96, 28.7068 m (GeographicLib's GeoidEval on egm96-5, in its
#   announcement to the PROJ mailing list, 2009-09-01).
EGM96_AT_TIMBUKTU = 28.7068
MODELS_APART_M = 0.5


def test_the_grid_post_is_the_published_egm2008_value():
    assert egm2008().undulation(82 + 20 / 60, 16.25) == pytest.approx(EGM2008_AT_82N_16E, abs=0.001)


@pytest.mark.parametrize("lat, lon, egm96", [
    (*OAKLAND, EGM96_AT_OAKLAND),
    (16 + 46 / 60 + 33 / 3600, -(3 + 34 / 3600), EGM96_AT_TIMBUKTU),
])
def test_egm2008_agrees_with_egm96_where_the_models_agree(lat, lon, egm96):
    assert egm2008().undulation(lat, lon) == pytest.approx(egm96, abs=MODELS_APART_M)


def _proj_geoid_grid() -> Path | None:
    """A PROJ EGM grid on this machine (pyproj's data directories, $PROJ_DATA, Debian's proj-data), if any."""
    import pyproj.datadir

    folders = [pyproj.datadir.get_data_dir(), pyproj.datadir.get_user_data_dir(), os.environ.get("PROJ_DATA", ""),
               "/usr/share/proj"]
    for name in ("us_nga_egm08_25.tif", "us_nga_egm96_15.tif", "egm96_15.gtx"):
        for folder in folders:
            for one in str(folder).split(os.pathsep):
                if one and (Path(one) / name).is_file():
                    return Path(one) / name
    return None


def test_pyproj_with_a_proj_geoid_grid_agrees_when_one_is_installed():
    grid = _proj_geoid_grid()
    if grid is None:
        pytest.skip("no PROJ EGM grid (us_nga_egm08_25.tif, us_nga_egm96_15.tif, egm96_15.gtx) on this machine")
    from pyproj import Transformer

    shift = Transformer.from_pipeline(f"+proj=pipeline +step +proj=unitconvert +xy_in=deg +xy_out=rad "
                                      f"+step +proj=vgridshift +grids={grid} +multiplier=1 "
                                      f"+step +proj=unitconvert +xy_in=rad +xy_out=deg")
    rng = np.random.default_rng(5)
    lat, lon = rng.uniform(37.3, 38.2, 200), rng.uniform(-122.6, -121.8, 200)
    _, _, proj = shift.transform(lon, lat, np.zeros_like(lat))
    tolerance = 0.01 if "egm08" in grid.name else MODELS_APART_M
    assert np.abs(egm2008().undulation(lat, lon) - proj).max() < tolerance


def test_undulations_are_vectorised_and_the_same_either_side_of_the_meridians():
    geoid = egm2008()
    lat = np.array([51.5, 51.5, 0.0, -12.0, 90.0, -90.0])
    lon = np.array([-0.01, 0.01, 179.99, -179.99, 10.0, 10.0])
    together = geoid.undulation(lat, lon)
    alone = [float(geoid.undulation(a, b)) for a, b in zip(lat, lon)]
    assert together == pytest.approx(alone, abs=1e-9)
    assert together[0] == pytest.approx(together[1], abs=0.05)          # London, across 0°
    assert geoid.undulation(51.5, 359.99) == pytest.approx(together[0], abs=1e-9)
    assert geoid.undulation(0.0, 180.0) == pytest.approx(geoid.undulation(0.0, -180.0), abs=1e-9)


def _oakland(reference: str, altitude_m: float, elevations: dict | None = None, **extra) -> dict:
    """A 3 x 3 street grid in Oakland (ground ids ``"r-c"``), one layer."""
    nodes = [{"id": f"{r}-{c}", "lat": OAKLAND[0] + r * 0.002, "lon": OAKLAND[1] + c * 0.002,
              **({"elevation_m": elevations[f"{r}-{c}"]} if elevations and f"{r}-{c}" in elevations else {})}
             for r in range(3) for c in range(3)]
    arcs = [{"from": f"{r}-{c}", "to": f"{r}-{c + 1}", "bidirectional": True} for r in range(3) for c in range(2)]
    arcs += [{"from": f"{r}-{c}", "to": f"{r + 1}-{c}", "bidirectional": True} for r in range(2) for c in range(3)]
    return {"name": "oakland", "altitude_reference": reference, "layers": [{"name": "low", "altitude_m": altitude_m}],
            "network": {"nodes": nodes, "arcs": arcs},
            "uncertainty": {"model": "proportional", "alpha": 0.1, "beta": 0.3}, "drones": [], **extra}


GROUND = {f"{r}-{c}": 5.0 + 3 * r + c for r in range(3) for c in range(3)}     # 5 m at 0-0, 13 m at 2-2


def _intent(data: dict, heights=None):
    network = load_scenario(data).network
    requests = [FlightRequest("d1", candidates(network, "low", "0-0", "2-2", 1), 0.0, 600.0)]
    plan = deconflict(requests, network.layers, DeconflictSettings(Separation(50.0, 30.0), 0.1))
    intent = operational_intents(plan, START, heights=heights or intent_heights(network))["d1"]
    return [s.leg for s in flight_slices(plan.placed[0], plan)], intent["details"].volumes, intent


@pytest.mark.parametrize("reference, altitude_m, layer_amsl", [
    ("amsl", 110.0, 110.0),            # the Oakland layer: 110 m AMSL
    ("home", 120.0, 5.0 + 120.0),      # 120 m above a home 5 m AMSL
])
def test_oakland_layers_are_written_as_ellipsoid_heights(reference, altitude_m, layer_amsl):
    legs, volumes, intent = _intent(_oakland(reference, altitude_m, GROUND))
    assert [leg.kind.value for leg in dict.fromkeys(legs)] == ["takeoff"] + ["airway"] * 4 + ["landing"]
    assert len(legs) == len(volumes)
    for leg, volume in zip(legs, volumes):
        lower, upper = volume.volume.altitude_lower, volume.volume.altitude_upper
        assert lower.reference == upper.reference == "W84" and lower.units == "M"
        if leg.kind.value == "airway":       # the layer +- 14.9 m, AMSL, then ~32 m lower: the geoid is below the ellipsoid
            assert lower.value == pytest.approx(layer_amsl - 14.9 + EGM96_AT_OAKLAND, abs=MODELS_APART_M)
            assert upper.value == pytest.approx(layer_amsl + 14.9 + EGM96_AT_OAKLAND, abs=MODELS_APART_M)
    # The takeoff column stands on the home's ground, the landing column on the destination's (13 m).
    assert volumes[0].volume.altitude_lower.value == pytest.approx(5.0 + EGM96_AT_OAKLAND, abs=MODELS_APART_M)
    assert volumes[-1].volume.altitude_lower.value == pytest.approx(13.0 + EGM96_AT_OAKLAND, abs=MODELS_APART_M)
    landing = [volume for leg, volume in zip(legs, volumes) if leg.kind.value == "landing"]     # its parts in altitude
    assert max(v.volume.altitude_upper.value for v in landing) == pytest.approx(layer_amsl + 14.9 + EGM96_AT_OAKLAND,
                                                                                 abs=MODELS_APART_M)
    assert "EGM2008" in intent["heights"] and ("home" in intent["heights"]) == (reference == "home")


def test_the_bounds_are_the_geoid_over_the_outline_rounded_outwards():
    """The 110 m layer widened by half the 30 m vertical minimum less the 0.1 m the levels keep apart, and the
    geoid's range over the whole outline (a street's: its vertices')."""
    legs, volumes, _ = _intent(_oakland("amsl", 110.0, GROUND))
    geoid = egm2008()
    for volume in (volume for leg, volume in zip(legs, volumes) if leg.kind.value == "airway"):
        vertices = volume.volume.outline_polygon.vertices
        undulation = geoid.undulation([v.lat for v in vertices], [v.lng for v in vertices])
        assert volume.volume.altitude_lower.value == math.floor((95.1 + undulation.min()) * 100) / 100
        assert volume.volume.altitude_upper.value == math.ceil((124.9 + undulation.max()) * 100) / 100


# New Britain: the geoid changes by metres over a few kilometres (EGM2008's steepest around the New Guinea
# trench), so a polygon's vertices alone miss its extremes by decimetres.
STEEP = (-5.5, 151.5)


def _sampled(geoid: Geoid, outline: np.ndarray, per_side: int = 500) -> np.ndarray:
    """The geoid at a 2-D grid of points inside the polygon and along its edges: an oracle that knows nothing
    of cells, posts or quadratics."""
    polygon = shapely.Polygon(outline)
    (x0, y0, x1, y1), s = polygon.bounds, np.linspace(0, 1, per_side)
    xs, ys = (grid.ravel() for grid in np.meshgrid(x0 + s * (x1 - x0), y0 + s * (y1 - y0)))
    inside = shapely.contains_xy(polygon, xs, ys)
    edges = np.concatenate([a + s[:, None] * (b - a) for a, b in zip(outline, np.roll(outline, -1, axis=0))])
    points = np.concatenate([np.stack([xs[inside], ys[inside]], axis=1), edges])
    return geoid.undulation(points[:, 0], points[:, 1])


@settings(max_examples=25, deadline=None)
@given(centre=st.tuples(st.floats(-0.4, 0.4), st.floats(-0.4, 0.4)), size_deg=st.floats(0.001, 0.2),
       seed=st.integers(0, 2**32 - 1), sides=st.integers(3, 9))
def test_the_geoid_range_over_a_polygon_holds_every_point_of_it(centre, size_deg, seed, sides):
    """Over polygons from a street's width to 20 km, posts and grid lines inside: the range holds every sampled
    point, and is that close to the sampled extremes (within what the samples' spacing can miss)."""
    geoid = egm2008()
    rng = np.random.default_rng(seed)
    hull = shapely.convex_hull(shapely.MultiPoint(np.add(STEEP, centre) + rng.uniform(-size_deg, size_deg, (sides, 2))))
    if hull.geom_type != "Polygon":
        return
    outline = np.asarray(hull.exterior.coords[:-1])
    (low, high), sampled = geoid.ranges([outline])[0], _sampled(geoid, outline)
    assert low <= sampled.min() + 1e-9 and high >= sampled.max() - 1e-9
    # The posts here differ by at most 31.3 m per degree of latitude and 29.5 of longitude, and every point of
    # the polygon is within a spacing (at most 2 * size / 499 in each) of a sample: so samples miss < 0.25 size.
    slack = 0.5 * size_deg
    assert high <= sampled.max() + slack and low >= sampled.min() - slack


def test_a_long_outline_holds_the_geoid_its_vertices_miss():
    """A 30 km strip across posts and grid lines: its four corners miss the geoid's highest by half a metre."""
    geoid = egm2008()
    strip = np.array([(-5.42, 151.04), (-5.42, 151.31), (-5.418, 151.31), (-5.418, 151.04)])
    corners, (low, high) = geoid.undulation(strip[:, 0], strip[:, 1]), geoid.ranges([strip])[0]
    sampled = _sampled(geoid, strip, 2000)
    assert high - corners.max() > 0.5 and high >= sampled.max() - 1e-9 and low <= sampled.min() + 1e-9
    assert geoid.ranges([strip, strip[:3]]) == [(low, high), geoid.ranges([strip[:3]])[0]]   # one read, each its own


def test_a_home_plan_on_a_hill_is_higher_by_the_hill():
    low = _intent(_oakland("home", 120.0, GROUND))[1]
    high = _intent(_oakland("home", 120.0, {gid: h + 200.0 for gid, h in GROUND.items()}))[1]
    for a, b in zip(low, high):
        assert b.volume.altitude_lower.value - a.volume.altitude_lower.value == pytest.approx(200.0, abs=0.011)
        assert b.volume.altitude_upper.value - a.volume.altitude_upper.value == pytest.approx(200.0, abs=0.011)


def test_a_home_plan_without_elevations_is_refused_naming_them():
    network = load_scenario(_oakland("home", 120.0)).network
    with pytest.raises(MissionFileError, match=r"W84.*altitude_reference 'home'.*network\.elevations"):
        intent_heights(network)


def test_a_home_plan_without_its_landing_nodes_elevation_is_refused_naming_it():
    partial = {gid: h for gid, h in GROUND.items() if gid != "2-2"}
    with pytest.raises(MissionFileError, match=r"node '2-2' \(a landing\) has no ground elevation.*network\.elevations"):
        _intent(_oakland("home", 120.0, partial))


def test_the_cli_refuses_intents_without_w84_heights_in_one_line_and_writes_none(tmp_path, capsys):
    data = _oakland("home", 120.0, deconfliction={"start_time": "2026-12-16T17:00:00Z"},
                    drones=[{"id": "a", "system_id": 1, "origin": "0-0", "destination": "2-2"}])
    path = tmp_path / "oakland.json"
    path.write_text(json.dumps(data))
    out = tmp_path / "intents"
    assert main(["export", str(path), "--format", "intents", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "W84" in err and f"{path}: intents: " in err, err
    assert not out.exists() or not list(out.glob("*.intent.json"))


def test_a_grid_that_is_not_egm2008_is_refused(tmp_path):
    import netCDF4

    with pytest.raises(MissionFileError, match="does not exist"):
        Geoid(tmp_path / "missing.nc")
    path = tmp_path / "egm96.nc"
    with netCDF4.Dataset(path, "w") as data:
        data.createDimension("lat", 3)
        data.createDimension("lon", 5)
        data.createVariable("lat", "f8", ("lat",))[:] = [90, 0, -90]
        data.createVariable("lon", "f8", ("lon",))[:] = [0, 90, 180, 270, 360]
        grid = data.createVariable("geoid_h", "f4", ("lat", "lon"))
        grid[:] = np.zeros((3, 5))
        grid.source, grid.tide_system, grid.description = "EGM96", "tide_free", "Geoid undulations with respect to WGS84"
    with pytest.raises(MissionFileError, match="is not the tide-free EGM2008 grid"):
        Geoid(path)


def test_heights_name_their_reference():
    with pytest.raises(MissionFileError, match="'home' or 'amsl'"):
        IntentHeights("agl", {}, egm2008())


def test_write_intents_writes_the_w84_heights(tmp_path):
    network = load_scenario(_oakland("amsl", 110.0, GROUND)).network
    requests = [FlightRequest("d1", candidates(network, "low", "0-0", "2-2", 1), 0.0, 600.0)]
    plan = deconflict(requests, network.layers, DeconflictSettings(Separation(50.0, 30.0), 0.1))
    [path] = write_intents(operational_intents(plan, START, heights=intent_heights(network)), tmp_path)
    airway = next(i for i, s in enumerate(flight_slices(plan.placed[0], plan)) if s.leg.kind.value == "airway")
    volume = json.loads(path.read_text())["details"]["volumes"][airway + 1]["volume"]
    assert volume["altitude_lower"]["reference"] == "W84"
    assert volume["altitude_lower"]["value"] == pytest.approx(95.0 + EGM96_AT_OAKLAND, abs=MODELS_APART_M)
