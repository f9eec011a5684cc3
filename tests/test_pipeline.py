"""The Python steps of the main job: plan, build, check, and the refusals in between."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from mavplan.errors import PlanningError, ScenarioError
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
    # start -> top of the takeoff column ... goal -> the ground below it (end: land)
    assert np.allclose(flown[0], [0, 0, 0]) and np.allclose(flown[1], [0, 0, 15], atol=0.01)
    assert np.allclose(flown[-2], [300, 0, 20], atol=0.01) and flown[-1][2] == pytest.approx(0.0)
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
    text = WALL.replace(
        "  - {type: box, min: [140, -60, 0], max: [160, 60, 100]}",
        "  - {type: box, min: [140, -60, 0], max: [160, 60, 100]}\n"
        "  - {type: box, min: [290, -10, 0], max: [310, 10, 8]}",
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
