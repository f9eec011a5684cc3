"""Scenario files -> validated objects: what a pilot sees for good and bad files.

Fixtures live in ``tests/fixtures/scenarios/{good,bad}``; every bad file is a golden fixture
with the exact key path and problem the user must be told (``docs/scenario-format.md``,
"What is refused").
"""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mavplan import geometry
from mavplan.errors import ScenarioError
from mavplan.scenario import (
    MissionSettings,
    Origin,
    PlannerSettings,
    Pose,
    Scenario,
    VehicleSpec,
    load_scenario,
    parse_scenario,
)
from mavplan.vehicles import FRAMES

FIXTURES = Path(__file__).parent / "fixtures" / "scenarios"
GOOD = FIXTURES / "good"
BAD = FIXTURES / "bad"

# file -> (key path, words the problem must contain). Marked "contract" where the list of
# refused inputs (docs/scenario-format.md, "What is refused") names the case.
BAD_CASES: dict[str, tuple[str, str]] = {
    # contract: unknown obstacle type
    "unknown-obstacle-type.yaml": (
        "obstacles[1].type",
        "unknown obstacle type 'pyramid'; expected one of box, cylinder, sphere, prism",
    ),
    "missing-obstacle-type.yaml": ("obstacles[2].type", "is required (one of box, cylinder"),
    # contract: negative radius or clearance
    "negative-radius.yaml": ("obstacles[1].radius", "must be > 0, got -5"),
    "zero-sphere-radius.yaml": ("obstacles[2].radius", "must be > 0, got 0"),
    "negative-clearance.yaml": ("clearance", "must be >= 0, got -1"),
    "missing-clearance.yaml": ("clearance", "is required"),
    # contract: min > max (bounds, boxes, z ranges)
    "bounds-min-above-max.yaml": ("bounds", "min must be < max on every axis (z: 3000 >= 2000)"),
    "box-min-above-max.yaml": ("obstacles[0]", "min must be < max on every axis (x: 1800 >= 1000)"),
    "cylinder-z-reversed.yaml": ("obstacles[1].z", "z_min must be < z_max (3500 >= 0)"),
    "prism-z-equal.yaml": ("obstacles[3].z", "z_min must be < z_max (60 >= 60)"),
    # contract: NaN or inf anywhere (YAML .nan/.inf, JSON NaN/Infinity)
    "nan-radius.yaml": ("obstacles[2].radius", "NaN is not allowed"),
    "nan-heading.yaml": ("goal.heading", "NaN is not allowed"),
    "inf-bounds.yaml": ("bounds.max[0]", "inf is not allowed"),
    "nan-lat.json": ("origin.lat", "NaN is not allowed"),
    "minus-infinity-position.json": ("start.position[2]", "-inf is not allowed"),
    "infinity-clearance.json": ("clearance", "inf is not allowed"),
    # contract: lat outside [-90, 90] (and lon outside [-180, 180])
    "lat-above-90.yaml": ("origin.lat", "must be within [-90, 90] degrees, got 91"),
    "lat-below-minus-90.yaml": ("origin.lat", "must be within [-90, 90] degrees, got -90.5"),
    "lon-above-180.yaml": ("origin.lon", "must be within [-180, 180] degrees, got 180.25"),
    # contract: start or goal outside bounds or within clearance of an obstacle
    "start-outside-bounds.yaml": ("start.position", "outside bounds: z = -5 is below bounds.min 0"),
    "goal-outside-bounds.yaml": (
        "goal.position",
        "outside bounds: x = 4300 is above bounds.max 4200",
    ),
    "start-within-clearance.yaml": (
        "start.position",
        "within clearance (30 m) of obstacles[2] (sphere): 12.5 m away",
    ),
    "goal-inside-obstacle.yaml": ("goal.position", "inside or touching obstacles[0] (box)"),
    "contract-example.yaml": ("start.position", "inside or touching obstacles[3] (prism)"),
    # section 7: no-fly zones are obstacles of unlimited height, with the clearance
    "no-fly-covers-start.yaml": (
        "start.position",
        'inside or touching no_fly[0] "helipad" (circle)',
    ),
    "no-fly-goal-within-clearance.yaml": (
        "goal.position",
        'within clearance (10 m) of no_fly[0] "school" (polygon): 5 m away',
    ),
    "no-fly-negative-radius.yaml": ("no_fly[1].radius", "must be > 0, got -90"),
    # contract: unknown frame or autopilot (the choices are named)
    "unknown-frame.yaml": (
        "vehicle.frame",
        "unknown frame 'tri'; expected one of quad, hexa, octo",
    ),
    "unknown-autopilot.yaml": (
        "vehicle.autopilot",
        "unknown autopilot 'inav'; expected one of px4, ardupilot",
    ),
    "missing-frame.yaml": ("vehicle.frame", "is required"),
    # contract: a YAML/JSON syntax error (with line and column)
    "yaml-syntax-error.yaml": ("line 13, column 10", "YAML syntax error: while parsing a flow"),
    "yaml-bad-indent.yaml": ("line 11, column 10", "YAML syntax error: mapping values"),
    "json-syntax-error.json": ("line 41, column 19", "JSON syntax error: Expecting property name"),
    "json-unterminated.json": ("line 114, column 1", "JSON syntax error"),
    "duplicate-key.yaml": ("line 18, column 1", "duplicate key 'clearance' (first at line 17)"),
    "json-duplicate-key.json": ("", "duplicate key 'clearance'"),
    # contract: an empty file; also a top level that is not a mapping
    "empty.yaml": ("", "the file is empty"),
    "empty.json": ("", "the file is empty"),
    "comments-only.yaml": ("", "holds no scenario"),
    "top-level-list.yaml": ("", "the top level must be a mapping of keys"),
    "top-level-scalar.yaml": ("", "the top level must be a mapping of keys"),
    "json-top-level-list.json": ("", "the top level must be a mapping of keys"),
    # what else a pilot expects to be refused
    "prism-two-vertices.yaml": ("obstacles[3].polygon", "must have at least 3 vertices, got 2"),
    "prism-self-intersecting.yaml": ("obstacles[3].polygon", "is self-intersecting"),
    "position-two-numbers.yaml": (
        "start.position",
        "must be a list of 3 numbers [x, y, z] (ENU metres), got a list of 2",
    ),
    "position-string.yaml": ("goal.position", "must be a list of 3 numbers"),
    "boolean-clearance.yaml": ("clearance", "must be a number, got a boolean (true"),
    "string-number.yaml": ("obstacles[2].radius", "must be a number, got the string '400'"),
    "unknown-top-level-key.yaml": ("clearence", "unknown key 'clearence'; expected one of name"),
    "unknown-obstacle-key.yaml": (
        "obstacles[2].height",
        "unknown key 'height'; expected one of type, center, radius",
    ),
    "vehicle-not-mapping.yaml": ("vehicle", "must be a mapping of keys, got the string 'quad'"),
    "cruise-speed-above-frame-max.yaml": (
        "vehicle.cruise_speed",
        "must be <= 20 m/s (the quad frame's maximum), got 25",
    ),
    "cruise-speed-zero.yaml": ("vehicle.cruise_speed", "must be > 0, got 0"),
    "takeoff-above-bounds.yaml": (
        "mission.takeoff_altitude",
        "must be inside bounds (z from 0 to 4500 m), got 5000",
    ),
    "takeoff-zero.yaml": ("mission.takeoff_altitude", "must be > 0, got 0"),
    "takeoff-column-blocked.yaml": (
        "mission.takeoff_altitude",
        "the takeoff column above the start (z 0 to 100 m) passes through obstacles[0] (box)",
    ),
    "max-items-one.yaml": ("mission.max_items", "must be >= 2, got 1"),
    "max-items-fraction.yaml": ("mission.max_items", "must be a whole number, got 700.5"),
    "path-tolerance-zero.yaml": ("mission.path_tolerance", "must be > 0, got 0"),
    "acceptance-radius-negative.yaml": ("mission.acceptance_radius", "must be > 0, got -2"),
    "unknown-altitude-frame.yaml": (
        "mission.altitude_frame",
        "unknown altitude frame 'terrain'; expected one of relative, amsl",
    ),
    "unknown-mission-end.yaml": (
        "mission.end",
        "unknown mission end 'hover'; expected one of none, land, rtl, loiter",
    ),
    "step-negative.yaml": ("planner.step", "must be > 0, got -200"),
    "max-iterations-zero.yaml": ("planner.max_iterations", "must be >= 1, got 0"),
    "timeout-zero.yaml": ("planner.timeout", "must be > 0, got 0"),
    "seed-negative.yaml": ("planner.seed", "must be >= 0, got -1"),
    "seed-boolean.yaml": ("planner.seed", "must be a whole number, got a boolean"),
    "unknown-algorithm.yaml": (
        "planner.algorithm",
        "unknown algorithm 'prm'; expected one of multi-rrt, rrt, rrt-dijkstra",
    ),
    "name-with-slash.yaml": ("name", "must be usable as a file name; '/' is not allowed"),
    "goal-equals-start.yaml": ("goal.position", "is 0.50 m from start.position; nothing to plan"),
}


# --------------------------------------------------------------------------------------------
# Refused input
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("file_name", sorted(BAD_CASES))
def test_bad_scenario_is_refused_naming_file_key_path_and_problem(file_name):
    key_path, problem = BAD_CASES[file_name]
    path = BAD / file_name
    with pytest.raises(ScenarioError) as caught:
        load_scenario(path)
    err = caught.value
    assert err.exit_status == 2
    assert err.source == str(path)
    assert err.key_path == key_path
    assert problem in err.problem
    message = str(err)
    assert message.startswith(str(path))
    assert key_path in message and problem in message


def test_every_bad_fixture_has_an_expected_message():
    assert sorted(p.name for p in BAD.iterdir()) == sorted(BAD_CASES)


def test_parse_without_a_file_names_the_given_source():
    with pytest.raises(ScenarioError, match=r"^upload-arg: clearance: must be >= 0, got -2"):
        parse_scenario(
            (GOOD / "paper-case-1.yaml").read_text().replace("clearance: 30", "clearance: -2"),
            "upload-arg",
        )


def test_several_problems_are_all_reported_each_with_its_key_path():
    text = (GOOD / "paper-case-1.yaml").read_text()
    text = text.replace("lat: 24.1203", "lat: 100").replace("radius: 300", "radius: -1")
    with pytest.raises(ScenarioError) as caught:
        parse_scenario(text, "two.yaml")
    assert caught.value.key_path == "origin.lat"
    assert "obstacles[1].radius: must be > 0, got -1" in caught.value.problem


def test_json_text_is_read_as_json_even_without_a_json_suffix():
    data = json.loads((GOOD / "paper-case-1.json").read_text())
    data["obstacles"][2]["radius"] = float("nan")
    with pytest.raises(ScenarioError, match=r"obstacles\[2\]\.radius: NaN is not allowed"):
        parse_scenario(json.dumps(data), "<stdin>")


def test_missing_file_is_a_scenario_error_not_an_oserror(tmp_path):
    path = tmp_path / "nope.yaml"
    with pytest.raises(ScenarioError, match="cannot read the file") as caught:
        load_scenario(path)
    assert caught.value.source == str(path)


def test_file_that_is_not_utf8_is_refused_with_the_offset(tmp_path):
    path = tmp_path / "latin1.yaml"
    path.write_bytes((GOOD / "minimal.yaml").read_bytes() + b"name: caf\xe9\n")
    with pytest.raises(ScenarioError, match=r"is not UTF-8 text \(byte 0xe9 at offset \d+\)"):
        load_scenario(path)


def test_world_refuses_a_negative_extra_clearance():
    with pytest.raises(ValueError, match="extra_clearance_m"):
        load_scenario(GOOD / "minimal.yaml").world(extra_clearance_m=-1.0)


# --------------------------------------------------------------------------------------------
# Accepted input
# --------------------------------------------------------------------------------------------


def test_yaml_and_the_same_json_give_equal_scenarios():
    from_yaml = load_scenario(GOOD / "paper-case-1.yaml")
    from_json = load_scenario(GOOD / "paper-case-1.json")
    assert from_yaml == from_json
    assert from_yaml.source != from_json.source


def test_paper_case_becomes_typed_values_and_geometry_objects():
    s = load_scenario(GOOD / "paper-case-1.yaml")
    assert s.name == "paper-case-1"
    assert s.vehicle == VehicleSpec("quad", "px4", 12.0)
    assert s.origin == Origin(24.1203, 120.6736, 80.0)
    assert s.start == Pose((0.0, 0.0, 0.0), 45.0)
    assert s.goal == Pose((4000.0, 4000.0, 4000.0), 90.0)
    assert s.bounds == geometry.Bounds((-200.0, -200.0, 0.0), (4200.0, 4200.0, 4500.0))
    assert s.clearance_m == 30.0
    assert s.obstacles == (
        geometry.Box((1000.0, 1000.0, 0.0), (1800.0, 1800.0, 3000.0)),
        geometry.Cylinder((2500.0, 2500.0), 300.0, 0.0, 3500.0),
        geometry.Sphere((3000.0, 1000.0, 2000.0), 400.0),
        geometry.Prism(((600.0, 0.0), (650.0, 0.0), (650.0, 30.0)), 0.0, 60.0),
    )
    assert s.planner == PlannerSettings(1, 200.0, 20000, 10.0, "multi-rrt")
    assert s.mission == MissionSettings("relative", 10.0, "none", 700, 5.0, 2.0)


def test_minimal_scenario_takes_the_documented_defaults():
    s = load_scenario(GOOD / "minimal.yaml")
    assert s.name == "minimal"  # the file's stem
    assert s.vehicle == VehicleSpec("hexa", "ardupilot", None)
    assert s.start.heading_deg is None and s.goal.heading_deg is None
    assert s.obstacles == ()
    assert s.planner == PlannerSettings(
        seed=1, step_m=None, max_iterations=20000, timeout_s=10.0, algorithm="multi-rrt"
    )
    assert s.mission == MissionSettings(
        altitude_frame="relative",
        takeoff_altitude_m=10.0,
        end="none",
        max_items=700,
        path_tolerance_m=5.0,
        acceptance_radius_m=2.0,
    )


def test_pilot_habits_mean_what_they_look_like():
    s = load_scenario(GOOD / "pilot-habits.yaml")
    assert s.vehicle.cruise_speed_m_s == 15.0  # 1.5e1: a number, not the string "1.5e1"
    assert s.goal.position_m == (1200.0, 800.0, 60.0)
    assert s.start.heading_deg == 270.0  # -90 normalised to [0, 360)
    assert s.goal.heading_deg == pytest.approx(0.5)  # 720.5
    prism, cylinder = s.obstacles
    assert len(prism.polygon_xy_m) == 5  # the closing vertex is dropped
    assert (prism.z_min_m, prism.z_max_m) == (cylinder.z_min_m, cylinder.z_max_m) == (0.0, 120.0)
    assert s.planner == PlannerSettings()  # `planner:` with nothing after it
    assert s.mission.max_items == 100 and isinstance(s.mission.max_items, int)
    assert s.mission.end == "rtl"


def test_name_defaults_to_the_file_stem_and_to_scenario_for_text(tmp_path):
    copy = tmp_path / "hangar-run.yaml"
    shutil.copy(GOOD / "minimal.yaml", copy)
    assert load_scenario(copy).name == "hangar-run"
    assert parse_scenario((GOOD / "minimal.yaml").read_text()).name == "scenario"


def test_yaml_flow_style_starting_with_a_brace_is_still_yaml():
    data = yaml.safe_load((GOOD / "minimal.yaml").read_text())
    flow = yaml.safe_dump(data, default_flow_style=True)  # unquoted keys: not JSON
    assert flow.startswith("{")
    assert parse_scenario(flow) == parse_scenario((GOOD / "minimal.yaml").read_text())


def test_world_carries_bounds_obstacles_and_clearance_plus_margin():
    s = load_scenario(GOOD / "paper-case-1.yaml")
    world = s.world(extra_clearance_m=5.0)
    assert world.bounds == s.bounds
    assert tuple(world.obstacles) == s.obstacles
    assert world.clearance_m == 35.0
    # 12.5 m above the sphere: free of the sphere at clearance 0, not at 35 m.
    above_sphere = (3000.0, 1000.0, 2412.5)
    assert world.point_distances(above_sphere)[2] == pytest.approx(12.5)


def test_scenarios_are_frozen():
    s = load_scenario(GOOD / "minimal.yaml")
    with pytest.raises(AttributeError):
        s.clearance_m = 0.0  # type: ignore[misc]
    assert isinstance(s, Scenario)


# --------------------------------------------------------------------------------------------
# Property tests
# --------------------------------------------------------------------------------------------

# Scenes where validity is known by construction: start in x < 100, goal in x > 900, obstacles
# in 300 <= x <= 700 (extent <= 100), clearance <= 50, so start, goal and the takeoff column
# are always clear.
finite = st.floats(allow_nan=False, allow_infinity=False, width=64)
coord = st.floats(-1e4, 1e4, allow_nan=False)


@st.composite
def valid_scenarios(draw):
    z_top = draw(st.floats(50, 2000))
    y_lo, y_hi = -500.0, 500.0

    def point(x_lo, x_hi):
        return [draw(st.floats(x_lo, x_hi)), draw(st.floats(y_lo, y_hi)), draw(st.floats(0, z_top))]

    obstacles = []
    for kind in draw(st.lists(st.sampled_from(["box", "cylinder", "sphere", "prism"]), max_size=4)):
        cx, cy = draw(st.floats(400, 600)), draw(st.floats(-400, 400))
        size = draw(st.floats(1, 100))
        z0 = draw(st.floats(-10, z_top - 1))
        z1 = z0 + draw(st.floats(1, 100))
        if kind == "box":
            obstacles.append(
                {"type": "box", "min": [cx - size, cy - size, z0], "max": [cx + size, cy, z1]}
            )
        elif kind == "cylinder":
            obstacles.append(
                {"type": "cylinder", "center": [cx, cy], "radius": size, "z": [z0, z1]}
            )
        elif kind == "sphere":
            obstacles.append({"type": "sphere", "center": [cx, cy, z0], "radius": size})
        else:
            tri = [[cx, cy], [cx + size, cy], [cx, cy + size]]
            obstacles.append({"type": "prism", "polygon": tri, "z": [z0, z1]})
    frame = draw(st.sampled_from(sorted(FRAMES)))
    start = point(0, 99)
    start[2] = min(start[2], z_top - 1.0)
    data = {
        "vehicle": {
            "frame": frame,
            "autopilot": draw(st.sampled_from(["px4", "ardupilot"])),
            "cruise_speed": draw(st.floats(0.1, FRAMES[frame].max_speed_m_s)),
        },
        "origin": {
            "lat": draw(st.floats(-90, 90)),
            "lon": draw(st.floats(-180, 180)),
            "alt": draw(st.floats(-400, 5000)),
        },
        "start": {"position": start, "heading": draw(st.floats(-1e4, 1e4))},
        "goal": {"position": point(901, 1000)},
        "bounds": {"min": [0, y_lo, 0], "max": [1000, y_hi, z_top]},
        "clearance": draw(st.floats(0, 50)),
        "obstacles": obstacles,
        "planner": {
            "seed": draw(st.integers(0, 2**63)),
            "max_iterations": draw(st.integers(1, 10**6)),
        },
        "mission": {
            # The takeoff climbs at least 1 m above the start (ArduCopter: no zero takeoff).
            "takeoff_altitude": draw(st.floats(start[2] + 1.0, z_top)),
            "max_items": draw(st.integers(2, 5000)),
        },
    }
    return data


@settings(max_examples=60, derandomize=True, deadline=None)
@given(valid_scenarios())
def test_random_valid_scenarios_parse_back_to_the_same_numbers(data):
    s = parse_scenario(yaml.safe_dump(data), "random.yaml")
    assert s == parse_scenario(json.dumps(data), "random.json")
    assert s.start.position_m == tuple(data["start"]["position"])
    assert s.goal.position_m == tuple(data["goal"]["position"])
    turn_deg = (s.start.heading_deg - data["start"]["heading"]) % 360.0
    assert min(turn_deg, 360.0 - turn_deg) == pytest.approx(0.0, abs=1e-9)
    assert 0.0 <= s.start.heading_deg < 360.0
    assert (s.origin.lat_deg, s.origin.lon_deg, s.origin.alt_amsl_m) == tuple(
        data["origin"].values()
    )
    assert s.vehicle.cruise_speed_m_s == data["vehicle"]["cruise_speed"]
    assert s.clearance_m == data["clearance"]
    assert s.planner.seed == data["planner"]["seed"]
    assert s.mission.max_items == data["mission"]["max_items"]
    assert s.mission.takeoff_altitude_m == data["mission"]["takeoff_altitude"]
    assert len(s.obstacles) == len(data["obstacles"])
    for obstacle, spec in zip(s.obstacles, data["obstacles"], strict=True):
        if spec["type"] == "box":
            assert obstacle == geometry.Box(tuple(spec["min"]), tuple(spec["max"]))
        elif spec["type"] == "cylinder":
            assert obstacle == geometry.Cylinder(tuple(spec["center"]), spec["radius"], *spec["z"])
        elif spec["type"] == "sphere":
            assert obstacle == geometry.Sphere(tuple(spec["center"]), spec["radius"])
        else:
            polygon = tuple(tuple(v) for v in spec["polygon"])
            assert obstacle == geometry.Prism(polygon, *spec["z"])


@settings(max_examples=100, derandomize=True, deadline=None)
@given(st.floats(-1e6, 1e6, allow_nan=False) | st.sampled_from([-1e-300, -0.0, 359.9999999999999]))
def test_any_finite_heading_is_normalised_into_0_360(heading):
    text = (GOOD / "minimal.yaml").read_text()
    text = text.replace(
        "start: {position: [0, 0, 0]}", f"start: {{position: [0, 0, 0], heading: {heading!r}}}"
    )
    h = parse_scenario(text).start.heading_deg
    assert 0.0 <= h < 360.0
    assert math.isclose(math.cos(math.radians(h)), math.cos(math.radians(heading)), abs_tol=1e-6)


@settings(max_examples=150, derandomize=True, deadline=None)
@given(
    st.text(alphabet=st.sampled_from(list("{}[]:,-#&*!|>'\"%@` \n\tab01.eE+nN") + ["\x00", "é"]))
)
def test_junk_text_raises_only_scenario_errors(text):
    try:
        parse_scenario(text, "junk.yaml")
    except ScenarioError as err:
        assert err.source == "junk.yaml" and err.problem


junk_values = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(-(10**400), 10**400)
    | st.floats()
    | st.text(max_size=8)
    | st.sampled_from(["box", "quad", "px4", "prism", "1e3", ".nan"]),
    lambda children: (
        st.lists(children, max_size=4)
        | st.dictionaries(st.text(max_size=6) | st.integers(), children, max_size=4)
    ),
    max_leaves=12,
)


def _leaf_paths(node, prefix=()):
    """Every path (keys and indices) into a nested dict/list, the root included."""
    yield prefix
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _leaf_paths(v, (*prefix, k))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from _leaf_paths(v, (*prefix, i))


@settings(
    max_examples=150,
    derandomize=True,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
)
@given(valid_scenarios(), st.data())
def test_mutated_scenarios_raise_only_scenario_errors(data, draw):
    paths = [p for p in _leaf_paths(data) if p]
    path = draw.draw(st.sampled_from(paths))
    value = draw.draw(junk_values)
    parent = data
    for part in path[:-1]:
        parent = parent[part]
    if draw.draw(st.booleans()):
        parent[path[-1]] = value
    elif isinstance(parent, dict):
        parent.pop(path[-1])
    as_json = draw.draw(st.booleans())
    try:
        text = json.dumps(data) if as_json else yaml.safe_dump(data)
    except (ValueError, TypeError):  # e.g. an int too long for json's str conversion
        return
    try:
        parse_scenario(text, "mutated.json" if as_json else "mutated.yaml")
    except ScenarioError as err:
        assert err.problem


def test_start_at_the_clearance_plus_the_planning_margin_is_accepted_and_closer_is_refused():
    # Free means distance >= clearance (design.md, geometry), and the planner keeps 0.1 m more
    # so that the written, rounded positions keep the clearance: validation asks the same.
    text = (GOOD / "paper-case-1.yaml").read_text()
    text = text.replace("takeoff_altitude: 10\n", "takeoff_altitude: 2440\n")
    s = parse_scenario(text.replace("position: [0, 0, 0]", "position: [3000, 1000, 2430.2]"))
    assert s.start.position_m == (3000.0, 1000.0, 2430.2)
    with pytest.raises(ScenarioError) as caught:
        parse_scenario(text.replace("position: [0, 0, 0]", "position: [3000, 1000, 2430]"))
    assert caught.value.key_path == "start.position"
    assert (
        "within clearance (30 m) plus the planner's 0.1 m margin of obstacles[2] (sphere): 30 m away"
        in (caught.value.problem)
    )


def test_takeoff_column_near_an_obstacle_names_the_obstacle_and_distance():
    text = (BAD / "takeoff-column-blocked.yaml").read_text()
    text = text.replace(
        "min: [-20, -20, 40], max: [20, 20, 50]", "min: [10, -20, 40], max: [30, 20, 50]"
    )
    with pytest.raises(ScenarioError) as caught:
        parse_scenario(text, "near.yaml")
    assert caught.value.key_path == "mission.takeoff_altitude"
    assert "within clearance (30 m) of obstacles[0] (box): 10 m away" in caught.value.problem


def test_a_scenario_without_an_obstacles_key_is_an_empty_scene():
    # The contract marks obstacles "may be empty" and not "(required)".
    text = """
vehicle: {frame: quad, autopilot: px4}
origin: {lat: 24.12, lon: 120.67, alt: 80}
start: {position: [0, 0, 0]}
goal: {position: [100, 0, 20]}
bounds: {min: [-10, -10, 0], max: [110, 10, 50]}
clearance: 3
"""
    assert parse_scenario(text, "open.yaml").obstacles == ()


def _open_scene(obstacles):
    return {
        "vehicle": {"frame": "quad", "autopilot": "px4"},
        "origin": {"lat": 24.12, "lon": 120.67, "alt": 80},
        "start": {"position": [0, 0, 0]},
        "goal": {"position": [100, 0, 20]},
        "bounds": {"min": [-10, -10, 0], "max": [110, 10, 50]},
        "clearance": 3,
        "obstacles": obstacles,
    }


def test_obstacle_and_prism_vertex_counts_are_bounded_before_any_is_checked(monkeypatch):
    from mavplan.scenario import parse_scenario_data, schema

    monkeypatch.setattr(schema, "MAX_OBSTACLES", 3)
    sphere = {"type": "sphere", "center": [50, 0, 40], "radius": 0.5}
    with pytest.raises(
        ScenarioError, match=r"obstacles: has 4 obstacles; a scenario has at most 3"
    ):
        parse_scenario_data(_open_scene([sphere] * 4), "many.yaml")
    monkeypatch.setattr(schema, "MAX_TOTAL_PRISM_VERTICES", 5)
    tri = {"type": "prism", "polygon": [[50, 0], [51, 0], [50, 1]], "z": [0, 5]}
    with pytest.raises(ScenarioError, match=r"its prisms have 6 vertices together; at most 5"):
        parse_scenario_data(_open_scene([tri, tri]), "many.yaml")


def test_a_footprint_of_1000_vertices_validates(tmp_path):
    n = 1000
    star = [
        [
            50 + (3 + i % 2) * math.cos(2 * math.pi * i / n),
            (3 + i % 2) * math.sin(2 * math.pi * i / n),
        ]
        for i in range(n)
    ]
    from mavplan.scenario import parse_scenario_data

    s = parse_scenario_data(
        _open_scene([{"type": "prism", "polygon": star, "z": [0, 5]}]), "star.yaml"
    )
    assert len(s.obstacles[0].polygon_xy_m) == n


def test_a_yaml_alias_loop_is_refused():
    text = (GOOD / "minimal.yaml").read_text() + "loop: &a [*a]\n"
    with pytest.raises(ScenarioError, match="YAML"):
        parse_scenario(text, "loop.yaml")


yaml_values = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(-(10**20), 10**20)
    | st.floats(allow_nan=False)
    | st.text(max_size=8)
    | st.sampled_from(["<<", "1e3", "0x1F", "1_000", "2020-01-02", "yes", "~", "&a", "*a"]),
    lambda children: (
        st.lists(children, max_size=4)
        | st.dictionaries(st.text(max_size=6) | st.integers(), children, max_size=4)
    ),
    max_leaves=20,
)


@settings(max_examples=200, derandomize=True, deadline=None)
@given(yaml_values, st.booleans())
def test_yaml_is_read_as_pyyamls_composer_and_constructor_read_it(value, flow):
    # The reference: PyYAML's own composer and safe constructor, with mavplan's resolver
    # (YAML 1.2 exponents such as 1e3 or 0E0 are numbers).
    from mavplan.scenario.text import _YamlLoader, load_yaml

    text = yaml.safe_dump({"v": value, "again": value}, default_flow_style=flow)
    assert load_yaml(text, "t.yaml") == yaml.load(text, Loader=_YamlLoader)  # noqa: S506


def test_yaml_merge_keys_anchors_and_explicit_tags_mean_what_pyyaml_says():
    from mavplan.scenario.text import load_yaml

    text = (
        "base: &b {x: 1, y: 2}\nm: {<<: *b, y: 3}\nl: {<<: [*b, {z: 4}], x: 9}\n"
        "s: !!str 12\nf: !!float 1\nd: 2020-01-02\nn: [.inf, 0x1F, 1_000, ~]\n"
    )
    assert load_yaml(text, "t.yaml") == yaml.safe_load(text)


@pytest.mark.parametrize(
    ("mission", "problem"),
    [
        (
            "mission: {takeoff_altitude: 25.5}\n",
            "is 25.5 m (z above the origin), less than 1 m above the start's z (25 m): the "
            "takeoff would climb 0.5 m",
        ),
        (
            "",
            "is not given and its default, 10 m (z above the origin), is less than 1 m above "
            "the start's z (25 m): the takeoff would climb 0 m",
        ),
    ],
)
def test_a_takeoff_that_would_not_climb_is_refused(mission, problem):
    # A start 25 m above the origin (a hill) with the takeoff top below it wrote NAV_TAKEOFF
    # to 0 m above home: ArduCopter 4.8 will not arm on it, older ones climb 1 m and drag on.
    text = (
        "vehicle: {frame: quad, autopilot: ardupilot}\n"
        "origin: {lat: 47.0, lon: 8.0, alt: 400.0}\n"
        "start: {position: [0, 0, 25]}\n"
        "goal: {position: [300, 0, 30]}\n"
        "bounds: {min: [-50, -100, 0], max: [400, 100, 80]}\n"
        "clearance: 5\n"
    )
    with pytest.raises(ScenarioError) as caught:
        parse_scenario(text + mission)
    assert caught.value.key_path == "mission.takeoff_altitude"
    assert problem in caught.value.problem
    assert "set it to at least 26, e.g. 35 for a 10 m climb" in caught.value.problem
    # One metre of climb is enough to fly.
    assert (
        parse_scenario(text + "mission: {takeoff_altitude: 26}\n").mission.takeoff_altitude_m == 26
    )
