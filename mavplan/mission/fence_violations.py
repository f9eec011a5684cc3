"""Legs against fences: which legs of a path an airspace's fence would stop, and how
(:func:`fence_violations`), on the numbers the vehicle gets."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

from mavplan.mission.fence import (
    Airspace,
    _check_lat_lon,
    _finite_number,
)

if TYPE_CHECKING:  # only for annotations: this module imports neither pyproj nor geodesy
    pass


#: ArduPilot's LOCATION_SCALING_FACTOR: metres per degree of latitude (WGS84 equatorial radius).
METRES_PER_DEGREE = 6378137.0 * math.pi / 180.0


@dataclass(frozen=True)
class FenceViolation:
    """A leg of a path that a fence would stop.

    Attributes:
        leg: index of the leg (from point ``leg`` to ``leg + 1``; 0 for a one-point path).
        zone: ``polygons[i]`` or ``circles[i]`` of the :class:`Airspace`.
        problem: what happens, in words (``leaves the inclusion polygon``, ``enters the
            exclusion circle (comes 12.3 m from its centre, radius 150 m)``).
    """

    leg: int
    zone: str
    problem: str

    def __str__(self) -> str:
        return f"leg {self.leg}: {self.zone}: {self.problem}"


def _metres_about(lat0: float, lon0: float, points_lat_lon):
    """Equirectangular metres about (lat0, lon0): linear in latitude and longitude, so an edge
    straight in latitude/longitude (as the autopilots test fences) stays straight."""
    scale_x = METRES_PER_DEGREE * math.cos(math.radians(lat0))
    return [
        ((lon - lon0) * scale_x, (lat - lat0) * METRES_PER_DEGREE) for lat, lon in points_lat_lon
    ]


def fence_violations(
    airspace: Airspace, path_lat_lon_deg: Sequence[Sequence[float]], *, margin_m: float = 0.0
) -> list[FenceViolation]:
    """Every leg of a path (the written numbers: latitudes/longitudes) checked against the fence.

    A leg is the straight line between consecutive points in latitude/longitude, the way both
    autopilots draw fence edges. It must lie inside every inclusion polygon and circle (the
    strict reading: ArduPilot's default and current PX4 require all of them; older PX4 any one)
    and keep out of every exclusion zone, each by at least ``margin_m`` (touching counts as a
    violation). Altitudes are not checked: the fences are 2-D.

    Args:
        airspace: the fences (rally points and the return point are not checked).
        path_lat_lon_deg: (latitude, longitude) degrees, in flight order.
        margin_m: distance the legs must keep from every fence boundary, metres.

    Returns:
        One :class:`FenceViolation` per (leg, zone) that fails, in leg order; empty when the
        path keeps to the fence.

    Raises:
        ValueError: a non-finite or out-of-range point, or a negative margin.
    """
    import shapely
    from shapely.geometry import Point
    from shapely.geometry import Polygon as ShapelyPolygon

    margin = _finite_number(margin_m, "margin")
    if margin < 0:
        raise ValueError(f"margin must be >= 0 m, not {margin}")
    points = []
    for i, point in enumerate(path_lat_lon_deg):
        try:
            lat, lon = point[0], point[1]
        except (TypeError, IndexError):
            raise ValueError(
                f"path point {i} must be (latitude, longitude), not {point!r}"
            ) from None
        points.append(_check_lat_lon(lat, lon, f"path point {i}"))
    legs = list(zip(points, points[1:], strict=False)) or [(p, p) for p in points[:1]]
    # Each zone's ring and the legs in its metres are built once, and GEOS answers for every
    # leg in one call (the same predicates and distances as one leg at a time).
    found: dict[tuple[int, int], str] = {}  # (leg, zone order) -> problem
    zone_names: list[str] = []
    for i, polygon in enumerate(airspace.polygons):
        z = len(zone_names)
        zone_names.append(f"polygons[{i}]")
        lat0, lon0 = polygon.vertices_lat_lon_deg[0]
        ring = ShapelyPolygon(_metres_about(lat0, lon0, polygon.vertices_lat_lon_deg))
        ends = [_metres_about(lat0, lon0, leg) for leg in legs]
        geoms = _leg_geometries(ends)
        if polygon.inclusion:
            covered = shapely.covers(ring, geoms)
            edge_m = shapely.distance(geoms, ring.exterior) if margin > 0 else None
            for k in range(len(legs)):
                if not covered[k]:
                    found[k, z] = "leaves the inclusion polygon"
                elif edge_m is not None and edge_m[k] < margin:
                    found[k, z] = (
                        f"comes {edge_m[k]:.2f} m from the inclusion polygon's edge "
                        f"(margin {margin:g} m)"
                    )
        else:
            for k, distance in enumerate(shapely.distance(geoms, ring).tolist()):
                if distance == 0.0:
                    found[k, z] = "enters the exclusion polygon"
                elif distance < margin:
                    found[k, z] = (
                        f"comes {distance:.2f} m from the exclusion polygon (margin {margin:g} m)"
                    )
    for i, circle in enumerate(airspace.circles):
        z = len(zone_names)
        zone_names.append(f"circles[{i}]")
        lat0, lon0 = circle.center_lat_lon_deg
        ends = [_metres_about(lat0, lon0, leg) for leg in legs]
        radius = circle.radius_m
        if circle.inclusion:
            for k, (pa, pb) in enumerate(ends):
                farthest = max(math.hypot(*pa), math.hypot(*pb))  # a disc is convex
                if farthest > radius - margin:
                    found[k, z] = (
                        f"goes {farthest:.2f} m from the inclusion circle's centre "
                        f"(radius {radius:g} m, margin {margin:g} m)"
                    )
        else:
            nearest_m = shapely.distance(_leg_geometries(ends), Point(0.0, 0.0)).tolist()
            for k, nearest in enumerate(nearest_m):
                if nearest <= radius or nearest < radius + margin:
                    found[k, z] = (
                        f"comes {nearest:.2f} m from the exclusion circle's centre "
                        f"(radius {radius:g} m, margin {margin:g} m)"
                    )
    # In leg order, and for each leg in zone order (polygons, then circles).
    return [FenceViolation(k, zone_names[z], found[k, z]) for k, z in sorted(found)]


def _leg_geometries(ends: list) -> list:
    """Shapely geometries of legs given as ((x, y), (x, y)) metres: a LineString, or a Point
    for a leg whose ends coincide."""
    from shapely.geometry import LineString, Point

    return [LineString([pa, pb]) if pa != pb else Point(pa) for pa, pb in ends]
