"""The RRT + Dijkstra baseline of the paper's Table 4."""

from __future__ import annotations

import numpy as np
import pytest

from mavplan.geometry import Bounds, Box, Sphere, World
from mavplan.planning.baselines import rrt_dijkstra
from mavplan.planning.status import PlannerStatus

CUBE = Bounds((0.0, 0.0, 0.0), (4000.0, 4000.0, 4000.0))
SPHERES = [
    Sphere((2000.0, 2000.0, 2000.0), 800.0),
    Sphere((1000.0, 3000.0, 1500.0), 500.0),
    Sphere((3000.0, 1000.0, 2500.0), 600.0),
]
START = (0.0, 0.0, 0.0)
GOAL = (4000.0, 4000.0, 4000.0)


def world() -> World:
    return World(CUBE, SPHERES, clearance_m=30.0)


def assert_legs_clear_of_spheres(path: np.ndarray, clearance_m: float, spacing_m: float = 2.0):
    """Dense samples along every leg keep the clearance from every sphere (independent check)."""
    for a, b in zip(path[:-1], path[1:], strict=True):
        n = max(2, int(np.ceil(np.linalg.norm(b - a) / spacing_m)) + 1)
        samples = a + np.linspace(0.0, 1.0, n)[:, None] * (b - a)
        assert np.all((samples >= 0.0) & (samples <= 4000.0))
        for s in SPHERES:
            gap = np.linalg.norm(samples - np.asarray(s.center_m), axis=1) - s.radius_m
            assert gap.min() >= clearance_m - 1e-6


@pytest.mark.parametrize("seed", [1, 2])
def test_roadmap_path_is_clear_and_no_longer_than_the_rrt_path(seed):
    result = rrt_dijkstra(
        world(), START, GOAL, np.random.default_rng(seed), step_m=400, max_iterations=5000
    )
    assert result.status is PlannerStatus.EXACT_SOLUTION
    path = result.path
    assert np.array_equal(path[0], START) and np.array_equal(path[-1], GOAL)
    assert world().segments_free(path[:-1], path[1:]).all()
    assert_legs_clear_of_spheres(path, 30.0)
    length = float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())
    assert result.cost_m == pytest.approx(length)
    # The tree's own edges are in the roadmap, so Dijkstra can only improve on the RRT path.
    assert result.cost_m <= result.rrt.path_length_m + 1e-6
    assert result.graph_edges >= len(result.rrt.nodes) - 1


def test_a_larger_radius_never_gives_a_longer_path():
    near = rrt_dijkstra(
        world(),
        START,
        GOAL,
        np.random.default_rng(3),
        step_m=400,
        max_iterations=5000,
        radius_m=500.0,
    )
    far = rrt_dijkstra(
        world(),
        START,
        GOAL,
        np.random.default_rng(3),
        step_m=400,
        max_iterations=5000,
        radius_m=2000.0,
    )
    assert far.graph_edges > near.graph_edges  # same seed, same tree, more roadmap edges
    assert far.cost_m <= near.cost_m + 1e-6


def test_same_seed_gives_the_same_baseline_path():
    a = rrt_dijkstra(
        world(), START, GOAL, np.random.default_rng(9), step_m=400, max_iterations=5000
    )
    b = rrt_dijkstra(
        world(), START, GOAL, np.random.default_rng(9), step_m=400, max_iterations=5000
    )
    assert np.array_equal(a.path, b.path) and a.graph_edges == b.graph_edges


def test_enclosed_goal_reports_the_rrt_failure_without_a_path():
    c = np.array([2000.0, 2000.0, 2000.0])
    walls = []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            lo, hi = c - 300.0, c + 300.0
            if sign < 0:
                hi[axis] = lo[axis] + 50.0
            else:
                lo[axis] = hi[axis] - 50.0
            walls.append(Box(tuple(lo), tuple(hi)))
    shell = World(CUBE, walls, clearance_m=30.0)
    result = rrt_dijkstra(
        shell, START, tuple(c), np.random.default_rng(1), step_m=300, max_iterations=300
    )
    assert result.status is PlannerStatus.ITERATION_LIMIT
    assert result.path is None and result.cost_m == float("inf")
    assert "300 iterations" in result.summary()


def test_non_positive_radius_is_refused():
    with pytest.raises(ValueError, match="radius_m"):
        rrt_dijkstra(
            world(),
            START,
            GOAL,
            np.random.default_rng(1),
            step_m=400,
            max_iterations=10,
            radius_m=0.0,
        )
