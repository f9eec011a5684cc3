"""ArduPilot (ArduCopter 4.x): home at seq 0, item-by-item uploads, integer and centimetre storage.

From ``libraries/AP_Mission`` and ``GCS_MAVLink/MissionItemProtocol*``:
``AP_Mission::mavlink_int_to_mission_cmd`` keeps only the params a command uses, many as 8- or
16-bit integers (a waypoint's param1 hold time is truncated to whole seconds; params 2-4 come
back 0); a Location (``stored_in_location``) keeps the altitude as whole centimetres truncated
toward zero (46.9575 m comes back 46.95 m) and the frame as relative/terrain/absolute flags;
``mission_cmd_to_mavlink_int`` answers with the non-``_INT`` frame numbers, gives commands that
are not a Location frame 0 and position 0, and always reports ``autocontinue`` 1. An upload
truncates the mission at ``MISSION_COUNT`` and overwrites it item by item; an out-of-order item
gets ``MAV_MISSION_INVALID_SEQUENCE`` and the upload stays open. Items are asked for with the
legacy ``MISSION_REQUEST``; the re-request timer is 1 s and the upload time-out 8 s.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from mavplan.dialects.ardupilot_params import (
    ARDUPILOT_PARAMS,
    FENCE_TYPE_POLYGON,
    MIS_OPTIONS_CONTINUE_AFTER_LAND,
    SERVO_FUNCTION_GRIPPER,
)
from mavplan.dialects.base import (
    ABSOLUTE_FRAMES,
    FENCE,
    FENCE_COMMANDS,
    MISSION,
    RALLY,
    RALLY_COMMANDS,
    RELATIVE_FRAMES,
    TERRAIN_FRAMES,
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
    i8,
    i16,
    round_up,
    u8,
    u16,
)
from mavplan.dialects.flight import ARDUCOPTER_FLIGHT
from mavplan.dialects.returns import ARDUCOPTER_RETURN

#: FENCE_MARGIN's default, metres (AC_Fence.cpp:33): the fences must hold the route this far in.
FENCE_MARGIN_DEFAULT_M = ARDUPILOT_PARAMS["FENCE_MARGIN"].default
#: Outputs whose SERVOn_FUNCTION can drive a gripper (SERVO1..SERVO16 on a 16-output build).
SERVO_OUTPUTS = 16
#: Seconds on the ground of a land stop that continues, besides a NAV_DELAY there: on the
#: ArduCopter SITL (sitl_tests/test_stop_order.py, MIS_OPTIONS 4) NAV_LAND, DO_GRIPPER,
#: NAV_DELAY 3 s, NAV_TAKEOFF stood 8.2 s on the ground (touchdown detection, spool down, the
#: wait, spool up), and did not disarm with the stock DISARM_DELAY 10 s.
LAND_STOP_GROUND_S = 5.2
#: The margin kept below DISARM_DELAY, seconds (a real vehicle's touchdown detection varies).
DISARM_MARGIN_S = 2.0
#: DISARM_DELAY's default, seconds (ArduCopter/Parameters.cpp:321-327): landed this long at
#: idle with the throttle low, it disarms in every mode (motors.cpp:10-56).
DISARM_DELAY_DEFAULT_S = ARDUPILOT_PARAMS["DISARM_DELAY"].default
#: The rally rules mavplan's return model follows (AP_Rally.cpp:15-17, Copter defaults).
RALLY_LIMIT_KM_MODELLED = 0.3
RALLY_INCL_HOME_MODELLED = 1

#: AP_Mission::stored_in_location: commands whose x/y/z are a Location.
LOCATION_COMMANDS = frozenset(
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

#: LOCATION_ALT_MAX_M: |alt| at or above this is INVALID_PARAM7.
LOCATION_ALT_MAX_M = 83000.0

# ArduCopter flight modes (Copter::Mode::Number); Plane and Rover's AUTO is 10.
COPTER_STABILIZE = 0
COPTER_AUTO = 3
OTHER_AUTO = 10
MULTIROTOR_TYPES = frozenset(
    {
        M.MAV_TYPE_QUADROTOR,
        M.MAV_TYPE_HEXAROTOR,
        M.MAV_TYPE_OCTOROTOR,
        M.MAV_TYPE_TRICOPTER,
        M.MAV_TYPE_COAXIAL,
        M.MAV_TYPE_HELICOPTER,
        M.MAV_TYPE_DODECAROTOR,
    }
)

_VERTEX_COMMANDS = (
    M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
    M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION,
)
_CIRCLE_COMMANDS = (M.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, M.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION)
#: Fence items may come in any global frame (the loader ignores the altitude).
_FENCE_FRAMES = ABSOLUTE_FRAMES | RELATIVE_FRAMES | TERRAIN_FRAMES
#: Fence storage of a Copter on a 16 KB-storage board, bytes (StorageManager's layout).
FENCE_STORAGE_BYTES = 560


def fence_problem(items) -> str | None:
    """AC_PolyFence_loader::validate_fence and the storage check of write_fence, on the stored
    fence items (seq order): None, or the reason (the vehicle then answers MAV_MISSION_ERROR)."""
    pending, pending_command, pending_count = 0, 0, 0
    returns = 0
    size = 4 + 1  # header and end marker (fence_storage_space_required)
    for seq, item in enumerate(items):
        command = item.command
        if command in _VERTEX_COMMANDS:
            count = int(item.params[0])
            if pending == 0:
                if count < 3:
                    return f"Fence validation failed: seq {seq} polygon of {count} vertices"
                pending_command, pending_count = command, count
                size += 2 + 8 * count
            elif command != pending_command or count != pending_count:
                return f"Fence validation failed: seq {seq} changes type or count mid-polygon"
            pending += 1
            if pending == pending_count:
                pending = 0
            continue
        if pending:
            return f"Fence validation failed: seq {seq} inside an incomplete polygon"
        if command in _CIRCLE_COMMANDS:
            if not item.params[0] > 0:
                return f"Fence validation failed: seq {seq} circle radius {item.params[0]}"
            size += 13
        elif command == M.MAV_CMD_NAV_FENCE_RETURN_POINT:
            returns += 1
            if returns > 1:
                return f"Fence validation failed: seq {seq} a second return point"
            size += 9
    if pending:
        return "Fence validation failed: the last polygon is incomplete"
    if size > FENCE_STORAGE_BYTES:
        return "Fence exceeds storage size"
    return None


def _signed_u16(value: float) -> float:
    """A signed radius stored as a uint16 magnitude plus a counter-clockwise flag."""
    magnitude = float(u16(abs(value))) if not math.isnan(value) else 0.0
    return -magnitude if value < 0 else magnitude


def _sign(value: float) -> float:
    # is_negative(NaN) is false, so a NaN comes back +1.
    return -1.0 if value < 0 else 1.0


#: The params ArduPilot sends back for each command it knows (mavlink_int_to_mission_cmd).
_PARAMS: dict[int, Callable[[float, float, float, float], tuple[float, float, float, float]]] = {
    M.MAV_CMD_NAV_WAYPOINT: lambda p1, p2, p3, p4: (u16(p1), 0, 0, 0),
    M.MAV_CMD_NAV_LOITER_UNLIM: lambda p1, p2, p3, p4: (0, 0, _signed_u16(p3), 0),
    M.MAV_CMD_NAV_LOITER_TURNS: lambda p1, p2, p3, p4: (
        u16(p1) & 0xFF,
        0,
        (-1 if p3 < 0 else 1) * (u16(abs(p3)) & 0xFF),
        float(p4 > 0),
    ),
    M.MAV_CMD_NAV_LOITER_TIME: lambda p1, p2, p3, p4: (u16(p1), 0, _sign(p3), float(p4 > 0)),
    M.MAV_CMD_NAV_RETURN_TO_LAUNCH: lambda p1, p2, p3, p4: (0, 0, 0, 0),
    M.MAV_CMD_NAV_LAND: lambda p1, p2, p3, p4: (u16(p1), 0, 0, _sign(p4)),
    M.MAV_CMD_NAV_TAKEOFF: lambda p1, p2, p3, p4: (u16(p1), 0, 0, 0),
    M.MAV_CMD_NAV_CONTINUE_AND_CHANGE_ALT: lambda p1, p2, p3, p4: (u16(p1), 0, 0, 0),
    M.MAV_CMD_NAV_LOITER_TO_ALT: lambda p1, p2, p3, p4: (0, _signed_u16(p2), 0, float(p4 > 0)),
    M.MAV_CMD_NAV_SPLINE_WAYPOINT: lambda p1, p2, p3, p4: (u16(p1), 0, 0, 0),
    M.MAV_CMD_NAV_GUIDED_ENABLE: lambda p1, p2, p3, p4: (u16(p1), 0, 0, 0),
    M.MAV_CMD_NAV_DELAY: lambda p1, p2, p3, p4: (p1, i8(p2), i8(p3), i8(p4)),
    M.MAV_CMD_CONDITION_DELAY: lambda p1, p2, p3, p4: (p1, 0, 0, 0),
    M.MAV_CMD_CONDITION_DISTANCE: lambda p1, p2, p3, p4: (p1, 0, 0, 0),
    M.MAV_CMD_CONDITION_YAW: lambda p1, p2, p3, p4: (p1, p2, i8(p3), u8(p4)),
    M.MAV_CMD_DO_SET_MODE: lambda p1, p2, p3, p4: (u16(p1), 0, 0, 0),
    M.MAV_CMD_DO_JUMP: lambda p1, p2, p3, p4: (u16(p1), i16(p2), 0, 0),
    M.MAV_CMD_DO_CHANGE_SPEED: lambda p1, p2, p3, p4: (u8(p1), p2, p3, 0),
    M.MAV_CMD_DO_SET_HOME: lambda p1, p2, p3, p4: (u16(p1), 0, 0, 0),
    M.MAV_CMD_DO_SET_RELAY: lambda p1, p2, p3, p4: (u8(p1), u8(p2), 0, 0),
    M.MAV_CMD_DO_REPEAT_RELAY: lambda p1, p2, p3, p4: (u8(p1), u16(p2), p3, 0),
    M.MAV_CMD_DO_SET_SERVO: lambda p1, p2, p3, p4: (u8(p1), u16(p2), 0, 0),
    M.MAV_CMD_DO_REPEAT_SERVO: lambda p1, p2, p3, p4: (u8(p1), u16(p2), u16(p3), p4),
    M.MAV_CMD_DO_LAND_START: lambda p1, p2, p3, p4: (0, 0, 0, 0),
    M.MAV_CMD_DO_GO_AROUND: lambda p1, p2, p3, p4: (0, 0, 0, 0),
    M.MAV_CMD_DO_SET_ROI: lambda p1, p2, p3, p4: (u16(p1), 0, 0, 0),
    M.MAV_CMD_DO_DIGICAM_CONTROL: lambda p1, p2, p3, p4: (p1, p2, p3, p4),
    M.MAV_CMD_DO_MOUNT_CONTROL: lambda p1, p2, p3, p4: (p1, p2, p3, 0),
    M.MAV_CMD_DO_SET_CAM_TRIGG_DIST: lambda p1, p2, p3, p4: (p1, 0, 0, 0),
    M.MAV_CMD_DO_FENCE_ENABLE: lambda p1, p2, p3, p4: (u16(p1), 0, 0, 0),
    M.MAV_CMD_DO_PARACHUTE: lambda p1, p2, p3, p4: (u16(p1), 0, 0, 0),
    M.MAV_CMD_DO_GRIPPER: lambda p1, p2, p3, p4: (u8(p1), u8(p2), 0, 0),
    M.MAV_CMD_DO_GUIDED_LIMITS: lambda p1, p2, p3, p4: (u16(p1), p2, p3, p4),
    M.MAV_CMD_DO_AUTOTUNE_ENABLE: lambda p1, p2, p3, p4: (u16(p1), 0, 0, 0),
    M.MAV_CMD_NAV_VTOL_TAKEOFF: lambda p1, p2, p3, p4: (0, 0, 0, 0),
    M.MAV_CMD_NAV_VTOL_LAND: lambda p1, p2, p3, p4: (0, 0, 0, 0),
    M.MAV_CMD_DO_VTOL_TRANSITION: lambda p1, p2, p3, p4: (u8(p1), 0, 0, 0),
    M.MAV_CMD_NAV_PAYLOAD_PLACE: lambda p1, p2, p3, p4: (u16(p1 * 100) / 100.0, 0, 0, 0),
    M.MAV_CMD_DO_WINCH: lambda p1, p2, p3, p4: (u8(p1), u8(p2), p3, p4),
}


def alt_round_trip_m(alt_m: float) -> float:
    """ArduPilot's altitude round trip: ``int32(z * 100.0f) / 100.0f`` (whole cm, truncated).

    >>> alt_round_trip_m(46.9575)
    46.95000076293945
    """
    cm = int(f32(f32(alt_m) * f32(100.0)))  # int() truncates toward zero, as C does
    return f32(f32(float(cm)) / f32(100.0))


class ArduPilot(Dialect):
    name = "ardupilot"
    display_name = "ArduPilot"
    mav_autopilot = M.MAV_AUTOPILOT_ARDUPILOTMEGA
    home_in_mission = True
    atomic_upload = False
    flies_spline_waypoints = True
    default_mission_speed_m_s = ARDUPILOT_PARAMS["WPNAV_SPEED"].default / 100.0  # cm/s
    waypoint_yaw_param = False  # ignores param4: needs MAV_CMD_CONDITION_YAW
    rtl_altitude_m = ARDUPILOT_PARAMS["RTL_ALT"].default / 100.0  # cm
    return_model = ARDUCOPTER_RETURN
    unset_yaw_deg = 0.0  # what its ground stations write
    invalid_sequence_is_fatal = False
    error_ack_may_be_busy = False
    restarts_after_abort = False
    download_may_stall = False
    # The sizes depend on the board's storage: a 16 KiB Copter layout holds about 700 mission
    # items, 70 fence items and 46 rally points (StorageManager; docs/airspace.md).
    capacity = {MISSION: 700, FENCE: 70, RALLY: 46}
    # MissionItemProtocol_Fence (vertex count uint8, any global frame),
    # MissionItemProtocol_Rally (GLOBAL_RELATIVE_ALT only, altitude int16 m); a Copter on a
    # 16 KB-storage board: AC_PolyFence_loader::max_items = fence storage / 8 = 70 items, and
    # the fence must also fit that storage in bytes, 48 + 256 + 256 (StorageManager's copter
    # layout; see mavplan.mission.airspace.ardupilot_fence_bytes). A rally altitude is the
    # least altitude to return at. docs/airspace.md.
    airspace = AirspaceRules(
        "ardupilot",
        max_polygon_vertices=0xFF,
        rally_frames=frozenset({M.MAV_FRAME_GLOBAL_RELATIVE_ALT}),
        rally_alt_whole_m=True,
        typical_max_fence_items=capacity[FENCE],
        typical_max_rally_points=capacity[RALLY],
        fence_storage_bytes=560,
    )
    # ArduCopter 4.x (libraries/AC_WPNav/AC_WPNav.cpp and .h, Copter parameters):
    # WPNAV_SPEED_UP 250 cm/s, WPNAV_SPEED_DN 150 cm/s (auto takeoff climbs at WPNAV_SPEED_UP),
    # LAND_SPEED 50 cm/s below LAND_ALT_LOW 1000 cm, WPNAV_ACCEL 250 cm/s^2, WPNAV_ACCEL_Z
    # 100 cm/s^2, RTL_ALT 1500 cm.
    flight_defaults = FlightDefaults(
        "ardupilot", 2.5, 1.5, 2.5, 0.5, 10.0, 10.0, 2.5, 1.0, 15.0
    )
    timers = VehicleTimers(1.0, 8.0)
    requests_with_int = False  # ArduCopter 4.7 asks with the legacy MISSION_REQUEST
    takeoff_after_landing = True  # with MIS_OPTIONS bit 2 (land_and_continue_requirements)
    payload_wait_s = 0.0  # start_command_do_gripper returns at once (AP_Mission_Commands.cpp)
    # ModeAuto::do_change_speed (mode_auto.cpp) sets the horizontal speed for types 0/1, and
    # wp_nav's climb (2) and descent (3) speeds: the mission's, not WPNAV_SPEED_UP/_DN.
    change_speed_types = (
        M.SPEED_TYPE_GROUNDSPEED,
        M.SPEED_TYPE_CLIMB_SPEED,
        M.SPEED_TYPE_DESCENT_SPEED,
    )
    mission_climb_m_s = 2.5  # WPNAV_SPEED_UP 250 cm/s (AC_WPNav.cpp:11, :36-43)
    mission_descent_m_s = 1.5  # WPNAV_SPEED_DN 150 cm/s (AC_WPNav.cpp:12, :45-52)
    # AP_Mission::advance_current_nav_cmd starts the DO/CONDITION commands after a nav
    # command when it completes, together with the next nav command (AP_Mission.cpp:2037-
    # 2135), and ignores a waypoint's yaw: the turn and a release go before a hold item.
    stop_yaw_before_leaving = True
    param_bytewise = False  # GCS_Param.cpp: vp->cast_to_float(var_type)
    parameters = ARDUPILOT_PARAMS
    # FENCE_ENABLE 0 (Copter default), FENCE_TYPE 7 (max altitude 1 | home circle 2 |
    # polygons and circles 4).
    fence_parameters = (ARDUPILOT_PARAMS["FENCE_ENABLE"], ARDUPILOT_PARAMS["FENCE_TYPE"])

    def flies_command(self, command: int) -> bool:
        # ModeAuto::start_command returns false for a command it has no case for and the
        # mission skips it ("allow the vehicle to try the next command", mode_auto.cpp:803-806):
        # what AP_Mission can store (mavlink_int_to_mission_cmd) is what it runs.
        return command in _PARAMS

    def land_and_continue_requirements(
        self, why: str, ground_wait_s: float
    ) -> list[VehicleRequirement]:
        out = [
            # verify_land (mode_auto.cpp:2099-2113): without the bit the copter disarms on
            # touchdown and the mission resets to item 1 (AP_Arming_Copter.cpp:838-841).
            VehicleRequirement(
                "MIS_OPTIONS",
                "bits set",
                MIS_OPTIONS_CONTINUE_AFTER_LAND,
                MIS_OPTIONS_CONTINUE_AFTER_LAND,
                f"{why} (ArduCopter disarms on touchdown without MIS_OPTIONS bit 2)",
            )
        ]
        ground_s = LAND_STOP_GROUND_S + ground_wait_s
        if ground_s >= DISARM_DELAY_DEFAULT_S - DISARM_MARGIN_S:
            # Landed at idle for DISARM_DELAY, it disarms (motors.cpp auto_disarm_check).
            bound = round_up(ground_s + 5.0, 5.0)
            out.append(
                VehicleRequirement(
                    "DISARM_DELAY",
                    "zero or at least",
                    bound,
                    bound,
                    f"{why}: about {ground_s:g} s on the ground before the takeoff, and "
                    "ArduCopter disarms after DISARM_DELAY s landed",
                )
            )
        return out

    def release_requirements(self, why: str) -> list[VehicleRequirement]:
        # AP_Gripper::release returns at once when disabled or without a backend, and the
        # mission goes on: a silent no-op (AP_Mission_Commands.cpp:40-63, AP_Gripper.cpp:128-143).
        outputs = tuple(f"SERVO{n}_FUNCTION" for n in range(1, SERVO_OUTPUTS + 1))
        return [
            # The backend is made once at boot (AP_Gripper::init, AP_Vehicle.cpp:418-421).
            VehicleRequirement("GRIP_ENABLE", "equals", 1, 1, why, reboot=True),
            # 1 servo, 2 EPM; 0 is none (AP_Gripper.cpp:25-30). Shown once GRIP_ENABLE is 1.
            VehicleRequirement("GRIP_TYPE", "at least", 1, 1, why, reboot=True),
            # Some output must drive the gripper; which one is the vehicle's wiring, so
            # mavplan checks that one does and never sets it.
            VehicleRequirement(
                "SERVOn_FUNCTION",
                "equals",
                SERVO_FUNCTION_GRIPPER,
                SERVO_FUNCTION_GRIPPER,
                f"{why}: at least one output wired to the gripper (SERVOn_FUNCTION 28)",
                any_of=outputs,
            ),
        ]

    def return_requirements(self, return_alt_m: float | None, why: str) -> list[VehicleRequirement]:
        if return_alt_m is None:
            return []
        # RTL_ALT is in centimetres (Parameters.cpp:79-86, @Units cm), an AP_Int32.
        alt_cm = float(round(return_alt_m * 100.0))
        return [VehicleRequirement("RTL_ALT", "equals", alt_cm, alt_cm, why)]

    def rally_requirements(self, why: str) -> list[VehicleRequirement]:
        # AP_Rally::calc_best_rally_or_home_location (AP_Rally.cpp:161-184): the nearest rally
        # point, only within RALLY_LIMIT_KM and only if nearer than home (RALLY_INCL_HOME 1):
        # the rule mavplan's return check models.
        return [
            VehicleRequirement(
                "RALLY_LIMIT_KM",
                "equals",
                RALLY_LIMIT_KM_MODELLED,
                RALLY_LIMIT_KM_MODELLED,
                f"{why} (mavplan checked the return with the 0.3 km limit)",
            ),
            VehicleRequirement(
                "RALLY_INCL_HOME",
                "equals",
                RALLY_INCL_HOME_MODELLED,
                RALLY_INCL_HOME_MODELLED,
                f"{why} (mavplan checked the return with home competing)",
            ),
        ]

    def fence_requirements(self, features: MissionFeatures) -> list[VehicleRequirement]:
        why = features.fence or "the fence"
        margin = FENCE_MARGIN_DEFAULT_M
        radius = features.farthest_m + margin
        ceiling = features.highest_m + margin
        return [
            # Uploading a fence does not enable it (MissionItemProtocol_Fence.cpp).
            VehicleRequirement("FENCE_ENABLE", "equals", 1, 1, why),
            # The uploaded polygons and circles count only with bit 4 (AC_Fence.cpp:381-395).
            VehicleRequirement(
                "FENCE_TYPE", "bits set", FENCE_TYPE_POLYGON, FENCE_TYPE_POLYGON, why
            ),
            # The home circle and the ceiling act as soon as FENCE_ENABLE is 1 (stock
            # FENCE_TYPE 7): they must hold the whole route and every return, plus the margin.
            VehicleRequirement(
                "FENCE_RADIUS",
                "at least",
                round(radius, 1),
                round_up(radius, 10.0),
                f"{features.farthest_why or why} (the home circle, FENCE_TYPE bit 2, "
                f"+ FENCE_MARGIN {margin:g} m)",
            ),
            VehicleRequirement(
                "FENCE_ALT_MAX",
                "at least",
                round(ceiling, 1),
                round_up(ceiling, 10.0),
                f"{features.highest_why or why} (the ceiling, FENCE_TYPE bit 1, "
                f"+ FENCE_MARGIN {margin:g} m)",
            ),
        ]

    def speed_requirements(self, features: MissionFeatures) -> list[VehicleRequirement]:
        out = []
        why = features.speed_why
        if not features.cruise_written and features.cruise_m_s is not None:
            # No DO_CHANGE_SPEED: the vehicle flies WPNAV_SPEED (cm/s, AC_WPNav.cpp:18-25).
            cm_s = float(round(features.cruise_m_s * 100.0))
            out.append(VehicleRequirement("WPNAV_SPEED", "equals", cm_s, cm_s, why))
        if not features.vertical_written:
            for name, speed in (
                ("WPNAV_SPEED_UP", features.climb_m_s),
                ("WPNAV_SPEED_DN", features.descent_m_s),
            ):
                if speed is not None:
                    cm_s = float(round(speed * 100.0))
                    out.append(VehicleRequirement(name, "equals", cm_s, cm_s, why))
        return out

    def terrain_requirements(self, why: str) -> list[VehicleRequirement]:
        # A terrain-frame item needs the terrain database (libraries/AP_Terrain: TERRAIN_ENABLE).
        return [VehicleRequirement("TERRAIN_ENABLE", "equals", 1, 1, why)]
    flight_rules = ARDUCOPTER_FLIGHT

    def upload_is_atomic(self, mission_type: int) -> bool:
        # MissionItemProtocol_Fence receives into _new_items and writes the fence only at
        # the end (complete -> write_fence); the mission and rally stores are overwritten
        # item by item.
        return mission_type == FENCE

    def fence_problems(self, values: dict[str, float]) -> list[str]:
        out = []
        enable = values.get("FENCE_ENABLE")
        if enable is not None and int(enable) == 0:
            out.append("fence uploaded but not enabled (FENCE_ENABLE 0)")
        fence_type = values.get("FENCE_TYPE")
        if fence_type is not None and not int(fence_type) & FENCE_TYPE_POLYGON:
            out.append(
                f"fence uploaded but FENCE_TYPE {int(fence_type)} has no polygon bit "
                f"({FENCE_TYPE_POLYGON}): the uploaded zones are not checked"
            )
        return out

    def fence_enable_values(self, values: dict[str, float]) -> dict[str, float]:
        out: dict[str, float] = {}
        if int(values.get("FENCE_ENABLE", 0)) != 1:
            out["FENCE_ENABLE"] = 1
        fence_type = int(values.get("FENCE_TYPE", 0))
        if not fence_type & FENCE_TYPE_POLYGON:
            out["FENCE_TYPE"] = fence_type | FENCE_TYPE_POLYGON
        return out

    def validate_fence(self, items) -> str | None:
        return fence_problem(items)

    def store(self, item: WireItem) -> tuple[int, StoredItem | None]:
        """What ArduPilot (4.7) does with one received item of any mission type:
        ``UNSUPPORTED``, ``UNSUPPORTED_FRAME``, ``INVALID_PARAM5_X`` / ``6_Y`` / ``7``, or
        accepted and the item as it will send it back."""
        command = item.command
        if not (math.isfinite(item.x) and math.isfinite(item.y)):
            return M.MAV_MISSION_INVALID_PARAM5_X, None
        if item.is_int:
            lat_e7, lon_e7 = int(item.x), int(item.y)
        else:
            # convert_MISSION_ITEM_to_MISSION_ITEM_INT: packet.x * 1.0e7f in float32.
            lat_e7 = int(f32(f32(item.x) * f32(1.0e7)))
            lon_e7 = int(f32(f32(item.y) * f32(1.0e7)))
        if item.mission_type == FENCE:
            if command not in FENCE_COMMANDS:
                return M.MAV_MISSION_UNSUPPORTED, None
            if item.frame not in _FENCE_FRAMES:
                return M.MAV_MISSION_UNSUPPORTED_FRAME, None
            if not math.isfinite(item.params[0]):
                return M.MAV_MISSION_INVALID_PARAM1, None
            if command in _VERTEX_COMMANDS and not 0 <= item.params[0] <= 255:
                return M.MAV_MISSION_INVALID_PARAM1, None
            # convert_MISSION_ITEM_INT_to_AC_PolyFenceItem keeps the vertex count (uint8) or
            # radius and the position, not the altitude; get_item_as_mission_item fills
            # only command, param1, x and y of a zeroed packet (frame 0, autocontinue 0).
            p1 = float(u8(item.params[0])) if command in _VERTEX_COMMANDS else f32(item.params[0])
            return M.MAV_MISSION_ACCEPTED, StoredItem(
                command, M.MAV_FRAME_GLOBAL, (p1, 0.0, 0.0, 0.0), lat_e7, lon_e7, 0.0, False
            )
        if item.mission_type == RALLY:
            if command not in RALLY_COMMANDS:
                return M.MAV_MISSION_UNSUPPORTED, None
            # convert_MISSION_ITEM_INT_to_RallyLocation: relative frames only, an int16
            # altitude in metres (truncated), relative to home.
            if item.frame not in RELATIVE_FRAMES:
                return M.MAV_MISSION_UNSUPPORTED_FRAME, None
            if abs(lat_e7) > 90 * 10**7:
                return M.MAV_MISSION_INVALID_PARAM5_X, None
            if abs(lon_e7) > 180 * 10**7:
                return M.MAV_MISSION_INVALID_PARAM6_Y, None
            if not (math.isfinite(item.z) and -32768.0 <= item.z <= 32767.0):
                return M.MAV_MISSION_INVALID_PARAM7, None
            return M.MAV_MISSION_ACCEPTED, StoredItem(
                command,
                M.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                (0.0,) * 4,
                lat_e7,
                lon_e7,
                float(i16(item.z)),
                False,
            )
        make = _PARAMS.get(command)
        if make is None:
            return M.MAV_MISSION_UNSUPPORTED, None
        params = tuple(f32(float(v)) for v in make(*item.params))
        if command not in LOCATION_COMMANDS:
            # Not a Location: frame, x, y and z come back zero (the reply packet is zero-filled).
            return M.MAV_MISSION_ACCEPTED, StoredItem(command, M.MAV_FRAME_GLOBAL, params)
        if abs(lat_e7) > 90 * 10**7:
            return M.MAV_MISSION_INVALID_PARAM5_X, None
        if abs(lon_e7) > 180 * 10**7:
            return M.MAV_MISSION_INVALID_PARAM6_Y, None
        if math.isnan(item.z) or abs(item.z) >= LOCATION_ALT_MAX_M:
            return M.MAV_MISSION_INVALID_PARAM7, None
        if item.frame in ABSOLUTE_FRAMES or item.frame == M.MAV_FRAME_MISSION:
            frame = M.MAV_FRAME_GLOBAL
        elif item.frame in RELATIVE_FRAMES:
            frame = M.MAV_FRAME_GLOBAL_RELATIVE_ALT
        elif item.frame in TERRAIN_FRAMES:
            frame = M.MAV_FRAME_GLOBAL_TERRAIN_ALT
        else:
            return M.MAV_MISSION_UNSUPPORTED_FRAME, None
        return M.MAV_MISSION_ACCEPTED, StoredItem(
            command,
            frame,
            params,
            lat_e7,
            lon_e7,
            alt_round_trip_m(item.z),
            True,
        )

    def home_item(self, lat_e7: int, lon_e7: int, alt_amsl_m: float) -> StoredItem:
        return StoredItem(
            M.MAV_CMD_NAV_WAYPOINT,
            M.MAV_FRAME_GLOBAL,
            (0.0, 0.0, 0.0, 0.0),
            lat_e7,
            lon_e7,
            alt_round_trip_m(alt_amsl_m),
        )

    def readback_alt_tolerance_m(self) -> float:
        # The model is the C arithmetic; a build whose float product rounds the other way
        # (46.95 * 100 -> 4694.9995) comes back a centimetre lower.
        return 0.0101

    def in_mission(self, mav_type: int, custom_mode: int) -> bool:
        return custom_mode == (COPTER_AUTO if mav_type in MULTIROTOR_TYPES else OTHER_AUTO)

    def heartbeat_mode(self, *, armed: bool, flying_mission: bool) -> tuple[int, int]:
        base = (
            M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
            | M.MAV_MODE_FLAG_STABILIZE_ENABLED
            | M.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
        )
        armed_flag = M.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0
        if flying_mission:
            return base | M.MAV_MODE_FLAG_GUIDED_ENABLED | armed_flag, COPTER_AUTO
        return base | armed_flag, COPTER_STABILIZE


ARDUPILOT = ArduPilot()
