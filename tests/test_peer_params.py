"""Parameters over real loopback sockets: the peer serves each flavour's table, the gateway reads and
sets through seeded loss, pymavlink's own parameter fetch (what MAVProxy uses) reads the list, and
the fleet switches an uploaded fence on."""

from __future__ import annotations

import time

import pytest

from gateway.driver import transfer, wait_vehicle
from gateway.fleet import Target, Verdict, upload_fleet
from gateway.link import Link
from gateway.messages import ParamErrorMessage, ParamRequestRead, ParamSet, ParamType, ParamValue
from gateway.params import Encoding, ParamResult, ParamTiming, ReadAll, ReadParam, SetParam, encode_value
from missions.items import Flavour, Mission
from sitl_stubs.faults import Direction, DropRule, FaultScript, LinkFaults
from sitl_stubs.params import ARDUPILOT_TABLE, PX4_TABLE
from _gateway_fixtures import mission

TIMING = ParamTiming(reply=0.3, stall=0.3, retries=8)
PARAMS_ONLY = frozenset({"PARAM_REQUEST_LIST", "PARAM_REQUEST_READ", "PARAM_SET", "PARAM_VALUE"})


def lossy(seed: int, loss: float = 0.2) -> FaultScript:
    return FaultScript(seed=seed, inbound=LinkFaults(loss=loss), outbound=LinkFaults(loss=loss), only=PARAMS_ONLY)


def run(peer, machine_class, *args, **kwargs):
    with Link(peer.url) as link:
        info = wait_vehicle(link, 1)
        machine = machine_class(*args, vehicle=info.address, encoding=Encoding.for_flavour(info.flavour),
                                timing=kwargs.pop("timing", TIMING), **kwargs)
        return transfer(link, machine)


@pytest.mark.parametrize("flavour", ["ardupilot", "px4"])
@pytest.mark.parametrize("seed", [1, 2, 3])
def test_the_full_list_arrives_through_seeded_loss(sitl_peer, flavour, seed):
    peer = sitl_peer(flavour, faults=lossy(seed), heartbeat_period_s=0.1)
    outcome = run(peer, ReadAll)
    assert outcome.result is ParamResult.SUCCESS, outcome.message
    assert outcome.retries > 0   # the loss really happened
    names = [p.name for p in outcome.parameters]
    assert len(names) == len(set(names)) and len(names) > 15
    for p in outcome.parameters:
        assert p.value == pytest.approx(peer.param(p.name), rel=1e-7), p.name
    assert peer.param("SYSID_THISMAV" if flavour == "ardupilot" else "GF_ACTION") == (1 if flavour == "ardupilot" else 2)


@pytest.mark.parametrize("flavour, name, value", [("ardupilot", "FENCE_ALT_MAX", 87.5), ("ardupilot", "FENCE_TYPE", 13),
                                                  ("px4", "GF_MAX_VER_DIST", 87.5), ("px4", "NAV_TRAFF_COLL_T", -5_000_000)])
@pytest.mark.parametrize("seed", [4, 5])
def test_a_set_through_seeded_loss_is_verified_on_the_vehicle(sitl_peer, flavour, name, value, seed):
    peer = sitl_peer(flavour, faults=lossy(seed, 0.3), heartbeat_period_s=0.1)
    outcome = run(peer, SetParam, name, value)
    assert outcome.result is ParamResult.SUCCESS, outcome.message
    assert outcome.parameter.value == value and peer.param(name) == value


def test_a_parameter_whose_answers_are_lost_is_read_on_a_retry(sitl_peer):
    faults = FaultScript(drops=(DropRule("PARAM_VALUE", Direction.OUTBOUND, count=2),))
    peer = sitl_peer("ardupilot", faults=faults, heartbeat_period_s=0.1)
    outcome = run(peer, ReadParam, "FENCE_ENABLE")
    assert outcome.result is ParamResult.SUCCESS and outcome.retries == 2 and outcome.parameter.value == 0


def test_unknown_names_ardupilot_stays_silent_px4_says_so(sitl_peer, ground):
    ardupilot, px4 = sitl_peer("ardupilot"), sitl_peer("px4")
    for peer in (ardupilot, px4):
        link = ground(peer)
        link.send(ParamRequestRead(1, 1, "NO_SUCH"))
        link.send(ParamSet(1, 1, "NO_SUCH", 0, int(ParamType.REAL32)))
        if peer is ardupilot:
            link.quiet(ParamValue, ParamErrorMessage)
        else:
            errors = [link.expect(ParamErrorMessage), link.expect(ParamErrorMessage)]
            assert {(e.param_id, e.error, e.target_system) for e in errors} == {("NO_SUCH", 1, 255)}
    outcome = run(px4, ReadParam, "NO_SUCH")
    assert outcome.result is ParamResult.NOT_FOUND and outcome.message == "system 1 has no parameter NO_SUCH"


@pytest.mark.parametrize("flavour", ["ardupilot", "px4"])
def test_pymavlinks_own_parameter_fetch_reads_the_whole_list(sitl_peer, flavour):
    """The client MAVProxy is built on (mavutil: param_fetch_all, and .params from each PARAM_VALUE)."""
    from pymavlink import mavutil

    peer = sitl_peer(flavour, heartbeat_period_s=0.1)
    conn = mavutil.mavlink_connection(peer.url, source_system=255, source_component=190)
    try:
        conn.mav.heartbeat_send(6, 8, 0, 0, 4)   # a UDP peer answers whoever has written to it
        assert conn.wait_heartbeat(timeout=5) is not None
        conn.param_fetch_all()
        deadline, count, seen = time.monotonic() + 5, None, set()
        while (count is None or len(seen) < count) and time.monotonic() < deadline:
            m = conn.recv_match(type="PARAM_VALUE", blocking=True, timeout=0.5)
            if m is not None and m.param_index != 65535:
                count = m.param_count
                seen.add(m.param_index)
        assert count is not None and seen == set(range(count))
        # ArduPilot's C cast: pymavlink's float is the value itself (PX4's integers would need decoding)
        expected = "FENCE_ALT_MAX" if flavour == "ardupilot" else "NAV_ACC_RAD"
        assert conn.params[expected] == peer.param(expected)
    finally:
        conn.close()


def fenced(flavour: Flavour, *, fence_altitude=(20.0, 120.0)) -> Mission:
    base = mission(flavour, 6, fence=4)
    return Mission(items=base.items, home=base.home, flavour=flavour, fence=base.fence,
                   fence_altitude=fence_altitude)


@pytest.mark.parametrize("seed", [6, 7])
def test_the_fleet_switches_an_uploaded_fence_on_through_loss(sitl_peer, seed):
    ardupilot = sitl_peer("ardupilot", system_id=1, faults=lossy(seed), heartbeat_period_s=0.1)
    px4 = sitl_peer("px4", system_id=2, faults=lossy(seed + 10), heartbeat_period_s=0.1)
    reports = upload_fleet([Target("a", ardupilot.url, 1, lambda f: fenced(f)),
                            Target("p", px4.url, 2, lambda f: fenced(f))], param_timing=TIMING)
    assert [(r.drone, r.error) for r in reports if not r.ok] == []
    assert reports[0].parameters == {"FENCE_TYPE": 13, "FENCE_ALT_MAX": 120.0, "FENCE_ALT_MIN": 20.0,
                                     "FS_THR_ENABLE": 5, "FS_DR_ENABLE": 4, "FENCE_ACTION": 5, "FENCE_ENABLE": 1}
    assert reports[1].parameters == {"RTL_TYPE": 2, "GF_MAX_VER_DIST": 120.0, "GF_ACTION": 3}
    assert [ardupilot.param(n) for n in ("FENCE_ENABLE", "FENCE_TYPE", "FENCE_ALT_MAX", "FENCE_ALT_MIN")] == \
        [1, 13, 120.0, 20.0]
    assert (px4.param("GF_ACTION"), px4.param("GF_MAX_VER_DIST")) == (3, 120.0)
    assert any("no geofence floor" in note for note in reports[1].notes)


def test_skipping_the_fence_parameters_leaves_them_alone(sitl_peer):
    peer = sitl_peer("ardupilot", heartbeat_period_s=0.1)
    (report,) = upload_fleet([Target("a", peer.url, 1, lambda f: fenced(f))], enable_fence=False)
    assert report.ok and report.parameters == {} and peer.param("FENCE_ENABLE") == 0


def test_a_fence_parameter_that_cannot_be_set_fails_that_drone_naming_it(sitl_peer):
    """Every PARAM_VALUE after FENCE_TYPE's three and FENCE_ALT_MAX's read is lost: the set of FENCE_ALT_MAX
    reaches the vehicle but is never confirmed; the drone fails with the parameter named, FENCE_ENABLE is
    never set (it comes last), and the other drone is enabled."""
    drops = (DropRule("PARAM_VALUE", Direction.OUTBOUND, count=1000, skip=4),)
    broken = sitl_peer("ardupilot", system_id=1, faults=FaultScript(drops=drops), heartbeat_period_s=0.1)
    fine = sitl_peer("ardupilot", system_id=2, heartbeat_period_s=0.1)
    timing = ParamTiming(reply=0.2, stall=0.2, retries=2)
    reports = upload_fleet([Target("a", broken.url, 1, lambda f: fenced(f)),
                            Target("b", fine.url, 2, lambda f: fenced(f))], param_timing=timing)
    assert reports[0].result is Verdict.FENCE_NOT_ENABLED
    assert reports[0].error == ("fence not enabled: a: FENCE_ALT_MAX = 120.0: no PARAM_VALUE while setting it "
                                "(2 retries, 0.2 s each)")
    assert (broken.param("FENCE_TYPE"), broken.param("FENCE_ALT_MAX"), broken.param("FENCE_ENABLE")) == (13, 120.0, 0)
    assert reports[1].ok and fine.param("FENCE_ENABLE") == 1


def test_fence_altitudes_no_parameter_can_hold_fail_the_drone_before_its_upload(sitl_peer):
    peer = sitl_peer("ardupilot", heartbeat_period_s=0.1)
    (report,) = upload_fleet([Target("a", peer.url, 1, lambda f: fenced(f, fence_altitude=(20.0, 1500.0)))])
    assert report.result is Verdict.FENCE_NOT_ENABLED
    assert report.error == "a: fence altitude: FENCE_ALT_MAX would be 1500 m, outside its range 10..1000 m"
    assert peer.history() == []   # nothing was uploaded


def test_the_encodings_are_the_firmwares(sitl_peer, ground):
    """On the wire: ArduPilot sends FENCE_TYPE 7 as 7.0f, PX4 sends GF_ACTION 2 as the int's bytes."""
    for flavour, name, bits in (("ardupilot", "FENCE_TYPE", encode_value("x", 7, ParamType.INT8, Encoding.C_CAST)),
                                ("px4", "GF_ACTION", 2)):
        link = ground(sitl_peer(flavour))
        link.send(ParamRequestRead(1, 1, name))
        value = link.expect(ParamValue)
        assert (value.param_id, value.value_bits) == (name, bits)


@pytest.mark.mavsdk
@pytest.mark.parametrize("flavour, int_name, float_name", [("ardupilot", "FENCE_TYPE", "FENCE_ALT_MAX"),
                                                             ("px4", "GF_ACTION", "GF_MAX_VER_DIST")])
def test_mavsdk_as_a_ground_station_reads_and_sets_the_peers_parameters(sitl_peer, flavour, int_name, float_name):
    """MAVSDK's MavlinkParameterClient (its own encoding per autopilot) against the peer's firmware tables."""
    import mavsdk
    from mavsdk.plugins.param.param import Param

    peer = sitl_peer(flavour)
    instance = mavsdk.Mavsdk(mavsdk.Configuration.create_with_component_type(mavsdk.ComponentType.GROUND_STATION))
    try:
        instance.add_any_connection_with_handle(peer.mavsdk_url)
        system = instance.first_autopilot(10.0)
        assert system is not None, "MAVSDK did not discover the peer"
        param = Param(system)
        every = param.get_all_params()
        ints = {p.name: p.value for p in every.int_params}
        floats = {p.name: p.value for p in every.float_params}
        table = ARDUPILOT_TABLE if flavour == "ardupilot" else PX4_TABLE
        assert set(ints) | set(floats) == {spec.name for spec in table}
        assert all(ints[n] == peer.param(n) for n in ints) and all(floats[n] == pytest.approx(peer.param(n))
                                                                   for n in floats)
        param.set_param_int(int_name, 5)
        param.set_param_float(float_name, 42.5)
        assert (peer.param(int_name), peer.param(float_name)) == (5, 42.5)
        assert (param.get_param_int(int_name), param.get_param_float(float_name)) == (5, 42.5)
    finally:
        instance.destroy()
