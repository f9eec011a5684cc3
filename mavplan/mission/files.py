"""Mission files on disk: atomic writes, and reading a .plan or .waypoints by its extension.

The formats themselves (:mod:`mavplan.mission.plan_file`, :mod:`mavplan.mission.waypoints_file`)
only turn strings into missions and back; this is the edge where files are opened.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from mavplan.atomic import check_file_stem, write_files_atomic
from mavplan.errors import InputError, MissionFileError
from mavplan.inputs import FileProblem, read_regular_file
from mavplan.mission.items import Mission
from mavplan.mission.plan_file import format_plan, parse_plan
from mavplan.mission.waypoints_file import format_waypoints, parse_waypoints

#: Largest mission file read, in bytes (a .plan of 65,535 items is about 25 MB).
MAX_MISSION_FILE_BYTES = 64 * 1024 * 1024


@dataclass(frozen=True)
class MissionFormat:
    """One mission file format: how its text becomes a mission and back.

    Attributes:
        name: short name for messages (``plan``, ``waypoints``).
        parse: ``(text, source, autopilot=, vehicle_type=) -> Mission``; raises
            :class:`~mavplan.errors.MissionFileError`.
        format: ``Mission -> text``; raises ``ValueError`` for a mission it cannot hold.
        knows_vehicle: whether the file names its autopilot and vehicle type (a ``.plan``
            does; a ``.waypoints`` file does not, so the caller must say).
    """

    name: str
    parse: Callable[..., Mission]
    format: Callable[[Mission], str]
    knows_vehicle: bool


def _parse_plan(text: str, source: str, **_vehicle: object) -> Mission:
    return parse_plan(text, source)  # a .plan carries its own firmwareType and vehicleType


_PLAN = MissionFormat("plan", _parse_plan, format_plan, knows_vehicle=True)
_WAYPOINTS = MissionFormat("waypoints", parse_waypoints, format_waypoints, knows_vehicle=False)

#: Suffix (lower case, with its dot) -> format. A new format is one entry here.
MISSION_FORMATS: dict[str, MissionFormat] = {
    ".plan": _PLAN,
    ".waypoints": _WAYPOINTS,
    ".txt": _WAYPOINTS,  # Mission Planner also saves QGC WPL 110 as .txt
}
#: Extensions read as QGroundControl JSON plans.
PLAN_SUFFIXES = tuple(k for k, f in MISSION_FORMATS.items() if f is _PLAN)
#: Extensions read as ``QGC WPL 110`` text (Mission Planner saves .waypoints and .txt).
WAYPOINTS_SUFFIXES = tuple(k for k, f in MISSION_FORMATS.items() if f is _WAYPOINTS)


def mission_format(path: str | os.PathLike) -> MissionFormat:
    """The format of a mission file, by its suffix.

    Raises:
        MissionFileError: the suffix is not in :data:`MISSION_FORMATS`.
    """
    file_path = Path(path)
    found = MISSION_FORMATS.get(file_path.suffix.lower())
    if found is None:
        raise MissionFileError(
            str(file_path),
            "",
            f"unknown mission file type {file_path.suffix[:20]!r}; expected .plan or .waypoints",
        )
    return found


def write_text_atomic(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` (UTF-8, newlines untranslated) so that ``path`` is never half-written.

    The text goes to a temporary file in the same directory, is flushed and fsync'ed, then
    ``os.replace``-d over ``path`` (atomic on POSIX and Windows): one file of
    :func:`mavplan.atomic.write_files_atomic`. On any error ``path`` keeps its old content
    (or stays absent) and no temporary file is left.

    Args:
        path: the file to write; its directory must exist.
        text: the whole content.

    Raises:
        OSError: the directory is missing or not writable, the disk is full...
        UnicodeEncodeError: ``text`` cannot be encoded as UTF-8 (e.g. a lone surrogate);
            nothing is written.
    """
    target = Path(path)
    content = text.encode("utf-8")
    write_files_atomic(target.parent, {target.name: content}, make_directory=False)


def write_mission_files(mission: Mission, outdir: str | os.PathLike, name: str) -> list[Path]:
    """Write ``outdir/name.plan`` and ``outdir/name.waypoints``, both or neither.

    Both texts are formatted before either file is touched, and the pair is committed with
    :func:`mavplan.atomic.write_files_atomic`, so a failure leaves both old files as they were.

    Args:
        mission: the mission.
        outdir: the output directory (created, with parents, when missing).
        name: the file stem (the scenario's name).

    Returns:
        ``[plan_path, waypoints_path]``.

    Raises:
        InputError: ``name`` is not a plain file name (``../evil``); exit status 2.
        ValueError: the mission cannot be written (see the formats).
        OSError: the files cannot be written.
    """
    try:
        check_file_stem(name)
    except ValueError as exc:
        raise InputError("name", "", str(exc)) from None
    texts = {
        f"{name}.plan": format_plan(mission).encode("utf-8"),
        f"{name}.waypoints": format_waypoints(mission).encode("utf-8"),
    }
    return write_files_atomic(outdir, texts)


def write_mission_file(mission: Mission, path: str | os.PathLike) -> Path:
    """Write one mission file, ``.plan`` or ``.waypoints`` (``.txt``) by its extension, atomically.

    Raises:
        MissionFileError: the extension is neither.
        ValueError: the mission cannot be written in that format.
        OSError: the file cannot be written.
    """
    file_path = Path(path)
    text = mission_format(file_path).format(mission)
    if file_path.parent != Path("."):
        file_path.parent.mkdir(parents=True, exist_ok=True)
    write_text_atomic(file_path, text)
    return file_path


def read_mission_file(
    path: str | os.PathLike,
    *,
    autopilot: int | str | None = None,
    vehicle_type: int | str | None = None,
) -> Mission:
    """Read a ``.plan`` or ``.waypoints`` (``.txt``) file, chosen by its extension.

    Args:
        path: the file.
        autopilot: for ``.waypoints`` only (the file does not say); see
            :func:`~mavplan.mission.waypoints_file.parse_waypoints`. A ``.plan`` carries its
            own ``firmwareType`` and ``vehicleType``.
        vehicle_type: for ``.waypoints`` only, likewise.

    Returns:
        The mission.

    Raises:
        MissionFileError: unknown extension, unreadable file, or invalid content (the
            message names the file, where in it, and what is wrong).
    """
    file_path = Path(path)
    found = mission_format(file_path)
    try:
        raw = read_regular_file(file_path, max_bytes=MAX_MISSION_FILE_BYTES, what="a mission file")
        text = raw.decode("utf-8-sig").replace("\r\n", "\n").replace("\r", "\n")  # as read_text
    except UnicodeDecodeError as exc:
        raise MissionFileError(
            str(file_path), "", f"not UTF-8 text ({exc.reason} at byte {exc.start})"
        ) from None
    except FileProblem as exc:
        words = f"cannot be read: {exc.os_reason}" if exc.os_reason else exc.problem
        raise MissionFileError(str(file_path), "", words) from None
    return found.parse(text, str(file_path), autopilot=autopilot, vehicle_type=vehicle_type)
