"""The batch client: manifest -> Dask tasks -> files and result lines, with resume.

The client reads the manifest and the scenarios, hands whole missions to Dask workers
(:func:`mavplan.batch.task.plan_task`), writes each finished mission's files all or nothing
(:func:`mavplan.outputs.write_files_atomic`) into ``OUTDIR/NAME/`` and only then appends its
result line to ``OUTDIR/batch.jsonl`` (:class:`~mavplan.batch.results.ResultsFile`). A crash
at any point therefore leaves, for every mission, either its files and its line, or no line
(and at most files that the rerun writes again, identically for the same seed).

Dask is imported only when a run has missions to plan: ``import mavplan.batch`` is cheap.
Workers that die are Dask's business first: the scheduler moves their tasks to other workers,
up to ``distributed.scheduler.allowed-failures`` deaths per task, and ``retries`` re-runs a
task whose worker raised. A chunk Dask gives up on is split into single missions, and a single
mission is tried for a second round before its result becomes the failure (exit 1): Dask
blames a death on every task the worker held, innocent ones included.
"""

from __future__ import annotations

import collections
import contextlib
import itertools
import logging
import math
import os
import queue
import re
import secrets
import threading
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mavplan.batch.manifest import RESULTS_NAME, read_manifest
from mavplan.batch.results import ResultsFile
from mavplan.batch.task import MissionTask, TaskOutcome, plan_task, plan_tasks, warm_up
from mavplan.errors import InputError, MavplanError

log = logging.getLogger("mavplan.batch")

#: Tasks kept submitted per worker thread: enough that a worker never waits for the client
#: to write the previous missions' files, few enough that the scheduler is not flooded.
TASKS_PER_THREAD = 3

#: Dask settings of the local cluster (its scheduler runs in this process).
LOCAL_CLUSTER_CONFIG = {
    # No dashboard, so no use for the workers' sampling profiler, which costs a planning
    # worker some 10 % of its CPU (measured with tools/bench_batch.py).
    "distributed.worker.profile.enabled": False,
    # One task on a worker at a time: when a worker dies, the only task Dask blames is the
    # one it was running (with the default 1.1, a one-thread worker holds two).
    "distributed.scheduler.worker-saturation": 1.0,
}

#: Missions are sent in chunks of about this many seconds of work: Dask spends a few
#: milliseconds on every task, which a 10 ms mission would feel and a 0.2 s task does not.
CHUNK_TARGET_S = 0.2

#: The most missions one task carries.
CHUNK_MAX = 32


class _ChunkPace:
    """How many missions a task carries: one at first, then CHUNK_TARGET_S of measured work.

    The mean is of the workers' own times per mission (an exponential average, so a batch
    whose missions grow slower is followed), and chunks shrink towards the end of a batch so
    that every worker gets a share of the last missions.
    """

    def __init__(self) -> None:
        self.mean_s: float | None = None

    def observe(self, outcomes: Sequence[TaskOutcome]) -> None:
        for outcome in outcomes:
            t = outcome.record.get("worker_time_s")
            if isinstance(t, int | float) and t >= 0:
                self.mean_s = t if self.mean_s is None else 0.8 * self.mean_s + 0.2 * t

    def chunk_size(self, remaining: int, threads: int) -> int:
        if self.mean_s is None:
            return 1
        size = int(CHUNK_TARGET_S / max(self.mean_s, 1e-4))
        return max(1, min(size, CHUNK_MAX, remaining // (2 * max(1, threads))))


#: How many failed missions a :class:`BatchReport` lists, in manifest order (the results file
#: has them all).
FAILURES_KEPT = 20


@dataclass(frozen=True)
class MissionResult:
    """One finished mission: its result line (as written) and the files written for it."""

    name: str
    exit: int
    record: dict[str, Any]
    files: tuple[Path, ...] = ()

    @property
    def ok(self) -> bool:
        return self.exit == 0


@dataclass(frozen=True)
class Progress:
    """Where a running batch is: counts of this run, and its pace since planning started."""

    total: int  # missions this run plans (the manifest's minus those skipped)
    done: int  # finished in this run, whatever their exit
    failed: int  # of those, exit != 0
    running: int  # being planned now (at most the workers' thread count)
    skipped: int  # already had a result line
    elapsed_s: float  # since the first mission was submitted

    @property
    def missions_per_s(self) -> float:
        return self.done / self.elapsed_s if self.elapsed_s > 0 else 0.0

    @property
    def eta_s(self) -> float | None:
        rate = self.missions_per_s
        return (self.total - self.done) / rate if rate > 0 else None


def _clock(seconds: float | None) -> str:
    if seconds is None or not math.isfinite(seconds):
        return "--:--"
    seconds = int(round(seconds))
    hours, rest = divmod(seconds, 3600)
    return f"{hours}:{rest // 60:02d}:{rest % 60:02d}" if hours else f"{rest // 60}:{rest % 60:02d}"


def format_progress(progress: Progress, width: int = 24) -> str:
    """One line of progress: bar, done/total, failed, running, rate and time left.

    >>> format_progress(Progress(total=40, done=10, failed=2, running=2, skipped=0, elapsed_s=5.0))
    'batch [######..................] 10/40 done, 2 failed, 2 running, 2.0/s, 0:15 left'
    """
    filled = int(width * progress.done / progress.total) if progress.total else width
    bar = "#" * filled + "." * (width - filled)
    return (
        f"batch [{bar}] {progress.done}/{progress.total} done, {progress.failed} failed, "
        f"{progress.running} running, {progress.missions_per_s:.1f}/s, "
        f"{_clock(progress.eta_s)} left"
    )


@dataclass
class BatchReport:
    """What a batch run did, and the state of the whole manifest after it.

    ``exits`` and ``exit_status`` cover every mission of the manifest, including those an
    earlier run finished (skipped now): exit 0 only when all of them succeeded, else the
    largest exit among them.
    """

    manifest: str
    outdir: Path
    results_path: Path
    missions: int = 0
    planned: int = 0
    skipped: int = 0
    exits: dict[int, int] = field(default_factory=dict)
    exit_status: int = 0
    elapsed_s: float = 0.0  # the whole run, cluster start and shutdown included
    startup_s: float = 0.0  # reading the manifest and starting (or reaching) the cluster
    planning_s: float = 0.0  # from the first task submitted to the last result line written
    workers: int = 0
    scheduler: str = ""
    failures: list[dict[str, Any]] = field(default_factory=list)

    @property
    def ok(self) -> int:
        return self.exits.get(0, 0)

    @property
    def failed(self) -> int:
        return self.missions - self.ok

    @property
    def missions_per_s(self) -> float:
        return self.planned / self.planning_s if self.planning_s > 0 else 0.0

    def as_json(self) -> dict[str, Any]:
        """The ``mavplan batch --json`` object."""
        return {
            "status": "ok" if self.exit_status == 0 else "failed",
            "exit_status": self.exit_status,
            "manifest": self.manifest,
            "outdir": str(self.outdir),
            "results": str(self.results_path),
            "missions": self.missions,
            "ok": self.ok,
            "failed": self.failed,
            "planned": self.planned,
            "skipped": self.skipped,
            "exits": {str(k): v for k, v in sorted(self.exits.items())},
            "workers": self.workers,
            "scheduler": self.scheduler,
            "elapsed_s": round(self.elapsed_s, 3),
            "startup_s": round(self.startup_s, 3),
            "planning_s": round(self.planning_s, 3),
            "missions_per_s": round(self.missions_per_s, 3),
            "failures": self.failures,
        }


def _cpu_count() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:
        return os.cpu_count() or 1


def _check_formats(formats: str | Sequence[str]) -> tuple[str, ...]:
    from mavplan.outputs import parse_formats

    try:
        return parse_formats(formats if isinstance(formats, str) else ",".join(formats))
    except ValueError as exc:
        raise InputError("--formats", "", str(exc)) from None


def _check_options(workers, scheduler, retry_failed, progress, retries, connect_timeout_s) -> None:
    """Refuse an option of the wrong type or range with an InputError (exit 2) naming it, as
    the API's and the CLI's own (``--workers``) names, before any work starts."""
    import math

    def refuse(name: str, problem: str) -> InputError:
        return InputError(name, "", problem)

    if workers is not None and (
        isinstance(workers, bool) or not isinstance(workers, int) or workers < 1
    ):
        raise refuse("workers (--workers)", f"must be a whole number of at least 1, got {workers!r}")
    if scheduler is not None and not isinstance(scheduler, str):
        raise refuse("scheduler (--scheduler)", f"must be an address string, got {scheduler!r}")
    if not isinstance(retry_failed, bool):
        raise refuse("retry_failed", f"must be True or False, got {retry_failed!r}")
    if progress is not None and not callable(progress):
        raise refuse("progress", f"must be a callable taking a Progress, got {progress!r}")
    if isinstance(retries, bool) or not isinstance(retries, int) or retries < 0:
        raise refuse("retries", f"must be a whole number of at least 0, got {retries!r}")
    if (
        isinstance(connect_timeout_s, bool)
        or not isinstance(connect_timeout_s, int | float)
        or not math.isfinite(connect_timeout_s)
        or connect_timeout_s <= 0
    ):
        raise refuse("connect_timeout_s", f"must be a number of seconds > 0, got {connect_timeout_s!r}")


class _Engine:
    """A Dask client on a local cluster (started and stopped here) or on a given scheduler."""

    def __init__(self, workers: int | None, scheduler: str | None, connect_timeout_s: float):
        from distributed import Client, LocalCluster

        self.cluster = None
        if scheduler:
            log.info("connecting to the Dask scheduler at %s", scheduler)
            try:
                self.client = Client(scheduler, timeout=connect_timeout_s)
            except (OSError, TimeoutError) as exc:
                raise MavplanError(
                    f"cannot reach the Dask scheduler at {scheduler} within "
                    f"{connect_timeout_s:g} s: {exc}"
                ) from None
            self.address = scheduler
        else:
            import dask

            n = workers or _cpu_count()
            log.info("starting a local Dask cluster of %d worker process(es)", n)
            try:
                with dask.config.set(LOCAL_CLUSTER_CONFIG):
                    self.cluster = LocalCluster(
                        n_workers=n,
                        threads_per_worker=1,  # planning is pure Python: one mission a process
                        processes=True,
                        host="127.0.0.1",
                        dashboard_address=None,
                        # The scheduler's HTTP routes (health, metrics) still listen: on a
                        # free loopback port, not on 8787, which another cluster may hold.
                        scheduler_kwargs={"dashboard": False, "dashboard_address": "127.0.0.1:0"},
                        silence_logs=logging.ERROR,
                    )
            except Exception as exc:
                # e.g. a script read from stdin: worker processes re-import the main script.
                raise MavplanError(
                    f"cannot start {n} local Dask worker process(es): {type(exc).__name__}: "
                    f"{exc} (a script that calls mavplan.batch must be a file, guarded by "
                    f"if __name__ == '__main__')"
                ) from None
            self.client = Client(self.cluster)
            self.address = "local"
        self._threads_at = 0.0
        self._threads = 1
        # Import the planner on every worker now, all at once, rather than in each worker's
        # first mission (a remote worker that cannot import mavplan fails here, clearly).
        try:
            self.client.run(warm_up)
        except Exception as exc:
            self.close()
            raise MavplanError(
                f"the Dask workers cannot run mavplan (is it installed there?): "
                f"{type(exc).__name__}: {exc}"
            ) from None

    def threads(self) -> int:
        """The cluster's worker threads now (asked at most once a second)."""
        now = time.monotonic()
        if now - self._threads_at > 1.0:
            # A busy or reconnecting scheduler: keep the last count.
            with contextlib.suppress(Exception):
                self._threads = max(1, sum(self.client.nthreads().values()))
            self._threads_at = now
        return self._threads

    def close(self) -> None:
        try:
            self.client.close()
        finally:
            if self.cluster is not None:
                self.cluster.close()


class Batch:
    """One run of a batch: iterate it for each mission's :class:`MissionResult` as it lands.

    Args:
        manifest: a folder of scenario files or a JSON Lines file (``docs/scenario-format.md``).
        outdir: where ``NAME/`` folders and ``batch.jsonl`` go.
        workers: worker processes of the local cluster (default: the machine's cores).
        scheduler: ``tcp://HOST:PORT`` of an existing Dask scheduler (no local cluster).
        formats: output formats, ``"plan,waypoints"`` or a sequence of names.
        retry_failed: plan again the missions whose last result has ``exit`` != 0.
        progress: called with a :class:`Progress` after each mission (and at the start).
        retries: Dask re-runs of a task whose worker raised instead of answering.
        connect_timeout_s: how long to try reaching ``scheduler``.
        task_function: what a worker runs on a chunk of missions (default
            :func:`~mavplan.batch.task.plan_tasks`); a module-level function the workers can
            import, e.g. one that wraps it with logging, or a test's worker crash.

    After iterating, :attr:`report` holds the :class:`BatchReport`.
    """

    def __init__(
        self,
        manifest: str | os.PathLike,
        outdir: str | os.PathLike,
        *,
        workers: int | None = None,
        scheduler: str | None = None,
        formats: str | Sequence[str] = ("plan", "waypoints"),
        retry_failed: bool = False,
        progress: Callable[[Progress], None] | None = None,
        retries: int = 2,
        connect_timeout_s: float = 30.0,
        task_function: Callable[[list[MissionTask]], list[TaskOutcome]] = plan_tasks,
    ):
        _check_options(workers, scheduler, retry_failed, progress, retries, connect_timeout_s)
        self.manifest = str(manifest)
        self.outdir = Path(outdir)
        self.workers = workers
        self.scheduler = scheduler
        self.formats = _check_formats(formats)
        self.retry_failed = retry_failed
        self.progress = progress
        self.retries = retries
        self.connect_timeout_s = connect_timeout_s
        self.task_function = task_function
        self.report = BatchReport(self.manifest, self.outdir, self.outdir / RESULTS_NAME)

    def __iter__(self) -> Iterator[MissionResult]:
        from mavplan.extras import require

        t_start = time.perf_counter()
        # Before anything is read or written: without Dask no batch can run, and an empty
        # batch.jsonl left behind would look like a run that planned nothing.
        require("distributed", extra="batch", feature="mavplan batch")
        tasks = read_manifest(self.manifest, self.formats)
        report = self.report
        report.missions = len(tasks)
        results = ResultsFile(report.results_path)
        prior = results.open()
        final_exit: dict[str, int] = {}
        final_error: dict[str, str] = {}
        for task in tasks:
            if task.name in prior:
                final_exit[task.name] = _exit_of(prior[task.name])
                if final_exit[task.name] != 0:
                    final_error[task.name] = str(prior[task.name].get("error") or "")
        todo = [
            t
            for t in tasks
            if t.name not in prior or (self.retry_failed and final_exit[t.name] != 0)
        ]
        report.skipped = len(tasks) - len(todo)
        local = [t for t in todo if t.error is not None]
        remote = [t for t in todo if t.error is None]
        counts = {"done": 0, "failed": 0}

        def account(result: MissionResult) -> MissionResult:
            final_exit[result.name] = result.exit
            if result.exit != 0:
                final_error[result.name] = str(result.record.get("error") or "")
            counts["done"] += 1
            counts["failed"] += result.exit != 0
            report.planned = counts["done"]
            return result

        engine = None
        try:
            # Missions the client already knows are invalid need no worker.
            for task in local:
                yield account(self._write(results, task, plan_task(task)))
            if remote:
                engine = _Engine(self.workers, self.scheduler, self.connect_timeout_s)
                report.scheduler = engine.address
                report.workers = engine.threads()
                yield from self._run_remote(
                    engine, remote, results, account, counts, len(todo), t_start
                )
            elif self.progress is not None:
                self.progress(
                    Progress(len(todo), counts["done"], counts["failed"], 0, report.skipped, 0.0)
                )
        finally:
            results.close()
            if engine is not None:
                engine.close()
            report.elapsed_s = time.perf_counter() - t_start
            exits: dict[int, int] = {}
            for code in final_exit.values():
                exits[code] = exits.get(code, 0) + 1
            report.exits = exits
            report.failures = [
                {"name": t.name, "exit": final_exit[t.name], "error": final_error.get(t.name, "")}
                for t in tasks
                if final_exit.get(t.name, 0) != 0
            ][:FAILURES_KEPT]
            # A run cut short (Ctrl-C, a lost cluster) has missions without a result: not done.
            unfinished = 1 if len(final_exit) < len(tasks) else 0
            report.exit_status = max(unfinished, *exits) if exits else unfinished

    def _run_remote(
        self, engine, tasks, results, account, counts, total, t_start
    ) -> Iterator[MissionResult]:
        from distributed import as_completed

        client = engine.client
        token = secrets.token_hex(4)
        pending = collections.deque(tasks)
        in_flight: dict[Any, list[MissionTask]] = {}
        stream = as_completed(with_results=True, raise_errors=False)
        lost: list[str] = []
        pace = _ChunkPace()
        verdicts: dict[int, int] = {}  # manifest line -> rounds of tries that failed
        resubmits: dict[int, int] = {}  # first manifest line of a chunk -> times resubmitted
        submitted = itertools.count()

        def submit(chunk: list[MissionTask]) -> None:
            # The key names the chunk's manifest lines (after the last "-"), for people
            # reading the scheduler's logs; the counter keeps a resubmitted chunk's key new.
            lines = "_".join(str(t.line) for t in chunk)
            future = client.submit(
                self.task_function,
                chunk,
                key=f"mavplan-batch-{token}-{next(submitted)}-{lines}",
                pure=False,
                retries=self.retries,
            )
            in_flight[future] = chunk
            stream.add(future)

        def submit_more() -> None:
            threads = engine.threads()
            while len(in_flight) < TASKS_PER_THREAD * threads and pending:
                size = pace.chunk_size(len(pending), threads)
                submit([pending.popleft() for _ in range(min(size, len(pending)))])

        t_planning = time.perf_counter()
        self.report.startup_s = t_planning - t_start
        writer = _Writer(self, results)

        def landed(block: bool) -> Iterator[MissionResult]:
            for result in writer.written(block):
                account(result)
                self.report.planning_s = time.perf_counter() - t_planning
                self._report_progress(engine, counts, total, len(in_flight), t_planning)
                yield result

        try:
            submit_more()
            self._report_progress(engine, counts, total, len(in_flight), t_planning)
            for future, value in stream:
                chunk = in_flight.pop(future)
                if (
                    future.status == "finished"
                    and isinstance(value, list)
                    and len(value) == len(chunk)
                ):
                    outcomes = value
                elif future.status == "finished":  # a task_function that answered otherwise
                    wrong = TypeError(f"the task function returned {type(value).__name__}")
                    outcomes = [_failed_outcome(task, wrong) for task in chunk]
                elif future.status == "error" and len(chunk) > 1:
                    # One mission may be what kills or breaks its worker: try each on its
                    # own, so only that one fails.
                    for task in chunk:
                        submit([task])
                    continue
                elif future.status == "error" and verdicts.get(chunk[0].line, 0) < 1:
                    # A worker's death is blamed on every task it held, and a scheduler that
                    # sends a worker more tasks than threads blames bystanders: a mission is
                    # only failed when a second round of tries kills workers too.
                    verdicts[chunk[0].line] = verdicts.get(chunk[0].line, 0) + 1
                    submit(chunk)
                    continue
                elif future.status == "error":
                    error = value[1] if isinstance(value, tuple) else value
                    outcomes = [_failed_outcome(chunk[0], error)]
                elif client.status == "running" and resubmits.get(chunk[0].line, 0) < 3:
                    # Cancelled or lost, e.g. its result was on a worker that died before the
                    # client fetched it: the cluster is still there, so plan it again.
                    resubmits[chunk[0].line] = resubmits.get(chunk[0].line, 0) + 1
                    log.info(
                        "%d mission(s) from %s: Dask says %s; planning them again",
                        len(chunk),
                        chunk[0].name,
                        future.status,
                    )
                    submit(chunk)
                    continue
                else:  # the scheduler or the connection went away
                    lost.extend(t.name for t in chunk)
                    continue
                pace.observe(outcomes)
                submit_more()  # keep the workers busy while these missions' files are written
                for task, outcome in zip(chunk, outcomes, strict=True):
                    writer.submit(task, outcome)
                yield from landed(block=False)
            yield from landed(block=True)
        finally:
            writer.close()
        if lost:
            raise MavplanError(
                f"{len(lost)} mission(s) got no result (the Dask cluster dropped them, e.g. "
                f"{lost[0]!r}): run the batch again to plan them"
            )

    def _report_progress(self, engine, counts, total, in_flight, t_planning) -> None:
        if self.progress is None:
            return
        running = min(in_flight, engine.threads())
        self.progress(
            Progress(
                total,
                counts["done"],
                counts["failed"],
                running,
                self.report.skipped,
                time.perf_counter() - t_planning,
            )
        )

    def _write(
        self, results: ResultsFile, task: MissionTask, outcome: TaskOutcome
    ) -> MissionResult:
        """Files first (all or nothing), then the result line: a line means the files exist."""
        result = self._write_files(task, outcome)
        results.append(result.record)
        return result

    def _write_files(self, task: MissionTask, outcome: TaskOutcome) -> MissionResult:
        """A mission's files (all or nothing); its result line is still to be appended."""
        from mavplan.outputs import write_files_atomic

        record = dict(outcome.record)
        written: list[Path] = []
        folder = self.outdir / task.name
        _remove_stale_temporaries(folder, outcome.files)
        if outcome.files:
            try:
                written = write_files_atomic(folder, outcome.files)
                record["files"] = [str(p) for p in written]
            except (OSError, ValueError) as exc:
                record = {
                    "name": task.name,
                    "line": task.line,
                    "scenario": task.scenario,
                    "exit": 1,
                    "status": "error",
                    "error": f"cannot write {folder}: {exc}",
                }
                written = []
        return MissionResult(task.name, _exit_of(record), record, tuple(written))


class _Writer:
    """Writes finished missions on a few threads: each one's files, then its result line.

    The disk's fsyncs (each file, its folder, the line) take milliseconds apiece; done one
    mission after the other they would bound a batch's pace, whatever the cluster. Lines are
    appended one at a time (under a lock), and :meth:`written` gives the results in the order
    of their lines in the file.
    """

    THREADS = 4
    MAX_PENDING = 64  # missions handed over and not yet written: the client's memory bound

    def __init__(self, batch: Batch, results: ResultsFile):
        from concurrent.futures import ThreadPoolExecutor

        self._batch = batch
        self._results = results
        self._pool = ThreadPoolExecutor(self.THREADS, thread_name_prefix="mavplan-batch-write")
        self._lock = threading.Lock()
        self._done: queue.SimpleQueue[MissionResult] = queue.SimpleQueue()
        self._pending: collections.deque = collections.deque()

    def submit(self, task: MissionTask, outcome: TaskOutcome) -> None:
        while len(self._pending) >= self.MAX_PENDING:
            self._pending.popleft().result()  # waits; a failed append is raised here
        self._pending.append(self._pool.submit(self._job, task, outcome))

    def _job(self, task: MissionTask, outcome: TaskOutcome) -> None:
        result = self._batch._write_files(task, outcome)
        with self._lock:
            self._results.append(result.record)
            self._done.put(result)

    def written(self, block: bool) -> Iterator[MissionResult]:
        """The missions whose line is written; with ``block``, once all handed over are."""
        if block:
            while self._pending:
                self._pending.popleft().result()
        else:
            while self._pending and self._pending[0].done():
                self._pending.popleft().result()
        while True:
            try:
                yield self._done.get_nowait()
            except queue.Empty:
                return

    def close(self) -> None:
        """Finish the writes under way, drop those not started (planned again next run)."""
        self._pool.shutdown(wait=True, cancel_futures=True)


_TEMPORARY = re.compile(r"^\.(?P<target>.+)\.\d+\.[0-9a-f]+\.(tmp|old)$")


def _remove_stale_temporaries(folder: Path, files: Mapping[str, bytes]) -> None:
    """Remove what a batch killed mid-write left in a mission's folder (no batch writes there
    now: the results file's lock says so): temporary copies and set-aside old versions of the
    mission's files, as :func:`mavplan.outputs.write_files_atomic` names them."""
    if not folder.is_dir():
        return
    for path in folder.iterdir():
        match = _TEMPORARY.match(path.name)
        if match and (match["target"] in files or not files):
            with contextlib.suppress(OSError):
                path.unlink()


def _exit_of(record: dict[str, Any]) -> int:
    code = record.get("exit")
    return code if isinstance(code, int) and not isinstance(code, bool) else 1


def _failed_outcome(task: MissionTask, error: BaseException) -> TaskOutcome:
    """A task Dask gave up on (its worker died again and again, or raised past retries)."""
    from distributed.scheduler import KilledWorker

    if isinstance(error, KilledWorker):
        why = (
            "the workers planning this mission died each time it was tried (out of memory, or "
            f"a crash of the interpreter): {error}"
        )
    else:
        why = f"unexpected error on a worker: {type(error).__name__}: {error}"
    record = {
        "name": task.name,
        "line": task.line,
        "scenario": task.scenario,
        "exit": 1,
        "status": "error",
        "error": why,
    }
    return TaskOutcome(record, {})
