"""Real map data (contract section 12): OpenStreetMap files, tolerant GeoJSON, bounds in degrees.

The tests write their own small .osm / .osm.pbf files with pyosmium's writer and GeoJSON with
plain json; positions are made in local metres and converted with ``pyproj.Geod`` (not
mavplan's frame), so a building drawn at x = 100 m is checked at x = 100 m.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pyproj
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

from mavplan import geometry
from mavplan.cli import main
from mavplan.errors import ScenarioError
from mavplan.geometry.obstacles import convex_decomposition, signed_area
from mavplan.pipeline import plan_mission
from mavplan.scenario import load_scenario
from mavplan.scenario.mapdata import length_m
from tests.independent_check import check_files

osmium = pytest.importorskip("osmium")

ORIGIN = (38.7139, -9.1394, 50.0)  # Lisbon, Rossio
GEOD = pyproj.Geod(ellps="WGS84")


def lat_lon(x: float, y: float) -> tuple[float, float]:
    """Local metres -> (lat, lon), the aeqd way: distance and azimuth from the origin."""
    if x == 0 and y == 0:
        return ORIGIN[0], ORIGIN[1]
    lon, lat, _ = GEOD.fwd(ORIGIN[1], ORIGIN[0], math.degrees(math.atan2(x, y)), math.hypot(x, y))
    return lat, lon


def rect(x: float, y: float, w: float, h: float) -> list[tuple[float, float]]:
    return [(x, y), (x + w, y), (x + w, y + h), (x, y + h)]


SCENE = """
name: lisbon
vehicle: {{frame: quad, autopilot: px4}}
origin: {{lat: {lat}, lon: {lon}, alt: {alt}}}
start: {{position: [0, 0, 0]}}
goal: {{position: [300, 0, 20]}}
bounds: {bounds}
clearance: 5
obstacles:
  - {{type: osm, file: {file}{extra}}}
planner: {{seed: 3, step: 20}}
mission: {{takeoff_altitude: 15, end: land, path_tolerance: 2}}
"""


def scene(tmp_path: Path, file: str, bounds: str = "{min: [-50, -150, 0], max: [350, 150, 100]}", **keys) -> Path:
    extra = "".join(f", {k}: {v}" for k, v in keys.items())
    path = tmp_path / "job.yaml"
    lat, lon, alt = ORIGIN
    path.write_text(SCENE.format(lat=lat, lon=lon, alt=alt, bounds=bounds, file=file, extra=extra))
    return path


class OsmFile:
    """A small OpenStreetMap file written with pyosmium (nodes from local metres)."""

    def __init__(self) -> None:
        self.nodes: list = []
        self.ways: list = []
        self.relations: list = []
        self.next_node = 1

    def ring(self, points: list[tuple[float, float]], close: bool = True) -> list[int]:
        ids = []
        for x, y in points:
            lat, lon = lat_lon(x, y)
            self.nodes.append(osmium.osm.mutable.Node(id=self.next_node, location=(lon, lat)))
            ids.append(self.next_node)
            self.next_node += 1
        return [*ids, ids[0]] if close else ids

    def way(self, way_id: int, points, tags: dict, close: bool = True) -> None:
        self.ways.append(osmium.osm.mutable.Way(id=way_id, nodes=self.ring(points, close), tags=tags))

    def multipolygon(self, rel_id: int, outers: list, tags: dict, first_way: int) -> None:
        members = []
        for k, points in enumerate(outers):
            self.ways.append(
                osmium.osm.mutable.Way(id=first_way + k, nodes=self.ring(points), tags={})
            )
            members.append(("w", first_way + k, "outer"))
        self.relations.append(
            osmium.osm.mutable.Relation(
                id=rel_id, members=members, tags={"type": "multipolygon", **tags}
            )
        )

    def write(self, path: Path) -> Path:
        writer = osmium.SimpleWriter(str(path))
        for n in self.nodes:
            writer.add_node(n)
        for w in sorted(self.ways, key=lambda w: w.id):  # sorted by id, as exports are
            writer.add_way(w)
        for r in sorted(self.relations, key=lambda r: r.id):
            writer.add_relation(r)
        writer.close()
        return path


def town() -> OsmFile:
    f = OsmFile()
    f.way(101, rect(100, -60, 40, 30), {"building": "yes", "name": "Teatro", "height": "20 m"})
    f.way(102, rect(100, 20, 40, 30), {"building": "yes", "building:levels": "4", "roof:height": "3"})
    f.way(103, rect(200, -40, 30, 80), {"building:part": "yes", "height": "40'", "min_height": "2"})
    f.multipolygon(
        201,
        [rect(160, 60, 20, 20), rect(160, -90, 20, 20)],
        {"building": "church", "name": "Igreja", "height": "25;28"},
        first_way=900,
    )
    f.way(104, [(0, 100), (50, 100)], {"building": "yes", "height": "9"}, close=False)
    f.way(105, rect(-40, 120, 10, 10), {"highway": "pedestrian", "area": "yes"})
    return f


@pytest.mark.parametrize("suffix", ["osm", "osm.pbf"])
def test_an_osm_file_becomes_prisms_with_heights_names_and_ids(tmp_path, suffix):
    town().write(tmp_path / f"city.{suffix}")
    sc = load_scenario(scene(tmp_path, f"city.{suffix}"))
    labels = sc.obstacle_labels
    prisms = {label: o for label, o in zip(labels, sc.obstacles, strict=True)}
    teatro = prisms[f'obstacles[0] (city.{suffix}) way/101 "Teatro" (prism)']
    assert (teatro.z_min_m, teatro.z_max_m) == (0.0, 20.0) and teatro.name == "Teatro"
    assert teatro.aabb_min_m[:2] == pytest.approx((100, -60), abs=0.01)
    assert teatro.aabb_max_m[:2] == pytest.approx((140, -30), abs=0.01)
    levels = prisms[f"obstacles[0] (city.{suffix}) way/102 (prism)"]
    assert levels.z_max_m == 15.0  # 4 levels x 3 m + 3 m of roof
    part = prisms[f"obstacles[0] (city.{suffix}) way/103 (prism)"]
    assert (part.z_min_m, part.z_max_m) == pytest.approx((2.0, 12.192))  # 40 feet
    church = [o for o, label in zip(sc.obstacles, labels, strict=True) if "relation/201" in label]
    assert len(church) == 2 and all(o.z_max_m == 28.0 for o in church)  # the larger of 25;28
    assert sorted(o.aabb_min_m[1] for o in church) == pytest.approx([-90, 60], abs=0.01)
    # The open way is skipped, counted in one warning; the highway is no building at all.
    assert any(
        "1 feature that is not an area skipped (ways that are not closed: 1)" in w
        for w in sc.warnings
    ), sc.warnings
    assert any("relation/201" in w and "25;28" in w for w in sc.warnings)
    assert len(sc.obstacles) == 5


def test_a_plan_over_an_osm_town_keeps_the_clearance_checked_independently(tmp_path):
    town().write(tmp_path / "city.osm.pbf")
    path = scene(tmp_path, "city.osm.pbf")
    status = main(["plan", str(path), "-o", str(tmp_path / "out")])
    assert status == 0
    report = check_files(path, tmp_path / "out" / "lisbon.plan", tmp_path / "out" / "lisbon.waypoints")
    assert report.problems == []
    assert report.min_clearance_lower_bound_m >= 5.0 - 1e-9


def test_buildings_without_a_height_are_refused_listing_ten_unless_default_height(tmp_path):
    f = OsmFile()
    for k in range(12):
        f.way(300 + k, rect(100 + 12 * (k % 6), -60 + 40 * (k // 6), 8, 8), {"building": "yes"})
    f.write(tmp_path / "bare.osm")
    with pytest.raises(ScenarioError) as caught:
        load_scenario(scene(tmp_path, "bare.osm"))
    message = str(caught.value)
    assert caught.value.exit_status == 2
    assert message.startswith(f"{tmp_path / 'bare.osm'}: way/300: has no usable height")
    assert "12 features in all: way/300, way/301" in message and "way/309 and 2 more" in message
    assert "way/310" not in message and "default_height" in message
    sc = load_scenario(scene(tmp_path, "bare.osm", default_height=9))
    assert len(sc.obstacles) == 12 and {o.z_max_m for o in sc.obstacles} == {9.0}


def test_strict_refuses_what_the_tolerant_reader_skips(tmp_path):
    town().write(tmp_path / "city.osm")
    with pytest.raises(ScenarioError) as caught:
        load_scenario(scene(tmp_path, "city.osm", strict="true"))
    assert "way/104: is a building that is not an area (ways that are not closed)" in str(
        caught.value
    )


def test_a_self_intersecting_building_is_repaired_with_a_warning(tmp_path):
    f = OsmFile()
    bowtie = [(100, -20), (140, 20), (140, -20), (100, 20)]
    f.way(401, bowtie, {"building": "yes", "height": "10", "name": "Laço"})
    f.write(tmp_path / "bow.osm")
    sc = load_scenario(scene(tmp_path, "bow.osm"))
    assert len(sc.obstacles) == 2  # the two triangles of the bow tie
    total = sum(abs(signed_area(o.polygon_xy_m)) for o in sc.obstacles)
    assert total == pytest.approx(800.0, rel=1e-3)
    assert any('repaired (shapely make_valid): way/401 "Laço"' in w for w in sc.warnings)


def test_buildings_wholly_outside_bounds_are_dropped_and_twins_kept_once(tmp_path):
    f = OsmFile()
    f.way(501, rect(100, -20, 20, 20), {"building": "yes", "height": "10"})
    f.way(502, rect(1000, 1000, 20, 20), {"building": "yes", "height": "10"})  # far outside
    f.way(503, rect(100, -20, 20, 20), {"building:part": "yes", "height": "10"})  # a twin
    f.write(tmp_path / "some.osm")
    sc = load_scenario(scene(tmp_path, "some.osm"))
    assert len(sc.obstacles) == 1
    assert any("1 feature wholly outside bounds dropped" in w for w in sc.warnings)
    assert any(
        "1 identical obstacle kept once: obstacles[0] (some.osm) way/503 (prism) is "
        "obstacles[0] (some.osm) way/501 (prism)" in w
        for w in sc.warnings
    )


@pytest.mark.parametrize(
    ("content", "problem"),
    [
        (None, "cannot read"),
        (b"this is not a protocol buffer", "is not OpenStreetMap data"),
        (b"<html><body>404</body></html>", "is not OpenStreetMap data"),
    ],
)
def test_a_missing_or_broken_osm_file_exits_2_naming_it_and_writes_nothing(
    tmp_path, capsys, content, problem
):
    name = "city.osm.pbf" if content is None or content[:1] != b"<" else "city.osm"
    if content is not None:
        (tmp_path / name).write_bytes(content)
    path = scene(tmp_path, name)
    out = tmp_path / "out"
    status = main(["plan", str(path), "-o", str(out)])
    err = capsys.readouterr().err
    assert status == 2
    assert str(tmp_path / name) in err and problem in err, err
    assert not out.exists() or not any(out.iterdir())


# ------------------------------------------------------------------ tolerant GeoJSON


def geojson_scene(tmp_path: Path, features: list, **keys) -> Path:
    (tmp_path / "town.geojson").write_text(
        json.dumps({"type": "FeatureCollection", "features": features})
    )
    path = scene(tmp_path, "town.geojson", **keys)
    path.write_text(path.read_text().replace("type: osm", "type: geojson"))
    return path


def polygon(points, **props) -> dict:
    ring = [[lat_lon(x, y)[1], lat_lon(x, y)[0]] for x, y in points]
    return {
        "type": "Feature",
        "properties": props,
        "geometry": {"type": "Polygon", "coordinates": [[*ring, ring[0]]]},
    }


def test_an_overpass_geojson_export_is_read_as_users_export_it(tmp_path):
    line = {
        "type": "Feature",
        "properties": {"highway": "residential"},
        "geometry": {"type": "LineString", "coordinates": [[-9.14, 38.71], [-9.139, 38.712]]},
    }
    point = {
        "type": "Feature",
        "properties": {"amenity": "bench"},
        "geometry": {"type": "Point", "coordinates": [-9.1393, 38.7139]},
    }
    features = [
        {**polygon(rect(100, -60, 20, 20), building="yes", height="197'"), "id": "way/11"},
        polygon(rect(100, 20, 20, 20), **{"@id": "way/12", "building": "yes"}),
        polygon(rect(200, -20, 20, 20), name="Loja", **{"building:levels": "2", "min_height": "1"}),
        polygon(
            rect(200, 60, 20, 20),
            **{"building:part": "yes", "building:min_level": "2", "height": "32'6\""},
        ),
        line,
        point,
        line,
    ]
    sc = load_scenario(geojson_scene(tmp_path, features, default_height=7))
    a, b, c, d = sc.obstacles
    assert a.z_max_m == pytest.approx(197 * 0.3048)
    assert b.z_max_m == 7.0  # default_height
    assert (c.z_min_m, c.z_max_m) == (1.0, 6.0)  # 2 levels x 3 m above the ground
    assert (d.z_min_m, d.z_max_m) == pytest.approx((6.0, 32 * 0.3048 + 6 * 0.0254))
    skipped = [w for w in sc.warnings if "not an area skipped" in w]
    assert len(skipped) == 1 and "3 features" in skipped[0]
    assert "LineStrings: 2" in skipped[0] and "Points without a radius: 1" in skipped[0]
    assert sc.obstacle_labels[0] == "obstacles[0] (town.geojson) features[0] way/11 (prism)"


def test_a_feature_without_height_is_named_by_its_osm_id_when_it_has_no_name(tmp_path):
    features = [polygon(rect(100, -60, 20, 20), **{"@id": "way/77", "building": "yes"})]
    with pytest.raises(ScenarioError) as caught:
        load_scenario(geojson_scene(tmp_path, features))
    assert "features[0] way/77: has no usable height" in str(caught.value)


@pytest.mark.parametrize(
    ("text", "metres"),
    [
        ("12", 12.0),
        ("12.5", 12.5),
        ("12 m", 12.0),
        ("12m", 12.0),
        ("40'", 12.192),
        ("40 ft", 12.192),
        ("6'6\"", 1.9812),
        ("25;28", 28.0),
        (7, 7.0),
    ],
)
def test_map_heights_are_read_with_their_units(text, metres):
    assert length_m(text)[0] == pytest.approx(metres)


# ------------------------------------------------------------------ bounds


def test_bounds_in_degrees_hold_the_latitude_longitude_box_and_are_reported(tmp_path, capsys):
    town().write(tmp_path / "city.osm")
    s, w = lat_lon(-50, -150)
    n, e = lat_lon(350, 150)
    bounds = f"{{lat: [{s}, {n}], lon: [{w}, {e}], z: [0, 100]}}"
    path = scene(tmp_path, "city.osm", bounds=bounds)
    sc = load_scenario(path)
    (x0, y0, z0), (x1, y1, z1) = sc.bounds.min_m, sc.bounds.max_m
    assert (x0, y0, z0) == pytest.approx((-50, -150, 0), abs=0.5)
    assert (x1, y1, z1) == pytest.approx((350, 150, 100), abs=0.5)
    assert x0 <= -50 + 1e-6 and y0 <= -150 + 1e-6  # the whole degree box is inside
    status = main(["plan", str(path), "-o", str(tmp_path / "out"), "--json"])
    report = json.loads(capsys.readouterr().out)
    assert status == 0
    used = report["bounds"]
    assert used["given_as"] == "degrees"
    assert used["lat"][0] <= s + 1e-7 and used["lat"][1] >= n - 1e-7
    assert used["min_m"] == pytest.approx([x0, y0, 0], abs=1e-3)


def test_auto_bounds_surround_the_route_and_zones_with_the_margin(tmp_path, capsys):
    town().write(tmp_path / "city.osm")
    path = scene(tmp_path, "city.osm", bounds="{auto: true, margin: 60}")
    text = path.read_text().replace(
        "planner:", "no_fly:\n  - {type: circle, center: [150, -200], radius: 20}\nplanner:"
    )
    path.write_text(text)
    sc = load_scenario(path)
    assert sc.bounds.min_m == pytest.approx((-60, -280, 0))
    assert sc.bounds.max_m == pytest.approx((360, 60, 120))
    path.write_text(text.replace("{auto: true, margin: 60}", "auto"))
    sc = load_scenario(path)
    assert sc.bounds.min_m == pytest.approx((-100, -320, 0))
    status = main(["plan", str(path), "-o", str(tmp_path / "out")])
    out = capsys.readouterr().out
    assert status == 0
    assert "bounds            x -100..400, y -320..100, z 0..120 m (lat" in out


@pytest.mark.parametrize(
    ("bounds", "where", "problem"),
    [
        ("{lat: [38.72, 38.71], lon: [-9.15, -9.13]}", "bounds.lat", "low < high"),
        ("{lat: [38.70, 38.72], lon: [-9.15, 200]}", "bounds.lon", "must be <= 180"),
        ("{auto: true, margin: -5}", "bounds.margin", "must be >= 0"),
        ("{auto: true, margin: 5, min: [0, 0, 0]}", "bounds.min", "is not a key"),
        ("{min: [0, 0, 0]}", "bounds.max", "required"),
    ],
)
def test_bad_bounds_forms_are_refused_naming_the_key(tmp_path, bounds, where, problem):
    town().write(tmp_path / "city.osm")
    with pytest.raises(ScenarioError) as caught:
        load_scenario(scene(tmp_path, "city.osm", bounds=bounds))
    message = str(caught.value)
    assert f": {where}: " in message and problem in message, message


# ------------------------------------------------------------------ large footprints


@st.composite
def wavy_rings(draw):
    """Star-shaped rings of 17 to 400 vertices (the GEOS path), radii on a coarse grid."""
    n = draw(st.integers(17, 400))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    angles = np.sort(rng.choice(np.arange(4 * n), size=n, replace=False)) * (np.pi / (2 * n))
    radii = rng.integers(5, 20, size=n).astype(float)
    return [(float(r * math.cos(t)), float(r * math.sin(t))) for r, t in zip(radii, angles, strict=True)]


@settings(max_examples=60, deadline=None, derandomize=True)
@given(ring=wavy_rings())
def test_a_large_footprint_splits_into_convex_pieces_that_tile_it_exactly(ring):
    pieces = convex_decomposition(ring)
    assert all(3 <= len(p) <= 8 and signed_area(p) > 0 for p in pieces)
    for p in pieces:  # convex: every turn to the left
        for a, b, c in zip(p, [*p[1:], p[0]], [*p[2:], *p[:2]], strict=True):
            assert (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]) > 0
    outline = shapely.Polygon(ring)
    union = shapely.union_all([shapely.Polygon(p) for p in pieces])
    assert union.symmetric_difference(outline).area <= 1e-9 * outline.area
    assert sum(signed_area(p) for p in pieces) == pytest.approx(outline.area, rel=1e-9)


def test_a_large_self_intersecting_footprint_is_refused_by_the_geometry():
    ring = [(math.cos(k / 50 * 2 * math.pi) * 10, math.sin(k / 50 * 2 * math.pi) * 10) for k in range(50)]
    ring[10], ring[30] = ring[30], ring[10]
    with pytest.raises(ValueError, match="not simple"):
        geometry.Prism(ring, 0, 10)


def test_a_district_beyond_the_old_vertex_limit_loads(tmp_path):
    f = OsmFile()
    k = 0
    for i in range(25):
        for j in range(30):  # 750 buildings of 32 vertices: 24,000 vertices (> 20,000)
            cx, cy = 60 + 11 * i, -140 + 9.5 * j
            wavy = [
                (cx + (4 if q % 2 else 3.5) * math.cos(q * math.pi / 16), cy + (4 if q % 2 else 3.5) * math.sin(q * math.pi / 16))
                for q in range(32)
            ]
            f.way(10_000 + k, wavy, {"building": "yes", "height": "8"})
            k += 1
    f.write(tmp_path / "district.osm.pbf")
    text = scene(tmp_path, "district.osm.pbf").read_text().replace("[300, 0, 20]", "[340, 0, 30]")
    path = tmp_path / "job.yaml"
    path.write_text(text)
    sc = load_scenario(path)
    assert len(sc.obstacles) == 750
    assert sum(len(o.polygon_xy_m) for o in sc.obstacles) == 24_000
    planned = plan_mission(sc)
    assert planned.check.ok


# ------------------------------------------------------------------ views


def test_the_views_name_buildings_and_their_labels_do_not_overlap(tmp_path):
    pytest.importorskip("matplotlib")
    from mavplan.views.build import view_of_planned
    from mavplan.views.figure import build_png_figure

    f = OsmFile()
    k = 0
    for i in range(6):  # a dense row of named buildings: their labels would overlap
        for j in range(8):
            f.way(
                700 + k,
                rect(110 + 14 * i, -100 + 25 * j, 10, 10),
                {"building": "yes", "height": "60", "name": f"Edifício {k}"},
            )
            k += 1
    f.write(tmp_path / "row.osm")
    path = scene(tmp_path, "row.osm")
    path.write_text(path.read_text().replace("[300, 0, 20]", "[300, 0, 80]"))
    planned = plan_mission(load_scenario(path))
    view = view_of_planned(planned)
    assert {solid.label for solid in view.solids} == {f"Edifício {n}" for n in range(k)}
    fig = build_png_figure(view)
    renderer = fig.canvas.get_renderer()
    top = fig.axes[0]
    texts = [t for t in top.texts if t.get_text().startswith("Edifício")]
    assert 0 < len(texts) < k  # the nearest are drawn; those that would overlap are not
    boxes = [t.get_window_extent(renderer) for t in texts]
    for n, a in enumerate(boxes):
        assert not any(a.overlaps(b) for b in boxes[n + 1 :])
    status = main(["plan", str(path), "-o", str(tmp_path / "out"), "--formats", "geojson,kml"])
    assert status == 0
    doc = json.loads((tmp_path / "out" / "lisbon.geojson").read_text())
    names = {feat["properties"].get("name") for feat in doc["features"]}
    assert "Edifício 0" in names and "Edifício 47" in names
    assert "Edifício 47" in (tmp_path / "out" / "lisbon.kml").read_text(encoding="utf-8")


# ------------------------------------------------------------------ batch


def test_an_osm_file_travels_with_a_batch_task_and_the_worker_reads_no_file(tmp_path, monkeypatch):
    from mavplan.batch import read_manifest
    from mavplan.batch.task import plan_task

    jobs = tmp_path / "jobs"
    jobs.mkdir()
    town().write(jobs / "city.osm.pbf")
    scene(jobs, "city.osm.pbf")
    (jobs / "m.jsonl").write_text(json.dumps({"scenario": "job.yaml"}) + "\n")
    (task,) = read_manifest(jobs / "m.jsonl", ("plan",))
    assert task.attachments["city.osm.pbf"] == (jobs / "city.osm.pbf").read_bytes()
    (jobs / "city.osm.pbf").unlink()
    monkeypatch.chdir(tmp_path)
    record = plan_task(task).record
    assert record["exit"] == 0, record
