"""Fence and rally point values: what the vehicle is told about where it may fly.

:class:`Airspace` holds :class:`FencePolygon` / :class:`FenceCircle` zones (inclusion or
exclusion), an optional :class:`FenceReturnPoint` and :class:`RallyPoint` s, in WGS84 degrees
on the 1e-7 degree grid that ``MISSION_ITEM_INT`` carries, so the values, the ``.plan`` file
and the items on the vehicle are the same numbers. Every value checks itself when made.

The values only: their mission items, ``.plan`` JSON and geometry are in
:mod:`mavplan.mission.airspace` (``docs/airspace.md``), which re-exports all of this module.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from mavplan.mission.grid import deg_to_e7, e7_to_deg

CMD_FENCE_RETURN_POINT = mavlink.MAV_CMD_NAV_FENCE_RETURN_POINT  # 5000
CMD_FENCE_POLYGON_INCLUSION = mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION  # 5001
CMD_FENCE_POLYGON_EXCLUSION = mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION  # 5002
CMD_FENCE_CIRCLE_INCLUSION = mavlink.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION  # 5003
CMD_FENCE_CIRCLE_EXCLUSION = mavlink.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION  # 5004
CMD_RALLY_POINT = mavlink.MAV_CMD_NAV_RALLY_POINT  # 5100

FRAME_AMSL = mavlink.MAV_FRAME_GLOBAL  # 0
FRAME_RELATIVE = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT  # 3
FRAME_TERRAIN = mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT  # 10
RALLY_FRAMES = frozenset({FRAME_AMSL, FRAME_RELATIVE, FRAME_TERRAIN})

#: Largest circle radius accepted, metres (half the earth's circumference).
MAX_RADIUS_M = 2.0e7


# ----------------------------------------------------------------------------------- values


def _grid_deg(value: float) -> float:
    """A latitude/longitude on the 1e-7 degree grid of ``MISSION_ITEM_INT``."""
    return e7_to_deg(deg_to_e7(value))


def _check_lat_lon(lat_deg: float, lon_deg: float, what: str) -> tuple[float, float]:
    for name, value in (("latitude", lat_deg), ("longitude", lon_deg)):
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ValueError(f"{what}: {name} must be a number, not {value!r}")
        if not math.isfinite(value):
            raise ValueError(f"{what}: {name} must be finite, not {value}")
    if not -90.0 <= lat_deg <= 90.0:
        raise ValueError(f"{what}: latitude {lat_deg} is outside [-90, 90]")
    if not -180.0 <= lon_deg <= 180.0:
        raise ValueError(f"{what}: longitude {lon_deg} is outside [-180, 180]")
    return _grid_deg(float(lat_deg)), _grid_deg(float(lon_deg))


def polygon_problem(vertices_xy: Sequence[tuple[float, float]]) -> str | None:
    """Why a ring of 2-D vertices is not a simple polygon, or None when it is one.

    Simple: at least 3 vertices, no vertex repeated (the ring is closed implicitly: do not
    repeat the first vertex at the end), edges that meet only at their shared vertices, and
    a non-zero area (shapely's validity test, ``Polygon(...).is_valid``).

    >>> polygon_problem([(0, 0), (1, 0), (0, 1)]) is None
    True
    >>> polygon_problem([(0, 0), (1, 1), (1, 0), (0, 1)])
    'edges cross or touch (Self-intersection[0.5 0.5])'
    """
    if len(vertices_xy) < 3:
        return f"has {len(vertices_xy)} vertices; a polygon needs at least 3"
    seen: dict[tuple[float, float], int] = {}
    for i, vertex in enumerate(vertices_xy):
        key = (float(vertex[0]), float(vertex[1]))
        if key in seen:
            return f"vertex {i} repeats vertex {seen[key]}" + (
                " (the ring closes itself: do not repeat the first vertex)"
                if seen[key] == 0 and i == len(vertices_xy) - 1
                else ""
            )
        seen[key] = i
    from shapely.geometry import Polygon  # validation only; keeps `import mavplan` light
    from shapely.validation import explain_validity

    polygon = Polygon(vertices_xy)
    if not polygon.is_valid:
        return f"edges cross or touch ({explain_validity(polygon)})"
    if not polygon.area > 0.0:
        return "has zero area"
    return None


def _signed_area(vertices_xy: Sequence[tuple[float, float]]) -> float:
    """Shoelace area: positive for counter-clockwise (x east, y north seen from above)."""
    n = len(vertices_xy)
    return 0.5 * sum(
        vertices_xy[i][0] * vertices_xy[(i + 1) % n][1]
        - vertices_xy[(i + 1) % n][0] * vertices_xy[i][1]
        for i in range(n)
    )


def clockwise(vertices_xy: Sequence[tuple[float, float]]) -> tuple[tuple[float, float], ...]:
    """The ring in clockwise order seen from above (x east, y north), first vertex kept.

    >>> clockwise([(0, 0), (1, 0), (0, 1)])
    ((0, 0), (0, 1), (1, 0))
    """
    ring = tuple((v[0], v[1]) for v in vertices_xy)
    if _signed_area(ring) > 0:
        return (ring[0], *reversed(ring[1:]))
    return ring


@dataclass(frozen=True)
class FencePolygon:
    """A fence polygon: the vehicle stays inside an inclusion polygon, outside an exclusion one.

    Attributes:
        vertices_lat_lon_deg: the ring as (latitude, longitude) degrees, not closed (the last
            vertex joins the first), put on the 1e-7 degree grid at construction.
        inclusion: True to keep the vehicle inside, False to keep it out.

    Raises:
        ValueError: fewer than 3 vertices, a non-finite or out-of-range coordinate, a
            repeated vertex, crossing or touching edges, zero area, or a ring spanning more
            than 180 degrees of longitude (the antimeridian is not supported).
    """

    vertices_lat_lon_deg: tuple[tuple[float, float], ...]
    inclusion: bool

    def __post_init__(self) -> None:
        kind = "inclusion" if self.inclusion else "exclusion"
        if not isinstance(self.inclusion, bool):
            raise ValueError(
                f"fence polygon: inclusion must be True or False, not {self.inclusion!r}"
            )
        try:
            raw = list(self.vertices_lat_lon_deg)
        except TypeError:
            raise ValueError("fence polygon: vertices must be a sequence of (lat, lon)") from None
        vertices = []
        for i, vertex in enumerate(raw):
            try:
                lat, lon = vertex
            except (TypeError, ValueError):
                raise ValueError(
                    f"{kind} polygon vertex {i}: expected (latitude, longitude), not {vertex!r}"
                ) from None
            vertices.append(_check_lat_lon(lat, lon, f"{kind} polygon vertex {i}"))
        lons = [lon for _, lon in vertices]
        if vertices and max(lons) - min(lons) > 180.0:
            raise ValueError(
                f"{kind} polygon spans {max(lons) - min(lons):.1f} degrees of longitude; "
                "fences across the antimeridian are not supported"
            )
        problem = polygon_problem([(lon, lat) for lat, lon in vertices])
        if problem is not None:
            raise ValueError(f"{kind} polygon {problem}")
        object.__setattr__(self, "vertices_lat_lon_deg", tuple(vertices))

    @property
    def command(self) -> int:
        return CMD_FENCE_POLYGON_INCLUSION if self.inclusion else CMD_FENCE_POLYGON_EXCLUSION


@dataclass(frozen=True)
class FenceCircle:
    """A fence circle round a centre (inclusion: stay inside; exclusion: stay out).

    Attributes:
        center_lat_lon_deg: (latitude, longitude) degrees, on the 1e-7 degree grid.
        radius_m: metres, > 0 (travels as a float32 param1).
        inclusion: True to keep the vehicle inside, False to keep it out.

    Raises:
        ValueError: a non-finite or out-of-range centre, or a radius not in (0, 2e7] m.
    """

    center_lat_lon_deg: tuple[float, float]
    radius_m: float
    inclusion: bool

    def __post_init__(self) -> None:
        kind = "inclusion" if self.inclusion else "exclusion"
        if not isinstance(self.inclusion, bool):
            raise ValueError(
                f"fence circle: inclusion must be True or False, not {self.inclusion!r}"
            )
        try:
            lat, lon = self.center_lat_lon_deg
        except (TypeError, ValueError):
            raise ValueError(
                f"{kind} circle: centre must be (latitude, longitude), not {self.center_lat_lon_deg!r}"
            ) from None
        center = _check_lat_lon(lat, lon, f"{kind} circle centre")
        radius = self.radius_m
        if isinstance(radius, bool) or not isinstance(radius, int | float):
            raise ValueError(f"{kind} circle: radius must be a number, not {radius!r}")
        if not (math.isfinite(radius) and 0.0 < radius <= MAX_RADIUS_M):
            raise ValueError(
                f"{kind} circle: radius {radius} m must be > 0 and at most {MAX_RADIUS_M:g} m"
            )
        object.__setattr__(self, "center_lat_lon_deg", center)
        object.__setattr__(self, "radius_m", float(radius))

    @property
    def command(self) -> int:
        return CMD_FENCE_CIRCLE_INCLUSION if self.inclusion else CMD_FENCE_CIRCLE_EXCLUSION


@dataclass(frozen=True)
class FenceReturnPoint:
    """Where a fixed-wing vehicle goes on a breach (QGC's ``breachReturn``); copters ignore it.

    Attributes:
        lat_deg, lon_deg: degrees, on the 1e-7 degree grid.
        alt_m: metres above home (the item travels in ``MAV_FRAME_GLOBAL_RELATIVE_ALT``).
    """

    lat_deg: float
    lon_deg: float
    alt_m: float

    def __post_init__(self) -> None:
        lat, lon = _check_lat_lon(self.lat_deg, self.lon_deg, "fence return point")
        alt = _finite_number(self.alt_m, "fence return point altitude")
        object.__setattr__(self, "lat_deg", lat)
        object.__setattr__(self, "lon_deg", lon)
        object.__setattr__(self, "alt_m", alt)


def _finite_number(value: Any, what: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"{what} must be a number, not {value!r}")
    if not math.isfinite(value):
        raise ValueError(f"{what} must be finite, not {value}")
    return float(value)


@dataclass(frozen=True)
class RallyPoint:
    """A place the autopilot may return to instead of home.

    Attributes:
        lat_deg, lon_deg: degrees, on the 1e-7 degree grid.
        alt_m: metres in ``frame``'s reference.
        frame: ``MAV_FRAME_GLOBAL_RELATIVE_ALT`` (3, above home: what the scenario gives and
            every reader takes), ``MAV_FRAME_GLOBAL`` (0, AMSL) or
            ``MAV_FRAME_GLOBAL_TERRAIN_ALT`` (10); see :func:`airspace_items` for which
            autopilot takes which.

    Raises:
        ValueError: a non-finite or out-of-range coordinate, or an unknown frame.
    """

    lat_deg: float
    lon_deg: float
    alt_m: float
    frame: int = FRAME_RELATIVE

    def __post_init__(self) -> None:
        lat, lon = _check_lat_lon(self.lat_deg, self.lon_deg, "rally point")
        alt = _finite_number(self.alt_m, "rally point altitude")
        if self.frame not in RALLY_FRAMES:
            raise ValueError(
                f"rally point frame {self.frame!r} is not one of 3 (relative to home), "
                "0 (AMSL), 10 (above terrain)"
            )
        object.__setattr__(self, "lat_deg", lat)
        object.__setattr__(self, "lon_deg", lon)
        object.__setattr__(self, "alt_m", alt)


@dataclass(frozen=True)
class Airspace:
    """Everything the vehicle is told about where it may fly, beside the mission.

    Attributes:
        polygons: fence polygons, in upload order.
        circles: fence circles, in upload order (after the polygons, as QGC sends them).
        rally_points: rally points, in upload order.
        breach_return: the fence return point, if any.
    """

    polygons: tuple[FencePolygon, ...] = ()
    circles: tuple[FenceCircle, ...] = ()
    rally_points: tuple[RallyPoint, ...] = ()
    breach_return: FenceReturnPoint | None = None

    def __post_init__(self) -> None:
        for name, kind in (
            ("polygons", FencePolygon),
            ("circles", FenceCircle),
            ("rally_points", RallyPoint),
        ):
            values = tuple(getattr(self, name))
            for i, value in enumerate(values):
                if not isinstance(value, kind):
                    raise ValueError(
                        f"airspace {name}[{i}] must be a {kind.__name__}, not {type(value).__name__}"
                    )
            object.__setattr__(self, name, values)
        if self.breach_return is not None and not isinstance(self.breach_return, FenceReturnPoint):
            raise ValueError("airspace breach_return must be a FenceReturnPoint or None")

    @property
    def has_fence(self) -> bool:
        """Whether there is anything to send as ``MAV_MISSION_TYPE_FENCE``."""
        return bool(self.polygons or self.circles or self.breach_return is not None)

    @property
    def is_empty(self) -> bool:
        return not self.has_fence and not self.rally_points
