"""Real jobs (docs/scenario-format.md, "Real jobs"): named obstacles, geodetic points, stops,
rooftop landings, GeoJSON obstacles, planned returns; through the API and the command line."""

from __future__ import annotations

import dataclasses
import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mavplan import geometry
from mavplan.cli import main
from mavplan.errors import ScenarioError
from mavplan.pipeline import check_mission, plan_mission
from mavplan.scenario import load_scenario, parse_scenario

WALL = """
name: wall
vehicle: {frame: quad, autopilot: px4}
origin: {lat: 47.37, lon: 8.54, alt: 410}
start: {position: [0, 0, 0], heading: 90}
goal: {position: [300, 0, 20], heading: 90}
bounds: {min: [-50, -150, 0], max: [350, 150, 100]}
clearance: 5
obstacles:
  - {type: box, name: wall, min: [140, -60, 0], max: [160, 60, 100]}
planner: {seed: 4, step: 20}
mission: {takeoff_altitude: 15, end: land, path_tolerance: 2}
"""


def run(argv, capsys):
    status = main(argv)
    captured = capsys.readouterr()
    return status, captured.out, captured.err


def refusal(text: str, source: str = "job.yaml") -> str:
    with pytest.raises(ScenarioError) as caught:
        parse_scenario(text, source)
    assert caught.value.exit_status == 2
    return str(caught.value)


# ------------------------------------------------------------------ named obstacles


def test_every_obstacle_type_takes_a_name_and_the_geometry_keeps_it():
    text = WALL.replace(
        "obstacles:\n",
        "obstacles:\n"
        "  - {type: cylinder, name: crane, center: [100, 100], radius: 5, z: [0, 60]}\n"
        "  - {type: sphere, name: balloon, center: [250, -100, 60], radius: 10}\n"
        "  - {type: prism, name: shed, polygon: [[200, 80], [220, 80], [210, 100]], z: [0, 8]}\n"
        "  - {type: box, min: [-40, 100, 0], max: [-30, 110, 5]}\n",
    )
    sc = parse_scenario(text, "job.yaml")
    assert [o.name for o in sc.obstacles] == ["crane", "balloon", "shed", None, "wall"]
    assert sc.obstacle_label(0) == 'obstacles[0] "crane" (cylinder)'
    assert sc.obstacle_label(3) == "obstacles[3] (box)"
    # What `--json`'s nearest_obstacle reads, for every shape, named or not.
    assert getattr(geometry.Sphere((0, 0, 0), 1.0), "name", "missing") is None


def test_a_start_too_close_to_a_named_obstacle_names_it():
    text = WALL.replace(
        "start: {position: [0, 0, 0], heading: 90}", "start: {position: [137, 0, 0]}"
    )
    message = refusal(text)
    assert 'start.position: within clearance (5 m) of obstacles[0] "wall" (box)' in message


def test_a_blocked_takeoff_column_says_which_obstacle_blocks_it():
    text = WALL.replace(
        "obstacles:\n",
        "obstacles:\n  - {type: box, name: canopy, min: [-10, -10, 8], max: [10, 10, 9]}\n",
    )
    message = refusal(text)
    assert "mission.takeoff_altitude" in message
    assert 'passes through obstacles[0] "canopy" (box)' in message


@pytest.mark.parametrize(
    ("name", "problem"),
    [("''", "must not be empty"), ("3", "must be a string, got"), ('"a\\tb"', "control")],
)
def test_a_bad_obstacle_name_is_refused_with_its_key_path(name, problem):
    message = refusal(WALL.replace("name: wall,", f"name: {name},"))
    assert "job.yaml: obstacles[0].name: " in message and problem in message


def test_the_mission_check_names_the_obstacle_a_leg_comes_close_to():
    planned = plan_mission(parse_scenario(WALL, "wall.yaml"))
    blocked = parse_scenario(
        WALL.replace(
            "obstacles:\n",
            "obstacles:\n  - {type: box, name: new crane, min: [-5, -5, 12], max: [5, 5, 40]}\n",
        ).replace("takeoff_altitude: 15", "takeoff_altitude: 5"),
        "wall.yaml",
    )
    blocked = dataclasses.replace(blocked, mission=planned.plan.scenario.mission)
    check = check_mission(blocked, planned.mission)
    assert any('obstacles[0] "new crane" (box)' in p for p in check.problems), check.problems


def test_cli_names_the_obstacle_in_a_refusal(tmp_path, capsys):
    path = tmp_path / "job.yaml"
    path.write_text(
        WALL.replace(
            "goal: {position: [300, 0, 20], heading: 90}", "goal: {position: [162, 0, 20]}"
        )
    )
    status, out, _ = run(["plan", str(path), "-o", str(tmp_path / "out"), "--json"], capsys)
    assert status == 2
    summary = json.loads(out)
    assert summary["status"] == "invalid_input"
    assert 'goal.position: within clearance (5 m) of obstacles[0] "wall" (box)' in summary["error"]
    assert not (tmp_path / "out").exists()


# ------------------------------------------------------------------ geodetic points


def _geo(x: float, y: float) -> tuple[float, float]:
    from mavplan.geodesy import LocalFrame

    lat, lon, _ = LocalFrame(47.37, 8.54, 410.0).to_geodetic([[x, y, 0.0]])
    return float(lat[0]), float(lon[0])


def test_start_and_goal_in_lat_lon_alt_are_the_same_points_as_in_metres():
    lat, lon = _geo(300.0, 0.0)
    text = WALL.replace(
        "goal: {position: [300, 0, 20], heading: 90}",
        f"goal: {{lat: {lat!r}, lon: {lon!r}, alt: 20, heading: 90}}",
    ).replace("start: {position: [0, 0, 0], heading: 90}", "start: {lat: 47.37, lon: 8.54, alt: 0}")
    sc = parse_scenario(text, "job.yaml")
    assert np.allclose(sc.goal.position_m, (300.0, 0.0, 20.0), atol=1e-6)
    assert sc.goal.position_m[2] == 20.0  # alt is z, metres above the origin, exactly
    assert np.allclose(sc.start.position_m, (0.0, 0.0, 0.0), atol=1e-6)


@pytest.mark.parametrize(
    ("point", "key_path", "problem"),
    [
        (
            "{position: [300, 0, 20], lat: 47.37}",
            "goal.lat",
            "give either position [x, y, z] or lat, lon and alt, not both",
        ),
        ("{lat: 47.37, alt: 20}", "goal.lon", "is required with lat"),
        ("{lon: 8.54, alt: 20}", "goal.lat", "is required with lon"),
        ("{lat: 47.37, lon: 8.54}", "goal.alt", "is required with lat and lon"),
        ("{alt: 20}", "goal.alt", "goes with lat and lon"),
        ("{lat: 91, lon: 8.54, alt: 20}", "goal.lat", "must be"),
        ("{heading: 90}", "goal.position", "is required (or lat, lon and alt)"),
        ("{lat: 48.5, lon: 8.54, alt: 20}", "goal", "points must be within"),
    ],
)
def test_a_bad_point_is_refused_with_its_key_path(point, key_path, problem):
    message = refusal(WALL.replace("goal: {position: [300, 0, 20], heading: 90}", f"goal: {point}"))
    assert f"job.yaml: {key_path}: " in message and problem in message, message


def test_a_geodetic_goal_inside_an_obstacle_is_refused_naming_the_goal():
    lat, lon = _geo(150.0, 0.0)
    message = refusal(
        WALL.replace(
            "goal: {position: [300, 0, 20], heading: 90}",
            f"goal: {{lat: {lat!r}, lon: {lon!r}, alt: 20}}",
        )
    )
    assert 'job.yaml: goal: inside or touching obstacles[0] "wall" (box)' in message


def test_cli_plans_a_goal_given_in_lat_lon_and_writes_it_there(tmp_path, capsys):
    from mavplan.mission.files import read_mission_file

    lat, lon = _geo(300.0, 0.0)
    path = tmp_path / "job.yaml"
    path.write_text(
        WALL.replace(
            "goal: {position: [300, 0, 20], heading: 90}",
            f"goal: {{lat: {lat!r}, lon: {lon!r}, alt: 20}}",
        ).replace("end: land, ", "")
    )
    status, out, _ = run(["plan", str(path), "-o", str(tmp_path), "--json"], capsys)
    assert status == 0, out
    mission = read_mission_file(tmp_path / "wall.plan")
    last = [i for i in mission.items if i.is_global][-1]
    assert abs(last.lat_deg - lat) < 1e-7 and abs(last.lon_deg - lon) < 1e-7
    assert last.alt_m == 20.0  # relative to the start at z 0


# ------------------------------------------------------------------ stops

STOPS = WALL.replace(
    "mission: {takeoff_altitude: 15, end: land, path_tolerance: 2}",
    """stops:
  - {position: [80, 80, 30], hold: 10, action: release, heading: 180}
  - {position: [250, -80, 12], land: true, hold: 5}
  - {position: [220, 100, 40]}
mission: {takeoff_altitude: 15, end: land, path_tolerance: 2, split_at_landings: true}""",
).replace(
    "obstacles:\n",
    "obstacles:\n  - {type: box, name: depot roof, min: [240, -90, 0], max: [260, -70, 12]}\n",
)


def positioned(mission):
    return [i for i in mission.items if i.is_global]


def commands(mission):
    return [i.command for i in mission.items]


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_stops_are_flown_in_order_each_within_1_m_with_hold_yaw_release_and_landing(autopilot):
    from pymavlink.dialects.v20 import common as mavlink

    sc = parse_scenario(STOPS.replace("autopilot: px4", f"autopilot: {autopilot}"), "stops.yaml")
    planned = plan_mission(sc)
    assert planned.check.ok, planned.check.problems
    flown = planned.check.flown_m
    # Each stop is a flown vertex within 1 m, in order.
    hits = [int(np.argmin(np.linalg.norm(flown - s.position_m, axis=1))) for s in sc.stops]
    assert hits == sorted(hits) and len(set(hits)) == 3
    for stop, hit in zip(sc.stops, hits, strict=True):
        if not stop.land:
            assert np.linalg.norm(flown[hit] - stop.position_m) <= 1.0
    items = list(planned.mission.items)
    cmds = commands(planned.mission)
    if autopilot == "px4":
        # Stop 0: the waypoint holds 10 s facing south (PX4 turns before its hold ends), then
        # the gripper opens (PX4 waits there for MIS_PD_TO).
        wp0 = next(
            i
            for i, it in enumerate(items)
            if it.command == mavlink.MAV_CMD_NAV_WAYPOINT and it.params[0] == 10.0
        )
        assert items[wp0].params[3] == 180.0 and cmds[wp0 + 1] == mavlink.MAV_CMD_DO_GRIPPER
    else:
        # ArduCopter runs what follows a waypoint as the next leg starts: the stop is reached
        # (no hold), turns while a second waypoint at the same point holds 10 s + the turn,
        # releases, and holds once more before it leaves.
        yaw = cmds.index(mavlink.MAV_CMD_CONDITION_YAW)
        assert cmds[yaw - 1 : yaw + 4] == [
            mavlink.MAV_CMD_NAV_WAYPOINT,
            mavlink.MAV_CMD_CONDITION_YAW,
            mavlink.MAV_CMD_NAV_WAYPOINT,
            mavlink.MAV_CMD_DO_GRIPPER,
            mavlink.MAV_CMD_NAV_WAYPOINT,
        ]
        reach, turn, hold, _, leave = items[yaw - 1 : yaw + 4]
        assert (reach.params[0], hold.params[0], leave.params[0]) == (0.0, 15.0, 2.0)
        assert turn.params[:2] == (180.0, 45.0)
        assert {(w.lat_e7, w.lon_e7, w.alt_m) for w in (reach, hold, leave)} == {
            (reach.lat_e7, reach.lon_e7, reach.alt_m)
        }
    gripper = items[cmds.index(mavlink.MAV_CMD_DO_GRIPPER)]
    assert gripper.params[:2] == (1.0, float(mavlink.GRIPPER_ACTION_RELEASE))
    # Stop 1 holds 5 s at the approach point 5 m above the roof (z 12), lands on it and takes
    # off again 15 m above it, at once (nothing waits on the ground).
    land = cmds.index(mavlink.MAV_CMD_NAV_LAND)
    approach = items[land - 1]
    assert approach.command == mavlink.MAV_CMD_NAV_WAYPOINT and approach.params[0] == 5.0
    assert approach.alt_m == pytest.approx(17.0, abs=1e-3)
    assert (approach.lat_e7, approach.lon_e7) == (items[land].lat_e7, items[land].lon_e7)
    assert cmds[land + 1] == mavlink.MAV_CMD_NAV_TAKEOFF
    assert mavlink.MAV_CMD_NAV_DELAY not in cmds
    takeoff = items[land + 1]
    assert (takeoff.lat_e7, takeoff.lon_e7) == (items[land].lat_e7, items[land].lon_e7)
    assert takeoff.alt_m == pytest.approx(27.0, abs=1e-3)  # relative to the start at z 0
    assert items[land].alt_m == pytest.approx(12.0, abs=1e-3)  # the roof
    # The mission still ends with the landing at the goal.
    assert cmds[-1] == mavlink.MAV_CMD_NAV_LAND
    assert cmds.count(mavlink.MAV_CMD_NAV_TAKEOFF) == 2


def test_the_mission_check_finds_a_stop_that_is_skipped():
    sc = parse_scenario(STOPS, "stops.yaml")
    planned = plan_mission(sc)
    moved = dataclasses.replace(
        sc, stops=(dataclasses.replace(sc.stops[0], position_m=(60.0, 80.0, 30.0)), *sc.stops[1:])
    )
    problems = check_mission(moved, planned.mission).problems
    assert any(
        p.startswith("stops[0] [60.0, 80.0, 30.0] is not passed within 1 m") for p in problems
    )
    swapped = dataclasses.replace(sc, stops=(sc.stops[2], sc.stops[0]))
    problems = check_mission(swapped, planned.mission).problems
    assert any("stops[1]" in p and "after stops[0]" in p for p in problems), problems


@pytest.mark.parametrize(
    ("stop", "key_path", "problem"),
    [
        ("{position: [150, 0, 30]}", "stops[0].position", 'inside or touching obstacles[0] "wall"'),
        (
            "{position: [137, 0, 30]}",
            "stops[0].position",
            'within clearance (5 m) of obstacles[0] "wall"',
        ),
        ("{position: [400, 0, 30]}", "stops[0].position", "outside bounds: x = 400"),
        ("{position: [0, 0, 0.5]}", "stops[0]", "from start; nothing to plan"),
        ("{position: [80, 80, 30], hold: -1}", "stops[0].hold", "must be >= 0"),
        ("{position: [80, 80, 30], action: drop}", "stops[0].action", "unknown stop action 'drop'"),
        ("{position: [80, 80, 30], land: 1}", "stops[0].land", "must be true or false"),
        ("{position: [80, 80, 30], lat: 47.37}", "stops[0].lat", "not both"),
        ("{lat: 47.37, alt: 30}", "stops[0].lon", "is required with lat"),
        ("{position: [80, 80, 30], colour: red}", "stops[0].colour", "unknown key 'colour'"),
    ],
)
def test_a_bad_stop_is_refused_with_its_key_path(stop, key_path, problem):
    text = WALL.replace("mission:", f"stops:\n  - {stop}\nmission:")
    message = refusal(text)
    assert f"job.yaml: {key_path}: " in message and problem in message, message


def test_a_landing_stop_beside_a_building_names_what_blocks_its_column():
    text = WALL.replace("mission:", "stops:\n  - {position: [170, 0, 30], land: true}\nmission:")
    text = text.replace(
        "obstacles:\n",
        "obstacles:\n  - {type: box, name: kiosk, min: [172, -5, 0], max: [180, 5, 10]}\n",
    )
    message = refusal(text)
    assert "stops[0].land: the landing column below stops[0] (z 0 to 30 m) passes" in message
    assert 'obstacles[0] "kiosk" (box): 2 m away' in message


def test_stops_through_the_cli_and_the_json_summary(tmp_path, capsys):
    path = tmp_path / "stops.yaml"
    path.write_text(STOPS)
    status, out, _ = run(["plan", str(path), "-o", str(tmp_path), "--json"], capsys)
    assert status == 0, out
    summary = json.loads(out)
    assert summary["stages"]["rrt"]["legs"] == 4
    assert summary["min_clearance_m"] > 0
    # PX4 cannot take off within a mission: one mission per landing (split_at_landings).
    assert not (tmp_path / "wall.waypoints").exists() and summary["mission_parts"] == 2
    parts = [tmp_path / f"wall.{k}.waypoints" for k in (1, 2)]
    assert [p.name for p in parts] == [Path(f).name for f in summary["files"] if "waypoints" in f]
    # holds (param1 10 s; 5 s above the roof), release (211), land, and the second mission
    # takes off from the roof.
    first, second = (
        [line.split("\t") for line in p.read_text().splitlines()[1:]] for p in parts
    )
    commands = [int(r[3]) for r in first]
    assert commands.count(211) == 1 and commands[-1] == 21 and commands.count(22) == 1
    assert float(first[commands.index(21) - 1][4]) == 5.0
    assert any(int(r[3]) == 16 and float(r[4]) == 10.0 for r in first)
    assert [int(r[3]) for r in second][1:3] == [22, 178]  # home, takeoff, speed
    assert [int(r[3]) for r in second][-1] == 21


# ------------------------------------------------------------------ rooftop landings

ROOF = WALL.replace(
    "goal: {position: [300, 0, 20], heading: 90}", "goal: {position: [300, 0, 30], heading: 90}"
).replace(
    "obstacles:\n",
    "obstacles:\n  - {type: prism, name: tower, polygon: [[290, -10], [310, -10], [310, 10], [290, 10]], z: [0, 30]}\n",
)


def test_a_goal_on_a_roof_lands_on_it_from_the_approach_point_above():
    from pymavlink.dialects.v20 import common as mavlink

    planned = plan_mission(parse_scenario(ROOF, "roof.yaml"))
    assert planned.check.ok, planned.check.problems
    flown = planned.check.flown_m
    # ... -> the approach point 5 m above the roof (z 30) -> the roof.
    assert np.allclose(flown[-2], [300, 0, 35], atol=0.01)
    assert np.allclose(flown[-1], [300, 0, 30], atol=0.01)
    # The path keeps the clearance from the roof up to the column: no leg but the column
    # comes below 35 m over the tower.
    assert flown[:-2, 2].min() >= 0 and flown[-3, 2] >= 35 - 1e-3
    land = planned.mission.items[-1]
    assert land.command == mavlink.MAV_CMD_NAV_LAND and land.alt_m == pytest.approx(30.0)


def test_a_roof_goal_with_another_building_beside_the_column_names_it():
    text = ROOF.replace(
        "obstacles:\n",
        "obstacles:\n  - {type: box, name: antenna, min: [302, -1, 30], max: [303, 1, 50]}\n",
    )
    message = refusal(text)
    assert 'goal.position: within clearance (5 m) of obstacles[0] "antenna" (box)' in message


def test_a_goal_above_the_roof_higher_than_the_clearance_is_flown_to_then_landed():
    planned = plan_mission(
        parse_scenario(ROOF.replace("[300, 0, 30]", "[300, 0, 60]"), "roof.yaml")
    )
    assert planned.check.ok, planned.check.problems
    assert np.allclose(
        planned.check.flown_m[-3:], [[300, 0, 60], [300, 0, 35], [300, 0, 30]], atol=0.01
    )


def test_the_mission_check_allows_the_column_close_to_its_roof_only():
    sc = parse_scenario(ROOF, "roof.yaml")
    planned = plan_mission(sc)
    # The same mission checked against the scene with a shed beside the tower: the column
    # stands on the tower (allowed) but passes 0.5 m from the shed (not allowed).
    shed = geometry.Box((300.5, -5, 0), (305, 5, 28), name="shed")
    check = check_mission(dataclasses.replace(sc, obstacles=(shed, *sc.obstacles)), planned.mission)
    assert any('"shed"' in p for p in check.problems), check.problems


@pytest.mark.parametrize(
    ("scene", "autopilot"),
    # STOPS on PX4 is written in two parts (split_at_landings): see
    # test_a_px4_landing_stop_is_written_as_two_missions_the_second_taking_off_from_the_roof.
    [("STOPS", "ardupilot"), ("ROOF", "px4"), ("ROOF", "ardupilot")],
)
def test_the_written_files_pass_the_independent_check(scene, autopilot, tmp_path, capsys):
    from tests.independent_check import check_files

    path = tmp_path / "job.yaml"
    text = globals()[scene].replace("autopilot: px4", f"autopilot: {autopilot}")
    path.write_text(text.replace(", split_at_landings: true", ""))  # ArduCopter: one mission
    status, out, _ = run(["plan", str(path), "-o", str(tmp_path), "--json"], capsys)
    assert status == 0, out
    report = check_files(path, tmp_path / "wall.plan", tmp_path / "wall.waypoints")
    assert report.problems == []
    assert report.min_clearance_lower_bound_m >= 5.0 - 1e-9


# ------------------------------------------------------------------ GeoJSON obstacles

MISSIONS = Path(__file__).resolve().parent.parent / "missions"


def _town_tool():
    spec = importlib.util.spec_from_file_location(
        "make_zurich_town", MISSIONS.parent / "tools" / "make_zurich_town.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_zurich_town_loads_as_prisms_and_cylinders_with_names_and_heights():
    sc = load_scenario(MISSIONS / "zurich-delivery.yaml")
    by_name = {}
    for o in sc.obstacles:
        by_name.setdefault(o.name, []).append(o)
    tool = _town_tool()
    assert len(tool.BUILDINGS) + 1 >= 20  # 20+ buildings (one in two parts)
    assert len(sc.obstacles) == len(tool.BUILDINGS) + 2 + 3
    assert len(by_name["Neumarkt Galerie"]) == 2  # a MultiPolygon: one prism per part
    assert by_name["Schauspielhaus"][0].z_max_m == 20.5  # "20.5"
    assert by_name["Kantonsschule"][0].z_max_m == 18.0  # "18 m"
    assert by_name["Rämistrasse 10"][0].z_max_m == 15.0  # 5 building:levels x 3 m
    pfauen = by_name["Pfauen Passage"][0]
    assert (pfauen.z_min_m, pfauen.z_max_m) == (8.0, 14.0)  # min_height
    helipad = by_name["Spital Helipad Zone"][0]
    assert isinstance(helipad, geometry.Cylinder) and helipad.radius_m == 60.0
    # The courtyard is filled: its middle is inside the block.
    assert by_name["Hottingerhof"][0].point_distance((670, 275, 10)) == 0.0
    # The L's notch is not.
    assert by_name["Kunsthaus"][0].point_distance((610, 470, 10)) > 10.0
    # The address Point (no radius) is skipped, counted in one warning (contract section 12).
    assert any("1 feature that is not an area skipped (Points without a radius: 1)" in w for w in sc.warnings)
    assert sc.obstacle_label(0) == (
        'obstacles[0] (zurich-town.geojson) features[0] "Kunsthaus" (prism)'
    )


def test_a_plan_from_the_geojson_equals_the_plan_from_the_same_obstacles_in_metres(tmp_path):
    tool = _town_tool()
    geo = load_scenario(MISSIONS / "zurich-delivery.yaml")
    lines = []
    for name, outer, _holes, props in tool.BUILDINGS:
        base = float(props.get("min_height", 0))
        top = props.get("height")
        top = (
            float(str(top).removesuffix("m"))
            if top is not None
            else 3.0 * float(props["building:levels"])
        )
        lines.append(
            f"  - {{type: prism, name: {json.dumps(name)}, polygon: {json.dumps(outer)}, z: [{base}, {top}]}}"
        )
    name, parts, props = tool.MULTI
    for part in parts:
        lines.append(f"  - {{type: prism, polygon: {json.dumps(part)}, z: [0, {props['height']}]}}")
    for _name, (x, y), props in tool.POINTS:
        if "radius" in props:
            lines.append(
                f"  - {{type: cylinder, center: [{x}, {y}], radius: {props['radius']}, z: [0, {props['height']}]}}"
            )
    text = (MISSIONS / "zurich-delivery.yaml").read_text()
    text = text.replace("  - {type: geojson, file: zurich-town.geojson}", "\n".join(lines))
    metric = parse_scenario(text, str(tmp_path / "metric.yaml"))
    assert len(metric.obstacles) == len(geo.obstacles)
    for a, b in zip(geo.obstacles, metric.obstacles, strict=True):
        assert np.allclose(a.aabb_min_m, b.aabb_min_m, atol=2e-3)  # 1e-8 degrees in the file
    planned_geo, planned_metric = plan_mission(geo), plan_mission(metric)
    assert planned_geo.check.ok and planned_metric.check.ok
    assert planned_geo.plan.legs_m.shape == planned_metric.plan.legs_m.shape
    assert np.allclose(planned_geo.plan.legs_m, planned_metric.plan.legs_m, atol=0.01)


def _geojson_scene(tmp_path, features, **keys) -> str:
    (tmp_path / "town.geojson").write_text(
        features
        if isinstance(features, str)
        else json.dumps({"type": "FeatureCollection", "features": features})
    )
    extra = "".join(f", {k}: {v}" for k, v in keys.items())
    text = WALL.replace(
        "obstacles:\n", f"obstacles:\n  - {{type: geojson, file: town.geojson{extra}}}\n"
    )
    path = tmp_path / "job.yaml"
    path.write_text(text)
    return str(path)


def _square(lon=8.5410, lat=47.3710, d=0.0001, close=True):
    ring = [[lon, lat], [lon + d, lat], [lon + d, lat + d], [lon, lat + d]]
    return [*ring, ring[0]] if close else ring


def _feature(geometry_, **props):
    return {"type": "Feature", "properties": {"name": "Haus Sonne", **props}, "geometry": geometry_}


@pytest.mark.parametrize(
    ("features", "where", "problem"),
    [
        ("{not json", "line 1, column 2", "is not JSON"),
        ('{"type": "Feature"}', "type", "must be a FeatureCollection"),
        (
            [_feature({"type": "Polygon", "coordinates": [_square()[:3]]}, height=10)],
            'features[0] "Haus Sonne".geometry.coordinates[0]',
            "at least 4 positions, got 3",
        ),
        (
            [_feature({"type": "Polygon", "coordinates": [_square(close=False)]}, height=10)],
            'features[0] "Haus Sonne".geometry.coordinates[0]',
            "is not closed",
        ),
        (
            [_feature({"type": "Polygon", "coordinates": [_square(lat=91)]}, height=10)],
            'features[0] "Haus Sonne".geometry.coordinates[0][0]',
            "outside [-180, 180] x [-90, 90]",
        ),
        (
            [_feature({"type": "Polygon", "coordinates": [_square()]})],
            'features[0] "Haus Sonne"',
            "has no usable height",
        ),
        (
            [_feature({"type": "Polygon", "coordinates": [_square()]}, height="tall")],
            'features[0] "Haus Sonne".properties.height',
            "must be a number of metres",
        ),
        (
            [_feature({"type": "LineString", "coordinates": _square()}, height=10)],
            'features[0] "Haus Sonne".geometry.type',
            "'LineString' is not an obstacle footprint",
        ),
    ],
)
def test_a_bad_geojson_file_is_refused_naming_the_file_the_feature_and_the_problem(
    tmp_path, features, where, problem
):
    # strict: true keeps the first reader's refusals (the tolerant reader skips a LineString
    # and reads an unusable height as absent: tests/test_map_data.py).
    path = _geojson_scene(tmp_path, features, strict="true")
    with pytest.raises(ScenarioError) as caught:
        load_scenario(path)
    message = str(caught.value)
    assert caught.value.exit_status == 2
    assert message.startswith(f"{tmp_path / 'town.geojson'}: {where}: "), message
    assert problem in message and "(loaded by obstacles[0])" in message


def test_a_missing_geojson_file_is_refused_naming_the_key(tmp_path):
    path = tmp_path / "job.yaml"
    path.write_text(
        WALL.replace("obstacles:\n", "obstacles:\n  - {type: geojson, file: nowhere.geojson}\n")
    )
    message = refusal(path.read_text(), str(path))
    assert f"{path}: obstacles[0].file: cannot read {tmp_path / 'nowhere.geojson'}" in message


def test_geojson_height_and_base_by_property_name_or_number_and_levels(tmp_path):
    features = [
        _feature({"type": "Polygon", "coordinates": [_square()]}, roof="31.5", floor=2),
        _feature(
            {"type": "Polygon", "coordinates": [_square(lat=47.3712)]}, **{"building:levels": 4}
        ),
        _feature({"type": "Point", "coordinates": [8.5405, 47.3705]}, radius=3, roof=50),
    ]
    sc = load_scenario(_geojson_scene(tmp_path, features, height="roof", base="floor"))
    a, b, c, wall = sc.obstacles
    assert (a.z_min_m, a.z_max_m) == (2.0, 31.5)
    assert (b.z_min_m, b.z_max_m) == (0.0, 12.0)  # no floor property: 0; 4 levels x 3 m
    assert isinstance(c, geometry.Cylinder) and (c.radius_m, c.z_max_m) == (3.0, 50.0)
    unlocated = {"type": "Feature", "properties": {"name": "Bank"}, "geometry": None}
    sc = load_scenario(_geojson_scene(tmp_path, [*features[:1], unlocated], height=40, base=0))
    assert any(
        "1 feature that is not an area skipped (without a geometry: 1)" in w for w in sc.warnings
    )
    assert (sc.obstacles[0].z_min_m, sc.obstacles[0].z_max_m) == (0.0, 40.0)
    assert sc.obstacles[0].name == "Haus Sonne"


def test_a_start_inside_a_geojson_building_names_the_feature(tmp_path):
    from mavplan.geodesy import LocalFrame

    lat, lon, _ = LocalFrame(47.37, 8.54, 410.0).to_geodetic([[0.0, 0.0, 0.0]])
    lon0, lat0 = float(lon[0]) - 0.0001, float(lat[0]) - 0.0001
    features = [
        _feature({"type": "Polygon", "coordinates": [_square(lon0, lat0, 0.0002)]}, height=5)
    ]
    with pytest.raises(ScenarioError) as caught:
        load_scenario(_geojson_scene(tmp_path, features))
    assert (
        'start.position: inside or touching obstacles[0] (town.geojson) features[0] "Haus Sonne" (prism)'
        in str(caught.value)
    )


# ------------------------------------------------------------------ end: return, end: rtl


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_end_return_flies_through_the_goal_with_its_heading_and_lands_at_the_start(autopilot):
    from pymavlink.dialects.v20 import common as mavlink

    text = STOPS.replace("end: land", "end: return").replace(
        "autopilot: px4", f"autopilot: {autopilot}"
    )
    sc = parse_scenario(text, "stops.yaml")
    planned = plan_mission(sc)
    assert planned.check.ok, planned.check.problems
    flown = planned.check.flown_m
    goal_at = int(np.argmin(np.linalg.norm(flown - sc.goal.position_m, axis=1)))
    assert np.linalg.norm(flown[goal_at] - sc.goal.position_m) <= 1.0
    assert goal_at < len(flown) - 3  # then the way home
    # Home: the approach point 5 m above the start, then down to the start.
    assert np.allclose(flown[-2:], [[0, 0, 5], [0, 0, 0]], atol=0.01)
    items = list(planned.mission.items)
    land = items[-1]
    assert land.command == mavlink.MAV_CMD_NAV_LAND
    assert (land.lat_e7, land.lon_e7) == (planned.mission.home.lat_e7, planned.mission.home.lon_e7)
    # The goal's heading is on the goal's waypoint (ArduCopter: a CONDITION_YAW after it).
    waypoints = [i for i in items if i.command == mavlink.MAV_CMD_NAV_WAYPOINT]
    if autopilot == "px4":
        assert any(w.params[3] == 90.0 for w in waypoints)
    else:
        assert [i.params[0] for i in items if i.command == mavlink.MAV_CMD_CONDITION_YAW][
            -1
        ] == 90.0


WIDE = WALL.replace(
    "  - {type: box, name: wall, min: [140, -60, 0], max: [160, 60, 100]}",
    "  - {type: box, name: hangar, min: [140, -60, 0], max: [160, 60, 30]}",
).replace("end: land", "end: rtl")


@pytest.mark.parametrize(
    ("autopilot", "rtl_altitude", "hit"),
    [
        # RTL_RETURN_ALT 30 m (the multicopter default; 60 m is the generic one): it grazes
        # the 30 m hangar within the clearance; 60 m clears it.
        ("px4", None, '"hangar"'),
        ("px4", 60, None),
        ("ardupilot", None, '"hangar"'),  # RTL_ALT 15 m: into it
        ("ardupilot", 40, None),
        ("px4", 110, "above bounds.max z 100"),
    ],
)
def test_end_rtl_is_checked_against_the_autopilots_own_return(
    autopilot, rtl_altitude, hit, tmp_path, capsys
):
    text = WIDE.replace("autopilot: px4", f"autopilot: {autopilot}").replace(
        "goal: {position: [300, 0, 20], heading: 90}", "goal: {position: [300, 0, 10], heading: 90}"
    )
    if rtl_altitude is not None:
        text = text.replace("end: rtl", f"end: rtl, rtl_altitude: {rtl_altitude}")
    path = tmp_path / "rtl.yaml"
    path.write_text(text)
    status, out, _ = run(["plan", str(path), "-o", str(tmp_path / "out"), "--json"], capsys)
    summary = json.loads(out)
    if hit is None:
        assert status == 0, summary
        assert summary["status"] == "ok"
    else:
        assert status == 3, summary
        assert summary["status"] == "no_path"
        assert "end: rtl: the autopilot's return to launch" in summary["error"]
        assert hit in summary["error"]
        assert not (tmp_path / "out").exists()


def test_the_mission_check_and_the_independent_check_cover_the_rtl_return(tmp_path, capsys):
    from tests.independent_check import check_files

    path = tmp_path / "rtl.yaml"
    path.write_text(WIDE.replace("end: rtl", "end: rtl, rtl_altitude: 40"))
    status, out, _ = run(["plan", str(path), "-o", str(tmp_path), "--json"], capsys)
    assert status == 0, out
    assert check_files(path, tmp_path / "wall.plan", tmp_path / "wall.waypoints").problems == []
    low = path.read_text().replace("rtl_altitude: 40", "rtl_altitude: 15")
    path.write_text(low)
    report = check_files(path, tmp_path / "wall.plan", tmp_path / "wall.waypoints")
    assert any("obstacles[0]" in p for p in report.problems), report.problems
    sc = parse_scenario(low, str(path))
    planned = plan_mission(parse_scenario(low.replace("rtl_altitude: 15", "rtl_altitude: 40")))
    problems = check_mission(sc, planned.mission).problems
    assert any(
        p.startswith("end: rtl: the straight line home") and '"hangar"' in p for p in problems
    )


def test_the_zurich_delivery_with_end_rtl_is_refused_naming_the_helipad_zone(tmp_path, capsys):
    # The goal 16 m above the museum roof (only a landing may stand on a roof).
    text = (MISSIONS / "zurich-delivery.yaml").read_text().replace("end: land", "end: rtl")
    text = text.replace("alt: 24, heading: 180", "alt: 40, heading: 180")
    scene = tmp_path / "zurich-rtl.yaml"
    scene.write_text(text)
    (tmp_path / "zurich-town.geojson").write_text((MISSIONS / "zurich-town.geojson").read_text())
    status, out, _ = run(["plan", str(scene), "-o", str(tmp_path / "out"), "--json"], capsys)
    assert status == 3
    assert '"Spital Helipad Zone" (cylinder)' in json.loads(out)["error"]
    text = text.replace("end: rtl", "end: return")
    scene.write_text(text)
    status, out, _ = run(["plan", str(scene), "-o", str(tmp_path / "out"), "--json"], capsys)
    assert status == 0, out


# ------------------------------------------------------------------ properties


@settings(max_examples=60, deadline=None, derandomize=True)
@given(
    x=st.floats(-20, 20),
    y=st.floats(-20, 20),
    z=st.floats(0, 60),
    tops=st.lists(st.floats(1, 50), min_size=1, max_size=4),
)
def test_the_landing_surface_is_the_highest_top_face_under_the_point(x, y, z, tops):
    """Against brute force: stacked boxes of different sizes centred on the origin."""
    from mavplan.scenario.geometry_checks import landing_surface

    boxes = [
        geometry.Box((-5.0 * (k + 1), -5.0 * (k + 1), 0.0), (5.0 * (k + 1), 5.0 * (k + 1), t))
        for k, t in enumerate(tops)
    ]
    bounds = geometry.Bounds((-100, -100, 0), (100, 100, 100))
    surface, on = landing_surface((x, y, z), bounds, boxes)
    under = [
        (b.max_m[2], k)
        for k, b in enumerate(boxes)
        if b.min_m[0] <= x <= b.max_m[0] and b.min_m[1] <= y <= b.max_m[1] and b.max_m[2] <= z
    ]
    assert surface == max([top for top, _ in under], default=0.0)
    if on >= 0:  # the obstacle named is one whose top face that is (ties: any of them)
        assert (boxes[on].max_m[2], on) in under and boxes[on].max_m[2] == surface
    else:
        assert not under


@settings(max_examples=80, deadline=None, derandomize=True)
@given(
    data=st.recursive(
        st.none()
        | st.booleans()
        | st.integers(-200, 200)
        | st.floats(allow_nan=False)
        | st.text(max_size=5),
        lambda inner: (
            st.lists(inner, max_size=5)
            | st.dictionaries(
                st.sampled_from(
                    [
                        "type",
                        "features",
                        "geometry",
                        "coordinates",
                        "properties",
                        "height",
                        "radius",
                        "name",
                    ]
                ),
                inner,
                max_size=5,
            )
        ),
        max_leaves=30,
    )
)
def test_any_geojson_structure_is_read_or_refused_with_an_input_error(tmp_path_factory, data):
    tmp = tmp_path_factory.mktemp("g")
    doc = {"type": "FeatureCollection", "features": data} if not isinstance(data, dict) else data
    (tmp / "town.geojson").write_text(json.dumps(doc))
    (tmp / "job.yaml").write_text(
        WALL.replace("obstacles:\n", "obstacles:\n  - {type: geojson, file: town.geojson}\n")
    )
    try:
        load_scenario(tmp / "job.yaml")
    except ScenarioError as err:
        assert err.exit_status == 2
        assert "town.geojson" in str(err)


def test_a_stop_in_lat_lon_is_visited_there():
    lat, lon = _geo(80.0, 80.0)
    text = WALL.replace(
        "mission:", f"stops:\n  - {{lat: {lat!r}, lon: {lon!r}, alt: 30, hold: 3}}\nmission:"
    )
    sc = parse_scenario(text, "job.yaml")
    assert np.allclose(sc.stops[0].position_m, (80.0, 80.0, 30.0), atol=1e-6)
    planned = plan_mission(sc)
    assert planned.check.ok, planned.check.problems
    assert np.linalg.norm(planned.check.flown_m - sc.stops[0].position_m, axis=1).min() <= 1.0


def test_a_roof_stop_whose_takeoff_stays_within_the_clearance_of_the_roof_is_refused():
    text = STOPS.replace("takeoff_altitude: 15", "takeoff_altitude: 4")
    message = refusal(text)
    assert 'stops[1].land: the takeoff from the roof of obstacles[0] "depot roof" (box)' in message
    assert "raise mission.takeoff_altitude" in message


def test_a_stop_no_path_reaches_is_named_with_its_leg(tmp_path, capsys):
    shell = "".join(
        f"  - {{type: box, min: {lo}, max: {hi}}}\n"
        for lo, hi in (
            ([228, 78, 0], [272, 80, 42]),
            ([228, 120, 0], [272, 122, 42]),
            ([228, 78, 0], [230, 122, 42]),
            ([270, 78, 0], [272, 122, 42]),
            ([228, 78, 40], [272, 122, 42]),
        )
    )
    text = WALL.replace("obstacles:\n", "obstacles:\n" + shell).replace(
        "mission:", "stops:\n  - {position: [80, 80, 30]}\n  - {position: [250, 100, 20]}\nmission:"
    )
    text = text.replace(
        "planner: {seed: 4, step: 20}", "planner: {seed: 4, step: 20, max_iterations: 400}"
    )
    path = tmp_path / "job.yaml"
    path.write_text(text)
    status, out, _ = run(["plan", str(path), "-o", str(tmp_path / "out"), "--json"], capsys)
    assert status == 3
    assert "(leg 2 of 3: stops[0] -> stops[1])" in json.loads(out)["error"]


def test_the_builder_refuses_stops_out_of_order_or_a_landing_stop_that_is_not_vertical():
    from mavplan.dialects import dialect_for
    from mavplan.geodesy import LocalFrame
    from mavplan.mission.builder import StopItems, build_mission
    from mavplan.vehicles import frame_profile

    path = np.array([[0, 0, 10], [50, 0, 20], [50, 0, 25], [100, 0, 20]], dtype=float)

    def build(stops):
        return build_mission(
            path,
            frame=LocalFrame(47.37, 8.54, 410.0),
            profile=frame_profile("quad"),
            dialect=dialect_for("px4"),
            cruise_speed_m_s=None,
            start_enu_m=(0, 0, 0),
            takeoff_altitude_m=10.0,
            goal_heading_deg=None,
            end="none",
            altitude_frame="relative",
            acceptance_radius_m=2.0,
            max_items=700,
            stops=stops,
        )

    with pytest.raises(ValueError, match="stop index 1 is not after 2"):
        build((StopItems(2), StopItems(1)))
    slanted = np.array([[55.0, 0, 15], [55.0, 0, 0]])
    with pytest.raises(ValueError, match="not straight below or above"):
        build((StopItems(1, landing_enu_m=slanted),))
    good = build((StopItems(1, hold_s=4, landing_enu_m=np.array([[50.0, 0, 15], [50.0, 0, 0]])),))
    cmds = [i.command for i in good.items]
    assert cmds[cmds.index(21) - 2 : cmds.index(21) + 3] == [16, 16, 21, 22, 16]
    column_top, approach = good.items[cmds.index(21) - 2], good.items[cmds.index(21) - 1]
    assert (column_top.alt_m, approach.alt_m) == (20.0, 15.0)
    assert (column_top.params[0], approach.params[0]) == (0.0, 4.0)  # the hold at the approach
