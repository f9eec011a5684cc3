"""Piecewise Bezier smoothing of the improved A* path (paper section 3.4, eqs 10-42; 4.1.3).

The improved A* returns waypoints ``A_1 .. A_m`` (ENU metres) joined by collision-free legs.
This module replaces the sharp corners by Bezier curves (eq 10, Bernstein basis eq 11):

* ``m = 2``: the straight leg itself (a degree-1 piece).
* ``m = 3``: one 4th-order curve (eqs 18-22).
* ``m > 3``: ``m - 2`` pieces, one per interior corner ``A_2 .. A_{m-1}``; the first and the
  last are 6th order, the middle ones 8th order (two 6th-order pieces for ``m = 4``). Pieces
  join at the midpoints ``J`` of the interior legs ``A_{k+1} A_{k+2}`` (eqs 27, 28, 38).

Every control node of a piece lies on the two half-legs around its corner ``A``, so by the
convex hull property the piece lies in the triangle ``(J_in, A, J_out)`` (``J_in = A_1`` for
the first piece, ``J_out = A_m`` for the last). At each joint the curves are C2: both first
derivatives equal ``(L / 2) u`` (leg length ``L``, unit direction ``u``; eq 15) and both second
derivatives are zero (eq 17 in the form of eq 13).

Resolution of the paper's typos (the printed equations cannot all hold at once):

* eq 22 prints ``N3 = N0 + (1 - alpha) N0N4``, which puts ``N3`` on the chord ``A1 A3`` and makes
  ``alpha -> 1`` pull it towards ``A1``; we use the mirror of eq 21, ``N3 = A3 + alpha (A2 - A3)``.
* eq 27 (``1N6 = 2N0 + 0.5 1N2->2N4``) is self-referential; ``J`` is the midpoint of ``A2 A3``.
* eq 30 as printed places ``1N3`` beyond the joint; we mirror eq 29:
  ``1N3 = A2 + (1 - alpha)(J - A2)``.
* eq 32 refers to itself; we mirror eq 29: ``N5 = A_{m-1} + (1 - alpha)(A_m - A_{m-1})``.
* eq 40 as printed refers to the next piece; we mirror eq 39: ``N5 = A + (1 - alpha)(J_out - A)``.
* eq 17 prints ``+ 2 N0`` where the second difference needs ``+ N0`` (eq 13); eq 13's second
  control nodes need the factor ``n (n - 1)``, not ``n``.
* "alpha in {0, 1}" is the interval ``[0, 1]``; the default is 0.5.

The interconnected nodes (eqs 33-36, 41, 42) are placed on the leg through the joint:
before it ``N_{p-1} = J - a_p u``, ``N_{p-2} = J - 2 a_p u``; after it ``N1 = J + a_q u``,
``N2 = J + 2 a_q u``, with ``p a_p = q a_q = L / 2`` (degrees ``p`` before, ``q`` after). They do
not depend on alpha, so each piece's alpha is tuned on its own (section 4.1.3).

One curve's evaluation, derivatives and chords are :mod:`mavplan.planning.bezier_curve`'s
(re-exported here).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from mavplan.errors import PlanningError
from mavplan.planning.bezier_curve import (
    _check_nodes,
    _check_t,
    _chord_count,
    _chord_points,
    bezier_derivative,
    bezier_points,
    chord_parameters,
    chord_points,
    derivative_nodes,
    max_second_derivative_m,
)
from mavplan.planning.budget import NO_DEADLINE, Deadline

__all__ = [
    "BezierPiece",
    "SmoothPath",
    "bezier_derivative",
    "bezier_pieces",
    "bezier_points",
    "chord_parameters",
    "chord_points",
    "curve_keeps_clearance",
    "derivative_nodes",
    "max_second_derivative_m",
    "piece_corners",
    "smooth_path",
]

_log = logging.getLogger(__name__)

#: Degrees of the pieces (paper section 3.4).
DEGREE_SINGLE = 4  # m = 3
DEGREE_END = 6  # first and last piece for m > 3
DEGREE_MIDDLE = 8  # middle pieces for m > 4
#: Chords of the first batch :func:`curve_keeps_clearance` tests (then 4x as many each time).
_FIRST_CHORDS = 4
#: ... and at most this many at a time: a short batch of short chords is decided by the
#: world's scalar kernels (measured: the stage 1.6-2x faster with 1000-5000 obstacles than
#: with batches growing past 16 into the vectorised path, the same elsewhere).
_MAX_CHORDS_PER_BATCH = 16
_MANY_CHORDS = 1024
#: The coarse certificates of :func:`curve_keeps_clearance`: each tests every ``k``-th sample's
#: chord, first ``k = 8``, then ``k = 2``; only curves of more chords than ``k`` try one.
_COARSE_STEPS = (8, 2)
#: Added to a coarse certificate's clearance, metres: far above the rounding of the points and
#: of the world's distances (1e-9 m), far below anything a mission notices.
_COARSE_MARGIN_M = 1e-4


# ---------------------------------------------------------------------------------------------
# Construction (eqs 18-42)
# ---------------------------------------------------------------------------------------------


def _check_waypoints(waypoints_m: np.ndarray) -> np.ndarray:
    w = np.asarray(waypoints_m, dtype=float)
    if w.ndim != 2 or w.shape[1] != 3:
        raise ValueError(f"waypoints should be an (m, 3) array of ENU metres, not shape {w.shape}")
    if w.shape[0] < 2:
        raise ValueError(f"a path needs at least 2 waypoints, not {w.shape[0]}")
    if not np.all(np.isfinite(w)):
        raise ValueError("waypoints should be finite (found NaN or inf)")
    lengths = np.linalg.norm(np.diff(w, axis=0), axis=1)
    bad = np.flatnonzero(lengths <= 1e-9)
    if bad.size:
        k = int(bad[0])
        raise ValueError(
            f"waypoints {k} and {k + 1} coincide ({w[k].tolist()}); every leg needs a length"
        )
    return w


def _n_pieces(m: int) -> int:
    return 1 if m <= 3 else m - 2


def _check_alphas(alphas: float | Sequence[float] | np.ndarray, n_pieces: int) -> np.ndarray:
    a = np.asarray(alphas, dtype=float)
    if a.ndim == 0:
        a = np.full(n_pieces, float(a))
    if a.shape != (n_pieces,):
        raise ValueError(
            f"expected one alpha or {n_pieces} alphas (one per piece), not shape {a.shape}"
        )
    if np.any(~np.isfinite(a)) or np.any(a < 0.0) or np.any(a > 1.0):
        raise ValueError(f"alpha should lie in [0, 1], got {a.tolist()}")
    return a


def piece_corners(waypoints_m: np.ndarray) -> list[np.ndarray]:
    """The A* polyline ``(J_in, A, J_out)`` each piece replaces (for ``m = 2``: the leg).

    Args:
        waypoints_m: A* waypoints, shape ``(m, 3)``, metres.

    Returns:
        One array per piece: ``(3, 3)`` corners ``J_in, A, J_out``, or ``(2, 3)`` for ``m = 2``.
        ``J`` is the midpoint of an interior leg (eqs 27, 28, 38).

    Raises:
        ValueError: for malformed waypoints or coinciding consecutive waypoints.
    """
    w = _check_waypoints(waypoints_m)
    m = w.shape[0]
    if m == 2:
        return [w.copy()]
    out = []
    for j in range(_n_pieces(m)):
        j_in = w[0] if j == 0 else 0.5 * (w[j] + w[j + 1])
        j_out = w[m - 1] if j == m - 3 else 0.5 * (w[j + 1] + w[j + 2])
        out.append(np.array([j_in, w[j + 1], j_out]))
    return out


def _piece_nodes(w: np.ndarray, j: int, alpha: float) -> np.ndarray:
    """Control nodes of piece ``j`` (0-based) for ``m = len(w) > 3``."""
    m = w.shape[0]
    last = m - 3
    corner = w[j + 1]
    # Interconnected-node offsets (eqs 33-36, 41, 42): the step a_p u = (leg vector) / (2 p)
    # gives p a_p = L / 2 on both sides of the joint, hence equal first derivatives (eq 15) and
    # zero second derivatives (eq 17 / eq 13) at J.
    if j == 0:
        # First piece, 6th order (eqs 23, 24, 27, 29, 30 mirrored).
        j_out = 0.5 * (w[1] + w[2])
        step_out = (w[2] - w[1]) / (2.0 * DEGREE_END)
        return np.array(
            [
                w[0],  # eq 23
                w[0] + alpha * (w[1] - w[0]),  # eq 29
                w[1],  # eq 24
                w[1] + (1.0 - alpha) * (j_out - w[1]),  # eq 30, mirrored from eq 29
                j_out - 2.0 * step_out,  # eqs 33, 34
                j_out - step_out,
                j_out,  # eq 27 (midpoint of A2 A3)
            ]
        )
    j_in = 0.5 * (w[j] + w[j + 1])  # eqs 28, 38
    if j == last:
        # Last piece, 6th order (eqs 25, 26, 28, 31, 32 mirrored).
        step_in = (w[j + 1] - w[j]) / (2.0 * DEGREE_END)
        return np.array(
            [
                j_in,
                j_in + step_in,  # eqs 35, 36
                j_in + 2.0 * step_in,
                j_in + alpha * (corner - j_in),  # eq 31
                corner,  # eq 25
                corner + (1.0 - alpha) * (w[m - 1] - corner),  # eq 32, mirrored from eq 29
                w[m - 1],  # eq 26
            ]
        )
    # Middle piece, 8th order (eqs 37-42).
    j_out = 0.5 * (w[j + 1] + w[j + 2])
    step_in = (w[j + 1] - w[j]) / (2.0 * DEGREE_MIDDLE)
    step_out = (w[j + 2] - w[j + 1]) / (2.0 * DEGREE_MIDDLE)
    return np.array(
        [
            j_in,  # eq 38
            j_in + step_in,  # eqs 41, 42
            j_in + 2.0 * step_in,
            j_in + alpha * (corner - j_in),  # eq 39
            corner,  # eq 37
            corner + (1.0 - alpha) * (j_out - corner),  # eq 40, mirrored from eq 39
            j_out - 2.0 * step_out,  # eqs 41, 42
            j_out - step_out,
            j_out,  # eq 38
        ]
    )


def _build(w: np.ndarray, alphas: np.ndarray, j: int) -> np.ndarray:
    m = w.shape[0]
    if m == 2:
        return w.copy()
    if m == 3:
        a = alphas[0]
        return np.array(
            [
                w[0],  # eq 18
                w[0] + a * (w[1] - w[0]),  # eq 21
                w[1],  # eq 19
                w[2] + a * (w[1] - w[2]),  # eq 22, mirrored from eq 21
                w[2],  # eq 20
            ]
        )
    return _piece_nodes(w, j, float(alphas[j]))


def bezier_pieces(
    waypoints_m: np.ndarray, alphas: float | Sequence[float] | np.ndarray
) -> list[np.ndarray]:
    """Control nodes of the Bezier pieces that smooth an A* path (eqs 18-42; typos resolved
    as in the module docstring).

    Args:
        waypoints_m: A* waypoints ``A_1 .. A_m``, shape ``(m, 3)``, ENU metres; consecutive
            waypoints must differ.
        alphas: weighting factor(s) in ``[0, 1]``: one number for every piece, or one per piece
            (``1`` piece for ``m <= 3``, ``m - 2`` otherwise). ``alpha -> 1`` pulls a piece towards
            its corner; ``alpha = 0`` gives a zero end derivative at ``A_1`` / ``A_m``. Ignored
            (but still checked) for ``m = 2``.

    Returns:
        One ``(n + 1, 3)`` array of control nodes per piece, in path order: degree 1 for
        ``m = 2``, 4 for ``m = 3``, 6 for the first and last pieces and 8 for the middle ones
        when ``m > 3``. Consecutive pieces share their joint node and are C2 there.

    Raises:
        ValueError: for malformed or coinciding waypoints, or alphas of the wrong count or
            outside ``[0, 1]``.

    >>> [p.shape[0] - 1 for p in bezier_pieces([[0, 0, 0], [1, 0, 0], [1, 1, 0], [2, 1, 0],
    ...                                         [2, 2, 0]], 0.5)]
    [6, 8, 6]
    """
    w = _check_waypoints(waypoints_m)
    n = _n_pieces(w.shape[0])
    a = _check_alphas(alphas, n)
    return [_build(w, a, j) for j in range(n)]


# ---------------------------------------------------------------------------------------------
# alpha tuning against a world (section 4.1.3) and the local fallback
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class BezierPiece:
    """One piece of a smoothed path.

    Attributes:
        nodes_m: control nodes of the (last tried) curve, ``(n + 1, 3)`` metres.
        corners_m: the A* polyline this piece replaces, ``(J_in, A, J_out)`` (``(2, 3)`` for a
            straight ``m = 2`` path).
        alpha: the weighting factor of ``nodes_m``.
        fell_back: True when no alpha cleared the obstacles and the piece is flown as the
            polyline ``corners_m`` instead of the curve.
        clearance_m: guaranteed lower bound on the distance of the flown piece (curve, or
            polyline when ``fell_back``) to the obstacle surfaces, metres (``inf`` without
            obstacles).
        alpha_tries: how many alphas were tried for this piece.
    """

    nodes_m: np.ndarray
    corners_m: np.ndarray
    alpha: float
    fell_back: bool
    clearance_m: float
    alpha_tries: int

    @property
    def degree(self) -> int:
        """Degree of the Bezier curve (1 for a straight ``m = 2`` path)."""
        return self.nodes_m.shape[0] - 1

    @property
    def is_polyline(self) -> bool:
        """True when the piece is flown as straight legs (``corners_m``), not as a curve."""
        return self.fell_back or self.degree == 1

    def points(self, t: np.ndarray | float) -> np.ndarray:
        """Points of the flown piece at parameters ``t`` in ``[0, 1]``, ``(len(t), 3)`` metres.

        A fallback piece maps ``[0, 0.5]`` to ``J_in -> A`` and ``[0.5, 1]`` to ``A -> J_out``.
        """
        if not self.fell_back:
            return bezier_points(self.nodes_m, t)
        tt = _check_t(t)
        c = self.corners_m
        s = np.clip(2.0 * tt, 0.0, 2.0)
        k = np.minimum(s.astype(int), 1)
        f = (s - k)[:, None]
        return c[k] * (1.0 - f) + c[k + 1] * f


@dataclass(frozen=True)
class SmoothPath:
    """A smoothed path: Bezier pieces (or local polyline fallbacks) from A_1 to A_m.

    Attributes:
        waypoints_m: the A* waypoints it smooths, ``(m, 3)`` metres.
        pieces: the pieces in path order.
        required_clearance_m: the clearance every curve piece was required to keep, metres.
        alpha_tries: total number of curves evaluated against the world while tuning alpha.
    """

    waypoints_m: np.ndarray
    pieces: tuple[BezierPiece, ...]
    required_clearance_m: float
    alpha_tries: int = field(default=0)

    @property
    def alphas(self) -> tuple[float, ...]:
        """The chosen alpha of each piece."""
        return tuple(p.alpha for p in self.pieces)

    @property
    def fell_back(self) -> tuple[bool, ...]:
        """Whether each piece fell back to the A* polyline."""
        return tuple(p.fell_back for p in self.pieces)

    @property
    def start_m(self) -> np.ndarray:
        """First waypoint ``A_1``."""
        return self.waypoints_m[0]

    @property
    def end_m(self) -> np.ndarray:
        """Last waypoint ``A_m``."""
        return self.waypoints_m[-1]

    def points(self, u: np.ndarray | float) -> np.ndarray:
        """Points along the whole path at global parameters ``u`` in ``[0, len(pieces)]``.

        Piece ``k`` covers ``u`` in ``[k, k + 1]``.

        Args:
            u: global parameter(s).

        Returns:
            ``(len(u), 3)`` points, metres.

        Raises:
            ValueError: if ``u`` is outside ``[0, len(pieces)]``.
        """
        uu = np.atleast_1d(np.asarray(u, dtype=float))
        n = len(self.pieces)
        if np.any(~np.isfinite(uu)) or np.any(uu < 0.0) or np.any(uu > n):
            raise ValueError(f"the path parameter u should lie in [0, {n}]")
        k = np.minimum(np.floor(uu).astype(int), n - 1)
        out = np.empty((uu.size, 3))
        for j in np.unique(k):
            sel = k == j
            out[sel] = self.pieces[j].points(np.clip(uu[sel] - j, 0.0, 1.0))
        return out


def curve_keeps_clearance(
    world, nodes_m: np.ndarray, required_clearance_m: float, max_chord_error_m: float
) -> bool:
    """Whether a Bezier curve is guaranteed to keep ``required_clearance_m`` from obstacles.

    The curve is cut into chords that stay within ``e <= max_chord_error_m`` of it (see
    :func:`chord_parameters`), so a curve point is at most ``e`` closer to an obstacle than
    its chord: the curve keeps the clearance when every chord keeps ``required_clearance_m + e``. A free/not-free
    test stops at the first obstacle that decides it, so it is much cheaper than measuring
    the clearance when there are thousands of obstacles.
    """
    nodes = _check_nodes(nodes_m)
    return _keeps_clearance(world, nodes, required_clearance_m, max_chord_error_m, 0.5)[0]


def _keeps_clearance(
    world,
    nodes: np.ndarray,
    required_clearance_m: float,
    max_chord_error_m: float,
    hint: float,
    corner_m: np.ndarray | None = None,
) -> tuple[bool, float]:
    """(:func:`curve_keeps_clearance`, the curve parameter of a chord that is not free, or
    ``hint`` when all are).

    The answer is that of testing every chord at once; only the order of the work differs.
    The chords nearest ``hint`` go first (the middle of the curve, where it cuts inside the
    corner, or where the previous alpha's curve failed), in growing batches, and the first
    chord that is not free ends the test.

    A curve that is free by a margin is certified by fewer, longer chords first (the samples
    ``0, k, 2k, ...``; ``_COARSE_STEPS``): a long chord over ``k`` short ones stays within
    ``e_k = max|C''| (k dt)^2 / 8`` of the curve there, so each short chord (its ends are curve
    points, and the points within ``e_k`` of a segment form a convex set) lies within ``e_k``
    of the long one. Long chords that keep ``required + e + e_k`` (plus ``_COARSE_MARGIN_M``
    for rounding) therefore prove that every short chord keeps ``required + e``: the answer
    True the full test would give.
    """
    n, m2, err_m = _chord_count(nodes, max_chord_error_m)
    dt = 1.0 / n
    p = _chord_points(nodes, n)
    inflated = world.with_clearance(required_clearance_m + err_m)
    middles = (np.arange(n) + 0.5) * dt

    def first_blocked(rows: np.ndarray) -> int:
        if len(rows) == 1:  # the same answer, without the arrays
            k = int(rows[0])
            return -1 if inflated.segment_free(p[k], p[k + 1]) else k
        free = np.asarray(inflated.segments_free(p[rows], p[rows + 1]), dtype=bool)
        return -1 if free.all() else int(rows[int(np.argmin(free))])

    if n <= _FIRST_CHORDS:
        blocked = first_blocked(np.arange(n))
        return blocked < 0, (hint if blocked < 0 else float(middles[blocked]))
    if corner_m is not None:  # no hint yet: where the curve passes its corner
        hint = float(middles[min(int(np.argmin(((p - corner_m) ** 2).sum(axis=1))), n - 1)])
    order = np.argsort(np.abs(middles - hint), kind="stable")
    # The chord at the hint alone (it decides most curves that fail), then its neighbours.
    for rows in (order[:1], order[1:_FIRST_CHORDS]):
        blocked = first_blocked(rows)
        if blocked >= 0:
            return False, float(middles[blocked])
    # The long chords skip the short ones' ends: each end must be in the flight volume too.
    if world.bounds.contains_points(p).all():
        for k in _COARSE_STEPS:
            if n <= k:
                continue
            certified, near = _coarse_certificate(world, p, k, m2 * (k * dt) ** 2 / 8.0, inflated)
            if certified:
                return True, hint
            # The rest of the short chords nearest where a long one was not free first.
            rest = order[_FIRST_CHORDS:]
            order = np.r_[order[:_FIRST_CHORDS], rest[np.argsort(np.abs(middles[rest] - near))]]
    done, size = _FIRST_CHORDS, _FIRST_CHORDS * 4
    # A curve of very many chords (a fine tolerance) goes in batches that grow without bound.
    most = _MAX_CHORDS_PER_BATCH if n <= _MANY_CHORDS else n
    while done < n:
        blocked = first_blocked(order[done : done + size])
        if blocked >= 0:
            return False, float(middles[blocked])
        done += size
        size = min(size * 4, most)
    return True, hint


def _coarse_certificate(
    world, p: np.ndarray, k: int, coarse_err_m: float, inflated
) -> tuple[bool, float]:
    """Whether the chords through every ``k``-th point of ``p`` (and its last) keep
    ``inflated.clearance_m + coarse_err_m`` (rounded up) from the obstacles (see
    :func:`_keeps_clearance`), and if not, the curve parameter of one that does not."""
    rows = np.r_[np.arange(0, len(p) - 1, k), len(p) - 1]
    # Rounded up to 1/1024 m: the same few worlds serve every piece (stricter is still sound).
    clearance = math.ceil((inflated.clearance_m + coarse_err_m + _COARSE_MARGIN_M) * 1024) / 1024
    coarse = world.with_clearance(clearance)
    m = len(rows) - 1
    order = np.argsort(np.abs(np.arange(m) - 0.5 * (m - 1)), kind="stable")
    done, size = 0, _FIRST_CHORDS
    while done < m:
        chords = order[done : done + size]
        free = np.asarray(coarse.segments_free(p[rows[chords]], p[rows[chords + 1]]), dtype=bool)
        if not free.all():
            c = int(chords[int(np.argmin(free))])
            return False, 0.5 * (rows[c] + rows[c + 1]) / (len(p) - 1)
        done += size
        size = min(size * 4, _MAX_CHORDS_PER_BATCH)
    return True, 0.5


def _nodes_in_bounds(world, nodes_m: np.ndarray) -> bool:
    # The bounds are a box (convex), so nodes inside => curve inside (convex hull property).
    lo = np.asarray(world.bounds.min_m, dtype=float)
    hi = np.asarray(world.bounds.max_m, dtype=float)
    return bool(np.all((nodes_m >= lo) & (nodes_m <= hi)))


def _alpha_schedule(alpha: float, step: float, max_tries: int) -> list[float]:
    out: list[float] = []
    k = 0
    while len(out) < max_tries:
        a = min(1.0, round(alpha + k * step, 12))
        if not out or a > out[-1]:
            out.append(a)
        if a >= 1.0:
            break
        k += 1
    return out


def smooth_path(
    world,
    waypoints_m: np.ndarray,
    *,
    alpha: float = 0.5,
    required_clearance_m: float,
    alpha_step: float = 0.1,
    max_alpha_tries: int = 6,
    max_chord_error_m: float = 0.5,
    deadline: Deadline = NO_DEADLINE,
) -> SmoothPath:
    """Smooth an A* path with Bezier pieces, tuning each piece's alpha (section 4.1.3).

    Each piece starts at ``alpha`` and, while it is not guaranteed to keep
    ``required_clearance_m`` (:func:`curve_keeps_clearance`) or it leaves the bounds, its alpha is raised by ``alpha_step`` (0.5, 0.6, ..., 1.0; the paper reached
    ``alpha_2 = 0.9``), which pulls it towards its corner and the A* polyline. Pieces are tuned
    independently (the interconnected nodes do not depend on alpha). If no alpha clears a piece
    it falls back locally to the A* legs ``J_in -> A -> J_out`` (checked with
    ``world.segments_free``); the joint tangents stay along the legs, so the path stays G1.
    The result never contains a curve closer than ``required_clearance_m`` to an obstacle.

    A straight ``m = 2`` path is the single leg and only has to be free in ``world``.

    Args:
        world: a ``mavplan.geometry.World``.
        waypoints_m: A* waypoints, ``(m, 3)`` ENU metres, with collision-free legs.
        alpha: initial weighting factor in ``[0, 1]`` for every piece.
        required_clearance_m: clearance each curve must keep from the obstacle surfaces, metres
            (the caller passes world clearance + path tolerance so that sampled legs keep the
            world clearance).
        alpha_step: increment of alpha between tries, ``> 0``.
        max_alpha_tries: most alphas tried per piece (including the initial one), ``>= 1``.
        max_chord_error_m: chord deviation used to measure clearance robustly, metres, ``> 0``.
        deadline: checked before every alpha try;
            :class:`~mavplan.planning.budget.PlanningTimeout` when it passes.

    Returns:
        The :class:`SmoothPath`.

    Raises:
        ValueError: for malformed waypoints or parameters.
        PlanningError: if a piece that falls back (or the straight ``m = 2`` leg) is not free
            in ``world``, i.e. the input legs were not collision-free.
    """
    w = _check_waypoints(waypoints_m)
    _check_alphas(alpha, 1)
    if not (required_clearance_m >= 0.0 and math.isfinite(required_clearance_m)):
        raise ValueError(
            f"required_clearance_m should be a finite number >= 0, not {required_clearance_m}"
        )
    if not (alpha_step > 0.0 and math.isfinite(alpha_step)):
        raise ValueError(f"alpha_step should be > 0, not {alpha_step}")
    if max_alpha_tries < 1:
        raise ValueError(f"max_alpha_tries should be >= 1, not {max_alpha_tries}")

    corners = piece_corners(w)
    if w.shape[0] == 2:
        if not world.segment_free(w[0], w[1]):
            raise PlanningError(
                f"the straight leg {w[0].tolist()} -> {w[1].tolist()} is not collision-free"
            )
        # A free leg keeps world.clearance_m: that bound is what is recorded (measuring the
        # exact clearance costs more than the whole stage with thousands of obstacles).
        clr = float(world.clearance_m)
        piece = BezierPiece(w.copy(), corners[0], float(alpha), False, clr, 0)
        return SmoothPath(w, (piece,), float(required_clearance_m), 0)

    schedule = _alpha_schedule(float(alpha), float(alpha_step), int(max_alpha_tries))
    n = _n_pieces(w.shape[0])
    pieces = []
    total_tries = 0
    for j in range(n):
        chosen = None
        nodes = _build(w, np.full(n, schedule[0]), j)
        a = schedule[0]
        tries = 0
        # Where the last alpha's curve was not free: the next one is tested there first.
        hint = 0.5
        for a in schedule:
            deadline.check("Bezier smoothing")
            tries += 1
            alphas = np.full(n, a)
            nodes = _build(w, alphas, j)
            if not _nodes_in_bounds(world, nodes):
                continue
            keeps, hint = _keeps_clearance(
                world,
                nodes,
                required_clearance_m,
                max_chord_error_m,
                hint,
                corners[j][1] if tries == 1 else None,
            )
            if keeps:
                # clearance_m records the guaranteed bound, not a measurement.
                chosen = BezierPiece(
                    nodes, corners[j], a, False, float(required_clearance_m), tries
                )
                break
        total_tries += tries
        if chosen is None:
            c = corners[j]
            free = np.asarray(world.segments_free(c[:-1], c[1:]), dtype=bool)
            if not np.all(free):
                raise PlanningError(
                    f"Bezier piece {j}: no alpha in {schedule} keeps {required_clearance_m} m "
                    f"clearance, and the A* legs around corner {c[1].tolist()} it would fall "
                    "back to are not collision-free"
                )
            clr = float(world.clearance_m)  # free legs: the guaranteed bound, not measured
            _log.debug("Bezier piece %d falls back to the A* legs around %s", j, c[1].tolist())
            chosen = BezierPiece(nodes, c, a, True, clr, tries)
        pieces.append(chosen)
    return SmoothPath(w, tuple(pieces), float(required_clearance_m), total_tries)
