"""One mission per landing, for an autopilot that cannot take off again within one mission.

PX4 v1.15 rejects a whole mission holding a ``NAV_TAKEOFF`` after any position item
(``FeasibilityChecker::checkTakeoff``: "takeoff not first waypoint item"), so a scenario stop
with ``land: true`` is written, with ``mission.split_at_landings: true``, as several missions
(contract section 6): part 1 flies from the start to the first landing (``NAV_LAND`` and the
release after it), part 2 takes off from where part 1 landed, and so on. Each part after the
first:

* has its home where the previous part landed (the vehicle arms there: its home), at the
  landing surface's altitude, so every altitude above home is re-based to it (items and rally
  points in the relative frame; the fence's polygons and circles carry no altitude);
* starts with the ``NAV_TAKEOFF`` of the landing stop, then the same ``DO_CHANGE_SPEED`` items
  as the first part (the vehicle starts a new mission at its own default speeds).

The ``NAV_DELAY`` a release on the ground waits for before the takeoff is dropped: the part
ends there.
"""

from __future__ import annotations

import dataclasses

from pymavlink.dialects.v20 import common as mavlink

from mavplan.mission.fence import FRAME_RELATIVE, Airspace, RallyPoint
from mavplan.mission.items import HomePosition, Mission, MissionItem

__all__ = ["landing_boundaries", "split_at_landings"]

_RELATIVE = frozenset(
    {mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT}
)
_AMSL = frozenset({mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_FRAME_GLOBAL_INT})


def landing_boundaries(items) -> list[tuple[int, int]]:
    """(index of a NAV_LAND, index of the NAV_TAKEOFF that follows it) for every landing that
    continues; only DO commands and NAV_DELAY may stand between them."""
    out = []
    for i, item in enumerate(items):
        if item.command != mavlink.MAV_CMD_NAV_LAND:
            continue
        for j in range(i + 1, len(items)):
            command = items[j].command
            if command == mavlink.MAV_CMD_NAV_TAKEOFF:
                out.append((i, j))
                break
            if command != mavlink.MAV_CMD_NAV_DELAY and not 176 <= command < 300:
                break
    return out


def _rebased(item: MissionItem, delta_m: float) -> MissionItem:
    if item.frame in _RELATIVE:
        return dataclasses.replace(item, alt_m=round(item.alt_m - delta_m, 3))
    return item


def split_at_landings(mission: Mission) -> tuple[Mission, ...]:
    """The mission as one part per landing that continues (see the module); a mission without
    such a landing is one part, itself."""
    items = list(mission.items)
    bounds = landing_boundaries(items)
    if not bounds:
        return (mission,)
    first_nav = next(
        (k for k, it in enumerate(items) if it.command == mavlink.MAV_CMD_NAV_TAKEOFF), 0
    )
    speeds = [
        it for it in items[first_nav + 1 :] if it.command == mavlink.MAV_CMD_DO_CHANGE_SPEED
    ]
    parts = []
    start, home, delta = 0, mission.home, 0.0
    for land, takeoff in [*bounds, (len(items), None)]:
        end = len(items) if takeoff is None else takeoff
        # The part ends with the landing and the DO commands after it (the release); the wait
        # on the ground before the takeoff goes with the takeoff, which is the next part's.
        chunk = [
            it
            for k, it in enumerate(items[start:end], start)
            if takeoff is None or k <= land or it.command != mavlink.MAV_CMD_NAV_DELAY
        ]
        if start > 0:
            # After the takeoff: the speeds again (a new mission starts at the defaults).
            chunk = [chunk[0], *speeds, *chunk[1:]]
        part_items = tuple(_rebased(it, delta) for it in chunk)
        parts.append(
            dataclasses.replace(
                mission, items=part_items, home=home, airspace=_rebased_airspace(mission, delta)
            )
        )
        if takeoff is None:
            break
        landing = items[land]
        surface_amsl = (
            landing.alt_m if landing.frame in _AMSL else mission.home.alt_amsl_m + landing.alt_m
        )
        home = HomePosition(landing.lat_e7, landing.lon_e7, round(surface_amsl, 3))
        delta = surface_amsl - mission.home.alt_amsl_m
        start = takeoff
    return tuple(parts)


def _rebased_airspace(mission: Mission, delta_m: float) -> Airspace:
    airspace = mission.airspace
    if not delta_m or not airspace.rally_points:
        return airspace
    rally = tuple(
        RallyPoint(p.lat_deg, p.lon_deg, round(p.alt_m - delta_m, 3), p.frame)
        if p.frame == FRAME_RELATIVE
        else p
        for p in airspace.rally_points
    )
    return dataclasses.replace(airspace, rally_points=rally)
