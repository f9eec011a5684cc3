"""PX4's parameters a mission depends on: one row each, with its source (contract section 10,
``docs/design.md`` "Parameters").

Read from PX4-Autopilot at commit 99c40407 (the v1.15.4 line); paths are relative to that tree
and ``file:N`` is line N there. Each ``default`` and ``param_type`` is what the v1.15.4 SITL with
the SIH quadrotor (airframe 10040) reports over MAVLink: the parameter's own default, then the
multicopter overrides of ``ROMFS/px4fmu_common/init.d/rc.mc_defaults`` and the SITL ones of
``ROMFS/px4fmu_common/init.d-posix/rcS`` (``note`` says which). PX4 has two types, ``INT32``
and ``FLOAT`` (``REAL32``); an INT32 travels bytewise in the float field, and a ``PARAM_SET``
whose type is not the parameter's is dropped without an answer
(``src/modules/mavlink/mavlink_parameters.cpp:123-135``). Units are SI (m, m/s, s).

>>> PX4_PARAMS["RTL_RETURN_ALT"].default, PX4_PARAMS["RTL_RETURN_ALT"].units
(30.0, 'm')
>>> PX4_PARAMS["GF_ACTION"].param_type == M.MAV_PARAM_TYPE_INT32
True
"""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType

from mavplan.dialects.base import M, ParamSpec

__all__ = ["OUTPUT_FUNCTION_GRIPPER", "PX4_PARAMS"]

INT32 = M.MAV_PARAM_TYPE_INT32
FLOAT = M.MAV_PARAM_TYPE_REAL32

#: ``PWM_MAIN_FUNCn`` (and the other outputs' ``*_FUNCn``) of a gripper
#: (src/lib/mixer_module/output_functions.yaml:37).
OUTPUT_FUNCTION_GRIPPER = 430

_RTL = "src/modules/navigator/rtl_params.c"
_GF = "src/modules/navigator/geofence_params.c"
_MIS = "src/modules/navigator/mission_params.c"
_NAV = "src/modules/navigator/navigator_params.c"
_MPC = "src/modules/mc_pos_control/multicopter_autonomous_params.c"
_LIM = "src/modules/mc_pos_control/multicopter_position_control_limits_params.c"
_TKO = "src/modules/mc_pos_control/multicopter_takeoff_land_params.c"
_COM = "src/modules/commander/commander_params.c"
_BAT = "src/lib/battery/battery_params_common.c"
_MC = "ROMFS/px4fmu_common/init.d/rc.mc_defaults"
_POSIX = "ROMFS/px4fmu_common/init.d-posix/rcS"
_PD = "src/modules/payload_deliverer/module.yaml"

_ROWS = (
    # -- return (vehicle-params section 2) ---------------------------------------------------
    ParamSpec(
        "RTL_RETURN_ALT", 30, FLOAT, "m", False,
        "Return climbs to this height above the destination unless already higher",
        f"{_RTL}:46-59; {_MC}:20",
        "parameter default 60; the multicopter default is 30",
    ),
    ParamSpec(
        "RTL_DESCEND_ALT", 10, FLOAT, "m", False,
        "Return descends to this height above the destination, waits RTL_LAND_DELAY, lands",
        f"{_RTL}:62-75; {_MC}:21; src/modules/navigator/rtl_direct.cpp:490-505",
        "parameter default 30; the multicopter default is 10",
    ),
    ParamSpec(
        "RTL_LAND_DELAY", 0, FLOAT, "s", False,
        "hover at RTL_DESCEND_ALT before landing; -1: loiter for ever",
        f"{_RTL}:77-89; src/modules/navigator/rtl_direct.cpp:226-240",
    ),
    ParamSpec(
        "RTL_TYPE", 0, INT32, "enum", False,
        "0 nearest of home and the rally points, direct; 1 nearest non-home point; 2 mission "
        "landing or reverse mission; 3 nearest of all",
        f"{_RTL}:106-117; src/modules/navigator/rtl.cpp:305-467",
    ),
    ParamSpec(
        "RTL_CONE_ANG", 45, INT32, "deg", False,
        "half-angle of the cone that lowers the return altitude within RTL_MIN_DIST; 0: off",
        f"{_RTL}:119-136; src/modules/navigator/rtl.cpp:457-463, :513-546",
    ),
    ParamSpec(
        "RTL_MIN_DIST", 10, FLOAT, "m", False,
        "the radius around the destination where the cone and yaw rules apply",
        f"{_RTL}:91-104",
    ),
    # -- geofence (section 3) ----------------------------------------------------------------
    ParamSpec(
        "GF_ACTION", 2, INT32, "enum", False,
        "on a breach: 0 none (no fence check at all), 1 warn, 2 hold, 3 return, 4 terminate, "
        "5 land",
        f"{_GF}:46-62; src/modules/navigator/navigator_main.cpp:914",
    ),
    ParamSpec(
        "GF_MAX_HOR_DIST", 0, FLOAT, "m", False,
        "largest horizontal distance from home; 0: off",
        f"{_GF}:79-91; src/modules/navigator/geofence.cpp:350-366",
    ),
    ParamSpec(
        "GF_MAX_VER_DIST", 0, FLOAT, "m", False,
        "largest altitude above home; 0: off",
        f"{_GF}:93-105",
    ),
    ParamSpec(
        "GF_SOURCE", 0, INT32, "enum", False,
        "position the fence is checked with: 0 global position, 1 raw GPS",
        f"{_GF}:64-77",
    ),
    ParamSpec(
        "GF_PREDICT", 0, INT32, "bool", False,
        "experimental pre-emptive breach",
        f"{_GF}:107-119",
    ),
    # -- payload release (section 4) ---------------------------------------------------------
    ParamSpec(
        "PD_GRIPPER_EN", 0, INT32, "bool", True,
        "payload_deliverer runs (started at boot only if 1); 0: DO_GRIPPER releases nothing",
        f"{_PD}:8-13; {_POSIX}:334-336",
    ),
    ParamSpec(
        "MIS_PD_TO", 5, FLOAT, "s", False,
        "a mission waits this long at every DO_GRIPPER (nothing acknowledges it at this commit)",
        f"{_MIS}:135-144; src/modules/navigator/mission_block.cpp:162-178, :551-566",
    ),
    # -- speeds and acceptance (section 5) ---------------------------------------------------
    ParamSpec(
        "MPC_XY_CRUISE", 5, FLOAT, "m/s", False,
        "horizontal mission speed unless a DO_CHANGE_SPEED sets another; also Return's speed",
        f"{_MPC}:46; src/modules/navigator/rtl_direct.cpp:83-85",
    ),
    ParamSpec(
        "MPC_XY_VEL_MAX", 12, FLOAT, "m/s", False,
        "cap on the horizontal speed",
        f"{_LIM}:47",
    ),
    ParamSpec(
        "MPC_Z_V_AUTO_UP", 3, FLOAT, "m/s", False,
        "climb speed in missions and Return",
        f"{_MPC}:60",
    ),
    ParamSpec(
        "MPC_Z_V_AUTO_DN", 1.5, FLOAT, "m/s", False,
        "descent speed in missions and Return",
        f"{_MPC}:74",
    ),
    ParamSpec(
        "MPC_LAND_SPEED", 0.7, FLOAT, "m/s", False,
        "landing descent speed near the ground",
        f"{_TKO}:60-112",
    ),
    ParamSpec(
        "MPC_TKO_SPEED", 1.5, FLOAT, "m/s", False,
        "takeoff climb speed",
        f"{_TKO}:57",
    ),
    ParamSpec(
        "NAV_ACC_RAD", 2, FLOAT, "m", False,
        "horizontal acceptance radius (a waypoint's param2 overrides it)",
        f"{_NAV}:57-70; {_MC}:18; src/modules/navigator/mission_block.cpp:329-338",
        "parameter default 10; the multicopter default is 2",
    ),
    ParamSpec(
        "MIS_DIST_1WP", 900, FLOAT, "m", False,
        "a mission whose first waypoint is this far or farther from the vehicle is rejected; "
        "<= 0: off",
        f"{_MIS}:76-90; src/modules/navigator/MissionFeasibility/FeasibilityChecker.cpp:631-665",
    ),
    ParamSpec(
        "MIS_TAKEOFF_ALT", 2.5, FLOAT, "m", False,
        "Takeoff mode's altitude when none is given (a mission NAV_TAKEOFF uses its own)",
        f"{_MIS}:46-58",
    ),
    # -- failsafes that turn a mission into a return (section 6) -----------------------------
    ParamSpec(
        "NAV_RCL_ACT", 2, INT32, "enum", False,
        "on RC loss, in a mission too: 1 hold, 2 return, 3 land, 5 terminate, 6 disarm",
        f"{_COM}:651-668; src/modules/commander/failsafe/failsafe.cpp:411-432",
    ),
    ParamSpec(
        "NAV_DLL_ACT", 0, INT32, "enum", False,
        "on data-link loss: 0 off, 1 hold, 2 return, 3 land, 5 terminate, 6 disarm",
        f"{_COM}:631-649; src/modules/commander/failsafe/failsafe.cpp:434-441",
    ),
    ParamSpec(
        "COM_DL_LOSS_T", 10, INT32, "s", False,
        "data-link silence before the data-link-loss failsafe",
        f"{_COM}:86-98; {_POSIX}:186-190",
        "SITL with PX4_SIM_SPEED_FACTOR sets 10 x the factor (40 at 4)",
    ),
    ParamSpec(
        "COM_RCL_EXCEPT", 0, INT32, "bitmask", False,
        "modes where RC loss is ignored: 1 mission, 2 hold, 4 offboard",
        f"{_COM}:670-682",
    ),
    ParamSpec(
        "COM_LOW_BAT_ACT", 2, INT32, "enum", False,
        "at the critical battery level: 0 warn, 2 land, 3 return (land at emergency)",
        f"{_COM}:250-272; {_POSIX}:181-183; src/modules/commander/failsafe/failsafe.cpp:187-240",
        "parameter default 0; the SITL startup script sets 2",
    ),
    ParamSpec(
        "BAT_CRIT_THR", 0.07, FLOAT, "fraction", False,
        "remaining charge that fires COM_LOW_BAT_ACT",
        f"{_BAT}:57-71",
    ),
    ParamSpec(
        "BAT_LOW_THR", 0.15, FLOAT, "fraction", False,
        "remaining charge of the low-battery warning",
        f"{_BAT}:42-55",
    ),
    ParamSpec(
        "COM_DISARM_LAND", 2, FLOAT, "s", False,
        "disarm this long after landing (not during an unfinished mission)",
        f"{_COM}:195-209; src/modules/commander/Commander.cpp:2236-2262",
    ),
)  # fmt: skip

#: PX4's table, name -> row.
PX4_PARAMS: Mapping[str, ParamSpec] = MappingProxyType(
    {row.name: row._replace(default=float(row.default)) for row in _ROWS}
)
