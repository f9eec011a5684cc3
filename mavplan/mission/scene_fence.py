"""The fence of a scene: zones in local metres (pure: :func:`inclusion_polygon_for_bounds`,
:func:`exclusion_zone_polygon`, :func:`exclusion_zone_circle`) and, through a
:class:`~mavplan.geodesy.LocalFrame`, on the 1e-7 degree grid (:func:`fence_polygon_from_local`,
:func:`fence_circle_from_local`, :func:`rally_point_from_local`).

Local coordinates are the scenario's: metres, x east, y north, z up."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

from mavplan.mission.fence import (
    FRAME_RELATIVE,
    FenceCircle,
    FencePolygon,
    RallyPoint,
    _finite_number,
    clockwise,
    polygon_problem,
)

if TYPE_CHECKING:  # only for annotations: this module imports neither pyproj nor geodesy
    from mavplan.geodesy import LocalFrame


def _xy(value: Any, what: str) -> tuple[float, float]:
    try:
        x, y = value
    except (TypeError, ValueError):
        raise ValueError(f"{what} must be (x, y) metres, not {value!r}") from None
    return _finite_number(x, f"{what} x"), _finite_number(y, f"{what} y")


def inclusion_polygon_for_bounds(
    bounds_min_xy: Sequence[float], bounds_max_xy: Sequence[float], margin_m: float = 0.0
) -> list[tuple[float, float]]:
    """The inclusion rectangle round the flight volume's footprint, ``margin_m`` outside it.

    Clockwise from the north-west corner (QGC's ``addInclusionPolygon`` order: top left,
    top right, bottom right, bottom left), local metres.

    >>> inclusion_polygon_for_bounds((0, 0), (100, 50), 10)
    [(-10.0, 60.0), (110.0, 60.0), (110.0, -10.0), (-10.0, -10.0)]

    Raises:
        ValueError: non-finite bounds, min not below max, or a negative margin.
    """
    x0, y0 = _xy(bounds_min_xy, "bounds min")
    x1, y1 = _xy(bounds_max_xy, "bounds max")
    margin = _finite_number(margin_m, "margin")
    if margin < 0:
        raise ValueError(f"margin must be >= 0 m, not {margin}")
    if not (x0 < x1 and y0 < y1):
        raise ValueError(
            f"bounds min ({x0}, {y0}) must be below bounds max ({x1}, {y1}) in x and y"
        )
    x0, y0, x1, y1 = x0 - margin, y0 - margin, x1 + margin, y1 + margin
    return [(x0, y1), (x1, y1), (x1, y0), (x0, y0)]


def exclusion_zone_polygon(vertices_xy: Sequence[Sequence[float]]) -> list[tuple[float, float]]:
    """A ``no_fly`` polygon as a fence ring: checked simple, clockwise, local metres.

    The zone is used as given (not inflated: the planner keeps its clearance from it).

    >>> exclusion_zone_polygon([(0, 0), (10, 0), (0, 10)])
    [(0.0, 0.0), (0.0, 10.0), (10.0, 0.0)]

    Raises:
        ValueError: a non-finite vertex, or a ring that is not a simple polygon.
    """
    ring = [_xy(v, f"vertex {i}") for i, v in enumerate(vertices_xy)]
    problem = polygon_problem(ring)
    if problem is not None:
        raise ValueError(f"no-fly polygon {problem}")
    return list(clockwise(ring))


def exclusion_zone_circle(
    center_xy: Sequence[float], radius_m: float
) -> tuple[tuple[float, float], float]:
    """A ``no_fly`` circle as a fence circle: (centre, radius) checked, local metres.

    Raises:
        ValueError: a non-finite centre or a radius not > 0.
    """
    center = _xy(center_xy, "circle centre")
    radius = _finite_number(radius_m, "circle radius")
    if not radius > 0:
        raise ValueError(f"circle radius must be > 0 m, not {radius}")
    return center, radius


def _to_lat_lon(frame: LocalFrame, xy: Sequence[tuple[float, float]]) -> list[tuple[float, float]]:
    import numpy as np

    points = np.array([[x, y, 0.0] for x, y in xy], dtype=float).reshape(-1, 3)
    lat, lon, _ = frame.to_geodetic(points)
    return [(float(a), float(b)) for a, b in zip(lat, lon, strict=True)]


def edge_error_m(frame: LocalFrame, a_xy: Sequence[float], b_xy: Sequence[float]) -> float:
    """How far a fence edge drawn straight in latitude/longitude strays from the local edge.

    Both autopilots test fences with edges straight between the vertices' latitudes and
    longitudes; the planner's edges are straight in the local frame. The two differ most at
    the middle, by about ``L**2 * tan(lat) / (8 R)`` for an east-west edge of length ``L``
    (0.5 m for 5 km at 47 degrees, 3.4 m for 10 km at 60 degrees).

    Returns:
        The horizontal distance, metres, between the local midpoint of a-b and the midpoint
        of the latitude/longitude chord.
    """
    ga, gb = _to_lat_lon(frame, [(a_xy[0], a_xy[1]), (b_xy[0], b_xy[1])])
    return _chord_error_m(frame, ga, gb, _mid(a_xy, b_xy))


def _mid(a: Sequence[float], b: Sequence[float]) -> tuple[float, float]:
    return (0.5 * (float(a[0]) + float(b[0])), 0.5 * (float(a[1]) + float(b[1])))


def _chord_error_m(
    frame: LocalFrame,
    ga: tuple[float, float],
    gb: tuple[float, float],
    mid_xy: tuple[float, float],
) -> float:
    chord_mid = (0.5 * (ga[0] + gb[0]), 0.5 * (ga[1] + gb[1]))
    enu = frame.to_enu(chord_mid[0], chord_mid[1], frame.alt_amsl_m)
    return math.hypot(float(enu[0, 0]) - mid_xy[0], float(enu[0, 1]) - mid_xy[1])


def _densify(
    frame: LocalFrame,
    a: tuple[float, float],
    b: tuple[float, float],
    ga: tuple[float, float],
    gb: tuple[float, float],
    max_edge_error_m: float,
    depth: int,
) -> list[tuple[float, float]]:
    """Geodetic vertices to insert strictly between a and b (bisection, ``depth`` levels)."""
    mid = _mid(a, b)
    if depth == 0 or _chord_error_m(frame, ga, gb, mid) <= max_edge_error_m:
        return []
    (gm,) = _to_lat_lon(frame, [mid])
    return [
        *_densify(frame, a, mid, ga, gm, max_edge_error_m, depth - 1),
        gm,
        *_densify(frame, mid, b, gm, gb, max_edge_error_m, depth - 1),
    ]


def fence_polygon_from_local(
    vertices_xy: Sequence[Sequence[float]],
    frame: LocalFrame,
    *,
    inclusion: bool,
    max_edge_error_m: float = 0.25,
) -> FencePolygon:
    """A local ring (metres) as a geodetic :class:`FencePolygon`, clockwise.

    The autopilots draw a fence edge straight in latitude/longitude, not in the local frame
    (:func:`edge_error_m`); an edge that would stray more than ``max_edge_error_m`` from the
    local edge is split at its local midpoint (recursively, at most 6 levels: 64 pieces), so
    the written fence follows the local ring to within that distance plus the 1e-7 degree grid
    (about 1 cm). Small scenes get no extra vertices.

    Raises:
        ValueError: as :func:`exclusion_zone_polygon`, a tolerance not > 0, or a ring that is
            not simple once on the 1e-7 degree grid.
    """
    ring = exclusion_zone_polygon(vertices_xy)
    tolerance = _finite_number(max_edge_error_m, "max_edge_error_m")
    if not tolerance > 0:
        raise ValueError(f"max_edge_error_m must be > 0, not {tolerance}")
    corners = _to_lat_lon(frame, ring)
    vertices: list[tuple[float, float]] = []
    for i, (a, ga) in enumerate(zip(ring, corners, strict=True)):
        j = (i + 1) % len(ring)
        vertices.append(ga)
        vertices.extend(_densify(frame, a, ring[j], ga, corners[j], tolerance, 6))
    return FencePolygon(tuple(vertices), inclusion)


def fence_circle_from_local(
    center_xy: Sequence[float], radius_m: float, frame: LocalFrame, *, inclusion: bool
) -> FenceCircle:
    """A local circle (centre metres, radius metres) as a geodetic :class:`FenceCircle`."""
    center, radius = exclusion_zone_circle(center_xy, radius_m)
    (lat_lon,) = _to_lat_lon(frame, [center])
    return FenceCircle(lat_lon, radius, inclusion)


def rally_point_from_local(
    position_m: Sequence[float], frame: LocalFrame, *, home_z_m: float = 0.0
) -> RallyPoint:
    """A scenario rally point (x, y, z metres) as a :class:`RallyPoint` relative to home.

    The altitude is ``z - home_z_m`` (home is the start: relative altitudes are heights above
    it, ``docs/scenario-format.md``).

    >>> from mavplan.geodesy import LocalFrame
    >>> point = rally_point_from_local((0.0, 0.0, 30.0), LocalFrame(47.0, 8.0, 400.0), home_z_m=2.0)
    >>> (point.lat_deg, point.lon_deg, point.alt_m, point.frame)
    (47.0, 8.0, 28.0, 3)
    """
    try:
        x, y, z = position_m
    except (TypeError, ValueError):
        raise ValueError(f"rally position must be (x, y, z) metres, not {position_m!r}") from None
    x, y = _xy((x, y), "rally position")
    z = _finite_number(z, "rally position z")
    (lat_lon,) = _to_lat_lon(frame, [(x, y)])
    return RallyPoint(
        lat_lon[0], lat_lon[1], z - _finite_number(home_z_m, "home z"), FRAME_RELATIVE
    )
