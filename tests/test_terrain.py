"""Terrain (contract section 12): a DEM as the ground, heights above it, terrain-frame missions.

The DEMs are written here with rasterio (a synthetic hill: tests/dem_files.py); the written
missions are checked against the DEM with rasterio's own sampling and pyproj's geodesics, not
with mavplan's reader or geometry.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mavplan.errors import ScenarioError
from mavplan.geometry import Bounds, Box, HeightField, World
from mavplan.scenario import load_scenario

from .dem_files import ORIGIN_LAT, ORIGIN_LON, hill_amsl_m, write_geotiff, write_hgt
from .independent_check import Aeqd, read_waypoints

rasterio = pytest.importorskip("rasterio")
REPO = Path(__file__).resolve().parents[1]


# --------------------------------------------------------------------------- the height field


def _field(seed: int, ny: int = 9, nx: int = 11, cell: float = 3.0) -> HeightField:
    rng = np.random.default_rng(seed)
    return HeightField(-7.0, 4.0, cell, rng.uniform(0.0, 12.0, (ny, nx)))


def _dense_distance(field: HeightField, a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    """(sampled distance, its spacing): the ground surface and the segment both sampled
    densely; 0 when a sample of the segment is under the surface."""
    n_s = 160
    xs = np.linspace(field.x0_m, field.x1_m, n_s)
    ys = np.linspace(field.y0_m, field.y1_m, n_s)
    gx, gy = np.meshgrid(xs, ys)
    gz = field.heights_at(gx, gy)
    surface = np.column_stack((gx.ravel(), gy.ravel(), gz.ravel()))
    t = np.linspace(0.0, 1.0, 120)[:, None]
    seg = a + t * (b - a)
    under = seg[:, 2] <= field.heights_at(seg[:, 0], seg[:, 1])
    if under.any():
        return 0.0, 0.0
    d = np.min(np.linalg.norm(surface[None, :, :] - seg[:, None, :], axis=2))
    # The samples' spacing bounds how far the sampled minimum can be above the true one.
    slope = np.max(np.abs(np.diff(field.heights_m, axis=0))) / field.cell_m
    spacing = math.hypot(xs[1] - xs[0], ys[1] - ys[0]) * math.hypot(1.0, slope)
    spacing += np.linalg.norm(b - a) / 119
    return float(d), float(spacing)


_coord = st.floats(0.0, 1.0)


@settings(max_examples=40, deadline=None, derandomize=True)
@given(
    seed=st.integers(0, 5),
    u=st.tuples(_coord, _coord, st.floats(2.0, 20.0), _coord, _coord, st.floats(2.0, 20.0)),
)
def test_the_exact_ground_distance_agrees_with_dense_sampling(seed, u):
    field = _field(seed)
    w, h = field.x1_m - field.x0_m, field.y1_m - field.y0_m
    a = np.array([field.x0_m + u[0] * w, field.y0_m + u[1] * h, u[2]])
    b = np.array([field.x0_m + u[3] * w, field.y0_m + u[4] * h, u[5]])
    exact = float(field.segments_distance(a[None], (b - a)[None])[0])
    dense, spacing = _dense_distance(field, a, b)
    assert exact <= dense + 1e-9  # the true minimum is never above a sampled distance
    assert exact >= dense - spacing - 1e-9
    for clearance in (0.5, 2.0, 5.0):
        free = bool(field.segments_free(a[None], b[None], clearance)[0])
        if dense - spacing >= clearance + 1e-9:
            assert free
        if dense < clearance:
            assert not free


@settings(max_examples=30, deadline=None, derandomize=True)
@given(
    seed=st.integers(0, 5),
    u=st.tuples(_coord, _coord, st.floats(2.0, 20.0), _coord, _coord, st.floats(2.0, 20.0)),
    clearance=st.sampled_from([0.5, 2.0, 4.0]),
)
def test_a_world_with_ground_answers_as_dense_sampling_of_the_ground_does(seed, u, clearance):
    field = _field(seed)
    w, h = field.x1_m - field.x0_m, field.y1_m - field.y0_m
    a = np.array([field.x0_m + u[0] * w, field.y0_m + u[1] * h, u[2]])
    b = np.array([field.x0_m + u[3] * w, field.y0_m + u[4] * h, u[5]])
    world = World(
        Bounds((field.x0_m, field.y0_m, -5), (field.x1_m, field.y1_m, 30)), [], clearance, field
    )
    dense, spacing = _dense_distance(field, a, b)
    free = world.segment_free(a, b)
    assert free == bool(world.segments_free(a[None], b[None])[0])
    if dense - spacing >= clearance + 1e-9:
        assert free
    if dense < clearance:
        assert not free
    assert world.segment_clearance(a, b) <= dense + 1e-9
    assert world.segment_clearance(a, b) >= dense - spacing - 1e-9


def test_the_ground_is_the_upper_triangulation_never_below_the_bilinear_patch():
    field = _field(3)
    h = field.heights_m
    rng = np.random.default_rng(0)
    x = rng.uniform(field.x0_m, field.x1_m, 2000)
    y = rng.uniform(field.y0_m, field.y1_m, 2000)
    u = (x - field.x0_m) / field.cell_m
    v = (y - field.y0_m) / field.cell_m
    i, j = np.minimum(u.astype(int), h.shape[1] - 2), np.minimum(v.astype(int), h.shape[0] - 2)
    fu, fv = u - i, v - j
    bilinear = (
        h[j, i] * (1 - fu) * (1 - fv)
        + h[j, i + 1] * fu * (1 - fv)
        + h[j + 1, i] * (1 - fu) * fv
        + h[j + 1, i + 1] * fu * fv
    )
    ground = field.heights_at(x, y)
    assert np.all(ground >= bilinear - 1e-9)
    assert np.all(
        ground - bilinear
        <= np.abs(h[j, i] + h[j + 1, i + 1] - h[j, i + 1] - h[j + 1, i]) / 4 + 1e-9
    )
    nodes_x = field.x0_m + np.arange(h.shape[1]) * field.cell_m
    nodes_y = field.y0_m + np.arange(h.shape[0]) * field.cell_m
    gx, gy = np.meshgrid(nodes_x, nodes_y)
    np.testing.assert_allclose(field.heights_at(gx, gy), h, atol=1e-9)


@settings(max_examples=30, deadline=None, derandomize=True)
@given(u=st.tuples(_coord, _coord, st.floats(0.0, 30.0), _coord, _coord, st.floats(0.0, 30.0)))
def test_height_above_ground_along_a_leg_is_exact_at_its_extremes(u):
    field = _field(1)
    w, h = field.x1_m - field.x0_m, field.y1_m - field.y0_m
    a = np.array([field.x0_m + u[0] * w, field.y0_m + u[1] * h, u[2]])
    b = np.array([field.x0_m + u[3] * w, field.y0_m + u[4] * h, u[5]])
    lo, hi = field.agl_range_along(a, b)
    t = np.linspace(0.0, 1.0, 5001)[:, None]
    p = a + t * (b - a)
    agl = p[:, 2] - field.heights_at(p[:, 0], p[:, 1])
    assert lo <= agl.min() + 1e-9 and hi >= agl.max() - 1e-9
    slack = 2 * np.max(np.abs(np.diff(field.heights_m))) * np.linalg.norm(b - a) / 5000 + 1e-9
    assert lo >= agl.min() - slack and hi <= agl.max() + slack


def test_a_world_keeps_the_clearance_from_the_ground_and_under_its_ceiling():
    heights = np.zeros((5, 5))
    heights[2, 2] = 40.0  # a peak at (20, 20), flat ground round it
    field = HeightField(0.0, 0.0, 10.0, heights)
    bounds = Bounds((0, 0, -10), (40, 40, 200))
    world = World(bounds, [], 5.0, ground=field)
    assert not world.segment_free((0, 20, 30), (40, 20, 30))  # through the peak (z 40)
    assert world.segment_free((0, 20, 50), (40, 20, 50))
    assert world.segment_clearance((0, 20, 50), (40, 20, 50)) == pytest.approx(10.0)
    assert not world.point_free((20, 20, 43))
    assert world.point_free((20, 20, 45.5))
    capped = World(bounds, [], 5.0, ground=field, ceiling_agl_m=20.0)
    assert not capped.segment_free((1, 1, 30), (39, 1, 30))  # 30 m above flat ground
    assert capped.segment_free((2, 2, 10), (38, 3, 10))
    assert capped.segment_free((20, 0, 50), (20, 20, 50)) is False  # 50 m over the flat end
    assert capped.point_free((20, 20, 55)) and not capped.point_free((20, 20, 61))
    assert capped.without_ground().segment_free((1, 1, 30), (39, 1, 30))
    boxed = World(bounds, [Box((30, 30, 0), (40, 40, 60))], 5.0, ground=field)
    assert not boxed.segment_free((28, 0, 70), (28, 40, 50))  # near the box, far above ground
    assert boxed.with_clearance(1.0).ground is field


def test_ground_range_under_a_footprint_spans_its_lowest_and_highest_ground():
    field = _field(2)
    poly = [(-4.0, 6.0), (10.0, 6.0), (10.0, 20.0), (-4.0, 20.0)]
    lo, hi = field.range_under(poly)
    xs, ys = np.meshgrid(np.linspace(-4, 10, 200), np.linspace(6, 20, 200))
    g = field.heights_at(xs, ys)
    assert lo <= g.min() + 1e-9 and hi >= g.max() - 1e-9


# --------------------------------------------------------------------------- DEM files


@pytest.fixture(scope="module")
def dems(tmp_path_factory):
    folder = tmp_path_factory.mktemp("dem")
    out = {
        "wgs84": write_geotiff(folder / "hill-4326.tif"),
        "utm": write_geotiff(folder / "hill-utm.tif", crs="EPSG:32629", res=2.0),
        # Portugal's own transverse Mercator (ETRS89 / PT-TM06): not UTM, not degrees.
        "pttm": write_geotiff(folder / "hill-pttm.tif", crs="EPSG:3763", res=2.5),
        "small": write_geotiff(
            folder / "small.tif", east=ORIGIN_LON + 0.002, north=ORIGIN_LAT + 0.008
        ),
        "plain": write_geotiff(folder / "plain.tif", georeferenced=False),
        "holes": write_geotiff(
            folder / "holes.tif",
            nodata_box=(
                ORIGIN_LON + 0.0040,
                ORIGIN_LAT + 0.0040,
                ORIGIN_LON + 0.0050,
                ORIGIN_LAT + 0.0050,
            ),
        ),
    }
    hgt_folder = folder / "srtm"
    hgt_folder.mkdir()
    out["hgt"] = write_hgt(hgt_folder)
    bad = folder / "broken.tif"
    bad.write_bytes(b"II*\x00 this is not a tiff")
    out["broken"] = bad
    return out


def _scenario(folder: Path, dem: Path, **overrides) -> Path:
    sc = {
        "name": "hill",
        "vehicle": {"frame": "quad", "autopilot": "ardupilot"},
        "origin": {"lat": ORIGIN_LAT, "lon": ORIGIN_LON},
        "terrain": {"file": str(dem)},
        "start": {"position": [0, 0], "agl": 0},
        "goal": {"position": [400, 400], "agl": 15},
        "bounds": {"min": [-100, -100, -20], "max": [500, 500, 200]},
        "clearance": 10,
        "mission": {"takeoff_altitude": 15},
        "planner": {"seed": 3, "timeout": 300},  # no test depends on the machine's speed
    }
    for key, value in overrides.items():
        if value is None:
            sc.pop(key, None)
        elif isinstance(value, dict) and isinstance(sc.get(key), dict):
            sc[key] = {**sc[key], **value}
        else:
            sc[key] = value
    path = folder / "hill.json"
    path.write_text(json.dumps(sc))
    return path


def test_the_origin_altitude_defaults_to_the_ground_and_agl_points_stand_on_it(dems, tmp_path):
    s = load_scenario(_scenario(tmp_path, dems["wgs84"]))
    assert s.origin.alt_amsl_m == pytest.approx(
        float(hill_amsl_m(ORIGIN_LAT, ORIGIN_LON)), abs=0.05
    )
    assert s.start.position_m[2] == pytest.approx(0.0, abs=0.05)
    goal = s.goal.position_m
    frame = Aeqd(ORIGIN_LAT, ORIGIN_LON, s.origin.alt_amsl_m)
    lat, lon, _ = frame.geodetic((goal[0], goal[1], 0.0))
    expected = float(hill_amsl_m(lat, lon)) - s.origin.alt_amsl_m + 15
    assert goal[2] == pytest.approx(expected, abs=0.1)


@pytest.mark.parametrize("kind", ["utm", "pttm", "hgt"])
def test_a_dem_in_another_crs_or_an_srtm_tile_gives_the_same_ground(dems, tmp_path, kind):
    ref = load_scenario(_scenario(tmp_path, dems["wgs84"]))
    other = load_scenario(_scenario(tmp_path, dems[kind]))
    rng = np.random.default_rng(1)
    x = rng.uniform(-100, 500, 200)
    y = rng.uniform(-100, 500, 200)
    # Resolutions differ (2 m, 2.5 m; the .hgt tile is 1 arc-second and rounded to metres).
    tol = 1.5 if kind == "hgt" else 0.6
    np.testing.assert_allclose(other.terrain.ground_z(x, y), ref.terrain.ground_z(x, y), atol=tol)


def test_only_the_window_around_the_bounds_is_read(dems, tmp_path):
    s = load_scenario(_scenario(tmp_path, dems["hgt"]))
    field = s.terrain.field
    # A 3601 x 3601 tile, and the grid is only the bounds (600 m) plus the clearance.
    assert field.heights_m.shape[0] * field.heights_m.shape[1] < 30_000
    assert field.x0_m >= -112 and field.x1_m <= 511 + s.terrain.resolution_m


@pytest.mark.parametrize(
    ("dem", "says"),
    [
        ("small", "does not cover the bounds (widened by the clearance): the east side missing"),
        ("plain", "has no georeference"),
        ("broken", "cannot read"),
    ],
)
def test_a_bad_dem_is_refused_naming_the_file_and_the_problem(dems, tmp_path, dem, says):
    with pytest.raises(ScenarioError) as caught:
        load_scenario(_scenario(tmp_path, dems[dem]))
    message = str(caught.value)
    assert "terrain.file" in message and says in message and dems[dem].name in message


def test_a_point_over_nodata_is_refused_and_the_route_goes_round_it(dems, tmp_path):
    with pytest.raises(ScenarioError, match="no data under this point"):
        load_scenario(_scenario(tmp_path, dems["holes"], goal={"position": [350, 500], "agl": 15}))
    s = load_scenario(_scenario(tmp_path, dems["holes"]))
    assert 0 < s.terrain.nodata_fraction < 0.2
    assert not s.world().segment_free((300, 450, 100), (450, 600, 100))  # the hole is a wall


def test_agl_and_ceiling_agl_without_terrain_are_refused(tmp_path):
    path = REPO / "missions" / "paper-case-1.yaml"
    text = path.read_text().replace("clearance:", "ceiling_agl: 120\nclearance:")
    with pytest.raises(ScenarioError, match="ceiling_agl: needs terrain"):
        from mavplan.scenario import parse_scenario

        parse_scenario(text, "x.yaml")


def _plan(scenario: Path, out: Path, *extra: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [
            sys.executable,
            "-m",
            "mavplan.cli",
            "plan",
            str(scenario),
            "-o",
            str(out),
            "--json",
            *extra,
        ],
        capture_output=True,
        text=True,
        cwd=REPO,
        env={"PYTHONPATH": str(REPO), "PATH": "/usr/bin:/bin"},
        timeout=300,
    )


def _dem_tolerance_m(dem: Path) -> float:
    """How far rasterio's nearest-pixel value may lie above any smooth reading of the DEM
    between pixel centres: the largest rise within a 2 x 2 block of pixels."""
    with rasterio.open(dem) as ds:
        v = ds.read(1).astype(float)
    blocks = np.stack([v[:-1, :-1], v[1:, :-1], v[:-1, 1:], v[1:, 1:]])
    return float(np.max(blocks.max(axis=0) - blocks.min(axis=0)))


def _legs_above_dem_m(waypoints: Path, dem: Path, frame_kind: str = "relative") -> np.ndarray:
    """Height above the DEM (rasterio's sample) of every flown leg sampled every 0.5 m,
    from the written file, leaving out the takeoff column."""
    home, items = read_waypoints(waypoints)
    frame = Aeqd(home.lat, home.lon, home.alt)
    with rasterio.open(dem) as ds:
        import pyproj

        to_dem = pyproj.Transformer.from_crs("EPSG:4326", ds.crs, always_xy=True)

        def dem_at(points):
            geo = [frame.geodetic(p) for p in points]
            xs, ys = to_dem.transform([g[1] for g in geo], [g[0] for g in geo])
            return np.array([v[0] for v in ds.sample(zip(xs, ys, strict=True))], dtype=float)

        nav = [i for i in items if i.command in (16, 21)]
        local = []
        for item in nav:
            p = frame(item.lat, item.lon, home.alt)
            if item.frame in (3, 6):
                p[2] = item.alt
            elif item.frame in (10, 11):
                p[2] = dem_at([p])[0] - home.alt + item.alt
            local.append(p)
        heights = []
        for a, b in zip(local[:-1], local[1:], strict=True):
            n = max(2, math.ceil(np.linalg.norm(b - a) / 0.5))
            pts = a + np.linspace(0, 1, n)[:, None] * (b - a)
            heights.append(pts[:, 2] + home.alt - dem_at(pts))
        return np.concatenate(heights)


def test_written_relative_altitudes_keep_the_clearance_above_the_dem_along_every_leg(
    dems, tmp_path
):
    dem = dems["utm"]
    scenario = _scenario(tmp_path, dem, goal={"position": [420, 380], "agl": 12})
    done = _plan(scenario, tmp_path / "out")
    assert done.returncode == 0, done.stderr
    report = json.loads(done.stdout)
    above = _legs_above_dem_m(tmp_path / "out" / "hill.waypoints", dem)
    tol = _dem_tolerance_m(dem)
    assert tol < 2.0
    assert above.min() >= 10 - tol
    # The route does run close to the hill: the check is not vacuous.
    assert above.min() <= 10 + 5
    agl = report["height_above_ground_m"]
    assert agl["lowest"] >= 10 and agl["lowest"] == pytest.approx(above.min(), abs=tol + 0.5)


def test_ceiling_agl_keeps_every_flown_point_that_close_to_the_ground(dems, tmp_path):
    dem = dems["wgs84"]
    scenario = _scenario(tmp_path, dem, ceiling_agl=30)
    done = _plan(scenario, tmp_path / "out")
    assert done.returncode == 0, done.stderr
    above = _legs_above_dem_m(tmp_path / "out" / "hill.waypoints", dem)
    assert above.max() <= 30 + _dem_tolerance_m(dem)
    assert json.loads(done.stdout)["height_above_ground_m"]["highest"] <= 30 + 1e-6


def test_an_ardupilot_terrain_frame_mission_writes_heights_above_the_ground(dems, tmp_path):
    dem = dems["wgs84"]
    scenario = _scenario(tmp_path, dem, mission={"altitude_frame": "terrain"})
    done = _plan(scenario, tmp_path / "out")
    assert done.returncode == 0, done.stderr
    home, items = read_waypoints(tmp_path / "out" / "hill.waypoints")
    assert {i.frame for i in items if i.command in (16, 22)} == {10}
    assert items[-1].alt == pytest.approx(15, abs=0.01)  # the goal: agl 15
    above = _legs_above_dem_m(tmp_path / "out" / "hill.waypoints", dem)
    assert above.min() >= 10 - _dem_tolerance_m(dem)
    from mavplan.mission.items import MissionItem
    from mavplan.mission.terrain import terrain_requirements

    item = MissionItem(command=16, frame=10, params=(0, 0, 0, 0), lat_e7=0, lon_e7=0, alt_m=5.0)
    (need,) = terrain_requirements("ardupilot", [item])
    assert (need.param, need.value) == ("TERRAIN_ENABLE", 1.0)
    # The mission's requirements (section 10) carry it, from the scenario and from the file.
    from mavplan.mission.files import read_mission_file
    from mavplan.mission.setup import requirements_from_items

    written = read_mission_file(tmp_path / "out" / "hill.plan")
    assert "TERRAIN_ENABLE" in {r.param for r in requirements_from_items(written)}
    report = json.loads(done.stdout)
    assert "TERRAIN_ENABLE" in {r["param"] for r in report["vehicle_requirements"]}


def test_px4_refuses_a_terrain_frame_mission_and_nothing_is_written(dems, tmp_path):
    scenario = _scenario(
        tmp_path,
        dems["wgs84"],
        vehicle={"frame": "quad", "autopilot": "px4"},
        mission={"altitude_frame": "terrain"},
    )
    done = _plan(scenario, tmp_path / "out")
    assert done.returncode == 2
    assert "PX4 does not fly terrain-frame items" in done.stderr
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())


def test_ardupilot_stores_a_terrain_frame_item_and_reports_frame_10():
    from mavplan.dialects import ARDUPILOT
    from mavplan.dialects.base import WireItem

    item = WireItem(0, 11, 16, 0, 1, (0.0, 2.0, 0.0, 0.0), 387100000, -91400000, 12.5, 0, True)
    result, stored = ARDUPILOT.store(item)
    assert result == 0 and stored is not None and stored.frame == 10


@pytest.mark.parametrize("reference", ["ground", "origin"])
def test_a_map_building_on_a_hillside_stands_on_the_ground_under_it(dems, tmp_path, reference):
    frame = Aeqd(ORIGIN_LAT, ORIGIN_LON, 0.0)
    square = [(120.0, 120.0), (150.0, 120.0), (150.0, 150.0), (120.0, 150.0), (120.0, 120.0)]
    ring = [[frame.geodetic((x, y, 0))[1], frame.geodetic((x, y, 0))[0]] for x, y in square]
    (tmp_path / "town.geojson").write_text(
        json.dumps(
            {
                "type": "FeatureCollection",
                "features": [
                    {
                        "type": "Feature",
                        "properties": {"name": "Miradouro", "height": 20},
                        "geometry": {"type": "Polygon", "coordinates": [ring]},
                    }
                ],
            }
        )
    )
    entry = {"type": "geojson", "file": "town.geojson", "height_reference": reference}
    s = load_scenario(_scenario(tmp_path, dems["wgs84"], obstacles=[entry]))
    (building,) = s.obstacles
    xs, ys = np.meshgrid(np.linspace(120, 150, 61), np.linspace(120, 150, 61))
    ground = s.terrain.ground_z(xs, ys)
    if reference == "origin":
        assert (building.z_min_m, building.z_max_m) == (0.0, 20.0)
    else:
        assert building.z_min_m == pytest.approx(ground.min(), abs=0.05)
        # The top counts the highest node of every DEM cell the footprint meets: never
        # below the highest ground under it, at most one cell's rise above it.
        assert ground.max() + 20 <= building.z_max_m <= ground.max() + 20 + 1.0
        assert ground.max() - ground.min() > 5  # a real slope under it


def test_an_rtl_straight_through_the_hill_is_refused_and_one_above_it_is_not(dems, tmp_path):
    low = _scenario(tmp_path, dems["wgs84"], mission={"end": "rtl"})
    done = _plan(low, tmp_path / "low")
    assert done.returncode == 3
    assert "of the ground (terrain" in done.stderr
    high = _scenario(tmp_path, dems["wgs84"], mission={"end": "rtl", "rtl_altitude": 80})
    assert _plan(high, tmp_path / "high").returncode == 0


def test_a_terrain_frame_mission_round_trips_through_the_simulated_ardupilot_and_px4_refuses_it(
    dems, tmp_path
):
    scenario = _scenario(tmp_path, dems["wgs84"], mission={"altitude_frame": "terrain"})
    assert _plan(scenario, tmp_path / "out").returncode == 0
    wp = tmp_path / "out" / "hill.waypoints"
    base = [sys.executable, "-m", "mavplan.cli", "upload", str(wp), "--sim", "--frame", "quad"]
    env = {"PYTHONPATH": str(REPO), "PATH": "/usr/bin:/bin"}
    ok = subprocess.run(
        [*base, "--autopilot", "ardupilot"], capture_output=True, text=True, env=env, timeout=300
    )
    assert ok.returncode == 0, ok.stderr  # uploaded, read back (frame 10) and compared
    refused = subprocess.run(
        [*base, "--autopilot", "px4", "--force"],
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
    )
    assert refused.returncode == 5 and "MAV_MISSION_UNSUPPORTED_FRAME" in refused.stderr


def test_a_dem_that_is_a_folder_or_a_fifo_is_refused_before_anything_reads_it(dems, tmp_path):
    import os

    fifo = tmp_path / "dem.fifo"
    os.mkfifo(fifo)
    for bad in (fifo, tmp_path):
        with pytest.raises(ScenarioError, match="terrain.file.*not a regular file"):
            load_scenario(_scenario(tmp_path, bad))


def test_without_rasterio_a_terrain_scenario_names_the_extra_that_installs_it(
    dems, tmp_path, monkeypatch
):
    from mavplan.extras import MissingExtraError

    monkeypatch.setitem(sys.modules, "rasterio", None)  # import rasterio -> ImportError
    with pytest.raises(MissingExtraError, match=r"mavplan\[terrain\]"):
        load_scenario(_scenario(tmp_path, dems["wgs84"]))
