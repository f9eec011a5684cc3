"""What a planned mission needs of the vehicle's parameters (contract section 10).

The mission file alone says what its items do (:mod:`mavplan.mission.setup`); the scenario
says more: which stop lands and continues, the return altitude the plan checked, how far the
fence reaches. :func:`scenario_features` turns a planned mission into the
:class:`~mavplan.mission.requirements.MissionFeatures` whose words name the scenario's keys
(``stops[1] lands and continues``, ``end: rtl at 40 m``, ``the fence's farthest point is 812 m
from home``), and the dialect's tables give the parameters (:func:`scenario_requirements`).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from mavplan.dialects import dialect_for
from mavplan.mission.requirements import MissionFeatures, VehicleRequirement, merge_requirements
from mavplan.mission.setup import _fenced_extent, requirements_for

if TYPE_CHECKING:
    from mavplan.mission.items import Mission
    from mavplan.scenario import Scenario

__all__ = ["LAND_RELEASE_WAIT_S", "scenario_features", "scenario_requirements"]

#: Seconds written as NAV_DELAY on the ground after a release at a landing stop, before the
#: takeoff (mission/builder.py): the gripper opens and the payload is clear.
LAND_RELEASE_WAIT_S = 3.0


def scenario_features(scenario: Scenario, mission: Mission, flown_m) -> MissionFeatures:
    """The features of a scenario's mission (``flown_m``: the flown geometry, ENU metres, as
    :func:`mavplan.pipeline.flown_geometry_m` gives it)."""
    from mavplan.pipeline.rtl import rtl_altitude_m, rtl_path_m

    dialect = dialect_for(scenario.vehicle.autopilot)
    flown = np.asarray(flown_m, dtype=float).reshape(-1, 3)
    home = np.asarray(scenario.start.position_m, dtype=float)
    # Split at its landings, each mission ends with one: nothing lands and continues.
    split = scenario.mission.split_at_landings
    lands = tuple(
        f"stops[{i}] lands and continues"
        for i, stop in enumerate(scenario.stops)
        if stop.land and not split
    )
    wait = max(
        (LAND_RELEASE_WAIT_S for s in scenario.stops if s.land and s.action == "release"),
        default=0.0,
    )
    releases = tuple(
        f"stops[{i}] releases the payload"
        for i, stop in enumerate(scenario.stops)
        if stop.action == "release"
    )
    returns: tuple[str, ...] = ()
    return_alt = None
    highest_pts = [flown]
    if scenario.mission.end == "rtl":
        return_alt = rtl_altitude_m(scenario)
        returns = (f"end: rtl at {return_alt:g} m",)
        highest_pts.append(rtl_path_m(scenario, flown[-1]))
        highest_pts.extend(rtl_path_m(scenario, flown[-1], p) for p in scenario.rally_m)
    pts = np.vstack(highest_pts)
    top = int(np.argmax(pts[:, 2]))
    highest = float(pts[top, 2] - home[2])
    highest_why = (
        f"the route's highest point is {highest:.0f} m above home"
        if top < len(flown)
        else f"the return climbs to {highest:.0f} m above home"
    )
    horizontal = np.hypot(flown[:, 0] - home[0], flown[:, 1] - home[1])
    far = int(np.argmax(horizontal)) if len(horizontal) else 0
    farthest = float(horizontal[far]) if len(horizontal) else 0.0
    farthest_why = f"the route's farthest point is {farthest:.0f} m from home"
    for i, p in enumerate(scenario.rally_m):
        d = math.hypot(p[0] - home[0], p[1] - home[1])
        if d > farthest:
            farthest, farthest_why = d, f"rally[{i}] is {d:.0f} m from home"
    fenced, _ = _fenced_extent(mission)
    if fenced > farthest:
        farthest, farthest_why = fenced, f"the fence's farthest point is {fenced:.0f} m from home"
    rally = None
    if scenario.rally_m:
        n = len(scenario.rally_m)
        rally = f"the {n} rally point{'' if n == 1 else 's'}"
    writes_vertical = {2, 3} <= set(dialect.change_speed_types)
    speed = mission.cruise_speed_m_s
    return MissionFeatures(
        land_and_continue=lands,
        ground_wait_s=wait,
        releases=releases,
        return_alt_m=return_alt,
        returns=returns,
        rally=rally,
        fence="the fence" if mission.airspace.has_fence else None,
        farthest_m=farthest,
        farthest_why=farthest_why,
        highest_m=max(highest, 0.0),
        highest_why=highest_why,
        cruise_m_s=speed,
        cruise_written=True,  # the builder always writes DO_CHANGE_SPEED
        climb_m_s=dialect.mission_climb_m_s,
        descent_m_s=dialect.mission_descent_m_s,
        vertical_written=writes_vertical,
        speed_why=(
            f"the estimate's speeds (cruise {speed:g} m/s, climb "
            f"{dialect.mission_climb_m_s:g} m/s, descent {dialect.mission_descent_m_s:g} m/s)"
        ),
    )


def scenario_requirements(
    scenario: Scenario, mission: Mission, flown_m
) -> list[VehicleRequirement]:
    """The parameter requirements of a scenario's planned mission, merged, in a list that
    later checks (the failsafe returns of section 11) may append to."""
    features = scenario_features(scenario, mission, flown_m)
    return list(requirements_for(scenario.vehicle.autopilot, features))


def merged(requirements) -> tuple[VehicleRequirement, ...]:
    """``requirements`` (a planned mission's list, with what others appended) merged."""
    return merge_requirements(requirements)


def planned_extras(scenario: Scenario, mission: Mission, flown_m):
    """(the vehicle requirements, the mission's parts) of :class:`~mavplan.pipeline.PlannedMission`."""
    from mavplan.mission.split import split_at_landings

    parts: tuple = ()
    if scenario.mission.split_at_landings:
        split = split_at_landings(mission)
        parts = split if len(split) > 1 else ()
    return scenario_requirements(scenario, mission, flown_m), parts
