"""Files we write load in other tools' readers with the same items: MAVSDK and pymavlink.

MAVSDK 4 (the native binding) needs a System handle for ``MissionRaw`` but its importers do
no I/O with the vehicle: a ``raw://`` connection fed one HEARTBEAT from pymavlink is enough
(the autopilot in that HEARTBEAT decides whether the .plan importer inserts home at seq 0).

What the readers do with home, seen here and in their sources:

* MAVSDK ``import_qgroundcontrol_mission``: the items as written; for ArduPilot it inserts
  ``plannedHomePosition`` as seq 0 (frame ``MAV_FRAME_GLOBAL_INT``).
* MAVSDK ``import_mission_planner_mission``: keeps line 0 (home) as an item, and for
  ArduPilot inserts a copy of it in front as well.
* pymavlink ``mavwp``: every line, home as waypoint 0.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from mavplan.dialects import dialect_for
from mavplan.geodesy import LocalFrame
from mavplan.mission.builder import build_mission
from mavplan.mission.files import write_mission_files
from mavplan.mission.items import FILE_FRAME_OF, Mission, MissionItem
from mavplan.vehicles import frame_profile

mavsdk = pytest.importorskip("mavsdk")
from mavsdk.plugins.mission_raw.mission_raw import MissionRaw  # noqa: E402

PATH = np.array(
    [[0.0, 0.0, 12.0], [600.0, 900.0, 300.0], [2100.0, 2500.0, 700.0], [3900.0, 4100.0, 1500.0]]
)
AUTOPILOT = {"px4": mavlink.MAV_AUTOPILOT_PX4, "ardupilot": mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA}


def mission_for(autopilot: str, end: str, altitude_frame: str = "relative") -> Mission:
    return build_mission(
        PATH,
        frame=LocalFrame(47.3977419, 8.5455938, 488.0),
        profile=frame_profile("octo"),
        dialect=dialect_for(autopilot),
        cruise_speed_m_s=11.5,
        start_enu_m=(0.0, 0.0, 0.0),
        takeoff_altitude_m=12.0,
        goal_heading_deg=135.0,
        end=end,
        altitude_frame=altitude_frame,
        acceptance_radius_m=2.5,
        max_items=700,
    )


@pytest.fixture(scope="module")
def mavsdk_log():
    """MAVSDK's log lines, kept for failure messages instead of printed."""
    lines: list[str] = []
    mavsdk.log_subscribe(
        lambda level, message, file, line: lines.append(f"{level.name}: {message}") or True
    )
    yield lines
    mavsdk.log_unsubscribe()


@pytest.fixture(scope="module", params=["px4", "ardupilot"])
def importer(request, mavsdk_log):
    """(autopilot name, MissionRaw) for a vehicle of that autopilot, over a raw:// link."""
    instance = mavsdk.Mavsdk(
        mavsdk.Configuration.create_with_component_type(mavsdk.ComponentType.GROUND_STATION)
    )
    try:
        assert instance.add_any_connection("raw://") == mavsdk.ConnectionResult.SUCCESS
        link = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
        heartbeat = mavlink.MAVLink_heartbeat_message(
            mavlink.MAV_TYPE_OCTOROTOR, AUTOPILOT[request.param], 0, 0, mavlink.MAV_STATE_STANDBY, 3
        )
        instance.pass_received_raw_bytes(bytes(heartbeat.pack(link)))
        system = instance.first_autopilot(5.0)
        assert system is not None, f"MAVSDK saw no autopilot: {mavsdk_log}"
        yield request.param, MissionRaw(system)
    finally:
        instance.destroy()


def float32(value: float) -> float:
    return float(np.float32(value))


def assert_mavsdk_item_is(got, want: MissionItem, where: str) -> None:
    """MAVSDK items are MISSION_ITEM_INT: float32 params and altitude, int32 x/y."""
    assert got.command == want.command, where
    assert FILE_FRAME_OF[got.frame] == want.frame, where
    assert (got.x, got.y) == (want.lat_e7, want.lon_e7), where
    for k, (p, q) in enumerate(
        zip((got.param1, got.param2, got.param3, got.param4), want.params, strict=True)
    ):
        assert (math.isnan(p) and math.isnan(q)) or p == float32(q), (
            f"{where} param{k + 1}: {p} != {q}"
        )
    assert (math.isnan(got.z) and math.isnan(want.alt_m)) or got.z == float32(want.alt_m), where
    assert bool(got.autocontinue) == want.autocontinue, where
    assert got.mission_type == mavlink.MAV_MISSION_TYPE_MISSION, where


def assert_is_home(got, mission: Mission, where: str) -> None:
    assert (got.command, FILE_FRAME_OF[got.frame]) == (
        mavlink.MAV_CMD_NAV_WAYPOINT,
        mavlink.MAV_FRAME_GLOBAL,
    ), where
    assert (got.x, got.y, got.z) == (
        mission.home.lat_e7,
        mission.home.lon_e7,
        float32(mission.home.alt_amsl_m),
    ), where


@pytest.mark.parametrize("end", ["none", "land", "rtl", "loiter"])
def test_mavsdk_imports_our_plan_with_the_same_items(importer, mavsdk_log, tmp_path, end):
    autopilot, mission_raw = importer
    mission = mission_for(autopilot, end)
    plan_path, _ = write_mission_files(mission, tmp_path, "m")
    imported = mission_raw.import_qgroundcontrol_mission(str(plan_path)).mission_items
    if autopilot == "ardupilot":
        assert_is_home(imported[0], mission, "MAVSDK's inserted home")
        imported = imported[1:]
    assert len(imported) == len(mission.items), mavsdk_log
    for i, (got, want) in enumerate(zip(imported, mission.items, strict=True)):
        assert_mavsdk_item_is(got, want, f"item {i}")


@pytest.mark.parametrize("end", ["none", "land"])
def test_mavsdk_imports_our_plan_in_amsl_frame(importer, tmp_path, end):
    autopilot, mission_raw = importer
    mission = mission_for(autopilot, end, altitude_frame="amsl")
    plan_path, _ = write_mission_files(mission, tmp_path, "m")
    imported = mission_raw.import_qgroundcontrol_mission(str(plan_path)).mission_items
    imported = imported[1:] if autopilot == "ardupilot" else imported
    for i, (got, want) in enumerate(zip(imported, mission.items, strict=True)):
        assert_mavsdk_item_is(got, want, f"item {i}")


@pytest.mark.parametrize("end", ["none", "land", "rtl", "loiter"])
def test_mavsdk_imports_our_waypoints_with_the_same_items(importer, mavsdk_log, tmp_path, end):
    autopilot, mission_raw = importer
    mission = mission_for(autopilot, end)
    _, waypoints_path = write_mission_files(mission, tmp_path, "m")
    imported = mission_raw.import_mission_planner_mission(str(waypoints_path)).mission_items
    # MAVSDK keeps line 0 (home) as an item, and for ArduPilot puts a copy of it first too.
    leading_homes = 2 if autopilot == "ardupilot" else 1
    for k in range(leading_homes):
        assert_is_home(imported[k], mission, f"leading home {k}")
    imported = imported[leading_homes:]
    assert len(imported) == len(mission.items), mavsdk_log
    for i, (got, want) in enumerate(zip(imported, mission.items, strict=True)):
        assert_mavsdk_item_is(got, want, f"item {i}")


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
@pytest.mark.parametrize("end", ["none", "land", "rtl", "loiter"])
def test_mavwp_loads_our_waypoints_with_home_first_and_the_same_items(tmp_path, autopilot, end):
    from pymavlink import mavwp

    mission = mission_for(autopilot, end)
    _, waypoints_path = write_mission_files(mission, tmp_path, "m")
    loader = mavwp.MAVWPLoader()
    assert loader.load(str(waypoints_path)) == len(mission.items) + 1
    home = loader.wp(0)
    assert (home.seq, home.frame, home.command, home.current) == (
        0,
        mavlink.MAV_FRAME_GLOBAL,
        mavlink.MAV_CMD_NAV_WAYPOINT,
        1,
    )
    assert (round(home.x * 1e7), round(home.y * 1e7), home.z) == (
        mission.home.lat_e7,
        mission.home.lon_e7,
        mission.home.alt_amsl_m,
    )
    for i, want in enumerate(mission.items):
        got = loader.wp(i + 1)
        where = f"item {i}"
        assert (got.seq, got.command, got.frame, got.current) == (
            i + 1,
            want.command,
            want.frame,
            0,
        ), where
        for p, q in zip((got.param1, got.param2, got.param3, got.param4), want.params, strict=True):
            assert (math.isnan(p) and math.isnan(q)) or p == q, where
        if want.is_global:
            assert (round(got.x * 1e7), round(got.y * 1e7)) == (want.lat_e7, want.lon_e7), where
        else:
            assert (got.x, got.y) == (want.lat_e7, want.lon_e7), where
        assert got.z == want.alt_m, where
        assert bool(got.autocontinue) == want.autocontinue, where


# ---------------------------------------------------------------- real jobs: stops, rooftops


def real_job_mission(autopilot: str, scene: str) -> Mission:
    """A planned mission with stops (hold, yaw, gripper, a rooftop landing and takeoff)."""
    import dataclasses
    from pathlib import Path

    from mavplan.pipeline import plan_mission
    from mavplan.scenario import load_scenario, parse_scenario
    from tests.test_real_jobs import STOPS

    if scene == "zurich-delivery":
        missions = Path(__file__).resolve().parent.parent / "missions"
        scenario = load_scenario(missions / "zurich-delivery.yaml")
        vehicle = dataclasses.replace(scenario.vehicle, autopilot=autopilot)
        scenario = dataclasses.replace(scenario, vehicle=vehicle)
    else:
        scenario = parse_scenario(STOPS.replace("autopilot: px4", f"autopilot: {autopilot}"))
    planned = plan_mission(scenario)
    assert planned.check.ok, planned.check.problems
    return planned.mission


@pytest.mark.parametrize("scene", ["zurich-delivery", "stops"])
def test_mavsdk_imports_a_mission_with_stops_with_the_same_items(
    importer, mavsdk_log, tmp_path, scene
):
    autopilot, mission_raw = importer
    mission = real_job_mission(autopilot, scene)
    plan_path, waypoints_path = write_mission_files(mission, tmp_path, "m")
    imported = mission_raw.import_qgroundcontrol_mission(str(plan_path)).mission_items
    imported = imported[1:] if autopilot == "ardupilot" else imported
    assert len(imported) == len(mission.items), mavsdk_log
    for i, (got, want) in enumerate(zip(imported, mission.items, strict=True)):
        assert_mavsdk_item_is(got, want, f".plan item {i}")
    imported = mission_raw.import_mission_planner_mission(str(waypoints_path)).mission_items
    imported = imported[2 if autopilot == "ardupilot" else 1 :]
    assert len(imported) == len(mission.items), mavsdk_log
    for i, (got, want) in enumerate(zip(imported, mission.items, strict=True)):
        assert_mavsdk_item_is(got, want, f".waypoints item {i}")


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
@pytest.mark.parametrize("scene", ["zurich-delivery", "stops"])
def test_mavwp_loads_a_mission_with_stops_with_the_same_items(tmp_path, autopilot, scene):
    from pymavlink import mavwp

    mission = real_job_mission(autopilot, scene)
    _, waypoints_path = write_mission_files(mission, tmp_path, "m")
    loader = mavwp.MAVWPLoader()
    assert loader.load(str(waypoints_path)) == len(mission.items) + 1
    for i, want in enumerate(mission.items):
        got = loader.wp(i + 1)
        assert (got.command, got.frame) == (want.command, want.frame), f"item {i}"
        for p, q in zip((got.param1, got.param2, got.param3, got.param4), want.params, strict=True):
            assert (math.isnan(p) and math.isnan(q)) or p == q, f"item {i}"
        assert got.z == want.alt_m, f"item {i}"


def test_mavsdk_imports_each_mission_of_a_landing_stop_split_for_px4(
    importer, mavsdk_log, tmp_path
):
    from mavplan.pipeline import plan_mission
    from mavplan.scenario import parse_scenario
    from tests.test_real_jobs import STOPS

    autopilot, mission_raw = importer
    planned = plan_mission(
        parse_scenario(STOPS.replace("autopilot: px4", f"autopilot: {autopilot}"))
    )
    assert len(planned.parts) == 2
    for k, part in enumerate(planned.parts, 1):
        plan_path, waypoints_path = write_mission_files(part, tmp_path, f"part{k}")
        imported = mission_raw.import_qgroundcontrol_mission(str(plan_path)).mission_items
        imported = imported[1:] if autopilot == "ardupilot" else imported
        assert len(imported) == len(part.items), mavsdk_log
        for i, (got, want) in enumerate(zip(imported, part.items, strict=True)):
            assert_mavsdk_item_is(got, want, f"part {k} .plan item {i}")
        imported = mission_raw.import_mission_planner_mission(str(waypoints_path)).mission_items
        imported = imported[2 if autopilot == "ardupilot" else 1 :]
        assert len(imported) == len(part.items), mavsdk_log
        # Each takes off first: PX4's feasibility check takes it.
        assert part.items[0].command == mavlink.MAV_CMD_NAV_TAKEOFF
