"""Read-back comparison: what ArduCopter and PX4 really return must not count as a difference."""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import common as mavlink

from mavplan.mission.compare import compare_items
from mavplan.mission.items import MissionItem

PX4 = mavlink.MAV_AUTOPILOT_PX4
ARDUPILOT = mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA
WP = mavlink.MAV_CMD_NAV_WAYPOINT


def wp(
    alt_m=46.9575,
    params=(0.0, 2.0, 0.0, 90.0),
    frame=mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
    **kw,
):
    return MissionItem(
        WP, frame, params, kw.pop("lat_e7", 241203123), kw.pop("lon_e7", 1206736456), alt_m, **kw
    )


HOME = MissionItem(WP, mavlink.MAV_FRAME_GLOBAL, (0, 0, 0, 0), 241203000, 1206736000, 80.0)
VEHICLE_HOME = MissionItem(WP, mavlink.MAV_FRAME_GLOBAL, (0, 0, 0, 0), 241203999, 1206736999, 81.23)


def ardupilot_readback(item: MissionItem) -> MissionItem:
    """What ArduCopter 4.x returns for a waypoint: params 2-4 zeroed, param1 as uint16,
    altitude truncated to whole centimetres, non-INT frame, autocontinue 1."""
    return MissionItem(
        WP,
        mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
        (float(math.trunc(item.params[0])) if not math.isnan(item.params[0]) else 0.0, 0, 0, 0),
        item.lat_e7,
        item.lon_e7,
        math.trunc(item.alt_m * 100) / 100,
        True,
    )


def test_ardupilot_readback_habits_are_not_differences():
    sent = [HOME, wp(), wp(alt_m=12.345, params=(2.5, 2.0, 0.0, math.nan))]
    received = [VEHICLE_HOME] + [ardupilot_readback(i) for i in sent[1:]]
    assert received[1].alt_m == 46.95 and received[1].frame == mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT
    assert compare_items(sent, received, ARDUPILOT) == []


def test_ardupilot_home_at_seq_0_is_skipped_but_not_on_px4():
    assert compare_items([HOME], [VEHICLE_HOME], ARDUPILOT) == []
    diffs = compare_items([HOME], [VEHICLE_HOME], PX4)
    assert {d.field for d in diffs} == {"lat_e7", "lon_e7", "alt_m"}


def test_ardupilot_altitude_is_compared_to_the_centimetre():
    sent = [HOME, wp(alt_m=46.9575)]
    off_by_3_cm = [VEHICLE_HOME, ardupilot_readback(wp(alt_m=46.9275))]
    diffs = compare_items(sent, off_by_3_cm, ARDUPILOT)
    assert [(d.seq, d.field) for d in diffs] == [(1, "alt_m")]


def test_ardupilot_wrong_position_or_command_is_reported():
    sent = [HOME, wp(), wp()]
    moved = [VEHICLE_HOME, ardupilot_readback(wp(lat_e7=241203124)), ardupilot_readback(wp())]
    moved[2] = MissionItem(
        mavlink.MAV_CMD_NAV_LAND, 3, (0, 0, 0, 0), moved[2].lat_e7, moved[2].lon_e7, 46.95
    )
    diffs = compare_items(sent, moved, ARDUPILOT)
    assert [(d.seq, d.field) for d in diffs] == [(1, "lat_e7"), (2, "command")]
    assert "seq 1 lat_e7: sent 241203123, read back 241203124" in str(diffs[0])


def test_ardupilot_waypoint_delay_truncated_to_whole_seconds_but_not_lost():
    sent = [HOME, wp(params=(3.7, 0, 0, 0))]
    ok = [VEHICLE_HOME, ardupilot_readback(sent[1])]
    assert ok[1].params[0] == 3.0
    assert compare_items(sent, ok, ARDUPILOT) == []
    lost = [VEHICLE_HOME, ardupilot_readback(wp(params=(0, 0, 0, 0)))]
    assert [d.field for d in compare_items(sent, lost, ARDUPILOT)] == ["param1"]


def test_ardupilot_change_speed_keeps_speed_as_float32_and_ignores_position():
    speed = MissionItem(mavlink.MAV_CMD_DO_CHANGE_SPEED, mavlink.MAV_FRAME_MISSION, (1, 7.3, -1, 0))
    back = MissionItem(
        mavlink.MAV_CMD_DO_CHANGE_SPEED, mavlink.MAV_FRAME_MISSION, (1, 7.300000190734863, -1, 0)
    )
    assert compare_items([HOME, speed], [VEHICLE_HOME, back], ARDUPILOT) == []
    slower = MissionItem(
        mavlink.MAV_CMD_DO_CHANGE_SPEED, mavlink.MAV_FRAME_MISSION, (1, 5.0, -1, 0)
    )
    assert [d.field for d in compare_items([HOME, speed], [VEHICLE_HOME, slower], ARDUPILOT)] == [
        "param2"
    ]


def test_missing_items_are_reported_as_a_count_difference():
    diffs = compare_items([HOME, wp(), wp()], [VEHICLE_HOME, ardupilot_readback(wp())], ARDUPILOT)
    assert [(d.seq, d.field, d.sent, d.received) for d in diffs] == [(-1, "count", 3, 2)]


def test_px4_keeps_nan_and_float32_params():
    sent = [wp(params=(0.0, 2.0, 0.1, math.nan), alt_m=46.9575)]
    back = [wp(params=(0.0, 2.0, 0.10000000149011612, math.nan), alt_m=46.95750045776367)]
    assert compare_items(sent, back, PX4) == []


def test_px4_zero_for_nan_or_truncated_altitude_is_a_difference():
    sent = [wp(params=(0.0, 2.0, 0.0, math.nan), alt_m=46.9575)]
    back = [wp(params=(0.0, 2.0, 0.0, 0.0), alt_m=46.95)]
    assert [d.field for d in compare_items(sent, back, PX4)] == ["param4", "alt_m"]


def test_px4_autocontinue_and_frame_are_compared():
    sent = [wp()]
    back = [wp(frame=mavlink.MAV_FRAME_GLOBAL_INT, autocontinue=False)]
    assert [d.field for d in compare_items(sent, back, PX4)] == ["frame", "autocontinue"]


def test_px4_yaw_wrapped_and_rounded_through_radians_is_not_a_difference():
    # As PX4 v1.15 SITL read them back: -90 -> 270, 225 -> 224.99998 (math::degrees in float)
    sent = [wp(params=(0.0, 2.0, 0.0, -90.0)), wp(params=(0.0, 2.0, 0.0, 225.0))]
    back = [wp(params=(0.0, 2.0, 0.0, 270.0)), wp(params=(0.0, 2.0, 0.0, 224.99998474121094))]
    assert compare_items(sent, back, PX4) == []
    turned = [wp(params=(0.0, 2.0, 0.0, 271.0)), back[1]]
    assert [(d.seq, d.field) for d in compare_items(sent, turned, PX4)] == [(0, "param4")]


def test_px4_drops_a_waypoints_param3_and_a_takeoffs_params_1_to_3():
    sent = [wp(params=(1.0, 2.0, 5.0, 0.0))]
    back = [wp(params=(1.0, 2.0, 0.0, 0.0))]
    assert compare_items(sent, back, PX4) == []
    takeoff = MissionItem(mavlink.MAV_CMD_NAV_TAKEOFF, 3, (15.0, 0, 0, math.nan), 1, 1, 10.0)
    takeoff_back = MissionItem(mavlink.MAV_CMD_NAV_TAKEOFF, 3, (0, 0, 0, math.nan), 1, 1, 10.0)
    assert compare_items([takeoff], [takeoff_back], PX4) == []


# ------------------------------------------------------------------ one read-back model


def test_the_comparison_expects_what_the_simulated_vehicle_stores():
    """One model: what the sim's store returns for an item is what the comparison expects."""
    from mavplan.dialects import WireItem, dialect_for
    from mavplan.mission.compare import expected_readback

    sent = [
        HOME,
        wp(),
        wp(alt_m=12.345, params=(2.5, 2.0, 0.0, math.nan)),
        wp(params=(0, 2, 5, -90)),
    ]
    for autopilot in (PX4, ARDUPILOT):
        dialect = dialect_for(autopilot)
        stored = [dialect.store(WireItem.of_item(item, seq))[1] for seq, item in enumerate(sent)]
        expected = expected_readback(sent, autopilot)
        start = 1 if dialect.home_in_mission else 0
        got = [MissionItem(*s) for s in stored[start:]]
        assert all(a.same_as(b, alt_tol_m=0.0) for a, b in zip(got, expected[start:], strict=True))
        assert compare_items(sent, [MissionItem(*s) for s in stored], autopilot) == []


def test_ardupilot_location_commands_are_one_set():
    """compare.py and the sim once disagreed about which commands ArduPilot keeps a position
    for; a DO_SET_ROI's position is kept, a DO_CHANGE_SPEED's is not."""
    from mavplan.dialects.ardupilot import LOCATION_COMMANDS

    assert mavlink.MAV_CMD_NAV_LOITER_TO_ALT in LOCATION_COMMANDS
    assert mavlink.MAV_CMD_DO_CHANGE_SPEED not in LOCATION_COMMANDS
    roi = MissionItem(mavlink.MAV_CMD_DO_SET_ROI, 3, (0, 0, 0, 0), 241203123, 1206736456, 10.0)
    moved = MissionItem(mavlink.MAV_CMD_DO_SET_ROI, 3, (0, 0, 0, 0), 241203000, 1206736456, 10.0)
    assert [d.field for d in compare_items([HOME, roi], [VEHICLE_HOME, moved], ARDUPILOT)] == [
        "lat_e7"
    ]


def test_an_unknown_autopilot_is_compared_as_a_generic_vehicle_that_keeps_what_it_got():
    from mavplan.dialects import GENERIC, dialect_for

    assert dialect_for(0) is GENERIC and dialect_for(42) is GENERIC
    sent = [wp(params=(1.0, 2.0, 5.0, 0.0))]
    assert compare_items(sent, sent, 0) == []
    assert [d.field for d in compare_items(sent, [wp(params=(1.0, 2.0, 0.0, 0.0))], 0)] == [
        "param3"
    ]
