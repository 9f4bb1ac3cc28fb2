"""Geodesy in one place: lengths on the WGS84 ellipsoid and a local metric projection.

pyproj does the geodesy. :func:`geodesic_length` and :func:`geodesic_distances` measure in metres;
:class:`LocalProjection` maps ``(lat, lon)`` to east/north metres around a centre (azimuthal
equidistant: distances from the centre are exact and, over a city, every other distance is within
a fraction of a percent, far below the metre-scale tolerances and widths used here), so shapely
can work in a metric plane.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np
from pyproj import Geod, Transformer

__all__ = ["GEOD", "LocalProjection", "geodesic_distances", "geodesic_length", "pair_distances"]

GEOD = Geod(ellps="WGS84")


def geodesic_length(track: Sequence[Sequence[float]]) -> float:
    """Length in metres of a ``(lat, lon)`` polyline on the WGS84 ellipsoid (0 for one point)."""
    return float(np.sum(geodesic_distances(track)))


def geodesic_distances(track: Sequence[Sequence[float]]) -> np.ndarray:
    """The geodesic length in metres of each segment of a ``(lat, lon, ...)`` polyline, in one call."""
    points = np.asarray(track, dtype=float).reshape(len(track), -1)
    if len(points) < 2:
        return np.zeros(0)
    _, _, distances = GEOD.inv(points[:-1, 1], points[:-1, 0], points[1:, 1], points[1:, 0])
    return np.asarray(distances, dtype=float)


def pair_distances(lat1, lon1, lat2, lon2) -> np.ndarray:
    """Geodesic distances in metres between paired positions given as arrays of degrees."""
    _, _, distances = GEOD.inv(np.asarray(lon1, float), np.asarray(lat1, float),
                               np.asarray(lon2, float), np.asarray(lat2, float))
    return np.atleast_1d(np.asarray(distances, dtype=float))


class LocalProjection:
    """WGS84 ``(lat, lon)`` ⇄ local east/north metres around ``(lat0, lon0)`` (north is up)."""

    def __init__(self, lat0: float, lon0: float) -> None:
        self.lat0, self.lon0 = float(lat0), float(lon0)
        # A bare PROJ pipeline: built in microseconds, where a CRS-to-CRS transformer takes milliseconds.
        self._transformer = Transformer.from_pipeline(
            "+proj=pipeline +step +proj=unitconvert +xy_in=deg +xy_out=rad "
            f"+step +proj=aeqd +lat_0={self.lat0!r} +lon_0={self.lon0!r} +ellps=WGS84"
        )

    @classmethod
    def around(cls, positions: Iterable[Sequence[float]]) -> LocalProjection:
        """The projection centred on the middle of the bounding box of ``(lat, lon)`` positions."""
        lat, lon = np.asarray(list(positions), dtype=float).reshape(-1, 2).T
        return cls((lat.min() + lat.max()) / 2, (lon.min() + lon.max()) / 2)

    def to_xy(self, points: Iterable[Sequence[float]]) -> np.ndarray:
        """``(lat, lon)`` pairs to an ``(n, 2)`` array of east/north metres."""
        lat, lon = np.asarray(list(points), dtype=float).reshape(-1, 2).T
        x, y = self._transformer.transform(lon, lat)
        return np.column_stack([np.atleast_1d(x), np.atleast_1d(y)])

    def to_latlon(self, xy: Iterable[Sequence[float]]) -> np.ndarray:
        """East/north metres to an ``(n, 2)`` array of ``(lat, lon)``."""
        x, y = np.asarray(list(xy), dtype=float).reshape(-1, 2).T
        lon, lat = self._transformer.transform(x, y, direction="INVERSE")
        return np.column_stack([np.atleast_1d(lat), np.atleast_1d(lon)])
