"""A telemetry monitor for the real ArduCopter SITL of :mod:`sitl_stubs.ardupilot_sitl`.

A second ground connection (pymavlink) beside the one ``zsp`` uploads on, read by a thread of its
own: it keeps the vehicle's clock, state and timed events for the real-firmware tier and
``scripts/fly_sitl.py``. It is not in ``ardupilot_sitl`` because that file also runs as the SITL's
relay, a script of the standard library only.
"""

from __future__ import annotations

import contextlib
import math
import threading
import time
from collections.abc import Callable, Mapping
from typing import Any

from pymavlink import mavutil

from gateway import dialect
from gateway.dialect import mavlink

__all__ = ["GCS", "Monitor"]

#: The monitor's MAVLink system and component: a ground station's.
GCS = (255, mavlink.MAV_COMP_ID_MISSIONPLANNER)


class Monitor:
    """A ground connection to vehicle ``system`` at ``url``, its telemetry read by a thread.

    Under ``lock`` (a condition, notified at every message): the vehicle's clock ``boot_ms`` (the
    newest ``time_boot_ms`` heard), its state (``armed``, ``mode``, ``mission_current``,
    ``landed_state``, ``prearm_ok``, ``fence``), timed records (``arming``, ``modes``,
    ``current_steps``, ``reached``, ``landed``, ``statustext``, ``track``; each entry's first value is
    the boot ms, but ``reached``'s ``(seq, boot ms)``), its UTC clock (``system_time``: the newest
    ``SYSTEM_TIME`` with a time, its boot ms and UTC µs read together; :meth:`utc`), the COMMAND_ACKs,
    MISSION_ACKs and MISSION_COUNTs,
    parameters read and the firmware version. It sends a HEARTBEAT every second, which also tells the relay where it is.
    """

    def __init__(self, url: str, system: int) -> None:
        self.system = system
        self.conn = mavutil.mavlink_connection(url, source_system=GCS[0], source_component=GCS[1])
        self.conn.mav = dialect.new_mav(*GCS, file=self.conn)
        self.lock = threading.Condition()
        self.boot_ms = 0
        self.messages = 0
        self.heard_heartbeat = False
        self.armed: bool | None = None
        self.mode: int | None = None                     # ArduCopter's custom mode (Mode::Number)
        self.prearm_ok = False
        self.landed_state: int | None = None
        self.mission_current: int | None = None
        self.fence: tuple[int, int, int] | None = None   # FENCE_STATUS breach status, count, time (boot ms)
        self.system_time: tuple[int, int] | None = None  # (boot ms, UTC µs) of the newest SYSTEM_TIME with a time
        self.arming: list[tuple[int, bool]] = []
        self.modes: list[tuple[int, int]] = []
        self.current_steps: list[tuple[int, int]] = []   # (new current seq, boot ms)
        self.reached: list[tuple[int, int]] = []         # (seq, boot ms)
        self.landed: list[tuple[int, int]] = []
        self.statustext: list[tuple[int, int, str]] = []  # (boot ms, severity, text)
        self.track: list[tuple[int, float, float, float, float]] = []   # (boot ms, lat, lon, m above home, m/s)
        self.acks: list[tuple[int, int]] = []            # (command, result)
        self.mission_acks: list[int] = []                # MISSION_ACK types
        self.mission_counts: list[int] = []              # MISSION_COUNT counts
        self.params: dict[str, float] = {}
        self.version: dict[str, Any] = {}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._read, name=f"monitor-{system}", daemon=True)
        self._thread.start()

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5)
        self.conn.close()

    def _read(self) -> None:
        beat = 0.0
        while not self._stop.is_set():
            if time.monotonic() - beat >= 1.0:
                beat = time.monotonic()
                with contextlib.suppress(OSError):
                    self.conn.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            try:
                msg = self.conn.recv_match(blocking=True, timeout=0.2)
            except (OSError, ValueError):
                continue
            if msg is None or msg.get_srcSystem() != self.system:
                continue
            with self.lock:
                self._note(msg)
                self.lock.notify_all()

    def _note(self, msg: Any) -> None:
        self.messages += 1
        kind = msg.get_type()
        stamp = getattr(msg, "time_boot_ms", None)
        if isinstance(stamp, int) and stamp > self.boot_ms:
            self.boot_ms = stamp
        t = self.boot_ms
        if kind == "HEARTBEAT":
            if msg.get_srcComponent() != mavlink.MAV_COMP_ID_AUTOPILOT1:
                return
            self.heard_heartbeat = True
            armed = bool(msg.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
            if armed != self.armed:
                self.armed = armed
                self.arming.append((t, armed))
            if msg.custom_mode != self.mode:
                self.mode = msg.custom_mode
                self.modes.append((t, msg.custom_mode))
        elif kind == "GLOBAL_POSITION_INT":
            self.track.append((msg.time_boot_ms, msg.lat / 1e7, msg.lon / 1e7, msg.relative_alt / 1000.0,
                               math.hypot(msg.vx, msg.vy) / 100.0))
        elif kind == "MISSION_ITEM_REACHED":
            self.reached.append((msg.seq, t))
        elif kind == "MISSION_CURRENT":
            if msg.seq != self.mission_current:
                self.mission_current = msg.seq
                self.current_steps.append((msg.seq, t))
        elif kind == "SYSTEM_TIME":
            if msg.time_unix_usec:
                self.system_time = (msg.time_boot_ms, msg.time_unix_usec)
        elif kind == "SYS_STATUS":
            self.prearm_ok = bool(msg.onboard_control_sensors_health & mavlink.MAV_SYS_STATUS_PREARM_CHECK)
        elif kind == "EXTENDED_SYS_STATE":
            if msg.landed_state != self.landed_state:
                self.landed_state = msg.landed_state
                self.landed.append((t, msg.landed_state))
        elif kind == "FENCE_STATUS":
            self.fence = (msg.breach_status, msg.breach_count, msg.breach_time)
        elif kind == "STATUSTEXT":
            self.statustext.append((t, msg.severity, msg.text))
        elif kind == "COMMAND_ACK":
            self.acks.append((msg.command, msg.result))
        elif kind == "MISSION_ACK":
            self.mission_acks.append(msg.type)
        elif kind == "MISSION_COUNT":
            self.mission_counts.append(msg.count)
        elif kind == "PARAM_VALUE":
            self.params[msg.param_id] = msg.param_value
        elif kind == "AUTOPILOT_VERSION":
            v = msg.flight_sw_version
            self.version = {"flight_sw_version": f"{v >> 24 & 0xFF}.{v >> 16 & 0xFF}.{v >> 8 & 0xFF}",
                            "release_type": v & 0xFF,
                            "git": bytes(msg.flight_custom_version).rstrip(b"\0").decode("ascii", "replace")}

    def utc(self, boot_ms: int | None = None) -> float | None:
        """The vehicle's UTC (s) at its boot time ``boot_ms`` (None: the newest heard), from its newest
        SYSTEM_TIME: None before it told one."""
        with self.lock:
            if self.system_time is None:
                return None
            at, usec = self.system_time
            return usec / 1e6 + ((self.boot_ms if boot_ms is None else boot_ms) - at) / 1000.0

    def wait(self, what: Callable[[], bool], *, vehicle_s: float | None = None, wall_s: float) -> bool:
        """Wait until ``what()`` holds (True), ``vehicle_s`` of the vehicle's clock or ``wall_s`` pass (False)."""
        wall_end = time.monotonic() + wall_s
        with self.lock:
            vehicle_end = None if vehicle_s is None else self.boot_ms + vehicle_s * 1000.0
            while not what():
                if time.monotonic() >= wall_end or (vehicle_end is not None and self.boot_ms >= vehicle_end):
                    return False
                self.lock.wait(timeout=0.2)
            return True

    def command(self, command: int, *params: float, wall_s: float = 3.0, tries: int = 3) -> int | None:
        """Send COMMAND_LONG ``command`` and return its ACK's result (None when none came)."""
        params = (list(params) + [0.0] * 7)[:7]
        for attempt in range(tries):
            with self.lock:
                seen = len(self.acks)
            self.conn.mav.command_long_send(self.system, mavlink.MAV_COMP_ID_AUTOPILOT1, command, attempt, *params)
            result: list[int] = []

            def acked() -> bool:
                result[:] = [r for c, r in self.acks[seen:] if c == command][:1]
                return bool(result)

            if self.wait(acked, wall_s=wall_s):
                return result[0]
        return None

    def set_rates(self, rates: Mapping[int, float]) -> None:
        """Ask for each message id at its rate (Hz of the vehicle's clock): MAV_CMD_SET_MESSAGE_INTERVAL."""
        for message, hz in rates.items():
            self.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, message, 1e6 / hz)

    def param(self, name: str, tries: int = 5) -> float:
        """The vehicle's parameter ``name``, read now (PARAM_REQUEST_READ, 2 s a try)."""
        with self.lock:
            self.params.pop(name, None)
        for _ in range(tries):
            self.conn.mav.param_request_read_send(self.system, mavlink.MAV_COMP_ID_AUTOPILOT1, name.encode(), -1)
            if self.wait(lambda: name in self.params, wall_s=2.0):
                return self.params[name]
        raise TimeoutError(f"no PARAM_VALUE for {name}")
