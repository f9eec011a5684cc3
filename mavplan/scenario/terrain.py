"""``terrain: {file: dem.tif}``: a digital elevation model -> the ground in local metres.

The DEM (a GeoTIFF in any CRS with its georeference, or an SRTM ``.hgt`` tile; heights in
metres above mean sea level) is read with rasterio, imported here only, when a scenario has
terrain. Only the window around the bounds is read: the bounds' footprint widened by the
clearance (the ground the planner can come near) is laid out as a regular grid of local
metres at the DEM's own resolution, its nodes are taken to longitude/latitude with the
scenario's :class:`~mavplan.geodesy.LocalFrame` and to the raster's CRS with pyproj, and the
raster is sampled there bilinearly between pixel centres. The result is a
:class:`mavplan.geometry.HeightField` (z above the origin), which the planner and the checks
keep the clearance from (its module doc says what the surface between nodes is).

Pixels without data (the raster's nodata, or a mask) cannot be flown over: their nodes are
raised above the flight volume, so the ground there is a wall the planner goes round, and a
point the scenario puts over it is refused (:meth:`Terrain.check_known`).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mavplan.errors import ScenarioError
from mavplan.geometry import HeightField
from mavplan.inputs import FileProblem, check_regular_file
from mavplan.validation import fmt

__all__ = ["Terrain", "load_terrain", "MAX_TERRAIN_NODES"]

#: The largest DEM file opened (only the window around the bounds is read from it).
MAX_DEM_BYTES = 16 * 1024**3
#: Nodes of the local grid at most (4 M: a 2 km x 2 km window at 1 m); a larger window is
#: sampled at a coarser spacing than the DEM's.
MAX_TERRAIN_NODES = 4_000_000
#: Nodes transformed exactly (pyproj) every this many along each axis; those between are
#: interpolated linearly (the projections are smooth: millimetres over this span at 1 m).
_EXACT_EVERY = 16
#: Metres a node without data is raised above the top of the flight volume.
_NODATA_WALL_M = 100.0
_METRES_PER_DEGREE = 111_320.0


@dataclass(frozen=True)
class Terrain:
    """The ground of a scenario.

    Attributes:
        file: the ``terrain.file`` as given.
        path: the file read.
        field: the ground as a :class:`HeightField`, z metres above the origin.
        origin_ground_amsl_m: the ground's altitude at the origin, metres AMSL.
        resolution_m: the local grid's node spacing, metres.
        nodata_fraction: the share of the grid's nodes without data (walls).
    """

    file: str
    path: str
    field: HeightField = dataclasses.field(repr=False)
    origin_ground_amsl_m: float
    resolution_m: float
    nodata_fraction: float = 0.0
    known: Any = dataclasses.field(default=None, repr=False, compare=False)  # (ny, nx) bool

    def ground_z(self, x_m: Any, y_m: Any) -> np.ndarray:
        """Ground z (above the origin) under local points; NaN off the grid."""
        return self.field.heights_at(x_m, y_m)

    def ground_z_at(self, x_m: float, y_m: float) -> float:
        return float(self.field.height_at(x_m, y_m))

    def ground_range_under(self, polygon_xy_m: Any) -> tuple[float, float]:
        """(lowest, highest) ground z under a footprint (a map obstacle's base and top are
        measured from them: contract section 12)."""
        return self.field.range_under(polygon_xy_m)

    def on_ground(self, obstacle: Any) -> Any:
        """A map obstacle (a prism or cylinder whose heights are above the ground where it
        stands) in z above the origin: its base the lowest ground under its footprint plus
        its own base, its top the highest ground under it plus its own top (contract
        section 12)."""
        from mavplan import geometry  # noqa: PLC0415

        if isinstance(obstacle, geometry.Prism):
            footprint: Any = obstacle.polygon_xy_m
        elif isinstance(obstacle, geometry.Cylinder):
            cx, cy = obstacle.center_xy_m
            r = obstacle.radius_m
            angles = np.linspace(0.0, 2 * math.pi, 33)[:-1]
            # The circumscribed polygon: every ground point under the disk is inside it.
            rr = r / math.cos(math.pi / 32)
            footprint = np.column_stack((cx + rr * np.cos(angles), cy + rr * np.sin(angles)))
        else:
            return obstacle
        lo, hi = self.ground_range_under(footprint)
        return dataclasses.replace(
            obstacle, z_min_m=lo + obstacle.z_min_m, z_max_m=hi + obstacle.z_max_m
        )

    def has_data_at(self, x_m: float, y_m: float) -> bool:
        """Whether the DEM has data around (x, y) (False off the grid)."""
        f = self.field
        if self.known is None:
            return f.covers(x_m, y_m)
        if not f.covers(x_m, y_m):
            return False
        ny, nx = self.known.shape
        i = min(int((x_m - f.x0_m) / f.cell_m), nx - 2)
        j = min(int((y_m - f.y0_m) / f.cell_m), ny - 2)
        return bool(self.known[j : j + 2, i : i + 2].all())

    def check_known(self, source: str, key: str, point: Any) -> None:
        """Refuse a point over no data (exit 2 naming the file and the point)."""
        x, y = float(point[0]), float(point[1])
        if not self.has_data_at(x, y):
            raise ScenarioError(
                source,
                key,
                f"the terrain {self.file} has no data under this point "
                f"(x {fmt(x)}, y {fmt(y)} m): the ground there is unknown",
            )


def _resolve(file: str, scenario_source: str, base_dir: Path | None) -> Path:
    path = Path(file)
    if path.is_absolute():
        return path
    if base_dir is None:
        base_dir = Path(".") if scenario_source.startswith("<") else Path(scenario_source).parent
    return base_dir / path


def _coarse_to_fine(n: int, every: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Indices of the exactly transformed nodes along an axis of n nodes, and for each node
    the coarse interval it lies in and its fraction there."""
    coarse = np.unique(np.r_[np.arange(0, n, every), n - 1])
    k = np.clip(np.searchsorted(coarse, np.arange(n), side="right") - 1, 0, max(len(coarse) - 2, 0))
    if len(coarse) == 1:
        return coarse, np.zeros(n, dtype=np.int64), np.zeros(n)
    frac = (np.arange(n) - coarse[k]) / (coarse[k + 1] - coarse[k])
    return coarse, k, frac


def _interpolate(values: np.ndarray, ky, fy, kx, fx) -> np.ndarray:
    """Bilinear interpolation of a coarse (cy, cx) array onto the fine nodes: along x for
    each coarse row, then along y (the same numbers as the 2-D formula, in fewer passes)."""
    if values.shape[1] == 1:
        rows = np.repeat(values, len(kx), axis=1)
    else:
        rows = values[:, kx] * (1 - fx) + values[:, kx + 1] * fx  # (cy, nx)
    if values.shape[0] == 1:
        return np.repeat(rows, len(ky), axis=0)
    return rows[ky] * (1 - fy)[:, None] + rows[ky + 1] * fy[:, None]


def _resolution_m(ds: Any, lat_deg: float) -> float:
    rx, ry = abs(ds.transform.a), abs(ds.transform.e)
    if ds.crs.is_geographic:
        return min(
            ry * _METRES_PER_DEGREE, rx * _METRES_PER_DEGREE * math.cos(math.radians(lat_deg))
        )
    factor = ds.crs.linear_units_factor[1] if ds.crs.linear_units_factor else 1.0
    return min(rx, ry) * float(factor)


def _fail(source: str, problem: str) -> ScenarioError:
    return ScenarioError(source, "terrain.file", problem)


def load_terrain(
    spec: dict[str, Any],
    scenario_source: str,
    base_dir: Path | None,
    frame: Any,
    region_xy_m: tuple[float, float, float, float],
    top_z_m: float,
    origin_alt_amsl_m: float | None,
) -> Terrain:
    """Read the DEM of ``terrain`` over a region of local metres.

    Args:
        spec: the checked ``terrain`` keys (``file``).
        scenario_source: the scenario (a relative ``file`` starts at its folder).
        base_dir: overrides that folder.
        frame: the scenario's :class:`~mavplan.geodesy.LocalFrame` (its altitude is unused).
        region_xy_m: (x_min, y_min, x_max, y_max) the ground is needed over (the bounds'
            footprint widened by the clearance).
        top_z_m: the top of the flight volume (z): nodes without data are raised above it.
        origin_alt_amsl_m: ``origin.alt``, or None: the ground's altitude there.

    Raises:
        ScenarioError: the file cannot be read, has no georeference, does not cover the
            region (the message says which side is missing) or has no data at the origin
            when ``origin.alt`` is not given. Exit 2.
    """
    from mavplan.extras import require  # noqa: PLC0415

    rasterio = require("rasterio", extra="terrain", feature=f"{scenario_source}: terrain")
    import pyproj  # noqa: PLC0415
    from rasterio.errors import RasterioIOError  # noqa: PLC0415
    from rasterio.windows import Window  # noqa: PLC0415

    path = _resolve(spec["file"], scenario_source, base_dir)
    shown = str(path)
    try:  # a device or a FIFO would hang GDAL: regular files only (mavplan.inputs)
        check_regular_file(path, max_bytes=MAX_DEM_BYTES, what="a DEM")
    except FileProblem as exc:
        words = (
            f"cannot read {shown}: {exc.os_reason}" if exc.os_reason else f"{shown} {exc.problem}"
        )
        raise _fail(scenario_source, words) from None
    try:
        ds = rasterio.open(path)
    except (RasterioIOError, OSError) as exc:
        raise _fail(scenario_source, f"cannot read {shown}: {exc}") from None
    with ds:
        if ds.count < 1:
            raise _fail(scenario_source, f"{shown} has no raster band")
        if ds.crs is None or ds.transform.is_identity:
            raise _fail(
                scenario_source,
                f"{shown} has no georeference (no coordinate reference system or geotransform)"
                ": mavplan cannot tell where its heights are",
            )
        cell = _resolution_m(ds, frame.lat_deg)
        x_lo, y_lo, x_hi, y_hi = region_xy_m
        nx = max(2, int(math.ceil((x_hi - x_lo) / cell)) + 1)
        ny = max(2, int(math.ceil((y_hi - y_lo) / cell)) + 1)
        if nx * ny > MAX_TERRAIN_NODES:
            cell *= math.sqrt(nx * ny / MAX_TERRAIN_NODES)
            nx = max(2, int(math.ceil((x_hi - x_lo) / cell)) + 1)
            ny = max(2, int(math.ceil((y_hi - y_lo) / cell)) + 1)
        # The exactly transformed nodes, then the rest interpolated (see _EXACT_EVERY).
        cxi, kx, fx = _coarse_to_fine(nx, _EXACT_EVERY)
        cyi, ky, fy = _coarse_to_fine(ny, _EXACT_EVERY)
        gx, gy = np.meshgrid(x_lo + cxi * cell, y_lo + cyi * cell)
        pts = np.column_stack((gx.ravel(), gy.ravel(), np.zeros(gx.size)))
        lat, lon, _ = frame.to_geodetic(pts)
        to_raster = pyproj.Transformer.from_crs("EPSG:4326", ds.crs.to_wkt(), always_xy=True)
        rx, ry = to_raster.transform(lon, lat)
        col, row = _to_pixel(ds, rx, ry)
        # Fractional pixel indices of the nodes (pixel centres at integer + 0.5).
        fcol = _interpolate(np.asarray(col).reshape(gx.shape) - 0.5, ky, fy, kx, fx)
        frow = _interpolate(np.asarray(row).reshape(gx.shape) - 0.5, ky, fy, kx, fx)
        _check_cover(ds, scenario_source, shown, frame, region_xy_m, fcol, frow)
        c0 = int(np.floor(fcol.min()))
        r0 = int(np.floor(frow.min()))
        c1 = min(int(np.floor(fcol.max())) + 1, ds.width - 1)
        r1 = min(int(np.floor(frow.max())) + 1, ds.height - 1)
        try:
            band = ds.read(1, window=Window(c0, r0, c1 - c0 + 1, r1 - r0 + 1), masked=True)
        except Exception as exc:  # noqa: BLE001 - GDAL's many read errors, all "unreadable"
            raise _fail(scenario_source, f"cannot read {shown}: {exc}") from None
        values = np.ma.filled(band.astype(float), np.nan)
        values[~np.isfinite(values)] = np.nan
        origin_ground = float(_bilinear(values, *_pixel_of(ds, to_raster, frame), c0, r0)[0])
    amsl = _bilinear(values, fcol, frow, c0, r0)
    known = np.isfinite(amsl)
    if origin_alt_amsl_m is None:
        if not math.isfinite(origin_ground):
            raise _fail(
                scenario_source,
                f"{shown} has no data at the origin, and origin.alt is not given (the "
                "origin's altitude is the ground's there)",
            )
        origin_alt_amsl_m = float(origin_ground)
    z = amsl - origin_alt_amsl_m
    wall = float(top_z_m) + _NODATA_WALL_M
    z[~known] = wall
    nodata = 1.0 - float(known.mean())
    return Terrain(
        file=spec["file"],
        path=shown,
        field=HeightField(x_lo, y_lo, cell, z),
        origin_ground_amsl_m=float(origin_ground) if math.isfinite(origin_ground) else math.nan,
        resolution_m=cell,
        nodata_fraction=nodata,
        known=known if nodata else None,
    )


def _pixel_of(ds: Any, to_raster: Any, frame: Any) -> tuple[np.ndarray, np.ndarray]:
    rx, ry = to_raster.transform(np.array([frame.lon_deg]), np.array([frame.lat_deg]))
    col, row = _to_pixel(ds, rx, ry)
    return col - 0.5, row - 0.5


def _to_pixel(ds: Any, x: Any, y: Any) -> tuple[np.ndarray, np.ndarray]:
    """Raster CRS coordinates -> fractional (column, row) of the pixel grid's corners."""
    inv = ~ds.transform
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    return inv.a * x + inv.b * y + inv.c, inv.d * x + inv.e * y + inv.f


def _bilinear(values: np.ndarray, fcol: Any, frow: Any, c0: int, r0: int) -> np.ndarray:
    """Bilinear interpolation of a window's pixels at fractional (column, row) pixel-centre
    indices of the whole raster; NaN where a pixel used is NaN or outside the window."""
    fc = np.asarray(fcol, dtype=float) - c0
    fr = np.asarray(frow, dtype=float) - r0
    h, w = values.shape
    i = np.floor(fc).astype(np.int64)
    j = np.floor(fr).astype(np.int64)
    outside = (i < 0) | (j < 0) | (i > w - 1) | (j > h - 1)
    np.clip(i, 0, max(w - 2, 0), out=i)
    np.clip(j, 0, max(h - 2, 0), out=j)
    tx = fc - i
    ty = fr - j
    # One flat gather per corner (a window of one pixel column or row: the same pixel twice).
    flat = values.ravel()
    at = j * w + i
    right = 1 if w > 1 else 0
    down = w if h > 1 else 0
    top = flat[at] + (flat[at + right] - flat[at]) * tx
    bottom = flat[at + down] + (flat[at + down + right] - flat[at + down]) * tx
    v = top + (bottom - top) * ty
    v[outside] = np.nan
    return v


def _check_cover(ds, source, shown, frame, region_xy_m, fcol, frow) -> None:
    """Every node between pixel centres of the raster, else say which side is missing."""
    w, h = ds.width, ds.height
    inside = (fcol >= 0) & (fcol <= w - 1) & (frow >= 0) & (frow <= h - 1)
    if inside.all():
        return
    from rasterio.warp import transform_bounds  # noqa: PLC0415

    x_lo, y_lo, x_hi, y_hi = region_xy_m
    corners = np.array([[x_lo, y_lo, 0.0], [x_hi, y_lo, 0.0], [x_lo, y_hi, 0.0], [x_hi, y_hi, 0.0]])
    lat, lon, _ = frame.to_geodetic(corners)
    # The DEM's extent between its outer pixel centres (bilinear reads need both sides).
    half_x, half_y = abs(ds.transform.a) / 2, abs(ds.transform.e) / 2
    b = ds.bounds
    west, south, east, north = transform_bounds(
        ds.crs, "EPSG:4326", b.left + half_x, b.bottom + half_y, b.right - half_x, b.top - half_y
    )
    missing = [
        side
        for side, out in (
            ("north", lat.max() > north),
            ("south", lat.min() < south),
            ("east", lon.max() > east),
            ("west", lon.min() < west),
        )
        if out
    ] or ["edge"]
    covered = "none of it" if not inside.any() else f"{100 * inside.mean():.0f}% of it"
    raise _fail(
        source,
        f"{shown} does not cover the bounds (widened by the clearance): the "
        f"{', '.join(missing)} side{'s' if len(missing) > 1 else ''} missing ({covered} "
        f"covered; the bounds need lat {lat.min():.5f}..{lat.max():.5f}, lon {lon.min():.5f}.."
        f"{lon.max():.5f}; the DEM holds lat {south:.5f}..{north:.5f}, lon {west:.5f}..{east:.5f})",
    )
