"""Time the geometry queries the planners lean on.

Usage: python tools/bench_geometry.py

Prints, for this machine:
* a single ``segment_free`` far from everything in a world of ~10 obstacles (the RRT's
  common case), and one that passes close to an obstacle (exact kernels run);
* batched ``segments_free`` of 1000 random segments against 1000 and 5000 random obstacles;
* batched ``segments_clearance`` on the same worlds;
* building a World (pieces, packed arrays and grid) of the bench's random fields of 1000 and
  5000 obstacles (``tools/random_field.py``, seed 1), as a fresh ``mavplan plan`` does once;
* the median time per ``multi_rrt`` iteration on the paper scenes 1 and 3 (seeds 1..20,
  clearance + 0.1 m, start (0, 0, 50), goal (4000, 4000, 4000), 200 m steps).
"""

from __future__ import annotations

import statistics
import time
import timeit
from pathlib import Path

import numpy as np

from mavplan.geometry import Bounds, Box, Cylinder, Prism, Sphere, World
from mavplan.geometry.world import _SHARED
from mavplan.planning.rrt import multi_rrt
from mavplan.scenario import load_scenario, parse_scenario

TOOLS = Path(__file__).resolve().parent
MISSIONS = TOOLS.parent / "missions"


def random_obstacles(rng: np.random.Generator, n: int, size_m: float, extent_m: float) -> list:
    """n random boxes, spheres, cylinders and prisms of about size_m inside [0, extent_m]^3."""
    out = []
    for i in range(n):
        c = rng.uniform(size_m, extent_m - size_m, 3)
        s = rng.uniform(0.3, 1.0) * size_m
        kind = i % 4
        if kind == 0:
            out.append(Box(c - s / 2, c + s / 2))
        elif kind == 1:
            out.append(Sphere(c, s / 2))
        elif kind == 2:
            out.append(Cylinder(c[:2], s / 2, c[2] - s, c[2] + s))
        else:
            x, y = c[:2]
            poly = [(x - s, y - s), (x + s, y - s), (x + s, y + s), (x, y), (x - s, y + s)]
            out.append(Prism(poly, c[2] - s, c[2] + s))
    return out


def best_time_s(fn, repeat: int = 5, number: int = 1) -> float:
    return min(timeit.repeat(fn, repeat=repeat, number=number)) / number


def main() -> None:
    rng = np.random.default_rng(7)
    extent = 4000.0
    bounds = Bounds((0, 0, 0), (extent, extent, extent))

    small = World(bounds, random_obstacles(rng, 10, 300.0, extent), clearance_m=30.0)
    far_a, far_b = (5.0, 5.0, 3990.0), (150.0, 5.0, 3990.0)
    assert small.segment_clearance(far_a, far_b) > 30.0
    t = best_time_s(lambda: small.segment_free(far_a, far_b), number=20000)
    print(f"segment_free, 10 obstacles, far from all:        {t * 1e6:8.2f} us")
    o = small.obstacles[0]
    near_a = np.array(o.aabb_min_m) - 40.0
    near_b = np.array(o.aabb_max_m) + 40.0
    t = best_time_s(lambda: small.segment_free(near_a, near_b), number=2000)
    print(f"segment_free, 10 obstacles, through obstacle 0:  {t * 1e6:8.2f} us")
    p = (5.0, 5.0, 3990.0)
    t = best_time_s(lambda: small.point_free(p), number=20000)
    print(f"point_free, 10 obstacles, far from all:          {t * 1e6:8.2f} us")

    for n in (1000, 5000):
        world = World(bounds, random_obstacles(rng, n, 60.0, extent), clearance_m=10.0)
        a = rng.uniform(0, extent, (1000, 3))
        step = rng.normal(size=(1000, 3))
        step *= (200.0 / np.linalg.norm(step, axis=1))[:, None]
        b = np.clip(a + step, 0, extent)
        t = best_time_s(lambda w=world, a=a, b=b: w.segments_free(a, b), repeat=3)
        free = world.segments_free(a, b)
        print(
            f"segments_free, 1000 x 200 m segments, {n} obstacles: {t * 1e3:8.2f} ms"
            f" ({int((~free).sum())} blocked)"
        )
        b_long = rng.uniform(0, extent, (1000, 3))
        t = best_time_s(lambda w=world, a=a, b=b_long: w.segments_free(a, b), repeat=3)
        print(f"segments_free, 1000 random-length segments, {n} obstacles: {t * 1e3:8.2f} ms")
        t = best_time_s(lambda w=world, a=a, b=b: w.segments_clearance(a, b), repeat=3)
        print(f"segments_clearance, 1000 x 200 m segments, {n} obstacles: {t * 1e3:8.2f} ms")
        sa, sb = a[0], b[0]
        t = best_time_s(lambda w=world, sa=sa, sb=sb: w.segment_free(sa, sb), number=200)
        print(f"segment_free (single), 200 m segment, {n} obstacles: {t * 1e6:8.2f} us")
        t = best_time_s(lambda w=world, sa=sa: w.point_free(sa), number=2000)
        print(f"point_free (single), {n} obstacles: {t * 1e6:8.2f} us")


def world_build_ms(n: int) -> float:
    """Best milliseconds to build the World of the bench's random field of n obstacles."""
    import sys

    import yaml

    sys.path.insert(0, str(TOOLS))
    from random_field import random_field_scenario

    scenario = parse_scenario(yaml.safe_dump(random_field_scenario(n, seed=1)), f"<field {n}>")
    obstacles = scenario.planning_obstacles()

    def build():
        _SHARED.clear()  # nothing shared from the last build, as in a fresh process
        World(scenario.bounds, obstacles, scenario.clearance_m)

    return best_time_s(build, repeat=7) * 1e3


def rrt_iteration_us(mission: str) -> tuple[float, float]:
    """(median microseconds per multi_rrt iteration, median iterations) over seeds 1..20."""
    world = load_scenario(MISSIONS / mission).world(extra_clearance_m=0.1)
    per_iteration, iterations = [], []
    for seed in range(1, 21):
        t0 = time.perf_counter()
        result = multi_rrt(
            world, (0, 0, 50), (4000, 4000, 4000), np.random.default_rng(seed),
            step_m=200, max_iterations=20000,
        )  # fmt: skip
        elapsed = time.perf_counter() - t0
        per_iteration.append(elapsed / max(result.iterations, 1) * 1e6)
        iterations.append(result.iterations)
    return statistics.median(per_iteration), statistics.median(iterations)


if __name__ == "__main__":
    main()
    for n in (1000, 5000):
        print(f"World build, random field of {n} obstacles: {world_build_ms(n):8.2f} ms")
    for name in ("paper-case-1.yaml", "paper-case-3.yaml"):
        us, its = rrt_iteration_us(name)
        print(f"multi_rrt on {name}: {us:8.1f} us per iteration (median {its:.0f} iterations)")
