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

The steps, one module each: :mod:`~mavplan.pipeline.route` (the scenario as a flight: columns,
legs, the planning world, the local frame), :mod:`~mavplan.pipeline.plan` (:func:`plan_path`),
:mod:`~mavplan.pipeline.mission` (:func:`mission_for_plan`, the fence and rally points),
:mod:`~mavplan.pipeline.check` (:func:`check_mission`), :mod:`~mavplan.pipeline.rtl` (the
autopilot's own return) and :mod:`~mavplan.pipeline.job` (:func:`plan_mission`, all of them).
Every public name is importable from here.
"""

from __future__ import annotations

from mavplan.pipeline.check import (
    MissionCheck,
    check_mission,
    fence_problems,
    flown_geometry_m,
    written_path_lat_lon_deg,
)
from mavplan.pipeline.failsafe import failsafe_check
from mavplan.pipeline.job import PlannedMission, plan_mission
from mavplan.pipeline.mission import airspace_zone_labels, mission_for_plan, scene_airspace
from mavplan.pipeline.plan import PlanResult, StageReport, legs_deviation_m, plan_path
from mavplan.pipeline.route import (
    STEP_FRACTION_OF_SCENE,
    RouteLeg,
    bearing_deg,
    curve_points_m,
    default_step_m,
    final_landing,
    landing_approach_m,
    landing_approach_point_m,
    landing_at_m,
    landing_column_m,
    landing_surface_z_m,
    local_frame,
    planning_world,
    polyline_length_m,
    route_legs,
    stop_takeoff_top_m,
    takeoff_column_m,
)
from mavplan.pipeline.rtl import (
    check_rtl,
    rally_item_alt_rel_m,
    rally_surface_m,
    rtl_altitude_m,
    rtl_and_rally_problems,
    rtl_destination_m,
    rtl_path_m,
    rtl_problems,
)
from mavplan.planning import ALGORITHMS
from mavplan.validation import PLANNING_MARGIN_M, QUANTISATION_M

__all__ = [
    "failsafe_check",
    "ALGORITHMS",
    "MissionCheck",
    "PLANNING_MARGIN_M",
    "PlanResult",
    "PlannedMission",
    "QUANTISATION_M",
    "RouteLeg",
    "STEP_FRACTION_OF_SCENE",
    "StageReport",
    "airspace_zone_labels",
    "bearing_deg",
    "check_mission",
    "check_rtl",
    "curve_points_m",
    "default_step_m",
    "fence_problems",
    "final_landing",
    "flown_geometry_m",
    "landing_approach_m",
    "landing_approach_point_m",
    "landing_at_m",
    "landing_column_m",
    "landing_surface_z_m",
    "legs_deviation_m",
    "local_frame",
    "mission_for_plan",
    "plan_mission",
    "plan_path",
    "planning_world",
    "polyline_length_m",
    "rally_item_alt_rel_m",
    "rally_surface_m",
    "route_legs",
    "rtl_altitude_m",
    "rtl_and_rally_problems",
    "rtl_destination_m",
    "rtl_path_m",
    "rtl_problems",
    "scene_airspace",
    "stop_takeoff_top_m",
    "takeoff_column_m",
    "written_path_lat_lon_deg",
]
