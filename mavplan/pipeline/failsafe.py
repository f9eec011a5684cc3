"""The failsafe returns from every point of a built mission's route (contract section 11):
:func:`mavplan.failsafe.failsafe_for` on the flown route, ``mission.failsafe: refuse`` and
``mission.rtl_altitude: auto`` (``docs/failsafe.md``)."""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

from mavplan.errors import PlanningError
from mavplan.mission.items import Mission
from mavplan.pipeline.check import flown_geometry_m
from mavplan.scenario import Scenario

if TYPE_CHECKING:
    from mavplan.failsafe import FailsafeReport


def failsafe_check(scenario: Scenario, mission: Mission) -> tuple[FailsafeReport | None, Scenario]:
    """The failsafe returns from every point of the mission's flown route
    (:func:`mavplan.failsafe.failsafe_for`), and the scenario with ``rtl_altitude: auto``
    resolved to the altitude found (the final ``end: rtl`` return and the estimate use it).

    Raises:
        PlanningError: ``mission.failsafe: refuse`` and a return is not clear from some
            point (exit 3). (The point of no return needs the estimate:
            :func:`mavplan.estimate.with_point_of_no_return` refuses that.)
    """
    from mavplan.failsafe import failsafe_for  # noqa: PLC0415

    settings = scenario.mission
    if settings.failsafe == "off" and not settings.rtl_altitude_auto:
        return None, scenario
    report = failsafe_for(scenario, flown_geometry_m(scenario, mission))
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
