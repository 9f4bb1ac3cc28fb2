"""Send every drone of a fleet its mission, concurrently, and report per drone.

Each drone is a :class:`Target` (its id, link URL, system id and mission). Drones
on the same URL share one :class:`~gateway.link.Link` (several system ids behind
one router or radio); all links and drones run together in one
:func:`gateway.driver.drive` loop. Per drone the work is: wait for its HEARTBEAT
(its autopilot decides the flavour), with a ``home_check`` read its home and position and refuse
it unless it stands at its mission's takeoff point (:mod:`gateway.home`), upload the mission, then the fence and the
rally points when it has them, then — unless ``verify=False`` — download each
plan again and compare every field, and finally switch the uploaded fence on through
the autopilot's fence parameters (:mod:`gateway.fence`), each set and read back
(:class:`gateway.params.SetParam`), then the parameters the mission's times assume (``Mission.parameters``:
the aircraft's climb, descent and landing rates; one the vehicle refuses fails that drone,
``PARAMETERS_NOT_SET``), and for a target with a ``departure`` start its mission at that
time (:mod:`gateway.start`). One drone's failure never stops the others;
:func:`upload_fleet` returns one :class:`DroneReport` per drone, in target order.

:class:`FleetProgress` shows a rich progress bar per drone; :func:`report_table`
is the closing table (items, time, retries, verified, error).
"""

from __future__ import annotations

import enum
import time
from datetime import datetime, timedelta, timezone
from collections import Counter
from dataclasses import dataclass, field, replace
from typing import Callable, Generator, Sequence

from rich.console import Console
from rich.progress import BarColumn, Progress, TaskID, TextColumn, TimeElapsedColumn
from rich.table import Table

from gateway.beside import Beside
from gateway.errors import GatewayError, GatewayInputError, LinkError, TransferFailed
from gateway.driver import Job, drive
from gateway.fence import ConditionalSetting, fence_parameters
from gateway.home import HomeCheck, HomeOutcome, HomeResult, ReadHome
from gateway.link import Link
from gateway.messages import Address
from gateway.params import Encoding, ParamTiming, ReadParam, SetParam
from gateway.protocol import GCS_ADDRESS, Clear, Download, Result, RoundTrip, Timing, Upload
from gateway.recovery import Holding, Recovery, deliver
from gateway.signing import Signing
from gateway.retime import Departures, MovableStart
from gateway.start import StartMission, StartOutcome, StartResult, StartTiming, VehicleClock, on_vehicle_clock
from gateway.verify import compare
from gateway.waits import DISCOVERY_TIMEOUT_S, VehicleInfo, WaitHeartbeat
from missions.errors import MissionError
from missions.items import Flavour, Mission, MissionType
from missions.start import departure_instant, held_departure, ms_of_day, retimed, waits_in_mission

#: The mission types uploaded per drone, in this order (fence and rally only when not empty).
MISSION_TYPE_ORDER = (MissionType.MISSION, MissionType.FENCE, MissionType.RALLY)

MissionSource = Mission | Callable[[Flavour], Mission]
#: What a drone's job does after its upload and start: ``then(target, info, report, utc_offset_s)`` yields
#: more machines on the same link (``zsp fly``'s watch over the flight). For a target with a departure the
#: first of them runs beside the start, from before it arms (:mod:`gateway.beside`: its telemetry asked for
#: and read from then, so that the takeoff is watched from its first instant), and goes on after it.
Then = Callable[..., Generator]


class Verdict(enum.Enum):
    """The fleet's own verdicts on a drone, beside the transfers' :class:`~gateway.protocol.Result` s."""

    VERIFY_MISMATCH = "read-back differs"
    WRONG_FLAVOUR = "mission built for another autopilot"
    NO_MISSION = "the route cannot become a mission"
    WRONG_START = "mission does not wait for its departure"
    NOT_FOUND = "drone not found"
    LINK_ERROR = "link error"
    FENCE_NOT_ENABLED = "fence parameters not set"
    PARAMETERS_NOT_SET = "flight parameters not set"
    CANCELLED = "kept on the ground by a re-plan"

    @property
    def ok(self) -> bool:
        return False


@dataclass(frozen=True)
class Target:
    """One drone to send a mission to.

    ``mission`` is a :class:`Mission`, or a function building it for the flavour
    the drone's HEARTBEAT announces (what ``zsp upload`` passes). With ``departure`` (a UTC time)
    the mission is started at that time once uploaded (:mod:`gateway.start`); an ArduPilot mission
    must then begin with its ``NAV_DELAY`` items until that time (:mod:`missions.start`).
    """

    drone: str
    url: str
    system: int | None
    mission: MissionSource
    departure: datetime | None = None


@dataclass
class DroneReport:
    """What happened to one drone; updated live while the fleet runs."""

    drone: str
    url: str
    system: int | None
    result: Result | Verdict | StartResult | HomeResult | None = None
    flavour: Flavour | None = None   # once its HEARTBEAT said
    error: str | None = None
    phase: str = "waiting for HEARTBEAT"
    counts: dict[MissionType, int] = field(default_factory=dict)
    holds: dict[MissionType, Holding] = field(default_factory=dict)   # which plan the vehicle holds
    plan_ids: dict[MissionType, int] = field(default_factory=dict)
    retries: int | None = 0   # None: the backend does not tell
    verified: bool | None = None
    #: The upload's time (s): until the vehicle holds its mission and parameters, before any start or watch.
    seconds: float = 0.0
    notes: list[str] = field(default_factory=list)
    #: The fence parameters and then the mission's flight parameters set and read back, in the order they were set.
    parameters: dict[str, float | int] = field(default_factory=dict)
    done_items: int = 0      # items of the finished transfers
    in_flight: int = 0       # items of the running transfer so far
    total_items: int = 0
    #: How the start at the departure went (targets with a ``departure`` only).
    start: StartOutcome | None = None
    #: Where the vehicle stood against its mission's takeoff point (with a home check only).
    home: HomeOutcome | None = None
    #: The mission as uploaded, once it is (an ArduPilot start written on the vehicle's clock may hold one
    #: more NAV_DELAY item than the mission built: :func:`gateway.start.on_vehicle_clock`).
    mission: Mission | None = None

    @property
    def ok(self) -> bool:
        return self.result is Result.SUCCESS

    @property
    def items(self) -> int:
        return self.counts.get(MissionType.MISSION, 0)

    @property
    def home_offset_m(self) -> float | None:
        """How far the vehicle stood from its mission's takeoff point, metres to the mm (None: not read)."""
        offset = None if self.home is None else self.home.offset_m
        return None if offset is None else round(offset, 3)


def check_targets(targets: Sequence[Target]) -> None:
    """Refuse a target list with a drone twice, an address twice, a shared link without system ids, or
    a departure that is not a time with its time zone."""
    seen_ids: set[str] = set()
    seen_addresses: dict[tuple[str, int | None], str] = {}
    for target in targets:
        departure = target.departure
        if departure is not None and not (isinstance(departure, datetime) and departure.utcoffset() is not None):
            raise GatewayInputError(f"drone {target.drone!r}: departure {departure!r} is not a date and time "
                                    "with its time zone")
        if target.drone in seen_ids:
            raise GatewayInputError(f"drone {target.drone!r} is listed twice")
        seen_ids.add(target.drone)
        key = (target.url, target.system)
        if key in seen_addresses:
            raise GatewayInputError(f"drones {seen_addresses[key]!r} and {target.drone!r} both use "
                                    f"system {target.system} on {target.url}")
        seen_addresses[key] = target.drone
    per_url = Counter(t.url for t in targets)
    for target in targets:
        if target.system is None and per_url[target.url] > 1:
            raise GatewayInputError(f"link {target.url} carries {per_url[target.url]} drones: "
                                    f"give drone {target.drone!r} its system id")


def mission_for(target: Target, flavour: Flavour, autopilot: int) -> Mission:
    """The target's mission for the vehicle's flavour; a fixed one must be numbered for it.

    A builder that cannot make the mission (a :class:`~missions.errors.MissionError`) fails this
    drone only, with ``NO_MISSION``.
    """
    try:
        mission = target.mission(flavour) if callable(target.mission) else target.mission
    except MissionError as exc:
        raise TransferFailed(target.drone, Verdict.NO_MISSION, f"{target.drone}: {exc}") from exc
    if mission.flavour.home_is_item0 != flavour.home_is_item0:
        raise TransferFailed(target.drone, Verdict.WRONG_FLAVOUR,
                             f"{target.drone}: the mission was built for {mission.flavour.value}, the "
                             f"HEARTBEAT says {flavour.value} (autopilot {autopilot})")
    return mission


def uploads_of(mission: Mission) -> list[tuple[MissionType, tuple]]:
    """What to upload, in order: the mission always, the fence and rally points when present."""
    return [(t, mission.of_type(t)) for t in MISSION_TYPE_ORDER if t is MissionType.MISSION or mission.of_type(t)]


def check_read_back(drone: str, flavour: Flavour, sent: Sequence, read: Sequence) -> None:
    """Raise ``TransferFailed(VERIFY_MISMATCH)`` when a read-back differs from what was sent
    (:func:`gateway.verify.compare`, with the rules of the vehicle's flavour)."""
    mismatch = compare(sent, read, flavour=flavour)
    if mismatch is not None:
        raise TransferFailed(drone, Verdict.VERIFY_MISMATCH, f"{drone}: {mismatch}")


def _drone_script(target: Target, link: Link, report: DroneReport, *, check: bool, discovery_timeout: float,
                  recovery: Recovery, enable_fence: bool, param_timing: ParamTiming, start_timing: StartTiming,
                  utc_offset_s: float, home_check: HomeCheck | None, then: Then | None = None,
                  departures: Departures | None = None):
    """The job of one drone: wait for its HEARTBEAT, then :func:`transfer_script`, then ``then``'s machines."""
    wait = yield WaitHeartbeat(target.system, discovery_timeout, heard=link.heard, where=link.url)
    info = wait.info
    report.system, report.flavour = info.address.system, info.flavour
    return (yield from transfer_script(target, info, report, own=link.own, timing=link.timing,
                                       rtt=link.round_trip(info.address.system), check=check, recovery=recovery,
                                       enable_fence=enable_fence, param_timing=param_timing,
                                       start_timing=start_timing, utc_offset_s=utc_offset_s,
                                       home_check=home_check, departures=departures, then=then))


def transfer_script(target: Target, info: VehicleInfo, report: DroneReport, *, own: Address = GCS_ADDRESS,
                    timing: Timing = Timing(), rtt: RoundTrip | None = None, check: bool = True,
                    recovery: Recovery = Recovery(), enable_fence: bool = True,
                    param_timing: ParamTiming = ParamTiming(), start_timing: StartTiming = StartTiming(),
                    utc_offset_s: float = 0.0, home_check: HomeCheck | None = None,
                    departures: Departures | None = None, then: Then | None = None):
    """Upload every plan of the target's mission to a found vehicle, verify each by download,
    then (``enable_fence``) set the fence parameters and read each back (:mod:`gateway.fence`), then the
    mission's flight parameters (``Mission.parameters``), each read back.
    With a ``home_check`` the vehicle's home and position are read first (:class:`gateway.home.ReadHome`):
    one that does not stand at its mission's takeoff point, or tells no home, fails with nothing uploaded.

    A generator of sans-IO machines (sent back when finished), for :class:`~gateway.driver.Job`
    or any other driver. Each plan goes through :func:`gateway.recovery.deliver` (restarts,
    refusals while booting, the previous plan restored after a failed non-atomic upload);
    ``report.holds`` says which plan the vehicle holds. An upload whose final ack was lost
    (``NO_FINAL_ACK``) counts as delivered only when its read-back matches. The fence parameters
    are worked out before anything is sent, so altitudes no parameter can hold fail the drone
    before its upload. A target with a ``departure`` is then started at that time (:mod:`gateway.start`;
    ``utc_offset_s`` turns the driver's clock into UTC); an ArduPilot mission that does not wait until
    that second fails the drone before anything is sent. An ArduPilot mission that waits for its
    departure (first ``NAV_DELAY`` items, on the vehicle's clock) is first written for that clock: it is
    read (:class:`gateway.start.VehicleClock`) and the items written for its offset from ours
    (:func:`gateway.start.on_vehicle_clock`), which the start is told. With ``departures``, a move posted
    there before the start arms (:mod:`gateway.retime`) re-times it: the new mission uploaded and verified,
    then started at the new time; a cancellation, or any move once the start has begun to arm (the start
    stopped, the vehicle disarmed; or once the start is over, by its watch before it leaves the ground),
    clears the mission and fails the drone ``CANCELLED``.
    ``then``'s machines follow (:data:`Then`; a started target's first one beside its start, begun anew
    for each start a move replaces).
    """
    mission = mission_for(target, info.flavour, info.autopilot)
    delay_seq = _start_item(target, mission, info.flavour)
    fence_settings, fence_notes = _fence_settings(target.drone, mission, info.flavour) if enable_fence else ((), ())
    if home_check is not None:
        report.phase = ReadHome.phase
        read = yield ReadHome(mission.home, vehicle=info.address, own=own, check=home_check, drone=target.drone)
        report.home = read.outcome
        if not read.outcome.result.ok:
            raise TransferFailed(target.drone, read.outcome.result, read.outcome.message)
        report.notes.append(read.outcome.message)
    clock_offset = 0.0
    if waits_in_mission(info.flavour) and held_departure(mission) is not None:
        # its NAV_DELAY runs on the vehicle's clock: measured first, the departure written in its time
        report.phase = "reading the vehicle's clock"
        clock = yield VehicleClock(vehicle=info.address, own=own, utc_offset_s=utc_offset_s,
                                   start_timing=start_timing, drone=target.drone)
        mission, clock_offset, clock_note = on_vehicle_clock(target.drone, mission, target.departure, clock.outcome,
                                                             start_timing)
        report.notes.append(clock_note)
        delay_seq = _start_item(target, mission, info.flavour, clock_offset)
    uploads = uploads_of(mission)
    report.mission = mission
    report.counts = {t: len(items) for t, items in uploads}
    report.total_items = sum(report.counts.values()) * (2 if check else 1)
    common = dict(vehicle=info.address, own=own, timing=timing, drone=target.drone,
                  rtt=rtt if rtt is not None else RoundTrip())
    yield from _send_plans(uploads, report, info.flavour, check=check, recovery=recovery, common=common)
    yield from _enable_fence(report, fence_settings, vehicle=info.address, own=own, drone=target.drone,
                             encoding=Encoding.for_flavour(info.flavour), timing=param_timing)
    report.notes.extend(fence_notes)
    yield from _hold_flight_parameters(report, mission.parameters, vehicle=info.address, own=own, drone=target.drone,
                                       encoding=Encoding.for_flavour(info.flavour), timing=param_timing)
    while target.departure is not None:
        report.phase = f"waiting for its departure at {target.departure.astimezone(timezone.utc):%H:%M:%S} UTC"
        start = StartMission(target.departure.timestamp(), vehicle=info.address, flavour=info.flavour,
                             delay_seq=delay_seq, utc_offset_s=utc_offset_s, own=own, timing=start_timing,
                             drone=target.drone, clock_offset_s=clock_offset)
        machine = start if departures is None else MovableStart(start, departures, target.drone)
        watching = then(target, info, report, utc_offset_s) if then is not None else iter(())
        companion = next(watching, None)                 # the watch, beside the start from before it arms
        start = yield (machine if companion is None else Beside(machine, companion))
        moved = getattr(start, "moved", None)
        # a stop whose disarm was refused or never seen: the vehicle may have left, its watch keeps it
        unstopped = companion is not None and start.outcome is not None \
            and start.outcome.result is StartResult.STOPPED and start.outcome.disarmed is False
        if companion is not None and (moved is not None or not (start.outcome.result.ok or unstopped)):
            getattr(companion, "cancel", lambda: None)()   # this start never flew: its watch is dropped
        if moved is not None and moved.departure is None:
            report.start = start.outcome                    # stopped once it had begun to arm: disarmed
            message = f"{target.drone}: stays on the ground: {moved.reason}" if start.outcome is None \
                else start.outcome.message
            yield from _clear_mission(report, common, message, Verdict.CANCELLED, info.flavour)
        if moved is not None:
            # re-timed before it armed: the new mission (its NAV_DELAY for the new time, on the vehicle's clock)
            target = replace(target, departure=moved.departure, mission=moved.mission)
            mission = mission_for(target, info.flavour, info.autopilot)
            if clock_offset:
                mission = retimed(mission, target.departure + timedelta(seconds=clock_offset))
            delay_seq = _start_item(target, mission, info.flavour, clock_offset)
            report.notes.append(f"re-timed to {target.departure.astimezone(timezone.utc):%H:%M:%S.%f} UTC"[:-3])
            yield from _send_plans([(MissionType.MISSION, mission.of_type(MissionType.MISSION))], report,
                                   info.flavour, check=check, recovery=recovery, common=common)
            report.mission = mission
            continue
        report.start = start.outcome
        if not start.outcome.result.ok and not unstopped:
            message = start.outcome.message
            if start.outcome.result in STAYED_ON_THE_GROUND:    # a mission it must not fly at another time
                yield from _clear_mission(report, common, message, start.outcome.result, info.flavour)
            raise TransferFailed(target.drone, start.outcome.result, message)
        report.notes.append(f"not stopped: {start.outcome.message}; its watch has it" if unstopped
                            else f"left {start.outcome.late_s:+.2f} s from its departure")
        if companion is not None:
            report.phase = getattr(companion, "phase", report.phase)
            getattr(companion, "alone", lambda: None)()
            yield start.rest()
            if departures is not None and departures.pending(target.drone) \
                    and getattr(companion, "stopped_on_ground", False):   # its watch stopped it before its takeoff
                reason = departures.reason(target.drone)
                departures.take(target.drone)
                yield from _clear_mission(report, common, f"{target.drone}: stopped on the ground: {reason}; it is "
                                          "disarmed", Verdict.CANCELLED, info.flavour)
        yield from watching
        return report
    if then is not None:
        yield from then(target, info, report, utc_offset_s)
    return report


def _send_plans(uploads, report: DroneReport, flavour: Flavour, *, check: bool, recovery: Recovery, common: dict):
    """Upload each ``(mission type, items)`` of ``uploads``, then (``check``) download each and compare it."""
    for mission_type, items in uploads:
        name = mission_type.name.lower()
        report.phase = f"uploading {name}"
        delivery = yield from deliver(items, mission_type, flavour=flavour, recovery=recovery, **common)
        report.retries += delivery.retries
        report.holds[mission_type] = delivery.holds
        result = delivery.outcome.result
        if result is Result.NO_FINAL_ACK and check:
            report.notes.append(f"{name}: final ack lost, confirmed by read-back")
        elif not result.ok:
            raise TransferFailed(report.drone, result, delivery.message)
        report.notes += (f"{name}: {note}" for note in delivery.notes)
        report.done_items += len(items)
        if delivery.outcome.plan_id is not None:
            report.plan_ids[mission_type] = delivery.outcome.plan_id
    if check:
        for mission_type, items in uploads:
            report.phase = f"verifying {mission_type.name.lower()}"
            down = yield Download(mission_type, **common)
            _account(report, down, "verify: ")
            report.verified = False
            check_read_back(report.drone, flavour, items, down.outcome.items)
            report.holds[mission_type] = Holding.NEW
        report.verified = True


def _clear_mission(report: DroneReport, common: dict, message: str, result, flavour: Flavour):
    """Clear the mission of a drone that stays on the ground (it must not leave at another time), read back
    that it holds none (``MISSION_REQUEST_LIST``: no item, or an ArduPilot's home alone), then fail it.

    An ArduCopter clears a mission that runs in AUTO once it is disarmed (``AP_Mission::clear`` refuses only
    armed and running, since ArduPilot PR #23301; seen on ArduCopter V4.7.0-dev SITL,
    tests/test_real_arducopter_stop.py), so a disarmed vehicle needs no mode change first."""
    report.phase = "clearing its mission"
    cleared = yield Clear(MissionType.MISSION, **common)
    if not cleared.outcome.result.ok:
        raise TransferFailed(report.drone, result, f"{message}; clearing its mission failed, it still holds it: "
                             f"{cleared.outcome.message}")
    report.phase = "checking its mission is gone"
    down = yield Download(MissionType.MISSION, **common)
    if not down.outcome.result.ok:
        raise TransferFailed(report.drone, result, f"{message}; its mission clear was acked, but reading it back "
                             f"failed: {down.outcome.message}")
    left = [item for item in down.outcome.items if not (flavour is Flavour.ARDUPILOT and item.seq == 0)]
    if left:
        raise TransferFailed(report.drone, result, f"{message}; its mission clear was acked, but it still holds "
                             f"{len(left)} items")
    report.holds[MissionType.MISSION] = Holding.NONE
    raise TransferFailed(report.drone, result, f"{message}; its mission was cleared, so that it cannot leave at "
                         "another time")


#: Starts that ended with the vehicle on the ground, never started: its mission (an ArduPilot's NAV_DELAY
#: would hold it until that time tomorrow; a PX4's leaves whenever started) is cleared.
STAYED_ON_THE_GROUND = frozenset({StartResult.MISSED, StartResult.NO_VEHICLE_TIME, StartResult.CLOCK_OFFSET,
                                  StartResult.REFUSED, StartResult.STOPPED})


def _start_item(target: Target, mission: Mission, flavour: Flavour, clock_offset_s: float = 0.0) -> int | None:
    """The seq of the mission's last start item (``NAV_DELAY``) when the flavour waits in the mission,
    checked to hold it until the target's departure: a mission that would leave at another time is
    never uploaded."""
    if target.departure is None or not waits_in_mission(flavour):
        return None
    held = held_departure(mission)
    want = departure_instant(target.departure + timedelta(seconds=clock_offset_s))   # on the vehicle's clock
    if held is None or held.departure_ms != ms_of_day(want):
        says = "no first NAV_DELAY" if held is None else f"NAV_DELAY items until {_time_of_day(held.departure_ms)}"
        raise TransferFailed(target.drone, Verdict.WRONG_START, f"{target.drone}: the mission has {says} UTC, "
                             f"its departure is {_time_of_day(ms_of_day(want))} UTC")
    return held.last_seq


def _time_of_day(ms: int) -> str:
    seconds, milli = divmod(ms, 1000)
    return f"{seconds // 3600:02d}:{seconds // 60 % 60:02d}:{seconds % 60:02d}.{milli:03d}"


def _fence_settings(drone: str, mission: Mission, flavour: Flavour):
    try:
        return fence_parameters(mission, flavour)
    except GatewayInputError as exc:
        raise TransferFailed(drone, Verdict.FENCE_NOT_ENABLED, f"{drone}: {exc}") from exc


def _enable_fence(report: DroneReport, settings, **common):
    """Set each fence parameter and read it back (:func:`_set_parameters`); one note says what is on, one
    what the failsafes keep, and why."""
    done, kept = yield from _set_parameters(report, settings, verdict=Verdict.FENCE_NOT_ENABLED,
                                            failure="fence not enabled", **common)
    if settings:
        report.notes.append("fence on: " + ", ".join(f"{n}={v:g}" for n, v in done.items()))
    if kept:
        report.notes.append("failsafe: " + "; ".join(kept))


def _hold_flight_parameters(report: DroneReport, settings, **common):
    """Set each parameter the mission's times assume (``Mission.parameters``) and read it back; one note."""
    done, _ = yield from _set_parameters(report, settings, verdict=Verdict.PARAMETERS_NOT_SET,
                                         failure="flight parameters not set", **common)
    if settings:
        report.notes.append("flies as planned with: " + ", ".join(f"{n}={v:g}" for n, v in done.items()))


def _set_parameters(report: DroneReport, settings, *, verdict: Verdict, failure: str, drone: str, **common):
    """Set each ``(name, value)`` and read it back, into ``report.parameters``; the first that fails fails the
    drone with ``verdict``, its message after ``failure``. A :class:`~gateway.fence.ConditionalSetting` is
    read first and set only where its ``decide`` says so (its type then known). Returns the values read
    back and the reasons of what was kept."""
    done, kept = {}, []
    for setting in settings:
        name, value = setting
        report.phase = f"setting {name}"
        param_type = None
        if isinstance(setting, ConditionalSetting):
            read = yield ReadParam(name, drone=drone, **common)
            report.retries += read.outcome.retries
            if not read.outcome.result.ok:
                raise TransferFailed(drone, verdict, f"{failure}: {read.outcome.message}")
            apply, why = setting.decide(read.outcome.parameter.value)
            kept += [why] if why else []
            if not apply:
                continue
            param_type = int(read.outcome.parameter.type)
        step = yield SetParam(name, value, param_type=param_type, drone=drone, **common)
        report.retries += step.outcome.retries
        if not step.outcome.result.ok:
            raise TransferFailed(drone, verdict, f"{failure}: {step.outcome.message}")
        done[name] = report.parameters[name] = step.outcome.parameter.value
    return done, kept


def _account(report: DroneReport, machine: Download, prefix: str = "") -> None:
    report.retries += machine.outcome.retries
    if not machine.outcome.result.ok:
        raise TransferFailed(report.drone, machine.outcome.result, prefix + machine.outcome.message)
    report.done_items += machine.progress[1]


def upload_fleet(targets: Sequence[Target], *, timing: Timing = Timing(), signing: Signing | None = None,
                 check: bool = True, discovery_timeout: float = DISCOVERY_TIMEOUT_S, recovery: Recovery = Recovery(),
                 enable_fence: bool = True, param_timing: ParamTiming = ParamTiming(),
                 on_change: Callable[[DroneReport], None] | None = None,
                 clock: Callable[[], float] = time.monotonic, start_timing: StartTiming = StartTiming(),
                 utc: Callable[[], float] = time.time, home_check: HomeCheck | None = None,
                 then: Then | None = None, on_link: Callable[[Link], None] | None = None,
                 speedup: float = 1.0, departures: Departures | None = None) -> list[DroneReport]:
    """Upload (and verify) every target's mission concurrently, switch its fence on (unless
    ``enable_fence=False``) and start it at its ``departure`` when it has one; one report per target,
    in order. ``utc`` is the UTC clock the departures are read on. With a ``home_check`` a vehicle
    that does not stand at its mission's takeoff point is refused before anything is uploaded to it
    (:mod:`gateway.home`; None: not checked). ``then`` continues each drone's job after its start on
    the same link (:data:`Then`; its first machine beside the start, from before the arming); ``on_link`` sees each link once opened; ``speedup`` is how fast ``clock``
    runs against the wall (:func:`gateway.driver.drive`); ``departures`` carries a re-plan's new departures
    to the drones not yet started (:mod:`gateway.retime`)."""
    check_targets(targets)
    reports = [DroneReport(t.drone, t.url, t.system) for t in targets]
    utc_offset_s = utc() - clock()                          # one for the fleet: every start on one clock
    links: dict[str, Link] = {}
    jobs: list[Job] = []
    job_reports: list[DroneReport] = []                     # each job's report
    try:
        for target, report in zip(targets, reports):
            link = links.get(target.url)
            if link is None:
                try:
                    link = links[target.url] = Link(target.url, timing=timing, signing=signing).open()
                except LinkError as exc:
                    _close(report, Verdict.LINK_ERROR, str(exc), 0.0)
                    continue
                if on_link is not None:
                    on_link(link)
            job = Job(link, target.system,
                      _drone_script(target, link, report, check=check, discovery_timeout=discovery_timeout,
                                    recovery=recovery, enable_fence=enable_fence, param_timing=param_timing,
                                    start_timing=start_timing, utc_offset_s=utc_offset_s, home_check=home_check,
                                    then=then, departures=departures),
                      on_change=_reporter(report, on_change))
            jobs.append(job)
            job_reports.append(report)
        try:
            drive(jobs, clock=clock, speedup=speedup)
        except KeyboardInterrupt:
            raise KeyboardInterrupt(_stand_down(jobs, job_reports, clock=clock, speedup=speedup)) from None
    finally:
        for link in links.values():
            link.close()
    return reports


#: Why an interrupted fleet stops the starts it was running.
INTERRUPTED = "interrupted (Ctrl-C) before it left"


def _stand_down(jobs: Sequence[Job], reports: Sequence[DroneReport], *, clock: Callable[[], float],
                speedup: float) -> str:
    """After an interrupt (Ctrl-C), so that no vehicle is left armed, holding a mission that takes off at its
    departure with nobody watching, or half a plan: every start not over yet is stopped (a vehicle that may be
    armed is disarmed, :meth:`gateway.start.StartMission.stop`), every upload under way ended ``INTERRUPTED``,
    and their jobs driven on: the stopped start's mission cleared (``StartResult.STOPPED`` is a start that stayed
    on the ground), the interrupted plan undone by :func:`gateway.recovery.deliver` (the previous one restored).
    Every other job ends where it is (an airborne vehicle flies its mission on). Another interrupt cuts this
    short. Returns, per drone not done, what its report then says."""
    now, stopping = clock(), []
    unfinished = [report for job, report in zip(jobs, reports) if not job.done]
    for job in jobs:
        stop = None if job.done else _stop_of(job.machine, now)
        if stop is not None:
            job.interrupt(now, stop)
            stopping.append(job)
    drive(stopping, clock=clock, speedup=speedup)
    return "; ".join(report.error or f"{report.drone}: interrupted while {report.phase}, left as it is (in the air, "
                     "it flies the mission it holds on, no longer watched)" for report in unfinished)


def _stop_of(machine, now: float) -> Callable[[object], list] | None:
    """How to stop a job's machine on an interrupt: the :class:`StartMission` it is or runs (beside a watch,
    movable by a re-plan), or the :class:`Upload` it is; None for any other."""
    start = getattr(machine, "start_mission", getattr(machine, "main", machine))
    if isinstance(start, StartMission) and not start.done:
        return lambda _: start.stop(now, INTERRUPTED)
    if isinstance(machine, Upload) and not machine.done:
        return lambda _: machine.interrupt(now)
    return None


def _reporter(report: DroneReport, on_change: Callable[[DroneReport], None] | None) -> Callable[[Job], None]:
    uploaded_at: list[float] = []                       # when the start (the first machine after the upload) began
    def changed(job: Job) -> None:
        report.in_flight = getattr(job.machine, "progress", (0, 0))[0]
        if isinstance(job.machine, (StartMission, MovableStart, Beside)):
            if not uploaded_at:
                uploaded_at.append(job.machine_started_at)
            if job.machine.step_shown:
                report.phase = job.machine.phase            # arming, holding, disarming ...
        if job.done:
            elapsed = (uploaded_at[0] if uploaded_at else job.finished_at or 0.0) - (job.started_at or 0.0)
            if job.error is None:
                _close(report, Result.SUCCESS, None, elapsed)
            else:
                _close(report, _result_of(job.error), str(job.error), elapsed)
        if on_change:
            on_change(report)
    return changed


def _result_of(error: GatewayError) -> Result | Verdict:
    if isinstance(error, TransferFailed):
        return error.result
    return Verdict.NOT_FOUND if isinstance(error, TimeoutError) else Verdict.LINK_ERROR


def _close(report: DroneReport, result: Result | Verdict, error: str | None, seconds: float) -> None:
    report.result, report.error, report.seconds = result, error, seconds
    report.phase = "done" if result.ok else "failed"


class FleetProgress:
    """A rich progress bar per drone; pass :meth:`update` as ``on_change``."""

    def __init__(self, targets: Sequence[Target], console: Console | None = None) -> None:
        self.progress = Progress(TextColumn("{task.fields[drone]:>10}"), BarColumn(), TextColumn("{task.description}"),
                                 TimeElapsedColumn(), console=console or Console(stderr=True), transient=False)
        self._tasks: dict[str, TaskID] = {t.drone: self.progress.add_task("waiting for HEARTBEAT", total=1,
                                                                          drone=t.drone) for t in targets}

    def __enter__(self) -> "FleetProgress":
        self.progress.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.progress.stop()

    def update(self, report: DroneReport) -> None:
        total = max(report.total_items, 1)
        status = report.phase if report.result is None else ("ok" if report.ok else report.result.value)
        self.progress.update(self._tasks[report.drone], total=total,
                             completed=total if report.result is not None else report.done_items + report.in_flight,
                             description=status)


def report_table(reports: Sequence[DroneReport]) -> Table:
    """The closing table: one row per drone."""
    table = Table(title="mission upload", title_justify="left")
    for name, justify in (("drone", "left"), ("system", "right"), ("link", "left"), ("items", "right"),
                          ("time", "right"), ("retries", "right"), ("verified", "center"),
                          ("holds", "left"), ("plan id", "right"), ("error", "left"), ("notes", "left")):
        table.add_column(name, justify=justify, overflow="fold")
    for r in reports:
        extra = " ".join(f"+{n} {t.name.lower()}" for t, n in r.counts.items() if t is not MissionType.MISSION)
        verified = {True: "[green]yes[/]", False: "[red]no[/]", None: "-"}[r.verified]
        plan_id = r.plan_ids.get(MissionType.MISSION)
        table.add_row(r.drone, "-" if r.system is None else str(r.system), r.url,
                      f"{r.items} {extra}".strip() if r.counts else "-", f"{r.seconds:.2f} s",
                      "-" if r.retries is None else str(r.retries),
                      verified, _holds_cell(r), "-" if plan_id is None else f"{plan_id:#010x}",
                      "" if r.ok else f"[red]{r.error}[/]", "; ".join(r.notes))
    return table


def _holds_cell(report: DroneReport) -> str:
    """Which plan the vehicle holds: the mission's holding, and the others' where they differ."""
    mission = report.holds.get(MissionType.MISSION)
    if mission is None:
        return "-"
    parts = [mission.value] + [f"{t.name.lower()}: {h.value}" for t, h in report.holds.items()
                               if t is not MissionType.MISSION and h is not mission]
    colour = "red" if Holding.PARTIAL in report.holds.values() else "green" if report.ok else "yellow"
    return f"[{colour}]{', '.join(parts)}[/]"
