"""Small DEM files for the terrain tests, written with rasterio (no downloads).

A synthetic hill: ``base + peak * exp(-r^2 / (2 sigma^2))`` metres AMSL around a centre, on a
raster in a given CRS (EPSG:4326 degrees, a UTM zone, or any other), and an SRTM ``.hgt``
tile (big-endian int16, 1 arc-second or 3 arc-second, named by its south-west corner).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pyproj

ORIGIN_LAT, ORIGIN_LON = 38.7100, -9.1400  # Lisbon's hills


def hill_amsl_m(
    lat,
    lon,
    *,
    center=(ORIGIN_LAT + 0.0018, ORIGIN_LON + 0.0023),
    base=50.0,
    peak=60.0,
    sigma_m=120.0,
):
    """The hill's height AMSL at (lat, lon) degrees (arrays), metres."""
    geod = pyproj.Geod(ellps="WGS84")
    lat = np.asarray(lat, dtype=float)
    lon = np.asarray(lon, dtype=float)
    _, _, r = geod.inv(np.full(lat.shape, center[1]), np.full(lat.shape, center[0]), lon, lat)
    return base + peak * np.exp(-(np.asarray(r) ** 2) / (2 * sigma_m**2))


def write_geotiff(
    path: Path,
    *,
    crs: str = "EPSG:4326",
    res: float = 2e-5,
    west=ORIGIN_LON - 0.006,
    south=ORIGIN_LAT - 0.005,
    east=ORIGIN_LON + 0.008,
    north=ORIGIN_LAT + 0.007,
    nodata_box=None,
    georeferenced=True,
    **hill,
):
    """A GeoTIFF of the hill over (west, south, east, north) degrees, pixels ``res`` in the
    CRS's units (degrees for EPSG:4326, metres for a projected CRS). ``nodata_box``: (west,
    south, east, north) degrees set to nodata (-9999)."""
    import rasterio  # noqa: PLC0415
    from rasterio.transform import from_origin  # noqa: PLC0415

    to = pyproj.Transformer.from_crs("EPSG:4326", crs, always_xy=True)
    xs, ys = to.transform([west, east, west, east], [south, south, north, north])
    x0, x1, y0, y1 = min(xs), max(xs), min(ys), max(ys)
    width = int(math.ceil((x1 - x0) / res))
    height = int(math.ceil((y1 - y0) / res))
    transform = from_origin(x0, y1, res, res)
    cols, rows = np.meshgrid(np.arange(width) + 0.5, np.arange(height) + 0.5)
    px = transform.c + transform.a * cols + transform.b * rows
    py = transform.f + transform.d * cols + transform.e * rows
    lon, lat = pyproj.Transformer.from_crs(crs, "EPSG:4326", always_xy=True).transform(px, py)
    data = hill_amsl_m(lat, lon, **hill).astype("float32")
    if nodata_box is not None:
        w, s, e, n = nodata_box
        data[(lon >= w) & (lon <= e) & (lat >= s) & (lat <= n)] = -9999.0
    profile = dict(
        driver="GTiff",
        width=width,
        height=height,
        count=1,
        dtype="float32",
        nodata=-9999.0,
        compress="deflate",
        predictor=3,
    )
    if georeferenced:
        profile.update(crs=crs, transform=transform)
    with rasterio.open(path, "w", **profile) as ds:
        ds.write(data, 1)
    return path


def write_hgt(folder: Path, *, lat0: int = 38, lon0: int = -10, samples: int = 3601, **hill):
    """An SRTM tile ``N38W010.hgt`` (1 arc-second: 3601 x 3601) of the hill."""
    ns = "N" if lat0 >= 0 else "S"
    ew = "E" if lon0 >= 0 else "W"
    path = folder / f"{ns}{abs(lat0):02d}{ew}{abs(lon0):03d}.hgt"
    step = 1.0 / (samples - 1)
    lats = lat0 + 1 - np.arange(samples) * step
    lons = lon0 + np.arange(samples) * step
    # Only the rows/columns near the hill are computed; the rest is the base height.
    data = np.full((samples, samples), int(hill.get("base", 50.0)), dtype=">i2")
    rows = np.flatnonzero(np.abs(lats - ORIGIN_LAT) < 0.01)
    cols = np.flatnonzero(np.abs(lons - ORIGIN_LON) < 0.012)
    glon, glat = np.meshgrid(lons[cols], lats[rows])
    data[np.ix_(rows, cols)] = np.round(hill_amsl_m(glat, glon, **hill)).astype(">i2")
    path.write_bytes(data.tobytes())
    return path
