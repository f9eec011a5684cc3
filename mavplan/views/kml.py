"""KML of a view, for Google Earth: the track and waypoints at their altitudes, obstacles in 3D.

Written with simplekml rather than fastkml: mavplan only writes KML, never reads it, and
simplekml is a small pure-Python writer with no dependencies whose API is the KML elements
themselves (``newlinestring(altitudemode=absolute)``, ``extrude``); fastkml's strength is a
typed reader and object model (with pygeoif and arrow beneath it) that nothing here needs.
KML 2.2 is an OGC standard frozen since 2008, so a writer without recent releases is no risk;
the tests read the file back with :mod:`xml.etree`, independently of the writer.

All altitudes are ``absolute``: metres above mean sea level, as Google Earth reads them and
as the mission holds them (the origin's altitude plus z, :class:`mavplan.geodesy.LocalFrame`).
Obstacles standing on the ground are extruded polygons (the footprint at the top height, walls down to the ground);
obstacles that float (a sphere, a box from 1200 to 2600 m) are closed shells of faces, so
Google Earth does not draw walls under them that are not there.

The mission's airspace, when it has one, is a folder ``airspace`` with one shared style per
kind: inclusion fences as outlines on the ground; exclusion zones as translucent warning
magenta columns (extruded polygons from the ground to the top of the drawing: a fence has no
top); rally points and the fence return point as placemarks at their altitude AMSL.

simplekml is imported inside :func:`kml_text`.
"""

from __future__ import annotations

import numpy as np

from mavplan.views.scene import STYLES, View, footprint_xy_m, z_range_m

#: Decimal places of longitude and latitude (1e-7 degrees, as a mission item holds them).
COORDINATE_DECIMALS = 7
#: An obstacle whose bottom is within this of the ground (z = 0 at home) stands on it.
GROUND_TOLERANCE_M = 0.01


def kml_color(hex_rgb: str, alpha: float) -> str:
    """``#rrggbb`` and an opacity -> KML's ``aabbggrr``.

    >>> kml_color("#d62728", 0.5)
    '7f2827d6'
    """
    r, g, b = hex_rgb[1:3], hex_rgb[3:5], hex_rgb[5:7]
    return f"{int(alpha * 255):02x}{b}{g}{r}"


def _geodetic(view: View, points_m: np.ndarray) -> list[tuple[float, float, float]]:
    """ENU points -> [(lon, lat, alt AMSL)], heights as the mission's are computed."""
    points = np.asarray(points_m, dtype=float).reshape(-1, 3)
    lat, lon, alt = view.frame.to_geodetic(points)
    return [
        (
            round(float(a), COORDINATE_DECIMALS),
            round(float(b), COORDINATE_DECIMALS),
            round(float(h), 2),
        )
        for a, b, h in zip(lon, lat, alt, strict=True)
    ]


#: A sphere's shell in KML: this many bands of latitude and sectors of longitude (a coarser
#: shell than the figures' mesh: each face is a placemark polygon Google Earth must parse).
SPHERE_BANDS, SPHERE_SECTORS = 12, 24


def _sphere_faces(shape) -> list[np.ndarray]:
    """Quads between parallels (triangles at the poles) of a sphere's shell."""
    c, r = np.asarray(shape.center_m, dtype=float), float(shape.radius_m)
    polar = np.linspace(0.0, np.pi, SPHERE_BANDS + 1)
    azimuth = np.linspace(0.0, 2 * np.pi, SPHERE_SECTORS + 1)

    def at(p: float, a: float) -> np.ndarray:
        return c + r * np.array([np.sin(p) * np.cos(a), np.sin(p) * np.sin(a), np.cos(p)])

    faces = []
    for i in range(SPHERE_BANDS):
        for j in range(SPHERE_SECTORS):
            corners = [at(polar[i], azimuth[j]), at(polar[i + 1], azimuth[j])]
            corners += [at(polar[i + 1], azimuth[j + 1]), at(polar[i], azimuth[j + 1])]
            if i == 0:
                corners.pop()  # the two corners at the pole are one point
            elif i == SPHERE_BANDS - 1:
                corners.pop(2)
            faces.append(np.stack(corners))
    return faces


def _faces(shape) -> list[np.ndarray]:
    """The faces of a floating solid: a sphere's bands; caps and side quads otherwise."""
    if shape.kind == "sphere":
        return _sphere_faces(shape)
    outline = footprint_xy_m(shape)
    z0, z1 = z_range_m(shape)
    faces = [np.column_stack([outline, np.full(len(outline), z)]) for z in (z0, z1)]
    for i in range(len(outline)):
        a, b = outline[i], outline[(i + 1) % len(outline)]
        faces.append(np.array([[*a, z0], [*b, z0], [*b, z1], [*a, z1]]))
    return faces


def kml_text(view: View) -> str:
    """The KML document of a view (UTF-8 text)."""
    from mavplan.extras import require

    simplekml = require("simplekml", extra="plot", feature="a KML map (--formats kml)")

    # Ids count per process, from the Kml object on: reset first, so the same view gives the
    # same file.
    simplekml.Kml.resetidcounter()
    kml = simplekml.Kml(name=view.title)
    absolute = simplekml.AltitudeMode.absolute
    kml.document.description = f"{view.subtitle}. Altitudes are metres above mean sea level."

    track = kml.newlinestring(name=view.flown.label, coords=_geodetic(view, view.flown.points_m))
    track.altitudemode = absolute
    track.linestyle.color = kml_color("#1f5bd6", 1.0)
    track.linestyle.width = 3
    if view.failsafe_line is not None:  # contract section 11, as on the GeoJSON path
        spans = ", ".join(f"{a:.1f}-{b:.1f}" for a, b in view.failsafe_unsafe_m)
        track.extendeddata.newdata(name="failsafe_unsafe_m", value=spans or "none")
        track.extendeddata.newdata(name="failsafe", value=view.failsafe_line)
        track.description = view.failsafe_line

    waypoints = kml.newfolder(name="mission items")
    for wp in view.waypoints:
        point = waypoints.newpoint(
            name=str(wp.seq),
            coords=[
                (
                    round(wp.lon_deg, COORDINATE_DECIMALS),
                    round(wp.lat_deg, COORDINATE_DECIMALS),
                    round(wp.alt_amsl_m, 2),
                )
            ],
        )
        point.altitudemode = absolute
        point.description = f"item {wp.seq} {wp.command}: {wp.alt_rel_m:.2f} m above home, {wp.alt_amsl_m:.2f} m AMSL"
        point.style.iconstyle.scale = 0.6

    if view.solids:
        solids = kml.newfolder(name="obstacles")
        for solid in view.solids:
            z0, z1 = z_range_m(solid.shape)
            fill = kml_color(STYLES[solid.group].color, 0.55)
            description = f"{solid.label}: {z0:g} to {z1:g} m above home"
            if z0 <= GROUND_TOLERANCE_M:
                ring = np.column_stack(
                    [footprint_xy_m(solid.shape), np.full(len(footprint_xy_m(solid.shape)), z1)]
                )
                coords = _geodetic(view, ring)
                polygon = solids.newpolygon(name=solid.label, outerboundaryis=[*coords, coords[0]])
                polygon.extrude = 1
                polygon.altitudemode = absolute
                polygon.polystyle.color = fill
                polygon.description = description
            else:
                shell = solids.newmultigeometry(name=solid.label)
                shell.description = description
                for face in _faces(solid.shape):
                    coords = _geodetic(view, face)
                    polygon = shell.newpolygon(outerboundaryis=[*coords, coords[0]])
                    polygon.altitudemode = absolute
                shell.style.polystyle.color = fill
                shell.style.linestyle.width = 0

    for boundary in view.boundaries:
        ring = np.vstack([boundary.polygon_xy_m, boundary.polygon_xy_m[:1]])
        for z, where in ((boundary.z_min_m, "bottom"), (boundary.z_max_m, "top")):
            outline = kml.newlinestring(
                name=f"{boundary.label} ({where})",
                coords=_geodetic(view, np.column_stack([ring, np.full(len(ring), z)])),
            )
            outline.altitudemode = absolute
            outline.linestyle.color = kml_color(STYLES[boundary.key].color, 1.0)

    for marker in view.markers:
        point = kml.newpoint(name=marker.label, coords=_geodetic(view, marker.position_m))
        point.altitudemode = absolute
    if view.fences or view.airspace_points:
        _add_airspace(kml, view)
    return kml.kml()


def _add_airspace(kml, view: View) -> None:
    """The ``airspace`` folder: fence zones and rally / return points, one style per kind."""
    import simplekml

    absolute = simplekml.AltitudeMode.absolute
    folder = kml.newfolder(name="airspace")
    inclusion = simplekml.Style()
    inclusion.linestyle.color = kml_color(STYLES["fence_inclusion"].color, 1.0)
    inclusion.linestyle.width = 3
    inclusion.polystyle.fill = 0
    exclusion = simplekml.Style()
    exclusion.linestyle.color = kml_color(STYLES["fence_exclusion"].color, 1.0)
    exclusion.linestyle.width = 2
    exclusion.polystyle.color = kml_color(STYLES["fence_exclusion"].color, 0.35)
    top_amsl_m = view.frame.alt_amsl_m + view.airspace_top_m()
    for fence in view.fences:
        ring = [
            (round(float(lon), COORDINATE_DECIMALS), round(float(lat), COORDINATE_DECIMALS))
            for lat, lon in fence.ring_lat_lon_deg
        ]
        extra = f", radius {fence.radius_m:g} m" if fence.radius_m is not None else ""
        if fence.inclusion:
            polygon = folder.newpolygon(name=fence.label, outerboundaryis=[*ring, ring[0]])
            polygon.altitudemode = simplekml.AltitudeMode.clamptoground
            polygon.tessellate = 1
            polygon.description = f"inclusion fence: the vehicle stays inside{extra}"
            polygon.style = inclusion
            continue
        coords = [(lon, lat, round(top_amsl_m, 2)) for lon, lat in ring]
        polygon = folder.newpolygon(name=fence.label, outerboundaryis=[*coords, coords[0]])
        polygon.altitudemode = absolute
        polygon.extrude = 1
        polygon.description = (
            f"exclusion zone: no flying at any height{extra} (drawn up to {top_amsl_m:.0f} m AMSL)"
        )
        polygon.style = exclusion
    styles = {}
    for kind, scale in (("rally", 1.0), ("fence_return", 0.8)):
        style = simplekml.Style()
        style.iconstyle.color = kml_color(STYLES[kind].color, 1.0)
        style.iconstyle.scale = scale
        style.labelstyle.color = kml_color(STYLES[kind].color, 1.0)
        styles[kind] = style
    for point in view.airspace_points:
        placemark = folder.newpoint(
            name=point.label,
            coords=[
                (
                    round(point.lon_deg, COORDINATE_DECIMALS),
                    round(point.lat_deg, COORDINATE_DECIMALS),
                    round(point.alt_amsl_m, 2),
                )
            ],
        )
        placemark.altitudemode = absolute
        placemark.description = (
            f"{point.alt_rel_m:.2f} m above home, {point.alt_amsl_m:.2f} m AMSL"
            f" (the file gives it {point.alt_note})"
        )
        placemark.style = styles[point.kind]
