"""Hostile inputs, round 2: paths that are not regular files, map data past the limits, and
batch lines that are bad in any way. Each is refused with exit 2, naming the file (and the
key that named it), before anything is read from it and with nothing written; a bad batch
line fails alone, with its own result line, and the good lines still plan.

A FIFO with no writer would block a reader for good and ``/dev/zero`` never ends: the
readers open every file with ``O_NONBLOCK`` and check it is a regular file first
(``mavplan/inputs.py``). No test here depends on wall-clock speed.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from mavplan.batch import ResultsFile, plan_task, read_manifest, read_results
from mavplan.batch.manifest import MAX_NAME_BYTES, safe_stem
from mavplan.cli import main
from mavplan.inputs import FileProblem, read_regular_file
from mavplan.scenario import schema
from tests.batch_scenes import TINY, write_scenes

BASE = {
    "vehicle": {"frame": "quad", "autopilot": "px4"},
    "origin": {"lat": 47.0, "lon": 8.0, "alt": 400},
    "start": {"position": [0, 0, 0]},
    "goal": {"position": [100, 0, 20]},
    "bounds": {"min": [-10, -60, 0], "max": [110, 60, 50]},
    "clearance": 3,
}


@pytest.fixture
def fifo(tmp_path: Path) -> Path:
    path = tmp_path / "pipe"
    os.mkfifo(path)
    return path


def plan(tmp_path: Path, scenario: Path, capsys) -> tuple[int, str, list[str]]:
    out = tmp_path / "out"
    status = main(["plan", str(scenario), "-o", str(out)])
    written = sorted(p.name for p in out.iterdir()) if out.is_dir() else []
    return status, capsys.readouterr().err, written


def with_geojson(tmp_path: Path, file: str) -> Path:
    data = dict(BASE, obstacles=[{"type": "geojson", "file": file, "height": 10}])
    path = tmp_path / "scene.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.mark.parametrize(
    ("make", "words"),
    [
        (lambda tmp, fifo: Path("/dev/zero"), "is a character device, not a regular file"),
        (lambda tmp, fifo: fifo.rename(tmp / "s.yaml"), "is a FIFO (named pipe), not a regular"),
        (lambda tmp, fifo: (tmp / "d.yaml").mkdir() or tmp / "d.yaml", "is a folder, not a"),
    ],
    ids=["device", "fifo", "folder"],
)
def test_a_scenario_path_that_is_not_a_regular_file_is_refused_before_it_is_read(
    tmp_path, fifo, capsys, make, words
):
    path = make(tmp_path, fifo)
    status, err, written = plan(tmp_path, path, capsys)
    assert status == 2
    assert f"{path}: {words}" in err
    assert written == []


@pytest.mark.parametrize("target", ["/dev/zero", "FIFO"])
def test_a_geojson_file_that_is_a_device_or_a_fifo_is_refused_naming_the_key(
    tmp_path, fifo, capsys, target
):
    file = str(fifo) if target == "FIFO" else target
    scenario = with_geojson(tmp_path, file)
    status, err, written = plan(tmp_path, scenario, capsys)
    assert status == 2
    assert f"{scenario}: obstacles[0].file: {file} is a" in err
    assert "not a regular file" in err
    assert written == []


def test_a_mission_file_that_is_a_fifo_is_refused_by_show(tmp_path, capsys):
    path = tmp_path / "m.plan"
    os.mkfifo(path)
    assert main(["show", str(path), "-o", str(tmp_path / "m.png")]) == 2
    assert f"{path}: is a FIFO (named pipe), not a regular file" in capsys.readouterr().err
    assert not (tmp_path / "m.png").exists()


def test_a_signing_key_that_is_a_fifo_is_refused(tmp_path, fifo, capsys):
    scenario = tmp_path / "tiny.yaml"
    scenario.write_text(TINY)
    status = main(["upload", str(scenario), "--sim", "--signing-key", str(fifo)])
    assert status == 2
    assert f"{fifo}: is a FIFO (named pipe), not a regular file" in capsys.readouterr().err


def test_the_obstacle_limit_counts_every_feature_of_a_geojson_file(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(schema, "MAX_OBSTACLES", 5)
    features = [
        {
            "type": "Feature",
            "properties": {"radius": 1},
            "geometry": {"type": "Point", "coordinates": [8.0 + 0.0001 * i, 47.0004]},
        }
        for i in range(6)
    ]
    (tmp_path / "points.geojson").write_text(
        json.dumps({"type": "FeatureCollection", "features": features})
    )
    status, err, written = plan(tmp_path, with_geojson(tmp_path, "points.geojson"), capsys)
    assert status == 2
    assert "obstacles[0]: with the features of points.geojson the scene has 6 obstacles" in err
    assert written == []


def test_the_reader_never_reads_past_its_bound(tmp_path):
    path = tmp_path / "big.yaml"
    path.write_bytes(b"x" * 1001)
    with pytest.raises(FileProblem, match="is 1,001 bytes; at most 1,000 are read"):
        read_regular_file(path, max_bytes=1000, what="a test")
    assert read_regular_file(path, max_bytes=1001, what="a test") == b"x" * 1001


# ----------------------------------------------------------------------------- batch


def test_bad_batch_lines_fail_alone_with_their_own_result_lines(tmp_path, fifo, capsys):
    write_scenes(tmp_path)
    geo = dict(yaml.safe_load(TINY))
    geo["obstacles"] = [{"type": "geojson", "file": "town.geojson"}]
    (tmp_path / "geo.yaml").write_text(yaml.safe_dump(geo))
    long_name = "n" * 1_000_000
    lines = [
        {"scenario": "tiny.yaml", "name": "good"},
        {"scenario": str(fifo), "name": "from-a-fifo"},
        {"scenario": "geo.yaml", "name": "device", "overrides": {"obstacles": [
            {"type": "geojson", "file": "/dev/zero"}]}},
        {"scenario": "tiny.yaml", "name": long_name},
        {"scenario": "tiny.yaml", "name": "COM1"},
        {"scenario": "x" * 5000 + ".yaml", "name": "long-path"},
    ]
    manifest = tmp_path / "m.jsonl"
    manifest.write_text("\n".join(json.dumps(x) for x in lines) + "\n")
    records = {t.name: plan_task(t).record for t in read_manifest(manifest, ("plan",))}
    assert records["good"]["exit"] == 0
    assert records["from-a-fifo"]["exit"] == 2
    assert "is a FIFO (named pipe), not a regular file" in records["from-a-fifo"]["error"]
    assert records["device"]["exit"] == 2
    assert "/dev/zero is a character device" in records["device"]["error"]
    assert records["long-path"]["exit"] == 2
    assert "File name too long" in records["long-path"]["error"]
    unsafe = {n: r for n, r in records.items() if n.startswith("line-")}
    assert sorted(unsafe) == ["line-4", "line-5"]
    assert all(r["exit"] == 2 for r in unsafe.values())
    assert f"1,000,000 bytes of UTF-8; at most {MAX_NAME_BYTES}" in unsafe["line-4"]["error"]
    assert len(unsafe["line-4"]["error"]) < 400, "the message quotes the name, shortened"
    assert "device name on Windows (COM1)" in unsafe["line-5"]["error"]


def test_a_batch_runs_past_a_fifo_line_and_writes_every_result_line(tmp_path, fifo, capsys):
    write_scenes(tmp_path)
    manifest = tmp_path / "m.jsonl"
    manifest.write_text(
        json.dumps({"scenario": "tiny.yaml", "name": "good"})
        + "\n"
        + json.dumps({"scenario": str(fifo), "name": "pipe"})
        + "\n"
    )
    out = tmp_path / "out"
    status = main(["batch", str(manifest), "-o", str(out), "--workers", "1"])
    assert status == 2
    lines = {r["name"]: r for r in map(json.loads, (out / "batch.jsonl").read_text().splitlines())}
    assert lines["good"]["exit"] == 0 and (out / "good" / "good.plan").is_file()
    assert lines["pipe"]["exit"] == 2


def test_a_manifest_that_is_a_fifo_is_refused(tmp_path, capsys):
    manifest = tmp_path / "m.jsonl"
    os.mkfifo(manifest)
    assert main(["batch", str(manifest), "-o", str(tmp_path / "out")]) == 2
    assert f"{manifest}: is a FIFO (named pipe), not a regular file" in capsys.readouterr().err


def test_a_scenario_name_is_made_safe_for_every_file_system():
    assert safe_stem("Zurich: drop 1/2 <east>") == "Zurich_ drop 1_2 _east_"
    assert safe_stem("..hidden. ") == "hidden"
    assert safe_stem("aux.yaml") == "aux.yaml_"
    assert len(safe_stem("é" * 500).encode()) <= MAX_NAME_BYTES


class Clock:
    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


def test_result_lines_are_synced_once_a_second_and_on_close_not_once_a_line(tmp_path):
    clock = Clock()
    results = ResultsFile(tmp_path / "batch.jsonl", clock=clock)
    results.open()
    for i in range(100):
        results.append({"name": f"m{i}", "exit": 0})
        clock.now += 0.001
    assert results.syncs == 0
    clock.now += 1.0
    results.append({"name": "late", "exit": 0})
    assert results.syncs == 1
    for i in range(300):
        results.append({"name": f"n{i}", "exit": 0})
    assert results.syncs == 2, "every 256 lines at the most"
    results.close()
    assert results.syncs == 3
    assert len(read_results(tmp_path / "batch.jsonl")[0]) == 401


def test_every_result_line_written_survives_a_kill_9_of_the_batch(tmp_path):
    path = tmp_path / "batch.jsonl"
    code = (
        "import os, signal, sys\n"
        "from mavplan.batch import ResultsFile\n"
        f"r = ResultsFile({str(path)!r}); r.open()\n"
        "for i in range(500): r.append({'name': f'm{i}', 'exit': 0})\n"
        "os.kill(os.getpid(), signal.SIGKILL)\n"
    )
    done = subprocess.run([sys.executable, "-c", code], env=dict(os.environ), timeout=120)
    assert done.returncode == -9
    assert sorted(read_results(path)[0]) == sorted(f"m{i}" for i in range(500))


def test_sim_says_it_runs_only_once_its_port_is_bound(capsys):
    import socket

    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen(1)
        port = taken.getsockname()[1]
        status = main(
            ["sim", "--connect", f"tcpin:127.0.0.1:{port}", "--frame", "quad", "--autopilot", "px4"]
        )
    err = capsys.readouterr().err
    assert status == 2
    assert f"--connect: 'tcpin:127.0.0.1:{port}': cannot open" in err
    assert "simulated" not in err, "nothing may say the vehicle runs"
