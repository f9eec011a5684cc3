"""The vehicle's set-up a mission depends on (contract section 10), on the mission side: the
requirements derived from a scenario and from a mission file's items, the parameter files read
back by independent readers, and the items that fly differently from what they say (PX4
landing stops split, PX4's wait at every DO_GRIPPER, commands an autopilot does not fly)."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink import mavparm
from pymavlink.dialects.v20 import common as mavlink

from mavplan.cli import main
from mavplan.dialects import ARDUPILOT, PX4
from mavplan.estimate import estimate_mission
from mavplan.mission.files import read_mission_file, write_mission_files
from mavplan.mission.requirements import VehicleRequirement, merge_requirements
from mavplan.mission.setup import requirements_from_items
from mavplan.mission.split import split_at_landings
from mavplan.pipeline import plan_mission
from mavplan.scenario import load_scenario, parse_scenario
from tests.test_real_jobs import STOPS, WIDE

MISSIONS = Path(__file__).resolve().parent.parent / "missions"


def by_param(requirements) -> dict[str, VehicleRequirement]:
    return {r.param: r for r in merge_requirements(requirements)}


def stops_scene(autopilot: str, split: bool = True):
    text = STOPS.replace("autopilot: px4", f"autopilot: {autopilot}")
    if not split:
        text = text.replace(", split_at_landings: true", "")
    return parse_scenario(text, "stops.yaml")


# ------------------------------------------------------------------ requirements of a scenario

#: What each shipped mission needs of its vehicle: (parameter, need, value) for every
#: requirement, as its features say (a land stop, a release, a fence, rally points, speeds).
SHIPPED = {
    "ardupilot-octo-windfarm": set(),  # ArduCopter takes every speed from the mission
    "hospital-nofly": {
        ("RALLY_LIMIT_KM", "equals", 0.3),
        ("RALLY_INCL_HOME", "equals", 1),
        ("FENCE_ENABLE", "equals", 1),
        ("FENCE_TYPE", "bits set", 4),
        ("FENCE_RADIUS", "at least", None),
        ("FENCE_ALT_MAX", "at least", None),
    },
    "rooftop-relay": {
        ("MIS_OPTIONS", "bits set", 4),
        ("DISARM_DELAY", "zero or at least", 15.0),
        ("GRIP_ENABLE", "equals", 1),
        ("GRIP_TYPE", "at least", 1),
        ("SERVOn_FUNCTION", "equals", 28),
    },
    "zurich-delivery": {
        ("PD_GRIPPER_EN", "equals", 1),
        ("MPC_XY_VEL_MAX", "at least", 10.0),
        ("MPC_Z_V_AUTO_UP", "equals", 3.0),
        ("MPC_Z_V_AUTO_DN", "equals", 1.5),
    },
}
for _name, _speed in (
    ("narrow-gap", 8.0),
    ("urban-block", 8.0),
    ("paper-case-1", 12.0),
    ("paper-case-2", 12.0),
    ("paper-case-3", 12.0),
):
    SHIPPED[_name] = {
        ("MPC_XY_VEL_MAX", "at least", _speed),
        ("MPC_Z_V_AUTO_UP", "equals", 3.0),
        ("MPC_Z_V_AUTO_DN", "equals", 1.5),
    }


@pytest.fixture(scope="module")
def shipped():
    """Every shipped mission, planned once."""
    out = {}
    for path in sorted(MISSIONS.glob("*.yaml")):
        out[path.stem] = plan_mission(load_scenario(path))
    return out


def test_every_shipped_mission_is_in_the_table():
    assert sorted(SHIPPED) == sorted(p.stem for p in MISSIONS.glob("*.yaml"))


@pytest.mark.parametrize("name", sorted(SHIPPED))
def test_each_shipped_mission_needs_the_parameters_its_features_call_for(shipped, name):
    got = merge_requirements(shipped[name].vehicle_requirements)
    want = SHIPPED[name]
    assert {(r.param, r.need) for r in got} == {(p, n) for p, n, _ in want}
    values = {r.param: r.value for r in got}
    for param, _, value in want:
        if value is not None:
            assert values[param] == pytest.approx(value)
    for r in got:
        assert r.why and r.met_by(r.set_to) or r.need == "bits set" or r.any_of


def test_a_landing_stop_on_ardupilot_needs_the_continue_after_land_bit_named_by_its_stop():
    planned = plan_mission(stops_scene("ardupilot", split=False))
    reqs = by_param(planned.vehicle_requirements)
    assert reqs["MIS_OPTIONS"].need == "bits set" and reqs["MIS_OPTIONS"].value == 4
    assert reqs["MIS_OPTIONS"].why.startswith("stops[1] lands and continues")
    assert reqs["MIS_OPTIONS"].met_by(5) and not reqs["MIS_OPTIONS"].met_by(0)
    assert reqs["GRIP_ENABLE"].reboot and reqs["GRIP_ENABLE"].why.startswith("stops[0] releases")
    # Stock ArduCopter fails the first, and ORs the bit into what it has.
    assert reqs["MIS_OPTIONS"].value_to_set(1) == 5


def test_end_rtl_needs_the_return_altitude_the_plan_checked_in_each_autopilots_units():
    text = WIDE.replace("end: rtl", "end: rtl, rtl_altitude: 40")
    for autopilot, param, value in (
        ("ardupilot", "RTL_ALT", 4000.0),  # centimetres
        ("px4", "RTL_RETURN_ALT", 40.0),  # metres above the destination
    ):
        sc = parse_scenario(text.replace("autopilot: px4", f"autopilot: {autopilot}"), "rtl.yaml")
        reqs = by_param(plan_mission(sc).vehicle_requirements)
        assert reqs[param].need == "equals" and reqs[param].value == value
        assert reqs[param].why == "end: rtl at 40 m"
        assert not reqs[param].met_by({"RTL_ALT": 1500.0, "RTL_RETURN_ALT": 30.0}[param])
    assert reqs["RTL_TYPE"].value == 0  # PX4: the direct return mavplan models


def test_a_fence_needs_the_home_circle_and_ceiling_to_hold_the_fence_and_the_route(shipped):
    planned = shipped["hospital-nofly"]
    reqs = by_param(planned.vehicle_requirements)
    home = np.asarray(planned.plan.scenario.start.position_m)
    # The inclusion fence (bounds + 10 m margin) reaches farther than any flown point.
    bounds = planned.plan.scenario.bounds
    corners = [
        (x, y)
        for x in (bounds.min_m[0] - 10, bounds.max_m[0] + 10)
        for y in (bounds.min_m[1] - 10, bounds.max_m[1] + 10)
    ]
    far = max(math.hypot(x - home[0], y - home[1]) for x, y in corners)
    radius = reqs["FENCE_RADIUS"]
    assert radius.value == pytest.approx(far + 2.0, abs=5.0)  # + FENCE_MARGIN
    assert radius.set_to >= radius.value and radius.set_to % 10 == 0
    assert radius.why.startswith("the fence's farthest point is ")
    assert radius.value > 2.0 + max(np.hypot(*(planned.check.flown_m[:, :2] - home[:2]).T))
    assert not radius.met_by(300)  # stock FENCE_RADIUS: the breach issue 19 saw
    top = float(np.max(planned.check.flown_m[:, 2]) - home[2])
    assert reqs["FENCE_ALT_MAX"].value == pytest.approx(top + 2.0, abs=0.1)
    assert reqs["FENCE_ALT_MAX"].met_by(100)  # stock ceiling: enough here


def test_the_requirements_list_is_one_later_checks_may_append_to(shipped):
    planned = shipped["zurich-delivery"]
    planned.vehicle_requirements.append(
        VehicleRequirement("RTL_RETURN_ALT", "equals", 45, 45, "a return from stops[0]")
    )
    try:
        assert "RTL_RETURN_ALT" in by_param(planned.vehicle_requirements)
    finally:
        planned.vehicle_requirements.pop()


# ------------------------------------------------------------------ requirements of a file


@pytest.mark.parametrize("autopilot", ["ardupilot", "px4"])
def test_a_written_mission_read_back_asks_for_the_same_item_features(autopilot, tmp_path):
    planned = plan_mission(
        stops_scene(autopilot, split=False) if autopilot == "ardupilot" else stops_scene(autopilot)
    )
    mission = planned.mission
    plan_path, waypoints_path = write_mission_files(mission, tmp_path, "m")
    from_scenario = by_param(planned.vehicle_requirements)
    for path in (plan_path, waypoints_path):
        # A .waypoints file does not say its autopilot: the pilot does (--autopilot).
        read = read_mission_file(path, autopilot=mission.autopilot)
        from_file = by_param(requirements_from_items(read))
        if autopilot == "ardupilot":
            assert from_file["MIS_OPTIONS"].value == 4
            assert from_file["MIS_OPTIONS"].why.startswith(
                "item 15 NAV_LAND is followed by a NAV_TAKEOFF"
            )
        else:  # the whole mission, as PX4 would refuse it: only the gripper
            assert "MIS_OPTIONS" not in from_file
        for param in ("GRIP_ENABLE", "PD_GRIPPER_EN"):
            assert (param in from_file) == (param in from_scenario)


def test_a_file_with_a_fence_and_rally_points_needs_the_fence_to_act_and_hold_it(shipped, tmp_path):
    planned = shipped["hospital-nofly"]
    plan_path, _ = write_mission_files(planned.mission, tmp_path, "h")
    reqs = by_param(requirements_from_items(read_mission_file(plan_path)))
    assert {"FENCE_ENABLE", "FENCE_TYPE", "FENCE_RADIUS", "FENCE_ALT_MAX"} <= set(reqs)
    assert {"RALLY_LIMIT_KM", "RALLY_INCL_HOME"} <= set(reqs)
    scenario_radius = by_param(planned.vehicle_requirements)["FENCE_RADIUS"].value
    assert reqs["FENCE_RADIUS"].value == pytest.approx(scenario_radius, abs=1.0)
    assert reqs["FENCE_RADIUS"].why.startswith("the inclusion fence polygons[0] reaches")


def test_a_px4_file_without_a_speed_change_needs_the_vehicles_own_cruise_speed():
    path = Path(__file__).parent / "fixtures" / "missions" / "px4_quad_land.plan"
    mission = read_mission_file(path)
    stripped = dataclasses.replace(
        mission,
        items=tuple(i for i in mission.items if i.command != mavlink.MAV_CMD_DO_CHANGE_SPEED),
    )
    assert by_param(requirements_from_items(mission))["MPC_XY_VEL_MAX"].value == 12.0
    cruise = by_param(requirements_from_items(stripped))["MPC_XY_CRUISE"]
    assert (cruise.need, cruise.value, cruise.why) == ("equals", 5.0, "the file sets no speed")


# ------------------------------------------------------------------ the files and the outputs


def read_qgc_params(text: str) -> list[tuple[int, int, str, str, int]]:
    """QGroundControl's .params layout, strictly: '#' lines, then vehicle id, component id,
    name (<= 16 characters), value, MAV_PARAM_TYPE, tab-separated; a float type has a decimal
    point, an integer type none."""
    rows = []
    lines = text.split("\n")
    assert lines[-1] == "", "the file ends with a newline"
    assert lines[0].startswith("# Onboard parameters for Vehicle ")
    assert "# Vehicle-Id Component-Id Name Value Type" in lines
    for line in lines[:-1]:
        if line.startswith("#"):
            continue
        fields = line.split("\t")
        assert len(fields) == 5, line
        vehicle, component, name, value, kind = fields
        assert 0 < len(name) <= 16 and name == name.strip() and name.isascii()
        kind_number = int(kind)
        assert kind_number in range(1, 11)
        if kind_number in (9, 10):
            assert "." in value and float(value) == float(value)
        else:
            assert value.lstrip("-").isdigit(), line
        rows.append((int(vehicle), int(component), name, value, kind_number))
    return rows


def test_formats_params_writes_both_files_the_readers_load(tmp_path, capsys):
    path = MISSIONS / "rooftop-relay.yaml"
    status = main(["plan", str(path), "-o", str(tmp_path), "--formats", "plan,params", "--json"])
    assert status == 0
    summary = json.loads(capsys.readouterr().out)
    assert sorted(Path(f).name for f in summary["files"]) == [
        "rooftop-relay.param",
        "rooftop-relay.params",
        "rooftop-relay.plan",
    ]
    wanted = {r["param"]: r for r in summary["vehicle_requirements"]}
    assert wanted["MIS_OPTIONS"]["why"].startswith("stops[0] lands and continues")
    # Mission Planner / MAVProxy: pymavlink's own reader.
    loaded = mavparm.MAVParmDict()
    assert loaded.load(str(tmp_path / "rooftop-relay.param"))
    expected = {n: r["set_to"] for n, r in wanted.items() if "any_of" not in r}
    assert dict(loaded) == pytest.approx(expected)
    names = [
        line.split(",")[0]
        for line in (tmp_path / "rooftop-relay.param").read_text().splitlines()
        if not line.startswith("#")
    ]
    assert names == sorted(names)
    # QGroundControl: the strict layout, with the type the firmware gives each parameter.
    rows = read_qgc_params((tmp_path / "rooftop-relay.params").read_text())
    assert {name: float(value) for _, _, name, value, _ in rows} == pytest.approx(expected)
    for _, _, name, _, kind in rows:
        assert kind == ARDUPILOT.parameter(name).param_type
    assert {(v, c) for v, c, *_ in rows} == {(1, 1)}
    # The gripper output is the vehicle's wiring: a comment, never a value.
    assert (
        "# SERVOn_FUNCTION = 28: one of SERVO1_FUNCTION..SERVO16_FUNCTION"
        in (tmp_path / "rooftop-relay.params").read_text()
    )


def test_px4_params_carry_its_float_and_integer_types(tmp_path):
    path = tmp_path / "job.yaml"
    path.write_text(WIDE.replace("end: rtl", "end: rtl, rtl_altitude: 40"))
    assert main(["plan", str(path), "-o", str(tmp_path), "--formats", "params"]) == 0
    rows = {
        name: (value, kind)
        for _, _, name, value, kind in read_qgc_params((tmp_path / "wall.params").read_text())
    }
    assert rows["RTL_RETURN_ALT"] == ("40.000000000000000000", mavlink.MAV_PARAM_TYPE_REAL32)
    assert rows["RTL_TYPE"] == ("0", mavlink.MAV_PARAM_TYPE_INT32)
    for name, (_, kind) in rows.items():
        assert kind == PX4.parameter(name).param_type


def test_the_plan_summary_lists_the_vehicle_set_up(capsys, tmp_path):
    assert main(["plan", str(MISSIONS / "rooftop-relay.yaml"), "-o", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "  vehicle set-up" in out
    assert "    MIS_OPTIONS bits 4 set: stops[0] lands and continues" in out
    assert "    GRIP_ENABLE = 1, reboot: stops[0] releases the payload" in out


# ------------------------------------------------------------------ PX4 landing stops


def test_a_px4_landing_stop_without_split_at_landings_is_refused_with_the_reason(tmp_path, capsys):
    path = tmp_path / "job.yaml"
    path.write_text(STOPS.replace(", split_at_landings: true", ""))
    assert main(["plan", str(path), "-o", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "stops[1].land: px4 cannot take off again within one mission" in err
    assert "takeoff not first waypoint item" in err and "mission.split_at_landings: true" in err
    assert not (tmp_path / "out").exists()


def test_a_px4_landing_stop_is_written_as_two_missions_the_second_taking_off_from_the_roof(
    tmp_path, capsys
):
    from tests.independent_check import read_plan, read_waypoints

    planned = plan_mission(stops_scene("px4"))
    whole, parts = planned.mission, planned.parts
    assert len(parts) == 2
    first, second = parts
    assert first.items[-1].command == mavlink.MAV_CMD_NAV_LAND  # on the depot roof
    assert [i.command for i in first.items].count(mavlink.MAV_CMD_NAV_TAKEOFF) == 1
    assert second.items[0].command == mavlink.MAV_CMD_NAV_TAKEOFF
    assert second.items[1].command == mavlink.MAV_CMD_DO_CHANGE_SPEED
    land = next(i for i in reversed(first.items) if i.command == mavlink.MAV_CMD_NAV_LAND)
    # The second mission's home is where the first landed: on the roof (z 12).
    assert (second.home.lat_e7, second.home.lon_e7) == (land.lat_e7, land.lon_e7)
    assert second.home.alt_amsl_m == pytest.approx(whole.home.alt_amsl_m + 12.0, abs=1e-3)

    # Every position, back above sea level, is the whole mission's, in order.
    def amsl(mission):
        return [
            (i.command, i.lat_e7, i.lon_e7, round(i.alt_m + mission.home.alt_amsl_m, 3))
            for i in mission.items
            if i.is_global
        ]

    assert amsl(first) + amsl(second) == amsl(whole)
    # Both read back by the independent readers, and each takes off first (PX4's rule).
    write_mission_files(first, tmp_path, "p1")
    write_mission_files(second, tmp_path, "p2")
    for stem in ("p1", "p2"):
        plan_items = read_plan(tmp_path / f"{stem}.plan")[1]
        wp_items = read_waypoints(tmp_path / f"{stem}.waypoints")[1]
        for items in (plan_items, wp_items):
            positioned = [i for i in items if i.command in (16, 21, 22)]
            assert positioned[0].command == 22
            assert [i.command for i in positioned[1:]].count(22) == 0


# ------------------------------------------------------------------ items that fly as they say


@pytest.mark.parametrize("name", sorted(SHIPPED))
def test_no_shipped_mission_holds_a_command_its_autopilot_does_not_fly(shipped, name):
    mission = shipped[name].mission
    dialect = (
        PX4
        if name not in ("ardupilot-octo-windfarm", "hospital-nofly", "rooftop-relay")
        else ARDUPILOT
    )
    assert all(dialect.flies_command(i.command) for i in mission.items)
    # And every mission sets its speed: the vehicle's own default never decides it.
    assert mission.items[1].command == mavlink.MAV_CMD_DO_CHANGE_SPEED


def test_px4_flies_none_of_the_commands_its_feasibility_check_rejects():
    for command in (
        mavlink.MAV_CMD_CONDITION_YAW,
        mavlink.MAV_CMD_CONDITION_DELAY,
        mavlink.MAV_CMD_DO_SET_SERVO,
        mavlink.MAV_CMD_DO_FENCE_ENABLE,
        mavlink.MAV_CMD_NAV_SPLINE_WAYPOINT,
    ):
        assert not PX4.flies_command(command)
    for command in (
        mavlink.MAV_CMD_DO_GRIPPER,
        mavlink.MAV_CMD_NAV_DELAY,
        mavlink.MAV_CMD_DO_CHANGE_SPEED,
    ):
        assert PX4.flies_command(command)
    assert ARDUPILOT.flies_command(mavlink.MAV_CMD_CONDITION_YAW)


def test_px4_waits_its_payload_timeout_at_every_release_in_the_estimate(shipped):
    planned = shipped["zurich-delivery"]
    scenario, mission = planned.plan.scenario, planned.mission
    with_wait = estimate_mission(scenario, mission)
    no_gripper = dataclasses.replace(
        mission, items=tuple(i for i in mission.items if i.command != mavlink.MAV_CMD_DO_GRIPPER)
    )
    without = estimate_mission(scenario, no_gripper)
    assert with_wait.flight_time_s - without.flight_time_s == pytest.approx(5.0, abs=0.01)
    assert with_wait.phases["holds"]["time_s"] == pytest.approx(
        without.phases["holds"]["time_s"] + 5.0
    )


def test_split_at_landings_leaves_a_mission_without_a_landing_stop_whole(shipped):
    mission = shipped["zurich-delivery"].mission
    assert split_at_landings(mission) == (mission,)
    assert shipped["zurich-delivery"].parts == ()


# ------------------------------------------------------------------ merging requirements

_needs = st.sampled_from(["bits set", "at least", "at most", "zero or at least"])


@settings(max_examples=100, deadline=None, derandomize=True)
@given(
    st.lists(
        st.tuples(st.sampled_from(["A", "B"]), _needs, st.integers(0, 64)), min_size=1, max_size=6
    ),
    st.integers(0, 127),
)
def test_a_value_that_meets_the_merged_requirements_meets_every_one_merged(rows, found):
    reqs = [VehicleRequirement(p, n, v, v, f"feature {k}") for k, (p, n, v) in enumerate(rows)]
    merged = merge_requirements(reqs)
    assert merge_requirements(merged) == merged
    assert len({(r.param, r.need) for r in merged}) == len(merged)
    for m in merged:
        group = [r for r in reqs if (r.param, r.need) == (m.param, m.need)]
        assert all(r.why in m.why.split("; ") for r in group)
        if m.met_by(found):
            assert all(r.met_by(found) for r in group)


def test_uploading_a_scenario_split_at_its_landings_says_to_upload_the_parts(tmp_path, capsys):
    path = tmp_path / "job.yaml"
    path.write_text(STOPS)
    # Refused before any link is opened (nothing listens there).
    assert main(["upload", str(path), "--connect", "udpout:127.0.0.1:9"]) == 2
    err = capsys.readouterr().err
    assert "mission.split_at_landings" in err and "2 missions, one per landing" in err
    assert "upload wall.1.plan, wall.2.plan" in err


def test_a_bitmask_in_a_param_file_keeps_the_firmwares_default_bits(tmp_path):
    # FENCE_TYPE needs bit 4; the file writes 7 (stock ALT_MAX | CIRCLE | POLYGON), not 4,
    # which would turn the vehicle's own circle and ceiling off.
    assert (
        main(
            [
                "plan",
                str(MISSIONS / "hospital-nofly.yaml"),
                "-o",
                str(tmp_path),
                "--formats",
                "params",
            ]
        )
        == 0
    )
    loaded = mavparm.MAVParmDict()
    assert loaded.load(str(tmp_path / "hospital-nofly.param"))
    assert loaded["FENCE_TYPE"] == 7 and loaded["FENCE_ENABLE"] == 1
    assert loaded["FENCE_RADIUS"] >= 1233.3
