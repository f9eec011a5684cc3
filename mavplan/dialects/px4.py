"""PX4: atomic uploads, no home in the mission, float32 storage, yaw wrapped through radians.

From ``src/modules/mavlink/mavlink_mission.cpp`` (``MavlinkMissionManager``):
``parse_mavlink_mission_item`` accepts the global frames 0/3 (and 5/6 in INT mode) and
``MAV_FRAME_MISSION``, rejects terrain frames (``UNSUPPORTED_FRAME``) and every command it has
no case for, among them ``MAV_CMD_NAV_SPLINE_WAYPOINT`` and ``MAV_CMD_CONDITION_YAW``
(``UNSUPPORTED``). ``format_mavlink_mission_item`` sends back only the params a position
command uses (a waypoint's param3 comes back 0) and the yaw wrapped to [0, 360) degrees after
a round trip through radians. The new mission replaces the old one only when the last item
was stored (``update_active_mission``). Timers: ``MAVLINK_MISSION_RETRY_TIMEOUT_DEFAULT``
250 ms and ``MAVLINK_MISSION_PROTOCOL_TIMEOUT_DEFAULT`` 5 s; dataman sizes 2000 / 64 / 32.
"""

from __future__ import annotations

import math

from mavplan.dialects.base import (
    FENCE,
    FENCE_COMMANDS,
    MISSION,
    RALLY,
    RALLY_COMMANDS,
    RELATIVE_FRAMES,
    AirspaceRules,
    Dialect,
    FlightDefaults,
    M,
    MissionFeatures,
    StoredItem,
    VehicleRequirement,
    VehicleTimers,
    WireItem,
    f32,
    round_up,
    u8,
    u16,
)
from mavplan.dialects.flight import PX4_FLIGHT
from mavplan.dialects.px4_params import PX4_PARAMS
from mavplan.dialects.returns import PX4_RETURN

#: Commands PX4 accepts in a global frame (the first switch of parse_mavlink_mission_item).
GLOBAL_COMMANDS = frozenset(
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
MISSION_FRAME_COMMANDS = frozenset(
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

#: The commands a mission may hold: FeasibilityChecker::checkMissionItemValidity
#: (src/modules/navigator/MissionFeasibility/FeasibilityChecker.cpp:257-305) rejects the whole
#: mission at any other ("Mission rejected: item N: unsupported cmd"), e.g. CONDITION_YAW,
#: CONDITION_DELAY, DO_SET_SERVO, DO_FENCE_ENABLE, NAV_SPLINE_WAYPOINT.
FLOWN_COMMANDS = frozenset(
    {
        M.MAV_CMD_NAV_WAYPOINT,
        M.MAV_CMD_NAV_LOITER_UNLIM,
        M.MAV_CMD_NAV_LOITER_TIME,
        M.MAV_CMD_NAV_RETURN_TO_LAUNCH,
        M.MAV_CMD_NAV_LAND,
        M.MAV_CMD_NAV_TAKEOFF,
        M.MAV_CMD_NAV_LOITER_TO_ALT,
        M.MAV_CMD_NAV_VTOL_TAKEOFF,
        M.MAV_CMD_NAV_VTOL_LAND,
        M.MAV_CMD_NAV_DELAY,
        M.MAV_CMD_CONDITION_GATE,
        M.MAV_CMD_DO_WINCH,
        M.MAV_CMD_DO_GRIPPER,
        M.MAV_CMD_DO_JUMP,
        M.MAV_CMD_DO_CHANGE_SPEED,
        M.MAV_CMD_DO_SET_HOME,
        M.MAV_CMD_DO_LAND_START,
        M.MAV_CMD_DO_TRIGGER_CONTROL,
        M.MAV_CMD_DO_DIGICAM_CONTROL,
        M.MAV_CMD_IMAGE_START_CAPTURE,
        M.MAV_CMD_IMAGE_STOP_CAPTURE,
        M.MAV_CMD_VIDEO_START_CAPTURE,
        M.MAV_CMD_VIDEO_STOP_CAPTURE,
        M.MAV_CMD_DO_CONTROL_VIDEO,
        M.MAV_CMD_DO_MOUNT_CONFIGURE,
        M.MAV_CMD_DO_MOUNT_CONTROL,
        M.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW,
        M.MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE,
        M.MAV_CMD_DO_SET_ACTUATOR,
        M.MAV_CMD_DO_SET_ROI,
        M.MAV_CMD_DO_SET_ROI_LOCATION,
        M.MAV_CMD_DO_SET_ROI_WPNEXT_OFFSET,
        M.MAV_CMD_DO_SET_ROI_NONE,
        M.MAV_CMD_DO_SET_CAM_TRIGG_DIST,
        M.MAV_CMD_OBLIQUE_SURVEY,
        M.MAV_CMD_DO_SET_CAM_TRIGG_INTERVAL,
        M.MAV_CMD_SET_CAMERA_MODE,
        M.MAV_CMD_SET_CAMERA_ZOOM,
        M.MAV_CMD_SET_CAMERA_FOCUS,
        M.MAV_CMD_DO_VTOL_TRANSITION,
    }
)
#: GF_ACTION values that act on a breach (geofence_params.c:46-62): 2 Hold, 3 Return,
#: 4 Terminate, 5 Land; 0 runs no check at all, 1 only warns.
GF_ACTION_HOLD = 2
#: RTL_TYPE 0: the closest of home and the rally points, direct path (rtl_params.c:106-117):
#: the return mavplan models.
RTL_TYPE_CLOSEST_DIRECT = 0
#: MIS_PD_TO (mission_params.c:135-144): a DO_GRIPPER item completes on the payload ack or
#: after this long, and nothing sets the ack at v1.15 (mission_block.cpp:162-178, :551-566).
MIS_PD_TO_S = PX4_PARAMS["MIS_PD_TO"].default

# custom_mode: main mode in bits 16-23, sub mode in bits 24-31 (px4_custom_mode.h).
MAIN_MODE_AUTO = 4
SUB_MODE_AUTO_LOITER = 3
SUB_MODE_AUTO_MISSION = 4

_VERTEX_COMMANDS = (
    M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
    M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION,
)


def yaw_round_trip_deg(param4: float) -> float:
    """PX4's yaw round trip: ``math::degrees(wrap_2pi(math::radians(p4)))``, all in float.

    ``parse_mavlink_mission_item`` stores ``wrap_2pi(math::radians(param4))`` and
    ``format_mavlink_mission_item`` sends back ``math::degrees(yaw)``. PX4's ``math::radians``
    and ``math::degrees`` (``src/lib/mathlib/math/Limits.hpp``) multiply by
    ``static_cast<float>(M_PI) / static_cast<float>(180)`` and its inverse, computed in float:
    ``180.f / 3.14159274f`` is 57.295776, not the float nearest 180/pi (57.29578), which is
    why a yaw of 225 comes back as 224.99998 (seen on PX4 v1.15 SITL). ``wrap_2pi`` is
    ``matrix::wrap(x, 0, M_TWOPI)``: ``x - range * floor(x * (1 / range))`` when outside.

    >>> yaw_round_trip_deg(-90.0)
    270.0
    >>> yaw_round_trip_deg(225.0)
    224.99998474121094
    """
    if math.isnan(param4):
        return param4
    pi = f32(math.pi)
    rad = f32(f32(param4) * f32(pi / f32(180.0)))
    two_pi = f32(2.0 * math.pi)  # static_cast<float>(M_TWOPI)
    if not 0.0 <= rad < two_pi:
        turns = f32(math.floor(f32(rad * f32(1.0 / two_pi))))
        rad = f32(rad - f32(two_pi * turns))
    return f32(rad * f32(f32(180.0) / pi))


def _global_params(command: int, p: tuple[float, ...]) -> tuple[float, ...]:
    """The params PX4 sends back for a position item (format_mavlink_mission_item)."""
    p1, p2, p3, p4 = p
    yaw = yaw_round_trip_deg(p4)
    if command == M.MAV_CMD_NAV_WAYPOINT:
        return (p1, p2, 0.0, yaw)
    if command == M.MAV_CMD_NAV_LOITER_UNLIM:
        return (0.0, 0.0, p3, yaw)
    if command == M.MAV_CMD_NAV_LOITER_TIME:
        return (p1, float(p2 > 0), p3, float(p4 > 0))
    if command == M.MAV_CMD_NAV_LAND:
        return (0.0, float(u8(p2)), 0.0, yaw)
    if command in (M.MAV_CMD_NAV_TAKEOFF, M.MAV_CMD_NAV_VTOL_TAKEOFF, M.MAV_CMD_NAV_VTOL_LAND):
        return (0.0, 0.0, 0.0, yaw)
    if command == M.MAV_CMD_NAV_LOITER_TO_ALT:
        return (float(p1 > 0), p2, 0.0, float(p4 > 0))
    if command in _VERTEX_COMMANDS:
        return (float(u16(p1 + 0.5)), 0.0, 0.0, 0.0)
    if command in (M.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, M.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION):
        return (p1, 0.0, 0.0, 0.0)
    if command in (M.MAV_CMD_NAV_ROI, M.MAV_CMD_DO_SET_ROI):
        return (p1, 0.0, 0.0, 0.0)
    return (0.0, 0.0, 0.0, 0.0)


class Px4(Dialect):
    name = "px4"
    display_name = "PX4"
    mav_autopilot = M.MAV_AUTOPILOT_PX4
    home_in_mission = False
    atomic_upload = True
    flies_spline_waypoints = False
    default_mission_speed_m_s = PX4_PARAMS["MPC_XY_CRUISE"].default
    waypoint_yaw_param = True
    rtl_altitude_m = 30.0  # RTL_RETURN_ALT 60 m, 30 m in rc.mc_defaults:20 (multicopters)
    return_model = PX4_RETURN
    unset_yaw_deg = math.nan  # "keep the heading mode": face the next waypoint
    invalid_sequence_is_fatal = True
    error_ack_may_be_busy = True
    restarts_after_abort = True
    download_may_stall = True
    # dataman: DM_KEY_WAYPOINTS_OFFBOARD_0_MAX 2000, DM_KEY_FENCE_POINTS_MAX 64,
    # DM_KEY_SAFE_POINTS_MAX 32 (docs/airspace.md).
    capacity = {MISSION: 2000, FENCE: 64, RALLY: 32}
    # MavlinkMissionManager::parse_mavlink_mission_item: vertex count uint16, rally frames
    # GLOBAL / GLOBAL_RELATIVE_ALT and their _INT twins; a rally point is where Return mode
    # lands (RTL_RETURN_ALT above it). docs/airspace.md.
    airspace = AirspaceRules(
        "px4",
        max_polygon_vertices=0xFFFF,
        rally_frames=frozenset({M.MAV_FRAME_GLOBAL, M.MAV_FRAME_GLOBAL_RELATIVE_ALT}),
        rally_alt_whole_m=False,
        typical_max_fence_items=capacity[FENCE],
        typical_max_rally_points=capacity[RALLY],
        rally_alt_is_destination=True,
    )
    # PX4 v1.15 (docs.px4.io, "Parameter Reference"): MPC_Z_V_AUTO_UP 3 m/s, MPC_Z_V_AUTO_DN
    # 1.5 m/s, MPC_TKO_SPEED 1.5 m/s, MPC_LAND_SPEED 0.7 m/s, MPC_LAND_ALT1 10 m,
    # MPC_LAND_ALT2 5 m, MPC_ACC_HOR 3 m/s^2, MPC_ACC_UP_MAX 4 m/s^2 (3 taken for up and down:
    # MPC_ACC_DOWN_MAX 3), RTL_RETURN_ALT 60 m.
    flight_defaults = FlightDefaults("px4", 3.0, 1.5, 1.5, 0.7, 10.0, 5.0, 3.0, 3.0, 60.0)
    timers = VehicleTimers(0.25, 5.0)
    requests_with_int = True
    # mavlink_parameters.cpp: param_get() copies an INT32's bytes into param_value.
    param_bytewise = True
    # navigator/geofence_params.c: GF_ACTION (INT32) 0 None, 1 Warning, 2 Hold mode (default),
    # 3 Return, 4 Terminate, 5 Land. No enable parameter: any action but 0 checks the fence.
    # navigator/mission_block.cpp is_mission_item_reached(): a waypoint is reached inside its
    # acceptance radius, at whatever speed; the NAV_LAND after it starts descending at once,
    # and the vehicle still braking from cruise drifted 1.9-2.1 m off a roof's column (PX4
    # v1.15 SIH, judged by sitl_tests). A hold keeps it over the approach point until it
    # has stopped there (the hold counts once reached, with the position setpoint on it).
    landing_approach_hold_s = 3.0
    parameters = PX4_PARAMS
    fence_parameters = (PX4_PARAMS["GF_ACTION"],)
    # FeasibilityChecker::checkTakeoff: "Mission rejected: takeoff not first waypoint item"
    # for a NAV_TAKEOFF after any position item (FeasibilityChecker.cpp:320-354).
    takeoff_after_landing = False
    payload_wait_s = MIS_PD_TO_S
    # Navigator: DO_CHANGE_SPEED sets the cruising speed from param2 whatever param1 says,
    # so a climb-speed item would set the horizontal speed: ground speed only.
    change_speed_types = (M.SPEED_TYPE_GROUNDSPEED,)
    mission_climb_m_s = 3.0  # MPC_Z_V_AUTO_UP (multicopter_autonomous_params.c:60)
    mission_descent_m_s = 1.5  # MPC_Z_V_AUTO_DN (multicopter_autonomous_params.c:74)

    def flies_command(self, command: int) -> bool:
        return command in FLOWN_COMMANDS

    def release_requirements(self, why: str) -> list[VehicleRequirement]:
        # payload_deliverer starts only with PD_GRIPPER_EN 1, read at boot
        # (init.d-posix/rcS:333-337, payload_deliverer/module.yaml:8-13); the gripper also
        # needs an output set to Gripper (430, output_functions.yaml:37).
        return [
            VehicleRequirement(
                "PD_GRIPPER_EN",
                "equals",
                1,
                1,
                f"{why} (and an actuator output set to Gripper, 430)",
                reboot=True,
            )
        ]

    def return_requirements(self, return_alt_m: float | None, why: str) -> list[VehicleRequirement]:
        out = [
            VehicleRequirement(
                "RTL_TYPE",
                "equals",
                RTL_TYPE_CLOSEST_DIRECT,
                RTL_TYPE_CLOSEST_DIRECT,
                f"{why} (mavplan models a direct return to the closest of home and the rally "
                "points)",
            )
        ]
        if return_alt_m is not None:
            # RTL_RETURN_ALT: metres above the return's destination (rtl_params.c:46-59).
            alt = float(return_alt_m)
            out.append(VehicleRequirement("RTL_RETURN_ALT", "equals", alt, alt, why))
        return out

    def rally_requirements(self, why: str) -> list[VehicleRequirement]:
        return self.return_requirements(None, why)

    def fence_requirements(self, features: MissionFeatures) -> list[VehicleRequirement]:
        why = features.fence or "the fence"
        return [
            # GF_ACTION 0 checks nothing; uploaded zones need no other enable
            # (navigator_main.cpp:906-998).
            VehicleRequirement("GF_ACTION", "at least", GF_ACTION_HOLD, GF_ACTION_HOLD, why),
            # Its own limits from home (geofence_params.c:79-105; 0 = off) must hold the route.
            VehicleRequirement(
                "GF_MAX_HOR_DIST",
                "zero or at least",
                round(features.farthest_m, 1),
                round_up(features.farthest_m + 1.0, 10.0),
                features.farthest_why or why,
            ),
            VehicleRequirement(
                "GF_MAX_VER_DIST",
                "zero or at least",
                round(features.highest_m, 1),
                round_up(features.highest_m + 1.0, 10.0),
                features.highest_why or why,
            ),
        ]

    def speed_requirements(self, features: MissionFeatures) -> list[VehicleRequirement]:
        out = []
        why = features.speed_why
        if features.cruise_m_s is not None:
            if features.cruise_written:
                # DO_CHANGE_SPEED is capped at MPC_XY_VEL_MAX
                # (multicopter_position_control_limits_params.c:47).
                speed = float(features.cruise_m_s)
                out.append(VehicleRequirement("MPC_XY_VEL_MAX", "at least", speed, speed, why))
            else:
                speed = float(features.cruise_m_s)
                out.append(VehicleRequirement("MPC_XY_CRUISE", "equals", speed, speed, why))
        # PX4 takes no climb/descent speed from a mission item.
        for name, speed_m_s in (
            ("MPC_Z_V_AUTO_UP", features.climb_m_s),
            ("MPC_Z_V_AUTO_DN", features.descent_m_s),
        ):
            if speed_m_s is not None:
                out.append(
                    VehicleRequirement(name, "equals", float(speed_m_s), float(speed_m_s), why)
                )
        return out
    flight_rules = PX4_FLIGHT

    def fence_problems(self, values: dict[str, float]) -> list[str]:
        action = values.get("GF_ACTION")
        if action is not None and int(action) == 0:
            return ["fence uploaded, but GF_ACTION is 0 (None): PX4 will not act on a breach"]
        return []

    def fence_enable_values(self, values: dict[str, float]) -> dict[str, float]:
        # 2 (Hold mode) is PX4's default action; an action already chosen is left alone.
        return {"GF_ACTION": 2} if int(values.get("GF_ACTION", 0)) == 0 else {}

    def link_frame(self, item, mission_type: int) -> int:
        """Rally points travel in the file frames 0 / 3, even in ``MISSION_ITEM_INT``.

        ``handle_mission_item_both`` keeps a rally item's frame as sent
        (``mission_safe_point.frame``), and RTL's ``findRtlDestination`` (``rtl.cpp``, v1.15)
        handles only ``MAV_FRAME_GLOBAL`` and ``MAV_FRAME_GLOBAL_RELATIVE_ALT``: a rally point
        sent in frame 6 is skipped with "RTL: unsupported MAV_FRAME" (seen on PX4 v1.15 SITL,
        248 times in one flight). In int mode ``parse_mavlink_mission_item`` takes frames 0/3
        as well, with the ``_INT`` message's 1e-7 degree positions.
        """
        if mission_type == RALLY:
            return int(item.frame)
        return int(item.link_frame)

    def store(self, item: WireItem) -> tuple[int, StoredItem | None]:
        """What PX4 does with one received item: ``UNSUPPORTED``, ``UNSUPPORTED_FRAME``,
        ``ERROR``, ``INVALID_PARAM1``, or accepted and the item as it will send it back."""
        frame, command = item.frame, item.command
        global_frames = {M.MAV_FRAME_GLOBAL, M.MAV_FRAME_GLOBAL_RELATIVE_ALT}
        if item.is_int:
            global_frames |= {M.MAV_FRAME_GLOBAL_INT, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT}
        if frame in global_frames:
            if command not in GLOBAL_COMMANDS:
                return M.MAV_MISSION_UNSUPPORTED, None
            if command in (M.MAV_CMD_NAV_ROI, M.MAV_CMD_DO_SET_ROI) and int(
                f32(item.params[0]) if math.isfinite(item.params[0]) else -1
            ) not in (M.MAV_ROI_LOCATION, M.MAV_ROI_NONE):
                return M.MAV_MISSION_INVALID_PARAM1, None
            if item.is_int:
                lat_e7, lon_e7 = int(item.x), int(item.y)
            else:
                # Stored as double degrees, sent back as round(lat * 1e7).
                lat_e7, lon_e7 = round(item.x * 1e7), round(item.y * 1e7)
            stored = StoredItem(
                command,
                M.MAV_FRAME_GLOBAL_RELATIVE_ALT if frame in RELATIVE_FRAMES else M.MAV_FRAME_GLOBAL,
                tuple(f32(v) for v in _global_params(command, item.params)),
                lat_e7,
                lon_e7,
                f32(item.z),
                bool(item.autocontinue),
            )
        elif frame == M.MAV_FRAME_MISSION:
            if command not in MISSION_FRAME_COMMANDS:
                return M.MAV_MISSION_UNSUPPORTED, None
            params = tuple(f32(p) for p in item.params)
            if command == M.MAV_CMD_DO_JUMP:
                params = (float(u16(params[0])), float(u16(params[1])), params[2], params[3])
            stored = StoredItem(
                command,
                M.MAV_FRAME_MISSION,
                params,
                round(item.x) if math.isfinite(item.x) else 0,
                round(item.y) if math.isfinite(item.y) else 0,
                f32(item.z),
                bool(item.autocontinue),
            )
        else:
            return M.MAV_MISSION_UNSUPPORTED_FRAME, None
        # Type checks after parsing, as PX4 does them (mission: no fence/rally; fence: >= 3 vertices).
        if item.mission_type == MISSION and command in FENCE_COMMANDS | RALLY_COMMANDS:
            return M.MAV_MISSION_ERROR, None
        if item.mission_type == FENCE:
            if command not in FENCE_COMMANDS:
                return M.MAV_MISSION_UNSUPPORTED, None
            if command in _VERTEX_COMMANDS and stored.params[0] < 3:
                return M.MAV_MISSION_ERROR, None
            # Kept as a mission_fence_point_s; send_mission_item rebuilds a zeroed
            # mission_item_s from it: frame GLOBAL(_INT) whatever was sent, autocontinue 0.
            stored = stored._replace(frame=M.MAV_FRAME_GLOBAL, autocontinue=False)
        if item.mission_type == RALLY and command not in RALLY_COMMANDS:
            return M.MAV_MISSION_UNSUPPORTED, None
        return M.MAV_MISSION_ACCEPTED, stored

    def in_mission(self, mav_type: int, custom_mode: int) -> bool:
        main_mode = (custom_mode >> 16) & 0xFF
        sub_mode = (custom_mode >> 24) & 0xFF
        return main_mode == MAIN_MODE_AUTO and sub_mode == SUB_MODE_AUTO_MISSION

    def heartbeat_mode(self, *, armed: bool, flying_mission: bool) -> tuple[int, int]:
        sub = SUB_MODE_AUTO_MISSION if flying_mission else SUB_MODE_AUTO_LOITER
        base = (
            M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
            | M.MAV_MODE_FLAG_AUTO_ENABLED
            | M.MAV_MODE_FLAG_GUIDED_ENABLED
            | M.MAV_MODE_FLAG_STABILIZE_ENABLED
        )
        armed_flag = M.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0
        return base | armed_flag, (MAIN_MODE_AUTO << 16) | (sub << 24)


PX4 = Px4()
