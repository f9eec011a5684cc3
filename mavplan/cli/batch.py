"""``mavplan batch``: plan many missions on Dask, with resume."""

from __future__ import annotations

import argparse
import os
import sys

from mavplan.cli.common import _Interrupted, log
from mavplan.errors import InputError


class _BatchBar:
    """The batch progress line on stderr, redrawn in place at most ten times a second."""

    def __init__(self) -> None:
        self._drawn_at = 0.0
        self._width = 0

    def __call__(self, progress) -> None:
        import time

        from mavplan.batch import format_progress

        now = time.monotonic()
        if progress.done < progress.total and now - self._drawn_at < 0.1:
            return
        self._drawn_at = now
        line = format_progress(progress)
        # A line longer than the terminal would wrap, and "\r" would then redraw only its tail.
        try:
            columns = os.get_terminal_size(sys.stderr.fileno()).columns
        except OSError:
            columns = 0  # not known: draw it whole
        if columns > 20:
            line = line[: columns - 1]
        sys.stderr.write("\r" + line.ljust(self._width))
        sys.stderr.flush()
        self._width = len(line)

    def close(self) -> None:
        if self._width:
            sys.stderr.write("\n")
            sys.stderr.flush()
            self._width = 0


def cmd_batch(args: argparse.Namespace) -> dict:
    from mavplan.batch import Batch

    if args.scheduler and args.workers is not None:
        raise InputError(
            "--workers",
            "",
            "applies to the local cluster; with --scheduler the cluster's workers plan",
        )
    bar = _BatchBar() if not args.json and sys.stderr.isatty() else None
    batch = Batch(
        args.manifest,
        args.output,
        workers=args.workers,
        scheduler=args.scheduler,
        formats=args.formats,
        retry_failed=args.retry_failed,
        progress=bar,
    )
    try:
        for result in batch:
            if not result.ok:
                log.debug("%s: exit %d: %s", result.name, result.exit, result.record.get("error"))
    except KeyboardInterrupt:
        raise _Interrupted(
            f"interrupted: {batch.report.planned} mission(s) planned and recorded in "
            f"{batch.report.results_path}; run the same command again to plan the rest"
        ) from None
    finally:
        if bar is not None:
            bar.close()
    report = batch.report
    args.exit_status = report.exit_status
    if not args.json:
        exits = ", ".join(f"{n} exit {code}" for code, n in sorted(report.exits.items()))
        print(
            f"batch: {report.missions} missions ({exits}); planned {report.planned} now, "
            f"skipped {report.skipped} already done; {report.missions_per_s:.1f} missions/s on "
            f"{report.workers or 'no'} worker(s); results in {report.results_path}"
        )
        for failure in report.failures[:10]:
            print(f"  {failure['name']}: exit {failure['exit']}: {failure['error']}")
        if report.failed > 10:
            print(f"  ... {report.failed - 10} more failed: see {report.results_path}")
    return report.as_json()
