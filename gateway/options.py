"""The gateway's defaults the command line shows: plain numbers, cheap to import (no pymavlink).

:mod:`gateway.protocol`, :mod:`gateway.waits`, :mod:`gateway.params`, :mod:`gateway.recovery` and
:mod:`gateway.home` take them from here, so that ``zsp upload --help`` names them without loading the dialect.
"""

__all__ = ["DEFAULT_REPLY_TIMEOUT_S", "DEFAULT_ITEM_TIMEOUT_S", "DEFAULT_RETRIES", "DISCOVERY_TIMEOUT_S",
           "PARAM_REPLY_S", "PARAM_STALL_S", "PARAM_RETRIES", "UPLOAD_RESTARTS", "HOME_OFFSET_M", "HOME_WAIT_S"]

#: Spec defaults (mavlink.io mission protocol "Timeouts and Retries"; QGC PlanManager.h).
DEFAULT_REPLY_TIMEOUT_S = 1.5
DEFAULT_ITEM_TIMEOUT_S = 0.25
DEFAULT_RETRIES = 5
#: How long to wait for a vehicle's first HEARTBEAT (it sends one a second).
DISCOVERY_TIMEOUT_S = 5.0
#: The parameter protocol's answer wait, list-stream silence and retries (MAVSDK's; see gateway.params).
PARAM_REPLY_S = 1.5
PARAM_STALL_S = 1.5
PARAM_RETRIES = 5
#: Whole uploads started again for a vehicle that restarted mid-upload.
UPLOAD_RESTARTS = 3
#: How far a vehicle may stand from its mission's takeoff point, in metres (gateway.home): about twice a
#: consumer GNSS receiver's horizontal error (u-blox M8: 2.5 m CEP), and half the default corridor
#: half-width (10 m, missions.settings), so that it takes off inside its corridor fence with room to spare.
HOME_OFFSET_M = 5.0
#: How long the gateway waits for a vehicle's home before it refuses it (a vehicle without a GPS fix has none).
HOME_WAIT_S = 10.0
