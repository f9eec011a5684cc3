"""A batch manifest -> one :class:`~mavplan.batch.task.MissionTask` per mission (client side).

A manifest is a folder of scenario files or a JSON Lines file, one mission a line
(``docs/scenario-format.md``, "Many missions")::

    {"scenario": "depot.yaml", "name": "order-1", "overrides": {"goal": {"position": [90, 40, 20]}}}

This module reads files (the manifest, the scenarios, their GeoJSON files) so that the workers
need none: a task carries contents, never paths. It validates nothing of the scenarios
themselves (the worker does, exactly as ``mavplan plan`` would); a line it cannot turn into a
task becomes a task that carries its error, so that it gets a result line like any other
failed mission.
"""

from __future__ import annotations

import contextlib
import json
import os
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path, PurePosixPath
from typing import Any

from mavplan.batch.task import MissionTask, load_scenario_text, merge_overrides
from mavplan.errors import InputError
from mavplan.inputs import FileProblem, read_regular_file

#: What a folder manifest picks up (the suffixes ``mavplan plan`` reads).
SCENARIO_SUFFIXES = (".yaml", ".yml", ".json")

#: The keys a manifest line may have.
LINE_KEYS = ("scenario", "name", "overrides")

#: The results file's name inside OUTDIR: no mission may take it as its name.
RESULTS_NAME = "batch.jsonl"


@dataclass(frozen=True)
class _Entry:
    """One manifest line before names are settled."""

    line: int
    where: str  # "manifest.jsonl line 7", or the scenario's path for a folder manifest
    scenario: str  # the scenario's path (as messages and result lines show it), "" if none
    name: str | None  # explicit name from the manifest line
    overrides: Mapping[str, Any] | None
    error: tuple[str, str] | None = None  # (key path, problem): the line itself is refused


#: The largest scenario or GeoJSON file read (a path to a device or a pipe must not fill the
#: client's memory); the scenario's own validation has the finer limits.
MAX_FILE_BYTES = 64 * 1024 * 1024
#: The largest manifest read: a million lines of about 250 bytes.
MAX_MANIFEST_BYTES = 256 * 1024 * 1024


def _read_at_most(path: Path, limit: int) -> bytes:
    return read_regular_file(path, max_bytes=limit, what="a batch mission's file")


class _ScenarioCache:
    """Scenario texts and their loaded data, read once however many lines share a file."""

    def __init__(self) -> None:
        self._texts: dict[str, tuple[str | None, str | None]] = {}
        self._data: dict[str, Any] = {}

    def text(self, path: str) -> tuple[str | None, str | None]:
        """``(text, None)`` or ``(None, why it cannot be read)``."""
        if path not in self._texts:
            try:
                raw = _read_at_most(Path(path), MAX_FILE_BYTES)
                self._texts[path] = (raw.decode("utf-8-sig"), None)
            except FileProblem as exc:
                self._texts[path] = (None, exc.problem)
            except UnicodeDecodeError as exc:
                self._texts[path] = (None, f"is not UTF-8 text (offset {exc.start})")
        return self._texts[path]

    def data(self, path: str, text: str) -> Any:
        """The loaded mapping (None when it does not load: the worker reports why)."""
        if path not in self._data:
            try:
                self._data[path] = load_scenario_text(text, path)
            except InputError:
                self._data[path] = None
        return self._data[path]


#: The longest mission name, in UTF-8 bytes: with the longest suffix (``.waypoints``) it
#: stays far below the 255 bytes most file systems allow a file name.
MAX_NAME_BYTES = 120
# Characters Windows refuses in a file name (and the separators of every system).
_UNSAFE_CHARACTERS = frozenset('<>:"/\\|?*')
_WINDOWS_RESERVED = frozenset(
    {"CON", "PRN", "AUX", "NUL", *(f"COM{i}" for i in range(10)), *(f"LPT{i}" for i in range(10))}
)


def _refused_in_names(ch: str) -> bool:
    """A character some common file system refuses in a name: a separator, one of Windows'
    reserved characters, or a control character."""
    return ch in _UNSAFE_CHARACTERS or ord(ch) < 32 or ch == "\x7f"


def shown_name(name: str) -> str:
    """``name`` as messages quote it: at most 60 characters (a manifest may hold a 1 MB name).

    >>> shown_name("depot")
    "'depot'"
    >>> shown_name("x" * 1000)
    "'xxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxx...' (1,000 characters)"
    """
    if len(name) <= 60:
        return repr(name)
    return f"{name[:60]!r}"[:-1] + f"...' ({len(name):,} characters)"


def safe_stem(name: str) -> str:
    """A scenario's ``name`` made into a safe file stem (see :func:`_stem_ok`): characters
    file systems refuse become ``_``, a leading dot and trailing dots and spaces go, a Windows
    device name gets a ``_`` appended, and it is cut to :data:`MAX_NAME_BYTES` bytes.

    >>> safe_stem("Zurich: delivery 3/4")
    'Zurich_ delivery 3_4'
    >>> safe_stem("NUL")
    'NUL_'
    """
    cleaned = "".join(
        "_" if _refused_in_names(ch) else ch for ch in name
    )
    cleaned = cleaned.lstrip(".").rstrip(". ")
    if cleaned.split(".")[0].upper() in _WINDOWS_RESERVED:
        cleaned += "_"
    encoded = cleaned.encode("utf-8", "surrogatepass")[:MAX_NAME_BYTES]
    cleaned = encoded.decode("utf-8", "ignore").rstrip(". ")
    if cleaned in ("", RESULTS_NAME):
        return "mission"
    return cleaned


def _stem_ok(name: str) -> str | None:
    """Why ``name`` cannot be a mission's folder and file stem on any common file system, or
    None. A name is safe when it is at most :data:`MAX_NAME_BYTES` bytes of UTF-8, has no
    control characters, none of ``< > : " / \\ | ? *``, is not a Windows device name (``CON``,
    ``NUL``, ``COM1``...), does not end in a dot or a space and does not start with a dot.

    >>> _stem_ok("order-1041") is None
    True
    >>> _stem_ok("a|b")
    "name 'a|b' holds '|', which file systems refuse in a name"
    """
    from mavplan.outputs import check_file_stem

    shown = shown_name(name)
    size = len(name.encode("utf-8", "surrogatepass"))
    if size > MAX_NAME_BYTES:
        return f"name {shown} is {size:,} bytes of UTF-8; at most {MAX_NAME_BYTES} are allowed"
    try:
        check_file_stem(name)
    except ValueError as exc:
        return str(exc)
    bad = next((ch for ch in name if _refused_in_names(ch)), None)
    if bad is not None:
        return f"name {shown} holds {bad!r}, which file systems refuse in a name"
    if name.split(".")[0].upper() in _WINDOWS_RESERVED:
        return f"name {shown} is a device name on Windows ({name.split('.')[0].upper()})"
    if name.endswith((".", " ")):
        return f"name {shown} ends in {name[-1]!r}, which Windows drops from file names"
    if name == RESULTS_NAME or name.startswith("."):
        return f"name {shown} is reserved (OUTDIR/{RESULTS_NAME} and hidden files)"
    return None


def _jsonl_entries(path: Path) -> Iterator[_Entry]:
    try:
        raw = read_regular_file(path, max_bytes=MAX_MANIFEST_BYTES, what="a batch manifest")
    except FileProblem as exc:
        words = f"cannot read the manifest: {exc.os_reason}" if exc.os_reason else exc.problem
        raise InputError(str(path), "", words) from None
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise InputError(str(path), "", f"is not UTF-8 text (offset {exc.start})") from None
    base = path.parent
    label = str(path)
    any_line = False
    for number, line in enumerate(text.splitlines(), start=1):
        if not line.strip():
            continue
        any_line = True
        where = f"{label} line {number}"
        try:
            obj = json.loads(line)
        except ValueError as exc:
            yield _Entry(number, where, "", None, None, ("", f"not a JSON object: {exc}"))
            continue
        if not isinstance(obj, dict):
            yield _Entry(
                number, where, "", None, None, ("", 'must be a JSON object {"scenario": ...}')
            )
            continue
        unknown = [k for k in obj if k not in LINE_KEYS]
        scenario = obj.get("scenario")
        name = obj.get("name")
        overrides = obj.get("overrides")
        error = None
        if unknown:
            error = (str(unknown[0]), f"unknown key; expected one of {', '.join(LINE_KEYS)}")
        elif not isinstance(scenario, str) or not scenario.strip():
            error = ("scenario", "required: the scenario file's path (relative to the manifest)")
        elif name is not None and not isinstance(name, str):
            error = ("name", f"must be a string, got {type(name).__name__}")
        elif overrides is not None and not isinstance(overrides, dict):
            error = ("overrides", "must be a mapping of scenario keys")
        resolved = ""
        if isinstance(scenario, str) and scenario.strip():
            resolved = str(base / scenario) if not os.path.isabs(scenario) else scenario
        yield _Entry(
            number,
            where,
            resolved,
            name if isinstance(name, str) else None,
            overrides if isinstance(overrides, dict) else None,
            error,
        )
    if not any_line:
        raise InputError(str(path), "", "the manifest is empty: one JSON object a line expected")


def _folder_entries(path: Path) -> Iterator[_Entry]:
    files = sorted(
        # Not only regular files: a FIFO or device named like a scenario fails alone, by name,
        # rather than being skipped without a word.
        p
        for p in path.iterdir()
        if not p.is_dir() and p.suffix.lower() in SCENARIO_SUFFIXES
    )
    if not files:
        raise InputError(
            str(path), "", f"the folder holds no scenario files ({', '.join(SCENARIO_SUFFIXES)})"
        )
    for number, file in enumerate(files, start=1):
        yield _Entry(number, str(file), str(file), None, None)


def _attachments(data: Any, scenario_path: str) -> dict[str, bytes]:
    """The map files (GeoJSON, OpenStreetMap) the scenario names (``obstacles[i].file``), read
    beside the scenario.

    A file that cannot be read is left out: the worker's validation then refuses the obstacle
    as ``mavplan plan`` would.
    """
    out: dict[str, bytes] = {}
    obstacles = data.get("obstacles") if isinstance(data, Mapping) else None
    if not isinstance(obstacles, list):
        return out
    folder = Path(scenario_path).parent
    for obstacle in obstacles:
        if not isinstance(obstacle, Mapping) or obstacle.get("type") not in ("geojson", "osm"):
            continue
        ref = obstacle.get("file")
        if not isinstance(ref, str) or ref in out:
            continue
        with contextlib.suppress(FileProblem):
            out[ref] = _read_at_most(folder / ref, MAX_FILE_BYTES)
    return out


def _default_name(entry: _Entry, data: Any) -> str:
    """The scenario's name: the overrides' ``name``, the file's ``name``, else its stem."""
    for source in (entry.overrides, data):
        if isinstance(source, Mapping) and isinstance(source.get("name"), str):
            return source["name"]
    return PurePosixPath(entry.scenario.replace(os.sep, "/")).stem or f"line-{entry.line}"


def read_manifest(manifest: str | os.PathLike, formats: tuple[str, ...]) -> list[MissionTask]:
    """Every mission of ``manifest`` as a task, in manifest order, with settled names.

    A name is the line's ``name``, else the scenario's; a name already taken by an earlier
    line gets ``-LINE`` appended (the 1-based line number, or position in a folder).

    Raises:
        InputError: the manifest is missing, unreadable, empty, or a YAML file (exit 2).
    """
    path = Path(manifest)
    if path.is_dir():
        entries = list(_folder_entries(path))
    elif path.exists():  # a regular file; anything else is refused by the reader, by name
        if path.suffix.lower() in (".yaml", ".yml"):
            raise InputError(
                str(path),
                "",
                "a manifest is a folder of scenarios or a JSON Lines file (one mission a line); "
                "to plan one scenario use mavplan plan",
            )
        entries = list(_jsonl_entries(path))
    else:
        raise InputError(str(path), "", "no such manifest (a folder or a JSON Lines file)")

    cache = _ScenarioCache()
    taken: set[str] = set()
    tasks = []
    for entry in entries:
        text, data, error, problem_at = "", None, entry.error, entry.where
        if error is None:
            read, why = cache.text(entry.scenario)
            if read is None:
                error, problem_at = ("", why or "cannot read the file"), entry.scenario
            else:
                text = read
                # The client loads a scenario only to learn its name or its GeoJSON files; a
                # manifest that names its missions spares it (the worker validates anyway).
                named = entry.name is not None or isinstance(
                    (entry.overrides or {}).get("name"), str
                )
                maps = ("geojson", "osm")
                if not named or any(k in text or k in repr(entry.overrides) for k in maps):
                    data = cache.data(entry.scenario, text)
        # The user's own name is refused (that line alone) if unsafe; a scenario's is made safe.
        name = entry.name if entry.name is not None else safe_stem(_default_name(entry, data))
        why_name = _stem_ok(name)
        if why_name and error is None:
            error = ("name" if entry.name is not None else "", why_name)
        # Names are compared without case: on macOS and Windows "Depot" and "depot" would
        # share a folder.
        if name.casefold() in taken or why_name:
            # A clash (or an unusable name) keeps the result line's name unique.
            name = f"{name}-{entry.line}" if not why_name else f"line-{entry.line}"
            while name.casefold() in taken:
                name += f"-{entry.line}"
        taken.add(name.casefold())
        try:
            merged = merge_overrides(data, entry.overrides) if isinstance(data, Mapping) else None
        except ValueError:  # a bad indexed key: the worker refuses the line, naming it
            merged = None
        tasks.append(
            MissionTask(
                name=name,
                line=entry.line,
                where=entry.where,
                scenario=entry.scenario,
                text=text,
                overrides=entry.overrides,
                attachments=_attachments(merged, entry.scenario) if merged else {},
                formats=formats,
                error=None if error is None else (problem_at, *error),
            )
        )
    return tasks
