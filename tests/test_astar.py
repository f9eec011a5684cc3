"""Improved A*: the heading cost bracket (eqs 2-9) and the waypoint subsequence it keeps."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mavplan.errors import PlanningError
from mavplan.geometry import Bounds, Sphere, World
from mavplan.planning.astar import heading_cost_factor, improved_astar
from mavplan.planning.rrt import multi_rrt

SIN = lambda deg: math.sin(math.radians(deg))  # noqa: E731
BIG = Bounds((-5000.0, -5000.0, -5000.0), (5000.0, 5000.0, 5000.0))
CUBE = Bounds((0.0, 0.0, 0.0), (4000.0, 4000.0, 4000.0))


def empty_world() -> World:
    return World(BIG, [], clearance_m=10.0)


# ----------------------------------------------------------------- heading_cost_factor


@pytest.mark.parametrize(
    ("climb_deg", "yaw_deg", "expected"),
    [
        (30.0, 60.0, 1.0 + 0.5 + math.sqrt(3) / 2),  # case 1, eq 2
        (0.0, 0.0, 1.0),  # straight and level costs its length
        (120.0, 45.0, 2.0 + SIN(30.0) + SIN(45.0)),  # case 2, eq 3
        (45.0, 150.0, 2.0 + SIN(45.0) + SIN(60.0)),  # case 3, eq 4
        (100.0, 170.0, 3.0 + SIN(10.0) + SIN(80.0)),  # case 4, eq 5
        (180.0, 180.0, 5.0),  # a full reversal in both angles is the worst case
    ],
)
def test_heading_cost_factor_matches_the_paper_brackets_by_hand(climb_deg, yaw_deg, expected):
    assert heading_cost_factor(climb_deg, yaw_deg) == pytest.approx(expected, rel=1e-12)


def test_heading_cost_factor_is_continuous_at_ninety_degrees():
    below = heading_cost_factor(90.0 - 1e-9, 90.0 - 1e-9)
    above = heading_cost_factor(90.0 + 1e-9, 90.0 + 1e-9)
    assert below == pytest.approx(3.0) and above == pytest.approx(3.0)


@pytest.mark.parametrize(("climb_deg", "yaw_deg"), [(-1.0, 0.0), (0.0, 181.0), (float("nan"), 0.0)])
def test_heading_cost_factor_rejects_angles_outside_zero_to_180(climb_deg, yaw_deg):
    with pytest.raises(ValueError, match=r"\[0, 180\]"):
        heading_cost_factor(climb_deg, yaw_deg)


# ----------------------------------------------------------------- improved_astar


def test_detour_is_shortcut_when_the_direct_leg_is_free():
    waypoints = [(0, 0, 0), (500, 1000, 0), (700, 600, 0), (1000, 0, 0)]
    result = improved_astar(empty_world(), waypoints, 90.0, None)
    assert result.indices.tolist() == [0, 3]
    assert np.array_equal(result.path, np.array([(0, 0, 0), (1000, 0, 0)], dtype=float))
    assert result.cost == pytest.approx(1000.0)  # level, already facing east: factor 1


def test_blocked_shortcut_keeps_the_detour_with_the_hand_computed_cost():
    world = World(BIG, [Sphere((500.0, 0.0, 0.0), 200.0)], clearance_m=30.0)
    waypoints = [(0, 0, 0), (500, 600, 0), (1000, 0, 0)]
    result = improved_astar(world, waypoints, 90.0, None)
    assert result.indices.tolist() == [0, 1, 2]
    leg_m = math.hypot(500.0, 600.0)
    bearing_1 = math.degrees(math.atan2(500.0, 600.0))  # 39.8 deg
    bearing_2 = math.degrees(math.atan2(500.0, -600.0))  # 140.2 deg
    yaw_1 = 90.0 - bearing_1  # 50.2 deg: case 1
    yaw_2 = bearing_2 - bearing_1  # 100.4 deg: case 3, "2 + sin(yaw - 90)"
    expected = leg_m * (1.0 + SIN(yaw_1)) + leg_m * (2.0 + SIN(yaw_2 - 90.0))
    assert result.cost == pytest.approx(expected, rel=1e-12)


def test_heading_cost_keeps_a_turning_waypoint_that_pure_distance_would_drop():
    # Facing north, goal due south: flying straight there is a 180 deg yaw change
    # (1000 m * 3), turning east first costs 100 m * 2 + 1005 m * (2 + sin 5.7 deg).
    waypoints = [(0, 0, 0), (100, 0, 0), (0, -1000, 0)]
    result = improved_astar(empty_world(), waypoints, 0.0, None)
    assert result.indices.tolist() == [0, 1, 2]
    second_m = math.hypot(100.0, 1000.0)
    yaw_2 = (math.degrees(math.atan2(-100.0, -1000.0)) % 360.0) - 90.0
    assert result.cost == pytest.approx(100.0 * 2.0 + second_m * (2.0 + SIN(yaw_2 - 90.0)))
    assert result.cost < 1000.0 * 3.0


def test_without_a_start_heading_the_first_leg_costs_no_yaw_and_the_turn_is_dropped():
    waypoints = [(0, 0, 0), (100, 0, 0), (0, -1000, 0)]
    result = improved_astar(empty_world(), waypoints, None, None)
    assert result.indices.tolist() == [0, 2]
    assert result.cost == pytest.approx(1000.0)


def test_goal_heading_counts_in_the_estimate_and_can_change_the_kept_waypoints():
    # A goal heading opposite the approach from the turning waypoint inflates H there
    # (not admissible, as documented), so the search settles for the direct leg.
    waypoints = [(0, 0, 0), (100, 0, 0), (0, -1000, 0)]
    approach_deg = math.degrees(math.atan2(-100.0, -1000.0)) % 360.0
    result = improved_astar(empty_world(), waypoints, 0.0, (approach_deg + 180.0) % 360.0)
    assert result.indices.tolist() == [0, 2]
    assert result.cost == pytest.approx(3000.0)  # G never charges the goal heading itself


@pytest.mark.parametrize(("start_heading_deg", "expected_cost"), [(0.0, 500.0), (90.0, 400.0)])
def test_vertical_leg_keeps_the_previous_heading(start_heading_deg, expected_cost):
    # Up 100 m (climb change 90: factor 2), then east 100 m (climb change 90 and a yaw
    # change from the start heading, which the vertical leg did not alter).
    world = World(BIG, [Sphere((60.0, 0.0, 40.0), 20.0)], clearance_m=5.0)
    waypoints = [(0, 0, 0), (0, 0, 100), (100, 0, 100)]
    result = improved_astar(world, waypoints, start_heading_deg, None)
    assert result.indices.tolist() == [0, 1, 2]
    assert result.cost == pytest.approx(expected_cost)


def test_paper_table_1_drops_the_second_multi_rrt_waypoint():
    # Table 1's multi-RRT waypoints, with spheres that block 0->3 and 1->3 but not 0->2.
    waypoints = np.array(
        [(0, 0, 0), (1954.4, 2314.1, 949.1), (1835.4, 3852.4, 2187.2), (4000, 4000, 4000)]
    )
    spheres = [
        Sphere((2000.0, 2000.0, 2000.0), 400.0),
        Sphere(tuple((waypoints[1] + waypoints[3]) / 2), 400.0),
    ]
    world = World(CUBE, spheres, clearance_m=30.0)
    result = improved_astar(world, waypoints, 0.0, None)
    assert result.indices.tolist() == [0, 2, 3]
    assert np.array_equal(result.path, waypoints[[0, 2, 3]])


def test_turning_towards_the_first_waypoint_is_cheaper_when_already_facing_it():
    # Same scene as Table 1: facing north-east (45 deg), the legs via waypoint 1 cost less.
    waypoints = np.array(
        [(0, 0, 0), (1954.4, 2314.1, 949.1), (1835.4, 3852.4, 2187.2), (4000, 4000, 4000)]
    )
    spheres = [
        Sphere((2000.0, 2000.0, 2000.0), 400.0),
        Sphere(tuple((waypoints[1] + waypoints[3]) / 2), 400.0),
    ]
    result = improved_astar(World(CUBE, spheres, clearance_m=30.0), waypoints, 45.0, None)
    assert result.indices.tolist() == [0, 1, 2, 3]


class SpyWorld:
    """The real World, counting the collision queries the A* makes."""

    def __init__(self, world):
        self.world = world
        self.batched_pairs: list[int] = []
        self.single_calls = 0

    def segments_free(self, starts, ends):
        self.batched_pairs.append(len(starts))
        return self.world.segments_free(starts, ends)

    def segment_free(self, a, b):
        self.single_calls += 1
        return self.world.segment_free(a, b)


def test_visibility_of_all_pairs_is_one_batched_query():
    spy = SpyWorld(empty_world())
    waypoints = (
        np.cumsum(np.full((9, 3), 50.0), axis=0)
        * np.array([1.0, -1.0, 0.5]) ** np.arange(9)[:, None]
    )
    improved_astar(spy, waypoints, 0.0, None)
    assert spy.batched_pairs == [9 * 8 // 2]
    assert spy.single_calls == 0


def test_input_path_with_a_blocked_leg_is_a_planning_error_naming_the_leg():
    world = World(BIG, [Sphere((500.0, 0.0, 0.0), 100.0)], clearance_m=10.0)
    with pytest.raises(PlanningError, match=r"legs \[0\]"):
        improved_astar(world, [(0, 0, 0), (1000, 0, 0)], 0.0, None)


def test_single_waypoint_is_returned_unchanged():
    result = improved_astar(empty_world(), [(1, 2, 3)], 0.0, None)
    assert result.indices.tolist() == [0] and result.cost == 0.0


def test_repeated_waypoints_are_skipped_without_cost():
    waypoints = [(0, 0, 0), (0, 0, 0), (0, 500, 0), (0, 500, 0), (0, 1000, 0)]
    result = improved_astar(empty_world(), waypoints, 0.0, None)
    assert result.indices[0] == 0 and result.indices[-1] == 4
    assert result.cost == pytest.approx(1000.0)


@pytest.mark.parametrize(
    ("waypoints", "headings", "words"),
    [
        ([(0, 0)], (0.0, None), r"\(k, 3\)"),
        (np.empty((0, 3)), (0.0, None), r"\(k, 3\)"),
        ([(0, 0, 0), (1, float("nan"), 0)], (0.0, None), "NaN"),
        ([(0, 0, 0), (1, 1, 0)], (float("inf"), None), "start_heading_deg"),
    ],
)
def test_malformed_input_raises_with_the_problem_named(waypoints, headings, words):
    with pytest.raises(ValueError, match=words):
        improved_astar(empty_world(), waypoints, *headings)


def reference_cost(points: np.ndarray, start_heading_deg: float | None) -> float:
    """Eqs 2-5 summed along a polyline, one leg at a time in plain math (independent check)."""
    total, climb_in, heading = 0.0, 0.0, start_heading_deg
    for a, b in zip(points[:-1], points[1:], strict=True):
        dx, dy, dz = (b - a).tolist()
        length = math.sqrt(dx * dx + dy * dy + dz * dz)
        horizontal = math.hypot(dx, dy)
        climb = math.degrees(math.atan2(dz, horizontal))
        bearing = math.degrees(math.atan2(dx, dy)) % 360.0 if horizontal > 1e-3 else None
        yaw = 0.0
        if heading is not None and bearing is not None:
            yaw = abs((bearing - heading + 180.0) % 360.0 - 180.0)
        total += length * heading_cost_factor(abs(climb - climb_in), yaw)
        climb_in = climb
        heading = bearing if bearing is not None else heading
    return total


sphere_fields = st.lists(
    st.tuples(st.tuples(*[st.floats(600.0, 3400.0)] * 3), st.floats(100.0, 600.0)),
    min_size=0,
    max_size=5,
)
# One sphere always sits on the start-goal diagonal, so every example needs a real search.
diagonal_sphere = st.tuples(st.floats(1200.0, 2800.0), st.floats(300.0, 800.0)).map(
    lambda tr: ((tr[0],) * 3, tr[1])
)


@settings(
    max_examples=40, derandomize=True, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
@given(
    spheres=st.tuples(diagonal_sphere, sphere_fields).map(lambda t: [t[0], *t[1]]),
    seed=st.integers(0, 2**16),
    start_heading=st.one_of(st.none(), st.floats(0.0, 359.0)),
    goal_heading=st.one_of(st.none(), st.floats(0.0, 359.0)),
)
def test_refined_rrt_path_is_a_clear_shorter_subsequence_with_its_cost_recomputable(
    spheres, seed, start_heading, goal_heading
):
    world = World(CUBE, [Sphere(c, r) for c, r in spheres], clearance_m=30.0)
    rrt = multi_rrt(
        world,
        (100, 100, 100),
        (3900, 3900, 3900),
        np.random.default_rng(seed),
        step_m=400,
        max_iterations=1500,
    )
    if not rrt.success:
        return
    result = improved_astar(world, rrt.path, start_heading, goal_heading)
    assert result.indices[0] == 0 and result.indices[-1] == len(rrt.path) - 1
    assert np.all(np.diff(result.indices) > 0)
    assert np.array_equal(result.path, rrt.path[result.indices])
    assert world.segments_free(result.path[:-1], result.path[1:]).all()
    # Dropping waypoints of a polyline never makes it longer (triangle inequality).
    assert result.path_length_m <= rrt.path_length_m + 1e-6
    assert result.cost == pytest.approx(reference_cost(result.path, start_heading), rel=1e-9)
