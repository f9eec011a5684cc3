"""The scenario as a flight: takeoff and landing columns, the legs between stops, the
planning world and the local frame (what every later step measures against)."""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from mavplan import geometry
from mavplan.geodesy import LocalFrame
from mavplan.scenario import Scenario, geometry_checks
from mavplan.validation import PLANNING_MARGIN_M

#: RRT step when the scenario gives none: a twentieth of the flight volume's largest side
#: (200 m in the paper's 4000 m cube).
STEP_FRACTION_OF_SCENE = 1 / 20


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
