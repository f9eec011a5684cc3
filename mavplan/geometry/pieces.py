"""The convex pieces obstacles are made of: one typed class per kind, with scalar kernels.

Every obstacle (:mod:`mavplan.geometry.obstacles`) is a union of convex pieces: a
:class:`SpherePiece`, a :class:`BoxPiece`, a vertical :class:`CylinderPiece` or a
:class:`PrismPiece` (a vertical prism over a convex polygon of at most
:data:`MAX_PIECE_VERTICES` vertices). The vectorised kernels (:mod:`mavplan.geometry.kernels`)
work on their packed arrays (:class:`mavplan.geometry.distance.PieceSet`); the methods here
answer for one segment against one piece in plain floats and the math module, no numpy, for
the single-segment fast path of :class:`mavplan.geometry.World`.

Each :meth:`ConvexPiece.segment_verdict` first takes the cheap exact decisions (a lower bound
on the distance at or above the clearance -> free; the segment entering the solid, or one
evaluated point closer than the clearance -> blocked) and only then computes the distance. A
verdict is given only when the distance is more than :data:`BAND_M` from the clearance: the
vectorised kernels are the reference, and within the band (a segment grazing the inflated
surface) the caller asks them, so both paths answer identically.

Frame: local ENU metres. This module imports nothing from the rest of mavplan.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import ClassVar

from mavplan.geometry.kernels import TOLERANCE_M
from mavplan.geometry.slab import slab_hit

__all__ = [
    "BAND_M",
    "BLOCKED",
    "FREE",
    "MAX_PIECE_VERTICES",
    "UNSURE",
    "BoxPiece",
    "ConvexPiece",
    "CylinderPiece",
    "PrismPiece",
    "SpherePiece",
]

Vec3 = tuple[float, float, float]

#: Largest vertex count of one convex prism piece (bigger convex footprints are split).
MAX_PIECE_VERTICES = 8
#: Verdicts of :meth:`ConvexPiece.segment_verdict`.
FREE, BLOCKED, UNSURE = 1, 0, -1
#: Scalar verdicts are only given when the distance is farther than this from the clearance,
#: metres. Far above the scalar kernels' rounding error (~1e-12 m for coordinates of a few
#: kilometres) and the bisection tolerance TOLERANCE_M.
BAND_M = 1e-6

_sqrt = math.sqrt


class ConvexPiece:
    """A closed convex solid, part of an obstacle. Subclasses are frozen dataclasses."""

    kind: ClassVar[str] = ""

    @property
    def aabb_min_m(self) -> Vec3:  # pragma: no cover - overridden
        """Lower corner of the axis-aligned bounding box, metres."""
        raise NotImplementedError

    @property
    def aabb_max_m(self) -> Vec3:  # pragma: no cover - overridden
        """Upper corner of the axis-aligned bounding box, metres."""
        raise NotImplementedError

    def segment_verdict(self, ax, ay, az, dx, dy, dz, clearance_m: float) -> int:
        """Whether segment ``a + t d`` (t in [0, 1]) keeps ``clearance_m`` from this piece.

        Args:
            ax, ay, az: segment start, metres.
            dx, dy, dz: segment vector (end - start), metres.
            clearance_m: metres, >= 0.

        Returns:
            FREE (distance > clearance + BAND_M), BLOCKED (distance < clearance - BAND_M, or
            the segment enters the solid and clearance > BAND_M) or UNSURE (ask the
            vectorised kernels).
        """
        raise NotImplementedError  # pragma: no cover - overridden

    def segment_distance(self, ax, ay, az, dx, dy, dz) -> float:
        """Minimum distance from segment ``a + t d`` (t in [0, 1]) to this piece, metres.

        Exact for boxes and spheres (up to rounding); for cylinders and prisms at most
        ``TOLERANCE_M`` above the true value.
        """
        raise NotImplementedError  # pragma: no cover - overridden


def _verdict(d: float, c: float) -> int:
    return FREE if d > c + BAND_M else BLOCKED if d < c - BAND_M else UNSURE


@dataclass(frozen=True, slots=True)
class SpherePiece(ConvexPiece):
    """A ball: ``center_m`` (x, y, z) and ``radius_m``, metres."""

    center_m: Vec3
    radius_m: float
    kind: ClassVar[str] = "sphere"

    @property
    def aabb_min_m(self) -> Vec3:
        x, y, z = self.center_m
        r = self.radius_m
        return (x - r, y - r, z - r)

    @property
    def aabb_max_m(self) -> Vec3:
        x, y, z = self.center_m
        r = self.radius_m
        return (x + r, y + r, z + r)

    def segment_distance(self, ax, ay, az, dx, dy, dz) -> float:
        cx, cy, cz = self.center_m
        dd = dx * dx + dy * dy + dz * dz
        t = 0.0
        if dd > 0.0:
            t = ((cx - ax) * dx + (cy - ay) * dy + (cz - az) * dz) / dd
            t = 0.0 if t < 0.0 else 1.0 if t > 1.0 else t
        gx, gy, gz = ax + t * dx - cx, ay + t * dy - cy, az + t * dz - cz
        gap = _sqrt(gx * gx + gy * gy + gz * gz) - self.radius_m
        return gap if gap > 0.0 else 0.0

    def segment_verdict(self, ax, ay, az, dx, dy, dz, clearance_m: float) -> int:
        return _verdict(self.segment_distance(ax, ay, az, dx, dy, dz), clearance_m)


@dataclass(frozen=True, slots=True)
class BoxPiece(ConvexPiece):
    """An axis-aligned box between ``min_m`` and ``max_m`` (x, y, z), metres."""

    min_m: Vec3
    max_m: Vec3
    kind: ClassVar[str] = "box"

    @property
    def aabb_min_m(self) -> Vec3:
        return self.min_m

    @property
    def aabb_max_m(self) -> Vec3:
        return self.max_m

    def segment_distance(self, ax, ay, az, dx, dy, dz) -> float:
        """Exact: breakpoints and stationary points (:mod:`mavplan.geometry.kernels`)."""
        lx, ly, lz = self.min_m
        hx, hy, hz = self.max_m
        if slab_hit(ax, ay, az, dx, dy, dz, lx, ly, lz, hx, hy, hz):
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

    def segment_verdict(self, ax, ay, az, dx, dy, dz, clearance_m: float) -> int:
        c = clearance_m
        lx, ly, lz = self.min_m
        hx, hy, hz = self.max_m
        if c > BAND_M and slab_hit(ax, ay, az, dx, dy, dz, lx, ly, lz, hx, hy, hz):
            return BLOCKED  # the segment enters the solid
        # Closer than the clearance at an end: blocked without the full kernel.
        c_lo2 = (c - BAND_M) ** 2 if c > BAND_M else -1.0
        for x, y, z in ((ax, ay, az), (ax + dx, ay + dy, az + dz)):
            gx = lx - x if x < lx else x - hx if x > hx else 0.0
            gy = ly - y if y < ly else y - hy if y > hy else 0.0
            gz = lz - z if z < lz else z - hz if z > hz else 0.0
            if gx * gx + gy * gy + gz * gz < c_lo2:
                return BLOCKED
        return _verdict(self.segment_distance(ax, ay, az, dx, dy, dz), c)


# --------------------------------------------------------------------------- vertical prisms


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


def _bisect(gap, ax, ay, az, dx, dy, dz, below2: float, above2: float):
    """Minimise f(t) = |gap(p(t))|^2 over [0, 1] by bisection on f' (convex f).

    ``gap(x, y, z)`` is the vector from the piece's closest point to (x, y, z). Stops early
    when an evaluated f is below ``below2`` or the end-tangent lower bound of f is above
    ``above2``.

    Returns:
        (verdict, best f): BLOCKED, FREE, or UNSURE with f converged to TOLERANCE_M.
    """

    def fg(t):
        gx, gy, gz = gap(ax + t * dx, ay + t * dy, az + t * dz)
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


def _point_segment_2d(px, py, ax, ay, ex, ey):
    """(s, squared distance) of the point of segment a + s e (s in [0, 1]) nearest to p."""
    ee = ex * ex + ey * ey
    s = 0.0
    if ee > 0.0:
        s = ((px - ax) * ex + (py - ay) * ey) / ee
        s = 0.0 if s < 0.0 else 1.0 if s > 1.0 else s
    gx, gy = px - ax - s * ex, py - ay - s * ey
    return s, gx * gx + gy * gy


class _VerticalPrism(ConvexPiece):
    """Shared by cylinders and polygon prisms: a 2D convex set times [z_min_m, z_max_m]."""

    z_min_m: float
    z_max_m: float

    def _gap(self, x, y, z) -> tuple[float, float, float]:  # pragma: no cover - overridden
        raise NotImplementedError

    def _plan(self, ax, ay, dx, dy):  # pragma: no cover - overridden
        """(t of the closest approach in plan, plan distance, t-interval inside or None,
        enters(z_interval) -> bool)."""
        raise NotImplementedError

    def segment_distance(self, ax, ay, az, dx, dy, dz) -> float:
        _, best = _bisect(self._gap, ax, ay, az, dx, dy, dz, -1.0, math.inf)
        return _sqrt(best)

    def segment_verdict(self, ax, ay, az, dx, dy, dz, clearance_m: float) -> int:
        """Bounds and evaluated points first, then bisection."""
        c = clearance_m
        z0, z1 = self.z_min_m, self.z_max_m
        c_lo, c_hi = c - BAND_M, c + BAND_M
        t_plan, g_min, t_in, enters = self._plan(ax, ay, dx, dy)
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
        gap = self._gap
        for t in (t_plan, 0.0, 1.0):
            gx, gy, gz = gap(ax + t * dx, ay + t * dy, az + t * dz)
            if gx * gx + gy * gy + gz * gz < c_lo2:
                return BLOCKED
        if h_min == 0.0 and z0 <= z_lo and z_hi <= z1:
            return UNSURE  # distance == g_min exactly, and it is within the band
        verdict, best = _bisect(gap, ax, ay, az, dx, dy, dz, c_lo2, c_hi * c_hi)
        if verdict != UNSURE:
            return verdict
        return _verdict(_sqrt(best), c)


@dataclass(frozen=True, slots=True)
class CylinderPiece(_VerticalPrism):
    """A vertical cylinder: axis at ``center_xy_m``, ``radius_m``, from ``z_min_m`` to
    ``z_max_m``, metres."""

    center_xy_m: tuple[float, float]
    radius_m: float
    z_min_m: float
    z_max_m: float
    kind: ClassVar[str] = "cylinder"

    @property
    def aabb_min_m(self) -> Vec3:
        x, y = self.center_xy_m
        return (x - self.radius_m, y - self.radius_m, self.z_min_m)

    @property
    def aabb_max_m(self) -> Vec3:
        x, y = self.center_xy_m
        return (x + self.radius_m, y + self.radius_m, self.z_max_m)

    def _gap(self, x, y, z):
        cx, cy = self.center_xy_m
        r = self.radius_m
        vx, vy = x - cx, y - cy
        rho = _sqrt(vx * vx + vy * vy)
        if rho > r:
            scale = 1.0 - r / rho
            gx, gy = vx * scale, vy * scale
        else:
            gx = gy = 0.0
        return gx, gy, _z_gap(z, self.z_min_m, self.z_max_m)

    def _plan(self, ax, ay, dx, dy):
        cx, cy = self.center_xy_m
        r = self.radius_m
        vx, vy = ax - cx, ay - cy
        ww = dx * dx + dy * dy
        t = 0.0
        if ww > 0.0:
            t = -(vx * dx + vy * dy) / ww
            t = 0.0 if t < 0.0 else 1.0 if t > 1.0 else t
        qx, qy = vx + t * dx, vy + t * dy
        rho = _sqrt(qx * qx + qy * qy)

        def enters(z_in):
            # rho^2 is a convex quadratic in t: its minimum over z_in is at the clipped t.
            s = z_in[0] if t < z_in[0] else z_in[1] if t > z_in[1] else t
            px, py = ax + s * dx - cx, ay + s * dy - cy
            return px * px + py * py < r * r

        return t, (rho - r if rho > r else 0.0), ((0.0, 1.0) if rho <= r else None), enters


@dataclass(frozen=True, slots=True)
class PrismPiece(_VerticalPrism):
    """A vertical prism over a convex polygon: ``vertices_xy_m`` counter-clockwise (3 to
    :data:`MAX_PIECE_VERTICES`), from ``z_min_m`` to ``z_max_m``, metres.

    ``normals`` (derived) are the outward edge normals, not unit: edge (ex, ey) -> (ey, -ex).
    """

    vertices_xy_m: tuple[tuple[float, float], ...]
    z_min_m: float
    z_max_m: float
    normals: tuple[tuple[float, float], ...] = ()
    #: Per edge i (vertex i to i + 1): (vx, vy, ex, ey, ex^2 + ey^2), what the scalar
    #: kernels read edge by edge (derived, as ``normals``).
    edges: tuple[tuple[float, float, float, float, float], ...] = field(
        default=(), compare=False, repr=False
    )
    kind: ClassVar[str] = "prism"

    def __post_init__(self) -> None:
        k = len(self.vertices_xy_m)
        if not 3 <= k <= MAX_PIECE_VERTICES:
            raise ValueError(
                f"a convex prism piece has 3 to {MAX_PIECE_VERTICES} vertices, not {k}"
            )
        verts = self.vertices_xy_m
        normals = []
        edges = []
        for (vx, vy), (wx, wy) in zip(verts, (*verts[1:], verts[0]), strict=True):
            ex, ey = wx - vx, wy - vy
            normals.append((ey, -ex))
            edges.append((vx, vy, ex, ey, ex * ex + ey * ey))
        object.__setattr__(self, "normals", tuple(normals))
        object.__setattr__(self, "edges", tuple(edges))

    @property
    def aabb_min_m(self) -> Vec3:
        xs, ys = zip(*self.vertices_xy_m, strict=True)
        return (min(xs), min(ys), self.z_min_m)

    @property
    def aabb_max_m(self) -> Vec3:
        xs, ys = zip(*self.vertices_xy_m, strict=True)
        return (max(xs), max(ys), self.z_max_m)

    def _gap(self, x, y, z):
        inside = True
        for (vx, vy), (nx, ny) in zip(self.vertices_xy_m, self.normals, strict=True):
            if (x - vx) * nx + (y - vy) * ny > 0.0:
                inside = False
                break
        bx = by = 0.0
        if not inside:
            best = math.inf
            for vx, vy, ex, ey, ee in self.edges:
                s = ((x - vx) * ex + (y - vy) * ey) / ee
                s = 0.0 if s < 0.0 else 1.0 if s > 1.0 else s
                gx, gy = x - (vx + s * ex), y - (vy + s * ey)
                g2 = gx * gx + gy * gy
                if g2 < best:
                    best, bx, by = g2, gx, gy
        return bx, by, _z_gap(z, self.z_min_m, self.z_max_m)

    def _plan(self, ax, ay, dx, dy):
        verts = self.vertices_xy_m
        enter, leave = 0.0, 1.0
        for (vx, vy), (nx, ny) in zip(verts, self.normals, strict=True):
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
            t_in = (enter, leave)

            def enters(z_in):
                return max(z_in[0], t_in[0]) < min(z_in[1], t_in[1])

            return enter, 0.0, t_in, enters
        best, best_t = math.inf, 0.0
        bx, by = ax + dx, ay + dy
        dd = dx * dx + dy * dy
        # _point_segment_2d inlined (the same arithmetic): vertex i to the segment, then
        # each segment end to edge i; in that order, as ties keep the first t found.
        for vx, vy, ex, ey, ee in self.edges:
            t = 0.0
            if dd > 0.0:
                t = ((vx - ax) * dx + (vy - ay) * dy) / dd
                t = 0.0 if t < 0.0 else 1.0 if t > 1.0 else t
            gx, gy = vx - ax - t * dx, vy - ay - t * dy
            g2 = gx * gx + gy * gy
            if g2 < best:
                best, best_t = g2, t
            s = 0.0
            if ee > 0.0:
                s = ((ax - vx) * ex + (ay - vy) * ey) / ee
                s = 0.0 if s < 0.0 else 1.0 if s > 1.0 else s
            gx, gy = ax - vx - s * ex, ay - vy - s * ey
            g2 = gx * gx + gy * gy
            if g2 < best:
                best, best_t = g2, 0.0
            s = 0.0
            if ee > 0.0:
                s = ((bx - vx) * ex + (by - vy) * ey) / ee
                s = 0.0 if s < 0.0 else 1.0 if s > 1.0 else s
            gx, gy = bx - vx - s * ex, by - vy - s * ey
            g2 = gx * gx + gy * gy
            if g2 < best:
                best, best_t = g2, 1.0
        return best_t, _sqrt(best), None, None
