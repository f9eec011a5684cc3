"""The mission model: what a written or uploaded mission holds, independent of any file format.

A :class:`MissionItem` is one MAVLink mission item as QGroundControl and Mission Planner files
store it: the non-``_INT`` frame numbers (``MAV_FRAME_GLOBAL`` 0, ``MAV_FRAME_GLOBAL_RELATIVE_ALT``
3, ``MAV_FRAME_MISSION`` 2), four command params, a position, and the auto-continue flag.
Latitude and longitude are kept as integers in 1e-7 degrees, exactly as ``MISSION_ITEM_INT``
carries them, so a mission read back from a file or a vehicle compares equal to the one
written (no float drift between the .plan, the .waypoints and the link).

A :class:`Mission` is the flight items (sequence numbers are their index) plus the home
position and the vehicle it was made for. The home position is *not* one of ``items``; the
ArduPilot dialect sends it as seq 0 over the link and every .waypoints file has it as line 0.
Its ``airspace`` is the geofence and rally points that go with the flight items: the
``.plan``'s ``geoFence`` and ``rallyPoints``, uploaded as the FENCE and RALLY mission types
(``docs/airspace.md``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from pymavlink.dialects.v20 import common as mavlink

from mavplan.dialects import dialect_for
from mavplan.mission.fence import Airspace

# deg_to_e7 / e7_to_deg are part of the mission model's API (re-exported).
from mavplan.mission.grid import deg_to_e7 as deg_to_e7
from mavplan.mission.grid import e7_to_deg as e7_to_deg

#: File frames (as in .plan / .waypoints) -> link frames (as in MISSION_ITEM_INT).
INT_FRAME_OF = {
    mavlink.MAV_FRAME_GLOBAL: mavlink.MAV_FRAME_GLOBAL_INT,
    mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT: mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
    mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT: mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT,
    mavlink.MAV_FRAME_MISSION: mavlink.MAV_FRAME_MISSION,
}
#: Link frames -> file frames; file frames map to themselves so either numbering is accepted.
FILE_FRAME_OF = {v: k for k, v in INT_FRAME_OF.items()} | {k: k for k in INT_FRAME_OF}

#: Frames whose x/y are latitude/longitude.
GLOBAL_FILE_FRAMES = frozenset(
    {
        mavlink.MAV_FRAME_GLOBAL,
        mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
        mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT,
    }
)

#: Navigation commands the autopilot flies to a position (used by invariant checks).
POSITION_COMMANDS = frozenset(
    {
        mavlink.MAV_CMD_NAV_WAYPOINT,
        mavlink.MAV_CMD_NAV_TAKEOFF,
        mavlink.MAV_CMD_NAV_LAND,
        mavlink.MAV_CMD_NAV_LOITER_UNLIM,
        mavlink.MAV_CMD_NAV_LOITER_TIME,
        mavlink.MAV_CMD_NAV_LOITER_TURNS,
        mavlink.MAV_CMD_NAV_SPLINE_WAYPOINT,
    }
)


class _LatLonE7:
    """``lat_deg``/``lon_deg`` of a record holding ``lat_e7``/``lon_e7`` (1e-7 degrees)."""

    lat_e7: int
    lon_e7: int

    @property
    def lat_deg(self) -> float:
        return e7_to_deg(self.lat_e7)

    @property
    def lon_deg(self) -> float:
        return e7_to_deg(self.lon_e7)


@dataclass(frozen=True)
class MissionItem(_LatLonE7):
    """One mission item, in the file (non-``_INT``) frame numbering.

    Attributes:
        command: ``MAV_CMD`` number.
        frame: ``MAV_FRAME`` number as files write it (0, 2, 3, 10).
        params: param1..param4; ``nan`` where the command leaves a param unset.
        lat_e7: latitude in 1e-7 degrees (0 for non-positional commands).
        lon_e7: longitude in 1e-7 degrees.
        alt_m: altitude in metres, in ``frame``'s reference (home-relative or AMSL).
        autocontinue: whether the autopilot goes on to the next item by itself.
    """

    command: int
    frame: int
    params: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0)
    lat_e7: int = 0
    lon_e7: int = 0
    alt_m: float = 0.0
    autocontinue: bool = True

    def __post_init__(self) -> None:
        if len(self.params) != 4:
            raise ValueError(f"a mission item has 4 params, not {len(self.params)}")
        object.__setattr__(self, "params", tuple(float(p) for p in self.params))
        object.__setattr__(self, "frame", FILE_FRAME_OF.get(self.frame, self.frame))

    @property
    def link_frame(self) -> int:
        """The frame number this item travels with in ``MISSION_ITEM_INT``."""
        return INT_FRAME_OF.get(self.frame, self.frame)

    @property
    def is_global(self) -> bool:
        return self.frame in GLOBAL_FILE_FRAMES

    def same_as(self, other: MissionItem, *, alt_tol_m: float = 1e-3) -> bool:
        """Equality that treats NaN params as equal and altitudes within ``alt_tol_m``."""

        def same_param(a: float, b: float) -> bool:
            return (
                (math.isnan(a) and math.isnan(b)) or a == b or abs(a - b) <= 1e-6 * max(1, abs(a))
            )

        return (
            self.command == other.command
            and self.frame == other.frame
            and all(same_param(a, b) for a, b in zip(self.params, other.params, strict=True))
            and self.lat_e7 == other.lat_e7
            and self.lon_e7 == other.lon_e7
            and abs(self.alt_m - other.alt_m) <= alt_tol_m
            and self.autocontinue == other.autocontinue
        )


@dataclass(frozen=True)
class HomePosition(_LatLonE7):
    """The planned home / launch point: the scenario's origin, altitude AMSL."""

    lat_e7: int
    lon_e7: int
    alt_amsl_m: float

    @property
    def known(self) -> bool:
        """False for the placeholder of a vehicle that did not say (lat/lon 0, NaN altitude)."""
        return math.isfinite(self.alt_amsl_m) and (self.lat_e7, self.lon_e7) != (0, 0)

    def offset_m(self, other: HomePosition) -> tuple[float, float]:
        """(horizontal, vertical) distance to another home, metres, on the WGS84 ellipsoid."""
        from pyproj import Geod  # only for this check; the rest of the module needs no pyproj

        _, _, horizontal_m = Geod(ellps="WGS84").inv(
            self.lon_deg, self.lat_deg, other.lon_deg, other.lat_deg
        )
        return float(horizontal_m), float(other.alt_amsl_m - self.alt_amsl_m)

    def as_item(self) -> MissionItem:
        """Home as the seq-0 item ArduPilot and .waypoints files use (frame GLOBAL, AMSL)."""
        return MissionItem(
            command=mavlink.MAV_CMD_NAV_WAYPOINT,
            frame=mavlink.MAV_FRAME_GLOBAL,
            params=(0.0, 0.0, 0.0, 0.0),
            lat_e7=self.lat_e7,
            lon_e7=self.lon_e7,
            alt_m=self.alt_amsl_m,
        )


@dataclass(frozen=True)
class Mission:
    """A whole mission: flight items (seq = index, home excluded), home, target vehicle.

    Attributes:
        items: the flight items, first one at seq 0 on PX4 and seq 1 on ArduPilot.
        home: planned home position (QGC's ``plannedHomePosition``, .waypoints line 0).
        autopilot: ``MAV_AUTOPILOT`` number (12 PX4, 3 ArduPilot).
        vehicle_type: ``MAV_TYPE`` number (2 quad, 13 hexa, 14 octo).
        cruise_speed_m_s: QGC's ``cruiseSpeed``.
        hover_speed_m_s: QGC's ``hoverSpeed`` (multirotor mission speed).
        mission_type: ``MAV_MISSION_TYPE`` (0 mission, 1 fence, 2 rally).
        airspace: the fences and rally points that go with a flight mission
            (:class:`~mavplan.mission.airspace.Airspace`; empty by default).
    """

    items: tuple[MissionItem, ...]
    home: HomePosition
    autopilot: int
    vehicle_type: int
    cruise_speed_m_s: float = 10.0
    hover_speed_m_s: float = 5.0
    mission_type: int = mavlink.MAV_MISSION_TYPE_MISSION
    extras: dict = field(default_factory=dict, compare=False, hash=False)
    airspace: Airspace = field(default_factory=Airspace)

    @property
    def home_in_sequence(self) -> bool:
        """The autopilot keeps home at seq 0 of the mission (ArduPilot); PX4 has no home item."""
        return dialect_for(self.autopilot).home_in_mission

    def link_items(self) -> list[MissionItem]:
        """The items as they go over the link: ArduPilot gets home as seq 0 first."""
        if self.home_in_sequence and self.mission_type == mavlink.MAV_MISSION_TYPE_MISSION:
            return [self.home.as_item(), *self.items]
        return list(self.items)

    def same_items(self, other: Mission, *, alt_tol_m: float = 1e-3) -> bool:
        return len(self.items) == len(other.items) and all(
            a.same_as(b, alt_tol_m=alt_tol_m) for a, b in zip(self.items, other.items, strict=True)
        )


def mission_speed_m_s(items, autopilot) -> float:
    """The horizontal speed a vehicle flies ``items`` at, as QGroundControl reads it: the first
    ``DO_CHANGE_SPEED``'s param2 (when positive), else the autopilot's default mission speed.

    Args:
        items: mission items in sequence order.
        autopilot: ``MAV_AUTOPILOT`` number, dialect name or dialect.

    >>> speed = MissionItem(178, 2, (1.0, 7.5, -1.0, 0.0))
    >>> mission_speed_m_s([speed], "px4"), mission_speed_m_s([], "ardupilot")
    (7.5, 10.0)
    """
    dialect = dialect_for(autopilot)
    for item in items:
        if item.command == mavlink.MAV_CMD_DO_CHANGE_SPEED:
            change = dialect.speed_change(item.params)
            if change is not None and change[0] != "horizontal":
                continue  # a climb or descent speed (ArduCopter): not the cruise speed
            if math.isfinite(item.params[1]) and item.params[1] > 0:
                return item.params[1]
            break
    return dialect.default_mission_speed_m_s
