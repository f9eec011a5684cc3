"""Planning benchmark: per-stage medians for every shipped scene, the paper's baseline, and OMPL.

Usage::

    python tools/bench.py                 # every scene in missions/, 1000/5000-obstacle fields
    python tools/bench.py --runs 5 --no-ompl

For each scene it plans ``--runs`` times (seeds 1..runs) and prints, per stage (RRT, A*,
Bezier, legs, files), the median time, the waypoint counts and the path length; the same for
the RRT + Dijkstra baseline (the paper's Table 4: 12.804 s for RRT + Dijkstra, 0.225 s for
multi-RRT + improved A*, on an i7 at 3.4 GHz); and, when the ``bench`` extra (OMPL) is
installed, OMPL's RRTConnect + ``PathSimplifier.simplifyMax`` on the same world (the same exact
validity and motion checks), with the ratios. All timings are from this one process, so the
ratios compare like with like. Nothing here is a test: it prints figures, it does not assert.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

TOOLS = Path(__file__).resolve().parent
sys.path.insert(0, str(TOOLS))
sys.path.insert(0, str(TOOLS.parent))

from mavplan.mission.files import write_mission_files  # noqa: E402
from mavplan.pipeline import (  # noqa: E402
    PLANNING_MARGIN_M,
    check_mission,
    default_step_m,
    mission_for_plan,
    plan_path,
    polyline_length_m,
    takeoff_column_m,
)
from mavplan.scenario import load_scenario, parse_scenario  # noqa: E402


def median(values):
    return statistics.median(values) if values else float("nan")


def bench_mavplan(scenario, runs: int, algorithm: str = "multi-rrt") -> dict:
    """Median stage times and path figures of ``runs`` plans (seeds 1..runs)."""
    rows = []
    with tempfile.TemporaryDirectory() as out:
        for seed in range(1, runs + 1):
            t0 = time.perf_counter()
            plan = plan_path(scenario, seed=seed, algorithm=algorithm)
            t1 = time.perf_counter()
            mission = mission_for_plan(scenario, plan)
            check = check_mission(scenario, mission, plan)
            write_mission_files(mission, Path(out), scenario.name)
            t2 = time.perf_counter()
            assert check.ok, check.problems
            s = plan.stages
            rows.append(
                {
                    "rrt_s": s["rrt"].time_s,
                    "astar_s": s["astar"].time_s,
                    "bezier_s": s["bezier"].time_s,
                    "legs_s": s["legs"].time_s,
                    "files_s": t2 - t1,
                    "total_s": t2 - t0,
                    "rrt_wp": s["rrt"].waypoints,
                    "astar_wp": s["astar"].waypoints,
                    "legs_wp": s["legs"].waypoints,
                    "astar_len": s["astar"].length_m,
                    "flown_len": check.length_m,
                    "items": len(mission.link_items()),
                }
            )
    return {k: median([r[k] for r in rows]) for k in rows[0]}


def bench_ompl(scenario, runs: int, range_m: float | None = None):
    try:
        from ompl_baseline import ompl_rrtconnect
    except ImportError as error:  # the optional `bench` extra is not installed
        return None, str(error)
    world = scenario.world(extra_clearance_m=PLANNING_MARGIN_M)
    start = takeoff_column_m(scenario)[1]
    goal = np.asarray(scenario.goal.position_m, float)
    rows = []
    for seed in range(1, runs + 1):
        r = ompl_rrtconnect(world, start, goal, timeout_s=10.0, seed=seed, range_m=range_m)
        if not r.solved:
            continue
        rows.append(
            {
                "solve_s": r.solve_s,
                "simplify_s": r.simplify_s,
                "total_s": r.solve_s + r.simplify_s,
                "wp": len(r.path_m),
                "len": polyline_length_m(r.path_m),
            }
        )
    if not rows:
        return None, "OMPL found no path"
    return {k: median([r[k] for r in rows]) for k in rows[0]}, None


def ms(seconds: float) -> str:
    return f"{seconds * 1000:9.2f}"


def stage_row(name: str, r: dict) -> str:
    """One scene's line of the per-stage tables."""
    return (
        f"{name:26s} {ms(r['rrt_s'])} {ms(r['astar_s'])} {ms(r['bezier_s'])} {ms(r['legs_s'])}"
        f" {ms(r['files_s'])} {ms(r['total_s'])} {r['rrt_wp']:5.0f}/{r['astar_wp']:3.0f}/{r['legs_wp']:4.0f}"
        f" {r['astar_len']:10.1f} {r['flown_len']:10.1f} {r['items']:5.0f}"
    )


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=7, help="plans per scene (median)")
    parser.add_argument("--no-ompl", action="store_true")
    parser.add_argument(
        "--no-fields", action="store_true", help="skip the 1000/5000-obstacle fields"
    )
    parser.add_argument("--dijkstra-runs", type=int, default=3)
    args = parser.parse_args(argv)

    scenes = [
        (p.stem, load_scenario(p)) for p in sorted((TOOLS.parent / "missions").glob("*.yaml"))
    ]
    if not args.no_fields:
        from random_field import random_field_scenario

        for n in (1000, 5000):
            text = yaml.safe_dump(random_field_scenario(n, seed=1))
            scenes.append((f"field-{n}", parse_scenario(text, f"<field {n}>")))

    print(
        f"# mavplan planning benchmark: median of {args.runs} runs per scene (seeds 1..{args.runs}), times in ms"
    )
    print()
    header = (
        f"{'scene':26s} {'rrt':>9s} {'astar':>9s} {'bezier':>9s} {'legs':>9s} {'mission':>9s} {'total':>9s}"
        f" {'wp rrt/A*/legs':>15s} {'A* len m':>10s} {'flown m':>10s} {'items':>5s}"
    )
    print("## mavplan (multi-RRT + improved A* + Bezier + legs + files)")
    print(header)
    results = {}
    for name, scenario in scenes:
        r = bench_mavplan(scenario, args.runs)
        results[name] = r
        print(stage_row(name, r))
    print()
    print(
        "## baseline: RRT + Dijkstra over the RRT graph (paper Table 4), then Bezier + legs + files"
    )
    print(header)
    dijkstra = {}
    for name, scenario in scenes:
        if name.startswith("field-"):
            continue
        r = bench_mavplan(scenario, args.dijkstra_runs, algorithm="rrt-dijkstra")
        dijkstra[name] = r
        print(stage_row(name, r))
    print()
    print(
        "## ratios: multi-RRT + improved A* vs RRT + Dijkstra (paper: 0.225 s vs 12.804 s = 0.018)"
    )
    for name, r in dijkstra.items():
        mine = results[name]["rrt_s"] + results[name]["astar_s"]
        base = r["rrt_s"] + r["astar_s"]
        print(
            f"{name:26s} time ratio {mine / base:7.3f}   A* length / Dijkstra length {results[name]['astar_len'] / r['astar_len']:6.3f}"
        )
    if args.no_ompl:
        return 0
    for label, step_of in (
        ("OMPL's default range", lambda sc: None),
        ("range = mavplan's step", default_step_m),
    ):
        print()
        print(
            f"## OMPL RRTConnect ({label}) + PathSimplifier.simplifyMax, same worlds and exact checks"
        )
        print(
            f"{'scene':26s} {'solve':>9s} {'simplify':>9s} {'total':>9s} {'wp':>4s} {'len m':>10s}"
            f" | {'time ratio':>10s} {'len ratio':>9s} {'wp ratio':>8s}  (mavplan RRT+A* / OMPL)"
        )
        for name, scenario in scenes:
            o, why = bench_ompl(scenario, args.runs, range_m=step_of(scenario))
            if o is None:
                print(f"{name:26s} OMPL not run: {why}")
                continue
            r = results[name]
            mine = r["rrt_s"] + r["astar_s"]
            print(
                f"{name:26s} {ms(o['solve_s'])} {ms(o['simplify_s'])} {ms(o['total_s'])} {o['wp']:4.0f} {o['len']:10.1f}"
                f" | {mine / o['total_s']:10.3f} {r['astar_len'] / o['len']:9.3f} {r['astar_wp'] / o['wp']:8.3f}"
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
