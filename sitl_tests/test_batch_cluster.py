"""``mavplan batch`` with real processes: killed half-way, on a separately started Dask
scheduler and workers (127.0.0.1), with a worker killed mid-batch, and its terminal progress bar.

Nothing here depends on speed: every wait is bounded and generous, and the assertions are
about what a user finds in OUTDIR afterwards.
"""

from __future__ import annotations

import contextlib
import json
import os
import pty
import signal
import socket
import subprocess
import sys
import threading
import time
from collections import Counter
from pathlib import Path

import pytest

from mavplan.batch import plan_task, read_manifest, run
from tests.batch_scenes import SLOW_WALL, result_lines, write_manifest, write_scenes

# Each test starts Dask clusters and kills workers: tens of seconds alone, minutes on a busy
# machine. Under the slow marker, with a time-out that holds with both cores loaded.
pytestmark = [pytest.mark.slow, pytest.mark.timeout(1200)]

REPO = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "PYTHONPATH": os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")])}
WAIT_S = 180.0  # the machine is shared: a cluster may take long to start


def wait_for(condition, what: str, timeout_s: float = WAIT_S, every_s: float = 0.01):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = condition()
        if value:
            return value
        time.sleep(every_s)
    raise AssertionError(f"timed out after {timeout_s:.0f} s waiting for {what}")


def count_lines(outdir: Path) -> int:
    try:
        return (outdir / "batch.jsonl").read_bytes().count(b"\n")
    except FileNotFoundError:
        return 0


def batch_command(*args: str) -> list[str]:
    return [sys.executable, "-m", "mavplan.cli", "batch", *args]


def stop(process: subprocess.Popen) -> None:
    if process.poll() is None:
        process.terminate()
        try:
            process.wait(timeout=20)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait(timeout=20)


def files_under(outdir: Path) -> dict[str, bytes]:
    return {
        str(p.relative_to(outdir)): p.read_bytes()
        for p in outdir.glob("*/*")
        if p.is_file() and not p.name.startswith(".")
    }


def test_a_batch_killed_half_way_resumes_and_plans_nothing_twice(tmp_path):
    manifest, expected = write_manifest(tmp_path, good=80, wall=4)
    outdir = tmp_path / "out"
    batch = subprocess.Popen(
        batch_command(str(manifest), "-o", str(outdir), "--workers", "2"),
        env=ENV,
        start_new_session=True,  # its own process group: the kill takes the workers too
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        wait_for(lambda: count_lines(outdir) >= 10 or batch.poll() is not None, "10 result lines")
        os.killpg(batch.pid, signal.SIGKILL)
    finally:
        batch.wait(timeout=60)
    before = result_lines(outdir)
    assert 10 <= len(before) < len(expected), "the kill must land half-way"
    assert max(Counter(r["name"] for r in before).values()) == 1
    for record in before:  # a result line means its files are there, whole
        for f in record.get("files", []):
            assert Path(f).stat().st_size > 0
    files_before = files_under(outdir)

    report = run(manifest, outdir, workers=2)

    after = result_lines(outdir)
    assert after[: len(before)] == before, "the lines written before the crash stay as they were"
    assert Counter(r["name"] for r in after) == Counter(set(expected)), "one line per mission"
    assert report.planned == len(expected) - len(before)
    assert report.skipped == len(before)
    assert {r["name"]: r["exit"] for r in after} == {n: e.exit for n, e in expected.items()}
    files_after = files_under(outdir)
    for name, content in files_before.items():  # planned again only if it had no line: same bytes
        assert files_after[name] == content, name
    assert set(files_after) == {
        f"{n}/{n}.{suffix}"
        for n, e in expected.items()
        if e.exit == 0
        for suffix in ("plan", "waypoints")
    }
    assert not list(outdir.glob("*/.*")), "no temporary file is left behind"
    assert report.exit_status == 3


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


@pytest.fixture(scope="module")
def dask_cluster(tmp_path_factory):
    """``dask scheduler`` and two ``dask worker`` processes (no nanny), all on 127.0.0.1."""
    from distributed import Client

    logs = tmp_path_factory.mktemp("dask")
    address = f"tcp://127.0.0.1:{_free_port()}"
    # Every listening socket on loopback, the HTTP routes on free ports (not 0.0.0.0:8787).
    loopback = ["--host", "127.0.0.1", "--no-dashboard", "--dashboard-address", "127.0.0.1:0"]
    commands = {
        "scheduler": ["scheduler", "--port", address.rsplit(":", 1)[1], *loopback],
        **{
            name: ["worker", address, "--name", name, "--nthreads", "1", "--nworkers", "1"]
            + ["--no-nanny", *loopback]
            for name in ("w1", "w2")
        },
    }
    processes: dict[str, subprocess.Popen] = {}
    with contextlib.ExitStack() as files:
        try:
            for name, command in commands.items():
                processes[name] = subprocess.Popen(
                    [sys.executable, "-m", "dask", *command],
                    env=ENV,
                    stdout=subprocess.DEVNULL,
                    stderr=files.enter_context(open(logs / f"{name}.log", "wb")),
                )
                if name == "scheduler":
                    client = wait_for(
                        lambda: _try_client(Client, address), "the scheduler", every_s=0.5
                    )
            client.wait_for_workers(2, timeout=WAIT_S)
            yield address, client, processes
            client.close()
        finally:
            for name in ("w1", "w2", "scheduler"):
                if name in processes:
                    stop(processes[name])


def _try_client(client_class, address):
    try:
        return client_class(address, timeout="5s")
    except (OSError, TimeoutError):
        return None


def listening_addresses(pids) -> set[str]:
    import psutil

    return {
        c.laddr.ip
        for pid in pids
        for c in psutil.Process(pid).net_connections(kind="inet")
        if c.status == psutil.CONN_LISTEN
    }


def test_a_batch_runs_on_a_separately_started_scheduler_through_the_cli(tmp_path, dask_cluster):
    address, _, processes = dask_cluster
    assert listening_addresses(p.pid for p in processes.values()) == {"127.0.0.1"}
    manifest, expected = write_manifest(tmp_path, good=6, wall=2)
    outdir = tmp_path / "out"
    done = subprocess.run(
        batch_command(str(manifest), "-o", str(outdir), "--scheduler", address, "--json"),
        env=ENV,
        capture_output=True,
        text=True,
        timeout=WAIT_S,
    )
    assert done.returncode == 3, done.stderr
    summary = json.loads(done.stdout)
    assert summary["scheduler"] == address and summary["workers"] == 2
    assert summary["missions"] == len(expected) and summary["planned"] == len(expected)
    lines = result_lines(outdir)
    assert {r["name"]: r["exit"] for r in lines} == {n: e.exit for n, e in expected.items()}
    # The workers got contents and sent back bytes: the client wrote what a worker renders.
    for task in read_manifest(manifest, ("plan", "waypoints")):
        if expected[task.name].exit == 0:
            for file_name, content in plan_task(task).files.items():
                assert (outdir / task.name / file_name).read_bytes() == content


def test_a_worker_killed_mid_batch_loses_no_mission(tmp_path, dask_cluster):
    address, client, processes = dask_cluster
    write_scenes(tmp_path)
    lines, slow_lines = [], set()
    for k in range(30):
        lines.append(
            {"scenario": "tiny.yaml", "name": f"quick-{k}", "overrides": {"planner": {"seed": k}}}
        )
        if k % 5 == 0:  # a mission that keeps its worker busy for a second (then exit 3)
            lines.append({"scenario": "tiny.yaml", "name": f"slow-{k}", "overrides": SLOW_WALL})
            slow_lines.add(len(lines))
    manifest = tmp_path / "manifest.jsonl"
    manifest.write_text("\n".join(json.dumps(x) for x in lines) + "\n")
    outdir = tmp_path / "out"
    batch = subprocess.Popen(
        batch_command(str(manifest), "-o", str(outdir), "--scheduler", address),
        env=ENV,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        w1 = next(a for a, w in client.scheduler_info()["workers"].items() if w["name"] == "w1")

        def w1_on_a_slow_mission():
            keys = client.processing().get(w1, ())
            lines_now = {  # keys name the manifest lines of their chunk: mavplan-batch-TOKEN-3_4_5
                int(line)
                for k in keys
                if str(k).startswith("mavplan-batch-")
                for line in str(k).rsplit("-", 1)[1].split("_")
            }
            return lines_now & slow_lines

        victims = wait_for(w1_on_a_slow_mission, "w1 to plan a slow mission", every_s=0.02)
        processes["w1"].send_signal(signal.SIGKILL)
        processes["w1"].wait(timeout=30)
        assert batch.wait(timeout=WAIT_S) == 3
    finally:
        stop(batch)
    records = result_lines(outdir)
    assert Counter(r["name"] for r in records) == Counter(x["name"] for x in lines)
    by_line = {r["line"]: r for r in records}
    for line in victims:  # the killed worker's mission was planned again elsewhere, to its end
        assert by_line[line]["exit"] == 3 and "no collision-free path" in by_line[line]["error"]
    assert all(r["exit"] == 0 for r in records if r["name"].startswith("quick-"))


def test_the_progress_bar_shows_on_a_terminal(tmp_path):
    manifest, expected = write_manifest(tmp_path, good=3, wall=1)
    master, slave = pty.openpty()
    seen = bytearray()

    def read_terminal() -> None:  # drain it as it comes, so the bar never blocks on a full pty
        while True:
            try:
                chunk = os.read(master, 65536)
            except OSError:  # the other side closed: everything was read
                return
            if not chunk:
                return
            seen.extend(chunk)

    reader = threading.Thread(target=read_terminal, daemon=True)
    reader.start()
    try:
        batch = subprocess.Popen(
            batch_command(str(manifest), "-o", str(tmp_path / "out"), "--workers", "1"),
            env=ENV,
            stdout=subprocess.PIPE,
            stderr=slave,
        )
        os.close(slave)
        stdout, _ = batch.communicate(timeout=WAIT_S)
        reader.join(timeout=30)
    finally:
        os.close(master)
    text = seen.decode()
    assert batch.returncode == 3
    failed = sum(e.exit != 0 for e in expected.values())
    assert f"{len(expected)}/{len(expected)} done, {failed} failed" in text, text
    assert "/s, " in text and " left" in text and "\r" in text
    assert "batch [" not in stdout.decode(), "the bar goes to stderr only"
    assert f"batch: {len(expected)} missions" in stdout.decode()


def test_a_local_worker_killed_mid_batch_is_restarted_and_loses_no_mission(tmp_path):
    import psutil

    write_scenes(tmp_path)
    lines = [
        {"scenario": "tiny.yaml", "name": f"m-{k}", "overrides": {"planner": {"seed": k}}}
        for k in range(40)
    ]
    lines[5:5] = [
        {"scenario": "tiny.yaml", "name": f"slow-{k}", "overrides": SLOW_WALL} for k in range(4)
    ]
    manifest = tmp_path / "manifest.jsonl"
    manifest.write_text("\n".join(json.dumps(x) for x in lines) + "\n")
    killed: list[int] = []
    seen_addresses: set[str] = set()

    def kill_a_worker(progress) -> None:
        if killed or progress.done < 3:
            return
        workers = [
            p
            for p in psutil.Process().children(recursive=True)
            if any("spawn_main" in part for part in p.cmdline())
        ]
        assert workers, "the local cluster's worker processes"
        seen_addresses.update(listening_addresses([os.getpid(), *(w.pid for w in workers)]))
        workers[0].send_signal(signal.SIGKILL)
        killed.append(workers[0].pid)

    report = run(manifest, tmp_path / "out", workers=2, progress=kill_a_worker)
    assert killed
    assert seen_addresses == {"127.0.0.1"}, "the local cluster listens on loopback only"
    records = result_lines(tmp_path / "out")
    assert Counter(r["name"] for r in records) == Counter(x["name"] for x in lines)
    assert {r["name"]: r["exit"] for r in records} == {
        x["name"]: 3 if x["name"].startswith("slow-") else 0 for x in lines
    }
    assert report.exit_status == 3


def test_a_mission_that_kills_every_worker_it_runs_on_fails_alone(tmp_path):
    import dask

    from tests.batch_scenes import plan_or_crash

    write_scenes(tmp_path)
    lines = [{"scenario": "tiny.yaml", "name": f"m-{k}"} for k in range(12)]
    lines.insert(1, {"scenario": "tiny.yaml", "name": "crash"})
    manifest = tmp_path / "manifest.jsonl"
    manifest.write_text("\n".join(json.dumps(x) for x in lines) + "\n")
    # The in-process scheduler of the local cluster gives up on a task after 1 worker death.
    with dask.config.set({"distributed.scheduler.allowed-failures": 1}):
        report = run(manifest, tmp_path / "out", workers=2, task_function=plan_or_crash)
    records = {r["name"]: r for r in result_lines(tmp_path / "out")}
    assert set(records) == {x["name"] for x in lines}
    assert records["crash"]["exit"] == 1
    assert "died each time it was tried" in records["crash"]["error"]
    assert all(r["exit"] == 0 for n, r in records.items() if n != "crash")
    assert report.exit_status == 1
