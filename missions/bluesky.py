"""A BlueSky scenario (``.scn``) of a fleet plan at its modal times, with conflict detection at our minima.

BlueSky (TU Delft's open air traffic simulator) flies aircraft along waypoints and its state-based
conflict detection counts losses of separation: horizontal distance below ``ZONER`` (nautical miles)
while the altitude difference is below ``ZONEDH`` (feet), see ``bluesky/traffic/asas/statebased.py``.
The file sets those to the plan's separation minima, no resolution (``RESO OFF``: we check, it must
not fix), and then, for every placed drone, every *run* of consecutive airway legs on one layer:

* ``CRE`` a DJI Matrice 600 (``M600``, OpenAP rotorcraft) at the run's first node at its modal entry
  time, heading to the next vertex, at the layer altitude and the run's modal speed;
* ``ADDWPT`` every further vertex of the run's tracks, then ``LNAV``/``VNAV`` on;
* ``DEL`` at the run's modal exit time.

A planned hover ends the run before it; the drone hovering is an aircraft of its own, created at the
node at its modal arrival, heading as it arrived, at speed 0 (OpenAP's rotorcraft may fly from
``v_min`` up, -20 m/s unless their envelope says otherwise: ``traffic/performance/openap/coeff.py``),
without a route, and deleted at its modal departure, when the next run starts there.

Vertical legs (takeoff, landing, connectors) are not flown by BlueSky: a drone changing layer ends one
run and starts the next at the modal times of the plan. Altitudes are metres above the ground, written
in feet; speeds in knots (calibrated airspeed, equal to ground speed here: no wind, low altitude).
"""

from __future__ import annotations

import math
import os
from pathlib import Path

from missions._files import write_atomically
from planner.airspace.geo import GEOD

__all__ = ["bluesky_scenario", "write_bluesky", "BLUESKY_TYPE"]

#: The aircraft type BlueSky flies (OpenAP's rotorcraft table, resources/performance/OpenAP/rotor).
BLUESKY_TYPE = "M600"
_FT, _KT, _NM = 0.3048, 1852.0 / 3600.0, 1852.0


def _stamp(seconds: float) -> str:
    centis = int(round(seconds * 100))
    hours, rest = divmod(centis, 360000)
    minutes, rest = divmod(rest, 6000)
    return f"{hours:02d}:{minutes:02d}:{rest // 100:02d}.{rest % 100:02d}"


def _runs(placement):
    """Consecutive horizontal legs on one layer with no hover between them: ``(legs, modal start, modal end)``;
    a hover is a run of its own, ``((), modal arrival, modal departure)`` after the run it ends."""
    runs, current = [], []
    times = placement.times()
    hovers = placement.holds_s()                         # hovers and sync holds
    for k, (leg, (entry, exit_), hover) in enumerate(zip(placement.chosen.legs, times, hovers)):
        if leg.horizontal_m > 0 and leg.altitude_from_m == leg.altitude_to_m:
            if current and current[-1][0].altitude_to_m != leg.altitude_from_m:
                runs.append(current)
                current = []
            current.append((leg, entry.modal, exit_.modal))
            if hover:
                runs += [current, [((), exit_.modal, times[k + 1][0].modal)]]
                current = []
            continue
        if current:
            runs.append(current)
            current = []
    if current:
        runs.append(current)
    return [([leg for leg, _, _ in run if leg], run[0][1], run[-1][2]) for run in runs]


def bluesky_scenario(deconfliction) -> str:
    """The ``.scn`` text of every placed drone of ``deconfliction`` (see the module docstring)."""
    separation = deconfliction.settings.separation
    # CDMETHOD first: choosing a method makes a new detector with the default zone (5 NM, 1000 ft).
    lines = [(0.0, 0, "CDMETHOD STATEBASED"), (0.0, 0, "RESO OFF"),
             (0.0, 0, f"ZONER {separation.horizontal_m / _NM:.6f}"),
             (0.0, 0, f"ZONEDH {separation.vertical_m / _FT:.3f}")]
    for placement in deconfliction.placed:
        previous = None
        for number, (legs, start, end) in enumerate(_runs(placement), 1):
            name = f"{placement.request.id}-{number}".upper().replace(" ", "_")
            if not legs:                                      # a hover where the run before it ended
                (lat, lon), (lat_from, lon_from) = previous.track[-1], previous.track[-2]
                heading = GEOD.inv(lon_from, lat_from, lon, lat)[0] % 360.0
                lines.append((start, 2, f"CRE {name} {BLUESKY_TYPE} {lat:.7f} {lon:.7f} {heading:.1f} "
                                        f"{previous.altitude_to_m / _FT:.1f} 0.00"))
                lines.append((end, 1, f"DEL {name}"))
                continue
            previous = legs[-1]
            points = [legs[0].track[0]] + [p for leg in legs for p in leg.track[1:]]
            length = sum(leg.horizontal_m for leg in legs)
            speed_kt = length / max(end - start, 1e-9) / _KT
            altitude_ft = legs[0].altitude_from_m / _FT
            (lat0, lon0), (lat1, lon1) = points[0], points[1]
            heading = GEOD.inv(lon0, lat0, lon1, lat1)[0] % 360.0
            commands = [f"CRE {name} {BLUESKY_TYPE} {lat0:.7f} {lon0:.7f} {heading:.1f} {altitude_ft:.1f} "
                        f"{speed_kt:.2f}"]
            commands += [f"ADDWPT {name} {lat:.7f} {lon:.7f} {altitude_ft:.1f} {speed_kt:.2f}"
                         for lat, lon in points[1:]]
            commands += [f"LNAV {name} ON", f"VNAV {name} ON"]
            lines += [(start, 2, command) for command in commands]
            lines.append((end, 1, f"DEL {name}"))
    lines.sort(key=lambda line: (line[0], line[1]))    # a DEL before a CRE at one moment: where a hover starts
    if any(not math.isfinite(t) or t < 0 for t, _, _ in lines):
        raise ValueError("bluesky: a modal time is negative or not finite")
    return "".join(f"{_stamp(t)}>{command}\n" for t, _, command in lines)


def write_bluesky(deconfliction, path: str | os.PathLike[str]) -> Path:
    """Write :func:`bluesky_scenario` to ``path`` atomically."""
    return write_atomically(path, bluesky_scenario(deconfliction))
