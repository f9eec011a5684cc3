"""Improved A*: the heading cost bracket (eqs 2-9) and the waypoint subsequence it keeps."""

from __future__ import annotations

import heapq
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mavplan.errors import PlanningError
from mavplan.geometry import Bounds, Sphere, World
from mavplan.planning.astar import heading_cost_factor, improved_astar
from mavplan.planning.rrt import multi_rrt
from mavplan.planning.status import AstarResult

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


def test_two_waypoints_cost_their_leg_times_the_heading_factor():
    # 3-4-5 triangle: bearing 36.87 deg off a north start heading, level (eq 2).
    result = improved_astar(empty_world(), [(0, 0, 0), (300, 400, 0)], 0.0, 90.0)
    assert result.indices.tolist() == [0, 1] and result.expansions == 2
    assert result.cost == pytest.approx(500.0 * (1.0 + 0.6))
    climbing = improved_astar(empty_world(), [(0, 0, 0), (0, 0, 500)], 45.0, None)
    assert climbing.cost == pytest.approx(500.0 * 2.0)  # 90 deg climb, no bearing to turn to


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


# ----------------------------------------------------------------- the fast search matches the general one
#
# A frozen copy of improved_astar as it was before its leg-pair fast path (the general search
# over (node, incoming climb, heading) states, numpy work per expansion), with its helpers:
# the reference the current implementation must match exactly (indices, expansions, cost).

_REF_VERTICAL_RATIO = 1e-9
_REF_VERTICAL_MIN_M = 1e-3


def _ref_angle_term(angle_deg):
    """f(a) of eqs 2-9: sin(a) for a <= 90 deg, 1 + sin(a - 90 deg) for a > 90 deg.

    f rises continuously from 0 (a = 0) through 1 (a = 90) to 2 (a = 180).
    """
    a = np.radians(angle_deg)
    return np.where(angle_deg <= 90.0, np.sin(a), 1.0 + np.sin(a - np.pi / 2))


def _ref_wrapped_difference_deg(a_deg, b_deg):
    """|a - b| wrapped to [0, 180] degrees."""
    return np.abs((np.asarray(a_deg) - b_deg + 180.0) % 360.0 - 180.0)


def _ref_leg_tables(points: np.ndarray):
    """Length, climb angle and compass bearing of every leg i -> j.

    Returns:
        (dist_m, climb_deg, bearing_deg), each (k, k). climb is the elevation angle in
        [-90, 90] deg and NaN for a zero-length leg; bearing is clockwise from north in
        [0, 360) and NaN for a vertical or zero-length leg.
    """
    delta = points[None, :, :] - points[:, None, :]
    dist_m = np.linalg.norm(delta, axis=2)
    horizontal_m = np.hypot(delta[..., 0], delta[..., 1])
    with np.errstate(invalid="ignore"):
        climb_deg = np.degrees(np.arctan2(delta[..., 2], horizontal_m))
        bearing_deg = np.degrees(np.arctan2(delta[..., 0], delta[..., 1])) % 360.0
    climb_deg[dist_m == 0.0] = np.nan
    vertical = horizontal_m <= np.maximum(_REF_VERTICAL_RATIO * dist_m, _REF_VERTICAL_MIN_M)
    bearing_deg[vertical] = np.nan
    return dist_m, climb_deg, bearing_deg


def reference_improved_astar(world, waypoints_m, start_heading_deg, goal_heading_deg):
    """improved_astar before the fast path, verbatim (validation of the input left out)."""
    points = np.array(waypoints_m, dtype=float)
    k = len(points)
    if k == 1:
        return AstarResult(points.copy(), np.array([0]), 0.0, 0)
    goal = k - 1
    start_heading = None if start_heading_deg is None else float(start_heading_deg) % 360.0
    goal_heading = None if goal_heading_deg is None else float(goal_heading_deg) % 360.0

    dist_m, climb_deg, bearing_deg = _ref_leg_tables(points)
    first, second = np.triu_indices(k, 1)
    visible = np.zeros((k, k), dtype=bool)
    visible[first, second] = np.asarray(
        world.segments_free(points[first], points[second]), dtype=bool
    )

    # Per-node line to the goal for H (eqs 6-9).
    to_goal_m = dist_m[:, goal]
    to_goal_climb = climb_deg[:, goal]
    to_goal_bearing = bearing_deg[:, goal]

    # State: (node, incoming climb angle, heading); heading None = not known/not charged.
    start_state = (0, 0.0, start_heading)
    best_g = {start_state: 0.0}
    came_from: dict[tuple, tuple | None] = {start_state: None}
    closed: set[tuple] = set()
    counter = 0  # insertion order breaks ties deterministically
    open_heap = [(0.0, counter, start_state)]
    expansions = 0
    while open_heap:
        _, _, state = heapq.heappop(open_heap)
        if state in closed:
            continue
        closed.add(state)
        expansions += 1
        node, climb_in, heading = state
        g = best_g[state]
        if node == goal:
            chain = []
            s: tuple | None = state
            while s is not None:
                chain.append(s[0])
                s = came_from[s]
            indices = np.array(chain[::-1])
            return AstarResult(points[indices], indices, float(g), expansions)

        succ = np.flatnonzero(visible[node])
        if len(succ) == 0:
            continue
        leg_climb = climb_deg[node, succ]
        leg_bearing = bearing_deg[node, succ]
        # A zero-length leg keeps the climb angle; a vertical one keeps the heading.
        new_climb = np.where(np.isnan(leg_climb), climb_in, leg_climb)
        climb_change = np.abs(new_climb - climb_in)
        if heading is None:
            yaw_change = np.zeros(len(succ))
            new_heading = leg_bearing
        else:
            yaw_change = np.nan_to_num(_ref_wrapped_difference_deg(leg_bearing, heading), nan=0.0)
            new_heading = np.where(np.isnan(leg_bearing), heading, leg_bearing)
        # Eqs 2-5: G_j = Dis * (1 + f(climb change) + f(yaw change)) + G_i.
        g_new = g + dist_m[node, succ] * (
            1.0 + _ref_angle_term(climb_change) + _ref_angle_term(yaw_change)
        )

        # Eqs 6-9: H_j from the straight line j -> goal.
        h_climb = np.abs(
            np.where(np.isnan(to_goal_climb[succ]), new_climb, to_goal_climb[succ]) - new_climb
        )
        reference = np.full(len(succ), goal_heading if goal_heading is not None else np.nan)
        if goal_heading is None:
            reference = new_heading
        h_yaw = np.nan_to_num(
            _ref_wrapped_difference_deg(to_goal_bearing[succ], reference), nan=0.0
        )
        h = to_goal_m[succ] * (1.0 + _ref_angle_term(h_climb) + _ref_angle_term(h_yaw))
        h[succ == goal] = 0.0

        for idx, j in enumerate(succ.tolist()):
            hj = new_heading[idx]
            new_state = (j, float(new_climb[idx]), None if np.isnan(hj) else float(hj))
            if new_state in closed:
                continue
            gj = float(g_new[idx])
            if gj < best_g.get(new_state, math.inf):
                best_g[new_state] = gj
                came_from[new_state] = state
                counter += 1
                heapq.heappush(open_heap, (gj + float(h[idx]), counter, new_state))
    blocked = [i for i in range(k - 1) if not visible[i, i + 1]]
    raise PlanningError(
        f"improved A*: no chain of collision-free legs joins waypoint 0 to waypoint {goal}; "
        f"the input path's legs {blocked} are not free in this world"
    )


def assert_same_outcome(world, waypoints, start_heading, goal_heading):
    """improved_astar returns what the reference returns, or raises the same PlanningError."""
    try:
        expected = reference_improved_astar(world, waypoints, start_heading, goal_heading)
    except PlanningError as error:
        with pytest.raises(PlanningError) as raised:
            improved_astar(world, waypoints, start_heading, goal_heading)
        assert str(raised.value) == str(error)
        return
    result = improved_astar(world, waypoints, start_heading, goal_heading)
    assert result.indices.tolist() == expected.indices.tolist()
    assert np.array_equal(result.path, expected.path)
    assert result.expansions == expected.expansions
    assert result.cost == pytest.approx(expected.cost, rel=1e-9, abs=0.0)


def test_collinear_predecessors_share_one_search_state_as_in_the_general_search():
    # 0 -> 2 and 0 -> 1 -> 2 reach node 2 level and facing north at the same cost: one state,
    # so the second arrival is neither queued nor expanded again (the expansions match).
    waypoints = [(0, 0, 0), (0, 400, 0), (0, 800, 0), (300, 1200, 0), (0, 1600, 0)]
    world = World(BIG, [Sphere((0.0, 1200.0, 0.0), 100.0)], clearance_m=10.0)
    assert reference_improved_astar(world, waypoints, 0.0, None).indices.tolist() == [0, 3, 4]
    assert_same_outcome(world, waypoints, 0.0, None)
    assert_same_outcome(world, waypoints, 0.0, 180.0)


@pytest.mark.parametrize("goal_heading_deg", [None, 0.0, 90.0])
def test_mirror_image_detours_tie_the_same_way_as_the_general_search(goal_heading_deg):
    # Facing east, the detours north and south of the blocked direct leg cost exactly the same.
    world = World(BIG, [Sphere((500.0, 0.0, 0.0), 150.0)], clearance_m=10.0)
    waypoints = [(0, 0, 0), (500, 500, 0), (500, -500, 0), (1000, 0, 0)]
    assert_same_outcome(world, waypoints, 90.0, goal_heading_deg)
    assert_same_outcome(world, [waypoints[i] for i in (0, 2, 1, 3)], 90.0, goal_heading_deg)


# Waypoints either anywhere (every leg has a bearing: the leg-pair search) or on a coarse grid
# (repeated points, vertical legs for the general search, collinear legs, exact cost ties).
free_point = st.tuples(*[st.floats(0.0, 1000.0, allow_subnormal=False)] * 3)
grid_point = st.tuples(*[st.integers(0, 4).map(lambda i: 250.0 * i)] * 3)
heading = st.one_of(
    st.none(), st.sampled_from([0.0, 45.0, 90.0, 180.0, 270.0]), st.floats(0.0, 720.0)
)


@settings(max_examples=150, derandomize=True, deadline=None)
@given(
    waypoints=st.one_of(
        st.lists(free_point, min_size=2, max_size=14),
        st.lists(grid_point, min_size=2, max_size=14),
    ),
    spheres=st.lists(
        st.tuples(st.tuples(*[st.floats(0.0, 1000.0)] * 3), st.floats(30.0, 250.0)), max_size=4
    ),
    start_heading=heading,
    goal_heading=heading,
)
def test_improved_astar_matches_the_general_search_exactly(
    waypoints, spheres, start_heading, goal_heading
):
    # Spheres that swallow a waypoint would only make every example a planning error.
    clear = [
        Sphere(c, r)
        for c, r in spheres
        if np.linalg.norm(np.array(waypoints) - c, axis=1).min() > r + 20.0
    ]
    assert_same_outcome(World(BIG, clear, clearance_m=10.0), waypoints, start_heading, goal_heading)


def test_a_leg_too_short_to_square_costs_what_the_general_search_charges():
    # Hypothesis found it: 2.45e-284 m squared underflows to 0, so the tables see a 0 m leg;
    # the two-waypoint shortcut must not charge a (tiny) cost the general search does not.
    assert_same_outcome(
        World(BIG, [], clearance_m=10.0), [(0, 0, 0), (0, 0, 2.45e-284)], None, None
    )
