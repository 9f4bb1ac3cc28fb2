"""The simulated vehicles' clock: ``speedup`` times as fast as a given clock, paced as ArduPilot's SITL paces its own.

ArduPilot's SITL advances its vehicle's time one physics frame per step (``SIM_Aircraft.cpp``,
``Aircraft::time_advance``: ``time_now_us += frame_time_us``) and sleeps between steps to keep
``speedup`` times the wall clock (``Aircraft::sync_frame_time``), its sleep debt floored at −0.1 s: a SITL
kept from the CPU does not find its vehicle's time jumped ahead when it runs again, it catches up at most a
tenth of a second of wall time and is otherwise that much behind. A :class:`VehicleClock` does the same,
read by whoever reads it (the peers' pump, a ground station in the same process): the wall time since the
previous read counts ``speedup`` times, but at most ``catch_up_s`` of it. A process held off the CPU (a
loaded machine, a garbage collection, another thread holding the GIL) so loses that time for every reader
at once, as a SITL does, instead of its vehicles flying seconds of their time unseen. The default
``catch_up_s`` is smaller than SITL's tenth: SITL runs its catch-up frame by frame, sending as it goes,
where this clock's catch-up is one step, with nothing sent inside it. A reader must read it at least
every ``catch_up_s`` for it to keep its speed (the peer's pump wakes twice as often).

The vehicles' time is made by their own loop, as a SITL's is by its physics steps: while a thread drives
the clock (:meth:`VehicleClock.driving`, the peer's pump), only that thread's reads move it on. Another
reader (a ground station sharing the clock in the same process) sees it at most ``catch_up_s`` past the
driver's last read, so a pump kept from the CPU while the ground runs (the GIL, the scheduler on a loaded
machine) stops its vehicles' time for the ground too, instead of making its vehicles look seconds late to
their ground station. With no driver, every read moves it on.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Callable

__all__ = ["VehicleClock", "CATCH_UP_S"]

#: Wall seconds a read of a :class:`VehicleClock` counts at most (module docstring).
CATCH_UP_S = 0.02


class VehicleClock:
    """``base`` (s) ``speedup`` times as fast from now on, each read counting at most ``catch_up_s`` of
    ``base`` since the previous one (None: all of it, the plain product). Thread-safe: one clock can be
    shared by several peers and their ground station."""

    def __init__(self, speedup: float, base: Callable[[], float] = time.monotonic, *,
                 catch_up_s: float | None = CATCH_UP_S) -> None:
        self.speedup, self.catch_up_s, self._base = float(speedup), catch_up_s, base
        self._lock = threading.Lock()
        self._read = self._now = base()
        self._drivers: dict[int, int] = {}                  # thread id -> how many drive() it is inside

    def __call__(self) -> float:
        with self._lock:
            read = self._base()
            step = max(read - self._read, 0.0)
            if self.catch_up_s is not None:
                step = min(step, self.catch_up_s)
            if self._drivers and threading.get_ident() not in self._drivers:
                return self._now + self.speedup * step       # a reader while a driver runs: not moved on
            self._read, self._now = read, self._now + self.speedup * step
            return self._now

    @contextmanager
    def driving(self) -> Iterator[None]:
        """While inside, only this thread's reads (and other drivers') move the clock on (module docstring)."""
        me = threading.get_ident()
        with self._lock:
            self._drivers[me] = self._drivers.get(me, 0) + 1
        try:
            yield
        finally:
            with self._lock:
                self._drivers[me] -= 1
                if not self._drivers[me]:
                    del self._drivers[me]
