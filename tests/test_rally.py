"""Rally points as each autopilot flies them: the altitude written, the return and its landing.

``docs/airspace.md``, section 9: PX4 takes a rally item's altitude for the
place it lands (and returns ``RTL_RETURN_ALT`` above it); ArduCopter takes it for the least
altitude to return at, then lands on the ground under the point (``RTL_ALT_FINAL`` 0). Both
land on whatever is under the point: the ground or a roof.
"""

from __future__ import annotations

import copy
import json
from pathlib import Path

import pytest
import yaml

from mavplan.cli import main
from mavplan.errors import PlanningError, ScenarioError
from mavplan.mission.airspace import airspace_items
from mavplan.pipeline import (
    check_mission,
    plan_mission,
    rtl_path_m,
    rtl_problems,
    scene_airspace,
)
from mavplan.scenario import parse_scenario_data

HOSPITAL = Path(__file__).resolve().parent.parent / "missions" / "hospital-nofly.yaml"

#: A 40 m building (x 300..360, y -30..30) and an open field; the start 2 m up (a
#: hand launch: home is 2 m above the ground).
BASE = {
    "vehicle": {"frame": "quad", "autopilot": "px4"},
    "origin": {"lat": 47.3769, "lon": 8.5417, "alt": 408.0},
    "start": {"position": [0, 0, 2]},
    "goal": {"position": [700, 0, 30]},
    "bounds": {"min": [-100, -200, 0], "max": [800, 200, 150]},
    "clearance": 10,
    "obstacles": [
        {"type": "box", "name": "hall", "min": [300, -30, 0], "max": [360, 30, 40]},
    ],
    "planner": {"seed": 1, "step": 40},
}


def scene(autopilot: str = "px4", **keys) -> dict:
    data = copy.deepcopy(BASE)
    data["vehicle"]["autopilot"] = autopilot
    for key, value in copy.deepcopy(keys).items():
        if key == "extra_obstacles":
            data["obstacles"] += value
        else:
            data[key] = value
    return data


def refused(data: dict) -> ScenarioError:
    with pytest.raises(ScenarioError) as info:
        parse_scenario_data(data, "scene.yaml")
    return info.value


# ------------------------------------------------------------------- the altitude written


@pytest.mark.parametrize(
    ("autopilot", "field_alt", "roof_alt"),
    # PX4: the surface under the point, above home (the start is 2 m up); ArduPilot: the point's z.
    [("px4", -2.0, 38.0), ("ardupilot", 28.0, 68.0)],
)
def test_the_rally_altitude_written_is_what_each_autopilot_takes_it_for(
    autopilot, field_alt, roof_alt, tmp_path, capsys
):
    rally = [{"position": [100, 100, 30]}, {"position": [330, 0, 70]}]  # a field, the hall's roof
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(scene(autopilot, rally=rally)))
    assert main(["plan", str(path), "-o", str(tmp_path), "--json"]) == 0, capsys.readouterr()
    document = json.loads((tmp_path / "s.plan").read_text())
    assert [p[2] for p in document["rallyPoints"]["points"]] == [field_alt, roof_alt]
    # ... and the items the vehicle gets carry the same (ArduPilot: whole metres).
    s = parse_scenario_data(scene(autopilot, rally=rally), "s.yaml")
    _, items = airspace_items(scene_airspace(s), autopilot)
    assert [item.alt_m for item in items] == [field_alt, roof_alt]
    assert {item.frame for item in items} == {3}  # relative to home


# ------------------------------------------------------------------- the return flown


def test_the_return_to_a_rally_point_climbs_travels_and_lands_as_each_autopilot_does():
    rally = (330.0, 0.0, 70.0)  # above the hall's 40 m roof
    px4 = parse_scenario_data(scene("px4", rally=[{"position": list(rally)}]), "s.yaml")
    # PX4: RTL_RETURN_ALT (30 m, the multicopter default of rc.mc_defaults over the generic
    # 60 m) above the destination, the roof; lands on it.
    assert rtl_path_m(px4, (700, 0, 30), rally).tolist() == [
        [700, 0, 30], [700, 0, 70], [330, 0, 70], [330, 0, 40],
    ]  # fmt: skip
    ardu = parse_scenario_data(scene("ardupilot", rally=[{"position": list(rally)}]), "s.yaml")
    # ArduCopter: the higher of the rally altitude (68 m above home) and RTL_ALT (15 m), then
    # down to what is under the point (RTL_ALT_FINAL 0: land).
    assert rtl_path_m(ardu, (700, 0, 30), rally).tolist() == [
        [700, 0, 30], [700, 0, 70], [330, 0, 70], [330, 0, 40],
    ]  # fmt: skip
    # Neither descends before the return; ArduCopter's RTL_ALT wins over a low rally point.
    assert rtl_path_m(ardu, (700, 0, 30), (100, 100, 12))[1:, 2].tolist() == [30, 30, 0]


def test_a_rally_point_over_a_building_plans_an_rtl_that_lands_on_its_roof():
    data = scene(
        "px4",
        rally=[{"position": [330, 0, 60]}],
        mission={"end": "rtl", "rtl_altitude": 50},
    )
    s = parse_scenario_data(data, "s.yaml")
    result = plan_mission(s)
    assert not check_mission(s, result.mission).problems
    assert result.mission.airspace.rally_points[0].alt_m == 38.0  # the roof above home


def gantry_scene(autopilot: str, **mission) -> dict:
    # A gantry 40..48 m up over the rally point: the point (20 m) and its column below are
    # clear, but the autopilot comes down from its return altitude (60 m) through the gantry.
    return scene(
        autopilot,
        extra_obstacles=[
            {"type": "box", "name": "gantry", "min": [90, 90, 40], "max": [110, 110, 48]}
        ],
        rally=[{"position": [100, 100, 20]}],
        mission={"end": "rtl", "rtl_altitude": 60, **mission},
    )


def test_an_rtl_whose_descent_to_a_rally_point_is_blocked_is_refused():
    # From the goal (700, 0) PX4 returns to the closest of home (700 m) and the rally point
    # (607 m): the rally point.
    s = parse_scenario_data(gantry_scene("px4"), "s.yaml")  # the rally point itself is fine
    with pytest.raises(PlanningError) as info:
        plan_mission(s)
    message = str(info.value)
    assert "the return to rally[0]: the descent and landing at the rally point" in message
    assert 'obstacles[1] "gantry"' in message


def test_ardupilot_returns_home_from_beyond_rally_limit_km_but_the_failsafe_sees_the_gantry():
    # ArduCopter takes a rally point only within RALLY_LIMIT_KM (0.3 km) of the vehicle
    # (AP_Rally.cpp:161-164): from the goal it returns home, and the final return is clear.
    # (The old rule checked the return to every rally point; the sources say this one.)
    s = parse_scenario_data(gantry_scene("ardupilot"), "s.yaml")
    planned = plan_mission(s)
    # Nearer the rally point than home along the route it would return there, down through
    # the gantry: the failsafe check says so, and refuse refuses it.
    assert planned.failsafe is not None and planned.failsafe.unsafe
    assert 'obstacles[1] "gantry"' in planned.failsafe.unsafe[0].label
    with pytest.raises(PlanningError) as info:
        plan_mission(parse_scenario_data(gantry_scene("ardupilot", failsafe="refuse"), "s"))
    assert 'obstacles[1] "gantry"' in str(info.value)


def test_px4_returns_above_the_roof_so_a_low_ceiling_refuses_it_where_ardupilot_passes():
    rally = [{"position": [330, 0, 55]}]
    mission = {"end": "rtl", "rtl_altitude": 60}
    bounds = {"min": [-100, -200, 0], "max": [800, 200, 90]}
    with pytest.raises(PlanningError) as info:
        plan_mission(
            parse_scenario_data(scene("px4", rally=rally, mission=mission, bounds=bounds), "s")
        )
    assert "the return to rally[0]: climbs to z 100, above bounds.max z 90" in str(info.value)
    s = parse_scenario_data(scene("ardupilot", rally=rally, mission=mission, bounds=bounds), "s")
    assert not check_mission(s, plan_mission(s).mission).problems


# ------------------------------------------------------------------- refused at parse time


def test_a_rally_point_whose_landing_column_grazes_a_building_is_refused(tmp_path, capsys):
    # 5 m off the hall's wall: it would land on the ground beside it, within the clearance.
    err = refused(scene(rally=[{"position": [100, 100, 30]}, {"position": [365, 0, 55]}]))
    assert err.key_path == "rally[1].position"
    assert "the landing column below the rally point" in err.problem
    assert 'obstacles[0] "hall"' in err.problem
    # Through the CLI: exit 2, the file named, nothing written.
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(scene(rally=[{"position": [365, 0, 55]}])))
    assert main(["plan", str(path), "-o", str(tmp_path / "out")]) == 2
    assert "s.yaml" in capsys.readouterr().err and not (tmp_path / "out").exists()


def test_a_rally_point_on_a_roof_lands_on_it_but_keeps_clear_of_the_next_building():
    # Over the hall's roof near its edge, with a mast beside it: the roof may be touched, the
    # mast not.
    mast = {"type": "cylinder", "name": "mast", "center": [365, 0], "radius": 1, "z": [0, 45]}
    err = refused(scene(extra_obstacles=[mast], rally=[{"position": [358, 0, 60]}]))
    assert err.key_path == "rally[0].position"
    assert 'onto obstacles[0] "hall"' in err.problem and 'obstacles[1] "mast"' in err.problem
    parse_scenario_data(scene(extra_obstacles=[mast], rally=[{"position": [320, 0, 60]}]), "s")


@pytest.mark.parametrize(
    ("position", "words"),
    [
        ([330, 0, 45], 'within clearance (10 m) of obstacles[0] "hall"'),  # 5 m over the roof
        ([330, 0, 20], "inside or touching obstacles[0]"),
        ([900, 0, 30], "outside bounds: x = 900"),
    ],
)
def test_a_rally_point_inside_or_near_a_building_or_outside_bounds_is_refused(position, words):
    err = refused(scene(rally=[{"position": position}]))
    assert err.key_path == "rally[0].position" and words in err.problem


def test_a_rally_point_outside_the_inclusion_fence_is_refused():
    err = refused(
        scene(geofence={"inclusion": "bounds", "margin": 0}, rally=[{"position": [800, 0, 30]}])
    )
    assert err.key_path == "rally[0].position" and "inclusion" in err.problem


# ------------------------------------------------------------------- the shipped scene


def test_the_shipped_hospital_scene_still_plans_its_rally_points_at_30_m(tmp_path, capsys):
    # ArduPilot: the given z (30 m over a park and a car park) is the altitude written.
    assert main(["plan", str(HOSPITAL), "-o", str(tmp_path), "--json"]) == 0
    document = json.loads((tmp_path / "hospital-nofly.plan").read_text())
    assert [p[2] for p in document["rallyPoints"]["points"]] == [30, 30]
    s = parse_scenario_data(yaml.safe_load(HOSPITAL.read_text()), str(HOSPITAL))
    # The climb and the landing at each rally point are clear (the straight line from the goal
    # crosses the helipad zone: why the scene ends with a landing, not an rtl).
    for rally in s.rally_m:
        problems = rtl_problems(s, s.goal.position_m, to_m=rally)
        assert not [p for p in problems if "straight line" not in p], problems


# ------------------------------------------------------------------- what the summary says


def test_the_summary_and_estimate_say_where_a_px4_returns_to_a_rally_point():
    from mavplan.estimate import estimate_mission
    from mavplan.summary import summarize

    data = scene("px4", rally=[{"position": [330, 0, 60]}], mission={"end": "rtl"})
    data["bounds"]["max"][2] = 150
    s = parse_scenario_data(data, "s.yaml")
    planned = plan_mission(s)
    warning = next(w for w in summarize(planned).warnings if "return altitude" in w)
    assert "(30 m above home; above the surface under a rally point for a return there)" in warning
    notes = estimate_mission(s, planned.mission).notes
    assert any("may return to a rally point nearer than home" in n for n in notes)
    # Without rally points neither says anything about them (at 60 m: PX4's 30 m return
    # home would cross the 40 m hall).
    s = parse_scenario_data(scene("px4", mission={"end": "rtl", "rtl_altitude": 60}), "s.yaml")
    planned = plan_mission(s)
    assert not [w for w in summarize(planned).warnings if "rally" in w]
    assert not [n for n in estimate_mission(s, planned.mission).notes if "rally" in n]


def test_the_summary_warns_when_px4_returns_lower_than_the_given_z():
    from mavplan.summary import summarize

    data = scene("px4", rally=[{"position": [100, 100, 80]}, {"position": [330, 0, 80]}])
    planned = plan_mission(parse_scenario_data(data, "s.yaml"))
    rally = [w for w in summarize(planned).warnings if w.startswith("rally[")]
    # Over the field PX4 comes back at 30 m (RTL_RETURN_ALT, 30 m for multicopters, above the
    # ground), not 80; over the hall at 70 m, also lower than 80.
    assert rally == [
        "rally[0]: PX4 returns to it at z 30 (RTL_RETURN_ALT 30 m above the ground under it), "
        "lower than the given z 80, and lands there",
        "rally[1]: PX4 returns to it at z 70 (RTL_RETURN_ALT 30 m above the roof under it), "
        "lower than the given z 80, and lands there",
    ]
    planned = plan_mission(parse_scenario_data(scene("ardupilot", rally=data["rally"]), "s"))
    assert not [w for w in summarize(planned).warnings if w.startswith("rally[")]
