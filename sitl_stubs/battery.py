"""A simulated vehicle's battery, without I/O: what it has drawn, and the ``SYS_STATUS`` that reports it.

The pack holds ``capacity_wh`` and the vehicle draws ``power_w`` while it flies (from liftoff to
touchdown, as its :class:`sitl_stubs.flight.Flight` says), nothing on the ground (the few watts of a
landed autopilot are left out); the defaults are a 3DR IRIS+'s, 5.1 Ah at 11.1 V, drawing about what
the planner's power model gives it holding position (:func:`planner.flight.hover.holding_power_w`,
Liu et al. 2017's constants: 139 W). ``drain`` multiplies the draw: a worn pack holding less than
its label, or a vehicle working harder than planned (``FaultScript.battery_drain``).

What it reports (``SYS_STATUS``): ArduPilot ``GCS_MAVLINK::send_sys_status`` (libraries/GCS_MAVLink/
GCS_Common.cpp) sends ``battery.voltage() * 1000`` mV, ``current_amps() * 100`` cA and
``capacity_remaining_pct()`` (the consumed charge against ``BATT_CAPACITY``), in the ``EXT_STAT``
stream, so only when asked (``SRn_EXT_STAT`` 0 on Copter, or ``MAV_CMD_SET_MESSAGE_INTERVAL``); PX4
streams it at 1 Hz on a normal link (mavlink_main.cpp ``configure_streams_to_default``), from
``battery_status.remaining``. The voltage here sags linearly from full (4.2 V a cell) to empty
(3.5 V a cell, ``BATT_LOW_VOLT``'s neighbourhood) with the charge drawn.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

from gateway.messages import SysStatus
from sitl_stubs.errors import SimInputError

#: s, the step the draw is summed over between two reports.
STEP_S = 0.05
#: V per cell, full and empty; cells of the default 3S pack.
FULL_CELL_V, EMPTY_CELL_V, CELLS = 4.2, 3.5, 3


@dataclass(frozen=True)
class BatterySpec:
    """What a simulated pack holds (Wh) and what the vehicle draws from it in flight (W)."""

    capacity_wh: float = 56.61
    power_w: float = 139.0
    cells: int = CELLS

    def __post_init__(self) -> None:
        for name in ("capacity_wh", "power_w"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not (math.isfinite(value) and value > 0):
                raise SimInputError(f"battery {name}: {value!r} is not a positive number")
        if isinstance(self.cells, bool) or not isinstance(self.cells, int) or not 1 <= self.cells <= 14:
            raise SimInputError(f"battery cells: {self.cells!r} is not 1..14")


class Battery:
    """One vehicle's pack (module docstring). Not thread-safe: its owner calls it in time order."""

    def __init__(self, spec: BatterySpec = BatterySpec(), *, drain: float = 1.0) -> None:
        self.spec, self.drain = spec, float(drain)
        self.used_wh = 0.0
        self._until: float | None = None

    def update(self, now: float, flying: Callable[[float], bool]) -> None:
        """Draw from the last update to ``now``, at the flight's power wherever ``flying(t)``."""
        start = now if self._until is None else self._until
        if now > start:
            steps = max(1, math.ceil((now - start) / STEP_S))
            dt = (now - start) / steps
            airborne = sum(dt for k in range(steps) if flying(start + (k + 0.5) * dt))
            self.used_wh = min(self.used_wh + self.spec.power_w * self.drain * airborne / 3600.0, self.spec.capacity_wh)
        self._until = max(now, start)

    def status(self, flying_now: bool) -> SysStatus:
        """The ``SYS_STATUS`` it reports now."""
        left = 1.0 - self.used_wh / self.spec.capacity_wh
        volts = self.spec.cells * (EMPTY_CELL_V + (FULL_CELL_V - EMPTY_CELL_V) * left)
        amps = self.spec.power_w * self.drain / volts if flying_now else 0.0
        return SysStatus(round(volts * 1000), round(amps * 100), max(0, min(100, round(100 * left))))
