"""The ground as an obstacle: a height field on a regular grid of local metres (numpy only).

The terrain reader (:mod:`mavplan.scenario.terrain`) samples the DEM bilinearly at the nodes of
a regular grid in the scenario's local frame; this module never sees a raster. Between the
nodes the ground is, in each cell, the **upper** of the cell's two triangulations: a bilinear
patch lies between the two triangulations of its four corners (it is the doubly ruled surface
spanned by them, inside their tetrahedron), so the upper one is never below the bilinear
ground, equals it at the nodes and along the cell edges (where both are linear), and differs
from it by at most ``|h00 + h11 - h10 - h01| / 4`` at a cell's centre (centimetres on a 1 m
DEM). Being piecewise planar and continuous, its distances are exact: the distance from a
segment to the ground (the solid below the surface) is 0 where the segment dips under it and
otherwise the minimum over the triangles of the closed-form segment-triangle distance
(intersection test, both ends to the triangle, the segment to the three edges).

Queries go down a max-pyramid of the cells: a block of 2^k x 2^k cells lies inside the box of
its footprint from far below up to its highest node, so the exact segment-box distance is a
lower bound of the distance to its ground; blocks whose bound is at least the limit (the
clearance) or at least a distance already reached (to a node of another block) are dropped,
and only the cells left at level 0 run the triangle kernels. A segment high above the ground
is decided by one comparison with the highest node near it; one that dips under the ground is
usually found by its samples at the cell spacing (the ground under them, exact) before any
kernel runs.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from mavplan.geometry.kernels import _segment_segment, segment_box
from mavplan.geometry.slab import slab_hits

__all__ = ["HeightField"]

#: The pyramid stops at a level of at most this many blocks on a side.
_TOP_BLOCKS = 8
#: Pairs (segment, block) per step of the descent, so that a batch of long segments low over
#: a large field does not allocate gigabytes at level 0.
_CHUNK_PAIRS = 200_000
_FAR_BELOW_M = 1.0e6


def _dot(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    return np.einsum("...j,...j->...", u, v)


def _point_triangle(p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Distance from points p to triangles abc, all (m, 3): Ericson's closest point (Real-Time
    Collision Detection, 5.1.5), vectorised; the first region of his order wins."""
    ab, ac, ap = b - a, c - a, p - a
    d1, d2 = _dot(ab, ap), _dot(ac, ap)
    bp = p - b
    d3, d4 = _dot(ab, bp), _dot(ac, bp)
    cp = p - c
    d5, d6 = _dot(ab, cp), _dot(ac, cp)
    va = d3 * d6 - d5 * d4
    vb = d5 * d2 - d1 * d6
    vc = d1 * d4 - d3 * d2
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        denom = va + vb + vc
        v_in = np.where(denom != 0.0, vb / denom, 0.0)
        w_in = np.where(denom != 0.0, vc / denom, 0.0)
        q = a + ab * v_in[:, None] + ac * w_in[:, None]
        bc_w = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        in_bc = (va <= 0.0) & (d4 - d3 >= 0.0) & (d5 - d6 >= 0.0)
        q = np.where(in_bc[:, None], b + (c - b) * np.nan_to_num(bc_w)[:, None], q)
        ac_w = d2 / (d2 - d6)
        in_ac = (vb <= 0.0) & (d2 >= 0.0) & (d6 <= 0.0)
        q = np.where(in_ac[:, None], a + ac * np.nan_to_num(ac_w)[:, None], q)
        q = np.where(((d6 >= 0.0) & (d5 <= d6))[:, None], c, q)
        ab_v = d1 / (d1 - d3)
        in_ab = (vc <= 0.0) & (d1 >= 0.0) & (d3 <= 0.0)
        q = np.where(in_ab[:, None], a + ab * np.nan_to_num(ab_v)[:, None], q)
    q = np.where(((d3 >= 0.0) & (d4 <= d3))[:, None], b, q)
    q = np.where(((d1 <= 0.0) & (d2 <= 0.0))[:, None], a, q)
    gap = p - q
    return np.sqrt(_dot(gap, gap))


def segment_triangle(
    p: np.ndarray, d: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray
) -> np.ndarray:
    """Exact distance between segments p + t d (t in [0, 1]) and triangles abc, (m, 3) each.

    0 where the segment crosses the triangle (Moeller-Trumbore); otherwise the closest pair
    has a point on the segment's ends or on the triangle's edges, so it is the least of the
    ends' distances to the triangle and the segment's distances to the three edges.
    """
    e1, e2 = b - a, c - a
    pvec = np.cross(d, e2)
    det = _dot(e1, pvec)
    tvec = p - a
    qvec = np.cross(tvec, e1)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        inv = np.where(det != 0.0, 1.0 / det, 0.0)
        u = _dot(tvec, pvec) * inv
        v = _dot(d, qvec) * inv
        t = _dot(e2, qvec) * inv
    hit = (det != 0.0) & (u >= 0.0) & (v >= 0.0) & (u + v <= 1.0) & (t >= 0.0) & (t <= 1.0)
    ends = np.minimum(_point_triangle(p, a, b, c), _point_triangle(p + d, a, b, c))
    e0 = np.stack((a, b, c), axis=1)  # (m, 3 edges, 3)
    ed = np.stack((b - a, c - b, a - c), axis=1)
    edges = _segment_segment(p[:, None, :], d[:, None, :], e0, ed).min(axis=1)
    return np.where(hit, 0.0, np.minimum(ends, edges))


def _point_segment(q: np.ndarray, a: np.ndarray, d: np.ndarray) -> np.ndarray:
    dd = _dot(d, d)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(dd > 0.0, np.clip(_dot(q - a, d) / dd, 0.0, 1.0), 0.0)
    gap = a + t[:, None] * d - q
    return np.sqrt(_dot(gap, gap))


class HeightField:
    """The ground z = h(x, y) over a regular grid of local metres, and the solid below it.

    Args:
        x0_m, y0_m: the local position of node (0, 0) (the south-west corner), metres.
        cell_m: the node spacing, metres (> 0), the same along x and y.
        heights_m: (ny, nx) ground z at the nodes (z above the origin, metres), finite,
            ny, nx >= 2; row j is y = y0 + j cell, column i is x = x0 + i cell.

    Raises:
        ValueError: a shape, spacing or height is not as described.
    """

    def __init__(self, x0_m: float, y0_m: float, cell_m: float, heights_m: Any):
        h = np.array(heights_m, dtype=float)
        if h.ndim != 2 or h.shape[0] < 2 or h.shape[1] < 2:
            raise ValueError(f"heights_m must be an (ny, nx) array, ny, nx >= 2, got {h.shape}")
        if not np.isfinite(h).all():
            raise ValueError("heights_m must be finite everywhere")
        if not (math.isfinite(cell_m) and cell_m > 0):
            raise ValueError(f"cell_m must be a finite number > 0, got {cell_m!r}")
        h.setflags(write=False)
        self.x0_m = float(x0_m)
        self.y0_m = float(y0_m)
        self.cell_m = float(cell_m)
        self.heights_m = h
        ny, nx = h.shape
        self.x1_m = self.x0_m + (nx - 1) * self.cell_m
        self.y1_m = self.y0_m + (ny - 1) * self.cell_m
        # Per cell: True where the diagonal 00-11 gives the upper triangulation.
        self._diag = (h[:-1, :-1] + h[1:, 1:]) >= (h[:-1, 1:] + h[1:, :-1])
        cell_max = np.maximum(
            np.maximum(h[:-1, :-1], h[:-1, 1:]), np.maximum(h[1:, :-1], h[1:, 1:])
        )
        levels = [cell_max]
        while max(levels[-1].shape) > _TOP_BLOCKS:
            m = levels[-1]
            ry, rx = -m.shape[0] % 2, -m.shape[1] % 2
            if ry or rx:
                m = np.pad(m, ((0, ry), (0, rx)), constant_values=-np.inf)
            levels.append(
                np.maximum.reduce([m[0::2, 0::2], m[0::2, 1::2], m[1::2, 0::2], m[1::2, 1::2]])
            )
        self._levels = levels
        cell_min = np.minimum(
            np.minimum(h[:-1, :-1], h[:-1, 1:]), np.minimum(h[1:, :-1], h[1:, 1:])
        )
        lows = [cell_min]
        while max(lows[-1].shape) > _TOP_BLOCKS:
            m = lows[-1]
            ry, rx = -m.shape[0] % 2, -m.shape[1] % 2
            if ry or rx:
                m = np.pad(m, ((0, ry), (0, rx)), constant_values=np.inf)
            lows.append(
                np.minimum.reduce([m[0::2, 0::2], m[0::2, 1::2], m[1::2, 0::2], m[1::2, 1::2]])
            )
        self._lows = lows
        self.min_m = float(h.min())
        self.max_m = float(h.max())
        self._floor_m = self.min_m - _FAR_BELOW_M

    def __repr__(self) -> str:
        ny, nx = self.heights_m.shape
        return (
            f"HeightField(x {self.x0_m:g}..{self.x1_m:g} m, y {self.y0_m:g}..{self.y1_m:g} m, "
            f"{nx}x{ny} nodes at {self.cell_m:g} m, z {self.min_m:g}..{self.max_m:g} m)"
        )

    # ------------------------------------------------------------------ heights

    def covers(self, x_m: float, y_m: float) -> bool:
        """Whether (x, y) lies over the grid (edges included)."""
        return self.x0_m <= x_m <= self.x1_m and self.y0_m <= y_m <= self.y1_m

    def heights_at(self, x_m: Any, y_m: Any) -> np.ndarray:
        """Ground z at points (arrays of any shape, metres); NaN off the grid."""
        x = np.asarray(x_m, dtype=float)
        y = np.asarray(y_m, dtype=float)
        x, y = np.broadcast_arrays(x, y)
        h = self.heights_m
        ny, nx = h.shape
        u = (x - self.x0_m) / self.cell_m
        v = (y - self.y0_m) / self.cell_m
        inside = (u >= 0) & (u <= nx - 1) & (v >= 0) & (v <= ny - 1)
        u = np.where(inside, u, 0.0)
        v = np.where(inside, v, 0.0)
        i = np.minimum(np.floor(u).astype(np.int64), nx - 2)
        j = np.minimum(np.floor(v).astype(np.int64), ny - 2)
        fu, fv = u - i, v - j
        h00, h10, h01, h11 = h[j, i], h[j, i + 1], h[j + 1, i], h[j + 1, i + 1]
        diag = self._diag[j, i]
        # Diagonal 00-11: triangle (00, 10, 11) where fu >= fv, else (00, 11, 01).
        za = np.where(
            fu >= fv,
            h00 + fu * (h10 - h00) + fv * (h11 - h10),
            h00 + fv * (h01 - h00) + fu * (h11 - h01),
        )
        # Diagonal 10-01: triangle (00, 10, 01) where fu + fv <= 1, else (10, 11, 01).
        zb = np.where(
            fu + fv <= 1.0,
            h00 + fu * (h10 - h00) + fv * (h01 - h00),
            h11 + (1.0 - fu) * (h01 - h11) + (1.0 - fv) * (h10 - h11),
        )
        return np.where(inside, np.where(diag, za, zb), np.nan)

    def height_at(self, x_m: float, y_m: float) -> float:
        """Ground z at one point (NaN off the grid): :meth:`heights_at` in pure Python, the
        same formulas (a numpy call per point cost ten times more in the planner's loops)."""
        h = self.heights_m
        ny, nx = h.shape
        u = (float(x_m) - self.x0_m) / self.cell_m
        v = (float(y_m) - self.y0_m) / self.cell_m
        if not (0.0 <= u <= nx - 1 and 0.0 <= v <= ny - 1):
            return math.nan
        i = min(int(u), nx - 2)
        j = min(int(v), ny - 2)
        fu, fv = u - i, v - j
        h00, h10, h01, h11 = (
            float(h[j, i]),
            float(h[j, i + 1]),
            float(h[j + 1, i]),
            float(h[j + 1, i + 1]),
        )
        if self._diag[j, i]:
            if fu >= fv:
                return h00 + fu * (h10 - h00) + fv * (h11 - h10)
            return h00 + fv * (h01 - h00) + fu * (h11 - h01)
        if fu + fv <= 1.0:
            return h00 + fu * (h10 - h00) + fv * (h01 - h00)
        return h11 + (1.0 - fu) * (h01 - h11) + (1.0 - fv) * (h10 - h11)

    def range_under(self, polygon_xy_m: Sequence[Sequence[float]]) -> tuple[float, float]:
        """(lowest, highest) ground z under a polygon footprint (its nodes, vertices and the
        cells it overlaps: the highest of the nodes of every cell its box meets, so the
        highest is never below the ground under it; the lowest the least of the nodes inside
        and of the ground at its vertices)."""
        poly = np.asarray(polygon_xy_m, dtype=float).reshape(-1, 2)
        at_vertices = self.heights_at(poly[:, 0], poly[:, 1])
        ny, nx = self.heights_m.shape
        i0 = int(np.clip(np.floor((poly[:, 0].min() - self.x0_m) / self.cell_m), 0, nx - 2))
        i1 = int(np.clip(np.floor((poly[:, 0].max() - self.x0_m) / self.cell_m), 0, nx - 2))
        j0 = int(np.clip(np.floor((poly[:, 1].min() - self.y0_m) / self.cell_m), 0, ny - 2))
        j1 = int(np.clip(np.floor((poly[:, 1].max() - self.y0_m) / self.cell_m), 0, ny - 2))
        block = self.heights_m[j0 : j1 + 2, i0 : i1 + 2]
        hi = float(block.max())
        xs = self.x0_m + np.arange(i0, i1 + 2) * self.cell_m
        ys = self.y0_m + np.arange(j0, j1 + 2) * self.cell_m
        gx, gy = np.meshgrid(xs, ys)
        inside = _points_in_polygon(gx.ravel(), gy.ravel(), poly).reshape(gx.shape)
        lows = [float(np.nanmin(at_vertices))] if np.isfinite(at_vertices).any() else []
        if inside.any():
            lows.append(float(block[inside].min()))
        lo = min(lows) if lows else float(block.min())
        return lo, hi

    # ------------------------------------------------------------------ fast scalar tests

    def min_near(self, x_lo: float, y_lo: float, x_hi: float, y_hi: float) -> float:
        """A lower bound of the ground z over a box of (x, y) (inf when off the grid): the
        lowest node of the pyramid's blocks that meet it, at the first level where that is
        at most 4 x 4 blocks."""
        k, i0, i1, j0, j1 = self._blocks_of(x_lo, y_lo, x_hi, y_hi)
        if k < 0:
            return math.inf
        return float(self._lows[k][j0 : j1 + 1, i0 : i1 + 1].min())

    def _blocks_of(self, x_lo: float, y_lo: float, x_hi: float, y_hi: float):
        """(level, i0, i1, j0, j1): the pyramid blocks meeting a box, at the first level
        where they are at most 4 x 4; level -1 when the box is off the grid."""
        if x_hi < self.x0_m or x_lo > self.x1_m or y_hi < self.y0_m or y_lo > self.y1_m:
            return -1, 0, 0, 0, 0
        s = self.cell_m
        n_levels = len(self._levels)
        span = max(x_hi - x_lo, y_hi - y_lo) / s
        k = 0
        while k < n_levels - 1 and span > 3 * (1 << k):
            k += 1
        size = s * (1 << k)
        ny, nx = self._levels[k].shape
        i0 = max(0, int((x_lo - self.x0_m) // size))
        i1 = min(nx - 1, int((x_hi - self.x0_m) // size))
        j0 = max(0, int((y_lo - self.y0_m) // size))
        j1 = min(ny - 1, int((y_hi - self.y0_m) // size))
        return k, i0, i1, j0, j1

    def agl_range_along(self, a: Sequence[float], b: Sequence[float]) -> tuple[float, float]:
        """(lowest, highest) height above the ground along the segment a-b, exact: z minus
        the ground is piecewise linear along it, with breaks where the segment's footprint
        crosses a cell edge or a cell's diagonal, so both extremes are at the ends or at those
        crossings. NaN when the footprint leaves the grid."""
        t = self._breaks(np.asarray(a, dtype=float), np.asarray(b, dtype=float))
        pa, pb = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
        p = pa + t[:, None] * (pb - pa)
        agl = p[:, 2] - self.heights_at(p[:, 0], p[:, 1])
        if not np.isfinite(agl).all():
            return math.nan, math.nan
        return float(agl.min()), float(agl.max())

    def _breaks(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """The sorted parameters t in [0, 1] where the ground under a + t (b - a) changes
        slope (cell edges, diagonals), with 0 and 1."""
        s = self.cell_m
        d = b - a
        ts = [np.array([0.0, 1.0])]
        for axis, origin in ((0, self.x0_m), (1, self.y0_m)):
            if d[axis] != 0.0:
                u0 = (a[axis] - origin) / s
                u1 = (b[axis] - origin) / s
                lines = np.arange(math.ceil(min(u0, u1)), math.floor(max(u0, u1)) + 1)
                ts.append((origin + lines * s - a[axis]) / d[axis])
        t = np.unique(np.clip(np.concatenate(ts), 0.0, 1.0))
        if len(t) < 2:
            return t
        # In each interval the footprint stays in one cell; its diagonal may cut it once.
        t0, t1 = t[:-1], t[1:]
        mid = a + (0.5 * (t0 + t1))[:, None] * d
        ny, nx = self.heights_m.shape
        i = np.clip(np.floor((mid[:, 0] - self.x0_m) / s).astype(np.int64), 0, nx - 2)
        j = np.clip(np.floor((mid[:, 1] - self.y0_m) / s).astype(np.int64), 0, ny - 2)
        diag = self._diag[j, i]

        def f(tt: np.ndarray) -> np.ndarray:
            q = a + tt[:, None] * d
            u = (q[:, 0] - self.x0_m) / s - i
            v = (q[:, 1] - self.y0_m) / s - j
            return np.where(diag, u - v, u + v - 1.0)

        f0, f1 = f(t0), f(t1)
        cut = (f0 * f1) < 0.0
        with np.errstate(divide="ignore", invalid="ignore"):
            tc = t0 + f0 / (f0 - f1) * (t1 - t0)
        return np.unique(np.concatenate((t, tc[cut])))

    def max_near(self, x_lo: float, y_lo: float, x_hi: float, y_hi: float) -> float:
        """An upper bound of the ground z over a box of (x, y) (-inf when off the grid): the
        highest node of the pyramid's blocks that meet it, at the first level where that is
        at most 4 x 4 blocks."""
        k, i0, i1, j0, j1 = self._blocks_of(x_lo, y_lo, x_hi, y_hi)
        if k < 0:
            return -math.inf
        return float(self._levels[k][j0 : j1 + 1, i0 : i1 + 1].max())

    def segment_verdict(
        self, a: Sequence[float], b: Sequence[float], clearance_m: float
    ) -> bool | None:
        """True: the segment is at least ``clearance_m`` above every ground point near it
        (free); False: a point of it is less than ``clearance_m`` above the ground straight
        under it (blocked, as the distance is at most that height); None: undecided."""
        ax, ay, az = a
        bx, by, bz = b
        c = clearance_m
        top = self.max_near(min(ax, bx) - c, min(ay, by) - c, max(ax, bx) + c, max(ay, by) + c)
        if min(az, bz) - c >= top and (c > 0 or min(az, bz) > top):
            return True
        for x, y, z in ((ax, ay, az), (bx, by, bz)):
            if self.covers(x, y):
                g = self.height_at(x, y)
                if z - g < c or z <= g:
                    return False
        return None

    # ------------------------------------------------------------------ exact queries

    def segments_free(self, a: np.ndarray, b: np.ndarray, clearance_m: float) -> np.ndarray:
        """(n,) whether each segment a-b keeps at least ``clearance_m`` (and > 0) from the
        ground. Exact (not sampled)."""
        a = np.asarray(a, dtype=float).reshape(-1, 3)
        b = np.asarray(b, dtype=float).reshape(-1, 3)
        free = np.ones(len(a), dtype=bool)
        todo = []
        for k, (pa, pb) in enumerate(zip(a.tolist(), b.tolist(), strict=True)):
            verdict = self.segment_verdict(pa, pb, clearance_m)
            if verdict is None:
                todo.append(k)
            else:
                free[k] = verdict
        if not todo:
            return free
        rows = np.array(todo, dtype=np.int64)
        free[rows] = self.undecided_free(a[rows], b[rows], clearance_m)
        return free

    def undecided_free(self, a: np.ndarray, b: np.ndarray, clearance_m: float) -> np.ndarray:
        """:meth:`segments_free` for segments :meth:`segment_verdict` left undecided."""
        free = np.ones(len(a), dtype=bool)
        rows = np.arange(len(a))
        low = self._sampled_low(a[rows], b[rows], clearance_m)
        free[rows[low]] = False
        rows = rows[~low]
        if not len(rows):
            return free
        # Each segment in pieces of a few clearances: a piece whose lowest point is the
        # clearance above the highest ground near it is free; only the others (as segments of
        # their own: a segment is free when all its pieces are) go down the pyramid.
        owner, pa, pb = self._pieces_near_ground(a[rows], b[rows], clearance_m)
        if len(owner):
            dist = self.segments_distance(pa, pb - pa, clearance_m, verdict=True)
            bad = ~((dist >= clearance_m) & (dist > 0.0))
            free[rows[np.unique(owner[bad])]] = False
        return free

    def _pieces_near_ground(self, a: np.ndarray, b: np.ndarray, clearance_m: float):
        """(owner, starts, ends) of the pieces of the segments that the highest ground near
        them does not clear (see segments_free)."""
        c = clearance_m
        piece_m = max(4.0 * c, 16.0 * self.cell_m)
        owners, starts, ends = [], [], []
        for k in range(len(a)):
            length = float(np.hypot(*(b[k, :2] - a[k, :2])))
            n = max(1, math.ceil(length / piece_m))
            t = np.linspace(0.0, 1.0, n + 1)
            p = a[k] + t[:, None] * (b[k] - a[k])
            for q0, q1 in zip(p[:-1].tolist(), p[1:].tolist(), strict=True):
                top = self.max_near(
                    min(q0[0], q1[0]) - c,
                    min(q0[1], q1[1]) - c,
                    max(q0[0], q1[0]) + c,
                    max(q0[1], q1[1]) + c,
                )
                low = min(q0[2], q1[2])
                if low - c >= top and (c > 0 or low > top):
                    continue
                owners.append(k)
                starts.append(q0)
                ends.append(q1)
        return (
            np.array(owners, dtype=np.int64),
            np.array(starts, dtype=float).reshape(-1, 3),
            np.array(ends, dtype=float).reshape(-1, 3),
        )

    def _sampled_low(self, a: np.ndarray, b: np.ndarray, clearance_m: float) -> np.ndarray:
        """(n,) True where a point sampled at the cell spacing along the segment is less than
        the clearance above the ground under it (an exact "blocked": see segment_verdict)."""
        out = np.zeros(len(a), dtype=bool)
        span = np.hypot(b[:, 0] - a[:, 0], b[:, 1] - a[:, 1]) / self.cell_m
        counts = np.minimum(np.ceil(span).astype(np.int64) + 1, 100_000)
        for k in range(len(a)):  # a short Python loop: batches here are a few segments
            t = np.linspace(0.0, 1.0, int(counts[k]) + 1)
            p = a[k] + t[:, None] * (b[k] - a[k])
            g = self.heights_at(p[:, 0], p[:, 1])
            gap = p[:, 2] - g
            out[k] = bool(np.any((gap < clearance_m) | (gap <= 0.0)))
        return out

    def _block_boxes(self, k: int, bj: np.ndarray, bi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        size = 1 << k
        ncy, ncx = self._levels[0].shape
        x_lo = self.x0_m + bi * size * self.cell_m
        x_hi = self.x0_m + np.minimum((bi + 1) * size, ncx) * self.cell_m
        y_lo = self.y0_m + bj * size * self.cell_m
        y_hi = self.y0_m + np.minimum((bj + 1) * size, ncy) * self.cell_m
        top = self._levels[k][bj, bi]
        lo = np.stack((x_lo, y_lo, np.full(len(bj), self._floor_m)), axis=1)
        hi = np.stack((x_hi, y_hi, top), axis=1)
        return lo, hi

    def segments_distance(
        self, a: np.ndarray, d: np.ndarray, limit_m: float = math.inf, *, verdict: bool = False
    ) -> np.ndarray:
        """(n,) distance from each segment a + t d to the ground (0 where it dips under it).

        Exact where below ``limit_m``; elsewhere some value >= ``limit_m``. With ``verdict``
        a segment stops being refined once it is known to be nearer than ``limit_m``.
        """
        a = np.asarray(a, dtype=float).reshape(-1, 3)
        d = np.asarray(d, dtype=float).reshape(-1, 3)
        m = len(a)
        best = np.full(m, np.inf)
        if m == 0:
            return best
        # The ground is the solid below the surface: an end under it is at distance 0 (a
        # segment partly under it crosses a triangle, which the kernels find).
        for end in (a, a + d):
            g = self.heights_at(end[:, 0], end[:, 1])
            best[np.isfinite(g) & (end[:, 2] <= g)] = 0.0
        rows = np.flatnonzero(best > 0.0)
        top = len(self._levels) - 1
        tj, ti = np.nonzero(np.isfinite(self._levels[top]))
        seg = np.repeat(rows, len(tj))
        bj = np.tile(tj, len(rows))
        bi = np.tile(ti, len(rows))
        h = self.heights_m
        for k in range(top, -1, -1):
            if len(seg) == 0:
                break
            lo, hi = self._block_boxes(k, bj, bi)
            sa, sd = a[seg], d[seg]
            lb = np.where(slab_hits(sa, sd, lo, hi), 0.0, segment_box(sa, sd, lo, hi))
            # A point of the ground in the block: its first node.
            nj = np.minimum(bj << k, h.shape[0] - 1)
            ni = np.minimum(bi << k, h.shape[1] - 1)
            node = np.stack(
                (self.x0_m + ni * self.cell_m, self.y0_m + nj * self.cell_m, h[nj, ni]), axis=1
            )
            np.minimum.at(best, seg, _point_segment(node, sa, sd))
            bound = np.minimum(best, limit_m)
            keep = lb < bound[seg]
            if verdict:
                keep &= best[seg] >= limit_m
            seg, bj, bi = seg[keep], bj[keep], bi[keep]
            if k == 0:
                break
            # The four children of each block that exist at level k - 1.
            ny, nx = self._levels[k - 1].shape
            cj = (bj[:, None] * 2 + np.array([0, 0, 1, 1])).ravel()
            ci = (bi[:, None] * 2 + np.array([0, 1, 0, 1])).ravel()
            cs = np.repeat(seg, 4)
            ok = (cj < ny) & (ci < nx)
            seg, bj, bi = cs[ok], cj[ok], ci[ok]
        for s0 in range(0, len(seg), _CHUNK_PAIRS):
            part = slice(s0, s0 + _CHUNK_PAIRS)
            dist = self._cells_distance(a[seg[part]], d[seg[part]], bj[part], bi[part])
            np.minimum.at(best, seg[part], dist)
        return best

    def _cells_distance(
        self, a: np.ndarray, d: np.ndarray, j: np.ndarray, i: np.ndarray
    ) -> np.ndarray:
        """Exact distance from each segment to the ground of cell (j, i): its two triangles."""
        h = self.heights_m
        s = self.cell_m
        x0 = self.x0_m + i * s
        y0 = self.y0_m + j * s
        p00 = np.stack((x0, y0, h[j, i]), axis=1)
        p10 = np.stack((x0 + s, y0, h[j, i + 1]), axis=1)
        p01 = np.stack((x0, y0 + s, h[j + 1, i]), axis=1)
        p11 = np.stack((x0 + s, y0 + s, h[j + 1, i + 1]), axis=1)
        diag = self._diag[j, i][:, None]
        # Diagonal 00-11: (00, 10, 11), (00, 11, 01); diagonal 10-01: (00, 10, 01), (10, 11, 01).
        t1 = segment_triangle(a, d, p00, p10, np.where(diag, p11, p01))
        t2 = segment_triangle(a, d, np.where(diag, p00, p10), np.where(diag, p11, p11), p01)
        return np.minimum(t1, t2)


def _points_in_polygon(x: np.ndarray, y: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Even-odd rule (boundary points may go either way; callers add the vertices)."""
    inside = np.zeros(len(x), dtype=bool)
    n = len(poly)
    for k in range(n):
        x1, y1 = poly[k]
        x2, y2 = poly[(k + 1) % n]
        crosses = (y1 > y) != (y2 > y)
        with np.errstate(divide="ignore", invalid="ignore"):
            at = x1 + (y - y1) * (x2 - x1) / (y2 - y1)
        inside ^= crosses & (x < at)
    return inside
