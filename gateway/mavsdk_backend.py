"""``--backend mavsdk``: the same fleet upload through MAVSDK's ``mission_raw`` plugin.

For users who prefer MAVSDK's transfer implementation (libmavsdk, through the
``mavsdk`` 4.x ctypes binding). :func:`upload_fleet` takes the same targets and
returns the same :class:`~gateway.fleet.DroneReport` rows and :class:`Result` s as
:func:`gateway.fleet.upload_fleet`: one MAVSDK instance per link URL, one worker
thread per drone (MAVSDK's calls block), verification by MAVSDK's download and our
field comparison.

The corridor fence is switched on as the native backend does (:func:`gateway.fence.fence_parameters`,
each parameter read back), through MAVSDK's ``param`` plugin, in the vehicle's own parameter type.
With a home check the vehicle's home and position come from MAVSDK's ``telemetry`` plugin and are
judged as the native backend judges them (:func:`gateway.home.judge`).

What MAVSDK does not offer is refused rather than ignored: MAVLink 2 signing and
our timeouts (MAVSDK uses its own: 0.5 s, 5 retries). MAVSDK also folds several
``MAV_MISSION_RESULT`` s into one of its results (every ``INVALID_PARAM*`` becomes
``InvalidArgument``), does not report retries or the plan id, and does not say which
item a NACK concerned; the table shows "-" where it cannot know.
"""

from __future__ import annotations

import math
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from typing import Any, Callable, Sequence

from gateway.errors import GatewayInputError, TransferFailed
from gateway.fence import ConditionalSetting, fence_parameters
from gateway.fleet import DroneReport, Target, Verdict, check_read_back, check_targets, mission_for, uploads_of
from gateway.home import POSITION_ASKS, HomeCheck, HomeOutcome, HomeReading, ReadHome, judge
from gateway.readback import same
from gateway.link import parse_url
from gateway.protocol import Outcome, Result, Timing
from gateway.recovery import Delivery, Holding, Recovery, atomic, is_empty
from gateway.signing import Signing
from gateway.waits import DISCOVERY_TIMEOUT_S
from missions.items import Flavour, Home, MissionItem, MissionType

#: How often a drone's worker looks for its system among those MAVSDK discovered.
_DISCOVERY_POLL_S = 0.02
#: How often a busy vehicle is asked again.
_BUSY_POLL_S = 0.5
#: How often the telemetry heard is looked at while the vehicle's home and position are waited for.
_TELEMETRY_POLL_S = 0.05


def mavsdk_url(url: str) -> str:
    """Our connection URL in MAVSDK's spelling (``udpout:H:P`` → ``udpout://H:P``)."""
    endpoint = parse_url(url)
    if endpoint.kind == "serial":
        return f"serial://{endpoint.device}:{endpoint.baud}"
    scheme = {"tcp": "tcpout"}.get(endpoint.kind, endpoint.kind)
    return f"{scheme}://{endpoint.device}"


def check_options(timing: Timing, signing: Signing | None) -> None:
    """Refuse what MAVSDK cannot do, rather than ignore it."""
    if signing is not None:
        raise GatewayInputError("the mavsdk backend cannot sign MAVLink 2 messages; use the native backend")
    if timing != Timing():
        raise GatewayInputError("the mavsdk backend uses MAVSDK's own timeouts and retries; "
                                "drop the timeout/retry options or use the native backend")


def _result_map() -> dict[Any, Result | Verdict]:
    from mavsdk.plugins.mission_raw.mission_raw import MissionRawResult as R

    return {
        R.SUCCESS: Result.SUCCESS, R.ERROR: Result.ERROR, R.TOO_MANY_MISSION_ITEMS: Result.NO_SPACE,
        R.BUSY: Result.DENIED, R.TIMEOUT: Result.TIMEOUT, R.INVALID_ARGUMENT: Result.INVALID,
        R.UNSUPPORTED: Result.UNSUPPORTED, R.NO_MISSION_AVAILABLE: Result.PROTOCOL_ERROR,
        R.TRANSFER_CANCELLED: Result.CANCELLED, R.NO_SYSTEM: Verdict.NOT_FOUND, R.DENIED: Result.DENIED,
        R.MISSION_TYPE_NOT_CONSISTENT: Result.PROTOCOL_ERROR, R.INVALID_SEQUENCE: Result.INVALID_SEQUENCE,
        R.CURRENT_INVALID: Result.INVALID, R.PROTOCOL_ERROR: Result.PROTOCOL_ERROR,
        R.INT_MESSAGES_NOT_SUPPORTED: Result.UNSUPPORTED,
    }


_FLAVOURS = {1: Flavour.PX4, 2: Flavour.ARDUPILOT, 3: Flavour.GENERIC}   # mavsdk.Autopilot; 0 is UNKNOWN

#: mission type → (upload method, download method) of MAVSDK's MissionRaw.
_METHODS = {MissionType.MISSION: ("upload_mission", "download_mission"),
            MissionType.FENCE: ("upload_geofence", "download_geofence"),
            MissionType.RALLY: ("upload_rally_points", "download_rallypoints")}


def to_mavsdk(item: MissionItem) -> Any:
    from mavsdk.plugins.mission_raw.mission_raw import MissionItem as RawItem

    return RawItem(item.seq, int(item.frame), int(item.command), item.current, item.autocontinue,
                   item.param1, item.param2, item.param3, item.param4, item.x, item.y, item.z,
                   int(item.mission_type))


def _from_mavsdk(raw: Any) -> MissionItem:
    return MissionItem(seq=raw.seq, frame=raw.frame, command=raw.command, current=raw.current,
                       autocontinue=raw.autocontinue, param1=raw.param1, param2=raw.param2,
                       param3=raw.param3, param4=raw.param4, x=raw.x, y=raw.y, z=raw.z,
                       mission_type=raw.mission_type)


def _call(drone: str, what: str, method: Callable, *args: Any) -> Any:
    """One blocking MAVSDK call; its MissionRawError becomes our TransferFailed."""
    from mavsdk.plugins.mission_raw.mission_raw import MissionRawError

    try:
        return method(*args)
    except MissionRawError as exc:
        result = _result_map().get(exc.result, Result.ERROR)
        raise TransferFailed(drone, result, f"{drone}: {what} failed: {result.value} "
                                            f"(MAVSDK {exc.result.name})") from exc


def _find_system(instance: Any, system: int | None, timeout: float, url: str) -> tuple[Any, Flavour]:
    """The MAVSDK system of the vehicle and its flavour, once MAVSDK knows its autopilot type.

    MAVSDK lists a system before the autopilot type of its HEARTBEAT is known (``UNKNOWN``), and one
    first heard from another message (a ``HOME_POSITION`` an ArduPilot sends unasked when it gets its
    fix) as ``GENERIC`` until then: taken before its HEARTBEAT connected it (system_impl.cpp
    ``SystemImpl::set_connected``), an ArduPilot would get a mission without its home item 0.
    """
    deadline = time.monotonic() + timeout
    while True:
        for candidate in instance.get_systems():
            connected = candidate.has_autopilot() and candidate.is_connected()
            if connected and system in (None, candidate.get_system_id()):
                flavour = _FLAVOURS.get(int(candidate.autopilot_type()))
                if flavour is not None:
                    return candidate, flavour
        if time.monotonic() >= deadline:
            who = f"system {system}" if system is not None else "any vehicle"
            raise TransferFailed("", Verdict.NOT_FOUND, f"MAVSDK found no autopilot of {who} on {url} "
                                                       f"within {timeout:g} s")
        time.sleep(_DISCOVERY_POLL_S)


def _patient(drone: str, what: str, method: Callable, *args: Any, within: float,
             busy: frozenset[Result] = frozenset({Result.DENIED})) -> Any:
    """:func:`_call`, asked again while the vehicle answers busy for up to ``within`` s: a vehicle
    still serving another ground station's upload refuses until that one ends (ArduPilot
    ``MissionItemProtocol``: downloads and other uploaders ``DENIED`` until its 8 s
    ``upload_timeout_ms``; PX4 ``MavlinkMissionManager``: another ``MISSION_COUNT`` is
    ``MAV_MISSION_ERROR`` until its 5 s protocol timeout)."""
    deadline = time.monotonic() + within
    while True:
        try:
            return _call(drone, what, method, *args)
        except TransferFailed as exc:
            if exc.result not in busy or time.monotonic() >= deadline:
                raise
        time.sleep(_BUSY_POLL_S)


class _Plan:
    """One plan type's MAVSDK calls for one drone."""

    def __init__(self, raw: Any, drone: str, mission_type: MissionType) -> None:
        self.raw, self.drone, self.mission_type = raw, drone, mission_type
        self.name = mission_type.name.lower()

    def upload(self, items: Sequence[MissionItem], what: str = "upload", *, within: float = 0.0) -> None:
        """Upload; with ``within`` a busy vehicle is asked again that long: ``DENIED``, PX4's ``ERROR``,
        and MAVSDK's ``PROTOCOL_ERROR`` (it takes the requests the vehicle sends the other uploader)."""
        method = getattr(self.raw, _METHODS[self.mission_type][0])
        _patient(self.drone, f"{self.name} {what}", method, [to_mavsdk(i) for i in items], within=within,
                 busy=frozenset({Result.DENIED, Result.ERROR, Result.PROTOCOL_ERROR}))

    def download(self, what: str = "download", *, within: float = 0.0) -> tuple[MissionItem, ...]:
        method = getattr(self.raw, _METHODS[self.mission_type][1])
        return tuple(_from_mavsdk(r) for r in _patient(self.drone, f"{what}", method, within=within))

    def clear(self) -> None:
        if self.mission_type is MissionType.MISSION:
            _call(self.drone, "mission clear", self.raw.clear_mission)
        else:
            self.upload((), "clear")


def _deliver(plan: _Plan, items: Sequence[MissionItem], flavour: Flavour, recovery: Recovery,
             holds: dict[MissionType, Holding]) -> None:
    """Upload one plan as :func:`gateway.recovery.deliver` does: a non-atomic plan is read first and
    restored (or cleared) when the upload fails, unless ``keep_partial``; a busy vehicle is waited out.
    ``holds[type]`` says which plan the vehicle holds afterwards."""
    restorable = not atomic(flavour, plan.mission_type) and not recovery.keep_partial
    previous = plan.download(f"{plan.name} download before the upload", within=recovery.refusal_s) \
        if restorable else None
    try:
        plan.upload(items, within=0.0 if restorable else recovery.refusal_s)
        holds[plan.mission_type] = Holding.NEW
    except TransferFailed as failed:
        notes, held = [], Holding.PREVIOUS if atomic(flavour, plan.mission_type) else Holding.PARTIAL
        if recovery.keep_partial and held is Holding.PARTIAL:
            notes.append("kept as asked")
        elif previous is not None:
            kind = "rally points" if plan.mission_type is MissionType.RALLY else plan.name
            try:
                if is_empty(previous, flavour, plan.mission_type):
                    plan.clear()
                    held, done = Holding.NONE, f"cleared the {kind} (it had none before)"
                else:
                    plan.upload(previous, "restore")
                    held, done = Holding.PREVIOUS, f"restored the previous {kind} ({len(previous)} items)"
                notes.append(done)
            except TransferFailed as exc:
                notes.append(f"restoring the previous {kind} failed: {exc}")
        holds[plan.mission_type] = held
        delivery = Delivery(plan.mission_type, Outcome(failed.result, str(failed)), held, notes=notes)
        raise TransferFailed(failed.drone, failed.result, delivery.message) from failed


def _read_param(param: Any, drone: str, name: str) -> tuple[bool, float | int]:
    """``(is_integer, value)`` of the vehicle's parameter ``name``, in its own type."""
    from mavsdk.plugins.param.param import ParamError, ParamResult

    try:
        return True, param.get_param_int(name)
    except ParamError as exc:
        if exc.result is not ParamResult.WRONG_TYPE:
            raise TransferFailed(drone, Verdict.FENCE_NOT_ENABLED,
                                 f"fence not enabled: {drone}: reading {name}: MAVSDK {exc.result.name}") from None
    try:
        return False, param.get_param_float(name)
    except ParamError as exc:
        raise TransferFailed(drone, Verdict.FENCE_NOT_ENABLED,
                             f"fence not enabled: {drone}: reading {name}: MAVSDK {exc.result.name}") from None


def _switch_fence_on(system: Any, drone: str, mission: Any, flavour: Flavour, report: DroneReport) -> None:
    """Set the fence parameters of ``mission`` (read first, in the vehicle's type; a
    :class:`~gateway.fence.ConditionalSetting` only where it decides so), each read back."""
    from mavsdk.plugins.param.param import Param, ParamError

    try:
        settings, notes = fence_parameters(mission, flavour)
    except GatewayInputError as exc:
        raise TransferFailed(drone, Verdict.FENCE_NOT_ENABLED, f"{drone}: {exc}") from exc
    param, kept = Param(system), []
    for setting in settings:
        report.phase = f"setting {setting.name}"
        is_integer, current = _read_param(param, drone, setting.name)
        if isinstance(setting, ConditionalSetting):
            apply, why = setting.decide(current)
            kept += [why] if why else []
            if not apply:
                continue
        try:
            if is_integer:
                param.set_param_int(setting.name, int(setting.value))
            else:
                param.set_param_float(setting.name, float(setting.value))
        except ParamError as exc:
            raise TransferFailed(drone, Verdict.FENCE_NOT_ENABLED, f"fence not enabled: {drone}: setting "
                                                                   f"{setting.name}={setting.value:g}: MAVSDK {exc.result.name}") from None
        _, back = _read_param(param, drone, setting.name)
        if not same(setting.value, back):
            raise TransferFailed(drone, Verdict.FENCE_NOT_ENABLED, f"fence not enabled: {drone}: {setting.name} "
                                                                   f"reads back {back:g}, not {setting.value:g}")
        report.parameters[setting.name] = back
    if settings:
        report.notes.append("fence on: " + ", ".join(f"{n}={v:g}" for n, v in report.parameters.items()))
    if kept:
        report.notes.append("failsafe: " + "; ".join(kept))
    report.notes.extend(notes)


def _read_home(system: Any, drone: str, takeoff: Home, check: HomeCheck) -> HomeOutcome:
    """The vehicle's home and position as MAVSDK's telemetry hears them, judged as the native backend
    judges them. MAVSDK asks for ``HOME_POSITION`` every 2 s until it has one (telemetry_impl.cpp
    ``TelemetryImpl::request_home_position_again``: ``MAV_CMD_REQUEST_MESSAGE``); ``GLOBAL_POSITION_INT`` is
    asked at 1 Hz (``set_rate_position``: ``MAV_CMD_SET_MESSAGE_INTERVAL``) and counts once heard after the
    home (see :mod:`gateway.home`). The home is waited for ``wait_s``, then the position as long as the
    native backend's :data:`~gateway.home.POSITION_ASKS` requests take."""
    from mavsdk.plugins.telemetry.telemetry import Telemetry, TelemetryError

    heard: dict[str, tuple[float, float]] = {}
    lock = threading.Lock()

    def on_home(home: Any, _: Any = None) -> None:
        if math.isfinite(home.latitude_deg) and math.isfinite(home.longitude_deg):
            with lock:
                heard["home"] = (home.latitude_deg, home.longitude_deg)

    def on_position(position: Any, _: Any) -> None:
        with lock:
            if "home" in heard and math.isfinite(position.latitude_deg):
                heard["position"] = (position.latitude_deg, position.longitude_deg)

    telemetry = Telemetry(system)
    try:
        telemetry.subscribe_home(on_home)
        telemetry.subscribe_position(on_position)
        try:
            telemetry.set_rate_position(1.0)
        except TelemetryError:
            pass                                   # a vehicle that streams it anyway, or never tells it
        deadline, position_by = time.monotonic() + check.wait_s, None
        while time.monotonic() < (deadline if position_by is None else min(deadline, position_by)):
            if position_by is None:
                on_home(telemetry.home())          # one MAVSDK heard before the subscription
            with lock:
                if "position" in heard:
                    break
                if "home" in heard and position_by is None:
                    position_by = time.monotonic() + POSITION_ASKS * check.reply_s
            time.sleep(_TELEMETRY_POLL_S)
    finally:
        telemetry.destroy()
    with lock:
        home, position = heard.get("home"), heard.get("position")
    missing = "HOME_POSITION" if home is None else "GLOBAL_POSITION_INT" if position is None else None
    asked = "" if missing is None else f"{missing} asked through MAVSDK's telemetry: none heard"
    return judge(drone, HomeReading(home, position, asked), takeoff, check)


def _one_drone(target: Target, instance: Any, report: DroneReport, *, check: bool, discovery_timeout: float,
               recovery: Recovery, changed: Callable[[], None], enable_fence: bool = True,
               home_check: HomeCheck | None = None) -> None:
    from mavsdk.plugins.mission_raw.mission_raw import MissionRaw

    started = time.monotonic()
    try:
        try:
            system, flavour = _find_system(instance, target.system, discovery_timeout, target.url)
        except TransferFailed as exc:
            raise TransferFailed(target.drone, exc.result, f"{target.drone}: {exc}") from None
        report.system, report.flavour = system.get_system_id(), flavour
        mission = mission_for(target, flavour, flavour.mav_autopilot)
        if home_check is not None:
            report.phase = ReadHome.phase
            changed()
            report.home = _read_home(system, target.drone, mission.home, home_check)
            if not report.home.result.ok:
                raise TransferFailed(target.drone, report.home.result, report.home.message)
            report.notes.append(report.home.message)
        uploads = uploads_of(mission)
        report.counts = {t: len(items) for t, items in uploads}
        report.total_items = sum(report.counts.values()) * (2 if check else 1)
        raw = MissionRaw(system)
        for mission_type, items in uploads:
            report.phase = f"uploading {mission_type.name.lower()}"
            changed()
            _deliver(_Plan(raw, target.drone, mission_type), items, flavour, recovery, report.holds)
            report.done_items += len(items)
        if check:
            for mission_type, items in uploads:
                report.phase = f"verifying {mission_type.name.lower()}"
                changed()
                read = _Plan(raw, target.drone, mission_type).download(f"verify: {mission_type.name.lower()} "
                                                                       f"download")
                report.done_items += len(items)
                report.verified = False
                check_read_back(target.drone, flavour, items, read)
            report.verified = True
        if enable_fence:
            changed()
            _switch_fence_on(system, target.drone, mission, flavour, report)
        report.result, report.phase = Result.SUCCESS, "done"
    except TransferFailed as exc:
        report.result, report.error, report.phase = exc.result, str(exc), "failed"
    finally:
        report.seconds = time.monotonic() - started
        changed()


def upload_fleet(targets: Sequence[Target], *, timing: Timing = Timing(), signing: Signing | None = None,
                 check: bool = True, discovery_timeout: float = DISCOVERY_TIMEOUT_S, recovery: Recovery = Recovery(),
                 enable_fence: bool = True, on_change: Callable[[DroneReport], None] | None = None,
                 clock: Callable[[], float] = time.monotonic, home_check: HomeCheck | None = None) -> list[DroneReport]:
    """As :func:`gateway.fleet.upload_fleet`, through MAVSDK (``clock`` is unused: MAVSDK keeps its own;
    MAVSDK's parameter protocol has its own timing too).

    ``recovery`` as there, except that MAVSDK cannot tell a restart (its transfer just fails):
    ``keep_partial`` and ``refusal_s`` apply, ``restarts`` and ``comeback_s`` do not.
    """
    check_options(timing, signing)
    check_targets(targets)
    from mavsdk import ComponentType, Configuration, ConnectionResult, Mavsdk

    reports = [DroneReport(t.drone, t.url, t.system, retries=None) for t in targets]
    instances: dict[str, Any] = {}
    configs = []
    try:
        work = []
        for target, report in zip(targets, reports):
            if target.url not in instances:
                config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
                configs.append(config)
                instance = instances[target.url] = Mavsdk(config)  # destroyed below, even if connecting raises
                result = ConnectionResult(instance.add_any_connection(mavsdk_url(target.url)))
                if result != ConnectionResult.SUCCESS:
                    instance.destroy()
                    instances[target.url] = result
            instance = instances[target.url]
            if isinstance(instance, ConnectionResult):
                report.result, report.phase = Verdict.LINK_ERROR, "failed"
                report.error = f"link {target.url}: MAVSDK cannot open it ({instance.name})"
                continue
            work.append((target, instance, report))
        with ThreadPoolExecutor(max_workers=max(1, len(work))) as pool:
            futures = [pool.submit(_one_drone, target, instance, report, check=check,
                                   discovery_timeout=discovery_timeout, recovery=recovery, enable_fence=enable_fence,
                                   home_check=home_check,
                                   changed=(lambda r=report: on_change(r)) if on_change else (lambda: None))
                       for target, instance, report in work]
            for future in futures:
                future.result()
    finally:
        for instance in instances.values():
            if not isinstance(instance, ConnectionResult):
                instance.destroy()
        for config in configs:
            config.destroy()
    return reports
