"""Terrain benchmark: a 1 km x 1 km DEM at 1 m, loaded and planned over (contract section 12).

Usage::

    python tools/bench_terrain.py [SEEDS]        # default 3 seeds

Writes a GeoTIFF (UTM zone 29N, 1 m pixels, 1.2 km x 1.2 km of rolling hills) into a temporary
folder, then for each seed times ``load_scenario`` (the DEM window read and resampled onto the
local grid) and ``plan_mission`` (plan, mission, check) separately, and prints the medians and
the load's share. A mission crossing the whole DEM over two hills, 15 m clearance. Asserts only
that every mission passes its check, never a time.
"""

from __future__ import annotations

import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

TOOLS = Path(__file__).resolve().parent
sys.path.insert(0, str(TOOLS.parent))

from mavplan.pipeline import plan_mission  # noqa: E402
from mavplan.scenario import load_scenario  # noqa: E402

LAT0, LON0 = 38.7100, -9.1400


def write_dem(path: Path) -> None:
    import pyproj  # noqa: PLC0415
    import rasterio  # noqa: PLC0415
    from rasterio.transform import from_origin  # noqa: PLC0415

    east, north = pyproj.Transformer.from_crs("EPSG:4326", "EPSG:32629", always_xy=True).transform(
        LON0, LAT0
    )
    size = 1200  # metres = pixels
    x0, y1 = east - 600.0, north + 600.0
    cols, rows = np.meshgrid(np.arange(size) + 0.5, np.arange(size) + 0.5)
    x = cols - 600.0
    y = 600.0 - rows
    z = 40.0 + 70.0 * np.exp(-((x - 150) ** 2 + (y - 100) ** 2) / (2 * 140.0**2))
    z += 45.0 * np.exp(-((x + 200) ** 2 + (y + 220) ** 2) / (2 * 110.0**2))
    z += 1.5 * np.sin(x / 17.0) * np.cos(y / 23.0)  # texture: every cell differs
    profile = dict(
        driver="GTiff",
        width=size,
        height=size,
        count=1,
        dtype="float32",
        crs="EPSG:32629",
        transform=from_origin(x0, y1, 1.0, 1.0),
        compress="deflate",
        predictor=3,
        tiled=True,
    )
    with rasterio.open(path, "w", **profile) as ds:
        ds.write(z.astype("float32"), 1)


def scenario(folder: Path, seed: int) -> Path:
    sc = {
        "name": "terrain-bench",
        "vehicle": {"frame": "quad", "autopilot": "ardupilot"},
        "origin": {"lat": LAT0, "lon": LON0},
        "terrain": {"file": "dem.tif"},
        "start": {"position": [-450, -450], "agl": 0},
        "goal": {"position": [450, 450], "agl": 20},
        "bounds": {"min": [-480, -480, -60], "max": [480, 480, 250]},
        "clearance": 15,
        "ceiling_agl": 120,
        "mission": {"takeoff_altitude": 20, "end": "land"},
        "planner": {"seed": seed},
    }
    path = folder / f"bench-{seed}.json"
    path.write_text(json.dumps(sc))
    return path


def main() -> None:
    seeds = int(sys.argv[1]) if len(sys.argv) > 1 else 3
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        write_dem(folder / "dem.tif")
        loads, plans, cpu_loads, cpu_plans = [], [], [], []
        for seed in range(1, seeds + 1):
            path = scenario(folder, seed)
            t0, c0 = time.perf_counter(), time.process_time()
            s = load_scenario(path)
            t1, c1 = time.perf_counter(), time.process_time()
            planned = plan_mission(s)
            t2, c2 = time.perf_counter(), time.process_time()
            assert not planned.check.problems, planned.check.problems
            loads.append(t1 - t0)
            plans.append(t2 - t1)
            cpu_loads.append(c1 - c0)
            cpu_plans.append(c2 - c1)
            field = s.terrain.field
            print(
                f"seed {seed}: load {1000 * (t1 - t0):7.1f} ms ({1000 * (c1 - c0):.0f} CPU)  plan "
                f"{1000 * (t2 - t1):7.1f} ms ({1000 * (c2 - c1):.0f} CPU)  "
                f"grid {field.heights_m.shape[1]}x{field.heights_m.shape[0]} at "
                f"{field.cell_m:.2f} m  {len(planned.mission.items)} items"
            )
        load, plan = statistics.median(loads), statistics.median(plans)
        print(
            f"median: load {1000 * load:.1f} ms + plan {1000 * plan:.1f} ms = "
            f"{1000 * (load + plan):.1f} ms (load {load / (load + plan):.0%}, plan "
            f"{plan / (load + plan):.0%})"
        )
        cl, cp = statistics.median(cpu_loads), statistics.median(cpu_plans)
        print(
            f"median CPU: load {1000 * cl:.1f} ms + plan {1000 * cp:.1f} ms = "
            f"{1000 * (cl + cp):.1f} ms (load {cl / (cl + cp):.0%}, plan {cp / (cl + cp):.0%})"
        )


if __name__ == "__main__":
    main()
