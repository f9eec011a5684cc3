"""Batch overrides change one item of a list with an indexed key (``"stops[1]": {...}``),
as users expect; a whole list is still replaced by its plain key (docs/scenario-format.md)."""

from __future__ import annotations

import json

import yaml

from mavplan.batch import plan_task, read_manifest
from mavplan.batch.task import scenario_of
from tests.batch_scenes import TINY

STOPS = [{"position": [60, 20, 20], "hold": 2}, {"position": [160, 120, 25], "hold": 3}]


def manifest_with(tmp_path, *overrides):
    data = yaml.safe_load(TINY)
    data["stops"] = STOPS
    (tmp_path / "s.yaml").write_text(yaml.safe_dump(data))
    lines = [{"scenario": "s.yaml", "name": f"m{i}", "overrides": o} for i, o in enumerate(overrides)]
    manifest = tmp_path / "m.jsonl"
    manifest.write_text("\n".join(json.dumps(x) for x in lines) + "\n")
    return {t.name: t for t in read_manifest(manifest, ("plan",))}, manifest


def test_an_indexed_key_changes_one_stop_and_keeps_the_others(tmp_path):
    tasks, _ = manifest_with(tmp_path, {"stops[1]": {"hold": 30}})
    scenario = scenario_of(tasks["m0"])
    assert [s.hold_s for s in scenario.stops] == [2, 30]
    assert scenario.stops[1].position_m == (160, 120, 25)
    assert plan_task(tasks["m0"]).record["exit"] == 0


def test_a_plain_key_still_replaces_the_whole_list(tmp_path):
    tasks, _ = manifest_with(tmp_path, {"stops": [{"position": [60, 20, 20]}]})
    assert len(scenario_of(tasks["m0"]).stops) == 1


def test_an_index_past_the_list_is_refused_naming_the_key(tmp_path):
    tasks, manifest = manifest_with(tmp_path, {"stops[5]": {"hold": 1}})
    record = plan_task(tasks["m0"]).record
    assert record["exit"] == 2
    assert record["error"] == (
        f"{manifest} line 1: overrides.stops[5]: the scenario's stops has 2 items, so no "
        "item [5] to change"
    )


def test_a_problem_inside_an_indexed_override_names_its_key_path(tmp_path):
    tasks, manifest = manifest_with(tmp_path, {"stops[0]": {"hold": -1}})
    record = plan_task(tasks["m0"]).record
    assert record["exit"] == 2
    assert record["error"].startswith(f"{manifest} line 1: overrides.stops[0].hold:")
