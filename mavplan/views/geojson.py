"""GeoJSON (RFC 7946) of a view, for geojson.io, QGIS, Leaflet and other map tools.

One FeatureCollection, positions in longitude, latitude (and height) order as RFC 7946
section 3.1.1 requires, rings closed and counter-clockwise (section 3.1.6):

- the flown track: a ``LineString`` with a height at every position (``kind: "flown_path"``);
- every positioned mission item: a ``Point`` with its sequence number (``seq``), command and
  altitudes (``kind: "waypoint"``);
- every solid (obstacles) and boundary (the bounds): a ``Polygon`` of its footprint with its
  bottom and top in the properties;
- the mission's airspace (only when it has one): every fence zone a ``Polygon``
  (``kind: "inclusion"`` or ``"exclusion"``, ``shape``, ``index`` in the .plan's
  ``geoFence.polygons`` / ``.circles``, no heights: a fence has none), a circle as a regular
  polygon of at least 64 vertices (more for a large radius, within 0.25 m of the circle;
  circumscribed for an exclusion, inscribed for an inclusion) with its ``radius_m`` and
  ``center`` [lon, lat] in the properties; every rally point (``kind: "rally_point"``) and
  the fence return point (``kind: "fence_return_point"``) a ``Point`` at its altitude AMSL.

Heights are metres above mean sea level, as the mission's; the file says so in a top-level
``"height_reference": "AMSL"`` member (a foreign member, RFC 7946 section 6.1). RFC 7946 asks
for heights above the WGS84 ellipsoid; they differ by the local geoid undulation (tens of
metres), which mavplan does not apply. ``stroke``/``fill`` properties follow the simplestyle
convention that geojson.io and GitHub's map view draw.
"""

from __future__ import annotations

import json

import numpy as np

from mavplan.views.scene import STYLES, View, ccw, footprint_xy_m, z_range_m

#: Decimal places of longitude and latitude: 1e-7 degrees, what a mission item holds (~1 cm).
COORDINATE_DECIMALS = 7
#: Decimal places of heights, metres.
HEIGHT_DECIMALS = 2


def _lon_lat(view: View, xy_m: np.ndarray, z_m: float = 0.0) -> list[list[float]]:
    points = np.column_stack([xy_m, np.full(len(xy_m), z_m)])
    lat, lon, _ = view.frame.to_geodetic(points)
    return [
        [round(float(a), COORDINATE_DECIMALS), round(float(b), COORDINATE_DECIMALS)]
        for a, b in zip(lon, lat, strict=True)
    ]


def _ring(view: View, polygon_xy_m: np.ndarray) -> list[list[float]]:
    ring = _lon_lat(view, ccw(np.asarray(polygon_xy_m, dtype=float)))
    return [*ring, ring[0]]


def _amsl(view: View, polygon_xy_m: np.ndarray, z_m: float) -> float:
    """Altitude AMSL of height ``z_m`` over the polygon's centre, as the mission computes one."""
    centre = np.asarray(polygon_xy_m, dtype=float).mean(axis=0)
    return round(float(view.frame.to_geodetic(np.array([*centre, z_m]))[2][0]), HEIGHT_DECIMALS)


def _airspace_features(view: View) -> list[dict]:
    """The fence zones as Polygons and the rally / return points as Points (none when the
    mission has no airspace)."""
    features = []
    for fence in view.fences:
        ring = [
            [round(float(lon), COORDINATE_DECIMALS), round(float(lat), COORDINATE_DECIMALS)]
            for lat, lon in fence.ring_lat_lon_deg
        ]
        kind = "inclusion" if fence.inclusion else "exclusion"
        properties: dict = {
            "kind": kind,
            "shape": fence.shape,
            "index": fence.index,
            "name": fence.label,
        }
        if fence.name:
            properties["zone_name"] = fence.name
        if fence.center_lat_lon_deg is not None:
            lat, lon = fence.center_lat_lon_deg
            properties["center"] = [
                round(lon, COORDINATE_DECIMALS),
                round(lat, COORDINATE_DECIMALS),
            ]
            properties["radius_m"] = round(float(fence.radius_m or 0.0), HEIGHT_DECIMALS)
            properties["vertices"] = len(ring)
        style = STYLES[fence.key].color
        properties |= {
            "stroke": style,
            "stroke-width": 2,
            "fill": style,
            "fill-opacity": 0.0 if fence.inclusion else 0.35,
        }
        features.append(
            {
                "type": "Feature",
                "geometry": {"type": "Polygon", "coordinates": [[*ring, ring[0]]]},
                "properties": properties,
            }
        )
    for point in view.airspace_points:
        features.append(
            _point_feature(
                point.lon_deg,
                point.lat_deg,
                point.alt_amsl_m,
                {
                    "kind": "rally_point" if point.kind == "rally" else "fence_return_point",
                    "index": point.index,
                    "name": point.label,
                    "alt_amsl_m": round(point.alt_amsl_m, HEIGHT_DECIMALS),
                    "alt_rel_m": round(point.alt_rel_m, HEIGHT_DECIMALS),
                    "alt_given": point.alt_note,
                    "marker-color": STYLES[point.kind].color,
                    "marker-symbol": "r" if point.kind == "rally" else "cross",
                },
            )
        )
    return features


def _point_feature(lon_deg: float, lat_deg: float, alt_amsl_m: float, properties: dict) -> dict:
    """A Point feature at a position (GeoJSON order: lon, lat, height), rounded as every
    coordinate of these files."""
    return {
        "type": "Feature",
        "geometry": {
            "type": "Point",
            "coordinates": [
                round(lon_deg, COORDINATE_DECIMALS),
                round(lat_deg, COORDINATE_DECIMALS),
                round(alt_amsl_m, HEIGHT_DECIMALS),
            ],
        },
        "properties": properties,
    }


def feature_collection(view: View) -> dict:
    """The view as a GeoJSON FeatureCollection (a dict ready for :func:`json.dumps`)."""
    features = []
    track = np.asarray(view.flown.points_m, dtype=float)
    lat, lon, alt = view.frame.to_geodetic(track)
    features.append(
        {
            "type": "Feature",
            "geometry": {
                "type": "LineString",
                "coordinates": [
                    [
                        round(float(x), COORDINATE_DECIMALS),
                        round(float(y), COORDINATE_DECIMALS),
                        round(float(h), HEIGHT_DECIMALS),
                    ]
                    for x, y, h in zip(lon, lat, alt, strict=True)
                ],
            },
            "properties": {
                "kind": "flown_path",
                "name": view.flown.label,
                "stroke": STYLES["flown"].color,
                "stroke-width": 3,
                # Contract section 11: where along this line (metres from its start) a
                # failsafe return would not be clear; null when the check is off.
                "failsafe_unsafe_m": (
                    None
                    if view.failsafe_line is None
                    else [[round(a, 1), round(b, 1)] for a, b in view.failsafe_unsafe_m]
                ),
                "failsafe": view.failsafe_line,
            },
        }
    )
    for wp in view.waypoints:
        features.append(
            _point_feature(
                wp.lon_deg,
                wp.lat_deg,
                wp.alt_amsl_m,
                {
                    "kind": "waypoint",
                    "seq": wp.seq,
                    "command": wp.command,
                    "name": f"{wp.seq} {wp.command}",
                    "alt_amsl_m": round(wp.alt_amsl_m, HEIGHT_DECIMALS),
                    "alt_rel_m": round(wp.alt_rel_m, HEIGHT_DECIMALS),
                    "marker-size": "small",
                },
            )
        )
    for solid in view.solids:
        z0, z1 = z_range_m(solid.shape)
        features.append(
            {
                "type": "Feature",
                "geometry": {
                    "type": "Polygon",
                    "coordinates": [_ring(view, footprint_xy_m(solid.shape))],
                },
                "properties": {
                    "kind": solid.group.replace(" ", "_"),
                    "index": solid.index,
                    "shape": solid.shape.kind,
                    "name": solid.label,
                    "bottom_amsl_m": _amsl(view, footprint_xy_m(solid.shape), z0),
                    "top_amsl_m": _amsl(view, footprint_xy_m(solid.shape), z1),
                    "stroke": "#444444",
                    "fill": STYLES[solid.group].color,
                    "fill-opacity": 0.5,
                },
            }
        )
    for boundary in view.boundaries:
        features.append(
            {
                "type": "Feature",
                "geometry": {
                    "type": "Polygon",
                    "coordinates": [_ring(view, boundary.polygon_xy_m)],
                },
                "properties": {
                    "kind": boundary.key,
                    "name": boundary.label,
                    "bottom_amsl_m": _amsl(view, boundary.polygon_xy_m, boundary.z_min_m),
                    "top_amsl_m": _amsl(view, boundary.polygon_xy_m, boundary.z_max_m),
                    "stroke": STYLES[boundary.key].color,
                    "fill-opacity": 0.0,
                },
            }
        )
    features += _airspace_features(view)
    return {
        "type": "FeatureCollection",
        "name": view.title,
        "height_reference": "AMSL",
        "features": features,
    }


def geojson_text(view: View) -> str:
    """The GeoJSON file's text (UTF-8, one feature per line group, newline at the end)."""
    return json.dumps(feature_collection(view), indent=1, allow_nan=False) + "\n"
