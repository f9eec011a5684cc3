"""``planner.quality`` benchmark: a whole plan at each level, the levels interleaved.

Usage::

    python tools/bench_quality.py [RUNS [REPEATS]]     # default 5 seeds x 3 repeats

For every scene of ``tools/bench.py`` and seeds 1..RUNS (each REPEATS times) it plans at
``fast``, ``balanced`` and ``best`` one after the other in this one process, so the three
see the same machine load, and prints a Markdown row per scene: the median whole-plan time
(plan, mission, check and files, each plan building its world) as wall / CPU ms, and the
mean flown length over the seeds / the cached BIT* reference of ``tools/bench.py``. It asserts
only that every mission passes its check, never a time.
"""

from __future__ import annotations

import statistics
import sys
import tempfile
import time
from pathlib import Path

TOOLS = Path(__file__).resolve().parent
sys.path.insert(0, str(TOOLS))
sys.path.insert(0, str(TOOLS.parent))

import bench  # noqa: E402

import mavplan.pipeline as pl  # noqa: E402
from mavplan.geometry.world import _SHARED  # noqa: E402
from mavplan.mission.files import write_mission_files  # noqa: E402
from mavplan.planning.anytime import QUALITIES as LEVELS  # noqa: E402

runs = int(sys.argv[1]) if len(sys.argv) > 1 else 5
reps = int(sys.argv[2]) if len(sys.argv) > 2 else 3
wall: dict = {}
cpu: dict = {}
lens: dict = {}
scenes = bench.scenes()
refs = {name: bench.reference_length(s, name, 10.0, False) for name, s in scenes}
print("| scene |" + "".join(f" `{q}` ms (wall / CPU) | ratio |" for q in LEVELS))
print("| --- |" + " ---: | ---: |" * len(LEVELS))
with tempfile.TemporaryDirectory() as out:
    for name, s in scenes:
        for seed in range(1, runs + 1):
            for _ in range(reps):
                for q in LEVELS:
                    _SHARED.clear()  # a fresh world per plan, as a `mavplan plan` run
                    t0, c0 = time.perf_counter(), time.process_time()
                    plan = pl.plan_path(s, seed=seed, quality=q)
                    mission = pl.mission_for_plan(s, plan)
                    check = pl.check_mission(s, mission, plan)
                    write_mission_files(mission, Path(out), s.name)
                    t1, c1 = time.perf_counter(), time.process_time()
                    assert check.ok
                    wall.setdefault((name, q), []).append(t1 - t0)
                    cpu.setdefault((name, q), []).append(c1 - c0)
                    lens.setdefault((name, q), {})[seed] = check.length_m
        ref = refs[name]
        row = f"| {name} |"
        for q in LEVELS:
            ratio = statistics.fmean(lens[(name, q)].values()) / ref if ref else float("nan")
            w = statistics.median(wall[(name, q)]) * 1e3
            c = statistics.median(cpu[(name, q)]) * 1e3
            row += f" {w:.0f} / {c:.0f} | {ratio:.3f} |"
        print(row, flush=True)
for q in LEVELS:
    ratios = [statistics.fmean(lens[(n, q)].values()) / refs[n] for n, _ in scenes if refs[n]]
    print(f"{q}: mean length ratio {statistics.fmean(ratios):.4f}, worst {max(ratios):.4f}")
