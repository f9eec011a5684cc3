"""Vectorised exact segment/point distance kernels, one row per (query, piece) pair.

A segment is ``p(t) = a + t d`` for ``t`` in [0, 1] (``d = b - a``). Every piece ``K`` is a
closed convex set, so ``f(t) = dist(p(t), K)^2`` is convex and continuously differentiable
with ``f'(t) = 2 (p(t) - proj_K(p(t))) . d`` (the gradient of the squared distance to a
convex set is ``2 (x - proj(x))``). The kernels use that:

* sphere: closed form (closest point of the segment to the centre, minus the radius);
* box: ``f`` is piecewise quadratic with breakpoints where a coordinate crosses a slab face;
  the minimum is at a breakpoint or at the stationary point of one piece, and all of those
  candidates are evaluated, so the result is exact up to rounding;
* convex-polygon prism: closed form (:func:`segment_prism`: the segment's ends and the
  prism's edges);
* vertical cylinder: bisection on the sign of ``f'`` (monotone
  because ``f`` is convex) until the bracket is at most ``TOLERANCE_M / |d|`` wide. The
  returned value is ``dist(p(t))`` at an evaluated ``t``, so it is never below the true
  minimum and exceeds it by at most ``TOLERANCE_M`` (distance is 1-Lipschitz in position and
  ``p`` moves ``|d|`` per unit ``t``). Tangent lines at the bracket ends give a certified
  lower bound, which lets a free/not-free decision stop early.

Box, cylinder and polygon prism are products of a 2D convex set and a z interval, so their
projection is (projection in xy, clip in z) and the point distance is ``hypot(d_xy, d_z)``.

The pieces themselves are typed classes (:mod:`mavplan.geometry.pieces`); these kernels take
their packed arrays (:class:`mavplan.geometry.distance.PieceSet`).
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "TOLERANCE_M",
    "project_cylinder",
    "project_cylinder_quiet",
    "project_poly",
    "segment_bisect",
    "segment_box",
    "segment_prism",
    "segment_sphere",
]

#: Largest amount a cylinder/prism segment distance may exceed the true minimum, metres.
TOLERANCE_M = 1e-9


def project_cylinder(q, cxy, r, z):
    """Closest points of vertical cylinders to points q (all arrays per pair)."""
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        return project_cylinder_quiet(q, cxy, r, z)


def project_cylinder_quiet(q, cxy, r, z):
    """:func:`project_cylinder` for callers that have silenced numpy's float warnings
    (``r / rho`` on the axis), as :func:`segment_bisect` has: it projects dozens of times
    per query, and entering ``np.errstate`` cost as much as the projection."""
    v = q[:, :2] - cxy
    rho = np.hypot(v[:, 0], v[:, 1])
    scale = np.where(rho > r, r / rho, 1.0)
    out = np.empty_like(q)
    out[:, :2] = cxy + v * scale[:, None]
    # np.clip's value through two ufuncs without its wrapper (a zero may change its sign,
    # which no distance or comparison downstream can see).
    out[:, 2] = np.minimum(np.maximum(q[:, 2], z[:, 0]), z[:, 1])
    return out


def project_poly(q, verts, edges, normals, edge_len2, z):
    """Closest points of convex polygon prisms (padded to K vertices) to points q."""
    rel = q[:, None, :2] - verts  # (m, K, 2)
    inside = np.all(np.einsum("mkj,mkj->mk", rel, normals) <= 0.0, axis=1)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        s = np.einsum("mkj,mkj->mk", rel, edges) / edge_len2
    s = np.clip(np.nan_to_num(s, nan=0.0, posinf=0.0, neginf=0.0), 0.0, 1.0)
    foot = verts + s[..., None] * edges
    gap = q[:, None, :2] - foot
    k = np.argmin(np.einsum("mkj,mkj->mk", gap, gap), axis=1)
    out = np.empty_like(q)
    rows = np.arange(len(q))
    out[:, :2] = np.where(inside[:, None], q[:, :2], foot[rows, k])
    out[:, 2] = np.clip(q[:, 2], z[:, 0], z[:, 1])
    return out


def segment_sphere(a, d, c, r):
    dd = np.einsum("ij,ij->i", d, d)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        t = np.where(dd > 0.0, np.einsum("ij,ij->i", c - a, d) / dd, 0.0)
    t = np.clip(t, 0.0, 1.0)
    gap = a + t[:, None] * d - c
    return np.maximum(np.sqrt(np.einsum("ij,ij->i", gap, gap)) - r, 0.0)


def segment_box(a, d, lo, hi):
    """Exact: evaluate every breakpoint and every piece's stationary point (module doc)."""
    m = len(a)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        faces = np.concatenate(((lo - a) / d, (hi - a) / d), axis=1)  # (m, 6)
    faces = np.clip(np.nan_to_num(faces, nan=0.0, posinf=1.0, neginf=0.0), 0.0, 1.0)
    breaks = np.sort(
        np.concatenate((np.zeros((m, 1)), np.ones((m, 1)), faces), axis=1), axis=1
    )  # (m, 8)
    t0, t1 = breaks[:, :-1], breaks[:, 1:]  # 7 intervals
    mid = 0.5 * (t0 + t1)
    x_mid = a[:, None, :] + mid[..., None] * d[:, None, :]  # (m, 7, 3)
    below = x_mid < lo[:, None, :]
    above = x_mid > hi[:, None, :]
    # On each interval the active faces make f(t) = sum (alpha + beta t)^2.
    alpha = np.where(below, (lo - a)[:, None, :], np.where(above, (a - hi)[:, None, :], 0.0))
    beta = np.where(below, -d[:, None, :], np.where(above, d[:, None, :], 0.0))
    s_ab = np.sum(alpha * beta, axis=2)
    s_bb = np.sum(beta * beta, axis=2)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        t_stat = np.where(s_bb > 0.0, -s_ab / s_bb, t0)
    t_stat = np.clip(np.nan_to_num(t_stat, nan=0.0), t0, t1)
    cand = np.concatenate((breaks, t_stat), axis=1)  # (m, 15)
    x = a[:, None, :] + cand[..., None] * d[:, None, :]
    gap = x - np.clip(x, lo[:, None, :], hi[:, None, :])
    return np.sqrt(np.min(np.sum(gap * gap, axis=2), axis=1))


def segment_bisect(a, d, project, params, stop_below):
    """Minimum distance from segments to convex pieces by bisection on f' (module doc).

    Args:
        a, d: (m, 3) segment starts and vectors, metres.
        project: ``project(q, *params) -> (m, 3)`` closest points of the pieces.
        params: per-pair piece arrays.
        stop_below: when not None, a pair stops as soon as its minimum is known to be below
            it or certified at or above it; the value returned for such a pair is an
            evaluated distance (an upper bound) on the right side of ``stop_below``.

    Returns:
        (m,) distances, metres.
    """
    # Once for the whole search: the quiet projectors (project_cylinder_quiet) and the
    # tangent bound divide by zero where the value is then not used.
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        return _segment_bisect(a, d, project, params, stop_below)


def _segment_bisect(a, d, project, params, stop_below):
    m = len(a)
    length = np.sqrt(np.einsum("ij,ij->i", d, d))

    def fg(t, aa, dd, pp):
        p = aa + t[:, None] * dd
        gap = p - project(p, *pp)
        return np.einsum("ij,ij->i", gap, gap), 2.0 * np.einsum("ij,ij->i", gap, dd)

    f_lo, g_lo = fg(np.zeros(m), a, d, params)
    f_hi, g_hi = fg(np.ones(m), a, d, params)
    best = np.minimum(f_lo, f_hi)
    # Convexity: f'(0) >= 0 puts the minimum at t = 0, f'(1) <= 0 at t = 1.
    active = (g_lo < 0.0) & (g_hi > 0.0) & (length > TOLERANCE_M)
    if stop_below is not None:
        active &= best >= stop_below * stop_below
    idx = np.flatnonzero(active)
    # The active pairs' data, gathered once and cut down as pairs finish (gathering them
    # from the full arrays at every step cost more than the step's arithmetic); the
    # bracket's ends as rows (t, f, f') of two arrays, so that a step moves them with two
    # selections, not six (a few pairs run ~40 steps, each a fixed count of numpy calls).
    aa, dd, pp = a[idx], d[idx], [x[idx] for x in params]
    best_act = best[idx]
    lower = np.array((np.zeros(len(idx)), f_lo[idx], g_lo[idx]))
    upper = np.array((np.ones(len(idx)), f_hi[idx], g_hi[idx]))
    width_goal = TOLERANCE_M / length[idx] if len(idx) else np.zeros(0)
    thresh_sq = None if stop_below is None else stop_below * stop_below
    for iteration in range(80):
        if len(idx) == 0:
            break
        t = 0.5 * (lower[0] + upper[0])
        f_m, g_m = fg(t, aa, dd, pp)
        best_act = np.minimum(best_act, f_m)
        right = g_m > 0.0
        middle = np.array((t, f_m, g_m))
        upper = np.where(right, middle, upper)
        lower = np.where(right, lower, middle)
        lo, hi = lower[0], upper[0]
        keep = (hi - lo) > width_goal
        if thresh_sq is not None:
            keep &= best_act >= thresh_sq
            if iteration % 2 == 1:
                # Lower bound of a convex f on [lo, hi]: where its end tangents cross.
                f_lo, g_lo, f_hi, g_hi = lower[1], lower[2], upper[1], upper[2]
                dg = g_hi - g_lo
                t_x = (f_lo - f_hi + g_hi * hi - g_lo * lo) / dg
                bound = np.where(dg > 0.0, f_lo + g_lo * (np.clip(t_x, lo, hi) - lo), -np.inf)
                keep &= ~(bound > thresh_sq * (1.0 + 1e-9) + 1e-12)
        if not keep.all():
            best[idx] = best_act
            idx, best_act, width_goal = idx[keep], best_act[keep], width_goal[keep]
            aa, dd, pp = aa[keep], dd[keep], [x[keep] for x in pp]
            lower, upper = lower[:, keep], upper[:, keep]
    best[idx] = best_act
    return np.sqrt(best)


#: Pairs per step of :func:`segment_prism` (its temporaries are (pairs, 3 k, 3) floats).
_PRISM_CHUNK = 4096


def _segment_segment(a, d, e0, ed):
    """Distance between segments a + s d and e0 + t ed (s, t in [0, 1]), closed form.

    The clamped minimiser of Ericson (Real-Time Collision Detection, 5.1.9), vectorised over
    (m, n) pairs: ``a``, ``d`` are (m, 1, 3), ``e0``, ``ed`` (m, n, 3); ``ed`` is never zero.
    """
    r = a - e0
    aa = np.einsum("mij,mij->mi", d, d)  # (m, 1)
    ee = np.einsum("mnj,mnj->mn", ed, ed)
    f = np.einsum("mnj,mnj->mn", ed, r)
    c = np.einsum("mij,mnj->mn", d, r)
    b = np.einsum("mij,mnj->mn", d, ed)
    denom = aa * ee - b * b
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        s = np.where(denom > 1e-12 * aa * ee, np.clip((b * f - c * ee) / denom, 0.0, 1.0), 0.0)
        t = (b * s + f) / ee
        s = np.where(
            t < 0.0,
            np.clip(np.where(aa > 0.0, -c / aa, 0.0), 0.0, 1.0),
            np.where(t > 1.0, np.clip(np.where(aa > 0.0, (b - c) / aa, 0.0), 0.0, 1.0), s),
        )
    t = np.clip(t, 0.0, 1.0)
    gap = (a + s[..., None] * d) - (e0 + t[..., None] * ed)
    return np.sqrt(np.einsum("mnj,mnj->mn", gap, gap))


def _segment_prism_chunk(a, d, verts, edges, normals, edge_len2, z):
    m, k = verts.shape[:2]
    # Does the segment enter the prism? Clip t in [0, 1] against its k side planes and its
    # two caps (Cyrus-Beck): inside side i is num + t den <= 0.
    num = np.einsum("mkj,mkj->mk", a[:, None, :2] - verts, normals)
    den = np.einsum("mj,mkj->mk", d[:, :2], normals)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        t_cross = -num / den
        lo_z = (z[:, 0] - a[:, 2]) / d[:, 2]
        hi_z = (z[:, 1] - a[:, 2]) / d[:, 2]
    enter = np.max(np.where(den < 0.0, t_cross, -np.inf), axis=1)
    leave = np.min(np.where(den > 0.0, t_cross, np.inf), axis=1)
    flat_out = np.any((den == 0.0) & (num > 0.0), axis=1)
    flat_z = d[:, 2] == 0.0
    z_in = (a[:, 2] >= z[:, 0]) & (a[:, 2] <= z[:, 1])
    enter = np.maximum(enter, np.where(flat_z, -np.inf, np.minimum(lo_z, hi_z)))
    leave = np.minimum(leave, np.where(flat_z, np.inf, np.maximum(lo_z, hi_z)))
    t0, t1 = np.maximum(enter, 0.0), np.minimum(leave, 1.0)
    meets = ~flat_out & (~flat_z | z_in) & (t0 <= t1)
    # A claimed crossing is confirmed at the middle of the clipped interval by the point
    # projection, which does not depend on the winding: an ear-clipped sliver (three
    # vertices collinear up to rounding) can have its normals flipped, and then the clip
    # above would accept every segment. The sliver lies on its neighbours' edges, so the
    # disjoint formula below is then right.
    t_mid = np.where(meets, 0.5 * (np.clip(t0, 0.0, 1.0) + np.clip(t1, 0.0, 1.0)), 0.0)
    # Disjoint: the closest pair has an end of the segment or a point of an edge of the prism.
    ends = np.concatenate((a, a + d, a + t_mid[:, None] * d))
    pad = lambda x: np.concatenate((x, x, x))  # noqa: E731 - the same pieces for each point
    proj = project_poly(ends, pad(verts), pad(edges), pad(normals), pad(edge_len2), pad(z))
    gap = ends - proj
    point_dist = np.sqrt(np.einsum("ij,ij->i", gap, gap))
    end_dist = np.minimum(point_dist[:m], point_dist[m : 2 * m])
    scale = 1.0 + np.abs(ends[2 * m :]).max(axis=1)
    meets &= point_dist[2 * m :] <= 1e-12 * scale
    out = np.zeros(m)
    # Only a segment that stays out of the prism needs its distance to the 3 k edges (the
    # costly part; a segment through a building, as most blocked ones are, is 0).
    rest = np.flatnonzero(~meets)
    if len(rest) < m:
        out[rest] = _edge_distances(
            a[rest], d[rest], verts[rest], edges[rest], z[rest], end_dist[rest]
        )
        return out
    return _edge_distances(a, d, verts, edges, z, end_dist)


def _edge_distances(a, d, verts, edges, z, end_dist):
    """min(end_dist, distance from each segment to the 3 k edges of its prism)."""
    m, k = verts.shape[:2]
    bottom = np.concatenate((verts, np.broadcast_to(z[:, None, :1], (m, k, 1))), axis=2)
    top = bottom.copy()
    top[..., 2] = z[:, 1:2]
    flat_edges = np.concatenate((edges, np.zeros((m, k, 1))), axis=2)
    vertical = np.zeros((m, k, 3))
    vertical[..., 2] = (z[:, 1] - z[:, 0])[:, None]
    e0 = np.concatenate((bottom, bottom, top), axis=1)  # (m, 3k, 3)
    ed = np.concatenate((vertical, flat_edges, flat_edges), axis=1)
    edge_dist = _segment_segment(a[:, None, :], d[:, None, :], e0, ed).min(axis=1)
    return np.minimum(end_dist, edge_dist)


def segment_prism(a, d, verts, edges, normals, edge_len2, z):
    """Exact minimum distance from segments to convex polygon prisms (closed form).

    Zero when the segment enters the prism (clipped against its side planes and caps).
    Otherwise the closest pair of two disjoint convex sets has an end of the segment, or a
    point on an edge of the prism (a closest point inside a face with the segment's inside
    point means the segment runs parallel to the face, and sliding along it reaches an end
    of the segment or an edge of the face at the same distance), so the distance is the
    least of the two end distances and the segment-to-edge distances of the 3 k edges (k
    vertical, k on each cap). Exact up to rounding, like the box kernel.

    Args:
        a, d: (m, 3) segment starts and vectors, metres.
        verts, edges, normals, edge_len2, z: the prisms' packed arrays, per pair (as for
            :func:`project_poly`; ``normals`` unit and outward, vertices counter-clockwise).

    Returns:
        (m,) distances, metres.
    """
    out = np.empty(len(a))
    for s0 in range(0, len(a), _PRISM_CHUNK):
        sl = slice(s0, s0 + _PRISM_CHUNK)
        out[sl] = _segment_prism_chunk(
            a[sl], d[sl], verts[sl], edges[sl], normals[sl], edge_len2[sl], z[sl]
        )
    return out
