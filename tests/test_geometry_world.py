"""World queries agree with brute-force references: exact distances, free tests, the index."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.optimize import minimize_scalar

from mavplan.geometry import TOLERANCE_M, Bounds, Box, Cylinder, Prism, Sphere, World

BOUNDS = Bounds((-60, -60, -60), (60, 60, 60))
PROPS = settings(
    max_examples=120,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow],
)

# --------------------------------------------------------------------------- references
# Independent of the library: point-in-polygon by ray casting on the original footprint (no
# triangulation), distances by direct formulas.


def _point_segment_2d(p, a, b):
    ab = b - a
    t = np.clip(np.dot(p - a, ab) / np.dot(ab, ab), 0.0, 1.0)
    return float(np.hypot(*(p - a - t * ab)))


def _inside_polygon(p, poly):
    inside = False
    n = len(poly)
    for i in range(n):
        (x1, y1), (x2, y2) = poly[i], poly[(i + 1) % n]
        if (y1 > p[1]) != (y2 > p[1]):
            x = x1 + (p[1] - y1) * (x2 - x1) / (y2 - y1)
            if p[0] < x:
                inside = not inside
    return inside


def _z_gap(z, z_min, z_max):
    return max(z_min - z, 0.0, z - z_max)


def reference_point_distance(obstacle, p):
    p = np.asarray(p, dtype=float)
    if isinstance(obstacle, Sphere):
        return max(float(np.linalg.norm(p - obstacle.center_m)) - obstacle.radius_m, 0.0)
    if isinstance(obstacle, Box):
        lo, hi = np.array(obstacle.min_m), np.array(obstacle.max_m)
        return float(np.linalg.norm(np.maximum(np.maximum(lo - p, 0), p - hi)))
    if isinstance(obstacle, Cylinder):
        radial = max(math.hypot(*(p[:2] - obstacle.center_xy_m)) - obstacle.radius_m, 0.0)
        return math.hypot(radial, _z_gap(p[2], obstacle.z_min_m, obstacle.z_max_m))
    poly = np.array(obstacle.polygon_xy_m)
    if _inside_polygon(p[:2], obstacle.polygon_xy_m):
        flat = 0.0
    else:
        flat = min(
            _point_segment_2d(p[:2], poly[i], poly[(i + 1) % len(poly)]) for i in range(len(poly))
        )
    return math.hypot(flat, _z_gap(p[2], obstacle.z_min_m, obstacle.z_max_m))


def reference_segment_distance(obstacle, a, b, samples=801):
    """Dense sampling, then scipy's bounded Brent search around the best sample."""
    a, b = np.asarray(a, float), np.asarray(b, float)

    def f(t):
        return reference_point_distance(obstacle, a + t * (b - a))

    ts = np.linspace(0.0, 1.0, samples)
    values = [f(t) for t in ts]
    k = int(np.argmin(values))
    best = values[k]
    if np.linalg.norm(b - a) > 0:
        lo, hi = ts[max(k - 1, 0)], ts[min(k + 1, samples - 1)]
        res = minimize_scalar(f, bounds=(lo, hi), method="bounded", options={"xatol": 1e-12})
        best = min(best, float(res.fun))
    return best


# --------------------------------------------------------------------------- strategies

# Coordinates to the nanometre, as scenario files give them: a squared distance below
# ~1e-308 underflows to 0, so a solid 1e-264 m from a point (which hypothesis likes to try)
# would measure 0 while the exact box test sees it is not touched.
coord = st.floats(-40, 40, allow_nan=False, width=64).map(lambda v: round(v, 9))
size = st.floats(0.3, 15, allow_nan=False)
point = st.tuples(coord, coord, coord)


@st.composite
def boxes(draw):
    c = np.array(draw(point))
    half = np.array([draw(size), draw(size), draw(size)]) / 2
    return Box(c - half, c + half)


@st.composite
def spheres(draw):
    return Sphere(draw(point), draw(size))


@st.composite
def cylinders(draw):
    z = draw(coord)
    return Cylinder((draw(coord), draw(coord)), draw(size), z, z + draw(size))


@st.composite
def prisms(draw):
    """Star-shaped (often non-convex) footprints, wound either way."""
    n = draw(st.integers(3, 9))
    cx, cy = draw(coord), draw(coord)
    # Gaps within 0.6-1.0 keep every turn around the centre under 180 degrees (at most
    # 1 / 2.2 of a turn for n = 3): the footprint is then simple, as a Prism requires.
    gaps = draw(st.lists(st.floats(0.6, 1.0), min_size=n, max_size=n))
    angles = np.cumsum(gaps) / sum(gaps) * 2 * math.pi
    radii = draw(st.lists(st.floats(1.0, 15.0), min_size=n, max_size=n))
    poly = [
        (cx + r * math.cos(t), cy + r * math.sin(t)) for r, t in zip(radii, angles, strict=True)
    ]
    if draw(st.booleans()):
        poly.reverse()
    z = draw(coord)
    return Prism(poly, z, z + draw(size))


obstacles = st.one_of(boxes(), spheres(), cylinders(), prisms())


@st.composite
def segments(draw):
    a = np.array(draw(point))
    kind = draw(st.sampled_from(["free", "zero", "axis"]))
    if kind == "zero":
        return a, a.copy()
    b = np.array(draw(point))
    if kind == "axis":  # parallel to an axis: the slab tests' division by zero
        axis = draw(st.integers(0, 2))
        b = a.copy()
        b[axis] = draw(coord)
    return a, b


# --------------------------------------------------------------------------- properties


@st.composite
def obstacle_and_segment(draw):
    """An obstacle and a segment, half the time with both ends close around it."""
    obstacle = draw(obstacles)
    a, b = draw(segments())
    if draw(st.booleans()):
        lo = np.array(obstacle.aabb_min_m) - 6
        hi = np.array(obstacle.aabb_max_m) + 6
        a = lo + (hi - lo) * (np.asarray(a) + 40) / 80
        b = lo + (hi - lo) * (np.asarray(b) + 40) / 80
    return obstacle, a, b


@PROPS
@given(case=obstacle_and_segment())
def test_segment_clearance_matches_dense_sampling_reference(case):
    obstacle, a, b = case
    world = World(BOUNDS, [obstacle], clearance_m=1.0)
    exact = world.segment_clearance(a, b)
    reference = reference_segment_distance(obstacle, a, b)
    # The reference is a distance at some point of the segment: never below the minimum.
    assert exact <= reference + 1e-7 + TOLERANCE_M
    # Sampling + Brent lands within a whisker of the minimum.
    assert exact == pytest.approx(reference, abs=1e-5)


@PROPS
@given(obstacle=obstacles, p=point)
def test_point_distance_matches_direct_formula(obstacle, p):
    assert obstacle.point_distance(p) == pytest.approx(
        reference_point_distance(obstacle, p), abs=1e-9
    )


@PROPS
@given(
    scene=st.lists(obstacles, min_size=0, max_size=6),
    seg=segments(),
    clearance=st.floats(0.0, 8.0),
)
def test_segment_free_means_clearance_kept_and_inside_bounds(scene, seg, clearance):
    a, b = seg
    bounds = Bounds((-45, -45, -45), (45, 45, 45))
    world = World(bounds, scene, clearance_m=clearance)
    gap = world.segment_clearance(a, b)
    inside = bounds.contains(a) and bounds.contains(b)
    expected = inside and gap >= clearance and gap > 0
    assert world.segment_free(a, b) == expected
    assert world.segments_free(a[None], b[None])[0] == expected
    assert world.segments_clearance(a[None], b[None])[0] == gap
    if not scene:
        assert gap == math.inf


@PROPS
@given(scene=st.lists(obstacles, min_size=0, max_size=6), p=point, clearance=st.floats(0.0, 8.0))
def test_point_free_and_nearest_obstacle_agree_with_each_obstacle(scene, p, clearance):
    world = World(BOUNDS, scene, clearance_m=clearance)
    each = np.array([reference_point_distance(o, p) for o in scene])
    np.testing.assert_allclose(world.point_distances(p), each, atol=1e-9)
    index, dist = world.nearest_obstacle(p)
    if scene:
        assert dist == pytest.approx(each.min(), abs=1e-9)
        assert each[index] == pytest.approx(each.min(), abs=1e-9)
    else:
        assert (index, dist) == (-1, math.inf)
    expected = bool(all(d >= clearance and d > 0 for d in world.point_distances(p)))
    assert world.point_free(p) == expected
    assert world.points_free(np.array([p]))[0] == expected


@PROPS
@given(
    shape=st.sampled_from(["cylinder", "diamond"]),
    size_m=st.floats(1.0, 30.0),
    gap_ratio=st.floats(0.3, 1.7),
    clearance=st.floats(0.5, 10.0),
    length_m=st.floats(1.0, 100.0),
    before=st.floats(0.03, 0.97),
)
def test_curved_and_polygon_sides_are_passed_exactly_at_the_clearance(
    shape, size_m, gap_ratio, clearance, length_m, before
):
    """A segment passing a rim or a footprint corner at a known gap: free iff gap >= clearance."""
    if shape == "cylinder":
        obstacle = Cylinder((0.0, 0.0), size_m, -20.0, 20.0)
    else:
        obstacle = Prism([(size_m, 0), (0, size_m), (-size_m, 0), (0, -size_m)], -20.0, 20.0)
    gap = gap_ratio * clearance
    world = World(Bounds((-200, -200, -200), (200, 200, 200)), [obstacle], clearance_m=clearance)
    # Nearest to the obstacle at x = 0, a fraction `before` of the way along.
    a, b = (-length_m * before, size_m + gap, 5.0), (length_m * (1 - before), size_m + gap, 5.0)
    assert world.segment_clearance(a, b) == pytest.approx(gap, abs=1e-8)
    if abs(gap - clearance) > 1e-7:
        assert world.segment_free(a, b) == (gap >= clearance)
        assert world.segments_free(np.array([a]), np.array([b]))[0] == (gap >= clearance)


def _random_scene(rng, n, extent, size_m):
    out = []
    for i in range(n):
        c = rng.uniform(-extent, extent, 3)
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


@pytest.mark.parametrize(("seed", "clearance"), [(1, 12.0), (2, 40.0), (3, 3.0)])
def test_spatial_index_answers_as_testing_every_obstacle(seed, clearance):
    rng = np.random.default_rng(seed)
    scene = _random_scene(rng, 150, 400.0, 40.0)  # ~300 pieces: the grid is used
    bounds = Bounds((-500, -500, -500), (500, 500, 500))
    world = World(bounds, scene, clearance_m=clearance)
    assert world._shared.grid is not None
    singles = [World(bounds, [o], clearance_m=clearance) for o in scene]
    n = 400
    # Half the segments start just outside a random obstacle's inflated box.
    a = rng.uniform(-450, 450, (n, 3))
    near = rng.integers(0, len(scene), n // 2)
    hi = np.array([scene[i].aabb_max_m for i in near])
    a[: n // 2] = np.clip(hi + clearance + rng.uniform(0, 5, (n // 2, 3)), -450, 450)
    lengths = rng.choice([0.0, 30.0, 150.0, 900.0], size=(n, 1))
    step = rng.normal(size=(n, 3))
    b = np.clip(a + step / np.linalg.norm(step, axis=1)[:, None] * lengths, -450, 450)

    brute_gap = np.min([w.segments_clearance(a, b) for w in singles], axis=0)
    brute_free = np.all([w.segments_free(a, b) for w in singles], axis=0)
    np.testing.assert_array_equal(world.segments_clearance(a, b), brute_gap)
    np.testing.assert_array_equal(world.segments_free(a, b), brute_free)
    assert [world.segment_free(p, q) for p, q in zip(a, b, strict=True)] == brute_free.tolist()
    assert 0 < brute_free.sum() < len(brute_free)  # the sample exercises both answers

    brute_point = np.all([w.points_free(a) for w in singles], axis=0)
    np.testing.assert_array_equal(world.points_free(a), brute_point)
    assert [world.point_free(p) for p in a] == brute_point.tolist()


# --------------------------------------------------------------------------- plain cases


@pytest.mark.parametrize("clearance", [0.0, 30.0])
def test_thin_wall_between_far_points_blocks_the_segment(clearance):
    bounds = Bounds((-3000, -3000, 0), (3000, 3000, 500))
    wall = Box((100.0, -1000, 0), (100.5, 1000, 400))  # 0.5 m thick, 2 km from either end
    world = World(bounds, [wall], clearance_m=clearance)
    a, b = (-2000.0, 3.0, 100.0), (2000.0, -7.0, 120.0)
    assert not world.segment_free(a, b)
    assert not world.segments_free(np.array([a]), np.array([b]))[0]
    assert world.segment_clearance(a, b) == 0.0
    over = (-2000.0, 0.0, 400 + clearance + 1), (2000.0, 0.0, 400 + clearance + 1)
    assert world.segment_free(*over)


@pytest.mark.parametrize(
    "thin",
    [
        Cylinder((0.0, 0.0), 0.05, 0, 100),  # a mast
        Prism([(-0.1, -500), (0.1, -500), (0.1, 500), (0.05, 0), (-0.1, 500)], 0, 100),
        Sphere((0.0, 0.0, 50.0), 0.05),
    ],
)
def test_thin_obstacle_of_each_kind_blocks_a_long_segment(thin):
    world = World(Bounds((-3000, -3000, 0), (3000, 3000, 500)), [thin], clearance_m=0.0)
    assert not world.segment_free((-2500.0, 0.0, 50.0), (2500.0, 0.0, 50.0))


def test_touching_the_inflated_surface_is_free_entering_is_not():
    world = World(BOUNDS, [Sphere((0, 0, 0), 10)], clearance_m=5)
    assert world.segment_free((-30, 15, 0), (30, 15, 0))
    assert not world.segment_free((-30, 14.999, 0), (30, 14.999, 0))
    assert world.point_free((15, 0, 0))
    assert not world.point_free((14.99, 0, 0))


def test_box_clearance_of_a_segment_passing_an_edge_obliquely_is_exact():
    world = World(BOUNDS, [Box((0, 0, 0), (1, 1, 1))], clearance_m=0.5)
    # Closest to the vertical edge x = y = 1 at t = 0.5, between two face crossings.
    assert world.segment_clearance((3, 0, 0.5), (0, 3, 0.5)) == pytest.approx(
        math.sqrt(0.5), abs=1e-12
    )
    assert world.segment_clearance((3, 0, 3), (0, 3, 3)) == pytest.approx(math.sqrt(4.5), abs=1e-12)


def test_segment_leaving_bounds_is_not_free_even_with_no_obstacles():
    world = World(BOUNDS, [], clearance_m=5)
    assert world.segment_free((0, 0, 0), (60, 60, 60))
    assert not world.segment_free((0, 0, 0), (60.01, 0, 0))
    assert not world.point_free((0, 0, -61))
    assert world.segment_clearance((0, 0, 0), (500, 0, 0)) == math.inf
    np.testing.assert_array_equal(world.points_free([[0, 0, 0], [0, 0, 99]]), [True, False])


def test_with_clearance_changes_answers_and_keeps_obstacles():
    world = World(BOUNDS, [Box((-5, -5, -5), (5, 5, 5))], clearance_m=2)
    wider = world.with_clearance(10)
    assert wider.obstacles == world.obstacles
    assert (world.clearance_m, wider.clearance_m) == (2, 10)
    assert world.segment_free((-20, 8, 0), (20, 8, 0))
    assert not wider.segment_free((-20, 8, 0), (20, 8, 0))
    assert world.segment_clearance((-20, 8, 0), (20, 8, 0)) == pytest.approx(3.0)


def test_segment_through_the_notch_of_a_u_shaped_building_is_free():
    u_shape = Prism(
        [(0, 0), (30, 0), (30, 30), (20, 30), (20, 10), (10, 10), (10, 30), (0, 30)], 0, 40
    )
    world = World(BOUNDS, [u_shape], clearance_m=2)
    # Down the middle of the notch: 5 m from either arm, 5 m above the base of the U.
    assert world.segment_clearance((15, 15, 20), (15, 45, 20)) == pytest.approx(5.0)
    assert world.segment_free((15, 15, 20), (15, 45, 20))
    assert not world.segment_free((15, 15, 20), (25, 15, 20))


def test_batched_queries_refuse_malformed_arrays():
    world = World(BOUNDS, [], clearance_m=1)
    with pytest.raises(ValueError, match=r"starts must be an \(n, 3\) array"):
        world.segments_free(np.zeros((4, 2)), np.zeros((4, 2)))
    with pytest.raises(ValueError, match="differ in shape"):
        world.segments_clearance(np.zeros((4, 3)), np.zeros((3, 3)))


@PROPS
@given(scene=st.lists(obstacles, min_size=1, max_size=8))
def test_packed_piece_boxes_are_the_pieces_own_bounding_boxes(scene):
    from mavplan.geometry.distance import PieceSet

    pieces = PieceSet(scene)
    assert pieces.lo.tolist() == [list(p.aabb_min_m) for p in pieces.pieces]
    assert pieces.hi.tolist() == [list(p.aabb_max_m) for p in pieces.pieces]


class _OnlyPieces:
    """An obstacle known to PieceSet only through convex_pieces() (its general path)."""

    def __init__(self, obstacle):
        self._pieces = obstacle.convex_pieces()

    def convex_pieces(self):
        return self._pieces


@PROPS
@given(scene=st.lists(obstacles, min_size=1, max_size=8))
def test_packing_from_the_shapes_fields_equals_packing_their_piece_objects(scene):
    from mavplan.geometry.distance import PieceSet

    direct = PieceSet(scene)
    via_pieces = PieceSet([_OnlyPieces(o) for o in scene])
    assert direct.pieces == via_pieces.pieces == [p for o in scene for p in o.convex_pieces()]
    for name in ("owner", "group", "local", "lo", "hi"):
        assert np.array_equal(getattr(direct, name), getattr(via_pieces, name))
    rng = np.random.default_rng(5)
    a = rng.uniform(-60, 60, (50, 3))
    d = rng.uniform(-40, 40, (50, 3))
    ids = rng.integers(0, direct.count, 50)
    assert np.array_equal(
        direct.segment_distances(a, d, ids), via_pieces.segment_distances(a, d, ids)
    )
    assert np.array_equal(direct.point_distances(a, ids), via_pieces.point_distances(a, ids))


def test_worlds_built_on_many_threads_at_once_answer_as_one_built_alone():
    # Worlds share their packing through a module-level cache: threads that build and query
    # worlds of the same and of other obstacles at once must each get their own answers.
    from concurrent.futures import ThreadPoolExecutor

    bounds = Bounds((-100.0, -100.0, 0.0), (100.0, 100.0, 50.0))
    scenes = [
        tuple(Box((x - 5.0, -2.0 - k, 0.0), (x + 5.0, 2.0 + k, 20.0)) for x in range(-80, 81, 20))
        for k in range(6)
    ]
    a, b = np.array([-90.0, 8.0, 10.0]), np.array([90.0, 8.0, 10.0])
    expected = [World(bounds, s, 1.0).segment_clearance(a, b) for s in scenes]
    assert expected == pytest.approx([6.0, 5.0, 4.0, 3.0, 2.0, 1.0])

    def clearance(i: int) -> float:
        return World(bounds, scenes[i % len(scenes)], 1.0).segment_clearance(a, b)

    with ThreadPoolExecutor(max_workers=8) as pool:
        got = list(pool.map(clearance, range(240)))
    assert got == [expected[i % len(scenes)] for i in range(240)]
