"""``zsp params`` and ``zsp upload``'s fence parameters end to end against sitl peers on loopback."""

from __future__ import annotations


import pytest

from sitl_stubs.faults import Direction, FaultScript, LinkFaults
from sitl_stubs.params import ARDUPILOT_TABLE, PX4_TABLE
from zsp.cli import main
from _gateway_fixtures import takeoffs

#: Where simulation-1's vehicles stand: at their drones' takeoff points, by system id.
AT = takeoffs("simulation-1")
BEAT = 0.05
FAST = ["--reply-timeout", "0.3", "--stall-timeout", "0.3"]


def _lines(text: str) -> list[str]:
    return [line for line in text.splitlines() if line.strip()]


def _rows(text: str) -> dict[str, list[str]]:
    """The table's rows by parameter name: [index, name, value, type, was]."""
    rows = ([cell.strip() for cell in line.strip().strip("│").split("│")] for line in _lines(text) if "│" in line)
    return {row[1]: row for row in rows if len(row) == 5 and row[1] != "name"}


@pytest.mark.parametrize("flavour, table", [("ardupilot", ARDUPILOT_TABLE), ("px4", PX4_TABLE)])
def test_params_reads_the_whole_list_through_loss(sitl_peer, capsys, flavour, table):
    lossy = FaultScript(seed=3, inbound=LinkFaults(loss=0.2), outbound=LinkFaults(loss=0.2),
                        only=frozenset({"PARAM_REQUEST_LIST", "PARAM_REQUEST_READ", "PARAM_VALUE"}))
    peer = sitl_peer(flavour, faults=lossy, heartbeat_period_s=BEAT)
    code = main(["params", peer.url, *FAST, "--retries", "8"])
    out = capsys.readouterr().out
    assert code == 0, out
    assert f"system 1 ({flavour}): parameters" in out
    rows = _rows(out)
    assert [row[1] for row in rows.values()] == [spec.name for spec in table]
    assert [row[0] for row in rows.values()] == [str(i) for i in range(len(table))]


def test_params_reads_names_and_sets_with_read_back(sitl_peer, capsys):
    peer = sitl_peer("ardupilot", heartbeat_period_s=BEAT)
    code = main(["params", peer.url, "FENCE_ACTION", "--set", "FENCE_ENABLE=1", "--set", "FENCE_ALT_MAX=87.5"])
    out = capsys.readouterr().out
    assert code == 0, out
    assert (peer.param("FENCE_ENABLE"), peer.param("FENCE_ALT_MAX")) == (1, 87.5)
    rows = _rows(out)
    assert rows["FENCE_ENABLE"] == ["-", "FENCE_ENABLE", "1", "INT8", "0"]   # ArduPilot answers by name with -1
    assert rows["FENCE_ALT_MAX"] == ["-", "FENCE_ALT_MAX", "87.5", "REAL32", "100"]
    assert rows["FENCE_ACTION"] == ["-", "FENCE_ACTION", "1", "INT8", ""]


def test_params_exit_1_naming_what_failed_and_showing_what_succeeded(sitl_peer, capsys):
    peer = sitl_peer("px4", heartbeat_period_s=BEAT)
    # 2.5 is within GF_ACTION's documented range 0..5, so it goes out; the vehicle's type refuses it
    code = main(["params", peer.url, "GF_ACTION", "NO_SUCH", "--set", "GF_ACTION=2.5", *FAST])
    captured = capsys.readouterr()
    assert code == 1
    assert "GF_ACTION" in captured.out
    errors = _lines(captured.err)
    assert errors == ["zsp params: system 1: parameter GF_ACTION: INT32 holds integers, not 2.5 (the vehicle's "
                      "GF_ACTION is INT32)", "zsp params: system 1 has no parameter NO_SUCH"]
    assert peer.param("GF_ACTION") == 2


def _param_messages(peer) -> list[str]:
    """The parameter messages the vehicle received."""
    return [entry.name for entry in peer.fault_log(Direction.INBOUND) if entry.name.startswith("PARAM_")]


@pytest.mark.parametrize("flavour, setting, needle", [
    ("ardupilot", "FENCE_ENABLE=-5", "FENCE_ENABLE=-5 is not among the documented values 0, 1 (ArduCopter "
                                     "V4.7.0-dev at 90700977c553)"),
    ("ardupilot", "FENCE_RADIUS=-100", "FENCE_RADIUS=-100 is outside the documented range 30..10000 (ArduCopter"),
    ("ardupilot", "FENCE_TYPE=16", "FENCE_TYPE=16 is not a bitmask of the 4 documented bits (0..15)"),
    ("px4", "GF_ACTION=9", "GF_ACTION=9 is outside the documented range 0..5 (PX4 at b67c65bfe649)"),
    ("px4", "RTL_RETURN_ALT=-20", "RTL_RETURN_ALT=-20 is below the documented minimum 0 (PX4"),
])
def test_params_refuses_a_value_outside_the_documentation_and_sends_nothing(sitl_peer, capsys, flavour, setting,
                                                                           needle):
    peer = sitl_peer(flavour, heartbeat_period_s=BEAT)
    name = setting.split("=")[0]
    before = peer.param(name)
    code = main(["params", peer.url, "FENCE_ACTION", "--set", "FENCE_ALT_MAX=80", "--set", setting, *FAST])
    captured = capsys.readouterr()
    assert code == 2
    lines = _lines(captured.err)
    assert len(lines) == 1 and lines[0].startswith(f"zsp params: error: --set {needle}"), lines
    assert lines[0].endswith("nothing was sent (--force sends it anyway)")
    assert captured.out == "" and "Traceback" not in captured.err
    assert peer.param(name) == before and _param_messages(peer) == []   # not even the reads


def test_params_names_every_refused_value_on_its_one_line(sitl_peer, capsys):
    peer = sitl_peer("ardupilot", heartbeat_period_s=BEAT)
    code = main(["params", peer.url, "--set", "FENCE_ENABLE=-5", "--set", "FENCE_RADIUS=-100", *FAST])
    lines = _lines(capsys.readouterr().err)
    assert code == 2 and len(lines) == 1
    assert "--set FENCE_ENABLE=-5 is not among" in lines[0] and "; --set FENCE_RADIUS=-100 is outside" in lines[0]
    assert (peer.param("FENCE_ENABLE"), peer.param("FENCE_RADIUS")) == (0, 300)


def test_params_force_sends_an_undocumented_value_with_a_warning(sitl_peer, capsys):
    peer = sitl_peer("ardupilot", heartbeat_period_s=BEAT)
    code = main(["params", peer.url, "--set", "FENCE_ENABLE=-5", "--force", *FAST])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    assert _lines(captured.err) == [
        "zsp params: warning: --set FENCE_ENABLE=-5 is not among the documented values 0, 1 (ArduCopter V4.7.0-dev "
        "at 90700977c553); sent anyway (--force)"]
    assert peer.param("FENCE_ENABLE") == -5 and _rows(captured.out)["FENCE_ENABLE"][2:] == ["-5", "INT8", "0"]


@pytest.mark.parametrize("flavour, setting, warning", [
    ("ardupilot", "BATT_LOW_VOLT=10.8", "zsp params: warning: --set BATT_LOW_VOLT: ArduCopter V4.7.0-dev at "
                                        "90700977c553 publishes no range or values for BATT_LOW_VOLT, so it is not "
                                        "checked"),
    ("ardupilot", "SYSID_MYGCS=254", "zsp params: warning: --set SYSID_MYGCS: SYSID_MYGCS is not in the parameter "
                                     "documentation of ArduCopter V4.7.0-dev at 90700977c553, so it is not checked"),
    ("px4", "NAV_LTR_LAST_DL=1", "zsp params: warning: --set NAV_LTR_LAST_DL: NAV_LTR_LAST_DL is not in the "
                                 "parameter documentation of PX4 at b67c65bfe649, so it is not checked"),
])
def test_params_warns_once_of_a_parameter_without_a_published_range(sitl_peer, capsys, flavour, setting, warning):
    peer = sitl_peer(flavour, heartbeat_period_s=BEAT)
    name, value = setting.split("=")
    code = main(["params", peer.url, "--set", setting, *FAST])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    assert _lines(captured.err) == [warning]
    assert peer.param(name) == pytest.approx(float(value))


def test_params_within_the_documentation_says_nothing_and_reads_need_no_data(sitl_peer, capsys):
    from gateway import param_ranges

    peer = sitl_peer("px4", heartbeat_period_s=BEAT)
    param_ranges._data.cache_clear()
    assert main(["params", peer.url, "GF_ACTION", *FAST]) == 0
    assert param_ranges._data.cache_info().currsize == 0          # a read checks nothing, loads nothing
    code = main(["params", peer.url, "--set", "GF_ACTION=3", "--set", "GF_MAX_VER_DIST=120", *FAST])
    captured = capsys.readouterr()
    assert code == 0 and captured.err == ""
    assert (peer.param("GF_ACTION"), peer.param("GF_MAX_VER_DIST")) == (3, 120)


@pytest.mark.parametrize("argv, needle", [
    (["--set", "FENCE_ENABLE"], "expected NAME=VALUE, got 'FENCE_ENABLE'"),
    (["--set", "FENCE_ENABLE=on"], "FENCE_ENABLE=on: 'on' is not a finite number"),
    (["--set", "FENCE_ALT_MAX=inf"], "'inf' is not a finite number"),
    (["A_NAME_LONGER_THAN_16"], "'A_NAME_LONGER_THAN_16' is not 1 to 16 printable ASCII characters"),
    (["--set", "X=1", "--set", "X=2"], "--set X: the parameter is set twice"),
    (["--retries", "-1"], "expected a retry count in 0..100, got '-1'"),
])
def test_params_bad_input_is_one_line_and_exit_2(capsys, argv, needle):
    try:
        code = main(["params", "udpout:127.0.0.1:9", *argv])
    except SystemExit as exc:  # refused by the parser
        code = exc.code
    captured = capsys.readouterr()
    assert code == 2
    lines = _lines(captured.err)
    assert len(lines) == 1 and needle in lines[0] and "Traceback" not in captured.err


def test_params_without_a_vehicle_is_one_line_and_exit_1(capsys):
    code = main(["params", "udpin:127.0.0.1:0", "--discovery-timeout", "0.2"])
    lines = _lines(capsys.readouterr().err)
    assert code == 1 and len(lines) == 1 and lines[0].startswith("zsp params: no HEARTBEAT")


def test_upload_with_an_altitude_margin_sends_the_altitude_limits(sitl_peer, scenario_file, capsys):
    ardupilot = sitl_peer("ardupilot", system_id=1, heartbeat_period_s=BEAT, home=AT)
    px4 = sitl_peer("px4", system_id=2, heartbeat_period_s=BEAT, home=AT)
    path = scenario_file({"drone-001": ardupilot.url, "drone-002": px4.url})
    code = main(["upload", str(path), "--drone", "drone-001", "--drone", "drone-002", "--fence-altitude-margin", "10"])
    out = capsys.readouterr().out
    assert code == 0, out
    floor, ceiling = ardupilot.param("FENCE_ALT_MIN", system_id=1), ardupilot.param("FENCE_ALT_MAX", system_id=1)
    assert 0 < floor < ceiling and ardupilot.param("FENCE_TYPE", system_id=1) == 1 | 4 | 8
    assert px4.param("GF_MAX_VER_DIST", system_id=2) > 0 and "no geofence floor" in out


@pytest.mark.parametrize("skip", [False, True])
def test_upload_switches_the_fence_on_unless_told_not_to(sitl_peer, scenario_file, capsys, skip):
    ardupilot = sitl_peer("ardupilot", system_id=1, heartbeat_period_s=BEAT, home=AT)
    px4 = sitl_peer("px4", system_id=2, heartbeat_period_s=BEAT, home=AT)
    path = scenario_file({"drone-001": ardupilot.url, "drone-002": px4.url})
    code = main(["upload", str(path), "--drone", "drone-001", "--drone", "drone-002",
                 *(["--no-fence-params"] if skip else [])])
    out = capsys.readouterr().out
    assert code == 0, out
    assert (ardupilot.param("FENCE_ENABLE", system_id=1), px4.param("GF_ACTION", system_id=2)) == \
        ((0, 2) if skip else (1, 3))
    assert ("fence on: FENCE_TYPE=4" in out) is not skip


@pytest.mark.mavsdk
def test_the_mavsdk_backend_switches_the_fence_on_as_the_native_one_does(sitl_peer, scenario_file, capsys):
    pytest.importorskip("mavsdk")
    native = {"ardupilot": sitl_peer("ardupilot", system_id=1, heartbeat_period_s=BEAT, home=AT),
              "px4": sitl_peer("px4", system_id=2, heartbeat_period_s=BEAT, home=AT)}
    through_mavsdk = {"ardupilot": sitl_peer("ardupilot", system_id=1, heartbeat_period_s=BEAT, home=AT),
                      "px4": sitl_peer("px4", system_id=2, heartbeat_period_s=BEAT, home=AT)}
    names = ("FENCE_TYPE", "FENCE_ACTION", "FENCE_ENABLE", "FS_THR_ENABLE", "SRTL_ACCURACY")
    for backend, peers in (("native", native), ("mavsdk", through_mavsdk)):
        path = scenario_file({"drone-001": peers["ardupilot"].url, "drone-002": peers["px4"].url})
        code = main(["upload", str(path), "--drone", "drone-001", "--drone", "drone-002", "--backend", backend])
        out = capsys.readouterr().out
        assert code == 0, out
        assert "fence on: FENCE_TYPE=4" in " ".join(out.split())
    for name in names:
        assert through_mavsdk["ardupilot"].param(name, system_id=1) == native["ardupilot"].param(name, system_id=1), name
    for name in ("RTL_TYPE", "GF_ACTION"):
        assert through_mavsdk["px4"].param(name, system_id=2) == native["px4"].param(name, system_id=2), name
    assert through_mavsdk["ardupilot"].param("FENCE_ENABLE", system_id=1) == 1
    assert through_mavsdk["px4"].param("GF_ACTION", system_id=2) == 3


def test_the_upload_table_keeps_notes_out_of_the_error_column(sitl_peer, scenario_file, capsys, monkeypatch):
    monkeypatch.setenv("COLUMNS", "400")                       # one line per row
    ardupilot = sitl_peer("ardupilot", system_id=1, heartbeat_period_s=BEAT, home=AT)
    path = scenario_file({"drone-001": ardupilot.url})
    assert main(["upload", str(path), "--drone", "drone-001"]) == 0
    lines = capsys.readouterr().out.splitlines()
    header = next(line for line in lines if "┃ drone" in line)
    row = next(line for line in lines if "│ drone-001 " in line)
    cells = dict(zip((c.strip() for c in header.strip("┃").split("┃")), (c.strip() for c in row.strip("│").split("│"))))
    assert cells["error"] == "" and cells["notes"].startswith("at its takeoff point: position 0.0 m, home 0.0 m")
    assert "; fence on: FENCE_TYPE=4" in cells["notes"]
