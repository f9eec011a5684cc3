"""What ``mavplan plan`` tells a pilot: distance, time, altitude, nearest obstacle, battery.

:func:`summarize` turns a planned mission into a :class:`PlanSummary`, a value a script can
read; :meth:`PlanSummary.text` is the few lines ``mavplan plan`` prints and
:meth:`PlanSummary.as_json` the object ``mavplan plan --json`` prints (every key of the
command-line contract in ``README.md`` plus ``estimate``, ``waypoints`` and
``nearest_obstacle``). Nothing here prints or opens a file::

    planned = plan_mission(load_scenario("missions/paper-case-1.yaml"))
    print(summarize(planned).text())
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from mavplan.dialects import BY_NAME, dialect_for
from mavplan.estimate import FlightEstimate, estimate_mission, format_duration
from mavplan.mission.requirements import merge_requirements

if TYPE_CHECKING:
    from mavplan.pipeline import PlannedMission


@dataclass(frozen=True)
class NearestObstacle:
    """The obstacle the flown path comes closest to.

    Attributes:
        index: its index in the scenario's ``obstacles`` (in ``no_fly`` for a no-fly zone).
        kind: ``box``, ``cylinder``, ``sphere``, ``prism`` (or the obstacle class's name);
            for a no-fly zone ``no_fly circle`` or ``no_fly polygon``.
        name: the obstacle's name, when it has one.
        distance_m: the smallest distance between a flown leg and its surface.
        at_m: the point of the flown path nearest to it is on the leg from ``at_m[0]`` to
            ``at_m[1]`` (ENU metres).
    """

    index: int
    kind: str
    name: str | None
    distance_m: float
    at_m: tuple[tuple[float, float, float], tuple[float, float, float]]
    no_fly: bool = False

    @property
    def label(self) -> str:
        """``obstacles[3] "crane"``, ``obstacles[3] (cylinder)``, ``no_fly[0] "helipad"``."""
        key = f"{'no_fly' if self.no_fly else 'obstacles'}[{self.index}]"
        return f'{key} "{self.name}"' if self.name else f"{key} ({self.kind})"

    def as_json(self) -> dict:
        return {
            "index": self.index,
            "type": self.kind,
            "name": self.name,
            "distance_m": round(self.distance_m, 3),
            "leg_m": [[round(c, 3) for c in p] for p in self.at_m],
            "no_fly": self.no_fly,
        }


@dataclass(frozen=True)
class PlanSummary:
    """A planned mission in a pilot's terms, and the ``--json`` object.

    Attributes:
        name, frame, autopilot: the scenario's.
        files: the files written.
        mission_items: items as uploaded (with ArduPilot's home item).
        distance_m: length of the flown geometry (takeoff and landing columns included).
        highest_alt_m, highest_alt_amsl_m: the highest flown point above home and above sea
            level.
        nearest: the nearest obstacle, or None in an empty scene.
        min_clearance_m: the smallest distance of a flown leg to any obstacle (inf if none).
        clearance_m: the scenario's required clearance.
        estimate: flight time and battery.
        waypoints: the flown points (see :func:`flown_points`).
        warnings: in plain words.
        fence_items: the fence items the vehicle gets (``MAV_MISSION_TYPE_FENCE``: a vertex
            per polygon vertex, one per circle), 0 without a fence.
        rally_points: the rally points written.
        failsafe: the failsafe check's ``--json`` object (contract section 11), or None when
            it is off.
        failsafe_line: its summary line.
    """

    name: str
    frame: str
    autopilot: str
    files: tuple[str, ...]
    mission_items: int
    distance_m: float
    highest_alt_m: float
    highest_alt_amsl_m: float
    nearest: NearestObstacle | None
    min_clearance_m: float
    clearance_m: float
    estimate: FlightEstimate
    waypoints: tuple[dict, ...]
    warnings: tuple[str, ...]
    cruise_speed_m_s: float
    planning_time_s: float
    seed: int
    algorithm: str
    stages: dict = field(default_factory=dict)
    fence_items: int = 0
    rally_points: int = 0
    vehicle_requirements: tuple = ()
    parts: int = 0
    #: The bounds used (:func:`mavplan.scenario.bounds.bounds_report`), or None.
    bounds: dict | None = None
    failsafe: dict | None = None
    failsafe_line: str | None = None

    def text(self, verbose: bool = False) -> str:
        """The lines ``mavplan plan`` prints (the stage table only when ``verbose``)."""
        e = self.estimate
        lines = [
            f"{self.name}: {self.frame} on {_display_name(self.autopilot)}, "
            f"{self.mission_items} mission items",
            f"  distance          {_distance(self.distance_m)}",
            f"  flight time       {format_duration(e.flight_time_s)} "
            f"(cruise {self.cruise_speed_m_s:g} m/s"
            + (", with the return to launch)" if e.phases["return"]["time_s"] > 0 else ")"),
            f"  highest point     {self.highest_alt_m:.0f} m above home "
            f"({self.highest_alt_amsl_m:.0f} m above sea level)",
        ]
        if self.nearest is None:
            lines.append("  nearest obstacle  none: the scene has no obstacles")
        else:
            lines.append(
                f"  nearest obstacle  {self.nearest.label}, {self.nearest.distance_m:.1f} m "
                f"from the path (required {self.clearance_m:g} m)"
            )
        verdict = (
            f"within the usable {e.usable_wh:.0f} Wh ({1 - e.profile.reserve:.0%})"
            if e.within_battery
            else f"MORE than the usable {e.usable_wh:.0f} Wh ({1 - e.profile.reserve:.0%})"
        )
        lines.append(
            f"  battery           {e.energy_wh:.1f} Wh of {e.battery_wh:g} Wh "
            f"({e.battery_fraction:.0%}), {verdict}"
        )
        if self.bounds is not None and self.bounds["given_as"] != "metres":
            from mavplan.scenario.bounds import report_line  # noqa: PLC0415

            lines.append(f"  bounds            {report_line(self.bounds)}")
        if self.fence_items or self.rally_points:
            lines.append(
                f"  fence             {self.fence_items} fence items, {self.rally_points} rally "
                f"point{'' if self.rally_points == 1 else 's'}"
            )
        if self.parts:
            lines.append(
                f"  missions          {self.parts}, one per landing (mission.split_at_landings):"
                " upload them one after the other"
            )
        if self.vehicle_requirements:
            # The checklist: what the vehicle's parameters must be (contract section 10).
            lines.append("  vehicle set-up    (mavplan check / upload --set-params compare and set)")
            for req in self.vehicle_requirements:
                reboot = ", reboot" if req.reboot else ""
                lines.append(f"    {req.param} {req.required_text()}{reboot}: {req.why}")
        if self.failsafe_line:
            lines.append(f"  failsafe          {self.failsafe_line}")
        if verbose:
            lines.append(
                f"  vehicle model     {e.profile.reference}: {e.profile.mass_kg:g} kg, "
                f"hover {e.hover_power_w:.0f} W, cruise {e.cruise_power_w:.0f} W"
            )
            lines.append(
                f"  planned in        {self.planning_time_s * 1000:.1f} ms (seed {self.seed})"
            )
            for name in ("rrt", "astar", "bezier", "legs"):
                s = self.stages.get(name)
                if s is not None:
                    searches = s.get("searches", 1)
                    lines.append(
                        f"  {name:7s} {s['waypoints']:4d} waypoints {s['length_m']:10.1f} m "
                        f"{s['time_s'] * 1000:8.2f} ms"
                        + (f" ({searches} searches, the shortest kept)" if searches > 1 else "")
                    )
        lines.extend(f"  warning: {w}" for w in self.warnings)
        lines.extend(f"  wrote {f}" for f in self.files)
        return "\n".join(lines)

    def as_json(self) -> dict:
        """The ``--json`` object: the contract's keys, then the pilot's."""
        clearance = self.min_clearance_m
        return {
            "status": "ok",
            "name": self.name,
            "files": list(self.files),
            "mission_items": self.mission_items,
            "length_m": round(self.distance_m, 3),
            "min_clearance_m": round(clearance, 3) if math.isfinite(clearance) else None,
            "planning_time_s": round(self.planning_time_s, 6),
            "seed": self.seed,
            "algorithm": self.algorithm,
            "frame": self.frame,
            "autopilot": self.autopilot,
            "stages": self.stages,
            "warnings": list(self.warnings),
            "highest_alt_m": round(self.highest_alt_m, 3),
            "highest_alt_amsl_m": round(self.highest_alt_amsl_m, 3),
            "nearest_obstacle": None if self.nearest is None else self.nearest.as_json(),
            "estimate": self.estimate.as_json(),
            "waypoints": list(self.waypoints),
            "fence_items": self.fence_items,
            "rally_points": self.rally_points,
            "vehicle_requirements": [r.as_json() for r in self.vehicle_requirements],
            "mission_parts": self.parts,
            "bounds": self.bounds,
            "failsafe": self.failsafe,
        }


def _display_name(autopilot: str) -> str:
    """``px4`` -> ``PX4`` (the dialect's ``display_name``; an unknown name as it is)."""
    dialect = BY_NAME.get(autopilot)
    return autopilot if dialect is None else dialect.display_name


def _distance(metres: float) -> str:
    """``7442.2`` -> ``"7.44 km"``; under a kilometre, ``"380 m"``.

    >>> _distance(7442.2), _distance(380.4)
    ('7.44 km', '380 m')
    """
    return f"{metres / 1000:.2f} km" if metres >= 1000 else f"{metres:.0f} m"


def _xyz(p) -> tuple[float, float, float]:
    return (float(p[0]), float(p[1]), float(p[2]))


def nearest_obstacle(scenario, flown_m: np.ndarray) -> NearestObstacle | None:
    """The obstacle nearest to the flown polyline, or None when there are no obstacles.

    The nearest leg comes from the world's exact segment distances; the obstacle is then the
    one nearest to that leg.
    """

    obstacles = scenario.planning_obstacles()  # the no-fly zones count (after the obstacles)
    flown = np.asarray(flown_m, dtype=float)
    if not obstacles or len(flown) < 2:
        return None
    world = scenario.world()
    clearances = world.segments_clearance(flown[:-1], flown[1:])
    # A vertical takeoff or landing column that stands on a roof touches it by design (the
    # only legs allowed to): they do not count as the path coming near an obstacle.
    starts, ends = flown[:-1], flown[1:]
    vertical = np.hypot(*(ends - starts)[:, :2].T) < 1e-6
    lower = np.where((starts[:, 2] <= ends[:, 2])[:, None], starts, ends)
    on_surface = np.array(
        [bool(v) and float(world.point_distances(p).min()) < scenario.clearance_m
         for v, p in zip(vertical, lower, strict=True)]
    )  # fmt: skip
    if not on_surface.all():
        clearances = np.where(on_surface, np.inf, clearances)
    k = int(np.argmin(clearances))
    a, b = flown[k], flown[k + 1]
    # The world's grid finds the obstacle nearest to that leg among the few within reach
    # (measuring each of 20,000 obstacles alone cost seconds).
    i, distance_m = world.segment_nearest_obstacle(a, b)
    obstacle = obstacles[i]
    zone = i - len(scenario.obstacles)
    kind = getattr(obstacle, "kind", None) or type(obstacle).__name__.lower()
    return NearestObstacle(
        index=i if zone < 0 else zone,
        kind=kind if zone < 0 else f"no_fly {scenario.no_fly[zone].kind}",
        name=getattr(obstacle, "name", None),
        distance_m=distance_m,
        at_m=(_xyz(a), _xyz(b)),
        no_fly=zone >= 0,
    )


def flown_points(scenario, mission, landing_ground_z_m: float | None = None) -> list[dict]:
    """The points the vehicle flies through, from the mission's written numbers.

    The home (launch) point first, then every positioned navigation item in order
    (``command``: ``takeoff``, ``waypoint``, ``land``, ``loiter``) with its ``seq`` as
    uploaded: ``lat``, ``lon`` (degrees), ``alt`` (metres above home), ``alt_amsl``, and
    ``x``, ``y``, ``z`` (ENU metres at the scenario origin). A landing's point is where it
    touches down (``landing_ground_z_m`` when given).
    """
    from pymavlink.dialects.v20 import common as mavlink

    from mavplan.mission.items import POSITION_COMMANDS
    from mavplan.pipeline import local_frame

    frame = local_frame(scenario)
    home_amsl = mission.home.alt_amsl_m
    offset = 1 if mission.home_in_sequence else 0
    names = {
        mavlink.MAV_CMD_NAV_TAKEOFF: "takeoff",
        mavlink.MAV_CMD_NAV_WAYPOINT: "waypoint",
        mavlink.MAV_CMD_NAV_SPLINE_WAYPOINT: "spline_waypoint",
        mavlink.MAV_CMD_NAV_LAND: "land",
        mavlink.MAV_CMD_NAV_LOITER_UNLIM: "loiter",
        mavlink.MAV_CMD_NAV_LOITER_TIME: "loiter",
        mavlink.MAV_CMD_NAV_LOITER_TURNS: "loiter",
    }
    rows: list[tuple[str, int | None, float, float, float]] = [
        ("home", None, mission.home.lat_deg, mission.home.lon_deg, home_amsl)
    ]
    for index, item in enumerate(mission.items):
        if item.command not in POSITION_COMMANDS or not item.is_global:
            continue
        alt = item.alt_m if item.frame == mavlink.MAV_FRAME_GLOBAL else home_amsl + item.alt_m
        name = names.get(item.command, str(item.command))
        rows.append((name, index + offset, item.lat_deg, item.lon_deg, alt))
    lat = np.array([r[2] for r in rows])
    lon = np.array([r[3] for r in rows])
    amsl = np.array([r[4] for r in rows], dtype=float)
    enu = np.asarray(frame.to_enu(lat, lon, amsl), dtype=float).reshape(-1, 3)
    out = []
    for (command, seq, la, lo, alt_amsl), p in zip(rows, enu, strict=True):
        x, y, z = (float(c) + 0.0 for c in np.round(p, 3))
        if command == "land" and landing_ground_z_m is not None:
            alt_amsl += landing_ground_z_m - z
            z = float(landing_ground_z_m)
        out.append(
            {
                "command": command,
                "seq": seq,
                "lat": round(float(la), 8),
                "lon": round(float(lo), 8),
                "alt": round(float(alt_amsl - home_amsl), 3),
                "alt_amsl": round(float(alt_amsl), 3),
                "x": round(x, 3),
                "y": round(y, 3),
                "z": round(z, 3),
            }
        )
    return out


def plain_warnings(
    planned: PlannedMission, estimate: FlightEstimate, files: Sequence[str | Path] = ()
) -> list[str]:
    """The plan's warnings in a pilot's words (``files``: those written, when known)."""
    plan = planned.plan
    scenario = plan.scenario
    warnings = list(
        scenario.warnings
    )  # what loading the scenario found (ignored GeoJSON points...)
    if scenario.mission.end == "rtl" and scenario.mission.rtl_altitude_m is None:
        from mavplan.pipeline import rtl_altitude_m

        # PX4 returns RTL_RETURN_ALT above its destination: for a rally point, the surface there.
        px4_rally = (
            "; above the surface under a rally point for a return there"
            if scenario.rally_m and _rally_is_destination(scenario)
            else ""
        )
        warnings.append(
            "the mission ends with return to launch, which the autopilot flies itself; mavplan "
            f"checked that return at the autopilot's default return altitude "
            f"({rtl_altitude_m(scenario):g} m above home{px4_rally}): set mission.rtl_altitude "
            "if the vehicle's RTL_ALT / RTL_RETURN_ALT is different"
        )
    fallbacks = int(plan.stages["bezier"].details.get("fallbacks", 0))
    if fallbacks:
        warnings.append(
            f"{fallbacks} corner{'s' if fallbacks > 1 else ''} of the path could not be rounded "
            "off without coming too close to an obstacle, so the path turns sharply there "
            "(the vehicle slows down for it)"
        )
    airspace = planned.mission.airspace
    if not airspace.is_empty:
        from mavplan.mission.airspace import capacity_warnings

        warnings.extend(capacity_warnings(airspace, scenario.vehicle.autopilot))
        warnings.extend(_px4_rally_warnings(scenario))
        if files and not any(str(f).endswith(".plan") for f in files):
            warnings.append(
                "the fence and rally points are NOT written: they are in the .plan only (a "
                ".waypoints file cannot carry them); add plan to --formats"
            )
        else:
            warnings.append(
                "the fence and rally points are in the .plan only (a .waypoints file cannot "
                "carry them): upload the .plan to send them to the vehicle"
            )
    warnings.extend(estimate.notes)
    if not estimate.within_battery:
        warnings.append(
            f"the battery is not enough: {estimate.energy_wh:.1f} Wh needed, "
            f"{estimate.usable_wh:.1f} Wh usable"
        )
    elif estimate.hover_time_left_s < 120:
        warnings.append(
            f"little battery margin: about {format_duration(estimate.hover_time_left_s)} of "
            "hover left above the reserve on arrival (no wind in the estimate)"
        )
    return warnings


def _rally_is_destination(scenario) -> bool:
    """The autopilot lands at a rally point and returns above it (PX4), not at the rally
    item's altitude (ArduPilot)."""
    return dialect_for(scenario.vehicle.autopilot).airspace.rally_alt_is_destination


def _px4_rally_warnings(scenario) -> list[str]:
    """PX4 returns ``RTL_RETURN_ALT`` above the surface under a rally point, whatever its z
    (``docs/airspace.md``, section 9): say so where that is lower than the z given."""
    if not _rally_is_destination(scenario):
        return []
    from mavplan.pipeline import rally_surface_m, rtl_altitude_m

    rtl_m = rtl_altitude_m(scenario)
    warnings = []
    for i, point in enumerate(scenario.rally_m):
        surface_z, on = rally_surface_m(scenario, point)
        if surface_z + rtl_m < float(point[2]) - 0.5:
            under = "roof" if on >= 0 else "ground"
            warnings.append(
                f"rally[{i}]: PX4 returns to it at z {surface_z + rtl_m:g} (RTL_RETURN_ALT "
                f"{rtl_m:g} m above the {under} under it), lower than the given z "
                f"{float(point[2]):g}, and lands there"
            )
    return warnings


def summarize(
    planned: PlannedMission,
    files: Sequence[str | Path] = (),
    estimate: FlightEstimate | None = None,
) -> PlanSummary:
    """A planned mission in a pilot's terms.

    Args:
        planned: what :func:`mavplan.pipeline.plan_mission` returned.
        files: the files written (listed in the summary).
        estimate: the flight estimate, when already computed (else it is).

    Returns:
        A :class:`PlanSummary`.
    """
    plan, check, mission = planned.plan, planned.check, planned.mission
    scenario = plan.scenario
    if estimate is None:
        estimate = planned.estimate or estimate_mission(scenario, mission)
    ground = plan.landing_column_m[1][2] if plan.landing_column_m is not None else None
    points = flown_points(scenario, mission, ground)
    highest = max(points, key=lambda p: p["alt"])
    return PlanSummary(
        name=scenario.name,
        frame=scenario.vehicle.frame,
        autopilot=scenario.vehicle.autopilot,
        files=tuple(str(f) for f in files),
        mission_items=len(mission.link_items()),
        distance_m=float(check.length_m),
        highest_alt_m=float(highest["alt"]),
        highest_alt_amsl_m=float(highest["alt_amsl"]),
        nearest=nearest_obstacle(scenario, check.flown_m),
        min_clearance_m=float(check.min_clearance_m),
        clearance_m=float(scenario.clearance_m),
        estimate=estimate,
        waypoints=tuple(points),
        warnings=tuple(plain_warnings(planned, estimate, files)),
        cruise_speed_m_s=estimate.cruise_speed_m_s,
        planning_time_s=float(plan.planning_time_s),
        seed=int(plan.seed),
        algorithm=plan.algorithm,
        stages={name: report.as_json() for name, report in plan.stages.items()},
        fence_items=_fence_item_count(mission.airspace, scenario.vehicle.autopilot),
        rally_points=len(mission.airspace.rally_points),
        vehicle_requirements=merge_requirements(getattr(planned, "vehicle_requirements", ())),
        parts=len(getattr(planned, "parts", ())),
        bounds=_bounds_used(scenario),
        failsafe=None if planned.failsafe is None else planned.failsafe.as_json(),
        failsafe_line=None if planned.failsafe is None else planned.failsafe.summary_line(),
    )


def _bounds_used(scenario) -> dict:
    """The bounds in metres and degrees, and how the file gave them (contract section 12)."""
    from mavplan.geodesy import LocalFrame  # noqa: PLC0415
    from mavplan.scenario.bounds import bounds_report  # noqa: PLC0415

    o = scenario.origin
    frame = LocalFrame(o.lat_deg, o.lon_deg, o.alt_amsl_m)
    return bounds_report(scenario.bounds, frame, scenario.bounds_given_as)


def _fence_item_count(airspace, autopilot: str) -> int:
    """How many fence items the vehicle gets (polygon vertices, circles, the return point)."""
    if not airspace.has_fence:
        return 0
    from mavplan.mission.airspace import airspace_items

    return len(airspace_items(airspace, autopilot)[0])
