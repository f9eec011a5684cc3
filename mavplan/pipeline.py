"""The main job as Python steps: scenario -> path -> mission -> checked mission -> files.

Each step is a function the CLI only calls, so a script can run, replace or skip any of them::

    scenario = load_scenario("missions/paper-case-1.yaml")
    plan = plan_path(scenario)                  # multi-RRT -> improved A* -> Bezier -> legs
    mission = mission_for_plan(scenario, plan)  # MAVLink items, WGS84
    check = check_mission(scenario, mission)    # the invariants, on the written numbers
    write_mission_files(mission, "out", scenario.name)

The planner keeps :data:`PLANNING_MARGIN_M` more than the scenario's clearance so that the
1e-7 degree quantisation of latitude/longitude (about 1 cm) and float32 altitudes cannot eat
into the clearance (validation asks the same of start, goal and the takeoff column, which are
not planned; the landing column is checked here, before planning). :func:`check_mission` then
verifies the exact clearance on the numbers that were actually written, after converting them
back to ENU; for the bounds it allows :data:`QUANTISATION_M`, so that a goal on a face of the
volume (the floor, z = 0, is the natural landing point) whose written latitude rounds a few
millimetres outside still passes.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from mavplan import geometry
from mavplan.errors import PlanningError, ScenarioError
from mavplan.geodesy import LocalFrame
from mavplan.mission.airspace import (
    Airspace,
    airspace_items,
    fence_circle_from_local,
    fence_polygon_from_local,
    fence_violations,
    inclusion_polygon_for_bounds,
    rally_point_from_local,
)
from mavplan.mission.builder import StopItems, build_mission
from mavplan.mission.items import POSITION_COMMANDS, Mission, deg_to_e7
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
from mavplan.scenario import Scenario, Stop, geometry_checks
from mavplan.validation import PLANNING_MARGIN_M, QUANTISATION_M
from mavplan.vehicles import autopilot_dialect, frame_profile

if TYPE_CHECKING:
    from mavplan.failsafe import FailsafeReport

__all__ = ["ALGORITHMS"]  # re-exported from mavplan.planning.registry for the CLI

#: RRT step when the scenario gives none: a twentieth of the flight volume's largest side
#: (200 m in the paper's 4000 m cube).
STEP_FRACTION_OF_SCENE = 1 / 20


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


@dataclass(frozen=True)
class MissionCheck:
    """The mission invariants (README.md, "What it does") evaluated on a built mission (converted back to ENU).

    Attributes:
        flown_m: (k, 3) the flown vertices: the start, the takeoff item, the waypoints, and
            for ``end: land`` the landing point below the last waypoint (the approach point).
        length_m: length of the flown geometry (columns included).
        min_clearance_m: smallest distance of any flown leg to any obstacle (inf if none).
        problems: each violated invariant, in words; empty when the mission is good.
    """

    flown_m: np.ndarray
    length_m: float
    min_clearance_m: float
    problems: tuple[str, ...]

    @property
    def ok(self) -> bool:
        return not self.problems


def polyline_length_m(points_m: np.ndarray) -> float:
    """Length of a polyline.

    >>> polyline_length_m(np.array([[0, 0, 0], [3, 4, 0], [3, 4, 12]]))
    17.0
    """
    points_m = np.asarray(points_m, dtype=float)
    if len(points_m) < 2:
        return 0.0
    return float(np.linalg.norm(np.diff(points_m, axis=0), axis=1).sum())


def bearing_deg(from_m, to_m) -> float:
    """Compass bearing (clockwise from north) of the horizontal line from ``from_m`` to ``to_m``.

    >>> bearing_deg((0, 0, 0), (1, 1, 5))
    45.0
    """
    dx, dy = float(to_m[0] - from_m[0]), float(to_m[1] - from_m[1])
    if dx == 0.0 and dy == 0.0:
        return 0.0
    return math.degrees(math.atan2(dx, dy)) % 360.0


def curve_points_m(smooth, samples_per_piece: int = 400) -> np.ndarray:
    """Dense points along a smoothed path, ``samples_per_piece`` per Bezier piece."""
    n = len(smooth.pieces)
    return np.asarray(smooth.points(np.linspace(0.0, n, n * samples_per_piece + 1)), dtype=float)


def default_step_m(scenario: Scenario) -> float:
    """The RRT step: the scenario's, else a twentieth of the flight volume's largest side."""
    if scenario.planner.step_m is not None:
        return float(scenario.planner.step_m)
    extent = np.asarray(scenario.bounds.max_m, float) - np.asarray(scenario.bounds.min_m, float)
    return float(extent.max() * STEP_FRACTION_OF_SCENE)


def takeoff_column_m(scenario: Scenario) -> np.ndarray:
    """Start position -> the start's x, y at the higher of its z and the takeoff altitude."""
    start = np.asarray(scenario.start.position_m, dtype=float)
    top = start.copy()
    top[2] = max(start[2], float(scenario.mission.takeoff_altitude_m))
    return np.stack([start, top])


def landing_at_m(scenario: Scenario, point) -> geometry_checks.Landing:
    """The landing at ``point`` (the goal, a ``land: true`` stop): the first surface under it
    (a roof or the ground), the approach point and the column's top
    (:func:`mavplan.scenario.geometry_checks.landing_at`)."""
    return geometry_checks.landing_at(
        point,
        scenario.bounds,
        scenario.obstacles,
        scenario.clearance_m,
        scenario.mission.landing_approach_m,
    )


def final_landing(scenario: Scenario) -> geometry_checks.Landing | None:
    """Where the mission finally lands: at the goal (``end: land``), back at the start
    (``end: return``, at the start's own height), else None."""
    if scenario.mission.end == "land":
        return landing_at_m(scenario, scenario.goal.position_m)
    if scenario.mission.end == "return":
        return geometry_checks.landing_at(
            scenario.start.position_m,
            scenario.bounds,
            scenario.obstacles,
            scenario.clearance_m,
            scenario.mission.landing_approach_m,
            at_point=True,
        )
    return None


def landing_surface_z_m(scenario: Scenario) -> float:
    """The z of the surface the mission lands on at the end (``end: land``: the top of the
    obstacle below the goal, or the ground, z = 0 or ``bounds.min`` z when higher;
    ``end: return``: the start's)."""
    landing = final_landing(scenario) or landing_at_m(scenario, scenario.goal.position_m)
    return landing.surface_z_m


def landing_approach_m(scenario: Scenario) -> float:
    """``mission.landing_approach``, else the larger of the clearance and 5 m."""
    return geometry_checks.landing_approach_height_m(
        scenario.mission.landing_approach_m, scenario.clearance_m
    )


def landing_approach_point_m(scenario: Scenario) -> np.ndarray:
    """The approach point: straight above the landing point, ``landing_approach`` metres above
    the surface. The mission's last waypoint; NAV_LAND descends the column from there."""
    landing = final_landing(scenario) or landing_at_m(scenario, scenario.goal.position_m)
    point = np.asarray(landing.point_m, dtype=float).copy()
    point[2] = landing.approach_z_m
    return point


def landing_column_m(scenario: Scenario) -> np.ndarray | None:
    """For ``end: land`` (``end: return``), the vertical column at the goal's (the start's)
    x, y that the mission descends: from its top (the planned path ends there: the higher of
    the point and the approach point, and on a roof at least the clearance above it) down to
    the landing surface; None for the other ends. A goal above the approach point is flown to,
    then the mission descends to the approach point and lands; a goal below it (near the
    surface) is the landing point itself, reached by the vertical descent from the approach."""
    landing = final_landing(scenario)
    return None if landing is None else np.array(landing.column_m(), dtype=float)


def rtl_altitude_m(scenario: Scenario) -> float:
    """``mission.rtl_altitude``, else the autopilot's default return altitude above home.

    Raises:
        ScenarioError: neither is known (an autopilot without a default).
    """
    given = scenario.mission.rtl_altitude_m
    default = autopilot_dialect(scenario.vehicle.autopilot).rtl_altitude_m
    if given is None and default is None:
        raise ScenarioError(
            scenario.source,
            "mission.rtl_altitude",
            f"is required for end: rtl on {scenario.vehicle.autopilot} (no known default)",
        )
    chosen = given if given is not None else default
    assert chosen is not None  # both None was refused above
    return float(chosen)


def rally_surface_m(scenario: Scenario, point_m) -> tuple[float, int]:
    """The surface a return to the rally point ``point_m`` lands on: ``(z, i)``, the top face
    of ``planning_obstacles()[i]`` under the point, or ``(z, -1)`` for the ground
    (``geometry_checks.landing_surface``). Both autopilots land there: PX4 at the end of
    Return mode, ArduCopter with ``RTL_ALT_FINAL`` 0, its default (``docs/airspace.md``)."""
    return geometry_checks.landing_surface(point_m, scenario.bounds, scenario.planning_obstacles())


def rally_item_alt_rel_m(scenario: Scenario, point_m) -> float:
    """The altitude above home a rally item carries for the scenario's autopilot
    (``docs/airspace.md``, section 9).

    PX4 takes it for the place it lands (its return altitude is ``RTL_RETURN_ALT`` above
    that), so it gets the surface under the point; ArduPilot takes it for the least altitude
    to return at, so it gets the point's z. Both relative to the
    start (home)."""
    home_z = float(scenario.start.position_m[2])
    if scenario.vehicle.autopilot == "px4":
        return rally_surface_m(scenario, point_m)[0] - home_z
    return float(point_m[2]) - home_z


def rtl_path_m(scenario: Scenario, from_m, to_m=None, model: str | None = None) -> np.ndarray:
    """What the autopilot flies on return to launch from ``from_m`` to home (``to_m`` None) or
    to the rally point ``to_m``: the return model of ``model``'s dialect (default the
    scenario's autopilot; :mod:`mavplan.dialects.returns`, the one rule for ``end: rtl``, the
    estimate and the failsafe check of every point): climb straight up to the return
    altitude (never down), straight to above the destination at that altitude, descend and
    land on the surface there. Shape (4, 3): the start, the top of the climb, above the
    destination, the touchdown (``docs/airspace.md``, section 9)."""
    from mavplan.failsafe import return_targets  # noqa: PLC0415

    dialect = autopilot_dialect(model or scenario.vehicle.autopilot)
    returns = dialect.return_model
    here = np.asarray(from_m, dtype=float)
    if returns is None:  # no known model: straight up, across, down (the simplest return)
        start = np.asarray(scenario.start.position_m, dtype=float)
        end = start if to_m is None else np.asarray(to_m, dtype=float)
        z = max(float(here[2]), float(start[2]) + rtl_altitude_m(scenario))
        return np.array([here, [here[0], here[1], z], [end[0], end[1], z], end])
    home, rally, _, home_z = return_targets(scenario, returns)
    if to_m is None:
        destination = -1
    else:
        point = np.asarray(to_m, dtype=float)
        known = [k for k, p in enumerate(scenario.rally_m) if np.allclose(p, point)]
        if known:
            destination = known[0]
        else:
            surface_z = rally_surface_m(scenario, point)[0]
            rally = [*rally, returns.rally_target(point, surface_z, home_z)]
            destination = len(rally) - 1
    params = returns.params_for(rtl_altitude_m(scenario))
    path, _ = returns.path_m(here, home, rally, home_z, params, destination)
    return path[[0, 1, 2, 4]]


def rtl_destination_m(scenario: Scenario, from_m) -> np.ndarray | None:
    """Where the scenario's autopilot returns to from ``from_m`` by its own rule: None for
    home, else the rally point (:meth:`~mavplan.dialects.returns.ReturnModel.choose`)."""
    from mavplan.failsafe import return_targets  # noqa: PLC0415

    returns = autopilot_dialect(scenario.vehicle.autopilot).return_model
    if returns is None or not scenario.rally_m:
        return None
    home, rally, _, _ = return_targets(scenario, returns)
    params = returns.params_for(rtl_altitude_m(scenario))
    k = int(returns.choose(np.asarray(from_m, dtype=float)[None, :2], home, rally, params)[0])
    return None if k < 0 else np.asarray(scenario.rally_m[k], dtype=float)


_RTL_PARTS = ("the climb above the goal", "the straight line home", "the descent at home")
_RALLY_PARTS = (
    "the climb above the goal",
    "the straight line to the rally point",
    "the descent and landing at the rally point",
)


def rtl_problems(scenario: Scenario, from_m, world=None, to_m=None, model=None) -> list[str]:
    """Where the autopilot's own return from ``from_m`` (:func:`rtl_path_m`; to ``to_m``, a
    rally point, when given, as ``model`` flies it) leaves ``bounds`` or comes within the
    clearance of an obstacle, each in words naming it. The landing at a rally point may touch
    the roof it lands on, and only that one (as a landing stop's column)."""
    world = world or scenario.world()
    path = rtl_path_m(scenario, from_m, to_m, model)
    problems = []
    ceiling = float(scenario.bounds.max_m[2])
    if path[1][2] > ceiling + QUANTISATION_M:
        problems.append(f"climbs to z {path[1][2]:g}, above bounds.max z {ceiling:g}")
    roof = -1 if to_m is None else rally_surface_m(scenario, to_m)[1]
    parts = _RTL_PARTS if to_m is None else _RALLY_PARTS
    for k, (part, a, b) in enumerate(zip(parts, path[:-1], path[1:], strict=True)):
        skip = roof if k == 2 else -1  # the landing column stands on the roof
        part_world = geometry_checks.without(world, skip)
        if np.allclose(a, b) or part_world.segment_clearance(a, b) >= scenario.clearance_m:
            continue
        # Which obstacle (one world per obstacle: only for a return that is not clear).
        i, d = geometry_checks.nearest_obstacle_to_segment(part_world, a, b)
        i += 1 if 0 <= skip <= i else 0  # back to an index of planning_obstacles()
        if i >= 0 and d < scenario.clearance_m:
            onto = f" onto {scenario.obstacle_label(roof)}" if k == 2 and roof >= 0 else ""
            problems.append(
                f"{part}{onto} ({np.round(a, 1).tolist()} -> {np.round(b, 1).tolist()}) comes "
                f"within {d:.2f} m of {scenario.obstacle_label(i)} (clearance "
                f"{scenario.clearance_m:g} m)"
            )
    return problems


def rtl_and_rally_problems(scenario: Scenario, from_m, world=None) -> list[str]:
    """:func:`rtl_problems` for the return from ``from_m`` to where the autopilot goes by its
    own rule (:func:`rtl_destination_m`: home, or a rally point, naming it)."""
    to_m = rtl_destination_m(scenario, from_m)
    problems = rtl_problems(scenario, from_m, world, to_m)
    if to_m is None:
        return problems
    i = next(k for k, p in enumerate(scenario.rally_m) if np.allclose(p, to_m))
    return [f"the return to rally[{i}]: {p}" for p in problems]


def check_rtl(scenario: Scenario) -> None:
    """``end: rtl``: refuse (exit 3) a return to launch from the goal that would hit something
    (and a return to any rally point).

    Raises:
        PlanningError: naming what the return would hit and where.
    """
    if scenario.mission.rtl_altitude_auto and scenario.mission.rtl_altitude_m is None:
        return  # the plan picks the altitude that clears every return, this one included
    problems = rtl_and_rally_problems(scenario, scenario.goal.position_m)
    if problems:
        given = scenario.mission.rtl_altitude_m is not None
        source = (
            "mission.rtl_altitude"
            if given
            else (
                f"the {scenario.vehicle.autopilot} default; set mission.rtl_altitude to the "
                "vehicle's own"
            )
        )
        raise PlanningError(
            f"{scenario.source}: end: rtl: the autopilot's return to launch from the goal "
            f"(climb to {rtl_altitude_m(scenario):g} m above home ({source}), straight home, "
            f"descend; to a rally point: see each) is not clear: {'; '.join(problems)}. Plan the "
            "way home with end: return, or change mission.rtl_altitude or the rally points"
        )


def failsafe_check(scenario: Scenario, mission: Mission) -> tuple[FailsafeReport | None, Scenario]:
    """The failsafe returns from every point of the mission's flown route
    (:func:`mavplan.failsafe.failsafe_for`), and the scenario with ``rtl_altitude: auto``
    resolved to the altitude found (the final ``end: rtl`` return and the estimate use it).

    Raises:
        PlanningError: ``mission.failsafe: refuse`` and a return is not clear from some
            point, or the route passes its point of no return (exit 3).
    """
    from mavplan.failsafe import failsafe_for, mission_energy  # noqa: PLC0415

    settings = scenario.mission
    if settings.failsafe == "off" and not settings.rtl_altitude_auto:
        return None, scenario
    report = failsafe_for(
        scenario, flown_geometry_m(scenario, mission), energy=mission_energy(scenario, mission)
    )
    if report is None:
        return None, scenario
    if settings.rtl_altitude_auto:
        resolved = dataclasses.replace(settings, rtl_altitude_m=report.rtl_altitude_m)
        scenario = dataclasses.replace(scenario, mission=resolved)
    if settings.failsafe == "refuse" and not report.ok:
        raise PlanningError(
            f"{scenario.source}: mission.failsafe: refuse: {report.summary_line()}. Nothing "
            "written: raise mission.rtl_altitude (or set it to auto), move the route or the "
            "rally points, or set mission.failsafe: warn"
        )
    return report, scenario


@dataclass(frozen=True)
class RouteLeg:
    """One planned leg of the route start -> stops -> goal, in local metres.

    Attributes:
        start_m: where the leg starts (the top of a takeoff column, or the previous stop).
        end_m: where it ends (a stop, the goal, or the top of a landing column).
        end_heading_deg: the heading wanted at ``end_m``, or None.
        stop: index into ``scenario.stops`` of the stop the leg ends at, or None (the goal).
        final: the last leg (it ends at the goal, or for ``end: return`` back above the start).
    """

    start_m: np.ndarray
    end_m: np.ndarray
    end_heading_deg: float | None
    stop: int | None
    final: bool = True


def stop_takeoff_top_m(scenario: Scenario, landing: geometry_checks.Landing) -> np.ndarray:
    """The top of the takeoff column after a ``land: true`` stop: ``takeoff_altitude`` above the
    surface it stands on."""
    x, y, _ = landing.point_m
    return np.array([x, y, landing.surface_z_m + float(scenario.mission.takeoff_altitude_m)])


def route_legs(scenario: Scenario) -> list[RouteLeg]:
    """The legs to plan: top of the takeoff column -> each stop in order -> the goal (for a
    landing, the top of its column; after a ``land: true`` stop, from the top of its takeoff
    column)."""
    legs = []
    here = takeoff_column_m(scenario)[1]
    for k, stop in enumerate(scenario.stops):
        target = np.asarray(stop.position_m, dtype=float)
        if stop.land:
            stop_landing = landing_at_m(scenario, target)
            target = np.asarray(stop_landing.column_m()[0], dtype=float)
        legs.append(RouteLeg(here, target, stop.heading_deg, k, final=False))
        here = stop_takeoff_top_m(scenario, stop_landing) if stop.land else target
    column = landing_column_m(scenario)
    if scenario.mission.end == "return":
        # The goal is flown through like a stop, then home like any other leg.
        assert column is not None  # end: return lands at the start
        goal = np.asarray(scenario.goal.position_m, dtype=float)
        legs.append(RouteLeg(here, goal, scenario.goal.heading_deg, None, final=False))
        legs.append(RouteLeg(goal, column[0], None, None))
        return legs
    goal = np.asarray(scenario.goal.position_m if column is None else column[0], dtype=float)
    legs.append(RouteLeg(here, goal, scenario.goal.heading_deg, None))
    return legs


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


def planning_world(scenario: Scenario) -> geometry.World:
    """The world the planner searches: the scenario's obstacles and no-fly zones with the
    clearance plus :data:`PLANNING_MARGIN_M`; with ``geofence.inclusion: bounds`` and a margin
    under :data:`~mavplan.scenario.geometry_checks.INCLUSION_EDGE_TOLERANCE_M`, ``bounds``
    drawn in horizontally by the difference, so that no planned leg runs along the edge of the
    written inclusion fence (whose edges are straight in latitude/longitude, not in metres)."""
    world = scenario.world(extra_clearance_m=PLANNING_MARGIN_M)
    fence = scenario.geofence
    if fence is None or fence.inclusion != "bounds":
        return world
    inset = geometry_checks.INCLUSION_EDGE_TOLERANCE_M - fence.margin_m
    if inset <= 0:
        return world
    lo = np.asarray(scenario.bounds.min_m, dtype=float)
    hi = np.asarray(scenario.bounds.max_m, dtype=float)
    lo[:2] += inset
    hi[:2] -= inset
    bounds = geometry.Bounds(tuple(lo.tolist()), tuple(hi.tolist()))
    return geometry.World(bounds, world.obstacles, world.clearance_m)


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


def local_frame(scenario: Scenario) -> LocalFrame:
    """The local frame at the scenario's origin (the home is the start, not the origin).

    One frame per origin, shared: building its PROJ transformer costs more than converting a
    whole mission, and the build, the fence and the check each need it (a frame is not
    changed by its users, and pyproj's transformers are safe to share between threads)."""
    o = scenario.origin
    return _frame_at(o.lat_deg, o.lon_deg, o.alt_amsl_m)


@functools.lru_cache(maxsize=16)
def _frame_at(lat_deg: float, lon_deg: float, alt_amsl_m: float) -> LocalFrame:
    return LocalFrame(lat_deg, lon_deg, alt_amsl_m)


def mission_for_plan(scenario: Scenario, plan: PlanResult) -> Mission:
    """MAVLink mission items for a planned path (takeoff, speed, waypoints, goal yaw, end).

    Raises:
        PlanningError: more items than ``mission.max_items`` (never truncated).
    """
    m = scenario.mission
    returning = m.end == "return"
    mission = build_mission(
        plan.legs_m,
        frame=local_frame(scenario),
        profile=frame_profile(scenario.vehicle.frame),
        dialect=autopilot_dialect(scenario.vehicle.autopilot),
        cruise_speed_m_s=scenario.vehicle.cruise_speed_m_s,
        start_enu_m=np.asarray(scenario.start.position_m, dtype=float),
        takeoff_altitude_m=float(plan.takeoff_column_m[1][2]),
        goal_heading_deg=None if returning else scenario.goal.heading_deg,
        end="land" if returning else m.end,
        altitude_frame=m.altitude_frame,
        acceptance_radius_m=m.acceptance_radius_m,
        max_items=m.max_items,
        landing_enu_m=_landing_point_pair_m(scenario),
        stops=_stop_items(scenario, plan),
    )
    airspace = scene_airspace(scenario)
    try:  # what the autopilot takes (ArduPilot: at most 255 vertices a polygon, ...)
        airspace_items(airspace, scenario.vehicle.autopilot)
    except ValueError as error:
        raise PlanningError(f"{scenario.source}: the fence cannot be sent: {error}") from None
    return dataclasses.replace(mission, airspace=airspace)


def scene_airspace(scenario: Scenario) -> Airspace:
    """The fence and rally points the vehicle gets with the mission (``docs/airspace.md``).

    Polygons: the inclusion polygon round the footprint of ``bounds`` grown by
    ``geofence.margin`` (``geofence.inclusion: bounds``, the default once ``geofence`` is
    given), then the ``no_fly`` polygons in file order; circles: the ``no_fly`` circles in file
    order. The exclusion zones are as given, not inflated (the planner keeps the clearance).
    Rally points are relative to home, the start, at the altitude the autopilot takes them
    for (:func:`rally_item_alt_rel_m`: PX4 the surface under the point, ArduPilot the point's
    z). Without ``geofence`` and ``no_fly`` there is
    no fence; with ``no_fly`` and no ``geofence``, only the exclusion zones.

    The build and the check both ask for it; the last few scenarios' are kept (a scenario is
    immutable, and each entry keeps its scenario alive, so its id cannot be reused meanwhile).
    """
    with _AIRSPACES_LOCK:
        hit = _AIRSPACES.get(id(scenario))
    if hit is not None and hit[0] is scenario:
        return hit[1]
    airspace = _scene_airspace(scenario)
    with _AIRSPACES_LOCK:
        while len(_AIRSPACES) >= _AIRSPACES_KEPT:
            _AIRSPACES.pop(next(iter(_AIRSPACES)))
        _AIRSPACES[id(scenario)] = (scenario, airspace)
    return airspace


_AIRSPACES: dict[int, tuple[Scenario, Airspace]] = {}
_AIRSPACES_KEPT = 4
_AIRSPACES_LOCK = threading.Lock()


def _scene_airspace(scenario: Scenario) -> Airspace:
    if not (scenario.no_fly or scenario.geofence or scenario.rally_m):
        return Airspace()
    frame = local_frame(scenario)
    polygons = []
    fence = scenario.geofence
    if fence is not None and fence.inclusion == "bounds":
        ring = inclusion_polygon_for_bounds(
            scenario.bounds.min_m[:2], scenario.bounds.max_m[:2], fence.margin_m
        )
        polygons.append(fence_polygon_from_local(ring, frame, inclusion=True))
    circles = []
    for i, zone in enumerate(scenario.no_fly):
        try:
            if zone.kind == "circle":
                assert zone.center_xy_m is not None and zone.radius_m is not None
                circles.append(
                    fence_circle_from_local(zone.center_xy_m, zone.radius_m, frame, inclusion=False)
                )
            else:
                assert zone.polygon_xy_m is not None
                polygons.append(fence_polygon_from_local(zone.polygon_xy_m, frame, inclusion=False))
        except ValueError as error:  # a zone too small for the 1e-7 degree grid (~1 cm)
            raise ScenarioError(
                scenario.source,
                f"no_fly[{i}]",
                f"cannot be written as a fence: {error} once on the 1e-7 degree grid of "
                "latitude/longitude (about 1 cm); make the zone larger",
            ) from None
    # The altitude each autopilot takes a rally item's to be (rally_item_alt_rel_m).
    rally = [
        rally_point_from_local((p[0], p[1], rally_item_alt_rel_m(scenario, p)), frame, home_z_m=0.0)
        for p in scenario.rally_m
    ]
    return Airspace(tuple(polygons), tuple(circles), tuple(rally))


def airspace_zone_labels(scenario: Scenario) -> dict[str, str]:
    """How messages name each zone of :func:`scene_airspace` (``polygons[1]`` ->
    ``no_fly[3] "school" (polygon)``)."""
    labels: dict[str, str] = {}
    fence = scenario.geofence
    polygons = 0
    if fence is not None and fence.inclusion == "bounds":
        labels["polygons[0]"] = (
            f"the inclusion fence (bounds grown by geofence.margin {fence.margin_m:g} m)"
        )
        polygons = 1
    circles = 0
    for i, zone in enumerate(scenario.no_fly):
        if zone.kind == "circle":
            labels[f"circles[{circles}]"] = f"the exclusion fence of {zone.label(i)}"
            circles += 1
        else:
            labels[f"polygons[{polygons}]"] = f"the exclusion fence of {zone.label(i)}"
            polygons += 1
    return labels


def _stop_items(scenario: Scenario, plan: PlanResult) -> tuple[StopItems, ...]:
    """What the builder writes at each stop of ``plan`` (its index in ``legs_m``)."""
    out = []
    for stop, index in zip(scenario.stops, plan.stop_indices, strict=True):
        landing = None
        if stop.land:
            at = landing_at_m(scenario, stop.position_m)
            x, y, _ = at.point_m
            landing = np.array([[x, y, at.approach_z_m], [x, y, at.surface_z_m]])
        out.append(
            StopItems(index, stop.hold_s, stop.heading_deg, stop.action == "release", landing)
        )
    if plan.goal_index is not None:  # end: return: the goal is flown through with its heading
        out.append(StopItems(plan.goal_index, heading_deg=scenario.goal.heading_deg))
    return tuple(out)


def _landing_point_pair_m(scenario: Scenario) -> np.ndarray | None:
    """(approach point, landing point) for ``end: land`` and ``end: return``, else None."""
    column = landing_column_m(scenario)
    if column is None:
        return None
    return np.stack([landing_approach_point_m(scenario), column[1]])


def flown_geometry_m(scenario: Scenario, mission: Mission) -> np.ndarray:
    """The geometry an autopilot flies for ``mission``, back in ENU metres.

    Start position, then every position item (takeoff, waypoints, loiter) in order; for each
    LAND the landing point: the LAND item's written latitude/longitude on the first surface
    below the waypoint before it (a roof or the ground: the autopilot descends to there);
    a TAKEOFF after it climbs from there. Altitudes are read in each item's frame from the
    numbers that were written, so quantisation is included: relative altitudes are heights
    above the start (the home), AMSL ones above the geoid.
    """
    return _flown(scenario, mission)[0]


def _flown(scenario: Scenario, mission: Mission) -> tuple[np.ndarray, dict[int, int]]:
    """(:func:`flown_geometry_m`, {segment index: the obstacle it lands on or takes off
    from}): the vertical columns down to a roof and up from it, the only parts allowed
    closer than the clearance, and only to that obstacle."""
    frame = local_frame(scenario)
    start = np.asarray(scenario.start.position_m, dtype=float)
    home_alt = scenario.origin.alt_amsl_m + float(start[2])
    from pymavlink.dialects.v20 import common as mavlink

    points = [start]
    on_roof: dict[int, int] = {}
    landed_on = -1
    positioned = [i for i in mission.items if i.command in POSITION_COMMANDS and i.is_global]
    # Every item in one conversion (PROJ converts each point on its own: the same numbers).
    written_enu = (
        frame.to_enu(
            [item.lat_deg for item in positioned],
            [item.lon_deg for item in positioned],
            [
                item.alt_m if item.frame == mavlink.MAV_FRAME_GLOBAL else home_alt + item.alt_m
                for item in positioned
            ],
        )
        if positioned
        else np.empty((0, 3))
    )
    for n, item in enumerate(positioned):
        point = written_enu[n].copy()
        if item.command == mavlink.MAV_CMD_NAV_LAND:
            # Where it touches down is the first surface below, whatever altitude it carries.
            probe = (point[0], point[1], points[-1][2])
            point[2], landed_on = geometry_checks.landing_surface(
                probe, scenario.bounds, scenario.obstacles
            )
            # The column down: every vertical segment that ends here.
            k = len(points) - 1
            while k >= 1 and np.allclose(points[k][:2], point[:2], rtol=0, atol=1e-6):
                k -= 1
            if landed_on >= 0:
                on_roof.update({j: landed_on for j in range(k, len(points))})
        elif item.command == mavlink.MAV_CMD_NAV_TAKEOFF and landed_on >= 0:
            on_roof[len(points) - 1] = landed_on  # the column up from the roof
            landed_on = -1
        points.append(point)
        if item.command == mavlink.MAV_CMD_NAV_LAND and n == len(positioned) - 1:
            break
    return np.stack(points), on_roof


def check_mission(
    scenario: Scenario, mission: Mission, plan: PlanResult | None = None
) -> MissionCheck:
    """Check the mission invariants (README.md, "What it does") on a built mission, using the numbers it holds.

    Args:
        scenario: the scenario the mission was planned for.
        mission: the built mission.
        plan: when given, also checks that the legs stay within ``path_tolerance`` of the curve.

    Returns:
        A :class:`MissionCheck`; ``problems`` lists every violated invariant.
    """
    world = scenario.world()
    flown, on_roof = _flown(scenario, mission)
    problems: list[str] = []
    starts, ends = flown[:-1], flown[1:]
    clearances = np.empty(len(starts))
    elsewhere = np.setdiff1d(np.arange(len(starts)), list(on_roof))
    clearances[elsewhere] = world.segments_clearance(starts[elsewhere], ends[elsewhere])
    for i in set(on_roof.values()):
        # A column onto (or up from) a roof keeps the clearance from every other obstacle.
        column = [k for k, roof in on_roof.items() if roof == i]
        clearances[column] = geometry_checks.without(world, i).segments_clearance(
            starts[column], ends[column]
        )
    min_clearance = float(np.min(clearances)) if len(clearances) else math.inf
    # World's free-space rule for the obstacles; for the bounds, the written numbers may lie
    # QUANTISATION_M outside a face the planned point was on (the volume is a box, so a leg
    # is inside when both of its ends are).
    lo = np.asarray(scenario.bounds.min_m, dtype=float) - QUANTISATION_M
    hi = np.asarray(scenario.bounds.max_m, dtype=float) + QUANTISATION_M
    inside = np.all((flown >= lo) & (flown <= hi), axis=1)
    free = (clearances >= scenario.clearance_m) & (clearances > 0.0) & inside[:-1] & inside[1:]
    for k in (int(i) for i in np.flatnonzero(~free)):
        leg = f"leg {k} {np.round(starts[k], 2).tolist()} -> {np.round(ends[k], 2).tolist()}"
        if not (inside[k] and inside[k + 1]):
            problems.append(f"{leg} leaves the bounds")
            continue
        roof = on_roof.get(k, -1)
        i, _ = geometry_checks.nearest_obstacle_to_segment(
            geometry_checks.without(world, roof), starts[k], ends[k]
        )
        i += 1 if 0 <= roof <= i else 0  # back to an index of scenario.obstacles
        problems.append(
            f"{leg} is {clearances[k]:.3f} m from {scenario.obstacle_label(i)} "
            f"(clearance {scenario.clearance_m:g} m)"
        )
    problems.extend(_home_problems(scenario, mission))
    if scenario.mission.end == "rtl":
        problems.extend(
            f"end: rtl: {p}" for p in rtl_and_rally_problems(scenario, flown[-1], world)
        )
    problems.extend(fence_problems(scenario, mission))
    problems.extend(_stop_problems(scenario, flown))
    problems.extend(_end_problems(scenario, mission, flown))
    top = takeoff_column_m(scenario)[1]
    if len(flown) > 2 and np.linalg.norm(flown[2] - top) > 1.0:
        problems.append(
            f"the first waypoint after takeoff {np.round(flown[2], 3).tolist()} is not the top of "
            f"the takeoff column {top.tolist()}"
        )
    count = len(mission.link_items())
    if count > scenario.mission.max_items:
        problems.append(f"{count} items exceed max_items {scenario.mission.max_items}")
    if plan is not None:
        deviation = legs_deviation_m(plan)
        if deviation > scenario.mission.path_tolerance_m + 1e-6:
            problems.append(
                f"the legs stray {deviation:.3f} m from the smoothed curve "
                f"(path_tolerance {scenario.mission.path_tolerance_m:g} m)"
            )
    return MissionCheck(flown, polyline_length_m(flown), min_clearance, tuple(problems))


def written_path_lat_lon_deg(mission: Mission) -> list[tuple[float, float]]:
    """The flown path's horizontal positions as written: home, then every positioned item
    (takeoff, waypoints, landings, loiter) up to the final NAV_LAND, in latitude/longitude on
    the 1e-7 degree grid. The takeoff and landing columns are points of it (fences are 2-D)."""
    from pymavlink.dialects.v20 import common as mavlink

    path = [(mission.home.lat_deg, mission.home.lon_deg)]
    positioned = [i for i in mission.items if i.command in POSITION_COMMANDS and i.is_global]
    for n, item in enumerate(positioned):
        path.append((item.lat_deg, item.lon_deg))
        if item.command == mavlink.MAV_CMD_NAV_LAND and n == len(positioned) - 1:
            break
    return path


def fence_problems(scenario: Scenario, mission: Mission) -> list[str]:
    """The written mission against its written fence (``docs/airspace.md``): every flown leg
    (home, the takeoff column, the legs, the landing column) inside the inclusion polygon and
    clear of every exclusion zone, with legs straight in latitude/longitude as the autopilots
    test them; for ``end: rtl`` the autopilot's own returns home and to each rally point too;
    every rally point inside the fence. Also: the mission's fence is the scenario's."""
    airspace = mission.airspace
    expected = scene_airspace(scenario)
    problems = []
    if airspace != expected:
        problems.append(
            "the mission's fence and rally points are not the scenario's "
            f"({len(airspace.polygons)} polygons, {len(airspace.circles)} circles, "
            f"{len(airspace.rally_points)} rally points written; {len(expected.polygons)}, "
            f"{len(expected.circles)}, {len(expected.rally_points)} expected)"
        )
    if not airspace.has_fence:
        return problems
    labels = airspace_zone_labels(scenario) if airspace == expected else {}
    path = written_path_lat_lon_deg(mission)

    def report(points: list[tuple[float, float]], describe_leg) -> None:
        for v in fence_violations(airspace, points):
            zone = labels.get(v.zone, f"the fence's {v.zone}")
            problems.append(f"{describe_leg(v.leg, points)} {v.problem} ({zone})")

    def leg_words(k: int, points) -> str:
        (a_lat, a_lon), (b_lat, b_lon) = points[k], points[min(k + 1, len(points) - 1)]
        return f"the flown leg {k} ({a_lat:.7f}, {a_lon:.7f}) -> ({b_lat:.7f}, {b_lon:.7f})"

    report(path, leg_words)
    if scenario.mission.end == "rtl":
        home = path[0]
        report([path[-1], home], lambda k, pts: "end: rtl: the straight line home")
        for i, rally in enumerate(airspace.rally_points):
            report(
                [path[-1], (rally.lat_deg, rally.lon_deg)],
                lambda k, pts, i=i: f"end: rtl: the straight line to rally[{i}]",
            )
    for i, rally in enumerate(airspace.rally_points):
        report([(rally.lat_deg, rally.lon_deg)], lambda k, pts, i=i: f"rally[{i}]")
    return problems


def _stop_problems(scenario: Scenario, flown: np.ndarray) -> list[str]:
    """Every stop is passed in order, within 1 m of a flown vertex (a landing stop: of its
    column)."""
    problems = []
    k = 0
    visits = list(scenario.stops)
    if scenario.mission.end == "return":  # the goal is passed like a stop, then home
        visits.append(Stop(scenario.goal.position_m))
    for n, stop in enumerate(visits):
        name = f"stops[{n}]" if n < len(scenario.stops) else "the goal (end: return)"
        point = np.asarray(stop.position_m, dtype=float)
        found = None
        for j in range(k, len(flown)):
            near = (
                _distance_to_polyline_m(point, flown[max(j - 1, 0) : j + 2])
                if stop.land
                else float(np.linalg.norm(flown[j] - point))
            )
            if near <= 1.0:
                found = j
                break
        if found is None:
            problems.append(
                f"{name} {point.tolist()} is not passed within 1 m"
                + (f" after stops[{n - 1}]" if n else "")
            )
            continue
        k = found
    return problems


def _home_problems(scenario: Scenario, mission: Mission) -> list[str]:
    """The mission's home must be the start: the vehicle stands there and counts from it."""
    lat, lon, alt = (
        float(v[0])
        for v in local_frame(scenario).to_geodetic(np.asarray(scenario.start.position_m, float))
    )
    home = mission.home
    if (home.lat_e7, home.lon_e7) != (deg_to_e7(lat), deg_to_e7(lon)) or not (
        abs(home.alt_amsl_m - alt) <= 1e-3
    ):
        return [
            f"the mission's home ({home.lat_deg:.7f}, {home.lon_deg:.7f}, {home.alt_amsl_m:g} m "
            f"AMSL) is not the start ({lat:.7f}, {lon:.7f}, {alt:g} m AMSL)"
        ]
    return []


def _distance_to_polyline_m(point: np.ndarray, vertices: np.ndarray) -> float:
    a, b = vertices[:-1], vertices[1:]
    ab = b - a
    t = np.clip(((point - a) * ab).sum(axis=1) / np.maximum((ab * ab).sum(axis=1), 1e-12), 0, 1)
    return float(np.linalg.norm(a + t[:, None] * ab - point, axis=1).min())


def _end_problems(scenario: Scenario, mission: Mission, flown: np.ndarray) -> list[str]:
    """The last waypoint is the goal; for ``end: land``, the approach point, with the goal on
    the way down to it (or on the column below it) and NAV_LAND straight below it."""
    from pymavlink.dialects.v20 import common as mavlink

    goal = np.asarray(scenario.goal.position_m, dtype=float)
    end = scenario.mission.end
    if end not in ("land", "return"):
        if np.linalg.norm(flown[-1] - goal) > 1.0:
            return [
                f"the last waypoint {np.round(flown[-1], 3).tolist()} is not the goal {goal.tolist()}"
            ]
        return []
    problems = []
    positioned = [i for i in mission.items if i.command in POSITION_COMMANDS and i.is_global]
    if len(positioned) < 2 or positioned[-1].command != mavlink.MAV_CMD_NAV_LAND:
        return [f"end: {end}, but the mission does not end with NAV_LAND after a waypoint"]
    approach = landing_approach_point_m(scenario)
    if np.linalg.norm(flown[-2] - approach) > 1.0:
        problems.append(
            f"the last waypoint {np.round(flown[-2], 3).tolist()} is not the approach point "
            f"{approach.tolist()} ({landing_approach_m(scenario):g} m above the landing surface)"
        )
    if end == "land" and _distance_to_polyline_m(goal, flown[-3:]) > 1.0:
        problems.append(f"the mission does not reach the goal {goal.tolist()} before landing")
    land, before = positioned[-1], positioned[-2]
    if (land.lat_e7, land.lon_e7) != (before.lat_e7, before.lon_e7):
        problems.append(
            f"NAV_LAND at ({land.lat_deg:.7f}, {land.lon_deg:.7f}) is not straight below the last "
            f"waypoint ({before.lat_deg:.7f}, {before.lon_deg:.7f}): the descent is not vertical"
        )
    return problems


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


@dataclass(frozen=True)
class PlannedMission:
    """A scenario's plan, its mission and the mission's check, as :func:`plan_mission` returns."""

    plan: PlanResult
    mission: Mission
    check: MissionCheck
    mission_time_s: float
    failsafe: FailsafeReport | None = None


def plan_mission(
    scenario: Scenario,
    *,
    seed: int | None = None,
    algorithm: str | None = None,
    quality: str | None = None,
) -> PlannedMission:
    """Plan, build and check: the whole main job but the files.

    ``seed``, ``algorithm`` and ``quality`` override the scenario's ``planner`` keys, as in
    :func:`plan_path`.

    Raises:
        PlanningError: no path within the limits, too many items, or a built mission that
            fails the mission invariants (never handed out).
    """
    plan = plan_path(scenario, seed=seed, algorithm=algorithm, quality=quality)
    t0 = time.perf_counter()
    mission = mission_for_plan(scenario, plan)
    report, scenario = failsafe_check(scenario, mission)
    plan = dataclasses.replace(plan, scenario=scenario)
    check = check_mission(scenario, mission, plan)
    mission_time = time.perf_counter() - t0
    if not check.ok:
        raise PlanningError(
            f"{scenario.source}: the built mission fails its checks, nothing written: "
            + "; ".join(check.problems)
        )
    return PlannedMission(plan, mission, check, mission_time, report)
