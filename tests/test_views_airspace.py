"""What a pilot sees of the airspace: fences and rally points in every view, read back from
the files by independent readers (json + geojson, xml.etree, the PNG's pixels, the page)."""

from __future__ import annotations

import io
import json
import math
import xml.etree.ElementTree as ET
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pyproj import Geod

from mavplan.cli import main
from mavplan.mission.airspace import (
    Airspace,
    FenceCircle,
    FencePolygon,
    FenceReturnPoint,
    RallyPoint,
    fence_circle_from_local,
    fence_polygon_from_local,
    inclusion_polygon_for_bounds,
    rally_point_from_local,
)
from mavplan.outputs import render_outputs, write_files_atomic
from mavplan.pipeline import local_frame, plan_mission
from mavplan.scenario import load_scenario
from mavplan.views.build import airspace_layers, view_of_mission, view_of_planned
from mavplan.views.figure import DPI, build_png_figure, figure_png
from mavplan.views.geojson import geojson_text
from mavplan.views.kml import kml_color, kml_text
from mavplan.views.scene import (
    FENCE_CIRCLE_MAX_ERROR_M,
    FENCE_CIRCLE_MIN_VERTICES,
    STYLES,
    fence_circle_ring_lat_lon,
    polygon_distance_m,
    resample_track,
)
from tests.test_shipped_missions import MISSIONS

KML_NS = {"k": "http://www.opengis.net/kml/2.2"}
AIRSPACE_FIXTURES = Path(__file__).resolve().parent / "fixtures" / "airspace"
WARNING = STYLES["fence_exclusion"].color
GEOD = Geod(ellps="WGS84")
#: The exclusion circle lies this far beside the middle of the track (its edge 60 m from it,
#: inside the profile's 90 m corridor of paper-case-2: 3 clearances of 30 m).
CIRCLE_RADIUS_M = 250.0
CIRCLE_GAP_M = 60.0
EXCLUSION_POLYGON_XY = [(3300, 100), (4000, 100), (4000, 700), (3600, 500)]


@pytest.fixture(scope="module")
def planned():
    # One search (planner.quality fast): the zones below are placed beside that track.
    scenario = load_scenario(MISSIONS / "paper-case-2.yaml")
    return plan_mission(replace(scenario, planner=replace(scenario.planner, quality="fast")))


@pytest.fixture(scope="module")
def with_airspace(planned):
    return planned_with_airspace(planned)


def planned_with_airspace(planned):
    """paper-case-2's planned mission with a fence round the bounds (50 m margin), an
    exclusion circle beside the middle of the track, an exclusion polygon off it, and two
    rally points: what a scene with ``no_fly``, ``geofence`` and ``rally`` will write."""
    scenario = planned.plan.scenario
    frame = local_frame(scenario)
    s, xyz = resample_track(planned.check.flown_m)
    k = len(s) // 2
    along = xyz[k + 5, :2] - xyz[k - 5, :2]
    along /= np.linalg.norm(along)
    centre = xyz[k, :2] + np.array([-along[1], along[0]]) * (CIRCLE_RADIUS_M + CIRCLE_GAP_M)
    inclusion = inclusion_polygon_for_bounds(
        scenario.bounds.min_m[:2], scenario.bounds.max_m[:2], 50
    )
    airspace = Airspace(
        polygons=(
            fence_polygon_from_local(inclusion, frame, inclusion=True),
            fence_polygon_from_local(EXCLUSION_POLYGON_XY, frame, inclusion=False),
        ),
        circles=(fence_circle_from_local(centre, CIRCLE_RADIUS_M, frame, inclusion=False),),
        rally_points=(
            rally_point_from_local((400, -100, 60), frame),
            rally_point_from_local((3900, 3500, 100), frame),
        ),
    )
    return replace(planned, mission=replace(planned.mission, airspace=airspace))


@pytest.fixture(scope="module")
def files(with_airspace, tmp_path_factory) -> dict[str, Path]:
    """The five files ``plan --formats`` writes for it, on disk."""
    out = tmp_path_factory.mktemp("airspace")
    rendered = render_outputs(with_airspace, "fenced", ("plan", "geojson", "kml", "png", "html"))
    written = write_files_atomic(out, rendered)
    return {p.suffix: p for p in written}


def home_alt(planned) -> float:
    return planned.mission.home.alt_amsl_m


def features(path: Path, kind: str) -> list[dict]:
    return [f for f in json.loads(path.read_text())["features"] if f["properties"]["kind"] == kind]


# ---------------------------------------------------------------- GeoJSON


def test_geojson_has_the_fences_as_valid_polygons_and_the_rally_points(with_airspace, files):
    import geojson
    from shapely.geometry import Point, shape

    collection = geojson.loads(files[".geojson"].read_text())
    assert collection.is_valid, collection.errors()
    airspace = with_airspace.mission.airspace
    (inclusion,) = features(files[".geojson"], "inclusion")
    exclusions = features(files[".geojson"], "exclusion")
    assert [(f["properties"]["shape"], f["properties"]["index"]) for f in exclusions] == [
        ("polygon", 1),
        ("circle", 0),
    ]
    for feature in (inclusion, *exclusions):
        polygon = shape(feature["geometry"])
        assert polygon.is_valid and polygon.exterior.is_ccw  # RFC 7946 section 3.1.6
        ring = feature["geometry"]["coordinates"][0]
        assert ring[0] == ring[-1]
        assert "bottom_amsl_m" not in feature["properties"]  # a fence has no heights
    # A polygon's ring is the fence's own vertices (lon, lat), as the vehicle holds them.
    for feature, fence in (
        (inclusion, airspace.polygons[0]),
        (exclusions[0], airspace.polygons[1]),
    ):
        ring = feature["geometry"]["coordinates"][0][:-1]
        assert sorted((lat, lon) for lon, lat in ring) == sorted(fence.vertices_lat_lon_deg)
    zone = shape(exclusions[0]["geometry"])
    centre = np.mean(EXCLUSION_POLYGON_XY, axis=0)
    lat, lon, _ = local_frame(with_airspace.plan.scenario).to_geodetic([[*centre, 0.0]])
    assert zone.contains(Point(float(lon[0]), float(lat[0])))
    # The track stays clear of every exclusion zone drawn.
    track = features(files[".geojson"], "flown_path")[0]
    assert not any(shape(track["geometry"]).intersects(shape(f["geometry"])) for f in exclusions)

    rally = features(files[".geojson"], "rally_point")
    assert [f["properties"]["index"] for f in rally] == [0, 1]
    for feature, point in zip(rally, airspace.rally_points, strict=True):
        lon, lat, alt = feature["geometry"]["coordinates"]
        assert (lat, lon) == pytest.approx((point.lat_deg, point.lon_deg), abs=1e-9)
        assert alt == pytest.approx(home_alt(with_airspace) + point.alt_m, abs=0.01)
        assert feature["properties"]["alt_rel_m"] == pytest.approx(point.alt_m, abs=0.01)


def test_geojson_circle_is_a_fine_polygon_round_the_zone_with_its_radius_kept(with_airspace, files):
    (feature,) = [
        f for f in features(files[".geojson"], "exclusion") if f["properties"]["shape"] == "circle"
    ]
    circle = with_airspace.mission.airspace.circles[0]
    properties = feature["properties"]
    assert properties["radius_m"] == CIRCLE_RADIUS_M
    assert properties["center"] == pytest.approx(circle.center_lat_lon_deg[::-1], abs=1e-9)
    ring = np.array(feature["geometry"]["coordinates"][0][:-1])
    assert properties["vertices"] == len(ring) >= FENCE_CIRCLE_MIN_VERTICES
    lat0, lon0 = circle.center_lat_lon_deg
    _, _, distance = GEOD.inv(
        np.full(len(ring), lon0), np.full(len(ring), lat0), ring[:, 0], ring[:, 1]
    )
    # Circumscribed: the drawn zone holds the whole circle, and is at most 0.25 m larger.
    assert np.all(distance >= CIRCLE_RADIUS_M - 0.02)  # 1e-7 degree rounding: ~1 cm
    assert np.all(distance <= CIRCLE_RADIUS_M + FENCE_CIRCLE_MAX_ERROR_M + 0.02)


# ---------------------------------------------------------------- KML


def test_kml_has_an_airspace_folder_with_styled_zones_and_rally_placemarks(with_airspace, files):
    root = ET.fromstring(files[".kml"].read_bytes())
    styles = {s.get("id"): s for s in root.iter(f"{{{KML_NS['k']}}}Style")}
    folder = next(
        f
        for f in root.iter(f"{{{KML_NS['k']}}}Folder")
        if f.findtext("k:name", namespaces=KML_NS) == "airspace"
    )
    marks = {
        m.findtext("k:name", namespaces=KML_NS): m for m in folder.findall("k:Placemark", KML_NS)
    }
    assert set(marks) == {
        "inclusion polygon [0]",
        "exclusion polygon [1]",
        f"exclusion circle [0], r {CIRCLE_RADIUS_M:.0f} m",
        "rally [0] 60 m above home",
        "rally [1] 100 m above home",
    }

    def style(mark):
        return styles[mark.findtext("k:styleUrl", namespaces=KML_NS).lstrip("#")]

    inclusion = marks["inclusion polygon [0]"]
    assert style(inclusion).findtext("k:PolyStyle/k:fill", namespaces=KML_NS) == "0"
    assert inclusion.findtext(".//k:altitudeMode", namespaces=KML_NS) == "clampToGround"
    for name in ("exclusion polygon [1]", f"exclusion circle [0], r {CIRCLE_RADIUS_M:.0f} m"):
        mark = marks[name]
        assert style(mark).findtext("k:PolyStyle/k:color", namespaces=KML_NS) == kml_color(
            WARNING, 0.35
        )
        assert mark.findtext(".//k:extrude", namespaces=KML_NS) == "1"  # a column: no top
        coords = mark.findtext(".//k:coordinates", namespaces=KML_NS).split()
        assert coords[0] == coords[-1] and len(coords) >= 5
    circle = with_airspace.mission.airspace.circles[0]
    coords = np.array(
        [
            list(map(float, c.split(",")))
            for c in marks[f"exclusion circle [0], r {CIRCLE_RADIUS_M:.0f} m"]
            .findtext(".//k:coordinates", namespaces=KML_NS)
            .split()
        ]
    )
    _, _, distance = GEOD.inv(
        np.full(len(coords), circle.center_lat_lon_deg[1]),
        np.full(len(coords), circle.center_lat_lon_deg[0]),
        coords[:, 0],
        coords[:, 1],
    )
    assert np.all(np.abs(distance - CIRCLE_RADIUS_M) < FENCE_CIRCLE_MAX_ERROR_M + 0.02)
    for i, point in enumerate(with_airspace.mission.airspace.rally_points):
        mark = marks[f"rally [{i}] {point.alt_m:g} m above home"]
        assert mark.findtext("k:Point/k:altitudeMode", namespaces=KML_NS) == "absolute"
        lon, lat, alt = map(
            float, mark.findtext("k:Point/k:coordinates", namespaces=KML_NS).split(",")
        )
        assert (lat, lon) == pytest.approx((point.lat_deg, point.lon_deg), abs=1e-9)
        assert alt == pytest.approx(home_alt(with_airspace) + point.alt_m, abs=0.01)


# ---------------------------------------------------------------- PNG


def pixels_of(fig) -> np.ndarray:
    import matplotlib.image

    stream = io.BytesIO()
    fig.savefig(stream, format="png", dpi=DPI)
    return matplotlib.image.imread(io.BytesIO(stream.getvalue()), format="png")[:, :, :3]


def warning_share(pixels: np.ndarray, ax, xy, half_px: int = 6) -> float:
    """Share of pixels round data point ``xy`` of ``ax`` that are the warning magenta, or a
    tint of it over white (the hatch and the zone's light fill)."""
    col, row_up = ax.transData.transform(xy)
    row = pixels.shape[0] - row_up
    window = pixels[
        int(row) - half_px : int(row) + half_px, int(col) - half_px : int(col) + half_px
    ].reshape(-1, 3)
    rgb = np.array([int(WARNING[i : i + 2], 16) / 255 for i in (1, 3, 5)])
    # A blend white * (1 - a) + warning * a, with a read off the green channel (the warning
    # colour has none), must match the other two channels too.
    a = (1.0 - window[:, 1]) / (1.0 - rgb[1])
    blend = 1.0 - a[:, None] * (1.0 - rgb)
    is_tint = (a > 0.05) & (np.abs(blend - window).max(axis=1) < 0.05)
    return float(is_tint.mean())


def test_png_shows_the_exclusion_zones_in_warning_colour_where_they_are(planned, with_airspace):
    fenced = build_png_figure(view_of_planned(with_airspace))
    bare = build_png_figure(view_of_planned(planned))
    fenced_pixels, bare_pixels = pixels_of(fenced), pixels_of(bare)
    assert fenced_pixels.shape == bare_pixels.shape == (1200, 1800, 3)
    view = view_of_planned(with_airspace)
    circle = next(f for f in view.fences if f.shape == "circle")
    polygon = next(f for f in view.fences if f.shape == "polygon" and not f.inclusion)
    top = fenced.axes[0]
    assert bare.axes[0].get_xlim() == pytest.approx(top.get_xlim(), rel=0.2)
    # Inside each zone, away from its label (which is printed at its centre): hatching.
    centre = circle.outline_xy_m.mean(axis=0)
    for xy in (centre + [0, 0.6 * CIRCLE_RADIUS_M], centre - [0, 0.6 * CIRCLE_RADIUS_M]):
        assert warning_share(fenced_pixels, top, xy) > 0.8, xy
        assert warning_share(bare_pixels, bare.axes[0], xy) == 0
    inside = np.array([3900.0, 250.0])
    assert polygon_distance_m(inside[None], polygon.outline_xy_m)[0] == 0
    assert warning_share(fenced_pixels, top, inside) > 0.8
    # The profile: the circle lies 60 m beside the track, within the 90 m corridor, so a
    # hatched band stands where the track passes it, all the way up.
    s, xyz = resample_track(view.flown.points_m)
    near = polygon_distance_m(xyz[:, :2], circle.outline_xy_m) <= view.corridor_m
    assert near.any() and not (polygon_distance_m(xyz[:, :2], circle.outline_xy_m) == 0).any()
    middle = float(s[np.flatnonzero(near)[near.sum() // 2]])
    profile = fenced.axes[2]
    for height in (0.2, 0.5, 0.8):
        xy = (middle, profile.get_ylim()[0] + height * np.ptp(profile.get_ylim()))
        assert warning_share(fenced_pixels, profile, xy, half_px=8) > 0.05, height
    far = float(s[np.flatnonzero(~near)[0]])  # the takeoff: nowhere near a zone
    assert warning_share(fenced_pixels, profile, (far, profile.get_ylim()[1] * 0.5)) == 0


# ---------------------------------------------------------------- HTML


def test_html_page_has_the_airspace_traces_and_labels(with_airspace, files):
    from mavplan.views.html import build_figure

    page = files[".html"].read_text(encoding="utf-8")
    for text in (
        "inclusion fence (stay inside)",
        "exclusion zones (no-fly)",
        "rally points (altitude)",
        "exclusion circle [0], r 250 m",
        "exclusion polygon [1]",
        "rally [1] 100 m above home",
        "exclusion zones within 90 m",
    ):
        assert text in page, text
    data = build_figure(view_of_planned(with_airspace)).data
    by_group: dict[str, list] = {}
    for trace in data:
        by_group.setdefault(trace.legendgroup, []).append(trace)
    # Each exclusion zone: a hatched area (top view), an outline and walls (3D).
    assert (
        sorted(t.type for t in by_group["fence_exclusion"])
        == ["mesh3d"] * 2 + ["scatter"] * 2 + ["scatter3d"] * 2
    )
    hatched = [t for t in by_group["fence_exclusion"] if t.type == "scatter"]
    assert all(t.fill == "toself" and t.fillpattern.fgcolor == WARNING for t in hatched)
    assert [t.line.dash for t in by_group["fence_inclusion"] if t.type == "scatter"] == ["dash"]
    rally = [t for t in by_group["rally"] if t.type == "scatter"]
    assert len(rally) == 1 and len(rally[0].x) == 2
    assert sum(t.showlegend is not False for t in by_group["fence_exclusion"]) == 1
    assert "fence_near" in by_group  # the profile's band beside the track


# ---------------------------------------------------------------- no airspace, same files


def test_a_mission_without_airspace_draws_what_it_drew_before(planned, with_airspace):
    bare = view_of_planned(planned)
    assert bare.fences == () and bare.airspace_points == ()
    kinds = {f["properties"]["kind"] for f in json.loads(geojson_text(bare))["features"]}
    assert kinds == {"flown_path", "waypoint", "obstacle", "bounds"}
    root = ET.fromstring(kml_text(bare).encode("utf-8"))
    folders = [
        f.findtext("k:name", namespaces=KML_NS) for f in root.iter(f"{{{KML_NS['k']}}}Folder")
    ]
    assert folders == ["mission items", "obstacles"]
    # The airspace adds its layers and nothing else: without them, the same bytes.
    stripped = replace(view_of_planned(with_airspace), fences=(), airspace_points=())
    assert geojson_text(stripped) == geojson_text(bare)
    assert kml_text(stripped) == kml_text(bare)
    assert figure_png(stripped) == figure_png(bare)


def test_the_same_airspace_gives_the_same_files_byte_for_byte(with_airspace):
    formats = ("geojson", "kml", "png", "html")
    assert render_outputs(with_airspace, "a", formats) == render_outputs(
        with_airspace, "a", formats
    )


# ---------------------------------------------------------------- mavplan show


def run_json(capsys, *argv: str) -> tuple[int, dict]:
    status = main([*argv, "--json"])
    return status, json.loads(capsys.readouterr().out)


def test_show_draws_the_fence_and_rally_points_of_a_qgroundcontrol_plan(tmp_path, capsys):
    """QGroundControl's own layout: an inclusion polygon and circle, a breach return point,
    rally points in the relative and the AMSL frame."""
    source = AIRSPACE_FIXTURES / "qgc_written.plan"
    for suffix in (".png", ".html", ".kml", ".geojson"):
        status, summary = run_json(capsys, "show", str(source), "-o", str(tmp_path / f"v{suffix}"))
        assert status == 0, summary
    geo = tmp_path / "v.geojson"
    assert [f["properties"]["shape"] for f in features(geo, "inclusion")] == ["polygon", "circle"]
    assert features(geo, "exclusion") == []
    (circle,) = [f for f in features(geo, "inclusion") if f["properties"]["shape"] == "circle"]
    assert circle["properties"]["radius_m"] == 319.85
    ring = np.array(circle["geometry"]["coordinates"][0][:-1])
    lon0, lat0 = circle["properties"]["center"]
    _, _, distance = GEOD.inv(
        np.full(len(ring), lon0), np.full(len(ring), lat0), ring[:, 0], ring[:, 1]
    )
    # Inscribed: everything inside the drawn fence is inside the circle.
    assert np.all(distance <= 319.85 + 0.02) and np.all(
        distance >= 319.85 - FENCE_CIRCLE_MAX_ERROR_M - 0.02
    )
    home = 487.989
    rally = features(geo, "rally_point")
    assert [f["geometry"]["coordinates"][2] for f in rally] == pytest.approx(
        [home + 50, 510.5], abs=0.01
    )
    assert [f["properties"]["alt_given"] for f in rally] == ["above home", "AMSL"]
    (back,) = features(geo, "fence_return_point")
    assert back["geometry"]["coordinates"] == pytest.approx([8.545, 47.397, home + 40], abs=0.01)
    kml = ET.fromstring((tmp_path / "v.kml").read_bytes())
    names = [
        m.findtext("k:name", namespaces=KML_NS) for m in kml.iter(f"{{{KML_NS['k']}}}Placemark")
    ]
    assert "fence return point 40 m above home" in names
    assert "rally [1] 510.5 m AMSL (22.5 m above home)" in names
    page = (tmp_path / "v.html").read_text(encoding="utf-8")
    assert "inclusion fence (stay inside)" in page and "fence return point" in page


def test_show_of_a_written_plan_draws_the_zones_the_planned_view_drew(
    with_airspace, files, tmp_path, capsys
):
    """The .plan carries the airspace: drawn from the file alone, the zones are the same."""
    out = tmp_path / "shown.geojson"
    status, _ = run_json(capsys, "show", str(files[".plan"]), "-o", str(out))
    assert status == 0
    for kind in ("inclusion", "exclusion", "rally_point"):
        shown = [(f["geometry"], f["properties"]["name"]) for f in features(out, kind)]
        planned_view = [
            (f["geometry"], f["properties"]["name"]) for f in features(files[".geojson"], kind)
        ]
        assert shown == planned_view, kind


def test_show_says_how_it_draws_rally_points_above_terrain():
    mission = replace(
        _qgc_mission(),
        airspace=Airspace(rally_points=(RallyPoint(47.3976, 8.5509, 30.0, 10),)),
    )
    view = view_of_mission(mission, "terrain.plan")
    assert "rally altitudes above terrain are drawn as heights above home" in view.notes
    (point,) = view.airspace_points
    assert point.alt_rel_m == pytest.approx(30.0) and point.alt_note == "above terrain"


def _qgc_mission():
    from mavplan.mission.files import read_mission_file

    return read_mission_file(AIRSPACE_FIXTURES / "qgc_written.plan")


# ---------------------------------------------------------------- layers and geometry


def test_zones_are_labelled_by_index_and_by_the_scene_name_when_known():
    from mavplan.geodesy import LocalFrame

    frame = LocalFrame(47.0, 8.0, 400.0)
    airspace = Airspace(
        polygons=(FencePolygon(((47.001, 8.0), (47.001, 8.001), (47.002, 8.0)), False),),
        circles=(FenceCircle((47.0, 8.002), 40.0, False), FenceCircle((47.0, 8.0), 900.0, True)),
        breach_return=FenceReturnPoint(47.0, 8.0, 25.0),
    )
    fences, points, notes = airspace_layers(airspace, frame, 400.0, {("circle", 0): "helipad"})
    assert [f.label for f in fences] == [
        "exclusion polygon [0]",
        "exclusion circle [0] helipad, r 40 m",
        "inclusion circle [1], r 900 m",
    ]
    assert fences[1].name == "helipad" and fences[0].name is None
    assert [p.label for p in points] == ["fence return point 25 m above home"]
    assert notes == ()
    assert points[0].position_m == pytest.approx([0, 0, 25.0], abs=1e-6)
    assert airspace_layers(Airspace(), frame, 400.0) == ((), (), ())


@settings(max_examples=60, deadline=None)
@given(
    lat=st.floats(-70, 70),
    lon=st.floats(-179, 179),
    radius_m=st.floats(1.0, 50_000.0),
    inclusion=st.booleans(),
)
def test_a_fence_circle_polygon_errs_on_the_safe_side_within_the_tolerance(
    lat, lon, radius_m, inclusion
):
    ring = fence_circle_ring_lat_lon((lat, lon), radius_m, inclusion=inclusion)
    n = len(ring)
    assert n >= FENCE_CIRCLE_MIN_VERTICES
    _, _, distance = GEOD.inv(np.full(n, lon), np.full(n, lat), ring[:, 1], ring[:, 0])
    tolerance = max(FENCE_CIRCLE_MAX_ERROR_M, radius_m * (1 / math.cos(math.pi / n) - 1)) + 1e-6
    if inclusion:  # vertices on the circle, edges inside it
        assert np.allclose(distance, radius_m, rtol=0, atol=1e-6)
    else:  # edges tangent to the circle, vertices outside it by at most the tolerance
        assert np.all(distance >= radius_m - 1e-6)
        assert np.all(distance <= radius_m + tolerance)
    if n < 1024:
        assert radius_m * (1 / math.cos(math.pi / n) - 1) <= FENCE_CIRCLE_MAX_ERROR_M + 1e-12


def test_the_figures_warn_of_a_track_that_breaks_its_fence(planned, with_airspace):
    assert not [n for n in view_of_planned(with_airspace).notes if n.startswith("fence:")]
    frame = local_frame(planned.plan.scenario)
    flown = planned.check.flown_m
    # A zone round the middle of the third leg, and an inclusion fence that leaves out the goal.
    middle = (flown[2, :2] + flown[3, :2]) / 2
    airspace = Airspace(
        polygons=(
            fence_polygon_from_local(
                [(-100, -100), (3000, -100), (-100, 3000)], frame, inclusion=True
            ),
        ),
        circles=(fence_circle_from_local(middle, 100.0, frame, inclusion=False),),
    )
    broken = replace(planned, mission=replace(planned.mission, airspace=airspace))
    view = view_of_planned(broken)
    seq = {tuple(np.round(w.position_m[:2], 3)): w.seq for w in view.waypoints}
    to_third = seq[tuple(np.round(flown[3, :2], 3))]
    fence_notes = [n for n in view.notes if n.startswith("fence:")]
    assert fence_notes[0].startswith(
        "fence: the track leaves inclusion polygon [0] (on the way to item"
    )
    assert (
        fence_notes[1]
        == f"fence: the track enters exclusion circle [0], r 100 m (on the way to item {to_third})"
    )
    assert len(fence_notes) == 2
    assert "enters exclusion circle [0]" in json.dumps(build_figure_title(view))


def build_figure_title(view) -> str:
    from mavplan.views.html import build_figure

    return build_figure(view).layout.title.text


def test_show_draws_a_qgroundcontrol_exclusion_fence_in_warning_colour(tmp_path, capsys):
    """The same QGroundControl file with its zones turned into exclusions ("inclusion": false,
    as QGC writes an exclusion): hatched where they are, in the file written by ``show``."""
    from mavplan.mission.files import read_mission_file

    plan = json.loads((AIRSPACE_FIXTURES / "qgc_written.plan").read_text())
    for zone in plan["geoFence"]["polygons"] + plan["geoFence"]["circles"]:
        zone["inclusion"] = False
    source = tmp_path / "exclusions.plan"
    source.write_text(json.dumps(plan, indent=4))
    out = tmp_path / "exclusions.png"
    status, summary = run_json(capsys, "show", str(source), "-o", str(out))
    assert status == 0, summary
    view = view_of_mission(read_mission_file(source), source.name)
    assert out.read_bytes() == figure_png(view)  # so the figure's axes locate its pixels
    fig = build_png_figure(view)
    pixels = pixels_of(fig)
    circle = next(f for f in view.fences if f.shape == "circle")
    assert not circle.inclusion and circle.radius_m == 319.85
    centre = circle.outline_xy_m.mean(axis=0)
    for dy in (0.6, -0.6):
        assert warning_share(pixels, fig.axes[0], centre + [0, dy * 319.85]) > 0.8, dy
    # Home stands inside the circle: the figure says the track enters it.
    assert any(n.startswith("fence: the track enters exclusion circle [0]") for n in view.notes)


def test_the_scene_names_its_zones_by_their_shapes_whatever_the_order(with_airspace):
    from types import SimpleNamespace

    from mavplan.views.build import scene_zone_names

    circle_xy = np.asarray(
        local_frame(with_airspace.plan.scenario).to_enu(
            *with_airspace.mission.airspace.circles[0].center_lat_lon_deg, 80.0
        )
    )[0, :2]
    zones = (
        SimpleNamespace(
            kind="circle", name="elsewhere", center_xy_m=tuple(circle_xy), radius_m=90.0
        ),
        SimpleNamespace(kind="polygon", name="school", polygon_xy_m=tuple(EXCLUSION_POLYGON_XY)),
        SimpleNamespace(
            kind="circle", name="helipad", center_xy_m=tuple(circle_xy), radius_m=250.0
        ),
        SimpleNamespace(kind="polygon", name=None, polygon_xy_m=((0, 0), (1, 0), (0, 1))),
    )
    frame = local_frame(with_airspace.plan.scenario)
    names = scene_zone_names(zones, with_airspace.mission.airspace, frame)
    assert names == {("polygon", 1): "school", ("circle", 0): "helipad"}
    fences, _, _ = airspace_layers(with_airspace.mission.airspace, frame, 80.0, names)
    assert [f.label for f in fences if not f.inclusion] == [
        "exclusion polygon [1] school",
        "exclusion circle [0] helipad, r 250 m",
    ]
    # A zone moved by 10 cm is not the fence any more: no name rather than a wrong one.
    moved = (replace_ns(zones[2], center_xy_m=tuple(circle_xy + [0.1, 0])),)
    assert scene_zone_names(moved, with_airspace.mission.airspace, frame) == {}


def replace_ns(ns, **changes):
    from types import SimpleNamespace

    return SimpleNamespace(**{**vars(ns), **changes})


@pytest.mark.skipif(
    not (MISSIONS / "hospital-nofly.yaml").exists(),
    reason="the no_fly scene lands with the nofly branch",
)
def test_a_shipped_no_fly_scene_draws_its_named_zones_everywhere(tmp_path):
    planned = plan_mission(load_scenario(MISSIONS / "hospital-nofly.yaml"))
    view = view_of_planned(planned)
    labels = [f.label for f in view.fences]
    assert "exclusion circle [0] helipad, r 90 m" in labels
    assert any(
        label.startswith("exclusion polygon [") and label.endswith(" school") for label in labels
    )
    assert [p.kind for p in view.airspace_points] == ["rally", "rally"]
    assert not [n for n in view.notes if n.startswith("fence:")]  # the planner kept clear
    written = write_files_atomic(tmp_path, render_outputs(planned, "h", ("geojson", "kml")))
    data = json.loads(written[0].read_text())
    names = {
        f["properties"].get("zone_name")
        for f in data["features"]
        if f["properties"]["kind"] == "exclusion"
    }
    assert names == {"helipad", "school"}
    assert "exclusion circle [0] helipad, r 90 m" in written[1].read_text()
