"""The Python API a pipeline developer scripts against: every top-level name typed for a
type checker, errors a program can act on (fields, one tree, picklable), no ``**options``,
bad arguments refused as ``InputError`` and no process-wide side effects."""

from __future__ import annotations

import ast
import importlib
import inspect
import os
import pickle
import re
import socket
import subprocess
import sys
from pathlib import Path

import pytest

import mavplan
from mavplan import errors

ROOT = Path(__file__).resolve().parent.parent


def _type_checking_names() -> set[str]:
    tree = ast.parse((ROOT / "mavplan" / "__init__.py").read_text())
    names: set[str] = set()
    for node in tree.body:
        if isinstance(node, ast.If) and getattr(node.test, "id", None) == "TYPE_CHECKING":
            for stmt in node.body:
                assert isinstance(stmt, ast.ImportFrom)
                names.update(alias.asname or alias.name for alias in stmt.names)
    return names


def test_every_exported_name_is_typed_for_a_type_checker_and_resolves_at_run_time():
    exported = set(mavplan.__all__) - {"__version__"}
    assert _type_checking_names() == exported
    for name in exported:
        module, attribute = mavplan._EXPORTS[name]
        assert getattr(mavplan, name) is getattr(importlib.import_module(module), attribute)


def test_an_unknown_top_level_name_is_an_attribute_error():
    with pytest.raises(AttributeError, match="no_such_function"):
        mavplan.no_such_function  # noqa: B018


CLIENT = """\
import mavplan
from mavplan import MavplanError, PlannedMission, load_scenario, plan_mission

scenario = load_scenario("missions/paper-case-1.yaml")
planned: PlannedMission = plan_mission(scenario)
reveal_type(mavplan.plan_mission)
reveal_type(mavplan.run_batch)
reveal_type(planned.mission)
try:
    pass
except MavplanError as exc:
    status: int = exc.exit_status
mavplan.no_such_function
"""


@pytest.mark.slow
def test_a_client_script_type_checks_strictly_with_real_types(tmp_path):
    script = tmp_path / "client.py"
    script.write_text(CLIENT)
    done = subprocess.run(
        [sys.executable, "-m", "mypy", "--strict", "--follow-imports=silent",
         "--no-incremental", "--cache-dir", str(tmp_path / "cache"), str(script)],
        capture_output=True, text=True, env={**os.environ, "MYPYPATH": str(ROOT)},
        timeout=600,
    )  # fmt: skip
    out = done.stdout
    assert '"def (scenario: mavplan.scenario.types.Scenario' in out, out
    assert re.search(r"-> mavplan\.pipeline(\.\w+)?\.PlannedMission", out), out
    assert "-> mavplan.batch.runner.BatchReport" in out
    assert 'Revealed type is "mavplan.mission.items.Mission"' in out
    assert 'client.py:13: error: Module has no attribute "no_such_function"' in out
    assert "Found 1 error in 1 file" in out, out


def test_every_error_class_is_one_tree_with_fields_and_survives_pickling():
    raised = [
        errors.InputError("a.yaml", "goal.position", "outside bounds"),
        errors.PlanningError("too far", reason="battery", needed_wh=80.5, usable_wh=59.2),
        errors.LinkError("no answer", part="fence", holds="the new mission"),
        errors.MissionRejectedError("refused", mav_result=4, part="mission"),
    ]
    for error in raised:
        assert isinstance(error, errors.MavplanError)
        back = pickle.loads(pickle.dumps(error))
        assert type(back) is type(error) and str(back) == str(error)
        assert back.fields() == error.fields()
    assert raised[1].to_dict() == {
        "status": "no_path",
        "exit": 3,
        "error": "too far",
        "reason": "battery",
        "needed_wh": 80.5,
        "usable_wh": 59.2,
    }
    assert raised[3].fields()["mav_result_name"] == "MAV_MISSION_NO_SPACE"
    assert raised[0].to_dict()["key_path"] == "goal.position"


def test_plan_mission_refuses_a_mission_past_the_battery_with_both_numbers():
    import yaml

    from mavplan.pipeline import plan_mission
    from mavplan.scenario import parse_scenario_data

    data = yaml.safe_load((ROOT / "missions" / "paper-case-1.yaml").read_text())
    data["vehicle"]["battery_wh"] = 20
    scenario = parse_scenario_data(data, "paper-case-1.yaml")
    with pytest.raises(errors.PlanningError) as caught:
        plan_mission(scenario)
    assert caught.value.reason == "battery" and caught.value.exit_status == 3
    unchecked = plan_mission(scenario, check_battery=False)
    assert unchecked.estimate is not None and not unchecked.estimate.within_battery
    assert caught.value.needed_wh == pytest.approx(unchecked.estimate.energy_wh)
    assert caught.value.usable_wh == pytest.approx(unchecked.estimate.usable_wh)
    assert caught.value.needed_wh > caught.value.usable_wh


def test_batch_entry_points_take_named_arguments_only():
    from mavplan import batch

    for function in (batch.run, batch.iter_results):
        kinds = {p.kind for p in inspect.signature(function).parameters.values()}
        assert inspect.Parameter.VAR_KEYWORD not in kinds, function


@pytest.mark.parametrize(
    ("options", "named"),
    [
        ({"workers": "2"}, "workers (--workers)"),
        ({"workers": True}, "workers (--workers)"),
        ({"workers": 0}, "workers (--workers)"),
        ({"scheduler": 8786}, "scheduler (--scheduler)"),
        ({"retry_failed": "yes"}, "retry_failed"),
        ({"progress": 3}, "progress"),
    ],
)
def test_a_batch_argument_of_the_wrong_type_is_an_input_error_naming_it(tmp_path, options, named):
    from mavplan import batch

    with pytest.raises(errors.InputError, match=named.replace("(", r"\(").replace(")", r"\)")):
        batch.run(tmp_path / "m.jsonl", tmp_path / "out", **options)
    assert not (tmp_path / "out").exists(), "nothing is written"


def test_opening_a_connection_leaves_the_process_environment_alone(monkeypatch):
    from mavplan.link.connection import open_connection

    monkeypatch.delenv("MAVLINK20", raising=False)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    conn = open_connection(f"udpin:127.0.0.1:{port}")
    try:
        assert "MAVLINK20" not in os.environ
    finally:
        conn.close()


def test_a_misspelt_upload_argument_is_refused_before_connecting():
    from mavplan.link.client import upload_mission
    from mavplan.mission.files import read_mission_file

    mission = read_mission_file(ROOT / "tests" / "fixtures" / "missions" / "px4_quad_land.plan")
    # No vehicle listens there: a connection attempt would wait 10 s for a heartbeat first.
    with pytest.raises(errors.InputError, match="forse"):
        upload_mission("udpin:127.0.0.1:9", mission, forse=True)
    with pytest.raises(errors.InputError, match="connect_kwargs"):
        upload_mission("udpin:127.0.0.1:9", mission, connect_kwargs={"baudrate": 1})


@pytest.mark.parametrize("timeout", [0, -1.0, float("nan"), "10", True])
def test_a_bad_heartbeat_time_out_is_an_input_error(timeout):
    from mavplan.link.client import connect

    with pytest.raises(errors.InputError, match="heartbeat_timeout_s"):
        connect("udpin:127.0.0.1:9", heartbeat_timeout_s=timeout)
