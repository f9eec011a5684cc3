"""Reading the files a user names, safely: regular files only, and never more than a bound.

Every file mavplan opens from a user's argument or a scenario's ``file:`` key (scenarios,
GeoJSON and OpenStreetMap files, elevation models, batch manifests, mission files) goes
through :func:`read_regular_file`, in the CLI, the Python API and on batch workers alike:

* A path that is not a regular file (``/dev/zero``, a FIFO, a socket, a folder) is refused
  before anything is read: a device never ends and a FIFO with no writer never answers, so
  reading one would fill the memory or hang the command for good. The file is opened with
  ``O_NONBLOCK`` so that even opening a FIFO cannot block, then checked with ``fstat`` on the
  open descriptor (no window between a check and the open).
* The size bound is enforced while reading (at most ``max_bytes + 1`` bytes are ever read),
  and checked first against the file's size, so a huge file is refused at once.

Problems raise :class:`FileProblem` with the words a message needs; each caller turns it into
its own error (a scenario's ``ScenarioError`` with the key path that named the file, a mission
file's ``MissionFileError``), so every message names the file and what is wrong with it.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

__all__ = ["FileProblem", "check_regular_file", "read_regular_file"]


class FileProblem(ValueError):
    """Why a file cannot be read: ``str(problem)`` completes "PATH ..." (``is a FIFO, not a
    regular file``), and :attr:`path` is the file."""

    def __init__(self, path: str | os.PathLike, problem: str, os_reason: str | None = None):
        super().__init__(problem)
        self.path = str(path)
        self.problem = problem
        #: the system's words when the file could not be opened or read (``No such file or
        #: directory``), else None
        self.os_reason = os_reason


def _unreadable(path: str | os.PathLike, exc: OSError) -> FileProblem:
    reason = exc.strerror or str(exc)
    return FileProblem(path, f"cannot read the file: {reason}", reason)


_KINDS = (
    (stat.S_ISDIR, "a folder"),
    (stat.S_ISFIFO, "a FIFO (named pipe)"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISSOCK, "a socket"),
)


def _kind(mode: int) -> str:
    for test, words in _KINDS:
        if test(mode):
            return words
    return "not a regular file"


def _not_regular(mode: int) -> str:
    return f"is {_kind(mode)}, not a regular file"


def _too_large(size: int, max_bytes: int, what: str) -> str:
    return f"is {size:,} bytes; at most {max_bytes:,} are read for {what}"


def check_regular_file(path: str | os.PathLike, *, max_bytes: int, what: str) -> int:
    """Check, without reading it, that ``path`` is a regular file of at most ``max_bytes``;
    return its size. For readers that open the file themselves (rasterio, pyosmium).

    Raises:
        FileProblem: missing, unreadable, not a regular file, or too large.
    """
    try:
        status = os.stat(path)
    except OSError as exc:
        raise _unreadable(path, exc) from None
    if not stat.S_ISREG(status.st_mode):
        raise FileProblem(path, _not_regular(status.st_mode))
    if status.st_size > max_bytes:
        raise FileProblem(path, _too_large(status.st_size, max_bytes, what))
    return status.st_size


def read_regular_file(path: str | os.PathLike, *, max_bytes: int, what: str) -> bytes:
    """The bytes of the regular file ``path``, at most ``max_bytes`` of them.

    Args:
        path: the file.
        max_bytes: the most this kind of file may hold.
        what: what the file is, for the message (``"a scenario"``, ``"a GeoJSON file"``).

    Raises:
        FileProblem: missing, unreadable, not a regular file (a device, a FIFO, a folder), or
            larger than ``max_bytes`` (found from its size, or while reading a file that grew).

    >>> read_regular_file("/dev/zero", max_bytes=10, what="a test")
    Traceback (most recent call last):
    ...
    mavplan.inputs.FileProblem: is a character device, not a regular file
    """
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_BINARY", 0)
    try:
        fd = os.open(Path(path), flags)
    except OSError as exc:
        raise _unreadable(path, exc) from None
    try:
        status = os.fstat(fd)
        if not stat.S_ISREG(status.st_mode):
            raise FileProblem(path, _not_regular(status.st_mode))
        if status.st_size > max_bytes:
            raise FileProblem(path, _too_large(status.st_size, max_bytes, what))
        chunks: list[bytes] = []
        total = 0
        while total <= max_bytes:  # the size may have changed since fstat: bound the reads
            chunk = os.read(fd, min(max_bytes + 1 - total, 1 << 20))
            if not chunk:
                break
            chunks.append(chunk)
            total += len(chunk)
        if total > max_bytes:
            raise FileProblem(path, f"grew past {max_bytes:,} bytes while being read ({what})")
        return b"".join(chunks)
    except OSError as exc:
        raise _unreadable(path, exc) from None
    finally:
        os.close(fd)
