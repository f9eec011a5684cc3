"""Write ``missions/hillside-dem.tif``, the DEM of the ``missions/hillside.yaml`` scene.

A synthetic hillside on Lisbon's west side (a ridge rising 85 m to the north-east of the
launch point, a spur, a valley), as a GeoTIFF in UTM zone 29N (EPSG:32629) at 4 m, float32,
deflate-compressed: small enough to ship (< 200 KB) and read through the same rasterio path
as a real DEM. Run it again to regenerate the same file::

    python tools/make_hillside_dem.py
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyproj
import rasterio
from rasterio.transform import from_origin

LAT0, LON0 = 38.7160, -9.1850
OUT = Path(__file__).resolve().parent.parent / "missions" / "hillside-dem.tif"
PIXEL_M = 4.0
WIDTH_M, HEIGHT_M = 1200.0, 1000.0


def heights_amsl_m(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """The hillside at local metres east/north of the launch point."""
    ridge = 85.0 / (1.0 + np.exp(-((x + y) - 500.0) / 120.0))  # rises to the north-east
    spur = 35.0 * np.exp(-((x - 380.0) ** 2 / (2 * 90.0**2) + (y - 120.0) ** 2 / (2 * 140.0**2)))
    valley = -12.0 * np.exp(-((x - y + 150.0) ** 2) / (2 * 60.0**2))
    return 62.0 + ridge + spur + valley


def main() -> None:
    east, north = pyproj.Transformer.from_crs("EPSG:4326", "EPSG:32629", always_xy=True).transform(
        LON0, LAT0
    )
    x0, y1 = east - 200.0, north + HEIGHT_M - 200.0  # the launch point 200 m in from the SW
    width, height = int(WIDTH_M / PIXEL_M), int(HEIGHT_M / PIXEL_M)
    cols, rows = np.meshgrid(np.arange(width) + 0.5, np.arange(height) + 0.5)
    x = x0 + cols * PIXEL_M - east
    y = y1 - rows * PIXEL_M - north
    z = np.round(heights_amsl_m(x, y), 2).astype("float32")
    profile = dict(
        driver="GTiff",
        width=width,
        height=height,
        count=1,
        dtype="float32",
        crs="EPSG:32629",
        transform=from_origin(x0, y1, PIXEL_M, PIXEL_M),
        nodata=-9999.0,
        compress="deflate",
        predictor=3,
        zlevel=9,
    )
    with rasterio.open(OUT, "w", **profile) as ds:
        ds.write(z, 1)
    print(f"wrote {OUT} ({OUT.stat().st_size:,} bytes, {width} x {height} pixels)")


if __name__ == "__main__":
    main()
