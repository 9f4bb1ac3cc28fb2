"""ArduPilot's flat-earth position arithmetic, as its firmware does it, for the simulated vehicles.

ArduPilot navigates in metres north and east of a location with a flat-earth approximation
(``libraries/AP_Common/Location.cpp``): ``Location::get_distance_NE`` and ``Location::offset``
scale a difference of 1e-7 degrees by ``LOCATION_SCALING_FACTOR`` (``LATLON_TO_M``, 0.011131884502145034
m, ``libraries/AP_Math/definitions.h``), longitudes also by ``Location::longitude_scale``, the
cosine of the (mean) latitude, at least 0.01. A fence polygon is tested in degrees (``Polygon_outside``,
``libraries/AP_Math/polygon.cpp``: a crossing count). The simulated vehicle flies in these
metres, so it reports the positions the firmware would.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

#: Metres per 1e-7 degree of latitude (``LATLON_TO_M``).
LATLON_TO_M = 0.011131884502145034


def longitude_scale(lat_e7: float) -> float:
    """``Location::longitude_scale``: the cosine of the latitude, at least 0.01."""
    return max(math.cos(math.radians(lat_e7 * 1e-7)), 0.01)


def north_east(origin: tuple[int, int], lat_e7: int, lon_e7: int) -> tuple[float, float]:
    """``Location::get_distance_NE``: metres north and east of ``origin`` (lat, lon in 1e-7 degrees)."""
    lat0, lon0 = origin
    return ((lat_e7 - lat0) * LATLON_TO_M,
            _diff_longitude(lon_e7, lon0) * LATLON_TO_M * longitude_scale((lat_e7 + lat0) / 2))


def offset(origin: tuple[int, int], north_m: float, east_m: float) -> tuple[int, int]:
    """``Location::offset_latlng``: the location ``north_m``, ``east_m`` from ``origin`` (1e-7 degrees)."""
    lat0, lon0 = origin
    dlat = int(north_m / LATLON_TO_M)
    dlon = int((east_m / LATLON_TO_M) / longitude_scale(lat0 + dlat / 2))
    lon = lon0 + dlon
    if lon > 1_800_000_000:                     # Location::wrap_longitude
        lon -= 3_600_000_000
    elif lon < -1_800_000_000:
        lon += 3_600_000_000
    return max(-900_000_000, min(900_000_000, lat0 + dlat)), lon


def polygon_outside(point: tuple[float, float], vertices: Sequence[tuple[float, float]]) -> bool:
    """``Polygon_outside``: whether ``point`` is outside the polygon (each ``(lat, lon)``, any unit); a
    closing vertex equal to the first is ignored."""
    n = len(vertices)
    if n > 1 and vertices[0] == vertices[-1]:
        n -= 1
    outside = True
    px, py = point
    for i in range(n):
        (xi, yi), (xj, yj) = vertices[i], vertices[(i + 1) % n]
        if (yi > py) == (yj > py):
            continue
        cross = (px - xi) * (yj - yi) - (xj - xi) * (py - yi)       # dx1 * dy2 - dx2 * dy1
        if (cross < 0) if yj > yi else (cross > 0):
            outside = not outside
    return outside


def _diff_longitude(lon1: int, lon2: int) -> int:
    """``Location::diff_longitude``: ``lon1 - lon2`` the short way round."""
    diff = lon1 - lon2
    if diff > 1_800_000_000:
        diff -= 3_600_000_000
    elif diff < -1_800_000_000:
        diff += 3_600_000_000
    return diff
