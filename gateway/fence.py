"""Which parameters switch an uploaded fence on, per flavour, and which way the vehicle comes back.

Uploading FENCE items only stores the polygons; the autopilot enforces them when its fence
parameters say so, and what it does on a breach (and on every other failsafe that sends it
home) is a parameter too. :func:`fence_parameters` is the list the fleet works through after the
fence upload (in this order, each read back); the enabling parameter comes last, so a vehicle
is never left with a fence switched on half configured. ``Mission.fence_altitude`` is
``(floor, ceiling)`` in metres above home.

The return
----------
The firmware's plain return-to-launch flies a straight line home at the current altitude
(ArduCopter ``ModeRTL``, PX4 ``RTL_TYPE`` 0): from a drone that has just left its corridor it
crosses the city and every no-fly volume on the way (issue 22: on ArduCopter 4.7.0-dev SITL,
drone-006 of simulation-2 pushed out of its corridor flew 35 % of its way home outside it, up to
41.5 m, and breached a second time). The return set here flies back *on the airways*:

ArduCopter: ``FENCE_ACTION`` 5, "SmartRTL or Land" (``libraries/AC_Fence/AC_Fence.h``,
``AC_Fence::Action::SMART_RTL_OR_LAND``; taken by ``ArduCopter/fence.cpp``, ``Copter::fence_check``:
``set_mode(SMART_RTL)``, and ``LAND`` where that fails; ``LAND`` as well when the breach is more
than ``AC_FENCE_GIVE_UP_DISTANCE`` 100 m out). SmartRTL flies the vehicle's own recorded path
backwards (``libraries/AP_SmartRTL/AP_SmartRTL.cpp``):

* the path is recorded from arming (``AP_SmartRTL::set_home``, called by the arming code: its
  first point is where the drone armed, i.e. the mission's origin) in every mode but SmartRTL
  itself (``ArduCopter/mode_smart_rtl.cpp``, ``ModeSmartRTL::save_position``); a point is added
  once the vehicle is ``SRTL_ACCURACY`` (default 2 m) from the last one (``AP_SmartRTL::add_point``),
  so the path is the flown track, in 3-D, including the excursion out of the corridor;
* it is simplified by Ramer-Douglas-Peucker within ``SMARTRTL_SIMPLIFY_EPSILON`` =
  ``SRTL_ACCURACY`` / 2 (``AP_SmartRTL::detect_simplifications``), and loops are cut where two
  segments come within ``SMARTRTL_PRUNING_DELTA`` = 0.99 ``SRTL_ACCURACY`` of each other, the two
  joined at the midpoint of their closest points (``detect_loops``, ``remove_points_by_loops``):
  the retraced path is never more than ``SRTL_ACCURACY`` from the track flown, which stays inside
  the corridor when its half-width exceeds the geometry tolerance, the acceptance radius and
  ``SRTL_ACCURACY`` (:func:`missions.build.failsafe_warnings` warns otherwise);
* on entry (``ModeSmartRTL::init``) the vehicle brakes to its stopping point, waits for a
  thorough cleanup (``wait_cleanup_run``, ``AP_SmartRTL::request_thorough_cleanup``), then pops
  the points one by one back to the first (``path_follow_run``); 2 m above it
  (``pre_land_position_run``) it lands, or with ``RTL_ALT_FINAL`` above 0 descends to that
  altitude and hovers (default 0: it lands and disarms at home);
* SmartRTL cannot start (``ModeSmartRTL::init`` refuses, ``AP_SmartRTL::is_active`` false) when
  no position was known at arming, when ``SRTL_POINTS`` is 0 or ``SRTL_ACCURACY`` was not above 0
  at boot (``AP_SmartRTL::init`` allocates nothing), after 15 s (``SMARTRTL_TIMEOUT``) without a
  good position or without room for a point: a path that after simplification and pruning no
  longer fits ``SRTL_POINTS`` (default 300, at most 500, read at boot only: ``@RebootRequired``)
  deactivates it for the rest of the flight (``AP_SmartRTL::update``, "SmartRTL deactivated:
  buffer full"). Action 5 then lands where the drone is (vertically, inside its corridor or
  just outside it); action 3 would fall back to the straight RTL, which is what leaves the
  corridor, so it is not used.

The other failsafes that send an ArduCopter home take the same return where their value would
fly a straight RTL: ``FS_THR_ENABLE`` (radio; 1 "RTL", 2 (removed, flies RTL), 4 "SmartRTL or
RTL", 6 "Auto DO_LAND_START/DO_RETURN_PATH_START or RTL" become 5 "SmartRTL or Land";
``ArduCopter/defines.h`` ``FS_THR_ENABLED_*``, ``ArduCopter/events.cpp``
``Copter::failsafe_radio_on_event``), ``FS_GCS_ENABLE`` (ground station; 1, 2, 3, 6 become 4
"SmartRTL or Land"; ``FS_GCS_ENABLED_*``, ``Copter::failsafe_gcs_on_event``; the two parameters
number the same actions differently), and ``FS_DR_ENABLE`` (dead reckoning; ``ArduCopter/
Parameters.cpp``, default 2 "RTL"), ``BATT_FS_LOW_ACT`` and ``BATT_FS_CRT_ACT`` (battery;
``libraries/AP_BattMonitor/AP_BattMonitor_Params.cpp``) whose values are ``Copter::FailsafeAction``
(``ArduCopter/Copter.h``; 2 "RTL", 3 "SmartRTL or RTL", 6 "Auto DO_LAND_START or RTL" become 4
"SmartRTL or Land"; ``Copter::do_failsafe_action``, ``set_mode_SmartRTL_or_land_with_pause``). Our
missions hold no ``DO_LAND_START`` or ``DO_RETURN_PATH_START``, so "Auto ... or RTL" is RTL for
them. A failsafe that is off (0) or that lands, brakes or terminates is left as it is: switching
a failsafe on is the operator's decision (a radio failsafe on a vehicle flown without a
receiver would trigger in flight, a ground-station failsafe once ``zsp upload`` closes its link
and ``FS_GCS_TIMEOUT`` passes: ``Copter::failsafe_gcs_check``), so these parameters are read
first and set only where they would fly the straight line (:class:`ReplaceReturn`). ``FS_EKF_ACTION`` (1 Land, 2 AltHold, 3 Land even in Stabilize;
``FS_EKF_ACTION_*``) never returns and needs no change: without a position no path can be
retraced. Only the first battery monitor's actions are set (``BATT2_`` ... are not).

``SRTL_POINTS`` is only read (:class:`AtLeast`, changing it needs a reboot): a note says when it is
below what the mission may need (:func:`missions.build.smartrtl_points_needed`). ``SRTL_ACCURACY``
is lowered to 2 m where it is above (:class:`AtMost`; :data:`missions.build.SMARTRTL_ACCURACY_M`,
the bound the warnings assume).

PX4: ``RTL_TYPE`` 2, "Return to a planned mission landing, if available, using the mission path,
else return to home via the reverse mission path" (``src/modules/navigator/rtl_params.yaml``;
``src/modules/navigator/rtl.cpp``, ``RTL::setRtlTypeAndDestination``): a mission with a
``NAV_LAND`` has a mission landing (``src/modules/mavlink/mavlink_mission.cpp``,
``MavlinkMissionManager::handle_mission_item_both`` makes the first ``NAV_LAND`` the land start
when there is no ``DO_LAND_START``; ``RTL::hasMissionLandStart``), so Return flies on from the
current mission item along the mission to that landing (``rtl_mission_fast.cpp``,
``RtlMissionFast::on_activation`` keeps the index it had in mission mode, ``setNextMissionItem``
goes to the next position item; mission altitudes, no climb to ``RTL_RETURN_ALT``) and lands
there: at the destination, or at the origin for a mission that flies its planned way back. A
mission ending with ``NAV_RETURN_TO_LAUNCH`` has none, and Return flies the mission backwards
(``rtl_mission_fast_reverse.cpp``, ``RtlMissionFastReverse``: the previous position item, then the
ones before, and lands at home from the takeoff item). From the breach point the first leg is the
straight line to a waypoint of the current leg, whose distance outside the corridor only
shrinks. Outside mission mode Return starts at the closest mission item
(``setMissionToClosestItem``), a straight line that can cross outside. ``RTL_TYPE`` 4 (the closer
of the two) exists only in newer PX4, and an unknown value falls back to the direct path, so 2 is
set. Every PX4 failsafe that returns (``GF_ACTION`` 3, ``NAV_RCL_ACT`` / ``NAV_DLL_ACT`` 2,
``COM_LOW_BAT_ACT`` 3) enters the same Return mode, so ``RTL_TYPE`` covers them all.

The fence parameters
--------------------
ArduPilot (``libraries/AC_Fence/AC_Fence.cpp``, ``AC_Fence::var_info``; bits in ``AC_Fence.h``):

* ``FENCE_TYPE``: ``AC_FENCE_TYPE_POLYGON`` (4), plus ``ALT_MAX`` (1) with a ceiling and
  ``ALT_MIN`` (8) with a floor above 0; never ``CIRCLE`` (2), whose 300 m default radius
  around home would cut a longer route;
* ``FENCE_ALT_MAX`` = ceiling, ``FENCE_ALT_MIN`` = floor (the floor fence arms itself only
  once the vehicle has climbed above it, and is disarmed for landing:
  ``AC_Fence::auto_enable_fence_floor``, ``get_auto_disable_fences``);
* the SmartRTL checks and the failsafe returns above;
* ``FENCE_ACTION`` = 5, "SmartRTL or Land";
* ``FENCE_ENABLE`` = 1 last (``AC_Fence::update`` enables the configured fences when it changes).

PX4 (``src/modules/navigator/geofence_params.yaml``):

* ``RTL_TYPE`` = 2 (above);
* ``GF_MAX_VER_DIST`` = ceiling ("maximum vertical distance from home", 0 disables it);
  PX4 has no floor parameter, so a floor is not enforced there (a note says so);
* ``GF_ACTION`` = 3, "Return mode" last (0 would ignore the fence; the default 2 holds).

A generic autopilot's fence parameters are unknown: nothing is set and a note says so.
"""

from __future__ import annotations

from typing import NamedTuple

from gateway.errors import GatewayInputError
from missions.build import SMARTRTL_ACCURACY_M, smartrtl_points_needed
from missions.items import Flavour, Mission

#: ``AC_FENCE_TYPE_*`` bits of ``FENCE_TYPE`` (``AC_Fence.h``).
AC_FENCE_TYPE_ALT_MAX, AC_FENCE_TYPE_CIRCLE, AC_FENCE_TYPE_POLYGON, AC_FENCE_TYPE_ALT_MIN = 1, 2, 4, 8
#: ``FENCE_ACTION`` 1: RTL, or land if that fails (``AC_Fence::Action::RTL_AND_LAND``): the straight line.
ARDUPILOT_FENCE_ACTION_RTL = 1
#: ``FENCE_ACTION`` 5: SmartRTL, or land if that fails (``AC_Fence::Action::SMART_RTL_OR_LAND``).
ARDUPILOT_FENCE_ACTION_SMART_RTL_OR_LAND = 5
#: ``GF_ACTION`` 3: Return mode (``geofence_params.yaml``).
PX4_GF_ACTION_RETURN = 3
#: ``RTL_TYPE`` 2: the mission path to the mission landing, else the reverse mission path home.
PX4_RTL_TYPE_MISSION_PATH = 2
#: The documented ranges (``@Range`` / ``min``..``max``) of the altitude parameters, in metres.
ARDUPILOT_ALT_MAX_RANGE, ARDUPILOT_ALT_MIN_RANGE, PX4_VER_DIST_RANGE = (10.0, 1000.0), (-100.0, 100.0), (0.0, 10000.0)

#: ``FS_THR_ENABLE`` (``FS_THR_ENABLED_*``, ``ArduCopter/defines.h``): "SmartRTL or Land", and the
#: values whose failsafe flies the straight RTL (``Copter::failsafe_radio_on_event``).
FS_THR_SMARTRTL_OR_LAND, FS_THR_STRAIGHT_RETURNS = 5, frozenset({1, 2, 4, 6})
#: ``FS_GCS_ENABLE`` (``FS_GCS_ENABLED_*``): the same actions numbered otherwise
#: (``Copter::failsafe_gcs_on_event``).
FS_GCS_SMARTRTL_OR_LAND, FS_GCS_STRAIGHT_RETURNS = 4, frozenset({1, 2, 3, 6})
#: ``Copter::FailsafeAction`` (``ArduCopter/Copter.h``), the values of ``FS_DR_ENABLE``,
#: ``BATT_FS_LOW_ACT`` and ``BATT_FS_CRT_ACT``: ``SMARTRTL_LAND``, and ``RTL``, ``SMARTRTL``
#: (or RTL), ``AUTO_DO_LAND_START`` (or RTL) (``Copter::do_failsafe_action``).
FAILSAFE_ACTION_SMARTRTL_OR_LAND, FAILSAFE_ACTION_STRAIGHT_RETURNS = 4, frozenset({2, 3, 6})


class Setting(NamedTuple):
    """One parameter to set to ``value`` (a ``(name, value)`` pair)."""

    name: str
    value: float | int


class ConditionalSetting(Setting):
    """A parameter the fleet reads first: :meth:`decide` says from its current value whether to
    set it, and why not (a note) when not."""

    __slots__ = ()

    def decide(self, current: float | int) -> tuple[bool, str | None]:  # pragma: no cover - abstract
        raise NotImplementedError


class ReplaceReturn(ConditionalSetting):
    """A failsafe action set to ``value`` (SmartRTL or Land) only where the vehicle's current value
    flies a straight-line RTL (:data:`STRAIGHT_RETURNS`); an action that is off, lands, brakes or
    terminates is kept."""

    __slots__ = ()

    def decide(self, current: float | int) -> tuple[bool, str | None]:
        if int(current) in STRAIGHT_RETURNS[self.name]:
            return True, None
        return False, f"{self.name}={current:g} kept (no straight-line return)"


class AtLeast(ConditionalSetting):
    """Read only: a note when the vehicle's value is below ``value`` (``SRTL_POINTS``, which takes
    effect at boot only)."""

    __slots__ = ()

    def decide(self, current: float | int) -> tuple[bool, str | None]:
        if current <= 0:
            return False, f"{self.name}={current:g}: SmartRTL is off, every return lands where the drone is"
        if current < self.value:
            return False, (f"{self.name}={current:g} is below the {self.value:g} points this mission may need: "
                           "a full path deactivates SmartRTL and the return lands where the drone is")
        return False, None


class AtMost(ConditionalSetting):
    """Set to ``value`` where the vehicle's value is above it (``SRTL_ACCURACY``); a value not above 0
    kept SmartRTL from starting at boot, which setting it now cannot undo (a note)."""

    __slots__ = ()

    def decide(self, current: float | int) -> tuple[bool, str | None]:
        if current <= 0:
            return False, f"{self.name}={current:g}: SmartRTL is off until a reboot, every return lands where the drone is"
        return current > self.value, None


#: The values of each failsafe parameter that fly the straight RTL.
STRAIGHT_RETURNS = {
    "FS_THR_ENABLE": FS_THR_STRAIGHT_RETURNS,
    "FS_GCS_ENABLE": FS_GCS_STRAIGHT_RETURNS,
    "FS_DR_ENABLE": FAILSAFE_ACTION_STRAIGHT_RETURNS,
    "BATT_FS_LOW_ACT": FAILSAFE_ACTION_STRAIGHT_RETURNS,
    "BATT_FS_CRT_ACT": FAILSAFE_ACTION_STRAIGHT_RETURNS,
}
#: ArduCopter's failsafe returns, in the order they are set.
ARDUPILOT_FAILSAFE_RETURNS = (
    ReplaceReturn("FS_THR_ENABLE", FS_THR_SMARTRTL_OR_LAND),
    ReplaceReturn("FS_GCS_ENABLE", FS_GCS_SMARTRTL_OR_LAND),
    ReplaceReturn("FS_DR_ENABLE", FAILSAFE_ACTION_SMARTRTL_OR_LAND),
    ReplaceReturn("BATT_FS_LOW_ACT", FAILSAFE_ACTION_SMARTRTL_OR_LAND),
    ReplaceReturn("BATT_FS_CRT_ACT", FAILSAFE_ACTION_SMARTRTL_OR_LAND),
)

Parameters = tuple[Setting | tuple[str, float | int], ...]


def fence_parameters(mission: Mission, flavour: Flavour) -> tuple[Parameters, tuple[str, ...]]:
    """``(parameters, notes)``: the ``(name, value)`` pairs to set, in order, for the mission's
    fence and its failsafe return on ``flavour``, and what the flavour cannot enforce. A
    :class:`ConditionalSetting` is read first and set only as its ``decide`` says. Nothing for a
    mission without a fence. Altitudes outside a parameter's documented range are refused
    (:class:`GatewayInputError`)."""
    if not mission.fence:
        return (), ()
    floor, ceiling = mission.fence_altitude if mission.fence_altitude is not None else (None, None)
    if flavour is Flavour.ARDUPILOT:
        fence_type, altitudes = AC_FENCE_TYPE_POLYGON, []
        if ceiling is not None:
            fence_type |= AC_FENCE_TYPE_ALT_MAX
            altitudes.append(Setting("FENCE_ALT_MAX", _within("FENCE_ALT_MAX", ceiling, ARDUPILOT_ALT_MAX_RANGE)))
        if floor is not None and floor > 0:
            fence_type |= AC_FENCE_TYPE_ALT_MIN
            altitudes.append(Setting("FENCE_ALT_MIN", _within("FENCE_ALT_MIN", floor, ARDUPILOT_ALT_MIN_RANGE)))
        return (Setting("FENCE_TYPE", fence_type), *altitudes,
                AtLeast("SRTL_POINTS", smartrtl_points_needed(mission.real_items)),
                AtMost("SRTL_ACCURACY", SMARTRTL_ACCURACY_M),
                *ARDUPILOT_FAILSAFE_RETURNS,
                Setting("FENCE_ACTION", ARDUPILOT_FENCE_ACTION_SMART_RTL_OR_LAND),
                Setting("FENCE_ENABLE", 1)), ()
    if flavour is Flavour.PX4:
        parameters, notes = [Setting("RTL_TYPE", PX4_RTL_TYPE_MISSION_PATH)], []
        if ceiling is not None:
            parameters.append(Setting("GF_MAX_VER_DIST", _within("GF_MAX_VER_DIST", ceiling, PX4_VER_DIST_RANGE)))
        if floor is not None and floor > 0:
            notes.append(f"PX4 has no geofence floor parameter: the {floor:g} m floor is not enforced")
        return (*parameters, Setting("GF_ACTION", PX4_GF_ACTION_RETURN)), tuple(notes)
    return (), ("generic autopilot: its fence parameters are unknown, the uploaded fence is not switched on",)


def _within(name: str, value: float, bounds: tuple[float, float]) -> float:
    low, high = bounds
    if not low <= value <= high:
        raise GatewayInputError(f"fence altitude: {name} would be {value:g} m, outside its range {low:g}..{high:g} m")
    return float(value)
