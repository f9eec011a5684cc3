"""The vehicle's set-up a mission file depends on: its parameter requirements (contract
section 10), derived from the items, the fence and the rally points alone.

A scenario's plan knows more (which stop lands, the return altitude it checked): the pipeline
derives those requirements with the same dialect tables (:func:`requirements_for`). For a
``.plan`` or ``.waypoints`` file only what the items say is known:

* a ``NAV_LAND`` followed by a ``NAV_TAKEOFF`` lands and continues (and a ``NAV_DELAY`` between
  them waits on the ground);
* a ``DO_GRIPPER`` that releases needs a working gripper;
* ``NAV_RETURN_TO_LAUNCH`` and rally points need the return rules mavplan models (the return
  altitude the file assumed is not in it, so it is not required);
* a fence needs the autopilot to act on it, and its own fences to hold everything flown or
  fenced in (the farthest point from home, the highest point above it);
* the speed: a ``DO_CHANGE_SPEED`` sets it, else the vehicle's default must be what the file
  was planned for; items in the terrain frame need the terrain database.

Which parameters each feature needs is the dialect's answer (``Dialect.requirements``).
"""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import common as mavlink

from mavplan.dialects import Dialect, dialect_for
from mavplan.mission.items import Mission, MissionItem, mission_speed_m_s
from mavplan.mission.requirements import MissionFeatures, VehicleRequirement, merge_requirements

__all__ = ["distance_m", "features_from_items", "requirements_for", "requirements_from_items"]

_EARTH_RADIUS_M = 6_371_008.8
_TERRAIN_FRAMES = frozenset(
    {mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT, mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT}
)
_AMSL_FRAMES = frozenset({mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_FRAME_GLOBAL_INT})


def distance_m(lat1_deg: float, lon1_deg: float, lat2_deg: float, lon2_deg: float) -> float:
    """Horizontal great-circle distance, metres (haversine; the fences' circles are centred
    on home, and a metre's precision is far below the margins added).

    >>> round(distance_m(47.0, 8.0, 47.0, 8.01))
    758
    """
    p1, p2 = math.radians(lat1_deg), math.radians(lat2_deg)
    dp, dl = p2 - p1, math.radians(lon2_deg - lon1_deg)
    a = math.sin(dp / 2) ** 2 + math.cos(p1) * math.cos(p2) * math.sin(dl / 2) ** 2
    return 2 * _EARTH_RADIUS_M * math.asin(min(1.0, math.sqrt(a)))


def requirements_for(dialect: Dialect | int | str, features: MissionFeatures):
    """The merged requirements of ``features`` on ``dialect``'s autopilot."""
    return merge_requirements(dialect_for(dialect).requirements(features))


def _seq(mission: Mission, index: int) -> int:
    """The item's sequence number on the vehicle (ArduPilot's home is seq 0)."""
    return index + (1 if mission.home_in_sequence else 0)


def _is_release(item: MissionItem) -> bool:
    return item.command == mavlink.MAV_CMD_DO_GRIPPER and item.params[1] == float(
        mavlink.GRIPPER_ACTION_RELEASE
    )


def _fenced_extent(mission: Mission) -> tuple[float, str]:
    """(farthest distance from home of the inclusion zones and rally points, its words)."""
    home, airspace = mission.home, mission.airspace
    best, why = 0.0, ""
    for i, polygon in enumerate(airspace.polygons):
        if not polygon.inclusion:
            continue
        for lat, lon in polygon.vertices_lat_lon_deg:
            d = distance_m(home.lat_deg, home.lon_deg, lat, lon)
            if d > best:
                best, why = d, f"the inclusion fence polygons[{i}] reaches {d:.0f} m from home"
    for i, circle in enumerate(airspace.circles):
        if not circle.inclusion:
            continue
        lat, lon = circle.center_lat_lon_deg
        d = distance_m(home.lat_deg, home.lon_deg, lat, lon) + circle.radius_m
        if d > best:
            best, why = d, f"the inclusion fence circles[{i}] reaches {d:.0f} m from home"
    for i, rally in enumerate(airspace.rally_points):
        d = distance_m(home.lat_deg, home.lon_deg, rally.lat_deg, rally.lon_deg)
        if d > best:
            best, why = d, f"rally point {i} is {d:.0f} m from home"
    return best, why


def features_from_items(mission: Mission) -> MissionFeatures:
    """What a mission's items, fence and rally points ask of the vehicle (see the module)."""
    dialect = dialect_for(mission.autopilot)
    items = list(mission.items)
    home = mission.home
    lands, releases, returns = [], [], []
    ground_wait_s = 0.0
    terrain = None
    farthest, farthest_why = 0.0, ""
    highest, highest_why = 0.0, ""
    for i, item in enumerate(items):
        seq = _seq(mission, i)
        command = item.command
        if command == mavlink.MAV_CMD_NAV_LAND:
            wait, takeoff = 0.0, None
            for j in range(i + 1, len(items)):
                nxt = items[j].command
                if nxt == mavlink.MAV_CMD_NAV_TAKEOFF:
                    takeoff = j
                    break
                if nxt == mavlink.MAV_CMD_NAV_DELAY:
                    wait += max(0.0, float(items[j].params[0]))
                elif nxt not in (mavlink.MAV_CMD_DO_GRIPPER,) and not _is_do(nxt):
                    break
            if takeoff is not None:
                lands.append(f"item {seq} NAV_LAND is followed by a NAV_TAKEOFF")
                ground_wait_s = max(ground_wait_s, wait)
        elif _is_release(item):
            releases.append(f"item {seq} DO_GRIPPER releases")
        elif command == mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            returns.append(f"item {seq} NAV_RETURN_TO_LAUNCH")
        if item.is_global and item.command not in (mavlink.MAV_CMD_DO_CHANGE_SPEED,):
            if item.frame in _TERRAIN_FRAMES and terrain is None:
                terrain = f"item {seq} is in the terrain frame"
            if home.known and (item.lat_e7 or item.lon_e7):
                d = distance_m(home.lat_deg, home.lon_deg, item.lat_deg, item.lon_deg)
                if d > farthest:
                    farthest, farthest_why = d, f"item {seq} is {d:.0f} m from home"
            if item.frame not in _TERRAIN_FRAMES:
                above = item.alt_m - home.alt_amsl_m if item.frame in _AMSL_FRAMES else item.alt_m
                if above > highest:
                    highest, highest_why = above, f"item {seq} flies {above:.0f} m above home"
    fenced, fenced_why = _fenced_extent(mission)
    if fenced > farthest:
        farthest, farthest_why = fenced, fenced_why
    airspace = mission.airspace
    written = {
        int(it.params[0])
        for it in items
        if it.command == mavlink.MAV_CMD_DO_CHANGE_SPEED and it.params[1] > 0
    }
    cruise_written = bool(written & {mavlink.SPEED_TYPE_AIRSPEED, mavlink.SPEED_TYPE_GROUNDSPEED})
    vertical_written = {mavlink.SPEED_TYPE_CLIMB_SPEED, mavlink.SPEED_TYPE_DESCENT_SPEED} <= written
    flies = any(it.is_global for it in items)
    return MissionFeatures(
        land_and_continue=tuple(lands),
        ground_wait_s=ground_wait_s,
        releases=tuple(releases),
        return_alt_m=None,
        returns=tuple(returns),
        rally=(
            f"the file's {len(airspace.rally_points)} rally point"
            f"{'' if len(airspace.rally_points) == 1 else 's'}"
            if airspace.rally_points
            else None
        ),
        fence="the file's fence" if airspace.has_fence else None,
        farthest_m=farthest,
        farthest_why=farthest_why,
        highest_m=highest,
        highest_why=highest_why,
        cruise_m_s=mission_speed_m_s(items, dialect) if flies else None,
        cruise_written=cruise_written,
        climb_m_s=None,
        descent_m_s=None,
        vertical_written=vertical_written,
        speed_why="the file's mission speed" if cruise_written else "the file sets no speed",
        terrain=terrain,
    )


def _is_do(command: int) -> bool:
    """A DO command (run between nav commands, not one itself): 176..252 and 3000+ families
    are DO_* in MAVLink's numbering; NAV commands are below 100."""
    return 176 <= command < 300


def requirements_from_items(mission: Mission) -> tuple[VehicleRequirement, ...]:
    """The parameter requirements of a mission file's items, fence and rally points.

    >>> from mavplan.mission.items import HomePosition
    >>> land = MissionItem(mavlink.MAV_CMD_NAV_LAND, 3, lat_e7=470000000, lon_e7=80000000)
    >>> takeoff = MissionItem(mavlink.MAV_CMD_NAV_TAKEOFF, 3, lat_e7=470000000, lon_e7=80000000,
    ...     alt_m=10)
    >>> home = HomePosition(470000000, 80000000, 400.0)
    >>> m = Mission((takeoff, land, takeoff), home, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, 2)
    >>> [(r.param, r.need, r.value) for r in requirements_from_items(m)][0]
    ('MIS_OPTIONS', 'bits set', 4)
    """
    return requirements_for(mission.autopilot, features_from_items(mission))
