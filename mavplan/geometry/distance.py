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

import math
from collections.abc import Sequence

import numpy as np

from mavplan.geometry.obstacles import MAX_PIECE_VERTICES, Obstacle

__all__ = [
    "BAND_M",
    "PieceSet",
    "TOLERANCE_M",
    "scalar_pieces",
    "segment_piece_distance",
    "segment_piece_verdict",
    "slab_hits",
]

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
                    lo, hi = self.box_lo[loc], self.box_hi[loc]
                    # A segment through the box has distance 0, even where rounding puts
                    # every face crossing a hair outside (which matters at clearance 0).
                    out[sel] = np.where(
                        slab_hits(aa, dd, lo, hi), 0.0, _segment_box(aa, dd, lo, hi)
                    )
                elif c == CYLINDER:
                    params = (self.cyl_c[loc], self.cyl_r[loc], self.cyl_z[loc])
                    out[sel] = _segment_bisect(aa, dd, _project_cylinder, params, stop_below)
                else:
                    params = tuple(x[loc] for x in self.polys[c])
                    out[sel] = _segment_bisect(aa, dd, _project_poly, params, stop_below)
        return out


# --------------------------------------------------------------------------- scalar fast path
# One segment against a few pieces: plain floats and the math module, no numpy. Each kernel
# first takes the cheap exact decisions (a lower bound on the distance at or above the
# clearance -> free; the segment entering the solid, or one evaluated point closer than the
# clearance -> blocked) and only then computes the distance. A verdict is given only when the
# distance is more than BAND_M from the clearance: the vectorised kernels above are the
# reference, and within the band (a segment grazing the inflated surface) the caller asks
# them, so both paths answer identically.

#: Verdicts of :func:`segment_piece_verdict`.
FREE, BLOCKED, UNSURE = 1, 0, -1
#: Scalar verdicts are only given when the distance is farther than this from the clearance,
#: metres. Far above the scalar kernels' rounding error (~1e-12 m for coordinates of a few
#: kilometres) and the bisection tolerance TOLERANCE_M.
BAND_M = 1e-6

_sqrt = math.sqrt


def scalar_pieces(pieces: PieceSet) -> list[tuple]:
    """The pieces of a :class:`PieceSet` as tuples of floats for the scalar kernels.

    Args:
        pieces: the packed pieces.

    Returns:
        One tuple per piece, indexed like the piece set: ``(SPHERE, cx, cy, cz, r)``,
        ``(BOX, lx, ly, lz, hx, hy, hz)``, ``(CYLINDER, cx, cy, r, z_min, z_max)`` or
        ``(k, vertices, normals, z_min, z_max)`` for a k-vertex convex prism, where
        ``normals`` are the outward edge normals (not unit) as (x, y) tuples.
    """
    out: list[tuple] = []
    for code, local in zip(pieces.code.tolist(), pieces.local.tolist(), strict=True):
        if code == SPHERE:
            out.append((SPHERE, *pieces.sphere_c[local].tolist(), float(pieces.sphere_r[local])))
        elif code == BOX:
            out.append((BOX, *pieces.box_lo[local].tolist(), *pieces.box_hi[local].tolist()))
        elif code == CYLINDER:
            cx, cy = pieces.cyl_c[local].tolist()
            z0, z1 = pieces.cyl_z[local].tolist()
            out.append((CYLINDER, cx, cy, float(pieces.cyl_r[local]), z0, z1))
        else:
            verts_arr, edges_arr, _, _, z = pieces.polys[code]
            verts = tuple(map(tuple, verts_arr[local].tolist()))
            normals = tuple((ey, -ex) for ex, ey in edges_arr[local].tolist())
            z0, z1 = z[local].tolist()
            out.append((code, verts, normals, z0, z1))
    return out


def _slab_scalar(ax, ay, az, dx, dy, dz, lx, ly, lz, hx, hy, hz) -> bool:
    """Whether the segment meets the closed box (the same arithmetic as :func:`slab_hits`)."""
    enter, leave = 0.0, 1.0
    for a, d, lo, hi in ((ax, dx, lx, hx), (ay, dy, ly, hy), (az, dz, lz, hz)):
        if d == 0.0:
            if a < lo or a > hi:
                return False
            continue
        inv = 1.0 / d
        t1 = (lo - a) * inv
        t2 = (hi - a) * inv
        if t1 > t2:
            t1, t2 = t2, t1
        if t1 > enter:
            enter = t1
        if t2 < leave:
            leave = t2
    return enter <= leave


def _box_distance(p, ax, ay, az, dx, dy, dz) -> float:
    """Exact segment-box distance: breakpoints and stationary points (module doc)."""
    _, lx, ly, lz, hx, hy, hz = p
    if _slab_scalar(ax, ay, az, dx, dy, dz, lx, ly, lz, hx, hy, hz):
        return 0.0
    axes = ((ax, dx, lx, hx), (ay, dy, ly, hy), (az, dz, lz, hz))
    ts = [0.0, 1.0]
    for a, d, lo, hi in axes:
        if d != 0.0:
            t = (lo - a) / d
            if 0.0 < t < 1.0:
                ts.append(t)
            t = (hi - a) / d
            if 0.0 < t < 1.0:
                ts.append(t)
    ts.sort()

    def f(t):
        total = 0.0
        for a, d, lo, hi in axes:
            x = a + t * d
            if x < lo:
                total += (lo - x) * (lo - x)
            elif x > hi:
                total += (x - hi) * (x - hi)
        return total

    best = min(f(t) for t in ts)
    for t0, t1 in zip(ts, ts[1:], strict=False):
        if t1 <= t0:
            continue
        mid = 0.5 * (t0 + t1)
        s_ab = s_bb = 0.0
        # On (t0, t1) the active faces make f(t) = sum (alpha + beta t)^2.
        for a, d, lo, hi in axes:
            x = a + mid * d
            if x < lo:
                s_ab -= (lo - a) * d
                s_bb += d * d
            elif x > hi:
                s_ab += (a - hi) * d
                s_bb += d * d
        if s_bb > 0.0:
            t = -s_ab / s_bb
            if t0 < t < t1:
                value = f(t)
                if value < best:
                    best = value
    return _sqrt(best)


def _sphere_distance(p, ax, ay, az, dx, dy, dz) -> float:
    _, cx, cy, cz, r = p
    dd = dx * dx + dy * dy + dz * dz
    t = 0.0
    if dd > 0.0:
        t = ((cx - ax) * dx + (cy - ay) * dy + (cz - az) * dz) / dd
        t = 0.0 if t < 0.0 else 1.0 if t > 1.0 else t
    gx, gy, gz = ax + t * dx - cx, ay + t * dy - cy, az + t * dz - cz
    gap = _sqrt(gx * gx + gy * gy + gz * gz) - r
    return gap if gap > 0.0 else 0.0


def _z_gap(z, z0, z1) -> float:
    """Signed height of z above [z0, z1] (negative below it, 0 within)."""
    return z - z0 if z < z0 else z - z1 if z > z1 else 0.0


def _z_interval(az, dz, z0, z1):
    """The t in [0, 1] where the segment's height is within [z0, z1], or None."""
    if dz == 0.0:
        return (0.0, 1.0) if z0 <= az <= z1 else None
    ta, tb = (z0 - az) / dz, (z1 - az) / dz
    if ta > tb:
        ta, tb = tb, ta
    ta = ta if ta > 0.0 else 0.0
    tb = tb if tb < 1.0 else 1.0
    return (ta, tb) if ta <= tb else None


def _cylinder_gap(p, x, y, z):
    """Vector from the closest point of a vertical cylinder to (x, y, z)."""
    _, cx, cy, r, z0, z1 = p
    vx, vy = x - cx, y - cy
    rho = _sqrt(vx * vx + vy * vy)
    if rho > r:
        scale = 1.0 - r / rho
        gx, gy = vx * scale, vy * scale
    else:
        gx = gy = 0.0
    return gx, gy, _z_gap(z, z0, z1)


def _poly_gap_2d(verts, normals, x, y):
    """Vector from the closest point of a convex polygon (counter-clockwise) to (x, y)."""
    inside = True
    for (vx, vy), (nx, ny) in zip(verts, normals, strict=True):
        if (x - vx) * nx + (y - vy) * ny > 0.0:
            inside = False
            break
    if inside:
        return 0.0, 0.0
    best = math.inf
    bx = by = 0.0
    k = len(verts)
    for i in range(k):
        vx, vy = verts[i]
        wx, wy = verts[(i + 1) % k]
        ex, ey = wx - vx, wy - vy
        s = ((x - vx) * ex + (y - vy) * ey) / (ex * ex + ey * ey)
        s = 0.0 if s < 0.0 else 1.0 if s > 1.0 else s
        gx, gy = x - (vx + s * ex), y - (vy + s * ey)
        g2 = gx * gx + gy * gy
        if g2 < best:
            best, bx, by = g2, gx, gy
    return bx, by


def _poly_gap(p, x, y, z):
    _, verts, normals, z0, z1 = p
    gx, gy = _poly_gap_2d(verts, normals, x, y)
    return gx, gy, _z_gap(z, z0, z1)


def _bisect(gap, p, ax, ay, az, dx, dy, dz, below2: float, above2: float):
    """Minimise f(t) = |gap(p(t))|^2 over [0, 1] by bisection on f' (convex f, module doc).

    Stops early when an evaluated f is below ``below2`` or the end-tangent lower bound of f
    is above ``above2``.

    Returns:
        (verdict, best f): BLOCKED, FREE, or UNSURE with f converged to TOLERANCE_M.
    """

    def fg(t):
        gx, gy, gz = gap(p, ax + t * dx, ay + t * dy, az + t * dz)
        return gx * gx + gy * gy + gz * gz, 2.0 * (gx * dx + gy * dy + gz * dz)

    f_lo, g_lo = fg(0.0)
    f_hi, g_hi = fg(1.0)
    best = f_lo if f_lo < f_hi else f_hi
    if best < below2:
        return BLOCKED, best
    length = _sqrt(dx * dx + dy * dy + dz * dz)
    if not (g_lo < 0.0 < g_hi) or length <= TOLERANCE_M:
        return UNSURE, best  # convexity: the minimum is at an end
    lo, hi = 0.0, 1.0
    width_goal = TOLERANCE_M / length
    for iteration in range(80):
        t = 0.5 * (lo + hi)
        f_m, g_m = fg(t)
        if f_m < best:
            best = f_m
            if best < below2:
                return BLOCKED, best
        if g_m > 0.0:
            hi, f_hi, g_hi = t, f_m, g_m
        else:
            lo, f_lo, g_lo = t, f_m, g_m
        if hi - lo <= width_goal:
            break
        if iteration % 2 == 1:
            # Lower bound of a convex f on [lo, hi]: where its end tangents cross.
            dg = g_hi - g_lo
            if dg > 0.0:
                t_x = (f_lo - f_hi + g_hi * hi - g_lo * lo) / dg
                t_x = lo if t_x < lo else hi if t_x > hi else t_x
                if f_lo + g_lo * (t_x - lo) > above2:
                    return FREE, best
    return UNSURE, best


def _radial_min(p, ax, ay, dx, dy):
    """(t, distance) of the segment's closest approach to a cylinder's side, in plan."""
    _, cx, cy, r, _, _ = p
    vx, vy = ax - cx, ay - cy
    ww = dx * dx + dy * dy
    t = 0.0
    if ww > 0.0:
        t = -(vx * dx + vy * dy) / ww
        t = 0.0 if t < 0.0 else 1.0 if t > 1.0 else t
    qx, qy = vx + t * dx, vy + t * dy
    rho = _sqrt(qx * qx + qy * qy)
    return t, (rho - r if rho > r else 0.0), rho <= r


def _point_segment_2d(px, py, ax, ay, ex, ey):
    """(s, squared distance) of the point of segment a + s e (s in [0, 1]) nearest to p."""
    ee = ex * ex + ey * ey
    s = 0.0
    if ee > 0.0:
        s = ((px - ax) * ex + (py - ay) * ey) / ee
        s = 0.0 if s < 0.0 else 1.0 if s > 1.0 else s
    gx, gy = px - ax - s * ex, py - ay - s * ey
    return s, gx * gx + gy * gy


def _poly_plan(p, ax, ay, dx, dy):
    """The segment against a convex polygon in plan.

    Returns:
        (t of the closest approach, plan distance, t-interval inside the polygon or None).
    """
    _, verts, normals, _, _ = p
    enter, leave = 0.0, 1.0
    for (vx, vy), (nx, ny) in zip(verts, normals, strict=True):
        # Inside this edge's half plane: num + t den <= 0 (Cyrus-Beck).
        num = (ax - vx) * nx + (ay - vy) * ny
        den = dx * nx + dy * ny
        if den == 0.0:
            if num > 0.0:
                enter, leave = 1.0, 0.0
                break
        elif den > 0.0:
            t = -num / den
            if t < leave:
                leave = t
        else:
            t = -num / den
            if t > enter:
                enter = t
        if enter > leave:
            break
    if enter <= leave:
        return enter, 0.0, (enter, leave)
    best, best_t = math.inf, 0.0
    k = len(verts)
    bx, by = ax + dx, ay + dy
    for i in range(k):
        vx, vy = verts[i]
        wx, wy = verts[(i + 1) % k]
        t, g2 = _point_segment_2d(vx, vy, ax, ay, dx, dy)  # vertex to the segment
        if g2 < best:
            best, best_t = g2, t
        for t, px, py in ((0.0, ax, ay), (1.0, bx, by)):  # segment ends to the edge
            _, g2 = _point_segment_2d(px, py, vx, vy, wx - vx, wy - vy)
            if g2 < best:
                best, best_t = g2, t
    return best_t, _sqrt(best), None


def _prism_verdict(p, gap, plan, ax, ay, az, dx, dy, dz, c) -> int:
    """Verdict for a cylinder or convex prism: bounds and evaluated points, then bisection."""
    z0, z1 = p[-2], p[-1]
    c_lo, c_hi = c - BAND_M, c + BAND_M
    t_plan, g_min, t_in, enters = plan
    bz = az + dz
    z_lo, z_hi = (az, bz) if az <= bz else (bz, az)
    h_min = z0 - z_hi if z_hi < z0 else z_lo - z1 if z_lo > z1 else 0.0
    # Lower bound: f(t) = g(t)^2 + h(t)^2 with each term at least its own minimum.
    if g_min * g_min + h_min * h_min >= c_hi * c_hi:
        return FREE
    if t_in is not None and c > BAND_M:
        z_in = _z_interval(az, dz, z0, z1)
        if z_in is not None and enters(z_in):
            return BLOCKED  # the segment enters the solid
    c_lo2 = c_lo * c_lo if c_lo > 0.0 else -1.0
    for t in (t_plan, 0.0, 1.0):
        gx, gy, gz = gap(p, ax + t * dx, ay + t * dy, az + t * dz)
        if gx * gx + gy * gy + gz * gz < c_lo2:
            return BLOCKED
    if h_min == 0.0 and z0 <= z_lo and z_hi <= z1:
        return UNSURE  # distance == g_min exactly, and it is within the band
    verdict, best = _bisect(gap, p, ax, ay, az, dx, dy, dz, c_lo2, c_hi * c_hi)
    if verdict != UNSURE:
        return verdict
    d = _sqrt(best)
    return FREE if d > c_hi else BLOCKED if d < c_lo else UNSURE


def segment_piece_verdict(p: tuple, ax, ay, az, dx, dy, dz, clearance_m: float) -> int:
    """Whether segment ``a + t d`` (t in [0, 1]) keeps ``clearance_m`` from one piece.

    Args:
        p: the piece, from :func:`scalar_pieces`.
        ax, ay, az: segment start, metres.
        dx, dy, dz: segment vector (end - start), metres.
        clearance_m: metres, >= 0.

    Returns:
        FREE (distance > clearance + BAND_M), BLOCKED (distance < clearance - BAND_M, or
        the segment enters the solid and clearance > BAND_M) or UNSURE (ask the vectorised
        kernels).
    """
    code = p[0]
    c = clearance_m
    if code == SPHERE:
        d = _sphere_distance(p, ax, ay, az, dx, dy, dz)
        return FREE if d > c + BAND_M else BLOCKED if d < c - BAND_M else UNSURE
    if code == BOX:
        _, lx, ly, lz, hx, hy, hz = p
        if c > BAND_M and _slab_scalar(ax, ay, az, dx, dy, dz, lx, ly, lz, hx, hy, hz):
            return BLOCKED  # the segment enters the solid
        # Closer than the clearance at an end: blocked without the full kernel.
        c_lo2 = (c - BAND_M) ** 2 if c > BAND_M else -1.0
        for x, y, z in ((ax, ay, az), (ax + dx, ay + dy, az + dz)):
            gx = lx - x if x < lx else x - hx if x > hx else 0.0
            gy = ly - y if y < ly else y - hy if y > hy else 0.0
            gz = lz - z if z < lz else z - hz if z > hz else 0.0
            if gx * gx + gy * gy + gz * gz < c_lo2:
                return BLOCKED
        d = _box_distance(p, ax, ay, az, dx, dy, dz)
        return FREE if d > c + BAND_M else BLOCKED if d < c - BAND_M else UNSURE
    if code == CYLINDER:
        t, g_min, inside = _radial_min(p, ax, ay, dx, dy)

        def enters(z_in):
            # rho^2 is a convex quadratic in t: its minimum over z_in is at the clipped t.
            s = z_in[0] if t < z_in[0] else z_in[1] if t > z_in[1] else t
            _, cx, cy, r, _, _ = p
            qx, qy = ax + s * dx - cx, ay + s * dy - cy
            return qx * qx + qy * qy < r * r

        plan = (t, g_min, (0.0, 1.0) if inside else None, enters)
        return _prism_verdict(p, _cylinder_gap, plan, ax, ay, az, dx, dy, dz, c)
    t, g_min, t_in = _poly_plan(p, ax, ay, dx, dy)

    def enters_poly(z_in):
        return max(z_in[0], t_in[0]) < min(z_in[1], t_in[1])

    plan = (t, g_min, t_in, enters_poly)
    return _prism_verdict(p, _poly_gap, plan, ax, ay, az, dx, dy, dz, c)


def segment_piece_distance(p: tuple, ax, ay, az, dx, dy, dz) -> float:
    """Minimum distance from segment ``a + t d`` (t in [0, 1]) to one piece, scalar.

    Args:
        p: the piece, from :func:`scalar_pieces`.
        ax, ay, az: segment start, metres.
        dx, dy, dz: segment vector (end - start), metres.

    Returns:
        Metres: exact for boxes and spheres (up to rounding); for cylinders and prisms at
        most ``TOLERANCE_M`` above the true value.
    """
    code = p[0]
    if code == BOX:
        return _box_distance(p, ax, ay, az, dx, dy, dz)
    if code == SPHERE:
        return _sphere_distance(p, ax, ay, az, dx, dy, dz)
    gap = _cylinder_gap if code == CYLINDER else _poly_gap
    _, best = _bisect(gap, p, ax, ay, az, dx, dy, dz, -1.0, math.inf)
    return _sqrt(best)
