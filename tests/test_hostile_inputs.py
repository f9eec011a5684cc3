"""Hostile input through the CLI: each class refused with exit 2, the file and key named, and
nothing written; and the readers fuzzed with random bytes and random structures.

The limits are listed in docs/scenario-format.md ("Limits"). No test here depends on
wall-clock speed: inputs that used to cost minutes are refused before the work starts, and
that is what the tests see (the refusal and its message).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mavplan.cli import main
from mavplan.errors import InputError
from mavplan.mission.files import read_mission_file
from mavplan.mission.plan_file import parse_plan
from mavplan.mission.waypoints_file import parse_waypoints
from mavplan.scenario import parse_scenario, parse_scenario_data

FIXTURES = Path(__file__).parent / "fixtures"
MISSIONS = FIXTURES / "missions"

BASE = {
    "vehicle": {"frame": "quad", "autopilot": "px4"},
    "origin": {"lat": 24.12, "lon": 120.67, "alt": 80},
    "start": {"position": [0, 0, 0]},
    "goal": {"position": [100, 0, 20]},
    "bounds": {"min": [-10, -10, 0], "max": [110, 10, 50]},
    "clearance": 3,
}


def scenario_text(**changes) -> str:
    data = json.loads(json.dumps(BASE))
    for dotted, value in changes.items():
        parts = dotted.split("__")
        node = data
        for part in parts[:-1]:
            node = node.setdefault(part, {})
        node[parts[-1]] = value
    return yaml.safe_dump(data, default_flow_style=None)


def run_plan(tmp_path: Path, text: str, *extra: str, name: str = "case.yaml"):
    """``mavplan plan`` on ``text``; returns (exit status, stderr, files written)."""
    path = tmp_path / name
    path.write_text(text, encoding="utf-8", errors="surrogatepass")
    out = tmp_path / "out"
    status = main(["plan", str(path), "-o", str(out), *extra])
    written = sorted(p.name for p in out.iterdir()) if out.is_dir() else []
    return status, path, written


def assert_refused(capsys, status, source, key_path, words):
    err = capsys.readouterr().err
    assert status == 2, err
    assert f"{source}: {key_path}: " in err if key_path else f"{source}: " in err, err
    assert words in err, err
    assert "unexpected error" not in err and "Traceback" not in err


# --------------------------------------------------------------------------- scenario numbers

SCENARIO_CASES = [
    # (changes to BASE, key path, words of the message)
    ({"vehicle__cruise_speed": 1e-300}, "vehicle.cruise_speed", "must be at least 0.1 m/s"),
    ({"mission__acceptance_radius": 1e40}, "mission.acceptance_radius", "must be <= 100"),
    ({"mission__acceptance_radius": 5}, "mission.acceptance_radius", "must be <= clearance (3 m)"),
    ({"goal__position": [1e15, 0, 20]}, "goal.position[0]", "must be within [-100000, 100000] m"),
    ({"bounds__max": [1e15, 10, 50]}, "bounds.max[0]", "must be within [-100000, 100000] m"),
    ({"mission__takeoff_altitude": 9e6}, "mission.takeoff_altitude", "must be inside bounds"),
    ({"planner__step": 1e-4}, "planner.step", "must be >= 0.000132 m, got 0.0001"),
    ({"mission__path_tolerance": 1e-9}, "mission.path_tolerance", "must be >= 0.0132 m"),
    ({"planner__timeout": 1e300}, "planner.timeout", "must be <= 3600"),
    ({"planner__max_iterations": 10**12}, "planner.max_iterations", "must be <= 1000000"),
    ({"mission__max_items": 70000}, "mission.max_items", "must be <= 65535"),
    ({"planner__seed": 2**64}, "planner.seed", "must be <= 18446744073709551615"),
    (
        {"clearance": 0, "mission__acceptance_radius": 0.5},
        "mission.acceptance_radius",
        "must be <= clearance (0 m)",
    ),
    ({"mission__acceptance_radius": 0.01}, "mission.acceptance_radius", "must be at least 0.1 m"),
    ({"clearance": 5000}, "clearance", "must be <= 1000"),
    ({"name": "語" * 70}, "name", "must be at most 200 bytes in UTF-8, got 210"),
    ({"name": "x" * 300}, "name", "must be at most 100 characters"),
    (
        {
            "obstacles": [
                {"type": "prism", "polygon": [[50 + i % 2, i] for i in range(50_001)], "z": [0, 5]}
            ]
        },
        "obstacles[0].polygon",
        "has 50001 vertices; a prism has at most 50000",
    ),
]


@pytest.mark.parametrize(("changes", "key_path", "words"), SCENARIO_CASES)
def test_scenario_number_out_of_its_range_is_refused_and_nothing_written(
    tmp_path, capsys, changes, key_path, words
):
    status, path, written = run_plan(tmp_path, scenario_text(**changes))
    assert_refused(capsys, status, path, key_path, words)
    assert written == []


@pytest.mark.parametrize(
    ("text", "key_path", "words"),
    [
        (
            scenario_text().replace("clearance: 3", "clearance: " + "9" * 400),
            "line ",
            "a number of 400 characters",
        ),
        (
            scenario_text().replace("clearance: 3", "clearance: 1e99999999"),
            "clearance",
            "inf is not allowed",
        ),
        (
            scenario_text().replace("clearance: 3", "clearance: 1e400"),
            "clearance",
            "inf is not allowed",
        ),
        (
            json.dumps({**BASE, "name": "\udcff"}),
            "name",
            "lone UTF-16 surrogate",
        ),
        (
            "a: &a [1, 1, 1, 1, 1, 1, 1, 1, 1, 1]\n"
            + "".join(
                f"{c}: &{c} [{', '.join(['*' + p] * 10)}]\n"
                for p, c in zip("abcdefg", "bcdefgh", strict=True)
            )
            + scenario_text(),
            "line ",
            "the document expands to more than 3,000,000 values",
        ),
        ("[" * 100_000 + "]" * 100_000, "", "nested more than 64 levels deep"),
    ],
    ids=["400-digits", "1e99999999", "1e400", "lone-surrogate", "alias-bomb", "deep-json"],
)
def test_scenario_text_that_would_cost_unbounded_work_is_refused(
    tmp_path, capsys, text, key_path, words
):
    status, path, written = run_plan(
        tmp_path, text, name="case.json" if text.startswith(("{", "[")) else "case.yaml"
    )
    err = capsys.readouterr().err
    assert status == 2, err
    assert str(path) in err and words in err and key_path in err, err
    assert "unexpected error" not in err
    assert written == []


def test_a_10000_vertex_self_intersecting_footprint_is_refused_saying_where(tmp_path, capsys):
    # 10,000 vertices are within the limit (50,000 a prism): GEOS finds the crossing.
    star = [[50 + 5 * math.cos(i * 2.1), 5 * math.sin(i * 2.1)] for i in range(10_000)]
    text = scenario_text(obstacles=[{"type": "prism", "polygon": star, "z": [0, 5]}])
    status, path, _ = run_plan(tmp_path, text)
    assert_refused(capsys, status, path, "obstacles[0].polygon", "is self-intersecting")


def test_a_self_intersecting_footprint_says_where(tmp_path, capsys):
    bow_tie = [[40, -5], [60, 5], [60, -5], [40, 5]]
    status, path, _ = run_plan(
        tmp_path, scenario_text(obstacles=[{"type": "prism", "polygon": bow_tie, "z": [0, 5]}])
    )
    assert_refused(
        capsys,
        status,
        path,
        "obstacles[0].polygon",
        "is self-intersecting (edges cross or touch near [50, 0])",
    )


# --------------------------------------------------------------------------- valid edge cases plan


@pytest.mark.parametrize(
    "changes",
    [
        {"goal__position": [100, 0, 0], "mission__end": "land"},  # on the floor, z = 0
        {"goal__position": [110, 10, 50]},  # a corner of bounds
        {"start__position": [-10, -10, 0], "goal__position": [110, 10, 20]},
        {"goal__position": [1, 0, 10]},  # 1 m away in an empty scene
    ],
    ids=["floor", "corner", "start-and-goal-on-corners", "one-metre"],
)
def test_a_goal_validation_accepts_plans(tmp_path, capsys, changes):
    status, _, written = run_plan(tmp_path, scenario_text(**changes))
    assert status == 0, capsys.readouterr().err
    assert written == ["case.plan", "case.waypoints"]
    back = read_mission_file(tmp_path / "out" / "case.plan")
    assert back.items


# --------------------------------------------------------------------------- plan flags


def test_output_naming_an_existing_file_is_refused(tmp_path, capsys):
    (tmp_path / "file").write_text("keep")
    path = tmp_path / "s.yaml"
    path.write_text(scenario_text())
    for target in (tmp_path / "file", tmp_path / "file" / "sub"):
        status = main(["plan", str(path), "-o", str(target)])
        err = capsys.readouterr().err
        assert status == 2 and "-o: " in err and "-o takes a directory" in err, err
    assert (tmp_path / "file").read_text() == "keep"


def test_negative_seed_is_refused(tmp_path, capsys):
    path = tmp_path / "s.yaml"
    path.write_text(scenario_text())
    status = main(["plan", str(path), "-o", str(tmp_path / "out"), "--seed", "-1"])
    err = capsys.readouterr().err
    assert status == 2 and "--seed: must be a whole number from 0" in err, err
    assert not (tmp_path / "out").exists()


# --------------------------------------------------------------------------- mission files


def plan_document() -> dict:
    return json.loads((MISSIONS / "px4_quad_land.plan").read_text())


def plan_with(change) -> str:
    document = plan_document()
    change(document)
    return json.dumps(document).replace("12345.678", "1e400")  # json.dumps would write Infinity


PLAN_CASES = [
    (
        lambda d: d["mission"].__setitem__("cruiseSpeed", 12345.678),
        "mission.cruiseSpeed",
        "inf is not allowed",
    ),
    (
        lambda d: d["mission"]["items"][2]["params"].__setitem__(6, 1e39),
        "mission.items[2].params[6]",
        "altitude 1e+39 m is outside [-10000, 20000] m",
    ),
    (
        lambda d: d["mission"]["items"][1]["params"].__setitem__(0, 1e39),
        "mission.items[1].params[0]",
        "does not fit a MAVLink float32 field",
    ),
    (
        lambda d: d["mission"]["items"][3]["params"].__setitem__(6, 9_000_000),
        "mission.items[3].params[6]",
        "outside [-10000, 20000] m",
    ),
    (
        lambda d: d["mission"]["items"][1]["params"].__setitem__(1, 1e30),
        "mission.items[1].params[1]",
        "DO_CHANGE_SPEED speed 1e+30 m/s is above 100 m/s",
    ),
    (
        lambda d: d["mission"]["items"][1].__setitem__("command", 400),
        "mission.items[1].command",
        "command 400 (MAV_CMD_COMPONENT_ARM_DISARM) is not a mission command",
    ),
    (
        lambda d: d["mission"]["plannedHomePosition"].__setitem__(2, 1e39),
        "mission.plannedHomePosition[2]",
        "outside [-10000, 20000] m",
    ),
]


@pytest.mark.parametrize(("change", "key_path", "words"), PLAN_CASES)
def test_plan_value_a_vehicle_cannot_take_is_refused_before_upload(
    tmp_path, capsys, change, key_path, words
):
    path = tmp_path / "m.plan"
    path.write_text(plan_with(change))
    status = main(["upload", str(path), "--sim"])
    assert_refused(capsys, status, path, key_path, words)


@pytest.mark.parametrize(
    ("text", "words"),
    [
        ("[" * 100_000 + "]" * 100_000, "nested more than 32 deep"),
        ('{"fileType": "Plan", "version": ' + "1" * 400 + "}", "a number of 400 characters"),
        ('{"fileType": "Plan", "version": 1e99999999}', "is Infinity; only version 1"),
    ],
    ids=["deep", "400-digits", "1e99999999"],
)
def test_plan_text_that_would_cost_unbounded_work_is_refused(tmp_path, capsys, text, words):
    path = tmp_path / "m.plan"
    path.write_text(text)
    status = main(["upload", str(path), "--sim"])
    assert_refused(capsys, status, path, "", words)


def waypoints_with(line: int, field: int, value: str) -> str:
    lines = (MISSIONS / "px4_quad_land.waypoints").read_text().splitlines()
    fields = lines[line].split("\t")
    fields[field] = value
    lines[line] = "\t".join(fields)
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize(
    ("line", "field", "value", "words"),
    [
        (2, 0, "1" * 5000, "field 1 (index) must be a whole number from 0 to 65535"),
        (2, 0, "١", "field 1 (index) must be a whole number"),
        (2, 8, "1e999990", "field 9 (latitude) must be a number of degrees"),
        (2, 8, "4" * 5000, "field 9 (latitude) must be a number of degrees"),
        (2, 10, "9000000", "field 11 altitude 9000000 m is outside [-10000, 20000] m"),
        (2, 4, "1e39", "field 5 (param1) 1e+39 does not fit a MAVLink float32 field"),
        (2, 3, "400", "command 400 (MAV_CMD_COMPONENT_ARM_DISARM) is not a mission command"),
    ],
    ids=[
        "5000-digit-index",
        "arabic-digit",
        "1e999990",
        "5000-digit-lat",
        "altitude",
        "float32",
        "arm",
    ],
)
def test_waypoints_value_is_refused_naming_the_line_and_field(
    tmp_path, capsys, line, field, value, words
):
    path = tmp_path / "m.waypoints"
    path.write_text(waypoints_with(line, field, value))
    status = main(["upload", str(path), "--sim", "--autopilot", "px4"])
    assert_refused(capsys, status, path, f"line {line + 1}", words)


def test_waypoints_nan_is_written_as_mission_planner_reads_it_and_both_spellings_read():
    text = (MISSIONS / "px4_quad_land.waypoints").read_text()
    assert "\tNaN\t" in text and "\tnan\t" not in text
    lower = parse_waypoints(text.replace("\tNaN\t", "\tnan\t"), "x.waypoints")
    upper = parse_waypoints(text, "x.waypoints")
    assert math.isnan(upper.items[0].params[3]) and math.isnan(lower.items[0].params[3])


def test_parse_scenario_data_validates_a_mapping_with_its_source():
    data = json.loads(json.dumps(BASE))
    assert parse_scenario_data(data, "runs/row-7.yaml", Path("runs")).name == "row-7"
    data["clearance"] = -1
    with pytest.raises(InputError, match=r"^<batch 7>: clearance: must be >= 0, got -1"):
        parse_scenario_data(data, "<batch 7>")


# --------------------------------------------------------------------------- fuzzing the readers

json_values = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(-(10**30), 10**30)
    | st.floats()
    | st.text(max_size=10)
    | st.sampled_from(["Plan", "SimpleItem", "prism", "quad", "px4", "NaN"]),
    lambda children: (
        st.lists(children, max_size=5)
        | st.dictionaries(
            st.text(max_size=12) | st.sampled_from(list(BASE) + ["mission", "items", "params"]),
            children,
            max_size=6,
        )
    ),
    max_leaves=25,
)
FUZZ = settings(
    max_examples=120,
    derandomize=True,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)


def only_input_errors(read, text: str) -> None:
    try:
        read(text)
    except InputError as err:
        assert err.exit_status == 2 and err.problem


READERS = {
    "scenario": lambda t: parse_scenario(t, "fuzz.yaml"),
    "plan": lambda t: parse_plan(t, "fuzz.plan"),
    "waypoints": lambda t: parse_waypoints(t, "fuzz.waypoints"),
}


@pytest.mark.parametrize("reader", sorted(READERS))
@FUZZ
@given(raw=st.binary(max_size=2000))
def test_random_bytes_give_an_input_error_or_a_result(reader, raw):
    only_input_errors(READERS[reader], raw.decode("utf-8", errors="replace"))


@pytest.mark.parametrize("reader", sorted(READERS))
@FUZZ
@given(value=json_values)
def test_random_json_structures_give_an_input_error_or_a_result(reader, value):
    only_input_errors(READERS[reader], json.dumps(value))


@FUZZ
@given(value=json_values, extra=st.text(alphabet="&*!|>-:[]{} \n\tabc01eE.+", max_size=60))
def test_random_yaml_structures_give_an_input_error_or_a_result(value, extra):
    only_input_errors(READERS["scenario"], yaml.safe_dump(value) + extra)


@FUZZ
@given(
    fields=st.lists(
        st.lists(st.text(alphabet="0123456789.-+eEnaN١ ,", max_size=12), min_size=12, max_size=12),
        max_size=5,
    )
)
def test_random_waypoints_lines_give_an_input_error_or_a_result(fields):
    text = "QGC WPL 110\n" + "".join("\t".join(f) + "\n" for f in fields)
    only_input_errors(READERS["waypoints"], text)
