"""The pilot's summary: what `mavplan plan` prints, and the --json additions."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from mavplan.pipeline import plan_mission
from mavplan.scenario import load_scenario, parse_scenario
from mavplan.summary import NearestObstacle, summarize

MISSIONS = Path(__file__).resolve().parent.parent / "missions"

EMPTY = """
name: empty
vehicle: {frame: hexa, autopilot: ardupilot}
origin: {lat: 47.0, lon: 8.0, alt: 400}
start: {position: [0, 0, 0]}
goal: {position: [300, 0, 30]}
bounds: {min: [-50, -50, 0], max: [400, 50, 100]}
clearance: 5
mission: {end: land}
"""


@pytest.fixture(scope="module")
def paper1():
    planned = plan_mission(load_scenario(MISSIONS / "paper-case-1.yaml"))
    return planned, summarize(planned, ["out/paper-case-1.plan"])


def test_summary_speaks_to_a_pilot_and_keeps_the_stage_table_for_verbose(paper1):
    _, summary = paper1
    text = summary.text()
    for words in (
        "distance",
        "flight time",
        "highest point",
        "m above home",
        "above sea level",
        "nearest obstacle  obstacles[0] (sphere)",
        "battery",
        "Wh of 148 Wh",
        "wrote out/paper-case-1.plan",
    ):
        assert words in text
    assert "rrt" not in text and "astar" not in text and "None" not in text
    verbose = summary.text(verbose=True)
    assert all(f"  {stage} " in verbose for stage in ("rrt", "astar", "bezier", "legs"))


def test_nearest_obstacle_is_the_one_closest_to_the_flown_legs(paper1):
    planned, summary = paper1
    scenario = planned.plan.scenario
    world = scenario.world()
    flown = planned.check.flown_m
    assert summary.nearest.index == 0
    assert summary.nearest.distance_m == pytest.approx(planned.check.min_clearance_m, abs=1e-9)
    assert summary.nearest.distance_m >= scenario.clearance_m
    assert min(world.segments_clearance(flown[:-1], flown[1:])) == pytest.approx(
        summary.nearest.distance_m
    )


def test_highest_point_is_the_highest_written_altitude(paper1):
    planned, summary = paper1
    home = planned.mission.home.alt_amsl_m
    highest = max(item.alt_m for item in planned.mission.items if item.is_global)
    assert summary.highest_alt_m == pytest.approx(highest, abs=1e-3)  # relative frame
    assert summary.highest_alt_amsl_m == pytest.approx(home + highest, abs=1e-3)


def test_waypoints_are_the_written_points_in_both_frames(paper1):
    planned, summary = paper1
    points = summary.as_json()["waypoints"]
    assert points[0]["command"] == "home" and points[0]["z"] == 0
    flown_items = [p for p in points if p["command"] != "home"]
    written = [it for it in planned.mission.items if it.is_global]
    assert [p["lat"] for p in flown_items] == [round(it.lat_deg, 8) for it in written]
    assert [p["alt"] for p in flown_items] == [round(it.alt_m, 3) for it in written]
    for p in points:
        assert p["alt_amsl"] == pytest.approx(p["alt"] + planned.mission.home.alt_amsl_m)
    # x, y, z are the planned ENU points (to the quantisation of the written numbers).
    xyz = np.array([[p["x"], p["y"], p["z"]] for p in flown_items[1:]])
    assert np.allclose(xyz, planned.plan.legs_m, atol=0.02)
    assert [p["seq"] for p in flown_items][:2] == [0, 2]  # PX4: takeoff, (speed), waypoint


def test_json_keeps_the_contract_keys_and_adds_the_estimate(paper1):
    planned, summary = paper1
    obj = json.loads(json.dumps(summary.as_json(), allow_nan=False))
    for key in ("status", "files", "mission_items", "length_m", "min_clearance_m",
                "planning_time_s", "stages"):  # fmt: skip
        assert key in obj
    for stage in ("rrt", "astar", "bezier"):
        assert {"waypoints", "length_m", "time_s"} <= set(obj["stages"][stage])
    est = obj["estimate"]
    assert est["battery_fraction"] == pytest.approx(est["energy_wh"] / est["battery_wh"], abs=1e-3)
    assert est["flight_time_s"] > 0 and est["within_battery"] is True
    assert obj["nearest_obstacle"]["type"] == "sphere" and obj["nearest_obstacle"]["name"] is None
    assert obj["length_m"] == pytest.approx(planned.check.length_m, abs=1e-3)


def test_an_empty_scene_says_so_and_prints_no_none():
    planned = plan_mission(parse_scenario(EMPTY))
    summary = summarize(planned)
    text = summary.text(verbose=True)
    assert "nearest obstacle  none: the scene has no obstacles" in text
    assert "None" not in text and "inf" not in text
    obj = summary.as_json()
    assert obj["nearest_obstacle"] is None and obj["min_clearance_m"] is None
    json.dumps(obj, allow_nan=False)
    # ArduPilot: home is seq 0, so the takeoff is seq 1; the landing point is on the ground.
    assert obj["waypoints"][1]["seq"] == 1
    assert obj["waypoints"][-1]["command"] == "land" and obj["waypoints"][-1]["z"] == 0


def test_sharp_corners_are_explained_in_plain_words(paper1):
    from dataclasses import replace

    planned, _ = paper1
    stages = dict(planned.plan.stages)
    bezier = stages["bezier"]
    for count, words in ((1, "1 corner of the path could not"), (2, "2 corners of the path could")):
        # A Bezier stage that kept the refined legs for `count` pieces (no alpha cleared them).
        stages["bezier"] = replace(bezier, details={**bezier.details, "fallbacks": count})
        text = summarize(replace(planned, plan=replace(planned.plan, stages=stages))).text()
        assert words in text
        assert "Bezier" not in text and "alpha" not in text


def test_a_named_obstacle_is_called_by_its_name():
    named = NearestObstacle(8, "box", "crane", 12.5, ((0, 0, 0), (1, 0, 0)))
    assert named.label == 'obstacles[8] "crane"'
    assert NearestObstacle(3, "cylinder", None, 1.0, ((0, 0, 0), (1, 0, 0))).label == (
        "obstacles[3] (cylinder)"
    )


def test_the_library_re_exports_the_summary_and_the_estimate():
    import mavplan

    assert mavplan.summarize is summarize
    from mavplan.estimate import estimate_mission

    assert mavplan.estimate_mission is estimate_mission


@pytest.mark.parametrize("scene", ["urban-block", "ardupilot-octo-windfarm", "paper-case-2"])
def test_nearest_obstacle_agrees_with_a_brute_force_over_every_obstacle_and_leg(scene):
    from mavplan.geometry import World

    planned = plan_mission(load_scenario(MISSIONS / f"{scene}.yaml"))
    scenario = planned.plan.scenario
    flown = planned.check.flown_m
    brute = [
        World(scenario.bounds, [o], 0.0).segments_clearance(flown[:-1], flown[1:]).min()
        for o in scenario.obstacles
    ]
    nearest = summarize(planned).nearest
    assert nearest.distance_m == pytest.approx(min(brute), abs=1e-9)
    assert brute[nearest.index] == pytest.approx(min(brute), abs=1e-9)


def test_a_landing_on_a_roof_is_not_reported_as_the_path_touching_it():
    planned = plan_mission(load_scenario(MISSIONS / "zurich-delivery.yaml"))
    nearest = summarize(planned).nearest
    # The mission lands on the Kunsthaus roof: its touchdown column touches the roof by design.
    assert nearest.name == "Kunsthaus"
    assert nearest.distance_m >= planned.plan.scenario.clearance_m - 1e-6


def test_verbose_summary_says_how_many_searches_ran_and_fast_says_nothing():
    scenario = load_scenario(MISSIONS / "urban-block.yaml")
    planned = plan_mission(scenario, seed=1, quality="best")
    runs = planned.plan.stages["rrt"].details["searches"]
    assert runs > 1 and f"({runs} searches, the shortest kept)" in summarize(planned).text(True)
    fast = summarize(plan_mission(scenario, seed=1, quality="fast")).text(verbose=True)
    assert "searches" not in fast
