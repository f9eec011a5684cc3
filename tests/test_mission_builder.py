"""build_mission: the item sequence PX4 and ArduPilot fly, home at the start, heights, limits."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mavlink

from mavplan.dialects import dialect_for
from mavplan.errors import PlanningError
from mavplan.geodesy import LocalFrame
from mavplan.mission.builder import build_mission
from mavplan.mission.items import deg_to_e7
from mavplan.vehicles import frame_profile

ORIGIN = (24.1203, 120.6736, 80.0)
PATH = np.array([[0.0, 0.0, 10.0], [1000.0, 1500.0, 400.0], [4000.0, 4000.0, 100.0]])

TAKEOFF = mavlink.MAV_CMD_NAV_TAKEOFF
SPEED = mavlink.MAV_CMD_DO_CHANGE_SPEED
WAYPOINT = mavlink.MAV_CMD_NAV_WAYPOINT
YAW = mavlink.MAV_CMD_CONDITION_YAW
LAND = mavlink.MAV_CMD_NAV_LAND
RTL = mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH
LOITER = mavlink.MAV_CMD_NAV_LOITER_UNLIM


def build(path=PATH, **overrides):
    args = dict(
        frame=LocalFrame(*ORIGIN),
        profile=frame_profile("quad"),
        dialect=dialect_for("px4"),
        cruise_speed_m_s=None,
        start_enu_m=(0.0, 0.0, 0.0),
        takeoff_altitude_m=10.0,
        goal_heading_deg=None,
        end="none",
        altitude_frame="relative",
        acceptance_radius_m=2.0,
        max_items=700,
    )
    if "autopilot" in overrides:
        args["dialect"] = dialect_for(overrides.pop("autopilot"))
    if "vehicle" in overrides:
        args["profile"] = frame_profile(overrides.pop("vehicle"))
    args.update(overrides)
    return build_mission(path, **args)


def commands(mission):
    return [item.command for item in mission.items]


def test_px4_mission_flies_takeoff_speed_waypoints_and_lands_at_the_goal():
    mission = build(goal_heading_deg=90.0, end="land")
    # PX4 flies missions at 5 m/s by default, the quad profile cruises at 10.
    assert commands(mission) == [TAKEOFF, SPEED, WAYPOINT, WAYPOINT, WAYPOINT, LAND]
    assert mission.autopilot == mavlink.MAV_AUTOPILOT_PX4
    assert mission.vehicle_type == mavlink.MAV_TYPE_QUADROTOR


def test_ardupilot_mission_sets_its_ground_climb_and_descent_speeds_and_adds_condition_yaw():
    mission = build(autopilot="ardupilot", goal_heading_deg=90.0, end="land")
    # Even at ArduCopter's WPNAV_SPEED default (10 m/s, the quad's cruise speed) the speeds are
    # written, so the vehicle's own WPNAV_SPEED / _UP / _DN do not decide them.
    assert commands(mission) == [
        TAKEOFF, SPEED, SPEED, SPEED, WAYPOINT, WAYPOINT, WAYPOINT, YAW, LAND
    ]  # fmt: skip
    speeds = [item.params[:2] for item in mission.items[1:4]]
    assert speeds == [(1.0, 10.0), (2.0, 2.5), (3.0, 1.5)]  # ground, climb, descent
    yaw = mission.items[7]
    assert yaw.params == (90.0, 0.0, 0.0, 0.0)  # heading, default rate, shortest way, absolute
    assert yaw.frame == mavlink.MAV_FRAME_MISSION


def test_takeoff_is_first_at_the_start_up_to_the_takeoff_altitude():
    for autopilot, yaw_is_nan in (("px4", True), ("ardupilot", False)):
        takeoff = build(autopilot=autopilot).items[0]
        assert takeoff.command == TAKEOFF
        assert (takeoff.lat_e7, takeoff.lon_e7) == (deg_to_e7(ORIGIN[0]), deg_to_e7(ORIGIN[1]))
        assert takeoff.alt_m == pytest.approx(10.0, abs=1e-3)
        assert takeoff.params[0] == 0.0
        assert math.isnan(takeoff.params[3]) == yaw_is_nan


def test_takeoff_column_tops_out_at_the_start_when_the_start_is_higher():
    path = np.array([[5.0, 5.0, 50.0], [200.0, 0.0, 60.0]])
    mission = build(path, start_enu_m=(5.0, 5.0, 50.0))
    # Relative altitudes count from the start (the home): the column has no height.
    assert mission.items[0].alt_m == 0.0
    assert build(path, start_enu_m=(5.0, 5.0, 50.0), altitude_frame="amsl").items[0].alt_m == 130.0


def test_path_that_does_not_start_at_the_top_of_the_takeoff_column_is_refused():
    with pytest.raises(
        ValueError, match=r"is not the top of the takeoff column \[0.0, 0.0, 10.0\]"
    ):
        build(np.array([[0.0, 0.0, 30.0], [100.0, 0.0, 30.0]]))


def test_speed_change_sets_ground_speed_and_leaves_throttle():
    mission = build(cruise_speed_m_s=12.0)
    speed = mission.items[1]
    assert speed.command == SPEED
    assert speed.params == (1.0, 12.0, -1.0, 0.0)
    assert speed.frame == mavlink.MAV_FRAME_MISSION
    assert mission.cruise_speed_m_s == mission.hover_speed_m_s == 12.0


def test_a_cruise_speed_equal_to_the_autopilot_default_is_still_written_as_a_speed_change():
    # PX4: MPC_XY_CRUISE 5 m/s by default, but a vehicle set otherwise would fly its own.
    mission = build(cruise_speed_m_s=5.0)
    assert [item.params[:2] for item in mission.items if item.command == SPEED] == [(1.0, 5.0)]
    assert commands(mission)[:2] == [TAKEOFF, SPEED]  # PX4 takes no climb or descent speed
    assert SPEED in commands(build(cruise_speed_m_s=None))  # the quad profile's 10 m/s


def test_first_waypoint_is_the_path_start_and_last_is_the_goal():
    frame = LocalFrame(*ORIGIN)
    lat, lon, alt = frame.to_geodetic(PATH)
    waypoints = [item for item in build().items if item.command == WAYPOINT]
    assert len(waypoints) == len(PATH)
    for item, la, lo, al in zip(waypoints, lat, lon, alt, strict=True):
        assert (item.lat_e7, item.lon_e7) == (deg_to_e7(la), deg_to_e7(lo))
        assert item.alt_m == pytest.approx(al - ORIGIN[2], abs=1e-3)
        assert item.frame == mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT
        assert item.params[:3] == (0.0, 2.0, 0.0)


@pytest.mark.parametrize("distance_m", [1500.0, 4000.0, 30000.0])
def test_waypoint_altitude_is_z_above_the_home_at_any_distance(distance_m):
    # z is the height above the origin (here the start and home): 30 km out, z 100 is written
    # as 100.000 m relative, where the first version's tangent plane wrote 170.6 m.
    path = np.array([[0.0, 0.0, 10.0], [distance_m, 0.0, 100.0], [0.0, distance_m, 119.9]])
    waypoints = [item for item in build(path).items if item.command == WAYPOINT]
    assert [item.alt_m for item in waypoints] == [10.0, 100.0, 119.9]


def test_amsl_altitude_frame_writes_heights_above_sea_level():
    mission = build(altitude_frame="amsl", end="land")
    assert {item.frame for item in mission.items if item.command != SPEED} == {
        mavlink.MAV_FRAME_GLOBAL
    }
    assert mission.items[0].alt_m == pytest.approx(90.0, abs=1e-3)
    assert mission.items[-1].alt_m == pytest.approx(80.0)  # land: home level


def test_last_waypoint_yaw_is_the_goal_heading_and_others_keep_the_heading_mode():
    waypoints = [item for item in build(goal_heading_deg=-90.0).items if item.command == WAYPOINT]
    assert all(math.isnan(item.params[3]) for item in waypoints[:-1])
    assert waypoints[-1].params[3] == 270.0


def test_ardupilot_waypoints_have_zero_yaw_and_the_goal_heading_on_the_last():
    mission = build(autopilot="ardupilot", goal_heading_deg=45.0)
    waypoints = [item for item in mission.items if item.command == WAYPOINT]
    assert [item.params[3] for item in waypoints] == [0.0, 0.0, 45.0]
    assert mission.items[-1].command == YAW


def test_no_goal_heading_means_no_condition_yaw_and_a_free_last_yaw():
    mission = build(autopilot="ardupilot")
    assert YAW not in commands(mission)
    assert mission.items[-1].params[3] == 0.0
    assert math.isnan(build().items[-1].params[3])


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_end_actions(autopilot):
    goal = build(autopilot=autopilot).items[-1]
    assert goal.command == WAYPOINT  # end: none

    land = build(autopilot=autopilot, end="land").items[-1]
    assert land.command == LAND
    assert (land.lat_e7, land.lon_e7, land.alt_m) == (goal.lat_e7, goal.lon_e7, 0.0)

    rtl = build(autopilot=autopilot, end="rtl").items[-1]
    assert rtl.command == RTL
    assert not rtl.is_global

    loiter = build(autopilot=autopilot, end="loiter").items[-1]
    assert loiter.command == LOITER
    assert (loiter.lat_e7, loiter.lon_e7, loiter.alt_m) == (goal.lat_e7, goal.lon_e7, goal.alt_m)


def test_too_many_items_is_an_error_naming_the_count_and_the_limit():
    path = np.vstack(
        [
            [0.0, 0.0, 10.0],
            np.column_stack([np.arange(1, 10) * 50.0, np.zeros(9), np.full(9, 10.0)]),
        ]
    )
    # PX4: takeoff + speed change + 10 waypoints = 12.
    assert len(build(path, max_items=12).items) == 12
    with pytest.raises(PlanningError) as excinfo:
        build(path, max_items=11)
    assert "the mission needs 12 items, more than max_items 11" in str(excinfo.value)
    assert excinfo.value.exit_status == 3


def test_ardupilot_home_item_counts_against_max_items():
    path = np.vstack(
        [
            [0.0, 0.0, 10.0],
            np.column_stack([np.arange(1, 10) * 50.0, np.zeros(9), np.full(9, 10.0)]),
        ]
    )
    # ArduPilot: home + takeoff + 3 speeds + 10 waypoints = 15 slots on the vehicle.
    assert len(build(path, autopilot="ardupilot", max_items=15).items) == 14
    with pytest.raises(PlanningError) as excinfo:
        build(path, autopilot="ardupilot", max_items=14)
    assert str(excinfo.value).startswith(
        "the mission needs 15 items (including ArduPilot's home item at seq 0), more than max_items 14"
    )


@pytest.mark.parametrize("end", ["none", "land", "rtl", "loiter"])
def test_px4_mission_never_holds_a_spline_waypoint(end):
    mission = build(goal_heading_deg=10.0, end=end)
    assert mavlink.MAV_CMD_NAV_SPLINE_WAYPOINT not in commands(mission)
    assert commands(mission)[0] == TAKEOFF


def test_home_is_the_start_at_the_origin():
    home = build().home
    assert (home.lat_e7, home.lon_e7, home.alt_amsl_m) == (241203000, 1206736000, 80.0)


START = (300.0, -200.0, 12.0)
FROM_START = np.array([[300.0, -200.0, 20.0], [1000.0, 0.0, 50.0], [2500.0, 900.0, 30.0]])


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_home_is_the_start_and_relative_altitudes_count_from_it(autopilot):
    frame = LocalFrame(*ORIGIN)
    mission = build(FROM_START, start_enu_m=START, takeoff_altitude_m=20.0, autopilot=autopilot)
    lat, lon, _ = frame.to_geodetic(np.array(START))
    home = mission.home
    assert (home.lat_e7, home.lon_e7, home.alt_amsl_m) == (
        deg_to_e7(lat[0]),
        deg_to_e7(lon[0]),
        92.0,
    )
    assert (home.lat_e7, home.lon_e7) != (241203000, 1206736000)  # not the origin
    positioned = [item for item in mission.items if item.is_global]
    assert [item.alt_m for item in positioned] == [8.0, 8.0, 38.0, 18.0]  # z - start z
    if autopilot == "ardupilot":
        seq0 = mission.link_items()[0]
        assert (seq0.lat_e7, seq0.lon_e7, seq0.alt_m) == (home.lat_e7, home.lon_e7, 92.0)
    amsl = build(FROM_START, start_enu_m=START, takeoff_altitude_m=20.0, altitude_frame="amsl")
    assert [item.alt_m for item in amsl.items if item.is_global] == [100.0, 100.0, 130.0, 110.0]


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_landing_appends_the_approach_point_and_lands_straight_below_it(autopilot):
    column = [[4000.0, 4000.0, 30.0], [4000.0, 4000.0, 0.0]]
    mission = build(autopilot=autopilot, end="land", goal_heading_deg=90.0, landing_enu_m=column)
    waypoints = [item for item in mission.items if item.command == WAYPOINT]
    land = mission.items[-1]
    assert land.command == LAND
    assert [item.alt_m for item in waypoints[-2:]] == [100.0, 30.0]  # goal, then approach
    assert (waypoints[-1].lat_e7, waypoints[-1].lon_e7) == (land.lat_e7, land.lon_e7)
    assert (waypoints[-2].lat_e7, waypoints[-2].lon_e7) == (land.lat_e7, land.lon_e7)
    assert land.alt_m == 0.0
    assert [item.params[3] for item in waypoints[-2:]] == [90.0, 90.0]


def test_a_path_that_ends_at_the_approach_point_gets_no_extra_waypoint():
    path = np.array([[0.0, 0.0, 10.0], [600.0, 0.0, 40.0], [900.0, 100.0, 15.0]])
    column = [[900.0, 100.0, 15.0], [900.0, 100.0, 3.0]]
    mission = build(path, end="land", landing_enu_m=column, altitude_frame="amsl")
    assert commands(mission) == [TAKEOFF, SPEED, WAYPOINT, WAYPOINT, WAYPOINT, LAND]
    assert mission.items[-1].alt_m == 83.0  # the landing surface, AMSL


@pytest.mark.parametrize(
    ("column", "message"),
    [
        ([[4000.0, 4000.0, 30.0], [4000.0, 4001.0, 0.0]], "not straight above the landing point"),
        ([[4000.0, 4000.0, 150.0], [4000.0, 4000.0, 0.0]], "neither the approach point"),
        ([[3990.0, 4000.0, 30.0], [3990.0, 4000.0, 0.0]], "neither the approach point"),
        ([[4000.0, 4000.0, 30.0]], "must be 2 finite points"),
    ],
)
def test_a_landing_column_the_path_does_not_end_on_is_refused(column, message):
    with pytest.raises(ValueError, match=message):
        build(end="land", landing_enu_m=column)


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"end": "hover"}, "end must be one of"),
        ({"altitude_frame": "terrain"}, "altitude_frame must be one of"),
        ({"acceptance_radius_m": 0.0}, "acceptance_radius_m must be a positive number"),
        ({"cruise_speed_m_s": -1.0}, "cruise speed must be a positive number"),
    ],
)
def test_bad_arguments_are_refused(overrides, message):
    with pytest.raises(ValueError, match=message):
        build(**overrides)


def test_nan_in_the_path_is_refused():
    path = PATH.copy()
    path[1, 2] = math.nan
    with pytest.raises(ValueError, match="finite"):
        build(path)


@settings(max_examples=60, derandomize=True, deadline=None)
@given(
    start=st.tuples(st.floats(-3000, 3000), st.floats(-3000, 3000), st.floats(0, 200)),
    takeoff_m=st.floats(1, 300),
    rest=st.lists(
        st.tuples(st.floats(-30000, 30000), st.floats(-30000, 30000), st.floats(0, 2000)),
        min_size=1,
        max_size=5,
    ),
)
def test_relative_altitudes_are_z_minus_the_start_z_and_positions_round_trip(
    start, takeoff_m, rest
):
    frame = LocalFrame(*ORIGIN)
    path = np.array([[start[0], start[1], max(start[2], takeoff_m)], *rest])
    mission = build(path, start_enu_m=start, takeoff_altitude_m=takeoff_m)
    waypoints = [item for item in mission.items if item.command == WAYPOINT]
    assert [item.alt_m for item in waypoints] == [round(z - start[2], 3) for z in path[:, 2]]
    assert mission.home.alt_amsl_m == round(ORIGIN[2] + start[2], 3)
    back = frame.to_enu(
        [item.lat_deg for item in waypoints],
        [item.lon_deg for item in waypoints],
        [mission.home.alt_amsl_m + item.alt_m for item in waypoints],
    )
    # 1e-7 degrees is at most 1.1 cm; altitudes are whole millimetres.
    assert np.max(np.abs(back[:, :2] - path[:, :2])) < 0.012
    assert np.max(np.abs(back[:, 2] - path[:, 2])) < 1e-3 + 1e-9


# ----------------------------------------------------------------------------- stops, in order

STOP_PATH = np.array([[0.0, 0.0, 10.0], [100.0, 0.0, 20.0], [200.0, 0.0, 20.0]])


def stop_build(autopilot, **stop):
    from mavplan.mission.builder import StopItems

    return build(STOP_PATH, autopilot=autopilot, stops=(StopItems(1, **stop),))


def after_stop(mission):
    """The items from the stop's waypoint (the second waypoint) to the next leg's."""
    items = list(mission.items)
    waypoints = [k for k, it in enumerate(items) if it.command == WAYPOINT]
    stop = waypoints[1]
    at_stop = (items[stop].lat_e7, items[stop].lon_e7)
    end = next(k for k in waypoints if (items[k].lat_e7, items[k].lon_e7) != at_stop and k > stop)
    return items[stop:end]


GRIPPER = mavlink.MAV_CMD_DO_GRIPPER


def test_ardupilot_turns_holds_and_releases_at_the_stop_before_it_leaves():
    # ArduCopter runs what follows a nav command as the next one starts: each action is
    # followed by a waypoint at the same point that holds while it runs.
    seq = after_stop(stop_build("ardupilot", hold_s=10.0, heading_deg=180.0, release=True))
    assert [i.command for i in seq] == [WAYPOINT, YAW, WAYPOINT, GRIPPER, WAYPOINT]
    assert [i.params[0] for i in seq if i.command == WAYPOINT] == [0.0, 15.0, 2.0]
    assert seq[1].params[:2] == (180.0, 45.0)  # the heading at 45 deg/s
    assert len({(i.lat_e7, i.lon_e7, i.alt_m) for i in seq if i.command == WAYPOINT}) == 1


def test_ardupilot_heading_only_and_release_only_stops():
    seq = after_stop(stop_build("ardupilot", hold_s=3.0, heading_deg=90.0))
    assert [i.command for i in seq] == [WAYPOINT, YAW, WAYPOINT]
    assert [i.params[0] for i in seq if i.command == WAYPOINT] == [0.0, 8.0]
    seq = after_stop(stop_build("ardupilot", hold_s=3.0, release=True))
    assert [i.command for i in seq] == [WAYPOINT, GRIPPER, WAYPOINT]
    assert [i.params[0] for i in seq if i.command == WAYPOINT] == [3.0, 2.0]
    seq = after_stop(stop_build("ardupilot", hold_s=3.0))
    assert [i.command for i in seq] == [WAYPOINT] and seq[0].params[0] == 3.0


def test_px4_stop_keeps_its_hold_and_yaw_on_the_waypoint_then_releases():
    # PX4 reaches the heading before the hold ends, and waits at the DO_GRIPPER (MIS_PD_TO).
    seq = after_stop(stop_build("px4", hold_s=10.0, heading_deg=180.0, release=True))
    assert [i.command for i in seq] == [WAYPOINT, GRIPPER]
    assert seq[0].params[0] == 10.0 and seq[0].params[3] == 180.0


def test_a_release_at_a_landing_stop_waits_on_the_ground_before_the_takeoff():
    from mavplan.mission.builder import StopItems

    path = np.array([[0.0, 0.0, 10.0], [100.0, 0.0, 20.0], [100.0, 0.0, 20.0], [200.0, 0.0, 20.0]])
    landing = np.array([[100.0, 0.0, 5.0], [100.0, 0.0, 0.0]])
    stop = StopItems(1, hold_s=4.0, release=True, landing_enu_m=landing)
    cmds = commands(build(path, autopilot="ardupilot", stops=(stop,)))
    land = cmds.index(LAND)
    assert cmds[land : land + 4] == [LAND, GRIPPER, mavlink.MAV_CMD_NAV_DELAY, TAKEOFF]
    delay = build(path, autopilot="ardupilot", stops=(stop,)).items[land + 2]
    assert delay.params == (3.0, -1.0, -1.0, -1.0)  # seconds; no time of day
