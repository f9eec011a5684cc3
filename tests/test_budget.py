"""Every planning stage is bounded: planner.timeout on a fake clock, and no allocation in
proportion to an unchecked ratio (tiny steps or tolerances refused or capped, never GiBs)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mavplan.errors import PlanningError
from mavplan.geometry import Bounds, Box, Sphere, World
from mavplan.planning import (
    ALGORITHMS,
    PLANNERS,
    Deadline,
    PlanningTimeout,
    improved_astar,
    multi_rrt,
    sample_legs,
    smooth_path,
    tighten_path,
)
from mavplan.planning.bezier import chord_parameters
from mavplan.planning.budget import MAX_ASTAR_WAYPOINTS, MAX_CONNECT_NODES, MAX_STEPS_PER_SCENE
from mavplan.planning.shortcut import path_cost
from mavplan.planning.status import PlannerStatus

CUBE = Bounds((0.0, 0.0, 0.0), (1000.0, 1000.0, 1000.0))
WALL = Box((400.0, 0.0, 0.0), (600.0, 900.0, 1000.0))  # a gap at y > 900
START, GOAL = (100.0, 100.0, 500.0), (900.0, 100.0, 500.0)


class SteppingClock:
    """Fake monotonic clock: each reading is one second later than the one before."""

    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        self.now += 1.0
        return self.now


def test_a_tiny_rrt_step_is_refused_before_anything_is_allocated():
    world = World(CUBE, [WALL], 10.0)
    diagonal = np.sqrt(3) * 1000.0
    with pytest.raises(ValueError, match="too small") as info:
        multi_rrt(world, START, GOAL, np.random.default_rng(1), step_m=1e-6, max_iterations=10)
    assert f"{diagonal / MAX_STEPS_PER_SCENE:.6g}" in str(info.value)


def test_a_small_step_connect_stays_bounded_in_nodes_and_finds_the_gap():
    # diagonal / step is just under the limit: the CONNECT decides by bisection and adds at
    # most MAX_CONNECT_NODES nodes per call, so trees stay small and the search still works.
    world = World(CUBE, [WALL], 10.0)
    step = 1.01 * np.sqrt(3) * 1000.0 / MAX_STEPS_PER_SCENE
    result = multi_rrt(
        world, START, GOAL, np.random.default_rng(1), step_m=step, max_iterations=300
    )
    assert result.status in (PlannerStatus.EXACT_SOLUTION, PlannerStatus.ITERATION_LIMIT)
    assert max(result.tree_sizes) <= 1 + 300 * (1 + MAX_CONNECT_NODES)
    if result.success:
        assert world.segments_free(result.path[:-1], result.path[1:]).all()


def test_rrt_stops_at_the_deadline_on_a_fake_clock():
    world = World(CUBE, [Box((400.0, 0.0, 0.0), (600.0, 1000.0, 1000.0))], 10.0)  # no way
    clock = SteppingClock()
    result = multi_rrt(
        world,
        START,
        GOAL,
        np.random.default_rng(1),
        step_m=50,
        max_iterations=10**6,
        deadline=3.0,
        clock=clock,
    )
    assert result.status is PlannerStatus.TIMEOUT
    assert result.iterations < 200


def _zigzag(k: int) -> np.ndarray:
    x = np.linspace(0.0, 900.0, k)
    y = np.where(np.arange(k) % 2 == 0, 100.0, 110.0)
    return np.stack([x, y, np.full(k, 500.0)], axis=1)


def test_astar_raises_timeout_when_the_deadline_passes():
    world = World(CUBE, [], 0.0)
    with pytest.raises(PlanningTimeout, match="improved A"):
        improved_astar(world, _zigzag(200), 0.0, None, deadline=Deadline(2.0, SteppingClock()))


def test_astar_refuses_too_many_turning_waypoints_but_takes_long_straight_runs():
    world = World(CUBE, [], 0.0)
    with pytest.raises(PlanningError, match="turning waypoints"):
        improved_astar(world, _zigzag(MAX_ASTAR_WAYPOINTS + 2), 0.0, None)
    straight = np.stack(
        [
            np.linspace(100.0, 900.0, 3 * MAX_ASTAR_WAYPOINTS),
            np.full(3 * MAX_ASTAR_WAYPOINTS, 100.0),
            np.full(3 * MAX_ASTAR_WAYPOINTS, 500.0),
        ],
        axis=1,
    )
    result = improved_astar(world, straight, 90.0, None)
    assert result.indices.tolist() == [0, len(straight) - 1]


def test_bezier_and_legs_honour_the_deadline():
    world = World(CUBE, [Sphere((500.0, 500.0, 500.0), 100.0)], 10.0)
    path = np.array([[100.0, 100.0, 500.0], [500.0, 800.0, 500.0], [900.0, 100.0, 500.0]])
    with pytest.raises(PlanningTimeout, match="Bezier"):
        smooth_path(world, path, required_clearance_m=11.0, deadline=Deadline(0.5, lambda: 1.0))
    smooth = smooth_path(world, path, required_clearance_m=11.0)
    with pytest.raises(PlanningTimeout, match="leg sampling"):
        sample_legs(world, smooth, path_tolerance_m=1.0, deadline=Deadline(0.5, lambda: 1.0))


def test_a_tiny_tolerance_is_refused_with_the_smallest_accepted_not_gigabytes():
    world = World(CUBE, [], 10.0)
    path = np.array([[100.0, 100.0, 500.0], [500.0, 800.0, 500.0], [900.0, 100.0, 500.0]])
    smooth = smooth_path(world, path, required_clearance_m=11.0)
    with pytest.raises(ValueError, match="smallest accepted"):
        chord_parameters(smooth.pieces[0].nodes_m, 1e-12)
    with pytest.raises(ValueError, match="path tolerance|smallest accepted"):
        sample_legs(world, smooth, path_tolerance_m=1e-9)


def test_registry_is_the_one_table_of_algorithms():
    from mavplan import pipeline, scenario

    assert ALGORITHMS == tuple(PLANNERS) == ("multi-rrt", "rrt", "rrt-dijkstra")
    assert scenario.ALGORITHMS is ALGORITHMS and pipeline.ALGORITHMS is ALGORITHMS


@pytest.mark.parametrize("name", ALGORITHMS)
def test_every_planner_has_one_signature_and_result(name):
    world = World(CUBE, [WALL], 10.0)
    result = PLANNERS[name].run(
        world,
        np.array(START),
        np.array(GOAL),
        np.random.default_rng(3),
        step_m=100.0,
        max_iterations=5000,
        start_heading_deg=90.0,
        goal_heading_deg=None,
        deadline=Deadline(None),
    )
    assert result.success and result.algorithm == name
    assert np.array_equal(result.path[0], START) and np.array_equal(result.path[-1], GOAL)
    assert world.segments_free(result.path[:-1], result.path[1:]).all()
    assert result.summary.startswith(name)


def test_tightening_lowers_the_heading_cost_keeps_ends_and_free_legs():
    world = World(CUBE, [WALL], 10.0)
    rrt = multi_rrt(world, START, GOAL, np.random.default_rng(5), step_m=100, max_iterations=5000)
    astar = improved_astar(world, rrt.path, 90.0, None)
    tight = tighten_path(world, astar.path, 90.0)
    assert np.array_equal(tight[0], astar.path[0]) and np.array_equal(tight[-1], astar.path[-1])
    assert world.segments_free(tight[:-1], tight[1:]).all()
    assert path_cost(tight.tolist(), 90.0) <= path_cost(astar.path.tolist(), 90.0)

    # Every accepted move shortens the path too (a slide towards the chord, by convexity of
    # the two legs' length; a drop, by the triangle inequality).
    def length(p):
        return np.linalg.norm(np.diff(p, axis=0), axis=1).sum()

    assert length(tight) < length(astar.path)
    assert np.array_equal(tight, tighten_path(world, astar.path, 90.0))  # deterministic


@settings(max_examples=40, derandomize=True, deadline=None)
@given(
    spheres=st.lists(
        st.tuples(st.tuples(*[st.floats(150.0, 850.0)] * 3), st.floats(40.0, 200.0)),
        min_size=1,
        max_size=8,
    ),
    seed=st.integers(1, 50),
)
def test_tightened_paths_among_random_spheres_keep_every_leg_free(spheres, seed):
    # The slides along a leg test only the leg to the other neighbour (the moved point stays
    # on the first): every leg of the result must still pass the world's exact test.
    world = World(CUBE, [Sphere(c, r) for c, r in spheres], 10.0)
    rrt = multi_rrt(world, START, GOAL, np.random.default_rng(seed), step_m=60, max_iterations=3000)
    if not rrt.success:
        return
    astar = improved_astar(world, rrt.path, 90.0, None)
    tight = tighten_path(world, astar.path, 90.0)
    assert np.array_equal(tight[0], START) and np.array_equal(tight[-1], GOAL)
    assert world.segments_free(tight[:-1], tight[1:]).all()
    assert path_cost(tight.tolist(), 90.0) <= path_cost(astar.path.tolist(), 90.0)


def test_astar_cost_and_path_cost_agree():
    world = World(CUBE, [WALL], 10.0)
    rrt = multi_rrt(world, START, GOAL, np.random.default_rng(2), step_m=100, max_iterations=5000)
    astar = improved_astar(world, rrt.path, 90.0, None)
    assert path_cost(astar.path.tolist(), 90.0) == pytest.approx(astar.cost, rel=1e-9)


def test_tightening_returns_its_input_when_the_deadline_has_passed():
    world = World(CUBE, [WALL], 10.0)
    rrt = multi_rrt(world, START, GOAL, np.random.default_rng(5), step_m=100, max_iterations=5000)
    astar = improved_astar(world, rrt.path, 90.0, None)
    late = tighten_path(world, astar.path, 90.0, deadline=Deadline(0.0, lambda: 1.0))
    assert np.array_equal(late, astar.path)
