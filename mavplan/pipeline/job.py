"""The whole main job but the files: plan, build and check (:func:`plan_mission`)."""

from __future__ import annotations

import time
from dataclasses import dataclass

from mavplan.errors import PlanningError
from mavplan.mission.items import Mission
from mavplan.pipeline.check import MissionCheck, check_mission
from mavplan.pipeline.mission import mission_for_plan
from mavplan.pipeline.plan import PlanResult, plan_path
from mavplan.scenario import Scenario


@dataclass(frozen=True)
class PlannedMission:
    """A scenario's plan, its mission and the mission's check, as :func:`plan_mission` returns."""

    plan: PlanResult
    mission: Mission
    check: MissionCheck
    mission_time_s: float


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
    check = check_mission(scenario, mission, plan)
    mission_time = time.perf_counter() - t0
    if not check.ok:
        raise PlanningError(
            f"{scenario.source}: the built mission fails its checks, nothing written: "
            + "; ".join(check.problems)
        )
    return PlannedMission(plan, mission, check, mission_time)
