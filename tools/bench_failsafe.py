"""The failsafe check's cost: a whole plan with and without it, interleaved in one process.

Usage::

    python tools/bench_failsafe.py [RUNS [REPEATS]]     # default 5 seeds x 3 repeats

On the random urban field of 60 prism buildings of ``tools/bench.py`` (and the shipped scenes
with ``--all``) it plans each seed with ``mission.failsafe: off`` and ``warn`` one after the
other (plan, mission, check, the failsafe check and the files; a fresh world each time, as a
``mavplan plan`` run), so both see the same machine load, and prints the median whole-plan
CPU time of each (process time: the machine may be shared), their ratio (the target: at most 1.30), the checked points and the failsafe
check's own median time. It asserts only that every mission passes its check, never a time.
"""

from __future__ import annotations

import dataclasses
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

args = [a for a in sys.argv[1:] if not a.startswith("--")]
runs = int(args[0]) if args else 5
reps = int(args[1]) if len(args) > 1 else 3
scenes = [(n, s) for n, s in bench.scenes() if "--all" in sys.argv or n == "urban-random-60"]
print("| scene | off ms | warn ms | ratio | checked points | failsafe check ms |")
print("| --- | ---: | ---: | ---: | ---: | ---: |")
with tempfile.TemporaryDirectory() as out:
    for name, scenario in scenes:
        variants = {
            mode: dataclasses.replace(
                scenario, mission=dataclasses.replace(scenario.mission, failsafe=mode)
            )
            for mode in ("off", "warn")
        }
        times: dict[str, list[float]] = {"off": [], "warn": []}
        own: list[float] = []
        points = 0
        for seed in range(1, runs + 1):
            for _ in range(reps):
                for mode, s in variants.items():
                    _SHARED.clear()
                    t0 = time.process_time()
                    planned = pl.plan_mission(s, seed=seed)
                    write_mission_files(planned.mission, Path(out), s.name)
                    times[mode].append(time.process_time() - t0)
                    assert planned.check.ok
                    if planned.failsafe is not None:
                        points = planned.failsafe.checked_points
                        _SHARED.clear()
                        world = s.world()
                        t1 = time.process_time()
                        pl.failsafe_check(s, planned.mission)
                        own.append(time.process_time() - t1)
                        del world
        off = statistics.median(times["off"])
        warn = statistics.median(times["warn"])
        print(
            f"| {name} | {off * 1000:.0f} | {warn * 1000:.0f} | {warn / off:.2f} | {points} | "
            f"{statistics.median(own) * 1000:.0f} |"
        )
