"""The whole main job but the files: plan, build and check (:func:`plan_mission`)."""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from mavplan.errors import PlanningError
from mavplan.estimate import (
    FlightEstimate,
    estimate_mission,
    require_within_battery,
    with_point_of_no_return,
)
from mavplan.mission.items import Mission
from mavplan.pipeline.check import MissionCheck, check_mission
from mavplan.pipeline.failsafe import failsafe_check
from mavplan.pipeline.mission import mission_for_plan
from mavplan.pipeline.plan import PlanResult, plan_path
from mavplan.scenario import Scenario

if TYPE_CHECKING:
    from mavplan.failsafe import FailsafeReport


@dataclass(frozen=True)
class PlannedMission:
    """A scenario's plan, its mission, the mission's check and its flight estimate, as
    :func:`plan_mission` returns.

    Attributes:
        plan: the path's stages.
        mission: the mission items (what the files hold and the vehicle receives).
        check: contract section 4 on the written numbers.
        mission_time_s: seconds spent building and checking the mission.
        vehicle_requirements: what the vehicle's parameters must be for it to fly the
            mission as planned (contract section 10; :mod:`mavplan.pipeline.vehicle_setup`), a list
            later checks may append to (the failsafe returns of section 11).
        parts: the mission split at its landings (``mission.split_at_landings``: an
            autopilot that cannot take off again within one mission), else empty.
        estimate: flight time and battery (:func:`~mavplan.estimate.estimate_mission`), or
            None for a ``PlannedMission`` built by hand.
        failsafe: the failsafe check of every point of the route (contract section 11;
            :mod:`mavplan.failsafe`), or None with ``mission.failsafe: off``. Its
            requirements (``rtl_altitude: auto``) are in ``vehicle_requirements`` too.
    """

    plan: PlanResult
    mission: Mission
    check: MissionCheck
    mission_time_s: float
    vehicle_requirements: list = field(default_factory=list)
    parts: tuple[Mission, ...] = ()
    estimate: FlightEstimate | None = None
    failsafe: FailsafeReport | None = None


def plan_mission(
    scenario: Scenario,
    *,
    seed: int | None = None,
    algorithm: str | None = None,
    quality: str | None = None,
    check_battery: bool = True,
) -> PlannedMission:
    """Plan, build, check and estimate: the whole main job but the files. Blocking.

    ``seed``, ``algorithm`` and ``quality`` override the scenario's ``planner`` keys, as in
    :func:`plan_path`. A mission that needs more than the usable battery is refused, as
    ``mavplan plan`` refuses it, unless ``check_battery=False`` (the estimate then says so:
    ``estimate.within_battery`` is False).

    Raises:
        PlanningError: no path within the limits, too many items, a built mission that
            fails the mission invariants (never handed out), (``reason`` ``battery``,
            with ``needed_wh`` and ``usable_wh``) one past the usable battery, or with
            ``mission.failsafe: refuse`` a failsafe return that is not clear or a route past
            its point of no return (:func:`~mavplan.pipeline.failsafe.failsafe_check`). Exit
            status 3.
    """
    plan = plan_path(scenario, seed=seed, algorithm=algorithm, quality=quality)
    t0 = time.perf_counter()
    mission = mission_for_plan(scenario, plan)
    report, scenario = failsafe_check(scenario, mission)  # resolves rtl_altitude: auto
    plan = dataclasses.replace(plan, scenario=scenario)
    check = check_mission(scenario, mission, plan)
    mission_time = time.perf_counter() - t0
    if not check.ok:
        raise PlanningError(
            f"{scenario.source}: the built mission fails its checks, nothing written: "
            + "; ".join(check.problems)
        )
    estimate = estimate_mission(scenario, mission)
    if check_battery:
        require_within_battery(estimate, scenario.source)
    from mavplan.pipeline.vehicle_setup import planned_extras

    requirements, parts = planned_extras(scenario, mission, check.flown_m)
    planned = PlannedMission(
        plan, mission, check, mission_time, requirements, parts, estimate=estimate,
        failsafe=report,
    )
    # The point of no return needs the estimate's energy model (refused with refuse).
    planned = with_point_of_no_return(scenario, planned)
    if report is not None:
        planned.vehicle_requirements.extend(report.requirements)  # contract section 10
    return planned
