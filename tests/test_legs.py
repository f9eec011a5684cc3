"""Tests of sampling a smoothed path into straight mission legs."""

from __future__ import annotations

from itertools import pairwise

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mavplan.errors import PlanningError
from mavplan.geometry import Bounds, Sphere, World
from mavplan.planning.bezier import smooth_path
from mavplan.planning.legs import sample_legs

CUBE = Bounds((0.0, 0.0, 0.0), (4000.0, 4000.0, 4000.0))
WAYPOINTS_5 = np.array(
    [
        [200.0, 200.0, 500.0],
        [1800.0, 400.0, 900.0],
        [2000.0, 2200.0, 1500.0],
        [3200.0, 2600.0, 2400.0],
        [3800.0, 3800.0, 3000.0],
    ]
)


def _seg_dist(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ab = b - a
    t = np.clip((p - a) @ ab / (ab @ ab), 0.0, 1.0)
    return np.linalg.norm(p - (a + t[:, None] * ab), axis=1)


def _dense(sp, per_piece: int = 20000) -> np.ndarray:
    """The smoothed path evaluated independently of the leg sampler, densely."""
    return sp.points(np.linspace(0.0, len(sp.pieces), per_piece * len(sp.pieces) + 1))


def _assert_hausdorff_within(legs: np.ndarray, curve: np.ndarray, tol_m: float) -> None:
    """Every curve point is within tol of its span's leg, every leg point within tol of the
    curve (checked on dense samples, with the sample spacing as slack for the second)."""
    # Map each leg end to its dense index (leg ends are curve points).
    idx = [int(np.argmin(np.linalg.norm(curve - p, axis=1))) for p in legs]
    assert idx == sorted(idx)
    spacing = np.linalg.norm(np.diff(curve, axis=0), axis=1).max()
    for (i, j), (a, b) in zip(pairwise(idx), pairwise(legs), strict=True):
        assert _seg_dist(curve[i : j + 1], a, b).max() <= tol_m + 1e-6
        s = np.linspace(0.0, 1.0, 50)[:, None]
        leg_pts = a + s * (b - a)
        span = curve[i : j + 1]
        nearest = np.min(np.linalg.norm(leg_pts[:, None, :] - span[None, ::4, :], axis=2), axis=1)
        assert nearest.max() <= tol_m + 4 * spacing + 1e-6


def _inner_bisector(k: int) -> np.ndarray:
    """Unit vector from corner WAYPOINTS_5[k] into the inside of its turn."""
    w = WAYPOINTS_5
    u_in = (w[k - 1] - w[k]) / np.linalg.norm(w[k - 1] - w[k])
    u_out = (w[k + 1] - w[k]) / np.linalg.norm(w[k + 1] - w[k])
    return (u_in + u_out) / np.linalg.norm(u_in + u_out)


def _world(extra=()):
    spheres = [
        # Inside the turn at A_2, 171 m from the A* legs: the default curve cuts too close
        # and alpha tuning pulls the first piece off it.
        Sphere(tuple(WAYPOINTS_5[1] + 400.0 * _inner_bisector(1)), 150.0),
        Sphere((600.0, 2500.0, 2500.0), 300.0),
        Sphere((3000.0, 3300.0, 2000.0), 250.0),
        *extra,
    ]
    return World(CUBE, spheres, clearance_m=30.0), spheres


def test_legs_stay_within_tolerance_of_the_curve_and_are_free():
    world, _ = _world()
    sp = smooth_path(world, WAYPOINTS_5, required_clearance_m=35.0)
    assert sp.alphas[0] > 0.5 and not any(sp.fell_back)
    legs = sample_legs(world, sp, path_tolerance_m=5.0)
    assert 2 < len(legs) < 200
    assert np.all(world.segments_free(legs[:-1], legs[1:]))
    _assert_hausdorff_within(legs, _dense(sp), 5.0)


def test_first_and_last_waypoints_are_the_path_ends_exactly():
    world, _ = _world()
    sp = smooth_path(world, WAYPOINTS_5, required_clearance_m=35.0)
    legs = sample_legs(world, sp, path_tolerance_m=5.0)
    assert np.array_equal(legs[0], WAYPOINTS_5[0])
    assert np.array_equal(legs[-1], WAYPOINTS_5[-1])


def test_a_larger_tolerance_needs_fewer_legs():
    world, _ = _world()
    sp = smooth_path(world, WAYPOINTS_5, required_clearance_m=35.0)
    counts = [len(sample_legs(world, sp, path_tolerance_m=tol)) for tol in (1.0, 5.0, 25.0)]
    assert counts[0] > counts[1] > counts[2]


@settings(max_examples=25, derandomize=True, deadline=None)
@given(
    st.lists(
        st.tuples(*(st.floats(100.0, 3900.0),) * 3), min_size=3, max_size=6, unique=True
    ).filter(lambda p: np.all(np.linalg.norm(np.diff(np.array(p), axis=0), axis=1) >= 100.0)),
    st.sampled_from([2.0, 5.0, 20.0]),
)
def test_legs_follow_any_smoothed_path_within_tolerance(points, tol_m):
    world = World(CUBE, [], clearance_m=30.0)
    w = np.array(points)
    sp = smooth_path(world, w, required_clearance_m=30.0 + tol_m)
    legs = sample_legs(world, sp, path_tolerance_m=tol_m)
    assert np.array_equal(legs[0], w[0]) and np.array_equal(legs[-1], w[-1])
    _assert_hausdorff_within(legs, _dense(sp, per_piece=4000), tol_m)


def test_a_fallback_corner_is_flown_exactly():
    w = WAYPOINTS_5
    # A ball inside the corner A_3 that every curve around it comes too close to.
    world, _ = _world([Sphere(tuple(w[2] + 140.0 * _inner_bisector(2)), 50.0)])
    sp = smooth_path(world, w, required_clearance_m=35.0)
    assert sp.fell_back == (False, True, False)

    legs = sample_legs(world, sp, path_tolerance_m=5.0)

    assert np.any(np.all(legs == w[2], axis=1))  # the corner itself is a waypoint
    assert np.all(world.segments_free(legs[:-1], legs[1:]))
    _assert_hausdorff_within(legs, _dense(sp), 5.0)


def test_a_straight_path_is_one_leg():
    world, _ = _world()
    w = np.array([[100.0, 100.0, 3900.0], [3900.0, 3900.0, 3900.0]])
    sp = smooth_path(world, w, required_clearance_m=35.0)
    legs = sample_legs(world, sp, path_tolerance_m=5.0)
    np.testing.assert_array_equal(legs, w)


def test_legs_too_close_to_an_obstacle_for_the_requested_clearance_raise():
    # Smoothed for 0 m clearance, the path starts 10 m from a ball; legs with 30 m
    # clearance cannot be made free there.
    w = np.array([[500.0, 1690.0, 2000.0], [3500.0, 1690.0, 2000.0], [3500.0, 3500.0, 2000.0]])
    world0 = World(CUBE, [Sphere((500.0, 1380.0, 2000.0), 300.0)], clearance_m=0.0)
    sp = smooth_path(world0, w, required_clearance_m=0.0)
    assert len(sample_legs(world0, sp, path_tolerance_m=5.0)) >= 2
    with pytest.raises(PlanningError, match="collision-free leg"):
        sample_legs(world0, sp, path_tolerance_m=5.0, clearance_m=30.0)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"path_tolerance_m": 0.0}, "path_tolerance_m"),
        ({"path_tolerance_m": -1.0}, "path_tolerance_m"),
        ({"path_tolerance_m": 5.0, "max_sample_error_m": 5.0}, "max_sample_error_m"),
    ],
)
def test_bad_tolerances_are_rejected(kwargs, message):
    world, _ = _world()
    sp = smooth_path(world, WAYPOINTS_5, required_clearance_m=35.0)
    with pytest.raises(ValueError, match=message):
        sample_legs(world, sp, **kwargs)


@settings(max_examples=60, deadline=None)
@given(
    st.integers(1, 40),
    st.lists(st.tuples(*[st.floats(-50.0, 50.0)] * 3), min_size=45, max_size=45),
)
def test_span_deviation_is_the_largest_distance_of_the_inner_samples_to_each_leg(w, steps):
    from mavplan.planning.legs import _span_deviation

    points = 1000.0 + np.cumsum(np.array(steps), axis=0)
    got = _span_deviation(points, 2, 2 + w)
    for j in range(1, w + 1):
        inner = points[3 : 2 + j]  # samples strictly inside the span of leg 2 -> 2 + j
        a, b = points[2], points[2 + j]
        want = _seg_dist(inner, a, b).max() if len(inner) and np.any(b != a) else 0.0
        if np.all(b == a) and len(inner):
            want = np.linalg.norm(inner - a, axis=1).max()
        assert got[j - 1] == pytest.approx(want, abs=1e-9)
