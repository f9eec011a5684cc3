"""``mavplan batch``: manifests, overrides, result lines, resume, and a batch on a local Dask cluster.

Most tests call :func:`mavplan.batch.plan_task` (what a worker runs) and the manifest reader
directly, without Dask; one module-scoped batch of 36 missions runs on a LocalCluster of two
worker processes and the tests after it read what it wrote. Processes killed mid-batch and a
separately started scheduler are in ``sitl_tests/test_batch_cluster.py``.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from collections import Counter
from pathlib import Path

import pytest
import yaml
from hypothesis import given
from hypothesis import strategies as st

from mavplan.batch import (
    Batch,
    MissionTask,
    ResultsFile,
    iter_results,
    merge_overrides,
    plan_task,
    read_manifest,
    read_results,
    run,
)
from mavplan.batch.task import in_overrides
from mavplan.cli import main
from mavplan.errors import InputError, MavplanError
from tests.batch_scenes import TINY, result_lines, write_manifest, write_scenes
from tests.independent_check import check_files

FORMATS = ("plan", "waypoints")


def tasks_by_name(manifest: Path) -> dict[str, MissionTask]:
    return {t.name: t for t in read_manifest(manifest, FORMATS)}


# ------------------------------------------------------------------ overrides and validation


def test_overrides_merge_mappings_recursively_and_replace_lists_and_values():
    base = yaml.safe_load(TINY)
    merged = merge_overrides(
        base,
        {"goal": {"heading": 90}, "obstacles": [], "planner": {"seed": 7}, "clearance": 2},
    )
    assert merged["goal"] == {"position": [200, 150, 30], "heading": 90}
    assert merged["obstacles"] == []
    assert merged["planner"] == {"seed": 7}
    assert merged["clearance"] == 2
    assert base["goal"] == {"position": [200, 150, 30]}, "the scenario's own data is untouched"


def test_every_mission_of_the_manifest_ends_as_its_line_says_without_dask(tmp_path):
    manifest, expected = write_manifest(tmp_path, good=2, wall=1)
    tasks = tasks_by_name(manifest)
    assert set(tasks) == set(expected)
    for name, task in tasks.items():
        outcome = plan_task(task)
        want = expected[name]
        assert outcome.record["exit"] == want.exit, (name, outcome.record)
        assert outcome.record["name"] == name
        if want.exit == 0:
            assert set(outcome.files) == {f"{name}.plan", f"{name}.waypoints"}
            assert "error" not in outcome.record
        else:
            assert outcome.files == {}
            assert want.error in outcome.record["error"], (name, outcome.record["error"])


def test_an_override_problem_names_the_manifest_line_and_the_overrides_key(tmp_path):
    write_scenes(tmp_path)
    manifest = tmp_path / "jobs.jsonl"
    lines = [
        {"scenario": "tiny.yaml", "name": "a", "overrides": {"vehicle": {"frame": "tricopter"}}},
        {"scenario": "tiny.yaml", "name": "b", "overrides": {"obstacles": [{"type": "cone"}]}},
        {"scenario": "tiny.yaml", "name": "c", "overrides": {"goal": {"position": [10000, 0, 0]}}},
        {"scenario": "tiny.yaml", "name": "d", "overrides": {"planner": {"seed": float("nan")}}},
    ]
    manifest.write_text("\n".join(json.dumps(x) for x in lines) + "\n")
    errors = {n: plan_task(t).record for n, t in tasks_by_name(manifest).items()}
    assert all(r["exit"] == 2 for r in errors.values()), errors
    assert errors["a"]["error"].startswith(
        f"{manifest} line 1: overrides.vehicle.frame: unknown frame"
    )
    assert errors["b"]["error"].startswith(f"{manifest} line 2: overrides.obstacles[0].type:")
    assert errors["c"]["error"].startswith(
        f"{manifest} line 3: overrides.goal.position: outside bounds"
    )
    assert errors["d"]["error"].startswith(f"{manifest} line 4: overrides.planner.seed:")


def test_a_problem_the_overrides_did_not_write_names_the_scenario_file(tmp_path):
    write_scenes(tmp_path)
    manifest = tmp_path / "m.jsonl"
    # The overrides replace the obstacles with one on the file's start: the problem is at
    # start.position, a key the overrides did not write, so the file is named (with the line).
    manifest.write_text(
        json.dumps(
            {
                "scenario": "tiny.yaml",
                "name": "x",
                "overrides": {"obstacles": [{"type": "sphere", "center": [0, 0, 0], "radius": 3}]},
            }
        )
        + "\n"
    )
    record = plan_task(tasks_by_name(manifest)["x"]).record
    assert record["exit"] == 2
    assert record["error"].startswith(
        f"{tmp_path / 'tiny.yaml'} (with the overrides of {manifest} line 1): start.position:"
    ), record["error"]


def test_names_default_to_the_scenario_name_and_a_clash_gets_the_line_number(tmp_path):
    write_scenes(tmp_path)
    (tmp_path / "named.yaml").write_text("name: depot\n" + TINY)
    manifest = tmp_path / "m.jsonl"
    lines = [
        {"scenario": "tiny.yaml"},
        {"scenario": "named.yaml"},
        {"scenario": "tiny.yaml"},
        {"scenario": "tiny.yaml", "overrides": {"name": "depot"}},
        {"scenario": "tiny.yaml", "name": "order-1"},
        {"scenario": "named.yaml", "name": "order-1"},
    ]
    manifest.write_text("\n".join(json.dumps(x) for x in lines) + "\n")
    names = [t.name for t in read_manifest(manifest, FORMATS)]
    assert names == ["tiny", "depot", "tiny-3", "depot-4", "order-1", "order-1-6"]


def test_a_folder_manifest_is_every_scenario_file_in_it(tmp_path):
    folder = tmp_path / "scenes"
    folder.mkdir()
    (folder / "b.yaml").write_text(TINY)
    (folder / "a.json").write_text(json.dumps(yaml.safe_load(TINY)))
    (folder / "c.yml").write_text("name: b\n" + TINY)
    (folder / "notes.txt").write_text("not a scenario")
    tasks = read_manifest(folder, FORMATS)
    assert [(t.name, Path(t.scenario).name) for t in tasks] == [
        ("a", "a.json"),
        ("b", "b.yaml"),
        ("b-3", "c.yml"),
    ]
    assert all(plan_task(t).record["exit"] == 0 for t in tasks)


@pytest.mark.parametrize(
    ("make", "problem"),
    [
        (lambda d: d / "absent.jsonl", "no such manifest"),
        (lambda d: (d / "empty.jsonl").write_text("\n\n") and d / "empty.jsonl", "empty"),
        (lambda d: (d / "one.yaml").write_text(TINY) and d / "one.yaml", "mavplan plan"),
        (lambda d: (d / "none").mkdir() or d / "none", "no scenario files"),
    ],
)
def test_a_manifest_that_is_not_one_is_refused_with_exit_2(tmp_path, make, problem):
    manifest = make(tmp_path)
    with pytest.raises(InputError) as info:
        run(manifest, tmp_path / "out")
    assert problem in str(info.value) and info.value.exit_status == 2
    assert not (tmp_path / "out" / "batch.jsonl").exists()


def test_the_worker_needs_the_contents_not_the_files(tmp_path, monkeypatch):
    manifest, _ = write_manifest(tmp_path / "jobs", good=1, wall=0)
    task = tasks_by_name(manifest)["goal-2"]
    for f in (tmp_path / "jobs").iterdir():
        f.unlink()
    monkeypatch.chdir(tmp_path)
    outcome = plan_task(task)
    assert outcome.record["exit"] == 0, outcome.record
    assert outcome.record["files"] == ["goal-2/goal-2.plan", "goal-2/goal-2.waypoints"]


def test_a_batch_mission_is_the_same_mission_as_mavplan_plan_writes(tmp_path, capsys):
    manifest, _ = write_manifest(tmp_path, good=1, wall=0)
    task = tasks_by_name(manifest)["goal-3"]
    outcome = plan_task(task)
    scenario = merge_overrides(yaml.safe_load(TINY), task.overrides)
    scenario["name"] = "goal-3"
    (tmp_path / "goal-3.yaml").write_text(yaml.safe_dump(scenario))
    assert main(["plan", str(tmp_path / "goal-3.yaml"), "-o", str(tmp_path / "single")]) == 0
    for file_name, content in outcome.files.items():
        assert (tmp_path / "single" / file_name).read_bytes() == content, file_name


def test_small_missions_travel_in_chunks_of_a_fraction_of_a_second_and_shrink_at_the_end():
    from mavplan.batch.runner import CHUNK_MAX, _ChunkPace
    from mavplan.batch.task import TaskOutcome

    pace = _ChunkPace()
    assert pace.chunk_size(1000, 2) == 1, "one mission a task until the pace is known"
    pace.observe([TaskOutcome({"worker_time_s": 0.01}, {})] * 20)
    assert pace.chunk_size(1000, 2) == 20
    assert pace.chunk_size(12, 2) == 3, "the last missions are shared between the workers"
    pace.observe([TaskOutcome({"worker_time_s": 0.0}, {})] * 50)
    assert pace.chunk_size(10_000, 2) == CHUNK_MAX
    pace.observe([TaskOutcome({"worker_time_s": 2.0}, {})] * 30)
    assert pace.chunk_size(1000, 2) == 1, "slow missions go one by one"


# ------------------------------------------------------------------ the results file


def test_the_results_file_drops_a_torn_last_line_and_appends_whole_lines_after_it(tmp_path):
    path = tmp_path / "batch.jsonl"
    path.write_bytes(b'{"name": "a", "exit": 0}\n{"name": "b", "exit": 3}\n{"name": "c", "ex')
    results = ResultsFile(path)
    assert set(results.open()) == {"a", "b"}
    results.append({"name": "c", "exit": 0, "length_m": float("nan")})
    results.close()
    assert [json.loads(x) for x in path.read_text().splitlines()] == [
        {"name": "a", "exit": 0},
        {"name": "b", "exit": 3},
        {"name": "c", "exit": 0, "length_m": None},
    ]
    latest, length = read_results(path)
    assert latest["c"]["exit"] == 0 and length == path.stat().st_size


def test_a_second_batch_on_the_same_outdir_is_refused_while_the_first_runs(tmp_path):
    first = ResultsFile(tmp_path / "batch.jsonl")
    first.open()
    try:
        with pytest.raises(MavplanError, match="another mavplan batch"):
            ResultsFile(tmp_path / "batch.jsonl").open()
    finally:
        first.close()


def test_bad_options_are_refused_before_anything_runs(tmp_path, capsys):
    manifest, _ = write_manifest(tmp_path, good=1, wall=0)
    out = tmp_path / "out"
    with pytest.raises(InputError, match="unknown format 'pdf'"):
        Batch(manifest, out, formats="plan,pdf")
    assert main(["batch", str(manifest), "-o", str(out), "--workers", "0"]) == 2
    code = main(
        [
            "batch",
            str(manifest),
            "-o",
            str(out),
            "--workers",
            "2",
            "--scheduler",
            "tcp://127.0.0.1:1",
        ]
    )
    assert code == 2
    assert not out.exists()


def test_an_unreachable_scheduler_is_an_error_that_says_where(tmp_path):
    import socket

    manifest, _ = write_manifest(tmp_path, good=1, wall=0)
    with socket.socket() as probe:  # a loopback port nobody listens on
        probe.bind(("127.0.0.1", 0))
        address = f"tcp://127.0.0.1:{probe.getsockname()[1]}"
    with pytest.raises(MavplanError, match=f"cannot reach the Dask scheduler at {address}"):
        run(manifest, tmp_path / "out", scheduler=address, connect_timeout_s=2)
    assert len(result_lines(tmp_path / "out")) == 4, "only the client-side refusals"


# ------------------------------------------------------------------ a batch on a LocalCluster of 2


@pytest.fixture(scope="module")
def batch_run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("batch")
    manifest, expected = write_manifest(folder)
    outdir = folder / "out"
    seen = []
    landed = list(iter_results(manifest, outdir, workers=2, progress=seen.append))
    return manifest, expected, outdir, landed, seen


def test_a_batch_of_36_missions_on_two_workers_gives_each_its_result(batch_run):
    manifest, expected, outdir, landed, seen = batch_run
    assert len(expected) == 36
    lines = result_lines(outdir)
    assert Counter(line["name"] for line in lines) == Counter(set(expected)), "one line each"
    assert [r.record for r in landed] == lines, "the iterator yields the lines as written"
    for line in lines:
        want = expected[line["name"]]
        assert line["exit"] == want.exit, line
        folder = outdir / line["name"]
        if want.exit == 0:
            assert line["status"] == "ok" and line["mission_items"] > 0
            assert line["files"] == [
                str(folder / f"{line['name']}.plan"),
                str(folder / f"{line['name']}.waypoints"),
            ]
            assert all(Path(f).is_file() for f in line["files"])
        else:
            assert want.error in line["error"], line
            assert not folder.exists(), "a failed mission writes nothing"
    assert seen[-1].done == seen[-1].total == 36 and seen[-1].failed == 12
    assert max(p.running for p in seen) <= 2


def test_the_batch_files_pass_the_independent_checks_with_their_overrides(batch_run, tmp_path):
    manifest, expected, outdir, _, _ = batch_run
    tasks = tasks_by_name(manifest)
    for name in ("tiny", "tiny-7", "goal-0", "goal-3"):
        scenario = merge_overrides(yaml.safe_load(TINY), tasks[name].overrides)
        (tmp_path / f"{name}.yaml").write_text(yaml.safe_dump(scenario))
        report = check_files(
            tmp_path / f"{name}.yaml",
            outdir / name / f"{name}.plan",
            outdir / name / f"{name}.waypoints",
        )
        assert report.problems == [], (name, report.problems)
        goal = scenario["goal"]["position"]
        assert max(abs(a - b) for a, b in zip(report.flown_m[-1], goal, strict=True)) < 1.0


def test_a_rerun_skips_every_mission_and_reports_the_whole_manifest(batch_run, capsys):
    manifest, expected, outdir, _, _ = batch_run
    before = (outdir / "batch.jsonl").read_bytes()
    capsys.readouterr()
    assert main(["batch", str(manifest), "-o", str(outdir), "--json"]) == 3
    summary = json.loads(capsys.readouterr().out)
    assert summary["planned"] == 0 and summary["skipped"] == 36
    assert summary["workers"] == 0, "nothing to plan: no cluster started"
    assert summary["exits"] == {"0": 24, "2": 8, "3": 4}
    assert summary["exit_status"] == 3 and summary["failed"] == 12
    assert (outdir / "batch.jsonl").read_bytes() == before


def test_retry_failed_plans_the_failed_missions_again_and_only_them(batch_run):
    manifest, expected, outdir, _, _ = batch_run
    report = run(manifest, outdir, workers=1, retry_failed=True)
    assert report.planned == 12 and report.skipped == 24
    counts = Counter(line["name"] for line in result_lines(outdir))
    assert {n for n, c in counts.items() if c == 2} == {n for n, e in expected.items() if e.exit}
    assert {n for n, c in counts.items() if c == 1} == {
        n for n, e in expected.items() if not e.exit
    }
    assert report.exit_status == 3


def test_import_mavplan_batch_loads_no_dask():
    code = "import sys, mavplan, mavplan.batch, mavplan.cli; print(any(m.split('.')[0] in ('dask', 'distributed') for m in sys.modules))"
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, env={**os.environ}
    )
    assert out.stdout.strip() == "False"


def test_the_readme_manifest_runs_as_shown(tmp_path, monkeypatch, capsys):
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    section = readme[readme.index("## Many missions: `mavplan batch`") :]
    manifest_text = section.split("```json\n", 1)[1].split("```", 1)[0]
    shown = section.split("```\nbatch: ", 1)[1].split("```", 1)[0].strip().splitlines()
    (tmp_path / "missions").symlink_to(Path(__file__).resolve().parents[1] / "missions")
    (tmp_path / "orders.jsonl").write_text(manifest_text)
    monkeypatch.chdir(tmp_path)
    capsys.readouterr()
    code = main(["batch", "orders.jsonl", "-o", "out", "--workers", "2"])
    printed = capsys.readouterr().out.strip().splitlines()
    assert code == 2
    rate = r"[0-9.]+ missions/s"
    assert re.sub(rate, "", printed[0]) == re.sub(rate, "", "batch: " + shown[0])
    assert printed[1:] == shown[1:]


# ------------------------------------------------------------------ properties

_keys = st.sampled_from(["goal", "start", "planner", "seed", "position", "obstacles", "x"])
_leaves = st.one_of(st.integers(-5, 5), st.lists(st.integers(0, 3), max_size=3), st.none())
_trees = st.recursive(_leaves, lambda kids: st.dictionaries(_keys, kids, max_size=4), max_leaves=12)
_mappings = st.dictionaries(_keys, _trees, max_size=4)


def _leaf_paths(tree, prefix=""):
    """(dotted path, value) of every non-mapping value (an empty mapping merges, replaces nothing)."""
    if isinstance(tree, dict):
        for key, value in tree.items():
            yield from _leaf_paths(value, f"{prefix}.{key}" if prefix else key)
    else:
        yield prefix, tree


def _get(tree, path):
    for key in path.split("."):
        tree = tree[key]
    return tree


def _has(tree, path):
    for key in path.split("."):
        if not isinstance(tree, dict) or key not in tree:
            return False
        tree = tree[key]
    return True


@given(base=_mappings, overrides=_mappings)
def test_every_override_leaf_wins_and_every_other_leaf_of_the_file_stays(base, overrides):
    merged = merge_overrides(base, overrides)
    for path, value in _leaf_paths(overrides):
        assert _get(merged, path) == value
        assert in_overrides(path, overrides)
    for path, value in _leaf_paths(base):
        parts = path.split(".")
        prefixes = [".".join(parts[: i + 1]) for i in range(len(parts))]
        # A file value stays unless the overrides name it or replace something above it.
        if not any(
            _has(overrides, p) and not isinstance(_get(overrides, p), dict) for p in prefixes
        ) and not _has(overrides, path):
            assert _get(merged, path) == value


@given(
    records=st.lists(
        st.fixed_dictionaries({"name": st.text(min_size=1, max_size=8), "exit": st.integers(0, 5)}),
        min_size=1,
        max_size=8,
    ),
    cut=st.integers(0, 10_000),
)
def test_a_results_file_cut_anywhere_reads_back_as_its_whole_lines(records, cut):
    import tempfile

    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "batch.jsonl"
        results = ResultsFile(path)
        results.open()
        for record in records:
            results.append(record)
        results.close()
        raw = path.read_bytes()
        cut = min(cut, len(raw))
        path.write_bytes(raw[:cut])
        whole = raw[: raw.rfind(b"\n", 0, cut) + 1] if cut else b""
        latest, length = read_results(path)
        assert length == len(whole)
        expected = {}
        for line in whole.splitlines():
            record = json.loads(line)
            expected[record["name"]] = record
        assert latest == expected


def _building_geojson(x0: float, y0: float, x1: float, y1: float, height_m: float) -> str:
    """One building footprint near the tiny scene's origin (lat 47, lon 8), as RFC 7946 text."""
    import math

    def lonlat(x, y):
        return [8.0 + x / (111_320.0 * math.cos(math.radians(47.0))), 47.0 + y / 111_320.0]

    ring = [lonlat(x0, y0), lonlat(x1, y0), lonlat(x1, y1), lonlat(x0, y1), lonlat(x0, y0)]
    feature = {
        "type": "Feature",
        "properties": {"name": "shed", "height": height_m},
        "geometry": {"type": "Polygon", "coordinates": [ring]},
    }
    return json.dumps({"type": "FeatureCollection", "features": [feature]})


def test_geojson_files_travel_with_the_task_and_the_worker_needs_none_of_the_files(
    tmp_path, monkeypatch
):
    jobs = tmp_path / "jobs"
    (jobs / "scenes").mkdir(parents=True)
    (tmp_path / "maps").mkdir()
    (jobs / "scenes" / "near.geojson").write_text(_building_geojson(150, 110, 170, 130, 20))
    (tmp_path / "maps" / "far.geojson").write_text(_building_geojson(20, 120, 40, 140, 30))
    scenario = TINY.replace(
        "planner:",
        "  - {type: geojson, file: near.geojson}\n"
        "  - {type: geojson, file: ../../maps/far.geojson}\nplanner:",
    )
    (jobs / "scenes" / "town.yaml").write_text(scenario)
    (jobs / "m.jsonl").write_text(json.dumps({"scenario": "scenes/town.yaml"}) + "\n")
    (task,) = read_manifest(jobs / "m.jsonl", FORMATS)
    assert set(task.attachments) == {"near.geojson", "../../maps/far.geojson"}
    assert task.attachments["near.geojson"] == (jobs / "scenes" / "near.geojson").read_bytes()

    pytest.importorskip("mavplan.scenario.geojson", reason="this mavplan has no geojson obstacles")
    for folder in (jobs / "scenes", tmp_path / "maps"):
        for f in folder.iterdir():
            f.unlink()
    monkeypatch.chdir(tmp_path)
    record = plan_task(task).record
    assert record["exit"] == 0, record


def test_every_format_of_the_registry_comes_back_from_a_task(tmp_path):
    from mavplan.outputs import FORMATS

    manifest, _ = write_manifest(tmp_path, good=1, wall=0)
    task = read_manifest(manifest, tuple(FORMATS))[0]
    outcome = plan_task(task)
    assert outcome.record["exit"] == 0, outcome.record
    assert list(outcome.files) == [
        f"{task.name}{suffix}"
        for f in FORMATS.values()
        for suffix in (f.suffix, *(more for more, _ in f.also))
    ]
    assert all(outcome.files.values())


def test_an_outdir_that_cannot_hold_the_results_is_refused_with_exit_2(tmp_path, capsys):
    manifest, _ = write_manifest(tmp_path, good=1, wall=0)
    (tmp_path / "taken").write_text("a file, not a folder")
    assert main(["batch", str(manifest), "-o", str(tmp_path / "taken")]) == 2
    assert "cannot write the results here" in capsys.readouterr().err


def test_temporaries_a_killed_batch_left_in_a_mission_folder_are_removed(tmp_path):
    manifest, _ = write_manifest(tmp_path, good=1, wall=0)
    task = tasks_by_name(manifest)["goal-1"]
    folder = tmp_path / "out" / "goal-1"
    folder.mkdir(parents=True)
    stale = [".goal-1.plan.4242.0badcafe.tmp", ".goal-1.waypoints.4242.0badcafe.old"]
    for name in [*stale, "notes.txt", ".goal-1.plan.keep"]:
        (folder / name).write_text("x")
    batch = Batch(manifest, tmp_path / "out")
    results = ResultsFile(tmp_path / "out" / "batch.jsonl")
    results.open()
    try:
        batch._write(results, task, plan_task(task))
    finally:
        results.close()
    assert sorted(p.name for p in folder.iterdir()) == sorted(
        [".goal-1.plan.keep", "goal-1.plan", "goal-1.waypoints", "notes.txt"]
    )


def test_a_pipeline_that_stops_early_leaves_a_batch_the_next_run_completes(tmp_path):
    manifest, expected = write_manifest(tmp_path, good=8, wall=0)
    outdir = tmp_path / "out"
    for result in iter_results(manifest, outdir, workers=1):
        if result.ok:
            break
    first = result_lines(outdir)
    assert 0 < len(first) < len(expected)
    report = run(manifest, outdir, workers=1)  # the first run's lock and cluster are gone
    assert Counter(r["name"] for r in result_lines(outdir)) == Counter(set(expected))
    assert report.skipped == len(first)
