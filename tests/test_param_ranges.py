"""The documented parameter ranges: the extraction (scripts/param_ranges.py) on small source trees
written here, the shipped data against what the firmware source says, and gateway.param_ranges."""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
from pathlib import Path
from textwrap import dedent

import pytest

from gateway import param_ranges
from gateway.param_ranges import Documentation
from missions.items import Flavour

ROOT = Path(__file__).resolve().parent.parent
SCRIPT = ROOT / "scripts" / "param_ranges.py"
ARDUPILOT_COMMIT = "90700977c553d2dfd95a305acf1c3e098e4d9477"
PX4_COMMIT = "b67c65bfe649bfaaa3a2013f88c0282ed0cb1faf"


@pytest.fixture(scope="module")
def extract():
    spec = importlib.util.spec_from_file_location("param_ranges_script", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module   # dataclasses look their module up
    spec.loader.exec_module(module)
    yield module
    del sys.modules[spec.name]


def _write(root: Path, files: dict[str, str]) -> Path:
    """The files under ``root``; YAML and C dedented, C++ as written (a definition line is indented)."""
    for name, text in files.items():
        path = root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text if name.endswith((".cpp", ".h")) else dedent(text))
    return root


# --- a small ArduPilot tree: the group and path resolution --------------------------------------

ARDUPILOT_TREE = {
    "ArduCopter/version.h": '#define THISFIRMWARE "ArduCopter V9.9.9-test"\n',
    "ArduCopter/Parameters.cpp": """\
        const AP_Param::Info Copter::var_info[] = {
            // @Param: RTL_ALT
            // @DisplayName: RTL Altitude
            // @Units: cm
            // @Range: 30 300000
            // @Increment: 1
            // @User: Standard
            GSCALAR(rtl_altitude,   "RTL_ALT",     RTL_ALT),

            // @Param: FORMAT_VERSION
            // @DisplayName: Eeprom format version number
            // @ReadOnly: True
            GSCALAR(format_version, "FORMAT_VERSION",   0),

            // @Param{Plane}: PLANE_ONLY
            // @Range: 0 1
            GSCALAR(plane_only, "PLANE_ONLY", 0),

            // @Group: WPNAV_
            // @Path: ../libraries/AC_WPNav/AC_WPNav.cpp
            GOBJECTPTR(wp_nav, "WPNAV_",       AC_WPNav),

            // @Group: BATT
            // @Path: ../libraries/AP_BattMonitor/AP_BattMonitor.cpp
            GOBJECT(battery, "BATT", AP_BattMonitor),

            // @Group: ATC_
            // @Path: ../libraries/AC_AttitudeControl/AC_AttitudeControl_Multi.cpp,../libraries/AC_AttitudeControl/AC_AttitudeControl_Heli.cpp
            GOBJECTVARPTR(attitude_control, "ATC_", &copter.attitude_control_var_info),

            // @Group: USR
            // @Path: UserParameters.cpp
            GOBJECT(user_parameters, "USR", UserParameters),

            // @Group: GONE_
            // @Path: ../libraries/AP_Gone/AP_Gone.cpp
            GOBJECT(gone, "GONE_", AP_Gone),
        };
        """,
    "ArduCopter/UserParameters.cpp": """\
            // @Param: _INT8
            // @Values: 0:Off,1:On
            AP_GROUPINFO("_INT8", 0, UserParameters, _int8, 0),
        """,
    "libraries/AP_Vehicle/AP_Vehicle.cpp": """\
        const AP_Param::GroupInfo AP_Vehicle::var_info[] = {
        #if AP_FENCE_ENABLED
            // @Group: FENCE_
            // @Path: ../AC_Fence/AC_Fence.cpp
            AP_SUBGROUPINFO(fence, "FENCE_", 14, AP_Vehicle, AC_Fence),
        #endif
            // @Param: FLTMODE_GCSBLOCK
            // @Bitmask{Copter}: 0:Stabilize
            // @Bitmask{Copter}: 1:Acro,2:AltHold
            // @Bitmask{Plane}: 0:Manual,7:Cruise,9:Auto
            // @User: Standard
            AP_GROUPINFO("FLTMODE_GCSBLOCK", 20, AP_Vehicle, flight_mode_GCS_block, 0),
        };
        """,
    "libraries/AC_Fence/AC_Fence.cpp": """\
            // @Param: ENABLE
            // @DisplayName: Fence enable/disable
            // @Values: 0:Disabled,1:Enabled
            // @User: Standard
            AP_GROUPINFO("ENABLE",      0,  AC_Fence,   _enabled,   0),

            // @Param: TYPE
            // @Bitmask{Rover}: 1:Circle Centered on Home,2:Inclusion/Exclusion Circles+Polygons
            // @Bitmask{Copter, Plane, Sub}: 0:Max altitude,1:Circle Centered on Home,2:Inclusion/Exclusion Circles+Polygons,3:Min altitude
            AP_GROUPINFO("TYPE",        1,  AC_Fence,   _enabled_fences,  AC_FENCE_TYPE_DEFAULT),

            // @Param: RADIUS
            // @Units: m
            // @Range: 30 10000
            // @User: Standard
            AP_GROUPINFO("RADIUS",      4,  AC_Fence,   _circle_radius, AC_FENCE_CIRCLE_RADIUS_DEFAULT),

            // @Param: AUTOENABLE
            // @Values{Plane}: 0:AutoEnableOff,1:AutoEnableOnTakeOff
            AP_GROUPINFO_FRAME("AUTOENABLE", 10, AC_Fence, _auto_enabled, 0, AP_PARAM_FRAME_PLANE),

            // @Param: RETIRED
            // @Range: 5.0 30.0
            // Had key 21, no longer used
        #endif
        """,
    "libraries/AC_WPNav/AC_WPNav.cpp": """\
            // @Param: SPEED
            // @Units: cm/s
            // @Range: 10 2000
            // @Increment: 50
            AP_GROUPINFO("SPEED",       0, AC_WPNav, _wp_speed_cms, WPNAV_WP_SPEED_CMS),

            // @Param: ACCEL
            // @CopyFieldsFrom: WPNAV_SPEED
            // @Range: 50 500
            AP_GROUPINFO("ACCEL",       2, AC_WPNav, _wp_accel_cmss, WPNAV_ACCELERATION),

            // @Param: RFND_USE
            // @CopyValuesFrom: FENCE_ENABLE
            AP_GROUPINFO("RFND_USE",   10, AC_WPNav, _rangefinder_use, 1),

            // @Param: OFS
            // @Range: -5 5
            // @Vector3Parameter: 1
            AP_GROUPINFO("OFS",   11, AC_WPNav, _ofs, 0),
        """,
    "libraries/AP_BattMonitor/AP_BattMonitor.cpp": """\
            // @Group: _
            // @Path: AP_BattMonitor_Params.cpp
            AP_SUBGROUPINFO(_params[0], "_", 23, AP_BattMonitor, AP_BattMonitor_Params),

            // @Group: _
            // @Path: AP_BattMonitor_Analog.cpp,AP_BattMonitor_Synthetic.cpp
            AP_SUBGROUPVARPTR(drivers[0], "_", 41, AP_BattMonitor, backend_var_info[0]),

            // @Group: 2_
            // @Path: AP_BattMonitor_Params.cpp
            AP_SUBGROUPINFO(_params[1], "2_", 24, AP_BattMonitor, AP_BattMonitor_Params),
        """,
    "libraries/AP_BattMonitor/AP_BattMonitor_Params.cpp": """\
            // @Param: FS_LOW_ACT
            // @DisplayName: Low battery failsafe action
            // @Values{Copter}: 0:None,1:Land,2:RTL,3:SmartRTL or RTL,4:SmartRTL or Land,5:Terminate
            // @Values{Copter}: 6:Auto DO_LAND_START or RTL,7:Brake or Land
            // @Values{Plane}: 0:None,1:RTL,2:Land,3:Terminate,4:QLand
            // @User: Standard
            AP_GROUPINFO("FS_LOW_ACT", 16, AP_BattMonitor_Params, _failsafe_low_action, 0),

            // @Param: LOW_VOLT
            // @Units: V
            // @Increment: 0.1
            AP_GROUPINFO("LOW_VOLT", 6, AP_BattMonitor_Params, _low_voltage, 0),
        """,
    "libraries/AP_BattMonitor/AP_BattMonitor_Analog.cpp": """\
            // @Param: CURR_PIN
            // @Values: -1:Disabled, 3:Pixhawk, 14:Pixhawk2_PM2
            AP_GROUPINFO("CURR_PIN", 2, AP_BattMonitor_Analog, _curr_pin, 3),
        """,
    "libraries/AP_BattMonitor/AP_BattMonitor_Synthetic.cpp": """\
            // @Param: CURR_PIN
            // @Values: -1:Disabled
            AP_GROUPINFO("CURR_PIN", 2, AP_BattMonitor_Synthetic, _curr_pin, -1),
        """,
    "libraries/AC_AttitudeControl/AC_AttitudeControl_Multi.cpp": """\
            // @Param: RAT_PIT_P
            // @Range: 0.01 0.50
            AP_SUBGROUPINFO(_pid_rate_pitch, "RAT_PIT_", 2, AC_AttitudeControl_Multi, AC_PID),
        """,
    "libraries/AC_AttitudeControl/AC_AttitudeControl_Heli.cpp": """\
            // @Param: RAT_PIT_P
            // @Range: 0.0 0.35
            AP_SUBGROUPINFO(_pid_rate_pitch, "RAT_PIT_", 2, AC_AttitudeControl_Heli, AC_HELI_PID),

            // @Param: PIRO_COMP
            // @Values: 0:Disabled,1:Enabled
            AP_GROUPINFO("PIRO_COMP",    0, AC_AttitudeControl_Heli, _piro_comp_enabled, 0),
        """,
}


def test_ardupilot_groups_resolve_to_the_names_the_vehicle_has(tmp_path, extract):
    result = extract.ArduPilotSource(_write(tmp_path, ARDUPILOT_TREE)).extract()
    params = result.parameters
    assert params["RTL_ALT"] == {"range": [30, 300000]}                # the vehicle's own, no prefix
    assert params["FORMAT_VERSION"] == {}                              # documented, nothing to check
    assert params["WPNAV_SPEED"] == {"range": [10, 2000]}              # Parameters.cpp group
    assert params["FENCE_ENABLE"] == {"values": [0, 1]}                # AP_Vehicle.cpp group, rooted at ""
    assert params["FENCE_RADIUS"] == {"range": [30, 10000]}
    assert params["FENCE_TYPE"] == {"bitmask_bits": 4}                 # {Copter, Plane, Sub} tagged
    assert params["FLTMODE_GCSBLOCK"] == {"bitmask_bits": 3}           # {Copter} lines add up
    assert params["BATT_FS_LOW_ACT"] == {"values": [0, 1, 2, 3, 4, 5, 6, 7]}   # BATT + _ + FS_LOW_ACT
    assert params["BATT2_FS_LOW_ACT"] == params["BATT_FS_LOW_ACT"]
    assert params["BATT_LOW_VOLT"] == {}
    assert params["BATT_CURR_PIN"] == {"values": [-1, 3, 14]}          # two backends: their union
    assert "BATT2_CURR_PIN" not in params
    assert params["USR_INT8"] == {"values": [0, 1]}                    # a path without "/": ArduCopter/
    assert params["ATC_RAT_PIT_P"] == {"range": [0.01, 0.5]}           # the multicopter's, not the heli's
    assert params["ATC_PIRO_COMP"] == {"values": [0, 1]}               # heli only: kept
    assert params["WPNAV_ACCEL"] == {"range": [50, 500]}               # copied fields, its own range kept
    assert params["WPNAV_RFND_USE"] == {"values": [0, 1]}              # values copied
    assert [params[f"WPNAV_OFS_{axis}"] for axis in "XYZ"] == [{"range": [-5, 5]}] * 3
    for other_vehicles in ("PLANE_ONLY", "FENCE_AUTOENABLE", "FENCE_RETIRED"):
        assert other_vehicles not in params
    assert set(params) == {
        "RTL_ALT", "FORMAT_VERSION", "WPNAV_SPEED", "WPNAV_ACCEL", "WPNAV_RFND_USE", "WPNAV_OFS_X", "WPNAV_OFS_Y",
        "WPNAV_OFS_Z", "FENCE_ENABLE", "FENCE_TYPE", "FENCE_RADIUS", "FLTMODE_GCSBLOCK", "BATT_FS_LOW_ACT",
        "BATT_LOW_VOLT", "BATT2_FS_LOW_ACT", "BATT2_LOW_VOLT", "BATT_CURR_PIN", "USR_INT8", "ATC_RAT_PIT_P",
        "ATC_PIRO_COMP"}
    assert result.merged == ["BATT_CURR_PIN"]
    assert any("AP_Gone.cpp: not found" in problem for problem in result.problems)
    assert any("RETIRED" in problem and "not followed by its definition" in problem for problem in result.problems)


def test_ardupilot_unreadable_documentation_is_a_problem_not_a_constraint(extract):
    constraint, problems = extract.ardupilot_constraint({"Range": "0 lots", "Values": "0:Off,x:On,2"})
    assert constraint == {"values": [0]}
    assert len(problems) == 3
    assert extract.ardupilot_constraint({"Bitmask": "0:A, 5:F"}) == ({"bitmask_bits": 6}, [])


# --- a small PX4 tree: C comments and module YAML -----------------------------------------------

PX4_TREE = {
    "src/modules/navigator/geofence_params.c": """\
        /**
         * Geofence violation action.
         *
         * @min 0
         * @max 5
         * @value 0 None
         * @value 5 Land mode
         * @group Geofence
         */
        PARAM_DEFINE_INT32(GF_ACTION, 2);

        /**
         * Max vertical distance from Home
         *
         * @unit m
         * @min 0
         * @max 10000
         */
        PARAM_DEFINE_FLOAT(GF_MAX_VER_DIST, 0.0f);

        /**
         * Return altitude
         *
         * @min 0
         * @decimal 1
         */
        PARAM_DEFINE_FLOAT(RTL_RETURN_ALT, 60.f);

        /**
         * Predict
         *
         * @boolean
         */
        PARAM_DEFINE_INT32(GF_PREDICT, 0);

        /* not documentation */
        PARAM_DEFINE_INT32(GF_BARE, 1);
        """,
    "src/lib/parameters/param.h": "#define PARAM_DEFINE_INT32(_name, _default) /* the macro */\n",
    "src/modules/ekf2/params_gnss.yaml": """\
        module_name: ekf2
        parameters:
        - group: EKF2
          definitions:
            EKF2_GPS_CTRL:
              description:
                short: GNSS sensor aiding
              type: bitmask
              bit:
                0: Lon/lat
                3: Dual antenna heading
              default: 7
            EKF2_GPS_DELAY:
              description:
                short: GPS delay
              type: float
              default: 110
              min: 0
              max: 300.5
        """,
    "src/modules/battery_status/module.yaml": """\
        module_name: battery_status
        parameters:
            - group: Battery Calibration
              definitions:
                BAT${i}_N_CELLS:
                    description:
                        short: Number of cells
                    type: enum
                    values:
                        0: Unknown
                        2: 2S
                        4: 4S
                    num_instances: 2
                    instance_start: 1
                    default: [0, 0]
                BAT_ENABLED:
                    description:
                        short: Enabled
                    type: boolean
                    default: true
                UXRCE_DDS_PRT:
                    description:
                        short: UDP port
                    type: int32
                    min: 0
                    max: 65535
                    requires_ethernet: true
                    default: 8888
        serial_config:
            - command: battery_status start
              port_config_param:
                name: BAT_SER_CFG
        """,
    "src/modules/notes.yaml": "just: a yaml file\n",
}


def test_px4_comments_and_module_yaml(tmp_path, extract):
    result = extract.PX4Source(_write(tmp_path, PX4_TREE)).extract()
    assert result.parameters == {
        "GF_ACTION": {"range": [0, 5], "values": [0, 5]},
        "GF_MAX_VER_DIST": {"range": [0, 10000]},
        "RTL_RETURN_ALT": {"range": [0, None]},
        "GF_PREDICT": {"values": [0, 1]},
        "GF_BARE": {},
        "EKF2_GPS_CTRL": {"bitmask_bits": 4},
        "EKF2_GPS_DELAY": {"range": [0, 300.5]},
        "BAT1_N_CELLS": {"values": [0, 2, 4]},
        "BAT2_N_CELLS": {"values": [0, 2, 4]},
        "BAT_ENABLED": {"values": [0, 1]},
        "UXRCE_DDS_PRT": {"range": [0, 65535]},
    }
    assert result.problems == []


def test_union_documents_what_any_documentation_does(extract):
    assert extract.union([{"range": [0, 5]}, {"range": [2, 9]}]) == {"range": [0, 9]}
    assert extract.union([{"range": [0, None]}, {"range": [-1, 3]}]) == {"range": [-1, None]}
    assert extract.union([{"values": [0, 1]}, {"values": [1, 4]}]) == {"values": [0, 1, 4]}
    assert extract.union([{"bitmask_bits": 3}, {"bitmask_bits": 5}]) == {"bitmask_bits": 5}
    assert extract.union([{"bitmask_bits": 2}, {"values": [7]}]) == {"range": [0, 3], "values": [7]}
    assert extract.union([{"range": [0, 1]}, {}]) == {}
    assert extract.union([{"values": [0]}, {"values": [0]}]) == {"values": [0]}


def test_the_script_writes_one_flavour_and_keeps_the_other(tmp_path, extract, capsys):
    ardupilot = _write(tmp_path / "ardupilot", ARDUPILOT_TREE)
    px4 = _write(tmp_path / "px4", PX4_TREE)
    out = tmp_path / "data" / "ranges.json"
    assert extract.main(["ardupilot", str(ardupilot), "--commit", "a" * 40, "--out", str(out)]) == 0
    assert extract.main(["px4", str(px4), "--commit", "b" * 40, "--out", str(out)]) == 0
    assert "px4: 11 parameters" in capsys.readouterr().out
    document = json.loads(out.read_text())
    assert document["format"] == 1
    assert {name: (section["firmware"], section["repository"], section["commit"])
            for name, section in document["flavours"].items()} == {
        "ardupilot": ("ArduCopter V9.9.9-test", "ArduPilot/ardupilot", "a" * 40),
        "px4": ("PX4", "PX4/PX4-Autopilot", "b" * 40)}
    assert document["flavours"]["ardupilot"]["parameters"]["FENCE_RADIUS"] == {"range": [30, 10000]}
    assert len(out.read_text().splitlines()) == 1 + 2 * 2 + 20 + 11 + 1   # one parameter a line
    with pytest.raises(SystemExit) as refused:     # an export, not a git work tree: the commit is needed
        extract.main(["px4", str(px4), "--out", str(out)])
    assert refused.value.code == 2


def test_the_script_takes_the_commit_of_a_git_checkout(tmp_path, extract):
    px4 = _write(tmp_path / "px4", PX4_TREE)
    git = ["git", "-C", str(px4), "-c", "user.name=t", "-c", "user.email=t@example.invalid"]
    subprocess.run(["git", "init", "-q", str(px4)], check=True)
    subprocess.run([*git, "add", "."], check=True)
    subprocess.run([*git, "commit", "-q", "-m", "tree"], check=True)
    head = subprocess.run([*git, "rev-parse", "HEAD"], capture_output=True, text=True, check=True).stdout.strip()
    out = tmp_path / "ranges.json"
    assert extract.main(["px4", str(px4), "--out", str(out)]) == 0
    assert json.loads(out.read_text())["flavours"]["px4"]["commit"] == head


# --- the shipped data, against the source it records ---------------------------------------------

def _shipped() -> dict:
    return json.loads(param_ranges.DATA.read_text())


def test_the_shipped_data_records_the_firmware_commits():
    flavours = _shipped()["flavours"]
    assert (flavours["ardupilot"]["firmware"], flavours["ardupilot"]["commit"]) == \
        ("ArduCopter V4.7.0-dev", ARDUPILOT_COMMIT)
    assert (flavours["px4"]["firmware"], flavours["px4"]["commit"]) == ("PX4", PX4_COMMIT)
    assert len(flavours["ardupilot"]["parameters"]) > 4000 and len(flavours["px4"]["parameters"]) > 2000


@pytest.mark.parametrize("name, documented", [
    # libraries/AC_Fence/AC_Fence.cpp, reached from libraries/AP_Vehicle/AP_Vehicle.cpp "@Group: FENCE_"
    ("FENCE_ENABLE", {"values": [0, 1]}),                       # @Values: 0:Disabled,1:Enabled
    ("FENCE_RADIUS", {"range": [30, 10000]}),                   # @Range: 30 10000
    ("FENCE_TYPE", {"bitmask_bits": 4}),                        # @Bitmask{Copter, Plane, Sub}: 0..3
    ("FENCE_ALT_MAX", {"range": [10, 1000]}),                   # @Range: 10 1000
    ("FENCE_TOTAL", {"range": [1, 20]}),                        # @Range: 1 20 (its default is 0)
    # libraries/AC_WPNav/AC_WPNav.cpp via ArduCopter/Parameters.cpp "@Group: WPNAV_"
    ("WPNAV_SPEED", {"range": [10, 2000]}),                     # @Range: 10 2000
    # ArduCopter/Parameters.cpp
    ("RTL_ALT", {"range": [30, 300000]}),                       # @Range: 30 300000
    # libraries/AP_BattMonitor/AP_BattMonitor_Params.cpp via "@Group: BATT" then "@Group: _"
    ("BATT_FS_LOW_ACT", {"values": [0, 1, 2, 3, 4, 5, 6, 7]}),  # @Values{Copter}: 0:None ... 7:Brake or Land
    ("BATT2_FS_LOW_ACT", {"values": [0, 1, 2, 3, 4, 5, 6, 7]}),  # "@Group: 2_"
    ("BATT_LOW_VOLT", {}),                                      # @Units: V, no range
    # libraries/AC_AttitudeControl/AC_AttitudeControl_Multi.cpp (not _Heli.cpp's 0.0 0.35)
    ("ATC_RAT_PIT_P", {"range": [0.01, 0.5]}),
    # libraries/AP_Vehicle/AP_Vehicle.cpp, rooted at "": @Bitmask{Copter}: 0:Stabilize ... 23:Turtle
    ("FLTMODE_GCSBLOCK", {"bitmask_bits": 24}),
])
def test_the_shipped_ardupilot_entries_match_the_source(name, documented):
    assert _shipped()["flavours"]["ardupilot"]["parameters"][name] == documented


@pytest.mark.parametrize("name, documented", [
    # src/modules/navigator/geofence_params.c: @min 0 @max 5 @value 0 None ... @value 5 Land mode
    ("GF_ACTION", {"range": [0, 5], "values": [0, 1, 2, 3, 4, 5]}),
    ("GF_MAX_VER_DIST", {"range": [0, 10000]}),                 # @min 0 @max 10000
    # src/modules/navigator/rtl_params.c: @min 0, no @max
    ("RTL_RETURN_ALT", {"range": [0, None]}),
    # src/modules/ekf2/params_gnss.yaml: type: bitmask, bits 0..3
    ("EKF2_GPS_CTRL", {"bitmask_bits": 4}),
])
def test_the_shipped_px4_entries_match_the_source(name, documented):
    assert _shipped()["flavours"]["px4"]["parameters"][name] == documented


def test_the_renamed_system_id_parameters_are_the_ones_documented():
    """sitl_stubs/params.py says 4.7.0-dev (90700977c553) names them MAV_SYSID...; so does the source."""
    parameters = _shipped()["flavours"]["ardupilot"]["parameters"]
    assert {"MAV_SYSID", "MAV_GCS_SYSID", "MAV_TELEM_DELAY"} <= set(parameters)
    assert "SYSID_THISMAV" not in parameters


# --- gateway.param_ranges -----------------------------------------------------------------------

def test_check_names_parameter_value_and_documentation():
    assert param_ranges.check(Flavour.ARDUPILOT, "FENCE_ENABLE", 1) is None
    assert param_ranges.check("ardupilot", "FENCE_ENABLE", -5) == (
        "FENCE_ENABLE=-5 is not among the documented values 0, 1 (ArduCopter V4.7.0-dev at 90700977c553)")
    assert param_ranges.check("ardupilot", "FENCE_RADIUS", -100) == (
        "FENCE_RADIUS=-100 is outside the documented range 30..10000 (ArduCopter V4.7.0-dev at 90700977c553)")
    assert param_ranges.check("ardupilot", "FENCE_TYPE", 16).startswith(
        "FENCE_TYPE=16 is not a bitmask of the 4 documented bits (0..15)")
    assert param_ranges.check("ardupilot", "FENCE_TYPE", 1.5) is not None
    assert param_ranges.check("px4", "RTL_RETURN_ALT", -1) == (
        "RTL_RETURN_ALT=-1 is below the documented minimum 0 (PX4 at b67c65bfe649)")
    assert param_ranges.check("px4", "RTL_RETURN_ALT", 1e6) is None
    assert param_ranges.check("px4", "GF_ACTION", 9) == "GF_ACTION=9 is outside the documented range 0..5 (PX4 at " \
                                                        "b67c65bfe649)"
    assert param_ranges.check("px4", "NO_SUCH_PARAM", 1) is None
    assert param_ranges.check("generic", "FENCE_ENABLE", -5) is None


def test_unchecked_says_why_nothing_is_checked():
    assert param_ranges.unchecked("ardupilot", "FENCE_ENABLE") is None
    assert param_ranges.unchecked("ardupilot", "BATT_LOW_VOLT") == (
        "ArduCopter V4.7.0-dev at 90700977c553 publishes no range or values for BATT_LOW_VOLT, so it is not checked")
    assert param_ranges.unchecked("ardupilot", "SYSID_THISMAV") == (
        "SYSID_THISMAV is not in the parameter documentation of ArduCopter V4.7.0-dev at 90700977c553, so it is "
        "not checked")
    assert param_ranges.unchecked(Flavour.GENERIC, "X") == (
        "no parameter documentation is shipped for generic autopilots, so X is not checked")
    assert param_ranges.firmware("px4") == f"PX4, PX4/PX4-Autopilot@{PX4_COMMIT}"
    assert param_ranges.firmware("generic") is None


def test_documentation_accepts_and_describes():
    both = Documentation("RTL_CONE_ANG", "PX4", range=(0, 90), values=(0, 25, 45, 95))
    assert both.accepts(30) and both.accepts(95) and not both.accepts(96)
    assert both.problem(96) == "RTL_CONE_ANG=96 is outside the documented range 0..90 and not among the " \
                               "documented values 0, 25, 45, 95 (PX4)"
    wide = Documentation("X_OPTIONS", "F", bitmask_bits=32)
    assert wide.accepts(-1) and wide.accepts(2**32 - 1) and not wide.accepts(2**32) and not wide.accepts(0.5)
    many = Documentation("SERIAL1_PROTOCOL", "F", values=(-1, *range(1, 6), 7, 9, 0.5, *range(20, 60, 2)))
    assert many.describe().startswith("the values -1, 1..5, 7, 9, 0.5, 20, 22,")
    assert many.describe().endswith(", 40 and 9 more")
    assert Documentation("A", "F", range=(None, 3)).problem(4) == "A=4 is above the documented maximum 3 (F)"
    assert Documentation("A", "F").problem(4) is None and Documentation("A", "F").describe() == "no range"
    assert not Documentation("A", "F", range=(0, 1)).accepts(float("nan"))


def test_the_data_is_read_on_the_first_question_not_on_import():
    code = ("import json, sys\n"
            "from gateway import param_ranges\n"
            "before = param_ranges._data.cache_info().currsize\n"
            "param_ranges.check('ardupilot', 'FENCE_ENABLE', 1)\n"
            "print(json.dumps([before, param_ranges._data.cache_info().currsize]))\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT)
    assert json.loads(done.stdout) == [0, 1]
