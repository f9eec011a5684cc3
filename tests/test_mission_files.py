""".plan and .waypoints: exact round trips, golden files, broken files, atomic writes."""

from __future__ import annotations

import json
import math
import os
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mavlink

from mavplan.dialects import dialect_for
from mavplan.errors import InputError, MissionFileError
from mavplan.geodesy import LocalFrame
from mavplan.mission.builder import build_mission
from mavplan.mission.commands import MISSION_COMMANDS
from mavplan.mission.files import read_mission_file, write_mission_files, write_text_atomic
from mavplan.mission.items import HomePosition, Mission, MissionItem
from mavplan.mission.plan_file import format_plan, parse_plan
from mavplan.mission.waypoints_file import format_waypoints, parse_waypoints
from mavplan.validation import MAX_SPEED_M_S
from mavplan.vehicles import frame_profile

FIXTURES = Path(__file__).parent / "fixtures" / "missions"
GOLDEN_PATH = np.array(
    [[0.0, 0.0, 10.0], [800.0, 1200.0, 350.0], [2500.0, 3100.0, 900.0], [4000.0, 4000.0, 1200.0]]
)
GOLDEN = {"px4": "px4_quad_land", "ardupilot": "ardupilot_hexa_rtl"}


def golden_mission(autopilot: str) -> Mission:
    """The missions the golden files in tests/fixtures/missions were written from."""
    if autopilot == "px4":
        frame, vehicle, speed, heading, end, radius = (
            LocalFrame(24.1203, 120.6736, 80.0),
            "quad",
            12.0,
            90.0,
            "land",
            2.0,
        )
    else:
        frame, vehicle, speed, heading, end, radius = (
            LocalFrame(-35.363262, 149.165237, 584.0),
            "hexa",
            None,
            270.0,
            "rtl",
            3.0,
        )
    return build_mission(
        GOLDEN_PATH,
        frame=frame,
        profile=frame_profile(vehicle),
        dialect=dialect_for(autopilot),
        cruise_speed_m_s=speed,
        start_enu_m=(0.0, 0.0, 0.0),
        takeoff_altitude_m=10.0,
        goal_heading_deg=heading,
        end=end,
        altitude_frame="relative",
        acceptance_radius_m=radius,
        max_items=700,
        # PX4 lands from the approach point 30 m above the ground below the goal.
        landing_enu_m=[[4000.0, 4000.0, 30.0], [4000.0, 4000.0, 0.0]] if end == "land" else None,
    )


def same_number(a: float, b: float) -> bool:
    return (math.isnan(a) and math.isnan(b)) or a == b


def assert_same_items(got: tuple[MissionItem, ...], want: tuple[MissionItem, ...]) -> None:
    """Exact equality, NaN equal to NaN."""
    assert len(got) == len(want)
    for i, (a, b) in enumerate(zip(got, want, strict=True)):
        assert (a.command, a.frame, a.lat_e7, a.lon_e7, a.autocontinue) == (
            b.command,
            b.frame,
            b.lat_e7,
            b.lon_e7,
            b.autocontinue,
        ), f"item {i}"
        assert all(same_number(p, q) for p, q in zip(a.params, b.params, strict=True)), (
            f"item {i}: {a.params} != {b.params}"
        )
        assert same_number(a.alt_m, b.alt_m), f"item {i}: {a.alt_m} != {b.alt_m}"


# ----------------------------------------------------------------------------- round trips

# What MAVLink and the readers' limits allow: float32 params (NaN included), altitudes a
# multirotor flies (docs/scenario-format.md, "Mission files"), commands of a mission.
finite = st.floats(-10_000, 20_000, width=32)
param = st.floats(width=32, allow_infinity=False)  # NaN included
commands = st.sampled_from(sorted(MISSION_COMMANDS))


@st.composite
def mission_items(draw) -> MissionItem:
    frame = draw(st.sampled_from([0, 3, 10, 2]))
    if frame == mavlink.MAV_FRAME_MISSION:
        x = draw(st.integers(-(2**31) + 1, 2**31 - 1))
        y = draw(st.integers(-(2**31) + 1, 2**31 - 1))
        alt = draw(param)
    else:
        x = draw(st.integers(-900_000_000, 900_000_000))
        y = draw(st.integers(-1_800_000_000, 1_800_000_000))
        alt = draw(finite)
    command = draw(commands)
    params = [draw(param) for _ in range(4)]
    if command == mavlink.MAV_CMD_DO_CHANGE_SPEED and params[1] > MAX_SPEED_M_S:
        params[1] = draw(st.floats(0.0, MAX_SPEED_M_S))  # a faster one is refused both ways
    return MissionItem(
        command=command,
        frame=frame,
        params=tuple(params),
        lat_e7=x,
        lon_e7=y,
        alt_m=alt,
        autocontinue=draw(st.booleans()),
    )


homes = st.builds(
    HomePosition,
    lat_e7=st.integers(-900_000_000, 900_000_000),
    lon_e7=st.integers(-1_800_000_000, 1_800_000_000),
    alt_amsl_m=finite,
)
missions = st.builds(
    Mission,
    items=st.lists(mission_items(), max_size=12).map(tuple),
    home=homes,
    autopilot=st.sampled_from([mavlink.MAV_AUTOPILOT_PX4, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA]),
    vehicle_type=st.sampled_from(
        [mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_TYPE_HEXAROTOR, mavlink.MAV_TYPE_OCTOROTOR]
    ),
    cruise_speed_m_s=st.floats(0.1, 100),
    hover_speed_m_s=st.floats(0.1, 100),
)


def test_a_speed_the_readers_refuse_is_not_written_either():
    speed = MissionItem(
        command=mavlink.MAV_CMD_DO_CHANGE_SPEED, frame=2, params=(1.0, 1e30, -1.0, 0.0)
    )
    mission = Mission(
        items=(speed,),
        home=HomePosition(0, 0, 0.0),
        autopilot=mavlink.MAV_AUTOPILOT_PX4,
        vehicle_type=mavlink.MAV_TYPE_QUADROTOR,
    )
    with pytest.raises(ValueError, match="DO_CHANGE_SPEED speed 1e\\+30 m/s is above"):
        format_plan(mission)


@settings(max_examples=150, derandomize=True, deadline=None)
@given(mission=missions)
def test_any_mission_reads_back_from_its_plan_exactly(mission):
    back = parse_plan(format_plan(mission), "<test>")
    assert_same_items(back.items, mission.items)
    assert back.home == mission.home
    assert (back.autopilot, back.vehicle_type) == (mission.autopilot, mission.vehicle_type)
    assert (back.cruise_speed_m_s, back.hover_speed_m_s) == (
        mission.cruise_speed_m_s,
        mission.hover_speed_m_s,
    )


@settings(max_examples=150, derandomize=True, deadline=None)
@given(mission=missions)
def test_any_mission_reads_back_from_its_waypoints_exactly(mission):
    back = parse_waypoints(
        format_waypoints(mission),
        "<test>",
        autopilot=mission.autopilot,
        vehicle_type=mission.vehicle_type,
    )
    assert_same_items(back.items, mission.items)
    assert back.home == mission.home
    assert (back.autopilot, back.vehicle_type) == (mission.autopilot, mission.vehicle_type)


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_plan_and_waypoints_of_one_mission_read_back_to_the_same_mission(autopilot):
    mission = golden_mission(autopilot)
    from_plan = parse_plan(format_plan(mission), "m.plan")
    from_waypoints = parse_waypoints(
        format_waypoints(mission),
        "m.waypoints",
        autopilot=autopilot,
        vehicle_type=mission.vehicle_type,
    )
    for back in (from_plan, from_waypoints):
        assert_same_items(back.items, mission.items)
        assert back.home == mission.home
        assert (back.autopilot, back.vehicle_type) == (mission.autopilot, mission.vehicle_type)
        assert (back.cruise_speed_m_s, back.hover_speed_m_s) == (
            mission.cruise_speed_m_s,
            mission.hover_speed_m_s,
        )


# ----------------------------------------------------------------------------- golden files


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_written_files_match_the_golden_files_byte_for_byte(autopilot):
    mission = golden_mission(autopilot)
    stem = FIXTURES / GOLDEN[autopilot]
    assert format_plan(mission) == stem.with_suffix(".plan").read_text()
    assert format_waypoints(mission) == stem.with_suffix(".waypoints").read_text()


def test_plan_has_every_section_qgroundcontrol_requires():
    document = json.loads(format_plan(golden_mission("px4")))
    assert (document["fileType"], document["version"], document["groundStation"]) == (
        "Plan",
        1,
        "mavplan",
    )
    assert document["geoFence"] == {"circles": [], "polygons": [], "version": 2}
    assert document["rallyPoints"] == {"points": [], "version": 2}
    mission = document["mission"]
    assert (mission["version"], mission["firmwareType"], mission["vehicleType"]) == (2, 12, 2)
    assert mission["plannedHomePosition"] == [24.1203, 120.6736, 80.0]
    assert [item["doJumpId"] for item in mission["items"]] == list(
        range(1, len(mission["items"]) + 1)
    )
    for item in mission["items"]:
        assert item["type"] == "SimpleItem"
        assert len(item["params"]) == 7
    # PX4's "keep the heading mode" yaw is NaN, written as null.
    assert mission["items"][0]["params"][3] is None


def test_waypoints_lines_have_12_tab_fields_and_8_decimal_coordinates():
    text = format_waypoints(golden_mission("ardupilot"))
    assert "\r" not in text
    lines = text.splitlines()
    assert lines[0] == "QGC WPL 110"
    assert lines[1].split("\t")[:4] == ["0", "1", "0", "16"]  # home: current, frame GLOBAL
    for line in lines[1:]:
        fields = line.split("\t")
        assert len(fields) == 12
        if fields[2] != "2":
            assert all(len(f.split(".")[1]) >= 8 for f in fields[8:10])


def test_qgroundcontrol_written_plan_loads():
    mission = read_mission_file(FIXTURES / "qgc_written.plan")
    assert mission.autopilot == mavlink.MAV_AUTOPILOT_PX4
    assert mission.vehicle_type == mavlink.MAV_TYPE_QUADROTOR
    assert (mission.cruise_speed_m_s, mission.hover_speed_m_s) == (15.0, 5.0)
    assert mission.home == HomePosition(473977419, 85455938, 487.9)
    assert [item.command for item in mission.items] == [22, 16, 20]
    assert math.isnan(mission.items[1].params[3])
    assert (mission.items[1].lat_e7, mission.items[1].lon_e7, mission.items[1].alt_m) == (
        473985099,
        85451002,
        50.0,
    )
    assert mission.items[2].frame == mavlink.MAV_FRAME_MISSION


def test_mission_planner_file_with_crlf_and_6_decimals_loads():
    mission = read_mission_file(
        FIXTURES / "mission_planner_crlf.waypoints", autopilot="ardupilot", vehicle_type="hexa"
    )
    assert (mission.autopilot, mission.vehicle_type) == (
        mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
        mavlink.MAV_TYPE_HEXAROTOR,
    )
    assert mission.home == HomePosition(-353632620, 1491652370, 584.09)
    assert [item.command for item in mission.items] == [22, 16, 21]
    assert mission.items[0].lat_e7 == -353632617
    # No DO_CHANGE_SPEED: ArduCopter flies its default.
    assert mission.cruise_speed_m_s == 10.0


def test_waypoints_without_autopilot_leave_it_generic():
    mission = parse_waypoints((FIXTURES / "px4_quad_land.waypoints").read_text(), "x.waypoints")
    assert (mission.autopilot, mission.vehicle_type) == (
        mavlink.MAV_AUTOPILOT_GENERIC,
        mavlink.MAV_TYPE_GENERIC,
    )
    assert not mission.home_in_sequence
    with pytest.raises(ValueError, match="unknown autopilot 'apm'"):
        parse_waypoints("QGC WPL 110\n", "x.waypoints", autopilot="apm")


BROKEN = [
    ("broken_wrong_version.plan", "version: is 2; only version 1 is supported"),
    ("broken_mission_version_1.plan", "mission.version: is 1; only version 2 is supported"),
    ("broken_missing_mission.plan", "mission: is missing"),
    ("broken_missing_geofence.plan", "geoFence: is missing"),
    ("broken_no_home.plan", "mission.plannedHomePosition: is missing"),
    ("broken_file_type.plan", 'fileType: is "Mission"; a plan file has "Plan"'),
    (
        "broken_six_params.plan",
        "mission.items[1].params: has 6 values; a SimpleItem has exactly 7 (param1-4, latitude, longitude, altitude)",
    ),
    (
        "broken_complex_item.plan",
        "mission.items[2].TransectStyleComplexItem.Items: this \"survey\" ComplexItem holds no generated items (QGroundControl stores them there when it saves a plan); open and save it in QGroundControl",
    ),
    ("broken_string_command.plan", "mission.items[0].command: must be a number, not a string"),
    ("broken_latitude.plan", "mission.items[1].params[4]: latitude 97.5 is outside [-90, 90]"),
    (
        "broken_local_frame.plan",
        "mission.items[1].frame: frame 1 (MAV_FRAME_LOCAL_NED) is not supported; expected a global frame "
        "(0, 3, 10 or their _INT twins) or 2 (MAV_FRAME_MISSION)",
    ),
    (
        "broken_truncated.plan",
        "line 41 column 9: not valid JSON: Expecting property name enclosed in double quotes",
    ),
    (
        "broken_nan_literal.plan",
        "not valid JSON: NaN is not JSON (QGroundControl writes null for NaN)",
    ),
    ("broken_eleven_fields.waypoints", "line 3: has 11 tab-separated fields; expected 12"),
    (
        "broken_space_separated.waypoints",
        "line 4: has 1 tab-separated field; expected 12 (they are separated by spaces; "
        "QGroundControl and MAVSDK split on tabs only)",
    ),
    ("broken_wrong_header.waypoints", "line 1: must be 'QGC WPL 110', not 'QGC WPL 120'"),
    (
        "broken_index_gap.waypoints",
        "line 4: index is 3; expected 2 (indexes count up from 0, home first)",
    ),
    ("broken_header_only.waypoints", "no home line (index 0) after the header"),
    (
        "broken_home_relative.waypoints",
        "line 2: home (index 0) must be in frame 0 (MAV_FRAME_GLOBAL, altitude AMSL), not 3 (MAV_FRAME_GLOBAL_RELATIVE_ALT)",
    ),
    (
        "broken_decimal_comma.waypoints",
        "line 4: field 11 (altitude) must be a number, not '40,5' (write a decimal point, not a comma)",
    ),
    (
        "broken_local_frame.waypoints",
        "line 4: frame 1 (MAV_FRAME_LOCAL_NED) is not supported; expected a global frame "
        "(0, 3, 10 or their _INT twins) or 2 (MAV_FRAME_MISSION)",
    ),
    ("broken_latitude.waypoints", "line 4: field 9 (latitude) -95.36213390 is outside [-90, 90]"),
    (
        "broken_autocontinue.waypoints",
        "line 4: field 12 (autocontinue) must be a whole number from 0 to 1, not '2'",
    ),
]


@pytest.mark.parametrize(("name", "message"), BROKEN, ids=[name for name, _ in BROKEN])
def test_broken_file_is_refused_naming_the_file_the_place_and_the_problem(name, message):
    path = FIXTURES / name
    with pytest.raises(MissionFileError) as excinfo:
        read_mission_file(path)
    assert str(excinfo.value) == f"{path}: {message}"
    assert excinfo.value.exit_status == 2


def test_empty_files_are_refused():
    with pytest.raises(MissionFileError, match="the file is empty"):
        parse_plan("  \n", "e.plan")
    with pytest.raises(
        MissionFileError, match="the file is empty; expected a first line 'QGC WPL 110'"
    ):
        parse_waypoints("", "e.waypoints")


def test_a_plan_carries_its_geofence_and_rally_points_through_a_round_trip():
    from mavplan.mission.airspace import Airspace, FenceCircle, FencePolygon, RallyPoint

    airspace = Airspace(
        polygons=(
            FencePolygon(
                ((24.13, 120.66), (24.13, 120.68), (24.11, 120.68), (24.11, 120.66)), True
            ),
        ),
        circles=(FenceCircle((24.12, 120.67), 100.0, False),),
        rally_points=(RallyPoint(24.125, 120.675, 30.0),),
    )
    mission = replace(golden_mission("px4"), airspace=airspace)
    text = format_plan(mission)
    document = json.loads(text)
    assert document["geoFence"]["circles"] == [
        {"circle": {"center": [24.12, 120.67], "radius": 100.0}, "inclusion": False, "version": 1}
    ]
    assert document["geoFence"]["polygons"][0]["inclusion"] is True
    assert document["rallyPoints"] == {"points": [[24.125, 120.675, 30.0]], "version": 2}
    back = parse_plan(text, "f.plan")
    assert back.airspace == airspace
    assert back == mission
    # A plan without fences reads back an empty airspace, and writes the empty sections.
    plain = parse_plan(format_plan(golden_mission("px4")), "p.plan")
    assert plain.airspace.is_empty


def test_a_broken_geofence_in_a_plan_names_the_key_path():
    document = json.loads(format_plan(golden_mission("px4")))
    document["geoFence"]["circles"] = [
        {"circle": {"center": [24.12, 120.67], "radius": -5}, "inclusion": True, "version": 1}
    ]
    with pytest.raises(MissionFileError, match=r"f\.plan.*geoFence\.circles\[0\]\.circle\.radius"):
        parse_plan(json.dumps(document), "f.plan")


def test_item_with_an_infinite_param_cannot_be_written():
    mission = golden_mission("px4")
    bad = Mission(
        items=(
            *mission.items,
            MissionItem(
                command=16, frame=3, params=(0.0, math.inf, 0.0, 0.0), lat_e7=1, lon_e7=1, alt_m=5.0
            ),
        ),
        home=mission.home,
        autopilot=mission.autopilot,
        vehicle_type=mission.vehicle_type,
    )
    for formatter in (format_plan, format_waypoints):
        with pytest.raises(ValueError, match=f"item {len(mission.items)}: param2 is inf"):
            formatter(bad)


# ----------------------------------------------------------------------------- files on disk


def test_write_mission_files_creates_the_directory_and_writes_both_formats(tmp_path):
    mission = golden_mission("ardupilot")
    outdir = tmp_path / "out" / "nested"
    paths = write_mission_files(mission, outdir, "case-1")
    assert paths == [outdir / "case-1.plan", outdir / "case-1.waypoints"]
    assert paths[0].read_text() == format_plan(mission)
    assert paths[1].read_bytes() == format_waypoints(mission).encode()
    for path in paths:
        back = read_mission_file(path, autopilot="ardupilot", vehicle_type="hexa")
        assert_same_items(back.items, mission.items)
        assert back.home == mission.home


def test_atomic_write_leaves_the_old_file_when_writing_fails_midway(tmp_path):
    path = tmp_path / "m.plan"
    path.write_text("old content\n")
    # 100 000 characters go out before the lone surrogate fails to encode.
    with pytest.raises(UnicodeEncodeError):
        write_text_atomic(path, "x" * 100_000 + "\udcff")
    assert path.read_text() == "old content\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.plan"]  # no temporary file left


def test_mission_files_keep_their_old_content_when_formatting_fails(tmp_path):
    good = golden_mission("px4")
    write_mission_files(good, tmp_path, "m")
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    bad = Mission(
        items=(
            MissionItem(command=16, frame=3, params=(0.0, 0.0, 0.0, math.inf), lat_e7=1, lon_e7=1),
        ),
        home=good.home,
        autopilot=good.autopilot,
        vehicle_type=good.vehicle_type,
    )
    with pytest.raises(ValueError, match="param4 is inf"):
        write_mission_files(bad, tmp_path, "m")
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before


def test_atomic_write_gives_the_mode_a_plain_open_would(tmp_path):
    plain = tmp_path / "plain.txt"
    plain.write_text("x")
    atomic = tmp_path / "atomic.txt"
    write_text_atomic(atomic, "x")
    assert atomic.stat().st_mode == plain.stat().st_mode
    os.chmod(atomic, 0o640)
    write_text_atomic(atomic, "y")  # replacing keeps the file's mode
    assert atomic.stat().st_mode & 0o777 == 0o640


def test_reading_an_unknown_or_missing_file_is_an_input_error(tmp_path):
    with pytest.raises(MissionFileError) as excinfo:
        read_mission_file(tmp_path / "m.kml")
    assert (
        str(excinfo.value)
        == f"{tmp_path / 'm.kml'}: unknown mission file type '.kml'; expected .plan or .waypoints"
    )
    with pytest.raises(MissionFileError) as excinfo:
        read_mission_file(tmp_path / "absent.plan")
    assert (
        str(excinfo.value)
        == f"{tmp_path / 'absent.plan'}: cannot be read: No such file or directory"
    )


def test_file_name_with_a_directory_is_refused(tmp_path):
    # An InputError (exit 2, field "name"), as every bad argument of the API: a program's
    # ``except MavplanError`` catches it (it was a bare ValueError).
    with pytest.raises(InputError, match="name: name must be a plain file name") as refused:
        write_mission_files(golden_mission("px4"), tmp_path, "../escape")
    assert refused.value.source == "name" and refused.value.exit_status == 2
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("formatter", [format_plan, format_waypoints])
def test_a_latitude_beyond_90_degrees_is_never_written(formatter):
    # A vehicle can send 2**31 - 1 (214.7 degrees); no file may carry it.
    good = golden_mission("px4")
    bad_item = MissionItem(command=16, frame=3, lat_e7=2**31 - 1, lon_e7=0, alt_m=10.0)
    with pytest.raises(ValueError, match="item 0: latitude/longitude 2147483647/0"):
        formatter(Mission(items=(bad_item,), home=good.home, autopilot=12, vehicle_type=2))
    bad_home = HomePosition(lat_e7=2**31 - 1, lon_e7=0, alt_amsl_m=10.0)
    with pytest.raises(ValueError, match="home latitude/longitude"):
        formatter(Mission(items=good.items, home=bad_home, autopilot=12, vehicle_type=2))
