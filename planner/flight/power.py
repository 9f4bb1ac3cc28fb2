"""Electrical power of a multirotor in hover, climb, descent and level forward flight.

The model is Liu, Sengupta and Kurzhanskiy, "A power consumption model for multi-rotor small
unmanned aircraft systems", ICUAS 2017 (doi:10.1109/ICUAS.2017.7991310), derived from helicopter
momentum and blade-element theory and fitted to measured flights of a 3DR IRIS+. With ``W`` the
weight in newtons, ``v`` the vertical speed (climb > 0), ``V`` the airspeed and ``a`` the angle of
attack of the body:

* vertical flight (hover is ``v = 0``), induced plus profile power::

      P = k1 W (v/2 + sqrt((v/2)^2 + W / k2^2)) + c2 W^(3/2)

* level forward flight, induced plus profile power at thrust ``T``, plus parasite power::

      T = sqrt((W - c5 (V cos a)^2)^2 + (c4 V^2)^2)
      P = (c1 + c2) T^(3/2) + c4 V^3

with ``c1 = k1 / k2``; the paper's blade-drag terms c3 and c6 were estimated as zero. Every
function takes floats or numpy arrays (the flight model evaluates whole routes at once).

:func:`momentum_hover_power` is the ideal (momentum-theory) hover power Dorling et al. use in
"Vehicle Routing Problems for Drone Delivery", IEEE Trans. SMC: Systems 47(1), 2017, eq. (3):
``P = (m g)^(3/2) / sqrt(2 rho A)`` over the total disc area ``A``. No real rotor reaches it; the
ratio of it to Liu's induced power is the rotors' figure of merit, a plausibility check of a
type's constants (tests/test_power.py).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["PowerCoefficients", "LIU_2017_IRIS_PLUS", "GRAVITY", "SEA_LEVEL_DENSITY", "vertical_power",
           "hover_power", "forward_thrust", "forward_power", "forward_power_range", "momentum_hover_power"]

#: Standard gravity, m/s^2.
GRAVITY = 9.80665
#: ISA sea-level air density, kg/m^3.
SEA_LEVEL_DENSITY = 1.225


@dataclass(frozen=True, slots=True)
class PowerCoefficients:
    """The constants of Liu et al.'s model (SI units: W in N, speeds in m/s, power in W).

    ``k1`` (dimensionless) and ``k2`` ((kg/m)^1/2) scale the induced power, ``c2`` ((m/kg)^1/2) the
    profile power, ``c4`` (kg/m) the body drag, ``c5`` (kg/m) the body lift in forward flight;
    ``angle_of_attack_deg`` is the body's angle of attack in cruise.
    """

    k1: float
    k2: float
    c2: float
    c4: float
    c5: float
    angle_of_attack_deg: float = 10.0

    @property
    def c1(self) -> float:
        return self.k1 / self.k2

    def scaled(self, disc_area_ratio: float, frontal_area_ratio: float) -> PowerCoefficients:
        """The constants of a geometrically similar airframe.

        Momentum theory makes induced and profile power per ``W^(3/2)`` fall with the square root of
        the rotor disc area (``k2`` grows with it, ``c2`` falls with it); body drag and lift grow with
        the frontal area.
        """
        root = float(np.sqrt(disc_area_ratio))
        return PowerCoefficients(k1=self.k1, k2=self.k2 * root, c2=self.c2 / root, c4=self.c4 * frontal_area_ratio,
                                 c5=self.c5 * frontal_area_ratio, angle_of_attack_deg=self.angle_of_attack_deg)


#: Liu et al. (2017), the estimated parameters of their IRIS+ flights (their Table of estimates):
#: k1 = 0.8554, k2 = 0.3051 (kg/m)^1/2 (so c1 = 2.8037), c2 = 0.3177, c4 = 0.0296, c5 = 0.0279.
LIU_2017_IRIS_PLUS = PowerCoefficients(k1=0.8554, k2=0.3051, c2=0.3177, c4=0.0296, c5=0.0279)


def vertical_power(weight_n, climb_m_s, k: PowerCoefficients):
    """Power in vertical flight at ``climb_m_s`` (negative: descent; 0: hover)."""
    half = np.asarray(climb_m_s, dtype=float) / 2.0
    weight = np.asarray(weight_n, dtype=float)
    return k.k1 * weight * (half + np.sqrt(half * half + weight / (k.k2 * k.k2))) + k.c2 * weight ** 1.5


def hover_power(weight_n, k: PowerCoefficients):
    """Power in hover: ``(c1 + c2) W^(3/2)``."""
    return vertical_power(weight_n, 0.0, k)


def forward_thrust(weight_n, airspeed_m_s, k: PowerCoefficients):
    """Rotor thrust in level flight: weight less body lift, and body drag, added as vectors."""
    speed2 = np.asarray(airspeed_m_s, dtype=float) ** 2
    lift = k.c5 * speed2 * np.cos(np.radians(k.angle_of_attack_deg)) ** 2
    return np.hypot(np.asarray(weight_n, dtype=float) - lift, k.c4 * speed2)


def forward_power(weight_n, airspeed_m_s, k: PowerCoefficients):
    """Power in level forward flight at ``airspeed_m_s``."""
    speed = np.asarray(airspeed_m_s, dtype=float)
    return (k.c1 + k.c2) * forward_thrust(weight_n, speed, k) ** 1.5 + k.c4 * speed ** 3


def forward_power_range(weight_n, low_m_s, high_m_s, k: PowerCoefficients):
    """``(lowest, highest)`` forward-flight power over airspeeds in ``[low_m_s, high_m_s]``, exactly.

    The squared thrust is a convex quadratic in ``V^2`` (largest at an end of the range, smallest at
    its vertex clipped to the range) and the parasite term grows with ``V``, so the two terms are
    bounded separately: the sum of their bounds encloses every power in the range.
    """
    weight = np.asarray(weight_n, dtype=float)
    lo2, hi2 = np.asarray(low_m_s, dtype=float) ** 2, np.asarray(high_m_s, dtype=float) ** 2
    lift = k.c5 * np.cos(np.radians(k.angle_of_attack_deg)) ** 2

    def thrust2(u):
        return (weight - lift * u) ** 2 + (k.c4 * u) ** 2

    vertex = np.clip(weight * lift / (lift * lift + k.c4 * k.c4), lo2, hi2)
    t2_lo = thrust2(vertex)
    t2_hi = np.maximum(thrust2(lo2), thrust2(hi2))
    c = k.c1 + k.c2
    return c * t2_lo ** 0.75 + k.c4 * lo2 ** 1.5, c * t2_hi ** 0.75 + k.c4 * hi2 ** 1.5


def momentum_hover_power(mass_kg, rotors: int, rotor_radius_m: float, *, density: float = SEA_LEVEL_DENSITY,
                         gravity: float = GRAVITY):
    """Dorling et al.'s ideal hover power ``(m g)^(3/2) / sqrt(2 rho n pi r^2)`` in watts."""
    disc = rotors * np.pi * rotor_radius_m ** 2
    return (np.asarray(mass_kg, dtype=float) * gravity) ** 1.5 / np.sqrt(2.0 * density * disc)
