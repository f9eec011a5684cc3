"""ArduCopter's parameters a mission depends on: one row each, with its source (contract
section 10, ``docs/design.md`` "Parameters").

Read from ArduPilot at commit 90700977 (ArduCopter 4.7.0-dev); paths are relative to that tree
and ``file:N`` is line N there. Each ``default`` and ``param_type`` is what that build's SITL
reports (``PARAM_REQUEST_LIST`` over MAVLink, started with ``--wipe`` from ArduPilot's own
``Tools/autotest/default_params/copter.parm``, as the test layer starts it); ``note`` says where
that differs from the firmware's default. ArduPilot answers every value as a float cast from the
parameter's C type (``GCS_Param.cpp:263-322``) and ignores the type of a ``PARAM_SET``; the type
still matters to QGroundControl, which skips a ``.params`` line whose type differs.

Units are mixed: cm and cm/s for RTL_*, WPNAV_* and LAND_*; m for FENCE_*; ms for RTL_LOIT_TIME.

>>> ARDUPILOT_PARAMS["RTL_ALT"].default, ARDUPILOT_PARAMS["RTL_ALT"].units
(1500.0, 'cm')
>>> ARDUPILOT_PARAMS["MIS_OPTIONS"].param_type == M.MAV_PARAM_TYPE_INT16
True
"""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType

from mavplan.dialects.base import M, ParamSpec

__all__ = [
    "ARDUPILOT_PARAMS",
    "FENCE_TYPE_ALT_MAX",
    "FENCE_TYPE_ALT_MIN",
    "FENCE_TYPE_CIRCLE",
    "FENCE_TYPE_POLYGON",
    "MIS_OPTIONS_CONTINUE_AFTER_LAND",
    "SERVO_FUNCTION_GRIPPER",
]

INT8 = M.MAV_PARAM_TYPE_INT8
INT16 = M.MAV_PARAM_TYPE_INT16
INT32 = M.MAV_PARAM_TYPE_INT32
REAL32 = M.MAV_PARAM_TYPE_REAL32

#: MIS_OPTIONS bit 2: continue the mission after a NAV_LAND when a takeoff follows
#: (AP_Mission.h:735-747, ``Option::CONTINUE_AFTER_LAND``).
MIS_OPTIONS_CONTINUE_AFTER_LAND = 4
#: FENCE_TYPE bits (AC_Fence.h ``AC_FENCE_TYPE_*``; AC_Fence.cpp:58-64).
FENCE_TYPE_ALT_MAX = 1
FENCE_TYPE_CIRCLE = 2
FENCE_TYPE_POLYGON = 4
FENCE_TYPE_ALT_MIN = 8
#: SERVOn_FUNCTION of the gripper output (``SRV_Channel::k_gripper``, SRV_Channel.h:77).
SERVO_FUNCTION_GRIPPER = 28

_COPTER = "ArduCopter/Parameters.cpp"
_FENCE = "libraries/AC_Fence/AC_Fence.cpp"
_WPNAV = "libraries/AC_WPNav/AC_WPNav.cpp"
_RALLY = "libraries/AP_Rally/AP_Rally.cpp"
_BATT = "libraries/AP_BattMonitor/AP_BattMonitor_Params.cpp"
_GRIP = "libraries/AP_Gripper/AP_Gripper.cpp"

_ROWS = (
    # -- landing mid-mission, then continuing (vehicle-params section 1) -------------------
    ParamSpec(
        "MIS_OPTIONS", 0, INT16, "bitmask", False,
        "bit 2 (4): after NAV_LAND touches down, continue if a NAV_TAKEOFF follows; "
        "clear: disarm on the ground and reset the mission",
        "libraries/AP_Mission/AP_Mission.cpp:40-47, :194-246; ArduCopter/mode_auto.cpp:2099-2113",
    ),
    ParamSpec(
        "MIS_RESTART", 0, INT8, "enum", False,
        "re-entering AUTO: 0 resumes at the last item, 1 restarts the mission",
        "libraries/AP_Mission/AP_Mission.cpp:33-38",
    ),
    ParamSpec(
        "AUTO_OPTIONS", 0, INT32, "bitmask", False,
        "bit 1: take off in AUTO without raising the throttle (MAV_CMD_MISSION_START does not "
        "need it)",
        f"{_COPTER}:927-932",
    ),
    ParamSpec(
        "DISARM_DELAY", 10, INT8, "s", False,
        "auto-disarm this long after landing at ground idle (also during a mission's "
        "on-ground wait)",
        f"{_COPTER}:321-327; ArduCopter/motors.cpp:10-56",
    ),
    # -- return (section 2) ------------------------------------------------------------------
    ParamSpec(
        "RTL_ALT", 1500, INT32, "cm", False,
        "the lowest altitude above home RTL returns at (it never descends for the return leg)",
        f"{_COPTER}:79-86; ArduCopter/mode_rtl.cpp:399-503",
    ),
    ParamSpec(
        "RTL_CLIMB_MIN", 0, INT16, "cm", False,
        "RTL climbs at least this much above the current altitude",
        f"{_COPTER}:115-122; ArduCopter/mode_rtl.cpp:481",
    ),
    ParamSpec(
        "RTL_CONE_SLOPE", 3.0, REAL32, "height/distance", False,
        "caps the return altitude near the target at max(dist * slope, RTL_ALT); below 0.5: off",
        f"{_COPTER}:88-95; ArduCopter/mode_rtl.cpp:484-489",
    ),
    ParamSpec(
        "RTL_SPEED", 0, INT16, "cm/s", False,
        "horizontal return speed; 0: WPNAV_SPEED",
        f"{_COPTER}:97-104; ArduCopter/mode_rtl.cpp:21",
    ),
    ParamSpec(
        "RTL_ALT_FINAL", 0, INT16, "cm", False,
        "altitude above the target RTL ends at; 0: land and disarm",
        f"{_COPTER}:106-113; ArduCopter/mode_rtl.cpp:387-394",
    ),
    ParamSpec(
        "RTL_LOIT_TIME", 5000, INT32, "ms", False,
        "loiter above the return target before the final descent",
        f"{_COPTER}:124-131; ArduCopter/mode_rtl.cpp:226",
    ),
    ParamSpec(
        "RTL_ALT_TYPE", 0, INT8, "enum", False,
        "0: RTL_ALT above home; 1: above terrain",
        f"{_COPTER}:133-138",
    ),
    ParamSpec(
        "RALLY_INCL_HOME", 1, INT8, "bool", False,
        "1: home competes with the rally points (nearest wins); 0: the nearest rally point wins",
        f"{_RALLY}:15-17, :44-49, :169-184",
    ),
    ParamSpec(
        "RALLY_LIMIT_KM", 0.3, REAL32, "km", False,
        "a nearest rally point farther than this from the vehicle is ignored (return home); "
        "0: no limit",
        f"{_RALLY}:15-17, :36-42, :161-164",
    ),
    # -- geofence (section 3) ----------------------------------------------------------------
    ParamSpec(
        "FENCE_ENABLE", 0, INT8, "bool", False,
        "master switch: 1 enables every FENCE_TYPE but ALT_MIN (uploading a fence does not)",
        f"{_FENCE}:51-56, :226-239",
    ),
    ParamSpec(
        "FENCE_TYPE", 7, INT8, "bitmask", False,
        "1 max altitude, 2 circle around home, 4 uploaded polygons and circles, 8 min altitude; "
        "the circle and the ceiling act as soon as the fence is enabled",
        f"{_FENCE}:20-26, :58-64, :381-395",
    ),
    ParamSpec(
        "FENCE_ACTION", 1, INT8, "enum", False,
        "on a breach: 0 report only, 1 RTL (else land), 2 land, 3 SmartRTL, 4 brake, 5 SmartRTL "
        "or land",
        f"{_FENCE}:66-74; ArduCopter/fence.cpp:61-110",
    ),
    ParamSpec(
        "FENCE_ALT_MAX", 100, REAL32, "m", False,
        "the fence ceiling above home (FENCE_TYPE bit 1); RTL climbs to at most this - "
        "FENCE_MARGIN",
        f"{_FENCE}:28, :76-83; ArduCopter/mode_rtl.cpp:491-503",
    ),
    ParamSpec(
        "FENCE_ALT_MIN", -10, REAL32, "m", False,
        "the fence floor (FENCE_TYPE bit 8), armed once first reached",
        f"{_FENCE}:29, :108-115",
    ),
    ParamSpec(
        "FENCE_RADIUS", 150, REAL32, "m", False,
        "radius of the circle fence centred on home (FENCE_TYPE bit 2)",
        f"{_FENCE}:30, :85-91; Tools/autotest/default_params/copter.parm:17",
        "firmware default 300; SITL's copter.parm sets 150",
    ),
    ParamSpec(
        "FENCE_MARGIN", 2, REAL32, "m", False,
        "distance kept inside the fence (RTL altitude clamp, pre-arm); not used by AUTO "
        "waypoint navigation",
        f"{_FENCE}:33, :93-99, :394-428",
    ),
    ParamSpec(
        "FENCE_AUTOENABLE", 0, INT8, "enum", False,
        "3: enable the fence on arming, disable on disarming (1, 2 deprecated)",
        f"{_FENCE}:135-142, :312-360",
    ),
    # -- payload release (section 4) ---------------------------------------------------------
    ParamSpec(
        "GRIP_ENABLE", 0, INT8, "bool", True,
        "the gripper exists; 0: DO_GRIPPER in a mission is a silent no-op",
        f"{_GRIP}:18-23, :102-125; libraries/AP_Vehicle/AP_Vehicle.cpp:418-421",
        "the other GRIP_* parameters are hidden until GRIP_ENABLE is 1",
    ),
    ParamSpec(
        "GRIP_TYPE", 0, INT8, "enum", True,
        "0 none, 1 servo, 2 EPM; the backend is made once, at boot",
        f"{_GRIP}:25-30, :102-125",
        "hidden (no answer) until GRIP_ENABLE is 1",
    ),
    ParamSpec(
        "SERVO9_FUNCTION", 0, INT16, "enum", False,
        "what output 9 drives; 28: the gripper",
        "libraries/SRV_Channel/SRV_Channel.h:77",
    ),
    # -- speeds and acceptance (section 5) ---------------------------------------------------
    ParamSpec(
        "WPNAV_SPEED", 1000, REAL32, "cm/s", False,
        "horizontal mission speed unless a DO_CHANGE_SPEED sets another",
        f"{_WPNAV}:7, :18-25",
    ),
    ParamSpec(
        "WPNAV_SPEED_UP", 250, REAL32, "cm/s", False,
        "climb speed in missions and RTL",
        f"{_WPNAV}:11, :36-43",
    ),
    ParamSpec(
        "WPNAV_SPEED_DN", 150, REAL32, "cm/s", False,
        "descent speed in missions (and the fast landing phase when LAND_SPEED_HIGH is 0)",
        f"{_WPNAV}:12, :45-52",
    ),
    ParamSpec(
        "WPNAV_RADIUS", 200, REAL32, "cm", False,
        "waypoint acceptance radius, and how far a pass-through corner is cut",
        f"{_WPNAV}:9-10, :27-34, :534-548",
    ),
    ParamSpec(
        "LAND_SPEED", 50, INT16, "cm/s", False,
        "final descent speed below LAND_ALT_LOW",
        f"{_COPTER}:169-176; ArduCopter/mode.cpp:620-640",
    ),
    ParamSpec(
        "LAND_SPEED_HIGH", 0, INT16, "cm/s", False,
        "descent speed above LAND_ALT_LOW; 0: WPNAV_SPEED_DN",
        f"{_COPTER}:178-185",
    ),
    ParamSpec(
        "LAND_ALT_LOW", 1000, INT16, "cm", False,
        "below this height the landing slows to LAND_SPEED",
        f"{_COPTER}:834-841",
    ),
    ParamSpec(
        "WP_YAW_BEHAVIOR", 2, INT8, "enum", False,
        "heading in missions: 2 faces the next waypoint except in RTL",
        f"{_COPTER}:162-167",
    ),
    # -- terrain (contract section 12) -------------------------------------------------------
    ParamSpec(
        "TERRAIN_ENABLE", 1, INT8, "bool", False,
        "use the terrain database: needed for items in the terrain frame",
        "libraries/AP_Terrain/AP_Terrain.cpp (TERRAIN_ENABLE @Param)",
    ),
    # -- failsafes that turn a mission into a return (section 6) -----------------------------
    ParamSpec(
        "FS_THR_ENABLE", 1, INT8, "enum", False,
        "RC/throttle failsafe: 1 RTL; fires on RC time-out when armed, even if RC was never seen",
        f"{_COPTER}:205-210; ArduCopter/radio.cpp:95-160",
    ),
    ParamSpec(
        "FS_GCS_ENABLE", 0, INT8, "enum", False,
        "ground-station failsafe: 0 off, 1 RTL, 3/4 SmartRTL, 5 land, 6 DO_LAND_START, 7 brake",
        f"{_COPTER}:140-146; ArduCopter/events.cpp:128-250",
    ),
    ParamSpec(
        "FS_GCS_TIMEOUT", 5, REAL32, "s", False,
        "heartbeat gap from MAV_GCS_SYSID before the ground-station failsafe",
        f"{_COPTER}:944-951",
    ),
    ParamSpec(
        "FS_OPTIONS", 16, INT32, "bitmask", False,
        "1 continue AUTO on RC loss, 2 on GCS loss, 8 continue landing, 16 continue in pilot "
        "modes on GCS loss, 32 release the gripper on a failsafe",
        f"{_COPTER}:898-903; ArduCopter/events.cpp:13-81, :203-246",
    ),
    ParamSpec(
        "MAV_GCS_SYSID", 255, INT16, "id", False,
        "the ground station whose heartbeats the GCS failsafe watches (was SYSID_MYGCS)",
        f"{_COPTER}:1325-1333; libraries/GCS_MAVLink/GCS.cpp:46-52",
    ),
    ParamSpec(
        "BATT_MONITOR", 4, INT8, "enum", True,
        "battery monitor kind; 0: none, and so no battery failsafe",
        f"{_BATT}:21-27; Tools/autotest/default_params/copter.parm:7",
        "firmware default 0; SITL's copter.parm sets 4",
    ),
    ParamSpec(
        "BATT_LOW_VOLT", 10.5, REAL32, "V", False,
        "low-battery voltage",
        f"{_BATT}:10-14, :80-86",
    ),
    ParamSpec(
        "BATT_LOW_TIMER", 10, INT8, "s", False,
        "how long the voltage must stay low before the low-battery failsafe",
        f"{_BATT}:64-71",
    ),
    ParamSpec(
        "BATT_CRT_VOLT", 0, REAL32, "V", False,
        "critical voltage; 0: off",
        f"{_BATT}:96-102",
    ),
    ParamSpec(
        "BATT_FS_LOW_ACT", 0, INT8, "enum", False,
        "low-battery action: 0 none, 1 land, 2 RTL, 3/4 SmartRTL, 5 terminate, 6 DO_LAND_START, "
        "7 brake",
        f"{_BATT}:112-134; ArduCopter/events.cpp:101-126",
    ),
    ParamSpec(
        "BATT_FS_CRT_ACT", 0, INT8, "enum", False,
        "critical-battery action, values as BATT_FS_LOW_ACT",
        f"{_BATT}:112-134; ArduCopter/events.cpp:101-126",
    ),
    ParamSpec(
        "OA_TYPE", 0, INT8, "enum", False,
        "object avoidance; 0: RTL flies straight through exclusion zones",
        "libraries/AC_Avoidance/AP_OAPathPlanner.cpp:39-44",
    ),
)  # fmt: skip

#: ArduCopter's table, name -> row.
ARDUPILOT_PARAMS: Mapping[str, ParamSpec] = MappingProxyType(
    {row.name: row._replace(default=float(row.default)) for row in _ROWS}
)
