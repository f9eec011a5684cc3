"""Planning benchmark: path quality against a near-optimal reference, stage times, OMPL ratios.

Usage::

    python tools/bench.py                       # every scene, 7 runs each, OMPL if installed
    python tools/bench.py --runs 5 --no-ompl --scenes urban
    python tools/bench.py --dijkstra            # also the paper's RRT + Dijkstra baseline
    python tools/bench.py --quality best        # every scene at planner.quality: best

Scenes: every file in ``missions/``, random fields of 10, 100, 1000 and 5000 obstacles
(``tools/random_field.py``, seed 1) and a random urban field of 60 prism buildings.

For each scene it plans ``--runs`` times (seeds 1..runs) and prints the median stage times
(RRT, A*, shortcut, Bezier, legs, mission = build + check + files, whole plan), the median
time of everything before the Bezier stage, and the mean flown length over the seeds (the
mission's own check: takeoff column, waypoints as written, landing column).

The length reference is OMPL's BIT* (asymptotically optimal, path length objective) with
mavplan's exact ``World`` as validity checker and motion validator, run for a fixed time
(``--reference-time``, 10 s) with two seeds, the better path simplified with
``simplifyMax``; plus the same takeoff and landing columns. A route with stops gets one
reference per leg (start -> stops -> goal, as mavplan plans it) plus what its mission flies
besides the legs (the columns of landing stops too, taken from mavplan's seed-1 mission);
OMPL's RRTConnect times are summed over the legs the same way. It is computed once per scene
and cached in ``tools/bench_reference.json`` under a hash of the scene's geometry and the
method, so the bench stays fast; ``--refresh-reference`` recomputes it.

With the ``bench`` extra (OMPL) the time of everything before the Bezier stage is compared
with OMPL's RRTConnect + ``PathSimplifier.simplifyMax`` on the same world (same exact
checks), with OMPL's default range and with mavplan's step as its range. All timings come
from this one process, OMPL's runs interleaved with mavplan's seed by seed, so the ratios
compare like with like under the same load. Nothing here asserts.
"""

from __future__ import annotations

import argparse
import hashlib
import json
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

from mavplan.geometry.world import _SHARED  # noqa: E402
from mavplan.mission.files import write_mission_files  # noqa: E402
from mavplan.pipeline import (  # noqa: E402
    PLANNING_MARGIN_M,
    check_mission,
    default_step_m,
    landing_column_m,
    mission_for_plan,
    plan_path,
    polyline_length_m,
    route_legs,
    takeoff_column_m,
)
from mavplan.planning.anytime import QUALITIES  # noqa: E402
from mavplan.scenario import load_scenario, parse_scenario  # noqa: E402

REFERENCE_FILE = TOOLS / "bench_reference.json"
REFERENCE_METHOD = "BITstar+simplifyMax, exact World checks, best of seeds 1-2"


def median(values):
    return statistics.median(values) if values else float("nan")


def scenes(include_fields: bool = True) -> list[tuple[str, object]]:
    """(name, scenario) for every shipped scene, the random fields and the random urban field."""
    out = [(p.stem, load_scenario(p)) for p in sorted((TOOLS.parent / "missions").glob("*.yaml"))]
    if include_fields:
        from random_field import random_field_scenario, random_urban_scenario

        for n in (10, 100, 1000, 5000):
            text = yaml.safe_dump(random_field_scenario(n, seed=1))
            out.append((f"field-{n}", parse_scenario(text, f"<field {n}>")))
        text = yaml.safe_dump(random_urban_scenario(60, seed=1))
        out.append(("urban-random-60", parse_scenario(text, "<urban 60>")))
    return out


def bench_mavplan(
    scenario, runs: int, algorithm: str | None = None, between=None, quality: str | None = None
) -> dict:
    """Median stage times and the mean flown length of ``runs`` plans (seeds 1..runs), at
    ``quality`` (``planner.quality``; None: the scenario's).

    ``between(seed)``, when given, runs after each plan (the OMPL timings), so that both are
    measured under the same machine load, run by run.
    """
    rows = []
    with tempfile.TemporaryDirectory() as out:
        for seed in range(1, runs + 1):
            if between is not None:
                between(seed)
            # Each plan builds its world as a fresh `mavplan plan` does (the plan and the
            # mission check share it); without this, later seeds would reuse seed 1's.
            _SHARED.clear()
            t0 = time.perf_counter()
            plan = plan_path(scenario, seed=seed, algorithm=algorithm, quality=quality)
            t1 = time.perf_counter()
            mission = mission_for_plan(scenario, plan)
            check = check_mission(scenario, mission, plan)
            write_mission_files(mission, Path(out), scenario.name)
            t2 = time.perf_counter()
            assert check.ok, check.problems
            s = plan.stages
            before_bezier = sum(v.time_s for k, v in s.items() if k not in ("bezier", "legs"))
            rows.append(
                {
                    "rrt_s": s["rrt"].time_s,
                    "astar_s": s["astar"].time_s,
                    "shortcut_s": s["shortcut"].time_s if "shortcut" in s else 0.0,
                    "pre_s": before_bezier,
                    "bezier_s": s["bezier"].time_s,
                    "legs_s": s["legs"].time_s,
                    "mission_s": t2 - t1,
                    "total_s": t2 - t0,
                    "legs_wp": s["legs"].waypoints,
                    "flown_len": check.length_m,
                    "searches": s["rrt"].details.get("searches", 1),
                }
            )
    result = {k: median([r[k] for r in rows]) for k in rows[0]}
    result["flown_len"] = statistics.fmean(r["flown_len"] for r in rows)
    result["flown_len_seed1"] = rows[0]["flown_len"]
    return result


def _planning_world(scenario):
    """The world, start and goal the planner plans in (as ``plan_path`` sets them up)."""
    world = scenario.world(extra_clearance_m=PLANNING_MARGIN_M)
    start = takeoff_column_m(scenario)[1]
    landing = landing_column_m(scenario)  # for end: land the path ends at its top
    goal = np.asarray(scenario.goal.position_m if landing is None else landing[0], float)
    return world, start, goal


def _route(scenario) -> list[tuple[np.ndarray, np.ndarray]]:
    """(start, end) of each leg ``plan_path`` plans (start -> stops -> goal)."""
    return [
        (np.asarray(leg.start_m, float), np.asarray(leg.end_m, float))
        for leg in route_legs(scenario)
    ]


def _fixed_m(scenario) -> float:
    """For a route with stops: what every mission flies besides its planned legs (the takeoff
    column, each landing stop's columns, the landing column), from mavplan's seed-1 mission:
    its flown length minus its legs' polylines (at quality fast: the reference's cache key
    must not depend on planner.quality)."""
    plan = plan_path(scenario, seed=1, quality="fast")
    check = check_mission(scenario, mission_for_plan(scenario, plan), plan)
    return check.length_m - sum(polyline_length_m(p.legs_m) for p in plan.leg_plans)


def _columns_m(scenario) -> float:
    landing = landing_column_m(scenario)
    return polyline_length_m(takeoff_column_m(scenario)) + (
        0.0 if landing is None else polyline_length_m(landing)
    )


def scene_key(scenario, time_s: float) -> str:
    """Hash of what the reference depends on: geometry, clearance, start, goal (for a route
    with stops: every leg's ends and the fixed part), method."""
    world, start, goal = _planning_world(scenario)
    route = _route(scenario)
    fixed = (
        _columns_m(scenario)
        if len(route) == 1
        else ([(a.tolist(), b.tolist()) for a, b in route], round(_fixed_m(scenario), 1))
    )
    text = repr(
        (
            world.bounds,
            world.obstacles,
            world.clearance_m,
            start.tolist(),
            goal.tolist(),
            fixed,
            REFERENCE_METHOD,
            time_s,
        )
    )
    return hashlib.sha256(text.encode()).hexdigest()[:24]


def reference_length(scenario, name: str, time_s: float, refresh: bool) -> float | None:
    """The near-optimal flown length of a scene (cached; None without OMPL)."""
    cache = json.loads(REFERENCE_FILE.read_text()) if REFERENCE_FILE.exists() else {}
    key = scene_key(scenario, time_s)
    if key in cache and not refresh:
        return float(cache[key]["flown_m"])
    try:
        from ompl_baseline import ompl_reference
    except ImportError:
        return None
    world, _, _ = _planning_world(scenario)
    route = _route(scenario)
    paths = []
    for start, goal in route:  # each leg on its own, as mavplan plans it
        best = None
        for seed in (1, 2):
            path = ompl_reference(world, start, goal, time_s=time_s, seed=seed)
            if path is not None and (
                best is None or polyline_length_m(path) < polyline_length_m(best)
            ):
                best = path
        if best is None:
            return None
        paths.append(best)
    planned = sum(polyline_length_m(p) for p in paths)
    flown = planned + (_columns_m(scenario) if len(route) == 1 else _fixed_m(scenario))
    cache = json.loads(REFERENCE_FILE.read_text()) if REFERENCE_FILE.exists() else {}
    cache[key] = {
        "scene": name,
        "method": REFERENCE_METHOD,
        "time_s": time_s,
        "flown_m": round(flown, 3),
        "path_m": np.round(paths[0], 3).tolist()
        if len(paths) == 1
        else [np.round(p, 3).tolist() for p in paths],
    }
    REFERENCE_FILE.write_text(json.dumps(cache, indent=1, sort_keys=True) + "\n")
    return flown


def ompl_timer(scenario):
    """(run(seed), times) for OMPL RRTConnect + simplifyMax with OMPL's default range and
    with mavplan's step as its range; None without OMPL."""
    try:
        from ompl_baseline import ompl_rrtconnect
    except ImportError:
        return None
    world, _, _ = _planning_world(scenario)
    route = _route(scenario)
    times: dict[str, list[float]] = {"default": [], "step": []}

    def run(seed: int) -> None:
        for label, range_m in (("default", None), ("step", default_step_m(scenario))):
            total = 0.0
            for start, goal in route:  # the whole route, leg by leg, as mavplan plans it
                r = ompl_rrtconnect(world, start, goal, timeout_s=10.0, seed=seed, range_m=range_m)
                if not r.solved:
                    break
                total += r.solve_s + r.simplify_s
            else:
                times[label].append(total)

    return run, times


def ms(seconds: float) -> str:
    return f"{seconds * 1000:8.2f}"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=7, help="plans per scene (median)")
    parser.add_argument("--no-ompl", action="store_true", help="skip the RRTConnect timings")
    parser.add_argument("--no-fields", action="store_true", help="only the shipped scenes")
    parser.add_argument("--scenes", default="", help="only scenes whose name contains this")
    parser.add_argument("--reference-time", type=float, default=10.0)
    parser.add_argument("--refresh-reference", action="store_true")
    parser.add_argument("--dijkstra", action="store_true", help="also RRT + Dijkstra")
    parser.add_argument(
        "--quality",
        choices=QUALITIES,
        help="planner.quality for every scene (default: each scenario's own)",
    )
    args = parser.parse_args(argv)

    selected = [(n, s) for n, s in scenes(not args.no_fields) if args.scenes in n]
    print(
        f"# mavplan planning benchmark: median of {args.runs} runs per scene "
        f"(seeds 1..{args.runs}), times in ms; flown length = mean over the seeds; "
        f"planner.quality {args.quality or 'as each scenario gives'}"
    )
    print(
        f"# reference: {REFERENCE_METHOD}, {args.reference_time:g} s (cached in {REFERENCE_FILE.name})"
    )
    print()
    print(
        f"{'scene':24s} {'rrt':>8s} {'astar':>8s} {'shortc':>8s} {'bezier':>8s} {'legs':>8s}"
        f" {'mission':>8s} {'total':>8s} {'pre-Bez':>8s} {'legs':>4s}"
        f" {'flown m':>9s} {'ref m':>9s} {'ratio':>6s} {'s1 rat':>6s}"
        f" {'/RRTC':>6s} {'/RRTCs':>6s} {'srch':>4s}"
    )
    ratios = []
    for name, scenario in selected:
        ref = reference_length(scenario, name, args.reference_time, args.refresh_reference)
        timer = None if args.no_ompl else ompl_timer(scenario)
        r = bench_mavplan(
            scenario, args.runs, between=timer[0] if timer else None, quality=args.quality
        )
        ratio = r["flown_len"] / ref if ref else float("nan")
        ratio1 = r["flown_len_seed1"] / ref if ref else float("nan")
        if ref:
            ratios.append(ratio)
        o_default = o_step = None
        if timer is not None:
            o_default = median(timer[1]["default"]) if timer[1]["default"] else None
            o_step = median(timer[1]["step"]) if timer[1]["step"] else None
        rel = [f"{r['pre_s'] / o:6.3f}" if o else "   n/a" for o in (o_default, o_step)]
        print(
            f"{name:24s} {ms(r['rrt_s'])} {ms(r['astar_s'])} {ms(r['shortcut_s'])}"
            f" {ms(r['bezier_s'])} {ms(r['legs_s'])} {ms(r['mission_s'])} {ms(r['total_s'])}"
            f" {ms(r['pre_s'])} {r['legs_wp']:4.0f} {r['flown_len']:9.1f}"
            f" {ref if ref else float('nan'):9.1f} {ratio:6.3f} {ratio1:6.3f} {rel[0]} {rel[1]}"
            f" {r['searches']:4.1f}",
            flush=True,
        )
    if ratios:
        print()
        print(
            f"mean length ratio {statistics.fmean(ratios):.4f}, worst {max(ratios):.4f} "
            f"over {len(ratios)} scenes"
        )
    print()
    print(
        "columns: pre-Bez = every stage before the Bezier stage; ratio = mean flown length over "
        "the seeds / reference, s1 rat = seed 1's; /RRTC = pre-Bez / OMPL RRTConnect + "
        "simplifyMax (OMPL's default range), /RRTCs = the same with range = mavplan's step; "
        "srch = median searches run per plan (planner.quality)"
    )
    if args.dijkstra:
        print()
        print(
            "## RRT + Dijkstra over the RRT graph (paper Table 4: one search, planner.quality "
            "fast), then Bezier + legs + mission"
        )
        for name, scenario in selected:
            if name.startswith("field-"):
                continue
            r = bench_mavplan(scenario, min(args.runs, 3), algorithm="rrt-dijkstra", quality="fast")
            print(f"{name:24s} total {ms(r['total_s'])} ms, flown {r['flown_len']:9.1f} m")
    return 0


if __name__ == "__main__":
    sys.exit(main())
