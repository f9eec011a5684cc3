"""Polygon-heavy maps (issue 24): load vs plan of a city district and of large prisms.

Usage::

    python tools/bench_district.py              # best of 3 runs of each scene
    python tools/bench_district.py --runs 5 --process

Scenes, each generated here (no downloads):

* ``district``: a 1 km x 1 km district of 2,000 OpenStreetMap buildings (30-vertex
  footprints on average: rectilinear blocks with notches and bays, 8 to 60 m high, named and
  with ``height`` / ``building:levels`` tags as exports have them), written as a ``.osm.pbf``
  with pyosmium and read through ``{type: osm}``; the flight crosses it diagonally below the
  tallest roofs;
* ``20x1000``: 20 different 1,000-vertex prisms (wavy rings, not copies: copies are merged);
* ``1x10000``: one 10,000-vertex prism;
* ``paper-case-1``: the reference, ``missions/paper-case-1.yaml``.

For each: ``load`` (read and validate the scenario, map file included, as ``mavplan plan``
does), ``plan`` (:func:`mavplan.pipeline.plan_mission`: the world, the search, the mission
and its checks), and their sum, in seconds (best of ``--runs`` in this process, by the wall
clock and by this process's CPU time), with the ratio of the whole to the paper scene's. ``--process`` also times whole ``mavplan plan``
processes (fresh interpreters, files written) and their ratio to the paper scene's process.
Targets (issue 24): district and 20x1000 plan in under 1 s and under 4x a paper scene's whole
process; 1x10000 under 0.5 s. Nothing here asserts: it prints figures.
"""

from __future__ import annotations

import argparse
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from mavplan.geodesy import LocalFrame  # noqa: E402
from mavplan.pipeline import plan_mission  # noqa: E402
from mavplan.scenario import load_scenario  # noqa: E402

ORIGIN = (38.7139, -9.1394, 50.0)
DISTRICT_M = 1000.0
BUILDINGS = 2000


def footprint(rng: np.random.Generator, cx: float, cy: float, size: float) -> list:
    """A rectilinear block of about 30 vertices: a rectangle whose sides carry notches and
    bays, turned by a random angle (OpenStreetMap outlines of city blocks look so)."""
    w, h = size * rng.uniform(0.6, 1.0), size * rng.uniform(0.6, 1.0)
    pts: list[tuple[float, float]] = []
    corners = [(-w / 2, -h / 2), (w / 2, -h / 2), (w / 2, h / 2), (-w / 2, h / 2)]
    notches = rng.integers(1, 3, size=4)  # per side: 1 or 2 notches of 4 vertices each
    for k in range(4):
        (x0, y0), (x1, y1) = corners[k], corners[(k + 1) % 4]
        pts.append((x0, y0))
        nx, ny = (y1 - y0), -(x1 - x0)  # outward normal (counter-clockwise ring)
        length = math.hypot(nx, ny)
        nx, ny = nx / length, ny / length
        n = int(notches[k]) + 1
        for j in range(1, n):
            t0, t1 = (j - 0.25) / n, (j + 0.15) / n
            depth = rng.uniform(-0.12, 0.12) * size
            a = (x0 + (x1 - x0) * t0, y0 + (y1 - y0) * t0)
            b = (x0 + (x1 - x0) * t1, y0 + (y1 - y0) * t1)
            pts += [a, (a[0] + nx * depth, a[1] + ny * depth), (b[0] + nx * depth, b[1] + ny * depth), b]
    turn = rng.uniform(0, math.pi / 2)
    c, s = math.cos(turn), math.sin(turn)
    return [(cx + x * c - y * s, cy + x * s + y * c) for x, y in pts]


def write_district(folder: Path, seed: int = 1) -> tuple[Path, int]:
    """The district's .osm.pbf and the total vertex count."""
    import osmium
    from osmium.osm.mutable import Node, Way

    rng = np.random.default_rng(seed)
    frame = LocalFrame(*ORIGIN)
    per_row = int(math.ceil(math.sqrt(BUILDINGS)))
    pitch = DISTRICT_M / per_row
    rings, tags = [], []
    for k in range(BUILDINGS):
        i, j = divmod(k, per_row)
        cx = 50 + (j + 0.5) * pitch * 0.9 + rng.uniform(-2, 2)
        cy = 50 + (i + 0.5) * pitch * 0.9 + rng.uniform(-2, 2)
        rings.append(footprint(rng, cx, cy, pitch * 0.55))
        height = float(rng.uniform(8, 60))
        t = {"building": "yes", "name": f"Bloco {k}"}
        if k % 3:
            t["height"] = f"{height:.1f}"
        else:
            t["building:levels"] = str(max(1, round(height / 3)))
        tags.append(t)
    flat = np.array([p for r in rings for p in r])
    lat, lon, _ = frame.to_geodetic(np.column_stack([flat, np.zeros(len(flat))]))
    path = folder / "district.osm.pbf"
    if path.exists():
        path.unlink()
    writer = osmium.SimpleWriter(str(path))
    node = 1
    ways = []
    at = 0
    for k, ring in enumerate(rings):
        ids = []
        for _ in ring:
            writer.add_node(Node(id=node, location=(float(lon[at]), float(lat[at]))))
            ids.append(node)
            node += 1
            at += 1
        ways.append(Way(id=1000 + k, nodes=[*ids, ids[0]], tags=tags[k]))
    for way in ways:
        writer.add_way(way)
    writer.close()
    return path, len(flat)


HEAD = """vehicle: {{frame: quad, autopilot: px4}}
origin: {{lat: {}, lon: {}, alt: {}}}
clearance: 5
planner: {{seed: 1, timeout: 120}}  # a loaded machine must not time the bench out
mission: {{takeoff_altitude: 8, end: land, path_tolerance: 2}}
""".format(*ORIGIN)


def district_scene(folder: Path) -> Path:
    path = folder / "district.yaml"
    path.write_text(
        HEAD
        + "start: {position: [10, 10, 0]}\ngoal: {position: [990, 990, 30]}\n"
        + "bounds: {min: [-20, -20, 0], max: [1020, 1020, 45]}\n"
        + "obstacles:\n  - {type: osm, file: district.osm.pbf}\n"
    )
    return path


def wavy(cx: float, cy: float, n: int, radius: float, seed: int) -> list:
    """A ring of n vertices within 10 % of ``radius``: a traced outline's wiggles."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 2 * np.pi / n
    r = radius * (1 + 0.05 * np.sin(7 * t) + 0.05 * rng.uniform(-1, 1, n) / 5)
    return [[round(float(cx + q * math.cos(a)), 3), round(float(cy + q * math.sin(a)), 3)] for q, a in zip(r, t, strict=True)]


def prisms_scene(folder: Path, name: str, count: int, n: int) -> Path:
    import json

    lines = []
    for k in range(count):
        cx, cy = 150 + (k % 5) * 180, 150 + (k // 5) * 180 if count > 1 else 500
        if count == 1:
            cx, cy = 500, 500
        radius = 60 if count > 1 else 300
        lines.append(
            f"  - {{type: prism, name: p{k}, polygon: {json.dumps(wavy(cx, cy, n, radius, k))}, z: [0, 80]}}"
        )
    path = folder / f"{name}.yaml"
    path.write_text(
        HEAD
        + "start: {position: [10, 10, 0]}\ngoal: {position: [990, 990, 30]}\n"
        + "bounds: {min: [-20, -20, 0], max: [1020, 1020, 60]}\n"
        + "obstacles:\n"
        + "\n".join(lines)
        + "\n"
    )
    return path


def timed(path: Path, runs: int, clock) -> tuple[float, float, int, int]:
    """Best load and best plan seconds over ``runs`` by ``clock``, the obstacle and mission
    item counts."""
    loads, plans = [], []
    for _ in range(runs):
        t0 = clock()
        scenario = load_scenario(path)
        t1 = clock()
        planned = plan_mission(scenario)
        t2 = clock()
        assert planned.check.ok, planned.check.problems
        loads.append(t1 - t0)
        plans.append(t2 - t1)
    return min(loads), min(plans), len(scenario.obstacles), len(planned.mission.items)


def process_s(path: Path, out: Path, runs: int) -> float:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    best = math.inf
    for _ in range(runs):
        t0 = time.perf_counter()
        subprocess.run(
            [sys.executable, "-m", "mavplan.cli", "plan", str(path), "-o", str(out)],
            env=env,
            stdout=subprocess.DEVNULL,
            check=True,
        )
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--process", action="store_true", help="also time whole processes")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        t0 = time.perf_counter()
        _, vertices = write_district(folder)
        print(f"district written: {BUILDINGS} buildings, {vertices:,} vertices "
              f"({vertices / BUILDINGS:.1f} a footprint) in {time.perf_counter() - t0:.2f} s")
        scenes = {
            "paper-case-1": ROOT / "missions" / "paper-case-1.yaml",
            "district": district_scene(folder),
            "20x1000": prisms_scene(folder, "p20x1000", 20, 1000),
            "1x10000": prisms_scene(folder, "p1x10000", 1, 10_000),
        }
        # The wall clock, and the CPU time of this process (what a busy machine inflates
        # less: other processes' work is not counted).
        for title, clock in (("wall clock", time.perf_counter), ("CPU time", time.process_time)):
            figures = {}
            print(f"\n{title}, best of {args.runs}:")
            print(f"{'scene':14s} {'obstacles':>9s} {'items':>5s} {'load s':>8s} {'plan s':>8s} "
                  f"{'total s':>8s} {'load %':>6s} {'x paper':>7s}")
            for name, path in scenes.items():
                load, plan, count, items = timed(path, args.runs, clock)
                figures[name] = load + plan
                ratio = figures[name] / figures["paper-case-1"]
                print(f"{name:14s} {count:9d} {items:5d} {load:8.3f} {plan:8.3f} "
                      f"{load + plan:8.3f} {100 * load / (load + plan):5.0f}% {ratio:7.1f}")
        if args.process:
            out = folder / "out"
            paper = process_s(scenes["paper-case-1"], out, args.runs)
            print(f"\nwhole `mavplan plan` processes (best of {args.runs}):")
            for name, path in scenes.items():
                seconds = paper if name == "paper-case-1" else process_s(path, out, args.runs)
                print(f"{name:14s} {seconds:8.3f} s  {seconds / paper:5.2f}x the paper scene's")


if __name__ == "__main__":
    main()
