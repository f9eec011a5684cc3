"""How PX4 and ArduPilot store a received mission item, and so what they send back on read-back.

Each autopilot converts a ``MISSION_ITEM(_INT)`` into its own internal command and converts it
back when the ground station downloads the mission. That round trip is lossy in ways a
read-back comparison must expect, so the simulator reproduces it instead of echoing what it got:

* **PX4** (``MavlinkMissionManager::parse_mavlink_mission_item`` / ``format_mavlink_mission_item``
  in ``src/modules/mavlink/mavlink_mission.cpp``): accepts the global frames 0/3 (and 5/6 in
  INT mode) and ``MAV_FRAME_MISSION``; rejects terrain frames (``UNSUPPORTED_FRAME``) and every
  command it has no case for, among them ``MAV_CMD_NAV_SPLINE_WAYPOINT`` and
  ``MAV_CMD_CONDITION_YAW`` (``UNSUPPORTED``). Position items keep only the params the command
  uses (a waypoint's param3 comes back 0) and the yaw comes back wrapped to [0, 360) degrees.
* **ArduPilot** (``AP_Mission::mavlink_int_to_mission_cmd`` / ``mission_cmd_to_mavlink_int``):
  keeps only the params a command uses, many as 16-bit integers (a waypoint's param1 hold time
  is truncated to whole seconds; params 2-4 come back 0), stores altitudes as whole centimetres
  truncated toward zero (46.9575 m comes back 46.95 m), answers with the non-``_INT`` frame
  numbers (6 -> 3, 5 -> 0, 11 -> 10), gives non-position commands frame 0 and position 0, and
  always reports ``autocontinue`` 1.

Float32 arithmetic is done with numpy where the autopilots use C ``float``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from mavplan.mission.items import MissionItem

__all__ = ["WireItem", "px4_store", "ardupilot_store", "item_to_wire"]

M = mavlink
MISSION = M.MAV_MISSION_TYPE_MISSION
FENCE = M.MAV_MISSION_TYPE_FENCE
RALLY = M.MAV_MISSION_TYPE_RALLY

FENCE_COMMANDS = frozenset(
    {
        M.MAV_CMD_NAV_FENCE_RETURN_POINT,
        M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
        M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION,
        M.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION,
        M.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION,
    }
)
RALLY_COMMANDS = frozenset({M.MAV_CMD_NAV_RALLY_POINT})

ABSOLUTE_FRAMES = frozenset({M.MAV_FRAME_GLOBAL, M.MAV_FRAME_GLOBAL_INT})
RELATIVE_FRAMES = frozenset({M.MAV_FRAME_GLOBAL_RELATIVE_ALT, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT})
TERRAIN_FRAMES = frozenset({M.MAV_FRAME_GLOBAL_TERRAIN_ALT, M.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT})

#: ArduPilot's LOCATION_ALT_MAX_M: |alt| at or above this is INVALID_PARAM7.
AP_LOCATION_ALT_MAX_M = 83000.0


@dataclass(frozen=True)
class WireItem:
    """A received ``MISSION_ITEM_INT`` or ``MISSION_ITEM``, fields as on the wire.

    Attributes:
        seq: sequence number.
        frame: ``MAV_FRAME`` as sent (either numbering).
        command: ``MAV_CMD``.
        current: the ``current`` flag.
        autocontinue: the ``autocontinue`` flag.
        params: param1..param4 as float32 values.
        x: latitude in 1e-7 deg (INT message) or in degrees (float message); param5 otherwise.
        y: longitude, as ``x``.
        z: altitude in metres (param7).
        mission_type: ``MAV_MISSION_TYPE``.
        is_int: True for ``MISSION_ITEM_INT``.
    """

    seq: int
    frame: int
    command: int
    current: int
    autocontinue: int
    params: tuple[float, float, float, float]
    x: float
    y: float
    z: float
    mission_type: int
    is_int: bool

    @classmethod
    def from_message(cls, msg) -> WireItem:
        """From a pymavlink ``MISSION_ITEM_INT`` or ``MISSION_ITEM`` message."""
        return cls(
            seq=msg.seq,
            frame=msg.frame,
            command=msg.command,
            current=msg.current,
            autocontinue=msg.autocontinue,
            params=(msg.param1, msg.param2, msg.param3, msg.param4),
            x=msg.x,
            y=msg.y,
            z=msg.z,
            mission_type=getattr(msg, "mission_type", MISSION),
            is_int=msg.get_type() == "MISSION_ITEM_INT",
        )


def _f32(value: float) -> float:
    return float(np.float32(value))


def _u16(value: float) -> int:
    """C's float -> uint16_t as the autopilots compile it: truncate; NaN and negatives -> 0."""
    if math.isnan(value) or value <= 0.0:
        return 0
    return min(int(value), 0xFFFF)


def _u8(value: float) -> int:
    if math.isnan(value) or value <= 0.0:
        return 0
    return min(int(value), 0xFF)


def _i8(value: float) -> int:
    if math.isnan(value):
        return 0
    return max(-128, min(127, int(value)))


# ---------------------------------------------------------------------------------------------
# PX4
# ---------------------------------------------------------------------------------------------

#: Commands PX4 accepts in a global frame (the first switch of parse_mavlink_mission_item).
PX4_GLOBAL_COMMANDS = frozenset(
    {
        M.MAV_CMD_NAV_WAYPOINT,
        M.MAV_CMD_NAV_LOITER_UNLIM,
        M.MAV_CMD_NAV_LOITER_TIME,
        M.MAV_CMD_NAV_LAND,
        M.MAV_CMD_NAV_TAKEOFF,
        M.MAV_CMD_NAV_LOITER_TO_ALT,
        M.MAV_CMD_NAV_ROI,
        M.MAV_CMD_DO_SET_ROI,
        M.MAV_CMD_DO_SET_ROI_LOCATION,
        M.MAV_CMD_NAV_VTOL_TAKEOFF,
        M.MAV_CMD_NAV_VTOL_LAND,
        M.MAV_CMD_CONDITION_GATE,
        M.MAV_CMD_COMPONENT_ARM_DISARM,
        M.MAV_CMD_DO_AUTOTUNE_ENABLE,
        *FENCE_COMMANDS,
        *RALLY_COMMANDS,
    }
)

#: Commands PX4 accepts in MAV_FRAME_MISSION (the second switch).
PX4_MISSION_FRAME_COMMANDS = frozenset(
    {
        M.MAV_CMD_DO_JUMP,
        M.MAV_CMD_NAV_ROI,
        M.MAV_CMD_DO_SET_ROI,
        M.MAV_CMD_DO_WINCH,
        M.MAV_CMD_DO_GRIPPER,
        M.MAV_CMD_DO_CHANGE_SPEED,
        M.MAV_CMD_DO_SET_HOME,
        M.MAV_CMD_DO_LAND_START,
        M.MAV_CMD_DO_TRIGGER_CONTROL,
        M.MAV_CMD_DO_DIGICAM_CONTROL,
        M.MAV_CMD_DO_MOUNT_CONFIGURE,
        M.MAV_CMD_DO_MOUNT_CONTROL,
        M.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW,
        M.MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE,
        M.MAV_CMD_IMAGE_START_CAPTURE,
        M.MAV_CMD_IMAGE_STOP_CAPTURE,
        M.MAV_CMD_VIDEO_START_CAPTURE,
        M.MAV_CMD_VIDEO_STOP_CAPTURE,
        M.MAV_CMD_DO_CONTROL_VIDEO,
        M.MAV_CMD_DO_SET_CAM_TRIGG_DIST,
        M.MAV_CMD_OBLIQUE_SURVEY,
        M.MAV_CMD_DO_SET_CAM_TRIGG_INTERVAL,
        M.MAV_CMD_SET_CAMERA_MODE,
        M.MAV_CMD_DO_VTOL_TRANSITION,
        M.MAV_CMD_NAV_DELAY,
        M.MAV_CMD_NAV_RETURN_TO_LAUNCH,
        M.MAV_CMD_DO_SET_ROI_WPNEXT_OFFSET,
        M.MAV_CMD_DO_SET_ROI_NONE,
        M.MAV_CMD_CONDITION_DELAY,
        M.MAV_CMD_CONDITION_DISTANCE,
        M.MAV_CMD_DO_SET_ACTUATOR,
        M.MAV_CMD_DO_AUTOTUNE_ENABLE,
        M.MAV_CMD_COMPONENT_ARM_DISARM,
    }
)


def _px4_yaw_deg(param4: float) -> float:
    """PX4's yaw round trip: ``degrees(wrap_2pi(radians(p4)))`` in float32 (-90 comes back 270)."""
    if math.isnan(param4):
        return param4
    two_pi = np.float32(2.0 * math.pi)
    rad = np.float32(param4) * np.float32(math.pi / 180.0)
    if rad < 0 or rad >= two_pi:
        rad = np.float32(rad - two_pi * np.float32(math.floor(rad / two_pi)))
    return float(np.float32(rad * np.float32(180.0 / math.pi)))


def _px4_global_params(command: int, p: tuple[float, float, float, float]) -> tuple[float, ...]:
    """The params PX4 sends back for a position item (format_mavlink_mission_item)."""
    p1, p2, p3, p4 = p
    yaw = _px4_yaw_deg(p4)
    if command == M.MAV_CMD_NAV_WAYPOINT:
        return (p1, p2, 0.0, yaw)
    if command == M.MAV_CMD_NAV_LOITER_UNLIM:
        return (0.0, 0.0, p3, yaw)
    if command == M.MAV_CMD_NAV_LOITER_TIME:
        return (p1, float(p2 > 0), p3, float(p4 > 0))
    if command == M.MAV_CMD_NAV_LAND:
        return (0.0, float(_u8(p2)), 0.0, yaw)
    if command in (M.MAV_CMD_NAV_TAKEOFF, M.MAV_CMD_NAV_VTOL_TAKEOFF, M.MAV_CMD_NAV_VTOL_LAND):
        return (0.0, 0.0, 0.0, yaw)
    if command == M.MAV_CMD_NAV_LOITER_TO_ALT:
        return (float(p1 > 0), p2, 0.0, float(p4 > 0))
    if command in (
        M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
        M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION,
    ):
        return (float(_u16(p1 + 0.5)), 0.0, 0.0, 0.0)
    if command in (M.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, M.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION):
        return (p1, 0.0, 0.0, 0.0)
    if command in (M.MAV_CMD_NAV_ROI, M.MAV_CMD_DO_SET_ROI):
        return (p1, 0.0, 0.0, 0.0)
    return (0.0, 0.0, 0.0, 0.0)


def px4_store(item: WireItem) -> tuple[int, MissionItem | None]:
    """What PX4 does with one received item.

    Returns:
        ``(MAV_MISSION_RESULT, stored)``: ``MAV_MISSION_ACCEPTED`` and the item as PX4 will
        send it back, or an error code (``UNSUPPORTED``, ``UNSUPPORTED_FRAME``, ``ERROR``,
        ``INVALID_PARAM1``) and None.
    """
    frame, command = item.frame, item.command
    global_frames = {M.MAV_FRAME_GLOBAL, M.MAV_FRAME_GLOBAL_RELATIVE_ALT}
    if item.is_int:
        global_frames |= {M.MAV_FRAME_GLOBAL_INT, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT}
    if frame in global_frames:
        if command not in PX4_GLOBAL_COMMANDS:
            return M.MAV_MISSION_UNSUPPORTED, None
        if command in (M.MAV_CMD_NAV_ROI, M.MAV_CMD_DO_SET_ROI) and int(item.params[0]) not in (
            M.MAV_ROI_LOCATION,
            M.MAV_ROI_NONE,
        ):
            return M.MAV_MISSION_INVALID_PARAM1, None
        if item.is_int:
            lat_e7, lon_e7 = int(item.x), int(item.y)
        else:
            # Stored as double degrees, sent back as round(lat * 1e7).
            lat_e7, lon_e7 = round(item.x * 1e7), round(item.y * 1e7)
        stored = MissionItem(
            command=command,
            frame=M.MAV_FRAME_GLOBAL_RELATIVE_ALT
            if frame in RELATIVE_FRAMES
            else M.MAV_FRAME_GLOBAL,
            params=_px4_global_params(command, item.params),
            lat_e7=lat_e7,
            lon_e7=lon_e7,
            alt_m=_f32(item.z),
            autocontinue=bool(item.autocontinue),
        )
    elif frame == M.MAV_FRAME_MISSION:
        if command not in PX4_MISSION_FRAME_COMMANDS:
            return M.MAV_MISSION_UNSUPPORTED, None
        params = tuple(item.params)
        if command == M.MAV_CMD_DO_JUMP:
            params = (float(_u16(params[0])), float(_u16(params[1])), params[2], params[3])
        stored = MissionItem(
            command=command,
            frame=M.MAV_FRAME_MISSION,
            params=params,
            lat_e7=round(item.x),
            lon_e7=round(item.y),
            alt_m=_f32(item.z),
            autocontinue=bool(item.autocontinue),
        )
    else:
        return M.MAV_MISSION_UNSUPPORTED_FRAME, None
    # Type checks after parsing, as PX4 does them (mission: no fence/rally; fence: >= 3 vertices).
    if item.mission_type == MISSION and command in FENCE_COMMANDS | RALLY_COMMANDS:
        return M.MAV_MISSION_ERROR, None
    if item.mission_type == FENCE:
        if command not in FENCE_COMMANDS:
            return M.MAV_MISSION_UNSUPPORTED, None
        if (
            command
            in (
                M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
                M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION,
            )
            and stored.params[0] < 3
        ):
            return M.MAV_MISSION_ERROR, None
    if item.mission_type == RALLY and command not in RALLY_COMMANDS:
        return M.MAV_MISSION_UNSUPPORTED, None
    return M.MAV_MISSION_ACCEPTED, stored


# ---------------------------------------------------------------------------------------------
# ArduPilot
# ---------------------------------------------------------------------------------------------

#: AP_Mission::stored_in_location: commands whose x/y/z are a Location.
AP_LOCATION_COMMANDS = frozenset(
    {
        M.MAV_CMD_NAV_WAYPOINT,
        M.MAV_CMD_NAV_LOITER_UNLIM,
        M.MAV_CMD_NAV_LOITER_TURNS,
        M.MAV_CMD_NAV_LOITER_TIME,
        M.MAV_CMD_NAV_LAND,
        M.MAV_CMD_NAV_TAKEOFF,
        M.MAV_CMD_NAV_CONTINUE_AND_CHANGE_ALT,
        M.MAV_CMD_NAV_LOITER_TO_ALT,
        M.MAV_CMD_NAV_SPLINE_WAYPOINT,
        M.MAV_CMD_NAV_GUIDED_ENABLE,
        M.MAV_CMD_DO_SET_HOME,
        M.MAV_CMD_DO_LAND_START,
        M.MAV_CMD_DO_GO_AROUND,
        M.MAV_CMD_DO_SET_ROI,
        M.MAV_CMD_NAV_VTOL_TAKEOFF,
        M.MAV_CMD_NAV_VTOL_LAND,
        M.MAV_CMD_NAV_PAYLOAD_PLACE,
    }
)


def _ap_signed_u16(value: float) -> float:
    """A signed radius stored as a uint16 magnitude plus a counter-clockwise flag."""
    magnitude = float(_u16(abs(value))) if not math.isnan(value) else 0.0
    return -magnitude if value < 0 else magnitude


def _ap_params(command: int, p: tuple[float, float, float, float]) -> tuple[float, ...] | None:
    """The params ArduPilot sends back for ``command``, or None when it does not know it."""
    p1, p2, p3, p4 = p
    u16 = _u16
    table = {
        M.MAV_CMD_NAV_WAYPOINT: lambda: (u16(p1), 0, 0, 0),
        M.MAV_CMD_NAV_LOITER_UNLIM: lambda: (0, 0, _ap_signed_u16(p3), 0),
        M.MAV_CMD_NAV_LOITER_TURNS: lambda: (
            u16(p1) & 0xFF,
            0,
            (-1 if p3 < 0 else 1) * (u16(abs(p3)) & 0xFF),
            float(p4 > 0),
        ),
        M.MAV_CMD_NAV_LOITER_TIME: lambda: (u16(p1), 0, -1.0 if p3 < 0 else 1.0, float(p4 > 0)),
        M.MAV_CMD_NAV_RETURN_TO_LAUNCH: lambda: (0, 0, 0, 0),
        # is_negative(NaN) is false, so a NaN yaw comes back +1.
        M.MAV_CMD_NAV_LAND: lambda: (u16(p1), 0, 0, -1.0 if p4 < 0 else 1.0),
        M.MAV_CMD_NAV_TAKEOFF: lambda: (u16(p1), 0, 0, 0),
        M.MAV_CMD_NAV_CONTINUE_AND_CHANGE_ALT: lambda: (u16(p1), 0, 0, 0),
        M.MAV_CMD_NAV_LOITER_TO_ALT: lambda: (0, _ap_signed_u16(p2), 0, float(p4 > 0)),
        M.MAV_CMD_NAV_SPLINE_WAYPOINT: lambda: (u16(p1), 0, 0, 0),
        M.MAV_CMD_NAV_GUIDED_ENABLE: lambda: (u16(p1), 0, 0, 0),
        M.MAV_CMD_NAV_DELAY: lambda: (p1, _i8(p2), _i8(p3), _i8(p4)),
        M.MAV_CMD_CONDITION_DELAY: lambda: (p1, 0, 0, 0),
        M.MAV_CMD_CONDITION_DISTANCE: lambda: (p1, 0, 0, 0),
        M.MAV_CMD_CONDITION_YAW: lambda: (p1, p2, _i8(p3), _u8(p4)),
        M.MAV_CMD_DO_SET_MODE: lambda: (u16(p1), 0, 0, 0),
        M.MAV_CMD_DO_JUMP: lambda: (
            u16(p1),
            max(-32768, min(32767, int(p2))) if not math.isnan(p2) else 0,
            0,
            0,
        ),
        M.MAV_CMD_DO_CHANGE_SPEED: lambda: (_u8(p1), p2, p3, 0),
        M.MAV_CMD_DO_SET_HOME: lambda: (u16(p1), 0, 0, 0),
        M.MAV_CMD_DO_SET_RELAY: lambda: (_u8(p1), _u8(p2), 0, 0),
        M.MAV_CMD_DO_REPEAT_RELAY: lambda: (_u8(p1), u16(p2), p3, 0),
        M.MAV_CMD_DO_SET_SERVO: lambda: (_u8(p1), u16(p2), 0, 0),
        M.MAV_CMD_DO_REPEAT_SERVO: lambda: (_u8(p1), u16(p2), u16(p3), p4),
        M.MAV_CMD_DO_LAND_START: lambda: (0, 0, 0, 0),
        M.MAV_CMD_DO_GO_AROUND: lambda: (0, 0, 0, 0),
        M.MAV_CMD_DO_SET_ROI: lambda: (u16(p1), 0, 0, 0),
        M.MAV_CMD_DO_DIGICAM_CONTROL: lambda: (p1, p2, p3, p4),
        M.MAV_CMD_DO_MOUNT_CONTROL: lambda: (p1, p2, p3, 0),
        M.MAV_CMD_DO_SET_CAM_TRIGG_DIST: lambda: (p1, 0, 0, 0),
        M.MAV_CMD_DO_FENCE_ENABLE: lambda: (u16(p1), 0, 0, 0),
        M.MAV_CMD_DO_PARACHUTE: lambda: (u16(p1), 0, 0, 0),
        M.MAV_CMD_DO_GRIPPER: lambda: (_u8(p1), _u8(p2), 0, 0),
        M.MAV_CMD_DO_GUIDED_LIMITS: lambda: (u16(p1), p2, p3, p4),
        M.MAV_CMD_DO_AUTOTUNE_ENABLE: lambda: (u16(p1), 0, 0, 0),
        M.MAV_CMD_NAV_VTOL_TAKEOFF: lambda: (0, 0, 0, 0),
        M.MAV_CMD_NAV_VTOL_LAND: lambda: (0, 0, 0, 0),
        M.MAV_CMD_DO_VTOL_TRANSITION: lambda: (_u8(p1), 0, 0, 0),
        M.MAV_CMD_NAV_PAYLOAD_PLACE: lambda: (u16(p1 * 100) / 100.0, 0, 0, 0),
        M.MAV_CMD_DO_WINCH: lambda: (_u8(p1), _u8(p2), p3, p4),
    }
    make = table.get(command)
    if make is None:
        return None
    return tuple(_f32(float(v)) for v in make())


def ardupilot_alt_m(alt_m: float) -> float:
    """ArduPilot's altitude round trip: ``int32(z * 100.0f) / 100.0f`` (whole cm, truncated).

    >>> ardupilot_alt_m(46.9575)
    46.95000076293945
    """
    cm = int(np.float32(alt_m) * np.float32(100.0))  # int() truncates toward zero, as C does
    return float(np.float32(cm) / np.float32(100.0))


def ardupilot_store(item: WireItem) -> tuple[int, MissionItem | None]:
    """What ArduPilot (4.7) does with one received item of any mission type.

    Returns:
        ``(MAV_MISSION_RESULT, stored)``: accepted and the item as ArduPilot sends it back, or
        an error (``UNSUPPORTED``, ``UNSUPPORTED_FRAME``, ``INVALID_PARAM5_X`` / ``6_Y`` /
        ``7``) and None.
    """
    command = item.command
    if item.is_int:
        lat_e7, lon_e7 = int(item.x), int(item.y)
    else:
        # convert_MISSION_ITEM_to_MISSION_ITEM_INT: packet.x * 1.0e7f in float32.
        lat_e7 = int(np.float32(item.x) * np.float32(1.0e7))
        lon_e7 = int(np.float32(item.y) * np.float32(1.0e7))
    if item.mission_type == FENCE:
        if command not in FENCE_COMMANDS:
            return M.MAV_MISSION_UNSUPPORTED, None
        # The fence loader keeps the vertex count or radius and the position, not the altitude.
        p1 = (
            float(_u8(item.params[0]))
            if command
            in (
                M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
                M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION,
            )
            else _f32(item.params[0])
        )
        return M.MAV_MISSION_ACCEPTED, MissionItem(
            command=command,
            frame=M.MAV_FRAME_GLOBAL,
            params=(p1, 0, 0, 0),
            lat_e7=lat_e7,
            lon_e7=lon_e7,
        )
    if item.mission_type == RALLY:
        if command not in RALLY_COMMANDS:
            return M.MAV_MISSION_UNSUPPORTED, None
        # RallyLocation holds the altitude as an int16 in metres, relative to home.
        alt_m = float(max(-32768, min(32767, int(item.z)))) if not math.isnan(item.z) else 0.0
        return M.MAV_MISSION_ACCEPTED, MissionItem(
            command=command,
            frame=M.MAV_FRAME_GLOBAL_RELATIVE_ALT,
            lat_e7=lat_e7,
            lon_e7=lon_e7,
            alt_m=alt_m,
        )
    params = _ap_params(command, item.params)
    if params is None:
        return M.MAV_MISSION_UNSUPPORTED, None
    if command not in AP_LOCATION_COMMANDS:
        # Not a Location: frame, x, y and z come back zero (the reply packet is zero-filled).
        return M.MAV_MISSION_ACCEPTED, MissionItem(
            command=command, frame=M.MAV_FRAME_GLOBAL, params=params
        )
    if abs(lat_e7) > 90 * 10**7:
        return M.MAV_MISSION_INVALID_PARAM5_X, None
    if abs(lon_e7) > 180 * 10**7:
        return M.MAV_MISSION_INVALID_PARAM6_Y, None
    if math.isnan(item.z) or abs(item.z) >= AP_LOCATION_ALT_MAX_M:
        return M.MAV_MISSION_INVALID_PARAM7, None
    if item.frame in ABSOLUTE_FRAMES or item.frame == M.MAV_FRAME_MISSION:
        frame = M.MAV_FRAME_GLOBAL
    elif item.frame in RELATIVE_FRAMES:
        frame = M.MAV_FRAME_GLOBAL_RELATIVE_ALT
    elif item.frame in TERRAIN_FRAMES:
        frame = M.MAV_FRAME_GLOBAL_TERRAIN_ALT
    else:
        return M.MAV_MISSION_UNSUPPORTED_FRAME, None
    return M.MAV_MISSION_ACCEPTED, MissionItem(
        command=command,
        frame=frame,
        params=params,
        lat_e7=lat_e7,
        lon_e7=lon_e7,
        alt_m=ardupilot_alt_m(item.z),
        autocontinue=True,
    )


def item_to_wire(
    item: MissionItem, *, int_frames: bool, int_message: bool
) -> dict[str, float | int]:
    """The ``MISSION_ITEM(_INT)`` fields (frame, params, x, y, z, autocontinue) for a stored item.

    Args:
        item: the stored item.
        int_frames: answer with the ``_INT`` frame numbers (PX4 in INT mode); ArduPilot never does.
        int_message: fill x/y for ``MISSION_ITEM_INT`` (1e-7 deg) rather than ``MISSION_ITEM`` (deg).
    """
    frame = item.link_frame if int_frames else item.frame
    if int_message:
        x: float | int = item.lat_e7
        y: float | int = item.lon_e7
    elif item.is_global:
        x, y = _f32(item.lat_e7 * 1e-7), _f32(item.lon_e7 * 1e-7)
    else:
        x, y = float(item.lat_e7), float(item.lon_e7)
    return {
        "frame": frame,
        "param1": item.params[0],
        "param2": item.params[1],
        "param3": item.params[2],
        "param4": item.params[3],
        "x": x,
        "y": y,
        "z": item.alt_m,
        "autocontinue": int(item.autocontinue),
    }
