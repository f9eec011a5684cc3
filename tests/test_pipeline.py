"""The Python steps of the main job: plan, build, check, and the refusals in between."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from mavplan.errors import PlanningError, ScenarioError
from mavplan.geodesy import LocalFrame
from mavplan.mission.items import HomePosition, deg_to_e7
from mavplan.mission.plan_file import format_plan
from mavplan.pipeline import (
    PLANNING_MARGIN_M,
    check_mission,
    mission_for_plan,
    plan_mission,
    plan_path,
)
from mavplan.scenario import parse_scenario

MISSIONS = Path(__file__).resolve().parent.parent / "missions"

WALL = """
name: wall
vehicle: {frame: quad, autopilot: px4}
origin: {lat: 24.12, lon: 120.67, alt: 80}
start: {position: [0, 0, 0], heading: 90}
goal: {position: [300, 0, 20], heading: 90}
bounds: {min: [-50, -150, 0], max: [350, 150, 100]}
clearance: 5
obstacles:
  - {type: box, min: [140, -60, 0], max: [160, 60, 100]}
planner: {seed: 4, step: 20}
mission: {takeoff_altitude: 15, end: land, path_tolerance: 2, max_items: 700}
"""


def scenario(text: str = WALL, **mission):
    sc = parse_scenario(text, "wall.yaml")
    if mission:
        sc = dataclasses.replace(sc, mission=dataclasses.replace(sc.mission, **mission))
    return sc


def test_planned_mission_goes_round_the_wall_with_the_clearance():
    planned = plan_mission(scenario())
    assert planned.check.ok
    assert planned.check.min_clearance_m >= 5.0
    flown = planned.check.flown_m
    # start -> top of the takeoff column ... goal -> the approach point 5 m (the clearance)
    # above the ground below it -> the ground (end: land)
    assert np.allclose(flown[0], [0, 0, 0]) and np.allclose(flown[1], [0, 0, 15], atol=0.01)
    assert np.allclose(flown[-3], [300, 0, 20], atol=0.01)
    assert np.allclose(flown[-2], [300, 0, 5], atol=0.01)
    assert np.allclose(flown[-1], [300, 0, 0], atol=0.01)
    assert np.abs(flown[:, 1]).max() > 60  # it had to go round an end of the wall


def test_check_mission_reports_a_leg_through_the_wall():
    sc = scenario()
    plan = plan_path(sc)
    straight = dataclasses.replace(plan, legs_m=np.array([[0, 0, 15], [300, 0, 20]]))
    check = check_mission(sc, mission_for_plan(sc, straight))
    assert not check.ok
    assert any("leg" in p and "obstacle" in p for p in check.problems)
    assert check.min_clearance_m == 0.0


def test_too_many_items_is_an_error_not_a_truncation():
    with pytest.raises(PlanningError, match="max_items 4"):
        plan_mission(scenario(max_items=4))


def test_a_blocked_landing_column_is_refused_as_invalid_input():
    # 3 m beside the column (clearance 5); a box under the goal would be a roof landed on.
    text = WALL.replace(
        "  - {type: box, min: [140, -60, 0], max: [160, 60, 100]}",
        "  - {type: box, min: [140, -60, 0], max: [160, 60, 100]}\n"
        "  - {type: box, min: [303, -10, 0], max: [310, 10, 8]}",
    )
    with pytest.raises(ScenarioError) as error:
        plan_path(scenario(text))
    assert error.value.exit_status == 2
    assert "landing column" in str(error.value) and "wall.yaml" in str(error.value)


def test_same_seed_same_legs_and_another_seed_other_legs():
    sc = scenario()
    a, b, c = plan_path(sc, seed=3), plan_path(sc, seed=3), plan_path(sc, seed=11)
    assert np.array_equal(a.legs_m, b.legs_m)
    assert not np.array_equal(a.rrt_path_m, c.rrt_path_m)


def test_planner_keeps_its_margin_beyond_the_clearance():
    sc = scenario()
    plan = plan_path(sc)
    world = sc.world()
    clearances = world.segments_clearance(plan.legs_m[:-1], plan.legs_m[1:])
    assert clearances.min() >= sc.clearance_m + PLANNING_MARGIN_M - 1e-9


@pytest.mark.parametrize("algorithm", ["multi-rrt", "rrt", "rrt-dijkstra"])
def test_every_algorithm_gives_a_checked_mission(algorithm):
    planned = plan_mission(scenario(), algorithm=algorithm)
    assert planned.check.ok and planned.plan.algorithm == algorithm


# ----------------------------------------------------------------------- home and landing

OFF_ORIGIN = WALL.replace(
    "start: {position: [0, 0, 0], heading: 90}", "start: {position: [20, -40, 3]}"
)


def positioned(mission):
    return [item for item in mission.items if item.is_global]


def distinct(items):
    """``items`` without a waypoint that repeats the one before it (PX4 writes its landing
    approach point twice: the hold, then a 0.3 m acceptance radius; Dialect docs)."""
    out = []
    for item in items:
        prev = out[-1] if out else None
        if (
            prev is not None
            and item.command == prev.command == mavlink.MAV_CMD_NAV_WAYPOINT
            and (item.lat_e7, item.lon_e7, item.alt_m) == (prev.lat_e7, prev.lon_e7, prev.alt_m)
        ):
            continue
        out.append(item)
    return out


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_the_home_is_the_start_when_the_start_is_not_the_origin(autopilot):
    sc = parse_scenario(
        OFF_ORIGIN.replace("autopilot: px4", f"autopilot: {autopilot}"), "wall.yaml"
    )
    planned = plan_mission(sc)
    assert planned.check.ok, planned.check.problems
    frame = LocalFrame(24.12, 120.67, 80.0)
    lat, lon, _ = frame.to_geodetic([20.0, -40.0, 3.0])
    home = planned.mission.home
    assert (home.lat_e7, home.lon_e7, home.alt_amsl_m) == (
        deg_to_e7(lat[0]),
        deg_to_e7(lon[0]),
        83.0,
    )
    # What the vehicle receives: ArduPilot's seq 0 and the .plan's plannedHomePosition.
    document = json.loads(format_plan(planned.mission))
    assert document["mission"]["plannedHomePosition"] == [home.lat_deg, home.lon_deg, 83.0]
    assert document["mission"]["plannedHomePosition"][:2] != [24.12, 120.67]
    if autopilot == "ardupilot":
        seq0 = planned.mission.link_items()[0]
        assert (seq0.lat_e7, seq0.lon_e7, seq0.alt_m) == (home.lat_e7, home.lon_e7, 83.0)
    # Relative altitudes are z - start z: the takeoff to z 15 is 12 m above the home.
    items = distinct(positioned(planned.mission))
    assert items[0].command == mavlink.MAV_CMD_NAV_TAKEOFF and items[0].alt_m == 12.0
    waypoints = [i for i in items if i.command == mavlink.MAV_CMD_NAV_WAYPOINT]
    assert [i.alt_m for i in waypoints] == [
        round(z - 3.0, 3) for z in [*planned.plan.legs_m[:, 2], 5.0]
    ]


def test_a_mission_whose_home_is_not_the_start_fails_the_check():
    sc = parse_scenario(OFF_ORIGIN, "wall.yaml")
    planned = plan_mission(sc)
    at_origin = dataclasses.replace(planned.mission, home=HomePosition(241200000, 1206700000, 80.0))
    problems = check_mission(sc, at_origin).problems
    assert any("home" in p and "is not the start" in p for p in problems)


def test_the_embedded_sim_stands_at_the_start(tmp_path):
    from mavplan.cli import _start_embedded_sim

    sc = parse_scenario(OFF_ORIGIN, "wall.yaml")
    mission = plan_mission(sc).mission
    sim, _ = _start_embedded_sim(mission)
    try:
        assert sim.home == mission.home
    finally:
        sim.stop()


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
@pytest.mark.parametrize(("approach", "expected_m"), [(None, 5.0), (12.0, 12.0)])
def test_landing_ends_in_a_vertical_column_from_the_approach_point(autopilot, approach, expected_m):
    text = OFF_ORIGIN.replace("autopilot: px4", f"autopilot: {autopilot}")
    if approach is not None:
        text = text.replace("end: land,", f"end: land, landing_approach: {approach},")
    planned = plan_mission(parse_scenario(text, "wall.yaml"))
    assert planned.check.ok, planned.check.problems
    written = positioned(planned.mission)
    if autopilot == "px4":
        # PX4 holds over the approach point, then needs it again within 0.3 m to land
        first, again = written[-3], written[-2]
        assert (first.params[0], again.params[0], again.params[1]) == (3.0, 0.0, 0.3)
        assert (first.lat_e7, first.lon_e7, first.alt_m) == (again.lat_e7, again.lon_e7, again.alt_m)
    items = distinct(written)
    land, approach_wp, goal_wp = items[-1], items[-2], items[-3]
    assert land.command == mavlink.MAV_CMD_NAV_LAND
    assert approach_wp.command == goal_wp.command == mavlink.MAV_CMD_NAV_WAYPOINT
    # The approach point is straight above the landing point (same 1e-7 degrees) ...
    assert abs(approach_wp.lat_deg - land.lat_deg) <= 1e-7
    assert abs(approach_wp.lon_deg - land.lon_deg) <= 1e-7
    # ... landing_approach above the surface (z 0, i.e. 3 m below the start), under the goal.
    assert approach_wp.alt_m == expected_m - 3.0
    assert goal_wp.alt_m == 20.0 - 3.0 and land.alt_m == -3.0
    assert (goal_wp.lat_e7, goal_wp.lon_e7) == (land.lat_e7, land.lon_e7)
    flown = planned.check.flown_m
    assert np.allclose(flown[-2:], [[300, 0, expected_m], [300, 0, 0]], atol=0.01)


def test_a_goal_below_the_approach_point_is_landed_on_from_above():
    """The PX4 finding: a last leg gliding onto a goal 0.1 m above the ground touched down short
    and sat armed. The path now ends at the approach point above it and descends the column."""
    text = WALL.replace(
        "goal: {position: [300, 0, 20], heading: 90}", "goal: {position: [300, 0, 0.1]}"
    )
    planned = plan_mission(parse_scenario(text, "wall.yaml"))
    assert planned.check.ok, planned.check.problems
    assert np.allclose(planned.plan.legs_m[-1], [300, 0, 5.0])
    items = positioned(planned.mission)
    assert [i.alt_m for i in items[-2:]] == [5.0, 0.0]
    assert items[-1].command == mavlink.MAV_CMD_NAV_LAND
    legs = planned.check.flown_m
    # No leg ends below the approach height but the final vertical column.
    assert legs[1:-1, 2].min() >= 5.0 - 1e-3


@pytest.mark.parametrize(
    ("replace", "message"),
    [
        (
            "end: land,",
            "mission.landing_approach: 150 m above the landing surface (z 0) puts the approach point at z 150, above bounds.max z 100",
        ),
        (
            "end: land, landing_approach: 30,",
            "mission.landing_approach: 30 m puts the approach point at z 30, above the goal (z 20)",
        ),
    ],
)
def test_a_landing_approach_outside_the_column_is_refused_naming_the_key(replace, message):
    text = WALL.replace("end: land,", replace)
    if "landing_approach" not in replace:
        text = text.replace("end: land,", "end: land, landing_approach: 150,")
    with pytest.raises(ScenarioError) as error:
        plan_path(parse_scenario(text, "wall.yaml"))
    assert error.value.exit_status == 2
    assert message in str(error.value) and "wall.yaml" in str(error.value)


def test_an_approach_above_a_goal_near_the_ground_is_the_point_of_the_approach():
    """Clearance 0.5 and a goal 0.1 m up: landing_approach 5 is not refused; it is flown to.
    (Clearance 0 is refused: the acceptance radius, at least 0.1 m, may not exceed it.)"""
    text = WALL.replace("clearance: 5", "clearance: 0.5").replace(
        "goal: {position: [300, 0, 20], heading: 90}", "goal: {position: [300, 0, 0.1]}"
    )
    text = text.replace("end: land,", "end: land, landing_approach: 5,")
    planned = plan_mission(parse_scenario(text, "wall.yaml"))
    assert planned.check.ok, planned.check.problems
    assert np.allclose(planned.check.flown_m[-2:], [[300, 0, 5], [300, 0, 0]], atol=0.01)


def test_a_120_m_ceiling_holds_at_every_written_item_4_km_out():
    """z is the height above the origin: 4 km away the tangent-plane frame wrote a goal at
    z 119.9 as 121.15 m relative, above the ceiling. Every item now stays under it."""
    text = """
name: long
vehicle: {frame: quad, autopilot: px4}
origin: {lat: 47.3769, lon: 8.5417, alt: 408}
start: {position: [0, 0, 0]}
goal: {position: [2900, 2900, 119.9]}
bounds: {min: [-100, -100, 0], max: [3000, 3000, 120]}
clearance: 10
obstacles:
  - {type: cylinder, center: [1500, 1500], radius: 200, z: [0, 119]}
planner: {seed: 2}
mission: {takeoff_altitude: 100, end: loiter, path_tolerance: 2}
"""
    planned = plan_mission(parse_scenario(text, "long.yaml"))
    assert planned.check.ok, planned.check.problems
    alts = [item.alt_m for item in positioned(planned.mission)]
    assert max(alts) <= 120.0
    assert alts[-1] == 119.9
    assert np.hypot(*planned.plan.legs_m[-1][:2]) > 4000.0


def test_planning_imports_stay_light():
    """`import mavplan.planning` pulls no pyproj/pymavlink/scipy; the plan path no scipy."""
    import subprocess
    import sys

    code = (
        "import sys, mavplan.planning; a = sorted(m for m in ('pyproj', 'pymavlink', 'scipy')"
        " if m in sys.modules); import mavplan.pipeline; "
        "print(a, 'scipy' in sys.modules)"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=60
    ).stdout.strip()
    assert out == "[] False"


@pytest.mark.parametrize(
    ("old", "new", "key"),
    [
        ("step: 20", "step: 0.0001", "planner.step"),
        ("path_tolerance: 2", "path_tolerance: 0.000000001", "mission.path_tolerance"),
    ],
)
def test_absurd_ratios_are_refused_as_input_naming_the_key(old, new, key):
    # Whatever the scenario validation lets through, the planner refuses (exit 2) before it
    # allocates in proportion to volume / step or curve length / tolerance.
    text = WALL.replace(old, new)
    try:
        sc = parse_scenario(text, "wall.yaml")
    except ScenarioError as error:  # refused up front: also fine
        assert key in str(error)
        return
    with pytest.raises(ScenarioError, match=key.replace(".", r"\.")):
        plan_path(sc)


def test_one_local_frame_serves_every_scenario_at_an_origin():
    from mavplan.pipeline import local_frame

    scenario = parse_scenario(WALL, "wall.yaml")
    frame = local_frame(scenario)
    assert local_frame(parse_scenario(WALL, "again.yaml")) is frame
    elsewhere = parse_scenario(WALL.replace("lat: 24.12", "lat: 24.13"), "moved.yaml")
    assert local_frame(elsewhere).lat_deg == 24.13
    point = frame.to_enu(24.1205, 120.6705, 81.0)
    assert np.allclose(
        point, LocalFrame(24.12, 120.67, 80.0).to_enu(24.1205, 120.6705, 81.0), rtol=0, atol=0
    )
