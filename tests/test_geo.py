"""planner.airspace.geo: geodesic lengths against known values and the local projection against the geodesic."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planner.airspace.geo import GEOD, LocalProjection, geodesic_distances, geodesic_length, pair_distances


def test_geodesic_length_of_a_known_line():
    # One degree of longitude on the equator of WGS84 is 111,319.49 m.
    assert geodesic_length([(0.0, 0.0), (0.0, 0.5), (0.0, 1.0)]) == pytest.approx(111_319.49, abs=0.01)
    assert geodesic_length([(10.0, 20.0)]) == 0.0 and geodesic_distances([(10.0, 20.0)]).size == 0
    assert geodesic_distances([(0.0, 0.0), (0.0, 0.5), (0.0, 1.0)]).tolist() == pytest.approx([55_659.745] * 2)
    assert pair_distances([0.0, 1.0], [0.0, 0.0], [0.0, 0.0], [1.0, 0.0]).tolist() == pytest.approx(
        [111_319.49, 110_574.39], abs=0.01)


CITY = st.tuples(st.floats(-0.05, 0.05), st.floats(-0.05, 0.05))


@settings(max_examples=50, deadline=None)
@given(st.floats(-70, 70), st.floats(-179, 179), st.lists(CITY, min_size=2, max_size=5))
def test_projection_is_metric_over_a_city_and_round_trips(lat0, lon0, offsets):
    projection = LocalProjection(lat0, lon0)
    points = [(lat0 + dlat, lon0 + dlon) for dlat, dlon in offsets]
    xy = projection.to_xy(points)
    assert projection.to_latlon(xy).ravel().tolist() == pytest.approx(sum(points, ()), abs=1e-8)  # 1 mm
    # Distances from the centre are exact; between two points within 0.1 % over ten kilometres
    # (and within a millimetre, PROJ's round-off, for points a fraction of a millimetre apart).
    for (lat, lon), (x, y) in zip(points, xy):
        assert math.hypot(x, y) == pytest.approx(GEOD.inv(lon0, lat0, lon, lat)[2], abs=1e-3)  # PROJ: 0 within ~1 mm
    planar = math.dist(xy[0], xy[1])
    assert planar == pytest.approx(geodesic_length(points[:2]), rel=1e-3, abs=1e-3)


def test_a_projection_around_positions_is_centred_on_their_bounding_box():
    projection = LocalProjection.around([(10.0, 20.0), (10.2, 20.1), (10.1, 20.4)])
    assert (projection.lat0, projection.lon0) == pytest.approx((10.1, 20.2))
    assert projection.to_xy([(10.1, 20.2)]).ravel().tolist() == pytest.approx([0.0, 0.0], abs=1e-9)
    assert projection.to_xy([(10.2, 20.2)])[0, 1] > 0  # north is up
