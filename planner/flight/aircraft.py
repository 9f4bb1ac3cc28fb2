"""Aircraft types: masses, battery, speeds and power-model constants, validated against physics.

An :class:`Aircraft` is what the flight model (:mod:`planner.flight.model`) needs to turn a 3-D route into
a fuzzy duration and a fuzzy energy. Two types are bundled (:data:`BUNDLED`), every number with its
source; :data:`DEFAULT_AIRCRAFT` is the type of a drone that names none.

Bundled types
-------------
``iris-plus`` — the 3DR IRIS+ quadcopter, the airframe Liu et al. (2017) measured and fitted their
power model to, so its constants are theirs (:data:`planner.flight.power.LIU_2017_IRIS_PLUS`).

* 1.282 kg with battery, 0.4 kg maximum payload, 3S 5100 mAh LiPo (11.1 V nominal: 56.6 Wh), four
  9.5-inch propellers, 550 mm motor to motor: 3D Robotics, *IRIS+ Operation Manual* (2014), specs.
* IRIS+ flies ArduCopter, whose defaults give the mission speeds: cruise 10 m/s (``WPNAV_SPEED``
  1000 cm/s), climb 2.5 m/s and descent 1.5 m/s (``WPNAV_SPEED_UP`` 250, ``WPNAV_SPEED_DN`` 150 cm/s),
  libraries/AC_WPNav/AC_WPNav.cpp; landing at 0.5 m/s below 10 m (``LAND_SPEED`` 50 cm/s,
  ``LAND_ALT_LOW`` 1000 cm), ArduCopter/mode.cpp ``Mode::land_run_vertical_control``.
* maximum airspeed 20 m/s: the upper end of ``WPNAV_SPEED``'s range (2000 cm/s); 3DR publish none.

``m210`` — a 4.6 kg delivery-class quadcopter, the DJI Matrice 210 with two TB55 batteries:

* 4.57 kg with batteries, 6.14 kg maximum takeoff mass, TB55 7660 mAh at 22.8 V = 174.6 Wh each
  (two: 349.2 Wh), maximum ascent 5 m/s and descent 3 m/s, maximum speed 17 m/s (P-mode), 17-inch
  propellers (1760S), 643 mm diagonal wheelbase, hover 38 min without and 24 min with full payload:
  DJI, *Matrice 200 Series User Manual* v1.0 (2017) and dji.com Matrice 200 specs.
* power constants: Liu's IRIS+ constants scaled to the M210 as a geometrically similar airframe
  (:meth:`planner.flight.power.PowerCoefficients.scaled`): rotor disc area by (17 / 9.5)^2, frontal area
  by (643 / 550)^2. The scaled model gives 40.0 min hover without and 25.7 min with full payload on
  349.2 Wh, within 8 % of DJI's 38 and 24 min (tests/test_aircraft.py keeps it so).
* mission speeds: cruise 10 m/s, climb 3 m/s and descent 2 m/s (below DJI's maxima, as an
  operator would fly a loaded aircraft), landing at 0.5 m/s below 10 m as above.

Both keep a 20 % battery reserve (``reserve_fraction``): an operating policy, not a published figure.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

from planner.errors import FlightModelError
from planner.flight.options import FIRMWARES
from planner.flight.power import GRAVITY, LIU_2017_IRIS_PLUS, PowerCoefficients

__all__ = ["Aircraft", "BUNDLED", "DEFAULT_AIRCRAFT", "IRIS_PLUS", "M210"]

_INCH = 0.0254


@dataclass(frozen=True, slots=True)
class Aircraft:
    """A multirotor type; masses in kg, energy in Wh, speeds in m/s, heights in m.

    ``cruise_speed_m_s`` is the commanded ground speed on airways; ``layer_speeds_m_s`` overrides it
    per layer name (a dict or ``(layer, speed)`` pairs; the mission sends ``DO_CHANGE_SPEED`` where it changes). ``max_speed_m_s`` is
    the highest airspeed the aircraft holds (against a headwind it slows over ground). Landing
    descends at ``descent_rate_m_s`` down to ``land_alt_low_m``, then at ``land_speed_m_s``.
    ``firmware`` is the autopilot it flies (:data:`~planner.flight.options.FIRMWARES`: ``arducopter``, ``px4``),
    whose model times its missions when ``flight.times`` is ``autopilot``; ``autopilot`` holds ``(name,
    value)`` pairs of the vehicle's own navigation parameters in that firmware's names (``WPNAV_ACCEL``,
    ``WPNAV_RADIUS``, ... or ``MPC_ACC_HOR``, ``NAV_ACC_RAD``, ... as ``zsp params`` reads them) for the
    times of :mod:`planner.flight.flown`; the firmware's defaults stand for those it does not give.
    """

    name: str
    empty_mass_kg: float
    battery_wh: float
    max_speed_m_s: float
    climb_rate_m_s: float
    descent_rate_m_s: float
    power: PowerCoefficients
    payload_kg: float = 0.0
    max_takeoff_mass_kg: float | None = None
    reserve_fraction: float = 0.2
    cruise_speed_m_s: float = 10.0
    layer_speeds_m_s: tuple[tuple[str, float], ...] = ()
    land_speed_m_s: float = 0.5
    land_alt_low_m: float = 10.0
    rotors: int = 4
    rotor_radius_m: float | None = None
    autopilot: tuple[tuple[str, float], ...] = ()
    firmware: str = "arducopter"

    def __post_init__(self) -> None:
        if self.firmware not in FIRMWARES:
            raise FlightModelError(f"aircraft {self.name!r}: firmware must be one of {list(FIRMWARES)}, "
                                   f"got {self.firmware!r}")
        if isinstance(self.layer_speeds_m_s, Mapping):           # a dict is accepted; kept hashable
            object.__setattr__(self, "layer_speeds_m_s", tuple(self.layer_speeds_m_s.items()))
        if isinstance(self.autopilot, Mapping):
            object.__setattr__(self, "autopilot", tuple(sorted(self.autopilot.items())))
        for name in ("empty_mass_kg", "battery_wh", "max_speed_m_s", "climb_rate_m_s", "descent_rate_m_s",
                     "cruise_speed_m_s", "land_speed_m_s"):
            _check(self, name, getattr(self, name), positive=True)
        for name in ("payload_kg", "land_alt_low_m"):
            _check(self, name, getattr(self, name), positive=False)
        _check(self, "reserve_fraction", self.reserve_fraction, positive=False)
        if self.reserve_fraction >= 1:
            raise FlightModelError(f"aircraft {self.name!r}: reserve_fraction must be below 1, got {self.reserve_fraction!r}")
        if self.max_takeoff_mass_kg is not None:
            _check(self, "max_takeoff_mass_kg", self.max_takeoff_mass_kg, positive=True)
            if self.mass_kg > self.max_takeoff_mass_kg:
                raise FlightModelError(
                    f"aircraft {self.name!r}: empty mass {self.empty_mass_kg:g} kg + payload {self.payload_kg:g} kg "
                    f"exceeds the maximum takeoff mass {self.max_takeoff_mass_kg:g} kg")
        for layer, speed in self.layer_speeds_m_s:
            _check(self, f"layer_speeds_m_s[{layer!r}]", speed, positive=True)
        for layer, speed in [(None, self.cruise_speed_m_s), *self.layer_speeds_m_s]:
            if speed > self.max_speed_m_s:
                where = "cruise_speed_m_s" if layer is None else f"layer_speeds_m_s[{layer!r}]"
                raise FlightModelError(f"aircraft {self.name!r}: {where} {speed:g} m/s is above max_speed_m_s "
                                       f"{self.max_speed_m_s:g} m/s")
        for name in ("k1", "k2", "c2", "c4", "c5"):
            _check(self, f"power.{name}", getattr(self.power, name), positive=name in ("k1", "k2"))
        if not 0 <= self.power.angle_of_attack_deg < 90:
            raise FlightModelError(f"aircraft {self.name!r}: power.angle_of_attack_deg must be in [0, 90), "
                                   f"got {self.power.angle_of_attack_deg!r}")
        if isinstance(self.rotors, bool) or not isinstance(self.rotors, int) or self.rotors < 1:
            raise FlightModelError(f"aircraft {self.name!r}: rotors must be an integer >= 1, got {self.rotors!r}")
        if self.rotor_radius_m is not None:
            _check(self, "rotor_radius_m", self.rotor_radius_m, positive=True)

    @property
    def mass_kg(self) -> float:
        """Takeoff mass: empty (with battery) plus payload."""
        return self.empty_mass_kg + self.payload_kg

    @property
    def weight_n(self) -> float:
        return self.mass_kg * GRAVITY

    @property
    def usable_wh(self) -> float:
        """The energy a route may use: the battery less its reserve (the capacity C of Poss/Nec)."""
        return self.battery_wh * (1.0 - self.reserve_fraction)

    def cruise_speed(self, layer: str) -> float:
        """The commanded ground speed on ``layer``'s airways."""
        return dict(self.layer_speeds_m_s).get(layer, self.cruise_speed_m_s)


def _check(aircraft: Aircraft, name: str, value: object, *, positive: bool) -> None:
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    if not ok or value < 0 or (positive and value == 0):
        raise FlightModelError(f"aircraft {aircraft.name!r}: {name} must be a number {'> 0' if positive else '>= 0'}, "
                               f"got {value!r}")


IRIS_PLUS = Aircraft(
    name="iris-plus", empty_mass_kg=1.282, max_takeoff_mass_kg=1.282 + 0.4, battery_wh=11.1 * 5.1,
    cruise_speed_m_s=10.0, max_speed_m_s=20.0, climb_rate_m_s=2.5, descent_rate_m_s=1.5,
    land_speed_m_s=0.5, land_alt_low_m=10.0, power=LIU_2017_IRIS_PLUS, rotors=4, rotor_radius_m=9.5 * _INCH / 2,
)

M210 = Aircraft(
    name="m210", empty_mass_kg=4.57, max_takeoff_mass_kg=6.14, battery_wh=2 * 174.6,
    cruise_speed_m_s=10.0, max_speed_m_s=17.0, climb_rate_m_s=3.0, descent_rate_m_s=2.0,
    land_speed_m_s=0.5, land_alt_low_m=10.0,
    power=LIU_2017_IRIS_PLUS.scaled(disc_area_ratio=(17 / 9.5) ** 2, frontal_area_ratio=(643 / 550) ** 2),
    rotors=4, rotor_radius_m=17 * _INCH / 2,
)

#: The bundled types by name.
BUNDLED: dict[str, Aircraft] = {a.name: a for a in (IRIS_PLUS, M210)}
#: The type of a drone that names none.
DEFAULT_AIRCRAFT = IRIS_PLUS.name
