"""The views: GeoJSON and KML read back by independent readers, the PNG's content, the layers."""

from __future__ import annotations

import io
import json
import math
import struct
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mavlink

from mavplan.geometry import Box, Cylinder, Prism, Sphere
from mavplan.pipeline import plan_mission
from mavplan.scenario import load_scenario
from mavplan.views.build import view_of_mission, view_of_planned
from mavplan.views.figure import figure_png
from mavplan.views.geojson import geojson_text
from mavplan.views.kml import kml_text
from mavplan.views.scene import (
    Boundary,
    Marker,
    Solid,
    footprint_xy_m,
    resample_track,
    vertical_extent_m,
)
from tests.test_shipped_missions import MISSIONS

KML_NS = {"k": "http://www.opengis.net/kml/2.2"}


@pytest.fixture(scope="module")
def planned():
    return plan_mission(load_scenario(MISSIONS / "paper-case-2.yaml"))


@pytest.fixture(scope="module")
def view(planned):
    return view_of_planned(planned)


def positioned_items(mission):
    """(seq, item) of the positioned items, numbered as the link numbers them (PX4: from 0)."""
    return [
        (seq, item)
        for seq, item in enumerate(mission.items)
        if item.is_global and item.command != mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH
    ]


def item_alt_amsl(mission, item) -> float:
    if item.frame == mavlink.MAV_FRAME_GLOBAL:
        return item.alt_m
    return mission.home.alt_amsl_m + item.alt_m


# ---------------------------------------------------------------- GeoJSON


def test_geojson_is_valid_rfc7946_with_lon_lat_order_and_amsl_heights(planned, view):
    import geojson
    from shapely.geometry import shape

    text = geojson_text(view)
    collection = geojson.loads(text)
    assert collection.is_valid, collection.errors()
    data = json.loads(text)
    assert data["height_reference"] == "AMSL"
    kinds = [f["properties"]["kind"] for f in data["features"]]
    assert kinds.count("flown_path") == 1
    assert kinds.count("obstacle") == len(planned.plan.scenario.obstacles) == 5
    for feature in data["features"]:
        geometry = shape(feature["geometry"])
        assert geometry.is_valid, feature["properties"]
        if feature["geometry"]["type"] == "Polygon":
            ring = feature["geometry"]["coordinates"][0]
            assert ring[0] == ring[-1]
            assert geometry.exterior.is_ccw  # RFC 7946 section 3.1.6, right-hand rule
    # Lon/lat order: the track starts at home (lon 120.67, lat 24.12), at home's altitude.
    track = next(f for f in data["features"] if f["properties"]["kind"] == "flown_path")
    lon, lat, alt = track["geometry"]["coordinates"][0]
    home = planned.mission.home
    assert (lon, lat) == pytest.approx((home.lon_deg, home.lat_deg), abs=1e-7)
    assert alt == pytest.approx(home.alt_amsl_m, abs=0.01)
    last = positioned_items(planned.mission)[-1][1]
    highest = max(c[2] for c in track["geometry"]["coordinates"])
    assert highest == pytest.approx(item_alt_amsl(planned.mission, last), abs=0.01)


def test_geojson_waypoints_are_the_mission_items_with_their_numbers(planned, view):
    data = json.loads(geojson_text(view))
    points = [f for f in data["features"] if f["properties"]["kind"] == "waypoint"]
    expected = positioned_items(planned.mission)
    assert [p["properties"]["seq"] for p in points] == [seq for seq, _ in expected]
    for point, (_, item) in zip(points, expected, strict=True):
        lon, lat, alt = point["geometry"]["coordinates"]
        assert lon == pytest.approx(item.lon_deg, abs=1e-9)
        assert lat == pytest.approx(item.lat_deg, abs=1e-9)
        assert alt == pytest.approx(item_alt_amsl(planned.mission, item), abs=0.01)


def test_geojson_obstacle_footprints_hold_their_centres_and_heights(planned, view):
    from shapely.geometry import Point, shape

    data = json.loads(geojson_text(view))
    frame = view.frame
    for feature in (f for f in data["features"] if f["properties"]["kind"] == "obstacle"):
        obstacle = planned.plan.scenario.obstacles[feature["properties"]["index"]]
        lo, hi = np.asarray(obstacle.aabb_min_m), np.asarray(obstacle.aabb_max_m)
        centre = (lo + hi) / 2
        lat, lon, _ = frame.to_geodetic(centre)
        assert shape(feature["geometry"]).contains(Point(float(lon[0]), float(lat[0])))
        outside = centre + np.array([(hi - lo)[0] * 0.6, 0, 0])  # past the east edge
        lat, lon, _ = frame.to_geodetic(outside)
        assert not shape(feature["geometry"]).contains(Point(float(lon[0]), float(lat[0])))
        # z is the height above the origin (80 m AMSL), everywhere.
        assert feature["properties"]["top_amsl_m"] == pytest.approx(80.0 + hi[2], abs=0.01)
        assert feature["properties"]["bottom_amsl_m"] == pytest.approx(80.0 + lo[2], abs=0.01)


# ---------------------------------------------------------------- KML


def test_kml_read_back_has_the_items_at_their_absolute_altitudes(planned, view):
    root = ET.fromstring(kml_text(view).encode("utf-8"))
    placemarks = root.findall(".//k:Placemark", KML_NS)
    by_name = {p.findtext("k:name", namespaces=KML_NS): p for p in placemarks}
    for seq, item in positioned_items(planned.mission):
        point = by_name[str(seq)].find("k:Point", KML_NS)
        assert point.findtext("k:altitudeMode", namespaces=KML_NS) == "absolute"
        lon, lat, alt = map(float, point.findtext("k:coordinates", namespaces=KML_NS).split(","))
        assert (lon, lat) == pytest.approx((item.lon_deg, item.lat_deg), abs=1e-9)
        assert alt == pytest.approx(item_alt_amsl(planned.mission, item), abs=0.01)


def test_kml_track_is_absolute_and_passes_through_every_item(planned, view):
    root = ET.fromstring(kml_text(view).encode("utf-8"))
    line = root.find(".//k:LineString", KML_NS)
    assert line.findtext("k:altitudeMode", namespaces=KML_NS) == "absolute"
    coords = np.array(
        [
            list(map(float, c.split(",")))
            for c in line.findtext("k:coordinates", namespaces=KML_NS).split()
        ]
    )
    for _, item in positioned_items(planned.mission):
        target = np.array([item.lon_deg, item.lat_deg, item_alt_amsl(planned.mission, item)])
        gap = np.abs(coords - target)
        assert np.any((gap[:, :2].max(axis=1) < 1e-6) & (gap[:, 2] < 0.05)), item


def test_kml_obstacles_are_extruded_on_the_ground_and_shells_in_the_air(planned, view):
    root = ET.fromstring(kml_text(view).encode("utf-8"))
    folder = next(
        f
        for f in root.iter(f"{{{KML_NS['k']}}}Folder")
        if f.findtext("k:name", namespaces=KML_NS) == "obstacles"
    )
    marks = folder.findall("k:Placemark", KML_NS)
    assert len(marks) == len(planned.plan.scenario.obstacles)
    for mark, obstacle in zip(marks, planned.plan.scenario.obstacles, strict=True):
        polygons = mark.findall(".//k:Polygon", KML_NS)
        alts = [
            float(c.split(",")[2])
            for p in polygons
            for c in p.findtext(".//k:coordinates", namespaces=KML_NS).split()
        ]
        assert all(p.findtext("k:altitudeMode", namespaces=KML_NS) == "absolute" for p in polygons)
        assert max(alts) == pytest.approx(80.0 + obstacle.aabb_max_m[2], abs=0.01)
        if obstacle.aabb_min_m[2] <= 0:
            assert (
                len(polygons) == 1 and polygons[0].findtext("k:extrude", namespaces=KML_NS) == "1"
            )
        else:  # floats: its faces go down to its bottom, not to the ground
            assert min(alts) == pytest.approx(80.0 + obstacle.aabb_min_m[2], abs=0.01)


def test_kml_is_the_same_file_for_the_same_view(view):
    assert kml_text(view) == kml_text(view)


# ---------------------------------------------------------------- PNG


def png_pixels(data: bytes) -> np.ndarray:
    import matplotlib.image

    return matplotlib.image.imread(io.BytesIO(data), format="png")[:, :, :3]


def colour_share(pixels: np.ndarray, hex_rgb: str, tolerance: float = 0.08) -> float:
    rgb = np.array([int(hex_rgb[i : i + 2], 16) / 255 for i in (1, 3, 5)])
    return float((np.abs(pixels - rgb).max(axis=2) < tolerance).mean())


def test_png_of_paper_case_2_shows_the_paper_figure_13_layers(planned, view):
    data = figure_png(view)
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    width, height = struct.unpack(">II", data[16:24])
    assert (width, height) == (1800, 1200)
    pixels = png_pixels(data)
    # The same mission drawn from its file alone (no planning layers) is the baseline: the
    # start and goal markers share the stage colours, the paths must add to them.
    bare = png_pixels(figure_png(view_of_mission(planned.mission, "paper-case-2.plan")))
    # Figure 13's colours: multi-RRT red, improved A* blue, Bezier green; the start tree too.
    for colour in ("#d62728", "#1f5bd6", "#2ca02c", "#f08080"):
        assert colour_share(pixels, colour) - colour_share(bare, colour) > 1e-4, colour
    assert colour_share(bare, "#1f5bd6") < 1e-5
    # Grey obstacles: footprints in the top view, solids in 3D, bands in the profile.
    assert colour_share(pixels, "#d1d1d1", 0.06) - colour_share(bare, "#d1d1d1", 0.06) > 0.01


def test_new_layers_plug_in_every_renderer(view):
    """A no-fly zone (a solid of another group) and a fence (a boundary) need no renderer change."""
    from dataclasses import replace

    from mavplan.views.html import build_figure

    stop = Marker("stop", "hold 30 s", np.array([2000.0, 2000.0, 2500.0]))
    zone = Solid(
        "no-fly zone A", "no-fly zone", Prism([(100, 2500), (600, 2500), (600, 3000)], 0, 500), 0
    )
    fence = Boundary(
        "fence",
        "geofence",
        np.array([[-100, -100], [4100, -100], [4100, 4100], [-100, 4100]]),
        0,
        4400,
    )
    extended = replace(
        view,
        solids=(*view.solids, zone),
        boundaries=(*view.boundaries, fence),
        markers=(*view.markers, stop),
    )
    kinds = [f["properties"]["kind"] for f in json.loads(geojson_text(extended))["features"]]
    assert "no-fly_zone" in kinds and "fence" in kinds
    assert "no-fly zone A" in kml_text(extended) and "geofence (top)" in kml_text(extended)
    names = {trace.name for trace in build_figure(extended).data}
    assert {"no-fly zones", "geofence", "hold 30 s"} <= names
    changed = np.abs(png_pixels(figure_png(extended)) - png_pixels(figure_png(view))).max(axis=2)
    assert (changed > 0.1).mean() > 0.002  # the zone and the fence are drawn


# ---------------------------------------------------------------- shape geometry

SHAPES = [
    Box((0, 0, 10), (40, 20, 60)),
    Cylinder((10, -5), 15, 0, 80),
    Sphere((5, 5, 50), 30),
    Prism([(0, 0), (40, 0), (40, 10), (10, 10), (10, 40), (0, 40)], 5, 45),  # an L
]


@settings(max_examples=150, deadline=None)
@given(
    shape_index=st.integers(0, len(SHAPES) - 1),
    x=st.floats(-40, 60),
    y=st.floats(-40, 60),
    t=st.floats(0.01, 0.99),
)
def test_vertical_extent_is_what_the_solid_holds_over_that_spot(shape_index, x, y, t):
    shape = SHAPES[shape_index]
    lo, hi = vertical_extent_m(shape, np.array([[x, y]]))
    if math.isnan(lo[0]):
        # Nothing above or below: the vertical line through (x, y) misses the solid.
        z = np.linspace(shape.aabb_min_m[2], shape.aabb_max_m[2], 41)
        assert min(shape.point_distance((x, y, zz)) for zz in z) > 1e-9
    else:
        z = lo[0] + t * (hi[0] - lo[0])
        assert shape.point_distance((x, y, z)) < 1e-6
        assert shape.point_distance((x, y, hi[0] + 0.5)) > 0
        assert shape.point_distance((x, y, lo[0] - 0.5)) > 0


def test_vertical_extent_within_a_corridor_reaches_beside_the_spot():
    tower = Cylinder((0, 0), 5, 0, 100)
    lo, hi = vertical_extent_m(tower, np.array([[20.0, 0.0], [26.0, 0.0]]), within_m=20.0)
    assert hi[0] == 100 and math.isnan(hi[1])


@pytest.mark.parametrize("shape", SHAPES, ids=lambda s: s.kind)
def test_footprints_are_counter_clockwise_and_hold_the_solid(shape):
    from shapely.geometry import Point, Polygon

    outline = Polygon(footprint_xy_m(shape))
    assert outline.is_valid and outline.exterior.is_ccw
    lo, hi = np.asarray(shape.aabb_min_m), np.asarray(shape.aabb_max_m)
    # Within a polygonised circle's sagitta of the true outline.
    assert outline.area == pytest.approx(
        {
            "box": 40 * 20,
            "cylinder": math.pi * 15**2,
            "sphere": math.pi * 30**2,
            "prism": 40 * 10 + 10 * 30,
        }[shape.kind],
        rel=0.01,
    )
    assert outline.contains(Point(*((lo[:2] + hi[:2]) / 2))) or shape.kind == "prism"


def test_resampled_track_keeps_every_vertex_and_its_vertical_legs():
    track = np.array([[0, 0, 0], [0, 0, 50], [300, 400, 80], [300, 400, 0]], dtype=float)
    s, xyz = resample_track(track, samples=50)
    for vertex in track:
        assert np.min(np.linalg.norm(xyz - vertex, axis=1)) < 1e-9
    assert s[0] == 0 and s[-1] == pytest.approx(500.0)
    assert np.all(np.diff(s) >= 0)


def test_a_home_above_the_origin_keeps_relative_altitudes_relative_to_it():
    """The start is the home: a start on a 30 m roof makes every relative altitude 30 m less
    than the height above the origin, and the figure still draws."""
    from mavplan.scenario import parse_scenario

    scenario = parse_scenario(
        "vehicle: {frame: quad, autopilot: px4}\n"
        "origin: {lat: 47.0, lon: 8.0, alt: 400.0}\n"
        "start: {position: [0, 0, 30]}\n"
        "goal: {position: [300, 100, 60]}\n"
        "bounds: {min: [-50, -50, 0], max: [400, 200, 120]}\n"
        "clearance: 5\n"
        "obstacles: [{type: box, min: [100, -20, 0], max: [140, 120, 90]}]\n"
        "mission: {takeoff_altitude: 40}\n"
    )
    planned = plan_mission(scenario)
    view = view_of_planned(planned)
    assert view.home_z_m == 30.0
    for wp, (_, item) in zip(view.waypoints, positioned_items(planned.mission), strict=True):
        assert wp.alt_rel_m == pytest.approx(item.alt_m, abs=1e-3)  # relative frame
        assert wp.alt_amsl_m == pytest.approx(400.0 + wp.position_m[2], abs=1e-3)
        assert wp.alt_rel_m == pytest.approx(wp.position_m[2] - 30.0, abs=1e-3)
    assert figure_png(view)[:8] == b"\x89PNG\r\n\x1a\n"
