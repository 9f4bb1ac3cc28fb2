"""A local metric projection around a route, so tolerances and widths can be given in metres.

Azimuthal equidistant centred on the route's first position: distances from the centre are exact
and, over a city-sized route, every other distance is within a fraction of a percent, which is far
below the metre-scale tolerances used here. pyproj does the geodesy; shapely works in the
projected plane.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np
from pyproj import Transformer


class LocalProjection:
    """WGS84 ``(lat, lon)`` ⇄ local east/north metres around ``(lat0, lon0)``."""

    def __init__(self, lat0: float, lon0: float) -> None:
        # A bare PROJ pipeline: built in microseconds, where a CRS-to-CRS transformer takes milliseconds.
        self._transformer = Transformer.from_pipeline(
            "+proj=pipeline +step +proj=unitconvert +xy_in=deg +xy_out=rad "
            f"+step +proj=aeqd +lat_0={lat0!r} +lon_0={lon0!r} +ellps=WGS84"
        )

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
