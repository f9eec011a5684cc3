"""The scalar fast path (single segments, short batches) answers exactly as the vectorised one."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mavplan.geometry import Bounds, Box, Cylinder, Prism, Sphere, World
from mavplan.geometry.distance import (
    BAND_M,
    BLOCKED,
    FREE,
    UNSURE,
    PieceSet,
    segment_piece_distance,
    segment_piece_verdict,
)
from tests.test_geometry_world import obstacle_and_segment, obstacles, segments

PROPS = settings(
    max_examples=150, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow]
)
BIG = Bounds((-500, -500, -500), (500, 500, 500))
#: Batches longer than this take the vectorised path (world._SCALAR_MAX_SEGMENTS is 16).
LONG_BATCH = 40


def _vectorised_free(world: World, a, b) -> bool:
    """segment_free through the vectorised kernels: the segment inside a long batch."""
    starts = np.repeat(np.asarray(a, float)[None], LONG_BATCH, axis=0)
    ends = np.repeat(np.asarray(b, float)[None], LONG_BATCH, axis=0)
    free = world.segments_free(starts, ends)
    assert free.all() or not free.any()
    return bool(free[0])


def _pairs(obstacle, a, b):
    """(vectorised distance, scalar piece) per convex piece of the obstacle."""
    pieces = PieceSet([obstacle])
    n = pieces.count
    a_arr = np.repeat(np.asarray(a, float)[None], n, axis=0)
    d_arr = np.repeat((np.asarray(b, float) - np.asarray(a, float))[None], n, axis=0)
    dist = pieces.segment_distances(a_arr, d_arr, np.arange(n))
    return list(zip(dist.tolist(), pieces.pieces, strict=True))


@PROPS
@given(case=obstacle_and_segment())
def test_scalar_segment_distance_matches_the_vectorised_kernel_within_a_nanometre(case):
    obstacle, a, b = case
    d = (b - a).tolist()
    for vectorised, piece in _pairs(obstacle, a, b):
        scalar = segment_piece_distance(piece, *a.tolist(), *d)
        assert scalar == pytest.approx(vectorised, abs=1e-9)


@PROPS
@given(case=obstacle_and_segment(), clearance=st.floats(0.05, 8.0))
def test_scalar_verdicts_agree_with_the_vectorised_distance(case, clearance):
    obstacle, a, b = case
    d = (b - a).tolist()
    for vectorised, piece in _pairs(obstacle, a, b):
        verdict = segment_piece_verdict(piece, *a.tolist(), *d, clearance)
        if verdict == FREE:
            assert vectorised >= clearance
        elif verdict == BLOCKED:
            assert vectorised < clearance
        else:
            # Only a segment grazing the inflated surface is left to the vectorised kernels.
            assert abs(vectorised - clearance) <= BAND_M + 1e-9


@PROPS
@given(
    scene=st.lists(obstacles, min_size=1, max_size=6),
    seg=segments(),
    clearance=st.floats(0.0, 8.0),
)
def test_single_segment_and_long_batch_give_the_same_answer(scene, seg, clearance):
    a, b = seg
    world = World(Bounds((-45, -45, -45), (45, 45, 45)), scene, clearance_m=clearance)
    assert world.segment_free(a, b) == _vectorised_free(world, a, b)
    assert bool(world.segments_free(a[None], b[None])[0]) == _vectorised_free(world, a, b)


def _grazing_cases(gap_m: float):
    """(obstacle, a, b) whose segment passes its obstacle exactly gap_m from the surface."""
    g = gap_m
    yield Box((0, 0, 0), (10, 20, 30)), (-5, -5, 30 + g), (15, 25, 30 + g)  # over the top face
    yield Box((0, 0, 0), (10, 20, 30)), (10 + g, -5, 3), (10 + g, 25, 28)  # beside a side face
    yield Sphere((1, 2, 3), 7), (-20, 2, 3 + 7 + g), (20, 2, 3 + 7 + g)  # tangent to the ball
    yield Cylinder((5, 5), 4, 0, 30), (-20, 5 + 4 + g, 2), (20, 5 + 4 + g, 29)  # beside the side
    yield Cylinder((5, 5), 4, 0, 30), (-20, 5, 30 + g), (20, 5, 30 + g)  # over the top disc
    square = [(0, 0), (10, 0), (10, 10), (0, 10)]
    yield Prism(square, 0, 12), (10 + g, -5, 1), (10 + g, 15, 11)  # beside a wall
    ell = [(0, 0), (10, 0), (10, 4), (4, 4), (4, 10), (0, 10)]  # non-convex: 4 triangles
    yield Prism(ell, 0, 12), (-5, 10 + g, 6), (15, 10 + g, 6)
    yield Prism(ell, 0, 12), (2, 2, 12 + g), (20, 20, 12 + g)  # over the roof, then the notch


@pytest.mark.parametrize("clearance", [0.5, 30.0])
@pytest.mark.parametrize("offset_m", [0.0, 1e-12, -1e-12, 1e-8, -1e-8, 1e-3, -1e-3])
def test_segments_grazing_the_inflated_surface_get_the_same_answer_on_both_paths(
    clearance, offset_m
):
    for obstacle, a, b in _grazing_cases(clearance + offset_m):
        world = World(BIG, [obstacle], clearance_m=clearance)
        fast = world.segment_free(a, b)
        assert fast == _vectorised_free(world, a, b), (obstacle, offset_m)
        assert bool(world.segments_free(np.array([a]), np.array([b]))[0]) == fast
        if abs(offset_m) >= 1e-8:  # clearly on one side: the answer a user expects
            assert fast == (offset_m > 0), (obstacle, offset_m)


def test_scalar_kernels_decide_every_segment_not_grazing_the_clearance():
    """The fast path really decides: only near-tangent segments reach the numpy kernels."""
    rng = np.random.default_rng(5)
    shapes = [
        Box((-10, -10, -10), (10, 10, 10)),
        Sphere((0, 0, 0), 10),
        Cylinder((0, 0), 10, -10, 10),
        Prism([(-10, -10), (10, -10), (0, 10)], -10, 10),
    ]
    clearance = 3.0
    for shape in shapes:
        (piece,) = PieceSet([shape]).pieces
        undecided = 0
        for _ in range(300):
            a = rng.uniform(-30, 30, 3)
            d = rng.normal(size=3) * rng.choice([1.0, 10.0, 40.0])
            verdict = segment_piece_verdict(piece, *a.tolist(), *d.tolist(), clearance)
            undecided += verdict == UNSURE
        assert undecided == 0, shape


def test_short_batch_matches_long_batch_across_a_scene_of_every_kind():
    rng = np.random.default_rng(11)
    scene = [
        Box((100, -400, 0), (140, 300, 400)),
        Sphere((-150, 150, 200), 80),
        Cylinder((200, 200), 60, 0, 450),
        Prism([(-300, -300), (-100, -300), (-100, -250), (-250, -250), (-250, -100)], 0, 300),
    ]
    world = World(BIG, scene, clearance_m=12.0)
    a = rng.uniform(-480, 480, (16, 3))
    for length_m in (20.0, 200.0, 900.0):
        step = rng.normal(size=(16, 3))
        b = np.clip(a + step / np.linalg.norm(step, axis=1)[:, None] * length_m, -499, 499)
        short = world.segments_free(a, b)
        long = world.segments_free(np.vstack([a] * 3), np.vstack([b] * 3))
        np.testing.assert_array_equal(short, long[:16])
        assert [world.segment_free(p, q) for p, q in zip(a, b, strict=True)] == short.tolist()


def test_segment_through_a_box_is_blocked_at_zero_clearance_on_both_paths():
    box = Box((0.1, 0.2, 0.3), (1.7, 1.9, 2.3))
    world = World(Bounds((-10, -10, -10), (10, 10, 10)), [box], clearance_m=0.0)
    rng = np.random.default_rng(3)
    for _ in range(200):
        inside = rng.uniform(box.min_m, box.max_m)
        direction = rng.normal(size=3)
        a, b = inside - 7 * direction / math.sqrt(direction @ direction), inside + direction
        a, b = np.clip(a, -9.9, 9.9), np.clip(b, -9.9, 9.9)
        assert not world.segment_free(a, b)
        assert not _vectorised_free(world, a, b)


@PROPS
@given(
    a=st.lists(st.floats(-50, 50), min_size=3, max_size=3),
    d=st.lists(st.floats(-80, 80), min_size=3, max_size=3),
    lo=st.lists(st.floats(-30, 10), min_size=3, max_size=3),
    size=st.lists(st.floats(0.0, 30), min_size=3, max_size=3),
)
def test_the_slab_test_answers_the_same_vectorised_scalar_and_unrolled(a, d, lo, size):
    """slab_hits, slab_hit and World's unrolled copy of it (via a tiny box world) agree."""
    from mavplan.geometry.slab import slab_hit, slab_hits

    hi = [x + s for x, s in zip(lo, size, strict=True)]
    vector = bool(slab_hits(np.array([a]), np.array([d]), np.array([lo]), np.array([hi]))[0])
    assert slab_hit(*a, *d, *lo, *hi) == vector
    if min(size) > 0.01:
        # World's fast path drops a piece only when its unrolled slab test misses.
        world = World(BIG, [Box(tuple(lo), tuple(hi))], clearance_m=0.0)
        b = [x + y for x, y in zip(a, d, strict=True)]
        assert world.segment_free(a, b) == (not vector)


def test_closed_form_prism_distance_matches_bisection_on_random_prisms():
    """segment_prism (closed form) against the convex bisection, incl. ear-clipped slivers."""
    from mavplan.geometry.kernels import project_poly, segment_bisect, segment_prism

    rng = np.random.default_rng(0)
    notched = [(-385.37, 101.32), (-336.80, 101.32), (-336.80, 149.89), (-361.09, 125.61)]
    shapes = [Prism(notched + [(-385.37, 149.89)], 281.2, 329.8)]  # ear clipping -> a sliver
    while len(shapes) < 120:
        k = int(rng.integers(3, 9))
        angles = np.sort(rng.uniform(0, 2 * np.pi, k))
        r = rng.uniform(5, 20)
        poly = [(r * np.cos(t) + rng.uniform(-3, 3), r * np.sin(t)) for t in angles]
        try:
            shapes.append(Prism(poly, -5.0, float(rng.uniform(0, 20))))
        except ValueError:
            continue
    worst = 0.0
    for shape in shapes:
        pieces = PieceSet([shape])
        centre = np.array([*np.mean(shape.polygon_xy_m, axis=0), shape.z_min_m])
        for group in pieces._groups:
            for row in range(len(group.arrays[0])):
                n = 100
                a = centre + rng.uniform(-40, 40, (n, 3))
                d = rng.normal(size=(n, 3)) * rng.choice([0.0, 1.0, 10.0, 60.0], size=(n, 1))
                d[: n // 4, 2] = 0.0
                params = group._params(np.full(n, row))
                exact = segment_prism(a, d, *params)
                bisected = segment_bisect(a, d, project_poly, params, None)
                worst = max(worst, float(np.abs(exact - bisected).max()))
    assert worst <= 1e-8


def test_long_segments_through_a_gridded_world_get_the_same_answer_on_both_paths():
    """Worlds of more than 48 pieces go through the grid; a long single segment then collects
    only the cells along it (the pure-Python path) and must still see every near piece."""
    rng = np.random.default_rng(23)
    scene = []
    for k in range(600):
        x, y = rng.uniform(-450, 450, 2)
        size = rng.uniform(5, 25)
        kind = k % 4
        if kind == 0:
            scene.append(Box((x, y, 0), (x + size, y + size, rng.uniform(20, 200))))
        elif kind == 1:
            scene.append(Sphere((x, y, rng.uniform(0, 200)), size))
        elif kind == 2:
            scene.append(Cylinder((x, y), size, 0, rng.uniform(20, 200)))
        else:
            tri = [(x, y), (x + size, y), (x + 0.5 * size, y + size)]
            scene.append(Prism(tri, 0, rng.uniform(20, 200)))
    for clearance in (0.0, 6.0, 40.0):
        world = World(BIG, scene, clearance_m=clearance)
        assert world._shared.grid is not None
        a = rng.uniform(-499, 499, (400, 3))
        b = rng.uniform(-499, 499, (400, 3))
        b[:100] = a[:100] + rng.normal(size=(100, 3)) * 30.0  # and some short ones
        b = np.clip(b, -499, 499)
        single = [world.segment_free(p, q) for p, q in zip(a, b, strict=True)]
        assert single == world.segments_free(a, b).tolist()  # 400 > 16: the vectorised path
        assert any(single) and not all(single)


def test_the_cells_along_a_segment_hold_every_piece_its_inflated_box_crosses():
    from mavplan.geometry.index import UniformGrid
    from mavplan.geometry.slab import slab_hits

    rng = np.random.default_rng(29)
    lo = rng.uniform(-450, 450, (800, 3))
    hi = lo + rng.uniform(1, 30, (800, 3))
    grid = UniformGrid(lo, hi)
    a = rng.uniform(-520, 520, (300, 3))
    b = rng.uniform(-520, 520, (300, 3))
    b[:100] = a[:100] + rng.normal(size=(100, 3)) * 60.0
    b[100:120, 2] = a[100:120, 2]  # level
    b[120:130] = a[120:130]  # zero length
    walked = 0
    for margin_m in (0.0, 8.0, 45.0):
        for p, q in zip(a, b, strict=True):
            found = grid.cells_along_segment(tuple(p), tuple(q), margin_m, 100_000)
            assert found is not None
            walked += 1
            n = len(lo)
            near = np.flatnonzero(
                slab_hits(
                    np.repeat(p[None], n, 0),
                    np.repeat((q - p)[None], n, 0),
                    lo - margin_m,
                    hi + margin_m,
                )
            )
            assert set(near.tolist()) <= set(found), (p, q, margin_m)
    assert walked == 900


def _textbook_plan(piece, ax, ay, dx, dy):
    """PrismPiece._plan's closest approach in plan for a segment that misses the footprint,
    with one _point_segment_2d call per vertex and per segment end, as first written."""
    from mavplan.geometry.pieces import _point_segment_2d

    verts = piece.vertices_xy_m
    best, best_t = math.inf, 0.0
    k = len(verts)
    bx, by = ax + dx, ay + dy
    for i in range(k):
        vx, vy = verts[i]
        wx, wy = verts[(i + 1) % k]
        t, g2 = _point_segment_2d(vx, vy, ax, ay, dx, dy)
        if g2 < best:
            best, best_t = g2, t
        for t, px, py in ((0.0, ax, ay), (1.0, bx, by)):
            _, g2 = _point_segment_2d(px, py, vx, vy, wx - vx, wy - vy)
            if g2 < best:
                best, best_t = g2, t
    return best_t, math.sqrt(best)


def _textbook_gap(piece, x, y, z):
    """PrismPiece._gap with the edges recomputed from the vertices, as first written."""
    verts = piece.vertices_xy_m
    inside = all(
        (x - vx) * nx + (y - vy) * ny <= 0.0
        for (vx, vy), (nx, ny) in zip(verts, piece.normals, strict=True)
    )
    bx = by = 0.0
    if not inside:
        best = math.inf
        k = len(verts)
        for i in range(k):
            vx, vy = verts[i]
            wx, wy = verts[(i + 1) % k]
            ex, ey = wx - vx, wy - vy
            s = ((x - vx) * ex + (y - vy) * ey) / (ex * ex + ey * ey)
            s = 0.0 if s < 0.0 else 1.0 if s > 1.0 else s
            gx, gy = x - (vx + s * ex), y - (vy + s * ey)
            if gx * gx + gy * gy < best:
                best, bx, by = gx * gx + gy * gy, gx, gy
    z_gap = (
        z - piece.z_min_m if z < piece.z_min_m else z - piece.z_max_m if z > piece.z_max_m else 0.0
    )
    return bx, by, z_gap


@PROPS
@given(case=obstacle_and_segment())
def test_prism_plan_kernels_match_their_textbook_form_float_for_float(case):
    obstacle, a, b = case
    if not isinstance(obstacle, Prism):
        return
    ax, ay, az = a.tolist()
    dx, dy, dz = (b - a).tolist()
    for piece in PieceSet([obstacle]).pieces:
        t_plan, g_min, t_in, _ = piece._plan(ax, ay, dx, dy)
        if t_in is None:
            assert (t_plan, g_min) == _textbook_plan(piece, ax, ay, dx, dy)
        for t in (0.0, 0.25, 0.5, 1.0):
            p = (ax + t * dx, ay + t * dy, az + t * dz)
            assert piece._gap(*p) == _textbook_gap(piece, *p)


def _reference_cells(grid, lo, hi):
    """Pieces registered in the cells of the box [lo, hi] (numpy, every cell enumerated)."""
    i0 = grid._cell_index(np.asarray(lo, float)[None])[0]
    i1 = grid._cell_index(np.asarray(hi, float)[None])[0]
    grid_hi = grid.origin + grid.cell_m * grid.shape
    if np.any(np.asarray(hi) < grid.origin) or np.any(np.asarray(lo) >= grid_hi):
        return set()
    found = set()
    for x in range(i0[0], i1[0] + 1):
        for y in range(i0[1], i1[1] + 1):
            for z in range(i0[2], i1[2] + 1):
                c = (x * grid.shape[1] + y) * grid.shape[2] + z
                found.update(grid.items[grid.starts[c] : grid.starts[c + 1]].tolist())
    return found


def test_the_cells_of_a_box_hold_exactly_the_pieces_registered_there():
    from mavplan.geometry.index import UniformGrid

    rng = np.random.default_rng(31)
    lo = rng.uniform(-450, 450, (700, 3))
    hi = lo + rng.uniform(1, 60, (700, 3))
    grid = UniformGrid(lo, hi)
    for _ in range(400):
        q_lo = rng.uniform(-520, 520, 3)
        q_hi = q_lo + rng.uniform(0, 150, 3)
        found = grid.cells_of_box(tuple(q_lo), tuple(q_hi), 100_000)
        assert found is not None
        assert len(set(found)) == len(found)  # each piece once
        inside = np.all((q_hi >= grid.origin) & (q_lo < grid.origin + grid.cell_m * grid.shape))
        if inside:
            assert set(found) == _reference_cells(grid, q_lo, q_hi)
        else:
            assert not found
