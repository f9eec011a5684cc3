"""Path (ENU metres) -> MAVLink mission items for PX4 or ArduPilot.

The item sequence (``docs/design.md``; every number comes from pymavlink's enums):

1. ``MAV_CMD_NAV_TAKEOFF`` at the start's latitude/longitude, up to the top of the takeoff
   column. It is the first navigation item: PX4 requires that, and ArduCopter will not start
   AUTO on the ground without it.
2. ``MAV_CMD_DO_CHANGE_SPEED``, always: the ground speed (so the vehicle flies the mission's
   speed, not its own ``MPC_XY_CRUISE`` / ``WPNAV_SPEED``), then the climb and descent speeds
   for an autopilot that takes them from a mission (ArduCopter; ``Dialect.change_speed_types``)
   at its default mission rates, the ones the estimate assumes.
3. ``MAV_CMD_NAV_WAYPOINT`` for every path point, the first being the top of the takeoff
   column and the last the goal (whose param4 is the goal heading, when given). For
   ``end: land`` the last waypoint is the approach point straight above the landing point
   (appended below the goal when the path ends higher). ArduCopter ignores a waypoint's yaw,
   so it also gets ``MAV_CMD_CONDITION_YAW`` after the last one.
   At a stop (``stops=``, :class:`StopItems`) the waypoint carries the hold (param1) and the
   stop's yaw; ``MAV_CMD_DO_GRIPPER`` (release) follows it. ArduCopter runs the DO and
   CONDITION commands after a nav command when that command completes, together with the next
   leg (``AP_Mission::advance_current_nav_cmd``), so there (``Dialect.stop_yaw_before_leaving``)
   a stop with a heading is: the waypoint (no hold), ``CONDITION_YAW``, a second waypoint at
   the same point holding the hold plus the turn (:data:`TURN_ALLOWANCE_S`); a release then
   follows as ``DO_GRIPPER`` and a waypoint at the same point holding :data:`RELEASE_HOLD_S`:
   the vehicle turns, holds, releases, and only then leaves.
   A landing stop holds at its approach point, then ``NAV_LAND`` at its latitude/longitude, the
   release and ``NAV_DELAY`` (:data:`LAND_RELEASE_WAIT_S` on the ground: ArduCopter runs the
   DO_GRIPPER on touchdown, as the next nav command starts), and ``NAV_TAKEOFF`` straight up
   to the next path point.
4. The end action: nothing, ``NAV_LAND`` at the landing point (the approach point's latitude
   and longitude: the vehicle descends a vertical column), ``NAV_RETURN_TO_LAUNCH`` or
   ``NAV_LOITER_UNLIM`` at the goal.

The home (``plannedHomePosition``, ArduPilot's item 0) is the start, where the vehicle stands
(``docs/scenario-format.md``, "Coordinates"). Altitudes come from
:class:`mavplan.geodesy.LocalFrame` (z is the height above the origin), above the home (the
start: ``z - start z``) for ``relative`` and above mean sea level for ``amsl``.
``MAV_CMD_NAV_SPLINE_WAYPOINT`` is never emitted (PX4 rejects it; the Bezier smoothing
already happened in planning).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from mavplan.dialects import Dialect
from mavplan.errors import PlanningError
from mavplan.geodesy import LocalFrame
from mavplan.mission.items import HomePosition, Mission, MissionItem, deg_to_e7
from mavplan.vehicles import FrameProfile

#: ``end`` values of the scenario's ``mission`` section.
END_ACTIONS = ("none", "land", "rtl", "loiter")
#: ``altitude_frame`` values -> file frame numbers.
ALTITUDE_FRAMES = {
    "relative": mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
    "amsl": mavlink.MAV_FRAME_GLOBAL,
}
#: DO_CHANGE_SPEED param3: throttle, -1 leaves it unchanged.
_THROTTLE_UNCHANGED = -1.0
#: CONDITION_YAW param2, deg/s: the turn rate at a stop (a half turn in 4 s).
STOP_TURN_RATE_DEG_S = 45.0
#: Seconds added to a stop's hold for its turn (a half turn at STOP_TURN_RATE_DEG_S, plus the
#: yaw acceleration): ArduCopter drops a CONDITION_YAW still running when its nav command ends.
TURN_ALLOWANCE_S = 5.0
#: Seconds held at a stop after the release (ArduCopter), before the next leg.
RELEASE_HOLD_S = 2.0
#: Seconds on the ground after a release at a landing stop (NAV_DELAY), before the takeoff.
LAND_RELEASE_WAIT_S = 3.0
#: Tolerance of the check that path[0] is the top of the takeoff column.
_COLUMN_TOLERANCE_M = 1e-3


def _heading_deg(value_deg: float) -> float:
    """A compass heading in [0, 360) degrees.

    >>> _heading_deg(-90.0), _heading_deg(450.0)
    (270.0, 90.0)
    """
    return float(value_deg) % 360.0


def _with_approach_point(path: np.ndarray, start: np.ndarray, landing_enu_m):
    """(the path ending at the approach point, the landing surface's z, approach appended?).

    The approach point must be straight above the landing point; the path either ends at it or
    ends straight above it (then the approach point is appended: a vertical descent).
    """
    end_point = path[-1]
    if landing_enu_m is None:
        return path, float(start[2]), False
    column = np.asarray(landing_enu_m, dtype=float)
    if column.shape != (2, 3) or not np.all(np.isfinite(column)):
        raise ValueError(f"landing_enu_m must be 2 finite points (approach, landing), not {column}")
    approach, landing = column
    if np.max(np.abs(approach[:2] - landing[:2])) > 0.0 or approach[2] < landing[2]:
        raise ValueError(
            f"the approach point {approach.tolist()} is not straight above the landing point "
            f"{landing.tolist()}"
        )
    if np.max(np.abs(end_point[:2] - approach[:2])) > _COLUMN_TOLERANCE_M or (
        end_point[2] < approach[2] - _COLUMN_TOLERANCE_M
    ):
        raise ValueError(
            f"path_enu_m[-1] {end_point.tolist()} is neither the approach point "
            f"{approach.tolist()} nor straight above it"
        )
    appended = bool(end_point[2] > approach[2] + _COLUMN_TOLERANCE_M)
    kept = path if appended else path[:-1]
    return np.vstack([kept, approach]), float(landing[2]), appended


#: DO_GRIPPER param1: the gripper instance (1 = the first); param2: GRIPPER_ACTION_RELEASE.
_GRIPPER_INSTANCE = 1.0
_GRIPPER_RELEASE = float(mavlink.GRIPPER_ACTION_RELEASE)


@dataclass(frozen=True)
class StopItems:
    """What the mission does at a stop (``docs/scenario-format.md``, "Stops").

    Attributes:
        index: the stop's waypoint in ``path_enu_m``; for a landing, the top of its landing
            column (the next path point is then the top of its takeoff column, straight above).
        hold_s: seconds: the waypoint's param1 (for a landing, the approach point's: the
            vehicle hovers above the landing point, then lands).
        heading_deg: the waypoint's yaw (param4; ArduCopter, which ignores it, also gets a
            CONDITION_YAW after the waypoint), or None.
        release: MAV_CMD_DO_GRIPPER (release) after the hold.
        landing_enu_m: for a landing, (approach point, landing point) as for ``end: land``;
            else None.
    """

    index: int
    hold_s: float = 0.0
    heading_deg: float | None = None
    release: bool = False
    landing_enu_m: np.ndarray | None = None


def _stops_by_index(stops, n: int, ends_landing: bool) -> dict[int, StopItems]:
    """The stops keyed by path index, checked: in order, inside the path, a landing stop
    followed by its takeoff point."""
    out: dict[int, StopItems] = {}
    previous = -1
    for stop in stops:
        last_allowed = n - (2 if stop.landing_enu_m is not None else 1)
        if not previous < stop.index <= last_allowed or (ends_landing and stop.index >= n - 1):
            raise ValueError(
                f"stop index {stop.index} is not after {previous} and inside the path "
                f"(0..{last_allowed})"
            )
        if not (math.isfinite(stop.hold_s) and stop.hold_s >= 0):
            raise ValueError(f"hold_s must be a finite number >= 0, not {stop.hold_s!r}")
        out[stop.index] = stop
        previous = stop.index
    return out


def _approach_below(stop: StopItems, top) -> bool:
    """Whether a landing stop's approach point lies below its waypoint (and is added)."""
    approach = np.asarray(stop.landing_enu_m, dtype=float)[0]
    return bool(top[2] > approach[2] + _COLUMN_TOLERANCE_M)


def _stop_items(
    stop: StopItems, i: int, path, at, untied, alt_of, yaw, dialect, acceptance_radius_m
) -> list:
    """The items after a stop's waypoint: the yaw for ArduCopter, the landing and takeoff
    for a landing stop, the hold on the ground, the gripper release."""
    items = []
    release = untied(mavlink.MAV_CMD_DO_GRIPPER, (_GRIPPER_INSTANCE, _GRIPPER_RELEASE, 0.0, 0.0))
    if stop.landing_enu_m is None and dialect.stop_yaw_before_leaving:
        # The stop's waypoint (written by the caller without a hold) completes on arrival;
        # what follows runs while the vehicle holds at the same point, in order.
        def hold_here(seconds: float) -> MissionItem:
            return at(i, mavlink.MAV_CMD_NAV_WAYPOINT, (seconds, acceptance_radius_m, 0.0, yaw))

        hold_s = float(stop.hold_s)
        if stop.heading_deg is not None:
            # param1 heading, param2 rate, param3 direction 0 (shortest), param4 0 absolute.
            items.append(
                untied(mavlink.MAV_CMD_CONDITION_YAW, (yaw, STOP_TURN_RATE_DEG_S, 0.0, 0.0))
            )
            items.append(hold_here(hold_s + TURN_ALLOWANCE_S))
        if stop.release:
            items += [release, hold_here(RELEASE_HOLD_S)]
        return items
    if stop.heading_deg is not None and not dialect.waypoint_yaw_param:
        items.append(untied(mavlink.MAV_CMD_CONDITION_YAW, (yaw, 0.0, 0.0, 0.0)))
    if stop.landing_enu_m is None:
        return [*items, release] if stop.release else items
    approach, landing = np.asarray(stop.landing_enu_m, dtype=float)
    top, after = path[i], path[i + 1]
    for name, point in (
        ("approach point", approach),
        ("landing point", landing),
        ("next point", after),
    ):
        if np.max(np.abs(point[:2] - top[:2])) > _COLUMN_TOLERANCE_M:
            raise ValueError(
                f"the stop's {name} {point.tolist()} is not straight below or above its "
                f"waypoint {top.tolist()}"
            )
    if _approach_below(stop, top):
        # The approach point below the column's top; the hold is there (param1), hovering.
        items.append(
            at(
                i,
                mavlink.MAV_CMD_NAV_WAYPOINT,
                (float(stop.hold_s), acceptance_radius_m, 0.0, yaw),
                alt_of(approach[2]),
            )
        )
    items.append(at(i, mavlink.MAV_CMD_NAV_LAND, (0.0, 0.0, 0.0, yaw), alt_of(landing[2])))
    # The release follows the touchdown (and so the hold); nothing waits on the ground, where
    # an autopilot may disarm itself after a delay and never take off again.
    if stop.release:
        # ArduCopter runs it on touchdown (the next nav command starting): the NAV_DELAY keeps
        # the vehicle on the ground meanwhile (AP_Mission::is_takeoff_next accepts it between
        # NAV_LAND and NAV_TAKEOFF).
        items.append(release)
        items.append(untied(mavlink.MAV_CMD_NAV_DELAY, (LAND_RELEASE_WAIT_S, -1.0, -1.0, -1.0)))
    # The takeoff climbs straight up to the next path point (the top of its takeoff column).
    items.append(at(i + 1, mavlink.MAV_CMD_NAV_TAKEOFF, (0.0, 0.0, 0.0, yaw)))
    return items


def build_mission(
    path_enu_m: np.ndarray,
    *,
    frame: LocalFrame,
    profile: FrameProfile,
    dialect: Dialect,
    cruise_speed_m_s: float | None,
    start_enu_m,
    takeoff_altitude_m: float,
    goal_heading_deg: float | None,
    end: str,
    altitude_frame: str,
    acceptance_radius_m: float,
    max_items: int,
    landing_enu_m=None,
    stops: tuple[StopItems, ...] = (),
) -> Mission:
    """Turn a planned path into the mission the autopilot flies.

    Args:
        path_enu_m: the flown waypoints, shape (k, 3), ENU metres; ``path_enu_m[0]`` is the
            top of the takeoff column (the start's x, y at max(start z, takeoff altitude)),
            the last point is the goal.
        frame: the local frame at the scenario's origin.
        profile: the multirotor frame (its ``MAV_TYPE`` and default cruise speed).
        dialect: PX4 or ArduPilot.
        cruise_speed_m_s: the scenario's cruise speed, m/s, or None for the profile's.
        start_enu_m: the start position (x, y, z), ENU metres: the mission's home.
        takeoff_altitude_m: the z of the takeoff column's top, metres above the origin.
        goal_heading_deg: the goal heading, degrees clockwise from north, or None.
        end: ``none``, ``land``, ``rtl`` or ``loiter``.
        altitude_frame: ``relative`` (heights above home) or ``amsl``.
        acceptance_radius_m: each waypoint's param2, metres.
        max_items: the vehicle's capacity, counting ArduPilot's home item at seq 0.
        landing_enu_m: for ``end: land``, shape (2, 3): the approach point and the landing
            point straight below it, ENU metres. The approach point is appended as the last
            waypoint when the path ends above it (same x, y); otherwise the path must end at
            it. None: the path's last point is the approach point, landing at home level.
        stops: the stops on the path, in order (:class:`StopItems`): each waypoint's hold,
            yaw and gripper release; a landing stop holds at its approach point, descends its
            column (NAV_LAND), releases, and takes off again (NAV_TAKEOFF to the next path
            point, straight above).

    Returns:
        The :class:`Mission`, home = the start.

    Raises:
        ValueError: a malformed argument (wrong path shape, NaN, unknown ``end`` or
            ``altitude_frame``, a path that does not start at the top of the takeoff column,
            a landing column that is not vertical or the path does not end on).
        PlanningError: the mission needs more than ``max_items`` items (never truncated).
    """
    path = np.asarray(path_enu_m, dtype=float)
    if path.ndim != 2 or path.shape[1] != 3 or len(path) < 1:
        raise ValueError(f"path_enu_m must have shape (k, 3) with k >= 1, not {path.shape}")
    if not np.all(np.isfinite(path)):
        raise ValueError("path_enu_m must be finite (found NaN or inf)")
    start = np.asarray(start_enu_m, dtype=float).reshape(-1)
    if start.shape != (3,) or not np.all(np.isfinite(start)):
        raise ValueError(f"start_enu_m must be 3 finite numbers, not {start_enu_m!r}")
    if end not in END_ACTIONS:
        raise ValueError(f"end must be one of {END_ACTIONS}, not {end!r}")
    if altitude_frame not in ALTITUDE_FRAMES:
        raise ValueError(
            f"altitude_frame must be one of {tuple(ALTITUDE_FRAMES)}, not {altitude_frame!r}"
        )
    if not (math.isfinite(acceptance_radius_m) and acceptance_radius_m > 0):
        raise ValueError(
            f"acceptance_radius_m must be a positive number, not {acceptance_radius_m!r}"
        )
    if goal_heading_deg is not None and not math.isfinite(goal_heading_deg):
        raise ValueError(f"goal_heading_deg must be finite or None, not {goal_heading_deg!r}")
    speed_m_s = profile.cruise_speed_m_s if cruise_speed_m_s is None else float(cruise_speed_m_s)
    if not (math.isfinite(speed_m_s) and speed_m_s > 0):
        raise ValueError(f"cruise speed must be a positive number of m/s, not {speed_m_s!r}")

    # The invariants (README.md, "What it does"): the path starts at the top of the takeoff column.
    column_top = np.array([start[0], start[1], max(start[2], float(takeoff_altitude_m))])
    if np.max(np.abs(path[0] - column_top)) > _COLUMN_TOLERANCE_M:
        raise ValueError(
            f"path_enu_m[0] {path[0].tolist()} is not the top of the takeoff column "
            f"{column_top.tolist()} (the start's x, y at max(start z, takeoff altitude))"
        )

    surface_z_m, approach_appended = None, False
    if end == "land":
        path, surface_z_m, approach_appended = _with_approach_point(path, start, landing_enu_m)

    position_frame = ALTITUDE_FRAMES[altitude_frame]
    home_lat, home_lon, home_alt = (float(v[0]) for v in frame.to_geodetic(start))
    lat_deg, lon_deg, alt_amsl_m = frame.to_geodetic(path)
    if altitude_frame == "relative":
        alt_m = frame.relative_alt_m(alt_amsl_m, home_alt)  # z - start z
    else:
        alt_m = alt_amsl_m
    # Whole millimetres: far below any autopilot's resolution (ArduPilot keeps centimetres),
    # and the files read "46.958", not "46.95812345678901".
    alt_m = np.round(np.asarray(alt_m, dtype=float), 3)
    lat_e7 = [deg_to_e7(v) for v in lat_deg]
    lon_e7 = [deg_to_e7(v) for v in lon_deg]

    # PX4 reads a NaN yaw as "keep the heading mode" (face the next waypoint); ArduPilot
    # ignores a waypoint's param4, and 0 is what its ground stations write.
    free_yaw = dialect.unset_yaw_deg
    goal_yaw = free_yaw if goal_heading_deg is None else _heading_deg(goal_heading_deg)

    def at(index: int, command: int, params, alt: float | None = None) -> MissionItem:
        return MissionItem(
            command=command,
            frame=position_frame,
            params=params,
            lat_e7=lat_e7[index],
            lon_e7=lon_e7[index],
            alt_m=float(alt_m[index] if alt is None else alt),
        )

    def untied(command: int, params) -> MissionItem:
        return MissionItem(command=command, frame=mavlink.MAV_FRAME_MISSION, params=params)

    items: list[MissionItem] = [
        # param1 pitch 0 (multirotors ignore it), param4 yaw.
        at(0, mavlink.MAV_CMD_NAV_TAKEOFF, (0.0, 0.0, 0.0, free_yaw)),
    ]
    # Always: the vehicle's own default speeds are not the ones the estimate used. The ground
    # speed first (QGroundControl and the readers take the first DO_CHANGE_SPEED's).
    speeds = {
        mavlink.SPEED_TYPE_GROUNDSPEED: speed_m_s,
        mavlink.SPEED_TYPE_CLIMB_SPEED: dialect.mission_climb_m_s,
        mavlink.SPEED_TYPE_DESCENT_SPEED: dialect.mission_descent_m_s,
    }
    for speed_type, value in speeds.items():
        if speed_type in dialect.change_speed_types:
            items.append(
                untied(
                    mavlink.MAV_CMD_DO_CHANGE_SPEED,
                    (float(speed_type), float(value), _THROTTLE_UNCHANGED, 0.0),
                )
            )
    last = len(path) - 1
    # The goal's heading holds from the goal on (down to the approach point, when added).
    goal_index = last - 1 if approach_appended else last
    at_stop = _stops_by_index(stops, len(path), end == "land")

    def alt_of(z_m: float) -> float:
        alt = frame.alt_amsl_m + z_m
        return round(alt - home_alt if altitude_frame == "relative" else alt, 3)

    for i in range(len(path)):
        yaw = goal_yaw if i >= goal_index else free_yaw
        stop = at_stop.get(i)
        if stop is not None and stop.heading_deg is not None:
            yaw = _heading_deg(stop.heading_deg)
        hold_s = 0.0 if stop is None else stop.hold_s
        if stop is not None and stop.landing_enu_m is not None and _approach_below(stop, path[i]):
            hold_s = 0.0  # held at the approach point below instead
        if surface_z_m is not None and i == last:
            # stopped over the landing column before NAV_LAND (Dialect.landing_approach_hold_s)
            hold_s = max(hold_s, dialect.landing_approach_hold_s)
        if (
            stop is not None
            and stop.landing_enu_m is None
            and dialect.stop_yaw_before_leaving
            and stop.heading_deg is not None
        ):
            hold_s = 0.0  # held by the waypoint after the turn (_stop_items)
        # param1 hold, param2 acceptance radius, param3 pass-through radius 0, param4 yaw.
        items.append(
            at(i, mavlink.MAV_CMD_NAV_WAYPOINT, (hold_s, float(acceptance_radius_m), 0.0, yaw))
        )
        if stop is not None:
            items.extend(
                _stop_items(
                    stop, i, path, at, untied, alt_of, yaw, dialect, float(acceptance_radius_m)
                )
            )
    if goal_heading_deg is not None and not dialect.waypoint_yaw_param:
        # param1 heading, param2 rate 0 (default), param3 direction 0, param4 0 = absolute.
        items.append(untied(mavlink.MAV_CMD_CONDITION_YAW, (goal_yaw, 0.0, 0.0, 0.0)))
    if surface_z_m is not None:
        # At the approach point's lat/lon: NAV_LAND descends the vertical column from there.
        # Both autopilots ignore its altitude; it is written as the landing surface's.
        surface_alt_m = frame.alt_amsl_m + surface_z_m
        if altitude_frame == "relative":
            surface_alt_m -= home_alt
        items.append(
            at(
                last,
                mavlink.MAV_CMD_NAV_LAND,
                (0.0, 0.0, 0.0, goal_yaw),
                alt=round(surface_alt_m, 3),
            )
        )
    elif end == "rtl":
        items.append(untied(mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH, (0.0, 0.0, 0.0, 0.0)))
    elif end == "loiter":
        items.append(at(last, mavlink.MAV_CMD_NAV_LOITER_UNLIM, (0.0, 0.0, 0.0, goal_yaw)))

    slots = len(items) + (1 if dialect.home_in_mission else 0)
    if slots > max_items:
        home_note = " (including ArduPilot's home item at seq 0)" if dialect.home_in_mission else ""
        raise PlanningError(
            f"the mission needs {slots} items{home_note}, more than max_items {max_items}; "
            "raise mission.max_items if the vehicle holds more, or mission.path_tolerance "
            "for fewer waypoints"
        )
    unflown = sorted({item.command for item in items if not dialect.flies_command(item.command)})
    if unflown:  # pragma: no cover - guards future edits of this function
        raise AssertionError(f"{dialect.name} does not fly commands {unflown}")

    # The vehicle stands at the start: that is its home, and relative altitudes count from it.
    home = HomePosition(
        lat_e7=deg_to_e7(home_lat), lon_e7=deg_to_e7(home_lon), alt_amsl_m=round(home_alt, 3)
    )
    return Mission(
        items=tuple(items),
        home=home,
        autopilot=dialect.mav_autopilot,
        vehicle_type=profile.mav_type,
        # What the vehicle will fly: the DO_CHANGE_SPEED value, or the autopilot's default,
        # which equals it when no DO_CHANGE_SPEED was needed.
        cruise_speed_m_s=speed_m_s,
        hover_speed_m_s=speed_m_s,
    )
