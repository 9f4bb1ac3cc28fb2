"""The failsafe return on the real ArduCopter (SITL): a drone pushed out of its corridor comes back on the airways.

Issue 22, item 3. ``zsp upload`` sets ``FENCE_ACTION`` 5, "SmartRTL or Land" (:mod:`gateway.fence`).
drone-006 of simulation-2 flies its mission into the airways; at its tenth mission item it is
switched to GUIDED and pushed sideways at 5 m/s (velocity targets: ``ModeGuided::set_destination``
refuses a position outside the fence, ``AC_PolyFence_loader`` via ``check_destination_within_fence``)
with simple avoidance off (``AVOID_ENABLE`` 0, else ``AC_Avoid::adjust_velocity`` stops it at the
fence) until the polygon fence is breached. ``GLOBAL_POSITION_INT`` is recorded from the breach
(``FENCE_STATUS.breach_time``, on the vehicle's clock) to the disarm, and judged against the uploaded
corridor polygon (the same 1e-7 degree vertices the vehicle holds) and the scenario's no-fly volumes.

What the return may do, and why (``libraries/AP_SmartRTL/AP_SmartRTL.cpp``, ``ArduCopter/mode_smart_rtl.cpp``):

* it begins outside: ``ModeSmartRTL::init`` sets the stopping point as its first target
  (``AC_PosControl::get_stopping_point_xy_cm``: ``stopping_distance`` of ``AP_Math/control.cpp``,
  ``v²/(2a) + a/(2p²)`` with ``a`` = ``WPNAV_ACCEL`` and ``p`` = ``PSC_POSXY_P``, read from the
  vehicle), so the deepest point may be the breach depth plus that distance, plus
  :data:`TRACKING_M` for the position controller's overshoot;
* it then retraces the recorded path, simplified within ``SRTL_ACCURACY`` / 2
  (``SMARTRTL_SIMPLIFY_EPSILON``): once back inside the corridor no sample may be outside by more
  than that (:data:`RETRACE_M`), and the fence is breached only once (``FENCE_STATUS.breach_count``);
* no sample inside a no-fly volume (3-D: its shape and its floor-to-ceiling band);
* it lands at its first recorded point, where the drone armed (the mission's origin, home):
  ``pre_land_position_run`` with ``RTL_ALT_FINAL`` 0, then disarms.

The second test flies the same with ``FENCE_ACTION`` 1 (the straight RTL it replaces) and checks
that this one does leave the corridor, far beyond the SmartRTL bound. Both print what they measured.
Skipped like tests/test_real_arducopter.py without the binary or a network namespace.
"""

from __future__ import annotations

import contextlib
import io
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from _real_sitl import real_copter, require_sitl, table_row

pytestmark = [pytest.mark.sitl, pytest.mark.timeout(480)]

require_sitl()

from pymavlink import mavutil  # noqa: E402
from shapely.geometry import Point, Polygon  # noqa: E402

from gateway.dialect import mavlink  # noqa: E402
from missions.build import SMARTRTL_ACCURACY_M, smartrtl_points_needed  # noqa: E402
from missions.fence import fence_shapes  # noqa: E402
from missions.items import Command, Flavour, Mission  # noqa: E402
from planner.airspace.geo import LocalProjection  # noqa: E402
from sitl_stubs.ardupilot_telemetry import Monitor  # noqa: E402
from zsp.cli import main  # noqa: E402
from zsp.jobs import mission_builder, plan_routes  # noqa: E402
from zsp.scenario import load_scenario  # noqa: E402

SCENARIO, DRONE = "simulation-2", "drone-006"
#: simulation-2's streets are in Aguascalientes; its layers are above home, here the ground's height.
GROUND_AMSL_M = 1880.0
#: The mission item (MISSION_CURRENT) at which the drone is pushed out, and how fast.
PUSH_AT_ITEM, PUSH_SPEED_M_S = 10, 5.0
#: Position-controller overshoot allowed beyond the computed stopping point, metres.
TRACKING_M = 0.5
#: How far outside the retraced path may stray once back in: the simplification's epsilon.
RETRACE_M = SMARTRTL_ACCURACY_M / 2
#: ArduCopter custom modes (``ArduCopter/mode.h``, ``Mode::Number``).
AUTO, GUIDED, RTL, LAND, SMART_RTL = 3, 4, 6, 9, 21
#: ``SET_POSITION_TARGET_LOCAL_NED`` type mask: velocity only (position, acceleration, yaw ignored).
VELOCITY_ONLY = 0b0000110111000111
#: Telemetry asked for (ArduPilot sends it only when asked), Hz of the vehicle's clock.
STREAMS = {mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 10, mavlink.MAVLINK_MSG_ID_HEARTBEAT: 10,
           mavlink.MAVLINK_MSG_ID_FENCE_STATUS: 10, mavlink.MAVLINK_MSG_ID_MISSION_CURRENT: 2,
           mavlink.MAVLINK_MSG_ID_SYS_STATUS: 2, mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 2}


@dataclass(frozen=True)
class Plan:
    """The drone's mission as ``zsp upload`` builds it, its corridor in metres and the no-fly volumes."""

    mission: Mission
    system: int
    projection: LocalProjection
    corridor: Polygon
    volumes: tuple

    @property
    def home(self) -> tuple[float, float, float]:
        return self.mission.home.lat, self.mission.home.lon, GROUND_AMSL_M

    def outside_m(self, lat: float, lon: float) -> float:
        """How far ``(lat, lon)`` is outside the corridor polygon (0 inside or on it)."""
        point = Point(self.projection.to_xy([(lat, lon)])[0])
        return 0.0 if self.corridor.covers(point) else self.corridor.exterior.distance(point)

    def volumes_at(self, lat: float, lon: float, alt: float) -> list[str]:
        return [v.name for v in self.volumes if v.floor_m <= alt <= v.ceiling_m and v.shape.covers(Point(lon, lat))]


@pytest.fixture(scope="module")
def plan() -> Plan:
    scenario = load_scenario(SCENARIO)
    route = next(r for r in plan_routes(scenario, "dijkstra") if r.drone.id == DRONE)
    mission = mission_builder(scenario, route.drone, route.route)(Flavour.ARDUPILOT)
    projection = LocalProjection(mission.home.lat, mission.home.lon)
    (polygon,) = fence_shapes(mission.fence)
    return Plan(mission, scenario.vehicles[DRONE].system_id, projection,
                Polygon(projection.to_xy(polygon.vertices)), tuple(scenario.airspace.network.volumes))


@dataclass
class Return:
    """The recorded return: from the breach (vehicle clock) to the disarm."""

    breach_ms: int
    breach_count: int
    samples: list[tuple[int, float, float, float, float]]
    outside: list[float]
    modes: list[tuple[int, int]]        # from the push on
    texts: list[tuple[int, str]]
    stop_bound_m: float
    srtl_points: int | None = None
    srtl_actions: set[int] = field(default_factory=set)

    @property
    def deepest_m(self) -> float:
        return max(self.outside)

    @property
    def reentry(self) -> int | None:
        """Index of the first sample back inside after the deepest one."""
        deepest = self.outside.index(self.deepest_m)
        return next((i for i in range(deepest, len(self.outside)) if self.outside[i] == 0.0), None)

    def outside_length_share(self, plan: Plan) -> float:
        """Share of the horizontal distance flown during the return that lies outside the corridor."""
        xy = plan.projection.to_xy([(s[1], s[2]) for s in self.samples])
        total = out = 0.0
        for i in range(1, len(xy)):
            step = math.dist(xy[i - 1], xy[i])
            total += step
            out += step if self.outside[i - 1] > 0 or self.outside[i] > 0 else 0.0
        return out / total if total else 0.0

    def summary(self, plan: Plan) -> str:
        back = self.reentry
        after = max(self.outside[back:], default=0.0) if back is not None else float("nan")
        return (f"return: {len(self.samples)} samples, deepest {self.deepest_m:.2f} m outside "
                f"(bound {self.stop_bound_m:.2f} m), back inside after "
                f"{(self.samples[back][0] - self.breach_ms) / 1000 if back is not None else float('nan'):.1f} s, "
                f"then at most {after:.2f} m outside; {100 * self.outside_length_share(plan):.1f} % of its path "
                f"outside; breaches {self.breach_count}; modes {[m for _, m in self.modes]}; "
                f"SmartRTL points {self.srtl_points}")


def _zsp(*argv: str) -> tuple[int, str]:
    out = io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(out):
        code = main(list(argv))
    return code, out.getvalue()



def _stopping_distance(velocity: float, p: float, accel: float) -> float:
    """``AP_Math/control.cpp`` ``stopping_distance`` (``inv_sqrt_controller``), metres."""
    linear = accel / p
    return velocity / p if velocity < linear else accel / (2 * p * p) + velocity * velocity / (2 * accel)


def _fly_out_and_back(copter, plan: Plan) -> Return:
    """Arm, start the mission, push the drone out of its corridor at :data:`PUSH_AT_ITEM`, and record
    the return from the breach to the disarm."""
    monitor = Monitor(copter.url, plan.system)
    try:
        monitor.set_rates(STREAMS)
        accel = monitor.param("WPNAV_ACCEL") / 100.0
        p_gain = monitor.param("PSC_POSXY_P")
        # GUIDED, arm (the pre-arm checks pass once the EKF uses GPS), then MISSION_START: AUTO.
        deadline = time.monotonic() + 180
        while monitor.mode != AUTO:
            assert time.monotonic() < deadline, f"not flying the mission: {monitor.statustext[-5:]}"
            if not monitor.armed:
                monitor.command(mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, GUIDED)
                monitor.wait(lambda: monitor.mode == GUIDED, wall_s=1.0)
                monitor.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
                monitor.wait(lambda: monitor.armed, wall_s=1.5)
            else:
                monitor.command(mavlink.MAV_CMD_MISSION_START, 0, 0)
                monitor.wait(lambda: monitor.mode == AUTO, wall_s=1.5)
        assert monitor.wait(lambda: (monitor.mission_current or 0) >= PUSH_AT_ITEM, wall_s=300), "never reached the airways"
        # Sideways (left of the leg to the current item) at PUSH_SPEED_M_S until the fence acts.
        east, north = _leg_direction(plan, monitor.mission_current)
        v_east, v_north = -north * PUSH_SPEED_M_S, east * PUSH_SPEED_M_S
        monitor.command(mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, GUIDED)
        assert monitor.wait(lambda: monitor.mode == GUIDED, wall_s=5.0)
        push_ms = monitor.boot_ms
        push_end = time.monotonic() + 60
        while monitor.mode == GUIDED and time.monotonic() < push_end:
            monitor.conn.mav.set_position_target_local_ned_send(
                0, plan.system, mavlink.MAV_COMP_ID_AUTOPILOT1, mavlink.MAV_FRAME_LOCAL_NED, VELOCITY_ONLY,
                0, 0, 0, v_north, v_east, 0, 0, 0, 0, 0, 0)
            time.sleep(0.05)
        assert monitor.mode != GUIDED, "the push never breached the fence"
        assert monitor.wait(lambda: not monitor.armed, wall_s=400), f"never landed: {monitor.statustext[-5:]}"
        monitor.wait(lambda: False, wall_s=1.0)        # the last samples
        with monitor.lock:
            status, count, breach_ms = monitor.fence
            samples = [s for s in monitor.track if s[0] >= breach_ms]
            modes = [(t, m) for t, m in monitor.modes if t >= push_ms]       # GUIDED, then the action
            texts = [(t, x) for t, _, x in monitor.statustext if t >= push_ms]
    finally:
        monitor.close()
    first = samples[0]
    outside = [plan.outside_m(s[1], s[2]) for s in samples]
    bound = outside[0] + _stopping_distance(first[4], p_gain, accel) + TRACKING_M
    points, actions = _smartrtl_log(copter.workdir)
    return Return(breach_ms, count, samples, outside, modes, texts, bound, points, actions)


def _leg_direction(plan: Plan, seq: int) -> tuple[float, float]:
    """The unit (east, north) direction of the leg flown to mission item ``seq``: from the last
    waypoint before it at another position (a layer change is a vertical leg, a speed change none)."""
    items = plan.mission.items
    to = next(i for i in range(seq, len(items)) if items[i].command == Command.NAV_WAYPOINT)
    b = plan.projection.to_xy([(items[to].lat, items[to].lon)])[0]
    for i in range(to - 1, 0, -1):
        if items[i].command in (Command.NAV_WAYPOINT, Command.NAV_TAKEOFF):
            a = plan.projection.to_xy([(items[i].lat, items[i].lon)])[0]
            if math.dist(a, b) > 1.0:
                return (b[0] - a[0]) / math.dist(a, b), (b[1] - a[1]) / math.dist(a, b)
    raise AssertionError(f"no horizontal leg before mission item {seq}")


def _smartrtl_log(workdir: Path) -> tuple[int | None, set[int]]:
    """The most points SmartRTL held and the actions it logged (``SRTL`` of the SITL's dataflash log,
    ``AP_SmartRTL::log_action``)."""
    points, actions = None, set()
    for path in sorted((workdir / "logs").glob("*.BIN")):
        log = mavutil.mavlink_connection(str(path))
        while (msg := log.recv_match(type="SRTL")) is not None:
            points = max(points or 0, msg.NumPts)
            actions.add(msg.Action)
        log.close()
    return points, actions


def test_a_drone_pushed_out_of_its_corridor_comes_back_inside_it_and_lands_at_home(plan, capsys):
    with real_copter(home=plan.home, speedup=5, sysid=plan.system) as copter:
        code, out = _zsp("upload", SCENARIO, "--drone", DRONE, "--link", f"{DRONE}={copter.url}")
        assert code == 0, out
        # The return gateway.fence sets, read back: copter.parm's radio failsafe (1, RTL) and the
        # dead-reckoning one (2, RTL) now SmartRTL or Land; the ground-station and battery ones stay off.
        code, params = _zsp("params", copter.url, "FENCE_ACTION", "FENCE_ENABLE", "FS_THR_ENABLE", "FS_GCS_ENABLE",
                            "FS_DR_ENABLE", "BATT_FS_LOW_ACT", "BATT_FS_CRT_ACT", "SRTL_POINTS", "SRTL_ACCURACY")
        assert code == 0, params
        values = {name: table_row(params, name)[2] for name in ("FENCE_ACTION", "FENCE_ENABLE", "FS_THR_ENABLE",
                                                            "FS_GCS_ENABLE", "FS_DR_ENABLE", "BATT_FS_LOW_ACT",
                                                            "BATT_FS_CRT_ACT", "SRTL_POINTS", "SRTL_ACCURACY")}
        assert values == {"FENCE_ACTION": "5", "FENCE_ENABLE": "1", "FS_THR_ENABLE": "5", "FS_GCS_ENABLE": "0",
                          "FS_DR_ENABLE": "4", "BATT_FS_LOW_ACT": "0", "BATT_FS_CRT_ACT": "0", "SRTL_POINTS": "300",
                          "SRTL_ACCURACY": "2"}, params
        assert _zsp("params", copter.url, "--set", "AVOID_ENABLE=0")[0] == 0
        back = _fly_out_and_back(copter, plan)
    with capsys.disabled():
        print(f"\nFENCE_ACTION 5 (SmartRTL or Land), {DRONE}: {back.summary(plan)}")
    # The action is SmartRTL, taken once: no RTL, no Land fallback, no second breach.
    assert [m for _, m in back.modes if m != GUIDED][:1] == [SMART_RTL], back.modes
    assert not {RTL, LAND} & {m for _, m in back.modes}, back.modes
    assert back.breach_count == 1, back.texts
    # Outside only while braking from the breach and flying back over the excursion.
    assert back.deepest_m <= back.stop_bound_m, back.summary(plan)
    assert back.reentry is not None, back.summary(plan)
    assert max(back.outside[back.reentry:]) <= RETRACE_M, back.summary(plan)
    # Never inside a no-fly volume.
    assert [(s, plan.volumes_at(*s[1:4])) for s in back.samples if plan.volumes_at(*s[1:4])] == []
    # It lands and disarms where it armed: home, the mission's origin.
    last = back.samples[-1]
    assert math.hypot(*plan.projection.to_xy([last[1:3]])[0]) < 2.0 and last[3] < 1.0, last
    # The path fitted SmartRTL's buffer, within the estimate the warnings and the gateway use.
    assert back.srtl_points is not None and back.srtl_points <= smartrtl_points_needed(plan.mission.real_items)
    assert not back.srtl_actions & {6, 7, 8, 9, 10}, back.srtl_actions      # SRTL_DEACTIVATED_*


def test_the_straight_rtl_it_replaces_leaves_the_corridor(plan, capsys):
    """The same push with FENCE_ACTION 1 (RTL): the straight line home, measured the same way."""
    with real_copter(home=plan.home, speedup=5, sysid=plan.system) as copter:
        assert _zsp("upload", SCENARIO, "--drone", DRONE, "--link", f"{DRONE}={copter.url}")[0] == 0
        assert _zsp("params", copter.url, "--set", "FENCE_ACTION=1", "--set", "AVOID_ENABLE=0")[0] == 0
        back = _fly_out_and_back(copter, plan)
    with capsys.disabled():
        print(f"\nFENCE_ACTION 1 (RTL), {DRONE}: {back.summary(plan)}")
    assert [m for _, m in back.modes if m != GUIDED][:1] == [RTL], back.modes
    assert [(s, plan.volumes_at(*s[1:4])) for s in back.samples if plan.volumes_at(*s[1:4])] == []
    # Far outside the corridor for most of the way, beyond anything the SmartRTL return may do.
    assert back.deepest_m > back.stop_bound_m + 10.0, back.summary(plan)
    assert back.outside_length_share(plan) > 0.5, back.summary(plan)
