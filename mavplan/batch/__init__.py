"""``mavplan batch``: many missions on Dask, with resume (``docs/scenario-format.md``, "Many missions").

A manifest (a folder of scenarios, or JSON Lines with per-mission overrides) becomes one Dask
task per mission; each mission's files go to ``OUTDIR/NAME/`` and its result line to
``OUTDIR/batch.jsonl``. Running it again skips the missions that have a result line.

    >>> import mavplan.batch  # imports no Dask: a cluster starts only when a run needs one

::

    from mavplan.batch import run, iter_results

    report = run("orders.jsonl", "out", workers=2)            # -> BatchReport
    for result in iter_results("orders.jsonl", "out", scheduler="tcp://10.0.0.5:8786"):
        print(result.name, result.exit, result.files)         # as each mission lands
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator, Sequence

from mavplan.batch.manifest import RESULTS_NAME, read_manifest
from mavplan.batch.results import ResultsFile, read_results
from mavplan.batch.runner import (
    Batch,
    BatchReport,
    MissionResult,
    Progress,
    format_progress,
)
from mavplan.batch.task import MissionTask, TaskOutcome, merge_overrides, plan_task, plan_tasks

__all__ = [
    "RESULTS_NAME",
    "Batch",
    "BatchReport",
    "MissionResult",
    "MissionTask",
    "Progress",
    "ResultsFile",
    "TaskOutcome",
    "format_progress",
    "iter_results",
    "merge_overrides",
    "plan_task",
    "read_manifest",
    "read_results",
    "run",
]


def iter_results(
    manifest: str | os.PathLike,
    outdir: str | os.PathLike,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    formats: str | Sequence[str] = ("plan", "waypoints"),
    retry_failed: bool = False,
    progress: Callable[[Progress], None] | None = None,
    connect_timeout_s: float = 30.0,
    retries: int = 2,
    task_function: Callable[[list[MissionTask]], list[TaskOutcome]] = plan_tasks,
) -> Iterator[MissionResult]:
    """Run a batch and yield each :class:`MissionResult` once its files and line are written.

    Blocking: each step waits for the next mission to land (run it in a thread from an event
    loop). The arguments are :func:`run`'s. Stopping early (``break``) lets the writes under
    way finish and shuts the cluster down; a mission without a result line then is planned by
    the next run.

    Raises:
        InputError: as :func:`run` (before the first mission is planned).
    """
    yield from Batch(
        manifest,
        outdir,
        workers=workers,
        scheduler=scheduler,
        formats=formats,
        retry_failed=retry_failed,
        progress=progress,
        connect_timeout_s=connect_timeout_s,
        retries=retries,
        task_function=task_function,
    )


def run(
    manifest: str | os.PathLike,
    outdir: str | os.PathLike,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    formats: str | Sequence[str] = ("plan", "waypoints"),
    retry_failed: bool = False,
    progress: Callable[[Progress], None] | None = None,
    connect_timeout_s: float = 30.0,
    retries: int = 2,
    task_function: Callable[[list[MissionTask]], list[TaskOutcome]] = plan_tasks,
) -> BatchReport:
    """Run a whole batch: plan every mission of ``manifest`` without a result line yet.

    Blocking: returns when every mission has its result line.

    Args:
        manifest: a folder of scenario files or a JSON Lines file.
        outdir: where ``NAME/`` folders and ``batch.jsonl`` go.
        workers: local worker processes (default: the machine's cores); ignored with
            ``scheduler``.
        scheduler: ``tcp://HOST:PORT`` of an existing Dask cluster (no local cluster).
        formats: output formats, ``"plan,waypoints"`` or a sequence of names.
        retry_failed: plan again the missions whose last result line has ``exit`` != 0.
        progress: called with a :class:`Progress` after each mission (and at the start).
        connect_timeout_s: how long to try reaching ``scheduler``, seconds.
        retries: Dask re-runs of a task whose worker raised instead of answering.
        task_function: what a worker runs on a chunk of missions (default
            :func:`~mavplan.batch.task.plan_tasks`): a module-level function the workers
            can import, e.g. one that wraps it with logging.

    Returns:
        The :class:`BatchReport`; its ``exit_status`` is 0 when every mission of the manifest
        succeeded, else the largest ``exit`` among them.

    Raises:
        InputError: the manifest cannot be read, or an argument has the wrong type or value
            (exit 2).
        MavplanError: the scheduler cannot be reached, another batch holds OUTDIR.
    """
    batch = Batch(
        manifest,
        outdir,
        workers=workers,
        scheduler=scheduler,
        formats=formats,
        retry_failed=retry_failed,
        progress=progress,
        connect_timeout_s=connect_timeout_s,
        retries=retries,
        task_function=task_function,
    )
    for _ in batch:
        pass
    return batch.report
