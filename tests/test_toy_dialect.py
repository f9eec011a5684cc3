"""Adding an autopilot is one dialect module and one registry entry (``docs/design.md``,
"Dialects"): a made-up third autopilot, registered here and nowhere else, plans, writes and
reads back a mission with fence and rally points, and gets its own answers everywhere."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from mavplan.dialects import (
    AirspaceRules,
    Dialect,
    FlightDefaults,
    dialect_for,
    register_dialect,
    unregister_dialect,
)
from mavplan.dialects.base import FENCE, MISSION, RALLY, M

MISSIONS = Path(__file__).resolve().parent.parent / "missions"


class Toy(Dialect):
    """The whole of the toy autopilot: what would be ``mavplan/dialects/toy.py``."""

    name = "toy"
    display_name = "ToyPilot"
    mav_autopilot = M.MAV_AUTOPILOT_PPZ  # a number neither PX4 nor ArduPilot uses
    home_in_mission = True
    atomic_upload = False
    flies_spline_waypoints = False
    default_mission_speed_m_s = 6.0
    waypoint_yaw_param = False
    rtl_altitude_m = 25.0
    capacity = {MISSION: 500, FENCE: 40, RALLY: 10}
    airspace = AirspaceRules(
        "toy",
        max_polygon_vertices=100,
        rally_frames=frozenset({M.MAV_FRAME_GLOBAL_RELATIVE_ALT}),
        rally_alt_whole_m=False,
        typical_max_fence_items=capacity[FENCE],
        typical_max_rally_points=capacity[RALLY],
    )
    flight_defaults = FlightDefaults("toy", 2.0, 1.0, 2.0, 0.5, 8.0, 8.0, 2.0, 1.0, 25.0)


@pytest.fixture
def toy():
    dialect = register_dialect(Toy())  # the one registry entry
    yield dialect
    unregister_dialect(dialect)


def toy_scenario(name: str):
    from mavplan.scenario import parse_scenario_data

    path = MISSIONS / f"{name}.yaml"
    data = yaml.safe_load(path.read_text())
    data["vehicle"]["autopilot"] = "toy"
    return parse_scenario_data(data, str(path), base_dir=MISSIONS)


def test_a_toy_autopilot_plans_writes_and_reads_back_a_mission_with_fence_and_rally(
    toy, tmp_path
):
    from mavplan.estimate import estimate_mission
    from mavplan.mission.compare import compare_items
    from mavplan.mission.files import read_mission_file, write_mission_files
    from mavplan.pipeline import plan_mission
    from mavplan.summary import summarize

    scenario = toy_scenario("hospital-nofly")
    assert scenario.rally_m and scenario.no_fly
    planned = plan_mission(scenario, seed=1)
    mission = planned.mission
    assert planned.check.ok
    assert mission.autopilot == toy.mav_autopilot
    assert dialect_for(mission.autopilot) is toy
    # Its own answers: home as seq 0, CONDITION_YAW for headings, rally items at the point's z.
    link_items = mission.link_items()
    assert link_items[0].command == M.MAV_CMD_NAV_WAYPOINT and len(link_items) == len(
        mission.items
    ) + 1
    assert not mission.airspace.is_empty and len(mission.airspace.rally_points) == len(
        scenario.rally_m
    )

    plan_path, waypoints_path = write_mission_files(mission, tmp_path, "toy")
    back = read_mission_file(plan_path)
    assert back == mission  # the .plan carries the firmware, the items, fence and rally
    assert back.airspace == mission.airspace
    from_waypoints = read_mission_file(waypoints_path, autopilot="toy", vehicle_type="quad")
    assert compare_items(mission.link_items(), from_waypoints.link_items(), toy) == []

    estimate = estimate_mission(scenario, mission)
    assert estimate.flight_time_s > 0
    text = summarize(planned, [plan_path, waypoints_path], estimate).text()
    assert "ToyPilot" in text


def test_the_toy_is_known_to_scenarios_only_while_registered(toy):
    from mavplan.errors import ScenarioError

    assert toy_scenario("paper-case-1").vehicle.autopilot == "toy"
    unregister_dialect(toy)
    with pytest.raises(ScenarioError, match="autopilot"):
        toy_scenario("paper-case-1")
    register_dialect(toy)
