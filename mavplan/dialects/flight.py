"""How each autopilot flies a mission: the facts the simulated vehicle's flight model obeys.

The flight model (``mavplan.sim.flight``) is one kinematic model; what differs between
autopilots is data here, each fact with the source file (in the autopilot's tree) it was read
from, as ``docs/vehicle-params.md`` of the contract gives it:

* which parameter holds each speed, radius and rate, and its unit (``ParamRef``: the value in
  SI is the parameter times ``scale``; ArduCopter stores cm and cm/s, PX4 m and m/s);
* when the DO commands after a nav command run (ArduPilot: when it completes, alongside the
  next leg, ``AP_Mission::advance_current_nav_cmd``; PX4: one item after the other);
* what a touchdown in the middle of a mission does (ArduCopter ``MIS_OPTIONS`` bit 2, else
  disarm; PX4 stays armed while the mission is unfinished, ``Commander.cpp``);
* the gripper (ArduCopter ``GRIP_*`` and the output whose ``SERVOn_FUNCTION`` is 28; PX4
  ``PD_GRIPPER_EN`` and the ``MIS_PD_TO`` wait at every DO_GRIPPER);
* the fences the autopilot enforces by itself (ArduCopter's home circle and ceiling);
* the return to launch (``return_model``: the simple climb, straight home, land);
* the HEARTBEAT custom modes and the texts the autopilot sends.

Values (defaults) are never here: they come from the vehicle's parameter store.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

from pymavlink.dialects.v20 import common as mavlink

M = mavlink

__all__ = ["FenceRules", "FlightRules", "GripperRules", "ParamRef", "ARDUCOPTER_FLIGHT", "PX4_FLIGHT"]


class ParamRef(NamedTuple):
    """A parameter holding a quantity: SI value = parameter value x ``scale``.

    ``fallback`` (SI) is used only when the vehicle has no such parameter (another firmware).
    """

    name: str
    scale: float = 1.0
    fallback: float = 0.0


@dataclass(frozen=True)
class GripperRules:
    """What a DO_GRIPPER does.

    Attributes:
        enable: the enable parameter (read as it was at boot: both need a reboot).
        type_param: the gripper type (0: none), or None.
        output_function: the ``SERVOn_FUNCTION`` value of the gripper output (None: no servo
            output modelled).
        servo_function_format: the output function parameters' names, ``n`` from 1.
        outputs: how many outputs there are.
        release_pwm, grab_pwm, neutral_pwm: the servo positions, microseconds.
        mission_wait: how long the mission waits at a DO_GRIPPER, enabled or not (PX4
            ``MIS_PD_TO``: nothing acks the payload command, ``mission_block.cpp:162-178``), or None.
        texts: what the vehicle says on (release, grab), enabled or not (ArduPilot
            ``AP_Mission_Commands.cpp:40-63``: "Gripper Released" even when disabled).
    """

    enable: str
    type_param: str | None = None
    output_function: int | None = None
    servo_function_format: str = "SERVO{}_FUNCTION"
    outputs: int = 16
    release_pwm: ParamRef | None = None
    grab_pwm: ParamRef | None = None
    neutral_pwm: ParamRef | None = None
    mission_wait: ParamRef | None = None
    texts: tuple[str, str] | None = None
    #: What an enabled gripper says as it acts and when done ((release), (grab)), and the
    #: time between (ArduPilot AP_Gripper_Servo: "Gripper load releasing" ... "released").
    load_texts: tuple[tuple[str, str], tuple[str, str]] | None = None
    actuation_s: float = 0.5


@dataclass(frozen=True)
class FenceRules:
    """The fences the autopilot enforces on its own (not the uploaded polygons).

    Attributes:
        enable: the master switch (None: always on when the kind's own parameter is set).
        type_param: the bitmask of fence kinds (None: no bitmask).
        circle_bit, altitude_bit: the bits of the home circle and of the ceiling.
        radius: the circle's radius (0 or below: off).
        altitude_max: the ceiling above home.
        action: the parameter choosing the action, and ``actions``: its value -> mode name.
        text: what the vehicle says on a breach.
    """

    enable: str | None
    type_param: str | None
    circle_bit: int
    altitude_bit: int
    radius: ParamRef
    altitude_max: ParamRef | None
    action: str
    actions: dict[int, str] = field(default_factory=dict)
    text: str = "Geofence Breach"


@dataclass(frozen=True)
class FlightRules:
    """One autopilot's way of flying a mission (the module docstring lists the kinds).

    Speeds and radii are ``ParamRef``s into the parameter store; flags name a behaviour.
    """

    cruise_speed: ParamRef
    climb_speed: ParamRef
    descent_speed: ParamRef
    land_speed: ParamRef
    takeoff_speed: ParamRef
    #: Horizontal and vertical acceleration limits and the jerk of the speed profile.
    accel: ParamRef
    accel_z: ParamRef
    jerk: ParamRef
    #: Below this height above home a landing descends at ``land_speed``.
    land_slow_below: ParamRef
    acceptance_radius: ParamRef
    yaw_rate: ParamRef
    rtl_altitude: ParamRef
    rtl_speed: ParamRef | None
    rtl_loiter: ParamRef
    #: Disarm this long after landed while not flying a mission item (ArduCopter DISARM_DELAY).
    auto_disarm: ParamRef
    #: Disarm this long after the last item landed (PX4 COM_DISARM_LAND); None: at once.
    disarm_after_final_land: ParamRef | None
    #: DO commands after a nav command start when it completes, with the next leg
    #: (AP_Mission.cpp:2037-2135); else every item runs in turn (PX4 navigator).
    do_commands_with_next_leg: bool
    #: A waypoint's param4 yaw is flown (PX4 mission_block.cpp:418-447: within ``yaw_error_deg``
    #: before the waypoint counts as reached); else CONDITION_YAW is needed (ArduCopter).
    waypoint_yaw: bool
    yaw_error_deg: float
    #: A waypoint's param2 acceptance radius overrides the parameter (PX4 MC,
    #: mission_block.cpp:329-338).
    item_acceptance_radius: bool
    #: (parameter, bit): the mission continues after a NAV_LAND touchdown only to a NAV_TAKEOFF
    #: and only with this bit (ArduCopter MIS_OPTIONS bit 2, AP_Mission.cpp:194-246); else it
    #: disarms and the mission resets to its first item (AP_Arming_Copter.cpp:838-841).
    #: None: a touchdown mid-mission stays armed and the mission goes on (PX4, Commander.cpp).
    continue_after_land: tuple[str, int] | None
    #: A NAV_TAKEOFF after a position item makes the whole mission infeasible (PX4
    #: FeasibilityChecker.cpp:320-354), with this text.
    takeoff_only_first: str | None
    #: Arming then MISSION_START starts the mission; MISSION_START unarmed is refused
    #: (ArduCopter GCS_MAVLink_Copter.cpp:706-719). Else MISSION_START switches mode, arming
    #: then starts (PX4).
    start_needs_armed: bool
    gripper: GripperRules
    fence: FenceRules | None
    #: HEARTBEAT custom_mode of each mode the model has: manual, guided, auto, loiter, rtl, land.
    modes: dict[str, int]
    #: The mode after boot and after a landing disarm.
    idle_mode: str
    #: The mode at the end of a mission that did not land (ArduCopter stays in AUTO).
    mission_end_mode: str
    #: "Mission: %u %s" names by MAV_CMD (AP_Mission::Mission_Command::type()); None: no text.
    command_texts: dict[int, str] | None
    #: Texts: on arming, on disarming, at a touchdown, at the end of a mission (landed, not).
    arm_text: str
    disarm_text: str
    landed_text: str | None
    finished_landed_text: str | None
    finished_text: str | None
    #: Said when a NAV_WAYPOINT completes (after its hold), ``{seq}`` its index
    #: (ArduCopter mode_auto.cpp verify_nav_wp); None: nothing.
    waypoint_reached_text: str | None = None
    #: MISSION_ITEM_REACHED also for DO/CONDITION commands as they complete (ArduCopter
    #: ModeAuto::verify_command sends it for every command it verifies).
    reached_for_do_commands: bool = False
    #: A disarm resets the mission to its first item (ArduCopter AP_Arming_Copter.cpp:838-841).
    disarm_resets_mission: bool = False
    #: Refused start of a mission that does not begin with a takeoff while landed, with this
    #: text (ArduCopter mode_auto.cpp:26-30); None: a climb is added (PX4 mission.cpp:296-333).
    missing_takeoff_text: str | None = None
    #: Seconds from touching the ground to "landed" (ArduCopter SITL: 2.1 s from "SIM Hit
    #: ground" to the next item; LAND_DETECTOR_TRIGGER_SEC 1 s after the spool-down).
    land_detect_s: float = 2.0
    #: The last NAV_LAND's MISSION_ITEM_REACHED is sent (PX4); ArduCopter's verify_land
    #: never completes: the disarm ends it (seen on the SITL: no MISSION_ITEM_REACHED).
    final_land_reached: bool = True
    #: DO commands the mission library runs itself, with no MISSION_ITEM_REACHED
    #: (AP_Mission::start_command: gripper, servo, relay, fence; seen on the SITL).
    mission_library_commands: frozenset[int] = frozenset()
    #: Seconds from the start of a NAV_TAKEOFF to the climb (the motors spool up; ArduCopter
    #: SITL: 9.3 s for a 10 m takeoff that the climb alone flies in about 7 s).
    takeoff_delay_s: float = 0.0
    #: Only the latest MISSION_ITEM_REACHED of a navigator cycle goes out, and it is sent
    #: again with each MISSION_CURRENT (PX4 MavlinkMissionManager::send; seen on the SITL:
    #: no MISSION_ITEM_REACHED for a takeoff followed at once by a DO item and a waypoint on
    #: the same spot, and the last one repeated about once a second).
    reached_latest_only: bool = False
    #: DO_CHANGE_SPEED's param1 speed types it takes: horizontal, climb or descent
    #: (ArduCopter mode_auto.cpp do_change_speed: 0/1 air/ground, 2 climb, 3 descent; PX4
    #: mission_block.cpp: air/ground only).
    speed_types: dict[int, str] = field(default_factory=lambda: {0: "horizontal", 1: "horizontal"})
    #: After a reboot command the vehicle is silent this long (seconds of vehicle time).
    reboot_pause_s: float = 2.0

    def servo_function_names(self) -> list[str]:
        g = self.gripper
        return [g.servo_function_format.format(n) for n in range(1, g.outputs + 1)]


# ArduCopter 4.7: Copter::Mode::Number (mode.h).
_COPTER_MODES = {"manual": 0, "auto": 3, "guided": 4, "loiter": 5, "rtl": 6, "land": 9}

ARDUCOPTER_FLIGHT = FlightRules(
    # AC_WPNav.cpp:18-52 (cm/s, cm), Parameters.cpp:169-176 (LAND_SPEED cm/s).
    cruise_speed=ParamRef("WPNAV_SPEED", 0.01, 10.0),
    climb_speed=ParamRef("WPNAV_SPEED_UP", 0.01, 2.5),
    descent_speed=ParamRef("WPNAV_SPEED_DN", 0.01, 1.5),
    land_speed=ParamRef("LAND_SPEED", 0.01, 0.5),
    # mode_auto.cpp takeoff_start: the auto takeoff climbs at WPNAV_SPEED_UP.
    takeoff_speed=ParamRef("WPNAV_SPEED_UP", 0.01, 2.5),
    accel=ParamRef("WPNAV_ACCEL", 0.01, 2.5),  # AC_WPNav.cpp:54-102, cm/s^2
    accel_z=ParamRef("WPNAV_ACCEL_Z", 0.01, 1.0),
    jerk=ParamRef("WPNAV_JERK", 1.0, 1.0),  # m/s^3
    land_slow_below=ParamRef("LAND_ALT_LOW", 0.01, 10.0),  # Parameters.cpp:834-841, cm
    acceptance_radius=ParamRef("WPNAV_RADIUS", 0.01, 2.0),
    # AC_AttitudeControl ATC_SLEW_YAW (cdeg/s): the auto-yaw slew rate.
    yaw_rate=ParamRef("ATC_SLEW_YAW", 0.01, 60.0),
    rtl_altitude=ParamRef("RTL_ALT", 0.01, 15.0),  # Parameters.cpp:79-86, cm
    rtl_speed=ParamRef("RTL_SPEED", 0.01, 0.0),  # 0: WPNAV_SPEED (mode_rtl.cpp:21)
    rtl_loiter=ParamRef("RTL_LOIT_TIME", 0.001, 5.0),  # ms
    auto_disarm=ParamRef("DISARM_DELAY", 1.0, 10.0),  # motors.cpp:10-56
    disarm_after_final_land=None,
    do_commands_with_next_leg=True,
    waypoint_yaw=False,
    yaw_error_deg=2.0,  # mode_auto.cpp verify_yaw: within 2 degrees
    item_acceptance_radius=False,
    continue_after_land=("MIS_OPTIONS", 4),
    takeoff_only_first=None,
    start_needs_armed=True,
    gripper=GripperRules(
        enable="GRIP_ENABLE",  # AP_Gripper.cpp:18-23, created in init() at boot
        type_param="GRIP_TYPE",
        output_function=28,  # SRV_Channel::k_gripper (SRV_Channel.h:77)
        release_pwm=ParamRef("GRIP_RELEASE", 1.0, 1100.0),
        grab_pwm=ParamRef("GRIP_GRAB", 1.0, 1900.0),
        neutral_pwm=ParamRef("GRIP_NEUTRAL", 1.0, 1500.0),
        texts=("Gripper Released", "Gripper Grabbed"),
        load_texts=(
            ("Gripper load releasing", "Gripper load released"),
            ("Gripper load grabbing", "Gripper load grabbed"),
        ),
    ),
    fence=FenceRules(
        enable="FENCE_ENABLE",  # AC_Fence.cpp:51-64
        type_param="FENCE_TYPE",
        circle_bit=2,
        altitude_bit=1,
        radius=ParamRef("FENCE_RADIUS", 1.0, 300.0),
        altitude_max=ParamRef("FENCE_ALT_MAX", 1.0, 100.0),
        action="FENCE_ACTION",  # ArduCopter/fence.cpp:61-110: 1 RTL, 2 Land
        actions={1: "rtl", 2: "land", 3: "rtl", 4: "land", 5: "land"},
    ),
    modes=_COPTER_MODES,
    idle_mode="manual",
    mission_end_mode="auto",
    command_texts={
        M.MAV_CMD_NAV_WAYPOINT: "WP",
        M.MAV_CMD_NAV_TAKEOFF: "Takeoff",
        M.MAV_CMD_NAV_LAND: "Land",
        M.MAV_CMD_NAV_RETURN_TO_LAUNCH: "RTL",
        M.MAV_CMD_NAV_LOITER_TIME: "LoitTime",
        M.MAV_CMD_NAV_LOITER_UNLIM: "LoitUnlim",
        M.MAV_CMD_NAV_DELAY: "Delay",
        M.MAV_CMD_DO_CHANGE_SPEED: "ChangeSpeed",
        M.MAV_CMD_CONDITION_YAW: "CondYaw",
        M.MAV_CMD_CONDITION_DELAY: "CondDelay",
        M.MAV_CMD_DO_GRIPPER: "Gripper",
        M.MAV_CMD_DO_SET_SERVO: "SetServo",
        M.MAV_CMD_DO_FENCE_ENABLE: "FenceEnable",
        M.MAV_CMD_DO_LAND_START: "LandStart",
        M.MAV_CMD_DO_SET_HOME: "SetHome",
    },
    arm_text="Arming motors",  # AP_Arming
    disarm_text="Disarming motors",
    landed_text=None,
    finished_landed_text=None,
    finished_text=None,
    waypoint_reached_text="Reached command #{seq}",
    reached_for_do_commands=True,
    disarm_resets_mission=True,
    speed_types={0: "horizontal", 1: "horizontal", 2: "climb", 3: "descent"},
    land_detect_s=2.1,
    takeoff_delay_s=2.0,
    final_land_reached=False,
    mission_library_commands=frozenset(
        {
            M.MAV_CMD_DO_GRIPPER,
            M.MAV_CMD_DO_SET_SERVO,
            M.MAV_CMD_DO_SET_RELAY,
            M.MAV_CMD_DO_REPEAT_SERVO,
            M.MAV_CMD_DO_REPEAT_RELAY,
            M.MAV_CMD_DO_FENCE_ENABLE,
        }
    ),
    missing_takeoff_text="Auto: Missing Takeoff Cmd",
)

# PX4 v1.15: px4_custom_mode.h, main mode << 16 | sub mode << 24.
_AUTO = 4 << 16
PX4_FLIGHT = FlightRules(
    # multicopter_autonomous_params.c, multicopter_takeoff_land_params.c (m/s).
    cruise_speed=ParamRef("MPC_XY_CRUISE", 1.0, 5.0),
    climb_speed=ParamRef("MPC_Z_V_AUTO_UP", 1.0, 3.0),
    descent_speed=ParamRef("MPC_Z_V_AUTO_DN", 1.0, 1.5),
    land_speed=ParamRef("MPC_LAND_SPEED", 1.0, 0.7),
    takeoff_speed=ParamRef("MPC_TKO_SPEED", 1.0, 1.5),
    accel=ParamRef("MPC_ACC_HOR", 1.0, 3.0),  # multicopter_autonomous_params.c:88
    accel_z=ParamRef("MPC_ACC_UP_MAX", 1.0, 4.0),
    jerk=ParamRef("MPC_JERK_AUTO", 1.0, 4.0),  # :103
    land_slow_below=ParamRef("MPC_LAND_ALT2", 1.0, 5.0),
    acceptance_radius=ParamRef("NAV_ACC_RAD", 1.0, 2.0),  # navigator_params.c:57-70
    yaw_rate=ParamRef("MPC_YAWRAUTO_MAX", 1.0, 45.0),
    rtl_altitude=ParamRef("RTL_RETURN_ALT", 1.0, 30.0),  # rtl_params.c:46-59
    rtl_speed=None,  # RTL flies MPC_XY_CRUISE (rtl_direct.cpp:83-85)
    rtl_loiter=ParamRef("RTL_LAND_DELAY", 1.0, 0.0),
    auto_disarm=ParamRef("COM_DISARM_PRFLT", 1.0, 10.0),
    disarm_after_final_land=ParamRef("COM_DISARM_LAND", 1.0, 2.0),  # commander_params.c:195-209
    do_commands_with_next_leg=False,
    waypoint_yaw=True,
    yaw_error_deg=12.0,  # MIS_YAW_ERR (mission_params.c:121-133)
    item_acceptance_radius=True,
    continue_after_land=None,
    takeoff_only_first="Mission rejected: takeoff not first waypoint item",
    start_needs_armed=False,
    gripper=GripperRules(
        enable="PD_GRIPPER_EN",  # payload_deliverer started at boot only (rcS:333-337)
        mission_wait=ParamRef("MIS_PD_TO", 1.0, 5.0),
    ),
    fence=FenceRules(
        enable=None,
        type_param=None,
        circle_bit=0,
        altitude_bit=0,
        radius=ParamRef("GF_MAX_HOR_DIST", 1.0, 0.0),  # geofence_params.c:79-91
        altitude_max=ParamRef("GF_MAX_VER_DIST", 1.0, 0.0),
        action="GF_ACTION",  # 2 Hold, 3 Return, 5 Land
        actions={2: "loiter", 3: "rtl", 5: "land"},
        text="Geofence violation: exceeding maximum distance to Home",
    ),
    modes={
        "manual": 3 << 16,  # POSCTL
        "guided": _AUTO | 3 << 24,  # AUTO.LOITER (Hold)
        "loiter": _AUTO | 3 << 24,
        "auto": _AUTO | 4 << 24,  # AUTO.MISSION
        "rtl": _AUTO | 5 << 24,
        "land": _AUTO | 6 << 24,
        "takeoff": _AUTO | 2 << 24,
    },
    idle_mode="loiter",
    mission_end_mode="loiter",
    command_texts=None,
    arm_text="Armed by external command",
    disarm_text="Disarmed by landing",
    landed_text="Landing detected",
    finished_landed_text="Mission finished, landed",
    finished_text="Mission finished, loitering",
    reached_latest_only=True,
    final_land_reached=False,  # seen on the SITL: none for the last NAV_LAND
    land_detect_s=1.5,
)
