"""A BlueSky scenario (``.scn``) of a fleet plan at its modal times, with conflict detection at our minima.

BlueSky (TU Delft's open air traffic simulator) flies aircraft along waypoints and its state-based
conflict detection counts losses of separation: horizontal distance below ``ZONER`` (nautical miles)
while the altitude difference is below ``ZONEDH`` (feet), see ``bluesky/traffic/asas/statebased.py``.
The file sets those to the plan's separation minima (rounded down, and the vertical one by as much as
the altitudes' rounding may bring two layers closer: drones on layers exactly the minimum apart are on
separate levels, and BlueSky, whose loss is ``|dalt| < hpz``, sees them apart), no resolution (``RESO OFF``: we check, it must
not fix), speeds never Mach numbers (``CASMACHTHR 0``, BlueSky's setting for drones: by default it
reads any speed below 2 m/s as a Mach number), and then, for every placed drone, every *run* of
consecutive airway legs on one layer:

* ``CRE`` a DJI Matrice 600 (``M600``, OpenAP rotorcraft) at the run's first node at its modal entry
  time, heading to the next vertex, at the layer altitude and its first leg's modal speed;
* ``ADDWPT`` every further vertex of the run's tracks, each with the modal speed of the leg it is on
  (a leg's length over its modal duration: the plan's ArduCopter times, slow where the autopilot
  slows), ending at the run's last node with a stop (``AT`` it ``SPD 0``): the drone lands or changes
  layer there, so one early waits there instead of flying on; then ``LNAV``/``VNAV`` on;
* ``DEL`` at the run's modal exit time.

A planned hover ends the run before it; the drone hovering is an aircraft of its own, created at the
node at its modal arrival, heading as it arrived, at speed 0 (OpenAP's rotorcraft may fly from
``v_min`` up, -20 m/s unless their envelope says otherwise: ``traffic/performance/openap/coeff.py``),
without a route, and deleted at its modal departure, when the next run starts there.

BlueSky flies its own dynamics between the waypoints (``traffic/autopilot.py``, OpenAP's M600:
3.5 m/s² along track, fly-by turns at a 25° bank, a new speed reached at the waypoint it starts at), so
it keeps the plan's node times only approximately (docs/deconfliction.md, "BlueSky check").
Vertical legs (takeoff, landing, connectors) are not flown by BlueSky: a drone changing layer ends one
run and starts the next at the modal times of the plan. Altitudes are metres above the ground, written
in feet; speeds in knots of calibrated airspeed, the ground speed in still ISA air at the layer's
altitude (BlueSky's atmosphere).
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
#: The ISA troposphere BlueSky's atmosphere is (``tools/aero.py``): sea-level temperature, lapse rate, gas constant.
_ISA_T0_K, _ISA_LAPSE_K_PER_M, _ISA_R, _G = 288.15, -0.0065, 287.05287, 9.80665
#: BlueSky reads a typed speed between 0.1 and 1 as a Mach number (``tools/misc.py txt2spd``): a leg
#: flown slower on average than 1 kt (0.5 m/s) is written at 1 kt.
_SLOWEST_KT = 1.0
#: The speed after a run's last waypoint: the drone stops there (to land or change layer) instead of
#: flying on when early; BlueSky takes a waypoint speed of 0 as none (``route.py addwptStack``), so the
#: slowest it reads, which it decelerates to before the waypoint.
_STOP_KT = 0.01
#: Altitudes are written in feet to this many decimals (1e-4 ft, 0.03 mm); the vertical zone is the
#: minimum less twice that, rounded down, so the rounding of two altitudes never brings layers the
#: minimum apart inside it.
_ALTITUDE_DECIMALS = 4


def _feet(altitude_m: float) -> str:
    return f"{altitude_m / _FT:.{_ALTITUDE_DECIMALS}f}"


def _down(value: float, decimals: int) -> str:
    """``value`` rounded down to ``decimals`` decimals: a zone never wider than the minimum it stands for."""
    return f"{math.floor(value * 10 ** decimals) / 10 ** decimals:.{decimals}f}"


def _stamp(seconds: float) -> str:
    centis = int(round(seconds * 100))
    hours, rest = divmod(centis, 360000)
    minutes, rest = divmod(rest, 6000)
    return f"{hours:02d}:{minutes:02d}:{rest // 100:02d}.{rest % 100:02d}"


def _runs(placement):
    """Consecutive horizontal legs on one layer with no hover between them, each leg with its modal entry
    and exit times; a hover is a run of its own, ``[((), modal arrival, modal departure)]`` after the run it ends."""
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
    return runs


def _cas_kt(ground_speed_ms: float, altitude_m: float) -> float:
    """The calibrated airspeed (kt) at which BlueSky flies ``ground_speed_ms`` in still ISA air at
    ``altitude_m``: it takes CAS and flies TAS = CAS sqrt(rho0 / rho) (0.5 % faster at 100 m, 1.2 % at
    250 m, ``tools/aero.py vcas2tas``); at a drone's Mach (below 0.06) CAS is EAS to 1e-4."""
    temperature = _ISA_T0_K + _ISA_LAPSE_K_PER_M * altitude_m
    density_ratio = (temperature / _ISA_T0_K) ** (-_G / (_ISA_LAPSE_K_PER_M * _ISA_R) - 1.0)
    return max(ground_speed_ms * math.sqrt(density_ratio) / _KT, _SLOWEST_KT)


def _run_commands(name: str, run) -> list[str]:
    """``CRE`` at the run's first node at its first leg's modal speed, then ``ADDWPT`` each further vertex
    with the modal speed of the leg after it (BlueSky's waypoint speeds are *from* speeds, flown once
    the waypoint is passed, ``autopilot.py wppassingcheck``), then ``LNAV``/``VNAV`` on.

    The first waypoint is a vertex halfway along the first segment without a speed (the created speed
    holds to it): BlueSky's ``DIRECT`` to the active waypoint reads its speed as a Mach number when below
    2 m/s whatever ``CASMACHTHR`` says (``route.py direct``), and every ``ADDWPT`` calls it on the first."""
    legs = [leg for leg, _, _ in run]
    altitude_m = legs[0].altitude_from_m
    speeds = [_cas_kt(leg.horizontal_m / max(exit_ - entry, 1e-9), altitude_m) for leg, entry, exit_ in run]
    speeds.append(_STOP_KT)                                   # the run's end: it stops there, to land or climb
    points = [(lat, lon, speeds[k + 1] if i == len(leg.track) - 1 else speeds[k])
              for k, leg in enumerate(legs) for i, (lat, lon) in enumerate(leg.track) if i > 0]
    (lat0, lon0), (lat1, lon1, _) = legs[0].track[0], points[0]
    heading, _, length = GEOD.inv(lon0, lat0, lon1, lat1)
    lon_half, lat_half, _ = GEOD.fwd(lon0, lat0, heading, length / 2)
    altitude = _feet(altitude_m)
    commands = [f"CRE {name} {BLUESKY_TYPE} {lat0:.7f} {lon0:.7f} {heading % 360.0:.1f} {altitude} "
                f"{speeds[0]:.2f}", f"ADDWPT {name} {lat_half:.7f} {lon_half:.7f} {altitude}"]
    commands += [f"ADDWPT {name} {lat:.7f} {lon:.7f} {altitude} {speed:.2f}" for lat, lon, speed in points]
    # BlueSky names a lat/lon waypoint by the aircraft and its number (route.py get_available_name).
    commands.append(f"{name} AT {name}{len(points) + 1:03d} DO SPD {name} 0")
    return commands + [f"LNAV {name} ON", f"VNAV {name} ON"]


def bluesky_scenario(deconfliction) -> str:
    """The ``.scn`` text of every placed drone of ``deconfliction`` (see the module docstring)."""
    separation = deconfliction.settings.separation
    # CDMETHOD first: choosing a method makes a new detector with the default zone (5 NM, 1000 ft).
    lines = [(0.0, 0, "CDMETHOD STATEBASED"), (0.0, 0, "RESO OFF"),
             (0.0, 0, f"ZONER {_down(separation.horizontal_m / _NM, 6)}"),
             (0.0, 0, f"ZONEDH {_down(separation.vertical_m / _FT - 2 * 10 ** -_ALTITUDE_DECIMALS, _ALTITUDE_DECIMALS)}"),
             (0.0, 0, "CASMACHTHR 0")]                # speeds are CAS, never Mach (BlueSky's drone setting)
    for placement in deconfliction.placed:
        previous = None
        for number, run in enumerate(_runs(placement), 1):
            name = f"{placement.request.id}-{number}".upper().replace(" ", "_")
            start, end = run[0][1], run[-1][2]
            if not run[0][0]:                                 # a hover where the run before it ended
                (lat, lon), (lat_from, lon_from) = previous.track[-1], previous.track[-2]
                heading = GEOD.inv(lon_from, lat_from, lon, lat)[0] % 360.0
                lines.append((start, 2, f"CRE {name} {BLUESKY_TYPE} {lat:.7f} {lon:.7f} {heading:.1f} "
                                        f"{_feet(previous.altitude_to_m)} 0.00"))
                lines.append((end, 1, f"DEL {name}"))
                continue
            previous = run[-1][0]
            lines += [(start, 2, command) for command in _run_commands(name, run)]
            lines.append((end, 1, f"DEL {name}"))
    lines.sort(key=lambda line: (line[0], line[1]))    # a DEL before a CRE at one moment: where a hover starts
    if any(not math.isfinite(t) or t < 0 for t, _, _ in lines):
        raise ValueError("bluesky: a modal time is negative or not finite")
    return "".join(f"{_stamp(t)}>{command}\n" for t, _, command in lines)


def write_bluesky(deconfliction, path: str | os.PathLike[str]) -> Path:
    """Write :func:`bluesky_scenario` to ``path`` atomically."""
    return write_atomically(path, bluesky_scenario(deconfliction))
