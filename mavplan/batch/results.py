"""``OUTDIR/batch.jsonl``: one result line per mission, appended so that a crash cannot spoil it.

Each line is one JSON object ending in a newline, written with a single ``write`` on a file
opened for appending before the next mission is counted done. A killed batch (``kill -9``,
out of memory) therefore loses no line: what ``write`` handed the kernel survives the
process. The lines are made durable against a crash of the whole machine with one fsync per
second or per :data:`SYNC_EVERY_LINES` lines, whichever comes first, and on close; a power
loss can take at most that last second of lines, whose missions a resume plans again (their
files are replaced whole). A sync per line made 100,000 small missions spend most of their
time in the kernel. A crash leaves whole lines and at most one torn last line (no newline,
or not JSON); :meth:`ResultsFile.open` drops that tail before appending again, so the file
stays valid JSON Lines and the torn mission is simply planned again.
"""

from __future__ import annotations

import contextlib
import json
import logging
import math
import os
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from mavplan.errors import InputError, MavplanError

log = logging.getLogger("mavplan.batch")


def read_results(
    path: str | os.PathLike, keys: Sequence[str] | None = None
) -> tuple[dict[str, dict[str, Any]], int]:
    """The last result line of each mission name, and the byte length of the whole lines.

    A last line without its newline, or any line that is not a JSON object with a ``name``
    (a torn write), is ignored with a warning.

    Args:
        path: the results file (missing: no results).
        keys: keep only these fields of each line (a resume needs ``name``, ``exit`` and
            ``error``, not a million missions' waypoints); None keeps every field.

    Returns:
        ``({name: record}, valid_length)``: the file's first ``valid_length`` bytes are whole
        lines; anything after them is a torn tail.
    """
    try:
        raw = Path(path).read_bytes()
    except FileNotFoundError:
        return {}, 0
    latest: dict[str, dict[str, Any]] = {}
    end = raw.rfind(b"\n") + 1  # the torn tail, if any, is after the last newline
    if end < len(raw):
        log.warning("%s: ignoring a torn last line (%d bytes)", path, len(raw) - end)
    for number, line in enumerate(raw[:end].splitlines(), start=1):
        if not line.strip():
            continue
        try:
            record = json.loads(line)
        except ValueError:
            log.warning("%s line %d: not JSON, ignored", path, number)
            continue
        if not isinstance(record, dict) or not isinstance(record.get("name"), str):
            log.warning("%s line %d: not a result line (no name), ignored", path, number)
            continue
        latest[record["name"]] = record if keys is None else {k: record.get(k) for k in keys}
    return latest, end


#: Lines written between two fsyncs at most (and at most a second apart).
SYNC_EVERY_LINES = 256
SYNC_EVERY_S = 1.0


class ResultsFile:
    """The results file of one batch run, held open for appending (and locked) until closed.

    Args:
        path: the file.
        clock: seconds, for the once-a-second sync (injected in tests).
    """

    def __init__(self, path: str | os.PathLike, clock: Callable[[], float] = time.monotonic):
        self.path = Path(path)
        self._fd: int | None = None
        self._clock = clock
        self._unsynced = 0
        self._synced_at = clock()
        self.syncs = 0  # fsyncs made by append and close (a test counts them)

    def open(self) -> dict[str, dict[str, Any]]:
        """Open for appending, drop a torn tail, and return the results already recorded
        (``name``, ``exit`` and ``error`` of each mission's last line).

        Raises:
            MavplanError: another batch holds the file (two runs would plan missions twice).
        """
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_APPEND, 0o666)
        except OSError as exc:
            raise InputError(
                str(self.path.parent), "", f"cannot write the results here: {exc.strerror or exc}"
            ) from None
        try:
            _lock(fd, self.path)
            latest, valid_length = read_results(self.path, keys=("name", "exit", "error"))
            if os.fstat(fd).st_size > valid_length:
                os.ftruncate(fd, valid_length)
                os.fsync(fd)
        except BaseException:
            os.close(fd)
            raise
        self._fd = fd
        return latest

    def append(self, record: Mapping[str, Any]) -> None:
        """Append one result line with one write (the mission then counts as done); fsync
        once a second or every :data:`SYNC_EVERY_LINES` lines (see the module docstring)."""
        if self._fd is None:
            raise RuntimeError("the results file is not open")
        line = json.dumps(_finite(record), allow_nan=False, default=str)
        data = (line + "\n").encode("utf-8")
        view = memoryview(data)
        while view:  # a regular file takes it in one write; the loop only guards short writes
            written = os.write(self._fd, view)
            view = view[written:]
        self._unsynced += 1
        if self._unsynced >= SYNC_EVERY_LINES or self._clock() - self._synced_at >= SYNC_EVERY_S:
            self.sync()

    def sync(self) -> None:
        """Make every line written so far durable (fsync), if any is not yet."""
        if self._fd is not None and self._unsynced:
            os.fsync(self._fd)
            self.syncs += 1
        self._unsynced = 0
        self._synced_at = self._clock()

    def close(self) -> None:
        if self._fd is not None:
            with contextlib.suppress(OSError):
                self.sync()
            with contextlib.suppress(OSError):
                os.close(self._fd)  # closing releases the lock
            self._fd = None


def _finite(value: Any) -> Any:
    """NaN and inf become null: JSON has neither, and the file must stay JSON."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, Mapping):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_finite(v) for v in value]
    return value


def _lock(fd: int, path: Path) -> None:
    try:
        import fcntl
    except ImportError:  # not POSIX: no lock, as before
        return
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        raise MavplanError(
            f"{path}: another mavplan batch is writing here; wait for it or use another OUTDIR"
        ) from None
