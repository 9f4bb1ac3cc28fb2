"""The vehicle side of the MAVLink parameter protocol, per flavour, without I/O.

A :class:`ParamServer` holds one autopilot's parameter table and answers
``PARAM_REQUEST_LIST``, ``PARAM_REQUEST_READ`` and ``PARAM_SET`` the way its firmware
does; it takes decoded messages (:mod:`gateway.messages`) and ``now`` and returns the
messages to send, and streams the list from ``on_timeout`` (``next_deadline`` says when).
It encodes values on its own, as the firmware does, not with the ground side's codec.

ArduPilot (``libraries/GCS_MAVLink/GCS_Param.cpp``, ``libraries/AP_Param/AP_Param.cpp``):

* values travel C-cast: ``queued_param_send`` sends ``AP_Param::cast_to_float`` of an
  integer, ``handle_param_set`` ignores ``param_type`` and stores the float through
  ``AP_Param::set_float`` (NaN and infinity ignored; integers get ±0.01 and are
  constrained to their type, then truncated by the C conversion);
* the list streams ``param_count``/``param_index`` in table order, at most 5 per pass on a
  link without flow control (``queued_param_send``); a new request restarts it
  (``handle_param_request_list``);
* a read answers with the index it was asked by, -1 (65535) for a read by name
  (``param_io_timer`` copies ``req.param_index``); an unknown name or index: no answer;
* a set of an unknown name: no answer (``handle_param_set`` returns); else the new value
  goes out with index -1 (``AP_Param::save_sync`` -> ``GCS::send_parameter_value``).

PX4 (``src/modules/mavlink/mavlink_parameters.cpp``, ``MavlinkParametersManager``):

* ``INT32`` and ``FLOAT`` only; an ``INT32`` is ``memcpy``d into the float (byte-wise);
* the list starts with ``_HASH_CHECK`` (``UINT32``, index -1, the hash of the table), then
  every parameter, up to 20 per pass on UDP (``send``); a request during the stream
  restarts it without the hash; ``PARAM_SET _HASH_CHECK`` stops it;
* read and set of an unknown name or index answer ``PARAM_ERROR``
  ``MAV_PARAM_ERROR_DOES_NOT_EXIST``; a set whose ``param_type`` is not the stored type is
  dropped (``PX4_ERR``, no answer); a set or read answers with the real index (``send_param``).

The tables hold real parameters with their firmware types and defaults (sources in
:data:`ARDUPILOT_TABLE_SOURCES` and :data:`PX4_TABLE_SOURCES`): the fence and failsafe-return
parameters the gateway reads and sets (:mod:`gateway.fence`), the navigation parameters the simulated
vehicle flies with (:class:`planner.flight.autopilot.NavParameters`' waypoint and landing ones, all of
:class:`planner.flight.px4.Px4Parameters`), among them those a mission's times assume and the upload sets
(:mod:`planner.flight.vehicle`), and a realistic neighbourhood of others.
"""

from __future__ import annotations

import math
import struct
import zlib
from dataclasses import dataclass
from typing import Union

from gateway.messages import (Address, ParamError, ParamErrorMessage, ParamRequestList, ParamRequestRead,
                              ParamSet, ParamType, ParamValue)
from missions.items import Flavour

Value = Union[int, float]
#: The messages a ParamServer answers (the peer hands it these).
PARAM_MESSAGES = (ParamRequestList, ParamRequestRead, ParamSet)
NO_INDEX = 0xFFFF
HASH_CHECK = "_HASH_CHECK"


@dataclass(frozen=True, slots=True)
class ParamSpec:
    """One parameter of a firmware's table: name, ``MAV_PARAM_TYPE``, default."""

    name: str
    type: ParamType
    default: Value


I8, I16, I32, F = ParamType.INT8, ParamType.INT16, ParamType.INT32, ParamType.REAL32

ARDUPILOT_TABLE_SOURCES = (
    "ArduCopter/Parameters.cpp (Copter::var_info, ParametersG2::var_info; types in Parameters.h, symbolic "
    "defaults in config.h and defines.h: MAV_SYSTEM_ID 1, RTL_ALT 1500, RTL_ALT_FINAL 0, GPS_HDOP_GOOD_DEFAULT 140, "
    "WP_YAW_BEHAVIOR_DEFAULT 2, FS_GCS_DISABLED 0, FS_THR_ENABLED_ALWAYS_RTL 1, FS_THR_VALUE_DEFAULT 975, "
    "FS_EKF_ACTION_DEFAULT 1, FS_DR_ENABLE FailsafeAction::RTL 2, FS_OPTIONS GCS_CONTINUE_IF_PILOT_CONTROL 16)",
    "libraries/AP_BattMonitor/AP_BattMonitor_Params.cpp (AP_BattMonitor_Params::var_info, the first monitor BATT_)",
    "libraries/AC_Avoidance/AC_Avoid.cpp (AC_Avoid::var_info, AVOID_ENABLE fence and proximity 3)",
    "libraries/AP_SmartRTL/AP_SmartRTL.cpp (AP_SmartRTL::var_info; SMARTRTL_ACCURACY_DEFAULT 2, "
    "SMARTRTL_POINTS_DEFAULT 300 in AP_SmartRTL.h)",
    "libraries/AC_Fence/AC_Fence.cpp (AC_Fence::var_info, Copter defaults; types in AC_Fence.h)",
    "libraries/AC_WPNav/AC_WPNav.cpp (AC_WPNav::var_info, the WPNAV_ group: AP_Float in AC_WPNav.h; "
    "WPNAV_WP_SPEED_DEFAULT 1000, WPNAV_WP_RADIUS 200, WPNAV_WP_SPEED_UP 250, WPNAV_WP_SPEED_DOWN 150, "
    "WPNAV_ACCELERATION 250, WPNAV_WP_ACCEL_Z_DEFAULT 100, jerk 1), ArduCopter/Parameters.cpp LAND_SPEED 50, "
    "LAND_SPEED_HIGH 0 (AP_Int16 in Parameters.h) and ParametersG2 LAND_ALT_LOW 1000 (AP_Int16): the "
    "parameters a mission's times assume (planner.flight.vehicle), read on ArduCopter V4.7.0-dev SITL with "
    "the same names and values",
    "checked against ArduCopter V4.7.0-dev SITL (90700977c553) with --wipe: the same names, types and values "
    "but FENCE_RADIUS (copter.parm sets 150); that build names the three system-id parameters MAV_SYSID, "
    "MAV_GCS_SYSID and MAV_TELEM_DELAY (4.6 and earlier: the names below)",
)
#: ArduCopter: top-level scalars, the G2 failsafe and SmartRTL ones, the first battery monitor's,
#: then the FENCE_ group, each in var_info order (SYSID_THISMAV's default is replaced by the
#: vehicle's own system id).
ARDUPILOT_TABLE = (
    ParamSpec("FORMAT_VERSION", I16, 120),   # Copter::k_format_version, written at boot
    ParamSpec("SYSID_THISMAV", I16, 1),
    ParamSpec("SYSID_MYGCS", I16, 255),
    ParamSpec("PILOT_THR_FILT", F, 0.0),
    ParamSpec("PILOT_THR_BHV", I16, 0),
    ParamSpec("TELEM_DELAY", I8, 0),
    ParamSpec("RTL_ALT", I32, 1500),
    ParamSpec("RTL_SPEED", I16, 0),
    ParamSpec("RTL_ALT_FINAL", I16, 0),      # 0: RTL and SmartRTL land at home
    ParamSpec("RTL_ALT_TYPE", I8, 0),
    ParamSpec("FS_GCS_ENABLE", I8, 0),       # ground-station failsafe off
    ParamSpec("GPS_HDOP_GOOD", I16, 140),
    ParamSpec("SUPER_SIMPLE", I8, 0),
    ParamSpec("WP_YAW_BEHAVIOR", I8, 2),
    ParamSpec("FS_THR_ENABLE", I8, 1),       # radio failsafe: RTL
    ParamSpec("FS_THR_VALUE", I16, 975),
    ParamSpec("FS_EKF_ACTION", I8, 1),       # Land
    ParamSpec("BATT_LOW_VOLT", F, 10.5),
    ParamSpec("BATT_LOW_MAH", F, 0.0),
    ParamSpec("BATT_CRT_VOLT", F, 0.0),
    ParamSpec("BATT_CRT_MAH", F, 0.0),
    ParamSpec("BATT_FS_LOW_ACT", I8, 0),     # warn only
    ParamSpec("BATT_FS_CRT_ACT", I8, 0),
    ParamSpec("AVOID_ENABLE", I8, 3),
    ParamSpec("SRTL_ACCURACY", F, 2.0),
    ParamSpec("SRTL_POINTS", I16, 300),
    ParamSpec("SRTL_OPTIONS", I32, 0),
    ParamSpec("FS_OPTIONS", I32, 16),
    ParamSpec("FS_GCS_TIMEOUT", F, 5.0),
    ParamSpec("FS_DR_ENABLE", I8, 2),        # dead reckoning: RTL
    ParamSpec("FS_DR_TIMEOUT", I16, 30),
    ParamSpec("FENCE_ENABLE", I8, 0),
    ParamSpec("FENCE_TYPE", I8, 7),          # ALT_MAX | CIRCLE | POLYGON
    ParamSpec("FENCE_ACTION", I8, 1),        # RTL or Land
    ParamSpec("FENCE_ALT_MAX", F, 100.0),
    ParamSpec("FENCE_RADIUS", F, 300.0),
    ParamSpec("FENCE_MARGIN", F, 2.0),
    ParamSpec("FENCE_TOTAL", I8, 0),
    ParamSpec("FENCE_ALT_MIN", F, -10.0),
    ParamSpec("FENCE_AUTOENABLE", I8, 0),
    ParamSpec("FENCE_OPTIONS", I16, 0),
    ParamSpec("FENCE_NTF_FREQ", F, 1.0),
    ParamSpec("WPNAV_SPEED", F, 1000.0),     # cm/s
    ParamSpec("WPNAV_RADIUS", F, 200.0),     # cm
    ParamSpec("WPNAV_SPEED_UP", F, 250.0),
    ParamSpec("WPNAV_SPEED_DN", F, 150.0),
    ParamSpec("WPNAV_ACCEL", F, 250.0),      # cm/s/s
    ParamSpec("WPNAV_ACCEL_Z", F, 100.0),
    ParamSpec("WPNAV_ACCEL_C", F, 0.0),      # 0: twice WPNAV_ACCEL
    ParamSpec("WPNAV_JERK", F, 1.0),         # m/s/s/s
    ParamSpec("LAND_SPEED", I16, 50),        # cm/s
    ParamSpec("LAND_SPEED_HIGH", I16, 0),    # 0: WPNAV_SPEED_DN
    ParamSpec("LAND_ALT_LOW", I16, 1000),    # cm
)

PX4_TABLE_SOURCES = (
    "src/modules/navigator/geofence_params.yaml and navigator_params.yaml (PX4-Autopilot commit 2c9fc038)",
    "src/modules/navigator/rtl_params.yaml (PX4-Autopilot commit 29da0f04)",
    "src/modules/mc_pos_control/multicopter_autonomous_params.yaml (868616ec: MPC_XY_CRUISE, MPC_Z_V_AUTO_*, "
    "MPC_ACC_HOR, MPC_JERK_AUTO, MPC_XY_TRAJ_P), multicopter_position_control_limits_params.yaml (0d67d76a: "
    "MPC_XY_VEL_MAX, MPC_Z_VEL_MAX_UP, MPC_Z_VEL_MAX_DN), multicopter_takeoff_land_params.yaml (4f0eb72b: "
    "MPC_TKO_*, MPC_LAND_*), mc_pos_control_params.c (MPC_ACC_UP_MAX, MPC_ACC_DOWN_MAX), commander_params.c "
    "(COM_SPOOLUP_TIME, COM_DISARM_LAND), land_detector_params_mc.c (LNDMC_TRIG_TIME), ekf2_params.c "
    "(EKF2_PREDICT_US, INT32): every parameter PX4's AUTO timing depends on (planner.flight.px4.Px4Parameters), "
    "which the simulated PX4 flies with",
)
#: PX4: the geofence, navigator and return-mode groups (a boolean or enum is an INT32 on PX4).
PX4_TABLE = (
    ParamSpec("GF_ACTION", I32, 2),          # Hold mode
    ParamSpec("GF_SOURCE", I32, 0),
    ParamSpec("GF_MAX_HOR_DIST", F, 0.0),    # 0: disabled
    ParamSpec("GF_MAX_VER_DIST", F, 0.0),    # 0: disabled
    ParamSpec("GF_PREDICT", I32, 0),
    ParamSpec("NAV_LOITER_RAD", F, 80.0),
    ParamSpec("NAV_ACC_RAD", F, 10.0),
    ParamSpec("NAV_FW_ALT_RAD", F, 10.0),
    ParamSpec("NAV_FW_ALTL_RAD", F, 5.0),
    ParamSpec("NAV_MC_ALT_RAD", F, 0.8),
    ParamSpec("NAV_TRAFF_AVOID", I32, 1),
    ParamSpec("NAV_TRAFF_A_HOR", F, 500.0),
    ParamSpec("NAV_TRAFF_A_VER", F, 500.0),
    ParamSpec("NAV_TRAFF_COLL_T", I32, 60),
    ParamSpec("NAV_FORCE_VT", I32, 1),
    ParamSpec("NAV_MIN_LTR_ALT", F, -1.0),
    ParamSpec("NAV_MIN_GND_DIST", F, -1.0),
    ParamSpec("NAV_LTR_LAST_DL", I32, 0),
    ParamSpec("RTL_RETURN_ALT", F, 60.0),
    ParamSpec("RTL_DESCEND_ALT", F, 30.0),
    ParamSpec("RTL_LAND_DELAY", F, 0.0),
    ParamSpec("RTL_MIN_DIST", F, 10.0),
    ParamSpec("RTL_TYPE", I32, 0),           # straight to the closest safe point (home or rally)
    ParamSpec("RTL_CONE_ANG", I32, 45),
    ParamSpec("MPC_XY_CRUISE", F, 5.0),      # m/s
    ParamSpec("MPC_XY_VEL_MAX", F, 12.0),
    ParamSpec("MPC_ACC_HOR", F, 3.0),        # m/s/s
    ParamSpec("MPC_JERK_AUTO", F, 4.0),      # m/s^3
    ParamSpec("MPC_XY_TRAJ_P", F, 0.5),
    ParamSpec("MPC_Z_VEL_MAX_UP", F, 3.0),
    ParamSpec("MPC_Z_VEL_MAX_DN", F, 1.5),
    ParamSpec("MPC_Z_V_AUTO_UP", F, 3.0),
    ParamSpec("MPC_Z_V_AUTO_DN", F, 1.5),
    ParamSpec("MPC_ACC_UP_MAX", F, 4.0),
    ParamSpec("MPC_ACC_DOWN_MAX", F, 3.0),
    ParamSpec("MPC_TKO_SPEED", F, 1.5),
    ParamSpec("MPC_TKO_RAMP_T", F, 3.0),     # s
    ParamSpec("MPC_LAND_SPEED", F, 0.7),
    ParamSpec("MPC_LAND_ALT1", F, 10.0),     # m
    ParamSpec("MPC_LAND_ALT2", F, 5.0),
    ParamSpec("COM_SPOOLUP_TIME", F, 1.0),   # s
    ParamSpec("COM_DISARM_LAND", F, 2.0),
    ParamSpec("LNDMC_TRIG_TIME", F, 1.0),
    ParamSpec("EKF2_PREDICT_US", I32, 10000),
)

_RANGES = {I8: (-128, 127), I16: (-32768, 32767), I32: (-(2**31), 2**31 - 1)}
#: Parameters sent per pass of the stream, and the pass period (see the module docstring).
_BURST = {Flavour.ARDUPILOT: 5, Flavour.PX4: 20}
BURST_PERIOD_S = 0.01


def _f32(value: float) -> float:
    return struct.unpack("<f", struct.pack("<f", value))[0]


def _float_bits(value: float) -> int:
    return int.from_bytes(struct.pack("<f", value), "little")


def _bits_float(bits: int) -> float:
    return struct.unpack("<f", bits.to_bytes(4, "little"))[0]


class ParamServer:
    """One autopilot's parameter service. ``flavour`` is ArduPilot or PX4 (generic serves as PX4)."""

    def __init__(self, flavour: Flavour, address: Address, table: tuple[ParamSpec, ...] | None = None) -> None:
        self.flavour = Flavour.ARDUPILOT if flavour is Flavour.ARDUPILOT else Flavour.PX4
        self.address = Address(*address)
        ardupilot = self.flavour is Flavour.ARDUPILOT
        specs = table if table is not None else (ARDUPILOT_TABLE if ardupilot else PX4_TABLE)
        self.specs = tuple(specs)
        self._index = {spec.name: i for i, spec in enumerate(self.specs)}
        self._values: list[Value] = [self._stored(spec, spec.default) for spec in self.specs]
        if "SYSID_THISMAV" in self._index:
            self._values[self._index["SYSID_THISMAV"]] = self.address.system
        self._stream: int | None = None   # next index the list stream sends, -1 for PX4's hash
        self._next_burst = 0.0

    # --- for tests and the peer -------------------------------------------------------------

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(spec.name for spec in self.specs)

    def value(self, name: str) -> Value:
        return self._values[self._index[name]]

    def set(self, name: str, value: Value) -> None:
        """Change a value without a message (a test's set-up, or another ground station)."""
        i = self._index[name]
        self._values[i] = self._stored(self.specs[i], value)

    def halt(self) -> None:
        """The vehicle went silent (crashed, rebooting): a list stream in progress is lost with it."""
        self._stream = None

    # --- the sans-IO interface --------------------------------------------------------------

    def receive(self, source: Address, msg: object, now: float) -> list:
        if isinstance(msg, ParamRequestList):
            return self._on_list(now)
        if isinstance(msg, ParamRequestRead):
            return self._on_read(msg, source)
        if isinstance(msg, ParamSet):
            return self._on_set(msg, source)
        return []

    def next_deadline(self) -> float | None:
        return None if self._stream is None else self._next_burst

    def on_timeout(self, now: float) -> list:
        if self._stream is None or now < self._next_burst:
            return []
        out = []
        for _ in range(_BURST[self.flavour]):
            if self._stream == -1:
                out.append(self._hash_value())
            else:
                out.append(self._value_message(self._stream))
            self._stream += 1
            if self._stream >= len(self.specs):
                self._stream = None
                break
        self._next_burst = now + BURST_PERIOD_S
        return out

    # --- the firmware's handlers ------------------------------------------------------------

    def _on_list(self, now: float) -> list:
        if self.flavour is Flavour.PX4 and self._stream is None:
            self._stream = -1       # _send_all_index = PARAM_HASH: the hash first
        else:
            self._stream = 0        # ArduPilot always; PX4 restarting skips the hash
        if not self.specs and self._stream == 0:
            self._stream = None     # a component without parameters ignores the request
        # ArduPilot waits a pass before the first value ("avoid initial flooding").
        self._next_burst = now + (BURST_PERIOD_S if self.flavour is Flavour.ARDUPILOT else 0.0)
        return []

    def _on_read(self, msg: ParamRequestRead, source: Address) -> list:
        if msg.param_index >= 0:
            i = msg.param_index if msg.param_index < len(self.specs) else None
        elif self.flavour is Flavour.PX4 and msg.param_id == HASH_CHECK:
            return [self._hash_value()]
        else:
            i = self._index.get(msg.param_id)
        if i is None:
            return self._unknown(msg.param_id if msg.param_index < 0 else "", msg.param_index, source)
        if self.flavour is Flavour.ARDUPILOT:
            return [self._value_message(i, index=msg.param_index)]  # -1 when asked by name
        return [self._value_message(i)]

    def _on_set(self, msg: ParamSet, source: Address) -> list:
        if self.flavour is Flavour.PX4 and msg.param_id == HASH_CHECK:
            self._stream = None
            return []
        i = self._index.get(msg.param_id)
        if i is None:
            return self._unknown(msg.param_id, -1, source)
        spec = self.specs[i]
        if self.flavour is Flavour.ARDUPILOT:
            self._values[i] = self._ardupilot_set_float(spec, self._values[i], _bits_float(msg.value_bits))
            return [self._value_message(i, index=-1)]
        if msg.param_type != spec.type:
            return []  # PX4_ERR("param types mismatch"): no answer
        if spec.type is ParamType.INT32:
            self._values[i] = struct.unpack("<i", msg.value_bits.to_bytes(4, "little"))[0]
        else:
            self._values[i] = _bits_float(msg.value_bits)
        return [self._value_message(i)]

    def _unknown(self, name: str, index: int, source: Address) -> list:
        if self.flavour is Flavour.ARDUPILOT:
            return []
        return [ParamErrorMessage(source.system, source.component, name, index, int(ParamError.DOES_NOT_EXIST))]

    @staticmethod
    def _ardupilot_set_float(spec: ParamSpec, old: Value, value: float) -> Value:
        """``AP_Param::set_float``: NaN/inf change nothing; integers get ±0.01, are constrained, truncated."""
        if not math.isfinite(value):
            return old
        if spec.type is ParamType.REAL32:
            return _f32(value)
        low, high = _RANGES[spec.type]
        nudged = _f32(value + (0.01 if value >= 0 else -0.01))
        return int(min(max(nudged, low), high))

    @staticmethod
    def _stored(spec: ParamSpec, value: Value) -> Value:
        if spec.type is ParamType.REAL32:
            return _f32(float(value))
        low, high = _RANGES[spec.type]
        return min(max(int(value), low), high)

    # --- what goes out ----------------------------------------------------------------------

    def _bits(self, i: int) -> int:
        spec, value = self.specs[i], self._values[i]
        if spec.type is ParamType.REAL32 or self.flavour is Flavour.ARDUPILOT:
            return _float_bits(float(value))           # a float, or ArduPilot's cast_to_float
        return int.from_bytes(struct.pack("<i", value), "little")  # PX4's memcpy of an int32

    def _value_message(self, i: int, *, index: int | None = None) -> ParamValue:
        spec = self.specs[i]
        index = i if index is None else index
        return ParamValue(spec.name, self._bits(i), int(spec.type), len(self.specs),
                          NO_INDEX if index < 0 else index)

    def _hash_value(self) -> ParamValue:
        """PX4's ``_HASH_CHECK``: a CRC32 over every name and value (``param_hash_check``)."""
        crc = 0
        for i, spec in enumerate(self.specs):
            crc = zlib.crc32(spec.name.encode("ascii") + self._bits(i).to_bytes(4, "little"), crc)
        return ParamValue(HASH_CHECK, crc, int(ParamType.UINT32), len(self.specs), NO_INDEX)
