"""The layers every view draws, and the shape geometry the renderers share (numpy only).

A :class:`View` holds what one mission looks like in local ENU metres (x east, y north, z up
from home, as in ``docs/scenario-format.md``), together with its :class:`LocalFrame` so the
map exports can give latitude, longitude and altitude AMSL. The layers are generic:

- ``solids``: keep-out volumes (the scenario's obstacles), each a :mod:`mavplan.geometry`
  shape, with a ``group`` naming the kind;
- ``boundaries``: vertical walls around a polygon (the flight volume's bounds);
- ``trees``: segment sets (the RRT trees), ``paths``: polylines of the planning stages;
- ``flown``: the track the autopilot flies; ``waypoints``: the mission's positioned items
  with their sequence numbers; ``markers``: start, goal, home, stops;
- ``fences``: the mission's geofence zones (:class:`FenceZone`: inclusion outlines, exclusion
  zones of unlimited height) and ``airspace_points``: its rally points and fence return point
  (:class:`AirspacePoint`), both taken from ``Mission.airspace`` (``docs/airspace.md``), so a
  .plan from any ground station shows them.

The renderers (``figure``, ``html``, ``geojson``, ``kml``) loop over these tuples, so a new
layer of an existing kind appears everywhere without touching them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from mavplan.geodesy import LocalFrame
from mavplan.geometry import Box, Cylinder, Obstacle, Prism, Sphere
from mavplan.geometry.pieces import PrismPiece

#: The altitude profile shows the solids within this many clearances beside the track: a
#: valid mission keeps one clearance from all of them, so one would show none.
CORRIDOR_CLEARANCES = 3.0
#: Vertices of a circle's footprint polygon and of the cylinder and sphere meshes.
CIRCLE_SEGMENTS = 72


@dataclass(frozen=True)
class LayerStyle:
    """How a layer is drawn, shared by the PNG and the HTML page so their legends agree."""

    color: str
    width: float
    dash: str = "solid"  # "solid", "dash" or "dot"


#: Colours follow the paper's figures: multi-RRT red, improved A* blue, Bezier curve green.
STYLES: dict[str, LayerStyle] = {
    "tree_start": LayerStyle("#f08080", 0.6),
    "tree_goal": LayerStyle("#9b7fd4", 0.6),
    "tree": LayerStyle("#f08080", 0.6),
    "rrt": LayerStyle("#d62728", 1.4, "dash"),
    "astar": LayerStyle("#1f5bd6", 1.6),
    "bezier": LayerStyle("#2ca02c", 2.4),
    "flown": LayerStyle("#111111", 1.0),
    "bounds": LayerStyle("#777777", 0.8, "dash"),
    "fence": LayerStyle("#ff7f0e", 1.2, "dash"),
    "obstacle": LayerStyle("#8c8c8c", 0.6),
    "no-fly zone": LayerStyle("#c0392b", 0.6),
    "start": LayerStyle("#2ca02c", 1.0),
    "goal": LayerStyle("#d62728", 1.0),
    "home": LayerStyle("#2ca02c", 1.0),
    "end": LayerStyle("#d62728", 1.0),
    "stop": LayerStyle("#ff7f0e", 1.0),
    # Airspace: the vehicle's own fence, drawn over everything the planner knew. Exclusion
    # zones get a warning magenta no other layer uses, hatched, so they read as "never".
    "fence_inclusion": LayerStyle("#ff7f0e", 1.8, "dash"),
    "fence_exclusion": LayerStyle("#cc0088", 1.4),
    "rally": LayerStyle("#6a1b9a", 1.0),
    "fence_return": LayerStyle("#ff7f0e", 1.0),
    # Where a failsafe return (the autopilot's own, contract section 11) would not be clear.
    "failsafe_unsafe": LayerStyle("#e00000", 4.0),
}

#: A fence circle is drawn as a regular polygon with at least this many vertices, more for a
#: large radius, so that the polygon is within :data:`FENCE_CIRCLE_MAX_ERROR_M` of the circle.
FENCE_CIRCLE_MIN_VERTICES = 64
FENCE_CIRCLE_MAX_VERTICES = 1024
FENCE_CIRCLE_MAX_ERROR_M = 0.25


@dataclass(frozen=True)
class Solid:
    """A keep-out volume: ``shape`` is a :mod:`mavplan.geometry` Box, Cylinder, Sphere or Prism."""

    label: str
    group: str
    shape: Obstacle
    index: int


@dataclass(frozen=True)
class Boundary:
    """Vertical walls around ``polygon_xy_m`` from ``z_min_m`` to ``z_max_m`` (bounds, fences)."""

    key: str
    label: str
    polygon_xy_m: np.ndarray
    z_min_m: float
    z_max_m: float


@dataclass(frozen=True)
class Polyline:
    """A path: (n, 3) ENU metres."""

    key: str
    label: str
    points_m: np.ndarray


@dataclass(frozen=True)
class SegmentSet:
    """Unconnected segments, (m, 2, 3) ENU metres (an RRT tree's edges)."""

    key: str
    label: str
    segments_m: np.ndarray


@dataclass(frozen=True)
class Marker:
    """A labelled point (start, goal, home), with the heading to show, if any."""

    key: str
    label: str
    position_m: np.ndarray
    heading_deg: float | None = None


@dataclass(frozen=True)
class Waypoint:
    """A positioned mission item: its sequence number as the vehicle numbers it (ArduPilot's
    home is seq 0), its command, and where it is."""

    seq: int
    command: str
    lat_deg: float
    lon_deg: float
    alt_amsl_m: float
    alt_rel_m: float
    position_m: np.ndarray


@dataclass(frozen=True)
class FenceZone:
    """One geofence zone of the mission's airspace (``geoFence`` of a .plan).

    Attributes:
        key: ``fence_inclusion`` (the vehicle stays inside) or ``fence_exclusion`` (it stays
            out; unlimited height).
        shape: ``polygon`` or ``circle``.
        index: its place in the file's ``geoFence.polygons`` or ``geoFence.circles`` (and in
            ``Airspace.polygons`` / ``.circles``).
        label: what the figures print, e.g. ``exclusion circle [0] helipad, r 150 m``.
        ring_lat_lon_deg: (k, 2) latitude, longitude, not closed: a polygon's vertices as the
            vehicle holds them; a circle's polygon (:func:`fence_circle_ring_lat_lon`).
        outline_xy_m: the same ring in the view's local frame, (k, 2), counter-clockwise.
        center_lat_lon_deg, radius_m: a circle's centre and radius (None for a polygon).
        name: the scene's name of the zone, when it is known.
    """

    key: str
    shape: str
    index: int
    label: str
    ring_lat_lon_deg: np.ndarray
    outline_xy_m: np.ndarray
    center_lat_lon_deg: tuple[float, float] | None = None
    radius_m: float | None = None
    name: str | None = None

    @property
    def inclusion(self) -> bool:
        return self.key == "fence_inclusion"


@dataclass(frozen=True)
class AirspacePoint:
    """A rally point (``kind="rally"``) or the fence return point (``kind="fence_return"``).

    Attributes:
        index: its place in ``rallyPoints.points`` (0 for the return point).
        label: ``rally [1] 50 m above home``.
        alt_amsl_m, alt_rel_m: its altitude above mean sea level and above home, metres.
        position_m: ENU metres in the view's frame.
        alt_note: how the file gives the altitude (``above home``, ``AMSL``, ``above terrain``).
    """

    kind: str
    index: int
    label: str
    lat_deg: float
    lon_deg: float
    alt_amsl_m: float
    alt_rel_m: float
    position_m: np.ndarray
    alt_note: str


@dataclass(frozen=True)
class View:
    """Everything one figure, page or map export shows.

    Attributes:
        title: the mission's name; ``subtitle``: one line of figures under it.
        frame: ENU <-> WGS84 at home (heights AMSL).
        flown: the flown track; ``waypoints``: its positioned items.
        ceiling_m: the highest allowed z (bounds max z), or None when unknown.
        home_z_m: z of the home (the start), which relative altitudes and the profile count
            from.
        corridor_m: the altitude profile also shows solids within this horizontal distance
            of the track (:data:`CORRIDOR_CLEARANCES` times the scenario's clearance).
        fences: the mission's geofence zones; ``airspace_points``: its rally points and
            fence return point.
        notes: sentences printed under the figure (what is not shown, and why).
        failsafe_unsafe_m: the stretches of the flown track (from, to: metres along it from
            the start on the ground) from which a failsafe return is not clear; they are
            also in ``paths`` (key ``failsafe_unsafe``, drawn red).
        failsafe_line: the failsafe check's summary line, or None when it is off.
    """

    title: str
    frame: LocalFrame
    flown: Polyline
    waypoints: tuple[Waypoint, ...]
    markers: tuple[Marker, ...] = ()
    subtitle: str = ""
    solids: tuple[Solid, ...] = ()
    boundaries: tuple[Boundary, ...] = ()
    trees: tuple[SegmentSet, ...] = ()
    paths: tuple[Polyline, ...] = ()
    ceiling_m: float | None = None
    home_z_m: float = 0.0
    corridor_m: float = 0.0
    fences: tuple[FenceZone, ...] = ()
    airspace_points: tuple[AirspacePoint, ...] = ()
    notes: tuple[str, ...] = field(default_factory=tuple)
    failsafe_unsafe_m: tuple[tuple[float, float], ...] = ()
    failsafe_line: str | None = None

    @property
    def exclusion_zones(self) -> tuple[FenceZone, ...]:
        return tuple(f for f in self.fences if not f.inclusion)

    def airspace_top_m(self) -> float:
        """How high the views draw fences (which have no top): the ceiling, the highest point
        flown or the highest rally point, whichever is highest."""
        tops = [float(self.flown.points_m[:, 2].max())]
        if self.ceiling_m is not None:
            tops.append(self.ceiling_m)
        tops += [float(p.position_m[2]) for p in self.airspace_points]
        return max(max(tops), 1.0)


# --------------------------------------------------------------------------- shape geometry


def route_piece_m(route_m: np.ndarray, from_m: float, to_m: float) -> np.ndarray:
    """The part of the polyline ``route_m`` from ``from_m`` to ``to_m`` metres along it (a
    single point is made a short piece, so it still shows)."""
    route = np.asarray(route_m, dtype=float)
    along = np.concatenate(([0.0], np.cumsum(np.linalg.norm(np.diff(route, axis=0), axis=1))))
    to_m = max(to_m, from_m + 0.5)

    def at(s: float) -> np.ndarray:
        return np.array([np.interp(s, along, route[:, k]) for k in range(3)])

    inner = route[(along > from_m) & (along < to_m)]
    return np.vstack([at(from_m), *inner, at(min(to_m, float(along[-1])))])



def ccw(polygon_xy: np.ndarray) -> np.ndarray:
    """The polygon wound counter-clockwise (positive shoelace area), as RFC 7946 asks.

    >>> ccw(np.array([[0, 0], [0, 1], [1, 1], [1, 0]])).tolist()
    [[1, 0], [1, 1], [0, 1], [0, 0]]
    """
    p = np.asarray(polygon_xy)
    area2 = float(np.sum(p[:, 0] * np.roll(p[:, 1], -1) - np.roll(p[:, 0], -1) * p[:, 1]))
    return p if area2 > 0 else p[::-1]


def _circle(center_xy, radius_m: float, segments: int = CIRCLE_SEGMENTS) -> np.ndarray:
    a = np.linspace(0.0, 2 * math.pi, segments, endpoint=False)
    return np.column_stack(
        [center_xy[0] + radius_m * np.cos(a), center_xy[1] + radius_m * np.sin(a)]
    )


def fence_circle_vertex_count(radius_m: float) -> int:
    """Vertices of the regular polygon that stands for a fence circle of ``radius_m``.

    The fewest, at least :data:`FENCE_CIRCLE_MIN_VERTICES`, for which the polygon is within
    :data:`FENCE_CIRCLE_MAX_ERROR_M` of the circle everywhere (a circumscribed n-gon's corners
    lie ``r (1 / cos(pi / n) - 1)`` outside it), at most :data:`FENCE_CIRCLE_MAX_VERTICES`.

    >>> fence_circle_vertex_count(150.0), fence_circle_vertex_count(2000.0)
    (64, 199)
    """
    r = float(radius_m)
    n = FENCE_CIRCLE_MIN_VERTICES
    while n < FENCE_CIRCLE_MAX_VERTICES and r * (1 / math.cos(math.pi / n) - 1) > (
        FENCE_CIRCLE_MAX_ERROR_M
    ):
        n += 1
    return n


def fence_circle_ring_lat_lon(
    center_lat_lon_deg: tuple[float, float], radius_m: float, *, inclusion: bool
) -> np.ndarray:
    """A fence circle as a ring of (latitude, longitude) degrees, (n, 2), counter-clockwise.

    The vertices are geodesics of the right length from the centre on the WGS84 ellipsoid
    (an azimuthal equidistant frame centred on the circle), n of them
    (:func:`fence_circle_vertex_count`). The polygon errs on the safe side: for an exclusion
    circle it circumscribes the circle (every point outside the drawn zone is outside the
    circle), for an inclusion circle it is inscribed (every point inside the drawn fence is
    inside the circle).
    """
    from mavplan.geodesy import LocalFrame

    n = fence_circle_vertex_count(radius_m)
    r = float(radius_m) if inclusion else float(radius_m) / math.cos(math.pi / n)
    xy = _circle((0.0, 0.0), r, n)
    lat, lon, _ = LocalFrame(*center_lat_lon_deg, 0.0).to_geodetic(
        np.column_stack([xy, np.zeros(n)])
    )
    return np.column_stack([lat, lon])


def polygon_distance_m(xy_m: np.ndarray, polygon_xy_m: np.ndarray) -> np.ndarray:
    """Horizontal distance of each point, (n, 2), to a polygon's area: 0 inside, shape (n,).

    >>> polygon_distance_m(np.array([[5, 5], [13, 5]]), np.array([[0, 0], [10, 0], [10, 10], [0, 10]])).tolist()
    [0.0, 3.0]
    """
    return _polygon_distance(np.asarray(xy_m, dtype=float).reshape(-1, 2), polygon_xy_m)


def footprint_xy_m(shape) -> np.ndarray:
    """The shape's outline seen from above, (k, 2) counter-clockwise, not closed.

    Circles (cylinders, spheres) become :data:`CIRCLE_SEGMENTS`-gons through the circle.
    """
    if isinstance(shape, Box):
        (x0, y0, _), (x1, y1, _) = shape.min_m, shape.max_m
        return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=float)
    if isinstance(shape, Cylinder):
        return _circle(shape.center_xy_m, shape.radius_m)
    if isinstance(shape, Sphere):
        return _circle(shape.center_m[:2], shape.radius_m)
    if isinstance(shape, Prism):
        return ccw(np.asarray(shape.polygon_xy_m, dtype=float))
    raise TypeError(f"no footprint for {type(shape).__name__}")


def z_range_m(shape) -> tuple[float, float]:
    """(bottom, top) of the shape, metres."""
    return float(shape.aabb_min_m[2]), float(shape.aabb_max_m[2])


def _polygon_distance(xy: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    """Horizontal distance of each point to a simple polygon's area (0 inside), shape (n,)."""
    a = polygon
    b = np.roll(polygon, -1, axis=0)
    ab = b - a
    ap = xy[:, None, :] - a[None]
    t = np.clip((ap * ab[None]).sum(axis=2) / np.maximum((ab * ab).sum(axis=1), 1e-12), 0, 1)
    edge_distance = np.linalg.norm(ap - t[..., None] * ab[None], axis=2).min(axis=1)
    # Even-odd rule: a ray towards +x crosses the edges whose y-span holds the point's y.
    y = xy[:, 1][:, None]
    spans = (a[None, :, 1] > y) != (b[None, :, 1] > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        x_cross = a[None, :, 0] + (y - a[None, :, 1]) * ab[None, :, 0] / ab[None, :, 1]
    inside = (spans & (xy[:, 0][:, None] < x_cross)).sum(axis=1) % 2 == 1
    return np.where(inside, 0.0, edge_distance)


def vertical_extent_m(shape, xy_m: np.ndarray, within_m: float = 0.0):
    """How high the shape reaches near each horizontal position.

    Args:
        shape: a Box, Cylinder, Sphere or Prism.
        xy_m: (n, 2) horizontal positions, metres.
        within_m: horizontal distance counted as "near" (0: directly under or over).

    Returns:
        ``(bottom_m, top_m)``, each (n,): the lowest and highest z the shape has within
        ``within_m`` of the position; NaN where it is farther than that.

    >>> lo, hi = vertical_extent_m(Sphere((0, 0, 100), 50), np.array([[0, 0], [40, 0], [90, 0]]))
    >>> np.round(lo, 1).tolist(), np.round(hi, 1).tolist()
    ([50.0, 70.0, nan], [150.0, 130.0, nan])
    """
    xy = np.asarray(xy_m, dtype=float).reshape(-1, 2)
    if isinstance(shape, Sphere):
        cx, cy, cz = shape.center_m
        nearest = np.maximum(np.hypot(xy[:, 0] - cx, xy[:, 1] - cy) - within_m, 0.0)
        with np.errstate(invalid="ignore"):
            half = np.sqrt(shape.radius_m**2 - nearest**2)
        return cz - half, cz + half
    if isinstance(shape, Cylinder):
        cx, cy = shape.center_xy_m
        distance = np.maximum(np.hypot(xy[:, 0] - cx, xy[:, 1] - cy) - shape.radius_m, 0.0)
    else:
        distance = _polygon_distance(xy, footprint_xy_m(shape))
    z0, z1 = z_range_m(shape)
    near = distance <= within_m + 1e-9  # touching counts
    return np.where(near, z0, np.nan), np.where(near, z1, np.nan)


def solid_mesh(shape) -> tuple[np.ndarray, np.ndarray]:
    """A closed triangle mesh of the shape: (vertices (n, 3), triangles (t, 3) indices)."""
    if isinstance(shape, Sphere):
        rings, segments = CIRCLE_SEGMENTS // 4, CIRCLE_SEGMENTS // 2
        polar = np.linspace(0.0, math.pi, rings + 1)
        azimuth = np.linspace(0.0, 2 * math.pi, segments, endpoint=False)
        p, a = np.meshgrid(polar, azimuth, indexing="ij")
        r = shape.radius_m
        c = np.asarray(shape.center_m)
        vertices = np.column_stack(
            [
                c[0] + r * (np.sin(p) * np.cos(a)).ravel(),
                c[1] + r * (np.sin(p) * np.sin(a)).ravel(),
                c[2] + r * np.cos(p).ravel(),
            ]
        )
        triangles = []
        for i in range(rings):
            for j in range(segments):
                k0, k1 = i * segments + j, i * segments + (j + 1) % segments
                k2, k3 = k0 + segments, k1 + segments
                triangles += [(k0, k2, k1), (k1, k2, k3)]
        return vertices, np.asarray(triangles, dtype=np.int64)
    z0, z1 = z_range_m(shape)
    outline = footprint_xy_m(shape)
    k = len(outline)
    bottom = np.column_stack([outline, np.full(k, z0)])
    top = np.column_stack([outline, np.full(k, z1)])
    parts = [bottom, top]
    triangles = []
    for i in range(k):
        j = (i + 1) % k
        triangles += [(i, j, k + j), (i, k + j, k + i)]
    # Caps: a fan over each convex piece of the footprint (prisms may be non-convex).
    pieces = (
        [
            np.asarray(piece.vertices_xy_m, dtype=np.float64)
            for piece in shape.convex_pieces()
            if isinstance(piece, PrismPiece)
        ]
        if isinstance(shape, Prism)
        else [outline]
    )
    offset = 2 * k
    for piece in pieces:
        m = len(piece)
        for z in (z0, z1):
            parts.append(np.column_stack([piece, np.full(m, z)]))
            triangles += [(offset, offset + i, offset + i + 1) for i in range(1, m - 1)]
            offset += m
    return np.concatenate(parts), np.asarray(triangles, dtype=np.int64)


def along_track_m(points_m: np.ndarray) -> np.ndarray:
    """Horizontal distance flown to each vertex, metres (the profile's x axis).

    >>> along_track_m(np.array([[0, 0, 0], [3, 4, 50], [3, 4, 0]])).tolist()
    [0.0, 5.0, 5.0]
    """
    steps = np.linalg.norm(np.diff(np.asarray(points_m)[:, :2], axis=0), axis=1)
    return np.concatenate([[0.0], np.cumsum(steps)])


def resample_track(points_m: np.ndarray, samples: int = 1500) -> tuple[np.ndarray, np.ndarray]:
    """Points along a track, about ``samples`` of them evenly by horizontal distance, every
    vertex kept (so vertical legs stay vertical): ``(s (n,), xyz (n, 3))``."""
    points = np.asarray(points_m, dtype=float)
    s = along_track_m(points)
    step_m = max(s[-1] / samples, 1e-9)
    out_s, out_xyz = [], []
    for i in range(len(points) - 1):
        n = max(1, math.ceil((s[i + 1] - s[i]) / step_m))
        t = np.linspace(0.0, 1.0, n, endpoint=False)
        out_s.append(s[i] + t * (s[i + 1] - s[i]))
        out_xyz.append(points[i] + t[:, None] * (points[i + 1] - points[i]))
    out_s.append(s[-1:])
    out_xyz.append(points[-1:])
    return np.concatenate(out_s), np.concatenate(out_xyz)


def solid_label(index: int, shape) -> str:
    """How a figure names ``obstacles[index]``: its name (``Kunsthaus``), else ``[2] sphere``."""
    name = getattr(shape, "name", None)
    return name if name else f"[{index}] {shape.kind}"
