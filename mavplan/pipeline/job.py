"""The whole main job but the files: plan, build and check (:func:`plan_mission`)."""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING

from mavplan.errors import PlanningError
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
        PlanningError: no path within the limits, too many items, a built mission that
            fails the mission invariants (never handed out), or with ``mission.failsafe:
            refuse`` a failsafe return that is not clear (:func:`failsafe_check`).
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
    return PlannedMission(plan, mission, check, mission_time, report)
