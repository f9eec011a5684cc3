"""Obstacle shapes and the flight volume, validated on construction.

Frame: local ENU metres (x east, y north, z up) at the scenario origin.

Every obstacle is a closed solid. Each one is also a union of *convex pieces*
(:mod:`mavplan.geometry.pieces`: a box, a sphere, a vertical cylinder, or a vertical prism
over a convex polygon); the exact distance kernels work on those pieces, and the
distance to an obstacle is the minimum over its pieces (exact, because the distance to a
union of sets is the minimum of the distances to the sets). A non-convex prism footprint is
split by ear clipping into triangles; one of more than :data:`LARGE_FOOTPRINT_VERTICES`
vertices (a building traced from a map, a city block) by GEOS's constrained Delaunay
triangulation (O(n log n), where ear clipping costs O(n^2) and more), its triangles merged back
into convex pieces of up to 8 vertices.

Constructors raise :class:`ValueError` with a message that says exactly what is wrong; the
scenario loader adds the file and key path.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

from mavplan.geometry.pieces import (
    MAX_PIECE_VERTICES,
    BoxPiece,
    ConvexPiece,
    CylinderPiece,
    PrismPiece,
    SpherePiece,
)

__all__ = ["Obstacle", "Box", "Cylinder", "Sphere", "Prism", "Bounds", "ConvexPiece"]

_AXES = "xyz"
#: Footprints with more vertices are split by GEOS's constrained Delaunay triangulation and a
#: convex merge; smaller ones keep ear clipping (the pieces the shipped missions were planned
#: among, float for float).
LARGE_FOOTPRINT_VERTICES = 16
#: Footprints with more vertices are checked simple by GEOS (a C sweep) before the exact
#: pure-Python pair test, which then only runs to name the edges of a ring GEOS refuses.
GEOS_CHECK_VERTICES = 8

Vec3 = tuple[float, float, float]


# --------------------------------------------------------------------------- validation


def _finite(name: str, value: Any) -> float:
    if isinstance(value, bool | str | bytes):
        raise ValueError(f"{name} must be a number, got {value!r}")
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(number):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    return number


def _vector(name: str, value: Any, size: int) -> tuple[float, ...]:
    if isinstance(value, str | bytes) or not hasattr(value, "__len__") or len(value) != size:
        raise ValueError(f"{name} must be {size} numbers, got {value!r}")
    return tuple(_finite(f"{name}[{i}]", v) for i, v in enumerate(value))


def _float_pairs(raw: Any) -> list[tuple[float, float]] | None:
    """``raw`` as (x, y) float pairs in one numpy pass when it is plainly finite int/float
    pairs (a map's thousands of vertices), else None (then each vertex is checked)."""
    if len(raw) < 16:
        return None  # small footprints: the plain loop is as fast
    try:
        arr = np.asarray(raw)
    except (TypeError, ValueError):
        return None
    if arr.ndim != 2 or arr.shape[1] != 2 or arr.dtype.kind not in "fi":
        return None
    arr = arr.astype(float)
    if not np.isfinite(arr).all():
        return None
    return [(x, y) for x, y in arr.tolist()]


def _positive(name: str, value: Any) -> float:
    number = _finite(name, value)
    if number <= 0.0:
        raise ValueError(f"{name} must be > 0, got {number!r}")
    return number


def _ordered_vectors(
    lo_name: str, lo: tuple[float, ...], hi_name: str, hi: tuple[float, ...]
) -> None:
    for axis, a, b in zip(_AXES, lo, hi, strict=True):
        if not a < b:
            raise ValueError(
                f"{lo_name} must be below {hi_name} on every axis; on {axis}, {a!r} is not below {b!r}"
            )


def _ordered_heights(z_min_m: float, z_max_m: float) -> None:
    if not z_min_m < z_max_m:
        raise ValueError(f"z_min_m ({z_min_m!r}) must be below z_max_m ({z_max_m!r})")


def _as_point(p: Any) -> np.ndarray:
    q = np.asarray(p, dtype=float)
    if q.shape != (3,):
        raise ValueError(f"a point must have 3 coordinates (x, y, z metres), got shape {q.shape}")
    return q


# --------------------------------------------------------------------------- base class


class Obstacle:
    """Base of every obstacle: a closed solid in local ENU metres.

    Subclasses provide ``kind``, ``aabb_min_m``/``aabb_max_m`` (axis-aligned bounding box,
    tuples of metres) and their convex pieces; :meth:`point_distance` is shared. Every shape
    takes an optional ``name`` (its last field): what messages call it; it changes no geometry.
    """

    kind: str = ""
    #: What the scenario calls it (``name:``), for messages; None when unnamed.
    name: str | None = None

    @property
    def aabb_min_m(self) -> Vec3:  # pragma: no cover - overridden
        """Lower corner of the axis-aligned bounding box, metres."""
        raise NotImplementedError

    @property
    def aabb_max_m(self) -> Vec3:  # pragma: no cover - overridden
        """Upper corner of the axis-aligned bounding box, metres."""
        raise NotImplementedError

    def convex_pieces(self) -> tuple[ConvexPiece, ...]:
        """The convex solids whose union is this obstacle."""
        return tuple(piece_type(*args) for piece_type, args in self.convex_piece_args())

    def convex_piece_args(self) -> tuple[tuple[type[ConvexPiece], tuple], ...]:
        """:meth:`convex_pieces` as (piece class, constructor arguments) pairs, unmade.

        What :class:`mavplan.geometry.distance.PieceSet` packs: the arrays of thousands of
        obstacles cost less to build than their piece objects.
        """
        raise NotImplementedError  # pragma: no cover - overridden

    @cached_property
    def _piece_set(self):
        from mavplan.geometry.distance import PieceSet

        return PieceSet([self])

    def point_distance(self, p: Any) -> float:
        """Euclidean distance from a point to this solid (0 on or inside it).

        Args:
            p: the point, 3 coordinates in metres.

        Returns:
            The distance in metres.

        Raises:
            ValueError: ``p`` is not 3 numbers.
        """
        pieces = self._piece_set
        q = _as_point(p)[None, :]
        ids = np.arange(pieces.count)
        return float(pieces.point_distances(np.repeat(q, pieces.count, axis=0), ids).min())


# --------------------------------------------------------------------------- shapes


@dataclass(frozen=True)
class Box(Obstacle):
    """An axis-aligned box between two corners.

    Args:
        min_m: lower corner (x, y, z), metres.
        max_m: upper corner, metres; strictly above ``min_m`` on every axis.

    Raises:
        ValueError: a corner is not 3 finite numbers, or ``min_m`` is not below ``max_m``.
    """

    min_m: Vec3
    max_m: Vec3
    name: str | None = None
    kind = "box"

    def __post_init__(self) -> None:
        lo = _vector("min_m", self.min_m, 3)
        hi = _vector("max_m", self.max_m, 3)
        _ordered_vectors("min_m", lo, "max_m", hi)
        object.__setattr__(self, "min_m", lo)
        object.__setattr__(self, "max_m", hi)

    @property
    def aabb_min_m(self) -> Vec3:
        return self.min_m

    @property
    def aabb_max_m(self) -> Vec3:
        return self.max_m

    def convex_piece_args(self) -> tuple[tuple[type[ConvexPiece], tuple], ...]:
        return ((BoxPiece, (self.min_m, self.max_m)),)


@dataclass(frozen=True)
class Cylinder(Obstacle):
    """A solid cylinder with a vertical axis.

    Args:
        center_xy_m: axis position (x, y), metres.
        radius_m: radius, metres, > 0.
        z_min_m: bottom height, metres.
        z_max_m: top height, metres, above ``z_min_m``.

    Raises:
        ValueError: a value is not finite, the radius is not positive, or bottom >= top.
    """

    center_xy_m: tuple[float, float]
    radius_m: float
    z_min_m: float
    z_max_m: float
    name: str | None = None
    kind = "cylinder"

    def __post_init__(self) -> None:
        object.__setattr__(self, "center_xy_m", _vector("center_xy_m", self.center_xy_m, 2))
        object.__setattr__(self, "radius_m", _positive("radius_m", self.radius_m))
        object.__setattr__(self, "z_min_m", _finite("z_min_m", self.z_min_m))
        object.__setattr__(self, "z_max_m", _finite("z_max_m", self.z_max_m))
        _ordered_heights(self.z_min_m, self.z_max_m)

    @property
    def aabb_min_m(self) -> Vec3:
        x, y = self.center_xy_m
        return (x - self.radius_m, y - self.radius_m, self.z_min_m)

    @property
    def aabb_max_m(self) -> Vec3:
        x, y = self.center_xy_m
        return (x + self.radius_m, y + self.radius_m, self.z_max_m)

    def convex_piece_args(self) -> tuple[tuple[type[ConvexPiece], tuple], ...]:
        return ((CylinderPiece, (self.center_xy_m, self.radius_m, self.z_min_m, self.z_max_m)),)


@dataclass(frozen=True)
class Sphere(Obstacle):
    """A solid ball.

    Args:
        center_m: centre (x, y, z), metres.
        radius_m: radius, metres, > 0.

    Raises:
        ValueError: the centre is not 3 finite numbers or the radius is not positive.
    """

    center_m: Vec3
    radius_m: float
    name: str | None = None
    kind = "sphere"

    def __post_init__(self) -> None:
        object.__setattr__(self, "center_m", _vector("center_m", self.center_m, 3))
        object.__setattr__(self, "radius_m", _positive("radius_m", self.radius_m))

    @property
    def aabb_min_m(self) -> Vec3:
        return tuple(c - self.radius_m for c in self.center_m)  # type: ignore[return-value]

    @property
    def aabb_max_m(self) -> Vec3:
        return tuple(c + self.radius_m for c in self.center_m)  # type: ignore[return-value]

    def convex_piece_args(self) -> tuple[tuple[type[ConvexPiece], tuple], ...]:
        return ((SpherePiece, (self.center_m, self.radius_m)),)


@dataclass(frozen=True)
class Prism(Obstacle):
    """A vertical prism: a simple polygon footprint extruded from ``z_min_m`` to ``z_max_m``.

    The footprint may be non-convex and wound either way. An explicit closing vertex (last
    equal to first) and repeated consecutive vertices are dropped, so ``polygon_xy_m`` holds
    the distinct vertices in the order given.

    Args:
        polygon_xy_m: footprint vertices [(x, y), ...], metres; at least 3 distinct, no two
            edges crossing or touching except neighbours at their shared vertex.
        z_min_m: bottom height, metres.
        z_max_m: top height, metres, above ``z_min_m``.

    Raises:
        ValueError: a vertex is not 2 finite numbers, fewer than 3 distinct vertices, zero
            area, edges that cross or touch, or bottom >= top.
    """

    polygon_xy_m: tuple[tuple[float, float], ...]
    z_min_m: float
    z_max_m: float
    name: str | None = None
    kind = "prism"

    def __post_init__(self) -> None:
        raw = self.polygon_xy_m
        if isinstance(raw, str | bytes) or not hasattr(raw, "__len__"):
            raise ValueError(f"polygon_xy_m must be a list of [x, y] vertices, got {raw!r}")
        vertices: list[tuple[float, ...]] | None = _float_pairs(raw)  # type: ignore[assignment]
        if vertices is None:  # not plain number pairs: checked one by one, to name the culprit
            vertices = [_vector(f"polygon_xy_m[{i}]", v, 2) for i, v in enumerate(raw)]
        distinct: list[tuple[float, float]] = []
        for v in vertices:
            if not distinct or v != distinct[-1]:
                distinct.append(v)  # type: ignore[arg-type]
        while len(distinct) > 1 and distinct[-1] == distinct[0]:
            distinct.pop()
        if len(distinct) < 3:
            raise ValueError(
                f"polygon_xy_m needs at least 3 distinct vertices, got {len(distinct)}"
            )
        _check_simple_polygon(distinct)
        object.__setattr__(self, "polygon_xy_m", tuple(distinct))
        object.__setattr__(self, "z_min_m", _finite("z_min_m", self.z_min_m))
        object.__setattr__(self, "z_max_m", _finite("z_max_m", self.z_max_m))
        _ordered_heights(self.z_min_m, self.z_max_m)

    @property
    def aabb_min_m(self) -> Vec3:
        xs, ys = zip(*self.polygon_xy_m, strict=True)
        return (min(xs), min(ys), self.z_min_m)

    @property
    def aabb_max_m(self) -> Vec3:
        xs, ys = zip(*self.polygon_xy_m, strict=True)
        return (max(xs), max(ys), self.z_max_m)

    def convex_piece_args(self) -> tuple[tuple[type[ConvexPiece], tuple], ...]:
        z_min, z_max = self.z_min_m, self.z_max_m
        # The vertices are floats already (validated): skip convex_decomposition's copy.
        return tuple(
            (PrismPiece, (tuple(poly), z_min, z_max))
            for poly in _convex_parts(list(self.polygon_xy_m))
        )


@dataclass(frozen=True)
class Bounds:
    """The flight volume: an axis-aligned box nothing may leave.

    Args:
        min_m: lower corner (x, y, z), metres.
        max_m: upper corner, metres; strictly above ``min_m`` on every axis.

    Raises:
        ValueError: a corner is not 3 finite numbers, or ``min_m`` is not below ``max_m``.
    """

    min_m: Vec3
    max_m: Vec3

    def __post_init__(self) -> None:
        lo = _vector("min_m", self.min_m, 3)
        hi = _vector("max_m", self.max_m, 3)
        _ordered_vectors("min_m", lo, "max_m", hi)
        object.__setattr__(self, "min_m", lo)
        object.__setattr__(self, "max_m", hi)

    def contains(self, p: Any) -> bool:
        """Whether a point is inside the volume (the faces count as inside).

        Args:
            p: the point, 3 coordinates in metres.

        Returns:
            True when ``min_m <= p <= max_m`` on every axis.
        """
        x, y, z = (float(v) for v in p)
        lo, hi = self.min_m, self.max_m
        return lo[0] <= x <= hi[0] and lo[1] <= y <= hi[1] and lo[2] <= z <= hi[2]

    def contains_points(self, points: Any) -> np.ndarray:
        """Vectorised :meth:`contains` over an (n, 3) array of points, metres."""
        pts = np.asarray(points, dtype=float).reshape(-1, 3)
        return np.all((pts >= self.min_m) & (pts <= self.max_m), axis=1)


# --------------------------------------------------------------------------- polygons


def _cross(o: Sequence[float], a: Sequence[float], b: Sequence[float]) -> float:
    """z of (a - o) x (b - o): > 0 when o -> a -> b turns left."""
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def _on_segment(p, a, b) -> bool:
    """p (known collinear with a-b) lies within the segment's bounding box."""
    return min(a[0], b[0]) <= p[0] <= max(a[0], b[0]) and min(a[1], b[1]) <= p[1] <= max(a[1], b[1])


def _segments_touch(a, b, c, d) -> bool:
    """Closed segments a-b and c-d share at least one point."""
    d1, d2 = _cross(c, d, a), _cross(c, d, b)
    d3, d4 = _cross(a, b, c), _cross(a, b, d)
    if ((d1 > 0 > d2) or (d1 < 0 < d2)) and ((d3 > 0 > d4) or (d3 < 0 < d4)):
        return True
    return (
        (d1 == 0 and _on_segment(a, c, d))
        or (d2 == 0 and _on_segment(b, c, d))
        or (d3 == 0 and _on_segment(c, a, b))
        or (d4 == 0 and _on_segment(d, a, b))
    )


def signed_area(poly: Sequence[Sequence[float]]) -> float:
    """Shoelace area of a polygon, m^2: positive when counter-clockwise.

    >>> signed_area([(0, 0), (2, 0), (2, 1)])
    1.0
    """
    # The terms in vertex order (x_i y_(i+1) - x_(i+1) y_i), summed left to right.
    return 0.5 * sum(
        p[0] * q[1] - q[0] * p[1] for p, q in zip(poly, [*poly[1:], *poly[:1]], strict=True)
    )


def _turns(poly: Sequence[Sequence[float]]) -> list[float]:
    """``_cross(poly[i - 1], poly[i], poly[i + 1])`` at every vertex i, inlined.

    The same arithmetic as :func:`_cross`, so the same values; a call per vertex cost as
    much as the rest of a decomposition.
    """
    return [
        (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
        for o, a, b in zip([poly[-1], *poly[:-1]], poly, [*poly[1:], poly[0]], strict=True)
    ]


def _check_simple_polygon(poly: list[tuple[float, float]]) -> None:
    n = len(poly)
    if n > LARGE_FOOTPRINT_VERTICES:
        _check_simple_large(poly)
        return
    # GEOS refuses the same rings as the pair test below (crossing, touching or folding
    # edges) in O(n log n); the O(n^2) pairs then only run to name where a ring fails.
    pairs = n <= GEOS_CHECK_VERTICES or not _geos_simple(poly)
    scale = max(max(abs(c) for v in poly for c in v), 1.0)
    for i in range(n):
        a, b = poly[i], poly[(i + 1) % n]
        # Neighbouring edges share a vertex; they must not fold back over each other.
        c = poly[(i + 2) % n]
        if (
            _cross(a, b, c) == 0
            and (b[0] - a[0]) * (c[0] - b[0]) + (b[1] - a[1]) * (c[1] - b[1]) < 0
        ):
            raise ValueError(
                f"polygon_xy_m edges {i}-{(i + 1) % n} and {(i + 1) % n}-{(i + 2) % n} "
                "fold back over each other"
            )
        for j in range(i + 2, n if pairs else i + 2):
            if i == 0 and j == n - 1:
                continue  # neighbours through vertex 0
            c, d = poly[j], poly[(j + 1) % n]
            if _segments_touch(a, b, c, d):
                raise ValueError(
                    f"polygon_xy_m is not simple: edge {i}-{(i + 1) % n} "
                    f"({a} to {b}) meets edge {j}-{(j + 1) % n} ({c} to {d})"
                )
    if abs(signed_area(poly)) <= 1e-12 * scale * scale:
        raise ValueError("polygon_xy_m has zero area (its vertices are collinear)")


def _geos_simple(poly: list[tuple[float, float]]) -> bool:
    import shapely  # noqa: PLC0415 - a dependency, loaded when a footprint needs it

    return bool(shapely.LinearRing(poly).is_simple)


def _check_simple_large(poly: list[tuple[float, float]]) -> None:
    """:func:`_check_simple_polygon` for a large footprint: GEOS's ``is_simple`` of the ring
    (O(n log n): a sweep over the edges; it refuses the same rings: edges that cross, touch,
    or fold back over each other), with the first offending place named."""
    import shapely  # noqa: PLC0415 - a dependency; loaded only for large footprints
    from shapely.validation import explain_validity  # noqa: PLC0415

    xy = np.asarray(poly, dtype=float)
    ring = shapely.LinearRing(xy)
    if not ring.is_simple:
        reason = explain_validity(shapely.Polygon(xy))
        raise ValueError(f"polygon_xy_m is not simple: {reason}")
    x, y = xy[:, 0], xy[:, 1]
    area2 = float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))
    scale = max(float(np.abs(xy).max()), 1.0)
    if abs(area2) / 2 <= 1e-12 * scale * scale:
        raise ValueError("polygon_xy_m has zero area (its vertices are collinear)")


def _drop_collinear(poly: list) -> list:
    """Remove vertices lying on the straight line between their neighbours."""
    out = list(poly)
    if len(out) <= 3 or 0.0 not in _turns(out):
        return out  # the common case, decided in one pass
    changed = True
    while changed and len(out) > 3:
        changed = False
        for i in range(len(out)):
            if _cross(out[i - 1], out[i], out[(i + 1) % len(out)]) == 0:
                del out[i]
                changed = True
                break
    return out


def _in_triangle(p, a, b, c) -> bool:
    """p inside or on the counter-clockwise triangle a, b, c."""
    return _cross(a, b, p) >= 0 and _cross(b, c, p) >= 0 and _cross(c, a, p) >= 0


def ear_clip(poly: Sequence[Sequence[float]]) -> list[tuple]:
    """Triangulate a simple polygon by ear clipping.

    Args:
        poly: vertices (x, y), metres, either winding, no repeated vertices.

    Returns:
        Counter-clockwise triangles ``(a, b, c)`` whose union is the polygon.

    Raises:
        ValueError: no ear found (the polygon is not simple).

    >>> len(ear_clip([(0, 0), (4, 0), (4, 4), (2, 1), (0, 4)]))
    3
    """
    pts = [tuple(map(float, v)) for v in poly]
    if signed_area(pts) < 0:
        pts.reverse()
    return _clip_ears(_drop_collinear(pts))


def _clip_ears(pts: list) -> list[tuple]:
    """:func:`ear_clip` of counter-clockwise float vertices without straight ones (``pts``
    is consumed)."""
    triangles: list[tuple] = []
    while len(pts) > 3:
        n = len(pts)
        for i in range(n):
            a, b, c = pts[i - 1], pts[i], pts[(i + 1) % n]
            # _cross(a, b, c) and _in_triangle(p, a, b, c) inlined (the same arithmetic):
            # this loop is most of the cost of building a world of prisms.
            a0, a1, b0, b1, c0, c1 = a[0], a[1], b[0], b[1], c[0], c[1]
            abx, aby = b0 - a0, b1 - a1
            turn = abx * (c1 - a1) - aby * (c0 - a0)
            if turn == 0:  # a straight vertex left over by an earlier clip: drop it
                del pts[i]
                break
            if turn < 0:
                continue
            bcx, bcy, cax, cay = c0 - b0, c1 - b1, a0 - c0, a1 - c1
            for p in pts:
                if p in (a, b, c):
                    continue
                p0, p1 = p[0], p[1]
                if (
                    abx * (p1 - a1) - aby * (p0 - a0) >= 0
                    and bcx * (p1 - b1) - bcy * (p0 - b0) >= 0
                    and cax * (p1 - c1) - cay * (p0 - c0) >= 0
                ):
                    break  # a vertex inside: not an ear
            else:
                triangles.append((a, b, c))
                del pts[i]
                break
        else:
            raise ValueError("polygon_xy_m could not be triangulated; it is not simple")
    if len(pts) == 3 and _cross(*pts) > 0:
        triangles.append(tuple(pts))
    return triangles


def convex_decomposition(poly: Sequence[Sequence[float]]) -> list[list[tuple]]:
    """Split a simple polygon into counter-clockwise convex polygons of <= 8 vertices.

    A convex footprint is cut into a fan of convex chunks sharing vertex 0; a non-convex one
    is triangulated by :func:`ear_clip`.

    Args:
        poly: vertices (x, y), metres, either winding.

    Returns:
        Convex polygons (lists of (x, y)) whose union is the footprint.
    """
    return _convex_parts([tuple(map(float, v)) for v in poly])


def _convex_parts(pts: list[tuple[float, ...]]) -> list[list[tuple]]:
    """:func:`convex_decomposition` of vertices that are already float pairs (``pts`` is
    consumed)."""
    if len(pts) > LARGE_FOOTPRINT_VERTICES:
        return _large_convex_parts(pts)
    if signed_area(pts) < 0:
        pts.reverse()
    turns = _turns(pts)
    if len(pts) > 3 and 0.0 in turns:
        pts = _drop_collinear(pts)
        turns = _turns(pts)
    if not all(turn > 0 for turn in turns):
        # ear_clip(pts), without converting the floats again; its _drop_collinear is a
        # no-op here unless the winding flips (it leaves no straight vertex behind).
        if signed_area(pts) < 0:
            pts.reverse()
            pts = _drop_collinear(pts)
        return [list(t) for t in _clip_ears(pts)]
    if len(pts) <= MAX_PIECE_VERTICES:
        return [pts]
    chunks = []
    step = MAX_PIECE_VERTICES - 2
    for k in range(1, len(pts) - 1, step):
        chunks.append([pts[0], *pts[k : min(k + step + 1, len(pts))]])
    return chunks


def _large_convex_parts(pts: list[tuple[float, ...]]) -> list[list[tuple]]:
    """The convex pieces of a large simple footprint: GEOS's constrained Delaunay
    triangulation (its triangles' corners are the footprint's own vertices, their union the
    footprint), then neighbouring pieces merged while the union stays convex and within
    :data:`MAX_PIECE_VERTICES` (Hertel and Mehlhorn's greedy merge: at most 4x the fewest
    convex pieces). Fewer pieces make every distance query cheaper."""
    import shapely  # noqa: PLC0415 - a dependency; loaded only for large footprints

    turns = _turns(pts)
    if all(t > 0 for t in turns) or all(t < 0 for t in turns):  # convex: a fan of chunks
        return _fan(pts if signed_area(pts) > 0 else pts[::-1])
    xy = np.asarray(pts, dtype=float)
    triangles = shapely.constrained_delaunay_triangles(shapely.Polygon(xy))
    corners = shapely.get_coordinates(shapely.get_parts(triangles)).reshape(-1, 4, 2)[:, :3]
    a, b, c = corners[:, 0], corners[:, 1], corners[:, 2]
    turn = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
    corners = corners[turn != 0]  # a flat triangle (collinear vertices) covers nothing
    clockwise = turn[turn != 0] < 0
    corners[clockwise] = corners[clockwise][:, ::-1]
    # Back to the footprint's own floats, by vertex number.
    number = {v: k for k, v in enumerate(pts)}
    vertices = list(pts)
    pieces = [
        [number[(float(p[0]), float(p[1]))] for p in tri] for tri in corners.tolist()
    ]
    return [[vertices[k] for k in piece] for piece in _merge_convex(pieces, vertices)]


def _fan(pts: list) -> list[list[tuple]]:
    """A convex counter-clockwise footprint in chunks of <= MAX_PIECE_VERTICES around
    vertex 0."""
    if len(pts) <= MAX_PIECE_VERTICES:
        return [list(pts)]
    step = MAX_PIECE_VERTICES - 2
    return [[pts[0], *pts[k : min(k + step + 1, len(pts))]] for k in range(1, len(pts) - 1, step)]


def _merge_convex(pieces: list[list[int]], xy: list) -> list[list[int]]:
    """Merge counter-clockwise convex pieces (vertex numbers into ``xy``) across their shared
    edges while each union stays convex with at most :data:`MAX_PIECE_VERTICES` vertices.

    Each shared edge (a diagonal of the triangulation) is tried once, in the triangles'
    order: Hertel and Mehlhorn's pass, O(n)."""
    alive = [True] * len(pieces)
    owner: dict[tuple[int, int], int] = {}  # directed edge -> the piece that holds it
    diagonals = []
    for p, piece in enumerate(pieces):
        for i, u in enumerate(piece):
            v = piece[i + 1] if i + 1 < len(piece) else piece[0]
            owner[(u, v)] = p
            if (v, u) in owner:
                diagonals.append((u, v))
    xs = [v[0] for v in xy]
    ys = [v[1] for v in xy]
    most = MAX_PIECE_VERTICES
    for u, v in diagonals:
        p, q = owner[(u, v)], owner[(v, u)]
        if p == q or not (alive[p] and alive[q]):
            continue
        piece, other = pieces[p], pieces[q]
        n, m = len(piece), len(other)
        if n + m - 2 > most:
            continue
        i, j = piece.index(u), other.index(v)  # piece runs u -> v, other v -> u
        # The union turns left at u (piece's vertex before u, u, other's vertex after u) and
        # at v (other's vertex before v, v, piece's vertex after v); every other corner is a
        # corner of one convex piece.
        a, c = piece[i - 1], other[(j + 2) % m]
        if (xs[u] - xs[a]) * (ys[c] - ys[a]) - (ys[u] - ys[a]) * (xs[c] - xs[a]) <= 0:
            continue
        a, c = other[j - 1], piece[(i + 2) % n]
        if (xs[v] - xs[a]) * (ys[c] - ys[a]) - (ys[v] - ys[a]) * (xs[c] - xs[a]) <= 0:
            continue
        between = [other[(j + 2 + k) % m] for k in range(m - 2)]
        union = [*piece[: i + 1], *between, *piece[i + 1 :]]
        pieces[p] = union
        alive[q] = False
        for k in range(len(union)):
            owner[(union[k], union[(k + 1) % len(union)])] = p
    return [piece for p, piece in enumerate(pieces) if alive[p]]
