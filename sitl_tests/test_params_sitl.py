"""The parameter protocol and the vehicle set-up against the REAL ArduCopter and PX4 SITL.

What these prove, per autopilot: the tables' types and defaults are what the firmware reports
(read by name through mavplan's own link), each encoding (ArduPilot's float cast, PX4's
bytewise INT32 and its silent drop of a PARAM_SET of the wrong type), a name the vehicle lacks
told from a silent link, a value the vehicle does not take, and the set-up step: refused on
stock parameters, set and read again, rebooted.

Skipped (with the reason) unless ``MAVPLAN_ARDUCOPTER_SITL`` / ``MAVPLAN_PX4_SITL`` point at
the launchers (``sitl_tests/sitl.py``).
"""

from __future__ import annotations

import json
import math
import struct

import pytest
from pymavlink.dialects.v20 import common as M

from mavplan.dialects import ARDUPILOT, PX4
from mavplan.errors import VehicleSetupError
from mavplan.link.client import connect
from mavplan.link.param_setup import (
    meet_requirements,
    read_parameters,
    run_exchanges,
    set_parameter_checked,
)
from mavplan.link.params import ParamOutcome, ParamRead, ParamSet
from mavplan.link.timing import Timeouts
from mavplan.mission.requirements import VehicleRequirement
from sitl_tests import sitl as layer
from sitl_tests.sitl import Home

pytestmark = [pytest.mark.sitl, pytest.mark.slow]

HOME = Home(-35.363261, 149.165230, 584.0, 0.0)
QUICK = Timeouts(handshake_s=0.5, item_s=0.25, retries=3)


def _shared_sitl(autopilot: str, tmp_path_factory):
    """One autopilot for the module's tests (a start costs a minute on a loaded machine);
    each test puts back what it changed."""
    try:
        layer.launcher(autopilot)
    except layer.SitlUnavailable as reason:
        pytest.skip(str(reason))
    workdir = tmp_path_factory.mktemp(f"params-{autopilot}")
    start = layer.start_arducopter if autopilot == "ardupilot" else layer.start_px4
    vehicle = start(workdir, HOME)
    try:
        yield vehicle
    finally:
        vehicle.stop()


@pytest.fixture(scope="module")
def arducopter(tmp_path_factory):
    yield from _shared_sitl("ardupilot", tmp_path_factory)


@pytest.fixture(scope="module")
def px4(tmp_path_factory):
    yield from _shared_sitl("px4", tmp_path_factory)


def _put_back(link, values: dict[str, tuple[float, int]]) -> None:
    for name, (value, param_type) in values.items():
        set_parameter_checked(link, name, value, param_type)


def _kwargs(link, timeouts=QUICK):
    return dict(
        target_system=link.info.system_id,
        target_component=link.info.component_id,
        send=link.connection.send,
        now=link._clock,
        timeouts=timeouts,
        autopilot=link.dialect,
        own_system=link.connection.source_system,
        own_component=link.connection.source_component,
        rtt=link.rtt,
    )


def _assert_table_matches(link, dialect):
    values = read_parameters(link, dialect.parameters, timeouts=QUICK)
    for name, spec in dialect.parameters.items():
        got = values[name]
        assert got is not None, f"{name}: the vehicle has no such parameter"
        assert got.param_type == spec.param_type, name
        expected = spec.default
        if "PX4_SIM_SPEED_FACTOR" in spec.note:
            expected *= 4.0
        assert math.isclose(got.value, expected, rel_tol=1e-6, abs_tol=1e-9), name


def test_arducopter_reports_every_table_default_and_type_and_casts_values_to_float(arducopter):
    with connect(arducopter.product_url) as link:
        _assert_table_matches(link, ARDUPILOT)
        # The C cast: an INT16 travels as the float 0.0, typed 2/4/6 as the firmware has it.
        (read,) = run_exchanges(link, [ParamRead("MIS_OPTIONS", **_kwargs(link))])
        assert (read.value.raw, read.value.param_type) == (0.0, M.MAV_PARAM_TYPE_INT16)
        assert read.value.param_index == -1  # ArduPilot's answer to a read by name
        echo = set_parameter_checked(link, "MIS_OPTIONS", 4, M.MAV_PARAM_TYPE_INT16)
        assert (echo.value, echo.raw) == (4.0, 4.0)
        assert read_parameters(link, ["MIS_OPTIONS"])["MIS_OPTIONS"].value == 4.0
        # ArduPilot ignores the PARAM_SET's type: typed REAL32, the INT8 still takes it.
        (typed_wrong,) = run_exchanges(
            link, [ParamSet("FENCE_ACTION", 2, M.MAV_PARAM_TYPE_REAL32, **_kwargs(link))]
        )
        assert typed_wrong.ok and typed_wrong.value.param_type == M.MAV_PARAM_TYPE_INT8
        _put_back(link, {"MIS_OPTIONS": (0, 4), "FENCE_ACTION": (1, 2)})


def test_arducopter_answers_a_value_its_type_cannot_hold_with_another_so_the_set_is_refused(
    arducopter,
):
    with connect(arducopter.product_url) as link:
        (result,) = run_exchanges(
            link, [ParamSet("FENCE_TYPE", 300, M.MAV_PARAM_TYPE_INT8, **_kwargs(link))]
        )
        assert result.outcome is ParamOutcome.REJECTED
        assert "the vehicle answers FENCE_TYPE = 127" in result.message
        with pytest.raises(VehicleSetupError, match="FENCE_TYPE = 127"):
            set_parameter_checked(link, "FENCE_TYPE", 300, M.MAV_PARAM_TYPE_INT8, timeouts=QUICK)
        _put_back(link, {"FENCE_TYPE": (7, 2)})


def test_arducopter_answers_a_parameter_by_name_that_its_list_leaves_out(arducopter):
    with connect(arducopter.product_url) as link:
        # GRIP_TYPE is left out of PARAM_REQUEST_LIST until GRIP_ENABLE is 1, yet a read by
        # name answers; a name it has not at all is "no such parameter", not a link failure.
        (grip_type,) = run_exchanges(link, [ParamRead("GRIP_TYPE", **_kwargs(link))])
        assert grip_type.ok and grip_type.value.param_type == M.MAV_PARAM_TYPE_INT8
        (unknown,) = run_exchanges(link, [ParamRead("NO_SUCH_PARAM", **_kwargs(link))])
        assert unknown.outcome is ParamOutcome.UNKNOWN
        assert unknown.message.startswith("the vehicle has no parameter NO_SUCH_PARAM")
        assert read_parameters(link, ["NO_SUCH_PARAM"], timeouts=QUICK) == {"NO_SUCH_PARAM": None}


def test_px4_reports_every_table_default_and_type_and_sends_integers_bytewise(px4):
    with connect(px4.product_url) as link:
        _assert_table_matches(link, PX4)
        (read,) = run_exchanges(link, [ParamRead("GF_ACTION", **_kwargs(link))])
        assert struct.pack("<f", read.value.raw) == struct.pack("<i", 2)  # 2.8e-45
        assert (read.value.value, read.value.param_type) == (2.0, M.MAV_PARAM_TYPE_INT32)
        echo = set_parameter_checked(link, "GF_ACTION", 3, M.MAV_PARAM_TYPE_INT32)
        assert echo.value == 3.0 and struct.pack("<f", echo.raw) == struct.pack("<i", 3)
        assert "GF_ACTION" in px4.px4_shell("param", "show", "GF_ACTION")
        _put_back(link, {"GF_ACTION": (2, 6)})


def test_px4_drops_a_param_set_of_the_wrong_type_without_an_answer(px4):
    with connect(px4.product_url) as link:
        # 1.0 typed REAL32 for the INT32 GF_ACTION: no PARAM_VALUE, the value stays 2.
        (dropped,) = run_exchanges(
            link, [ParamSet("GF_ACTION", 1, M.MAV_PARAM_TYPE_REAL32, **_kwargs(link))]
        )
        assert dropped.outcome is ParamOutcome.UNKNOWN
        assert "never echoed it" in dropped.message
        assert read_parameters(link, ["GF_ACTION"])["GF_ACTION"].value == 2.0
        # The float's bit pattern typed INT32 is what works.
        set_parameter_checked(link, "GF_ACTION", 1, M.MAV_PARAM_TYPE_INT32)
        assert read_parameters(link, ["GF_ACTION"])["GF_ACTION"].value == 1.0
        _put_back(link, {"GF_ACTION": (2, 6)})


def test_the_set_up_refuses_stock_parameters_then_sets_and_reads_them_again(arducopter):
    needs = (
        VehicleRequirement("MIS_OPTIONS", "bits set", 4, 4, "stops[1] lands and continues"),
        VehicleRequirement("RTL_ALT", "equals", 4000, 4000, "end: rtl at 40 m"),
    )
    with connect(arducopter.product_url) as link:
        with pytest.raises(VehicleSetupError) as refused:
            meet_requirements(link, needs)
        assert [row["param"] for row in refused.value.unmet] == ["MIS_OPTIONS", "RTL_ALT"]
        assert "MIS_OPTIONS: on the vehicle 0, required bits 4 set" in str(refused.value)
        assert refused.value.changed == ()
        report = meet_requirements(link, needs, set_params=True)
        assert report.changed_lines() == ["MIS_OPTIONS 0 -> 4", "RTL_ALT 1500 -> 4000"]
        assert report.ok and not report.rebooted
        _put_back(link, {"MIS_OPTIONS": (0, 4), "RTL_ALT": (1500, 6)})


def test_a_parameter_needing_a_reboot_is_refused_without_reboot_and_nothing_is_set(arducopter):
    needs = (
        VehicleRequirement("MIS_OPTIONS", "bits set", 4, 4, "stops[1] lands and continues"),
        VehicleRequirement("GRIP_ENABLE", "equals", 1, 1, "stops[0] releases", reboot=True),
    )
    with connect(arducopter.product_url) as link:
        with pytest.raises(VehicleSetupError, match="GRIP_ENABLE takes effect only after"):
            meet_requirements(link, needs, set_params=True)
        after = read_parameters(link, ["MIS_OPTIONS", "GRIP_ENABLE"])
        assert (after["MIS_OPTIONS"].value, after["GRIP_ENABLE"].value) == (0.0, 0.0)


def test_arducopter_reboots_and_comes_back_but_the_test_launcher_wipes_what_was_set(arducopter):
    # The shared launcher starts SITL with --wipe, and SITL's reboot re-executes itself with
    # the same arguments: what was set before the reboot is gone after it (a real vehicle keeps
    # it: AP_Param saves to storage). mavplan reads again after the reboot and says so.
    needs = (
        VehicleRequirement("MIS_OPTIONS", "bits set", 4, 4, "stops[1] lands and continues"),
        VehicleRequirement("GRIP_ENABLE", "equals", 1, 1, "stops[0] releases", reboot=True),
    )
    # SITL boots only once a client is on SERIAL0 (the harness's link): let that link
    # connect again when the reboot closes it.
    harness = arducopter._link
    harness.autoreconnect, harness.reconnect_delay, harness.retries = True, 0.2, 100
    with connect(arducopter.product_url) as link:
        with pytest.raises(VehicleSetupError) as lost:
            meet_requirements(link, needs, set_params=True, reboot=True)
        assert "did not keep what was set across its reboot" in str(lost.value)
        assert lost.value.changed == (("MIS_OPTIONS", 0.0, 4.0), ("GRIP_ENABLE", 0.0, 1.0))
        assert link.connection.home_position is not None  # it came back, home and all


def test_px4_sitl_denies_the_reboot_so_a_gripper_set_up_stops_saying_what_was_set(px4):
    needs = (
        VehicleRequirement("RTL_RETURN_ALT", "equals", 40, 40, "end: rtl at 40 m"),
        VehicleRequirement("PD_GRIPPER_EN", "equals", 1, 1, "stops[0] releases", reboot=True),
    )
    with connect(px4.product_url) as link:
        with pytest.raises(VehicleSetupError) as denied:
            meet_requirements(link, needs, set_params=True, reboot=True)
        message = str(denied.value)
        assert "the vehicle refused to reboot: MAV_RESULT_DENIED" in message
        assert "already changed on the vehicle: RTL_RETURN_ALT 30 -> 40, PD_GRIPPER_EN 0 -> 1" in (
            message
        )
        assert denied.value.reboot == ("PD_GRIPPER_EN",)
        _put_back(link, {"RTL_RETURN_ALT": (30, 9), "PD_GRIPPER_EN": (0, 6)})


# -- the command line against the real autopilots --------------------------------------------
def _delivery_file(tmp_path, autopilot: str, *, release: bool = False):
    """Takeoff, a landing stop (ArduCopter) or a release (PX4), home again: at the SITL home."""
    from mavplan.mission.files import write_mission_file
    from mavplan.mission.items import HomePosition, Mission, MissionItem
    from mavplan.vehicles import AUTOPILOTS, FRAMES

    home = HomePosition(round(HOME.lat_deg * 1e7), round(HOME.lon_deg * 1e7), HOME.alt_amsl_m)
    nan = float("nan")

    def at(command, north_e7, alt_m):
        return MissionItem(command, 3, (0, 0, 0, nan), home.lat_e7 + north_e7, home.lon_e7, alt_m)

    middle = [at(16, 900, 20.0)]
    if release:
        middle.append(MissionItem(M.MAV_CMD_DO_GRIPPER, 2, (1, 0, 0, 0)))
    else:
        middle += [at(21, 900, 0.0), at(22, 900, 20.0)]
    items = (at(22, 0, 20.0), *middle, at(16, 0, 20.0), at(21, 0, 0.0))
    mission = Mission(items, home, AUTOPILOTS[autopilot].mav_autopilot, FRAMES["quad"].mav_type)
    path = tmp_path / f"delivery-{autopilot}.plan"
    write_mission_file(mission, path)
    return str(path)


def test_cli_upload_to_arducopter_refuses_stock_mis_options_then_sets_it_and_uploads(
    arducopter, tmp_path
):
    path = _delivery_file(tmp_path, "ardupilot")
    refused = layer.run_cli("upload", path, "--connect", arducopter.product_url)
    assert refused.returncode == 6, refused.stderr
    assert "MIS_OPTIONS: on the vehicle 0, required bits 4 set" in refused.stderr
    done = layer.run_cli("upload", path, "--connect", arducopter.product_url, "--set-params")
    assert done.returncode == 0, done.stderr
    assert "set MIS_OPTIONS 0 -> 4 (the vehicle confirmed it)" in done.stdout
    assert "read them back: identical" in done.stdout or "read it back: identical" in done.stdout
    check = layer.run_cli("check", path, "--connect", arducopter.product_url, "--json")
    rows = {r["check"]: r for r in json.loads(check.stdout)["checks"]}
    assert rows["parameter MIS_OPTIONS"]["status"] == "ok"
    assert rows["mission on board"]["status"] == "ok"
    assert rows["GPS"]["status"] == "ok" and rows["home"]["status"] == "ok"
    with connect(arducopter.product_url) as link:
        _put_back(link, {"MIS_OPTIONS": (0, 4)})


def test_cli_upload_to_px4_needs_a_reboot_for_the_gripper_which_its_sitl_denies(px4, tmp_path):
    path = _delivery_file(tmp_path, "px4", release=True)
    refused = layer.run_cli("upload", path, "--connect", px4.product_url, "--set-params")
    assert refused.returncode == 6, refused.stderr
    assert "PD_GRIPPER_EN takes effect only after the vehicle reboots" in refused.stderr
    denied = layer.run_cli(
        "upload", path, "--connect", px4.product_url, "--set-params", "--reboot", "--json"
    )
    assert denied.returncode == 6, denied.stderr
    out = json.loads(denied.stdout)
    assert "the vehicle refused to reboot: MAV_RESULT_DENIED" in out["error"]
    assert {"param": "PD_GRIPPER_EN", "old": 0.0, "new": 1.0} in out["changed"]
    with connect(px4.product_url) as link:
        _put_back(link, {"PD_GRIPPER_EN": (0, 6)})
