"""Tests of the piecewise Bezier smoothing (paper section 3.4, eqs 10-42; 4.1.3)."""

from __future__ import annotations

import doctest
from itertools import pairwise

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from mavplan.errors import PlanningError
from mavplan.geometry import Bounds, Sphere, World
from mavplan.planning import bezier
from mavplan.planning.bezier import (
    bezier_derivative,
    bezier_pieces,
    bezier_points,
    derivative_nodes,
    piece_corners,
    smooth_path,
)

CUBE = Bounds((0.0, 0.0, 0.0), (4000.0, 4000.0, 4000.0))
T_DENSE = np.linspace(0.0, 1.0, 4001)


def _waypoints(m: int):
    """Hypothesis strategy: m waypoints in the 4000 m cube, legs >= 50 m."""
    coord = st.floats(0.0, 4000.0, allow_nan=False, allow_infinity=False)
    point = st.tuples(coord, coord, coord)
    return (
        st.lists(point, min_size=m, max_size=m)
        .map(lambda p: np.array(p, dtype=float))
        .filter(lambda w: np.all(np.linalg.norm(np.diff(w, axis=0), axis=1) >= 50.0))
    )


def _case():
    """Hypothesis strategy: (waypoints, per-piece alphas) for m in 3, 4, 5, 8."""

    def with_alphas(w):
        n = 1 if len(w) == 3 else len(w) - 2
        alphas = st.lists(st.floats(0.05, 1.0), min_size=n, max_size=n)
        return alphas.map(lambda a: (w, np.array(a)))

    return st.sampled_from([3, 4, 5, 8]).flatmap(_waypoints).flatmap(with_alphas)


def _seg_dist(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ab = b - a
    t = np.clip((p - a) @ ab / (ab @ ab), 0.0, 1.0)
    return np.linalg.norm(p - (a + t[:, None] * ab), axis=1)


def _polyline_dist(p: np.ndarray, corners: np.ndarray) -> np.ndarray:
    return np.min([_seg_dist(p, a, b) for a, b in pairwise(corners)], axis=0)


def _sphere_clearance(p: np.ndarray, spheres) -> np.ndarray:
    """Independent distance of points to sphere surfaces (0 inside)."""
    d = [np.linalg.norm(p - np.array(s.center_m), axis=1) - s.radius_m for s in spheres]
    return np.maximum(np.min(d, axis=0), 0.0)


# ------------------------------------------------------------------------- construction


def test_piece_count_and_degrees_follow_the_paper():
    w5 = np.array([[0, 0, 0], [1000, 0, 0], [1000, 1000, 0], [2000, 1000, 500], [2000, 2000, 900]])
    assert [len(p) - 1 for p in bezier_pieces(w5[:2], 0.5)] == [1]
    assert [len(p) - 1 for p in bezier_pieces(w5[:3], 0.5)] == [4]
    assert [len(p) - 1 for p in bezier_pieces(w5[:4], 0.5)] == [6, 6]
    assert [len(p) - 1 for p in bezier_pieces(w5, 0.5)] == [6, 8, 6]
    w8 = np.vstack([w5, w5[1:4] + [0, 0, 1500]])
    assert [len(p) - 1 for p in bezier_pieces(w8, 0.5)] == [6, 8, 8, 8, 8, 6]


def test_pieces_interpolate_the_ends_and_join_at_leg_midpoints():
    w = np.array([[0, 0, 0], [1000, 0, 0], [1000, 1000, 0], [2000, 1000, 500], [2000, 2000, 900.0]])
    pieces = bezier_pieces(w, 0.5)
    assert np.array_equal(bezier_points(pieces[0], 0.0)[0], w[0])
    assert np.array_equal(bezier_points(pieces[-1], 1.0)[0], w[-1])
    np.testing.assert_allclose(pieces[0][-1], (w[1] + w[2]) / 2)
    np.testing.assert_allclose(pieces[1][-1], (w[2] + w[3]) / 2)
    # The corners are fixed control nodes: 1N2 = A2 (eq 24), 2N4 = A3 (eq 37), 3N4 = A4 (eq 25).
    np.testing.assert_array_equal(pieces[0][2], w[1])
    np.testing.assert_array_equal(pieces[1][4], w[2])
    np.testing.assert_array_equal(pieces[2][4], w[3])


@settings(max_examples=80, derandomize=True, deadline=None)
@given(_case())
def test_joints_are_c0_c1_c2_by_analytic_derivatives(case):
    w, alphas = case
    pieces = bezier_pieces(w, alphas)
    scale = np.abs(w).max() + 1.0
    for k, (p, q) in enumerate(pairwise(pieces)):
        np.testing.assert_array_equal(p[-1], q[0])  # C0, eq 14
        d_end = derivative_nodes(p, 1)[-1]  # eq 12: n_k (N_n - N_{n-1})
        d_start = derivative_nodes(q, 1)[0]
        np.testing.assert_allclose(d_end, d_start, atol=1e-9 * scale)  # eq 15
        e_end = derivative_nodes(p, 2)[-1]  # eq 13: n (n - 1) (N_n - 2 N_{n-1} + N_{n-2})
        e_start = derivative_nodes(q, 2)[0]
        np.testing.assert_allclose(e_end, e_start, atol=1e-9 * scale)  # eq 16/17
        # The construction makes both second derivatives zero and the tangent (L / 2) u.
        np.testing.assert_allclose(e_end, 0.0, atol=1e-9 * scale)
        np.testing.assert_allclose(d_end, (w[k + 2] - w[k + 1]) / 2, atol=1e-9 * scale)
        # The curves agree with the Bernstein-form derivative evaluation at the joint.
        np.testing.assert_allclose(bezier_derivative(p, 1.0)[0], d_end, atol=1e-9 * scale)
        np.testing.assert_allclose(bezier_derivative(q, 0.0, 2)[0], e_start, atol=1e-9 * scale)


@settings(max_examples=60, derandomize=True, deadline=None)
@given(_case())
def test_joints_are_c1_c2_by_finite_differences(case):
    w, alphas = case
    pieces = bezier_pieces(w, alphas)
    h = 1e-3
    for p, q in pairwise(pieces):
        # One-sided second-order stencils from each side of the joint.
        fp = bezier_points(p, [1.0, 1.0 - h, 1.0 - 2 * h, 1.0 - 3 * h])
        fq = bezier_points(q, [0.0, h, 2 * h, 3 * h])
        d1_p = (3 * fp[0] - 4 * fp[1] + fp[2]) / (2 * h)
        d1_q = -(3 * fq[0] - 4 * fq[1] + fq[2]) / (2 * h)
        d2_p = (2 * fp[0] - 5 * fp[1] + 4 * fp[2] - fp[3]) / h**2
        d2_q = (2 * fq[0] - 5 * fq[1] + 4 * fq[2] - fq[3]) / h**2
        speed = np.linalg.norm(d1_p)
        e_scale = max(np.abs(derivative_nodes(p, 2)).max(), np.abs(derivative_nodes(q, 2)).max())
        np.testing.assert_allclose(d1_p, d1_q, atol=1e-4 * speed + 1e-6)
        # The stencils' truncation error grows with the curve's higher derivatives (a small
        # alpha bends hard): a relative tolerance too, still far from a real C2 break (O(1)).
        np.testing.assert_allclose(d2_p, d2_q, rtol=1e-3, atol=2e-2 * e_scale + 1e-6)
        # And the finite differences agree with eqs 12-13 evaluated analytically.
        np.testing.assert_allclose(d1_p, bezier_derivative(p, 1.0)[0], atol=1e-4 * speed + 1e-6)
        np.testing.assert_allclose(
            d2_q, bezier_derivative(q, 0.0, 2)[0], rtol=1e-3, atol=2e-2 * e_scale
        )


@settings(max_examples=60, derandomize=True, deadline=None)
@given(_case(), st.floats(0.05, 0.95))
def test_analytic_derivatives_match_finite_differences_inside_a_piece(case, t):
    w, alphas = case
    h = 1e-4
    for p in bezier_pieces(w, alphas):
        f = bezier_points(p, [t - h, t, t + h])
        scale1 = np.abs(derivative_nodes(p, 1)).max() + 1e-9
        scale2 = np.abs(derivative_nodes(p, 2)).max() + 1e-9
        np.testing.assert_allclose(
            (f[2] - f[0]) / (2 * h), bezier_derivative(p, t)[0], atol=1e-5 * scale1
        )
        np.testing.assert_allclose(
            (f[2] - 2 * f[1] + f[0]) / h**2, bezier_derivative(p, t, 2)[0], atol=1e-2 * scale2
        )


@settings(max_examples=60, derandomize=True, deadline=None)
@given(_case())
def test_end_tangents_point_along_the_first_and_last_legs(case):
    w, alphas = case
    pieces = bezier_pieces(w, alphas)
    for tangent, leg in (
        (bezier_derivative(pieces[0], 0.0)[0], w[1] - w[0]),
        (bezier_derivative(pieces[-1], 1.0)[0], w[-1] - w[-2]),
    ):
        cos = tangent @ leg / (np.linalg.norm(tangent) * np.linalg.norm(leg))
        assert cos == pytest.approx(1.0, abs=1e-9)


@settings(max_examples=60, derandomize=True, deadline=None)
@given(_case())
def test_each_piece_stays_in_the_triangle_of_its_corner(case):
    w, alphas = case
    for nodes, corners in zip(bezier_pieces(w, alphas), piece_corners(w), strict=True):
        j_in, a, j_out = corners
        basis = np.column_stack([a - j_in, j_out - j_in])
        sv = np.linalg.svd(basis, compute_uv=False)
        assume(sv[1] > 1e-3 * sv[0])  # skip nearly degenerate (collinear) corners
        pts = bezier_points(nodes, T_DENSE[::8])
        coef, *_ = np.linalg.lstsq(basis, (pts - j_in).T, rcond=None)
        residual = np.linalg.norm(basis @ coef - (pts - j_in).T, axis=0)
        size = np.linalg.norm(basis, axis=0).max()
        assert residual.max() <= 1e-9 * size  # in the triangle's plane
        bary = np.vstack([1 - coef.sum(axis=0), coef])
        assert bary.min() >= -1e-9


@settings(max_examples=60, derandomize=True, deadline=None)
@given(st.sampled_from([3, 4, 5, 8]).flatmap(_waypoints))
def test_alpha_one_hugs_the_polyline_closer_than_the_default(w):
    half = bezier_pieces(w, 0.5)
    one = bezier_pieces(w, 1.0)
    for p5, p1, corners in zip(half, one, piece_corners(w), strict=True):
        dev5 = _polyline_dist(bezier_points(p5, T_DENSE), corners).max()
        dev1 = _polyline_dist(bezier_points(p1, T_DENSE), corners).max()
        assume(dev5 > 1e-6)  # a straight "corner" has nothing to hug
        assert dev1 < dev5
        corner5 = np.linalg.norm(bezier_points(p5, T_DENSE) - corners[1], axis=1).min()
        corner1 = np.linalg.norm(bezier_points(p1, T_DENSE) - corners[1], axis=1).min()
        assert corner1 < corner5


def test_changing_one_alpha_leaves_the_other_pieces_unchanged():
    w = np.array([[0, 0, 0], [1000, 0, 0], [1000, 1000, 0], [2000, 1000, 500], [2000, 2000, 900.0]])
    base = bezier_pieces(w, [0.5, 0.5, 0.5])
    moved = bezier_pieces(w, [0.5, 0.9, 0.5])
    np.testing.assert_array_equal(base[0], moved[0])
    np.testing.assert_array_equal(base[2], moved[2])
    assert not np.allclose(base[1], moved[1])


@pytest.mark.parametrize(
    ("waypoints", "alphas", "message"),
    [
        (np.zeros((4, 2)), 0.5, "(m, 3)"),
        (np.zeros((1, 3)), 0.5, "at least 2"),
        ([[0, 0, 0], [1, 0, 0], [1, 0, 0]], 0.5, "coincide"),
        ([[0, 0, 0], [1, 0, 0], [1, 1, 0]], 1.5, "[0, 1]"),
        ([[0, 0, 0], [1, 0, 0], [1, 1, 0], [2, 1, 0]], [0.5, 0.5, 0.5], "2 alphas"),
        ([[0, 0, 0], [np.nan, 0, 0], [1, 1, 0]], 0.5, "finite"),
    ],
)
def test_bad_input_is_rejected_with_a_message_naming_the_problem(waypoints, alphas, message):
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(")", r"\)")):
        bezier_pieces(waypoints, alphas)


def test_evaluation_rejects_parameters_outside_the_unit_interval():
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        bezier_points([[0, 0, 0], [1, 0, 0]], 1.5)


def test_docstring_examples_hold():
    result = doctest.testmod(bezier)
    assert result.attempted > 0
    assert result.failed == 0


# ------------------------------------------------------------------------- alpha tuning


def _corner_scene(offset_m: float):
    """A path turning around a sphere: A* legs pass ``offset_m`` from its centre."""
    c = np.array([2000.0, 2000.0, 2000.0])
    sphere = Sphere(tuple(c), 800.0)
    world = World(CUBE, [sphere], clearance_m=30.0)
    w = np.array(
        [
            [200.0, c[1] - offset_m, c[2]],
            [c[0] + offset_m, c[1] - offset_m, c[2]],
            [c[0] + offset_m, 3800.0, c[2]],
        ]
    )
    return world, w, sphere


def test_alpha_tuning_pulls_a_corner_cutting_curve_off_the_obstacle():
    world, w, sphere = _corner_scene(900.0)
    assert np.all(world.segments_free(w[:-1], w[1:]))
    required = 35.0
    default = bezier_pieces(w, 0.5)[0]
    assert _sphere_clearance(bezier_points(default, T_DENSE), [sphere]).min() < required

    sp = smooth_path(world, w, required_clearance_m=required)

    (piece,) = sp.pieces
    assert not piece.fell_back
    assert 0.5 < piece.alpha < 1.0
    assert sp.alpha_tries == piece.alpha_tries >= 2
    true_clearance = _sphere_clearance(sp.points(np.linspace(0, 1, 20001)), [sphere]).min()
    assert true_clearance >= required
    assert piece.clearance_m <= true_clearance  # the reported bound is a lower bound
    # The previous alpha step would not have been enough (it was tried and rejected).
    lower = bezier_pieces(w, round(piece.alpha - 0.1, 10))[0]
    assert _sphere_clearance(bezier_points(lower, T_DENSE), [sphere]).min() < required + 0.5


def test_a_clear_corner_keeps_the_default_alpha_after_one_try():
    world, w, _ = _corner_scene(1400.0)
    sp = smooth_path(world, w, required_clearance_m=35.0)
    assert sp.alphas == (0.5,)
    assert sp.fell_back == (False,)
    assert sp.alpha_tries == 1


def _five_waypoint_scene(with_corner_obstacle: bool):
    w = np.array(
        [
            [200.0, 200.0, 500.0],
            [1800.0, 400.0, 900.0],
            [2000.0, 2200.0, 1500.0],
            [3200.0, 2600.0, 2400.0],
            [3800.0, 3800.0, 3000.0],
        ]
    )
    spheres = [Sphere((600.0, 2500.0, 2500.0), 300.0)]
    if with_corner_obstacle:
        # A ball inside the corner at A_3, centred 140 m from it along the bisector: it keeps
        # 71 m from both A* legs, but every curve around A_3 (alpha 0.5 .. 1 cross the
        # bisector 190 .. 97 m from A_3) comes within the required clearance of it.
        u_in = (w[1] - w[2]) / np.linalg.norm(w[1] - w[2])
        u_out = (w[3] - w[2]) / np.linalg.norm(w[3] - w[2])
        bis = (u_in + u_out) / np.linalg.norm(u_in + u_out)
        spheres.append(Sphere(tuple(w[2] + 140.0 * bis), 50.0))
    return World(CUBE, spheres, clearance_m=30.0), w, spheres


def test_an_unclearable_corner_falls_back_to_the_astar_legs_only_there():
    world, w, spheres = _five_waypoint_scene(with_corner_obstacle=True)
    assert np.all(world.segments_free(w[:-1], w[1:]))

    sp = smooth_path(world, w, required_clearance_m=35.0)

    assert sp.fell_back == (False, True, False)
    assert sp.alphas[0] == 0.5 and sp.alphas[2] == 0.5
    middle = sp.pieces[1]
    assert middle.alpha_tries == 6  # 0.5, 0.6, ..., 1.0
    np.testing.assert_allclose(middle.corners_m[1], w[2])
    # The flown middle piece is the polyline J_in -> A_3 -> J_out, through the corner.
    flown = sp.points(np.linspace(1.0, 2.0, 2001))
    assert _polyline_dist(flown, middle.corners_m).max() < 1e-9
    np.testing.assert_allclose(sp.points(1.5)[0], w[2])
    dense = sp.points(np.linspace(0.0, 3.0, 30001))
    assert _sphere_clearance(dense, spheres).min() >= 30.0


def test_pieces_are_tuned_independently():
    world, w, _ = _five_waypoint_scene(with_corner_obstacle=False)
    sp = smooth_path(world, w, required_clearance_m=35.0)
    assert sp.fell_back == (False, False, False)
    assert sp.alphas == (0.5, 0.5, 0.5)
    assert sp.alpha_tries == 3


def test_smoothing_fails_loudly_when_the_astar_legs_themselves_collide():
    c = (2000.0, 2000.0, 2000.0)
    world = World(CUBE, [Sphere(c, 300.0)], clearance_m=30.0)
    # The corner A_2 sits right at the sphere: no curve and no fallback leg is free.
    w = np.array([[1000.0, 1700.0, 2000.0], [2000.0, 1690.0, 2000.0], [2300.0, 3000.0, 2000.0]])
    with pytest.raises(PlanningError, match="not collision-free"):
        smooth_path(world, w, required_clearance_m=35.0)


def test_a_two_waypoint_path_is_the_straight_leg():
    world = World(CUBE, [Sphere((2000.0, 2000.0, 2000.0), 300.0)], clearance_m=30.0)
    w = np.array([[100.0, 100.0, 100.0], [3900.0, 100.0, 3900.0]])
    sp = smooth_path(world, w, required_clearance_m=35.0)
    (piece,) = sp.pieces
    assert piece.degree == 1 and piece.is_polyline
    np.testing.assert_allclose(sp.points([0.0, 0.5, 1.0]), [w[0], (w[0] + w[1]) / 2, w[1]])


def test_a_curve_leaving_the_flight_volume_is_not_accepted():
    # Waypoints on the top face: the curve is inside the (convex) volume; a waypoint above it
    # makes every curve leave it, and the fallback legs are then not free either.
    world = World(CUBE, [], clearance_m=30.0)
    inside = np.array([[100.0, 100.0, 4000.0], [2000.0, 100.0, 4000.0], [2000.0, 2000.0, 4000.0]])
    assert smooth_path(world, inside, required_clearance_m=35.0).fell_back == (False,)
    outside = inside + [0.0, 0.0, 10.0]
    with pytest.raises(PlanningError):
        smooth_path(world, outside, required_clearance_m=35.0)


def test_curve_keeps_clearance_answers_by_the_exact_distance_within_the_chord_bound():
    from mavplan.geometry import Bounds, Sphere, World
    from mavplan.planning.bezier import bezier_points, curve_keeps_clearance

    nodes = np.array([[0.0, 0.0, 50.0], [500.0, 400.0, 50.0], [1000.0, 0.0, 50.0]])
    world = World(Bounds((-100, -100, 0), (1100, 600, 100)), [Sphere((500, 0, 50), 50)], 0.0)
    dense = bezier_points(nodes, np.linspace(0, 1, 20001))
    true_clearance = float(np.min(np.linalg.norm(dense - [500, 0, 50], axis=1))) - 50
    assert curve_keeps_clearance(world, nodes, true_clearance - 1.0, max_chord_error_m=0.5)
    assert not curve_keeps_clearance(world, nodes, true_clearance + 0.01, max_chord_error_m=0.5)


# ------------------------------------------------------- the clearance test's shortcuts


def _every_chord_keeps(world, nodes, required_m, max_chord_error_m=0.5) -> bool:
    """The definition: every chord of chord_parameters keeps required + its bound."""
    t, err_m = bezier.chord_parameters(nodes, max_chord_error_m)
    p = bezier_points(nodes, t)
    return bool(np.all(world.with_clearance(required_m + err_m).segments_free(p[:-1], p[1:])))


@st.composite
def _curve_near_obstacles(draw):
    """A degree 4..8 curve of a few hundred metres and spheres around it, some near it."""
    degree = draw(st.integers(4, 8))
    start = np.array(draw(st.tuples(*[st.floats(500.0, 3500.0)] * 3)))
    steps = draw(
        st.lists(st.tuples(*[st.floats(-150.0, 150.0)] * 3), min_size=degree, max_size=degree)
    )
    nodes = np.vstack([start, start + np.cumsum(steps, axis=0)])
    spheres = []
    for _ in range(draw(st.integers(1, 4))):
        at = draw(st.floats(0.0, 1.0))
        offset = np.array(draw(st.tuples(*[st.floats(-120.0, 120.0)] * 3)))
        centre = bezier_points(nodes, at)[0] + offset
        spheres.append(Sphere(tuple(centre), draw(st.floats(5.0, 60.0))))
    required = draw(st.floats(0.0, 80.0))
    return nodes, spheres, required


@settings(max_examples=150, deadline=None)
@given(_curve_near_obstacles(), st.floats(0.0, 1.0))
def test_the_clearance_test_answers_as_testing_every_chord_at_once(case, hint):
    # Its order (around a hint), the chord alone first, and the long-chord certificates only
    # change how soon it knows, never what it answers.
    nodes, spheres, required = case
    world = World(CUBE, spheres, clearance_m=0.0)
    expected = _every_chord_keeps(world, nodes, required)
    assert bezier.curve_keeps_clearance(world, nodes, required, 0.5) == expected
    assert bezier._keeps_clearance(world, nodes, required, 0.5, hint)[0] == expected
    corner = nodes[len(nodes) // 2]
    assert bezier._keeps_clearance(world, nodes, required, 0.5, hint, corner)[0] == expected


@settings(max_examples=150, deadline=None)
@given(
    st.lists(st.floats(3980.0, 4010.0), min_size=9, max_size=9),
    st.floats(0.0, 1.0),
)
def test_a_curve_grazing_the_ceiling_is_answered_as_by_every_chord(heights, hint):
    # Near the top face the samples the long chords join can be inside the volume while
    # others between them are not; only the short chords' ends decide then.
    nodes = np.column_stack([np.linspace(100.0, 3900.0, 9), np.full(9, 2000.0), heights])
    world = World(CUBE, [Sphere((2000.0, 2000.0, 3000.0), 100.0)], clearance_m=0.0)
    expected = _every_chord_keeps(world, nodes, 0.0)
    assert bezier._keeps_clearance(world, nodes, 0.0, 0.5, hint)[0] == expected


def _reference_alphas(world, w, required_m):
    """smooth_path's alpha tuning (section 4.1.3) with the definition of the test."""
    out = []
    schedule = bezier._alpha_schedule(0.5, 0.1, 6)
    n = bezier._n_pieces(len(w))
    for j in range(n):
        chosen = None
        for a in schedule:
            nodes = bezier._build(w, np.full(n, a), j)
            if bezier._nodes_in_bounds(world, nodes) and _every_chord_keeps(
                world, nodes, required_m
            ):
                chosen = a
                break
        out.append(chosen)
    return out


@pytest.mark.parametrize("with_corner_obstacle", [False, True])
def test_smoothing_picks_the_alphas_the_definition_picks(with_corner_obstacle):
    world, w, _ = _five_waypoint_scene(with_corner_obstacle)
    sp = smooth_path(world, w, required_clearance_m=35.0)
    expected = _reference_alphas(world, w, 35.0)
    assert [None if p.fell_back else p.alpha for p in sp.pieces] == expected


def test_chord_points_are_the_curve_at_the_chord_parameters():
    nodes = bezier_pieces(WAYPOINTS_FOR_CHORDS, 0.5)[1]
    t, err_m = bezier.chord_parameters(nodes, 0.2)
    points, chord_err_m = bezier.chord_points(nodes, 0.2)
    assert np.array_equal(points, bezier_points(nodes, t))  # the same numbers, bit for bit
    assert chord_err_m == err_m
    again, _ = bezier.chord_points(nodes, 0.2)  # from the cached basis
    assert np.array_equal(again, points)
    with pytest.raises(ValueError, match="positive number of metres"):
        bezier.chord_points(nodes, 0.0)


WAYPOINTS_FOR_CHORDS = np.array(
    [[0.0, 0.0, 0.0], [1000.0, 0.0, 0.0], [1000.0, 1000.0, 200.0], [2000.0, 1000.0, 500.0]]
)
