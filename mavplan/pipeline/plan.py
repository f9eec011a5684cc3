"""Planning the flown geometry: each leg searched, refined, smoothed and sampled, the legs
joined into one :class:`PlanResult` with a report per stage."""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from mavplan.errors import PlanningError, ScenarioError
from mavplan.pipeline.route import (
    RouteLeg,
    bearing_deg,
    curve_points_m,
    default_step_m,
    landing_column_m,
    planning_world,
    polyline_length_m,
    route_legs,
    takeoff_column_m,
)
from mavplan.pipeline.rtl import check_rtl
from mavplan.planning import (
    ALGORITHMS,
    PLANNERS,
    Deadline,
    RrtResult,
    SmoothPath,
    sample_legs,
    smooth_path,
)
from mavplan.planning.anytime import QUALITIES, SEARCHES, best_of_searches
from mavplan.planning.budget import MAX_STEPS_PER_SCENE
from mavplan.scenario import Scenario


@dataclass(frozen=True)
class StageReport:
    """What one planning stage produced: waypoint count, path length, time."""

    name: str
    waypoints: int
    length_m: float
    time_s: float
    details: dict = field(default_factory=dict)

    def as_json(self) -> dict:
        return {
            "waypoints": self.waypoints,
            "length_m": round(self.length_m, 3),
            "time_s": round(self.time_s, 6),
            **self.details,
        }


@dataclass(frozen=True)
class PlanResult:
    """The planned geometry, in local ENU metres, and a report per stage.

    Attributes:
        scenario: what was planned.
        seed: the RRT seed used.
        algorithm: one of :data:`ALGORITHMS`.
        takeoff_column_m: (2, 3) start -> top of the takeoff column.
        landing_column_m: (2, 3) for ``end: land``, the vertical column the mission descends:
            its top (the higher of the goal and the approach point) -> the landing point on
            the surface; else None. See :func:`landing_column_m`.
        rrt_path_m, astar_path_m: the search stages' waypoints (the A*'s before tightening).
        smooth: the Bezier stage's :class:`~mavplan.planning.SmoothPath`.
        legs_m: (k, 3) the flown waypoints, first = top of the takeoff column, last = goal
            (for ``end: land``, the landing column's top; the builder adds the approach point).
        stages: ``rrt``, ``astar``, ``shortcut`` (not for ``rrt-dijkstra``), ``bezier`` and
            ``legs`` reports (for the whole route).
        rrt: the search's trees (every node and its parent, ``tree_sizes``), for figures (with
            ``stops``, the first leg's; each leg's is in ``leg_plans``).
        leg_plans: with ``stops``, each leg's own result (start -> stops[0] -> ... -> goal);
            ``smooth`` is then the first leg's. Empty for a route of one leg.
        stop_indices: with ``stops``, the index in ``legs_m`` of each stop's waypoint (for a
            ``land: true`` stop, the top of its landing column; the next point is the top of
            its takeoff column).
        goal_index: for ``end: return``, the index in ``legs_m`` of the goal (the way home
            follows); else None.
    """

    scenario: Scenario
    seed: int
    algorithm: str
    takeoff_column_m: np.ndarray
    landing_column_m: np.ndarray | None
    rrt_path_m: np.ndarray
    astar_path_m: np.ndarray
    smooth: SmoothPath
    legs_m: np.ndarray
    stages: dict[str, StageReport]
    rrt: RrtResult | None = None
    leg_plans: tuple[PlanResult, ...] = ()
    stop_indices: tuple[int, ...] = ()
    goal_index: int | None = None

    @property
    def planning_time_s(self) -> float:
        return sum(s.time_s for s in self.stages.values())


def _joined_stages(per_leg: list[dict[str, StageReport]]) -> dict[str, StageReport]:
    """One report per stage for the whole route: counts, lengths and times added up."""
    if len(per_leg) == 1:
        return per_leg[0]
    out = {}
    for name, first in per_leg[0].items():
        reports = [stages[name] for stages in per_leg]
        details: dict = {}
        for key, value in first.details.items():
            values = [r.details[key] for r in reports]
            if isinstance(value, list):
                same = all(len(v) == len(value) for v in values)
                details[key] = (
                    [sum(col) for col in zip(*values, strict=True)]
                    if same and key == "tree_sizes"
                    else [x for v in values for x in v]
                )
            else:
                details[key] = sum(values)
        details["legs"] = len(reports)
        out[name] = StageReport(
            first.name,
            sum(r.waypoints for r in reports),
            sum(r.length_m for r in reports),
            sum(r.time_s for r in reports),
            details,
        )
    return out


def plan_path(
    scenario: Scenario,
    *,
    seed: int | None = None,
    algorithm: str | None = None,
    quality: str | None = None,
    clock: Callable[[], float] = time.perf_counter,
) -> PlanResult:
    """Plan the flown geometry of a scenario, leg by leg (start -> stops -> goal): search,
    refine, smooth and sample legs for each, joined into one path.

    Args:
        scenario: a validated scenario.
        seed: overrides ``planner.seed`` (same seed and file, same path, bit for bit).
        algorithm: overrides ``planner.algorithm``: ``multi-rrt`` (the paper: multi-RRT then
            improved A*), ``rrt`` (single-tree RRT then improved A*) or ``rrt-dijkstra`` (the
            paper's Table 4 baseline: RRT then Dijkstra over the RRT graph).
        quality: overrides ``planner.quality``: ``fast`` (one search per leg), ``balanced``
            or ``best`` (more independent searches, the shortest refined path kept;
            :mod:`mavplan.planning.anytime`).
        clock: the timer for stage times and the ``planner.timeout`` deadline (for the whole
            route).

    Returns:
        A :class:`PlanResult`; ``leg_plans`` holds each leg's, ``stop_indices`` where each stop
        is in ``legs_m``.

    Raises:
        ScenarioError: ``planner.step`` or ``mission.path_tolerance`` beyond the work caps
            (exit status 2).
        PlanningError: no collision-free path within ``max_iterations`` / ``timeout``, or for
            ``end: rtl`` the autopilot's own return would hit something (exit 3).
    """
    algorithm = algorithm or scenario.planner.algorithm
    if algorithm not in ALGORITHMS:
        raise ValueError(
            f"unknown algorithm {algorithm!r}; expected one of {', '.join(ALGORITHMS)}"
        )
    quality = quality or scenario.planner.quality
    if quality not in QUALITIES:
        raise ValueError(f"unknown quality {quality!r}; expected one of {', '.join(QUALITIES)}")
    seed = scenario.planner.seed if seed is None else int(seed)
    if scenario.mission.end == "rtl":
        check_rtl(scenario)
    step_m = default_step_m(scenario)
    diagonal_m = float(np.linalg.norm(np.subtract(scenario.bounds.max_m, scenario.bounds.min_m)))
    if diagonal_m / step_m > MAX_STEPS_PER_SCENE:
        raise ScenarioError(
            scenario.source,
            "planner.step",
            f"{step_m:g} m is too small for a flight volume whose diagonal is {diagonal_m:g} m; "
            f"the smallest accepted is {diagonal_m / MAX_STEPS_PER_SCENE:.6g} m",
        )
    rng = np.random.default_rng(seed)
    # One deadline for the whole route: planner.timeout covers every leg and stage.
    deadline = Deadline(clock() + scenario.planner.timeout_s, clock)
    legs = route_legs(scenario)
    world = planning_world(scenario)
    plans = []
    for k, leg in enumerate(legs):
        start_heading = scenario.start.heading_deg if k == 0 else legs[k - 1].end_heading_deg
        before = "start" if k == 0 else _leg_end_name(scenario, legs[k - 1])
        what = (
            ""
            if len(legs) == 1
            else f" (leg {k + 1} of {len(legs)}: {before} -> {_leg_end_name(scenario, leg)})"
        )
        plans.append(
            _plan_leg(
                scenario,
                world,
                leg,
                start_heading,
                rng,
                deadline,
                algorithm,
                seed,
                clock,
                what,
                searches=SEARCHES[quality],
                extra_rng=_extra_rng(seed, k),
            )
        )
    if len(plans) == 1:
        return plans[0]
    # A leg from a stop flown through starts where the one before ended: one waypoint there.
    # After a landing stop the next leg starts at the top of its takeoff column instead.
    pieces, stop_indices, count, goal_index = [], [], 0, None
    for k, (plan, leg) in enumerate(zip(plans, legs, strict=True)):
        stop_before = legs[k - 1].stop if k > 0 else None
        joined = k > 0 and (stop_before is None or not scenario.stops[stop_before].land)
        piece = plan.legs_m[1:] if joined else plan.legs_m
        pieces.append(piece)
        count += len(piece)
        if leg.stop is not None:
            stop_indices.append(count - 1)
        elif not leg.final:
            goal_index = count - 1  # end: return: the goal, before the way home
    first = plans[0]
    return dataclasses.replace(
        first,
        rrt_path_m=np.vstack([p.rrt_path_m for p in plans]),
        astar_path_m=np.vstack([p.astar_path_m for p in plans]),
        legs_m=np.vstack(pieces),
        landing_column_m=plans[-1].landing_column_m,
        stages=_joined_stages([p.stages for p in plans]),
        leg_plans=tuple(plans),
        stop_indices=tuple(stop_indices),
        goal_index=goal_index,
    )


def _leg_end_name(scenario: Scenario, leg: RouteLeg) -> str:
    if leg.stop is not None:
        return f"stops[{leg.stop}]"
    returning = scenario.mission.end == "return" and leg.final
    return "home (end: return)" if returning else "goal"


def _extra_rng(seed: int, leg: int) -> Callable[[int], np.random.Generator]:
    """The generator of search ``k`` > 0 of leg ``leg`` (``planner.quality``): its own stream
    of the seed (a spawn key no plain ``default_rng(seed)`` has), so the first search of
    every leg draws exactly what a single search does."""
    return lambda k: np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(leg, k)))


def _plan_leg(
    scenario: Scenario,
    world,
    leg: RouteLeg,
    start_heading: float | None,
    rng: np.random.Generator,
    deadline: Deadline,
    algorithm: str,
    seed: int,
    clock: Callable[[], float],
    what: str = "",
    *,
    searches: int = 1,
    extra_rng: Callable[[int], np.random.Generator] | None = None,
) -> PlanResult:
    """One leg: search, refine, smooth, sample legs (the paper's pipeline) in ``world`` (the
    scenario's, with the planner's margin). With ``searches`` > 1, that many independent
    searches and refinements (search ``k`` > 0 drawing from ``extra_rng(k)``), the shortest
    refined path kept (:func:`~mavplan.planning.anytime.best_of_searches`); only the kept
    one is smoothed."""
    # The columns were checked when the scenario was validated (with this margin).
    takeoff = takeoff_column_m(scenario)
    landing = landing_column_m(scenario) if leg.final else None

    goal_m, start_m = leg.end_m, leg.start_m
    if start_heading is None:
        start_heading = bearing_deg(start_m, goal_m)
    step_m = default_step_m(scenario)
    if extra_rng is None:
        extra_rng = _extra_rng(seed, 0)
    choice = best_of_searches(
        PLANNERS[algorithm].run,
        world,
        start_m,
        goal_m,
        rng,
        extra_rng,
        searches=searches,
        step_m=step_m,
        max_iterations=scenario.planner.max_iterations,
        start_heading_deg=start_heading,
        goal_heading_deg=leg.end_heading_deg,
        deadline=deadline,
        what=what,
    )
    search = choice.result
    if not search.success or search.path is None or search.search_path is None:
        raise PlanningError(
            f"{scenario.source}: no collision-free path from {np.round(start_m, 2).tolist()} to "
            f"{np.round(goal_m, 2).tolist()}{what}: {search.summary} (max_iterations "
            f"{scenario.planner.max_iterations}, timeout {scenario.planner.timeout_s:g} s, "
            f"step {step_m:g} m, seed {seed})"
        )
    rrt_path = search.search_path
    refined = search.path
    t2 = clock()

    tolerance_m = float(scenario.mission.path_tolerance_m)
    # The legs are cut from dense curve samples whose chords stay within sample_error_m of the
    # curve; a curve that keeps clearance + sample_error_m therefore always has free legs
    # (every chord between neighbouring samples is free), whatever the tolerance.
    sample_error_m = tolerance_m / 10.0
    smooth = smooth_path(
        world,
        refined,
        alpha=0.5,
        required_clearance_m=world.clearance_m + sample_error_m,
        deadline=deadline,
    )
    t3 = clock()
    try:
        legs = sample_legs(
            world,
            smooth,
            path_tolerance_m=tolerance_m,
            max_sample_error_m=sample_error_m,
            deadline=deadline,
        )
    except ValueError as error:  # the tolerance asks for more samples than the cap
        raise ScenarioError(
            scenario.source,
            "mission.path_tolerance",
            f"{tolerance_m:g} m is too fine for this path (legs are cut from samples a tenth "
            f"of it apart): {error}",
        ) from None
    t4 = clock()

    pieces = smooth.pieces
    times = search.stage_times_s
    refine_name = "astar" if algorithm != "rrt-dijkstra" else "dijkstra"
    astar_path = search.stage_paths.get("astar", refined)
    stages = {
        "rrt": StageReport(
            "rrt",
            len(rrt_path),
            polyline_length_m(rrt_path),
            times.get("rrt", 0.0),
            {
                # The kept search's; "searches" ran (planner.quality), "searches_skipped"
                # did not (the best was already near the straight line).
                "iterations": int(search.iterations),
                "tree_sizes": list(search.tree_sizes),
                "searches": len(choice.lengths_m),
                "searches_skipped": choice.skipped,
                "chosen_search": [choice.chosen + 1],
                "search_lengths_m": [
                    round(x, 3) if math.isfinite(x) else None for x in choice.lengths_m
                ],
            },
        ),
        "astar": StageReport(
            refine_name,
            len(astar_path),
            polyline_length_m(astar_path),
            times.get(refine_name, 0.0),
        ),
    }
    if "shortcut" in times:
        stages["shortcut"] = StageReport(
            "shortcut", len(refined), polyline_length_m(refined), times["shortcut"]
        )
    stages |= {
        "bezier": StageReport(
            "bezier",
            len(legs),
            polyline_length_m(curve_points_m(smooth)),
            t3 - t2,
            {
                "pieces": len(pieces),
                "alphas": [round(float(p.alpha), 3) for p in pieces],
                "fallbacks": sum(bool(p.fell_back) for p in pieces),
                "alpha_tries": int(smooth.alpha_tries),
            },
        ),
        "legs": StageReport("legs", len(legs), polyline_length_m(legs), t4 - t3),
    }
    return PlanResult(
        scenario=scenario,
        seed=seed,
        algorithm=algorithm,
        takeoff_column_m=takeoff,
        landing_column_m=landing,
        rrt_path_m=rrt_path,
        astar_path_m=np.asarray(astar_path, dtype=float),
        smooth=smooth,
        legs_m=np.asarray(legs, dtype=float),
        stages=stages,
        rrt=search.rrt,
    )


def legs_deviation_m(plan: PlanResult, samples: int = 100) -> float:
    """Largest distance from a densely sampled point of the smoothed curve to the flown legs
    (for a route with stops, of each leg's curve to that leg's legs)."""
    if plan.leg_plans:
        return max(legs_deviation_m(p, samples) for p in plan.leg_plans)
    curve = curve_points_m(plan.smooth, samples)
    legs = plan.legs_m
    a, b = legs[:-1], legs[1:]
    ab = b - a
    denom = np.maximum((ab * ab).sum(axis=1), 1e-12)
    # (curve point, leg) arrays, one coordinate at a time and summed x, y, z in that order:
    # the numbers of the (points, legs, 3) form, without its temporaries; the square root is
    # taken of the result only (it is monotone).
    rel = [curve[:, c, None] - a[None, :, c] for c in range(3)]
    t = rel[0] * ab[None, :, 0]
    t += rel[1] * ab[None, :, 1]
    t += rel[2] * ab[None, :, 2]
    t /= denom[None]
    np.clip(t, 0.0, 1.0, out=t)
    d2 = np.zeros_like(t)
    for c in range(3):
        off = curve[:, c, None] - (a[None, :, c] + t * ab[None, :, c])
        d2 += off * off
    return float(np.sqrt(d2.min(axis=1).max()))
