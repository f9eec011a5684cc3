"""From a plan to MAVLink items: the mission builder's inputs, the fence and rally points the
vehicle gets with the mission."""

from __future__ import annotations

import dataclasses
import threading

import numpy as np

from mavplan.dialects import dialect_for
from mavplan.errors import PlanningError, ScenarioError
from mavplan.mission.airspace import (
    Airspace,
    airspace_items,
    fence_circle_from_local,
    fence_polygon_from_local,
    inclusion_polygon_for_bounds,
    rally_point_from_local,
)
from mavplan.mission.builder import StopItems, build_mission
from mavplan.mission.items import Mission
from mavplan.pipeline.plan import PlanResult
from mavplan.pipeline.route import (
    landing_approach_point_m,
    landing_at_m,
    landing_column_m,
    local_frame,
)
from mavplan.pipeline.rtl import rally_item_alt_rel_m
from mavplan.scenario import Scenario
from mavplan.vehicles import frame_profile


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
        dialect=dialect_for(scenario.vehicle.autopilot),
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
