"""mavplan's missions flown on the real autopilots (ArduCopter and PX4 SITL), judged from the
vehicles' own telemetry (sitl_tests/judge.py).

Each flight: the scenario is planned and uploaded with ``python -m mavplan.cli`` as a user
does, downloaded back with ``mavplan download`` and compared with the planned file, flown in
AUTO from the harness link, and judged: stops in order, holds, headings, the release on the
gripper output, land stops, roof landings, the track's clearance (clearance - 0.5 m) and the
end. Findings that belong to another open issue are xfails that name it (flights.Known).
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import pytest

from sitl_tests import flights as F

pytestmark = [pytest.mark.sitl, pytest.mark.slow]

ORIGIN = {"lat": 47.3769, "lon": 8.5417, "alt": 408.0}
AUTOPILOTS = [
    pytest.param("ardupilot", id="ardupilot"),
    pytest.param("px4", id="px4", marks=pytest.mark.xdist_group("px4")),
]
SPEEDUP = {"ardupilot": 5.0, "px4": 4.0}
FRAME = {"ardupilot": "hexa", "px4": "quad"}
#: ArduCopter's gripper on SERVO9 (vehicle-params.md: GRIP_ENABLE, GRIP_TYPE 1 servo,
#: SERVO9_FUNCTION 28 gripper) and continue-after-land (MIS_OPTIONS bit 2), as a user sets up
#: the vehicle for a delivery.
ARDUCOPTER_DELIVERY = {"GRIP_ENABLE": 1, "GRIP_TYPE": 1, "SERVO9_FUNCTION": 28, "MIS_OPTIONS": 4}
GRIPPER_CHANNEL = 9

ARDUCOPTER_STOP_ORDER = (
    "issue 19 (parammission): ArduCopter runs the CONDITION_YAW and DO_GRIPPER after a stop's "
    "waypoint only when it completes, in parallel with the next leg"
)
KNOWN = [
    F.Known("ardupilot", r"held heading", ARDUCOPTER_STOP_ORDER),
    F.Known("ardupilot", r"released .* from the stop", ARDUCOPTER_STOP_ORDER),
    F.Known("ardupilot", r"held .* s, the hold is", ARDUCOPTER_STOP_ORDER),
]


def start(start_sitl, autopilot: str, data: dict[str, Any], **options):
    if autopilot == "ardupilot":
        options.setdefault("frame", data["vehicle"]["frame"])
    return start_sitl(autopilot, F.home_of(data), speedup=SPEEDUP[autopilot], **options)


def urban_block(autopilot: str, seed: int = 1) -> dict[str, Any]:
    tools = str(Path(__file__).resolve().parents[1] / "tools")
    if tools not in sys.path:
        sys.path.insert(0, tools)
    from random_field import random_urban_scenario

    data = random_urban_scenario(60, seed)
    data["name"] = f"urban-60-{autopilot}"
    data["vehicle"] = {"frame": FRAME[autopilot], "autopilot": autopilot, "cruise_speed": 10}
    data["origin"] = dict(ORIGIN)
    data["clearance"] = 5.0
    data["planner"] = {"seed": seed, "step": 30}
    return data


def small_town(autopilot: str, end: str, **mission: Any) -> dict[str, Any]:
    """Out past a tower to a turning point, then east and back: a return that is clear."""
    return {
        "name": f"town-{end}-{autopilot}",
        "vehicle": {"frame": FRAME[autopilot], "autopilot": autopilot, "cruise_speed": 8},
        "origin": dict(ORIGIN),
        "start": {"position": [0, 0, 0]},
        "stops": [{"position": [150, 150, 30]}],
        "goal": {"position": [300, 0, 20]},
        "bounds": {"min": [-40, -80, 0], "max": [340, 200, 80]},
        "clearance": 5,
        "obstacles": [
            {"type": "box", "name": "tower", "min": [60, 50, 0], "max": [90, 80, 60]},
            {"type": "box", "name": "shed", "min": [140, -30, 0], "max": [180, -10, 8]},
        ],
        "planner": {"seed": 1, "step": 25},
        "mission": {"takeoff_altitude": 15, "end": end, "path_tolerance": 2, **mission},
    }


def fly_and_judge(tmp_path: Path, vehicle, data: dict[str, Any], name: str, **spec_options):
    scenario = F.write_scenario(tmp_path / f"{data['name']}.yaml", data)
    plan_file = F.plan(scenario, tmp_path / "out")
    # The harness sets the vehicle up itself (--defaults, parameters): these flights judge what
    # the items fly; upload's set-up check has its own tests (test_params_sitl, test_cli_params).
    F.upload(vehicle, plan_file, "--ignore-params")
    on_board = F.download(vehicle, tmp_path / "on-board.plan")
    import json

    diffs = F.compare_plans(json.loads(plan_file.read_text()), on_board)
    assert not diffs, diffs
    spec = F.flight_spec(scenario, on_board, **spec_options)
    mark = F.fly(vehicle, timeout_s=600.0)
    verdict = F.judge_flight(vehicle, spec, since=max(0, mark - 1))
    F.report(name, vehicle, verdict)
    return verdict


@pytest.mark.parametrize("autopilot", AUTOPILOTS)
def test_a_plain_a_to_b_through_sixty_buildings_keeps_the_clearance_and_lands_at_the_goal(
    start_sitl, tmp_path, autopilot
):
    data = urban_block(autopilot)
    vehicle = start(start_sitl, autopilot, data)
    verdict = fly_and_judge(tmp_path, vehicle, data, "plain A-to-B, 60 prisms")
    F.assert_flight(vehicle, verdict, KNOWN)


def _rally_destination(autopilot: str, goal_xy, rally_xy) -> tuple[float, float]:
    """Where each autopilot's RTL goes from the goal, by its own rule (contract section 6):
    ArduCopter the nearest rally point if nearer than home and within RALLY_LIMIT_KM 0.3 km,
    PX4 the nearest of home and the rally points."""
    import math

    home = (0.0, 0.0)
    d_home = math.dist(goal_xy, home)
    nearest = min(rally_xy, key=lambda p: math.dist(goal_xy, p))
    d_rally = math.dist(goal_xy, nearest)
    if autopilot == "ardupilot":
        use = d_rally < d_home and math.dist(nearest, (0.0, 0.0)) <= 300.0
    else:
        use = d_rally < d_home
    return tuple(nearest) if use else home  # type: ignore[return-value]


@pytest.mark.parametrize("autopilot", AUTOPILOTS)
def test_end_rtl_with_a_rally_point_returns_to_the_autopilots_rally_choice_and_lands(
    start_sitl, tmp_path, autopilot
):
    data = small_town(autopilot, "rtl")
    data["rally"] = [{"position": [250, -50, 25]}]
    vehicle = start(start_sitl, autopilot, data)
    dest = _rally_destination(autopilot, (300.0, 0.0), [(250.0, -50.0)])
    # ArduCopter flies to a rally point at the rally point's altitude (25 m) if above
    # RTL_ALT (15 m); PX4 at RTL_RETURN_ALT (30 m, its multicopter default)
    rtl_alt = 25.0 if autopilot == "ardupilot" else 30.0
    # the autopilot's own return: climb at the goal, straight to the destination, descend
    rtl_path = [(300, 0, 20), (300, 0, max(20.0, rtl_alt)), (dest[0], dest[1], max(20.0, rtl_alt)),
                (dest[0], dest[1], 0.0)]
    verdict = fly_and_judge(
        tmp_path, vehicle, data, "end: rtl with a rally point", end_m=(dest[0], dest[1], 0.0),
        rtl_path_m=rtl_path,
    )
    F.assert_flight(vehicle, verdict, KNOWN)


@pytest.mark.parametrize("autopilot", AUTOPILOTS)
def test_end_return_flies_the_planned_way_home_and_lands_there(start_sitl, tmp_path, autopilot):
    data = small_town(autopilot, "return")
    vehicle = start(start_sitl, autopilot, data)
    verdict = fly_and_judge(tmp_path, vehicle, data, "end: return")
    F.assert_flight(vehicle, verdict, KNOWN)


def delivery(autopilot: str) -> dict[str, Any]:
    """A parcel round: a hover stop with heading and release, a landing stop on a clinic's roof
    (ArduCopter: PX4 v1.15 cannot take off again within one mission), the goal on a roof, an
    inclusion fence round the volume and a rally point."""
    stops: list[dict[str, Any]] = [
        {"position": [120, 60, 25], "hold": 5, "heading": 180, "action": "release"},
    ]
    if autopilot == "ardupilot":
        stops.append({"position": [220, 160, 18], "land": True, "hold": 5})
    return {
        "name": f"delivery-{autopilot}",
        "vehicle": {"frame": FRAME[autopilot], "autopilot": autopilot, "cruise_speed": 8},
        "origin": dict(ORIGIN),
        "start": {"position": [0, 0, 0]},
        "stops": stops,
        "goal": {"position": [330, 40, 12], "heading": 90},
        "bounds": {"min": [-40, -60, 0], "max": [380, 240, 80]},
        "clearance": 5,
        "obstacles": [
            {"type": "prism", "name": "office block",
             "polygon": [[50, 90], [100, 90], [100, 140], [50, 140]], "z": [0, 34]},
            {"type": "prism", "name": "clinic",
             "polygon": [[190, 130], [250, 130], [250, 200], [215, 200], [215, 175], [190, 175]],
             "z": [0, 18]},
            {"type": "box", "name": "depot", "min": [310, 20, 0], "max": [350, 60, 12]},
            {"type": "cylinder", "name": "chimney", "center": [280, 110], "radius": 3, "z": [0, 45]},
        ],
        "geofence": {"inclusion": "bounds", "margin": 10},
        "rally": [{"position": [20, 200, 30]}],
        "planner": {"seed": 2, "step": 25},
        "mission": {"takeoff_altitude": 15, "end": "land", "path_tolerance": 2},
    }


@pytest.mark.parametrize("autopilot", AUTOPILOTS)
def test_a_delivery_with_hold_heading_release_land_stop_and_roof_landing_flies_as_written(
    start_sitl, tmp_path, autopilot
):
    data = delivery(autopilot)
    if autopilot == "ardupilot":
        vehicle = start(start_sitl, autopilot, data, defaults=ARDUCOPTER_DELIVERY)
        gripper = GRIPPER_CHANNEL
    else:
        vehicle = start(start_sitl, autopilot, data)
        gripper = None  # the SIH quadrotor has no gripper output to watch
    verdict = fly_and_judge(tmp_path, vehicle, data, "delivery", gripper_channel=gripper)
    F.assert_flight(vehicle, verdict, KNOWN)


@pytest.mark.xdist_group("px4")
def test_a_land_stop_on_px4_is_not_flown_in_one_mission():
    pytest.skip(
        "PX4 v1.15 cannot take off again within one mission (its feasibility check rejects a "
        "NAV_TAKEOFF after a position item: 'takeoff not first waypoint item', contract "
        "section 6); the land: true stop of the delivery is flown on ArduCopter only, and "
        "PX4's split missions (mission.split_at_landings) belong to issue 19"
    )
