"""``World.segment_nearest_obstacle`` names the same obstacle, at the same distance, as
measuring every obstacle alone: the summary's "nearest obstacle" must not depend on the grid
that makes it fast on a map of 20,000 obstacles."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from mavplan.geometry import TOLERANCE_M, Bounds, Cylinder, Sphere, World
from tests.test_geometry_world import PROPS, boxes, cylinders, point, prisms, spheres

BOUNDS = Bounds((-60, -60, -60), (60, 60, 60))
obstacles = st.lists(st.one_of(boxes(), spheres(), cylinders(), prisms()), min_size=1, max_size=12)


def alone(world_obstacles, a, b) -> tuple[int, float]:
    distances = [World(BOUNDS, [o], 0.0).segment_clearance(a, b) for o in world_obstacles]
    best = min(range(len(distances)), key=lambda i: (distances[i], i))
    return best, distances[best]


@PROPS
@given(obstacles, point, point)
def test_the_nearest_obstacle_of_a_segment_is_the_one_measured_alone(found, a, b):
    world = World(BOUNDS, found, 2.0)
    index, distance = world.segment_nearest_obstacle(a, b)
    expected_index, expected_distance = alone(found, a, b)
    # The kernels run on other batches of pieces there: the same distance to 1e-9 m (the
    # geometry's TOLERANCE_M), and an obstacle at that distance (a near tie may pick another).
    assert math.isclose(distance, expected_distance, rel_tol=0, abs_tol=TOLERANCE_M)
    own = World(BOUNDS, [found[index]], 0.0).segment_clearance(a, b)
    assert index == expected_index or math.isclose(own, expected_distance, abs_tol=TOLERANCE_M)


def test_a_gridded_world_of_many_obstacles_names_the_nearest_one():
    rng = np.random.default_rng(3)
    found = [
        Cylinder(tuple(rng.uniform(-50, 50, 2)), 0.5, 0.0, 10.0) for _ in range(3000)
    ] + [Sphere((0.0, 0.0, 30.0), 1.0)]
    world = World(Bounds((-60, -60, 0), (60, 60, 60)), found, 1.0)
    index, distance = world.segment_nearest_obstacle((-50, 0, 30), (50, 0, 32.5))
    assert index == len(found) - 1
    assert math.isclose(distance, World(BOUNDS, [found[-1]], 0.0).segment_clearance(
        (-50, 0, 30), (50, 0, 32.5)))


def test_a_world_without_obstacles_has_no_nearest_one():
    assert World(BOUNDS, [], 1.0).segment_nearest_obstacle((0, 0, 0), (1, 1, 1)) == (-1, math.inf)
