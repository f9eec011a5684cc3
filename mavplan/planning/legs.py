"""Sample a smoothed path into few straight mission legs (path-in, path-out).

A multirotor mission flies straight legs between waypoints, so the Bezier path from
:func:`mavplan.planning.bezier.smooth_path` is replaced by the fewest waypoints (greedy
farthest reach) whose legs stay within ``path_tolerance_m`` of the curve and are free in the
world.

Why the tolerance is rigorous: the curve is sampled densely enough that each chord between
consecutive samples stays within ``e`` of the curve (``max|C''| dt^2 / 8``, see
:func:`mavplan.planning.bezier.chord_parameters`). Distance to a segment is convex, so along a
sample chord it is largest at a sample; hence every curve point of a leg's span is within
``max_k dist(s_k, leg) + e`` of the leg, and a leg is accepted only when that is
``<= path_tolerance_m``. Conversely every leg point is within the same distance of the curve: the
curve span runs continuously from one end of the leg to the other, so its projection onto the
leg covers the whole leg.
"""

from __future__ import annotations

import math

import numpy as np

from mavplan.errors import PlanningError
from mavplan.planning.bezier import SmoothPath, chord_points
from mavplan.planning.budget import MAX_CHORDS_PER_PIECE, NO_DEADLINE, Deadline

__all__ = ["dense_path_samples", "sample_legs"]

#: Candidate leg ends tried at once: the window starts near twice the previous leg's span (legs
#: along one curve are alike), and doubles while the farthest candidate is still acceptable.
_MIN_WINDOW = 16
_MAX_WINDOW = 512
#: Legs whose deviation _span_deviation computes at a time.
_SPAN_ROWS = 64
#: _OUTSIDE_SPAN[j, k]: sample k (local index) is not inside the span of leg j (k >= j).
_OUTSIDE_SPAN = np.triu(np.ones((_MAX_WINDOW, _MAX_WINDOW - 1), dtype=bool))
_OUTSIDE_SPAN.flags.writeable = False
#: Most dense samples along a whole path (24 bytes each).
_MAX_PATH_SAMPLES = 4 * MAX_CHORDS_PER_PIECE


def dense_path_samples(
    smooth_path: SmoothPath, max_chord_error_m: float
) -> tuple[np.ndarray, np.ndarray, float]:
    """Dense points along a smoothed path whose chords stay within a bound of it.

    Args:
        smooth_path: the path.
        max_chord_error_m: wanted bound on the distance between the path and the polyline
            through the samples, metres, ``> 0``.

    Returns:
        ``(points_m (n, 3), mandatory (n,) bool, error_m)``: the samples in path order (first and
        last are ``A_1`` and ``A_m`` exactly), which of them must be waypoints (the path ends and
        the corners of fallback polylines), and the achieved chord error bound in metres
        (``0`` where the path is straight).

    Raises:
        ValueError: if ``max_chord_error_m`` is not positive.
    """
    points = [smooth_path.start_m[None, :]]
    mandatory = [np.array([True])]
    err_m = 0.0
    total = 0
    for piece in smooth_path.pieces:
        if piece.is_polyline:
            # Straight legs: only their corners; the corners of a fallback are flown exactly.
            c = piece.corners_m[1:]
            flags = np.zeros(len(c), dtype=bool)
            flags[:-1] = True  # the corner A (the end joint is an ordinary sample)
        else:
            c, e = chord_points(piece.nodes_m, max_chord_error_m)
            total += len(c)
            if total > _MAX_PATH_SAMPLES:
                raise ValueError(
                    f"a sample error of {max_chord_error_m:g} m needs more than "
                    f"{_MAX_PATH_SAMPLES} samples along this path; use a larger path tolerance"
                )
            err_m = max(err_m, e)
            c = c[1:]
            flags = np.zeros(len(c), dtype=bool)
        points.append(c)
        mandatory.append(flags)
    pts = np.concatenate(points)
    flags = np.concatenate(mandatory)
    pts[-1] = smooth_path.end_m
    flags[-1] = True
    return pts, flags, err_m


def _span_deviation(points: np.ndarray, i: int, hi: int) -> np.ndarray:
    """For each ``j`` in ``i+1 .. hi``: max distance of samples ``i+1 .. j-1`` to leg ``(i, j)``."""
    a = points[i]
    b = points[i + 1 : hi + 1]  # candidate leg ends, (w, 3)
    q = points[i + 1 : hi]  # interior samples, (w - 1, 3)
    ab = b - a
    ab2 = np.einsum("ij,ij->i", ab, ab)
    denom = np.where(ab2 > 0.0, ab2, 1.0)
    aq = q - a
    w = b.shape[0]
    out = np.zeros(w)  # leg 0 (to the next sample) spans no sample
    # _SPAN_ROWS legs at a time, each against the samples before the block's last end only
    # (the later ones are outside every span of the block): half the pairs, and arrays that
    # stay in the cache (measured 2.5x faster than the whole square with 200 candidates).
    for r0 in range(1, w, _SPAN_ROWS):
        r1 = min(r0 + _SPAN_ROWS, w)
        ab_rows, aq_cols = ab[r0:r1], aq[: r1 - 1]
        # t[j, k]: projection parameter of sample k on leg j, clipped to the segment. The
        # products are summed one coordinate at a time: a BLAS product with an inner
        # dimension of 3 gains nothing, and its threads cost milliseconds on a busy machine.
        t = ab_rows[:, 0, None] * aq_cols[None, :, 0]
        t += ab_rows[:, 1, None] * aq_cols[None, :, 1]
        t += ab_rows[:, 2, None] * aq_cols[None, :, 2]
        t /= denom[r0:r1, None]
        np.clip(t, 0.0, 1.0, out=t)
        # The squared distance |aq_k - t ab_j|^2, one coordinate at a time (no (w, w - 1, 3)
        # temporaries); the square root (monotone) is taken of each leg's largest only.
        d2 = np.zeros_like(t)
        for c in range(3):
            diff = t * ab_rows[:, c, None]
            np.subtract(aq_cols[None, :, c], diff, out=diff)
            diff *= diff
            d2 += diff
        # Only samples strictly inside the span of leg j count (k < j in local indices).
        np.copyto(d2, 0.0, where=_OUTSIDE_SPAN[r0:r1, : r1 - 1])
        out[r0:r1] = np.sqrt(d2.max(axis=1))
    return out


def sample_legs(
    world,
    smooth_path: SmoothPath,
    *,
    path_tolerance_m: float,
    clearance_m: float | None = None,
    max_sample_error_m: float | None = None,
    deadline: Deadline = NO_DEADLINE,
) -> np.ndarray:
    """The fewest (greedy) waypoints whose legs stay within tolerance of the path and are free.

    From each waypoint the leg is extended to the farthest dense sample (see
    :func:`dense_path_samples`) such that every path point of the span lies within
    ``path_tolerance_m`` of the leg (rigorous bound, module docstring) and the leg is free
    (``world.segments_free``); fallback corners are always waypoints.

    Args:
        world: a ``mavplan.geometry.World``.
        smooth_path: the smoothed path.
        path_tolerance_m: largest distance between a leg and the path it replaces, metres,
            ``> 0``.
        clearance_m: clearance the legs must keep, metres; ``None`` uses ``world.clearance_m``.
        max_sample_error_m: chord error of the dense sampling, metres, ``0 < e < tolerance``;
            ``None`` uses a tenth of the tolerance.
        deadline: checked before every leg;
            :class:`~mavplan.planning.budget.PlanningTimeout` when it passes.

    Returns:
        ``(k, 3)`` waypoints in ENU metres, ``k >= 2``; the first is ``A_1`` and the last ``A_m``
        exactly.

    Raises:
        ValueError: for a non-positive tolerance or a sample error not below it, or a
            sample error so small that a piece would need more than
            ``MAX_CHORDS_PER_PIECE`` samples (the message gives the smallest accepted).
        PlanningError: if no free leg leaves some sample (the path lacks the clearance it was
            smoothed for).
    """
    if not (path_tolerance_m > 0.0 and math.isfinite(path_tolerance_m)):
        raise ValueError(f"path_tolerance_m should be a positive number, not {path_tolerance_m}")
    e_req = path_tolerance_m / 10.0 if max_sample_error_m is None else float(max_sample_error_m)
    if not (0.0 < e_req < path_tolerance_m):
        raise ValueError(
            f"max_sample_error_m should lie in (0, path_tolerance_m = {path_tolerance_m}), "
            f"not {max_sample_error_m}"
        )
    if clearance_m is not None:
        world = world.with_clearance(clearance_m)

    pts, mandatory, err_m = dense_path_samples(smooth_path, e_req)
    budget_m = path_tolerance_m - err_m
    stops = np.flatnonzero(mandatory)
    out = [0]
    i = 0
    last = len(pts) - 1
    prev_span = _MIN_WINDOW
    while i < last:
        deadline.check("leg sampling")
        stop = int(stops[np.searchsorted(stops, i, side="right")])
        window = min(max(_MIN_WINDOW, 2 * prev_span), _MAX_WINDOW, stop - i)
        while True:
            hi = i + window
            dev = _span_deviation(pts, i, hi)
            cand = i + 1 + np.flatnonzero(dev <= budget_m)  # increasing
            best = -1
            if cand.size:
                # Usually the farthest candidate is free: test it alone first, then all.
                if world.segment_free(pts[i], pts[cand[-1]]):
                    best = int(cand[-1])
                else:
                    free = np.asarray(
                        world.segments_free(np.repeat(pts[i][None], cand.size, 0), pts[cand]),
                        dtype=bool,
                    )
                    if np.any(free):
                        best = int(cand[np.flatnonzero(free)[-1]])
            if best == hi and hi < stop and window < _MAX_WINDOW:
                window = min(2 * window, stop - i, _MAX_WINDOW)
                continue
            break
        if best < 0:
            raise PlanningError(
                f"no collision-free leg leaves path point {pts[i].tolist()} within "
                f"{path_tolerance_m} m of the smoothed path (it lacks the required clearance)"
            )
        out.append(best)
        prev_span = best - i
        i = best
    legs = pts[out].copy()
    legs[0] = smooth_path.start_m
    legs[-1] = smooth_path.end_m
    return legs
