"""The scenario rules that need the built geometry: where start and goal are, and the columns.

They run once the keys are valid and the obstacles built, and ask the
:class:`mavplan.geometry.World` the planner asks (clearance plus
:data:`~mavplan.validation.PLANNING_MARGIN_M`), so a start or goal validation accepts is one the
planner accepts; for the message they then name the obstacle and the distance. The free-space
rule itself (``distance >= clearance``, bounds closed) is stated once, in
:mod:`mavplan.geometry.world`. ``labels[i]`` is how messages name ``world.obstacles[i]``
(:func:`obstacle_label`: ``obstacles[8] "crane" (box)``).
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass

from mavplan import geometry
from mavplan.errors import ScenarioError
from mavplan.validation import PLANNING_MARGIN_M, fmt, fmt_below

# A goal closer than this to the start leaves nothing to plan (the mission check accepts a
# last waypoint within 1 m of the goal).
MIN_START_GOAL_DISTANCE_M = 1.0


def obstacle_label(key_path: str, obstacle: geometry.Obstacle) -> str:
    """How messages name an obstacle: its key path, its ``name`` when it has one, its kind.

    >>> obstacle_label("obstacles[8]", geometry.Box((0, 0, 0), (1, 1, 1), name="crane"))
    'obstacles[8] "crane" (box)'
    """
    name = getattr(obstacle, "name", None)
    named = f" {json.dumps(name, ensure_ascii=False)}" if name else ""
    return f"{key_path}{named} ({obstacle.kind})"


def _too_close(d: float, clearance_m: float, what: str) -> str | None:
    """Why ``what`` at distance ``d`` from an obstacle is not free, or ``None`` when it is."""
    if d <= 0.0:
        return f"inside or touching {what}"
    if d < clearance_m:
        return (
            f"within clearance ({fmt(clearance_m)} m) of {what}: {fmt_below(d, clearance_m)} m away"
        )
    needed_m = clearance_m + PLANNING_MARGIN_M
    if d < needed_m:
        return (
            f"within clearance ({fmt(clearance_m)} m) plus the planner's {fmt(PLANNING_MARGIN_M)} m "
            f"margin of {what}: {fmt(round(d, 3))} m away (the margin absorbs the rounding "
            "of the written latitudes and longitudes)"
        )
    return None


def check_pose(
    source: str,
    key: str,
    p: tuple[float, float, float],
    world: geometry.World,
    labels: Sequence[str],
    path: str | None = None,
) -> None:
    """``key.position`` must be inside ``bounds`` and at least ``clearance`` from obstacles.

    ``path``: the key path messages give (default ``key.position``; ``key`` for a point given
    as lat/lon/alt)."""
    path = path or f"{key}.position"
    bounds = world.bounds
    for axis, v, lo, hi in zip("xyz", p, bounds.min_m, bounds.max_m, strict=True):
        if v < lo:
            raise ScenarioError(
                source, path, f"outside bounds: {axis} = {fmt(v)} is below bounds.min {fmt(lo)}"
            )
        if v > hi:
            raise ScenarioError(
                source, path, f"outside bounds: {axis} = {fmt(v)} is above bounds.max {fmt(hi)}"
            )
    if labels:
        i, d = world.nearest_obstacle(p)
        problem = _too_close(float(d), world.clearance_m, labels[i])
        if problem:
            raise ScenarioError(source, path, problem)
    if not world.with_clearance(world.clearance_m + PLANNING_MARGIN_M).point_free(p):
        # The planner's own rule has the last word.
        raise ScenarioError(source, path, "is not free (outside bounds or within clearance)")


def check_start_goal_apart(source: str, start: Sequence[float], goal: Sequence[float]) -> None:
    gap_m = math.dist(start, goal)
    if gap_m < MIN_START_GOAL_DISTANCE_M:
        raise ScenarioError(
            source,
            "goal.position",
            f"is {gap_m:.2f} m from start.position; nothing to plan "
            f"(need at least {fmt(MIN_START_GOAL_DISTANCE_M)} m)",
        )


def check_vertex_total(source: str, obstacles: Sequence[geometry.Obstacle]) -> None:
    """All prism footprints together (GeoJSON buildings included) stay within the limit."""
    from mavplan.scenario.schema import MAX_TOTAL_PRISM_VERTICES  # noqa: PLC0415

    total = sum(len(o.polygon_xy_m) for o in obstacles if isinstance(o, geometry.Prism))
    if total > MAX_TOTAL_PRISM_VERTICES:
        raise ScenarioError(
            source,
            "obstacles",
            f"its prisms have {total:,} vertices together (GeoJSON footprints included); at "
            f"most {MAX_TOTAL_PRISM_VERTICES:,} are accepted",
        )


def merge_identical(
    obstacles: Sequence[geometry.Obstacle], labels: Sequence[str]
) -> tuple[list[geometry.Obstacle], list[str], str | None]:
    """Identical obstacles (same shape and numbers; names aside) kept once, the first of
    each: a map with a building drawn twice (a ``building`` and its ``building:part``, two
    overlapping exports) costs one obstacle. Returns the obstacles, their labels, and the
    note saying what was merged (None when nothing was)."""
    import dataclasses  # noqa: PLC0415

    seen: dict[tuple, int] = {}
    keep: list[int] = []
    merged: list[tuple[int, int]] = []
    for i, o in enumerate(obstacles):
        key = (type(o).__name__,) + tuple(
            getattr(o, f.name) for f in dataclasses.fields(o) if f.name != "name"  # type: ignore[arg-type]
        )
        first = seen.setdefault(key, i)
        if first == i:
            keep.append(i)
        else:
            merged.append((i, first))
    if not merged:
        return list(obstacles), list(labels), None
    shown = "; ".join(f"{labels[i]} is {labels[j]}" for i, j in merged[:3])
    more = f"; and {len(merged) - 3:,} more" if len(merged) > 3 else ""
    note = (
        f"{len(merged):,} identical obstacle{'s' if len(merged) != 1 else ''} kept once: "
        f"{shown}{more}"
    )
    return [obstacles[i] for i in keep], [labels[i] for i in keep], note


#: How close (metres) to the edge of the inclusion fence a point given in the scenario may
#: be: the written fence's edges run straight in latitude/longitude and stray up to 0.25 m
#: from the local edges (``max_edge_error_m`` of
#: :func:`mavplan.mission.airspace.fence_polygon_from_local`), and the written point moves by
#: the 1e-7 degree grid (about 1 cm).
INCLUSION_EDGE_TOLERANCE_M = 0.3


def check_inside_inclusion(
    source: str, path: str, p: Sequence[float], bounds: geometry.Bounds, margin_m: float
) -> None:
    """With ``geofence.inclusion: bounds``, a point the mission flies to (start, goal, stop,
    rally point) is inside the inclusion polygon (the footprint of ``bounds`` grown by
    ``geofence.margin``) by at least :data:`INCLUSION_EDGE_TOLERANCE_M`, so the written fence
    holds it too."""
    x, y = float(p[0]), float(p[1])
    (x0, y0, _), (x1, y1, _) = bounds.min_m, bounds.max_m
    inside_m = min(x - x0, x1 - x, y - y0, y1 - y) + float(margin_m)
    if inside_m < INCLUSION_EDGE_TOLERANCE_M:
        where = "outside" if inside_m < 0 else f"{fmt(round(inside_m, 3))} m inside"
        raise ScenarioError(
            source,
            path,
            f"is {where} the inclusion fence (the footprint of bounds grown by geofence.margin "
            f"{fmt(margin_m)} m); a point must be at least {fmt(INCLUSION_EDGE_TOLERANCE_M)} m "
            "inside it (the written fence's edges run straight in latitude/longitude): raise "
            "geofence.margin or move the point",
        )


def nearest_obstacle_to_segment(
    world: geometry.World, a: Sequence[float], b: Sequence[float]
) -> tuple[int, float]:
    """(index into ``world.obstacles``, distance in metres) of the obstacle nearest to the
    segment a-b; (-1, inf) without obstacles. For messages: one world per obstacle."""
    best_i, best_d = -1, math.inf
    for i, obstacle in enumerate(world.obstacles):
        d = float(geometry.World(world.bounds, (obstacle,), 0.0).segment_clearance(a, b))
        if d < best_d:
            best_i, best_d = i, d
    return best_i, best_d


def check_route_apart(source: str, route: Sequence[Sequence[float]], stop_keys: Sequence[str]):
    """Consecutive points of start -> stops -> goal at least 1 m apart (a leg to plan)."""
    for k in range(1, len(route) - 1):
        gap_m = math.dist(route[k - 1], route[k])
        if gap_m < MIN_START_GOAL_DISTANCE_M:
            before = "start" if k == 1 else stop_keys[k - 2]
            raise ScenarioError(
                source,
                stop_keys[k - 1],
                f"is {gap_m:.2f} m from {before}; nothing to plan between them "
                f"(need at least {fmt(MIN_START_GOAL_DISTANCE_M)} m)",
            )
    if len(route) > 2:
        gap_m = math.dist(route[-2], route[-1])
        if gap_m < MIN_START_GOAL_DISTANCE_M:
            raise ScenarioError(
                source,
                "goal",
                f"is {gap_m:.2f} m from {stop_keys[-1]}; nothing to plan between them "
                f"(need at least {fmt(MIN_START_GOAL_DISTANCE_M)} m)",
            )


def _check_landing_column(
    source: str,
    path: str,
    what: str,
    foot: tuple[float, float, float],
    top: tuple[float, float, float],
    on: int,
    world: geometry.World,
    labels: Sequence[str],
) -> None:
    """The landing column below ``what`` clear of every obstacle but ``on``, the one it lands
    on (-1: the ground)."""
    column = f"the landing column below {what}"
    if on >= 0:
        column += f" (onto {labels[on]})"
    others = [label for k, label in enumerate(labels) if k != on]
    _check_column(source, path, column, foot, top, without(world, on), others)


def _check_column(
    source: str,
    path: str,
    what: str,
    bottom: tuple[float, float, float],
    top: tuple[float, float, float],
    world: geometry.World,
    labels: Sequence[str],
) -> None:
    clearance_m = world.clearance_m
    if top[2] <= bottom[2] or world.with_clearance(clearance_m + PLANNING_MARGIN_M).segment_free(
        bottom, top
    ):
        return
    column = f"{what} (z {fmt(bottom[2])} to {fmt(top[2])} m)"
    reach_m = clearance_m + PLANNING_MARGIN_M
    for i, obstacle in enumerate(world.obstacles):
        # Only obstacles whose box, grown by the clearance, touches the column can be the one
        # to name (100,000 obstacles: no 100,000 one-obstacle worlds).
        lo, hi = obstacle.aabb_min_m, obstacle.aabb_max_m
        if not (
            lo[0] - reach_m <= bottom[0] <= hi[0] + reach_m
            and lo[1] - reach_m <= bottom[1] <= hi[1] + reach_m
            and lo[2] - reach_m <= top[2]
            and bottom[2] <= hi[2] + reach_m
        ):
            continue
        d = float(geometry.World(world.bounds, (obstacle,), 0.0).segment_clearance(bottom, top))
        if d <= 0.0:
            raise ScenarioError(source, path, f"{column} passes through {labels[i]}")
        problem = _too_close(d, clearance_m, labels[i])
        if problem:
            raise ScenarioError(source, path, f"{column} passes {problem}")
    raise ScenarioError(source, path, f"{column} is not free (bounds and clearance)")


#: The least climb of the takeoff at the start, metres: ArduCopter takes off to at least 1 m
#: above where it stands whatever the item says (``Mode::auto_takeoff_start``), and below
#: that ground effect makes the height reading unreliable.
MIN_TAKEOFF_CLIMB_M = 1.0


def check_takeoff(
    source: str,
    start: tuple[float, float, float],
    takeoff_altitude_m: float,
    world: geometry.World,
    labels: Sequence[str],
    *,
    given: bool = True,
) -> None:
    """The takeoff altitude is inside ``bounds``, at least :data:`MIN_TAKEOFF_CLIMB_M` above
    the start, and the column above the start is clear.

    The column is the vertical segment from the start up to ``takeoff_altitude`` (metres above
    home, i.e. ENU z), flown before the first waypoint (``docs/scenario-format.md``).
    """
    path = "mission.takeoff_altitude"
    z_lo, z_hi = world.bounds.min_m[2], world.bounds.max_m[2]
    if not z_lo <= takeoff_altitude_m <= z_hi:
        raise ScenarioError(
            source,
            path,
            f"must be inside bounds (z from {fmt(z_lo)} to {fmt(z_hi)} m), "
            f"got {fmt(takeoff_altitude_m)}",
        )
    x, y, z = start
    if takeoff_altitude_m < z + MIN_TAKEOFF_CLIMB_M:
        # The start is home, so the NAV_TAKEOFF would say "climb to 0 m above home" or less:
        # ArduCopter 4.8 refuses to arm on a zero takeoff altitude ("Mission: Zero takeoff
        # altitude"), older ones climb 1 m and drag towards the first waypoint near the
        # ground (ArduPilot issue 377); nothing flies the column this mission plans.
        value = (
            f"is {fmt(takeoff_altitude_m)} m (z above the origin),"
            if given
            else f"is not given and its default, {fmt(takeoff_altitude_m)} m (z above the origin), is"
        )
        raise ScenarioError(
            source,
            path,
            f"{value} less than {fmt(MIN_TAKEOFF_CLIMB_M)} m above the start's z ({fmt(z)} m): "
            f"the takeoff would climb {fmt(max(takeoff_altitude_m - z, 0.0))} m (ArduCopter "
            f"refuses to arm on a zero takeoff altitude); set it to at least "
            f"{fmt(z + MIN_TAKEOFF_CLIMB_M)}, e.g. {fmt(z + 10.0)} for a 10 m climb",
        )
    _check_column(
        source,
        path,
        "the takeoff column above the start",
        (x, y, z),
        (x, y, takeoff_altitude_m),
        world,
        labels,
    )


#: The approach height above the landing surface when ``mission.landing_approach`` is not
#: given is the larger of the clearance and this, metres.
MIN_LANDING_APPROACH_M = 5.0
#: A landing point this far below an obstacle's top face (metres) still stands on it.
_ON_FACE_M = 1e-6


def _top_face_z(obstacle: geometry.Obstacle, x: float, y: float) -> float | None:
    """The z of ``obstacle``'s flat top face above (x, y), or None (not over it, or a sphere,
    which has no face to land on)."""
    if isinstance(obstacle, geometry.Box):
        lo, hi = obstacle.min_m, obstacle.max_m
        inside = lo[0] <= x <= hi[0] and lo[1] <= y <= hi[1]
        return hi[2] if inside else None
    if isinstance(obstacle, geometry.Cylinder):
        cx, cy = obstacle.center_xy_m
        return obstacle.z_max_m if math.hypot(x - cx, y - cy) <= obstacle.radius_m else None
    if isinstance(obstacle, geometry.Prism):
        return obstacle.z_max_m if _in_polygon(obstacle.polygon_xy_m, x, y) else None
    return None


def _in_polygon(vertices: Sequence[tuple[float, float]], x: float, y: float) -> bool:
    """Whether (x, y) is inside or on the boundary of a simple polygon (crossing number)."""
    inside = False
    n = len(vertices)
    for k in range(n):
        (x1, y1), (x2, y2) = vertices[k], vertices[(k + 1) % n]
        cross = (x2 - x1) * (y - y1) - (y2 - y1) * (x - x1)
        if cross == 0 and min(x1, x2) <= x <= max(x1, x2) and min(y1, y2) <= y <= max(y1, y2):
            return True  # on an edge
        if (y1 > y) != (y2 > y) and x < x1 + (y - y1) * (x2 - x1) / (y2 - y1):
            inside = not inside
    return inside


def landing_surface(
    point: Sequence[float], bounds: geometry.Bounds, obstacles: Sequence[geometry.Obstacle] = ()
) -> tuple[float, int]:
    """The first surface under ``point`` that a landing there touches down on.

    Returns:
        ``(z, i)``: the top face of ``obstacles[i]`` below the point (the highest one at or
        below its z), or ``(z, -1)`` for the ground: z = 0 (the origin's level), or the floor of
        the flight volume when that is higher, never above the point.
    """
    x, y, z = (float(v) for v in point)
    best_z, best_i = min(z, max(0.0, float(bounds.min_m[2]))), -1
    for i, obstacle in enumerate(obstacles):
        lo, hi = obstacle.aabb_min_m, obstacle.aabb_max_m
        if not (lo[0] <= x <= hi[0] and lo[1] <= y <= hi[1]) or hi[2] > z + _ON_FACE_M:
            continue
        top = _top_face_z(obstacle, x, y)
        if top is not None and top > best_z:
            best_z, best_i = min(top, z), i
    return best_z, best_i


def landing_approach_height_m(given_m: float | None, clearance_m: float) -> float:
    """``mission.landing_approach`` (``given_m``), else the larger of the clearance and 5 m."""
    if given_m is not None:
        return float(given_m)
    return max(float(clearance_m), MIN_LANDING_APPROACH_M)


@dataclass(frozen=True)
class Landing:
    """Where and how a landing at a point (the goal with ``end: land``, a ``land: true`` stop)
    goes, in local metres.

    Attributes:
        point_m: the given point.
        surface_z_m: the surface it touches down on (:func:`landing_surface`).
        on_obstacle: index of the obstacle whose top face that is; -1 for the ground.
        approach_z_m: the approach point's z: ``landing_approach`` above the surface.
        top_z_m: where the planned path ends, straight above the landing point: the highest of
            the point, the approach point and, on a roof, the clearance plus twice the
            planner's margin above it (a leg must keep the clearance from the roof too).
    """

    point_m: tuple[float, float, float]
    surface_z_m: float
    on_obstacle: int
    approach_z_m: float
    top_z_m: float

    def column_m(self) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        """(top, foot) of the vertical column the mission descends."""
        x, y, _ = self.point_m
        return (x, y, self.top_z_m), (x, y, self.surface_z_m)


def landing_at(
    point: Sequence[float],
    bounds: geometry.Bounds,
    obstacles: Sequence[geometry.Obstacle],
    clearance_m: float,
    approach_given_m: float | None,
    at_point: bool = False,
) -> Landing:
    """The :class:`Landing` at ``point`` (no checks: see :func:`check_landing`).

    ``at_point``: land at the point's own z when nothing higher is below it (``end: return``
    lands where the vehicle took off: the start)."""
    p = tuple(float(v) for v in point)
    surface_z, on = landing_surface(p, bounds, obstacles)
    if at_point and surface_z < p[2]:
        surface_z, on = p[2], -1
    approach_z = surface_z + landing_approach_height_m(approach_given_m, clearance_m)
    top_z = max(p[2], approach_z)
    if on >= 0:
        top_z = max(top_z, surface_z + clearance_m + 2 * PLANNING_MARGIN_M)
    return Landing(p, surface_z, on, approach_z, top_z)  # type: ignore[arg-type]


def on_ground(landing: Landing) -> bool:
    return landing.on_obstacle < 0


def without(world: geometry.World, i: int) -> geometry.World:
    """``world`` without ``world.obstacles[i]`` (the roof a landing column stands on)."""
    if i < 0:
        return world
    # Reuses the packed pieces: packing a field of obstacles again per roof column checked
    # cost more than the checks.
    return world.without(i)


def check_landing_approach(
    source: str,
    goal: tuple[float, float, float],
    given_m: float | None,
    world: geometry.World,
) -> float:
    """``mission.landing_approach`` puts the approach point inside the flight volume, and an
    explicit one not above a goal that is up in the air (higher than the default approach
    height: the mission flies to such a goal, then down). A goal lower than that is a point
    near the surface, landed on from the approach point above it.

    Returns:
        The approach point's z.
    """
    surface_z = landing_surface(goal, world.bounds, world.obstacles)[0]
    approach_z = surface_z + landing_approach_height_m(given_m, world.clearance_m)
    goal_z = float(goal[2])
    ceiling_z = float(world.bounds.max_m[2])
    if approach_z > ceiling_z:
        value = (
            f"{given_m:g} m" if given_m is not None else f"the default {approach_z - surface_z:g} m"
        )
        raise ScenarioError(
            source,
            "mission.landing_approach",
            f"{value} above the landing surface (z {surface_z:g}) puts the approach point at "
            f"z {approach_z:g}, above bounds.max z {ceiling_z:g}",
        )
    high_goal = goal_z - surface_z > landing_approach_height_m(None, world.clearance_m)
    if given_m is not None and approach_z > goal_z and high_goal:
        raise ScenarioError(
            source,
            "mission.landing_approach",
            f"{given_m:g} m puts the approach point at z {approach_z:g}, above the goal "
            f"(z {goal_z:g}): the mission would end above the goal instead of at it; give at "
            f"most {goal_z - surface_z:g} m (the goal's height above the landing surface)",
        )
    return approach_z


def check_landing(
    source: str,
    goal: tuple[float, float, float],
    world: geometry.World,
    labels: Sequence[str],
    landing_approach_m: float | None = None,
    path: str = "mission.end",
    what: str = "the goal",
    at_point: bool = False,
) -> Landing:
    """A landing at ``goal`` (``end: land``, or a ``land: true`` stop): the approach point
    (:func:`check_landing_approach`), and the vertical column from its top down to the first
    surface below must be clear. On a roof, the column may come closer than the clearance to
    that one obstacle, and only to it: the others are checked as everywhere.

    Returns:
        The :class:`Landing`.
    """
    if not at_point:
        check_landing_approach(source, goal, landing_approach_m, world)
    landing = landing_at(
        goal, world.bounds, world.obstacles, world.clearance_m, landing_approach_m, at_point
    )
    if landing.top_z_m > float(world.bounds.max_m[2]) and on_ground(landing):
        raise ScenarioError(
            source,
            "mission.landing_approach",
            f"the approach point above {what} (z {fmt(landing.approach_z_m)}) is above "
            f"bounds.max z {fmt(world.bounds.max_m[2])}",
        )
    top, foot = landing.column_m()
    if landing.top_z_m > float(world.bounds.max_m[2]):
        raise ScenarioError(
            source,
            path,
            f"the landing column above {what} must reach z {fmt(landing.top_z_m)} (the clearance "
            f"above {labels[landing.on_obstacle]}, which it lands on), above bounds.max z "
            f"{fmt(world.bounds.max_m[2])}",
        )
    _check_landing_column(source, path, what, foot, top, landing.on_obstacle, world, labels)
    return landing


def check_landing_point(
    source: str,
    key: str,
    p: tuple[float, float, float],
    world: geometry.World,
    labels: Sequence[str],
    path: str | None = None,
) -> None:
    """A point landed on (the goal with ``end: land``, a ``land: true`` stop) may stand on an
    obstacle's top face, within ``clearance`` above it; it keeps the clearance from the others
    and is inside ``bounds`` (:func:`check_pose`)."""
    surface_z, on = landing_surface(p, world.bounds, world.obstacles)
    if on < 0 or p[2] - surface_z > world.clearance_m + PLANNING_MARGIN_M:
        check_pose(source, key, p, world, labels, path)
        return
    others = [label for k, label in enumerate(labels) if k != on]
    check_pose(source, key, p, without(world, on), others, path)


def check_rally(
    source: str,
    path: str,
    p: tuple[float, float, float],
    world: geometry.World,
    labels: Sequence[str],
) -> None:
    """A rally point: inside ``bounds`` and ``clearance`` from every obstacle
    (:func:`check_pose`), and the column both autopilots descend to land there, from the point
    down to the first surface under it (the ground or a roof, which it may touch), clear of
    the other obstacles as a landing stop's column (``docs/airspace.md``,
    section 9)."""
    check_pose(source, path.removesuffix(".position"), p, world, labels, path)
    surface_z, on = landing_surface(p, world.bounds, world.obstacles)
    foot, top = (p[0], p[1], surface_z), (p[0], p[1], p[2])
    _check_landing_column(source, path, "the rally point", foot, top, on, world, labels)


def check_stop_takeoff(
    source: str,
    path: str,
    landing: Landing,
    takeoff_altitude_m: float,
    world: geometry.World,
    labels: Sequence[str],
) -> tuple[float, float, float]:
    """After a ``land: true`` stop the mission takes off again, ``takeoff_altitude`` above the
    surface it stands on; that column must be clear of the other obstacles, inside ``bounds``,
    and its top (where the next leg starts) keep the clearance from the roof too.

    Returns:
        The top of that takeoff column.
    """
    x, y, _ = landing.point_m
    foot = (x, y, landing.surface_z_m)
    top = (x, y, landing.surface_z_m + float(takeoff_altitude_m))
    if top[2] > float(world.bounds.max_m[2]):
        raise ScenarioError(
            source,
            path,
            f"the takeoff from the stop climbs mission.takeoff_altitude "
            f"({fmt(takeoff_altitude_m)} m) above the surface (z {fmt(foot[2])}) to z "
            f"{fmt(top[2])}, above bounds.max z {fmt(world.bounds.max_m[2])}",
        )
    on = landing.on_obstacle
    others = [label for k, label in enumerate(labels) if k != on]
    _check_column(
        source, path, "the takeoff column above the stop", foot, top, without(world, on), others
    )
    if on >= 0 and top[2] - landing.surface_z_m < world.clearance_m + PLANNING_MARGIN_M:
        raise ScenarioError(
            source,
            path,
            f"the takeoff from the roof of {labels[on]} climbs mission.takeoff_altitude "
            f"({fmt(takeoff_altitude_m)} m), within the clearance ({fmt(world.clearance_m)} m, "
            f"plus the planner's {fmt(PLANNING_MARGIN_M)} m margin) of that roof: the next leg "
            "could not start there; raise mission.takeoff_altitude",
        )
    return top
