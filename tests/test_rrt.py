"""Multi-RRT and basic-RRT: determinism, collision-free output, limits and statuses."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mavplan.geometry import Bounds, Box, Sphere, World
from mavplan.planning.rrt import basic_rrt, multi_rrt
from mavplan.planning.status import PlannerStatus

CUBE = Bounds((0.0, 0.0, 0.0), (4000.0, 4000.0, 4000.0))
CLEARANCE_M = 30.0
START = (0.0, 0.0, 0.0)
GOAL = (4000.0, 4000.0, 4000.0)
PAPER_SPHERES = [
    Sphere((2000.0, 2000.0, 2000.0), 800.0),
    Sphere((1000.0, 3000.0, 1500.0), 500.0),
    Sphere((3000.0, 1000.0, 2500.0), 600.0),
]


def paper_like_world() -> World:
    """A 4000 m cube with a few large spheres, one of them across the start-goal diagonal."""
    return World(CUBE, PAPER_SPHERES, clearance_m=CLEARANCE_M)


def shell_boxes(center, half_m: float, wall_m: float) -> list[Box]:
    """Six walls that close a hollow cube of half-size ``half_m`` around ``center``."""
    c = np.asarray(center, dtype=float)
    walls = []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            lo = c - half_m
            hi = c + half_m
            if sign < 0:
                hi[axis] = lo[axis] + wall_m
            else:
                lo[axis] = hi[axis] - wall_m
            walls.append(Box(tuple(lo), tuple(hi)))
    return walls


def _distance_to(obstacle, points: np.ndarray) -> np.ndarray:
    """Independent distance from points to a sphere or box surface (0 inside)."""
    if isinstance(obstacle, Sphere):
        d = np.linalg.norm(points - np.asarray(obstacle.center_m), axis=1) - obstacle.radius_m
        return np.maximum(d, 0.0)
    outside = np.maximum(
        np.maximum(np.asarray(obstacle.min_m) - points, points - np.asarray(obstacle.max_m)), 0.0
    )
    return np.linalg.norm(outside, axis=1)


def assert_legs_clear(path, obstacles, clearance_m: float, bounds=CUBE, spacing_m: float = 2.0):
    """Sample every leg densely and check bounds and clearance against the obstacles directly."""
    path = np.asarray(path)
    for a, b in zip(path[:-1], path[1:], strict=True):
        n = max(2, int(np.ceil(np.linalg.norm(b - a) / spacing_m)) + 1)
        samples = a + np.linspace(0.0, 1.0, n)[:, None] * (b - a)
        assert np.all(samples >= np.asarray(bounds.min_m) - 1e-9)
        assert np.all(samples <= np.asarray(bounds.max_m) + 1e-9)
        for obstacle in obstacles:
            assert _distance_to(obstacle, samples).min() >= clearance_m - 1e-6, (a, b, obstacle)


def test_same_seed_gives_identical_path_and_trees():
    world = paper_like_world()
    first = multi_rrt(world, START, GOAL, np.random.default_rng(7), step_m=400, max_iterations=5000)
    again = multi_rrt(world, START, GOAL, np.random.default_rng(7), step_m=400, max_iterations=5000)
    assert first.status is PlannerStatus.EXACT_SOLUTION
    assert np.array_equal(first.path, again.path)
    assert np.array_equal(first.nodes, again.nodes)
    assert np.array_equal(first.parents, again.parents)
    assert first.iterations == again.iterations and first.tree_sizes == again.tree_sizes


def test_different_seed_gives_a_different_path():
    world = paper_like_world()
    a = multi_rrt(world, START, GOAL, np.random.default_rng(7), step_m=400, max_iterations=5000)
    b = multi_rrt(world, START, GOAL, np.random.default_rng(8), step_m=400, max_iterations=5000)
    assert a.success and b.success
    assert a.path.shape != b.path.shape or not np.array_equal(a.path, b.path)


@pytest.mark.parametrize("planner", [multi_rrt, basic_rrt])
@pytest.mark.parametrize("seed", [1, 2, 3])
def test_found_path_runs_start_to_goal_with_every_leg_clear(planner, seed):
    world = paper_like_world()
    result = planner(
        world, START, GOAL, np.random.default_rng(seed), step_m=400, max_iterations=5000
    )
    assert result.status is PlannerStatus.EXACT_SOLUTION
    assert np.array_equal(result.path[0], START) and np.array_equal(result.path[-1], GOAL)
    assert world.segments_free(result.path[:-1], result.path[1:]).all()
    assert_legs_clear(result.path, PAPER_SPHERES, CLEARANCE_M)


@pytest.mark.parametrize("planner", [multi_rrt, basic_rrt])
def test_every_tree_edge_is_clear_and_inside_bounds(planner):
    world = paper_like_world()
    result = planner(world, START, GOAL, np.random.default_rng(4), step_m=400, max_iterations=5000)
    edges = result.edges
    assert len(edges) == len(result.nodes) - len(result.tree_sizes)  # one root per tree
    assert world.segments_free(edges[:, 0], edges[:, 1]).all()
    for a, b in edges:
        assert_legs_clear(np.stack([a, b]), PAPER_SPHERES, CLEARANCE_M)


def test_tree_roots_are_start_and_goal_and_sizes_add_up():
    result = multi_rrt(
        paper_like_world(), START, GOAL, np.random.default_rng(5), step_m=400, max_iterations=5000
    )
    assert sum(result.tree_sizes) == len(result.nodes) == len(result.parents)
    roots = np.flatnonzero(result.parents < 0)
    assert roots.tolist() == [0, result.tree_sizes[0]]
    assert np.array_equal(result.nodes[roots[0]], START)
    assert np.array_equal(result.nodes[roots[1]], GOAL)


def test_clear_line_is_flown_directly_without_sampling():
    world = World(CUBE, [Sphere((3000.0, 500.0, 500.0), 300.0)], clearance_m=CLEARANCE_M)
    result = multi_rrt(
        world, START, GOAL, np.random.default_rng(1), step_m=400, max_iterations=5000
    )
    assert result.status is PlannerStatus.EXACT_SOLUTION
    assert result.iterations == 0
    assert np.array_equal(result.path, np.array([START, GOAL]))


@pytest.mark.parametrize("planner", [multi_rrt, basic_rrt])
def test_start_inside_an_obstacle_is_reported_as_invalid_start(planner):
    world = World(CUBE, [Sphere((100.0, 100.0, 100.0), 200.0)], clearance_m=CLEARANCE_M)
    result = planner(
        world, (50.0, 50.0, 50.0), GOAL, np.random.default_rng(1), step_m=400, max_iterations=100
    )
    assert result.status is PlannerStatus.INVALID_START
    assert result.path is None and result.iterations == 0
    assert "start" in result.summary()


@pytest.mark.parametrize("planner", [multi_rrt, basic_rrt])
def test_goal_within_clearance_of_an_obstacle_is_reported_as_invalid_goal(planner):
    # 20 m from the sphere's surface: outside the sphere, inside the 30 m clearance.
    world = World(CUBE, [Sphere((3000.0, 3000.0, 3000.0), 200.0)], clearance_m=CLEARANCE_M)
    goal = (3000.0, 3000.0, 3220.0)
    result = planner(world, START, goal, np.random.default_rng(1), step_m=400, max_iterations=100)
    assert result.status is PlannerStatus.INVALID_GOAL
    assert result.path is None


def test_start_outside_the_bounds_is_reported_as_invalid_start():
    result = multi_rrt(
        paper_like_world(),
        (-10.0, 0.0, 0.0),
        GOAL,
        np.random.default_rng(1),
        step_m=400,
        max_iterations=100,
    )
    assert result.status is PlannerStatus.INVALID_START


@pytest.mark.parametrize("planner", [multi_rrt, basic_rrt])
def test_goal_enclosed_in_a_shell_stops_at_the_iteration_limit_and_says_what_it_tried(planner):
    world = World(CUBE, shell_boxes((2000, 2000, 2000), 300.0, 50.0), clearance_m=CLEARANCE_M)
    result = planner(
        world,
        START,
        (2000.0, 2000.0, 2000.0),
        np.random.default_rng(3),
        step_m=300,
        max_iterations=400,
    )
    assert result.status is PlannerStatus.ITERATION_LIMIT
    assert result.path is None
    assert result.iterations == 400
    assert sum(result.tree_sizes) > len(result.tree_sizes)  # it grew before giving up
    message = result.summary()
    assert "iteration limit" in message and "400 iterations" in message
    assert all(str(size) in message for size in result.tree_sizes)


class CountingClock:
    """A fake monotonic clock that advances one second per reading."""

    def __init__(self):
        self.readings = 0

    def __call__(self) -> float:
        self.readings += 1
        return float(self.readings)


@pytest.mark.parametrize("planner", [multi_rrt, basic_rrt])
def test_search_stops_with_timeout_once_the_deadline_passes(planner):
    world = World(CUBE, shell_boxes((2000, 2000, 2000), 300.0, 50.0), clearance_m=CLEARANCE_M)
    clock = CountingClock()
    result = planner(
        world,
        START,
        (2000.0, 2000.0, 2000.0),
        np.random.default_rng(3),
        step_m=300,
        max_iterations=100_000,
        deadline=4.0,
        clock=clock,
    )
    assert result.status is PlannerStatus.TIMEOUT
    assert result.path is None
    assert clock.readings == 4  # read until it reported 4.0 >= deadline, then stopped
    assert 0 < result.iterations < 200  # the clock is read sparingly but regularly
    assert "timeout" in result.summary()


def test_deadline_already_past_stops_before_the_first_iteration():
    result = multi_rrt(
        paper_like_world(),
        START,
        GOAL,
        np.random.default_rng(1),
        step_m=400,
        max_iterations=5000,
        deadline=0.0,
        clock=lambda: 10.0,
    )
    assert result.status is PlannerStatus.TIMEOUT
    assert result.iterations == 0


def test_zero_iterations_on_a_blocked_line_is_an_iteration_limit():
    result = multi_rrt(
        paper_like_world(), START, GOAL, np.random.default_rng(1), step_m=400, max_iterations=0
    )
    assert result.status is PlannerStatus.ITERATION_LIMIT
    assert result.tree_sizes == (1, 1)


def test_basic_rrt_ends_its_tree_at_the_goal():
    result = basic_rrt(
        paper_like_world(), START, GOAL, np.random.default_rng(2), step_m=400, max_iterations=5000
    )
    assert result.success
    assert len(result.tree_sizes) == 1
    assert np.array_equal(result.nodes[-1], GOAL)


@pytest.mark.parametrize(
    ("kwargs", "error", "words"),
    [
        ({"step_m": 0.0}, ValueError, "step_m"),
        ({"step_m": float("nan")}, ValueError, "step_m"),
        ({"max_iterations": -1}, ValueError, "max_iterations"),
        ({"max_iterations": 2.5}, ValueError, "max_iterations"),
        ({"start_m": (0.0, 0.0)}, ValueError, "start_m"),
        ({"goal_m": (0.0, float("inf"), 0.0)}, ValueError, "goal_m"),
        ({"rng": 7}, TypeError, "Generator"),
    ],
)
def test_caller_mistakes_raise_with_the_argument_named(kwargs, error, words):
    args = {
        "start_m": START,
        "goal_m": GOAL,
        "rng": np.random.default_rng(1),
        "step_m": 400.0,
        "max_iterations": 100,
    } | kwargs
    with pytest.raises(error, match=words):
        multi_rrt(paper_like_world(), **args)


sphere_fields = st.lists(
    st.tuples(
        st.tuples(*[st.floats(300.0, 3700.0)] * 3),
        st.floats(100.0, 700.0),
    ),
    min_size=0,
    max_size=6,
)
# One sphere always sits on the start-goal diagonal, so every example needs a real search.
diagonal_sphere = st.tuples(st.floats(1200.0, 2800.0), st.floats(300.0, 800.0)).map(
    lambda tr: ((tr[0],) * 3, tr[1])
)


@settings(
    max_examples=60, derandomize=True, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
@given(
    spheres=st.tuples(diagonal_sphere, sphere_fields).map(lambda t: [t[0], *t[1]]),
    seed=st.integers(0, 2**16),
)
def test_random_sphere_fields_give_clear_paths_or_an_honest_status(spheres, seed):
    obstacles = [Sphere(c, r) for c, r in spheres]
    world = World(CUBE, obstacles, clearance_m=CLEARANCE_M)
    start, goal = (100.0, 100.0, 100.0), (3900.0, 3900.0, 3900.0)
    result = multi_rrt(
        world, start, goal, np.random.default_rng(seed), step_m=400, max_iterations=1500
    )
    start_clear = all(_distance_to(o, np.array([start]))[0] >= CLEARANCE_M for o in obstacles)
    goal_clear = all(_distance_to(o, np.array([goal]))[0] >= CLEARANCE_M for o in obstacles)
    if not start_clear:
        assert result.status is PlannerStatus.INVALID_START
    elif not goal_clear:
        assert result.status is PlannerStatus.INVALID_GOAL
    elif result.success:
        assert np.array_equal(result.path[0], start) and np.array_equal(result.path[-1], goal)
        assert_legs_clear(result.path, obstacles, CLEARANCE_M)
    else:
        assert result.status is PlannerStatus.ITERATION_LIMIT and result.iterations == 1500
