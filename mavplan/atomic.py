"""Writing a set of files, all of them or none (:func:`write_files_atomic`).

The one place that writes files: ``mavplan plan`` and ``show`` through :mod:`mavplan.outputs`,
mission files through :mod:`mavplan.mission.files`, batch workers' results. It knows nothing
of missions, so every layer may use it.
"""

from __future__ import annotations

import contextlib
import os
import secrets
from collections.abc import Mapping
from pathlib import Path


def check_file_stem(name: str) -> None:
    """Refuse a stem that is not a plain file name (it would write outside the directory).

    Raises:
        ValueError: empty, ``.``/``..``, or holding a directory separator.
    """
    if not name or Path(name).name != name or name in (".", ".."):
        raise ValueError(f"name must be a plain file name without directories, not {name!r}")


def _fsync_directory(directory: Path) -> None:
    # The renames are durable once the directory entry is; not every platform can fsync one.
    with contextlib.suppress(OSError, AttributeError):
        dir_fd = os.open(directory, os.O_RDONLY)
        try:
            os.fsync(dir_fd)
        finally:
            os.close(dir_fd)


def _temp_beside(target: Path, tag: str) -> Path:
    return target.with_name(f".{target.name}.{os.getpid()}.{secrets.token_hex(4)}.{tag}")


def _write_temp(target: Path, content: bytes) -> tuple[Path, int]:
    """(temporary file beside ``target`` holding ``content``, its open descriptor); the caller
    fsyncs and closes it. On failure nothing is left behind."""
    temp = _temp_beside(target, "tmp")
    # os.open with 0o666 lets the umask decide the mode, as a plain open() would (a
    # NamedTemporaryFile would leave the file readable by its owner only).
    fd = os.open(temp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0), 0o666)
    try:
        view = memoryview(content)
        while view:
            view = view[os.write(fd, view) :]
        if target.exists():
            with contextlib.suppress(OSError):
                os.chmod(temp, target.stat().st_mode & 0o7777)
    except BaseException:
        os.close(fd)
        with contextlib.suppress(OSError):
            os.unlink(temp)
        raise
    return temp, fd


def write_files_atomic(
    directory: str | os.PathLike, files: Mapping[str, bytes], *, make_directory: bool = True
) -> list[Path]:
    """Write every file of ``files`` into ``directory``, all of them or none.

    Each content first goes to a temporary file beside its target (flushed and fsync'ed); only
    when all are on disk are they renamed over their targets. An old file that is replaced is
    kept aside until every rename succeeded and put back if one fails, so a reader never sees
    a new ``.plan`` beside an old ``.waypoints``.

    Args:
        directory: where the files go (created, with parents, when missing).
        files: plain file name -> content.
        make_directory: False: a missing ``directory`` is an error (``OSError``).

    Returns:
        The paths written, in the order of ``files``.

    Raises:
        ValueError: a name is not a plain file name.
        OSError: the directory cannot be made or written (nothing was changed).
    """
    for name in files:
        check_file_stem(name)
    target_dir = Path(directory)
    if make_directory:
        target_dir.mkdir(parents=True, exist_ok=True)
    targets = [target_dir / name for name in files]
    temps: list[Path] = []
    fds: list[int] = []
    try:
        try:
            for target, content in zip(targets, files.values(), strict=True):
                temp, fd = _write_temp(target, content)
                temps.append(temp)
                fds.append(fd)
            # One after the other: fsyncs from threads at once measured slower here (ext4 on
            # a virtual disk, 0.25 ms a flush: the threads cost more than the journal shares).
            for fd in fds:
                os.fsync(fd)
        finally:
            for fd in fds:
                os.close(fd)
    except BaseException:
        for temp in temps:
            with contextlib.suppress(OSError):
                os.unlink(temp)
        raise
    # Commit: set the old files aside (a hard link keeps them while the new one replaces the
    # name), rename every temporary file, and roll back on the first failure.
    backups: dict[Path, Path] = {}
    done: list[Path] = []
    try:
        for n, (target, temp) in enumerate(zip(targets, temps, strict=True)):
            # The last target needs no copy: if its rename fails, it was not replaced.
            if n < len(targets) - 1 and target.exists():
                backup = _temp_beside(target, "old")
                os.link(target, backup)
                backups[target] = backup
            os.replace(temp, target)
            done.append(target)
    except BaseException:
        for target in done:
            with contextlib.suppress(OSError):
                if target in backups:
                    os.replace(backups.pop(target), target)
                else:
                    os.unlink(target)
        for path in [*temps, *backups.values()]:
            with contextlib.suppress(OSError):
                os.unlink(path)
        raise
    for backup in backups.values():
        with contextlib.suppress(OSError):
            os.unlink(backup)
    _fsync_directory(target_dir)
    return targets
