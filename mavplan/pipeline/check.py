"""The mission invariants, evaluated on the numbers actually written (converted back to ENU)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mavplan.mission.airspace import fence_violations
from mavplan.mission.items import POSITION_COMMANDS, Mission, deg_to_e7
from mavplan.pipeline.mission import airspace_zone_labels, scene_airspace
from mavplan.pipeline.plan import PlanResult, legs_deviation_m
from mavplan.pipeline.route import (
    landing_approach_m,
    landing_approach_point_m,
    local_frame,
    polyline_length_m,
    takeoff_column_m,
)
from mavplan.pipeline.rtl import rtl_and_rally_problems
from mavplan.scenario import Scenario, Stop, geometry_checks
from mavplan.validation import QUANTISATION_M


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
    ground = scenario.ground
    if ground is not None:
        # Terrain-frame altitudes are above the ground under the item (contract section 12).
        terrain_frames = (
            mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT,
            mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT,
        )
        for n, item in enumerate(positioned):
            if item.frame in terrain_frames:
                x, y = written_enu[n, 0], written_enu[n, 1]
                written_enu[n, 2] = ground.height_at(x, y) + item.alt_m
    for n, item in enumerate(positioned):
        point = written_enu[n].copy()
        if item.command == mavlink.MAV_CMD_NAV_LAND:
            # Where it touches down is the first surface below, whatever altitude it carries.
            probe = (point[0], point[1], points[-1][2])
            point[2], landed_on = geometry_checks.landing_surface(
                probe, scenario.bounds, scenario.obstacles, ground
            )
            # The column down: every vertical segment that ends here.
            k = len(points) - 1
            while k >= 1 and np.allclose(points[k][:2], point[:2], rtol=0, atol=1e-6):
                k -= 1
            if landed_on >= 0 or ground is not None:  # -1: onto the terrain
                on_roof.update({j: landed_on for j in range(k, len(points))})
        elif item.command == mavlink.MAV_CMD_NAV_TAKEOFF and (landed_on >= 0 or ground is not None):
            on_roof[len(points) - 1] = landed_on  # the column up from the roof (or terrain)
            landed_on = -1
        elif (
            item.command == mavlink.MAV_CMD_NAV_WAYPOINT
            and n > 0
            and positioned[n - 1].command == mavlink.MAV_CMD_NAV_WAYPOINT
            and np.array_equal(point, points[-1])
        ):
            continue  # a waypoint written twice (PX4's landing approach) is one vertex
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
        clearances[column] = geometry_checks.standing_on(world, i).segments_clearance(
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
        if world.ground is not None and k not in on_roof:
            ground_m = float(
                world.ground.segments_distance(
                    starts[k : k + 1], ends[k : k + 1] - starts[k : k + 1]
                )[0]
            )
            if ground_m <= clearances[k]:
                problems.append(
                    f"{leg} is {clearances[k]:.3f} m from the ground (terrain) "
                    f"(clearance {scenario.clearance_m:g} m)"
                )
                continue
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
