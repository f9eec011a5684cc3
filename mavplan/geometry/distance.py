"""Exact point/segment distances to convex pieces, vectorised over (query, piece) pairs.

A segment is ``p(t) = a + t d`` for ``t`` in [0, 1] (``d = b - a``). Every piece ``K`` is a
closed convex set, so ``f(t) = dist(p(t), K)^2`` is convex and continuously differentiable
with ``f'(t) = 2 (p(t) - proj_K(p(t))) . d`` (the gradient of the squared distance to a
convex set is ``2 (x - proj(x))``). The kernels use that:

* sphere: closed form (closest point of the segment to the centre, minus the radius);
* box: ``f`` is piecewise quadratic with breakpoints where a coordinate crosses a slab face;
  the minimum is at a breakpoint or at the stationary point of one piece, and all of those
  candidates are evaluated, so the result is exact up to rounding;
* vertical cylinder and convex-polygon prism: bisection on the sign of ``f'`` (monotone
  because ``f`` is convex) until the bracket is at most ``TOLERANCE_M / |d|`` wide. The
  returned value is ``dist(p(t))`` at an evaluated ``t``, so it is never below the true
  minimum and exceeds it by at most ``TOLERANCE_M`` (distance is 1-Lipschitz in position and
  ``p`` moves ``|d|`` per unit ``t``). Tangent lines at the bracket ends give a certified
  lower bound, which lets a free/not-free decision stop early.

Box, cylinder and polygon prism are products of a 2D convex set and a z interval, so their
projection is (projection in xy, clip in z) and the point distance is ``hypot(d_xy, d_z)``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from mavplan.geometry.obstacles import MAX_PIECE_VERTICES, Obstacle

__all__ = ["PieceSet", "TOLERANCE_M", "slab_hits"]

#: Largest amount a cylinder/prism segment distance may exceed the true minimum, metres.
TOLERANCE_M = 1e-9

SPHERE, BOX, CYLINDER = 0, 1, 2  # polygon pieces use their vertex count (3..8) as the code
_CHUNK = 20000  # pairs per kernel call: bounds temporary memory (box kernel: 15 x 3 floats/pair)


def slab_hits(a: np.ndarray, d: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Whether segments ``a + t d``, t in [0, 1], meet closed boxes [lo, hi] (slab test).

    Args:
        a: (m, 3) segment starts, metres.
        d: (m, 3) segment vectors (end - start), metres.
        lo, hi: (m, 3) box corners, metres.

    Returns:
        (m,) bool.
    """
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / d
        t1 = (lo - a) * inv
        t2 = (hi - a) * inv
    flat = d == 0.0
    inside = (a >= lo) & (a <= hi)
    tmin = np.where(flat, np.where(inside, -np.inf, np.inf), np.minimum(t1, t2))
    tmax = np.where(flat, np.where(inside, np.inf, -np.inf), np.maximum(t1, t2))
    enter = np.maximum(tmin.max(axis=1), 0.0)
    leave = np.minimum(tmax.min(axis=1), 1.0)
    return enter <= leave


# --------------------------------------------------------------------------- projections


def _project_cylinder(q, cxy, r, z):
    """Closest points of vertical cylinders to points q (all arrays per pair)."""
    v = q[:, :2] - cxy
    rho = np.hypot(v[:, 0], v[:, 1])
    with np.errstate(divide="ignore", invalid="ignore"):
        scale = np.where(rho > r, r / rho, 1.0)
    out = np.empty_like(q)
    out[:, :2] = cxy + v * scale[:, None]
    out[:, 2] = np.clip(q[:, 2], z[:, 0], z[:, 1])
    return out


def _project_poly(q, verts, edges, normals, edge_len2, z):
    """Closest points of convex polygon prisms (padded to K vertices) to points q."""
    rel = q[:, None, :2] - verts  # (m, K, 2)
    inside = np.all(np.einsum("mkj,mkj->mk", rel, normals) <= 0.0, axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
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


# --------------------------------------------------------------------------- kernels


def _segment_sphere(a, d, c, r):
    dd = np.einsum("ij,ij->i", d, d)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(dd > 0.0, np.einsum("ij,ij->i", c - a, d) / dd, 0.0)
    t = np.clip(t, 0.0, 1.0)
    gap = a + t[:, None] * d - c
    return np.maximum(np.sqrt(np.einsum("ij,ij->i", gap, gap)) - r, 0.0)


def _segment_box(a, d, lo, hi):
    """Exact: evaluate every breakpoint and every piece's stationary point (module doc)."""
    m = len(a)
    with np.errstate(divide="ignore", invalid="ignore"):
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
    with np.errstate(divide="ignore", invalid="ignore"):
        t_stat = np.where(s_bb > 0.0, -s_ab / s_bb, t0)
    t_stat = np.clip(np.nan_to_num(t_stat, nan=0.0), t0, t1)
    cand = np.concatenate((breaks, t_stat), axis=1)  # (m, 15)
    x = a[:, None, :] + cand[..., None] * d[:, None, :]
    gap = x - np.clip(x, lo[:, None, :], hi[:, None, :])
    return np.sqrt(np.min(np.sum(gap * gap, axis=2), axis=1))


def _segment_bisect(a, d, project, params, stop_below):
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
    m = len(a)
    length = np.sqrt(np.einsum("ij,ij->i", d, d))

    def fg(t, idx):
        aa, dd = a[idx], d[idx]
        p = aa + t[:, None] * dd
        gap = p - project(p, *(x[idx] for x in params))
        return np.einsum("ij,ij->i", gap, gap), 2.0 * np.einsum("ij,ij->i", gap, dd)

    everyone = np.arange(m)
    f_lo, g_lo = fg(np.zeros(m), everyone)
    f_hi, g_hi = fg(np.ones(m), everyone)
    best = np.minimum(f_lo, f_hi)
    # Convexity: f'(0) >= 0 puts the minimum at t = 0, f'(1) <= 0 at t = 1.
    active = (g_lo < 0.0) & (g_hi > 0.0) & (length > TOLERANCE_M)
    if stop_below is not None:
        active &= best >= stop_below * stop_below
    idx = np.flatnonzero(active)
    lo = np.zeros(len(idx))
    hi = np.ones(len(idx))
    f_lo, g_lo, f_hi, g_hi = f_lo[idx], g_lo[idx], f_hi[idx], g_hi[idx]
    width_goal = TOLERANCE_M / length[idx] if len(idx) else np.zeros(0)
    thresh_sq = None if stop_below is None else stop_below * stop_below
    for iteration in range(80):
        if len(idx) == 0:
            break
        t = 0.5 * (lo + hi)
        f_m, g_m = fg(t, idx)
        best[idx] = np.minimum(best[idx], f_m)
        right = g_m > 0.0
        hi = np.where(right, t, hi)
        f_hi = np.where(right, f_m, f_hi)
        g_hi = np.where(right, g_m, g_hi)
        lo = np.where(right, lo, t)
        f_lo = np.where(right, f_lo, f_m)
        g_lo = np.where(right, g_lo, g_m)
        keep = (hi - lo) > width_goal
        if thresh_sq is not None:
            keep &= best[idx] >= thresh_sq
            if iteration % 2 == 1:
                # Lower bound of a convex f on [lo, hi]: where its end tangents cross.
                dg = g_hi - g_lo
                with np.errstate(divide="ignore", invalid="ignore"):
                    t_x = (f_lo - f_hi + g_hi * hi - g_lo * lo) / dg
                bound = np.where(dg > 0.0, f_lo + g_lo * (np.clip(t_x, lo, hi) - lo), -np.inf)
                keep &= ~(bound > thresh_sq * (1.0 + 1e-9) + 1e-12)
        if not keep.all():
            idx, lo, hi = idx[keep], lo[keep], hi[keep]
            f_lo, g_lo, f_hi, g_hi = f_lo[keep], g_lo[keep], f_hi[keep], g_hi[keep]
            width_goal = width_goal[keep]
    return np.sqrt(best)


# --------------------------------------------------------------------------- piece set


class PieceSet:
    """The convex pieces of a list of obstacles, packed into per-kind numpy arrays.

    Args:
        obstacles: the obstacles; piece ``i`` belongs to obstacle ``owner[i]``.

    Attributes:
        count: number of pieces.
        lo, hi: (count, 3) piece bounding boxes, metres.
        owner: (count,) obstacle index of each piece.
        code: (count,) kind code (SPHERE, BOX, CYLINDER, or the polygon's vertex count).
        local: (count,) row of the piece in its kind's arrays.
    """

    def __init__(self, obstacles: Sequence[Obstacle]):
        lo, hi, owner, code, local = [], [], [], [], []
        spheres, boxes, cylinders = [], [], []
        polys: dict[int, list] = {}
        for index, obstacle in enumerate(obstacles):
            for piece in obstacle.convex_pieces():
                lo.append(piece.aabb_min_m)
                hi.append(piece.aabb_max_m)
                owner.append(index)
                if piece.kind == "sphere":
                    code.append(SPHERE)
                    local.append(len(spheres))
                    spheres.append(piece.params)
                elif piece.kind == "box":
                    code.append(BOX)
                    local.append(len(boxes))
                    boxes.append(piece.params)
                elif piece.kind == "cylinder":
                    code.append(CYLINDER)
                    local.append(len(cylinders))
                    cylinders.append(piece.params)
                else:
                    vertices, z_min, z_max = piece.params
                    k = len(vertices)
                    if not 3 <= k <= MAX_PIECE_VERTICES:  # pragma: no cover - decomposition bug
                        raise ValueError(f"convex piece with {k} vertices")
                    code.append(k)
                    local.append(len(polys.setdefault(k, [])))
                    polys[k].append(piece.params)
        self.count = len(lo)
        self.lo = np.array(lo, dtype=float).reshape(-1, 3)
        self.hi = np.array(hi, dtype=float).reshape(-1, 3)
        self.owner = np.array(owner, dtype=np.int64)
        self.code = np.array(code, dtype=np.int64)
        self.local = np.array(local, dtype=np.int64)
        self.sphere_c = np.array([s[0] for s in spheres], dtype=float).reshape(-1, 3)
        self.sphere_r = np.array([s[1] for s in spheres], dtype=float)
        self.box_lo = np.array([b[0] for b in boxes], dtype=float).reshape(-1, 3)
        self.box_hi = np.array([b[1] for b in boxes], dtype=float).reshape(-1, 3)
        self.cyl_c = np.array([c[0] for c in cylinders], dtype=float).reshape(-1, 2)
        self.cyl_r = np.array([c[1] for c in cylinders], dtype=float)
        self.cyl_z = np.array([c[2:] for c in cylinders], dtype=float).reshape(-1, 2)
        self.polys = {}
        for k, items in polys.items():
            verts = np.array([p[0] for p in items], dtype=float)  # (n, k, 2), counter-clockwise
            edges = np.roll(verts, -1, axis=1) - verts
            edge_len = np.hypot(edges[..., 0], edges[..., 1])
            normals = np.stack((edges[..., 1], -edges[..., 0]), axis=-1) / edge_len[..., None]
            z = np.array([p[1:] for p in items], dtype=float)
            self.polys[k] = (verts, edges, normals, edge_len**2, z)

    def _groups(self, ids: np.ndarray):
        codes = self.code[ids]
        for c in np.unique(codes):
            sel = np.flatnonzero(codes == c)
            yield int(c), sel, self.local[ids[sel]]

    def point_distances(self, q: np.ndarray, ids: np.ndarray) -> np.ndarray:
        """Distance from points to pieces, pairwise.

        Args:
            q: (m, 3) points, metres.
            ids: (m,) piece indices.

        Returns:
            (m,) distances, metres (0 on or inside the piece).
        """
        q = np.asarray(q, dtype=float).reshape(-1, 3)
        out = np.empty(len(ids))
        for c, sel, loc in self._groups(ids):
            qq = q[sel]
            if c == SPHERE:
                gap = qq - self.sphere_c[loc]
                out[sel] = np.maximum(
                    np.sqrt(np.einsum("ij,ij->i", gap, gap)) - self.sphere_r[loc], 0
                )
                continue
            if c == BOX:
                proj = np.clip(qq, self.box_lo[loc], self.box_hi[loc])
            elif c == CYLINDER:
                proj = _project_cylinder(qq, self.cyl_c[loc], self.cyl_r[loc], self.cyl_z[loc])
            else:
                proj = _project_poly(qq, *(x[loc] for x in self.polys[c]))
            gap = qq - proj
            out[sel] = np.sqrt(np.einsum("ij,ij->i", gap, gap))
        return out

    def segment_distances(
        self, a: np.ndarray, d: np.ndarray, ids: np.ndarray, stop_below: float | None = None
    ) -> np.ndarray:
        """Minimum distance from segments ``a + t d`` (t in [0, 1]) to pieces, pairwise.

        Args:
            a: (m, 3) segment starts, metres.
            d: (m, 3) segment vectors (end - start), metres.
            ids: (m,) piece indices.
            stop_below: see :func:`_segment_bisect`; values for cylinder/prism pairs are then
                exact only as far as which side of ``stop_below`` they fall on.

        Returns:
            (m,) distances, metres: exact for spheres and boxes, within ``TOLERANCE_M`` above
            the true value for cylinders and prisms.
        """
        out = np.empty(len(ids))
        for c, sel_all, loc_all in self._groups(ids):
            for start in range(0, len(sel_all), _CHUNK):
                sel = sel_all[start : start + _CHUNK]
                loc = loc_all[start : start + _CHUNK]
                aa, dd = a[sel], d[sel]
                if c == SPHERE:
                    out[sel] = _segment_sphere(aa, dd, self.sphere_c[loc], self.sphere_r[loc])
                elif c == BOX:
                    out[sel] = _segment_box(aa, dd, self.box_lo[loc], self.box_hi[loc])
                elif c == CYLINDER:
                    params = (self.cyl_c[loc], self.cyl_r[loc], self.cyl_z[loc])
                    out[sel] = _segment_bisect(aa, dd, _project_cylinder, params, stop_below)
                else:
                    params = tuple(x[loc] for x in self.polys[c])
                    out[sel] = _segment_bisect(aa, dd, _project_poly, params, stop_below)
        return out
