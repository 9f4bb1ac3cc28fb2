"""Where a simulated vehicle stands, and what it tells of it: ``HOME_POSITION`` and ``GLOBAL_POSITION_INT``.

Flight is not simulated: the vehicle stands at its home. It has a GPS fix, and so a home, from
``fix_at`` on (its peer's clock; a :class:`~sitl_stubs.faults.FaultScript` ``no_fix_s`` delays it, for
good when infinite). What each flavour sends, as its firmware does:

* ArduPilot. ``MAV_CMD_REQUEST_MESSAGE`` is ``ACCEPTED`` for both (libraries/GCS_MAVLink/GCS_Common.cpp
  ``handle_command_request_message``: ``send_message(id)``), but ``send_home_position`` sends nothing
  while ``!AP::ahrs().home_is_set()``, and ``send_global_position_int`` sends its last location, zeros
  before the first ("we send stale data"). When its home is set ``AP_AHRS::set_home`` sends one
  ``HOME_POSITION`` to every link unasked (``GCS_SEND_MESSAGE(MSG_HOME)``); neither is streamed unless
  asked (``SRn_POSITION``; seen on ArduCopter V4.7.0-dev SITL). ``HOME_POSITION.altitude`` is
  ``home.alt * 10``, millimetres.
* PX4. A request is ``ACCEPTED`` when the stream sent one, else ``DENIED``
  (src/modules/mavlink/mavlink_receiver.cpp ``handle_request_message_command``): streams/HOME_POSITION.hpp
  sends only a home with ``valid_hpos``, streams/GLOBAL_POSITION_INT.hpp only a published global
  position. With a fix both are streamed unasked on a normal link (``Behaviour.position_intervals_s``:
  mavlink_main.cpp ``configure_streams_to_default``, 0.5 Hz and 5 Hz).

The streams themselves run in :class:`sitl_stubs.launch.Launch` (its message intervals); this class
says what each message holds now.
"""

from __future__ import annotations

import math

from gateway.dialect import mavlink
from gateway.messages import GlobalPositionInt, HomePosition
from missions.items import Flavour, Home, degrees_to_e7

HOME_POSITION, GLOBAL_POSITION_INT = mavlink.MAVLINK_MSG_ID_HOME_POSITION, mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT
#: The messages this module answers.
POSITION_MESSAGES = frozenset({HOME_POSITION, GLOBAL_POSITION_INT})


class Position:
    """One vehicle's home and position (see the module docstring). Not thread-safe."""

    def __init__(self, flavour: Flavour, home: Home, *, boot: float = 0.0, fix_at: float = -math.inf) -> None:
        self.flavour, self.home, self._boot, self.fix_at = flavour, home, boot, fix_at
        # what an ArduPilot announces when its home is set (PX4 streams it); booted with a fix: nothing
        self._told_home = fix_at == -math.inf or flavour is not Flavour.ARDUPILOT

    def has_fix(self, now: float) -> bool:
        return now >= self.fix_at

    def message(self, msg_id: int, now: float) -> HomePosition | GlobalPositionInt | None:
        """The message of ``msg_id`` it sends now, or None when it sends none (no home; PX4 no position)."""
        fixed = self.has_fix(now)
        if msg_id == HOME_POSITION:
            return HomePosition(*self._e7(), int(round(self.home.alt * 1000))) if fixed else None
        if not fixed and self.flavour is not Flavour.ARDUPILOT:
            return None
        lat, lon = self._e7() if fixed else (0, 0)
        alt = int(round(self.home.alt * 1000)) if fixed else 0
        return GlobalPositionInt(int((now - self._boot) * 1000) % 2**32, lat, lon, alt, 0)

    def answer(self, msg_id: int, now: float) -> tuple[int, list]:
        """``(MAV_RESULT, messages)`` for ``MAV_CMD_REQUEST_MESSAGE`` of ``msg_id``."""
        sent = self.message(msg_id, now)
        if sent is None and self.flavour is not Flavour.ARDUPILOT:
            return mavlink.MAV_RESULT_DENIED, []
        return mavlink.MAV_RESULT_ACCEPTED, [] if sent is None else [sent]

    def next_deadline(self) -> float | None:
        """When its fix comes, if it has still to be announced (ArduPilot)."""
        return None if self._told_home or not math.isfinite(self.fix_at) else self.fix_at

    def on_timeout(self, now: float) -> list:
        """The ``HOME_POSITION`` an ArduPilot sends unasked when its home is set."""
        if self._told_home or not self.has_fix(now):
            return []
        self._told_home = True
        return [self.message(HOME_POSITION, now)] if self.flavour is Flavour.ARDUPILOT else []

    def _e7(self) -> tuple[int, int]:
        return degrees_to_e7(self.home.lat), degrees_to_e7(self.home.lon)
