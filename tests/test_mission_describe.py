"""What a listing says an item means (mavplan.mission.describe): no action reads as a place."""

from __future__ import annotations

import pytest

from mavplan.mission.describe import has_position, item_summary
from mavplan.mission.items import MissionItem

NAN = float("nan")


@pytest.mark.parametrize(
    ("item", "text"),
    [
        (MissionItem(178, 2, (1, 10, -1, 0)), "speed 10 m/s"),
        (MissionItem(178, 2, (0, 12.5, 40, 0)), "speed 12.5 m/s (airspeed), throttle 40 %"),
        (MissionItem(178, 2, (2, 3, -1, 0)), "climb speed 3 m/s"),
        (MissionItem(178, 2, (1, -2, -1, 0)), "speed back to the default"),
        (MissionItem(115, 2, (90, 20, 1, 1)), "turn 90 deg clockwise at 20 deg/s"),
        (MissionItem(211, 2, (0, 1, 0, 0)), "all grippers grab"),
        (MissionItem(93, 2, (-1, 14, 30, 0)), "wait until 14:30:00 UTC"),
        (MissionItem(112, 2, (3, 0, 0, 0)), "next action after 3 s"),
        (MissionItem(177, 2, (2, -1, 0, 0)), "jump to item 2, for ever"),
        (MissionItem(42600, 2, (1, 1, 4.5, 0.5)), "winch 1 pay out 4.5 m at 0.5 m/s"),
        (MissionItem(20, 2, (0, 0, 0, 0)), "return to launch"),
        # A command without a summary of its own shows the params it sets.
        (MissionItem(31000, 2, (7, 0, NAN, 2)), "param1 7, param4 2"),
        (MissionItem(31000, 2, (0, 0, 0, 0)), "no parameters"),
    ],
)
def test_an_action_is_summarised_from_its_params(item, text):
    assert not has_position(item)
    assert item_summary(item) == text


def test_a_position_command_in_the_mission_frame_is_no_position():
    item = MissionItem(16, 2, (0, 0, 0, 0), 0, 0, 0.0)
    assert not has_position(item) and "0.0000000" not in item_summary(item)


def test_a_takeoff_without_a_place_says_where_the_vehicle_is():
    assert item_summary(MissionItem(22, 3, (0, 0, 0, NAN), 0, 0, 20.0)) == (
        "where the vehicle is, alt 20.00"
    )
    assert item_summary(MissionItem(21, 0, (0, 0, 0, NAN), 0, 0, 488.0)) == (
        "where the vehicle is, alt 488.00 AMSL"
    )


def test_an_ardupilot_only_action_and_an_unknown_command_are_no_place():
    # MAV_CMD_DO_SET_RESUME_REPEAT_DIST (215) exists only in ArduPilot's dialect.
    assert item_summary(MissionItem(215, 3, (50, 0, 0, 0), 0, 0, 0.0)) == "param1 50"
    assert item_summary(MissionItem(64000, 3, (1, 0, 0, 0), 0, 0, 0.0)) == "param1 1"
    assert has_position(MissionItem(64000, 3, (0, 0, 0, 0), 473977419, 85455938, 20.0))


def test_a_waypoint_reads_as_before():
    item = MissionItem(16, 3, (0, 0, 0, NAN), -353632610, 1491652300, 46.9575)
    assert item_summary(item) == "-35.3632610 149.1652300 46.96"
