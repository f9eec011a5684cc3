"""The autopilot's own return: return altitude, rally altitudes, the return-to-launch path
and the check that it is clear (``end: rtl``, rally points; ``docs/airspace.md``)."""

from __future__ import annotations

import numpy as np

from mavplan.dialects import dialect_for
from mavplan.errors import PlanningError, ScenarioError
from mavplan.scenario import Scenario, geometry_checks
from mavplan.validation import QUANTISATION_M


def rtl_altitude_m(scenario: Scenario) -> float:
    """``mission.rtl_altitude``, else the autopilot's default return altitude above home.

    Raises:
        ScenarioError: neither is known (an autopilot without a default).
    """
    given = scenario.mission.rtl_altitude_m
    default = dialect_for(scenario.vehicle.autopilot).rtl_altitude_m
    if given is None and default is None:
        raise ScenarioError(
            scenario.source,
            "mission.rtl_altitude",
            f"is required for end: rtl on {scenario.vehicle.autopilot} (no known default)",
        )
    chosen = given if given is not None else default
    assert chosen is not None  # both None was refused above
    return float(chosen)


def rally_surface_m(scenario: Scenario, point_m) -> tuple[float, int]:
    """The surface a return to the rally point ``point_m`` lands on: ``(z, i)``, the top face
    of ``planning_obstacles()[i]`` under the point, or ``(z, -1)`` for the ground
    (``geometry_checks.landing_surface``). Both autopilots land there: PX4 at the end of
    Return mode, ArduCopter with ``RTL_ALT_FINAL`` 0, its default (``docs/airspace.md``)."""
    return geometry_checks.landing_surface(point_m, scenario.bounds, scenario.planning_obstacles())


def rally_item_alt_rel_m(scenario: Scenario, point_m) -> float:
    """The altitude above home a rally item carries for the scenario's autopilot
    (``docs/airspace.md``, section 9).

    PX4 takes it for the place it lands (its return altitude is ``RTL_RETURN_ALT`` above
    that), so it gets the surface under the point; ArduPilot takes it for the least altitude
    to return at, so it gets the point's z. Both relative to the
    start (home)."""
    home_z = float(scenario.start.position_m[2])
    if dialect_for(scenario.vehicle.autopilot).airspace.rally_alt_is_destination:
        return rally_surface_m(scenario, point_m)[0] - home_z
    return float(point_m[2]) - home_z


def rtl_path_m(scenario: Scenario, from_m, to_m=None, model: str | None = None) -> np.ndarray:
    """What the autopilot flies on return to launch from ``from_m`` to home (``to_m`` None) or
    to the rally point ``to_m``: the return model of ``model``'s dialect (default the
    scenario's autopilot; :mod:`mavplan.dialects.returns`, the one rule for ``end: rtl``, the
    estimate and the failsafe check of every point): climb straight up to the return
    altitude (never down), straight to above the destination at that altitude, descend and
    land on the surface there. Shape (4, 3): the start, the top of the climb, above the
    destination, the touchdown (``docs/airspace.md``, section 9)."""
    from mavplan.failsafe import return_targets  # noqa: PLC0415

    dialect = dialect_for(model or scenario.vehicle.autopilot)
    returns = dialect.return_model
    here = np.asarray(from_m, dtype=float)
    if returns is None:  # no known model: straight up, across, down (the simplest return)
        start = np.asarray(scenario.start.position_m, dtype=float)
        end = start if to_m is None else np.asarray(to_m, dtype=float)
        z = max(float(here[2]), float(start[2]) + rtl_altitude_m(scenario))
        return np.array([here, [here[0], here[1], z], [end[0], end[1], z], end])
    home, rally, _, home_z = return_targets(scenario, returns)
    if to_m is None:
        destination = -1
    else:
        point = np.asarray(to_m, dtype=float)
        known = [k for k, p in enumerate(scenario.rally_m) if np.allclose(p, point)]
        if known:
            destination = known[0]
        else:
            surface_z = rally_surface_m(scenario, point)[0]
            rally = [*rally, returns.rally_target(point, surface_z, home_z)]
            destination = len(rally) - 1
    params = returns.params_for(rtl_altitude_m(scenario))
    path, _ = returns.path_m(here, home, rally, home_z, params, destination)
    return path[[0, 1, 2, 4]]


def rtl_destination_m(scenario: Scenario, from_m) -> np.ndarray | None:
    """Where the scenario's autopilot returns to from ``from_m`` by its own rule: None for
    home, else the rally point (:meth:`~mavplan.dialects.returns.ReturnModel.choose`)."""
    from mavplan.failsafe import return_targets  # noqa: PLC0415

    returns = dialect_for(scenario.vehicle.autopilot).return_model
    if returns is None or not scenario.rally_m:
        return None
    home, rally, _, _ = return_targets(scenario, returns)
    params = returns.params_for(rtl_altitude_m(scenario))
    k = int(returns.choose(np.asarray(from_m, dtype=float)[None, :2], home, rally, params)[0])
    return None if k < 0 else np.asarray(scenario.rally_m[k], dtype=float)


_RTL_PARTS = ("the climb above the goal", "the straight line home", "the descent at home")
_RALLY_PARTS = (
    "the climb above the goal",
    "the straight line to the rally point",
    "the descent and landing at the rally point",
)


def rtl_problems(scenario: Scenario, from_m, world=None, to_m=None, model=None) -> list[str]:
    """Where the autopilot's own return from ``from_m`` (:func:`rtl_path_m`; to ``to_m``, a
    rally point, when given, as ``model`` flies it) leaves ``bounds`` or comes within the
    clearance of an obstacle, each in words naming it. The landing at a rally point may touch
    the roof it lands on, and only that one (as a landing stop's column)."""
    world = world or scenario.world()
    path = rtl_path_m(scenario, from_m, to_m, model)
    problems = []
    ceiling = float(scenario.bounds.max_m[2])
    if path[1][2] > ceiling + QUANTISATION_M:
        problems.append(f"climbs to z {path[1][2]:g}, above bounds.max z {ceiling:g}")
    roof = -1 if to_m is None else rally_surface_m(scenario, to_m)[1]
    parts = _RTL_PARTS if to_m is None else _RALLY_PARTS
    for k, (part, a, b) in enumerate(zip(parts, path[:-1], path[1:], strict=True)):
        skip = roof if k == 2 else -1  # the landing column stands on the roof
        part_world = geometry_checks.without(world, skip)
        if np.allclose(a, b) or part_world.segment_clearance(a, b) >= scenario.clearance_m:
            continue
        # Which obstacle (one world per obstacle: only for a return that is not clear).
        i, d = geometry_checks.nearest_obstacle_to_segment(part_world, a, b)
        i += 1 if 0 <= skip <= i else 0  # back to an index of planning_obstacles()
        if i >= 0 and d < scenario.clearance_m:
            onto = f" onto {scenario.obstacle_label(roof)}" if k == 2 and roof >= 0 else ""
            problems.append(
                f"{part}{onto} ({np.round(a, 1).tolist()} -> {np.round(b, 1).tolist()}) comes "
                f"within {d:.2f} m of {scenario.obstacle_label(i)} (clearance "
                f"{scenario.clearance_m:g} m)"
            )
    return problems


def rtl_and_rally_problems(scenario: Scenario, from_m, world=None) -> list[str]:
    """:func:`rtl_problems` for the return from ``from_m`` to where the autopilot goes by its
    own rule (:func:`rtl_destination_m`: home, or a rally point, naming it)."""
    to_m = rtl_destination_m(scenario, from_m)
    problems = rtl_problems(scenario, from_m, world, to_m)
    if to_m is None:
        return problems
    i = next(k for k, p in enumerate(scenario.rally_m) if np.allclose(p, to_m))
    return [f"the return to rally[{i}]: {p}" for p in problems]


def check_rtl(scenario: Scenario) -> None:
    """``end: rtl``: refuse (exit 3) a return to launch from the goal that would hit something
    (and a return to any rally point).

    Raises:
        PlanningError: naming what the return would hit and where.
    """
    if scenario.mission.rtl_altitude_auto and scenario.mission.rtl_altitude_m is None:
        return  # the plan picks the altitude that clears every return, this one included
    problems = rtl_and_rally_problems(scenario, scenario.goal.position_m)
    if problems:
        given = scenario.mission.rtl_altitude_m is not None
        source = (
            "mission.rtl_altitude"
            if given
            else (
                f"the {scenario.vehicle.autopilot} default; set mission.rtl_altitude to the "
                "vehicle's own"
            )
        )
        raise PlanningError(
            f"{scenario.source}: end: rtl: the autopilot's return to launch from the goal "
            f"(climb to {rtl_altitude_m(scenario):g} m above home ({source}), straight home, "
            f"descend; to a rally point: see each) is not clear: {'; '.join(problems)}. Plan the "
            "way home with end: return, or change mission.rtl_altitude or the rally points"
        )
