"""What a mission item, a fence and rally points mean, in a few words a pilot reads.

A listing of what a vehicle holds (``mavplan upload``'s read-back) shows a position item as
``lat lon alt``. Items that are not positions (``DO_CHANGE_SPEED``, ``CONDITION_YAW``,
``DO_GRIPPER``, ``NAV_DELAY`` ...: a command without a location, or ``MAV_FRAME_MISSION``)
carry latitude and longitude 0, and printing those would read like a waypoint off the coast
of Africa. They are summarised instead from their params, as QGroundControl's plan view does
(``speed 10 m/s``, ``heading 45 deg``, ``gripper 1 release``). The meanings of the params are
MAVLink's ``MAV_CMD`` definitions (``common.xml``); a command not in :data:`_SUMMARIES` shows
its params as they are.

Strings out, no I/O: the CLI prints them (``README.md``, "Fences and rally points on the
vehicle").
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

from pymavlink.dialects.v20 import common as mavlink

from mavplan.mission.commands import _mav_cmd_enum  # ardupilotmega's: a superset of common
from mavplan.mission.fence import FRAME_AMSL, FRAME_TERRAIN, Airspace
from mavplan.mission.items import Mission, MissionItem

__all__ = ["airspace_lines", "format_items_table", "has_position", "item_summary", "items_table"]

M = mavlink


def _n(value: float) -> str:
    """A param as a person writes it: ``10``, ``2.5``, ``nan`` -> ``unset``."""
    if math.isnan(value):
        return "unset"
    return f"{value:.6g}"


def _speed(p1: float, p2: float, p3: float, p4: float) -> str:
    # param1 speed type (0 airspeed, 1 ground speed, 2 climb, 3 descent), param2 m/s (-1 no
    # change, -2 the vehicle's default), param3 throttle % (-1 / -2 likewise).
    kind = {2: "climb speed", 3: "descent speed"}.get(int(p1) if p1 == p1 else 0, "speed")
    if p2 == -2:
        text = f"{kind} back to the default"
    elif p2 == -1 or math.isnan(p2):
        text = f"{kind} unchanged"
    else:
        text = f"{kind} {_n(p2)} m/s"
        if p1 == 0:
            text += " (airspeed)"
    if p3 == p3 and p3 > 0:
        text += f", throttle {_n(p3)} %"
    return text


def _yaw(p1: float, p2: float, p3: float, p4: float) -> str:
    # param1 angle deg, param2 rate deg/s, param3 direction (-1 ccw, 0 shortest, 1 cw),
    # param4 1 relative to the current heading, 0 absolute (0 = north).
    if p4 == 1:
        way = {-1: " counter-clockwise", 1: " clockwise"}.get(int(p3) if p3 == p3 else 0, "")
        text = f"turn {_n(p1)} deg{way}"
    else:
        text = f"heading {_n(p1)} deg"
    if p2 == p2 and p2 > 0:
        text += f" at {_n(p2)} deg/s"
    return text


def _gripper(p1: float, p2: float, p3: float, p4: float) -> str:
    action = {0: "release", 1: "grab"}.get(int(p2) if p2 == p2 else -1, f"action {_n(p2)}")
    which = "all grippers" if p1 == 0 else f"gripper {_n(p1)}"
    return f"{which} {action}"


def _nav_delay(p1: float, p2: float, p3: float, p4: float) -> str:
    if p1 == p1 and p1 >= 0:
        return f"wait {_n(p1)} s"
    # param1 -1: wait until the time of day in params 2-4 (hour, minute, second, UTC).
    parts = [0 if (v != v or v < 0) else int(v) for v in (p2, p3, p4)]
    return "wait until {:02d}:{:02d}:{:02d} UTC".format(*parts)


def _winch(p1: float, p2: float, p3: float, p4: float) -> str:
    action = int(p2) if p2 == p2 else -1
    if action == 0:
        return f"winch {_n(p1)} relax"
    if action == 1:
        return f"winch {_n(p1)} pay out {_n(p3)} m at {_n(p4)} m/s"
    if action == 2:
        return f"winch {_n(p1)} at {_n(p4)} m/s"
    return f"winch {_n(p1)} action {_n(p2)}"


def _jump(p1: float, p2: float, p3: float, p4: float) -> str:
    times = "for ever" if p2 == -1 else f"{_n(p2)} times"
    return f"jump to item {_n(p1)}, {times}"


def _image_start(p1: float, p2: float, p3: float, p4: float) -> str:
    if p3 == 1:
        return "take 1 photo"
    count = "until stopped" if (p3 != p3 or p3 == 0) else f"{_n(p3)} photos"
    return f"photos every {_n(p2)} s, {count}"


#: command -> summary from (param1, param2, param3, param4).
_SUMMARIES: dict[int, Callable[[float, float, float, float], str]] = {
    M.MAV_CMD_DO_CHANGE_SPEED: _speed,
    M.MAV_CMD_CONDITION_YAW: _yaw,
    M.MAV_CMD_DO_GRIPPER: _gripper,
    M.MAV_CMD_NAV_DELAY: _nav_delay,
    M.MAV_CMD_CONDITION_DELAY: lambda p1, p2, p3, p4: f"next action after {_n(p1)} s",
    M.MAV_CMD_CONDITION_DISTANCE: lambda p1, p2, p3, p4: (
        f"next action {_n(p1)} m before the next waypoint"
    ),
    M.MAV_CMD_DO_JUMP: _jump,
    M.MAV_CMD_DO_SET_SERVO: lambda p1, p2, p3, p4: f"servo {_n(p1)} PWM {_n(p2)}",
    M.MAV_CMD_DO_SET_RELAY: lambda p1, p2, p3, p4: (
        f"relay {_n(p1)} {'on' if p2 == 1 else 'off' if p2 == 0 else _n(p2)}"
    ),
    M.MAV_CMD_DO_WINCH: _winch,
    M.MAV_CMD_NAV_RETURN_TO_LAUNCH: lambda p1, p2, p3, p4: "return to launch",
    M.MAV_CMD_DO_SET_ROI_NONE: lambda p1, p2, p3, p4: "stop pointing at a region of interest",
    M.MAV_CMD_DO_FENCE_ENABLE: lambda p1, p2, p3, p4: {0: "fence off", 1: "fence on"}.get(
        int(p1) if p1 == p1 else -1, f"fence mode {_n(p1)}"
    ),
    M.MAV_CMD_DO_SET_CAM_TRIGG_DIST: lambda p1, p2, p3, p4: (
        "stop distance photos" if p1 == 0 else f"photo every {_n(p1)} m"
    ),
    M.MAV_CMD_DO_MOUNT_CONTROL: lambda p1, p2, p3, p4: (
        f"gimbal pitch {_n(p1)} roll {_n(p2)} yaw {_n(p3)} deg"
    ),
    M.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW: lambda p1, p2, p3, p4: (
        f"gimbal pitch {_n(p1)} yaw {_n(p2)} deg"
    ),
    M.MAV_CMD_IMAGE_START_CAPTURE: _image_start,
    M.MAV_CMD_IMAGE_STOP_CAPTURE: lambda p1, p2, p3, p4: "stop photos",
    M.MAV_CMD_VIDEO_START_CAPTURE: lambda p1, p2, p3, p4: "start video",
    M.MAV_CMD_VIDEO_STOP_CAPTURE: lambda p1, p2, p3, p4: "stop video",
    M.MAV_CMD_DO_DIGICAM_CONTROL: lambda p1, p2, p3, p4: "take a photo",
}


def has_position(item: MissionItem) -> bool:
    """Whether the item's latitude, longitude and altitude are a place.

    False for a command MAVLink defines without a location and for ``MAV_FRAME_MISSION``
    items, whose x, y, z are no coordinates.

    >>> has_position(MissionItem(16, 3, (0, 0, 0, 0), 473977419, 85455938, 20.0))
    True
    >>> has_position(MissionItem(178, 2, (1, 10, -1, 0)))
    False
    """
    if item.frame == M.MAV_FRAME_MISSION:
        return False
    entry = _mav_cmd_enum().get(item.command)
    if entry is None:  # a command MAVLink does not define: a place if it gives one
        return item.lat_e7 != 0 or item.lon_e7 != 0
    return bool(getattr(entry, "has_location", True))


def _alt_words(frame: int) -> str:
    if frame == FRAME_AMSL:
        return " AMSL"
    if frame == FRAME_TERRAIN:
        return " above terrain"
    return ""


def item_summary(item: MissionItem) -> str:
    """What one item means: ``lat lon alt`` for a position, else its params in words.

    >>> item_summary(MissionItem(16, 3, (0, 0, 0, 0), 473977419, 85455938, 20.0))
    '47.3977419 8.5455938 20.00'
    >>> item_summary(MissionItem(178, 2, (1, 10, -1, 0)))
    'speed 10 m/s'
    >>> item_summary(MissionItem(115, 2, (45, 0, 0, 0)))
    'heading 45 deg'
    >>> item_summary(MissionItem(211, 2, (1, 0, 0, 0)))
    'gripper 1 release'
    >>> item_summary(MissionItem(93, 2, (5, -1, -1, -1)))
    'wait 5 s'
    """
    if has_position(item):
        if item.lat_e7 == 0 and item.lon_e7 == 0:
            # NAV_TAKEOFF / NAV_LAND / LOITER without a place: where the vehicle is then.
            return f"where the vehicle is, alt {item.alt_m:.2f}{_alt_words(item.frame)}"
        return f"{item.lat_deg:.7f} {item.lon_deg:.7f} {item.alt_m:.2f}"
    p1, p2, p3, p4 = (float(p) for p in item.params)
    summarise = _SUMMARIES.get(item.command)
    if summarise is not None:
        return summarise(p1, p2, p3, p4)
    shown = [f"param{i} {_n(p)}" for i, p in enumerate((p1, p2, p3, p4), 1) if p == p and p]
    return ", ".join(shown) if shown else "no parameters"


def _lat_lon(lat_deg: float, lon_deg: float) -> str:
    return f"{lat_deg:.7f} {lon_deg:.7f}"


def _span(values: Sequence[float]) -> str:
    return f"{min(values):.7f}..{max(values):.7f}"


def airspace_lines(airspace: Airspace, *, fence: bool = True, rally: bool = True) -> list[str]:
    """One line per fence zone and rally point, compact (the CLI indents them).

    A polygon shows its vertex count and the latitude/longitude box it spans, a circle its
    radius and centre, a rally point its position.

    >>> from mavplan.mission.fence import FenceCircle, RallyPoint
    >>> airspace_lines(Airspace(circles=(FenceCircle((47.4, 8.5), 150.0, False),),
    ...                         rally_points=(RallyPoint(47.39, 8.54, 30.0),)))
    ['exclusion circle r 150.0 m at 47.4000000 8.5000000', 'point 0: 47.3900000 8.5400000 30.00']
    """
    lines: list[str] = []
    if fence:
        for polygon in airspace.polygons:
            kind = "inclusion" if polygon.inclusion else "exclusion"
            lats = [v[0] for v in polygon.vertices_lat_lon_deg]
            lons = [v[1] for v in polygon.vertices_lat_lon_deg]
            lines.append(
                f"{kind} polygon, {len(lats)} vertices, lat {_span(lats)} lon {_span(lons)}"
            )
        for circle in airspace.circles:
            kind = "inclusion" if circle.inclusion else "exclusion"
            lines.append(
                f"{kind} circle r {circle.radius_m:.1f} m at {_lat_lon(*circle.center_lat_lon_deg)}"
            )
        ret = airspace.breach_return
        if ret is not None:
            lines.append(
                f"breach return point {_lat_lon(ret.lat_deg, ret.lon_deg)} {ret.alt_m:.2f}"
            )
    if rally:
        for i, point in enumerate(airspace.rally_points):
            lines.append(
                f"point {i}: {_lat_lon(point.lat_deg, point.lon_deg)} {point.alt_m:.2f}"
                f"{_alt_words(point.frame)}"
            )
    return lines


# Commands whose param1 is a time held at the item, seconds (MAVLink common.xml).
_HOLD_PARAM1 = frozenset(
    {M.MAV_CMD_NAV_WAYPOINT, M.MAV_CMD_NAV_LOITER_TIME, M.MAV_CMD_NAV_DELAY}
)


def items_table(mission: Mission, first_seq: int | None = None) -> list[dict[str, object]]:
    """The items a pilot checks before flight, one row each: ``seq`` (as uploaded, or as the
    file numbers its lines), ``command`` (``NAV_WAYPOINT``), ``frame`` (``GLOBAL_RELATIVE_ALT``),
    ``lat``/``lon`` (degrees; None for an item that is no position), ``alt_rel_m`` (above
    home) and ``alt_amsl_m`` (None in the terrain frame: they depend on the ground),
    ``hold_s`` (None when the command holds nowhere), ``speed_m_s`` (the horizontal speed the
    mission has set when the vehicle flies to the item; None before any ``DO_CHANGE_SPEED``)
    and ``what`` (:func:`item_summary`).

    Args:
        mission: the mission.
        first_seq: the first item's number; default as uploaded (1 on ArduPilot, whose seq 0
            is home; else 0).
    """
    if first_seq is None:
        first_seq = len(mission.link_items()) - len(mission.items)
    home_amsl = mission.home.alt_amsl_m
    speed: float | None = None
    rows: list[dict[str, object]] = []
    for k, item in enumerate(mission.items):
        # Speed types 0 (airspeed) and 1 (ground speed) set the horizontal speed; 2 and 3
        # are ArduPilot's climb and descent speeds (MAVLink SPEED_TYPE).
        if (
            item.command == M.MAV_CMD_DO_CHANGE_SPEED
            and int(item.params[0]) in (0, 1)
            and float(item.params[1]) > 0
        ):
            speed = float(item.params[1])
        located = has_position(item) and not (item.lat_e7 == 0 and item.lon_e7 == 0)
        if not has_position(item):
            rel = amsl = None
        elif item.frame == FRAME_AMSL or item.frame == M.MAV_FRAME_GLOBAL_INT:
            rel, amsl = item.alt_m - home_amsl, item.alt_m
        elif item.frame in (FRAME_TERRAIN, M.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT):
            rel = amsl = None
        else:
            rel, amsl = item.alt_m, item.alt_m + home_amsl
        frame = mavlink.enums["MAV_FRAME"].get(item.frame)
        rows.append(
            {
                "seq": first_seq + k,
                "command": _command_words(item.command),
                "frame": frame.name.removeprefix("MAV_FRAME_") if frame else str(item.frame),
                "lat": item.lat_deg if located else None,
                "lon": item.lon_deg if located else None,
                "alt_rel_m": rel,
                "alt_amsl_m": amsl,
                "hold_s": float(item.params[0]) if item.command in _HOLD_PARAM1 else None,
                "speed_m_s": speed if has_position(item) else None,
                "what": item_summary(item),
            }
        )
    return rows


def _command_words(command: int) -> str:
    entry = _mav_cmd_enum().get(command)
    return entry.name.removeprefix("MAV_CMD_") if entry is not None else str(command)


def format_items_table(rows: Sequence[dict[str, object]]) -> list[str]:
    """:func:`items_table` as aligned text lines (what ``mavplan show FILE --items`` prints).

    >>> from mavplan.mission.items import HomePosition
    >>> m = Mission((MissionItem(178, 2, (1, 8, -1, 0)),
    ...              MissionItem(16, 3, (5, 0, 0, 0), 473977419, 85455938, 20.0)),
    ...             HomePosition(473977419, 85455938, 488.0), 12, 2)
    >>> print("\\n".join(format_items_table(items_table(m))))
    seq  command               frame                   latitude     longitude   rel alt  AMSL alt   hold  speed
      0  DO_CHANGE_SPEED       MISSION                        -             -         -         -      -      -  speed 8 m/s
      1  NAV_WAYPOINT          GLOBAL_RELATIVE_ALT   47.3977419     8.5455938   20.00 m  508.00 m    5 s  8 m/s
    """

    def cell(value: object, unit: str = "", digits: int = 2) -> str:
        if value is None:
            return "-"
        assert isinstance(value, float | int)
        return f"{value:.{digits}f}{unit}" if digits else f"{value:g}{unit}"

    lines = [
        f"{'seq':>3}  {'command':<20}  {'frame':<19}  {'latitude':>11}  {'longitude':>12}  "
        f"{'rel alt':>8}  {'AMSL alt':>8}  {'hold':>5}  speed"
    ]
    for row in rows:
        located = row["lat"] is not None
        lines.append(
            f"{row['seq']:>3}  {str(row['command']):<20}  {str(row['frame']):<19}  "
            f"{cell(row['lat'], digits=7):>11}  {cell(row['lon'], digits=7):>12}  "
            f"{cell(row['alt_rel_m'], ' m'):>8}  {cell(row['alt_amsl_m'], ' m'):>8}  "
            f"{cell(row['hold_s'], ' s', 0):>5}  "
            + (f"{cell(row['speed_m_s'], ' m/s', 0):>5}" if located or row["speed_m_s"] else
               f"{'-':>5}  {row['what']}")
        )  # fmt: skip
    return lines
